"""The report's summary: one row per run (what it shows, its outcome, its key numbers) and per mission
the conclusions its runs support, computed from the results alone so a test can call it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from report.results import Run

MISSIONS = (
    ("uvms", "Mission 1 (UVMS)"),
    ("bimanual", "Mission 2 (bimanual)"),
    ("cooperative", "Mission 3 (cooperative)"),
)
ACTIVE_AT = 0.5
"""A safety task "activated" in a run when some row of its total activation reached this [-]."""
DRIFT = {
    "bimanual": (("rigid_grasp", "max_drift_m"),),
    "cooperative": (("relative_pose_drift", "cooperate_max_m"), ("relative_pose_drift", "max_m")),
}
"""Where each mission's summary keeps the drift of the grasp [m] (first key found wins)."""


@dataclass(frozen=True)
class SummaryRow:
    """One run as the summary table prints it (``None``: the run did not produce that number)."""

    mission: str
    scenario: str
    demonstrates: str
    outcome: str
    expected: str | None
    met_expectation: bool
    final_error_m: float | None
    final_error_rad: float | None
    drift_m: float | None
    safety: tuple[tuple[str, float], ...]
    """Safety (inequality) tasks whose activation reached ``ACTIVE_AT``: (name, largest activation)."""
    real_time_factor: float | None


def _dig(d: dict, keys: tuple[str, ...]):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def safety_activations(run: Run) -> dict[str, float]:
    """Largest total activation of each inequality task of the run over the whole log [-], by the
    name the report uses (``agent/task`` where a mission has one controller per agent)."""
    out: dict[str, float] = {}
    for controller, rows in run.summary.get("hierarchy", {}).items():
        for row in rows:
            if row.get("type") != "I":
                continue
            name = row["task"] if controller == "tpik" else f"{controller}/{row['task']}"
            a = run.log.get(f"A/{name}")
            if a is None or not np.size(a):
                continue
            finite = np.asarray(a, dtype=float)[np.isfinite(a)]
            out[name] = float(finite.max()) if finite.size else 0.0
    return out


def expectation(run: Run) -> tuple[str | None, bool]:
    """The scenario's stated expectation as the summary prints it (``goal not reached: because``;
    ``None`` when the scenario states none) and whether the run met it (``diagrams.expect``, the
    rule the CLI's exit status follows: no expectation is always met)."""
    from diagrams.expect import SAFETY_ACTIVE_AT, safety_peaks
    from diagrams.expect import expectation as expect_of

    expect = run.summary["scenario"].get("expect") or {}
    e = expect_of(expect, run.metrics.get("goal"), safety_peaks(run.metrics))
    if not e["goal"] and not e["safety_active"]:
        return None, True
    parts = []
    if e["goal"]:
        parts.append(f"goal {e['goal'].replace('_', ' ')}" + (f": {e['because']}" if e["because"] else ""))
    if e["safety_active"]:
        parts.append(f"{', '.join(e['safety_active'])} at >= {SAFETY_ACTIVE_AT}")
    return "; ".join(parts), bool(e["met"])


def summary_row(run: Run) -> SummaryRow:
    goal = run.metrics.get("goal", {})
    drift = next(
        (v for keys in DRIFT.get(run.mission, ()) if (v := _dig(run.metrics, keys)) is not None), None
    )
    expected, met = expectation(run)
    activated = sorted(
        ((n, a) for n, a in safety_activations(run).items() if a >= ACTIVE_AT), key=lambda x: -x[1]
    )
    return SummaryRow(
        mission=run.mission,
        scenario=run.name,
        demonstrates=run.summary["scenario"].get("description", ""),
        outcome=goal.get("status", "no goal"),
        expected=expected,
        met_expectation=met,
        final_error_m=goal.get("final_distance_m"),
        final_error_rad=goal.get("final_distance_rad"),
        drift_m=drift,
        safety=tuple(activated),
        real_time_factor=run.summary.get("run", {}).get("real_time_factor"),
    )


GROUPS = {"ex1_q4_": "Q4's landing grid: 4 variants x 3 alignment gains x 3 headings (the Q4 table)"}
"""Runs the summary counts in one row (name prefix -> what they demonstrate together)."""


def group_row(prefix: str, demonstrates: str, rows: list[SummaryRow]) -> SummaryRow:
    """One row for a family of runs: how many reached their goal and met their expectation, the
    largest final error of those that reached it, every safety task that acted (largest value)."""
    reached = [r for r in rows if r.outcome == "goal reached"]
    unmet = [r.scenario for r in rows if not r.met_expectation]
    stated = sum(r.expected is not None for r in rows)
    safety: dict[str, float] = {}
    for r in rows:
        for name, a in r.safety:
            safety[name] = max(a, safety.get(name, 0.0))
    errors = [r.final_error_m for r in reached if r.final_error_m is not None]
    rtf = [r.real_time_factor for r in rows if r.real_time_factor is not None]
    return SummaryRow(
        mission=rows[0].mission,
        scenario=f"{prefix}* ({len(rows)} runs)",
        demonstrates=demonstrates,
        outcome=f"{len(reached)} of {len(rows)} reached their goal",
        expected=f"{stated} state an expectation"
        + (f"; not met: {', '.join(unmet)}" if unmet else ", all met"),
        met_expectation=not unmet,
        final_error_m=max(errors) if errors else None,
        final_error_rad=None,
        drift_m=None,
        safety=tuple(sorted(safety.items(), key=lambda x: -x[1])),
        real_time_factor=float(np.median(rtf)) if rtf else None,
    )


def summary_rows(runs: dict[str, Run], grouped: bool = True) -> list[SummaryRow]:
    """Every run, missions in order, scenarios by name within a mission; with ``grouped`` the runs
    of each ``GROUPS`` family in one row (``group_row``)."""
    order = {m: i for i, (m, _) in enumerate(MISSIONS)}
    rows = [summary_row(r) for r in runs.values()]
    if grouped:
        for prefix, demonstrates in GROUPS.items():
            family = [r for r in rows if r.scenario.startswith(prefix)]
            if family:
                rows = [r for r in rows if not r.scenario.startswith(prefix)]
                rows.append(group_row(prefix, demonstrates, sorted(family, key=lambda r: r.scenario)))
    return sorted(rows, key=lambda r: (order.get(r.mission, len(order)), r.scenario))


def conclusions(rows: list[SummaryRow]) -> dict[str, str]:
    """Per mission one paragraph of what its runs show, every number from the rows."""
    out = {}
    for mission, title in MISSIONS:
        mine = [r for r in rows if r.mission == mission]
        if not mine:
            continue
        reached = [r for r in mine if r.outcome == "goal reached"]
        unmet = [r for r in mine if not r.met_expectation]
        on_purpose = [r for r in mine if r.expected and r.met_expectation and r.outcome != "goal reached"]
        parts = [f"{len(reached)} of {len(mine)} runs reached their goal"]
        if reached and mission != "uvms":  # mission 1's goals measure different things (tool, vehicle, hull)
            worst = max(reached, key=lambda r: r.final_error_m or 0.0)
            if worst.final_error_m is not None:
                parts.append(
                    f"the largest final error among them is {1e3 * worst.final_error_m:.3g} mm"
                    f" ({worst.scenario})"
                )
        if on_purpose:
            parts.append(
                "not reaching it is the point of "
                + ", ".join(f"{r.scenario} ({r.expected})" for r in on_purpose)
            )
        if unmet:
            parts.append("did not meet their expectation: " + ", ".join(r.scenario for r in unmet))
        drifts = [r.drift_m for r in mine if r.drift_m is not None]
        if drifts:
            parts.append(f"the grasp drifted by at most {1e3 * max(drifts):.3g} mm")
        safety = sorted({n for r in mine for n, _ in r.safety})
        parts.append(
            "safety tasks that reached an activation of 0.5: " + ", ".join(safety)
            if safety
            else "no safety task reached an activation of 0.5 in any run"
        )
        out[mission] = f"{title}: " + "; ".join(parts) + "."
    return out


def section(runs: dict[str, Run]) -> dict:
    rows = summary_rows(runs, grouped=False)
    return {"rows": summary_rows(runs), "conclusions": conclusions(rows), "active_at": ACTIVE_AT}
