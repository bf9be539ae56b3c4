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
from pydrake.systems.primitives import LogVectorOutput

from controllers.hierarchy import Action, SolverParams, UnifiedHierarchy
from controllers.mission import MissionPlan, Switch
from controllers.se3 import pose_error
from controllers.tasks import FramePoseTask, JointLimitsTask, JointVelocityZeroTask, MinAltitudeTask
from diagrams.command_map import VehicleArmCommandMap
from diagrams.controller import TpikController
from diagrams.integrator import KinematicIntegrator
from diagrams.kinematics import AgentView, KinematicsSystem
from diagrams.range_sensor import AltitudeSensor
from diagrams.scenario import Scenario, ScenarioError
from diagrams.simulation import Simulation, add_visualization, connect_tpik_loop, log_loop_signals
from diagrams.supervisor import MissionSupervisor
from diagrams.uvms import (
    ROBUST_ARM_QDOT_MAX_RAD_S,
    VEHICLE_V_MAX_M_S,
    VEHICLE_W_MAX_RAD_S,
    Uvms,
    X_WV_from_eta,
    make_uvms,
)
from diagrams.uvms_results import assemble_uvms_log, uvms_metrics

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


def build_navigation(scenario: Scenario, uvms: Uvms) -> tuple[UnifiedHierarchy, MissionPlan]:
    u = scenario.uvms
    n = 13
    goal = X_WV_from_eta(u.navigation_goal).GetAsMatrix4()
    ma = u.min_altitude
    min_altitude = MinAltitudeTask(
        "min_altitude",
        "vehicle",
        ma.h_min_m,
        ma.buffer_m,
        0.0,
        ma.gain_1_s,
        ma.max_speed_m_s,
        altitude_value="altitude_m",
    )
    jl = u.joint_limits
    joint_limits = JointLimitsTask(
        "joint_limits",
        np.arange(7),
        uvms.q_min_rad,
        uvms.q_max_rad,
        n,
        jl.buffer_rad,
        jl.gain_1_s,
        jl.max_rate_rad_s,
    )
    vp = u.vehicle_pose
    vehicle_pose = FramePoseTask(
        "vehicle_pose", "vehicle", goal, vp.gain_1_s, vp.max_linear_m_s, vp.max_angular_rad_s
    )
    stop = JointVelocityZeroTask("stop", n)
    hierarchy = UnifiedHierarchy(
        [[min_altitude], [joint_limits], [vehicle_pose], [stop]],
        [
            Action("navigate", ("min_altitude", "joint_limits", "vehicle_pose")),
            Action("end", ("min_altitude", "stop")),
        ],
        scenario.transition_time_s,
    )
    tol = u.navigation_tolerance

    def at_waypoint(s, memory) -> bool:
        e = pose_error(s.frame("vehicle").X_WF, goal)
        return bool(np.linalg.norm(e[3:]) <= tol.position_m and np.linalg.norm(e[:3]) <= tol.orientation_rad)

    plan = MissionPlan(
        ("navigate", "end"), [Switch("navigate", "end", at_waypoint, "vehicle at the waypoint")]
    )
    return hierarchy, plan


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
    hierarchy, plan = build_navigation(scenario, uvms)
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
    loggers["altitude"] = LogVectorOutput(sensor.GetOutputPort("altitude"), builder, scenario.dt_s)
    loggers["altitude_valid"] = LogVectorOutput(sensor.GetOutputPort("valid"), builder, scenario.dt_s)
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
