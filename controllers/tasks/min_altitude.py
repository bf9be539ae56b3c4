"""Minimum altitude above the floor or seabed (inequality), and the depth hold on a stale altimeter."""

from __future__ import annotations

import math

import numpy as np

from controllers.activation import decreasing_bell_scalar
from controllers.jit import jit
from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue

_VZ = 5  # the linear z row of a [omega; v] Jacobian


class MinAltitudeTask(Task):
    """Keep ``h >= h_min`` [m] for frame F: ``h = z_WF - floor_z`` (a table), or, when
    ``altitude_value`` names a snapshot value, that measured altitude (a range sensor).

    ``J`` = the linear z row of ``J_WF`` (row 5 of ``[omega; v]``, not an angular row).
    Activation: decreasing bell over ``[h_min, h_min + buffer]``. Reference [m/s]:
    ``gain (h_min + buffer + aim_beyond - h)``, saturated at ``max_speed``: it points
    ``aim_beyond_m`` above the buffer's safe edge, so it still pushes where the activation fades.
    """

    kind = TaskKind.INEQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        h_min_m: float = 0.15,
        buffer_m: float = 0.05,
        floor_z_m: float = 0.0,
        gain_1_s: float = 1.0,
        max_speed_m_s: float = 0.2,
        altitude_value: str | None = None,
        aim_beyond_m: float = 0.02,
        release=None,
    ):
        super().__init__(name, 1, ("h",))
        if buffer_m <= 0.0:
            raise ValueError(f"task {name!r}: buffer_m must be > 0, got {buffer_m}")
        if not aim_beyond_m >= 0.0:
            raise ValueError(f"task {name!r}: aim_beyond_m must be >= 0, got {aim_beyond_m}")
        self.aim_beyond = float(aim_beyond_m)
        self.frame = frame
        self.h_min = float(h_min_m)
        self.buffer = float(buffer_m)
        self.floor_z = float(floor_z_m)
        self.gain = float(gain_1_s)
        self.max_speed = float(max_speed_m_s)
        self.altitude_value = altitude_value
        self.h_aim = self.h_min + self.buffer + self.aim_beyond
        """Where the reference points [m]: ``aim_beyond`` above the buffer's safe edge."""
        self.release = release
        """A function of the snapshot in [0, 1] (e.g. the landing's descent gates): the activation is
        multiplied by one minus it, so the task lets go as the descent it would forbid begins."""

    def height_m(self, s: Snapshot) -> float:
        """The altitude [m]; NaN when the altimeter gives NaN."""
        if self.altitude_value is not None:
            return float(s.value(self.altitude_value)[0])
        return float(s.frame(self.frame).X_WF[2, 3] - self.floor_z)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        h = self.height_m(s)
        if not math.isfinite(h):
            # No altitude: this task cannot act; the depth hold (StaleDepthHoldTask) keeps the vehicle
            # from descending, and NaN stays out of the command.
            return TaskValue(f.J_WF[_VZ : _VZ + 1], np.zeros(1), np.zeros(1))
        # Scalars in plain floats (numpy's overhead on 0-d values is most of this task's time);
        # the bounds were checked in the constructor.
        a = decreasing_bell_scalar(h, self.h_min, self.h_min + self.buffer)
        if self.release is not None and a > 0.0:
            a *= 1.0 - float(self.release(s))
        a = np.array([a])
        xdot = np.array([min(max(self.gain * (self.h_aim - h), -self.max_speed), self.max_speed)])
        return TaskValue(f.J_WF[_VZ : _VZ + 1], xdot, a)


def altitude_is_fresh(s: Snapshot, altitude_value: str, age_value: str | None, max_age_s: float) -> bool:
    """Whether the altimeter reading in snapshot value ``altitude_value`` is finite and, when
    ``age_value`` names its age [s], not older than ``max_age_s``."""
    if not math.isfinite(float(s.value(altitude_value)[0])):
        return False
    return age_value is None or float(s.value(age_value)[0]) <= max_age_s


def altitude_trust(
    s: Snapshot,
    altitude_value: str,
    age_value: str | None,
    max_age_s: float,
    ramp_in_s: float = 0.0,
    resumed_value: str | None = None,
    ramp_out_s: float = 0.0,
) -> float:
    """How far the altimeter reading is trusted, in [0, 1]: 0 when stale (see
    :func:`altitude_is_fresh`); as the reading ages, a decreasing bell over the last ``ramp_in_s``
    [s] before ``max_age_s``, so the trust is gone exactly when the reading goes stale; once fresh
    again, an increasing bell over ``ramp_out_s`` [s] of ``resumed_value`` (the time since it turned
    fresh again [s]). A ramp of 0 is a step. A NaN reading is stale at once: no ramp can precede it.
    """
    h = float(s.value(altitude_value)[0])
    aged = age_value is not None
    age = float(s.value(age_value)[0]) if aged else 0.0
    resumed = resumed_value is not None and ramp_out_s > 0.0
    since = float(s.value(resumed_value)[0]) if resumed else 0.0
    return _trust(h, aged, age, max_age_s, ramp_in_s, resumed, since, ramp_out_s)


@jit
def _trust(h, aged, age_s, max_age_s, ramp_in_s, resumed, since_s, ramp_out_s):  # pragma: no cover
    """:func:`altitude_trust` of the readings (``aged``: the reading has an age ``age_s``;
    ``resumed``: ``since_s`` is the time since it turned fresh again), compiled."""
    if not math.isfinite(h) or (aged and not age_s <= max_age_s):
        return 0.0
    trust = 1.0
    if aged and ramp_in_s > 0.0:
        trust = decreasing_bell_scalar(age_s, max_age_s - ramp_in_s, max_age_s)
    if resumed and ramp_out_s > 0.0:
        trust *= 1.0 - decreasing_bell_scalar(since_s, 0.0, ramp_out_s)
    return trust


class StaleDepthHoldTask(Task):
    """Hold the depth of frame F while the altimeter reading is stale (inequality, 1 row).

    Stale: NaN, or older than ``max_age_s`` [s] (see :func:`altitude_is_fresh`). ``J`` = the
    linear z row of ``J_WF``; reference [m/s]: ``-c_z``, the vertical drift cancelled when
    ``drift_value`` names it (world [m/s]), else 0. Activation ``1 -`` :func:`altitude_trust`: 1
    while stale, 0 with a trusted reading, and bells between over ``ramp_in_s`` (complete when the
    reading goes stale) and ``ramp_out_s`` (after it returns, read from ``resumed_value``), so the
    command does not jump: the vehicle never moves down (nor up) on data it does not have.
    """

    kind = TaskKind.INEQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        altitude_value: str,
        age_value: str,
        max_age_s: float,
        drift_value: str | None = None,
        ramp_in_s: float = 0.0,
        resumed_value: str | None = None,
        ramp_out_s: float = 0.0,
    ):
        super().__init__(name, 1, ("z",))
        if not max_age_s > 0.0:
            raise ValueError(f"task {name!r}: max_age_s must be > 0, got {max_age_s}")
        if not (0.0 <= ramp_in_s < max_age_s and ramp_out_s >= 0.0):
            raise ValueError(
                f"task {name!r}: need 0 <= ramp_in_s < max_age_s and ramp_out_s >= 0,"
                f" got {ramp_in_s}, {ramp_out_s}"
            )
        self.frame = frame
        self.altitude_value = altitude_value
        self.age_value = age_value
        self.max_age_s = float(max_age_s)
        self.drift_value = drift_value
        self.ramp_in_s = float(ramp_in_s)
        self.resumed_value = resumed_value
        self.ramp_out_s = float(ramp_out_s)

    def trust(self, s: Snapshot) -> float:
        return altitude_trust(
            s,
            self.altitude_value,
            self.age_value,
            self.max_age_s,
            self.ramp_in_s,
            self.resumed_value,
            self.ramp_out_s,
        )

    def fresh(self, s: Snapshot) -> bool:
        return altitude_is_fresh(s, self.altitude_value, self.age_value, self.max_age_s)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        v = 0.0 if self.drift_value is None else -float(s.value(self.drift_value)[2])
        a = 1.0 - self.trust(s)
        return TaskValue(f.J_WF[_VZ : _VZ + 1], np.array([v]), np.array([a]))
