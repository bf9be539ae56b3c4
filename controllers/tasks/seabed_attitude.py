"""Landing parallel to the seabed: the hull's z axis to the normal of the plane the range beams see."""

from __future__ import annotations

import numpy as np

from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue
from controllers.tasks.hull_clearance import HullClearanceEstimate


def seabed_normal_W(slope: tuple[float, float]) -> np.ndarray:
    """Upward unit normal of the plane ``z = a + b x + c y`` of slopes ``(b, c)``."""
    n = np.array([-slope[0], -slope[1], 1.0])
    return n / np.linalg.norm(n)


class SeabedAttitudeTask(Task):
    """The vehicle's z axis to the seabed's normal ``n`` (equality, 2 rows: world x and y).

    ``n`` comes from the plane fitted to the range beams' hits (:class:`HullClearanceEstimate`), so the
    skids touch down together instead of one corner first. With ``e = z_V x n`` (its norm the sine
    of the tilt from the seabed), ``omega = k e`` turns ``z_V`` towards ``n`` (``d z_V/dt = omega x
    z_V``); the rows ask the world x and y components of the vehicle's angular velocity to be
    ``k e_x, k e_y`` [rad/s], each saturated at ``max_rate``: ``J = [e_x; e_y]^T J_WV[omega]``. The yaw
    stays free (the alignment's). Without a plane (fewer than three fresh beams) the reference is 0:
    the attitude is held.
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self, name: str, frame: str, clearance: HullClearanceEstimate, gain_1_s: float, max_rate_rad_s: float
    ):
        super().__init__(name, 2, ("wx", "wy"))
        self.frame = frame
        self.clearance = clearance
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self._ones = np.ones(2)

    def normal_W(self, s: Snapshot) -> np.ndarray | None:
        c = self.clearance.predict(s)
        return None if c is None else seabed_normal_W(c.slope)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        J = np.array(f.J_WF[:2])
        n = self.normal_W(s)
        if n is None:
            return TaskValue(J, np.zeros(2), self._ones)
        e = np.cross(f.X_WF[:3, 2], n)[:2]
        return TaskValue(J, np.clip(self.gain * e, -self.max_rate, self.max_rate), self._ones)
