"""Mission 1's section (UVMS, Q1-Q6): its figures and the numbers its text quotes."""

from __future__ import annotations

from report.figures import FigureBook
from report.results import Run

NOMINAL = "ex1"

SCREENSHOTS = [NOMINAL]
"""Runs whose scene is rendered at the key instants."""


def section(runs: dict[str, Run], book: FigureBook, links) -> dict:
    nominal = runs.get(NOMINAL)
    return {"available": nominal is not None, "expected": [NOMINAL], "missing": [] if nominal else [NOMINAL]}
