"""Discovering the missions to measure: each registered mission's nominal scenario file."""

from __future__ import annotations

import re
from pathlib import Path

from diagrams.run import MISSION_BUILDERS
from diagrams.scenario import Scenario, ScenarioError, load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def nominal_scenarios(folder: Path = SCENARIOS) -> dict[str, tuple[Path, Scenario]]:
    """Mission -> its nominal scenario: the file named ``exN.yaml`` if there is one, else the
    first file of that mission in name order. Missions without a registered diagram are skipped,
    so that missions appear here as soon as they land."""
    found: dict[str, list[tuple[Path, Scenario]]] = {}
    for path in sorted(folder.glob("*.yaml")):
        try:
            scenario = load_scenario(path)
        except ScenarioError:
            continue
        if scenario.mission in MISSION_BUILDERS:
            found.setdefault(scenario.mission, []).append((path, scenario))
    out = {}
    for mission, files in found.items():
        exact = [f for f in files if re.fullmatch(r"ex\d+", f[0].stem)]
        out[mission] = (exact or files)[0]
    return out


def dynamic_scenarios(folder: Path = SCENARIOS) -> dict[str, tuple[Path, Scenario]]:
    """``<mission>_dynamic`` -> the scenario ``exN_dynamic.yaml`` of that mission on the dynamic cell
    (``cell.plant.mode: dynamic``), for every such file of a registered mission."""
    out = {}
    for path in sorted(folder.glob("ex*_dynamic.yaml")):
        try:
            scenario = load_scenario(path)
        except ScenarioError:
            continue
        if scenario.mission in MISSION_BUILDERS and scenario.cell.plant.mode == "dynamic":
            out[f"{scenario.mission}_dynamic"] = (path, scenario)
    return out
