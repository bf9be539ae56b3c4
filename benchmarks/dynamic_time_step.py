"""The dynamic cell's time-step study: ex2_dynamic (or a given scenario) at several plant steps, each run's
stability, tracking error, torque use, internal wrench, rigid-grasp drift, object error and real-time factor.

``python -m benchmarks.dynamic_time_step [--steps-ms 0.5 1 2.5 5] [--scenario scenarios/ex2_dynamic.yaml]
[--out results/bench/dynamic_time_step.json]``; prints a table; asserts nothing."""

from __future__ import annotations

import argparse
import copy
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import fmt, machine, table, write_json
from benchmarks.missions import SCENARIOS


def study(scenario_path: Path, steps_ms: list[float]) -> dict:
    from diagrams.run import simulate
    from diagrams.scenario import load_scenario

    base = load_scenario(scenario_path)
    base.recording.meshcat_recording = False
    out = {"scenario": scenario_path.name, "runs": {}}
    for h_ms in steps_ms:
        s = copy.deepcopy(base)
        s.cell.plant.time_step_s = h_ms / 1e3
        row: dict = {"time_step_s": s.cell.plant.time_step_s}
        cpu = time.process_time()
        try:
            o = simulate(s)
        except Exception as e:  # an unstable step ends in a non-finite command or state
            row |= {"stable": False, "error": f"{type(e).__name__}: {str(e)[:300]}"}
            out["runs"][f"{h_ms:g} ms"] = row
            continue
        d = o.metrics.get("dynamics") or o.metrics.get("dynamics_left") or {}
        phase = "carry" if s.mission == "bimanual" else "cooperate"
        drift = o.metrics.get("rigid_grasp", {}).get("max_drift_m")
        if drift is None:
            drift = o.metrics.get("relative_pose_drift", {}).get("cooperate_max_m")
        row |= {
            "stable": bool(np.all(np.isfinite(o.log["F_internal"]))) and o.metrics["reached"]["end"],
            "ended_by": o.stats.ended_by,
            "sim_time_s": o.stats.sim_time_s,
            "real_time_factor": o.stats.real_time_factor,
            # Simulated seconds per CPU second of the whole run (waiting for a core excluded).
            "cpu_real_time_factor": o.stats.sim_time_s / (time.process_time() - cpu),
            "max_tracking_error_rad": d.get("max_tracking_error_rad"),
            "max_torque_use": d.get("max_torque_use"),
            "max_internal_force_N": d.get("internal_wrench", {}).get("max_force_N"),
            "max_internal_torque_N_m": d.get("internal_wrench", {}).get("max_torque_N_m"),
            f"max_rigid_drift_{phase}_m": drift,
            "object_final_error_m": d.get("object_final_error_m"),
        }
        out["runs"][f"{h_ms:g} ms"] = row
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.dynamic_time_step", description=__doc__)
    parser.add_argument("--steps-ms", nargs="+", type=float, default=[0.5, 1.0, 2.5, 5.0])
    parser.add_argument("--scenario", type=Path, default=SCENARIOS / "ex2_dynamic.yaml")
    parser.add_argument("--out", type=Path, default=Path("results/bench/dynamic_time_step.json"))
    args = parser.parse_args(argv)
    data = {"machine": machine(), "study": study(args.scenario, args.steps_ms)}
    data["load_average_1min_at_end"] = os.getloadavg()[0]
    rows = [
        [
            name,
            "yes" if r["stable"] else "no",
            fmt(r.get("max_tracking_error_rad"), 5),
            fmt(r.get("max_torque_use"), 3),
            fmt(r.get("max_internal_force_N"), 3),
            fmt(1e3 * r["object_final_error_m"], 3) if r.get("object_final_error_m") is not None else "-",
            fmt(r.get("real_time_factor"), 2),
            fmt(r.get("cpu_real_time_factor"), 2),
        ]
        for name, r in data["study"]["runs"].items()
    ]
    header = [
        "plant step",
        "stable",
        "track err rad",
        "torque use",
        "F_int N",
        "obj err mm",
        "RTF",
        "RTF cpu",
    ]
    print(table(rows, header))
    write_json(args.out, data)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
