"""The benchmarks run and count what they claim (a short problem B on every mission, and problem C's
copy of the README's main command), asserting nothing about time."""

from __future__ import annotations

import ast
import math
from pathlib import Path

from benchmarks import problem_b, problem_c
from report.ex1_runs import EX1_RUNS, scenario_path

ROOT = Path(__file__).resolve().parents[1]


def test_problem_b_times_every_mission_and_the_whole_cooperative_step():
    """8 s of each nominal run (mission 3 cooperates from about 6.9 s): every action that ran is
    timed, and mission 3's step counts both agents' solves and the broker's policy."""
    out = problem_b.run(problem_b.MissionSteps(warmup_steps=5, timed_steps=30, duration_s=8.0))
    assert set(out["missions"]) == {"uvms", "bimanual", "cooperative"}
    for mission in out["missions"].values():
        for controller in mission["controllers"].values():
            assert controller["actions"], controller
            for t in controller["actions"].values():
                assert t["count"] == 30 and math.isfinite(t["median_us"]) and t["median_us"] > 0.0
    coop = out["missions"]["cooperative"]
    step, broker = coop["cooperative_step_live"], coop["broker_policy_live"]
    assert step["count"] > 100 and step["count"] == broker["count"]
    # Every timed step holds both agents' first solves and commands and the broker's policy, and
    # its time is the sum of theirs (the means add up).
    parts = coop["cooperative_step_parts_live"]
    assert set(parts) == {"first_solve", "command", "broker_policy"}
    expected_calls = {"first_solve": 2, "command": 2, "broker_policy": 1}
    for part, calls in coop["cooperative_step_calls"].items():
        assert calls == {"min": expected_calls[part], "max": expected_calls[part]}, part
        assert parts[part]["count"] == step["count"] and parts[part]["median_us"] > 0.0
    assert math.isclose(step["mean_us"], sum(p["mean_us"] for p in parts.values()), rel_tol=1e-9)
    # The first solves hold at least two hierarchy solves each.
    solves = min(c["live_all_steps"]["median_us"] for c in coop["controllers"].values())
    assert parts["first_solve"]["median_us"] > 2.0 * solves
    assert out["headline"]["bimanual_carry_median_us"] > 0.0


def _nox_runs() -> dict[str, list[str]]:
    """Each mission session of noxfile.py -> the scenario names it runs."""
    tree = ast.parse((ROOT / "noxfile.py").read_text())
    runs = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name in ("ex1", "ex2", "ex3"):
            call = next(
                n
                for n in ast.walk(node)
                if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "_run_scenarios"
            )
            names = []
            for a in call.args[1:]:
                if isinstance(a, ast.Starred):  # ex1's generated Q4 grid
                    names += sorted(f"q4/{p.stem}" for p in (ROOT / "scenarios" / "q4").glob("*.yaml"))
                else:
                    names.append(a.value)
            runs[node.name] = names
    return runs


def test_problem_c_runs_what_the_main_command_runs():
    """Problem C times the README's main command by running its sessions' commands itself: they
    must stay the same scenarios as noxfile.py's (ex1's are also report.ex1_runs.EX1_RUNS)."""
    steps = dict(problem_c.MissionRuns().main_command_steps)
    assert list(steps) == ["ex1", "ex2", "ex3", "report"]
    runs = _nox_runs()
    assert set(runs) == {"ex1", "ex2", "ex3"}
    for session, names in runs.items():
        (argv,) = steps[session]
        got = [a for a in argv if a.startswith("scenarios/")]
        assert sorted(got) == sorted(f"scenarios/{n}.yaml" for n in names), session
    assert len(EX1_RUNS) == 43 and sorted(scenario_path(n).as_posix() for n in EX1_RUNS) == sorted(
        f"scenarios/{n}.yaml" for n in runs["ex1"]
    )
