"""The mission supervisor systems: hold the mission state and switch actions on conditions (one for
a mission, or one per agent that hears its partner through the link)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from controllers.mission import MissionPlan, MissionState
from controllers.missions.cooperative import PARTNER_DONE, PARTNER_READY, PARTNER_STALLED, STALLED
from controllers.snapshot import Snapshot
from diagrams.systems.broker import AgentStatus, PartnerNews, Reception


class MissionSupervisor(LeafSystem):
    """Abstract state: a :class:`MissionState` (current action, previous, switch time, memory).

    Every ``dt`` [s] it reads ``snapshot`` and applies the plan's first switch whose condition
    holds. Outputs ``mission_state`` (abstract) and ``phase`` (the current action's index in
    ``plan.actions``, for logs).
    """

    def __init__(self, plan: MissionPlan, dt: float):
        super().__init__()
        self.plan = plan
        self._snapshot = self.DeclareAbstractInputPort(
            "snapshot", AbstractValue.Make(Snapshot(0.0, 0, np.zeros(0)))
        )
        index = self.DeclareAbstractState(AbstractValue.Make(plan.initial_state()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt, 0.0, self.Update)
        self.DeclareStateOutputPort("mission_state", index)
        self._index = index
        self.DeclareVectorOutputPort("phase", 1, self.CalcPhase)

    def Update(self, context: Context, state: State) -> EventStatus:
        current = context.get_abstract_state(self._index).get_value()
        new = self.plan.step(current, self._snapshot.Eval(context))
        if new is current:
            # Nothing to write: the state (and everything computed from it) stays valid.
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._index).set_value(new)
        return EventStatus.Succeeded()

    def CalcPhase(self, context: Context, output: BasicVector) -> None:
        current = context.get_abstract_state(self._index).get_value()
        output.SetFromVector([self.plan.phase_index(current.action.current)])


class StallWatch(NamedTuple):
    """Where the agent's object estimate was [m] when the current stall window started [s]."""

    def __deepcopy__(self, memo):
        return self

    p_WO: np.ndarray | None
    t_s: float
    stalled: bool


class AgentSupervisor(LeafSystem):
    """One agent's supervisor in mission 3: its own plan, on its own snapshot and on what it
    hears of its partner through the link.

    Inputs ``snapshot`` (its own), ``partner`` (abstract :class:`PartnerNews`, from the broker)
    and ``reception`` (its own link, for the speed factor). Abstract state: its
    :class:`MissionState` and a :class:`StallWatch`. Every ``dt`` [s] the plan's first switch
    whose condition holds on the snapshot with the partner's news (``values`` :data:`PARTNER_READY`,
    :data:`PARTNER_DONE`, :data:`STALLED`) applies. The stall watch ends cooperation when the
    object estimate moved less than ``stall_distance_m`` for ``stall_time_s`` while the pair ran
    at full speed (a link stop is no stall). Outputs ``mission_state``, ``phase`` and ``status``
    (its :class:`AgentStatus`, to the broker).
    """

    def __init__(
        self,
        plan: MissionPlan,
        dt: float,
        status_of: Callable[[Snapshot, MissionState], tuple[bool, bool]],
        stall_distance_m: float = 1e-3,
        stall_time_s: float = 2.0,
        watched: str = "cooperate",
    ):
        super().__init__()
        self.plan = plan
        self._status_of = status_of
        self._stall_distance_m = float(stall_distance_m)
        self._stall_time_s = float(stall_time_s)
        self._watched = watched
        self._snapshot = self.DeclareAbstractInputPort(
            "snapshot", AbstractValue.Make(Snapshot(0.0, 0, np.zeros(0)))
        )
        self._partner = self.DeclareAbstractInputPort("partner", AbstractValue.Make(PartnerNews(None, -1.0)))
        self._reception = self.DeclareAbstractInputPort(
            "reception", AbstractValue.Make(Reception(None, 0.0, False))
        )
        self._dt = float(dt)
        initial = plan.initial_state()
        # (the state before the last switch, the state after it): a switch decided at a tick
        # takes effect at the next one, so that the broker's update of that tick (which reads
        # the controllers' messages, like this one reads the snapshot) already sees it.
        self._index = self.DeclareAbstractState(AbstractValue.Make((initial, initial)))
        self._watch = self.DeclareAbstractState(AbstractValue.Make(StallWatch(None, 0.0, False)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt, 0.0, self.Update)
        self.DeclareAbstractOutputPort(
            "mission_state",
            lambda: AbstractValue.Make(initial),
            lambda context, output: output.set_value(self.visible(context)),
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()},
        )
        self.DeclareVectorOutputPort("phase", 1, self.CalcPhase)
        self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(AgentStatus(0.0, plan.actions[0], False, False, False)),
            self.CalcStatus,
            prerequisites_of_calc={self._snapshot.ticket(), self.time_ticket(), self.all_state_ticket()},
        )

    def watch(
        self, watch: StallWatch, mission: MissionState, s: Snapshot, reception: Reception
    ) -> StallWatch:
        """The stall window after this tick (a pure function of its inputs)."""
        if mission.action.current != self._watched or "object" not in s.frames:
            return StallWatch(None, s.t, False)
        p = s.frame("object").X_WF[:3, 3]
        if (
            watch.p_WO is None
            or reception.speed < 1.0
            or np.linalg.norm(p - watch.p_WO) > self._stall_distance_m
        ):
            return StallWatch(p.copy(), s.t, False)
        return StallWatch(watch.p_WO, watch.t_s, s.t - watch.t_s >= self._stall_time_s - 1e-9)

    def visible(self, context: Context) -> MissionState:
        """The mission state in force at the context's time (a switch counts from its time)."""
        before, after = context.get_abstract_state(self._index).get_value()
        return after if context.get_time() >= after.action.t_switch_s - 1e-9 else before

    def Update(self, context: Context, state: State) -> EventStatus:
        current = self.visible(context)
        watch = context.get_abstract_state(self._watch).get_value()
        s = self._snapshot.Eval(context)
        news = self._partner.Eval(context)
        partner = news.status
        informed = replace(
            s,
            values={
                **s.values,
                PARTNER_READY: np.array([float(partner is not None and partner.at_grasp)]),
                PARTNER_DONE: np.array([float(partner is not None and (partner.at_goal or partner.stalled))]),
                PARTNER_STALLED: np.array([float(partner is not None and partner.stalled)]),
                STALLED: np.array([float(watch.stalled)]),
            },
        )
        # Decided on this tick's snapshot, in force from the next tick.
        new = self.plan.step(current, replace(informed, t=s.t + self._dt))
        new_watch = self.watch(watch, current, s, self._reception.Eval(context))
        state.get_mutable_abstract_state(self._watch).set_value(new_watch)
        if new is not current:
            state.get_mutable_abstract_state(self._index).set_value((current, new))
        return EventStatus.Succeeded()

    def CalcPhase(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([self.plan.phase_index(self.visible(context).action.current)])

    def CalcStatus(self, context: Context, output) -> None:
        mission = self.visible(context)
        watch = context.get_abstract_state(self._watch).get_value()
        s = self._snapshot.Eval(context)
        at_grasp, at_goal = self._status_of(s, mission)
        output.set_value(AgentStatus(s.t, mission.action.current, at_grasp, at_goal, watch.stalled))
