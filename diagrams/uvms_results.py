"""The UVMS log (named arrays) and its metrics, from a run's raw loggers."""

from __future__ import annotations

import numpy as np

from controllers.se3 import rotation_log
from diagrams.results import loop_log
from diagrams.simulation import Simulation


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
    return {
        "vehicle_final_error_m": float(np.linalg.norm(X_end[:3, 3] - X_goal[:3, 3])),
        "vehicle_final_error_rad": float(np.linalg.norm(rotation_log(X_goal[:3, :3] @ X_end[:3, :3].T))),
        "min_true_altitude_m": float(np.min(log["true_altitude_m"])),
        "joint_limit_margin_rad": float(np.min(np.minimum(q - uvms.q_min_rad, uvms.q_max_rad - q))),
        "min_velocity_scale": float(np.min(log["velocity_scale"])),
    }
