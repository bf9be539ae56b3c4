"""Hierarchy tables of the missions, generated from the controllers (never typed by hand)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from diagrams.run import build
from diagrams.scenario import load_scenario

MARKER = re.compile(
    r"<!-- hierarchy:(?P<name>[\w-]+) -->\n(?P<table>(?:(?!<!-- hierarchy:).)*?)\n?<!-- /hierarchy -->", re.S
)
"""A marked table; an empty block (no line between the markers) never reaches into the next one."""


def scenario_table(scenario_path: str | Path, controller: str = "tpik") -> str:
    """The Markdown hierarchy table of the controller ``controller`` built for a scenario."""
    scenario = load_scenario(scenario_path)
    scenario.recording.meshcat_recording = False
    return build(scenario).hierarchies[controller].table_markdown()


def readme_tables(readme: str | Path) -> dict[str, str]:
    """The tables between ``<!-- hierarchy:NAME -->`` and ``<!-- /hierarchy -->`` in a file."""
    return {m["name"]: m["table"].strip() for m in MARKER.finditer(Path(readme).read_text())}


def marker_source(name: str) -> tuple[str, str]:
    """A marker names a scenario (its one controller, ``tpik``) or ``<scenario>-<controller>``
    for a mission with several (mission 3: ``ex3-left``, ``ex3-right``)."""
    scenario, _, controller = name.rpartition("-")
    return (scenario, controller) if scenario else (name, "tpik")


def update_readme(readme: str | Path, scenarios_dir: str | Path = "scenarios") -> None:
    """Rewrite each marked table of a Markdown file (docs/missions.md) from its scenario's controller."""
    path = Path(readme)
    text = path.read_text()

    def fill(m: re.Match) -> str:
        scenario, controller = marker_source(m["name"])
        table = scenario_table(Path(scenarios_dir) / f"{scenario}.yaml", controller)
        return f"<!-- hierarchy:{m['name']} -->\n{table}\n<!-- /hierarchy -->"

    path.write_text(MARKER.sub(fill, text))


if __name__ == "__main__":
    update_readme("docs/missions.md")


# --- tables of the report (HTML), from the controller objects and the scenario as loaded ----------

UNIT_SUFFIXES = (
    ("_rad_s", "rad/s"),
    ("_m_s", "m/s"),
    ("_1_s", "1/s"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_hz", "Hz"),
    ("_m", "m"),
    ("_s", "s"),
)
"""Field-name suffix -> unit (the scenario's naming convention)."""


def unit_of(name: str) -> str:
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return ""


@dataclass(frozen=True)
class Table:
    """A table ready for the template: header cells, rows of cells, a caption."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    key: str = ""


def hierarchy_table(hierarchy, caption: str = "", key: str = "") -> Table:
    """The lab's table (task, type E/I, priority in each action), in unified order, from the
    hierarchy object the controller runs."""
    actions = list(hierarchy.actions)
    rows = tuple(
        (row.task, row.type, *("" if row.priorities[a] is None else str(row.priorities[a]) for a in actions))
        for row in hierarchy.table()
    )
    return Table(("task", "type", *actions), rows, caption, key)


def _fmt(x) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def flatten(obj, prefix: str = "") -> list[tuple[str, object]]:
    """Dotted paths and values of a (nested) dataclass, in declaration order."""
    import dataclasses

    out = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out.extend(flatten(value, path + "."))
        else:
            out.append((path, value))
    return out


def parameter_table(
    config, prefix: str, caption: str = "", key: str = "", skip: tuple[str, ...] = ()
) -> Table:
    """Every field of a scenario section as loaded: parameter, value, unit (from the name)."""
    rows = tuple(
        (f"{prefix}{path}", _fmt(value), unit_of(path.rsplit(".", 1)[-1]))
        for path, value in flatten(config)
        if not any(path.startswith(s) for s in skip)
    )
    return Table(("parameter", "value", "unit"), rows, caption, key)


TASK_ATTRIBUTES = (
    ("gain", "gain [1/s]"),
    ("h_min", "threshold [m]"),
    ("buffer", "buffer"),
    ("aim_beyond", "aim beyond the buffer"),
    ("max_rate", "saturation [rad/s]"),
    ("max_speed", "saturation [m/s]"),
    ("max_linear", "saturation [m/s]"),
    ("max_angular", "saturation [rad/s]"),
)


def task_table(hierarchy, caption: str = "", key: str = "") -> Table:
    """Each task object's class, kind, dimension and numbers (gains, thresholds, buffers, saturations)."""
    rows = []
    for level in hierarchy.levels:
        for task in level:
            numbers = []
            for attr, label in TASK_ATTRIBUTES:
                if hasattr(task, attr):
                    value = getattr(task, attr)
                    if attr in ("buffer", "aim_beyond"):
                        unit = "m" if hasattr(task, "h_min") else "rad"
                        label = f"{label} [{unit}]"
                    numbers.append(f"{label} {_fmt(float(value))}")
            rows.append((task.name, type(task).__name__, task.kind.value, str(task.dim), "; ".join(numbers)))
    return Table(("task", "class", "kind", "rows", "numbers"), tuple(rows), caption, key)


def switch_table(plan, caption: str = "", key: str = "") -> Table:
    """The plan's switches: from, to, condition (the thresholds are in the parameter table)."""
    rows = tuple((sw.source, sw.target, sw.description) for sw in plan.switches)
    return Table(("from", "to", "condition"), rows, caption, key)


def two_solve_hierarchy_table(hierarchy, constraint: str, caption: str = "", key: str = "") -> Table:
    """The hierarchy table of an agent that solves twice per step in the actions holding
    ``constraint`` (mission 3's cooperative twist): one column for the non-cooperative solve
    (``constraint`` off, the priorities of the other tasks ranked without it) and one for the
    cooperative solve (``constraint`` on top); other actions one column as in ``hierarchy_table``."""
    columns: list[tuple[str, frozenset]] = []
    for name, action in hierarchy.actions.items():
        members = frozenset(action.tasks)
        if constraint in members:
            columns.append((f"{name}: non-coop. solve", members - {constraint}))
            columns.append((f"{name}: coop. solve", members))
        else:
            columns.append((name, members))
    ranks = []
    for _, members in columns:
        rank, r = 0, {}
        for level in hierarchy.levels:
            names = [t.name for t in level if t.name in members]
            if names:
                rank += 1
                r.update(dict.fromkeys(names, rank))
        ranks.append(r)
    rows = tuple(
        (t.name, t.kind.letter, *(str(r[t.name]) if t.name in r else "" for r in ranks))
        for level in hierarchy.levels
        for t in level
    )
    return Table(("task", "type", *(c for c, _ in columns)), rows, caption, key)
