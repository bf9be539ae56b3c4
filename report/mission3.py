"""Mission 3's section (cooperative manipulation, Q1-Q2): its figures and the numbers its text quotes."""

from __future__ import annotations

from report.figures import FigureBook
from report.results import Run

NOMINAL, STRESS, LOSSY = "ex3", "ex3_stress", "ex3_lossy"

SCREENSHOTS = [NOMINAL, STRESS]
"""Runs whose scene is rendered at the key instants."""


def section(runs: dict[str, Run], book: FigureBook, links) -> dict:
    nominal = runs.get(NOMINAL)
    expected = [NOMINAL, STRESS, LOSSY]
    return {
        "available": nominal is not None,
        "expected": expected,
        "missing": [n for n in expected if n not in runs],
    }
