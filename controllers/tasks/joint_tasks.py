"""Joint-space tasks: joint limits (inequality) and joint velocities zero (stop)."""

from __future__ import annotations

import numpy as np

from controllers.jit import jit
from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue


class JointLimitsTask(Task):
    """Keep joints ``q_min + buffer <= q <= q_max - buffer`` where possible, never past the limits.

    One row per joint, ``J = e_i^T`` on the joint's command column. Activation: an
    increasing bell over ``[q_max - buffer, q_max]`` plus a decreasing one over
    ``[q_min, q_min + buffer]`` (disjoint when the range exceeds twice the buffer).
    Reference [rad/s]: ``gain (q_aim - q)``, saturated at ``max_rate``, where ``q_aim`` lies
    ``aim_beyond_rad`` past the buffer's safe edge (``q_max - buffer - aim_beyond`` or
    ``q_min + buffer + aim_beyond``) on the side of the nearer limit (the side is decided by the
    middle ``(q_max + q_min) / 2``): the reference points out of the buffer, beyond its edge,
    so that it still pushes where the activation fades instead of vanishing with it.
    """

    kind = TaskKind.INEQUALITY

    def __init__(
        self,
        name: str,
        joint_indices,
        q_min_rad,
        q_max_rad,
        n: int,
        buffer_rad: float = 0.1,
        gain_1_s: float = 1.0,
        max_rate_rad_s: float = 0.5,
        joint_labels: tuple[str, ...] | None = None,
        columns=None,
        aim_beyond_rad: float = 0.05,
    ):
        self.joint_indices = np.asarray(joint_indices, dtype=int)
        self.columns = self.joint_indices if columns is None else np.asarray(columns, dtype=int)
        m = len(self.joint_indices)
        super().__init__(name, m, joint_labels or tuple(f"q{i + 1}" for i in range(m)))
        self.q_min = np.asarray(q_min_rad, dtype=float)
        self.q_max = np.asarray(q_max_rad, dtype=float)
        for what, array in (("q_min_rad", self.q_min), ("q_max_rad", self.q_max), ("columns", self.columns)):
            if array.shape != (m,):
                raise ValueError(
                    f"task {name!r}: {what} has shape {array.shape}, expected ({m},) like joint_indices"
                )
        if not buffer_rad > 0.0:
            raise ValueError(f"task {name!r}: buffer_rad must be > 0, got {buffer_rad}")
        if np.any(self.q_max - self.q_min <= 2.0 * buffer_rad):
            raise ValueError(
                f"task {name!r}: every joint range must exceed twice the buffer {buffer_rad} rad"
            )
        if not aim_beyond_rad >= 0.0:
            raise ValueError(f"task {name!r}: aim_beyond_rad must be >= 0, got {aim_beyond_rad}")
        if np.any(self.q_max - self.q_min <= 2.0 * (buffer_rad + aim_beyond_rad)):
            raise ValueError(
                f"task {name!r}: every joint range must exceed twice buffer + aim_beyond "
                f"({buffer_rad} + {aim_beyond_rad} rad)"
            )
        self.buffer = float(buffer_rad)
        self.aim_beyond = float(aim_beyond_rad)
        self.gain = float(gain_1_s)
        self.max_rate = float(max_rate_rad_s)
        self.q_mid = 0.5 * (self.q_max + self.q_min)
        self._upper_safe = self.q_max - self.buffer
        self._lower_safe = self.q_min + self.buffer
        self._upper_aim = self._upper_safe - self.aim_beyond
        self._lower_aim = self._lower_safe + self.aim_beyond
        self._J = np.zeros((m, n))
        self._J[np.arange(m), self.columns] = 1.0
        # Per joint, the numbers the compiled evaluation reads (one array: one argument to pass).
        self._bounds = np.array(
            [
                self.q_min,
                self.q_max,
                self._lower_safe,
                self._upper_safe,
                self._lower_aim,
                self._upper_aim,
                self.q_mid,
            ]
        )

    def evaluate(self, s: Snapshot) -> TaskValue:
        a, xdot = _joint_limits(s.q, self.joint_indices, self._bounds, self.gain, self.max_rate)
        return TaskValue(self._J, xdot, a)


@jit
def _joint_limits(q_all, joints, bounds, gain, max_rate):  # pragma: no cover - compiled
    """Activation and reference [rad/s] of :class:`JointLimitsTask` for joints ``q_all[joints]``;
    ``bounds`` rows: q_min, q_max, lower and upper safe edges, lower and upper aims, middle [rad]."""
    m = joints.shape[0]
    a = np.empty(m)
    xdot = np.empty(m)
    for i in range(m):
        q = q_all[joints[i]]
        q_min, q_max, lower, upper = bounds[0, i], bounds[1, i], bounds[2, i], bounds[3, i]
        if lower <= q <= upper:
            a[i] = 0.0  # outside both buffers both bells are exactly 0 (NaN fails the test)
        else:
            # The increasing bell over [upper, q_max] plus the decreasing one over [q_min, lower];
            # np.minimum / np.maximum keep a NaN (min / max would not).
            up = np.minimum(np.maximum((q - upper) / (q_max - upper), 0.0), 1.0)
            down = np.minimum(np.maximum((q - q_min) / (lower - q_min), 0.0), 1.0)
            a[i] = 0.5 * (1.0 - np.cos(np.pi * up)) + 0.5 * (1.0 + np.cos(np.pi * down))
        aim = bounds[5, i] if q > bounds[6, i] else bounds[4, i]
        xdot[i] = np.minimum(np.maximum(gain * (aim - q), -max_rate), max_rate)
    return a, xdot


class JointVelocityZeroTask(Task):
    """Joint velocities zero: ``J = I`` on the given columns, ``xdot = 0`` [rad/s] (the stop task)."""

    kind = TaskKind.EQUALITY

    def __init__(self, name: str, n: int, columns=None, labels: tuple[str, ...] | None = None):
        cols = np.arange(n) if columns is None else np.asarray(columns, dtype=int)
        super().__init__(name, len(cols), labels)
        self._J = np.zeros((len(cols), n))
        self._J[np.arange(len(cols)), cols] = 1.0
        self._zero = np.zeros(len(cols))
        self._ones = np.ones(len(cols))

    def evaluate(self, s: Snapshot) -> TaskValue:
        return TaskValue(self._J, self._zero, self._ones)
