"""One run of a scenario: build its diagram, simulate it, write its results folder."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydrake.geometry import Meshcat

from diagrams.results import write_results
from diagrams.scenario import Scenario, ScenarioError
from diagrams.simulation import RunStats, Simulation, run_simulation


@dataclass
class RunOutcome:
    """What a run produced: its folder, stats, the named log and the metrics."""

    out_dir: Path | None
    stats: RunStats
    log: dict
    metrics: dict
    sim: Simulation


def build(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """The mission's diagram for this scenario."""
    if scenario.mission == "bimanual":
        from diagrams.cell_diagram import build_bimanual_diagram

        return build_bimanual_diagram(scenario, meshcat)
    if scenario.mission == "uvms":
        from diagrams.uvms_diagram import build_uvms_diagram

        return build_uvms_diagram(scenario, meshcat)
    raise ScenarioError(
        f"mission: {scenario.mission!r} has no diagram in this version (available: bimanual, uvms)"
    )


def _assemble(sim: Simulation, logs) -> tuple[dict, dict]:
    if sim.scenario.mission == "bimanual":
        from diagrams.cell_results import assemble_cell_log, bimanual_metrics

        log = assemble_cell_log(sim, logs)
        return log, bimanual_metrics(sim, log)
    from diagrams.uvms_results import assemble_uvms_log, uvms_metrics

    log = assemble_uvms_log(sim, logs)
    return log, uvms_metrics(sim, log)


def simulate(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    realtime_rate: float = 0.0,
) -> RunOutcome:
    """Build and simulate; no files written."""
    sim = build(scenario, meshcat)
    stats, logs, _ = run_simulation(sim, progress, realtime_rate=realtime_rate)
    log, metrics = _assemble(sim, logs)
    return RunOutcome(None, stats, log, metrics, sim)


def lab_variant_metrics(scenario: Scenario) -> dict:
    """Mission 2's rigid grasp with the lab's zero reference, for comparison in the summary."""
    variant = copy.deepcopy(scenario)
    variant.cell.rigid_grasp_gain_1_s = 0.0
    variant.recording.meshcat_recording = False
    outcome = simulate(variant)
    return dict(outcome.metrics["rigid_grasp"])


def run_scenario(
    scenario: Scenario,
    out_dir: str | Path | None = None,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    realtime_rate: float = 0.0,
    compare_variants: bool = True,
) -> RunOutcome:
    """Simulate and write ``out_dir`` (default ``results/<scenario name>``) atomically."""
    out = Path(out_dir) if out_dir is not None else Path("results") / scenario.name
    recording = scenario.recording.meshcat_recording
    if recording and meshcat is None:
        meshcat = Meshcat()
    outcome = simulate(scenario, meshcat if recording or meshcat else None, progress, realtime_rate)
    metrics = outcome.metrics
    if compare_variants and scenario.mission == "bimanual" and scenario.cell.rigid_grasp_gain_1_s > 0.0:
        metrics["rigid_grasp"]["lab_variant_zero_reference"] = lab_variant_metrics(scenario)
    html = meshcat.StaticHtml() if recording else None
    outcome.out_dir = write_results(out, outcome.sim, outcome.stats, outcome.log, metrics, html)
    return outcome
