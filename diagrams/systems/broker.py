"""The cooperation broker system: the link between mission 3's two agents (delay, loss, timeout)."""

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


class Reception(NamedTuple):
    """What an agent holds at one step: the newest reply it received (None if none since it
    started cooperating), how old that information is [s], and whether that exceeds the timeout.
    A named tuple, as :class:`AgentMessage`."""

    def __deepcopy__(self, memo):
        return self

    reply: CooperativeReply | None
    age_s: float
    timed_out: bool


class LinkState(NamedTuple):
    """The broker's state after a step: the newest message received from each agent, the
    replies computed in the last ``delay_periods`` steps (oldest first, None where no pair could
    be computed), when each agent started cooperating [s], and what each agent holds. A named
    tuple, as :class:`AgentMessage`."""

    def __deepcopy__(self, memo):
        return self

    received: tuple[AgentMessage | None, ...]
    in_transit: tuple[tuple[CooperativeReply, ...] | None, ...]
    since_s: tuple[float | None, ...]
    holding: tuple[Reception, ...]


_UP, _DOWN = 0, 1
_NOTHING = Reception(None, 0.0, False)


class CooperationBroker(LeafSystem):
    """Inputs ``message_<agent>`` (abstract: an :class:`AgentMessage`, or None while the agent is
    not cooperating); outputs ``reception_<agent>`` (abstract :class:`Reception`).

    At every tick (period ``dt`` [s]) its update reads the agents' messages of that step (their
    first solve, on the positions of the step), runs the policy on the newest messages it has
    (:func:`cooperate`), and delivers each agent the reply computed ``delay_periods`` ticks
    earlier (the same tick without delay). Drake applies this (unrestricted) update before the
    integrator's (discrete) one at the same tick, so the agents' second solve, evaluated by the
    integrator, reads the reply of that very step: solve, broker, solve, in one control step.
    The outputs depend on the state only (declared), so the loop through the broker is never
    algebraic, whatever the delay.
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
            self.DeclareAbstractInputPort(f"message_{agent}", AbstractValue.Make(None))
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

    def initial_state(self) -> LinkState:
        return LinkState((None, None), (), (None, None), (_NOTHING, _NOTHING))

    def lost(self, k: int, direction: int, agent: int) -> bool:
        """Whether the message of step ``k`` in ``direction`` (0 up, 1 down) of agent ``agent``
        is lost: a pure function of the seed and the step."""
        if self._outages:
            t = k * self._dt
            if any(a <= t < b for a, b in self._outages):
                return True
        p = self.link.loss_probability
        if p <= 0.0:
            return False
        draw = np.random.SeedSequence([self.link.seed, k, direction, agent]).generate_state(1)[0]
        return draw / 2.0**32 < p

    def step(self, state: LinkState, messages: Sequence[AgentMessage | None], k: int) -> LinkState:
        """The link over step ``k`` (time ``k dt``): a pure function of the state before it, the
        agents' messages of the step and the step index."""
        t = k * self._dt
        received = tuple(
            None if m is None else (state.received[i] if self.lost(k, _UP, i) else m)
            for i, m in enumerate(messages)
        )
        fresh = None if any(m is None for m in received) else cooperate(received[0], received[1], self.policy)
        d = self.link.delay_periods
        in_transit = (state.in_transit + (fresh,))[-(d + 1) :] if d > 0 else ()
        arriving = fresh if d == 0 else (in_transit[0] if len(in_transit) == d + 1 else None)
        since, holding = [], []
        for i, m in enumerate(messages):
            if m is None:  # not cooperating: it holds nothing and counts no silence
                since.append(None)
                holding.append(_NOTHING)
                continue
            start = state.since_s[i] if state.since_s[i] is not None else t
            reply = state.holding[i].reply
            if arriving is not None and not self.lost(k, _DOWN, i):
                reply = arriving[i]
            age = t - (reply.t_s if reply is not None else start)
            since.append(start)
            holding.append(Reception(reply, age, age > self.link.timeout_s + 1e-9))
        return LinkState(received, in_transit, tuple(since), tuple(holding))

    def Update(self, context: Context, new_state: State) -> None:
        state = context.get_abstract_state(self._state).get_value()
        messages = [port.Eval(context) for port in self._messages]
        k = int(round(context.get_time() / self._dt))
        new_state.get_mutable_abstract_state(self._state).set_value(self.step(state, messages, k))
