"""Bell-shaped activation functions of the iCAT method (smooth steps between 0 and 1)."""

from __future__ import annotations

import math

import numpy as np

from controllers.jit import jit


def _unit(x, xmin, xmax, check: bool) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if check and np.any(np.asarray(xmax) <= np.asarray(xmin)):
        raise ValueError(f"bell needs xmax > xmin, got xmin={xmin}, xmax={xmax}")
    return np.minimum(np.maximum((x - xmin) / (np.asarray(xmax, dtype=float) - xmin), 0.0), 1.0)


def increasing_bell(x, xmin, xmax, check: bool = True) -> np.ndarray:
    """0 for ``x <= xmin``, 1 for ``x >= xmax``, ``(1 - cos(pi s)) / 2`` between (vectorised).

    ``check=False`` skips the ``xmax > xmin`` validation, for callers that validated their
    bounds once (the tasks, in their constructors) and call this every control step.
    """
    return 0.5 * (1.0 - np.cos(np.pi * _unit(x, xmin, xmax, check)))


def decreasing_bell(x, xmin, xmax, check: bool = True) -> np.ndarray:
    """1 for ``x <= xmin``, 0 for ``x >= xmax``, ``(1 + cos(pi s)) / 2`` between (vectorised)."""
    return 0.5 * (1.0 + np.cos(np.pi * _unit(x, xmin, xmax, check)))


@jit
def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``, as Python's ``min(max(x, lo), hi)``: a NaN stays NaN."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@jit
def increasing_bell_scalar(x: float, xmin: float, xmax: float) -> float:
    """:func:`increasing_bell` of one value (bounds not checked), compiled, so that compiled task
    evaluations call it too (NaN stays NaN)."""
    u = clamp((x - xmin) / (xmax - xmin), 0.0, 1.0)
    return 0.5 * (1.0 - math.cos(math.pi * u))


@jit
def decreasing_bell_scalar(x: float, xmin: float, xmax: float) -> float:
    """:func:`decreasing_bell` of one value (bounds not checked), compiled (NaN stays NaN)."""
    u = clamp((x - xmin) / (xmax - xmin), 0.0, 1.0)
    return 0.5 * (1.0 + math.cos(math.pi * u))
