"""Mission 2's diagram (the Panda cell, its 14-DOF TPIK, supervisor and logs), its log and its metrics."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from controllers.missions.bimanual import ARMS, STALL_ACTION, STALL_FRAME, BimanualParams, build_bimanual
from controllers.missions.cell import GraspGeometry
from controllers.se3 import inverse, pose, rotation_log
from diagrams.missions.cell_motion import (
    add_cell_motion,
    assemble_dynamics_log,
    carried_in_scene,
    connect_and_log,
    dynamics_metrics,
)
from diagrams.plants.panda_cell import (
    PANDA_QDOT_MAX_RAD_S,
    PandaCell,
    make_panda_cell,
)
from diagrams.results import goal_report, loop_log
from diagrams.scenario import Scenario, ScenarioError
from diagrams.scene_views import cell_view, set_opening_view
from diagrams.simulation import (
    SentSignals,
    Simulation,
    add_visualization,
    connect_tpik_loop,
    log_loop_signals,
    solver_params,
)
from diagrams.systems.command_map import JointCommandMap
from diagrams.systems.controller import TpikController
from diagrams.systems.kinematics import AgentView, Attachment, KinematicsSystem
from diagrams.systems.plant_view import PlantView
from diagrams.systems.supervisor import MissionSupervisor, StallRule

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
        joint_aim_beyond_rad=c.joint_limits.aim_beyond_rad,
        h_min_m=c.min_altitude.h_min_m,
        h_buffer_m=c.min_altitude.buffer_m,
        h_gain_1_s=c.min_altitude.gain_1_s,
        h_max_speed_m_s=c.min_altitude.max_speed_m_s,
        h_aim_beyond_m=c.min_altitude.aim_beyond_m,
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


def make_cell_from_scenario(
    scenario: Scenario, scene_graph: SceneGraph
) -> tuple[PandaCell, np.ndarray, np.ndarray]:
    """The cell of missions 2 and 3 with the bar at ``cell.object_origin_m``: the cell, the bar's
    pose ``X_WO`` and the plant's initial positions (each arm's ``q0`` checked against its limits)."""
    c = scenario.cell
    X_WO = pose(np.eye(3), np.asarray(c.object_origin_m, dtype=float))
    cell = make_panda_cell(scene_graph, c.object_length_m, RigidTransform(X_WO))
    q0 = cell.positions(np.asarray(c.q0_left_rad), np.asarray(c.q0_right_rad), RigidTransform(X_WO))
    for arm, q_arm in (("left", c.q0_left_rad), ("right", c.q0_right_rad)):
        lo, hi = cell.q_min_rad(arm), cell.q_max_rad(arm)
        bad = [j + 1 for j in range(7) if not lo[j] <= q_arm[j] <= hi[j]]
        if bad:
            raise ScenarioError(f"cell.q0_{arm}_rad: joints {bad} are outside the Panda's limits")
    return cell, X_WO, q0


def grasp_and_goal(scenario: Scenario, X_WO: np.ndarray) -> tuple[GraspGeometry, np.ndarray]:
    """The bar's grasp geometry at ``X_WO`` and its goal pose ``X_WO_goal`` (same orientation,
    at ``cell.object_goal_m``), shared by missions 2 and 3."""
    c = scenario.cell
    grasp = GraspGeometry(X_WO, c.object_length_m, np.deg2rad(c.grasp_tilt_deg))
    return grasp, pose(X_WO[:3, :3], np.asarray(c.object_goal_m, dtype=float))


def build_bimanual_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build mission 2 from its scenario: returns the diagram and what the run needs to log."""
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    cell, X_WO, q0 = make_cell_from_scenario(scenario, scene_graph)
    plant = cell.plant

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
    view = PlantView(plant)  # kinematics and integrator: the plant once per step
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant,
            [agent],
            logged_frames=logged,
            plant_view=view,
            attachment=carried_in_scene(
                scenario, Attachment("object", "bimanual", "object_left", "X_TO_left")
            ),
        ),
    )
    snap0 = kinematics.snapshot(q0, 0.0, "bimanual", {})
    X_WT0 = {arm: snap0.frame(f"tool_{arm}").X_WF for arm in ARMS}
    grasp, X_WO_goal = grasp_and_goal(scenario, X_WO)
    params = bimanual_params(scenario, cell)
    hierarchy, plan = build_bimanual(params, grasp, X_WT0, X_WO_goal)

    solver = solver_params(scenario)
    ydot_max = np.concatenate([PANDA_QDOT_MAX_RAD_S, PANDA_QDOT_MAX_RAD_S])
    controller = builder.AddNamedSystem("tpik", TpikController(hierarchy, 14, ydot_max, solver, TWIST_FRAMES))
    stall = StallRule(
        STALL_ACTION, STALL_FRAME, scenario.bimanual.stall_distance_m, scenario.bimanual.stall_time_s
    )
    supervisor = builder.AddNamedSystem(
        "supervisor", MissionSupervisor(plan, scenario.dt_s, stall, scenario.transition_time_s)
    )
    integrator = add_cell_motion(builder, scenario, cell, command_map, q0, X_WO, view)

    connect_tpik_loop(builder, integrator, kinematics, controller, supervisor, "bimanual")
    visualizer = add_visualization(
        builder, plant, scene_graph, kinematics.GetOutputPort("scene_q"), meshcat, scenario
    )
    loggers = SentSignals(scenario.dt_s)
    log_loop_signals(loggers, integrator, kinematics, controller, supervisor)
    connect_and_log(builder, integrator, supervisor.GetOutputPort("mission_state"), loggers)
    loggers.build(builder)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        set_opening_view(meshcat, cell_view(cell, q0, "opening"))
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


SAFETY_PREFIXES = ("joint_limits", "min_altitude")


def assemble_cell_log(
    sim: Simulation, logs: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, np.ndarray]:
    """Named time series of a cell run (keys documented in the README)."""
    cell = sim.extra["cell"]
    log = loop_log(sim, logs)
    q = logs["q"][1]
    n = len(log["t"])
    for arm in ("left", "right"):
        log[f"q_{arm}"] = q[:, cell.arm_position_indices(arm)]
    ydot = logs["ydot"][1]
    log["qdot_left"], log["qdot_right"] = ydot[:, :7], ydot[:, 7:]

    poses = logs["frame_poses"][1].reshape(n, -1, 4, 4)
    names = [frame for _, frame in sim.extra["logged_frames"]]
    X = {name: poses[:, i] for i, name in enumerate(names)}
    log["X_WT_left"], log["X_WT_right"] = X["tool_left"], X["tool_right"]
    X_WO = X["object_left"].copy()
    X_WO[np.isnan(X_WO[:, 0, 0])] = sim.extra["X_WO0"]
    log["X_WO"] = X_WO
    log["tool_height_left_m"] = log["X_WT_left"][:, 2, 3]
    log["tool_height_right_m"] = log["X_WT_right"][:, 2, 3]

    twists = logs["frame_twists"][1].reshape(n, -1, 6)
    twist_names = ("V_WT_left", "V_WT_right", "V_WO", "V_WO_right")
    for i, key in enumerate(twist_names):
        log[key] = twists[:, i]
    log["V_WO_desired"] = log["xdot/object_pose"]

    # The rigid constraint's error: change of the tools' relative pose since the grasp.
    grasped = np.flatnonzero(~np.isnan(X["object_left"][:, 0, 0]))
    err_m = np.full(n, np.nan)
    err_rad = np.full(n, np.nan)
    if grasped.size:
        k0 = grasped[0]
        X_LR = np.einsum("nij,njk->nik", np.linalg.inv(log["X_WT_left"]), log["X_WT_right"])
        X_LR0_inv = inverse(X_LR[k0])
        for k in range(k0, n):
            D = X_LR0_inv @ X_LR[k]
            err_m[k] = np.linalg.norm(D[:3, 3])
            err_rad[k] = np.linalg.norm(rotation_log(D[:3, :3]))
    log["rigid_error_m"] = err_m
    log["rigid_error_rad"] = err_rad
    log["tool_distance_m"] = np.linalg.norm(log["X_WT_left"][:, :3, 3] - log["X_WT_right"][:, :3, 3], axis=1)
    assemble_dynamics_log(sim, logs, log)
    return log


def _phase_mask(log, name: str) -> np.ndarray:
    return log["phase"] == list(log["phase_names"]).index(name)


def safety_report(
    log: dict[str, np.ndarray], mask: np.ndarray, dt: float, row_labels: dict[str, tuple]
) -> list[dict]:
    """Per safety-task row: peak activation and time spent above 0.5 [s] within ``mask``."""
    rows = []
    for key in sorted(k for k in log if k.startswith("A/") and k[2:].startswith(SAFETY_PREFIXES)):
        task = key[2:]
        A = log[key][mask]
        if A.size == 0:
            continue
        for j in range(A.shape[1]):
            peak = float(np.max(A[:, j]))
            if peak > 0.0:
                rows.append(
                    {
                        "task": task,
                        "row": row_labels[task][j],
                        "max_activation": peak,
                        "time_above_half_s": float(np.sum(A[:, j] > 0.5) * dt),
                    }
                )
    return rows


def command_continuity(log: dict[str, np.ndarray], ydot: np.ndarray, labels: tuple[str, ...]) -> dict:
    """The largest change of the sent command between two steps [rad/s]: how large, when (the
    time of the step that sent the new command), in which action and joint; and the median."""
    names = list(log["phase_names"])
    if len(ydot) < 2:
        return {"max_step_change_rad_s": 0.0, "t_s": None, "action": None, "joint": None}
    change = np.abs(np.diff(ydot, axis=0))
    per_step = change.max(axis=1)
    k = int(np.argmax(per_step))
    return {
        "max_step_change_rad_s": float(per_step[k]),
        "t_s": float(log["t"][k + 1]),
        "action": names[int(log["phase"][k + 1])],
        "joint": labels[int(np.argmax(change[k]))],
        "median_step_change_rad_s": float(np.median(per_step)),
    }


def end_phase(log: dict[str, np.ndarray], ydot: np.ndarray) -> dict | None:
    """Over the whole end phase, its transition included: the largest joint speed [rad/s] and
    from when every joint is still (every command exactly 0 to the end of the run) [s]."""
    end = _phase_mask(log, "end")
    if not end.any():
        return None
    moving = np.flatnonzero(np.any(ydot != 0.0, axis=1))
    k_end = int(np.flatnonzero(end)[0])
    if moving.size == 0 or moving[-1] + 1 < len(ydot):
        k_still = max(k_end, int(moving[-1]) + 1 if moving.size else 0)
        still_from = float(log["t"][k_still])
    else:
        still_from = None
    return {
        "t_start_s": float(log["t"][k_end]),
        "max_joint_speed_rad_s": float(np.max(np.abs(ydot[end]))),
        "still_from_s": still_from,
    }


def joint_limit_margins(log: dict[str, np.ndarray], cell) -> dict:
    """Per arm, the smallest distance of any joint to its nearer limit over the run [rad]
    (negative if a limit was crossed), which joint, and when."""
    out = {}
    for arm in ARMS:
        q = log[f"q_{arm}"]
        margin = np.minimum(q - cell.q_min_rad(arm), cell.q_max_rad(arm) - q)
        k, j = np.unravel_index(int(np.argmin(margin)), margin.shape)
        out[arm] = {"margin_rad": float(margin[k, j]), "joint": f"{arm}_q{j + 1}", "t_s": float(log["t"][k])}
    return out


def goal_verdict(scenario: Scenario, log: dict[str, np.ndarray], err_m: float, err_rad: float) -> dict:
    """The goal verdict: reached when the run entered ``end`` with the object within the goal
    tolerance; a run that entered ``end`` short of it (the stall watch ended the carry) is
    "goal not reached: stalled", as in mission 3 (:func:`~diagrams.results.goal_report`)."""
    tol = scenario.cell.goal_tolerance
    at_goal = err_m <= tol.position_m and err_rad <= tol.orientation_rad
    return goal_report(log, err_m, err_rad, at_goal=at_goal)


def bimanual_metrics(sim: Simulation, log: dict[str, np.ndarray]) -> dict:
    """Mission 2's numbers: goal accuracy, rigid-grasp drift, limits, heights, continuity, stop, safety."""
    scenario = sim.scenario
    cell = sim.extra["cell"]
    dt = scenario.dt_s
    h = sim.hierarchies["tpik"]
    X_goal = sim.extra["X_WO_goal"]
    X_end = log["X_WO"][-1]
    carry = _phase_mask(log, "carry")
    end = _phase_mask(log, "end")
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    m: dict = {"reached": {"carry": bool(carry.any()), "end": bool(end.any())}}
    m["object_final_error_m"] = float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3]))
    m["object_final_error_rad"] = float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T)))
    m["goal"] = goal_verdict(scenario, log, m["object_final_error_m"], m["object_final_error_rad"])
    grasped = ~np.isnan(log["rigid_error_m"])
    m["rigid_grasp"] = {
        "feedback_gain_1_s": scenario.cell.rigid_grasp_gain_1_s,
        "max_drift_m": float(np.nanmax(log["rigid_error_m"][carry])) if carry.any() else None,
        "max_drift_rad": float(np.nanmax(log["rigid_error_rad"][carry])) if carry.any() else None,
        # From the grasp to the end of the run, the release at carry -> end included.
        "max_drift_to_run_end_m": float(np.max(log["rigid_error_m"][grasped])) if grasped.any() else None,
        "max_drift_to_run_end_rad": float(np.max(log["rigid_error_rad"][grasped])) if grasped.any() else None,
    }
    margins = joint_limit_margins(log, cell)
    m["joint_limit_margin_rad"] = {arm: v["margin_rad"] for arm, v in margins.items()}
    m["joint_limit_margin_where"] = {a: {"joint": v["joint"], "t_s": v["t_s"]} for a, v in margins.items()}
    m["joint_limits_respected"] = all(v["margin_rad"] >= 0.0 for v in margins.values())
    m["min_tool_height_m"] = {arm: float(np.min(log[f"tool_height_{arm}_m"])) for arm in ARMS}
    m["command_continuity"] = command_continuity(log, ydot, sim.hierarchies["tpik"].tasks["stop"].row_labels)
    m["end"] = end_phase(log, ydot)
    m["end_max_joint_speed_rad_s"] = m["end"]["max_joint_speed_rad_s"] if m["end"] else None
    labels = {name: task.row_labels for name, task in h.tasks.items()}
    m["safety_during_carry"] = safety_report(log, carry, dt, labels)
    m["min_velocity_scale"] = float(np.min(log["velocity_scale"]))
    m["max_tool_speed_m_s"] = {
        arm: float(np.nanmax(np.linalg.norm(log[f"V_WT_{arm}"][:, 3:], axis=1))) for arm in ARMS
    }
    dynamics = dynamics_metrics(sim, log, "carry")
    if dynamics is not None:
        m["dynamics"] = dynamics
    return m
