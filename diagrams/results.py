"""A run's results folder: ``log.npz``, ``summary.json`` and ``recording.html``, written atomically.

The folder is built in a temporary sibling and renamed into place at the end, so a run that
fails never replaces a good result.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from diagrams.simulation import RunStats, Simulation, check_sampling


def monitor_arrays(
    layout: list[tuple[str, int]], data: np.ndarray, prefix: str = ""
) -> dict[str, np.ndarray]:
    """Split a controller's ``monitor`` log (N x 3 sum(dim)) into ``A/<task>``, ``xdot/<task>``
    and ``achieved/<task>`` (N x dim each)."""
    out = {}
    i = 0
    for name, dim in layout:
        out[f"{prefix}A/{name}"] = data[:, i : i + dim]
        out[f"{prefix}xdot/{name}"] = data[:, i + dim : i + 2 * dim]
        out[f"{prefix}achieved/{name}"] = data[:, i + 2 * dim : i + 3 * dim]
        i += 3 * dim
    return out


def loop_log(sim: Simulation, logs: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """The keys every mission logs: ``t``, ``phase``, ``phase_names``, ``velocity_scale`` and the
    priority monitor (``A/``, ``xdot/``, ``achieved/`` per task); checks all loggers agree on time."""
    log: dict[str, np.ndarray] = {"t": check_sampling(logs)}
    log["phase"] = logs["phase"][1][:, 0].astype(np.int64)
    log["phase_names"] = np.array(sim.plan.actions)
    log["velocity_scale"] = logs["velocity_scale"][1][:, 0]
    for layout in sim.monitors.values():
        log.update(monitor_arrays(layout, logs["monitor"][1]))
    return log


def goal_report(
    log: dict[str, np.ndarray],
    distance_m: float,
    distance_rad: float | None = None,
    at_goal: bool | None = None,
) -> dict:
    """Whether the run reached its goal (entered the plan's final action), when [s], and how far
    from the goal it ended (``distance_m`` [m], ``distance_rad`` [rad], the mission's measure).

    An unreachable goal is not a failure of the program: the run goes on to its duration and
    this report says "goal not reached" and by how much.

    With ``at_goal`` (the object ended within the goal tolerance) the final action is entered
    by a goal switch or by a stall watch: reached needs both the final action and ``at_goal``, and
    a run that entered it short of the goal is "goal not reached: stalled" (``stalled`` true)."""
    entered = np.flatnonzero(log["phase"] == len(log["phase_names"]) - 1)
    ended = entered.size > 0
    reached = ended if at_goal is None else ended and at_goal
    goal = {
        "reached": bool(reached),
        "status": "goal reached" if reached else "goal not reached",
        "time_to_reach_s": float(log["t"][entered[0]]) if reached else None,
        "final_distance_m": float(distance_m),
        "final_distance_rad": None if distance_rad is None else float(distance_rad),
    }
    if at_goal is not None:
        goal["stalled"] = bool(ended and not at_goal)
        if goal["stalled"]:
            goal["status"] = "goal not reached: stalled"
    return goal


def goal_line(goal: dict) -> str:
    """One line for the terminal: ``goal reached at t = 7.30 s`` or
    ``goal not reached: 0.533 m, 0.055 rad from it at the end``."""
    if goal["reached"]:
        return f"goal reached at t = {goal['time_to_reach_s']:.2f} s"
    rad = "" if goal.get("final_distance_rad") is None else f", {goal['final_distance_rad']:.3f} rad"
    return f"goal not reached: {goal['final_distance_m']:.3f} m{rad} from it at the end"


def phase_switches(t: np.ndarray, phase: np.ndarray, names: list[str]) -> list[dict]:
    """The instants at which the logged phase changes: ``[{t_s, from, to}]``."""
    k = np.flatnonzero(np.diff(phase) != 0) + 1
    return [{"t_s": float(t[i]), "from": names[int(phase[i - 1])], "to": names[int(phase[i])]} for i in k]


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.floating | float):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


LOG_COMPRESSLEVEL = 1
"""zlib level of ``log.npz``: ``np.savez_compressed`` uses zlib's default (6), which took about twice the
CPU time for a log 2 % smaller (mission 1's nominal run: 0.32 vs 0.17 s, 4.09 vs 4.17 MB)."""


def save_log(path: Path, log: dict[str, np.ndarray]) -> None:
    """``log`` as ``np.savez_compressed`` writes it (a zip of one ``.npy`` per key, read by ``np.load``),
    deflated at :data:`LOG_COMPRESSLEVEL`."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=LOG_COMPRESSLEVEL) as zf:
        for key, value in log.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=True)  # as savez


def hierarchy_tables(sim: Simulation) -> dict[str, list[dict]]:
    return {name: [dataclasses.asdict(row) for row in h.table()] for name, h in sim.hierarchies.items()}


def write_results(
    out_dir: Path,
    sim: Simulation,
    stats: RunStats,
    log: dict[str, np.ndarray],
    metrics: dict,
    recording_html: str | None,
) -> Path:
    """Write the three files into ``out_dir`` atomically (replacing a previous result only
    once everything is written). Returns ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    tmp.chmod(0o755)  # mkdtemp makes it private; a results folder is for everyone to read
    old = None
    try:
        save_log(tmp / "log.npz", log)
        summary = {
            "scenario": dataclasses.asdict(sim.scenario),
            "run": {
                "sim_time_s": stats.sim_time_s,
                "wall_time_s": stats.wall_time_s,
                "real_time_factor": stats.real_time_factor,
                "cpu_time_s": stats.cpu_time_s,
                "cpu_real_time_factor": stats.cpu_real_time_factor,
                "steps": stats.steps,
                "ended_by": stats.ended_by,
            },
            "phase_names": list(sim.plan.actions),
            "switches": phase_switches(log["t"], log["phase"], list(sim.plan.actions)),
            "hierarchy": hierarchy_tables(sim),
            "goal": metrics.get("goal"),
            "metrics": metrics,
            "log_keys": sorted(log),
        }
        (tmp / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
        if recording_html is not None:
            (tmp / "recording.html").write_text(recording_html)
        if out_dir.exists():
            old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
            out_dir.rename(old)
        tmp.rename(out_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists() and not out_dir.exists():
            old.rename(out_dir)  # the new result failed to land: put the good one back
        raise
    return out_dir
