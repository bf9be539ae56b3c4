"""The stress runs stress (issue 19, item 6): ex2_stress and ex3_stress each drive one arm into two
safety rows at activation 0.5 or more during carry / cooperate, on real runs of the scenario files,
and in ex3_stress the cooperative twist then departs from the desired one. ex2_stress then stalls
and reaches ``end`` (item 5: mission 2's stall watch).

ex2_stress runs whole (the stall ends the carry at 17.84 s, the run at 20.84 s after its 2 s hold,
about 15 s of wall time). ex3_stress runs cut at 25 s of its 50 (both tools' minimum altitude
passes 0.5 near 22.4 s; the stall detector ends the cooperation near 40 s): the whole run, its
stall and its ``end`` are checked by its ``expect:`` whenever it is run (``tpik-lab run
scenarios/ex3_stress.yaml`` exits 1 if a named row stays below 0.5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.hierarchy import ActionState
from controllers.mission import MissionState
from controllers.snapshot import FrameState, Snapshot
from diagrams.expect import SAFETY_ACTIVE_AT, expectation, safety_peaks
from diagrams.run import simulate
from diagrams.scenario import load_scenario
from diagrams.systems.supervisor import NO_STALL

ROOT = Path(__file__).resolve().parents[1]

EX3_CUT_S = 25.0
"""ex3_stress simulated this long here [s]: every row it names is past 0.5 by 22.4 s."""


def _run(name: str, duration_s: float | None = None):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    scenario.recording.meshcat_recording = False
    if duration_s is not None:
        scenario.duration_s = duration_s
    return scenario, simulate(scenario)


@pytest.fixture(scope="module")
def ex2_stress():
    return _run("ex2_stress")


@pytest.fixture(scope="module")
def ex3_stress():
    return _run("ex3_stress", EX3_CUT_S)


def _mask(log, action):
    return log["phase"] == list(log["phase_names"]).index(action)


def _two_rows_of_one_arm(rows: list[str]) -> None:
    """The scenario names at least two rows of one arm (what issue 19 asks of a stress run)."""
    arms = [r.split("_", 1)[0] for r in rows]
    assert max(arms.count(a) for a in ("left", "right")) >= 2, rows


def test_ex2_stress_drives_the_right_elbow_and_shoulder_past_half(ex2_stress):
    """The right arm's q4 and q2 rows peak at 0.5 or more during carry, read from the log's
    activations (the summary's peaks are those), and are both above 0.5 at once for over 1 s
    before the stall ends the carry (measured 1.34 s, 16.50-17.835 s; 5.96 s when the run had no
    stall watch and stayed in carry to 25 s); the expectation the CLI applies is met."""
    scenario, outcome = ex2_stress
    rows = list(scenario.expect.safety_active)
    assert rows == ["right_q4", "right_q2"]
    _two_rows_of_one_arm(rows)
    log, carry = outcome.log, _mask(outcome.log, "carry")
    A = log["A/joint_limits_right"][carry]  # rows right_q1..right_q7
    q4, q2 = A[:, 3], A[:, 1]
    peaks = safety_peaks(outcome.metrics)
    assert peaks["right_q4"] == q4.max() >= SAFETY_ACTIVE_AT
    assert peaks["right_q2"] == q2.max() >= SAFETY_ACTIVE_AT
    both_s = np.sum((q4 > SAFETY_ACTIVE_AT) & (q2 > SAFETY_ACTIVE_AT)) * scenario.dt_s
    assert both_s > 1.0, both_s
    e = expectation({"goal": "not_reached", "safety_active": rows}, outcome.metrics["goal"], peaks)
    assert e["met"] is True and e["safety_short"] == {}


def _stall_replay(sim, log) -> float | None:
    """The supervisor's own stall rule replayed on the logged object frame during carry (full
    speed once the carry's transition is done): the time [s] of the tick it fires at."""
    sup = sim.diagram.GetSubsystemByName("supervisor")
    rule, ramp_s = sup.stall, sim.scenario.transition_time_s
    carry = np.flatnonzero(_mask(log, "carry"))
    t_switch = float(log["t"][carry[0]])
    mission = MissionState(ActionState("carry", "go_to", t_switch))
    watch = NO_STALL
    for k in carry:
        t = float(log["t"][k])
        s = Snapshot(t, 14, np.zeros(14), {rule.frame: FrameState(log["X_WO"][k], np.zeros((6, 14)))})
        watch = rule.next(watch, mission, s, t - t_switch >= ramp_s - 1e-9)
        if watch.stalled:
            return t
    return None


def test_ex2_stress_stalls_and_reaches_end(ex2_stress):
    """The bar creeps to a stop 0.154 m short of its goal: the stall watch fires (the supervisor's
    rule replayed on the logged object frame fires one tick before the logged switch to ``end``),
    both named rows were past 0.5 before it, the run holds ``end`` still and stops before its
    25 s, and the summary says "goal not reached: stalled"."""
    scenario, outcome = ex2_stress
    log, metrics = outcome.log, outcome.metrics
    end = np.flatnonzero(_mask(log, "end"))
    assert end.size, "ex2_stress never reached end"
    t_end = float(log["t"][end[0]])
    t_fired = _stall_replay(outcome.sim, log)
    assert t_fired is not None
    assert t_end == pytest.approx(t_fired + scenario.dt_s, abs=1e-9)
    assert 16.5 < t_end < scenario.duration_s - scenario.hold_s  # measured 17.84 s
    assert log["t"][-1] < scenario.duration_s - 1.0  # ended by the hold, not by the duration
    before = log["t"] < t_end
    A = log["A/joint_limits_right"]
    for j, row in ((3, "right_q4"), (1, "right_q2")):
        assert A[before, j].max() >= SAFETY_ACTIVE_AT, row
    goal = metrics["goal"]
    assert goal["status"] == "goal not reached: stalled"
    assert goal["stalled"] is True and goal["reached"] is False
    assert goal["final_distance_m"] > 0.1  # measured 0.154 m
    # After the stall the arms stop: still from one transition after the switch.
    assert metrics["end"]["still_from_s"] <= t_end + scenario.transition_time_s + 1e-9
    assert metrics["rigid_grasp"]["max_drift_to_run_end_m"] < 1e-4


def test_ex3_stress_drives_each_arm_into_two_safety_rows(ex3_stress):
    """Right: q4 and minimum altitude; left: q6 and minimum altitude, each past 0.5 during
    cooperate (read from each agent's logged activations), and the right arm's two rows above 0.5
    at once (from 22.4 s on)."""
    scenario, outcome = ex3_stress
    rows = list(scenario.expect.safety_active)
    assert rows == ["right_q4", "right_min_altitude", "left_q6", "left_min_altitude"]
    _two_rows_of_one_arm(rows)
    log, coop = outcome.log, _mask(outcome.log, "cooperate")
    from_log = {
        "right_q4": log["A/right/joint_limits"][coop][:, 3],
        "right_min_altitude": log["A/right/min_altitude"][coop][:, 0],
        "left_q6": log["A/left/joint_limits"][coop][:, 5],
        "left_min_altitude": log["A/left/min_altitude"][coop][:, 0],
    }
    peaks = safety_peaks(outcome.metrics)
    for row, a in from_log.items():
        assert peaks[row] == a.max() >= SAFETY_ACTIVE_AT, (row, peaks)
    both = (from_log["right_q4"] > SAFETY_ACTIVE_AT) & (from_log["right_min_altitude"] > SAFETY_ACTIVE_AT)
    assert both.sum() * scenario.dt_s > 1.0
    assert expectation({"safety_active": rows}, outcome.metrics["goal"], peaks)["met"] is True


def test_ex3_stress_cooperative_twist_departs_from_the_desired_one(ex3_stress):
    """While the right arm's two rows are above 0.5, the twist the broker sends (and the one each
    arm produces) stays far from the desired one: the desired twist still asks for about 0.19 m/s,
    the pair moves the bar at less than a tenth of it."""
    scenario, outcome = ex3_stress
    log, coop = outcome.log, _mask(outcome.log, "cooperate")
    both = coop & (log["A/right/joint_limits"][:, 3] > 0.5) & (log["A/right/min_altitude"][:, 0] > 0.5)
    assert both.sum() > 100
    desired = np.linalg.norm(log["V_WO_desired"][both][:, 3:], axis=1)
    assert desired.min() > 0.1
    for arm in ("left", "right"):
        for kind in ("sent", "achieved"):
            v = log[f"V_WO_{kind}_{arm}"][both]
            gap = np.linalg.norm(v - log["V_WO_desired"][both], axis=1)
            assert np.all(gap > 0.9 * desired), (arm, kind, gap.min())
            assert np.linalg.norm(v[:, 3:], axis=1).max() < 0.1 * desired.min()
