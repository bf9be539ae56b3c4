"""Mission 1's runs in one line each (``nox -s ex1`` runs ``python -m report.ex1_runs --run``:
every scenario of ``EX1_RUNS`` into ``results/<name>``; without ``--run`` it reads the folders)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

EX1_RUNS = (
    "ex1",
    "ex1_q4_gain0001_lab",
    "ex1_q4_gain01_lab",
    "ex1_q4_gain10_lab",
    "ex1_q4_gain0001_gated",
    "ex1_q4_gain01_gated",
    "ex1_q4_gain10_gated",
    "ex1_q6_no_workspace",
    "ex1_q6_workspace",
)
"""The scenarios of ``nox -s ex1``: the nominal mission, Q4 (three gains, lab and gated), Q6."""


def _num(x, fmt: str, unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def run_line(summary: dict) -> str:
    """One line: switch times, landed misalignment, vehicle motion while manipulating, tool result."""
    m = summary["metrics"]
    name = summary["scenario"]["name"]
    switches = " ".join(f"{a}@{t:.1f}s" for a, t in m.get("switch_times_s", {}).items()) or "no switch"
    landing = m.get("landing") or {}
    manip = m.get("manipulation") or {}
    parts = [
        f"{name}:",
        switches,
        f"| landed misalignment {_num(landing.get('landed_misalignment_deg'), '+.2f', ' deg')}",
        f"| base-nodule {_num(landing.get('workspace_distance_at_touchdown_m'), '.2f', ' m')}",
    ]
    if manip:
        parts.append(
            f"| vehicle moved {manip['vehicle_position_change_m'] * 1e3:.3f} mm"
            f" {manip['vehicle_rotation_change_deg']:.3f} deg while manipulating"
            f" | nodule {'reachable' if manip['nodule_reachable'] else 'OUT OF REACH'}"
        )
    parts.append(
        f"| tool {_num(m.get('tool_final_distance_m'), '.4f', ' m')},"
        f" axis {_num(m.get('tool_final_axis_angle_deg'), '.2f', ' deg')} from down"
        f" | min nav altitude {m['min_true_altitude_m']:.2f} m | {m['goal']['status']}"
    )
    return " ".join(parts)


def run_one(name: str, results_dir: str, scenarios_dir: str) -> str:
    """Run one scenario of ``EX1_RUNS`` into ``results_dir/<name>``; returns its line."""
    from diagrams.run import run_scenario
    from diagrams.scenario import load_scenario

    scenario = load_scenario(Path(scenarios_dir) / f"{name}.yaml")
    outcome = run_scenario(scenario, Path(results_dir) / name)
    s = outcome.stats
    summary = json.loads((Path(outcome.out_dir) / "summary.json").read_text())
    return f"{run_line(summary)} | {s.sim_time_s:.1f} s simulated in {s.wall_time_s:.1f} s"


def run_all(
    results_dir: str | Path = "results", scenarios_dir: str | Path = "scenarios", workers: int | None = None
) -> int:
    """Run every scenario of ``EX1_RUNS`` into ``results_dir/<name>`` on ``workers`` processes
    (default: the core count) and print a line per run, in ``EX1_RUNS`` order."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    workers = workers or os.cpu_count() or 1
    jobs = [(name, str(results_dir), str(scenarios_dir)) for name in EX1_RUNS]
    if workers <= 1:
        for job in jobs:
            print(run_one(*job), flush=True)
        return 0
    # spawn: each worker imports Drake afresh (no fork of a process holding Drake's threads).
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
        for line in pool.map(run_one, *zip(*jobs, strict=True)):
            print(line, flush=True)
    return 0


def main(folders: list[str]) -> int:
    for folder in folders:
        path = Path(folder) / "summary.json"
        if not path.is_file():
            print(f"{folder}: no summary.json")
            continue
        print(run_line(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--run"]:
        sys.exit(run_all())
    sys.exit(main(sys.argv[1:] or [f"results/{name}" for name in EX1_RUNS]))
