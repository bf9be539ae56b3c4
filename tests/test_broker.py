"""The cooperation broker system alone, in a Drake diagram with scripted agents: pass-through,
feasibility, weights, delay, seeded loss, timeout and resumption."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from controllers.cooperation import AgentMessage, PolicyParams, cooperate
from diagrams.systems.broker import CooperationBroker, LinkParams

DT = 0.005
AGENTS = ("left", "right")
NO_CORRECTION = PolicyParams(rigid_gain_1_s=0.0)


def _twist(i: int, k: int) -> np.ndarray:
    """A different twist at every step k for each agent, so that stale data is recognisable."""
    return np.array([0.0, 0.01 * i, 0.0, 0.1 + 1e-3 * k, -0.05 * i, 0.02])


def scripted_message(i: int, t: float, H=None) -> AgentMessage:
    k = int(round(t / DT))
    H = np.eye(6) if H is None else H[i]
    X = np.eye(4)
    return AgentMessage(
        t, _twist(i, k), H, np.array([0, 0, 0, 0.2, 0, 0.0]), X, np.zeros((7, 6)), np.zeros(7)
    )


class ScriptedAgents(LeafSystem):
    """Two abstract outputs ``message_<agent>``: the agents' messages as a function of time
    (None outside ``active``, a (t0, t1) window [s])."""

    def __init__(self, active=(0.0, np.inf), H=None):
        super().__init__()
        for i, agent in enumerate(AGENTS):
            self.DeclareAbstractOutputPort(
                f"message_{agent}",
                lambda: AbstractValue.Make(None),
                lambda context, out, i=i: out.set_value(
                    scripted_message(i, context.get_time(), H)
                    if active[0] <= context.get_time() < active[1]
                    else None
                ),
            )


class Probe(LeafSystem):
    """Reads the broker's outputs in a periodic discrete update, as the integrator reads the
    agents' second solve: what an agent acts on at each tick."""

    def __init__(self):
        super().__init__()
        self.ports = [
            self.DeclareAbstractInputPort(f"reception_{agent}", AbstractValue.Make(None)) for agent in AGENTS
        ]
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(DT, 0.0, self.Update)
        self.seen = []

    def Update(self, context, discrete_state):
        self.seen.append(tuple(port.Eval(context) for port in self.ports))


def run(link: LinkParams, steps: int, active=(0.0, np.inf), H=None, policy=NO_CORRECTION):
    """What each agent acts on at every step: list over steps of (reception_left, reception_right)."""
    builder = DiagramBuilder()
    agents = builder.AddSystem(ScriptedAgents(active, H))
    broker = builder.AddSystem(CooperationBroker(AGENTS, DT, link, policy))
    probe = builder.AddSystem(Probe())
    for agent in AGENTS:
        builder.Connect(agents.GetOutputPort(f"message_{agent}"), broker.GetInputPort(f"message_{agent}"))
        builder.Connect(broker.GetOutputPort(f"reception_{agent}"), probe.GetInputPort(f"reception_{agent}"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo((steps - 0.5) * DT)
    assert len(probe.seen) == steps
    return probe.seen, broker


def expected(k: int, H=None, policy=NO_CORRECTION):
    t = k * DT
    return cooperate(scripted_message(0, t, H), scripted_message(1, t, H), policy)


def test_ideal_link_answers_in_the_same_step():
    out, broker = run(LinkParams(), 20)
    for k, (left, right) in enumerate(out):
        ea, eb = expected(k)
        assert left.age_s == 0.0 and right.age_s == 0.0
        np.testing.assert_allclose(left.reply.V_WO_coop, ea.V_WO_coop, atol=1e-15)
        np.testing.assert_allclose(right.reply.V_WO_coop, eb.V_WO_coop, atol=1e-15)
    # The reply of this very step, yet no direct feedthrough: the loop is never algebraic.
    assert not broker.HasDirectFeedthrough(0, 0)


def test_equal_twists_pass_through_the_system_unchanged():
    x = np.array([0.01, 0.0, -0.02, 0.1, 0.05, -0.03])
    msg = AgentMessage(0.0, x, np.eye(6), 1.5 * x, np.eye(4), np.zeros((7, 6)), np.zeros(7))
    broker = CooperationBroker(AGENTS, DT)
    state = broker.step(broker.initial_state(), [msg, msg], 0)
    for reception in state.holding:
        np.testing.assert_allclose(reception.reply.V_WO_coop, x, atol=1e-15)


def test_replies_are_feasible_and_weighted_in_the_system():
    rng = np.random.default_rng(2)
    H = [
        rng.standard_normal((6, 6)) @ np.diag([1, 1, 1, 1, 0, 0.0]) @ rng.standard_normal((6, 6))
        for _ in AGENTS
    ]
    out, _ = run(LinkParams(), 10, H=H, policy=PolicyParams(mu0=0.02, rigid_gain_1_s=0.0))
    for k, (left, right) in enumerate(out):
        t = k * DT
        a, b = scripted_message(0, t, H), scripted_message(1, t, H)
        xbar = 0.5 * (a.V_WO_desired + b.V_WO_desired)
        assert left.reply.mu == pytest.approx(0.02 + np.linalg.norm(xbar - a.V_WO_noncoop), rel=1e-14)
        assert right.reply.mu == pytest.approx(0.02 + np.linalg.norm(xbar - b.V_WO_noncoop), rel=1e-14)
        # Both agents are told the same achievable twist (C z = 0 => H_a z_a = H_b z_b).
        np.testing.assert_allclose(left.reply.V_WO_coop, right.reply.V_WO_coop, atol=1e-9)


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_is_whole_control_periods(delay):
    out, broker = run(LinkParams(delay_periods=delay), 25)
    for k, (left, right) in enumerate(out):
        if k < delay:
            # Nothing has arrived yet: the agents hold no reply, silence counted from the start.
            assert left.reply is None and right.reply is None
            assert left.age_s == pytest.approx(k * DT)
            continue
        ea, eb = expected(k - delay)
        assert left.reply.t_s == pytest.approx((k - delay) * DT, abs=1e-12)
        assert left.age_s == pytest.approx(delay * DT, abs=1e-12)
        np.testing.assert_allclose(left.reply.V_WO_coop, ea.V_WO_coop, atol=1e-15)
        np.testing.assert_allclose(right.reply.V_WO_coop, eb.V_WO_coop, atol=1e-15)
    # With a delay the reply cannot depend on the messages of the same step.
    assert not broker.HasDirectFeedthrough(0, 0)
    assert not broker.HasDirectFeedthrough(1, 1)


def test_loss_is_seeded_and_at_the_configured_rate():
    n = 600
    p = 0.3
    out, _ = run(LinkParams(loss_probability=p, seed=7, timeout_s=10.0), n)
    again, _ = run(LinkParams(loss_probability=p, seed=7, timeout_s=10.0), n)
    other, _ = run(LinkParams(loss_probability=p, seed=8, timeout_s=10.0), n)
    ages = np.array([[r.age_s for r in step] for step in out])
    assert np.array_equal(ages, np.array([[r.age_s for r in step] for step in again])), (
        "a pure function of the seed"
    )
    assert not np.array_equal(ages, np.array([[r.age_s for r in step] for step in other]))
    plan = CooperationBroker(AGENTS, DT, LinkParams(loss_probability=p, seed=7, timeout_s=10.0)).plan_params
    # A delivery arrives when the downlink of the step arrived (and the broker had both messages).
    for i in range(2):
        arrived = np.mean(
            [step[i].delivery is not None and step[i].delivery.j0 == k for k, step in enumerate(out)][5:]
        )
        assert abs(arrived - (1 - p)) < 5 * np.sqrt(p * (1 - p) / (n - 5)), (arrived, 1 - p)
    # Both agents act on the reply committed for the step: computed a lead before, never fresher.
    assert np.min(ages[plan.lead + 2 :]) == pytest.approx(plan.lead * DT, abs=1e-12)


def test_lost_uplink_makes_the_broker_use_the_older_message():
    out, broker = run(LinkParams(loss_probability=0.3, seed=1, timeout_s=10.0), 200)
    lead = broker.plan_params.lead
    checked = 0
    for k in range(1, 200):
        left = out[k][0]
        if left.reply is None or not left.committed:
            continue
        # The reply committed for step k was computed at broker step kc, from the newest messages
        # the broker held then: its stamp is that of the older one.
        kc = left.delivery.k - lead + (k - left.delivery.j0)
        k_up = [j for j in range(kc, -1, -1) if not broker.lost(j, 0, 0)]
        k_up_r = [j for j in range(kc, -1, -1) if not broker.lost(j, 0, 1)]
        if k_up and k_up_r and kc >= lead:
            assert left.reply.t_s == pytest.approx(min(k_up[0], k_up_r[0]) * DT, abs=1e-12)
            checked += 1
    assert checked > 50


def test_silence_beyond_the_timeout_stops_both_agents_and_they_resume():
    timeout = 0.05
    outage = (0.1, 0.3)
    out, _ = run(LinkParams(timeout_s=timeout, outages_s=(outage,)), 100)
    t = np.arange(100) * DT
    for k, step in enumerate(out):
        for r in step:
            if t[k] < outage[0]:
                assert not r.timed_out and r.age_s == 0.0
            elif t[k] < outage[1]:
                # During the outage the agents hold the last reply before it: it ages.
                assert r.reply.t_s == pytest.approx(outage[0] - DT, abs=1e-12)
                assert r.age_s == pytest.approx(t[k] - outage[0] + DT, abs=1e-12)
                assert r.timed_out == (r.age_s > timeout + 1e-9)
            else:
                assert not r.timed_out and r.age_s == 0.0, "messages returned: both resume"
    timed_out = np.array([[r.timed_out for r in step] for step in out])
    assert timed_out[:, 0].sum() == timed_out[:, 1].sum() > 0.1 / DT


def test_an_agent_that_stops_cooperating_holds_nothing():
    out, _ = run(LinkParams(delay_periods=2), 60, active=(0.05, 0.2))
    t = np.arange(60) * DT
    for k, (left, right) in enumerate(out):
        if t[k] < 0.05 or t[k] >= 0.2 + 3 * DT:
            assert left.reply is None and right.reply is None, t[k]
            assert not left.timed_out
    # Silence is counted from when the agent started cooperating, not from t = 0.
    k0 = int(round(0.05 / DT))
    assert out[k0 + 1][0].reply is None and out[k0 + 1][0].age_s == pytest.approx(DT, abs=1e-12)
    assert out[k0 + 2][0].reply is not None


def test_link_parameters_are_checked():
    with pytest.raises(ValueError, match="loss_probability"):
        LinkParams(loss_probability=1.0)
    with pytest.raises(ValueError, match="delay_periods"):
        LinkParams(delay_periods=-1)
    with pytest.raises(ValueError, match="timeout_s"):
        LinkParams(timeout_s=0.0)
