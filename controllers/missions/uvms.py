"""Mission 1: the UVMS (vehicle + 7-DOF ROBUST arm) as one 13-DOF robot.

The command is ``ydot = [qdot (7) [rad/s]; omega_V [rad/s]; v_V [m/s]]`` with the vehicle
twist in the vehicle frame. Snapshot frames: ``vehicle``, ``arm_base`` and ``tool``; snapshot
values ``altitude_m`` (the altimeter's held reading), ``altitude_age_s`` (its age [s]) and
``drift_m_s`` (the observed drift of the vehicle, world [m/s]: the sea current, which the vehicle
tasks' references compensate), ``beam_range_m`` and ``beam_age_s`` (the range beams' held
ranges [m] and ages [s]) and ``hull_touching`` (1.0 while the skids' contact switch is closed).

Actions: ``safe_navigation`` (waypoint, minimum altitude, horizontal attitude) -> ``landing``
(align to the nodule, descend until the hull touches the seabed, hold x, y; minimum altitude kept
until the descent begins; optionally keep the nodule within reach) -> ``fixed_base_manipulation``
(vehicle frozen, tool to the nodule's top, tool z axis down) -> ``end``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from controllers.hierarchy import Action, UnifiedHierarchy
from controllers.mission import MissionPlan, Switch
from controllers.se3 import pose_error
from controllers.snapshot import Snapshot
from controllers.tasks import (
    AlignmentTask,
    AttitudeTask,
    DescentGate,
    FrameAxisTask,
    FramePositionTask,
    HeadingTask,
    HorizontalAttitudeTask,
    JointLimitsTask,
    JointVelocityZeroTask,
    LandingTask,
    MinAltitudeTask,
    StaleDepthHoldTask,
    VehicleFrozenTask,
    WorkspaceTask,
)
from controllers.tasks.hull_clearance import HullClearanceEstimate
from controllers.tasks.seabed_attitude import SeabedAttitudeTask
from controllers.tasks.vehicle_tasks import horizontal_distance_m, roll_pitch_rad, yaw_rad

N_DOF = 13
VEHICLE_COLUMNS = np.arange(7, 13)
ACTIONS = ("safe_navigation", "landing", "fixed_base_manipulation", "end")
NAVIGATION_ACTIONS = ("safe_navigation", "end")
TOOL_DOWN_W = np.array([0.0, 0.0, -1.0])
PLANS = ("complete", "navigation", "landing")
LANDING_ACTIONS = ("safe_navigation", "landing", "end")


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
    tilt_max_rad: float = 0.2
    tilt_buffer_rad: float = 0.1
    tilt_gain_1_s: float = 0.5
    tilt_max_rate_rad_s: float = 0.2
    tilt_beyond_rad: float = 0.02
    align_gain_1_s: float = 0.1
    align_max_rate_rad_s: float = 0.3
    align_min_rate_rad_s: float = 0.05
    align_floor_full_rad: float = 0.0175
    landing_target_m: float = -0.04
    """The clearance the landing drives the hull's lowest point to [m] (below 0: pressed on the seabed)."""
    landing_gain_1_s: float = 0.5
    landing_max_speed_m_s: float = 0.3
    landing_gated: bool = True
    landing_attitude: str = "waypoint"
    """``waypoint``: the landing holds the waypoint's roll and pitch; ``seabed``: the hull's z axis to the
    normal of the plane the range beams see (:class:`SeabedAttitudeTask`)."""
    gate_open_rad: float = 0.00873
    gate_closed_rad: float = 0.0262
    aligned_tolerance_rad: float = 0.0349
    settled_drift_m_s: float = 0.005
    """The landing ends once the drift observer's estimate is below this [m/s] (the vehicle held)."""
    min_altitude_until_descent: bool = True
    beam_origins_V: tuple = ()
    """Origins of the range beams in V [m] (n x 3), in the order of ``beam_range_m``; empty: the
    landing drives the altimeter's reading instead of the predicted hull clearance."""
    beam_max_age_s: float = 0.3
    hull_size_m: tuple = (2.0, 1.2, 0.84)
    """The hull box [m] (the clearance prediction's corners), centred at ``hull_centre_V`` [m] in V."""
    hull_centre_V: tuple = (-0.3, 0.0, 0.0)
    hold_gain_1_s: float = 0.5
    hold_max_speed_m_s: float = 0.3
    workspace: bool = True
    workspace_max_m: float = 0.6
    workspace_lever_m: float = 0.0
    """Horizontal offset of the arm base from the vehicle origin at the waypoint's attitude [m]."""
    workspace_buffer_m: float = 0.1
    workspace_gain_1_s: float = 0.5
    workspace_max_speed_m_s: float = 0.3
    workspace_beyond_m: float = 0.05
    workspace_gate_band_m: float = 0.1
    tool_gain_1_s: float = 0.5
    tool_max_linear_m_s: float = 0.2
    tool_max_angular_rad_s: float = 0.3
    tool_tolerance_m: float = 0.005
    tool_tolerance_rad: float = 0.0349
    drift_compensation: bool = True
    plan: str = "complete"
    altitude_max_age_s: float = 0.3
    """An altimeter reading older than this [s] (or NaN) is stale: the vehicle holds its depth."""
    altitude_hold_ramp_in_s: float = 0.0
    """The depth hold ramps in over the last this-many seconds of the reading's age (0: a step)."""
    altitude_hold_ramp_out_s: float = 0.0
    """The depth hold ramps out over this time [s] once the reading is fresh again (0: a step)."""
    landing_settle: bool = False
    """The landing ends only once snapshot value ``hull_settled`` says the hull is settled on the seabed
    (the dynamic mode's settle watch, from the measured state); false: the skids' switch is enough."""


def _norm(x) -> float:
    """``np.linalg.norm`` of a vector, its own ``sqrt(x . x)`` without its overhead (the switch
    conditions run every supervisor tick)."""
    x = np.asarray(x, dtype=float)
    return math.sqrt(x.dot(x))


def _min_altitude(p: UvmsParams, name: str, **kwargs) -> MinAltitudeTask:
    """The vehicle's minimum altitude above the seabed, from the altimeter's reading."""
    return MinAltitudeTask(
        name,
        "vehicle",
        p.h_min_m,
        p.h_buffer_m,
        0.0,
        p.h_gain_1_s,
        p.h_max_speed_m_s,
        altitude_value="altitude_m",
        **kwargs,
    )


def build_mission(
    p: UvmsParams, X_WV_goal: np.ndarray, p_WN: np.ndarray, p_WG: np.ndarray | None = None
) -> tuple[UnifiedHierarchy, MissionPlan]:
    """The unified hierarchy and the plan of mission 1: waypoint ``X_WV_goal`` (4 x 4), nodule
    centre ``p_WN`` [m] (what the vehicle aligns to and keeps within reach) and the tool's goal
    ``p_WG`` [m] (default ``p_WN``; the scene gives the top of the nodule's sphere).
    ``p.plan == "navigation"`` stops at the waypoint (safe_navigation -> end); ``"landing"`` stops
    at touchdown (safe_navigation -> landing -> end)."""
    if p.plan not in PLANS:
        raise ValueError(f"plan must be one of {PLANS}, got {p.plan!r}")
    X_WV_goal = np.asarray(X_WV_goal, dtype=float)
    p_WN = np.asarray(p_WN, dtype=float).reshape(3)
    p_WG = p_WN if p_WG is None else np.asarray(p_WG, dtype=float).reshape(3)
    drift = "drift_m_s" if p.drift_compensation else None
    R_goal = X_WV_goal[:3, :3]
    roll_goal, pitch_goal = roll_pitch_rad(R_goal)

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
    min_altitude = _min_altitude(p, "min_altitude")
    depth_hold = StaleDepthHoldTask(
        "stale_depth_hold",
        "vehicle",
        "altitude_m",
        "altitude_age_s",
        p.altitude_max_age_s,
        drift,
        p.altitude_hold_ramp_in_s,
        "altitude_resumed_s",
        p.altitude_hold_ramp_out_s,
    )
    horizontal_attitude = HorizontalAttitudeTask(
        "horizontal_attitude",
        "vehicle",
        p.tilt_max_rad,
        p.tilt_buffer_rad,
        p.tilt_gain_1_s,
        p.tilt_max_rate_rad_s,
        p.tilt_beyond_rad,
    )
    workspace = WorkspaceTask(
        "workspace",
        "vehicle",
        p_WN,
        p.workspace_max_m,
        p.workspace_buffer_m,
        p.workspace_gain_1_s,
        p.workspace_max_speed_m_s,
        p.workspace_beyond_m,
        drift,
        lever_m=p.workspace_lever_m,
    )
    alignment = AlignmentTask(
        "alignment",
        "vehicle",
        p_WN,
        p.align_gain_1_s,
        p.align_max_rate_rad_s,
        p.align_min_rate_rad_s,
        p.align_floor_full_rad,
        drift,
    )
    heading = HeadingTask(
        "vehicle_heading", "vehicle", yaw_rad(R_goal), p.vehicle_gain_1_s, p.vehicle_max_angular_rad_s
    )
    gates = []
    if p.landing_gated:
        gates.append(
            DescentGate(
                "aligned", lambda s: abs(alignment.misalignment_rad(s)), p.gate_open_rad, p.gate_closed_rad
            )
        )
        if p.workspace:
            gates.append(
                DescentGate(
                    "in_reach",
                    lambda s: horizontal_distance_m(s.frame("arm_base").p_WF, p_WN),
                    p.workspace_max_m,
                    p.workspace_max_m + p.workspace_gate_band_m,
                )
            )
    clearance = None
    if len(p.beam_origins_V):
        clearance = HullClearanceEstimate(
            "vehicle",
            "beam_range_m",
            "beam_age_s",
            p.beam_origins_V,
            p.hull_size_m,
            p.beam_max_age_s,
            p.hull_centre_V,
        )
    landing = LandingTask(
        "landing",
        "vehicle",
        "altitude_m",
        p.landing_target_m,
        p.landing_gain_1_s,
        p.landing_max_speed_m_s,
        gates,
        drift,
        "altitude_age_s",
        p.altitude_max_age_s,
        p.altitude_hold_ramp_in_s,
        "altitude_resumed_s",
        p.altitude_hold_ramp_out_s,
        clearance,
        "hull_touching" if clearance is not None else None,
        "hull_touching_s" if clearance is not None else None,
    )
    # The landing keeps the minimum altitude while its descent is gated off (the workspace task
    # moves the vehicle first); it lets go as the gates open. Ungated (the lab's), it never acts.
    landing_min_altitude = _min_altitude(p, "landing_min_altitude", release=landing.gate)
    position = FramePositionTask(
        "vehicle_position",
        "vehicle",
        X_WV_goal[:3, 3],
        p.vehicle_gain_1_s,
        p.vehicle_max_linear_m_s,
        drift_value=drift,
    )
    hold = FramePositionTask(
        "position_hold",
        "vehicle",
        X_WV_goal[:3, 3],
        p.hold_gain_1_s,
        p.hold_max_speed_m_s,
        axes=(0, 1),
        drift_value=drift,
    )
    attitude = AttitudeTask(
        "vehicle_attitude", "vehicle", roll_goal, pitch_goal, p.vehicle_gain_1_s, p.vehicle_max_angular_rad_s
    )
    # The arm base hangs below the vehicle origin: without this the workspace task would reach
    # the nodule by pitching the hull; it keeps the waypoint's roll and pitch while landing.
    landing_attitude = AttitudeTask(
        "landing_attitude", "vehicle", roll_goal, pitch_goal, p.vehicle_gain_1_s, p.vehicle_max_angular_rad_s
    )
    if p.landing_attitude == "seabed" and clearance is not None:
        # a hull with mass rests on its skids: touching down parallel to the seabed, it does not tip
        landing_attitude = SeabedAttitudeTask(
            "landing_attitude", "vehicle", clearance, p.vehicle_gain_1_s, p.vehicle_max_angular_rad_s
        )
    frozen = VehicleFrozenTask("vehicle_frozen", N_DOF, VEHICLE_COLUMNS)
    tool_position = FramePositionTask("tool_position", "tool", p_WG, p.tool_gain_1_s, p.tool_max_linear_m_s)
    tool_axis = FrameAxisTask(
        "tool_axis_down", "tool", 2, TOOL_DOWN_W, p.tool_gain_1_s, p.tool_max_angular_rad_s
    )
    stop = JointVelocityZeroTask("stop", N_DOF)

    # The depth hold sits right below the minimum altitude: on a stale altimeter nothing below it
    # (waypoint, landing, workspace) moves the vehicle down.
    levels = [
        [frozen],
        [joint_limits],
        [min_altitude, landing_min_altitude],
        [depth_hold],
        [horizontal_attitude],
        [landing_attitude],
    ]
    levels += [[workspace]] if p.workspace else []
    # The hold sits above the alignment: the alignment's Jacobian includes the vehicle's linear
    # velocity, and below the hold it turns the vehicle rather than strafing it sideways.
    levels += [[hold], [alignment], [heading], [landing], [position], [attitude], [tool_position, tool_axis]]
    levels += [[stop]]
    navigation = Action(
        "safe_navigation",
        (
            "joint_limits",
            "min_altitude",
            "stale_depth_hold",
            "horizontal_attitude",
            "vehicle_heading",
            "vehicle_position",
            "vehicle_attitude",
        ),
    )

    def at_waypoint(s: Snapshot, memory) -> bool:
        e = pose_error(s.frame("vehicle").X_WF, X_WV_goal)
        return bool(_norm(e[3:]) <= p.waypoint_tolerance_m and _norm(e[:3]) <= p.waypoint_tolerance_rad)

    if p.plan == "navigation":
        actions = [navigation, Action("end", ("min_altitude", "horizontal_attitude", "stop"))]
        plan = MissionPlan(
            NAVIGATION_ACTIONS, [Switch("safe_navigation", "end", at_waypoint, "vehicle at the waypoint")]
        )
        return UnifiedHierarchy(levels, actions, p.transition_time_s), plan

    landing_tasks = ("joint_limits", "stale_depth_hold", "horizontal_attitude", "landing_attitude")
    landing_tasks += ("landing_min_altitude",) if p.min_altitude_until_descent else ()
    landing_tasks += ("workspace",) if p.workspace else ()
    landing_action = Action("landing", landing_tasks + ("position_hold", "alignment", "landing"))

    def touching(s: Snapshot) -> bool:
        return bool(s.value("hull_touching")[0] > 0.5)

    if p.plan == "landing":
        actions = [navigation, landing_action, Action("end", ("stop",))]
        plan = MissionPlan(
            LANDING_ACTIONS,
            [
                Switch("safe_navigation", "landing", at_waypoint, "vehicle at the waypoint"),
                Switch("landing", "end", lambda s, m: touching(s), "the hull touches the seabed"),
            ],
        )
        return UnifiedHierarchy(levels, actions, p.transition_time_s), plan

    actions = [
        navigation,
        landing_action,
        Action(
            "fixed_base_manipulation",
            ("vehicle_frozen", "joint_limits", "horizontal_attitude", "tool_position", "tool_axis_down"),
        ),
        Action("end", ("vehicle_frozen", "stop")),
    ]

    def landed_and_aligned(s: Snapshot, memory) -> bool:
        # settled: the observer no longer sees a drift, so the frozen vehicle's zero twist (a binary
        # constraint) replaces a command that is already about zero
        settled = drift is None or _norm(s.value(drift)) <= p.settled_drift_m_s
        # a hull with mass: the arm starts only once the hull has settled on its skids
        hull_settled = not p.landing_settle or bool(s.value("hull_settled")[0] > 0.5)
        return (
            touching(s)
            and settled
            and hull_settled
            and abs(alignment.misalignment_rad(s)) <= p.aligned_tolerance_rad
        )

    def tool_at_nodule(s: Snapshot, memory) -> bool:
        return bool(
            _norm(tool_position.error_m(s)) <= p.tool_tolerance_m
            and tool_axis.angle_rad(s) <= p.tool_tolerance_rad
        )

    plan = MissionPlan(
        ACTIONS,
        [
            Switch("safe_navigation", "landing", at_waypoint, "vehicle at the waypoint"),
            Switch(
                "landing",
                "fixed_base_manipulation",
                landed_and_aligned,
                "hull on the seabed, settled, aligned",
            ),
            Switch("fixed_base_manipulation", "end", tool_at_nodule, "tool at the nodule, axis down"),
        ],
    )
    return UnifiedHierarchy(levels, actions, p.transition_time_s), plan


def build_navigation(p: UvmsParams, X_WV_goal: np.ndarray) -> tuple[UnifiedHierarchy, MissionPlan]:
    """Safe waypoint navigation to ``X_WV_goal``, then stop (the navigation-only plan)."""
    return build_mission(replace(p, plan="navigation"), X_WV_goal, np.zeros(3))
