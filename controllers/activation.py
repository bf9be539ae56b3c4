"""Bell-shaped activation functions of the iCAT method (smooth steps between 0 and 1)."""

from __future__ import annotations

import numpy as np


def _unit(x, xmin, xmax) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    xmin = np.asarray(xmin, dtype=float)
    xmax = np.asarray(xmax, dtype=float)
    if np.any(xmax <= xmin):
        raise ValueError(f"bell needs xmax > xmin, got xmin={xmin}, xmax={xmax}")
    return np.clip((x - xmin) / (xmax - xmin), 0.0, 1.0)


def increasing_bell(x, xmin, xmax) -> np.ndarray:
    """0 for ``x <= xmin``, 1 for ``x >= xmax``, ``(1 - cos(pi s)) / 2`` between (vectorised)."""
    return 0.5 * (1.0 - np.cos(np.pi * _unit(x, xmin, xmax)))


def decreasing_bell(x, xmin, xmax) -> np.ndarray:
    """1 for ``x <= xmin``, 0 for ``x >= xmax``, ``(1 + cos(pi s)) / 2`` between (vectorised)."""
    return 0.5 * (1.0 + np.cos(np.pi * _unit(x, xmin, xmax)))
