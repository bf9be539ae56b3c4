"""Mission 3's honest link: each agent its own robot, everything shared crosses the broker, a
silent agent stops the pair smoothly and together, the correction stays stable and within
limits, the verdict is the pair's (issue 19). Short runs; ``nox -s ex3`` and the sweep
``mission3_link`` run the long ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.cooperation import AgentMessage, PolicyParams, cooperate, cooperate_numpy
from controllers.missions.cooperative import AGENTS
from controllers.se3 import pose
from diagrams.missions.cooperative import AGENT_SYSTEMS, pair_goal
from diagrams.run import build, simulate
from diagrams.scenario import ScenarioError, check_sanity, load_scenario

ROOT = Path(__file__).resolve().parents[1]
T_GRASP_S = 7.5
"""The tools reach their grasp poses (0.25 mm) near 6.9 s in ex3."""
MAX_COMMAND_STEP_RAD_S = 0.05


def scenario(name: str = "ex3", **broker):
    s = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    s.recording.meshcat_recording = False
    for key, value in broker.items():
        setattr(s.cooperative.broker, key, value)
    check_sanity(s)
    return s


def _mask(log, action):
    return log["phase"] == list(log["phase_names"]).index(action)


def _command_steps(log) -> np.ndarray:
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    return np.max(np.abs(np.diff(ydot, axis=0)), axis=1)


# --- each agent is its own robot ------------------------------------------------------------------
def test_each_agent_connects_only_to_its_arm_the_broker_and_the_loggers():
    sim = build(scenario())
    diagram = sim.diagram
    name_of = {id(diagram.GetSubsystemByName(n)): n for n in _subsystem_names(diagram)}
    own = {arm: {f"{system}_{arm}" for system in AGENT_SYSTEMS} for arm in AGENTS}
    for arm in AGENTS:
        assert own[arm] <= set(name_of.values()), "each agent has its own kinematics, supervisor, controller"
    checked = 0
    for (dst, dst_port), (src, src_port) in diagram.connection_map().items():
        ends = [
            (name_of[id(src)], src.get_output_port(src_port).get_name()),
            (name_of[id(dst)], dst.get_input_port(dst_port).get_name()),
        ]
        for arm in AGENTS:
            partner = AGENTS[1 - AGENTS.index(arm)]
            for (system, port), (other, other_port) in (ends, ends[::-1]):
                if system not in own[arm]:
                    continue
                checked += 1
                assert other not in own[partner], f"{system}.{port} talks to the partner's {other}"
                if other in own[arm]:
                    continue
                allowed = (
                    (other == "broker" and other_port.endswith(f"_{arm}"))
                    or (other == "integrator" and other_port == "q")  # its arm's positions (the world)
                    or (
                        other == "command_mux" and other_port == f"u{AGENTS.index(arm)}"
                    )  # its joints' command
                    or other in ("sent_signals", "to_geometry_pose")  # logging, drawing
                )
                assert allowed, f"{system}.{port} -> {other}.{other_port}"
    assert checked > 20
    assert "supervisor" not in name_of.values(), "no shared supervisor"


def _subsystem_names(diagram) -> list[str]:
    return [s.get_name() for s in diagram.GetSystems()]


def test_the_mission_state_crosses_the_link_with_its_delay():
    """With a 10-period delay the agent that hears the grasp event first switches to cooperate,
    and its partner switches 10 periods later, when the first one's event reaches it."""
    delay = 10
    s = scenario(delay_periods=delay, timeout_s=0.15)
    s.duration_s = T_GRASP_S + 0.3
    log = simulate(s).log
    switch = {arm: int(np.flatnonzero(log[f"phase_{arm}"] == 1)[0]) for arm in AGENTS}
    first, second = sorted(switch.values())
    assert second - first == delay, switch
    # The pair's phase is cooperate once both are; until then the first one holds the bar still.
    assert np.flatnonzero(log["phase"] == 1)[0] == second
    early = min(switch, key=switch.get)
    assert np.all(log[f"speed_{early}"][first:second] == 0.0)


# --- a silent agent stops the pair, smoothly and together -----------------------------------------
@pytest.fixture(scope="module")
def one_agent_out():
    """The right agent hears nothing and is not heard for 0.4 s in the middle of the carry."""
    outage = (T_GRASP_S + 1.5, T_GRASP_S + 1.9)
    s = scenario(right_outages_s=[list(outage)])
    s.duration_s = T_GRASP_S + 2.8
    return simulate(s), outage


def test_a_silent_agent_stops_both_agents_together(one_agent_out):
    outcome, outage = one_agent_out
    log = outcome.log
    t = log["t"]
    coop = _mask(log, "cooperate")
    # The partner is told: both speed factors are the same at every step, and both reach rest.
    np.testing.assert_allclose(log["speed_left"][coop], log["speed_right"][coop], rtol=0.0, atol=1e-12)
    silent = coop & (t >= outage[0] + 0.1 + 0.1 + 0.01) & (t < outage[1])
    assert silent.sum() > 20
    assert np.all(log["speed_left"][silent] == 0.0)
    for arm in AGENTS:
        assert np.max(np.abs(log[f"qdot_{arm}"][silent])) < 1e-9
    # Both resume once both are heard again (ramping back in over 0.4 s).
    after = coop & (t >= outage[1] + 0.8)
    assert np.all(log["speed_left"][after] == 1.0)
    assert np.min(np.linalg.norm(log["qdot_left"][after], axis=1)) > 1e-3
    # The bar stays in the grasp: neither arm moved it while the other held. (Measured 1.1e-4 m:
    # until the broker hears of the silence, the silent agent holds its last twist while its
    # partner applies the ones committed before, in the carry's acceleration.)
    assert np.nanmax(log["rigid_error_m"][coop]) <= 2e-4
    events = outcome.metrics["link"]["events"]
    assert events["left"]["stops"] == events["right"]["stops"] >= 1


def test_the_stop_is_ramped_not_a_step(one_agent_out):
    outcome, outage = one_agent_out
    log = outcome.log
    coop = _mask(log, "cooperate")
    speed = log["speed_right"][coop]
    # Down and back up by at most one stop slope (dt / stop_time = 0.05) per step.
    assert np.max(np.abs(np.diff(speed))) <= 0.05 + 1e-12
    assert 0.0 in speed and np.sum((speed > 0.0) & (speed < 1.0)) >= 2 * 19 - 2
    steps = _command_steps(log)
    assert np.max(steps) <= MAX_COMMAND_STEP_RAD_S, np.max(steps)


@pytest.mark.parametrize(("loss", "delay", "drift_m"), [(0.6, 3, 1e-3)])
def test_a_lossy_link_keeps_the_grasp_and_a_smooth_command(loss, delay, drift_m):
    s = scenario(loss_probability=loss, delay_periods=delay)
    s.duration_s = T_GRASP_S + 2.5
    log = simulate(s).log
    coop = _mask(log, "cooperate")
    assert coop.sum() > 300
    assert np.nanmax(log["rigid_error_m"][coop]) <= drift_m
    assert np.max(_command_steps(log)) <= MAX_COMMAND_STEP_RAD_S


# --- the correction: stable, saturated, feasible --------------------------------------------------
def _message(t, X_WO, rate_offset=None, rate_map=None):
    x = np.array([0.0, 0.0, 0.0, 0.1, 0.0, 0.0])
    return AgentMessage(
        t,
        x,
        np.eye(6),
        x,
        X_WO,
        np.zeros((7, 6)) if rate_map is None else rate_map,
        np.zeros(7) if rate_offset is None else rate_offset,
    )


@pytest.mark.parametrize("path", [cooperate, cooperate_numpy])
def test_the_correction_is_saturated(path):
    params = PolicyParams(
        rigid_gain_1_s=20.0, correction_max_angular_rad_s=0.1, correction_max_linear_m_s=0.05
    )
    a = _message(1.0, np.eye(4))
    b = _message(1.0, pose(np.eye(3), [0.05, -0.03, 0.02]))  # estimates 6 cm apart (a long outage)
    ra, rb = path(a, b, params)
    pull = ra.V_WO_correction - rb.V_WO_correction
    assert np.linalg.norm(pull[3:]) == pytest.approx(0.05, rel=1e-9)  # 20 x 6.2 cm = 1.2 m/s unsaturated
    np.testing.assert_allclose(ra.V_WO_coop - rb.V_WO_coop, pull, atol=1e-12)


@pytest.mark.parametrize("path", [cooperate, cooperate_numpy])
def test_the_correction_passes_through_the_pair_scale(path):
    """A joint already near its rate limit (its safety task, at zero twist) along the correction's
    direction: the correction is scaled down with the pair, so no joint exceeds its limit."""
    rng = np.random.default_rng(4)
    D = rng.standard_normal((7, 6)) * 10.0
    e = np.full(7, 0.9)
    a = _message(1.0, np.eye(4), e, D)
    b = _message(1.0, pose(np.eye(3), [0.005, 0.0, 0.0]), e, D)
    ra, rb = path(a, b, PolicyParams(rigid_gain_1_s=20.0))
    assert ra.correction_scale < 1.0 and ra.scale < 1.0
    for r, m in ((ra, a), (rb, b)):
        rates = m.rate_offset + m.rate_map @ r.V_WO_coop
        assert np.max(np.abs(rates)) <= 1.0 + 1e-12


def test_a_delay_beyond_the_stability_bound_is_refused_at_load():
    s = scenario()
    s.cooperative.broker.delay_periods = 19
    s.cooperative.broker.timeout_s = 0.25
    with pytest.raises(ScenarioError) as e:
        check_sanity(s)
    message = str(e.value)
    assert message.startswith("cooperative.broker.delay_periods:")
    assert "2 sin(pi / (2 (2 d + 1)))" in message and "rigid_gain_1_s" in message and "20" in message
    assert "at most 15 periods" in message
    s.cooperative.broker.delay_periods = 15
    check_sanity(s)  # the largest stable delay at 20 1/s and 5 ms
    s.cooperative.rigid_gain_1_s = 40.0
    with pytest.raises(ScenarioError, match="delay_periods"):
        check_sanity(s)


def test_the_cli_refuses_an_unstable_delay(tmp_path, capsys):
    from diagrams.cli import main

    path = tmp_path / "unstable.yaml"
    text = (ROOT / "scenarios" / "ex3_lossy.yaml").read_text()
    path.write_text(
        text.replace("delay_periods: 3", "delay_periods: 19").replace("timeout_s: 0.1", "timeout_s: 0.25")
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cooperative.broker.delay_periods" in err[0] and "sin" in err[0]


# --- the pair's verdict ---------------------------------------------------------------------------
def _verdict(err_left_m, err_right_m, drift_m):
    s = scenario()
    n = 10
    log = {
        "t": np.arange(n) * 0.005,
        "phase": np.array([1] * 5 + [2] * 5),
        "phase_names": np.array(["go_to", "cooperate", "end"]),
        "rigid_error_m": np.full(n, drift_m),
        "rigid_error_rad": np.zeros(n),
    }
    m = {
        "object_final_error_m": err_left_m,
        "object_final_error_rad": 0.0,
        "object_final_error_right_m": err_right_m,
        "object_final_error_right_rad": 0.0,
    }
    return pair_goal(s, log, m)


def test_the_goal_verdict_is_the_pairs():
    assert _verdict(0.001, 0.001, 1e-5)["status"] == "goal reached"
    # One estimate at the goal is not the object at the goal.
    one = _verdict(0.001, 0.03, 1e-5)
    assert not one["reached"] and one["final_distance_m"] == 0.03
    assert _verdict(0.03, 0.001, 1e-5)["reached"] is False
    lost = _verdict(0.001, 0.001, 5e-3)
    assert lost["status"] == "grasp lost" and not lost["reached"]
    assert _verdict(0.001, 0.001, 1e-5)["grasp_lost_tolerance_m"] == 2e-3
