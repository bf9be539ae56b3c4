"""Mission 1's diagram: the UVMS plant, altimeter, sea current, its TPIK, supervisor, logs and metrics."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from controllers.missions.uvms import TOOL_DOWN_W, UvmsParams, build_mission
from controllers.se3 import rotation_log
from controllers.tasks.point_tasks import axis_angle_rad
from controllers.tasks.vehicle_tasks import misalignment_rad, tilt_rad
from diagrams.plants.range_sensor import AltitudeSensor
from diagrams.plants.uvms import (
    ROBUST_ARM_QDOT_MAX_RAD_S,
    VEHICLE_V_MAX_M_S,
    VEHICLE_W_MAX_RAD_S,
    Uvms,
    X_WV_from_eta,
    make_uvms,
)
from diagrams.results import goal_report, loop_log
from diagrams.scenario import Scenario, ScenarioError
from diagrams.simulation import (
    SentSignals,
    Simulation,
    add_visualization,
    connect_tpik_loop,
    log_loop_signals,
    solver_params,
)
from diagrams.systems.command_map import VehicleArmCommandMap
from diagrams.systems.controller import TpikController
from diagrams.systems.drift_observer import DriftObserver
from diagrams.systems.integrator import KinematicIntegrator
from diagrams.systems.kinematics import AgentView, KinematicsSystem
from diagrams.systems.plant_view import PlantView
from diagrams.systems.reading_watch import ReadingWatch
from diagrams.systems.supervisor import MissionSupervisor

TWIST_FRAMES = ("vehicle", "tool")
ROBUST_SHOULDER_P_B = np.array([0.0, 0.0, 0.283])
"""Where the ROBUST arm's shoulder axes 1-3 meet, in the arm base frame [m] (robust-arm.md)."""
ROBUST_SHOULDER_TO_WRIST_MAX_M = float(np.hypot(0.4315, 0.1455) + 0.42)
"""Largest shoulder-to-wrist-centre distance, elbow stretched [m] (robust-arm.md)."""
ROBUST_WRIST_TO_TOOL_M = 0.132
"""The wrist centre (axes 5-7) lies this far from the tool along the tool's z axis [m]."""


def sea_current(uvms: Uvms, current_W: np.ndarray, landed_altitude_m: float):
    """A disturbance adding ``current_W`` [m/s] to the vehicle's world velocity while the hull
    bottom is more than ``landed_altitude_m`` above the seabed (a landed vehicle holds)."""
    plant = uvms.plant
    v_idx = uvms.vehicle_velocity_indices[3:]
    current_W = np.asarray(current_W, dtype=float)
    body = uvms.vehicle_body
    if not (body.is_floating_base_body() and body.has_quaternion_dofs()):
        raise ValueError(f"sea_current: the vehicle body {body.name()!r} is not a quaternion floating body")
    # The hull point's height from the floating joint's positions [qw qx qy qz x y z] directly: no
    # plant kinematics for one point, every control step.
    i0 = body.floating_positions_start()
    bx, by, bz = (float(c) for c in uvms.hull_bottom_p_V)

    def disturbance(q: np.ndarray, t: float) -> np.ndarray:
        v = np.zeros(plant.num_velocities())
        if not current_W.any():
            return v
        w, x, y, z, px, py, pz = q[i0 : i0 + 7].tolist()
        s = 1.0 / (w * w + x * x + y * y + z * z)  # unit quaternions, up to the integrator's rounding
        p0 = px + s * (
            (w * w + x * x - y * y - z * z) * bx + 2 * (x * y - w * z) * by + 2 * (x * z + w * y) * bz
        )
        p1 = py + s * (
            2 * (x * y + w * z) * bx + (w * w - x * x + y * y - z * z) * by + 2 * (y * z - w * x) * bz
        )
        p2 = pz + s * (
            2 * (x * z - w * y) * bx + 2 * (y * z + w * x) * by + (w * w - x * x - y * y + z * z) * bz
        )
        if p2 - uvms.terrain.height_at_m(p0, p1) > landed_altitude_m:
            v[v_idx] = current_W
        return v

    return disturbance


def uvms_params(scenario: Scenario, uvms: Uvms) -> UvmsParams:
    u = scenario.uvms
    return UvmsParams(
        q_min_rad=uvms.q_min_rad,
        q_max_rad=uvms.q_max_rad,
        joint_buffer_rad=u.joint_limits.buffer_rad,
        joint_gain_1_s=u.joint_limits.gain_1_s,
        joint_max_rate_rad_s=u.joint_limits.max_rate_rad_s,
        h_min_m=u.min_altitude.h_min_m,
        h_buffer_m=u.min_altitude.buffer_m,
        h_gain_1_s=u.min_altitude.gain_1_s,
        h_max_speed_m_s=u.min_altitude.max_speed_m_s,
        vehicle_gain_1_s=u.vehicle_pose.gain_1_s,
        vehicle_max_linear_m_s=u.vehicle_pose.max_linear_m_s,
        vehicle_max_angular_rad_s=u.vehicle_pose.max_angular_rad_s,
        waypoint_tolerance_m=u.navigation_tolerance.position_m,
        waypoint_tolerance_rad=u.navigation_tolerance.orientation_rad,
        transition_time_s=scenario.transition_time_s,
        tilt_max_rad=u.horizontal_attitude.max_rad,
        tilt_buffer_rad=u.horizontal_attitude.buffer_rad,
        tilt_gain_1_s=u.horizontal_attitude.gain_1_s,
        tilt_max_rate_rad_s=u.horizontal_attitude.max_rate_rad_s,
        tilt_beyond_rad=u.horizontal_attitude.beyond_rad,
        align_gain_1_s=u.alignment.gain_1_s,
        align_max_rate_rad_s=u.alignment.max_rate_rad_s,
        align_min_rate_rad_s=u.alignment.min_rate_rad_s,
        align_floor_full_rad=u.alignment.floor_full_rad,
        landing_contact_m=u.landing.contact_altitude_m,
        landing_gain_1_s=u.landing.gain_1_s,
        landing_max_speed_m_s=u.landing.max_speed_m_s,
        landing_gated=u.landing.gated,
        gate_open_rad=u.landing.gate_open_rad,
        gate_closed_rad=u.landing.gate_closed_rad,
        landed_tolerance_m=u.landing.landed_tolerance_m,
        aligned_tolerance_rad=u.landing.aligned_tolerance_rad,
        hold_gain_1_s=u.landing.hold_gain_1_s,
        hold_max_speed_m_s=u.landing.hold_max_speed_m_s,
        workspace=u.workspace.enabled,
        workspace_max_m=u.workspace.max_distance_m,
        workspace_buffer_m=u.workspace.buffer_m,
        workspace_gain_1_s=u.workspace.gain_1_s,
        workspace_max_speed_m_s=u.workspace.max_speed_m_s,
        workspace_beyond_m=u.workspace.beyond_m,
        workspace_gate_band_m=u.workspace.gate_band_m,
        tool_gain_1_s=u.tool_pose.gain_1_s,
        tool_max_linear_m_s=u.tool_pose.max_linear_m_s,
        tool_max_angular_rad_s=u.tool_pose.max_angular_rad_s,
        tool_tolerance_m=u.tool_tolerance.position_m,
        tool_tolerance_rad=u.tool_tolerance.orientation_rad,
        drift_compensation=u.drift_observer.enabled,
        plan=u.plan,
        altitude_max_age_s=u.altimeter.max_age_s,
        altitude_hold_ramp_in_s=u.altimeter.hold_ramp_in_s,
        altitude_hold_ramp_out_s=u.altimeter.hold_ramp_out_s,
    )


def build_uvms_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build the UVMS world and its controller from the scenario."""
    u = scenario.uvms
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    uvms = make_uvms(scene_graph)
    plant = uvms.plant
    q_arm0 = np.asarray(u.q0_rad, dtype=float)
    bad = [j + 1 for j in range(7) if not uvms.q_min_rad[j] <= q_arm0[j] <= uvms.q_max_rad[j]]
    if bad:
        raise ScenarioError(f"uvms.q0_rad: joints {bad} are outside the arm's limits")
    q0 = uvms.positions(np.asarray(u.eta0, dtype=float), q_arm0)
    command_map = VehicleArmCommandMap(
        plant, uvms.vehicle_body, uvms.arm_velocity_indices, uvms.vehicle_velocity_indices
    )
    agent = AgentView(
        "uvms",
        command_map,
        uvms.arm_position_indices,
        {"vehicle": uvms.vehicle_body.body_frame(), "arm_base": uvms.arm_base_frame, "tool": uvms.tool_frame},
        values={
            "altitude_m": "altitude",
            "altitude_age_s": "altitude_age",
            "altitude_resumed_s": "altitude_resumed",
            "drift_m_s": "drift",
        },
    )
    view = PlantView(plant)  # kinematics, integrator and drift observer: the plant once per step
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant,
            [agent],
            {"altitude": 1, "altitude_age": 1, "altitude_resumed": 1, "drift": 3},
            logged_frames=[("uvms", "vehicle"), ("uvms", "tool"), ("uvms", "arm_base")],
            plant_view=view,
        ),
    )
    alt = u.altimeter
    sensor = builder.AddNamedSystem(
        "altimeter",
        AltitudeSensor(
            uvms,
            alt.rate_hz,
            alt.noise_std_m,
            alt.dropout_probability,
            scenario.seed,
            tick_period_s=scenario.dt_s,
            outages_s=alt.outages_s,
            outage_mode=alt.outage_mode,
        ),
    )
    hierarchy, plan = build_mission(
        uvms_params(scenario, uvms), X_WV_from_eta(u.navigation_goal).GetAsMatrix4(), uvms.nodule_p_W
    )
    solver = solver_params(scenario)
    ydot_max = np.concatenate([ROBUST_ARM_QDOT_MAX_RAD_S, [VEHICLE_W_MAX_RAD_S] * 3, [VEHICLE_V_MAX_M_S] * 3])
    controller = builder.AddNamedSystem("tpik", TpikController(hierarchy, 13, ydot_max, solver, TWIST_FRAMES))
    supervisor = builder.AddNamedSystem("supervisor", MissionSupervisor(plan, scenario.dt_s))
    disturbance = sea_current(uvms, np.asarray(u.current_m_s), u.landed_altitude_m)
    integrator = builder.AddNamedSystem(
        "integrator", KinematicIntegrator(plant, command_map, q0, scenario.dt_s, disturbance, view)
    )
    connect_tpik_loop(builder, integrator, kinematics, controller, supervisor, "uvms")
    builder.Connect(integrator.GetOutputPort("q"), sensor.GetInputPort("q"))
    builder.Connect(sensor.GetOutputPort("altitude"), kinematics.GetInputPort("altitude"))
    builder.Connect(sensor.GetOutputPort("age_s"), kinematics.GetInputPort("altitude_age"))
    watch = builder.AddNamedSystem("altimeter_watch", ReadingWatch(alt.max_age_s, scenario.dt_s))
    builder.Connect(sensor.GetOutputPort("altitude"), watch.GetInputPort("altitude"))
    builder.Connect(sensor.GetOutputPort("age_s"), watch.GetInputPort("age_s"))
    builder.Connect(watch.GetOutputPort("resumed_s"), kinematics.GetInputPort("altitude_resumed"))
    observer = builder.AddNamedSystem(
        "drift_observer",
        DriftObserver(
            plant,
            command_map,
            uvms.vehicle_body,
            uvms.vehicle_velocity_indices[3:],
            scenario.dt_s,
            u.drift_observer.time_constant_s,
            view,
        ),
    )
    builder.Connect(integrator.GetOutputPort("q"), observer.GetInputPort("q"))
    builder.Connect(controller.GetOutputPort("ydot"), observer.GetInputPort("ydot"))
    builder.Connect(observer.GetOutputPort("drift"), kinematics.GetInputPort("drift"))
    visualizer = add_visualization(
        builder, plant, scene_graph, integrator.GetOutputPort("q"), meshcat, scenario
    )
    loggers = SentSignals(scenario.dt_s)
    log_loop_signals(loggers, integrator, kinematics, controller, supervisor)
    for name, port in (("altitude", "altitude"), ("altitude_valid", "valid"), ("altitude_age", "age_s")):
        loggers.add(name, sensor.GetOutputPort(port))
    loggers.add("drift", observer.GetOutputPort("drift"))
    loggers.build(builder)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        X_WV0 = X_WV_from_eta(u.eta0)
        meshcat.SetCameraPose(X_WV0.multiply([-6.0, -6.0, 3.0]), X_WV0.multiply([2.0, 0.0, -2.0]))
    return Simulation(
        scenario=scenario,
        diagram=diagram,
        loggers=loggers,
        hierarchies={"tpik": hierarchy},
        monitors={"tpik": controller.layout},
        plan=plan,
        assemble_log=assemble_uvms_log,
        compute_metrics=uvms_metrics,
        visualizer=visualizer,
        meshcat=meshcat,
        extra={
            "uvms": uvms,
            "ydot_max": ydot_max,
            "X_WV_goal": RigidTransform(X_WV_from_eta(u.navigation_goal)),
        },
    )


def assemble_uvms_log(
    sim: Simulation, logs: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, np.ndarray]:
    """Named time series of a UVMS run (keys documented in the README)."""
    uvms = sim.extra["uvms"]
    log = loop_log(sim, logs)
    q = logs["q"][1]
    n = len(log["t"])
    log["eta"] = np.array([uvms.eta_from_positions(qk) for qk in q])
    log["q"] = q[:, uvms.arm_position_indices]
    ydot = logs["ydot"][1]
    log["qdot"] = ydot[:, :7]
    log["nu"] = ydot[:, 7:]
    poses = logs["frame_poses"][1].reshape(n, -1, 4, 4)
    log["X_WV"], log["X_WT"], log["X_WB"] = poses[:, 0], poses[:, 1], poses[:, 2]
    twists = logs["frame_twists"][1].reshape(n, -1, 6)
    log["V_WV"], log["V_WT"] = twists[:, 0], twists[:, 1]
    log["altitude_m"] = logs["altitude"][1][:, 0]
    log["altitude_valid"] = logs["altitude_valid"][1][:, 0]
    log["altitude_age_s"] = logs["altitude_age"][1][:, 0]
    max_age_s = sim.scenario.uvms.altimeter.max_age_s
    log["altitude_stale"] = ~np.isfinite(log["altitude_m"]) | (log["altitude_age_s"] > max_age_s)
    log["drift_m_s"] = logs["drift"][1]
    bottom = np.einsum("nij,j->ni", log["X_WV"][:, :3, :3], uvms.hull_bottom_p_V) + log["X_WV"][:, :3, 3]
    log["true_altitude_m"] = bottom[:, 2] - uvms.terrain.height_m(bottom[:, 0], bottom[:, 1])
    p_N = np.asarray(uvms.nodule_p_W, dtype=float)
    log["p_nodule"] = np.tile(p_N, (n, 1))
    log["misalignment_rad"] = np.array([misalignment_rad(X, p_N) for X in log["X_WV"]])
    log["tool_nodule_distance_m"] = np.linalg.norm(log["X_WT"][:, :3, 3] - p_N, axis=1)
    log["tool_axis_angle_rad"] = np.array([axis_angle_rad(X[:3, 2], TOOL_DOWN_W) for X in log["X_WT"]])
    log["horizontal_attitude_rad"] = np.array([tilt_rad(X[:3, :3]) for X in log["X_WV"]])
    log["workspace_distance_m"] = np.hypot(*(p_N[:2] - log["X_WB"][:, :2, 3]).T)
    return log


def _first(mask: np.ndarray) -> int | None:
    k = np.flatnonzero(mask)
    return int(k[0]) if k.size else None


def _pose_change(X: np.ndarray) -> tuple[float, float]:
    """Largest position [m] and rotation [rad] change of a pose series from its first pose."""
    if len(X) == 0:
        return float("nan"), float("nan")
    dp = float(np.max(np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1)))
    dr = max(float(np.linalg.norm(rotation_log(X[0, :3, :3].T @ Xk[:3, :3]))) for Xk in X)
    return dp, dr


def arm_can_reach(uvms: Uvms, X_WB: np.ndarray, p_WN: np.ndarray) -> bool:
    """Whether the tool can be at ``p_WN`` with its z axis down, the arm base at ``X_WB``: the
    wrist centre (``ROBUST_WRIST_TO_TOOL_M`` above the tool) within the shoulder's reach."""
    p_BN = X_WB[:3, :3].T @ (p_WN - X_WB[:3, 3])
    wrist = p_BN - X_WB[:3, :3].T @ TOOL_DOWN_W * ROBUST_WRIST_TO_TOOL_M
    return bool(np.linalg.norm(wrist - ROBUST_SHOULDER_P_B) <= ROBUST_SHOULDER_TO_WRIST_MAX_M)


def stale_report(log: dict[str, np.ndarray], alt) -> dict:
    """Counts of the stale altimeter samples (NaN, or older than ``max_age_s``): how many, the
    longest stretch [s], and the largest descent of the vehicle within one stretch [m]."""
    stale = np.asarray(log["altitude_stale"], dtype=bool)
    z = log["X_WV"][:, 2, 3]
    dt = float(log["t"][1] - log["t"][0]) if len(log["t"]) > 1 else 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stale.astype(int), [0]])))
    longest, descent = 0, 0.0
    for k0, k1 in zip(edges[::2], edges[1::2], strict=True):
        longest = max(longest, k1 - k0)
        # from the last fresh row before the stretch (the depth the hold starts from)
        zs = z[max(k0 - 1, 0) : k1]
        descent = max(descent, float(zs[0] - np.min(zs)))
    return {
        "outage_mode": alt.outage_mode,
        "outages_s": [list(map(float, w)) for w in alt.outages_s],
        "max_age_s": alt.max_age_s,
        "stale_samples": int(np.count_nonzero(stale)),
        "stale_stretches": int(len(edges) // 2),
        "longest_stale_s": longest * dt,
        "max_descent_while_stale_m": descent,
        "nan_readings": int(np.count_nonzero(~np.isfinite(log["altitude_m"]))),
    }


def uvms_metrics(sim: Simulation, log: dict[str, np.ndarray]) -> dict:
    """Mission 1's summary numbers (the README lists them)."""
    X_goal = sim.extra["X_WV_goal"].GetAsMatrix4()
    uvms = sim.extra["uvms"]
    u = sim.scenario.uvms
    names = list(log["phase_names"])
    phase = log["phase"]
    t = log["t"]
    q = log["q"]
    nav = phase == names.index("safe_navigation")
    if not nav.any():  # started at the waypoint: the switch happened at the first step
        nav[0] = True
    k_nav_end = int(np.flatnonzero(nav)[-1])
    switch_rows = np.flatnonzero(np.diff(phase)) + 1
    if phase[0] != 0:
        switch_rows = np.concatenate([[0], switch_rows])
    X_nav = log["X_WV"][k_nav_end]
    ha = u.horizontal_attitude
    # "after the first transient": from the first instant the tilt is back within its threshold
    k_tilt = _first(log["horizontal_attitude_rad"] <= ha.max_rad)
    metrics = {
        "vehicle_final_error_m": float(np.linalg.norm(X_nav[:3, 3] - X_goal[:3, 3])),
        "vehicle_final_error_rad": float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_nav[:3, :3].T))),
        "min_true_altitude_m": float(np.min(log["true_altitude_m"][nav])),
        "min_altitude_threshold_m": u.min_altitude.h_min_m,
        "min_altitude_floor_m": u.min_altitude.h_min_m - u.min_altitude.buffer_m,
        "joint_limit_margin_rad": float(np.min(np.minimum(q - uvms.q_min_rad, uvms.q_max_rad - q))),
        "joint_limits_respected": bool(np.all((q >= uvms.q_min_rad) & (q <= uvms.q_max_rad))),
        "min_velocity_scale": float(np.min(log["velocity_scale"])),
        "max_horizontal_attitude_rad": float(np.max(log["horizontal_attitude_rad"][k_tilt or 0 :])),
        "horizontal_attitude_threshold_rad": ha.max_rad,
        "switch_times_s": {names[int(phase[k])]: float(t[k]) for k in switch_rows},
        "final_action": names[int(phase[-1])],
        "altimeter": stale_report(log, u.altimeter),
    }
    if "landing" not in names:
        X_end = log["X_WV"][-1]
        metrics["goal"] = goal_report(
            log,
            float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3])),
            float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T))),
        )
        return metrics
    landing = phase == names.index("landing")
    manip = phase >= names.index("fixed_base_manipulation")
    k_touch = _first(landing & (log["true_altitude_m"] <= u.landed_altitude_m))
    k_land_end = int(np.flatnonzero(landing)[-1]) if landing.any() else None
    metrics["landing"] = {
        "gated": u.landing.gated,
        "alignment_gain_1_s": u.alignment.gain_1_s,
        "alignment_min_rate_rad_s": u.alignment.min_rate_rad_s,
        "touchdown_t_s": None if k_touch is None else float(t[k_touch]),
        "landed_misalignment_rad": None if k_touch is None else float(log["misalignment_rad"][k_touch]),
        "landed_misalignment_deg": None
        if k_touch is None
        else float(np.rad2deg(log["misalignment_rad"][k_touch])),
        "misalignment_at_landing_start_deg": None
        if not landing.any()
        else float(np.rad2deg(log["misalignment_rad"][_first(landing)])),
        "misalignment_at_landing_end_deg": None
        if k_land_end is None
        else float(np.rad2deg(log["misalignment_rad"][k_land_end])),
        "max_misalignment_below_0p1m_deg": None
        if not landing.any()
        else float(
            np.rad2deg(
                np.max(
                    np.abs(log["misalignment_rad"][landing & (log["true_altitude_m"] <= 0.1)]), initial=0.0
                )
            )
        ),
        "workspace_task": u.workspace.enabled,
        "workspace_distance_at_touchdown_m": None
        if k_touch is None
        else float(log["workspace_distance_m"][k_touch]),
    }
    if manip.any():
        k0 = _first(manip)
        dp, dr = _pose_change(log["X_WV"][manip])
        metrics["manipulation"] = {
            "start_t_s": float(t[k0]),
            "vehicle_position_change_m": dp,
            "vehicle_rotation_change_rad": dr,
            "vehicle_rotation_change_deg": float(np.rad2deg(dr)),
            "max_vehicle_twist": float(np.max(np.abs(log["nu"][manip]))),
            "nodule_reachable": arm_can_reach(uvms, log["X_WB"][k0], np.asarray(uvms.nodule_p_W)),
            "workspace_distance_m": float(log["workspace_distance_m"][k0]),
        }
    else:
        metrics["manipulation"] = None
    metrics["tool_final_distance_m"] = float(log["tool_nodule_distance_m"][-1])
    metrics["tool_final_axis_angle_deg"] = float(np.rad2deg(log["tool_axis_angle_rad"][-1]))
    metrics["goal"] = goal_report(
        log, metrics["tool_final_distance_m"], float(log["tool_axis_angle_rad"][-1])
    )
    metrics["tool_reached_nodule"] = bool(
        log["tool_nodule_distance_m"][-1] <= 0.01 and log["tool_axis_angle_rad"][-1] <= np.deg2rad(5.0)
    )
    return metrics
