"""Problem C: real-time factors of each mission's nominal run and of missions 2 and 3 on the dynamic
cell (dt = 5 ms, logs and the Meshcat recording on, results written as a user's run writes them) and
the wall time of the README's
main command (``nox -s ex1 ex2 ex3 report``: every session's runs in new processes), set-up
excluded."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks.missions import SCENARIOS, dynamic_scenarios, nominal_scenarios
from report.ex1_runs import EX1_RUNS

ROOT = SCENARIOS.parent


def _cli_runs(*names: str) -> tuple[tuple[str, ...], ...]:
    """One ``tpik-lab run`` of every named scenario, as the nox session runs it."""
    from report.ex1_runs import scenario_path

    files = tuple(scenario_path(n).as_posix() for n in names)
    return (("-m", "diagrams.cli", "run", *files, "--results", "{results}"),)


@dataclass(frozen=True)
class MissionRuns:
    """The runs measured: every mission's nominal scenario at ``dt_s``, and the main command."""

    dt_s: float = 0.005
    main_command: str = "nox -s ex1 ex2 ex3 report"
    main_command_steps: tuple[tuple[str, tuple[tuple[str, ...], ...]], ...] = (
        ("ex1", _cli_runs(*EX1_RUNS)),
        ("ex2", _cli_runs("ex2", "ex2_stress", "ex2_dynamic")),
        ("ex3", _cli_runs("ex3", "ex3_stress", "ex3_lossy", "ex3_dynamic")),
        ("report", (("-m", "diagrams.cli", "report", "--results", "{results}", "--out", "{report}"),)),
    )
    """What the README's main command runs after its set-up, session by session: each entry a
    Python command line (one process each, as nox runs them), writing into a temporary folder."""


def run(problem: MissionRuns | None = None, main_command: bool = True) -> dict:
    from diagrams.run import run_scenario

    problem = problem or MissionRuns()
    out: dict = {"problem": problem.__dict__, "missions": {}, "main_command": None}
    with tempfile.TemporaryDirectory(prefix="tpik-bench-") as tmp:
        # The dynamic cell's runs beside the kinematic ones (``<mission>_dynamic``).
        for mission, (path, scenario) in {**nominal_scenarios(), **dynamic_scenarios()}.items():
            scenario = copy.deepcopy(scenario)
            scenario.dt_s = problem.dt_s
            scenario.recording.meshcat_recording = True
            start, cpu = time.perf_counter(), time.process_time()
            outcome = run_scenario(scenario, Path(tmp) / path.stem)
            total, cpu = time.perf_counter() - start, time.process_time() - cpu
            st = outcome.stats
            out["missions"][mission] = {
                "scenario": path.name,
                "sim_time_s": st.sim_time_s,
                "loop_wall_time_s": st.wall_time_s,
                "real_time_factor": st.real_time_factor,
                "steps": st.steps,
                "loop_us_per_step": 1e6 * st.wall_time_s / max(st.steps, 1),
                "run_wall_time_s": total,
                "run_real_time_factor": st.sim_time_s / total,
                "run_cpu_time_s": cpu,
                "lab_variant": scenario.mission == "bimanual" and scenario.cell.compare_lab_variant,
            }
            simulated = st.sim_time_s * (2.0 if out["missions"][mission]["lab_variant"] else 1.0)
            out["missions"][mission] |= {
                # Simulated seconds (the variant counted as long as the nominal run) per CPU second
                # of the whole run (build, recording and results included), waiting for a core excluded.
                "cpu_real_time_factor": simulated / cpu,
            }
        if main_command:
            runs = {}
            # A fresh numba cache: the first run compiles the iCAT kernel, as on a new checkout.
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba_cache"))
            where = {"results": str(Path(tmp) / "main_results"), "report": str(Path(tmp) / "main_report")}
            for session, commands in problem.main_command_steps:
                start = time.perf_counter()
                status, tail = 0, ""
                for argv in commands:
                    cmd = [sys.executable, *(a.format(**where) for a in argv)]
                    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
                    if done.returncode != 0:
                        status, tail = done.returncode, done.stderr[-2000:]
                runs[session] = {"wall_time_s": time.perf_counter() - start, "exit_status": status}
                if status:
                    runs[session]["stderr_tail"] = tail
            out["main_command"] = {
                "command": f"{problem.main_command} (after set-up; numba cache empty at the start)",
                "runs": runs,
                "wall_time_s": sum(r["wall_time_s"] for r in runs.values()),
            }
    return out
