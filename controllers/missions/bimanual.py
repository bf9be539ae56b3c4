"""Mission 2: two Pandas as one 14-DOF robot grasp a bar, carry it rigidly, and stop.

The command is ``ydot = [qdot_L; qdot_R]`` [rad/s]. Snapshot frames: ``tool_left``,
``tool_right`` and, once grasped, ``object_left``/``object_right`` (the object frame as
carried by each tool, from the grasp offsets in the mission memory ``X_TO_left``/``X_TO_right``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.hierarchy import Action, UnifiedHierarchy
from controllers.mission import STALLED, MissionPlan, Switch
from controllers.missions.cell import GraspGeometry, grasp_offsets
from controllers.se3 import pose_error
from controllers.snapshot import Snapshot
from controllers.tasks import (
    FramePoseTask,
    JointLimitsTask,
    JointVelocityZeroTask,
    MinAltitudeTask,
    RigidGraspTask,
)

ARMS = ("left", "right")
ACTIONS = ("go_to", "carry", "end")
STALL_ACTION = "carry"
STALL_FRAME = "object_left"
"""The supervisor's stall watch runs in ``carry`` on this frame (the one ``object_pose`` drives):
the snapshot value :data:`~controllers.mission.STALLED` it adds ends the carry short of the goal."""


@dataclass(frozen=True)
class BimanualParams:
    """Numbers of mission 2 (units in the names); see ``diagrams.scenario.CellConfig``."""

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    joint_buffer_rad: float
    joint_gain_1_s: float
    joint_max_rate_rad_s: float
    joint_aim_beyond_rad: float
    h_min_m: float
    h_buffer_m: float
    h_gain_1_s: float
    h_max_speed_m_s: float
    h_aim_beyond_m: float
    tool_gain_1_s: float
    tool_max_linear_m_s: float
    tool_max_angular_rad_s: float
    object_gain_1_s: float
    object_max_linear_m_s: float
    object_max_angular_rad_s: float
    rigid_grasp_gain_1_s: float
    grasp_tolerance_m: float
    grasp_tolerance_rad: float
    goal_tolerance_m: float
    goal_tolerance_rad: float
    transition_time_s: float


def within(e: np.ndarray, tol_m: float, tol_rad: float) -> bool:
    """A ``[rotation; position]`` error below both tolerances."""
    w0, w1, w2, v0, v1, v2 = e.tolist()
    return math.hypot(v0, v1, v2) <= tol_m and math.hypot(w0, w1, w2) <= tol_rad


def tools_at_grasp_condition(
    tool_goals: dict[str, np.ndarray], tol_m: float, tol_rad: float
) -> Callable[[Snapshot, dict], bool]:
    """The go_to switch condition: every tool ``tool_<arm>`` within both tolerances of its goal."""

    def tools_at_grasp(s: Snapshot, memory) -> bool:
        return all(
            within(pose_error(s.frame(f"tool_{arm}").X_WF, X_WG), tol_m, tol_rad)
            for arm, X_WG in tool_goals.items()
        )

    return tools_at_grasp


def grasp_capture(grasp: GraspGeometry, arms: tuple[str, ...]) -> Callable[[Snapshot, dict], dict]:
    """What the grasp switch stores in the mission memory: ``X_TO_<arm>``, the object frame fixed
    in each tool frame at the grasp instant."""

    def capture_grasp(s: Snapshot, memory) -> dict[str, np.ndarray]:
        offsets = grasp_offsets(grasp.X_WO, {arm: s.frame(f"tool_{arm}").X_WF for arm in arms})
        return {f"X_TO_{arm}": X for arm, X in offsets.items()}

    return capture_grasp


def safety_task_names() -> list[str]:
    return [f"{kind}_{arm}" for kind in ("joint_limits", "min_altitude") for arm in ARMS]


def build_bimanual(
    p: BimanualParams, grasp: GraspGeometry, X_WT0: dict[str, np.ndarray], X_WO_goal: np.ndarray
) -> tuple[UnifiedHierarchy, MissionPlan]:
    """The unified hierarchy and the plan of mission 2.

    ``X_WT0``: initial tool poses (the goal orientations derive from them); ``X_WO_goal``:
    where the object must end. The carry ends when the object is at its goal, or when the
    supervisor's stall watch says it stopped short (the snapshot value
    :data:`~controllers.mission.STALLED`, which the plan requires in ``carry``).
    """
    n = 14
    joint_limits = [
        JointLimitsTask(
            f"joint_limits_{arm}",
            np.arange(7) + 7 * i,
            p.q_min_rad,
            p.q_max_rad,
            n,
            p.joint_buffer_rad,
            p.joint_gain_1_s,
            p.joint_max_rate_rad_s,
            tuple(f"{arm}_q{j + 1}" for j in range(7)),
            aim_beyond_rad=p.joint_aim_beyond_rad,
        )
        for i, arm in enumerate(ARMS)
    ]
    min_altitude = [
        MinAltitudeTask(
            f"min_altitude_{arm}",
            f"tool_{arm}",
            p.h_min_m,
            p.h_buffer_m,
            0.0,
            p.h_gain_1_s,
            p.h_max_speed_m_s,
            aim_beyond_m=p.h_aim_beyond_m,
        )
        for arm in ARMS
    ]
    tool_goals = {arm: grasp.tool_goal(arm, X_WT0[arm]) for arm in ARMS}
    tool_pose = [
        FramePoseTask(
            f"tool_pose_{arm}",
            f"tool_{arm}",
            tool_goals[arm],
            p.tool_gain_1_s,
            p.tool_max_linear_m_s,
            p.tool_max_angular_rad_s,
        )
        for arm in ARMS
    ]
    rigid = RigidGraspTask("rigid_grasp", "object_left", "object_right", p.rigid_grasp_gain_1_s)
    object_pose = FramePoseTask(
        "object_pose",
        "object_left",
        X_WO_goal,
        p.object_gain_1_s,
        p.object_max_linear_m_s,
        p.object_max_angular_rad_s,
    )
    stop = JointVelocityZeroTask("stop", n, labels=tuple(f"{arm}_q{j + 1}" for arm in ARMS for j in range(7)))

    def names(tasks):
        return tuple(t.name for t in tasks)

    # The object task ranks above the tool tasks: through go_to -> carry the fading tool tasks
    # act in its null space instead of holding the object back and letting go at the end.
    levels = [[rigid], joint_limits, min_altitude, [object_pose], tool_pose, [stop]]
    actions = [
        Action("go_to", names(joint_limits) + names(min_altitude) + names(tool_pose)),
        Action("carry", ("rigid_grasp",) + names(joint_limits) + names(min_altitude) + ("object_pose",)),
        Action("end", names(min_altitude) + ("stop",)),
    ]
    hierarchy = UnifiedHierarchy(levels, actions, p.transition_time_s)

    tools_at_grasp = tools_at_grasp_condition(tool_goals, p.grasp_tolerance_m, p.grasp_tolerance_rad)
    capture_grasp = grasp_capture(grasp, ARMS)

    def object_at_goal(s: Snapshot, memory) -> bool:
        return within(
            pose_error(s.frame(STALL_FRAME).X_WF, X_WO_goal), p.goal_tolerance_m, p.goal_tolerance_rad
        )

    def stalled(s: Snapshot, memory) -> bool:
        # Read strictly: a plan run without the supervisor's stall watch fails loudly in carry.
        return bool(s.values[STALLED][0])

    plan = MissionPlan(
        ACTIONS,
        [
            Switch("go_to", "carry", tools_at_grasp, "both tools at their grasp poses", capture_grasp),
            Switch("carry", "end", object_at_goal, "object at its goal"),
            Switch("carry", "end", stalled, "the object stalled short of its goal"),
        ],
    )
    return hierarchy, plan
