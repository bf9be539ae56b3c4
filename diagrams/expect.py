"""What a scenario expects of its run (``expect:``) and whether the run met it."""

from __future__ import annotations

GOAL_EXPECTATIONS = ("", "reached", "not_reached")
"""``expect.goal``: the run reaches its goal, does not (a demonstration of a failure), or either ("")."""


def expectation(expect: dict, goal: dict | None) -> dict:
    """``{goal, because, met}`` for a run's ``expect`` section (as in ``summary.json``'s scenario) and
    its ``goal`` report: ``met`` is None when the scenario expects nothing, else whether the run's
    goal status is the expected one (a run without a goal report meets no expectation)."""
    wanted = expect.get("goal", "")
    met = None
    if wanted:
        met = goal is not None and bool(goal["reached"]) == (wanted == "reached")
    return {"goal": wanted, "because": expect.get("because", ""), "met": met}


def expectation_text(e: dict) -> str:
    """``expected: not reached, the workspace task is off (Q6)`` (empty when nothing is expected),
    with ``NOT MET`` in front when the run missed it."""
    if not e["goal"]:
        return ""
    text = f"expected: {e['goal'].replace('_', ' ')}"
    if e["because"]:
        text += f", {e['because']}"
    return text if e["met"] else f"NOT MET, {text}"
