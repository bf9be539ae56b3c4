"""Mission 1: the UVMS (vehicle + 7-DOF ROBUST arm) as one 13-DOF robot.

The command is ``ydot = [qdot (7) [rad/s]; omega_V [rad/s]; v_V [m/s]]`` with the vehicle
twist in the vehicle frame. Snapshot frames: ``vehicle`` and ``tool``; snapshot value
``altitude_m`` is the altimeter's held reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.hierarchy import Action, UnifiedHierarchy
from controllers.mission import MissionPlan, Switch
from controllers.se3 import pose_error
from controllers.tasks import FramePoseTask, JointLimitsTask, JointVelocityZeroTask, MinAltitudeTask

N_DOF = 13
ACTIONS = ("navigate", "end")


@dataclass(frozen=True)
class UvmsParams:
    """Numbers of mission 1 (units in the names); see ``diagrams.scenario.UvmsConfig``."""

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    joint_buffer_rad: float
    joint_gain_1_s: float
    joint_max_rate_rad_s: float
    h_min_m: float
    h_buffer_m: float
    h_gain_1_s: float
    h_max_speed_m_s: float
    vehicle_gain_1_s: float
    vehicle_max_linear_m_s: float
    vehicle_max_angular_rad_s: float
    waypoint_tolerance_m: float
    waypoint_tolerance_rad: float
    transition_time_s: float


def build_navigation(p: UvmsParams, X_WV_goal: np.ndarray) -> tuple[UnifiedHierarchy, MissionPlan]:
    """Safe waypoint navigation to ``X_WV_goal``, then stop: the hierarchy and the plan."""
    min_altitude = MinAltitudeTask(
        "min_altitude",
        "vehicle",
        p.h_min_m,
        p.h_buffer_m,
        0.0,
        p.h_gain_1_s,
        p.h_max_speed_m_s,
        altitude_value="altitude_m",
    )
    joint_limits = JointLimitsTask(
        "joint_limits",
        np.arange(7),
        p.q_min_rad,
        p.q_max_rad,
        N_DOF,
        p.joint_buffer_rad,
        p.joint_gain_1_s,
        p.joint_max_rate_rad_s,
    )
    vehicle_pose = FramePoseTask(
        "vehicle_pose",
        "vehicle",
        X_WV_goal,
        p.vehicle_gain_1_s,
        p.vehicle_max_linear_m_s,
        p.vehicle_max_angular_rad_s,
    )
    stop = JointVelocityZeroTask("stop", N_DOF)
    hierarchy = UnifiedHierarchy(
        [[min_altitude], [joint_limits], [vehicle_pose], [stop]],
        [
            Action("navigate", ("min_altitude", "joint_limits", "vehicle_pose")),
            Action("end", ("min_altitude", "stop")),
        ],
        p.transition_time_s,
    )

    def at_waypoint(s, memory) -> bool:
        e = pose_error(s.frame("vehicle").X_WF, X_WV_goal)
        return bool(
            np.linalg.norm(e[3:]) <= p.waypoint_tolerance_m
            and np.linalg.norm(e[:3]) <= p.waypoint_tolerance_rad
        )

    plan = MissionPlan(ACTIONS, [Switch("navigate", "end", at_waypoint, "vehicle at the waypoint")])
    return hierarchy, plan
