"""Bad numbers inside a run: a NaN never becomes a command, a singular arm gives a bounded one."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.hierarchy import Action, ActionState, UnifiedHierarchy
from controllers.se3 import pose
from controllers.snapshot import FrameState, Snapshot
from controllers.tasks import FramePoseTask, JointLimitsTask
from diagrams.plants.uvms import ROBUST_ARM_QDOT_MAX_RAD_S, make_uvms
from diagrams.systems.command_map import VehicleArmCommandMap
from diagrams.systems.controller import NonFiniteCommandError, compute_command
from diagrams.systems.kinematics import AgentView, KinematicsSystem


def _tool_hierarchy(n: int, q_min, q_max, X_goal) -> UnifiedHierarchy:
    jl = JointLimitsTask("joint_limits", np.arange(7), q_min, q_max, n)
    tool = FramePoseTask("tool_pose", "tool", X_goal, gain_1_s=1.0)
    return UnifiedHierarchy([[jl], [tool]], [Action("reach", ("joint_limits", "tool_pose"))])


def test_nan_in_a_frame_is_an_error_naming_the_task_not_a_nan_command():
    n = 7
    J = np.random.default_rng(0).normal(size=(6, n))
    X = pose(np.eye(3), [0.3, 0.0, 0.5])
    X[0, 3] = np.nan
    s = Snapshot(1.25, n, np.zeros(n), {"tool": FrameState(X, J)})
    h = _tool_hierarchy(n, -np.ones(7) * 2, np.ones(7) * 2, pose(np.eye(3), [0.4, 0.0, 0.5]))
    with pytest.raises(NonFiniteCommandError, match=r"t = 1\.250 s.*'reach'.*tool_pose"):
        compute_command(h, s, ActionState("reach"), np.ones(n))


def test_singular_arm_gives_a_finite_bounded_command():
    # The ROBUST arm at q = 0 is stretched straight up: joints 1, 3, 5 and 7 share one axis, so
    # the tool Jacobian loses rank. Ask for a pose that needs the lost directions.
    uvms = make_uvms()
    plant = uvms.plant
    cmap = VehicleArmCommandMap(
        plant, uvms.vehicle_body, uvms.arm_velocity_indices, uvms.vehicle_velocity_indices
    )
    kin = KinematicsSystem(
        plant, [AgentView("uvms", cmap, uvms.arm_position_indices, {"tool": uvms.tool_frame})]
    )
    q = uvms.positions(np.array([10.0, 37.0, -37.0, 0.0, 0.0, 0.0]), np.zeros(7))
    s = kin.snapshot(q, 0.0, "uvms", {})
    J_arm = s.frame("tool").J_WF[:, :7]
    assert np.linalg.matrix_rank(J_arm, tol=1e-9) < 6
    X_goal = s.frame("tool").X_WF.copy()
    X_goal[:3, 3] += [0.2, 0.1, -0.3]
    h = _tool_hierarchy(7, uvms.q_min_rad, uvms.q_max_rad, X_goal)
    # Arm only: the vehicle columns are dropped so the singularity cannot be bypassed.
    arm_only = Snapshot(0.0, 7, s.q, {"tool": FrameState(s.frame("tool").X_WF, J_arm)})
    out = compute_command(h, arm_only, ActionState("reach"), ROBUST_ARM_QDOT_MAX_RAD_S)
    assert np.all(np.isfinite(out.ydot))
    assert np.all(np.abs(out.ydot) <= ROBUST_ARM_QDOT_MAX_RAD_S + 1e-12)
    # Nudging the configuration off the singularity changes the command continuously.
    q2 = q.copy()
    q2[uvms.arm_position_indices[1]] = 1e-4
    s2 = kin.snapshot(q2, 0.0, "uvms", {})
    arm_only2 = Snapshot(
        0.0, 7, s2.q, {"tool": FrameState(s2.frame("tool").X_WF, s2.frame("tool").J_WF[:, :7])}
    )
    out2 = compute_command(h, arm_only2, ActionState("reach"), ROBUST_ARM_QDOT_MAX_RAD_S)
    assert np.linalg.norm(out2.ydot - out.ydot) < 0.05
