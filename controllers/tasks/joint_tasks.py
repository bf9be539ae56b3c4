"""Joint-space tasks: joint limits (inequality) and joint velocities zero (stop)."""

from __future__ import annotations

import numpy as np

from controllers.activation import decreasing_bell, increasing_bell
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

    def evaluate(self, s: Snapshot) -> TaskValue:
        q = s.q[self.joint_indices]
        if ((q >= self._lower_safe) & (q <= self._upper_safe)).all():
            # Outside every buffer both bells are exactly 0 (NaN fails the test and is computed).
            a = np.zeros(self.dim)
        else:
            a = increasing_bell(q, self._upper_safe, self.q_max, check=False) + decreasing_bell(
                q, self.q_min, self._lower_safe, check=False
            )
        q_aim = np.where(q > self.q_mid, self._upper_aim, self._lower_aim)
        xdot = np.minimum(np.maximum(self.gain * (q_aim - q), -self.max_rate), self.max_rate)
        return TaskValue(self._J, xdot, a)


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
