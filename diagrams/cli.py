"""The ``tpik-lab`` command line: run a scenario file into a results folder, build the report, sweep
seeded random runs."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


def _progress_bar(duration_s: float):
    from tqdm import tqdm

    bar = tqdm(
        total=duration_s,
        unit="s sim",
        file=sys.stderr,
        disable=None,
        mininterval=0.5,
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s {postfix}",
    )

    def update(t: float, wall: float) -> None:
        bar.n = t
        bar.set_postfix_str(f"real-time x{t / wall:.1f}" if wall > 0 else "")
        bar.refresh()

    return bar, update


def run_one(
    path: str | Path,
    out_arg: str | Path | None,
    print_summary: bool,
    live_meshcat: bool = False,
    bar: bool = True,
) -> int:
    """Run one scenario file into its results folder, printing its lines; returns the exit code."""
    from diagrams.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(path)
    except ScenarioError as e:
        print(f"tpik-lab: invalid scenario: {e}", file=sys.stderr)
        return EXIT_INVALID
    out = Path(out_arg) if out_arg else Path("results") / scenario.name
    if out.exists() and not out.is_dir():
        print(f"tpik-lab: invalid --out: {out}: is a file; expected a results folder", file=sys.stderr)
        return EXIT_INVALID
    from diagrams.results import goal_line
    from diagrams.run import run_scenario
    from diagrams.simulation import local_meshcat

    meshcat = None
    if live_meshcat:
        meshcat = local_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    progress_bar, update = _progress_bar(scenario.duration_s) if bar else (None, None)
    try:
        outcome = run_scenario(scenario, out, meshcat, update, realtime_rate=1.0 if live_meshcat else 0.0)
    except ScenarioError as e:
        if progress_bar is not None:
            progress_bar.close()
        where = "" if str(e).startswith(str(path)) else f"{path}: "
        print(f"tpik-lab: invalid scenario: {where}{e}".replace("\n", " "), file=sys.stderr)
        return EXIT_INVALID
    except Exception as e:  # a failure during the run: one line, the result folder untouched
        if progress_bar is not None:
            progress_bar.close()
        print(f"tpik-lab: run failed: {path}: {type(e).__name__}: {e}".replace("\n", " "), file=sys.stderr)
        return EXIT_FAILED
    if progress_bar is not None:
        progress_bar.close()
    s = outcome.stats
    print(
        f"{scenario.name}: {s.sim_time_s:.2f} s simulated in {s.wall_time_s:.2f} s "
        f"(x{s.real_time_factor:.1f}), ended by {s.ended_by}"
    )
    if "goal" in outcome.metrics:
        print(f"{scenario.name}: {goal_line(outcome.metrics['goal'])}")
    print(f"results: {outcome.out_dir}")
    if print_summary:
        print(
            json.dumps(json.loads((Path(outcome.out_dir) / "summary.json").read_text())["metrics"], indent=2)
        )
    if meshcat is not None and sys.stdin.isatty():
        input(f"Meshcat still serves {meshcat.web_url()}: press Enter to exit. ")
    return EXIT_OK


def _run_captured(path: str, out: str, print_summary: bool) -> tuple[int, str, str]:
    """``run_one`` in a worker process: its exit code and what it printed (stdout, stderr)."""
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = run_one(path, out, print_summary, bar=False)
    return code, stdout.getvalue(), stderr.getvalue()


def run_many(paths: list[str], results: Path, workers: int, print_summary: bool = False) -> int:
    """Run several scenario files, each into ``results/<file stem>``, on ``workers`` processes;
    every file is validated first (one invalid file: exit 2, nothing runs). Each run's lines are
    printed as it ends; the exit code is the worst of the runs'."""
    from diagrams.scenario import ScenarioError, load_scenario

    invalid = 0
    for path in paths:
        try:
            load_scenario(path)
        except ScenarioError as e:
            print(f"tpik-lab: invalid scenario: {e}", file=sys.stderr)
            invalid += 1
    if invalid:
        return EXIT_INVALID
    jobs = [(str(p), str(results / Path(p).stem), print_summary) for p in paths]
    worst = EXIT_OK
    if workers <= 1:
        for job in jobs:
            worst = max(worst, run_one(*job, bar=False))
        return worst
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: each worker imports Drake afresh (no fork of a process holding Drake's threads).
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
        for future in as_completed([pool.submit(_run_captured, *job) for job in jobs]):
            code, out, err = future.result()
            sys.stdout.write(out)
            sys.stderr.write(err)
            sys.stdout.flush()
            worst = max(worst, code)
    return worst


def cmd_run(args: argparse.Namespace) -> int:
    import os

    if len(args.scenario) == 1 and args.results is None:
        return run_one(args.scenario[0], args.out, args.print_summary, args.meshcat)
    problems = []
    if args.out is not None:
        problems.append("--out names one run's folder: with several scenarios give --results DIR")
    if args.meshcat:
        problems.append("--meshcat serves one live run: give one scenario")
    if args.workers is not None and args.workers < 1:
        problems.append(f"--workers: expected >= 1, got {args.workers}")
    stems = [Path(p).stem for p in args.scenario]
    twice = sorted({s for s in stems if stems.count(s) > 1})
    if twice:
        problems.append(f"scenario files share a name, so would share a results folder: {twice}")
    if problems:
        print(f"tpik-lab: invalid run: {'; '.join(problems)}", file=sys.stderr)
        return EXIT_INVALID
    workers = args.workers or os.cpu_count() or 1
    return run_many(args.scenario, Path(args.results or "results"), workers, args.print_summary)


def cmd_report(args: argparse.Namespace) -> int:
    from report.build import build_report

    try:
        report = build_report(args.results, args.out)
    except Exception as e:  # a failure while building: one line, naming the cause
        print(f"tpik-lab: report failed: {type(e).__name__}: {e}".replace("\n", " "), file=sys.stderr)
        return EXIT_FAILED
    print(f"report: {report.html_path} and {report.pdf_path} ({report.timings_s['total']:.1f} s)")
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    """Seeded randomized runs of the named sweeps into ``<out>/robustness.json``; exit 1 if any run
    crossed a limit, breached the minimum altitude, commanded a NaN or raised."""
    import os

    from tqdm import tqdm

    from diagrams.scenario import ScenarioError
    from diagrams.sweep import (
        SWEEPS,
        draw_line,
        dump_scenarios,
        make_draws,
        run_draws,
        totals,
        write_robustness,
    )

    names = args.sweeps or sorted(SWEEPS)
    unknown = [n for n in names if n not in SWEEPS]
    problems = [f"unknown sweep {n!r} (known: {sorted(SWEEPS)})" for n in unknown]
    if args.workers is not None and args.workers < 1:
        problems.append(f"--workers: expected >= 1, got {args.workers}")
    if args.runs is not None and args.runs < 1:
        problems.append(f"--runs: expected >= 1, got {args.runs}")
    if args.duration is not None and not args.duration > 0.0:
        problems.append(f"--duration: expected > 0 s, got {args.duration}")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
        problems.append(f"--scheduler: expected a Dask address tcp://host:port, got {args.scheduler}")
    if problems:
        print(f"tpik-lab: invalid sweep: {'; '.join(problems)}", file=sys.stderr)
        return EXIT_INVALID
    workers = args.workers or os.cpu_count() or 1
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else f"{workers} worker process(es)"
    results, failed_any = {}, False
    for name in names:
        spec = SWEEPS[name]
        try:
            draws = make_draws(spec, args.seed, args.runs, args.duration)
        except ScenarioError as e:
            print(f"tpik-lab: invalid sweep: {name}: {e}", file=sys.stderr)
            return EXIT_INVALID
        if args.only:
            draws = [d for d in draws if d.index in set(args.only)]
        print(f"{name}: {len(draws)} draws, master seed {args.seed}, on {where}: {spec.description}")
        bar = tqdm(total=len(draws), unit="run", file=sys.stderr, disable=None, desc=name)

        def on_done(d, r, bar=bar):
            bar.write(draw_line(d, r), file=sys.stdout)
            bar.update(1)

        try:
            records = run_draws(draws, workers, args.scheduler, on_done)
        except OSError as e:  # the scheduler cannot be reached
            bar.close()
            print(f"tpik-lab: sweep failed: {type(e).__name__}: {e}".replace("\n", " "), file=sys.stderr)
            return EXIT_FAILED
        bar.close()
        summary = totals(spec, records)
        results[name] = {"master_seed": args.seed, "totals": summary, "draws": records}
        if summary["failed_draws"]:
            failed_any = True
            if args.dump_failures:
                failing = [d for d in draws if d.index in set(summary["failed_draws"])]
                for path in dump_scenarios(failing, Path(args.dump_failures)):
                    print(f"{name}: failing draw written to {path} (rerun: tpik-lab run {path})")
        print(
            f"{name}: goals reached {summary['goals_reached']}/{summary['runs']} "
            f"(inside {summary['reached_inside']}, outside {summary['reached_outside']}); "
            f"joint-limit crossings {summary['joint_limit_crossings']}, altitude breaches "
            f"{summary['altitude_breaches']}, NaN commands {summary['nan_commands']}, "
            f"errors {summary['errors']}"
        )
    out = Path(args.out) / "robustness.json"
    doc = write_robustness(out, results)
    print(doc["table_markdown"])
    print(f"results: {out}")
    return EXIT_FAILED if failed_any else EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tpik-lab", description="Task-priority IK missions on Drake.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario file and write its results folder")
    run.add_argument("scenario", nargs="+", help="scenario YAML file(s)")
    run.add_argument("--out", help="results folder of one run (default results/<scenario name>)")
    run.add_argument(
        "--results",
        help="with several scenarios: their parent folder, one <file stem>/ each (default results/)",
    )
    run.add_argument(
        "--workers", type=int, help="with several scenarios: worker processes (default: the core count)"
    )
    run.add_argument(
        "--meshcat", action="store_true", help="serve live Meshcat on localhost (real time) and print its URL"
    )
    run.add_argument("--print-summary", action="store_true", help="print the run's metrics")
    report = sub.add_parser("report", help="build report.html and report.pdf from the results folders")
    report.add_argument("--results", default="results", help="folder of the runs' results (default results/)")
    report.add_argument("--out", default="report/build", help="output folder (default report/build/)")
    sweep = sub.add_parser("sweep", help="seeded randomized runs, counted into robustness.json")
    sweep.add_argument("sweeps", nargs="*", help="sweeps to run (default: all)")
    sweep.add_argument("--runs", type=int, help="draws per sweep (default: each sweep's own)")
    sweep.add_argument("--seed", type=int, default=0, help="master seed of the draws (default 0)")
    sweep.add_argument("--only", type=int, nargs="+", metavar="INDEX", help="run only these draws")
    sweep.add_argument("--duration", type=float, help="cap every run's simulated time [s]")
    sweep.add_argument("--workers", type=int, help="local worker processes (default: the core count)")
    sweep.add_argument(
        "--scheduler", help="run on the existing Dask cluster at this address (tcp://host:port)"
    )
    sweep.add_argument("--dump-failures", metavar="DIR", help="write each failing draw's scenario file here")
    sweep.add_argument("--out", default="results/robustness", help="folder of robustness.json")
    args = parser.parse_args(argv)
    if args.command == "run":
        return cmd_run(args)
    if args.command == "report":
        return cmd_report(args)
    if args.command == "sweep":
        return cmd_sweep(args)
    return EXIT_INVALID


if __name__ == "__main__":
    sys.exit(main())
