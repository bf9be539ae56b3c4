"""The ``tpik-lab`` command line: run a scenario file into a results folder, build the report, sweep
seeded random runs."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from diagrams.console import Board, ProgressSender, RunLines, pump, quiet_drake, run_line, uvms_line

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


def _goal_words(scenario) -> str:
    """How far from what the run's goal report measures (see each mission's ``goal_report``)."""
    if scenario.mission == "uvms":
        return {
            "navigation": "vehicle {d} from the waypoint",
            "landing": "hull {d} above the seabed",  # the landing plan's goal is the touchdown
        }.get(scenario.uvms.plan, "tool {d} from the nodule")
    return "object {d} from its goal"


def _execute(path: str | Path, out_arg, print_summary: bool, meshcat=None, progress=None) -> RunLines:
    """Run one scenario file into its results folder; returns its exit code and its lines (printed
    by the caller). A run whose goal status is not the one its ``expect:`` names, or whose safety
    rows of ``expect.safety_active`` stay below 0.5, exits 1 (its results are written all the same:
    they show why)."""
    import dataclasses

    from diagrams.expect import expectation, safety_peaks
    from diagrams.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(path)
    except ScenarioError as e:
        return RunLines(EXIT_INVALID, err=[f"tpik-lab: invalid scenario: {e}"])
    out = Path(out_arg) if out_arg else Path("results") / scenario.name
    if out.exists() and not out.is_dir():
        return RunLines(
            EXIT_INVALID, err=[f"tpik-lab: invalid --out: {out}: is a file; expected a results folder"]
        )
    if progress is not None:
        progress.start(scenario.name, scenario.duration_s)
    from diagrams.run import run_scenario

    try:
        outcome = run_scenario(scenario, out, meshcat, progress, realtime_rate=1.0 if meshcat else 0.0)
    except ScenarioError as e:
        where = "" if str(e).startswith(str(path)) else f"{path}: "
        return RunLines(EXIT_INVALID, err=[f"tpik-lab: invalid scenario: {where}{e}".replace("\n", " ")])
    except Exception as e:  # a failure during the run: one line, the result folder untouched
        return RunLines(
            EXIT_FAILED, err=[f"tpik-lab: run failed: {path}: {type(e).__name__}: {e}".replace("\n", " ")]
        )
    s, goal = outcome.stats, outcome.metrics.get("goal")
    expected = expectation(dataclasses.asdict(scenario.expect), goal, safety_peaks(outcome.metrics))
    words = {scenario.mission: _goal_words(scenario)}
    lines = RunLines(EXIT_FAILED if expected["met"] is False else EXIT_OK)
    lines.out.append(
        run_line(scenario.name, scenario.mission, goal, s.sim_time_s, s.real_time_factor, expected, words)
    )
    if scenario.mission == "uvms" and scenario.uvms.plan != "navigation":
        lines.out.append(uvms_line(outcome.metrics))
    lines.out.append(f"{'':<22}  results: {outcome.out_dir}")
    if print_summary:
        summary = json.loads((Path(outcome.out_dir) / "summary.json").read_text())
        lines.out.extend(json.dumps(summary["metrics"], indent=2).splitlines())
    return lines


def run_one(
    path: str | Path,
    out_arg: str | Path | None,
    print_summary: bool,
    live_meshcat: bool = False,
    bar: bool = True,
) -> int:
    """Run one scenario file into its results folder with a progress bar, then print its lines;
    returns the exit code."""
    meshcat = None
    if live_meshcat:
        from diagrams.simulation import local_meshcat

        meshcat = local_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    else:
        quiet_drake()
    board = Board(enabled=None if bar else False)
    try:
        lines = _execute(path, out_arg, print_summary, meshcat, ProgressSender(board.handle, 0))
    finally:
        board.close()
    board.finish(0, lines)
    if meshcat is not None and lines.code == EXIT_OK and sys.stdin.isatty():
        input(f"Meshcat still serves {meshcat.web_url()}: press Enter to exit. ")
    return lines.code


def _run_captured(
    path: str, out: str, print_summary: bool, index: int = 0, queue=None, title: tuple[str, float] = ("", 1.0)
) -> RunLines:
    """``_execute`` in a worker process, its progress sent to the parent through ``queue`` (its bar
    first, ``title``: name and duration, before Drake is imported); what else it prints (a warning)
    is kept and returned with its lines."""
    import contextlib
    import io

    progress = ProgressSender(queue.put, index) if queue is not None else None
    if progress is not None:
        progress.start(*title)
    quiet_drake()
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        lines = _execute(path, out, print_summary, None, progress)
    lines.out = stdout.getvalue().splitlines() + lines.out
    lines.err = stderr.getvalue().splitlines() + lines.err
    return lines


DYNAMIC_COST = 2.0
"""How much more a simulated second of a dynamic plant costs than a kinematic one [-] (measured CPU
per simulated second: ex2_dynamic 1.15 against ex2's 0.60, ex1_dynamic 0.77 against ex1's 0.47)."""


def run_cost(scenario) -> float:
    """A run's expected cost for scheduling: its simulated duration [s], weighted by its plant mode."""
    section = scenario.uvms if scenario.mission == "uvms" else scenario.cell
    return scenario.duration_s * (DYNAMIC_COST if section.plant.mode == "dynamic" else 1.0)


def longest_first(costs: list[float]) -> list[int]:
    """The runs' indices, largest expected cost (:func:`run_cost`) first, ties in the given order:
    with workers taking the next job as they free up, the long runs start first and the short ones
    fill in behind them, so that no worker is left alone with a long run at the end."""
    return sorted(range(len(costs)), key=lambda i: -costs[i])


def run_many(paths: list[str], results: Path, workers: int, print_summary: bool = False) -> int:
    """Run several scenario files, each into ``results/<file stem>``, on ``workers`` processes;
    every file is validated first (one invalid file: exit 2, nothing runs). Each run has a progress
    bar while it runs and prints its lines as it ends (the longest runs are started first:
    :func:`longest_first`); the exit code is the worst of the runs'."""
    from diagrams.scenario import ScenarioError, load_scenario

    invalid, titles, costs = 0, [], []
    for path in paths:
        try:
            scenario = load_scenario(path)
            titles.append((scenario.name, scenario.duration_s))
            costs.append(run_cost(scenario))
        except ScenarioError as e:
            print(f"tpik-lab: invalid scenario: {e}", file=sys.stderr)
            invalid += 1
    if invalid:
        return EXIT_INVALID
    jobs = [(str(p), str(results / Path(p).stem), print_summary) for p in paths]
    board = Board()
    worst = EXIT_OK
    if workers <= 1:
        quiet_drake()
        for i, job in enumerate(jobs):
            lines = _execute(*job, None, ProgressSender(board.handle, i))
            board.finish(i, lines)
            worst = max(worst, lines.code)
        return worst
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: each worker imports Drake afresh (no fork of a process holding Drake's threads).
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager:
        queue = manager.Queue() if board.enabled else None
        thread = pump(queue, board) if queue is not None else None
        try:
            with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
                futures = {
                    pool.submit(_run_captured, *jobs[i], i, queue, titles[i]): i for i in longest_first(costs)
                }
                for future in as_completed(futures):
                    lines = future.result()
                    board.finish(futures[future], lines)
                    worst = max(worst, lines.code)
        finally:
            if queue is not None:
                queue.put(None)
                thread.join(timeout=5.0)
            board.close()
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
