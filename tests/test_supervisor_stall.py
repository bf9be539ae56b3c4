"""Mission 2's stall watch (issue 19, item 5): the generic ``MissionSupervisor`` with the same
:class:`StallRule` as mission 3's agents ends ``carry`` when the object stops short of its goal,
and the summary says "goal not reached: stalled".

The supervisor is the one mission 2's diagram builds (its plan and its rule, read from the built
diagram of ``scenarios/ex2.yaml``), driven by scripted snapshots: the tools sit at their grasp
poses from ``T_GRASP_S`` (go_to -> carry), and the object estimate ``object_left`` follows a
scripted path. The real ex2_stress run, which stalls, is in ``tests/test_stress_runs.py``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from controllers.mission import STALLED, MissionState
from controllers.se3 import pose
from controllers.snapshot import FrameState, Snapshot
from diagrams.cli import EXIT_INVALID, main
from diagrams.missions.bimanual import goal_verdict
from diagrams.results import goal_report
from diagrams.run import build
from diagrams.scenario import load_scenario
from diagrams.systems.supervisor import MissionSupervisor, StallRule

ROOT = Path(__file__).resolve().parents[1]
DT_S = 0.005
T_GRASP_S = 0.5
"""The scripted tools are at their grasp poses from this time [s]: carry starts at the tick."""


@pytest.fixture(scope="module")
def ex2():
    scenario = load_scenario(ROOT / "scenarios" / "ex2.yaml")
    scenario.recording.meshcat_recording = False
    return build(scenario)


class ScriptedSnapshot(LeafSystem):
    """Outputs mission 2's snapshot at the context's time: both tools at ``tools(t)``, the object
    estimate ``object_left`` at ``p_WO(t)`` [m] (the world's orientation)."""

    def __init__(self, tools: Callable[[float], dict], p_WO: Callable[[float], np.ndarray]):
        super().__init__()
        self._tools, self._p_WO = tools, p_WO
        self.DeclareAbstractOutputPort(
            "snapshot", lambda: AbstractValue.Make(Snapshot(0.0, 14, np.zeros(14))), self.Calc
        )

    def Calc(self, context, output) -> None:
        t = context.get_time()
        J = np.zeros((6, 14))
        frames = {f"tool_{arm}": FrameState(X, J) for arm, X in self._tools(t).items()}
        frames["object_left"] = FrameState(pose(np.eye(3), self._p_WO(t)), J)
        output.set_value(Snapshot(t, 14, np.zeros(14), frames))


def supervise(sim, p_WO: Callable[[float], np.ndarray], t_end_s: float, stall: StallRule | None = None):
    """Run mission 2's plan and stall rule (or ``stall``) on the scripted snapshot to ``t_end_s``;
    returns the times [s] of the ticks and, at each, the action and the watch after that tick."""
    scenario = sim.scenario
    goals = sim.extra["tool_goals"]
    away = {arm: pose(X[:3, :3], X[:3, 3] + [0.0, 0.0, 0.05]) for arm, X in goals.items()}

    def tools(t: float) -> dict:
        return goals if t >= T_GRASP_S - 1e-9 else away

    rule = stall if stall is not None else sim.diagram.GetSubsystemByName("supervisor").stall
    builder = DiagramBuilder()
    source = builder.AddSystem(ScriptedSnapshot(tools, p_WO))
    sup = builder.AddSystem(MissionSupervisor(sim.plan, DT_S, rule, scenario.transition_time_s))
    builder.Connect(source.get_output_port(0), sup.GetInputPort("snapshot"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = sup.GetMyContextFromRoot(simulator.get_mutable_context())
    times, actions, watches = [], [], []
    for k in range(int(round(t_end_s / DT_S)) + 1):
        simulator.AdvanceTo((k + 0.5) * DT_S)  # tick k (at k DT_S) done, tick k + 1 not yet
        state: MissionState = sup.GetOutputPort("mission_state").Eval(context)
        times.append(k * DT_S)
        actions.append(state.action.current)
        watches.append(sup.stall_watch(context))
    return np.array(times), actions, watches


def first(times, actions, action: str) -> float | None:
    k = next((i for i, a in enumerate(actions) if a == action), None)
    return None if k is None else float(times[k])


P0 = np.array([0.5, 0.0, 0.59])


def test_mission2_watches_the_carry_on_the_object_task_frame(ex2):
    """The diagram's supervisor watches ``carry`` on ``object_left`` (the frame ``object_pose``
    drives and the goal switch reads) with the scenario's numbers, from the carry's transition
    on; its plan ends the carry on the stall."""
    sup = ex2.diagram.GetSubsystemByName("supervisor")
    b = ex2.scenario.bimanual
    assert sup.stall == StallRule("carry", "object_left", b.stall_distance_m, b.stall_time_s)
    assert (b.stall_distance_m, b.stall_time_s) == (0.001, 2.0)  # mission 3's defaults
    assert sup._full_speed_after_s == ex2.scenario.transition_time_s == 1.0
    switches = [(sw.source, sw.target, sw.description) for sw in ex2.plan.switches]
    assert switches[1:] == [
        ("carry", "end", "object at its goal"),
        ("carry", "end", "the object stalled short of its goal"),
    ]


def test_an_object_that_stops_ends_the_carry_after_the_stall_time(ex2):
    """The object moves at 0.05 m/s (0.25 mm per tick) from the grasp until 3 s, then stops
    0.125 m from its start: the watch fires 2 s (less one window restart, <= 1 mm / 0.05 m/s =
    0.02 s) after it stopped, and the carry ends at the next tick."""
    t_stop = 3.0

    def p_WO(t):
        return P0 + [0.05 * (min(t, t_stop) - T_GRASP_S) if t > T_GRASP_S else 0.0, 0.0, 0.0]

    times, actions, watches = supervise(ex2, p_WO, 6.0)
    assert first(times, actions, "carry") == pytest.approx(T_GRASP_S)
    t_fired = first(times, [w.stalled for w in watches], True)
    assert t_stop + 2.0 - 0.02 - 1e-9 <= t_fired <= t_stop + 2.0 + 1e-9
    assert first(times, actions, "end") == pytest.approx(t_fired + DT_S)
    assert not any(w.stalled for w, tt in zip(watches, times, strict=True) if tt < t_stop + 1.9)


def test_no_stall_during_the_carry_ramp(ex2):
    """An object still from the grasp on: during the carry's 1 s transition every tick restarts
    the window, which opens for good at the ramp's last tick (1 s - one tick after the switch); the
    carry ends 2 s later (+ one tick), not 2 s after the grasp."""

    def still(t):
        return P0

    times, actions, watches = supervise(ex2, still, 5.0)
    assert first(times, actions, "carry") == pytest.approx(T_GRASP_S)
    opens = T_GRASP_S + ex2.scenario.transition_time_s - DT_S
    in_ramp = [(w, t) for w, t in zip(watches, times, strict=True) if T_GRASP_S < t < opens - 1e-9]
    assert in_ramp and all(w.t_s == pytest.approx(t) and not w.stalled for w, t in in_ramp)
    t_fired = first(times, [w.stalled for w in watches], True)
    assert t_fired == pytest.approx(opens + 2.0)
    assert watches[int(round(t_fired / DT_S))].t_s == pytest.approx(opens)
    assert first(times, actions, "end") == pytest.approx(opens + 2.0 + DT_S)


@pytest.mark.parametrize(
    ("speed_m_s", "stalls"),
    [(0.6e-3, False), (0.4e-3, True)],
    ids=["creeping_0.6_mm_s_moves", "creeping_0.4_mm_s_stalls"],
)
def test_an_object_that_keeps_moving_is_no_stall(ex2, speed_m_s, stalls):
    """At 0.6 mm/s the object moves more than 1 mm in every 2 s: the carry goes on (8 s watched).
    At 0.4 mm/s (0.8 mm in 2 s) the watch fires."""

    def creep(t):
        return P0 + [speed_m_s * max(t - T_GRASP_S, 0.0), 0.0, 0.0]

    times, actions, watches = supervise(ex2, creep, 8.0)
    assert ("end" in actions) is stalls
    assert any(w.stalled for w in watches) is stalls
    if stalls:
        # The window opens at the ramp's last tick, 1 mm is not covered in 2 s: the watch fires
        # 2 s later, the carry ends at the next tick.
        assert first(times, actions, "end") == pytest.approx(T_GRASP_S + 1.0 - DT_S + 2.0 + DT_S)


def test_the_plan_reads_the_stall_value_strictly(ex2):
    """The plan's stall switch reads the supervisor's value: 1 ends the carry with its own
    switch, 0 keeps it, and a snapshot without the value (a supervisor without the watch) is an
    error, not a carry that can never stall."""
    plan = ex2.plan
    goals = ex2.extra["tool_goals"]
    J = np.zeros((6, 14))
    frames = {f"tool_{arm}": FrameState(X, J) for arm, X in goals.items()}
    frames["object_left"] = FrameState(pose(np.eye(3), P0), J)
    grasp = plan.step(plan.initial_state(), Snapshot(1.0, 14, np.zeros(14), frames))
    assert grasp.action.current == "carry"

    def snap(values):
        return Snapshot(2.0, 14, np.zeros(14), frames, values)

    assert plan.step(grasp, snap({STALLED: np.array([0.0])})) is grasp
    ended = plan.step(grasp, snap({STALLED: np.array([1.0])}))
    assert (ended.action.current, ended.action.t_switch_s) == ("end", 2.0)
    with pytest.raises(KeyError):
        plan.step(grasp, snap({}))


def _log(phases: list[int]) -> dict:
    return {
        "t": np.arange(len(phases)) * DT_S,
        "phase": np.array(phases),
        "phase_names": np.array(["go_to", "carry", "end"]),
    }


def test_the_verdict_says_stalled_when_the_carry_ended_short(ex2):
    """``end`` entered with the object beyond the goal tolerance (2 mm): "goal not reached:
    stalled", not reached, no time; within it: reached at the end's first tick; never in ``end``:
    "goal not reached", not stalled. Mission 1's verdict (no ``at_goal``) is unchanged."""
    s = ex2.scenario
    tol = s.cell.goal_tolerance.position_m
    stalled = goal_verdict(s, _log([0, 1, 1, 2, 2]), 0.154, 0.02)
    assert stalled["status"] == "goal not reached: stalled"
    assert (stalled["reached"], stalled["stalled"], stalled["time_to_reach_s"]) == (False, True, None)
    reached = goal_verdict(s, _log([0, 1, 1, 2, 2]), tol - 1e-4, 0.001)
    assert reached["status"] == "goal reached"
    assert (reached["reached"], reached["stalled"], reached["time_to_reach_s"]) == (True, False, 3 * DT_S)
    short = goal_verdict(s, _log([0, 1, 1, 1]), 0.154, 0.02)
    assert (short["status"], short["reached"], short["stalled"]) == ("goal not reached", False, False)
    # Orientation counts too: beyond its tolerance alone, the run stalled.
    assert goal_verdict(s, _log([0, 1, 2]), 0.0, 1.0)["status"] == "goal not reached: stalled"
    plain = goal_report(_log([0, 1, 2]), 0.154)
    assert plain["status"] == "goal reached" and "stalled" not in plain


@pytest.mark.parametrize(
    ("field", "value"),
    [("stall_distance_m", 0.0), ("stall_time_s", -1.0), ("stall_time_s", "long")],
)
def test_bad_stall_fields_exit_2_naming_the_field(tmp_path, capsys, field, value):
    path = tmp_path / "bad.yaml"
    path.write_text(f"mission: bimanual\nbimanual:\n  {field}: {value}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_INVALID
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and f"bimanual.{field}: " in lines[0], lines
    assert not (tmp_path / "out").exists()
