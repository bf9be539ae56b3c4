"""Problem B: the time of one TPIK step (every task evaluated, iCAT over every level, residual
damping) of each mission's hierarchy, per action, replayed on the inputs of its nominal run.

The nominal run is simulated once with a recorder on every controller's hierarchy; then each
action's recorded ``(snapshot, action state)`` pairs are solved again in order, warm-up first,
each solve timed alone. Missions with several controllers (mission 3) also get the live time of
a whole control step's solves (every agent, every solve in that step), summed per step.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from benchmarks.harness import Timing, time_steps, timing
from benchmarks.missions import nominal_scenarios


@dataclass(frozen=True)
class MissionSteps:
    """How many recorded steps of each action are replayed (evenly spread over the action)."""

    warmup_steps: int = 200
    timed_steps: int = 2000
    duration_s: float | None = None
    """Simulated time of the recording run [s] (None: the scenario's own duration)."""
    headline: tuple[tuple[str, str], ...] = (("bimanual", "carry"), ("uvms", "landing"))
    """(mission, action) pairs whose median is a target."""


class _Recorder:
    """Wraps one hierarchy's ``solve``: keeps every call's inputs and its live duration [ns]."""

    def __init__(self, hierarchy) -> None:
        self.hierarchy = hierarchy
        self.solve = hierarchy.solve
        self.calls: list[tuple] = []
        hierarchy.solve = self

    def __call__(self, s, state, params=None):
        t0 = time.perf_counter_ns()
        out = self.solve(s, state, params)
        self.calls.append((s, state, params, time.perf_counter_ns() - t0))
        return out

    def restore(self) -> None:
        del self.hierarchy.solve


class _LiveClock:
    """Wraps a callable (``solve_with_map`` of a hierarchy, the broker's ``cooperate``): the live
    duration [ns] of every call, keyed by the control step's time ``key(args)`` [s]."""

    def __init__(self, owner, name: str, key) -> None:
        self.owner, self.name, self.key = owner, name, key
        self.wrapped = getattr(owner, name)
        self.per_step: dict[float, int] = {}
        setattr(owner, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter_ns()
        out = self.wrapped(*args, **kwargs)
        t = round(self.key(args), 9)
        self.per_step[t] = self.per_step.get(t, 0) + time.perf_counter_ns() - t0
        return out

    def restore(self) -> None:
        setattr(self.owner, self.name, self.wrapped)


def replay(recorder: _Recorder, action: str, problem: MissionSteps) -> Timing:
    """Time the hierarchy's solve on the recorded inputs of ``action`` (current action)."""
    calls = [c for c in recorder.calls if c[1].current == action]
    if not calls:
        return Timing.of([])
    n = problem.warmup_steps + problem.timed_steps
    order = np.linspace(0, len(calls) - 1, n).round().astype(int)
    solve = recorder.solve

    def step(i: int) -> None:
        s, state, params, _ = calls[order[i]]
        solve(s, state, params)

    return timing(time_steps(step, problem.warmup_steps, problem.timed_steps))


def run(problem: MissionSteps | None = None) -> dict:
    from diagrams.run import build
    from diagrams.simulation import run_simulation

    problem = problem or MissionSteps()
    out: dict = {"problem": problem.__dict__, "missions": {}, "headline": {}}
    for mission, (path, scenario) in nominal_scenarios().items():
        scenario = copy.deepcopy(scenario)
        scenario.recording.meshcat_recording = False
        if problem.duration_s is not None:
            scenario.duration_s = problem.duration_s
        sim = build(scenario, None)
        recorders = {name: _Recorder(h) for name, h in sim.hierarchies.items()}
        clocks = []
        if len(recorders) > 1:  # the cooperative step: every agent's solves and the broker's policy
            import diagrams.systems.broker as broker

            clocks = [_LiveClock(h, "solve_with_map", lambda a: a[0].t) for h in sim.hierarchies.values()]
            clocks.append(_LiveClock(broker, "cooperate", lambda a: a[0].t_s))
        run_simulation(sim)
        for r in recorders.values():
            r.restore()
        for c in clocks:
            c.restore()
        entry: dict = {"scenario": path.name, "controllers": {}}
        for name, rec in recorders.items():
            n = rec.calls[0][0].n if rec.calls else None
            actions = {}
            for action in rec.hierarchy.actions:
                timing = replay(rec, action, problem)
                if timing.count:
                    actions[action] = timing.as_dict()
            live = Timing.of([c[3] for c in rec.calls])
            entry["controllers"][name] = {"n": n, "actions": actions, "live_all_steps": live.as_dict()}
        if len(recorders) > 1:
            # A cooperative step: both agents' solves (alone, their maps, with the broker's twist)
            # and the broker's policy, summed per control step over the steps that cooperate.
            per_step: dict[float, int] = {}
            for rec in recorders.values():
                for s, _, _, ns in rec.calls:
                    t = round(s.t, 9)
                    per_step[t] = per_step.get(t, 0) + ns
            for c in clocks:
                for t, ns in c.per_step.items():
                    per_step[t] = per_step.get(t, 0) + ns
            coop_steps = set(clocks[-1].per_step)  # the steps where the broker computed a reply
            entry["cooperative_step_live"] = Timing.of([per_step[t] for t in sorted(coop_steps)]).as_dict()
            entry["broker_policy_live"] = Timing.of(list(clocks[-1].per_step.values())).as_dict()
            out["headline"][f"{mission}_step_median_us"] = entry["cooperative_step_live"]["median_us"]
        out["missions"][mission] = entry
        for m, action in problem.headline:
            if m == mission:
                for c in entry["controllers"].values():
                    if action in c["actions"]:
                        out["headline"][f"{mission}_{action}_median_us"] = c["actions"][action]["median_us"]
    return out
