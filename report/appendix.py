"""The report's appendix: the scenario defaults once per mission, then per run only the parameters
that differ from them (the body of the report quotes the ones it discusses)."""

from __future__ import annotations

import dataclasses
import functools
import json

from report.results import Run
from report.tables import Table, _fmt, flatten, unit_of

COMMON = ("dt_s", "duration_s", "hold_s", "transition_time_s", "seed", "solver")
"""Top-level fields every mission uses."""
SECTIONS = {"uvms": ("uvms",), "bimanual": ("cell",), "cooperative": ("cell", "cooperative")}
"""The scenario sections each mission reads (the others are never used by its runs)."""
TITLES = {
    "uvms": "mission 1 (UVMS)",
    "bimanual": "mission 2 (bimanual)",
    "cooperative": "mission 3 (cooperative)",
}


FAMILIES = {"ex1_q4_": "Q4's landing grid"}
"""Run-name prefix -> family: one table for all its runs (what they share, then what each varies)."""


def _fields(scenario, mission: str) -> list[tuple[str, object]]:
    """(dotted path, value) of every field the mission reads, top-level ones first."""
    flat = dict(flatten(scenario))
    keep = COMMON + SECTIONS[mission]
    return [(p, v) for p, v in flat.items() if p.split(".")[0] in keep]


def _dict_fields(scenario: dict, mission: str, prefix: str = "") -> list[tuple[str, object]]:
    """``_fields`` of a scenario as ``summary.json`` holds it (nested dicts; lists are values)."""
    out = []
    for k, v in scenario.items():
        if not prefix and k not in COMMON + SECTIONS[mission]:
            continue
        if isinstance(v, dict):
            out.extend(_dict_fields(v, mission, f"{prefix}{k}."))
        else:
            out.append((f"{prefix}{k}", v))
    return out


@functools.cache
def _defaults(mission: str) -> dict[str, object]:
    """The default scenario's fields as ``summary.json`` writes a scenario (so that they compare)."""
    from diagrams.results import _jsonable
    from diagrams.scenario import Scenario

    as_written = json.loads(json.dumps(_jsonable(dataclasses.asdict(Scenario()))))
    return dict(_dict_fields(as_written, mission))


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
    differs from the scenario default (from ``summary.json``: no scenario object rebuilt)."""
    defaults = _defaults(run.mission)
    return [
        (p, v, defaults.get(p))
        for p, v in _dict_fields(run.summary["scenario"], run.mission)
        if v != defaults.get(p)
    ]


def differences_table(run: Run) -> Table:
    rows = tuple((p, _fmt(v), _fmt(d), unit_of(p.rsplit(".", 1)[-1])) for p, v, d in differences(run))
    return Table(
        ("parameter", "value", "default", "unit"),
        rows,
        f"{run.name}: the parameters that differ from the defaults of {TITLES[run.mission]}.",
        f"tab-{run.name}-parameters",
    )


def _with_unit(path: str) -> str:
    unit = unit_of(path.rsplit(".", 1)[-1])
    return f"{path} [{unit}]" if unit else path


def family_tables(prefix: str, title: str, runs: list[Run]) -> list[Table]:
    """A family of runs in two tables: the changes every run makes alike (value, default), then per
    run the parameters whose values vary within the family."""
    diffs = {r.name: {p: (v, d) for p, v, d in differences(r)} for r in runs}
    paths = list(dict.fromkeys(p for d in diffs.values() for p in d))
    shared = [
        p
        for p in paths
        if all(p in d for d in diffs.values()) and len({_fmt(d[p][0]) for d in diffs.values()}) == 1
    ]
    varying = [p for p in paths if p not in shared]
    first = diffs[runs[0].name]
    defaults = _defaults(runs[0].mission)
    key = prefix.rstrip("_")
    return [
        Table(
            ("parameter", "value", "default", "unit"),
            tuple((p, _fmt(first[p][0]), _fmt(first[p][1]), unit_of(p.rsplit(".", 1)[-1])) for p in shared),
            f"{prefix}* ({title}, {len(runs)} runs): the parameters all of them change alike from the "
            f"defaults of {TITLES[runs[0].mission]}.",
            f"tab-{key}-parameters",
        ),
        Table(
            ("run", *(_with_unit(p) for p in varying)),
            tuple(
                (
                    r.name.removeprefix(prefix),
                    *(_fmt(diffs[r.name][p][0] if p in diffs[r.name] else defaults.get(p)) for p in varying),
                )
                for r in runs
            ),
            f"{prefix}*: per run, the parameters that vary within the family.",
            f"tab-{key}-varying",
        ),
    ]


def section(runs: dict[str, Run]) -> dict:
    missions = [m for m in SECTIONS if any(r.mission == m for r in runs.values())]
    tables, done = [], set()
    for n in sorted(runs):
        run = runs[n]
        if run.mission not in SECTIONS or n in done:
            continue
        prefix = next((p for p in FAMILIES if n.startswith(p)), None)
        if prefix is None:
            tables.append(differences_table(run))
            continue
        family = [runs[m] for m in sorted(runs) if m.startswith(prefix) and runs[m].mission == run.mission]
        done.update(r.name for r in family)
        tables.extend(family_tables(prefix, FAMILIES[prefix], family))
    return {"defaults": [defaults_table(m) for m in missions], "runs": tables}
