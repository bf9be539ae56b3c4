"""Synthetic named logs for the metric tests: the real mission's Simulation (built from its scenario
YAML, never run) beside a log whose every series is quiet (constant, inside its limits) until a test
writes the feature whose answer it knows by hand."""

from __future__ import annotations

import copy
import dataclasses
import functools
from pathlib import Path

import numpy as np

from diagrams.run import build
from diagrams.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def _built(name: str):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    scenario.recording.meshcat_recording = False
    return build(scenario)


def simulation(name: str, **scenario_changes):
    """The real Simulation of ``scenarios/<name>.yaml`` (built once per process); with
    ``scenario_changes`` (``"uvms.landing.gated": False``) a copy whose scenario has those fields."""
    sim = _built(name)
    if not scenario_changes:
        return sim
    scenario = copy.deepcopy(sim.scenario)
    for path, value in scenario_changes.items():
        *parents, leaf = path.split(".")
        obj = scenario
        for p in parents:
            obj = getattr(obj, p)
        setattr(obj, leaf, value)
    return dataclasses.replace(sim, scenario=scenario)


def Rz(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def moved(X: np.ndarray, dp_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> np.ndarray:
    """``X`` translated by ``dp_m`` (world) and turned by ``yaw_rad`` about world z (left product)."""
    Y = np.array(X, dtype=float)
    Y[:3, :3] = Rz(yaw_rad) @ Y[:3, :3]
    Y[:3, 3] = Y[:3, 3] + np.asarray(dp_m, dtype=float)
    return Y


def phases(sim, counts: dict[str, int]) -> dict[str, np.ndarray]:
    """``t`` (the scenario's period), ``phase`` and ``phase_names``: ``counts`` rows of each action of
    the plan, in the plan's order (an action absent from ``counts``: not entered)."""
    names = list(sim.plan.actions)
    phase = np.concatenate([np.full(counts[a], names.index(a), dtype=np.int64) for a in names if a in counts])
    n = len(phase)
    return {"t": np.arange(n) * sim.scenario.dt_s, "phase": phase, "phase_names": np.array(names)}


def rows_of(log: dict, action: str) -> np.ndarray:
    """The rows of ``action`` in ``log``."""
    return np.flatnonzero(log["phase"] == list(log["phase_names"]).index(action))


def tiled(X: np.ndarray, n: int) -> np.ndarray:
    return np.tile(np.asarray(X, dtype=float), (n, 1, 1))


def uvms_log(sim, counts: dict[str, int]) -> dict[str, np.ndarray]:
    """Mission 1: the vehicle parked at its navigation goal, 3 m above a flat seabed, level, aligned,
    arm at mid-range, no stale reading, no activation, no contact, a 0.1 m/s current."""
    log = phases(sim, counts)
    n = len(log["t"])
    uvms = sim.extra["uvms"]
    X_goal = sim.extra["X_WV_goal"].GetAsMatrix4()
    log["q"] = np.tile(0.5 * (uvms.q_min_rad + uvms.q_max_rad), (n, 1))
    log["qdot"] = np.zeros((n, 7))
    log["nu"] = np.zeros((n, 6))
    log["X_WV"] = tiled(X_goal, n)
    log["X_WB"] = tiled(moved(X_goal, (0.0, 0.0, -0.5)), n)
    log["horizontal_attitude_rad"] = np.zeros(n)
    log["true_altitude_m"] = np.full(n, 3.0)
    log["velocity_scale"] = np.ones(n)
    for name, rows in sim.monitors["tpik"]:
        log[f"A/{name}"] = np.zeros((n, rows))
    log["altitude_m"] = np.full(n, 3.0)
    log["altitude_age_s"] = np.zeros(n)
    log["altitude_stale"] = np.zeros(n, bool)
    log["hull_clearance_m"] = np.full(n, 3.0)
    log["predicted_clearance_m"] = np.full(n, 3.0)
    log["misalignment_rad"] = np.zeros(n)
    log["workspace_distance_m"] = np.full(n, 0.5)
    log["in_contact"] = np.zeros(n)
    log["current_m_s"] = np.tile([0.1, 0.0, 0.0], (n, 1))
    log["tool_goal_distance_m"] = np.full(n, 1.0)
    log["tool_axis_angle_rad"] = np.zeros(n)
    return log


def uvms_dynamic_log(sim, counts: dict[str, int]) -> dict[str, np.ndarray]:
    """:func:`uvms_log` with the dynamic keys: no thrust, no torque, no saturation, the measured twist
    equal to the commanded one, not landed, no contact force."""
    log = uvms_log(sim, counts)
    n = len(log["t"])
    log["thrust_n"] = np.zeros((n, 8))
    log["thrust_saturated"] = np.zeros(n)
    log["torque_saturated"] = np.zeros(n)
    log["arm_torque_n_m"] = np.zeros((n, 7))
    log["nu_measured"] = log["nu"].copy()
    log["landed"] = np.zeros(n)
    log["contact_force_n"] = np.zeros(n)
    return log


def _cell_common(sim, counts: dict[str, int], arms=("left", "right")) -> dict[str, np.ndarray]:
    log = phases(sim, counts)
    n = len(log["t"])
    cell = sim.extra["cell"]
    for arm in arms:
        log[f"q_{arm}"] = np.tile(0.5 * (cell.q_min_rad(arm) + cell.q_max_rad(arm)), (n, 1))
        log[f"qdot_{arm}"] = np.zeros((n, 7))
        log[f"tool_height_{arm}_m"] = np.full(n, 0.4)
        log[f"V_WT_{arm}"] = np.zeros((n, 6))
        log[f"X_WT_{arm}"] = tiled(np.eye(4), n)
    log["X_WO"] = tiled(sim.extra["X_WO_goal"], n)
    log["velocity_scale"] = np.ones(n)
    log["rigid_error_m"] = np.full(n, np.nan)
    log["rigid_error_rad"] = np.full(n, np.nan)
    log["tool_distance_m"] = np.full(n, 0.6)
    return log


def bimanual_log(sim, counts: dict[str, int]) -> dict[str, np.ndarray]:
    """Mission 2: the bar held at its goal, the arms at mid-range and still, no activation; the grasp
    (the rigid error's first finite row) at the first carry row, its error 0 from then."""
    log = _cell_common(sim, counts)
    n = len(log["t"])
    for name, rows in sim.monitors["tpik"]:
        log[f"A/{name}"] = np.zeros((n, rows))
    log["V_WO"] = np.zeros((n, 6))
    log["V_WO_desired"] = np.zeros((n, 6))
    if "carry" in counts:
        k0 = rows_of(log, "carry")[0]
        log["rigid_error_m"][k0:] = 0.0
        log["rigid_error_rad"][k0:] = 0.0
    return log


def cooperative_log(sim, counts: dict[str, int]) -> dict[str, np.ndarray]:
    """Mission 3: as :func:`bimanual_log`, both agents' object estimates at the goal; the link fresh
    (age one period), never timed out, full speed; desired, sent and achieved twists all
    ``[0, 0, 0, 0.1, 0, 0]`` (0.1 m/s along x, no rotation) during ``cooperate``, zero elsewhere."""
    log = _cell_common(sim, counts)
    n = len(log["t"])
    dt = sim.scenario.dt_s
    log["X_WO_right"] = log["X_WO"].copy()
    for agent, layout in sim.monitors.items():
        for name, rows in layout:
            log[f"A/{agent}/{name}"] = np.zeros((n, rows))
    coop = log["phase"] == list(log["phase_names"]).index("cooperate")
    V = np.zeros((n, 6))
    V[coop, 3] = 0.1
    log["V_WO_desired"] = V.copy()
    for arm in ("left", "right"):
        log[f"velocity_scale_{arm}"] = np.ones(n)
        log[f"V_WO_desired_{arm}"] = V.copy()
        log[f"V_WO_sent_{arm}"] = V.copy()
        log[f"V_WO_achieved_{arm}"] = V.copy()
        log[f"broker_age_s_{arm}"] = np.full(n, dt)
        log[f"timed_out_{arm}"] = np.zeros(n)
        log[f"speed_{arm}"] = np.ones(n)
        log[f"pair_scale_{arm}"] = np.ones(n)
    log["V_WO_achieved_difference"] = log["V_WO_achieved_left"] - log["V_WO_achieved_right"]
    if coop.any():
        k0 = np.flatnonzero(coop)[0]
        log["rigid_error_m"][k0:] = 0.0
        log["rigid_error_rad"][k0:] = 0.0
    return log


def cell_dynamic_keys(log: dict[str, np.ndarray], sim) -> dict[str, np.ndarray]:
    """Add the dynamic cell's keys to a mission 2 or 3 log: no tracking error, no torque, no internal
    wrench, the measured bar at the goal, grasped."""
    n = len(log["t"])
    for arm in ("left", "right"):
        log[f"tracking_error_{arm}_rad"] = np.zeros((n, 7))
        log[f"tau_{arm}"] = np.zeros((n, 7))
    log["F_internal"] = np.zeros((n, 6))
    log["X_WB"] = tiled(sim.extra["X_WO_goal"], n)
    log["grasped"] = np.ones(n)
    return log
