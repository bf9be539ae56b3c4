"""Problem C: real-time factors of each mission's nominal run (dt = 5 ms, logs and the Meshcat
recording on, results written as a user's run writes them) and the wall time of the README's
main command (``nox -s ex2``: both mission-2 scenarios through the CLI), set-up excluded."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks.missions import SCENARIOS, nominal_scenarios

ROOT = SCENARIOS.parent


@dataclass(frozen=True)
class MissionRuns:
    """The runs measured: every mission's nominal scenario at ``dt_s``, and the main command."""

    dt_s: float = 0.005
    main_command_scenarios: tuple[str, ...] = ("ex2", "ex2_stress")
    """What ``nox -s ex2`` runs (after its set-up), each as ``tpik-lab run <file> --print-summary``."""


def run(problem: MissionRuns | None = None, main_command: bool = True) -> dict:
    from diagrams.run import run_scenario

    problem = problem or MissionRuns()
    out: dict = {"problem": problem.__dict__, "missions": {}, "main_command": None}
    with tempfile.TemporaryDirectory(prefix="tpik-bench-") as tmp:
        for mission, (path, scenario) in nominal_scenarios().items():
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
            for name in problem.main_command_scenarios:
                cmd = [sys.executable, "-m", "diagrams.cli", "run", f"scenarios/{name}.yaml"]
                cmd += ["--out", str(Path(tmp) / f"main_{name}"), "--print-summary"]
                start = time.perf_counter()
                done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
                runs[name] = {"wall_time_s": time.perf_counter() - start, "exit_status": done.returncode}
                if done.returncode != 0:
                    runs[name]["stderr_tail"] = done.stderr[-2000:]
            out["main_command"] = {
                "command": "nox -s ex2 (after set-up; numba cache empty at the start)",
                "runs": runs,
                "wall_time_s": sum(r["wall_time_s"] for r in runs.values()),
            }
    return out
