"""Mission 1's diagram: the UVMS plant, altimeter, sea current, its TPIK, supervisor and logs.

This first version flies the safe-navigation action (waypoint with minimum altitude and the
arm's joint limits) and then stops; mission 1's landing and manipulation actions extend the
same hierarchy.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from controllers.hierarchy import SolverParams
from controllers.missions.uvms import UvmsParams, build_navigation
from controllers.se3 import rotation_log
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
from diagrams.simulation import Simulation, add_visualization, connect_tpik_loop, log_loop_signals, log_sent
from diagrams.systems.command_map import VehicleArmCommandMap
from diagrams.systems.controller import TpikController
from diagrams.systems.integrator import KinematicIntegrator
from diagrams.systems.kinematics import AgentView, KinematicsSystem
from diagrams.systems.supervisor import MissionSupervisor

TWIST_FRAMES = ("vehicle", "tool")


def sea_current(uvms: Uvms, current_W: np.ndarray, landed_altitude_m: float):
    """A disturbance adding ``current_W`` [m/s] to the vehicle's world velocity while the hull
    bottom is more than ``landed_altitude_m`` above the seabed (a landed vehicle holds)."""
    plant = uvms.plant
    ctx = plant.CreateDefaultContext()
    v_idx = uvms.vehicle_velocity_indices[3:]
    current_W = np.asarray(current_W, dtype=float)

    def disturbance(q: np.ndarray, t: float) -> np.ndarray:
        v = np.zeros(plant.num_velocities())
        if not current_W.any():
            return v
        plant.SetPositions(ctx, q)
        p = plant.EvalBodyPoseInWorld(ctx, uvms.vehicle_body).multiply(uvms.hull_bottom_p_V)
        if p[2] - uvms.terrain.height_m(p[0], p[1]) > landed_altitude_m:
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
        {"vehicle": uvms.vehicle_body.body_frame(), "tool": uvms.tool_frame},
        values={"altitude_m": "altitude"},
    )
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant, [agent], {"altitude": 1}, logged_frames=[("uvms", "vehicle"), ("uvms", "tool")]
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
        ),
    )
    hierarchy, plan = build_navigation(
        uvms_params(scenario, uvms), X_WV_from_eta(u.navigation_goal).GetAsMatrix4()
    )
    solver = SolverParams(scenario.solver.lam, scenario.solver.threshold, scenario.solver.eta)
    ydot_max = np.concatenate([ROBUST_ARM_QDOT_MAX_RAD_S, [VEHICLE_W_MAX_RAD_S] * 3, [VEHICLE_V_MAX_M_S] * 3])
    controller = builder.AddNamedSystem("tpik", TpikController(hierarchy, 13, ydot_max, solver, TWIST_FRAMES))
    supervisor = builder.AddNamedSystem("supervisor", MissionSupervisor(plan, scenario.dt_s))
    disturbance = sea_current(uvms, np.asarray(u.current_m_s), u.landed_altitude_m)
    integrator = builder.AddNamedSystem(
        "integrator", KinematicIntegrator(plant, command_map, q0, scenario.dt_s, disturbance)
    )
    connect_tpik_loop(builder, integrator, kinematics, controller, supervisor, "uvms")
    builder.Connect(integrator.GetOutputPort("q"), sensor.GetInputPort("q"))
    builder.Connect(sensor.GetOutputPort("altitude"), kinematics.GetInputPort("altitude"))
    visualizer = add_visualization(
        builder, plant, scene_graph, integrator.GetOutputPort("q"), meshcat, scenario
    )
    loggers = log_loop_signals(builder, scenario.dt_s, integrator, kinematics, controller, supervisor)
    for name, port in (("altitude", "altitude"), ("altitude_valid", "valid")):
        loggers[name] = log_sent(builder, sensor.GetOutputPort(port), scenario.dt_s, name)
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
    log["X_WV"], log["X_WT"] = poses[:, 0], poses[:, 1]
    twists = logs["frame_twists"][1].reshape(n, -1, 6)
    log["V_WV"], log["V_WT"] = twists[:, 0], twists[:, 1]
    log["altitude_m"] = logs["altitude"][1][:, 0]
    log["altitude_valid"] = logs["altitude_valid"][1][:, 0]
    bottom = np.einsum("nij,j->ni", log["X_WV"][:, :3, :3], uvms.hull_bottom_p_V) + log["X_WV"][:, :3, 3]
    log["true_altitude_m"] = bottom[:, 2] - uvms.terrain.height_m(bottom[:, 0], bottom[:, 1])
    return log


def uvms_metrics(sim: Simulation, log: dict[str, np.ndarray]) -> dict:
    X_goal = sim.extra["X_WV_goal"].GetAsMatrix4()
    X_end = log["X_WV"][-1]
    q = log["q"]
    uvms = sim.extra["uvms"]
    error_m = float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3]))
    error_rad = float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T)))
    return {
        "goal": goal_report(log, error_m, error_rad),
        "vehicle_final_error_m": error_m,
        "vehicle_final_error_rad": error_rad,
        "min_true_altitude_m": float(np.min(log["true_altitude_m"])),
        "joint_limit_margin_rad": float(np.min(np.minimum(q - uvms.q_min_rad, uvms.q_max_rad - q))),
        "min_velocity_scale": float(np.min(log["velocity_scale"])),
    }
