"""Mission 2's lab-variant comparison (a second simulation) runs only where a scenario asks for it."""

from __future__ import annotations

from pathlib import Path

from diagrams import run
from diagrams.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _short(name: str):
    scenario = load_scenario(SCENARIOS / name)
    scenario.duration_s = 0.05
    scenario.recording.meshcat_recording = False
    return scenario


def test_lab_variant_runs_only_when_the_scenario_asks(monkeypatch, tmp_path):
    calls = []

    def fake_variant(scenario):
        calls.append(scenario.cell.rigid_grasp_gain_1_s)
        return {"max_drift_m": 1.0}

    monkeypatch.setattr(run, "lab_variant_metrics", fake_variant)
    stress = _short("ex2_stress.yaml")
    assert not stress.cell.compare_lab_variant
    outcome = run.run_scenario(stress, tmp_path / "stress")
    assert calls == [] and "lab_variant_zero_reference" not in outcome.metrics["rigid_grasp"]

    nominal = _short("ex2.yaml")
    assert nominal.cell.compare_lab_variant
    outcome = run.run_scenario(nominal, tmp_path / "nominal")
    assert calls == [nominal.cell.rigid_grasp_gain_1_s]
    assert outcome.metrics["rigid_grasp"]["lab_variant_zero_reference"] == {"max_drift_m": 1.0}

    run.run_scenario(nominal, tmp_path / "nominal_off", compare_variants=False)
    assert len(calls) == 1


def test_lab_variant_is_the_same_scenario_with_zero_feedback(monkeypatch):
    seen = []
    monkeypatch.setattr(run, "simulate", lambda scenario: seen.append(scenario) or _Outcome())
    nominal = _short("ex2.yaml")
    assert run.lab_variant_metrics(nominal) == {"max_drift_m": 2.0}
    (variant,) = seen
    assert variant.cell.rigid_grasp_gain_1_s == 0.0 and nominal.cell.rigid_grasp_gain_1_s > 0.0
    assert not variant.recording.meshcat_recording
    variant.cell.rigid_grasp_gain_1_s = nominal.cell.rigid_grasp_gain_1_s
    variant.recording.meshcat_recording = nominal.recording.meshcat_recording
    assert variant == nominal


class _Outcome:
    metrics = {"rigid_grasp": {"max_drift_m": 2.0}}
