"""The Panda cell's log (named arrays) and mission 2's metrics, from a run's raw loggers."""

from __future__ import annotations

import numpy as np

from controllers.se3 import inverse, rotation_log
from diagrams.results import loop_log
from diagrams.simulation import Simulation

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


def bimanual_metrics(sim: Simulation, log: dict[str, np.ndarray]) -> dict:
    """Mission 2's numbers: goal accuracy, rigid-grasp drift, limits, heights, stop, safety."""
    scenario = sim.scenario
    cell = sim.extra["cell"]
    dt = scenario.dt_s
    h = sim.hierarchies["tpik"]
    X_goal = sim.extra["X_WO_goal"]
    X_end = log["X_WO"][-1]
    carry = _phase_mask(log, "carry")
    end = _phase_mask(log, "end")
    m: dict = {"reached": {"carry": bool(carry.any()), "end": bool(end.any())}}
    m["object_final_error_m"] = float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3]))
    m["object_final_error_rad"] = float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T)))
    m["rigid_grasp"] = {
        "feedback_gain_1_s": scenario.cell.rigid_grasp_gain_1_s,
        "max_drift_m": float(np.nanmax(log["rigid_error_m"][carry])) if carry.any() else None,
        "max_drift_rad": float(np.nanmax(log["rigid_error_rad"][carry])) if carry.any() else None,
    }
    margins = {}
    for arm in ("left", "right"):
        q = log[f"q_{arm}"]
        margins[arm] = float(np.min(np.minimum(q - cell.q_min_rad(arm), cell.q_max_rad(arm) - q)))
    m["joint_limit_margin_rad"] = margins
    m["joint_limits_respected"] = all(v >= 0.0 for v in margins.values())
    m["min_tool_height_m"] = {arm: float(np.min(log[f"tool_height_{arm}_m"])) for arm in ("left", "right")}
    if end.any():
        t_end = log["t"][end][0]
        settled = end & (log["t"] >= t_end + scenario.transition_time_s)
        ydot = np.hstack([log["qdot_left"], log["qdot_right"]])[settled]
        m["end_max_joint_speed_rad_s"] = float(np.max(np.abs(ydot))) if ydot.size else None
    labels = {name: task.row_labels for name, task in h.tasks.items()}
    m["safety_during_carry"] = safety_report(log, carry, dt, labels)
    m["min_velocity_scale"] = float(np.min(log["velocity_scale"]))
    m["max_tool_speed_m_s"] = {
        arm: float(np.nanmax(np.linalg.norm(log[f"V_WT_{arm}"][:, 3:], axis=1))) for arm in ("left", "right")
    }
    return m
