"""Vehicle tasks of the UVMS: attitude, heading, alignment to a target, landing, frozen base, workspace.

Every task reads snapshot frames (``X_WF``, ``J_WF`` with rows ``[omega; v]`` in W over the
command ``ydot``) and, for the landing, the altimeter's value. The geometric quantities are
module functions so that the logs compute them exactly as the tasks do.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from controllers.activation import clamp, decreasing_bell_scalar, increasing_bell_scalar
from controllers.jit import jit
from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue
from controllers.tasks.min_altitude import altitude_trust

_VZ = 5  # the linear z row of a [omega; v] Jacobian
_ONE = np.ones(1)


@jit
def wrap_rad(a: float) -> float:
    """An angle wrapped to (-pi, pi] [rad]."""
    # Python's float % (numba's too) is numpy's mod: the result takes the divisor's sign.
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@jit
def _saturate(x: float, limit: float) -> float:
    return clamp(x, -limit, limit)


# The tasks' evaluations below are compiled (controllers.jit): each is a handful of scalar
# operations, which in Python cost several microseconds per task and control step.


@jit
def _yaw_rate_terms(R_WF):  # pragma: no cover - compiled
    """``a`` with ``d yaw / dt = a . omega_W`` for the yaw of F's x axis' horizontal projection
    (``R_WF``: F's rotation, or its 4 x 4 pose: the first column is read).

    With ``x`` F's x axis and ``h`` its horizontal projection, ``d yaw/dt = e_z . (h x xdot) / |h|^2``
    and ``xdot = omega x x``, which gives ``a = e_z - x_z h / |h|^2``.
    """
    x0, x1, x2 = R_WF[0, 0], R_WF[1, 0], R_WF[2, 0]
    h2 = x0 * x0 + x1 * x1
    return -x2 * x0 / h2, -x2 * x1 / h2, 1.0


@jit
def _horizontal_attitude(X_WF, J_WF, max_rad, buffer, gain, max_rate, target):  # pragma: no cover
    """:class:`HorizontalAttitudeTask`'s ``(J, xdot [rad/s], a)``, compiled."""
    zx, zy, zz = X_WF[0, 2], X_WF[1, 2], X_WF[2, 2]
    sin_tilt = math.hypot(zx, zy)  # |z_V x z_W|, with z_V x z_W = (zy, -zx, 0)
    tilt = math.atan2(sin_tilt, zz)
    n = J_WF.shape[1]
    J = np.zeros((1, n))
    if sin_tilt > 1e-12:
        c0, c1 = -zy / sin_tilt, zx / sin_tilt
        for j in range(n):
            J[0, j] = c0 * J_WF[0, j] + c1 * J_WF[1, j]
    a = np.full(1, increasing_bell_scalar(tilt, max_rad - buffer, max_rad))
    return J, np.full(1, _saturate(gain * (target - tilt), max_rate)), a


@jit
def _attitude(X_WF, J_WF, roll_goal, pitch_goal, gain, max_rate):  # pragma: no cover - compiled
    """:class:`AttitudeTask`'s ``(J, xdot [rad/s])``, compiled."""
    roll, pitch = _roll_pitch(X_WF)
    yaw = _yaw(X_WF)
    cy, sy, cp = math.cos(yaw), math.sin(yaw), math.cos(pitch)
    t00, t01, t10, t11 = cy / cp, sy / cp, -sy, cy
    n = J_WF.shape[1]
    J = np.empty((2, n))
    for j in range(n):
        J[0, j] = t00 * J_WF[0, j] + t01 * J_WF[1, j]
        J[1, j] = t10 * J_WF[0, j] + t11 * J_WF[1, j]
    xdot = np.empty(2)
    xdot[0] = _saturate(gain * wrap_rad(roll_goal - roll), max_rate)
    xdot[1] = _saturate(gain * (pitch_goal - pitch), max_rate)
    return J, xdot


@jit
def _alignment(X_WF, J_WF, p_WN, gain, max_rate, min_rate, floor_full, c0, c1):  # pragma: no cover
    """:class:`AlignmentTask`'s ``(J, xdot [rad/s])``, drift ``(c0, c1)`` [m/s] (0: none), compiled."""
    p0, p1 = X_WF[0, 3], X_WF[1, 3]
    d0, d1 = p_WN[0] - p0, p_WN[1] - p1
    dh2 = d0 * d0 + d1 * d1
    n = J_WF.shape[1]
    J = np.zeros((1, n))
    if dh2 < 1e-12:  # straight above the target: no bearing to align to
        return J, np.zeros(1)
    b0, b1 = d1 / dh2, -d0 / dh2  # the bearing row [d_y, -d_x, 0] / |d_h|^2
    r0, r1, r2 = _yaw_rate_terms(X_WF)
    for j in range(n):
        J[0, j] = b0 * J_WF[3, j] + b1 * J_WF[4, j] - (r0 * J_WF[0, j] + r1 * J_WF[1, j] + r2 * J_WF[2, j])
    theta = _misalignment(X_WF, p_WN)
    xdot = _alignment_rate(theta, gain, max_rate, min_rate, floor_full) - (b0 * c0 + b1 * c1)
    return J, np.full(1, xdot)


@jit
def _alignment_rate(theta, gain, max_rate, min_rate, floor_full):  # pragma: no cover - compiled
    """:meth:`AlignmentTask.rate_rad_s` (Python's max and min: a NaN stays NaN)."""
    m = abs(theta)
    rate = gain * m
    if min_rate > 0.0:
        floor = min_rate * increasing_bell_scalar(m, 0.0, floor_full)
        if floor > rate:
            rate = floor
    sign = 1.0 if theta > 0.0 else (-1.0 if theta < 0.0 else 0.0)  # np.sign (0 at 0, and for NaN)
    return -sign * (max_rate if max_rate < rate else rate)


@jit
def _workspace(X_WF, J_WF, p_WN, max_m, buffer, gain, max_speed, target, c0, c1, lever):  # pragma: no cover
    """:class:`WorkspaceTask`'s ``(J, xdot [m/s], a)``; drift ``(c0, c1)`` [m/s] (0: none); compiled."""
    r0, r1 = p_WN[0] - X_WF[0, 3], p_WN[1] - X_WF[1, 3]
    h = math.hypot(r0, r1)
    d = h - lever
    u0, u1 = (r0 / h, r1 / h) if h > 1e-12 else (0.0, 0.0)
    n = J_WF.shape[1]
    J = np.empty((1, n))
    for j in range(n):
        J[0, j] = -(u0 * J_WF[3, j] + u1 * J_WF[4, j])
    a = np.full(1, increasing_bell_scalar(d, max_m - buffer, max_m))
    xdot = _saturate(gain * (target - d), max_speed) + (u0 * c0 + u1 * c1)
    return J, np.full(1, xdot), a


def tilt_rad(R_WV: np.ndarray) -> float:
    """Horizontal-attitude error: the angle between the vehicle's z axis and world z [rad]."""
    z = R_WV[:, 2]
    return float(np.arctan2(np.hypot(z[0], z[1]), z[2]))


def yaw_rad(R_WV: np.ndarray) -> float:
    """Heading: the angle about world z of the vehicle x axis' horizontal projection [rad]
    (equals the yaw of ``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    return _yaw(np.asarray(R_WV, dtype=float))


def roll_pitch_rad(R_WV: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [rad] of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    return _roll_pitch(np.asarray(R_WV, dtype=float))


@jit
def _yaw(R_WV):  # pragma: no cover - compiled
    """:func:`yaw_rad` (``R_WV`` or the 4 x 4 pose), compiled (the attitude task calls it)."""
    return math.atan2(R_WV[1, 0], R_WV[0, 0])


@jit
def _roll_pitch(R_WV):  # pragma: no cover - compiled
    """:func:`roll_pitch_rad` (``R_WV`` or the 4 x 4 pose), compiled (the attitude task calls it)."""
    r20, r21, r22 = R_WV[2, 0], R_WV[2, 1], R_WV[2, 2]
    return math.atan2(r21, r22), math.atan2(-r20, math.hypot(r21, r22))


def misalignment_rad(X_WV: np.ndarray, p_WN: np.ndarray) -> float:
    """Signed angle about world z from the vehicle x axis' horizontal projection to the horizontal
    projection of the vehicle-to-target vector ``p_WN - p_WV`` [rad], in (-pi, pi]."""
    return _misalignment(np.asarray(X_WV, dtype=float), np.asarray(p_WN, dtype=float))


@jit
def _misalignment(X_WV, p_WN):  # pragma: no cover - compiled
    """:func:`misalignment_rad`, compiled (the alignment task calls it)."""
    d0, d1 = p_WN[0] - X_WV[0, 3], p_WN[1] - X_WV[1, 3]
    x0, x1 = X_WV[0, 0], X_WV[1, 0]
    return math.atan2(x0 * d1 - x1 * d0, x0 * d0 + x1 * d1)


def horizontal_distance_m(p_WA: np.ndarray, p_WB: np.ndarray) -> float:
    """Distance between two points projected on the horizontal plane [m]."""
    return math.hypot(float(p_WB[0]) - float(p_WA[0]), float(p_WB[1]) - float(p_WA[1]))


class HorizontalAttitudeTask(Task):
    """Keep the vehicle's tilt (angle between z_V and world z, ``tilt_rad``) below ``max_rad``
    (inequality, 1 row).

    ``d tilt/dt = -n . omega_W`` with ``n = z_V x z_W / |z_V x z_W|``, so ``J = -n^T J_WV[omega]``
    (a zero row when upright, where the activation is 0). Activation: increasing bell over
    ``[max - buffer, max]``. Reference [rad/s]: ``gain ((max - buffer - beyond) - tilt)``,
    saturated at ``max_rate``: it aims ``beyond_rad`` past the buffer's safe edge.
    """

    kind = TaskKind.INEQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        max_rad: float,
        buffer_rad: float,
        gain_1_s: float = 1.0,
        max_rate_rad_s: float = 0.2,
        beyond_rad: float = 0.0,
    ):
        super().__init__(name, 1, ("tilt",))
        if not 0.0 < buffer_rad <= max_rad:
            raise ValueError(f"task {name!r}: need 0 < buffer_rad <= max_rad, got {buffer_rad}, {max_rad}")
        if beyond_rad < 0.0:
            raise ValueError(f"task {name!r}: beyond_rad must be >= 0, got {beyond_rad}")
        self.frame = frame
        self.max = float(max_rad)
        self.buffer = float(buffer_rad)
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self.target = self.max - self.buffer - float(beyond_rad)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        return TaskValue(
            *_horizontal_attitude(
                f.X_WF, f.J_WF, self.max, self.buffer, self.gain, self.max_rate, self.target
            )
        )


class HeadingTask(Task):
    """Vehicle heading (``yaw_rad``) to ``yaw_goal_rad`` (equality, 1 row).

    ``J = a^T J_WV[omega]`` with ``a`` from :func:`_yaw_rate_terms`; reference [rad/s]:
    ``gain wrap(yaw_goal - yaw)``, saturated at ``max_rate``.
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self, name: str, frame: str, yaw_goal_rad: float, gain_1_s: float = 0.5, max_rate_rad_s: float = 0.3
    ):
        super().__init__(name, 1, ("yaw",))
        self.frame = frame
        self.yaw_goal = float(yaw_goal_rad)
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        J = (np.array(_yaw_rate_terms(f.X_WF)) @ f.J_WF[:3])[None, :]
        e = wrap_rad(self.yaw_goal - yaw_rad(f.R_WF))
        return TaskValue(J, np.array([_saturate(self.gain * e, self.max_rate)]), _ONE)


class AttitudeTask(Task):
    """Vehicle roll and pitch to ``(roll_goal, pitch_goal)`` [rad] (equality, 2 rows).

    For ``R = Rz(yaw) Ry(pitch) Rx(roll)`` and world angular velocity ``omega``:
    ``d roll/dt = (cos(yaw) wx + sin(yaw) wy) / cos(pitch)``, ``d pitch/dt = -sin(yaw) wx + cos(yaw) wy``.
    Reference [rad/s]: ``gain [wrap(roll_goal - roll); pitch_goal - pitch]``, each saturated at ``max_rate``.
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        roll_goal_rad: float,
        pitch_goal_rad: float,
        gain_1_s: float = 0.5,
        max_rate_rad_s: float = 0.3,
    ):
        super().__init__(name, 2, ("roll", "pitch"))
        self.frame = frame
        self.goal = (float(roll_goal_rad), float(pitch_goal_rad))
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self._ones = np.ones(2)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        J, xdot = _attitude(f.X_WF, f.J_WF, self.goal[0], self.goal[1], self.gain, self.max_rate)
        return TaskValue(J, xdot, self._ones)


class AlignmentTask(Task):
    """Align the vehicle x axis to the target: ``misalignment_rad`` to 0 (equality, 1 row).

    With ``d = p_WN - p_WV`` (horizontal part ``d_h``) the misalignment is
    ``theta = atan2(d_h) - yaw``; the target's bearing changes as the vehicle moves
    (``d' = -v_WV``), so ``J = ([d_y, -d_x, 0] / |d_h|^2) J_WV[v] - a^T J_WV[omega]`` (``a`` as in
    :class:`HeadingTask`). Reference [rad/s]: ``-sign(theta) min(max(gain |theta|,
    min_rate bell(|theta|)), max_rate)`` where ``bell`` increases from 0 at ``theta = 0`` to 1 at
    ``floor_full_rad``: ``min_rate_rad_s = 0`` is the plain proportional law (the lab's); a
    positive floor makes the alignment finish in bounded time whatever the gain. With
    ``drift_value`` (a snapshot value: the vehicle's estimated drift ``c`` [m/s, world], e.g. the
    sea current) the reference is reduced by the bearing rate the drift alone causes,
    ``[d_y, -d_x, 0] c / |d_h|^2``, so that the command plus the drift turns as asked.
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        p_WN,
        gain_1_s: float = 0.1,
        max_rate_rad_s: float = 0.3,
        min_rate_rad_s: float = 0.0,
        floor_full_rad: float = 0.0175,
        drift_value: str | None = None,
    ):
        super().__init__(name, 1, ("theta",))
        if gain_1_s < 0.0 or min_rate_rad_s < 0.0 or not max_rate_rad_s > 0.0 or not floor_full_rad > 0.0:
            raise ValueError(
                f"task {name!r}: need gain_1_s >= 0, min_rate_rad_s >= 0, max_rate_rad_s > 0"
                " and floor_full_rad > 0"
            )
        self.frame = frame
        self.p_WN = np.array(p_WN, dtype=float).reshape(3)
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self.min_rate = float(min_rate_rad_s)
        self.floor_full = float(floor_full_rad)
        self.drift_value = drift_value

    def misalignment_rad(self, s: Snapshot) -> float:
        return misalignment_rad(s.frame(self.frame).X_WF, self.p_WN)

    def rate_rad_s(self, theta: float) -> float:
        """The reference for misalignment ``theta`` [rad] -> [rad/s]."""
        return _alignment_rate(float(theta), self.gain, self.max_rate, self.min_rate, self.floor_full)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        c0 = c1 = 0.0
        if self.drift_value is not None:
            c0, c1 = s.value(self.drift_value)[:2].tolist()
        J, xdot = _alignment(
            f.X_WF, f.J_WF, self.p_WN, self.gain, self.max_rate, self.min_rate, self.floor_full, c0, c1
        )
        return TaskValue(J, xdot, _ONE)


@dataclass(frozen=True)
class DescentGate:
    """A condition the descent waits for: ``measure(s)`` (>= 0) below ``open_at`` lets it descend
    fully, above ``closed_at`` stops it (a decreasing bell between)."""

    name: str
    measure: Callable[[Snapshot], float]
    open_at: float
    closed_at: float

    def factor(self, s: Snapshot) -> float:
        return decreasing_bell_scalar(float(self.measure(s)), self.open_at, self.closed_at)


class LandingTask(Task):
    """Bring the altitude ``h`` to ``contact_m`` (equality, 1 row): the hull's predicted clearance
    (``clearance``, a :class:`~controllers.tasks.hull_clearance.HullClearanceEstimate` from the
    beams: the lowest corner over the fitted seabed plane) or, without it, the altimeter's reading
    (snapshot value ``altitude_value``).

    ``J``: the clearance's own Jacobian (the lowest corner's velocity along the plane's normal
    ``[-b, -c, 1]``), or, for the altimeter, the linear z row of ``J_WV``. A ``contact_m`` below 0
    aims into the seabed, so the descent ends pressed on it (the seabed stops the hull) rather
    than creeping towards it. The trust, the staleness and the ramps stay the altimeter's (an
    altimeter outage holds the depth). Without enough fresh beams for a plane the descent holds;
    once ``touching_value`` (a contact switch) says the hull rests on the seabed it stops pressing,
    over ``press_ramp_s`` of ``touching_time_value`` (how long the switch has been closed [s]).
    Reference [m/s]:
    ``g(s) clip(gain (contact - h), -max_speed, max_speed)`` with ``g`` the product of the
    gates' factors (1 without gates: the lab's landing, independent of the alignment), minus
    the rate the drift alone gives ``h`` when ``drift_value`` names one [m/s] (its vertical part
    for the altimeter, ``[-b, -c, 1] . c`` over the fitted seabed plane for the clearance).
    With ``age_value`` (the reading's age [s]) the descent is gated off while the reading is stale
    (older than ``max_age_s`` or NaN): the reference is then the drift cancellation alone, the depth
    held. The descent is multiplied by :func:`altitude_trust` (bells over ``ramp_in_s`` and
    ``ramp_out_s``, as the depth hold's), so it fades out before the reading goes stale and back in
    after it returns.
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        altitude_value: str,
        contact_m: float = 0.02,
        gain_1_s: float = 0.5,
        max_speed_m_s: float = 0.3,
        gates: Sequence[DescentGate] = (),
        drift_value: str | None = None,
        age_value: str | None = None,
        max_age_s: float = math.inf,
        ramp_in_s: float = 0.0,
        resumed_value: str | None = None,
        ramp_out_s: float = 0.0,
        clearance=None,
        touching_value: str | None = None,
        touching_time_value: str | None = None,
        press_ramp_s: float = 0.5,
    ):
        super().__init__(name, 1, ("h",))
        for g in gates:
            if not g.closed_at > g.open_at >= 0.0:
                raise ValueError(f"task {name!r}: gate {g.name!r} needs closed_at > open_at >= 0")
        self.frame = frame
        self.altitude_value = altitude_value
        self.contact = float(contact_m)
        self.gain = float(gain_1_s)
        self.max_speed = float(max_speed_m_s)
        self.gates = tuple(gates)
        self.drift_value = drift_value
        self.age_value = age_value
        self.max_age_s = float(max_age_s)
        self.ramp_in_s = float(ramp_in_s)
        self.resumed_value = resumed_value
        self.ramp_out_s = float(ramp_out_s)
        self.clearance = clearance
        self.touching_value = touching_value
        self.touching_time_value = touching_time_value
        if not press_ramp_s > 0.0:
            raise ValueError(f"task {name!r}: press_ramp_s must be > 0, got {press_ramp_s}")
        self.press_ramp_s = float(press_ramp_s)

    def press(self, s: Snapshot) -> float:
        """1 until the contact switch closes, then a decreasing bell over ``press_ramp_s`` of the time
        it has been closed (the descent stops pressing on the seabed without a step), 0 after."""
        if self.touching_value is None or not s.value(self.touching_value)[0] > 0.5:
            return 1.0
        if self.touching_time_value is None:
            return 0.0
        return decreasing_bell_scalar(float(s.value(self.touching_time_value)[0]), 0.0, self.press_ramp_s)

    def gate(self, s: Snapshot) -> float:
        g = 1.0
        for gate in self.gates:
            g *= gate.factor(s)
        return g

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        trust = altitude_trust(
            s,
            self.altitude_value,
            self.age_value,
            self.max_age_s,
            self.ramp_in_s,
            self.resumed_value,
            self.ramp_out_s,
        )
        J = f.J_WF[_VZ : _VZ + 1]
        h = float(s.value(self.altitude_value)[0])
        normal = (0.0, 0.0, 1.0)  # the direction along which the drift changes h
        if self.clearance is not None:
            predicted = self.clearance.predict(s)
            if predicted is None:
                trust, h = 0.0, math.nan
            else:
                J, h = predicted.J, predicted.clearance_m
                normal = (-predicted.slope[0], -predicted.slope[1], 1.0)
        press = self.press(s) if trust > 0.0 else 0.0
        if press > 0.0:
            v = press * trust * self.gate(s) * _saturate(self.gain * (self.contact - h), self.max_speed)
        else:
            v = 0.0
        if self.drift_value is not None:
            # over a sloped seabed a horizontal drift changes the clearance too
            c = s.value(self.drift_value)
            v -= normal[0] * float(c[0]) + normal[1] * float(c[1]) + float(c[2])
        return TaskValue(J, np.array([v]), _ONE)

    def height_m(self, s: Snapshot) -> float:
        """The altitude this task drives [m]: the predicted clearance, or the altimeter's reading."""
        if self.clearance is not None:
            return self.clearance.clearance_m(s)
        return float(s.value(self.altitude_value)[0])


class VehicleFrozenTask(Task):
    """The vehicle does not move: its twist command (columns ``columns``) is zero (constraint)."""

    kind = TaskKind.CONSTRAINT

    def __init__(self, name: str, n: int, columns):
        cols = np.asarray(columns, dtype=int)
        super().__init__(name, len(cols), ("wx_V", "wy_V", "wz_V", "vx_V", "vy_V", "vz_V")[: len(cols)])
        self._J = np.zeros((len(cols), n))
        self._J[np.arange(len(cols)), cols] = 1.0
        self._zero = np.zeros(len(cols))
        self._ones = np.ones(len(cols))

    def evaluate(self, s: Snapshot) -> TaskValue:
        return TaskValue(self._J, self._zero, self._ones)


class WorkspaceTask(Task):
    """Keep the target ``p_WN`` within the arm's reach: ``d = |p_WN - p_WF|_h - lever_m`` below
    ``max_m`` (inequality, 1 row), with ``|.|_h`` the horizontal distance from frame F's origin.

    With F the arm base and ``lever_m = 0``, ``d`` is the base's horizontal distance to the target.
    Mission 1 takes F = the vehicle frame and ``lever_m`` = the base's horizontal offset from the
    vehicle origin: once the vehicle is aligned to the target the base lies on the line from the
    vehicle origin to it, and ``d`` is the base's distance; the descent's reach gate checks the
    base's own distance. The vehicle origin is on the yaw axis, so yaw does not change ``d``: a base
    point off that axis made the task reach ``d`` by yawing as ``1 / lever`` near alignment, and the
    hold below pinned the hull, a jump of 0.29-0.42 x the yaw-rate limit within three steps.

    With ``u`` the horizontal unit vector from F to the target, ``d' = -u . v_WF``, so
    ``J = -u^T J_WF[v]``: the exact derivative of ``d`` (the lever is constant). Activation:
    increasing bell over ``[max - buffer, max]``. Reference [m/s]: ``gain ((max - buffer - beyond)
    - d)``, saturated at ``max_speed``, plus ``u . c`` with ``c`` the drift [m/s, world] when
    ``drift_value`` names it (the drift alone changes ``d`` by ``-u . c``).
    """

    kind = TaskKind.INEQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        p_WN,
        max_m: float,
        buffer_m: float,
        gain_1_s: float = 0.5,
        max_speed_m_s: float = 0.3,
        beyond_m: float = 0.0,
        drift_value: str | None = None,
        lever_m: float = 0.0,
    ):
        super().__init__(name, 1, ("d",))
        if not 0.0 < buffer_m < max_m:
            raise ValueError(f"task {name!r}: need 0 < buffer_m < max_m, got {buffer_m}, {max_m}")
        self.frame = frame
        self.p_WN = np.array(p_WN, dtype=float).reshape(3)
        self.max = float(max_m)
        self.buffer = float(buffer_m)
        self.gain = float(gain_1_s)
        self.max_speed = float(max_speed_m_s)
        self.target = self.max - self.buffer - float(beyond_m)
        self.drift_value = drift_value
        self.lever = float(lever_m)

    def distance_m(self, s: Snapshot) -> float:
        """The task variable ``d`` [m]."""
        return horizontal_distance_m(s.frame(self.frame).p_WF, self.p_WN) - self.lever

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        c0 = c1 = 0.0
        if self.drift_value is not None:
            c0, c1 = s.value(self.drift_value)[:2].tolist()
        return TaskValue(
            *_workspace(
                f.X_WF,
                f.J_WF,
                self.p_WN,
                self.max,
                self.buffer,
                self.gain,
                self.max_speed,
                self.target,
                c0,
                c1,
                self.lever,
            )
        )
