"""The report's appendix: the scenario defaults once per mission, then per run only the parameters
that differ from them (the body of the report quotes the ones it discusses)."""

from __future__ import annotations

from report.results import Run
from report.tables import Table, _fmt, flatten, unit_of

COMMON = ("dt_s", "duration_s", "hold_s", "transition_time_s", "seed", "solver")
"""Top-level fields every mission uses."""
SECTIONS = {"uvms": ("uvms",), "bimanual": ("cell", "bimanual"), "cooperative": ("cell", "cooperative")}
"""The scenario sections each mission reads (the others are never used by its runs)."""
TITLES = {
    "uvms": "mission 1 (UVMS)",
    "bimanual": "mission 2 (bimanual)",
    "cooperative": "mission 3 (cooperative)",
}


def _fields(scenario, mission: str) -> list[tuple[str, object]]:
    """(dotted path, value) of every field the mission reads, top-level ones first."""
    flat = dict(flatten(scenario))
    keep = COMMON + SECTIONS[mission]
    return [(p, v) for p, v in flat.items() if p.split(".")[0] in keep]


def defaults_table(mission: str) -> Table:
    from diagrams.scenario import Scenario

    rows = tuple((p, _fmt(v), unit_of(p.rsplit(".", 1)[-1])) for p, v in _fields(Scenario(), mission))
    return Table(
        ("parameter", "default", "unit"),
        rows,
        f"Scenario defaults of {TITLES[mission]}: every run below lists only what it changes.",
        f"tab-defaults-{mission}",
    )


def differences(run: Run) -> list[tuple[str, object, object]]:
    """(parameter, value in the run, default) for every field the run's mission reads whose value
    differs from the scenario default."""
    from diagrams.scenario import Scenario

    defaults = dict(_fields(Scenario(), run.mission))
    return [(p, v, defaults[p]) for p, v in _fields(run.scenario, run.mission) if v != defaults[p]]


def differences_table(run: Run) -> Table:
    rows = tuple((p, _fmt(v), _fmt(d), unit_of(p.rsplit(".", 1)[-1])) for p, v, d in differences(run))
    return Table(
        ("parameter", "value", "default", "unit"),
        rows,
        f"{run.name}: the parameters that differ from the defaults of {TITLES[run.mission]}.",
        f"tab-{run.name}-parameters",
    )


def section(runs: dict[str, Run]) -> dict:
    missions = [m for m in SECTIONS if any(r.mission == m for r in runs.values())]
    return {
        "defaults": [defaults_table(m) for m in missions],
        "runs": [differences_table(runs[n]) for n in sorted(runs) if runs[n].mission in SECTIONS],
    }
