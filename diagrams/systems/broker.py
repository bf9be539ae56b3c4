"""The cooperation broker system: the link between mission 3's two agents (delay, loss, timeout).

Everything the agents share crosses it, with the same delay and losses: the cooperation
messages (uplink) and replies (downlink), and each agent's mission status (at its grasp pose,
at the goal, stalled) relayed to the other. The pair's speed is a committed plan: each reply
carries the speed factor of the next ``lead`` steps, values the broker never changes once
sent, so two agents that hold different replies still move at the same speed; an agent that
hears nothing beyond its plan continues its trend for ``grace`` steps, then decelerates to a
stop over the stop time. The broker knows which reply each agent holds (the agents'
acknowledgements) and commits, for the partner, the same deceleration the silent agent will
follow: a silent agent stops the pair, smoothly and together. Both heard again: the plan ramps
back in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State

from controllers.cooperation import AgentMessage, CooperativeReply, PolicyParams, cooperate


@dataclass(frozen=True)
class LinkParams:
    """The communication link: ``delay_periods`` whole control periods from the agents'
    messages to the replies they receive; each message (every uplink and downlink of every
    step) lost with ``loss_probability``, drawn from ``seed`` and the step index only (a run is
    a pure function of its scenario); ``outages_s``: ``(t_start, t_end)`` windows [s] in which
    every message is lost, ``agent_outages_s``: per agent (in the broker's order), windows in
    which that agent's uplinks and downlinks are lost; an agent that hears nothing for
    ``timeout_s`` [s] (its reply that old) decelerates to a stop over ``stop_time_s`` [s]."""

    delay_periods: int = 0
    loss_probability: float = 0.0
    timeout_s: float = 0.1
    seed: int = 0
    outages_s: tuple[tuple[float, float], ...] = ()
    agent_outages_s: tuple[tuple[tuple[float, float], ...], ...] = ((), ())
    stop_time_s: float = 0.1

    def __post_init__(self):
        if self.delay_periods < 0:
            raise ValueError(f"delay_periods must be >= 0, got {self.delay_periods}")
        if not 0.0 <= self.loss_probability < 1.0:
            raise ValueError(f"loss_probability must be in [0, 1), got {self.loss_probability}")
        if not self.timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {self.timeout_s}")
        if not self.stop_time_s > 0.0:
            raise ValueError(f"stop_time_s must be > 0, got {self.stop_time_s}")


class SpeedPlan(NamedTuple):
    """The protocol's step counts, from the link and the period: ``timeout`` (steps of silence
    before an agent decelerates), ``stop`` (steps of the deceleration; ``1 / stop`` per step),
    ``lead`` (steps of plan each reply commits beyond its arrival) and ``grace`` (steps an agent
    continues the plan's trend beyond it: the acknowledgement's round trip and some losses)."""

    delay: int
    timeout: int
    stop: int
    lead: int
    grace: int

    @property
    def step(self) -> float:
        """The speed factor's largest change per control period (the stop's slope)."""
        return 1.0 / self.stop

    @property
    def rise(self) -> float:
        """The resumption's slope per period: a quarter of the stop's (an agent that missed the
        turn up stays where it was while its partner rises: slowly, the gap stays small)."""
        return 0.25 / self.stop


MAX_LEAD = 10
"""Periods a reply commits at most (what it commits acts that much later: longer timeouts give
the agents more grace, not more lead)."""


def largest_stable_delay(gain_dt: float) -> int:
    """The largest delay ``D`` [periods] with ``e(k+1) = e(k) - gain_dt e(k - D)`` stable:
    ``gain_dt < 2 sin(pi / (2 (2 D + 1)))`` (-1: none)."""
    D = -1
    while D < 10_000 and gain_dt < 2.0 * np.sin(np.pi / (2.0 * (2 * (D + 1) + 1))):
        D += 1
    return D


def speed_plan(link: LinkParams, dt: float, gain_dt: float = 0.0) -> SpeedPlan:
    """``delay + lead + grace = timeout``: an agent decelerates once its newest reply is as old
    as the timeout; ``grace`` holds the acknowledgement's round trip ``delay + 1`` and half the
    rest. The correction acts ``delay + lead`` periods after the estimates it pulls together:
    the lead is capped so that this loop stays within its stability bound (``gain_dt``: the
    correction gain times the period). A lossless link needs no lead (nothing is missed)."""
    d = link.delay_periods
    timeout = int(np.floor(link.timeout_s / dt + 1e-9))
    stop = max(1, int(round(link.stop_time_s / dt)))
    spare = timeout - 2 * d - 2
    if spare < 1:
        raise ValueError(
            f"timeout_s = {link.timeout_s} s is {timeout} periods: the round trip of a "
            f"{d}-period delay needs at least {2 * d + 3}"
        )
    lossless = link.loss_probability == 0.0 and not any(link.agent_outages_s)
    lead = 0 if lossless else min(timeout - d - (d + 1 + (spare + 1) // 2), MAX_LEAD)
    if gain_dt > 0.0:
        lead = max(0, min(lead, largest_stable_delay(gain_dt) - d))
    return SpeedPlan(d, timeout, stop, lead, timeout - d - lead)


class Delivery(NamedTuple):
    """A reply as it travels: sent at broker step ``k``, meant to arrive at step ``j0 = k +
    delay``, with what the broker committed for steps ``j0 .. j0 + lead``: the speed factors
    ``plan`` and the replies ``replies`` (the last one computed at ``k``, from that step's
    messages; the others at the steps before). Both agents apply the same entry at a step."""

    def __deepcopy__(self, memo):
        return self

    k: int
    j0: int
    plan: tuple[float, ...]
    replies: tuple[CooperativeReply, ...]

    @property
    def reply(self) -> CooperativeReply:
        return self.replies[-1]

    def entry(self, j: int) -> tuple[CooperativeReply, bool]:
        """The reply for step ``j`` and whether it was committed for it (beyond the plan: the
        last one, held)."""
        n = j - self.j0
        if 0 <= n < len(self.replies):
            return self.replies[n], True
        return self.replies[-1 if n >= 0 else 0], False


def speed_at(delivery: Delivery | None, j: int, p: SpeedPlan) -> float:
    """The speed factor an agent holding ``delivery`` applies at step ``j``: the committed plan,
    then its trend (if going down; else held) for ``grace`` steps, then down at ``1 / stop`` per
    step to 0 (no reply: 0)."""
    if delivery is None:
        return 0.0
    plan = delivery.plan
    n = j - delivery.j0
    if n < len(plan):
        return plan[max(n, 0)]
    last = plan[-1]
    # A stop under way goes on; a rise does not (it is the broker's to confirm, not to guess).
    trend = min(max(plan[-1] - plan[-2], -p.step), 0.0) if len(plan) > 1 else 0.0
    beyond = n - (len(plan) - 1)
    value = min(max(last + trend * min(beyond, p.grace), 0.0), 1.0)
    if beyond > p.grace:
        value = max(value - p.step * (beyond - p.grace), 0.0)
    return value


class AgentStatus(NamedTuple):
    """What an agent's supervisor tells its partner every step (stamped ``t_s`` [s]): its
    action, whether its tool is at its grasp pose, its object estimate at the goal, and whether
    it found the object stalled short of the goal."""

    def __deepcopy__(self, memo):
        return self

    t_s: float
    action: str
    at_grasp: bool
    at_goal: bool
    stalled: bool


class PartnerNews(NamedTuple):
    """The newest status of the partner an agent received (None: none yet) and when [s]."""

    def __deepcopy__(self, memo):
        return self

    status: AgentStatus | None
    received_s: float


class Reception(NamedTuple):
    """What an agent holds at one step: the newest reply it received (None if none since it
    started cooperating), how old that information is [s], whether that exceeds the timeout,
    the delivery it came in (its committed plan), whether the reply is the one committed for this
    step (else the last one, held beyond the plan), and the speed factor it applies at this step.
    A named tuple, as :class:`AgentMessage`."""

    def __deepcopy__(self, memo):
        return self

    reply: CooperativeReply | None
    age_s: float
    timed_out: bool
    delivery: Delivery | None = None
    committed: bool = False
    speed: float = 0.0


class LinkState(NamedTuple):
    """The broker's state after a step: the newest message received from each agent, the
    deliveries computed in the last ``delay_periods`` steps (oldest first, None where no pair
    could be computed), when each agent started cooperating [s], what each agent holds, the
    speed plan committed for the arrival steps ``k + delay .. k + delay + lead``, the step each
    agent was last heard, the reply each acknowledged, the recent deliveries by step, and the
    statuses in transit and held."""

    def __deepcopy__(self, memo):
        return self

    received: tuple[AgentMessage | None, ...]
    in_transit: tuple[Delivery | None, ...]
    since_s: tuple[float | None, ...]
    holding: tuple[Reception, ...]
    plan: tuple[float, ...] = ()
    committed: tuple[tuple[CooperativeReply, ...], ...] = ((), ())
    quiet_k: int = -(10**9)
    """The last step at which some agent's acknowledgement was older than the grace."""
    heard_k: tuple[int, ...] = (-1, -1)
    acked_k: tuple[int, ...] = (-1, -1)
    history: tuple[tuple[Delivery, Delivery], ...] = ()
    status_in_transit: tuple[tuple[AgentStatus | None, AgentStatus | None], ...] = ()
    news: tuple[PartnerNews, ...] = ()


def _without_correction(reply: CooperativeReply) -> CooperativeReply:
    if reply.V_WO_correction is None:
        return reply
    return reply._replace(
        V_WO_coop=reply.V_WO_coop - reply.V_WO_correction, V_WO_correction=0.0 * reply.V_WO_correction
    )


_UP, _DOWN = 0, 1
_NOTHING = Reception(None, 0.0, False)
_NO_NEWS = PartnerNews(None, -1.0)


class CooperationBroker(LeafSystem):
    """Inputs ``message_<agent>`` (abstract: an :class:`AgentMessage`, or None while the agent is
    not cooperating) and ``status_<agent>`` (abstract :class:`AgentStatus`); outputs
    ``reception_<agent>`` (abstract :class:`Reception`) and ``partner_<agent>`` (abstract
    :class:`PartnerNews`: the other agent's status, through the link).

    At every tick (period ``dt`` [s]) its update reads the agents' messages of that step (their
    first solve, on the positions of the step), runs the policy on the newest messages it has
    (:func:`cooperate`), commits the speed plan one more step ahead, and delivers each agent
    the reply computed ``delay_periods`` ticks earlier (the same tick without delay). Drake
    applies this (unrestricted) update before the integrator's (discrete) one at the same tick,
    so the agents' second solve, evaluated by the integrator, reads the reply of that very
    step: solve, broker, solve, in one control step. The receptions depend on the state only
    (declared), so the loop through the broker is never algebraic, whatever the delay. The
    partner's status is read by the supervisors' update at the same tick as the broker's, so it
    is computed from the state and the statuses of the step (sent ``delay_periods`` earlier, or
    now without delay): a status crosses in exactly the delay.
    """

    def __init__(
        self,
        agents: Sequence[str],
        dt: float,
        link: LinkParams | None = None,
        policy: PolicyParams | None = None,
    ):
        super().__init__()
        if len(agents) != 2:
            raise ValueError(f"the broker joins two agents, got {list(agents)}")
        self.agents = tuple(agents)
        self.link = link = link or LinkParams()
        self.policy = policy or PolicyParams()
        self._dt = float(dt)
        self.plan_params = speed_plan(link, self._dt, self.policy.rigid_gain_1_s * self._dt)
        self._outages = [(float(a), float(b)) for a, b in link.outages_s]
        self._agent_outages = [
            [(float(a), float(b)) for a, b in windows] for windows in (link.agent_outages_s or ((), ()))
        ]
        if len(self._agent_outages) != 2:
            raise ValueError(
                f"agent_outages_s needs one list of windows per agent, got {len(self._agent_outages)}"
            )
        self._messages = [
            self.DeclareAbstractInputPort(f"message_{agent}", AbstractValue.Make(None))
            for agent in self.agents
        ]
        self._statuses = [
            self.DeclareAbstractInputPort(f"status_{agent}", AbstractValue.Make(None))
            for agent in self.agents
        ]
        self._state = self.DeclareAbstractState(AbstractValue.Make(self.initial_state()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self.Update)
        self._receptions = [
            self.DeclareAbstractOutputPort(
                f"reception_{agent}",
                lambda: AbstractValue.Make(_NOTHING),
                lambda context, output, i=i: output.set_value(
                    context.get_abstract_state(self._state).get_value().holding[i]
                ),
                prerequisites_of_calc={self.all_state_ticket()},
            )
            for i, agent in enumerate(self.agents)
        ]
        for i, agent in enumerate(self.agents):
            self.DeclareAbstractOutputPort(
                f"partner_{agent}",
                lambda: AbstractValue.Make(_NO_NEWS),
                lambda context, output, i=i: output.set_value(self._news_of(context)[i]),
                prerequisites_of_calc={self.all_state_ticket(), *(p.ticket() for p in self._statuses)},
            )

    def initial_state(self) -> LinkState:
        p = self.plan_params
        return LinkState(
            (None, None),
            (),
            (None, None),
            (_NOTHING, _NOTHING),
            (0.0,) * (p.lead + 1),
            ((), ()),
            -(10**9),
            (-1, -1),
            (-1, -1),
            (),
            (),
            (_NO_NEWS, _NO_NEWS),
        )

    def lost(self, k: int, direction: int, agent: int) -> bool:
        """Whether the message of step ``k`` in ``direction`` (0 up, 1 down) of agent ``agent``
        is lost: a pure function of the seed and the step."""
        if self._outages or self._agent_outages[agent]:
            t = k * self._dt
            if any(a <= t < b for a, b in self._outages) or any(
                a <= t < b for a, b in self._agent_outages[agent]
            ):
                return True
        p = self.link.loss_probability
        if p <= 0.0:
            return False
        draw = np.random.SeedSequence([self.link.seed, k, direction, agent]).generate_state(1)[0]
        return draw / 2.0**32 < p

    # --- statuses --------------------------------------------------------------------------
    def news(
        self, state: LinkState, statuses: Sequence[AgentStatus | None], k: int
    ) -> tuple[PartnerNews, ...]:
        """What each agent holds of its partner's status at step ``k``: the status its partner
        sent at step ``k - delay``, if that uplink and this downlink arrived, else the older one."""
        d = self.link.delay_periods
        if d == 0:
            sent = tuple(None if s is None or self.lost(k, _UP, i) else s for i, s in enumerate(statuses))
        else:
            sent = state.status_in_transit[0] if len(state.status_in_transit) == d else (None, None)
        out = []
        for i in range(2):
            partner = 1 - i
            arriving = sent[partner]
            held = state.news[i] if state.news else _NO_NEWS
            if arriving is not None and not self.lost(k, _DOWN, i):
                held = PartnerNews(arriving, k * self._dt)
            out.append(held)
        return tuple(out)

    def _news_of(self, context: Context) -> tuple[PartnerNews, ...]:
        state = context.get_abstract_state(self._state).get_value()
        k = int(round(context.get_time() / self._dt))
        return self.news(state, self._status_inputs(context), k)

    def _status_inputs(self, context: Context) -> list[AgentStatus | None]:
        return [port.Eval(context) if port.HasValue(context) else None for port in self._statuses]

    # --- the speed plan ----------------------------------------------------------------------
    def held_guess(self, acked_k: int, heard_k: int) -> int:
        """The reply an agent most likely holds, from its acknowledgement ``acked_k`` (what it held
        before the step it was last heard, ``heard_k``): an agent whose downlink worked at that
        step also got the reply arriving then (sent ``delay`` steps before it)."""
        d = self.link.delay_periods
        if acked_k >= 0 and acked_k == heard_k - 1 - d:
            return heard_k - d
        return acked_k

    def _next_plan_value(
        self, state: LinkState, messages, held_k, since_k, k: int
    ) -> tuple[float, int | None]:
        """The speed factor committed for step ``k + delay + lead`` (never changed once sent):
        up by ``1 / stop`` per step to 1 while both cooperate, but never above what an agent that
        has not acknowledged a reply for longer than its grace will do without news (its trend,
        then the stop): the partner is told to stop as the silent agent will. Also returns the
        step of the reply the silent agent holds (None: no agent silent), whose twist both then
        follow: the last common twist."""
        p = self.plan_params
        last = state.plan[-1]
        if any(m is None for m in messages) or any(r is None for r in state.received):
            return 0.0, None
        j_new = k + p.delay + p.lead
        by_k = {pair[0].k: pair for pair in state.history}
        bound, frozen = 1.0, None
        for i in range(2):
            lag = k - (held_k[i] if held_k[i] >= 0 else since_k[i])
            if lag > p.grace:
                pair = by_k.get(held_k[i])
                value = speed_at(pair[i] if pair is not None else None, j_new, p)
                if value < bound or frozen is None:
                    bound, frozen = min(bound, value), held_k[i] if pair is not None else None
        # Smooth first (at most one stop slope per step), then as low as the silent agent will go;
        # back up only once no agent has been silent for a lead (a missed turn from down to up
        # would leave one agent going down while its partner goes up).
        if bound < last or state.quiet_k > k - p.lead - 1:
            return max(min(bound, last), last - p.step), frozen
        return min(last + p.rise, bound, 1.0), frozen

    def step(
        self,
        state: LinkState,
        messages: Sequence[AgentMessage | None],
        k: int,
        statuses: Sequence[AgentStatus | None] = (None, None),
    ) -> LinkState:
        """The link over step ``k`` (time ``k dt``): a pure function of the state before it, the
        agents' messages and statuses of the step and the step index."""
        t = k * self._dt
        p = self.plan_params
        d = self.link.delay_periods
        up_lost = [self.lost(k, _UP, i) for i in range(2)]
        received = tuple(
            None if m is None else (state.received[i] if up_lost[i] else m) for i, m in enumerate(messages)
        )
        heard_k = tuple(
            state.heard_k[i] if up_lost[i] or (messages[i] is None and statuses[i] is None) else k
            for i in range(2)
        )
        acked_k = tuple(
            -1
            if messages[i] is None
            else (state.acked_k[i] if up_lost[i] else max(messages[i].held_k, state.acked_k[i]))
            for i in range(2)
        )
        since = [
            None if m is None else (state.since_s[i] if state.since_s[i] is not None else t)
            for i, m in enumerate(messages)
        ]
        since_k = [int(round(s / self._dt)) if s is not None else k for s in since]
        held_k = tuple(self.held_guess(acked_k[i], heard_k[i]) for i in range(2))
        value, frozen = self._next_plan_value(state, messages, held_k, since_k, k)
        silent = any(
            m is not None and k - (held_k[i] if held_k[i] >= 0 else since_k[i]) > p.grace
            for i, m in enumerate(messages)
        )
        if any(m is None for m in received):
            fresh = None
            plan = (0.0,) * len(state.plan)  # not both cooperating: the pair starts again from rest
            committed = ((), ())
        else:
            replies = cooperate(received[0], received[1], self.policy)
            if frozen is not None:
                # A silent agent goes on along the last reply it holds, without its correction:
                # commit the same for its partner (the last common twist).
                held = {pair[0].k: pair for pair in state.history}[frozen]
                replies = tuple(_without_correction(dv.reply) for dv in held)
            plan = state.plan[1:] + (value,)
            # The reply of this step is the one for step k + delay + lead: until the queue is
            # full (the start), the earlier steps get it too (their speed is 0 then).
            committed = tuple(
                (c[1:] if len(c) == p.lead + 1 else c) + (r,)
                for c, r in zip(state.committed, replies, strict=True)
            )
            committed = tuple((c[0],) * (p.lead + 1 - len(c)) + c for c in committed)
            fresh = tuple(Delivery(k, k + d, plan, c) for c in committed)
        history = state.history
        if fresh is not None:
            keep = p.lead + p.grace + p.stop + 2 * d + 4
            history = tuple(pair for pair in history if pair[0].k > k - keep) + (fresh,)
        in_transit = (state.in_transit + (fresh,))[-(d + 1) :] if d > 0 else ()
        arriving = fresh if d == 0 else (in_transit[0] if len(in_transit) == d + 1 else None)
        holding = []
        for i, m in enumerate(messages):
            if m is None:  # not cooperating: it holds nothing and counts no silence
                holding.append(_NOTHING)
                continue
            delivery = state.holding[i].delivery
            if arriving is not None and not self.lost(k, _DOWN, i):
                delivery = arriving[i]
            if delivery is None:
                holding.append(Reception(None, t - since[i], t - since[i] > self.link.timeout_s + 1e-9))
                continue
            reply, committed_now = delivery.entry(k)
            age = t - reply.t_s
            # The agent's receiver: the plan's speed, but never faster than twice the stop's slope
            # (a plan that differs from what the agent extrapolated is joined, not jumped to).
            before = state.holding[i].speed
            speed = min(max(speed_at(delivery, k, p), before - 2.0 * p.step), before + 2.0 * p.step)
            holding.append(
                Reception(reply, age, age > self.link.timeout_s + 1e-9, delivery, committed_now, speed)
            )
        news = self.news(state, statuses, k)
        sent = tuple(None if s is None or up_lost[i] else s for i, s in enumerate(statuses))
        status_in_transit = (state.status_in_transit + (sent,))[-d:] if d > 0 else ()
        return LinkState(
            received,
            in_transit,
            tuple(since),
            tuple(holding),
            plan,
            committed,
            k if silent else state.quiet_k,
            heard_k,
            acked_k,
            history,
            status_in_transit,
            news,
        )

    def Update(self, context: Context, new_state: State) -> None:
        state = context.get_abstract_state(self._state).get_value()
        messages = [port.Eval(context) for port in self._messages]
        statuses = self._status_inputs(context)
        k = int(round(context.get_time() / self._dt))
        new_state.get_mutable_abstract_state(self._state).set_value(self.step(state, messages, k, statuses))
