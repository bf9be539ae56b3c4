"""Tasks on a frame's origin and one of its axes: position (chosen world axes) and axis direction."""

from __future__ import annotations

import numpy as np

from controllers.jit import jit
from controllers.se3 import cross3, saturate
from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue

_AXIS_NAMES = ("x", "y", "z")


class FramePositionTask(Task):
    """Move the origin of frame F to ``p_WG`` [m] along the chosen world axes (equality).

    ``axes``: world axes controlled (``(0, 1, 2)``: x, y, z; ``(0, 1)``: the horizontal position
    hold). ``J``: those linear rows of ``J_WF``. Reference [m/s]: ``gain (p_WG - p_WF)`` on
    those axes, saturated in norm at ``max_speed_m_s``, minus, when ``drift_value`` names a
    snapshot value, that estimated drift of the frame [m/s, world] (the command adds to it).
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        p_WG,
        gain_1_s: float = 1.0,
        max_speed_m_s: float = 0.2,
        axes=(0, 1, 2),
        drift_value: str | None = None,
    ):
        self.axes = np.asarray(axes, dtype=int)
        if (
            self.axes.size == 0
            or len(set(self.axes.tolist())) != self.axes.size
            or not set(self.axes.tolist()) <= {0, 1, 2}
        ):
            raise ValueError(f"task {name!r}: axes must be distinct world axes among 0, 1, 2, got {axes}")
        super().__init__(name, self.axes.size, tuple(_AXIS_NAMES[i] for i in self.axes))
        self.frame = frame
        self.p_WG = np.array(p_WG, dtype=float).reshape(3)
        if gain_1_s <= 0.0 or max_speed_m_s <= 0.0:
            raise ValueError(f"task {name!r}: gain_1_s and max_speed_m_s must be > 0")
        self.gain = float(gain_1_s)
        self.max_speed = float(max_speed_m_s)
        self.drift_value = drift_value
        self._rows = 3 + self.axes
        self._ones = np.ones(self.axes.size)

    def error_m(self, s: Snapshot) -> np.ndarray:
        """``p_WG - p_WF`` on the controlled axes [m]."""
        return (self.p_WG - s.frame(self.frame).p_WF)[self.axes]

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        drift = _NO_DRIFT if self.drift_value is None else np.asarray(s.value(self.drift_value), dtype=float)
        return TaskValue(*_position(f.X_WF, f.J_WF, self.p_WG, self.axes, self.gain, self.max_speed, drift))


_NO_DRIFT = np.zeros(0)


@jit
def _position(X_WF, J_WF, p_WG, axes, gain, max_speed, drift):  # pragma: no cover - compiled
    """:class:`FramePositionTask`'s rows ``J`` and reference (``drift`` empty: none), compiled."""
    m, n = axes.shape[0], J_WF.shape[1]
    J = np.empty((m, n))
    x = np.empty(m)
    for i in range(m):
        k = axes[i]
        x[i] = gain * (p_WG[k] - X_WF[k, 3])
        for j in range(n):
            J[i, j] = J_WF[3 + k, j]
    norm = np.sqrt(np.sum(x * x))
    if norm > max_speed > 0.0:  # saturate: the norm scaled down, direction kept
        x = x * (max_speed / norm)
    if drift.shape[0] > 0:
        for i in range(m):
            x[i] -= drift[axes[i]]
    return J, x, np.ones(m)


def axis_angle_rad(a_W: np.ndarray, b_W: np.ndarray) -> float:
    """Angle between two unit vectors [rad], accurate near 0 and pi."""
    return float(np.arctan2(np.linalg.norm(cross3(a_W, b_W)), float(a_W @ b_W)))


class FrameAxisTask(Task):
    """Point axis ``axis`` (0, 1, 2: x, y, z) of frame F along the world direction ``d_W`` (equality).

    Only the two rotations that move the axis are constrained: the rows are the other two axes
    of F, ``J = [u_1^T; u_2^T] J_WF[omega]`` (``u_i``: F's other axes in W), so the rotation
    about the axis itself stays free. With ``theta`` the angle between the axis ``a`` and
    ``d_W`` and ``n = a x d_W / |a x d_W|``, the angular velocity ``gain theta n`` (saturated at
    ``max_rate_rad_s``) turns ``a`` toward ``d_W``; the reference is its components
    ``[u_1 . omega; u_2 . omega]`` [rad/s] (``n`` is orthogonal to ``a``, so nothing is lost).
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        axis: int,
        d_W,
        gain_1_s: float = 1.0,
        max_rate_rad_s: float = 0.5,
    ):
        if axis not in (0, 1, 2):
            raise ValueError(f"task {name!r}: axis must be 0, 1 or 2, got {axis}")
        self.axis = int(axis)
        self.others = tuple(i for i in range(3) if i != axis)
        super().__init__(name, 2, tuple(f"w{_AXIS_NAMES[i]}_F" for i in self.others))
        d = np.array(d_W, dtype=float).reshape(3)
        norm = float(np.linalg.norm(d))
        if not norm > 0.0:
            raise ValueError(f"task {name!r}: the goal direction d_W must be non-zero")
        self.frame = frame
        self.d_W = d / norm
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self._ones = np.ones(2)

    def angle_rad(self, s: Snapshot) -> float:
        """Angle between the frame's axis and the goal direction [rad]."""
        return axis_angle_rad(s.frame(self.frame).R_WF[:, self.axis], self.d_W)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        R = f.R_WF
        a = R[:, self.axis]
        U = R[:, self.others]  # 3 x 2
        c = cross3(a, self.d_W)
        sin_theta = float(np.linalg.norm(c))
        theta = float(np.arctan2(sin_theta, float(a @ self.d_W)))
        if sin_theta > 1e-12:
            n = c / sin_theta
        elif theta > 1.0:  # antiparallel: any axis orthogonal to a turns it; take F's first other axis
            n = U[:, 0]
        else:
            n = np.zeros(3)
        omega = saturate(self.gain * theta * n, self.max_rate)
        return TaskValue(U.T @ f.J_WF[:3], U.T @ omega, self._ones)
