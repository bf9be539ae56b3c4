"""Velocity limits on a command: uniform scaling that keeps the command's direction."""

from __future__ import annotations

import numpy as np


def scale_to_limits(ydot: np.ndarray, ydot_max: np.ndarray) -> tuple[np.ndarray, float]:
    """Scale ``ydot`` by ``1 / max_i(|ydot_i| / ydot_max_i)`` when that exceeds 1.

    Returns the scaled command and the factor applied (1.0 when within limits). A uniform
    scale keeps every task's achieved direction and the priorities' null-space structure.
    """
    ratio = float((np.abs(ydot) / ydot_max).max()) if ydot.size else 0.0
    if ratio > 1.0:
        return ydot / ratio, 1.0 / ratio
    return ydot, 1.0
