"""Mission 3 end to end: the two agents' loop through the broker, and what the runs must hold.

Short runs (a few seconds of cooperate) check the loop; one nominal run to the end checks the
goal and the end; ``nox -s ex3`` runs the three scenarios in full.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from controllers.hierarchy import ActionState
from controllers.limits import scale_to_limits
from controllers.missions.cooperative import AGENTS, COOP_ACTIVE, COOP_TASK, COOP_TWIST, OBJECT_TASK
from controllers.se3 import pose_error
from diagrams.run import build, simulate
from diagrams.scenario import load_scenario
from diagrams.systems.controller import NonFiniteCommandError, compute_command
from diagrams.systems.cooperative_controller import sent_twist
from report.tables import readme_tables, scenario_table

ROOT = Path(__file__).resolve().parents[1]
DRIFT_M = 1e-3
DRIFT_RAD = 1e-2
T_GRASP_S = 7.5
"""The tools reach their grasp poses (within 0.25 mm) near 6.9 s in ex3."""
UNREACHABLE_GOAL_M = [1.3707, -0.1639, 0.0273]
"""Sweep mission3_goals, draw 29 (seed 352480436): far beyond the left arm's reach."""


def scenario(name: str = "ex3", **broker):
    s = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    s.recording.meshcat_recording = False
    for key, value in broker.items():
        setattr(s.cooperative.broker, key, value)
    return s


def _mask(log, action):
    return log["phase"] == list(log["phase_names"]).index(action)


@pytest.fixture(scope="module")
def nominal():
    return simulate(scenario("ex3"))


@pytest.fixture(scope="module")
def lossy_short():
    s = scenario("ex3_lossy")
    s.duration_s = T_GRASP_S + 2.0
    return simulate(s)


@pytest.fixture(scope="module")
def stalled():
    # The left arm stretches toward the goal from about 8.75 s on and the grasp drifted most
    # near 9.7 s (1.8 mm, grasp then at 4.8 s) when the broker sent the twist itself: the run stops after.
    s = scenario()
    s.cell.object_goal_m = list(UNREACHABLE_GOAL_M)
    s.duration_s = 9.8
    return simulate(s)


@pytest.mark.parametrize("delay", [0, 3])
def test_the_loop_through_the_broker_is_not_algebraic(delay):
    sim = build(scenario(delay_periods=delay))
    Simulator(sim.diagram).Initialize()  # an algebraic loop would throw here
    ctrl = sim.diagram.GetSubsystemByName("tpik_left")
    reception = ctrl.GetInputPort("reception").get_index()
    # The message acknowledges the reply held; the broker's receptions depend on its state only.
    assert ctrl.HasDirectFeedthrough(reception, ctrl.GetOutputPort("message").get_index())
    assert ctrl.HasDirectFeedthrough(reception, ctrl.GetOutputPort("ydot").get_index())
    broker = sim.diagram.GetSubsystemByName("broker")
    for arm in AGENTS:
        for source in ("message", "status"):
            for out in AGENTS:
                assert not broker.HasDirectFeedthrough(
                    broker.GetInputPort(f"{source}_{arm}").get_index(),
                    broker.GetOutputPort(f"reception_{out}").get_index(),
                )


def test_each_agent_has_its_own_seven_joint_hierarchy():
    sim = build(scenario())
    assert set(sim.hierarchies) == set(AGENTS)
    left, right = (sim.hierarchies[a] for a in AGENTS)
    assert left is not right
    # The same task library in both, none shared as an object.
    assert [t.name for lv in left.levels for t in lv] == [t.name for lv in right.levels for t in lv]
    assert not set(map(id, left.tasks.values())) & set(map(id, right.tasks.values()))
    assert left.tasks["joint_limits"].dim == 7


def _cooperating_step(outcome, arm: str = "right", index: int = 300):
    """The run's diagram, its ``arm`` controller, and the snapshot and action state of the run's
    ``index``-th cooperating step (rebuilt from its log)."""
    sim = outcome.sim
    kin = sim.diagram.GetSubsystemByName(f"kinematics_{arm}")
    ctrl = sim.diagram.GetSubsystemByName(f"tpik_{arm}")
    log = outcome.log
    coop = np.flatnonzero(_mask(log, "cooperate"))
    k = coop[index]
    cell = sim.extra["cell"]
    q_plant = cell.positions(log["q_left"][k], log["q_right"][k], RigidTransform(sim.extra["X_WO0"]))
    memory = {f"X_TO_{a}": np.linalg.inv(log[f"X_WT_{a}"][k]) @ log["X_WO"][k] for a in AGENTS}
    s = kin.snapshot(q_plant, log["t"][k], arm, memory)
    action = ActionState("cooperate", "go_to", float(log["t"][coop[0]]))
    return sim, ctrl, s, action


def _with_twist(s, twist):
    return replace(s, values={**s.values, COOP_TWIST: np.asarray(twist, float), COOP_ACTIVE: np.ones(1)})


def test_second_solve_is_the_reported_affine_map_of_the_twist(nominal):
    # The agent reports (T, offset) of its cooperative solve before knowing the twist; the
    # solve with any twist must be exactly offset + T x (what the broker's pair scale relies on).
    sim, ctrl, s, action = _cooperating_step(nominal)
    first = ctrl.first_solve(s, action)
    msg = first.message
    rng = np.random.default_rng(0)
    for _ in range(3):
        x = rng.standard_normal(6) * 0.1
        ydot = ctrl.hierarchy.solve(_with_twist(s, x), action).ydot
        np.testing.assert_allclose(
            ydot / sim.extra["ydot_max"], msg.rate_offset + msg.rate_map @ x, atol=1e-10
        )
        # The constraint on top: the object frame does the twist.
        np.testing.assert_allclose(s.frame("object").J_WF @ ydot, x, atol=1e-6)
    assert COOP_TASK in ctrl.hierarchy.action("cooperate").tasks


@pytest.mark.parametrize(("run", "arm", "index"), [("nominal", "left", 300), ("stalled", "left", -1)])
def test_command_from_the_broker_twist_is_the_solve_with_it(run, arm, index, request):
    """The second step builds the command from the first solve's offset and map, with no solve:
    it must be the command of the hierarchy solved with that twist (to rounding), its records
    those of that solve (the monitor logs them), velocity scaling included."""
    sim, ctrl, s, action = _cooperating_step(request.getfixturevalue(run), arm, index)
    ydot_max = sim.extra["ydot_max"]
    first = ctrl.first_solve(s, action)
    if run == "stalled":
        # Stretched and damped: the tasks below leak into the cooperative solve (measured 8.4e-6
        # rad/s; about 1e-86 in the nominal run, where only T carries the command).
        assert np.max(np.abs(first.offset.ydot)) > 1e-6
    rng = np.random.default_rng(1)
    scales = []
    for size in (0.0, 0.02, 0.1, 0.5, 2.0):  # the largest twists exceed the joint-rate limits
        x = rng.standard_normal(6) * size
        out = ctrl.cooperative_command(first, x, action)
        direct = compute_command(ctrl.hierarchy, _with_twist(s, x), action, ydot_max, ctrl._params)
        np.testing.assert_allclose(out.solution.ydot, direct.solution.ydot, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(out.ydot, direct.ydot, rtol=0.0, atol=1e-12)
        assert abs(out.scale - direct.scale) <= 1e-12
        assert list(out.solution.records) == list(direct.solution.records)
        for name, r in direct.solution.records.items():
            mine = out.solution.records[name]
            for got, want in zip(mine, r, strict=True):
                np.testing.assert_array_equal(got, want, err_msg=name)
        scales.append(out.scale)
    assert scales[0] == 1.0 and min(scales) < 0.5, scales
    with pytest.raises(NonFiniteCommandError, match=r"in action 'cooperate'.*coop_twist"):
        ctrl.cooperative_command(first, np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), action)


def _first_solve_reference(ctrl, s, action):
    """The first solve as separate solves (the reference, and the code before solve_variants):
    alone on a snapshot with the twist switched off (the object task at full activation, with
    its map; again with its ramp while it ramps), and cooperative on one with it at zero."""
    h, params = ctrl.hierarchy, ctrl._params
    alone = replace(s, values={**s.values, COOP_TWIST: np.zeros(6), COOP_ACTIVE: np.zeros(1)})
    solution, K = h.solve_with_map(alone, action, OBJECT_TASK, params, task_factor=1.0)
    if h.transition_factor(h.tasks[OBJECT_TASK], action, s.t) != 1.0:
        solution = h.solve(alone, action, params)
    ydot, _ = scale_to_limits(solution.ydot, ctrl._ydot_max)
    J_WO = s.frame("object").J_WF
    record = solution.records.get(OBJECT_TASK)
    desired = record.a * record.xdot if record is not None else np.zeros(6)
    offset, T = h.solve_with_map(_with_twist(s, np.zeros(6)), action, COOP_TASK, params)
    ydot_max = ctrl._ydot_max
    message = {
        "V_WO_noncoop": J_WO @ ydot,
        "H": J_WO @ K,
        "V_WO_desired": desired,
        "rate_map": T / ydot_max[:, None],
        "rate_offset": offset.ydot / ydot_max,
        "achieved_map": J_WO @ T,
        "achieved_offset": J_WO @ offset.ydot,
    }
    return message, offset, T


@pytest.mark.parametrize("when", ["settled", "ramping_in", "end_ramping_out", "end_settled"])
def test_first_solve_is_the_separate_solves(nominal, when):
    """The first solve evaluates each task once for its two or three solves: what it sends and
    keeps must be those of the separate solves on their own snapshots, to 1e-12, in cooperate
    (settled, or while object_pose ramps in) and in end (object_pose ramping out, or gone: its
    map still at full activation)."""
    sim, ctrl, s, action = _cooperating_step(nominal, "left", 300)
    t0 = s.t - 0.3
    state = {
        "settled": action,
        "ramping_in": ActionState("go_to").switched_to("cooperate", t0),
        "end_ramping_out": action.switched_to("end", t0),
        "end_settled": action.switched_to("end", s.t - 5.0),
    }[when]
    first = ctrl.first_solve(s, state)
    message, offset, T = _first_solve_reference(ctrl, s, state)
    for name, want in message.items():
        np.testing.assert_allclose(getattr(first.message, name), want, rtol=0.0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(first.V_WO_desired, message["V_WO_desired"], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(first.T, T, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(first.offset.ydot, offset.ydot, rtol=0.0, atol=1e-12)
    assert list(first.offset.records) == list(offset.records)
    for name, r in offset.records.items():
        for got, want in zip(first.offset.records[name], r, strict=True):
            np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(first.message.X_WO, s.frame("object").X_WF)
    # What the cases must tell apart: the ramp is in the desired twist, H is at full activation.
    ramp = ctrl.hierarchy.transition_factor(ctrl.hierarchy.tasks[OBJECT_TASK], state, s.t)
    assert (0.0 < ramp < 1.0) == (when in ("ramping_in", "end_ramping_out"))
    assert (
        np.abs(message["H"]).max() > 0.1
        and np.abs(message["V_WO_noncoop"]).max() > 1e-4
        or when == "end_settled"
    )


def test_command_in_the_loop_is_that_of_the_current_step():
    """In the diagram, the command a cooperating agent sends is the hierarchy solved on the
    current snapshot with the twist the broker delivered (the first solve it reuses is this
    step's, not a cached older one)."""
    s = scenario()
    s.duration_s = T_GRASP_S + 1.0
    sim = build(s)
    simulator = Simulator(sim.diagram)
    simulator.Initialize()
    ydot_max = sim.extra["ydot_max"]
    checked = 0
    for t in (T_GRASP_S + 0.5, T_GRASP_S + 0.5 + s.dt_s, T_GRASP_S + 1.0):
        simulator.AdvanceTo(t)
        root = simulator.get_context()
        for arm in AGENTS:
            ctrl = sim.diagram.GetSubsystemByName(f"tpik_{arm}")
            context = ctrl.GetMyContextFromRoot(root)
            snap = ctrl.GetInputPort("snapshot").Eval(context)
            mission = ctrl.GetInputPort("mission_state").Eval(context)
            reception = ctrl.GetInputPort("reception").Eval(context)
            assert mission.action.current == "cooperate" and not reception.timed_out
            result = ctrl.GetOutputPort("result").Eval(context)
            coop = _with_twist(snap, sent_twist(reception))
            direct = compute_command(ctrl.hierarchy, coop, mission.action, ydot_max, ctrl._params)
            np.testing.assert_allclose(result.ydot, direct.ydot, rtol=0.0, atol=1e-12)
            assert np.linalg.norm(result.ydot) > 1e-3  # the pair moves
            checked += 1
    assert checked == 6


def test_nominal_object_ends_at_its_goal_and_end_holds_still(nominal):
    m = nominal.metrics
    assert nominal.stats.ended_by == "end held"
    assert m["object_final_error_m"] <= 5e-3 and m["object_final_error_rad"] <= 0.02
    assert m["object_final_error_right_m"] <= 5e-3
    log = nominal.log
    end = _mask(log, "end")
    settled = end & (log["t"] >= log["t"][end][0] + nominal.sim.scenario.transition_time_s)
    assert settled.sum() > 100
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    assert np.max(np.abs(ydot[settled])) <= 1e-6


def test_nominal_cooperation_keeps_the_grasp(nominal):
    log = nominal.log
    coop = _mask(log, "cooperate")
    assert coop.sum() > 500
    assert np.nanmax(log["rigid_error_m"][coop]) <= DRIFT_M
    assert np.nanmax(log["rigid_error_rad"][coop]) <= DRIFT_RAD
    # From the grasp to the end of the run (the end phase included) the tools stay put.
    assert np.nanmax(log["rigid_error_m"]) <= 1e-4
    # Ideal link: both agents act on the same feasible twist, apart from the correction that
    # pulls their estimates together (k e between them), and each object frame does it.
    k = nominal.sim.scenario.cooperative.rigid_gain_1_s
    e = np.array([pose_error(a, b) for a, b in zip(log["X_WO"][coop], log["X_WO_right"][coop], strict=True)])
    np.testing.assert_allclose(log["V_WO_sent_left"][coop] - log["V_WO_sent_right"][coop], k * e, atol=1e-12)
    for arm in AGENTS:
        np.testing.assert_allclose(
            log[f"V_WO_achieved_{arm}"][coop], log[f"V_WO_sent_{arm}"][coop], atol=1e-6
        )
        assert np.all(log[f"broker_age_s_{arm}"][coop] == 0.0)
    # The grasp is captured within 0.5 mm of the bar's ends: the tools hold it at its length.
    length = nominal.sim.scenario.cell.object_length_m
    assert abs(log["tool_distance_m"][coop][0] - length) <= 5e-4


def test_nominal_weights_follow_the_formula_in_the_loop(nominal):
    log = nominal.log
    coop = np.flatnonzero(_mask(log, "cooperate"))[1:]
    mu0 = nominal.sim.scenario.cooperative.mu0
    for arm in AGENTS:
        expected = mu0 + np.linalg.norm(log["V_WO_desired"][coop] - log[f"V_WO_noncoop_{arm}"][coop], axis=1)
        np.testing.assert_allclose(log[f"mu_{arm}"][coop], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("run", ["nominal", "lossy_short"])
def test_joint_limits_are_never_crossed(run, request):
    outcome = request.getfixturevalue(run)
    cell = outcome.sim.extra["cell"]
    for arm in AGENTS:
        q = outcome.log[f"q_{arm}"]
        assert np.all(q >= cell.q_min_rad(arm)) and np.all(q <= cell.q_max_rad(arm))
        assert np.all(np.abs(outcome.log[f"qdot_{arm}"]) <= cell.qdot_max_rad_s(arm) + 1e-12)
        h_min = outcome.sim.scenario.cell.min_altitude.h_min_m
        assert np.min(outcome.log[f"tool_height_{arm}_m"]) >= h_min


def test_lossy_link_keeps_the_grasp_within_its_bound(lossy_short):
    log = lossy_short.log
    coop = _mask(log, "cooperate")
    assert coop.sum() > 250
    assert np.nanmax(log["rigid_error_m"][coop]) <= 2e-3
    assert np.nanmax(log["rigid_error_rad"][coop]) <= DRIFT_RAD
    dt = lossy_short.sim.scenario.dt_s
    plan = lossy_short.sim.extra["speed_plan"]
    replied = coop & (log["speed_left"] > 0.0) & (log["speed_right"] > 0.0)
    ages = np.concatenate([log[f"broker_age_s_{arm}"][replied] for arm in AGENTS])
    # A reply acts delay + lead periods after the messages it answers (both agents apply the one
    # committed for the step), often later (losses); at 30 % the pair never stops.
    assert np.min(ages) == pytest.approx((plan.delay + plan.lead) * dt)
    assert np.mean(ages > (plan.delay + plan.lead) * dt + 1e-9) > 0.2
    assert lossy_short.metrics["link"]["events"]["left"]["stops"] == 0


def test_a_pair_stalled_against_an_unreachable_goal_keeps_the_grasp(stalled):
    log = stalled.log
    coop = _mask(log, "cooperate")
    assert coop.sum() > 400
    assert stalled.metrics["goal"]["status"] == "goal not reached"
    # The stall is there: the left's object frame no longer does its reference (iCAT damps the
    # constraint on top once a singular value of J_WO drops below sqrt(threshold) = 0.1).
    gap = np.linalg.norm(log["V_WO"][coop] - log["V_WO_sent_left"][coop], axis=1)
    assert np.max(gap) > 0.02
    # Yet the achieved object twists differ by the correction alone, at every step: k e, made
    # feasible by each arm's H_i (the damped arm does only part of its share: up to 2e-5 here).
    k = stalled.sim.scenario.cooperative.rigid_gain_1_s
    e = np.array([pose_error(a, b) for a, b in zip(log["X_WO"][coop], log["X_WO_right"][coop], strict=True)])
    np.testing.assert_allclose(log["V_WO"][coop] - log["V_WO_right"][coop], k * e, atol=5e-5)
    assert np.max(np.abs(k * e)) > 1e-4  # the bound above is not vacuous
    # Measured 1.4e-5 m and 2.8e-5 rad (1.8 mm with the twist itself sent as the reference).
    assert np.nanmax(log["rigid_error_m"][coop]) <= 1e-4
    assert np.nanmax(log["rigid_error_rad"][coop]) <= 1e-4
    assert stalled.metrics["joint_limits_respected"]
    assert np.all(np.isfinite(np.hstack([log["qdot_left"], log["qdot_right"]])))


def test_binding_velocity_limits_slow_the_pair_together():
    s = scenario()
    s.duration_s = T_GRASP_S + 2.5
    # A fast object task: the joint rates it asks exceed the Panda's limits.
    s.cell.object_pose.max_linear_m_s = 3.0
    s.cell.object_pose.gain_1_s = 20.0
    outcome = simulate(s)
    log, m = outcome.log, outcome.metrics
    coop = _mask(log, "cooperate")
    scale = log["pair_scale_left"][coop]
    assert np.nanmin(scale) < 0.95, "the limits must bind in this run"
    assert np.sum(scale < 0.99) > 20
    np.testing.assert_array_equal(log["pair_scale_left"][coop], log["pair_scale_right"][coop])
    # The pair was scaled, so no agent had to scale alone (which would break the grasp).
    # (the binding joint lands on its limit up to rounding)
    assert min(m["min_velocity_scale"].values()) >= 1.0 - 1e-9
    assert np.nanmax(log["rigid_error_m"][coop]) <= DRIFT_M
    cell = outcome.sim.extra["cell"]
    for arm in AGENTS:
        assert np.all(np.abs(log[f"qdot_{arm}"]) <= cell.qdot_max_rad_s(arm) + 1e-12)
    # The binding joint sits at its limit: the pair goes as fast as the slower arm allows.
    binding = coop & (log["pair_scale_left"] < 0.99)
    top = np.max(
        np.abs(np.hstack([log["qdot_left"], log["qdot_right"]]))[binding]
        / np.r_[cell.qdot_max_rad_s("left"), cell.qdot_max_rad_s("right")],
        axis=1,
    )
    np.testing.assert_allclose(top, 1.0, atol=1e-6)


def test_silence_beyond_the_timeout_stops_both_agents_and_they_resume():
    outage = (T_GRASP_S + 1.0, T_GRASP_S + 1.5)
    s = scenario(outages_s=[list(outage)], timeout_s=0.1)
    s.duration_s = T_GRASP_S + 2.5
    log = simulate(s).log
    t = log["t"]
    coop = _mask(log, "cooperate")
    # Silent beyond the timeout, then decelerated over the stop time (0.1 s): at rest.
    silent = coop & (t >= outage[0] + 0.1 + 0.1 + 0.006) & (t < outage[1])
    assert silent.sum() > 50
    for arm in AGENTS:
        assert np.all(log[f"timed_out_{arm}"][silent] == 1.0)
        assert np.all(log[f"speed_{arm}"][silent] == 0.0)
        assert np.max(np.abs(log[f"qdot_{arm}"][silent])) < 1e-9
        # After the outage they resume, ramping back in.
        after = coop & (t >= outage[1] + 0.6)
        assert np.all(log[f"timed_out_{arm}"][after] == 0.0)
        assert np.min(np.linalg.norm(log[f"qdot_{arm}"][after], axis=1)) > 1e-3
    np.testing.assert_array_equal(log["speed_left"][coop], log["speed_right"][coop])
    assert np.nanmax(log["rigid_error_m"][coop]) <= DRIFT_M


def test_readme_tables_are_the_controllers_tables():
    tables = readme_tables(ROOT / "docs" / "missions.md")
    for arm in AGENTS:
        assert tables[f"ex3-{arm}"] == scenario_table(ROOT / "scenarios" / "ex3.yaml", arm)
