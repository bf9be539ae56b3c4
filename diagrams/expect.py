"""What a scenario expects of its run (``expect:``) and whether the run met it."""

from __future__ import annotations

import re

GOAL_EXPECTATIONS = ("", "reached", "not_reached")
"""``expect.goal``: the run reaches its goal, does not (a demonstration of a failure), or either ("")."""

SAFETY_ACTIVE_AT = 0.5
"""``expect.safety_active``: each named safety row reaches at least this activation during the
carry (mission 2) / the cooperation (mission 3)."""

SAFETY_ROW = re.compile(r"(left|right)_(q[1-7]|min_altitude)")
"""A safety row's name in ``expect.safety_active``: ``right_q4`` (the right arm's joint-limit row of
q4), ``left_min_altitude`` (the left tool's minimum altitude)."""

SAFETY_MISSIONS = ("bimanual", "cooperative")
"""The missions whose summary reports the safety rows during their carry / cooperation."""


def safety_row_problem(name: str) -> str | None:
    """Why ``name`` is not a safety row's name in ``expect.safety_active`` (None when it is)."""
    if SAFETY_ROW.fullmatch(name):
        return None
    return f"expected <arm>_q<1-7> or <arm>_min_altitude, <arm> left or right (e.g. right_q4), got {name!r}"


def safety_peaks(metrics: dict) -> dict[str, float] | None:
    """Each safety row's peak activation during the carry (mission 2, ``safety_during_carry``) or the
    cooperation (mission 3, ``safety_during_cooperate``), by its ``expect.safety_active`` name; rows
    that never activate are absent (their peak is 0). None when the metrics report neither."""
    if "safety_during_carry" in metrics:
        rows = [(r["task"].rsplit("_", 1)[-1], r) for r in metrics["safety_during_carry"]]
    elif "safety_during_cooperate" in metrics:
        rows = [(arm, r) for arm, arm_rows in metrics["safety_during_cooperate"].items() for r in arm_rows]
    else:
        return None
    peaks = {}
    for arm, r in rows:
        if r["task"].startswith("min_altitude"):
            name = f"{arm}_min_altitude"
        else:
            name = f"{arm}_{r['row'].removeprefix(f'{arm}_')}"
        peaks[name] = max(peaks.get(name, 0.0), float(r["max_activation"]))
    return peaks


def expectation(expect: dict, goal: dict | None, peaks: dict[str, float] | None = None) -> dict:
    """``{goal, because, safety_active, safety_short, met}`` for a run's ``expect`` section (as in
    ``summary.json``'s scenario), its ``goal`` report and its safety rows' ``peaks``
    (:func:`safety_peaks`). ``met`` is None when the scenario expects nothing, else whether the
    run's goal status is the expected one (a run without a goal report meets no goal expectation)
    and every row of ``safety_active`` peaked at :data:`SAFETY_ACTIVE_AT` or more (a run without
    peaks meets none); ``safety_short`` lists the rows that did not, with their peaks."""
    wanted = expect.get("goal", "")
    rows = list(expect.get("safety_active") or [])
    met = None
    if wanted:
        met = goal is not None and bool(goal["reached"]) == (wanted == "reached")
    short = {}
    if rows:
        short = {r: (peaks or {}).get(r, 0.0) for r in rows if (peaks or {}).get(r, 0.0) < SAFETY_ACTIVE_AT}
        met = (met is not False) and peaks is not None and not short
    return {
        "goal": wanted,
        "because": expect.get("because", ""),
        "safety_active": rows,
        "safety_short": short,
        "met": met,
    }


def expectation_text(e: dict) -> str:
    """``expected: not reached, the workspace task is off (Q6)`` (empty when nothing is expected),
    then the safety rows it expects at 0.5 (``right_q4, right_min_altitude at >= 0.5``), with ``NOT
    MET`` in front when the run missed it (and which rows fell short, with their peaks)."""
    rows = e.get("safety_active") or []
    if not e["goal"] and not rows:
        return ""
    parts = []
    if e["goal"]:
        parts.append(e["goal"].replace("_", " ") + (f", {e['because']}" if e["because"] else ""))
    if rows:
        parts.append(f"{', '.join(rows)} at >= {SAFETY_ACTIVE_AT}")
    text = "expected: " + "; ".join(parts)
    if e["met"]:
        return text
    short = e.get("safety_short") or {}
    why = f" ({', '.join(f'{r} peaked at {a:.2f}' for r, a in short.items())})" if short else ""
    return f"NOT MET{why}, {text}"
