"""Mission 3: two Pandas, each its own 7-DOF robot with its own hierarchy, cooperate on a bar.

Each agent's command is ``ydot = qdot_i`` [rad/s]. Its snapshot has frames ``tool`` and, once
grasped, ``object`` (its own estimate of the object frame, from the grasp offset
``X_TO_<agent>`` in the mission memory), and the values ``coop_twist`` (the broker's twist
[rad/s; m/s]) and ``coop_active`` (1 in the cooperative solve, 0 in the first one).
The supervisor's snapshot (``mission``) holds both tools and both estimates.
"""

from __future__ import annotations

import numpy as np

from controllers.hierarchy import Action, UnifiedHierarchy
from controllers.mission import MissionPlan, Switch
from controllers.missions.bimanual import (
    BimanualParams,
    grasp_capture,
    tools_at_grasp_condition,
    within,
)
from controllers.missions.cell import GraspGeometry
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
HOLD = "hold"
"""The action an agent solves while the broker is silent beyond the timeout (not in the plan)."""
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
    the bar) while ``stop`` ramps in. ``hold``: no cooperation, joints still, safety on.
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
        Action(HOLD, ("joint_limits", "min_altitude", "stop")),
    ]
    return UnifiedHierarchy(levels, actions, p.transition_time_s)


def build_cooperative(
    p: BimanualParams, grasp: GraspGeometry, X_WT0: dict[str, np.ndarray], X_WO_goal: np.ndarray
) -> tuple[dict[str, UnifiedHierarchy], MissionPlan]:
    """Both agents' hierarchies and the mission plan (read by one supervisor)."""
    tool_goals = {arm: grasp.tool_goal(arm, X_WT0[arm]) for arm in AGENTS}
    agents = {arm: build_agent(p, arm, tool_goals[arm], X_WO_goal) for arm in AGENTS}

    tools_at_grasp = tools_at_grasp_condition(tool_goals, p.grasp_tolerance_m, p.grasp_tolerance_rad)
    capture_grasp = grasp_capture(grasp, AGENTS)

    def object_at_goal(s: Snapshot, memory) -> bool:
        # Both agents' estimates of the object must be there.
        return all(
            within(
                pose_error(s.frame(f"object_{arm}").X_WF, X_WO_goal), p.goal_tolerance_m, p.goal_tolerance_rad
            )
            for arm in AGENTS
        )

    plan = MissionPlan(
        ACTIONS,
        [
            Switch("go_to", "cooperate", tools_at_grasp, "both tools at their grasp poses", capture_grasp),
            Switch("cooperate", "end", object_at_goal, "both estimates of the object at its goal"),
        ],
    )
    return agents, plan


def tool_goals(agents: dict[str, UnifiedHierarchy]) -> dict[str, np.ndarray]:
    return {arm: h.tasks["tool_pose"].X_WG for arm, h in agents.items()}
