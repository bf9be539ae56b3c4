"""The task in the recordings: goals, travelled paths and tool triads are in the Meshcat scene of a
recorded run (and not in one without a recording)."""

from __future__ import annotations

from pathlib import Path

import pytest

from diagrams.run import run_scenario
from diagrams.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("name", "paths"),
    [
        (
            "ex2",
            [
                "goal/object",
                "goal/object_frame/x",
                "path/object",
                "path/tool_left",
                "tool_left/z",
                "tool_right/y",
            ],
        ),
        ("ex1", ["goal/waypoint/x", "goal/nodule", "path/vehicle", "path/tool", "tool/x"]),
    ],
)
def test_recorded_run_marks_its_task(tmp_path, name, paths):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    scenario.duration_s = 1.0
    outcome = run_scenario(scenario, tmp_path / name, compare_variants=False)
    meshcat = outcome.sim.meshcat
    for path in paths:
        assert meshcat.HasPath(f"/task/{path}"), path
    assert (tmp_path / name / "recording.html").stat().st_size > 0


def test_run_without_recording_has_no_marks(tmp_path):
    scenario = load_scenario(ROOT / "scenarios" / "ex2.yaml")
    scenario.duration_s = 0.5
    scenario.recording.meshcat_recording = False
    outcome = run_scenario(scenario, tmp_path / "quiet", compare_variants=False)
    assert outcome.sim.meshcat is None and not (tmp_path / "quiet" / "recording.html").exists()
