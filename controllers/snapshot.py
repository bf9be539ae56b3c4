"""The numpy snapshot of a robot's state that every task reads: joint positions, frames, values."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


class FrameState(NamedTuple):
    """A frame F's pose ``X_WF`` (4 x 4) and Jacobian ``J_WF`` (6 x n, rows ``[omega; v]`` in W).

    ``J_WF`` maps the controller's command ``ydot`` (n) to F's spatial velocity ``V_WF``
    ([rad/s; m/s]), whatever the columns mean (joint rates [rad/s], vehicle twist). A named
    tuple: several are built per control step.
    """

    X_WF: np.ndarray
    J_WF: np.ndarray

    @property
    def p_WF(self) -> np.ndarray:
        """Origin of F in W [m]."""
        return self.X_WF[:3, 3]

    @property
    def R_WF(self) -> np.ndarray:
        """Orientation of F in W."""
        return self.X_WF[:3, :3]


@dataclass
class Snapshot:
    """What the tasks may read at one instant.

    ``t``: time [s]; ``q``: joint positions [rad] of the controlled joints, in the order the
    robot documents; ``frames``: named frames (``tool_left``, ``object``, ...); ``values``:
    named measurements and inputs (``altitude_m``, an externally given twist, ...).
    """

    def __deepcopy__(self, memo):
        # Never mutated once built: Drake's copies of abstract values can share it.
        return self

    t: float
    n: int
    q: np.ndarray
    frames: dict[str, FrameState] = field(default_factory=dict)
    values: dict[str, np.ndarray] = field(default_factory=dict)

    def frame(self, name: str) -> FrameState:
        try:
            return self.frames[name]
        except KeyError:
            raise KeyError(f"snapshot has no frame {name!r}; it has {sorted(self.frames)}") from None

    def value(self, name: str) -> np.ndarray:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"snapshot has no value {name!r}; it has {sorted(self.values)}") from None
