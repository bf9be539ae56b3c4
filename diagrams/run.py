"""One run of a scenario: build its diagram, simulate it, write its results folder."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydrake.geometry import Meshcat

from diagrams.missions.bimanual import build_bimanual_diagram
from diagrams.missions.cooperative import build_cooperative_diagram
from diagrams.missions.uvms import build_uvms_diagram
from diagrams.results import write_results
from diagrams.scenario import Scenario, ScenarioError
from diagrams.scene_marks import add_task_marks
from diagrams.simulation import RunStats, Simulation, local_meshcat, run_simulation


@dataclass
class RunOutcome:
    """What a run produced: its folder, stats, the named log and the metrics."""

    out_dir: Path | None
    stats: RunStats
    log: dict
    metrics: dict
    sim: Simulation


MISSION_BUILDERS: dict[str, Callable[[Scenario, Meshcat | None], Simulation]] = {
    "bimanual": build_bimanual_diagram,
    "cooperative": build_cooperative_diagram,
    "uvms": build_uvms_diagram,
}
"""Each available mission's diagram builder (a new mission registers here)."""


def build(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """The mission's diagram for this scenario."""
    builder = MISSION_BUILDERS.get(scenario.mission)
    if builder is None:
        raise ScenarioError(
            f"mission: {scenario.mission!r} has no diagram in this version "
            f"(available: {sorted(MISSION_BUILDERS)})"
        )
    return builder(scenario, meshcat)


def simulate(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float, str], None] | None = None,
    realtime_rate: float = 0.0,
) -> RunOutcome:
    """Build and simulate; no files written. ``progress`` may also have ``stage(text)``, told when
    the diagram is built."""
    sim = build(scenario, meshcat)
    if hasattr(progress, "stage"):
        progress.stage("simulating (a new checkout compiles the solver in the first steps)")
    stats, logs, _ = run_simulation(sim, progress, realtime_rate=realtime_rate)
    log = sim.assemble_log(sim, logs)
    metrics = sim.compute_metrics(sim, log)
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
    progress: Callable[[float, float, str], None] | None = None,
    realtime_rate: float = 0.0,
    compare_variants: bool = True,
) -> RunOutcome:
    """Simulate and write ``out_dir`` (default ``results/<scenario name>``) atomically.

    ``compare_variants=False`` skips the comparison runs a scenario asks for
    (``cell.compare_lab_variant``); without that flag none is run.
    """
    out = Path(out_dir) if out_dir is not None else Path("results") / scenario.name
    recording = scenario.recording.meshcat_recording
    if recording and meshcat is None:
        meshcat = local_meshcat()
    outcome = simulate(scenario, meshcat if recording or meshcat else None, progress, realtime_rate)
    metrics = outcome.metrics
    if (
        compare_variants
        and scenario.mission == "bimanual"
        and scenario.cell.compare_lab_variant
        and scenario.cell.rigid_grasp_gain_1_s > 0.0
    ):
        metrics["rigid_grasp"]["lab_variant_zero_reference"] = lab_variant_metrics(scenario)
    if recording and add_task_marks(outcome.sim, outcome.log):
        outcome.sim.visualizer.PublishRecording()  # again: with the tool triads' motion
    html = meshcat.StaticHtml() if recording else None
    outcome.out_dir = write_results(out, outcome.sim, outcome.stats, outcome.log, metrics, html)
    return outcome
