"""Mission 2's diagram: the Panda cell, its kinematics, the 14-DOF TPIK, the supervisor, logs."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from controllers.hierarchy import SolverParams
from controllers.missions.bimanual import ARMS, BimanualParams, build_bimanual
from controllers.missions.cell import GraspGeometry
from controllers.se3 import pose
from diagrams.cell_results import assemble_cell_log, bimanual_metrics
from diagrams.command_map import JointCommandMap
from diagrams.controller import TpikController
from diagrams.integrator import KinematicIntegrator
from diagrams.kinematics import AgentView, Attachment, KinematicsSystem
from diagrams.panda_cell import PANDA_QDOT_MAX_RAD_S, PandaCell, make_panda_cell
from diagrams.scenario import Scenario, ScenarioError
from diagrams.simulation import Simulation, add_visualization, connect_tpik_loop, log_loop_signals
from diagrams.supervisor import MissionSupervisor

__all__ = ["build_bimanual_diagram", "bimanual_params"]

TWIST_FRAMES = ("tool_left", "tool_right", "object_left", "object_right")
"""Frames whose achieved twist ``J ydot`` is logged (``V_WT_left``, ..., ``V_WO``)."""


def bimanual_params(scenario: Scenario, cell: PandaCell) -> BimanualParams:
    c = scenario.cell
    return BimanualParams(
        q_min_rad=cell.q_min_rad("left"),
        q_max_rad=cell.q_max_rad("left"),
        joint_buffer_rad=c.joint_limits.buffer_rad,
        joint_gain_1_s=c.joint_limits.gain_1_s,
        joint_max_rate_rad_s=c.joint_limits.max_rate_rad_s,
        h_min_m=c.min_altitude.h_min_m,
        h_buffer_m=c.min_altitude.buffer_m,
        h_gain_1_s=c.min_altitude.gain_1_s,
        h_max_speed_m_s=c.min_altitude.max_speed_m_s,
        tool_gain_1_s=c.tool_pose.gain_1_s,
        tool_max_linear_m_s=c.tool_pose.max_linear_m_s,
        tool_max_angular_rad_s=c.tool_pose.max_angular_rad_s,
        object_gain_1_s=c.object_pose.gain_1_s,
        object_max_linear_m_s=c.object_pose.max_linear_m_s,
        object_max_angular_rad_s=c.object_pose.max_angular_rad_s,
        rigid_grasp_gain_1_s=c.rigid_grasp_gain_1_s,
        grasp_tolerance_m=c.grasp_tolerance.position_m,
        grasp_tolerance_rad=c.grasp_tolerance.orientation_rad,
        goal_tolerance_m=c.goal_tolerance.position_m,
        goal_tolerance_rad=c.goal_tolerance.orientation_rad,
        transition_time_s=scenario.transition_time_s,
    )


def build_bimanual_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build mission 2 from its scenario: returns the diagram and what the run needs to log."""
    c = scenario.cell
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    X_WO = pose(np.eye(3), np.asarray(c.object_origin_m, dtype=float))
    cell = make_panda_cell(scene_graph, c.object_length_m, RigidTransform(X_WO))
    plant = cell.plant
    q0 = cell.positions(np.asarray(c.q0_left_rad), np.asarray(c.q0_right_rad), RigidTransform(X_WO))
    for arm, q_arm in (("left", c.q0_left_rad), ("right", c.q0_right_rad)):
        lo, hi = cell.q_min_rad(arm), cell.q_max_rad(arm)
        bad = [j + 1 for j in range(7) if not lo[j] <= q_arm[j] <= hi[j]]
        if bad:
            raise ScenarioError(f"cell.q0_{arm}_rad: joints {bad} are outside the Panda's limits")

    arm_v = np.concatenate([cell.arm_velocity_indices(arm) for arm in ARMS])
    arm_q = np.concatenate([cell.arm_position_indices(arm) for arm in ARMS])
    command_map = JointCommandMap(plant, arm_v, tuple(f"qdot_{arm}{j + 1}" for arm in ARMS for j in range(7)))
    agent = AgentView(
        "bimanual",
        command_map,
        arm_q,
        {f"tool_{arm}": cell.tool_frames[arm] for arm in ARMS},
        {f"object_{arm}": (f"tool_{arm}", f"X_TO_{arm}") for arm in ARMS},
    )
    logged = [("bimanual", "tool_left"), ("bimanual", "tool_right"), ("bimanual", "object_left")]
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant,
            [agent],
            logged_frames=logged,
            attachment=Attachment("object", "bimanual", "object_left", "X_TO_left"),
        ),
    )
    snap0 = kinematics.snapshot(q0, 0.0, "bimanual", {})
    X_WT0 = {arm: snap0.frame(f"tool_{arm}").X_WF for arm in ARMS}
    grasp = GraspGeometry(X_WO, c.object_length_m, np.deg2rad(c.grasp_tilt_deg))
    X_WO_goal = pose(X_WO[:3, :3], np.asarray(c.object_goal_m, dtype=float))
    params = bimanual_params(scenario, cell)
    hierarchy, plan = build_bimanual(params, grasp, X_WT0, X_WO_goal)

    solver = SolverParams(scenario.solver.lam, scenario.solver.threshold, scenario.solver.eta)
    ydot_max = np.concatenate([PANDA_QDOT_MAX_RAD_S, PANDA_QDOT_MAX_RAD_S])
    controller = builder.AddNamedSystem("tpik", TpikController(hierarchy, 14, ydot_max, solver, TWIST_FRAMES))
    supervisor = builder.AddNamedSystem("supervisor", MissionSupervisor(plan, scenario.dt_s))
    integrator = builder.AddNamedSystem(
        "integrator", KinematicIntegrator(plant, command_map, q0, scenario.dt_s)
    )

    connect_tpik_loop(builder, integrator, kinematics, controller, supervisor, "bimanual")
    visualizer = add_visualization(
        builder, plant, scene_graph, kinematics.GetOutputPort("scene_q"), meshcat, scenario
    )
    loggers = log_loop_signals(builder, scenario.dt_s, integrator, kinematics, controller, supervisor)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        meshcat.SetCameraPose([1.9, -1.7, 1.3], [0.55, 0.0, 0.35])
    return Simulation(
        scenario=scenario,
        diagram=diagram,
        loggers=loggers,
        hierarchies={"tpik": hierarchy},
        monitors={"tpik": controller.layout},
        plan=plan,
        assemble_log=assemble_cell_log,
        compute_metrics=bimanual_metrics,
        visualizer=visualizer,
        meshcat=meshcat,
        extra={
            "cell": cell,
            "arm_q": arm_q,
            "logged_frames": logged,
            "X_WO0": X_WO,
            "X_WO_goal": X_WO_goal,
            "tool_goals": {arm: hierarchy.tasks[f"tool_pose_{arm}"].X_WG for arm in ARMS},
            "ydot_max": ydot_max,
        },
    )
