"""Mission 3's diagram (two 7-DOF TPIK agents joined only by the broker, one supervisor), its log
and its metrics."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer

from controllers.cooperation import PolicyParams
from controllers.missions.cooperative import AGENTS, build_cooperative, tool_goals
from controllers.se3 import inverse, rotation_log
from diagrams.missions.bimanual import (
    bimanual_params,
    grasp_and_goal,
    make_cell_from_scenario,
    safety_report,
)
from diagrams.missions.cell_motion import (
    add_cell_motion,
    assemble_dynamics_log,
    carried_in_scene,
    connect_and_log,
    dynamics_metrics,
)
from diagrams.plants.panda_cell import PANDA_QDOT_MAX_RAD_S
from diagrams.results import goal_report, monitor_arrays
from diagrams.scenario import Scenario
from diagrams.simulation import SentSignals, Simulation, add_visualization, check_sampling, solver_params
from diagrams.systems.broker import CooperationBroker, LinkParams
from diagrams.systems.command_map import JointCommandMap
from diagrams.systems.cooperative_controller import COOPERATION_SIGNALS, CooperativeTpikController
from diagrams.systems.kinematics import AgentView, Attachment, KinematicsSystem
from diagrams.systems.plant_view import PlantView
from diagrams.systems.supervisor import MissionSupervisor

__all__ = ["build_cooperative_diagram"]

TWIST_FRAMES = ("tool", "object")
"""Each agent's frames whose achieved twist ``J ydot`` is logged (``V_WT_<agent>``, ``V_WO_*``)."""
DIFFERS_FRACTION = 0.2
"""The cooperative twist 'differs' from the desired one beyond this fraction of its norm."""
DESIRED_FLOOR = 1e-3
"""Below this norm of the desired twist [rad/s; m/s] a relative difference is not counted."""


def link_params(scenario: Scenario) -> LinkParams:
    b = scenario.cooperative.broker
    return LinkParams(
        b.delay_periods,
        b.loss_probability,
        b.timeout_s,
        scenario.seed,
        tuple((float(w[0]), float(w[1])) for w in b.outages_s),
    )


def build_cooperative_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build mission 3 from its scenario: returns the diagram and what the run needs to log."""
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    cell, X_WO, q0 = make_cell_from_scenario(scenario, scene_graph)
    plant = cell.plant

    views = [
        AgentView(
            arm,
            JointCommandMap(
                plant, cell.arm_velocity_indices(arm), tuple(f"qdot_{arm}{j + 1}" for j in range(7))
            ),
            cell.arm_position_indices(arm),
            {"tool": cell.tool_frames[arm]},
            {"object": ("tool", f"X_TO_{arm}")},
        )
        for arm in AGENTS
    ]
    arm_v = np.concatenate([cell.arm_velocity_indices(arm) for arm in AGENTS])
    arm_q = np.concatenate([cell.arm_position_indices(arm) for arm in AGENTS])
    both = JointCommandMap(plant, arm_v, tuple(f"qdot_{arm}{j + 1}" for arm in AGENTS for j in range(7)))
    # The supervisor's view: both tools and both estimates (the mission is one, the robots two).
    views.append(
        AgentView(
            "mission",
            both,
            arm_q,
            {f"tool_{arm}": cell.tool_frames[arm] for arm in AGENTS},
            {f"object_{arm}": (f"tool_{arm}", f"X_TO_{arm}") for arm in AGENTS},
        )
    )
    logged = [(arm, "tool") for arm in AGENTS] + [(arm, "object") for arm in AGENTS]
    view = PlantView(plant)  # kinematics and integrator: the plant once per step
    kinematics = builder.AddNamedSystem(
        "kinematics",
        KinematicsSystem(
            plant,
            views,
            logged_frames=logged,
            plant_view=view,
            attachment=carried_in_scene(
                scenario, Attachment("object", "mission", "object_left", "X_TO_left")
            ),
        ),
    )
    snap0 = kinematics.snapshot(q0, 0.0, "mission", {})
    X_WT0 = {arm: snap0.frame(f"tool_{arm}").X_WF for arm in AGENTS}
    grasp, X_WO_goal = grasp_and_goal(scenario, X_WO)
    params = bimanual_params(scenario, cell)
    hierarchies, plan = build_cooperative(params, grasp, X_WT0, X_WO_goal)

    solver = solver_params(scenario)
    controllers = {
        arm: builder.AddNamedSystem(
            f"tpik_{arm}",
            CooperativeTpikController(hierarchies[arm], 7, PANDA_QDOT_MAX_RAD_S, solver, TWIST_FRAMES),
        )
        for arm in AGENTS
    }
    coop = scenario.cooperative
    broker = builder.AddNamedSystem(
        "broker",
        CooperationBroker(
            AGENTS, scenario.dt_s, link_params(scenario), PolicyParams(coop.mu0, coop.rigid_gain_1_s)
        ),
    )
    supervisor = builder.AddNamedSystem("supervisor", MissionSupervisor(plan, scenario.dt_s))
    mux = builder.AddNamedSystem("command_mux", Multiplexer([7, 7]))
    integrator = add_cell_motion(builder, scenario, cell, both, q0, X_WO, view)

    builder.Connect(integrator.GetOutputPort("q"), kinematics.GetInputPort("q"))
    builder.Connect(supervisor.GetOutputPort("mission_state"), kinematics.GetInputPort("mission_state"))
    builder.Connect(kinematics.GetOutputPort("snapshot_mission"), supervisor.GetInputPort("snapshot"))
    for i, arm in enumerate(AGENTS):
        ctrl = controllers[arm]
        builder.Connect(kinematics.GetOutputPort(f"snapshot_{arm}"), ctrl.GetInputPort("snapshot"))
        builder.Connect(supervisor.GetOutputPort("mission_state"), ctrl.GetInputPort("mission_state"))
        builder.Connect(ctrl.GetOutputPort("message"), broker.GetInputPort(f"message_{arm}"))
        builder.Connect(broker.GetOutputPort(f"reception_{arm}"), ctrl.GetInputPort("reception"))
        builder.Connect(ctrl.GetOutputPort("ydot"), mux.get_input_port(i))
    builder.Connect(mux.get_output_port(0), integrator.GetInputPort("ydot"))

    visualizer = add_visualization(
        builder, plant, scene_graph, kinematics.GetOutputPort("scene_q"), meshcat, scenario
    )
    ports = {
        "q": integrator.GetOutputPort("q"),
        "ydot": mux.get_output_port(0),
        "phase": supervisor.GetOutputPort("phase"),
        "frame_poses": kinematics.GetOutputPort("frame_poses"),
    }
    for arm in AGENTS:
        for name in ("velocity_scale", "monitor", "frame_twists", "cooperation"):
            ports[f"{name}_{arm}"] = controllers[arm].GetOutputPort(name)
    loggers = SentSignals(scenario.dt_s)
    for name, port in ports.items():
        loggers.add(name, port)
    connect_and_log(builder, integrator, supervisor.GetOutputPort("mission_state"), loggers)
    loggers.build(builder)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        meshcat.SetCameraPose([1.9, -1.7, 1.3], [0.55, 0.0, 0.35])
    return Simulation(
        scenario=scenario,
        diagram=diagram,
        loggers=loggers,
        hierarchies=dict(hierarchies),
        monitors={arm: controllers[arm].layout for arm in AGENTS},
        plan=plan,
        assemble_log=assemble_cooperative_log,
        compute_metrics=cooperative_metrics,
        visualizer=visualizer,
        meshcat=meshcat,
        extra={
            "cell": cell,
            "logged_frames": logged,
            "X_WO0": X_WO,
            "X_WO_goal": X_WO_goal,
            "tool_goals": tool_goals(hierarchies),
            "ydot_max": PANDA_QDOT_MAX_RAD_S,
        },
    )


def relative_pose_change(X_WT_a: np.ndarray, X_WT_b: np.ndarray, k0: int) -> tuple[np.ndarray, np.ndarray]:
    """Change of the pose of tool b in tool a since step ``k0`` [m], [rad] (NaN before)."""
    n = len(X_WT_a)
    err_m = np.full(n, np.nan)
    err_rad = np.full(n, np.nan)
    X_ab = np.einsum("nij,njk->nik", np.linalg.inv(X_WT_a), X_WT_b)
    X0_inv = inverse(X_ab[k0])
    for k in range(k0, n):
        D = X0_inv @ X_ab[k]
        err_m[k] = np.linalg.norm(D[:3, 3])
        err_rad[k] = np.linalg.norm(rotation_log(D[:3, :3]))
    return err_m, err_rad


def assemble_cooperative_log(
    sim: Simulation, logs: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, np.ndarray]:
    """Named time series of a mission 3 run (keys in the README)."""
    cell = sim.extra["cell"]
    log: dict[str, np.ndarray] = {"t": check_sampling(logs)}
    n = len(log["t"])
    log["phase"] = logs["phase"][1][:, 0].astype(np.int64)
    log["phase_names"] = np.array(sim.plan.actions)
    for arm, layout in sim.monitors.items():
        for key, value in monitor_arrays(layout, logs[f"monitor_{arm}"][1]).items():
            kind, task = key.split("/", 1)
            log[f"{kind}/{arm}/{task}"] = value
        log[f"velocity_scale_{arm}"] = logs[f"velocity_scale_{arm}"][1][:, 0]
    log["velocity_scale"] = np.minimum(log["velocity_scale_left"], log["velocity_scale_right"])
    q = logs["q"][1]
    ydot = logs["ydot"][1]
    for i, arm in enumerate(AGENTS):
        log[f"q_{arm}"] = q[:, cell.arm_position_indices(arm)]
        log[f"qdot_{arm}"] = ydot[:, 7 * i : 7 * i + 7]

    poses = logs["frame_poses"][1].reshape(n, -1, 4, 4)
    X = {f"{frame}_{arm}": poses[:, i] for i, (arm, frame) in enumerate(sim.extra["logged_frames"])}
    log["X_WT_left"], log["X_WT_right"] = X["tool_left"], X["tool_right"]
    X_WO = X["object_left"].copy()
    X_WO[np.isnan(X_WO[:, 0, 0])] = sim.extra["X_WO0"]
    log["X_WO"] = X_WO
    log["X_WO_right"] = X["object_right"]
    for arm in AGENTS:
        log[f"tool_height_{arm}_m"] = log[f"X_WT_{arm}"][:, 2, 3]
        twists = logs[f"frame_twists_{arm}"][1].reshape(n, -1, 6)
        log[f"V_WT_{arm}"] = twists[:, 0]
        log["V_WO" if arm == "left" else "V_WO_right"] = twists[:, 1]
        coop = logs[f"cooperation_{arm}"][1]
        i = 0
        blocks = {}
        for name, dim in COOPERATION_SIGNALS:
            blocks[name] = coop[:, i : i + dim] if dim > 1 else coop[:, i]
            i += dim
        log[f"V_WO_noncoop_{arm}"] = blocks["V_WO_noncoop"]
        log[f"V_WO_coop_{arm}"] = blocks["V_WO_coop"]
        log[f"V_WO_desired_{arm}"] = blocks["V_WO_desired"]
        log[f"mu_{arm}"] = blocks["mu"]
        log[f"broker_age_s_{arm}"] = blocks["broker_age_s"]
        log[f"timed_out_{arm}"] = blocks["timed_out"]
        log[f"pair_scale_{arm}"] = blocks["pair_scale"]
    log["V_WO_desired"] = 0.5 * (log["V_WO_desired_left"] + log["V_WO_desired_right"])

    grasped = np.flatnonzero(~np.isnan(X["object_left"][:, 0, 0]))
    if grasped.size:
        log["rigid_error_m"], log["rigid_error_rad"] = relative_pose_change(
            log["X_WT_left"], log["X_WT_right"], grasped[0]
        )
    else:
        log["rigid_error_m"] = log["rigid_error_rad"] = np.full(n, np.nan)
    log["tool_distance_m"] = np.linalg.norm(log["X_WT_left"][:, :3, 3] - log["X_WT_right"][:, :3, 3], axis=1)
    assemble_dynamics_log(sim, logs, log)
    return log


def _phase_mask(log, name: str) -> np.ndarray:
    return log["phase"] == list(log["phase_names"]).index(name)


def _max(x: np.ndarray):
    return float(np.nanmax(x)) if x.size and not np.all(np.isnan(x)) else None


def cooperative_metrics(sim: Simulation, log: dict[str, np.ndarray]) -> dict:
    """Mission 3's numbers: goal accuracy, relative-pose drift, how the cooperative twist
    departs from the desired one, the link, limits, heights, stillness at the end."""
    scenario = sim.scenario
    cell = sim.extra["cell"]
    dt = scenario.dt_s
    X_goal = sim.extra["X_WO_goal"]
    coop = _phase_mask(log, "cooperate")
    end = _phase_mask(log, "end")
    m: dict = {"reached": {"cooperate": bool(coop.any()), "end": bool(end.any())}}
    for arm, key in (("left", "X_WO"), ("right", "X_WO_right")):
        X_end = log[key][-1]
        suffix = "" if arm == "left" else "_right"
        m[f"object_final_error{suffix}_m"] = float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3]))
        m[f"object_final_error{suffix}_rad"] = float(
            np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T))
        )
    m["goal"] = goal_report(log, m["object_final_error_m"], m["object_final_error_rad"])
    after = ~np.isnan(log["rigid_error_m"])
    m["relative_pose_drift"] = {
        "correction_gain_1_s": scenario.cooperative.rigid_gain_1_s,
        "cooperate_max_m": _max(log["rigid_error_m"][coop]),
        "cooperate_max_rad": _max(log["rigid_error_rad"][coop]),
        "grasp_to_end_of_run_max_m": _max(log["rigid_error_m"][after]),
        "grasp_to_end_of_run_max_rad": _max(log["rigid_error_rad"][after]),
        "tool_distance_range_m": float(np.ptp(log["tool_distance_m"][after])) if after.any() else None,
    }
    desired = log["V_WO_desired"]
    # During the ramp-in of object_pose the arms lag the desired twist whatever the policy
    # (small activations are damped): that part is reported apart, not counted.
    ramped = coop & (log["t"] >= (log["t"][coop][0] if coop.any() else 0.0) + scenario.transition_time_s)
    gaps = {}
    norm = np.linalg.norm(desired, axis=1)
    for arm in AGENTS:
        gap = np.linalg.norm(log[f"V_WO_coop_{arm}"] - desired, axis=1)
        differs = (norm > DESIRED_FLOOR) & (gap > DIFFERS_FRACTION * norm)
        relative = gap / np.maximum(norm, DESIRED_FLOOR)
        gaps[arm] = {
            "time_s": float(np.sum(differs & ramped) * dt),
            "time_during_ramp_in_s": float(np.sum(differs & coop & ~ramped) * dt),
            "max_relative": _max(relative[ramped & (norm > DESIRED_FLOOR)]),
        }
    m["coop_differs_from_desired"] = {
        "fraction": DIFFERS_FRACTION,
        "desired_floor": DESIRED_FLOOR,
        "counted_from_s_after_switch": scenario.transition_time_s,
        **gaps,
    }
    m["coop_twist_tracking_max"] = {
        arm: _max(
            np.linalg.norm(log[key][coop] - log[f"V_WO_coop_{arm}"][coop], axis=1)
            * (log[f"timed_out_{arm}"][coop] == 0)
        )
        for arm, key in (("left", "V_WO"), ("right", "V_WO_right"))
    }
    b = scenario.cooperative.broker
    m["link"] = {
        "delay_periods": b.delay_periods,
        "loss_probability": b.loss_probability,
        "timeout_s": b.timeout_s,
        **{
            arm: {
                "max_age_s": _max(log[f"broker_age_s_{arm}"][coop | end]),
                "mean_age_s": float(np.nanmean(log[f"broker_age_s_{arm}"][coop | end]))
                if (coop | end).any()
                else None,
                "timed_out_s": float(np.nansum(log[f"timed_out_{arm}"]) * dt),
            }
            for arm in AGENTS
        },
    }
    scales = np.concatenate([log[f"pair_scale_{arm}"][coop] for arm in AGENTS])
    m["min_pair_scale"] = _max(-scales) * -1 if scales.size and not np.all(np.isnan(scales)) else None
    m["min_velocity_scale"] = {arm: float(np.min(log[f"velocity_scale_{arm}"])) for arm in AGENTS}
    margins = {}
    for arm in AGENTS:
        q = log[f"q_{arm}"]
        margins[arm] = float(np.min(np.minimum(q - cell.q_min_rad(arm), cell.q_max_rad(arm) - q)))
    m["joint_limit_margin_rad"] = margins
    m["joint_limits_respected"] = all(v >= 0.0 for v in margins.values())
    m["min_tool_height_m"] = {arm: float(np.min(log[f"tool_height_{arm}_m"])) for arm in AGENTS}
    if end.any():
        t_end = log["t"][end][0]
        ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
        settled = end & (log["t"] >= t_end + scenario.transition_time_s)
        m["end_max_joint_speed_rad_s"] = float(np.max(np.abs(ydot[settled]))) if settled.any() else None
        m["end_max_joint_speed_whole_phase_rad_s"] = float(np.max(np.abs(ydot[end])))
    labels = {name: task.row_labels for name, task in sim.hierarchies["left"].tasks.items()}
    m["safety_during_cooperate"] = {
        arm: safety_report(
            {k.replace(f"A/{arm}/", "A/"): v for k, v in log.items() if k.startswith(f"A/{arm}/")},
            coop,
            dt,
            labels,
        )
        for arm in AGENTS
    }
    dynamics = dynamics_metrics(sim, log, "cooperate")
    if dynamics is not None:
        m["dynamics"] = dynamics
    return m
