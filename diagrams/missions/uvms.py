"""Mission 1's diagram: the UVMS plant, its sensors, the current and the seabed contact, its TPIK,
supervisor, logs and metrics."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from controllers.missions.uvms import TOOL_DOWN_W, UvmsParams, build_mission
from controllers.se3 import rotation_log
from controllers.tasks.hull_clearance import HullClearanceEstimate
from controllers.tasks.point_tasks import axis_angle_rad
from controllers.tasks.vehicle_tasks import misalignment_rad, tilt_rad
from diagrams.missions.uvms_motion import (
    add_uvms_motion,
    assemble_dynamics_log,
    dynamics_metrics,
    is_dynamic,
    log_dynamics,
)
from diagrams.plants.hull_contact import ContactParams, HullContact, SeaWorld
from diagrams.plants.hull_sensors import ContactSwitch, MultiBeamSensor
from diagrams.plants.range_sensor import AltitudeSensor
from diagrams.plants.terrain import NODULE_RADIUS_M
from diagrams.plants.uvms import (
    HULL_CENTRE_V,
    HULL_SIZE_M,
    ROBUST_ARM_QDOT_MAX_RAD_S,
    VEHICLE_V_MAX_M_S,
    VEHICLE_W_MAX_RAD_S,
    Uvms,
    X_WV_from_eta,
    make_uvms,
    p_VB,
)
from diagrams.results import goal_report, loop_log
from diagrams.scenario import Scenario, ScenarioError, uvms_terrain
from diagrams.scene_views import set_opening_view, uvms_view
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


def tool_goal_W(uvms: Uvms) -> np.ndarray:
    """The tool's goal [m]: the top of the nodule's sphere (the tool tip touching it)."""
    return np.asarray(uvms.nodule_p_W, dtype=float) + np.array([0.0, 0.0, NODULE_RADIUS_M])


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
        landing_target_m=u.landing.target_clearance_m,
        landing_gain_1_s=u.landing.gain_1_s,
        landing_max_speed_m_s=u.landing.max_speed_m_s,
        landing_gated=u.landing.gated,
        landing_attitude=u.landing.attitude,
        gate_open_rad=u.landing.gate_open_rad,
        gate_closed_rad=u.landing.gate_closed_rad,
        aligned_tolerance_rad=u.landing.aligned_tolerance_rad,
        settled_drift_m_s=u.landing.settled_drift_m_s,
        min_altitude_until_descent=u.landing.min_altitude_until_descent,
        beam_origins_V=tuple(tuple(b.origin_m) for b in u.range_beams.beams),
        beam_max_age_s=u.range_beams.max_age_s,
        hull_size_m=tuple(float(c) for c in HULL_SIZE_M),
        hull_centre_V=tuple(float(c) for c in HULL_CENTRE_V),
        hold_gain_1_s=u.landing.hold_gain_1_s,
        hold_max_speed_m_s=u.landing.hold_max_speed_m_s,
        workspace=u.workspace.enabled,
        workspace_max_m=u.workspace.max_distance_m,
        workspace_lever_m=float(np.hypot(*(X_WV_from_eta(u.navigation_goal).rotation().matrix() @ p_VB)[:2])),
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
        landing_settle=is_dynamic(scenario),
    )


def build_uvms_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build the UVMS world and its controller from the scenario."""
    u = scenario.uvms
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    uvms = make_uvms(scene_graph, uvms_terrain(u))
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
            "beam_range_m": "beam_range",
            "beam_age_s": "beam_age",
            "hull_touching": "hull_touching",
            "hull_touching_s": "hull_touching_s",
            **({"hull_settled": "hull_settled"} if is_dynamic(scenario) else {}),
        },
    )
    n_beams = len(u.range_beams.beams)
    view = PlantView(plant)  # kinematics, integrator and drift observer: the plant once per step
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant,
            [agent],
            {
                "altitude": 1,
                "altitude_age": 1,
                "altitude_resumed": 1,
                "drift": 3,
                "beam_range": n_beams,
                "beam_age": n_beams,
                "hull_touching": 1,
                "hull_touching_s": 1,
                **({"hull_settled": 1} if is_dynamic(scenario) else {}),
            },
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
    beams = builder.AddNamedSystem(
        "range_beams",
        MultiBeamSensor(
            uvms,
            [b.origin_m for b in u.range_beams.beams],
            [b.rate_hz for b in u.range_beams.beams],
            scenario.dt_s,
            u.range_beams.noise_std_m,
            scenario.seed,
        ),
    )
    c = u.contact
    contact = HullContact(
        uvms.terrain,
        HULL_SIZE_M,
        ContactParams(c.friction_coefficient, c.submerged_weight_n, c.linear_drag_n_s_m, c.tolerance_m),
        HULL_CENTRE_V,
    )
    switch = builder.AddNamedSystem("contact_switch", ContactSwitch(uvms, contact, scenario.dt_s))
    hierarchy, plan = build_mission(
        uvms_params(scenario, uvms),
        X_WV_from_eta(u.navigation_goal).GetAsMatrix4(),
        uvms.nodule_p_W,
        tool_goal_W(uvms),
    )
    solver = solver_params(scenario)
    ydot_max = np.concatenate([ROBUST_ARM_QDOT_MAX_RAD_S, [VEHICLE_W_MAX_RAD_S] * 3, [VEHICLE_V_MAX_M_S] * 3])
    controller = builder.AddNamedSystem("tpik", TpikController(hierarchy, 13, ydot_max, solver, TWIST_FRAMES))
    supervisor = builder.AddNamedSystem("supervisor", MissionSupervisor(plan, scenario.dt_s))
    world = SeaWorld(contact, u.current_m_s, uvms.vehicle_position_indices, uvms.vehicle_velocity_indices)
    integrator = add_uvms_motion(builder, scenario, uvms, command_map, q0, view, world, contact)
    connect_tpik_loop(builder, integrator, kinematics, controller, supervisor, "uvms")
    builder.Connect(integrator.GetOutputPort("q"), sensor.GetInputPort("q"))
    builder.Connect(integrator.GetOutputPort("q"), beams.GetInputPort("q"))
    builder.Connect(integrator.GetOutputPort("q"), switch.GetInputPort("q"))
    builder.Connect(beams.GetOutputPort("range_m"), kinematics.GetInputPort("beam_range"))
    builder.Connect(beams.GetOutputPort("age_s"), kinematics.GetInputPort("beam_age"))
    if is_dynamic(scenario):  # the skids' switch: their load, and the settle watch, from the plant
        for port in ("hull_touching", "hull_touching_s", "hull_settled"):
            builder.Connect(integrator.GetOutputPort(port), kinematics.GetInputPort(port))
    else:
        builder.Connect(switch.GetOutputPort("touching"), kinematics.GetInputPort("hull_touching"))
        builder.Connect(switch.GetOutputPort("closed_s"), kinematics.GetInputPort("hull_touching_s"))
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
            contact=True,
        ),
    )
    in_contact = builder.AddNamedSystem("in_contact", Demultiplexer([3, 1, 1]))
    builder.Connect(integrator.GetOutputPort("world"), in_contact.get_input_port())
    builder.Connect(in_contact.get_output_port(1), observer.GetInputPort("in_contact"))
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
    loggers.add("world", integrator.GetOutputPort("world"))
    loggers.add("beam_range", beams.GetOutputPort("range_m"))
    loggers.add("beam_age", beams.GetOutputPort("age_s"))
    log_dynamics(integrator, loggers)
    loggers.build(builder)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        set_opening_view(meshcat, uvms_view(uvms, q0, "opening"))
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
            "clearance": HullClearanceEstimate(
                "vehicle",
                "beam_range_m",
                "beam_age_s",
                [b.origin_m for b in u.range_beams.beams],
                HULL_SIZE_M,
                u.range_beams.max_age_s,
                HULL_CENTRE_V,
            ),
            "contact": contact,
            **({"dynamic_uvms": integrator.dynamic_uvms} if is_dynamic(scenario) else {}),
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
    world = logs["world"][1]
    log["current_m_s"] = world[:, :3]
    log["in_contact"] = world[:, 3]
    log["hull_clearance_m"] = world[:, 4]
    log["beam_range_m"] = logs["beam_range"][1]
    log["beam_age_s"] = logs["beam_age"][1]
    log["predicted_clearance_m"] = sim.extra["clearance"].clearance_rows_m(
        log["X_WV"], log["beam_range_m"], log["beam_age_s"]
    )
    bottom = np.einsum("nij,j->ni", log["X_WV"][:, :3, :3], uvms.hull_bottom_p_V) + log["X_WV"][:, :3, 3]
    log["true_altitude_m"] = bottom[:, 2] - uvms.terrain.height_m(bottom[:, 0], bottom[:, 1])
    p_N = np.asarray(uvms.nodule_p_W, dtype=float)
    log["p_nodule"] = np.tile(p_N, (n, 1))
    p_G = tool_goal_W(uvms)
    log["p_tool_goal"] = np.tile(p_G, (n, 1))
    log["misalignment_rad"] = np.array([misalignment_rad(X, p_N) for X in log["X_WV"]])
    log["tool_goal_distance_m"] = np.linalg.norm(log["X_WT"][:, :3, 3] - p_G, axis=1)
    log["tool_axis_angle_rad"] = np.array([axis_angle_rad(X[:3, 2], TOOL_DOWN_W) for X in log["X_WT"]])
    log["horizontal_attitude_rad"] = np.array([tilt_rad(X[:3, :3]) for X in log["X_WV"]])
    log["workspace_distance_m"] = np.hypot(*(p_N[:2] - log["X_WB"][:, :2, 3]).T)
    assemble_dynamics_log(sim, logs, log)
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
    # The pose that met the switch condition is the next action's first row (the last row of the run
    # when navigation never ended).
    k_nav_switch = min(k_nav_end + 1, len(t) - 1)
    switch_rows = np.flatnonzero(np.diff(phase)) + 1
    if phase[0] != 0:
        switch_rows = np.concatenate([[0], switch_rows])
    X_nav = log["X_WV"][k_nav_switch]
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
        "max_activation": {
            name: float(np.max(log[f"A/{name}"], initial=0.0))
            for name in ("min_altitude", "landing_min_altitude", "horizontal_attitude")
            if f"A/{name}" in log
        },
        "min_true_altitude_m_all": float(np.min(log["true_altitude_m"])),
        "min_hull_clearance_m": float(np.min(log["hull_clearance_m"])),
        "final_horizontal_attitude_rad": float(log["horizontal_attitude_rad"][-1]),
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
    manip = (
        phase >= names.index("fixed_base_manipulation")
        if "fixed_base_manipulation" in names
        else np.zeros(len(t), bool)
    )
    touching = log["hull_clearance_m"] <= u.contact.tolerance_m
    if "contact_force_n" in log:  # dynamic: touchdown is the skids' first load (one touchdown for all)
        touching = log["contact_force_n"] > 0.0
    k_touch = _first(touching & (phase >= names.index("landing")))
    k_land_end = int(np.flatnonzero(landing)[-1]) if landing.any() else None
    k_land_switch = None if k_land_end is None or k_land_end + 1 >= len(t) else k_land_end + 1
    mis_deg = np.rad2deg(log["misalignment_rad"])
    metrics["landing"] = {
        "gated": u.landing.gated,
        "alignment_gain_1_s": u.alignment.gain_1_s,
        "alignment_min_rate_rad_s": u.alignment.min_rate_rad_s,
        "touchdown_t_s": None if k_touch is None else float(t[k_touch]),
        "time_to_land_s": None
        if k_touch is None or not landing.any()
        else float(t[k_touch] - t[_first(landing)]),
        "landed_misalignment_rad": None if k_touch is None else float(log["misalignment_rad"][k_touch]),
        "landed_misalignment_deg": None if k_touch is None else float(mis_deg[k_touch]),
        "landed_aligned": None
        if k_touch is None
        else bool(abs(log["misalignment_rad"][k_touch]) <= u.landing.aligned_tolerance_rad),
        "misalignment_at_landing_start_deg": None if not landing.any() else float(mis_deg[_first(landing)]),
        "misalignment_at_landing_end_deg": None if k_land_end is None else float(mis_deg[k_land_end]),
        "max_landed_misalignment_deg": None if k_touch is None else float(np.max(np.abs(mis_deg[k_touch:]))),
        "hull_clearance_at_landing_end_m": None
        if k_land_switch is None
        else float(log["hull_clearance_m"][k_land_switch]),
        "predicted_clearance_at_landing_end_m": None
        if k_land_switch is None
        else float(log["predicted_clearance_m"][k_land_switch]),
        "workspace_task": u.workspace.enabled,
        "workspace_distance_at_touchdown_m": None
        if k_touch is None
        else float(log["workspace_distance_m"][k_touch]),
    }
    metrics["current_m_s"] = [float(c) for c in u.current_m_s]
    if k_touch is not None:
        dp, dr = _pose_change(log["X_WV"][k_touch:])
        metrics["landed"] = {
            "from_t_s": float(t[k_touch]),
            "vehicle_position_change_m": dp,
            "vehicle_rotation_change_deg": float(np.rad2deg(dr)),
            "in_contact_fraction": float(np.mean(log["in_contact"][k_touch:] > 0.5)),
            "max_misalignment_deg": float(np.max(np.abs(mis_deg[k_touch:]))),
        }
    else:
        metrics["landed"] = None
    if manip.any():
        k0 = _first(manip)
        dp, dr = _pose_change(log["X_WV"][manip])
        current = np.linalg.norm(log["current_m_s"][manip], axis=1)
        metrics["manipulation"] = {
            "start_t_s": float(t[k0]),
            "vehicle_position_change_m": dp,
            "vehicle_rotation_change_rad": dr,
            "vehicle_rotation_change_deg": float(np.rad2deg(dr)),
            "max_vehicle_twist": float(np.max(np.abs(log["nu"][manip]))),
            "nodule_reachable": arm_can_reach(uvms, log["X_WB"][k0], tool_goal_W(uvms)),
            "workspace_distance_m": float(log["workspace_distance_m"][k0]),
            "misalignment_at_start_deg": float(mis_deg[k0]),
            "current_on_fraction": float(np.mean(current >= 0.05)),
            "min_current_m_s": float(np.min(current)),
        }
    else:
        metrics["manipulation"] = None
    if "fixed_base_manipulation" not in names:  # the landing plan: its goal is the touchdown
        metrics["goal"] = goal_report(
            log, float(log["hull_clearance_m"][-1]), float(abs(log["misalignment_rad"][-1]))
        )
        return metrics
    if is_dynamic(sim.scenario):
        metrics["dynamics"] = dynamics_metrics(sim, log, k_touch)
    metrics["tool_final_distance_m"] = float(log["tool_goal_distance_m"][-1])
    metrics["tool_final_axis_angle_deg"] = float(np.rad2deg(log["tool_axis_angle_rad"][-1]))
    metrics["goal"] = goal_report(
        log, metrics["tool_final_distance_m"], float(log["tool_axis_angle_rad"][-1])
    )
    metrics["tool_reached_nodule"] = bool(
        log["tool_goal_distance_m"][-1] <= 0.01 and log["tool_axis_angle_rad"][-1] <= np.deg2rad(5.0)
    )
    return metrics
