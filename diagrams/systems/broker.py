"""The cooperation broker system: the link between mission 3's two agents (delay, loss, timeout)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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
    every message is lost; an agent whose newest reply is older than ``timeout_s`` [s] stops."""

    delay_periods: int = 0
    loss_probability: float = 0.0
    timeout_s: float = 0.1
    seed: int = 0
    outages_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        if self.delay_periods < 0:
            raise ValueError(f"delay_periods must be >= 0, got {self.delay_periods}")
        if not 0.0 <= self.loss_probability < 1.0:
            raise ValueError(f"loss_probability must be in [0, 1), got {self.loss_probability}")
        if not self.timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {self.timeout_s}")


@dataclass(frozen=True)
class Reception:
    """What an agent holds at one step: the newest reply it received (None if none since it
    started cooperating), how old that information is [s], and whether that exceeds the timeout."""

    def __deepcopy__(self, memo):
        return self

    reply: CooperativeReply | None
    age_s: float
    timed_out: bool


@dataclass(frozen=True)
class LinkState:
    """The broker's state: the newest message received from each agent, the replies computed
    in the last ``delay_periods`` steps (oldest first, None where no pair could be computed),
    the newest reply each agent received, and when each agent started cooperating [s]."""

    def __deepcopy__(self, memo):
        return self

    received: tuple[AgentMessage | None, ...]
    in_transit: tuple[tuple[CooperativeReply, ...] | None, ...] = ()
    held: tuple[CooperativeReply | None, ...] = ()
    since_s: tuple[float | None, ...] = ()


_UP, _DOWN = 0, 1


class CooperationBroker(LeafSystem):
    """Inputs ``message_<agent>`` (abstract: an :class:`AgentMessage`, or None while the agent is
    not cooperating); outputs ``reception_<agent>`` (abstract :class:`Reception`). Every ``dt`` [s]
    the broker runs the policy on the newest messages it received (:func:`cooperate`) and sends
    each agent its reply ``delay_periods`` steps later. With no delay the reply depends on the
    messages of the same step (the agents solve, the broker answers, the agents solve again,
    all in one control step); with a delay it depends on the broker's state only.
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
        self._outages = [(float(a), float(b)) for a, b in link.outages_s]
        self._messages = [
            self.DeclareAbstractInputPort(f"message_{agent}", AbstractValue.Make(_NO_MESSAGE))
            for agent in self.agents
        ]
        self._state = self.DeclareAbstractState(AbstractValue.Make(self.initial_state()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self.Update)
        if link.delay_periods == 0:
            prerequisites = {self.all_input_ports_ticket(), self.all_state_ticket(), self.time_ticket()}
        else:
            prerequisites = {self.all_state_ticket(), self.time_ticket()}
        self._cache_key = None
        self._cache = None
        self._receptions = [
            self.DeclareAbstractOutputPort(
                f"reception_{agent}",
                lambda: AbstractValue.Make(Reception(None, 0.0, False)),
                lambda context, output, i=i: output.set_value(self.CalcReceptions(context)[i]),
                prerequisites_of_calc=prerequisites,
            )
            for i, agent in enumerate(self.agents)
        ]

    def initial_state(self) -> LinkState:
        return LinkState((None, None), (), (None, None), (None, None))

    # --- the link, as pure functions of (state, messages, step) ------------------------------

    def lost(self, k: int, direction: int, agent: int) -> bool:
        """Whether the message of step ``k`` in ``direction`` (0 up, 1 down) of agent ``agent``
        is lost: a pure function of the seed and the step."""
        t = k * self._dt
        if any(a <= t < b for a, b in self._outages):
            return True
        p = self.link.loss_probability
        if p <= 0.0:
            return False
        draw = np.random.SeedSequence([self.link.seed, k, direction, agent]).generate_state(1)[0]
        return draw / 2.0**32 < p

    def _received(self, state: LinkState, messages, k: int) -> tuple:
        return tuple(
            None if m is None else (state.received[i] if self.lost(k, _UP, i) else m)
            for i, m in enumerate(messages)
        )

    def _pair(self, received: tuple) -> tuple[CooperativeReply, ...] | None:
        if any(m is None for m in received):
            return None
        return cooperate(received[0], received[1], self.policy)

    def _deliver(self, state: LinkState, fresh, k: int, t: float):
        """What each agent holds at step ``k``: ``(held replies, receptions)``. ``fresh`` is the
        pair computed from this step's messages (used only without delay)."""
        d = self.link.delay_periods
        if d == 0:
            arriving = fresh
        else:
            arriving = state.in_transit[-d] if len(state.in_transit) >= d else None
        held, receptions = [], []
        for i in range(2):
            reply = state.held[i]
            if arriving is not None and not self.lost(k, _DOWN, i):
                reply = arriving[i]
            start = state.since_s[i] if state.since_s[i] is not None else t
            age = t - (reply.t_s if reply is not None else start)
            held.append(reply)
            receptions.append(Reception(reply, age, age > self.link.timeout_s + 1e-9))
        return tuple(held), tuple(receptions)

    def CalcReceptions(self, context: Context) -> tuple[Reception, ...]:
        state: LinkState = context.get_abstract_state(self._state).get_value()
        t = context.get_time()
        k = int(round(t / self._dt))
        if self.link.delay_periods == 0:
            messages = tuple(port.Eval(context) for port in self._messages)
            key = (k, id(state), tuple(id(m) for m in messages))
            if key != self._cache_key:
                fresh = self._pair(self._received(state, messages, k))
                self._cache = self._deliver(state, fresh, k, t)[1]
                self._cache_key = key
        else:  # with a delay the replies depend on the state only: no input is evaluated
            key = (k, id(state))
            if key != self._cache_key:
                self._cache = self._deliver(state, None, k, t)[1]
                self._cache_key = key
        return self._cache

    def Update(self, context: Context, new_state: State) -> None:
        state: LinkState = context.get_abstract_state(self._state).get_value()
        t = context.get_time()
        k = int(round(t / self._dt))
        messages = tuple(port.Eval(context) for port in self._messages)
        received = self._received(state, messages, k)
        fresh = self._pair(received)
        held, _ = self._deliver(state, fresh, k, t)
        d = self.link.delay_periods
        in_transit = (state.in_transit + (fresh,))[-d:] if d > 0 else ()
        # An agent that is not cooperating holds nothing; one that starts now counts its
        # silence from now.
        held = tuple(h if m is not None else None for h, m in zip(held, messages, strict=True))
        since = tuple(
            None if m is None else (s if s is not None else t)
            for s, m in zip(state.since_s, messages, strict=True)
        )
        new_state.get_mutable_abstract_state(self._state).set_value(
            LinkState(received, in_transit, held, since)
        )


_NO_MESSAGE: AgentMessage | None = None
