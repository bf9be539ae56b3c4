"""Randomized robustness sweeps: seeded scenario draws, run serially, on worker processes or on a
Dask cluster, each run counted (limit crossings, altitude breaches, NaN commands, constraint drift,
goals reached) into ``results/robustness/robustness.json``.

A draw is a function of (sweep, master seed, index) alone: its seed is printed and its scenario
can be written as a file (``--dump-failures``) that ``tpik-lab run`` reruns alone. The records
hold no wall-clock times, so a sweep gives identical records however it is distributed.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from controllers.hierarchy import ActionState, UnifiedHierarchy
from diagrams.scenario import PANDA_REACH_M, PANDA_SHOULDERS_M, Scenario, check_sanity, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
TARGETS = {
    "joint_limit_crossings": 0,
    "altitude_breaches": 0,
    "nan_commands": 0,
    "speed_limit_exceedances": 0,
    "errors": 0,
}
"""What every sweep must total: a controller trusted on a real arm never crosses a limit."""


# ----- draws ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Draw:
    """One seeded run of a sweep: its scenario, whether the drawn goal/start is inside the
    workspace (``label``) and the drawn values (for printing)."""

    sweep: str
    index: int
    seed: int
    label: str
    values: dict
    scenario: Scenario


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the mission's base scenario file, the number of draws and how one is drawn
    (``draw(scenario, rng, index)`` edits a copy of the base and returns ``(label, values)``)."""

    name: str
    mission: str
    base: str
    runs: int
    duration_s: float
    draw: Callable[[Scenario, np.random.Generator, int], tuple[str, dict]]
    description: str


def draw_seed(master_seed: int, index: int) -> int:
    """The seed of draw ``index`` [0, 2**32): independent streams from one master seed."""
    return int(np.random.SeedSequence(master_seed, spawn_key=(index,)).generate_state(1)[0])


def _cell_reach_m(p) -> list[float]:
    return [math.dist(p, shoulder) for shoulder in PANDA_SHOULDERS_M]


def draw_object_goal(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Missions 2 and 3: an object goal, alternately inside both arms' workspace (every shoulder
    0.15 m within reach, 0.2 m above the table) and outside it (beyond one arm's reach, or low
    over the table) but still a valid scenario (within one arm's reach, above the table)."""
    inside = index % 2 == 0
    while True:
        p = [float(rng.uniform(-0.4, 1.5)), float(rng.uniform(-0.8, 0.8)), float(rng.uniform(0.02, 0.95))]
        reach = _cell_reach_m(p)
        valid = min(reach) < PANDA_REACH_M - 1e-3
        in_workspace = max(reach) < PANDA_REACH_M - 0.15 and p[2] > 0.2
        beyond = max(reach) > PANDA_REACH_M or p[2] < 0.1
        if valid and (in_workspace if inside else beyond):
            break
    scenario.cell.object_goal_m = [round(c, 4) for c in p]
    return ("inside" if inside else "outside"), {"object_goal_m": scenario.cell.object_goal_m}


_PANDA_Q0 = (0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872)
PANDA_SINGULAR_CASES = (
    ("left elbow stretched: q4 at its upper limit", {"q0_left_rad": {3: -0.0708}}, None),
    ("left wrist: axes 5 and 7 parallel, q6 = 0", {"q0_left_rad": {5: 0.0}}, None),
    (
        "left shoulder, elbow and wrist together: q2 = 0, q4 = -0.075, q6 = 0",
        {"q0_left_rad": {1: 0.0, 3: -0.075, 5: 0.0}},
        None,
    ),
    ("right wrist and elbow: q4 = -0.075, q6 = 0", {"q0_right_rad": {3: -0.075, 5: 0.0}}, None),
    ("right arm stretched to its reach: goal beyond it", {}, [-0.35, 0.0, 0.5]),
    ("left arm stretched to its reach: goal beyond it", {}, [1.45, -0.05, 0.45]),
)
"""Mission 2 started at (near-)singular configurations of a Panda, or driven to its reach.
The Panda's 6 x 7 tool Jacobian keeps rank 6 at any one alignment inside its joint limits
(q4 = 0, the stretched elbow, is just beyond the range): its smallest singular value drops from
0.22 (the lab's start) to 0.04-0.06 in these cases."""


def draw_singular_cell(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Case ``index`` of ``PANDA_SINGULAR_CASES`` (no randomness: the seed only names the draw)."""
    name, joints, goal = PANDA_SINGULAR_CASES[index % len(PANDA_SINGULAR_CASES)]
    values: dict = {"case": name}
    for field_name, changes in joints.items():
        q = list(_PANDA_Q0)
        for j, v in changes.items():
            q[j] = v
        setattr(scenario.cell, field_name, q)
        values[field_name] = q
    if goal is not None:
        scenario.cell.object_goal_m = list(goal)
        values["object_goal_m"] = list(goal)
    return "singular", values


def draw_uvms_start(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Mission 1: a start anywhere over the seabed 1.5-5 m above it (hull bottom), any heading,
    roll and pitch within +-0.15 rad, and a horizontal sea current of 0.05-0.15 m/s in any
    direction; the waypoint and the nodule stay the lab's."""
    from diagrams.plants.terrain import Terrain

    x, y = float(rng.uniform(5.0, 15.0)), float(rng.uniform(33.0, 43.0))
    z = float(Terrain().height_m(x, y)) + 0.42 + float(rng.uniform(1.5, 5.0))
    roll, pitch = (float(a) for a in rng.uniform(-0.15, 0.15, size=2))
    yaw = float(rng.uniform(-math.pi, math.pi))
    speed, heading = float(rng.uniform(0.05, 0.15)), float(rng.uniform(-math.pi, math.pi))
    scenario.uvms.eta0 = [round(v, 4) for v in (x, y, z, roll, pitch, yaw)]
    scenario.uvms.current_m_s = [
        round(speed * math.cos(heading), 4),
        round(speed * math.sin(heading), 4),
        0.0,
    ]
    return "start", {"eta0": scenario.uvms.eta0, "current_m_s": scenario.uvms.current_m_s}


_Q6_WAYPOINT = [9.3321, 38.2471, -38.0, 0.0, -0.06, 0.5]
"""Q6's waypoint, 3 m from the nodule: without the workspace task the base lands 2.1 m from it."""
UVMS_SINGULAR_CASES = (
    (
        "arm stretched to its reach: landed 2.1 m from the nodule (Q6 waypoint, no workspace task)",
        True,
        False,
    ),
    ("arm starts stretched straight up (q = 0: joints 1, 3, 5, 7 on one axis), nominal mission", False, True),
    ("both: starts straight up and lands out of reach", True, True),
)
"""Mission 1 with the ROBUST arm singular: driven to its reach at a nodule it cannot reach (the
tool task asks for the lost direction until the end of the run), and started straight up."""


def draw_uvms_singular(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Case ``index`` of ``UVMS_SINGULAR_CASES`` (no randomness: the seed only names the draw)."""
    name, out_of_reach, straight_up = UVMS_SINGULAR_CASES[index % len(UVMS_SINGULAR_CASES)]
    if out_of_reach:
        scenario.uvms.navigation_goal = list(_Q6_WAYPOINT)
        scenario.uvms.workspace.enabled = False
    if straight_up:
        scenario.uvms.q0_rad = [0.0] * 7
    return ("outside" if out_of_reach else "inside"), {"case": name}


def draw_altimeter_dropout(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Mission 1 from a random start (as ``mission1_starts``) with one or two altimeter outages of
    0.5-3 s starting anywhere in the first 40 s (navigation and landing), readings absent or NaN."""
    label, values = draw_uvms_start(scenario, rng, index)
    outages, t = [], 0.0
    for _ in range(int(rng.integers(1, 3))):
        start = round(float(rng.uniform(t + 2.0, t + 20.0)), 2)
        length = round(float(rng.uniform(0.5, 3.0)), 2)
        outages.append([start, round(start + length, 2)])
        t = start + length
    scenario.uvms.altimeter.outages_s = outages
    scenario.uvms.altimeter.outage_mode = str(rng.choice(["none", "nan"]))
    values = {**values, "outages_s": outages, "outage_mode": scenario.uvms.altimeter.outage_mode}
    return "dropout", values


BROKER_FAULTS = (
    ("message loss 10 %", {"loss_probability": 0.1}),
    ("message loss 30 %", {"loss_probability": 0.3}),
    *((f"delay {k} control period{'s' if k > 1 else ''}", {"delay_periods": k}) for k in range(1, 6)),
    ("silence 0.5 s from t = 8 s (timeout 0.1 s)", {"outages_s": [[8.0, 8.5]]}),
)
"""Mission 3's link faults: loss, delays of 1-5 control periods, and a silence beyond the timeout."""


def draw_broker_fault(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Fault ``index`` of ``BROKER_FAULTS`` on the nominal mission 3 (losses drawn from the seed)."""
    name, changes = BROKER_FAULTS[index % len(BROKER_FAULTS)]
    for key, value in changes.items():
        setattr(scenario.cooperative.broker, key, copy.deepcopy(value))
    return "fault", {"fault": name}


LINK_MAX_LOSS = 0.85
LINK_MAX_DELAY = 8
"""The largest delay the default timeout (0.1 s = 20 periods) carries: a round trip 2 d + 3."""
LINK_OUTAGE_WHO = ("left", "right", "both")


def draw_link(scenario: Scenario, rng: np.random.Generator, index: int) -> tuple[str, dict]:
    """Mission 3's nominal carry over a drawn link: loss in [0, 0.85], a delay of 0-8 periods, and
    one outage of 0.05-0.6 s in the carry (8-13 s) of the left agent, the right one (one agent at
    a time) or both, in turn by index."""
    b = scenario.cooperative.broker
    b.loss_probability = round(float(rng.uniform(0.0, LINK_MAX_LOSS)), 3)
    b.delay_periods = int(rng.integers(0, LINK_MAX_DELAY + 1))
    start = round(float(rng.uniform(8.0, 13.0)), 3)
    window = [start, round(start + float(rng.uniform(0.05, 0.6)), 3)]
    who = LINK_OUTAGE_WHO[index % len(LINK_OUTAGE_WHO)]
    if who == "both":
        b.outages_s = [window]
    else:
        setattr(b, f"{who}_outages_s", [window])
    values = {
        "loss_probability": b.loss_probability,
        "delay_periods": b.delay_periods,
        "outage": who,
        "window_s": window,
    }
    return f"{who} out", values


SWEEPS: dict[str, SweepSpec] = {
    "mission2_goals": SweepSpec(
        name="mission2_goals",
        mission="bimanual",
        base="ex2.yaml",
        runs=100,
        duration_s=20.0,
        draw=draw_object_goal,
        description="mission 2: random object goals inside and outside the two arms' workspace",
    ),
    "mission2_singular": SweepSpec(
        name="mission2_singular",
        mission="bimanual",
        base="ex2.yaml",
        runs=len(PANDA_SINGULAR_CASES),
        duration_s=20.0,
        draw=draw_singular_cell,
        description="mission 2 from the Panda's wrist and elbow singularities; arms stretched to their reach",
    ),
    "mission1_starts": SweepSpec(
        name="mission1_starts",
        mission="uvms",
        base="ex1.yaml",
        runs=50,
        duration_s=120.0,
        draw=draw_uvms_start,
        description="mission 1: random vehicle starts (position, heading, attitude) with a sea current",
    ),
    "mission1_singular": SweepSpec(
        name="mission1_singular",
        mission="uvms",
        base="ex1.yaml",
        runs=len(UVMS_SINGULAR_CASES),
        duration_s=60.0,
        draw=draw_uvms_singular,
        description="mission 1 with the arm singular: stretched to its reach at an unreachable nodule, "
        "started straight up",
    ),
    "mission1_dropout": SweepSpec(
        name="mission1_dropout",
        mission="uvms",
        base="ex1.yaml",
        runs=20,
        duration_s=120.0,
        draw=draw_altimeter_dropout,
        description="mission 1: random starts with one or two altimeter outages (absent or NaN readings)",
    ),
    "mission3_goals": SweepSpec(
        name="mission3_goals",
        mission="cooperative",
        base="ex3.yaml",
        runs=100,
        duration_s=25.0,
        draw=draw_object_goal,
        description="mission 3: random object goals inside and outside the two arms' workspace",
    ),
    "mission3_broker": SweepSpec(
        name="mission3_broker",
        mission="cooperative",
        base="ex3.yaml",
        runs=len(BROKER_FAULTS),
        duration_s=25.0,
        draw=draw_broker_fault,
        description="mission 3 over a faulty link: loss 10 % and 30 %, delays 1-5 periods, silence",
    ),
    "mission3_link": SweepSpec(
        name="mission3_link",
        mission="cooperative",
        base="ex3.yaml",
        runs=51,
        duration_s=25.0,
        draw=draw_link,
        description="mission 3 over drawn links: loss 0-85 %, delays 0-8 periods, one agent's outage or both",
    ),
}
"""The sweeps ``tpik-lab sweep`` knows (a mission adds its own here)."""


def make_draws(
    spec: SweepSpec, master_seed: int = 0, runs: int | None = None, duration_s: float | None = None
) -> list[Draw]:
    """The sweep's draws ``0 .. runs-1`` (default ``spec.runs``), each run capped at ``duration_s``
    (default ``spec.duration_s``) and without a Meshcat recording."""
    base = load_scenario(SCENARIOS / spec.base)
    draws = []
    for index in range(spec.runs if runs is None else runs):
        seed = draw_seed(master_seed, index)
        scenario = copy.deepcopy(base)
        scenario.name = f"{spec.name}_{index:03d}"
        scenario.description = f"{spec.name} draw {index} (master seed {master_seed}, draw seed {seed})"
        scenario.seed = seed
        scenario.duration_s = spec.duration_s if duration_s is None else duration_s
        scenario.recording.meshcat_recording = False
        label, values = spec.draw(scenario, np.random.default_rng(seed), index)
        check_sanity(scenario)  # a draw is always a valid scenario
        draws.append(Draw(spec.name, index, seed, label, values, scenario))
    return draws


def scenario_yaml(scenario: Scenario) -> str:
    """The whole scenario as a file ``tpik-lab run`` loads back to an equal scenario."""
    return yaml.safe_dump(dataclasses.asdict(scenario), sort_keys=False)


# ----- counting one run ------------------------------------------------------------------------------
def in_force(log: dict[str, np.ndarray], hierarchy: UnifiedHierarchy, task: str) -> np.ndarray:
    """Samples at which ``task`` is fully switched on (transition factor 1): where its threshold is
    a promise; inside a ramp (or outside its actions) it is not yet, or no longer, enforced."""
    t, phase, names = log["t"], log["phase"], [str(n) for n in log["phase_names"]]
    record = hierarchy.tasks[task]
    mask = np.zeros(len(t), dtype=bool)
    state = ActionState(names[phase[0]]) if len(t) else None
    for k in range(len(t)):
        if k > 0 and phase[k] != phase[k - 1]:
            state = state.switched_to(names[phase[k]], float(t[k]))
        mask[k] = hierarchy.transition_factor(record, state, float(t[k])) >= 1.0 - 1e-12
    return mask


def count_outside(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> tuple[int, float]:
    """Samples (rows of ``q``) with any joint outside ``[q_min, q_max]``, and the smallest margin [rad]."""
    margin = np.minimum(q - q_min, q_max - q)
    return int(np.sum(np.any(margin < 0.0, axis=1))), float(np.min(margin))


def count_below(height_m: np.ndarray, h_min_m: float, enforced: np.ndarray) -> tuple[int, float | None]:
    """Enforced samples below ``h_min_m`` (through the whole buffer), and the smallest margin [m]."""
    if not enforced.any():
        return 0, None
    margin = height_m[enforced] - h_min_m
    return int(np.sum(margin < 0.0)), float(np.min(margin))


def count_non_finite(*commands: np.ndarray) -> int:
    """Samples at which any command component is NaN or infinite."""
    return int(np.sum(~np.all(np.isfinite(np.hstack(commands)), axis=1)))


def command_steps(
    log: dict[str, np.ndarray], ydot: np.ndarray, ydot_max: np.ndarray, dt_s: float, T_s: float
) -> dict:
    """Speed-limit exceedances and the largest change of the command between two steps.

    ``ydot`` (N x n) against ``ydot_max`` (n); steps across an action switch are told apart (a
    binary task switches there in one step). ``bell_bound`` is what a smooth transition alone
    allows per step: the steepest slope of a bell over ``T_s``, ``pi / (2 T)``, times ``dt`` and a
    full reversal ``2 ydot_max``, as a fraction of ``ydot_max``.
    """
    ratio = np.abs(ydot) / ydot_max
    finite = np.all(np.isfinite(ydot), axis=1)
    out = {
        "speed_limit_exceedances": int(np.sum(np.any(ratio[finite] > 1.0 + 1e-9, axis=1))),
        "max_speed_ratio": float(np.max(ratio[finite])) if finite.any() else None,
        "bell_bound_ratio": math.pi / (2.0 * T_s) * dt_s * 2.0,
    }
    both = finite[1:] & finite[:-1]
    steps = np.abs(np.diff(ydot, axis=0)) / ydot_max
    steps[~both] = 0.0
    if steps.size == 0:
        return {**out, "max_command_step_ratio": None}
    k, j = np.unravel_index(int(np.argmax(steps)), steps.shape)
    at_switch = np.diff(log["phase"]) != 0
    steady = steps[~at_switch]
    out.update(
        max_command_step_ratio=float(steps[k, j]),
        max_command_step=float(steps[k, j] * ydot_max[j]),
        max_command_step_t_s=float(log["t"][k + 1]),
        max_command_step_component=int(j),
        max_command_step_at_switch=bool(at_switch[k]),
        max_command_step_outside_switches_ratio=float(np.max(steady)) if steady.size else None,
    )
    return out


def measure_cell(outcome) -> dict:
    """Counts of a mission-2 run (both arms)."""
    sim, log, metrics = outcome.sim, outcome.log, outcome.metrics
    cell, h = sim.extra["cell"], sim.hierarchies["tpik"]
    h_min = sim.scenario.cell.min_altitude.h_min_m
    crossings, margins, breaches, heights = 0, [], 0, []
    for arm in ("left", "right"):
        n, m = count_outside(log[f"q_{arm}"], cell.q_min_rad(arm), cell.q_max_rad(arm))
        crossings += n
        margins.append(m)
        b, hm = count_below(log[f"tool_height_{arm}_m"], h_min, in_force(log, h, f"min_altitude_{arm}"))
        breaches += b
        heights += [] if hm is None else [hm]
    drift = metrics.get("rigid_grasp", {})
    s = sim.scenario
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    steps = command_steps(log, ydot, sim.extra["ydot_max"], s.dt_s, s.transition_time_s)
    return {
        **steps,
        "joint_limit_crossings": crossings,
        "min_joint_margin_rad": min(margins),
        "altitude_breaches": breaches,
        "min_altitude_margin_m": min(heights) if heights else None,
        "nan_commands": count_non_finite(log["qdot_left"], log["qdot_right"]),
        "max_constraint_drift_m": drift.get("max_drift_m"),
        "max_constraint_drift_rad": drift.get("max_drift_rad"),
    }


def measure_uvms(outcome) -> dict:
    """Counts of a mission-1 run (arm limits, hull altitude over the true seabed)."""
    sim, log = outcome.sim, outcome.log
    uvms, h = sim.extra["uvms"], sim.hierarchies["tpik"]
    crossings, margin = count_outside(log["q"], uvms.q_min_rad, uvms.q_max_rad)
    breaches, alt_margin = count_below(
        log["true_altitude_m"], sim.scenario.uvms.min_altitude.h_min_m, in_force(log, h, "min_altitude")
    )
    s = sim.scenario
    ydot = np.hstack([log["qdot"], log["nu"]])
    steps = command_steps(log, ydot, sim.extra["ydot_max"], s.dt_s, s.transition_time_s)
    return {
        **steps,
        "joint_limit_crossings": crossings,
        "min_joint_margin_rad": margin,
        "altitude_breaches": breaches,
        "min_altitude_margin_m": alt_margin,
        "nan_commands": count_non_finite(log["qdot"], log["nu"]),
        **_frozen_vehicle_drift(log),
        "stale_altimeter_samples": outcome.metrics["altimeter"]["stale_samples"],
        "max_descent_while_stale_m": outcome.metrics["altimeter"]["max_descent_while_stale_m"],
    }


def _frozen_vehicle_drift(log: dict[str, np.ndarray]) -> dict:
    """How far the vehicle moved [m, rad] while ``vehicle_frozen`` (a constraint) held it: from its
    pose at the switch into ``fixed_base_manipulation`` to the end of the run."""
    names = [str(n) for n in log["phase_names"]]
    if "fixed_base_manipulation" not in names:
        return {"max_constraint_drift_m": None, "max_constraint_drift_rad": None}
    frozen = np.flatnonzero(log["phase"] >= names.index("fixed_base_manipulation"))
    if frozen.size == 0:
        return {"max_constraint_drift_m": None, "max_constraint_drift_rad": None}
    X = log["X_WV"][frozen]
    dp = np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1)
    cos = np.clip((np.einsum("nij,ij->n", X[:, :3, :3], X[0, :3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return {
        "max_constraint_drift_m": float(np.max(dp)),
        "max_constraint_drift_rad": float(np.max(np.arccos(cos))),
    }


def measure_cooperative(outcome) -> dict:
    """Counts of a mission-3 run (each agent's limits and heights; the relative-pose drift while
    cooperating; how long each agent was stopped by the broker's timeout)."""
    sim, log, metrics = outcome.sim, outcome.log, outcome.metrics
    cell, s = sim.extra["cell"], sim.scenario
    crossings, margins, breaches, heights = 0, [], 0, []
    for arm in ("left", "right"):
        n, m = count_outside(log[f"q_{arm}"], cell.q_min_rad(arm), cell.q_max_rad(arm))
        crossings += n
        margins.append(m)
        enforced = in_force(log, sim.hierarchies[arm], "min_altitude")
        b, hm = count_below(log[f"tool_height_{arm}_m"], s.cell.min_altitude.h_min_m, enforced)
        breaches += b
        heights += [] if hm is None else [hm]
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    ydot_max = np.tile(sim.extra["ydot_max"], 2)
    drift = metrics.get("relative_pose_drift", {})
    link = metrics.get("link", {})
    return {
        **command_steps(log, ydot, ydot_max, s.dt_s, s.transition_time_s),
        "joint_limit_crossings": crossings,
        "min_joint_margin_rad": min(margins),
        "altitude_breaches": breaches,
        "min_altitude_margin_m": min(heights) if heights else None,
        "nan_commands": count_non_finite(log["qdot_left"], log["qdot_right"]),
        "max_constraint_drift_m": drift.get("cooperate_max_m"),
        "max_constraint_drift_rad": drift.get("cooperate_max_rad"),
        "timed_out_s": {arm: link.get(arm, {}).get("timed_out_s") for arm in ("left", "right")},
        "max_speed_while_timed_out_rad_s": {arm: _speed_while(log, arm) for arm in ("left", "right")},
        "link_stops": {arm: link.get("events", {}).get(arm, {}).get("stops") for arm in ("left", "right")},
        "stopped_s": {arm: link.get(arm, {}).get("stopped_s") for arm in ("left", "right")},
        "constraint_drift_exceedances": int(
            np.sum(
                log["rigid_error_m"][log["phase"] == list(log["phase_names"]).index("cooperate")]
                > DRIFT_TARGET_M
            )
        ),
        "goal_status": metrics.get("goal", {}).get("status"),
    }


DRIFT_TARGET_M = 1e-3
"""Mission 3: the tools' relative pose must stay within this of the grasp while cooperating."""


def _speed_while(log: dict[str, np.ndarray], arm: str) -> float | None:
    """Largest joint speed [rad/s] of ``arm`` while the broker's timeout stopped it."""
    stopped = log[f"timed_out_{arm}"] == 1
    return float(np.max(np.abs(log[f"qdot_{arm}"][stopped]))) if stopped.any() else None


MEASURES: dict[str, Callable] = {
    "bimanual": measure_cell,
    "uvms": measure_uvms,
    "cooperative": measure_cooperative,
}
"""Each mission's counts of one run (a mission adds its own here)."""


_COUNTED = (
    "joint_limit_crossings",
    "altitude_breaches",
    "nan_commands",
    "speed_limit_exceedances",
    "constraint_drift_exceedances",
)
"""A run with any of these above 0 failed its targets."""


def run_draw(draw: Draw) -> dict:
    """Simulate one draw and count it; a run that raises is recorded (``status: error``), not lost."""
    from diagrams.run import simulate
    from diagrams.systems.controller import NonFiniteCommandError

    record = {"index": draw.index, "seed": draw.seed, "label": draw.label, "values": draw.values}
    try:
        outcome = simulate(draw.scenario)
        counts = MEASURES[draw.scenario.mission](outcome)
    except Exception as e:  # counted, reported, and rerunnable from its dumped scenario
        record.update(status="error", error=f"{type(e).__name__}: {e}".replace("\n", " "))
        record["nan_commands"] = 1 if isinstance(e, NonFiniteCommandError) else 0
        record["failed"] = True
        return record
    goal = outcome.metrics.get("goal", {})
    record.update(
        status="ok",
        error=None,
        ended_by=outcome.stats.ended_by,
        sim_time_s=outcome.stats.sim_time_s,
        goal_reached=bool(goal.get("reached")),
        time_to_reach_s=goal.get("time_to_reach_s"),
        final_distance_m=goal.get("final_distance_m"),
        min_velocity_scale=float(np.min(outcome.log["velocity_scale"])),
        action_switches=int(np.sum(np.diff(outcome.log["phase"]) != 0)),
        **counts,
    )
    record["failed"] = any(record.get(k, 0) > 0 for k in _COUNTED)
    return record


# ----- running many ----------------------------------------------------------------------------------
def run_draws(
    draws: list[Draw],
    workers: int = 1,
    scheduler: str | None = None,
    on_done: Callable[[Draw, dict], None] | None = None,
) -> list[dict]:
    """Records of every draw in index order: serially (``workers <= 1``), on ``workers`` local
    processes, or on the Dask cluster whose scheduler listens at ``scheduler`` (``tcp://host:port``)."""
    by_index = {d.index: d for d in draws}
    records: dict[int, dict] = {}

    def done(record: dict) -> None:
        records[record["index"]] = record
        if on_done is not None:
            on_done(by_index[record["index"]], record)

    if scheduler is not None:
        from dask.distributed import Client, as_completed

        with Client(scheduler, timeout="20s") as client:
            futures = client.map(run_draw, draws, pure=False)
            for future in as_completed(futures):
                done(future.result())
    elif workers <= 1 or len(draws) <= 1:
        for d in draws:
            done(run_draw(d))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: each worker imports Drake afresh (no fork of a process holding Drake's threads).
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(draws)), mp_context=ctx) as pool:
            for future in as_completed([pool.submit(run_draw, d) for d in draws]):
                done(future.result())
    return [records[i] for i in sorted(records)]


def totals(spec: SweepSpec, records: list[dict]) -> dict:
    """The sweep's counts over its records."""
    ok = [r for r in records if r["status"] == "ok"]
    times = [r["time_to_reach_s"] for r in ok if r["goal_reached"]]
    drifts = [r["max_constraint_drift_m"] for r in ok if r.get("max_constraint_drift_m") is not None]

    def reached(label: str) -> str:
        of = [r for r in ok if r["label"] == label]
        return f"{sum(r['goal_reached'] for r in of)}/{len([r for r in records if r['label'] == label])}"

    return {
        "sweep": spec.name,
        "mission": spec.mission,
        "runs": len(records),
        "goals_reached": sum(r["goal_reached"] for r in ok),
        "reached": f"{sum(r['goal_reached'] for r in ok)}/{len(records)}",
        "reached_inside": reached("inside"),
        "reached_outside": reached("outside"),
        "median_time_to_reach_s": float(np.median(times)) if times else None,
        "max_time_to_reach_s": max(times) if times else None,
        "joint_limit_crossings": sum(r["joint_limit_crossings"] for r in ok),
        "altitude_breaches": sum(r["altitude_breaches"] for r in ok),
        "nan_commands": sum(r["nan_commands"] for r in records),
        "speed_limit_exceedances": sum(r["speed_limit_exceedances"] for r in ok),
        "max_speed_ratio": max(
            (r["max_speed_ratio"] for r in ok if r["max_speed_ratio"] is not None), default=None
        ),
        "max_command_step_ratio": max(
            (r["max_command_step_ratio"] for r in ok if r["max_command_step_ratio"] is not None), default=None
        ),
        "max_command_step_outside_switches_ratio": max(
            (
                r["max_command_step_outside_switches_ratio"]
                for r in ok
                if r.get("max_command_step_outside_switches_ratio") is not None
            ),
            default=None,
        ),
        "bell_bound_ratio": ok[0]["bell_bound_ratio"] if ok else None,
        "max_constraint_drift_m": max(drifts) if drifts else None,
        "min_joint_margin_rad": min((r["min_joint_margin_rad"] for r in ok), default=None),
        "min_altitude_margin_m": min(
            (r["min_altitude_margin_m"] for r in ok if r["min_altitude_margin_m"] is not None), default=None
        ),
        "constraint_drift_exceedances": sum(r.get("constraint_drift_exceedances", 0) for r in ok)
        if spec.mission == "cooperative"
        else None,
        "link_stops": sum(sum(v or 0 for v in r.get("link_stops", {}).values()) for r in ok)
        if spec.mission == "cooperative"
        else None,
        "errors": sum(r["status"] == "error" for r in records),
        "failed_draws": [r["index"] for r in records if r["failed"]],
        "stale_altimeter_samples": sum(r.get("stale_altimeter_samples", 0) for r in ok)
        if spec.mission == "uvms"
        else None,
        "max_descent_while_stale_m": max(
            (r["max_descent_while_stale_m"] for r in ok if r.get("max_descent_while_stale_m") is not None),
            default=None,
        ),
    }


TABLE_COLUMNS = (
    ("sweep", "sweep"),
    ("runs", "runs"),
    ("reached", "goals reached"),
    ("reached_inside", "reached (inside)"),
    ("reached_outside", "reached (outside)"),
    ("median_time_to_reach_s", "median time to goal [s]"),
    ("joint_limit_crossings", "joint-limit crossings"),
    ("altitude_breaches", "altitude breaches"),
    ("nan_commands", "NaN commands"),
    ("speed_limit_exceedances", "speed-limit exceedances"),
    ("max_command_step_ratio", "largest command step [x limit]"),
    ("max_constraint_drift_m", "max constraint drift [m]"),
    ("stale_altimeter_samples", "stale altimeter samples"),
    ("max_descent_while_stale_m", "max descent while stale [m]"),
    ("link_stops", "link stops (mission 3)"),
    ("errors", "errors"),
)


def table_cell(v) -> str:
    """One value of the totals table as printed (README, report): ``-`` for None, 3 digits."""
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def table_markdown(rows: Iterable[dict]) -> str:
    lines = ["| " + " | ".join(h for _, h in TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    lines += ["| " + " | ".join(table_cell(r.get(k)) for k, _ in TABLE_COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def write_robustness(path: Path, results: dict[str, dict]) -> dict:
    """Merge ``results`` (sweep name -> ``{"master_seed", "totals", "draws"}``) into the JSON at
    ``path`` (other sweeps' entries kept), with the table and the targets; written atomically."""
    path = Path(path)
    doc = {"sweeps": {}}
    if path.exists():
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            doc = {"sweeps": {}}
    doc.setdefault("sweeps", {}).update(results)
    rows = [doc["sweeps"][name]["totals"] for name in sorted(doc["sweeps"])]
    doc["targets"] = TARGETS
    doc["targets_met"] = all(r[k] == v for r in rows for k, v in TARGETS.items())
    doc["table"] = rows
    doc["table_markdown"] = table_markdown(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return doc


def dump_scenarios(draws: Iterable[Draw], folder: Path) -> list[Path]:
    """Write each draw's scenario as ``<folder>/<scenario name>.yaml`` (rerun: ``tpik-lab run FILE``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for d in draws:
        p = folder / f"{d.scenario.name}.yaml"
        header = f"# {d.scenario.description}; drawn {d.values} ({d.label} the workspace)\n"
        p.write_text(header + scenario_yaml(d.scenario))
        paths.append(p)
    return paths


def draw_line(d: Draw, r: dict) -> str:
    """One printed line per draw: its seed and values, and what it counted."""
    values = ", ".join(f"{k} {v}" for k, v in d.values.items())
    head = f"{d.sweep} #{d.index:03d} seed {d.seed} {values} ({d.label})"
    if r["status"] == "error":
        return f"{head}: ERROR {r['error']}"
    if r["goal_reached"]:
        goal = f"reached at {r['time_to_reach_s']:.2f} s"
    else:
        goal = f"not reached ({r['final_distance_m']:.3f} m)"
    flag = "  FAILED" if r["failed"] else ""
    stale = ""
    if r.get("stale_altimeter_samples"):
        stale = (
            f", stale altimeter samples {r['stale_altimeter_samples']}"
            f" (descent while stale {1e3 * r['max_descent_while_stale_m']:.1f} mm)"
        )
    link = ""
    if r.get("link_stops") is not None:
        drift = r.get("max_constraint_drift_m")
        link = (
            f", drift {'-' if drift is None else f'{1e3 * drift:.3f} mm'}, "
            f"stops {r['link_stops'].get('left')}/{r['link_stops'].get('right')}"
        )
    return (
        f"{head}: goal {goal}; crossings {r['joint_limit_crossings']}, breaches {r['altitude_breaches']}, "
        f"NaN {r['nan_commands']}{stale}{link}{flag}"
    )
