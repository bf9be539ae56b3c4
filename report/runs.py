"""The report's list of runs: each run's goal status against what its scenario expects (``expect:``)."""

from __future__ import annotations

from diagrams.expect import expectation
from report.results import Run
from report.tables import Table

MISSION_NUMBERS = {"uvms": "1", "bimanual": "2", "cooperative": "3"}


def _distance(goal: dict | None) -> str:
    if goal is None:
        return "n/a"
    d = goal["final_distance_m"]
    return f"{1e3 * d:.3g} mm" if d < 1.0 else f"{d:.3g} m"


def section(runs: dict[str, Run]) -> dict:
    """The context of ``runs.html.j2``: one row per run, and the runs that missed their expectation."""
    rows, missed = [], []
    for name, run in runs.items():
        goal = run.summary.get("goal")
        e = expectation(run.summary["scenario"].get("expect") or {}, goal)
        if e["met"] is False:
            missed.append(name)
        status = "n/a" if goal is None else ("reached" if goal["reached"] else "not reached")
        expected = e["goal"].replace("_", " ") if e["goal"] else "either"
        rows.append(
            (
                name,
                MISSION_NUMBERS.get(run.mission, run.mission),
                status,
                _distance(goal),
                expected,
                e["because"] or "",
                {None: "", True: "yes", False: "NO"}[e["met"]],
            )
        )
    table = Table(
        ("run", "mission", "goal", "final distance", "expected", "because", "met"),
        tuple(rows),
        "Every run in the results folder: whether it reached its goal, how far from it it ended (mission 1: "
        "the tool from the nodule, or the vehicle from the waypoint; missions 2 and 3: the object from its "
        "goal), and what its scenario expects (expect: in the scenario file). Runs that demonstrate a "
        "failure on purpose say so; a run that misses its expectation exits 1.",
        "tab-runs",
    )
    return {"available": bool(rows), "table": table, "missed": missed}
