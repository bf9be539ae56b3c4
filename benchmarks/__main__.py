"""``python -m benchmarks [A B C] [--out results/bench/bench.json]``: run the problems, print a
table, write the numbers with the machine and the versions. Prints; asserts nothing about time."""

from __future__ import annotations

import argparse
import datetime
import os
import time
from pathlib import Path

from benchmarks import problem_a, problem_b, problem_c
from benchmarks.harness import fmt, machine, table, write_json

TARGETS = {
    "A": "tpik-lab median <= 0.5 x pink's median, tracking error no worse",
    "B": "<= 100 us median for the 14-DOF and 13-DOF steps; cooperative step <= 200 us",
    "C": "every mission >= 50 x real time; the main command <= 120 s after set-up",
}


def print_a(a: dict) -> None:
    rows = []
    for name, c in a["contenders"].items():
        solve = c["solve"]
        rows.append(
            [
                name,
                fmt(c["step"]["median_us"]),
                fmt(c["step"]["p95_us"]),
                fmt(c["step"]["p99_us"]),
                fmt(c["step"]["cpu_mean_us"]),
                fmt(solve["median_us"]) if solve else "-",
                f"{1e3 * c['final_error_m']:.3f}",
                f"{1e3 * c['max_error_m']:.3f}",
                f"{1e3 * c['max_error_rad']:.3f}",
            ]
        )
    header = [
        "A: contender",
        "step p50 us",
        "p95 us",
        "p99 us",
        "cpu us",
        "solve p50 us",
        "final err mm",
        "max err mm",
        "max err mrad",
    ]
    print(table(rows, header))
    for key, ratio in a["ratios"].items():
        print(f"  {key} = {ratio:.3f}")
    for name, why in a["skipped"].items():
        print(f"  skipped {name}: {why}")


def print_b(b: dict) -> None:
    rows = []
    for mission, m in b["missions"].items():
        for ctrl, c in m["controllers"].items():
            for action, t in c["actions"].items():
                name = f"{mission}/{ctrl}/{action} (n={c['n']})"
                rows.append([name, fmt(t["median_us"]), fmt(t["p95_us"]), fmt(t["cpu_mean_us"])])
            # The same solves inside the running loop, every action: slower than the replay, whose
            # solves follow each other with the solver's code and data in the CPU's caches.
            t = c["live_all_steps"]
            rows.append(
                [
                    f"{mission}/{ctrl}: every solve, live in the loop",
                    fmt(t["median_us"]),
                    fmt(t["p95_us"]),
                    "-",
                ]
            )
        if "cooperative_step_live" in m:
            t = m["cooperative_step_live"]
            rows.append(
                [f"{mission}: step (2 agents + broker), live", fmt(t["median_us"]), fmt(t["p95_us"]), "-"]
            )
            t = m["broker_policy_live"]
            rows.append([f"{mission}: broker policy alone, live", fmt(t["median_us"]), fmt(t["p95_us"]), "-"])
    print(table(rows, ["B: mission/controller/action", "p50 us", "p95 us", "cpu us"]))


def print_c(c: dict) -> None:
    rows = [
        [
            f"{mission} ({m['scenario']})",
            fmt(m["real_time_factor"]),
            fmt(m["loop_us_per_step"]),
            fmt(m["run_wall_time_s"], 2),
            fmt(m["run_real_time_factor"]),
            fmt(m["cpu_real_time_factor"]),
            "yes" if m["lab_variant"] else "no",
        ]
        for mission, m in c["missions"].items()
    ]
    header = ["C: mission", "RTF loop", "us/step", "run wall s", "RTF run", "RTF cpu", "lab variant"]
    print(table(rows, header))
    if c["main_command"]:
        mc = c["main_command"]
        parts = ", ".join(
            f"{k} {v['wall_time_s']:.1f} s (exit {v['exit_status']})" for k, v in mc["runs"].items()
        )
        print(f"  main command ({mc['command']}): {mc['wall_time_s']:.1f} s = {parts}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("problems", nargs="*", help="A, B and/or C (default: all three)")
    parser.add_argument("--out", default="results/bench/bench.json")
    args = parser.parse_args(argv)
    args.problems = args.problems or ["A", "B", "C"]
    unknown = sorted(set(args.problems) - {"A", "B", "C"})
    if unknown:
        parser.error(f"unknown problems {unknown}: choose among A, B, C")
    started = time.perf_counter()
    data: dict = {
        "date_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine(),
        "targets": TARGETS,
    }
    if "A" in args.problems:
        data["A"] = problem_a.run()
        data.update(data["A"]["ratios"])
        print_a(data["A"])
    if "B" in args.problems:
        data["B"] = problem_b.run()
        data.update({f"b_{k}": v for k, v in data["B"]["headline"].items()})
        print_b(data["B"])
    if "C" in args.problems:
        data["C"] = problem_c.run()
        for mission, m in data["C"]["missions"].items():
            data[f"c_real_time_factor_{mission}"] = m["real_time_factor"]
        if data["C"]["main_command"]:
            data["c_main_command_wall_time_s"] = data["C"]["main_command"]["wall_time_s"]
        print_c(data["C"])
    data["bench_wall_time_s"] = time.perf_counter() - started
    data["load_average_1min_at_end"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    write_json(Path(args.out), data)
    m = data["machine"]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{m['cpu_model']}, {m['cpu_cores']} cores, load average {m['load_average_1min']:.1f} at the start"
        f" and {load:.1f} at the end (wall times include waiting for a core; 'cpu us' does not)."
    )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
