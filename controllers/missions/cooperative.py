"""Mission 3: two Pandas, each its own 7-DOF robot with its own hierarchy, cooperate on a bar.

Each agent's command is ``ydot = qdot_i`` [rad/s]. Its snapshot has frames ``tool`` and, once
grasped, ``object`` (its own estimate of the object frame, from the grasp offset
``X_TO_<agent>`` in its own mission memory), and the values ``coop_twist`` (the broker's twist
[rad/s; m/s]) and ``coop_active`` (1 in the cooperative solve, 0 in the first one).
Each agent has its own plan and supervisor: it decides its switches from its own snapshot and
from what its partner told it through the link (``partner_ready``, ``partner_done``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.hierarchy import Action, UnifiedHierarchy
from controllers.mission import STALLED, MissionPlan, MissionState, Switch
from controllers.missions.bimanual import BimanualParams, within
from controllers.missions.cell import GraspGeometry, grasp_offsets
from controllers.se3 import pose_error
from controllers.snapshot import Snapshot
from controllers.tasks import (
    FramePoseTask,
    FrameTwistTask,
    JointLimitsTask,
    JointVelocityZeroTask,
    MinAltitudeTask,
)

AGENTS = ("left", "right")
ACTIONS = ("go_to", "cooperate", "end")
PARTNER_READY = "partner_ready"
"""Snapshot value (0/1) of an agent's supervisor: the partner said its tool is at its grasp pose."""
PARTNER_DONE = "partner_done"
"""The partner said its object estimate is at the goal, or that the object stalled."""
PARTNER_STALLED = "partner_stalled"
"""The partner said its stall watch fired (:data:`controllers.mission.STALLED` is this agent's own)."""
COOP_TASK = "coop_twist"
OBJECT_TASK = "object_pose"
COOP_TWIST = "coop_twist"
COOP_ACTIVE = "coop_active"


def build_agent(
    p: BimanualParams, arm: str, X_WG_tool: np.ndarray, X_WO_goal: np.ndarray
) -> UnifiedHierarchy:
    """One agent's unified hierarchy (the same task library as mission 2, 7 columns).

    ``cooperate`` and ``end`` hold the cooperative twist on top (a constraint, binary): in the
    first solve of a step its activation is 0 and ``object_pose`` decides the agent's
    non-cooperative twist; in the second it carries the broker's twist and ``object_pose``,
    below it, can no longer move the object. ``end`` keeps the constraint (the arms still hold
    the bar) while ``stop`` ramps in. A link stop is the cooperative twist brought to zero (the
    constraint on top keeps the bar still while the partner holds it), not another action.
    """
    n = 7
    labels = tuple(f"q{j + 1}" for j in range(n))
    coop = FrameTwistTask(COOP_TASK, "object", COOP_TWIST, activation_value=COOP_ACTIVE)
    joint_limits = JointLimitsTask(
        "joint_limits",
        np.arange(n),
        p.q_min_rad,
        p.q_max_rad,
        n,
        p.joint_buffer_rad,
        p.joint_gain_1_s,
        p.joint_max_rate_rad_s,
        labels,
    )
    min_altitude = MinAltitudeTask(
        "min_altitude", "tool", p.h_min_m, p.h_buffer_m, 0.0, p.h_gain_1_s, p.h_max_speed_m_s
    )
    object_pose = FramePoseTask(
        OBJECT_TASK,
        "object",
        X_WO_goal,
        p.object_gain_1_s,
        p.object_max_linear_m_s,
        p.object_max_angular_rad_s,
    )
    tool_pose = FramePoseTask(
        "tool_pose", "tool", X_WG_tool, p.tool_gain_1_s, p.tool_max_linear_m_s, p.tool_max_angular_rad_s
    )
    stop = JointVelocityZeroTask("stop", n, labels=labels)
    # object_pose above tool_pose: while one fades in and the other out (go_to -> cooperate)
    # the object's task is not held back by the tool's (issue 12's measured jump).
    levels = [[coop], [joint_limits], [min_altitude], [object_pose], [tool_pose], [stop]]
    actions = [
        Action("go_to", ("joint_limits", "min_altitude", "tool_pose")),
        Action("cooperate", (COOP_TASK, "joint_limits", "min_altitude", OBJECT_TASK)),
        Action("end", (COOP_TASK, "joint_limits", "min_altitude", "stop")),
    ]
    return UnifiedHierarchy(levels, actions, p.transition_time_s)


def build_cooperative(
    p: BimanualParams, grasp: GraspGeometry, X_WT0: dict[str, np.ndarray], X_WO_goal: np.ndarray
) -> tuple[dict[str, UnifiedHierarchy], dict[str, MissionPlan]]:
    """Both agents' hierarchies and plans (each read by its own supervisor)."""
    tool_goals = {arm: grasp.tool_goal(arm, X_WT0[arm]) for arm in AGENTS}
    agents = {arm: build_agent(p, arm, tool_goals[arm], X_WO_goal) for arm in AGENTS}
    plans = {arm: agent_plan(p, grasp, arm, tool_goals[arm], X_WO_goal) for arm in AGENTS}
    return agents, plans


def agent_status(
    p: BimanualParams, X_WG_tool: np.ndarray, X_WO_goal: np.ndarray
) -> Callable[[Snapshot, MissionState], tuple[bool, bool]]:
    """What an agent tells its partner: its tool at its grasp pose (or already grasping), and its
    own estimate of the object at the goal."""

    def status(s: Snapshot, mission: MissionState) -> tuple[bool, bool]:
        grasping = mission.action.current != "go_to"
        at_grasp = grasping or within(
            pose_error(s.frame("tool").X_WF, X_WG_tool), p.grasp_tolerance_m, p.grasp_tolerance_rad
        )
        at_goal = "object" in s.frames and within(
            pose_error(s.frame("object").X_WF, X_WO_goal), p.goal_tolerance_m, p.goal_tolerance_rad
        )
        return at_grasp, at_goal

    return status


def agent_plan(
    p: BimanualParams, grasp: GraspGeometry, arm: str, X_WG_tool: np.ndarray, X_WO_goal: np.ndarray
) -> MissionPlan:
    """One agent's plan: it grasps when its own tool is at its grasp pose and it has heard that
    its partner's is; it ends when its own estimate is at the goal and it has heard the same of
    its partner, or when either found the object stalled short of the goal."""

    def ready(s: Snapshot, memory) -> bool:
        return bool(s.values[PARTNER_READY][0]) and within(
            pose_error(s.frame("tool").X_WF, X_WG_tool), p.grasp_tolerance_m, p.grasp_tolerance_rad
        )

    def capture(s: Snapshot, memory) -> dict[str, np.ndarray]:
        return {f"X_TO_{arm}": grasp_offsets(grasp.X_WO, {arm: s.frame("tool").X_WF})[arm]}

    def done(s: Snapshot, memory) -> bool:
        if s.values[STALLED][0] or s.values[PARTNER_STALLED][0]:
            return True
        return bool(s.values[PARTNER_DONE][0]) and within(
            pose_error(s.frame("object").X_WF, X_WO_goal), p.goal_tolerance_m, p.goal_tolerance_rad
        )

    return MissionPlan(
        ACTIONS,
        [
            Switch(
                "go_to", "cooperate", ready, "its tool at its grasp pose, and told its partner's is", capture
            ),
            Switch(
                "cooperate",
                "end",
                done,
                "its estimate of the object at its goal and told its partner's is, or the object stalled",
            ),
        ],
    )


def tool_goals(agents: dict[str, UnifiedHierarchy]) -> dict[str, np.ndarray]:
    return {arm: h.tasks["tool_pose"].X_WG for arm, h in agents.items()}
