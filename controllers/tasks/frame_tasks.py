"""Cartesian tasks on named frames: move-to a goal pose, rigid grasp, tracking a given twist."""

from __future__ import annotations

import math

import numpy as np

from controllers.se3 import pose_error, pose_twist
from controllers.snapshot import Snapshot
from controllers.task import TWIST_LABELS, Task, TaskKind, TaskValue

_ONES6 = np.ones(6)


class FramePoseTask(Task):
    """Move frame F to goal pose ``X_WG`` (equality, 6 rows ``[omega; v]``).

    ``J = J_WF``; reference ``gain * pose_error(X_WF, X_WG)`` [rad/s; m/s], with the angular
    part saturated at ``max_angular_rad_s`` and the linear part at ``max_linear_m_s`` (norms).
    """

    kind = TaskKind.EQUALITY

    def __init__(
        self,
        name: str,
        frame: str,
        X_WG: np.ndarray,
        gain_1_s: float = 1.0,
        max_linear_m_s: float = 0.2,
        max_angular_rad_s: float = 0.5,
    ):
        super().__init__(name, 6, TWIST_LABELS)
        self.frame = frame
        self.X_WG = np.array(X_WG, dtype=float)
        if self.X_WG.shape != (4, 4):
            raise ValueError(f"task {name!r}: goal pose must be 4 x 4, got {self.X_WG.shape}")
        self.gain = float(gain_1_s)
        self.max_linear = float(max_linear_m_s)
        self.max_angular = float(max_angular_rad_s)

    def error(self, s: Snapshot) -> np.ndarray:
        """``[rotation error [rad]; position error [m]]`` from F to the goal, in W."""
        return pose_error(s.frame(self.frame).X_WF, self.X_WG)

    def evaluate(self, s: Snapshot) -> TaskValue:
        f = s.frame(self.frame)
        return TaskValue(
            f.J_WF, pose_twist(f.X_WF, self.X_WG, self.gain, self.max_angular, self.max_linear), _ONES6
        )


class RigidGraspTask(Task):
    """Two frames A and B that must move as one rigid body: ``V_WA - V_WB = xdot`` (constraint).

    ``J = J_WA - J_WB`` (6 x n; for two arms in one command, ``[J_WO_L, -J_WO_R]``). The lab's
    reference is 0; with forward-Euler integration the frames then drift apart, so the
    reference feeds back their relative pose error: ``gain * pose_error(X_WA, X_WB)``
    [rad/s; m/s] (``gain_1_s = 0`` is the lab's variant).
    """

    kind = TaskKind.CONSTRAINT

    def __init__(self, name: str, frame_a: str, frame_b: str, gain_1_s: float = 20.0):
        super().__init__(name, 6, TWIST_LABELS)
        self.frame_a = frame_a
        self.frame_b = frame_b
        self.gain = float(gain_1_s)

    def evaluate(self, s: Snapshot) -> TaskValue:
        a = s.frame(self.frame_a)
        b = s.frame(self.frame_b)
        xdot = pose_twist(a.X_WF, b.X_WF, self.gain, math.inf, math.inf) if self.gain else np.zeros(6)
        return TaskValue(a.J_WF - b.J_WF, xdot, _ONES6)


class FrameTwistTask(Task):
    """Frame F follows a twist given from outside (the snapshot value ``value``), [rad/s; m/s].

    ``J = J_WF``. Mission 3's cooperative reference: each agent's object frame follows the
    feasible cooperative twist computed by the broker. A constraint by default (binary switch).
    ``activation_value``, if given, names a snapshot value whose first entry (in [0, 1]) is the
    activation: 0 while the agent solves without the cooperative twist (its first solve).
    """

    kind = TaskKind.CONSTRAINT

    def __init__(
        self,
        name: str,
        frame: str,
        value: str,
        kind: TaskKind = TaskKind.CONSTRAINT,
        activation_value: str | None = None,
    ):
        super().__init__(name, 6, TWIST_LABELS)
        self.frame = frame
        self.value = value
        self.kind = kind
        self.activation_value = activation_value

    def evaluate(self, s: Snapshot) -> TaskValue:
        a = _ONES6 if self.activation_value is None else np.full(6, float(s.value(self.activation_value)[0]))
        return TaskValue(s.frame(self.frame).J_WF, np.asarray(s.value(self.value), dtype=float), a)
