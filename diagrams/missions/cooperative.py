"""Mission 3's diagram (two 7-DOF TPIK agents, each with its own supervisor, joined only by the
broker), its log and its metrics."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer

from controllers.cooperation import PolicyParams
from controllers.missions.cooperative import AGENTS, agent_status, build_cooperative, tool_goals
from controllers.se3 import inverse, rotation_log
from diagrams.missions.bimanual import (
    bimanual_params,
    command_continuity,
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
from diagrams.scene_views import cell_view, set_opening_view
from diagrams.simulation import SentSignals, Simulation, add_visualization, check_sampling, solver_params
from diagrams.systems.broker import CooperationBroker, LinkParams
from diagrams.systems.command_map import JointCommandMap
from diagrams.systems.cooperative_controller import COOPERATION_SIGNALS, CooperativeTpikController
from diagrams.systems.kinematics import AgentView, Attachment, KinematicsSystem
from diagrams.systems.plant_view import PlantView
from diagrams.systems.supervisor import AgentSupervisor

__all__ = ["build_cooperative_diagram"]

TWIST_FRAMES = ("tool", "object")
"""Each agent's frames whose achieved twist ``J ydot`` is logged (``V_WT_<agent>``, ``V_WO_*``)."""
DIFFERS_FRACTION = 0.2
"""The cooperative twist 'differs' from the desired one beyond this fraction of its norm."""
DESIRED_FLOOR = 1e-3
"""Below this norm of the desired twist [rad/s; m/s] a relative difference is not counted."""


def link_params(scenario: Scenario) -> LinkParams:
    b = scenario.cooperative.broker

    def windows(ws):
        return tuple((float(w[0]), float(w[1])) for w in ws)

    return LinkParams(
        b.delay_periods,
        b.loss_probability,
        b.timeout_s,
        scenario.seed,
        windows(b.outages_s),
        (windows(b.left_outages_s), windows(b.right_outages_s)),
        b.stop_time_s,
    )


def policy_params(scenario: Scenario) -> PolicyParams:
    c = scenario.cooperative
    return PolicyParams(c.mu0, c.rigid_gain_1_s, c.correction_max_angular_rad_s, c.correction_max_linear_m_s)


AGENT_SYSTEMS = ("kinematics", "supervisor", "tpik")
"""Each agent's own systems, named ``<system>_<agent>``: they connect to its arm (the plant's
positions in, its joints' command out), to the broker's ports of that agent, and to the loggers."""


def build_cooperative_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> Simulation:
    """Build mission 3 from its scenario: returns the diagram and what the run needs to log.

    Each agent is its own robot: its kinematics (its arm's frames and its own estimate of the
    object), its supervisor (its own plan, deciding from its own snapshot and from what it hears
    of its partner) and its TPIK controller. The only system joined to both is the broker, the
    link; the integrator is the world (both arms move in one plant) and the loggers record."""
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    cell, X_WO, q0 = make_cell_from_scenario(scenario, scene_graph)
    plant = cell.plant
    view = PlantView(plant)  # kinematics and integrator: the plant once per step
    arm_v = np.concatenate([cell.arm_velocity_indices(arm) for arm in AGENTS])
    both = JointCommandMap(plant, arm_v, tuple(f"qdot_{arm}{j + 1}" for arm in AGENTS for j in range(7)))
    kinematics = {}
    for arm in AGENTS:
        agent_view = AgentView(
            arm,
            JointCommandMap(
                plant, cell.arm_velocity_indices(arm), tuple(f"qdot_{arm}{j + 1}" for j in range(7))
            ),
            cell.arm_position_indices(arm),
            {"tool": cell.tool_frames[arm]},
            {"object": ("tool", f"X_TO_{arm}")},
        )
        kinematics[arm] = builder.AddNamedSystem(
            f"kinematics_{arm}",
            KinematicsSystem(
                plant,
                [agent_view],
                logged_frames=[(arm, "tool"), (arm, "object")],
                plant_view=view,
                # The bar is drawn where the left agent carries it.
                attachment=carried_in_scene(scenario, Attachment("object", arm, "object", f"X_TO_{arm}"))
                if arm == "left"
                else None,
            ),
        )
    X_WT0 = {arm: kinematics[arm].snapshot(q0, 0.0, arm, {}).frame("tool").X_WF for arm in AGENTS}
    grasp, X_WO_goal = grasp_and_goal(scenario, X_WO)
    params = bimanual_params(scenario, cell)
    hierarchies, plans = build_cooperative(params, grasp, X_WT0, X_WO_goal)
    goals = tool_goals(hierarchies)

    solver = solver_params(scenario)
    coop = scenario.cooperative
    controllers, supervisors = {}, {}
    for arm in AGENTS:
        controllers[arm] = builder.AddNamedSystem(
            f"tpik_{arm}",
            CooperativeTpikController(hierarchies[arm], 7, PANDA_QDOT_MAX_RAD_S, solver, TWIST_FRAMES),
        )
        supervisors[arm] = builder.AddNamedSystem(
            f"supervisor_{arm}",
            AgentSupervisor(
                plans[arm],
                scenario.dt_s,
                agent_status(params, goals[arm], X_WO_goal),
                coop.stall_distance_m,
                coop.stall_time_s,
            ),
        )
    broker = builder.AddNamedSystem(
        "broker", CooperationBroker(AGENTS, scenario.dt_s, link_params(scenario), policy_params(scenario))
    )
    mux = builder.AddNamedSystem("command_mux", Multiplexer([7, 7]))
    integrator = add_cell_motion(builder, scenario, cell, both, q0, X_WO, view)
    for i, arm in enumerate(AGENTS):
        kin, ctrl, sup = kinematics[arm], controllers[arm], supervisors[arm]
        builder.Connect(integrator.GetOutputPort("q"), kin.GetInputPort("q"))
        builder.Connect(sup.GetOutputPort("mission_state"), kin.GetInputPort("mission_state"))
        builder.Connect(kin.GetOutputPort(f"snapshot_{arm}"), sup.GetInputPort("snapshot"))
        builder.Connect(kin.GetOutputPort(f"snapshot_{arm}"), ctrl.GetInputPort("snapshot"))
        builder.Connect(sup.GetOutputPort("mission_state"), ctrl.GetInputPort("mission_state"))
        builder.Connect(ctrl.GetOutputPort("message"), broker.GetInputPort(f"message_{arm}"))
        builder.Connect(sup.GetOutputPort("status"), broker.GetInputPort(f"status_{arm}"))
        builder.Connect(broker.GetOutputPort(f"reception_{arm}"), ctrl.GetInputPort("reception"))
        builder.Connect(broker.GetOutputPort(f"reception_{arm}"), sup.GetInputPort("reception"))
        builder.Connect(broker.GetOutputPort(f"partner_{arm}"), sup.GetInputPort("partner"))
        builder.Connect(ctrl.GetOutputPort("ydot"), mux.get_input_port(i))
    builder.Connect(mux.get_output_port(0), integrator.GetInputPort("ydot"))

    visualizer = add_visualization(
        builder, plant, scene_graph, kinematics["left"].GetOutputPort("scene_q"), meshcat, scenario
    )
    ports = {"q": integrator.GetOutputPort("q"), "ydot": mux.get_output_port(0)}
    for arm in AGENTS:
        ports[f"phase_{arm}"] = supervisors[arm].GetOutputPort("phase")
        ports[f"frame_poses_{arm}"] = kinematics[arm].GetOutputPort("frame_poses")
        for name in ("velocity_scale", "monitor", "frame_twists", "cooperation"):
            ports[f"{name}_{arm}"] = controllers[arm].GetOutputPort(name)
    loggers = SentSignals(scenario.dt_s)
    for name, port in ports.items():
        loggers.add(name, port)
    # The dynamic cell's grips close on the left agent's grasp (its memory's X_TO_left): both tools
    # are at their grasp points then, since an agent cooperates only once it has heard its partner's.
    connect_and_log(builder, integrator, supervisors["left"].GetOutputPort("mission_state"), loggers)
    loggers.build(builder)
    diagram = builder.Build()
    diagram.set_name(f"mission_{scenario.mission}")
    if meshcat is not None:
        set_opening_view(meshcat, cell_view(cell, q0, "opening"))
    return Simulation(
        scenario=scenario,
        diagram=diagram,
        loggers=loggers,
        hierarchies=dict(hierarchies),
        monitors={arm: controllers[arm].layout for arm in AGENTS},
        plan=plans["left"],
        assemble_log=assemble_cooperative_log,
        compute_metrics=cooperative_metrics,
        visualizer=visualizer,
        meshcat=meshcat,
        extra={
            "cell": cell,
            "X_WO0": X_WO,
            "X_WO_goal": X_WO_goal,
            "tool_goals": goals,
            "ydot_max": PANDA_QDOT_MAX_RAD_S,
            "plans": plans,
            "supervisors": [f"supervisor_{arm}" for arm in AGENTS],
            "speed_plan": broker.plan_params,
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
    for arm in AGENTS:
        log[f"phase_{arm}"] = logs[f"phase_{arm}"][1][:, 0].astype(np.int64)
    # The pair's phase: the earlier of the two agents' (it cooperates once both do).
    log["phase"] = np.minimum(log["phase_left"], log["phase_right"])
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

    X = {}
    for arm in AGENTS:
        poses = logs[f"frame_poses_{arm}"][1].reshape(n, -1, 4, 4)
        X[f"tool_{arm}"], X[f"object_{arm}"] = poses[:, 0], poses[:, 1]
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
        log[f"V_WO_achieved_{arm}"] = twists[:, 1]
        for name in ("V_WO_noncoop", "V_WO_sent", "V_WO_desired", "mu", "broker_age_s", "timed_out"):
            log[f"{name}_{arm}"] = blocks[name]
        for name in ("pair_scale", "speed", "committed", "correction_scale"):
            log[f"{name}_{arm}"] = blocks[name]
    log["V_WO_desired"] = 0.5 * (log["V_WO_desired_left"] + log["V_WO_desired_right"])
    # What the two arms did to the object, apart: J_WO_left qdot_left - J_WO_right qdot_right.
    log["V_WO_achieved_difference"] = log["V_WO_achieved_left"] - log["V_WO_achieved_right"]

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


GRASP_LOST_M = 2e-3
GRASP_LOST_RAD = 0.02
"""Beyond this change of the tools' relative pose since the grasp the pair no longer holds the
object as grasped: the summary's verdict says "grasp lost" (the estimates no longer agree)."""


def pair_goal(scenario: Scenario, log: dict[str, np.ndarray], m: dict) -> dict:
    """The goal verdict from the object as both tools hold it: reached when the pair entered
    ``end`` with both estimates within the goal tolerance; "grasp lost" when the tools' relative
    pose changed by more than :data:`GRASP_LOST_M` / :data:`GRASP_LOST_RAD` since the grasp; a
    stall (the pair ended short of the goal) is "goal not reached: stalled"."""
    tol = scenario.cell.goal_tolerance
    err_m = max(m["object_final_error_m"], m["object_final_error_right_m"])
    err_rad = max(m["object_final_error_rad"], m["object_final_error_right_rad"])
    at_goal = err_m <= tol.position_m and err_rad <= tol.orientation_rad
    goal = goal_report(log, err_m, err_rad, at_goal=at_goal)
    drift_m = _max(log["rigid_error_m"])
    drift_rad = _max(log["rigid_error_rad"])
    lost = (drift_m is not None and drift_m > GRASP_LOST_M) or (
        drift_rad is not None and drift_rad > GRASP_LOST_RAD
    )
    goal["grasp_lost"] = bool(lost)
    goal["grasp_lost_tolerance_m"] = GRASP_LOST_M
    goal["grasp_lost_tolerance_rad"] = GRASP_LOST_RAD
    goal["measured_on"] = "both estimates of the object (the larger error)"
    if lost:
        goal["reached"] = False
        goal["status"] = "grasp lost"
        goal["time_to_reach_s"] = None
    return goal


def achieved_twists(log: dict[str, np.ndarray], coop: np.ndarray) -> dict:
    """How far apart the two arms' achieved object twists ``J_WO_i qdot_i`` and the references
    they were sent are during ``cooperate`` [rad/s; m/s norms], beside the largest twist: the
    pair carries one twist only as far as these say."""
    if not coop.any():
        return {}
    diff = np.linalg.norm(log["V_WO_achieved_difference"][coop], axis=1)
    sent = np.linalg.norm(log["V_WO_sent_left"][coop] - log["V_WO_sent_right"][coop], axis=1)
    size = np.linalg.norm(log["V_WO_achieved_left"][coop], axis=1)
    return {
        "max_difference": _max(diff),
        "median_difference": float(np.nanmedian(diff)),
        "max_sent_difference": _max(sent),
        "max_twist": _max(size),
        "max_relative_difference": _max(diff / np.maximum(size, DESIRED_FLOOR)),
    }


def link_events(log: dict[str, np.ndarray], mask: np.ndarray) -> dict:
    """The link's events per agent within ``mask``: timeouts (the reply older than the timeout),
    stops (the speed factor reaching 0) and resumptions (leaving 0), with their times [s]."""
    t = log["t"]
    out = {}
    for arm in AGENTS:
        timed = (log[f"timed_out_{arm}"] == 1.0) & mask
        stopped = (log[f"speed_{arm}"] == 0.0) & mask
        out[arm] = {
            "timeouts": int(np.sum(timed[1:] & ~timed[:-1])),
            "stops": int(np.sum(stopped[1:] & ~stopped[:-1] & mask[:-1])),
            "resumptions": int(np.sum(~stopped[1:] & stopped[:-1] & mask[1:])),
            "stop_times_s": [float(x) for x in t[1:][stopped[1:] & ~stopped[:-1] & mask[:-1]][:20]],
            "min_speed": _max(-log[f"speed_{arm}"][mask]) * -1 if mask.any() else None,
        }
    return out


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
    after = ~np.isnan(log["rigid_error_m"])
    m["goal"] = pair_goal(scenario, log, m)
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
        gap = np.linalg.norm(log[f"V_WO_sent_{arm}"] - desired, axis=1)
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
        arm: _max(np.linalg.norm(log[f"V_WO_achieved_{arm}"][coop] - log[f"V_WO_sent_{arm}"][coop], axis=1))
        for arm in AGENTS
    }
    m["achieved_twists"] = achieved_twists(log, coop)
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
                "stopped_s": float(np.sum((log[f"speed_{arm}"] == 0.0) & (coop | end)) * dt),
            }
            for arm in AGENTS
        },
        "stop_time_s": b.stop_time_s,
        "events": link_events(log, coop | end),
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
    ydot_all = np.hstack([log["qdot_left"], log["qdot_right"]])
    m["command_continuity"] = command_continuity(
        log, ydot_all, tuple(f"{arm}_q{j + 1}" for arm in AGENTS for j in range(7))
    )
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
