"""The one seam where missions 2 and 3 choose how the cell moves (``cell.plant.mode``), and the dynamic
mode's logs and numbers."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from controllers.se3 import rotation_log
from diagrams.plants.panda_cell import ARMS, PandaCell
from diagrams.plants.panda_dynamics import PANDA_EFFORT_LIMIT_N_M
from diagrams.scenario import Scenario
from diagrams.systems.cell_dynamics import make_cell_dynamics
from diagrams.systems.grasp_coupling import GripParams
from diagrams.systems.integrator import KinematicIntegrator
from diagrams.systems.joint_controller import JointGains
from diagrams.systems.plant_view import PlantView

GRASP_KEY = "X_TO_left"
"""The mission memory holds it from the grasp switch on: the grips close then."""

DYNAMIC_SIGNALS = ("q_ref", "qdot_ref", "v_arms", "tau", "F_internal", "grip_wrenches", "grasped", "X_WB")
"""The dynamic cell's outputs every dynamic run logs (besides ``q``)."""


def is_dynamic(scenario: Scenario) -> bool:
    return scenario.cell.plant.mode == "dynamic"


def carried_in_scene(scenario: Scenario, attachment):
    """The kinematic cell shows the bar carried by the left tool (``attachment``); a dynamic cell shows
    it where it measures it (None)."""
    return None if is_dynamic(scenario) else attachment


def add_cell_motion(
    builder: DiagramBuilder,
    scenario: Scenario,
    cell: PandaCell,
    command_map,
    q0: np.ndarray,
    X_WO: np.ndarray,
    view: PlantView,
):
    """The subsystem that moves the cell: input ``ydot`` (the command of ``command_map``: both arms'
    joints, left then right), output ``q`` (the kinematic cell's positions, what the TPIK reads).

    ``kinematic``: the kinematic integrator, named ``integrator``, as before this seam. ``dynamic``:
    the dynamic cell (:func:`make_cell_dynamics`), named ``cell_dynamics``, whose ``q`` is measured; it
    also needs ``mission_state`` (:func:`connect_and_log`)."""
    if not is_dynamic(scenario):
        return builder.AddNamedSystem(
            "integrator", KinematicIntegrator(cell.plant, command_map, q0, scenario.dt_s, plant_view=view)
        )
    p = scenario.cell.plant
    g, grip = p.joint_controller, p.grip
    diagram = make_cell_dynamics(
        cell,
        q0,
        X_WO,
        scenario.cell.object_length_m,
        p.object_mass_kg,
        p.time_step_s,
        scenario.dt_s,
        JointGains(g.kp_1_s2, g.ki_1_s3, g.kd_1_s),
        GripParams(grip.stiffness_N_m, grip.damping_N_s_m, grip.stiffness_N_m_rad, grip.damping_N_m_s_rad),
        GRASP_KEY,
    )
    return builder.AddNamedSystem("cell_dynamics", diagram)


def connect_and_log(builder: DiagramBuilder, motion, mission_state_port, loggers) -> None:
    """In dynamic mode: the grips follow ``mission_state_port``, and the dynamic signals are logged."""
    if motion.get_name() != "cell_dynamics":
        return
    builder.Connect(mission_state_port, motion.GetInputPort("mission_state"))
    for name in DYNAMIC_SIGNALS:
        loggers.add(name, motion.GetOutputPort(name))


def assemble_dynamics_log(sim, logs: dict, log: dict) -> None:
    """Add the dynamic keys to a cell run's named log (nothing in kinematic mode)."""
    if not is_dynamic(sim.scenario):
        return
    n = len(log["t"])
    for i, arm in enumerate(ARMS):
        cols = slice(7 * i, 7 * i + 7)
        log[f"v_{arm}"] = logs["v_arms"][1][:, cols]
        log[f"q_ref_{arm}"] = logs["q_ref"][1][:, cols]
        log[f"qdot_ref_{arm}"] = logs["qdot_ref"][1][:, cols]
        log[f"tau_{arm}"] = logs["tau"][1][:, cols]
        log[f"tracking_error_{arm}_rad"] = log[f"q_ref_{arm}"] - log[f"q_{arm}"]
    log["F_internal"] = logs["F_internal"][1]
    log["grip_wrench_left"] = logs["grip_wrenches"][1][:, :6]
    log["grip_wrench_right"] = logs["grip_wrenches"][1][:, 6:]
    log["grasped"] = logs["grasped"][1][:, 0]
    log["X_WB"] = logs["X_WB"][1].reshape(n, 4, 4)


def dynamics_metrics(sim, log: dict, phase: str) -> dict | None:
    """The dynamic run's numbers: largest tracking error, torque use of the limits, the bar's internal
    wrench during ``phase`` (carry / cooperate), the measured bar's final error and the grips' state."""
    if not is_dynamic(sim.scenario):
        return None
    p = sim.scenario.cell.plant
    in_phase = log["phase"] == list(log["phase_names"]).index(phase)
    X_goal = sim.extra["X_WO_goal"]
    X_end = log["X_WB"][-1]
    m: dict = {
        "time_step_s": p.time_step_s,
        "object_mass_kg": p.object_mass_kg,
        "joint_gains": {
            "kp_1_s2": p.joint_controller.kp_1_s2,
            "ki_1_s3": p.joint_controller.ki_1_s3,
            "kd_1_s": p.joint_controller.kd_1_s,
        },
        "effort_limit_N_m": PANDA_EFFORT_LIMIT_N_M.tolist(),
    }
    for arm in ARMS:
        err = np.abs(log[f"tracking_error_{arm}_rad"])
        k, j = np.unravel_index(int(np.argmax(err)), err.shape)
        use = np.abs(log[f"tau_{arm}"]) / PANDA_EFFORT_LIMIT_N_M
        ku, ju = np.unravel_index(int(np.argmax(use)), use.shape)
        m[arm] = {
            "max_tracking_error_rad": float(err[k, j]),
            "max_tracking_error_where": {"joint": f"{arm}_q{j + 1}", "t_s": float(log["t"][k])},
            "max_torque_use": float(use[ku, ju]),
            "max_torque_use_where": {"joint": f"{arm}_q{ju + 1}", "t_s": float(log["t"][ku])},
            "max_torque_N_m": np.max(np.abs(log[f"tau_{arm}"]), axis=0).tolist(),
        }
    m["max_tracking_error_rad"] = max(m[arm]["max_tracking_error_rad"] for arm in ARMS)
    m["max_torque_use"] = max(m[arm]["max_torque_use"] for arm in ARMS)
    F = log["F_internal"][in_phase]
    finite = bool(np.all(np.isfinite(log["F_internal"])))
    m["internal_wrench"] = {
        "phase": phase,
        "finite": finite,
        "max_force_N": float(np.max(np.linalg.norm(F[:, 3:], axis=1))) if F.size else None,
        "max_torque_N_m": float(np.max(np.linalg.norm(F[:, :3], axis=1))) if F.size else None,
        "max_squeeze_N": float(np.max(np.abs(F[:, 3]))) if F.size else None,
    }
    m["object_final_error_m"] = float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3]))
    m["object_final_error_rad"] = float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T)))
    m["grasped"] = bool(log["grasped"][-1] > 0.5)
    return m
