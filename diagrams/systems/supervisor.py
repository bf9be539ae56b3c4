"""The mission supervisor systems: hold the mission state and switch actions on conditions (one for
a mission, or one per agent that hears its partner through the link). Both may watch for a stall
with the same :class:`StallRule`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from controllers.mission import STALLED, MissionPlan, MissionState
from controllers.missions.cooperative import PARTNER_DONE, PARTNER_READY, PARTNER_STALLED
from controllers.snapshot import Snapshot
from diagrams.systems.broker import AgentStatus, PartnerNews, Reception


class StallWatch(NamedTuple):
    """Where the object estimate was [m] when the current stall window started [s], and whether
    the watch has fired."""

    def __deepcopy__(self, memo):
        return self

    p_WO: np.ndarray | None
    t_s: float
    stalled: bool


@dataclass(frozen=True)
class StallRule:
    """The stall rule both supervisors apply: in action ``action``, the object estimate (snapshot
    frame ``frame``) moved less than ``distance_m`` [m] for ``time_s`` [s] while the mission ran at
    full speed. Any tick not at full speed, or out of ``action``, restarts the window."""

    action: str
    frame: str
    distance_m: float = 1e-3
    time_s: float = 2.0

    def next(self, watch: StallWatch, mission: MissionState, s: Snapshot, full_speed: bool) -> StallWatch:
        """The stall window after this tick (a pure function of its inputs)."""
        if mission.action.current != self.action or self.frame not in s.frames:
            return StallWatch(None, s.t, False)
        p = s.frame(self.frame).X_WF[:3, 3]
        if watch.p_WO is None or not full_speed or np.linalg.norm(p - watch.p_WO) > self.distance_m:
            return StallWatch(p.copy(), s.t, False)
        return StallWatch(watch.p_WO, watch.t_s, s.t - watch.t_s >= self.time_s - 1e-9)


NO_STALL = StallWatch(None, 0.0, False)


def _phase_indices(plan: MissionPlan) -> dict[str, int]:
    """``plan.phase_index`` of every action, looked up once (the phase is logged every step)."""
    phases: dict[str, int] = {}
    for i, name in enumerate(plan.actions):
        phases.setdefault(name, i)
    return phases


class MissionSupervisor(LeafSystem):
    """Abstract state: a :class:`MissionState` (current action, previous, switch time, memory).

    Every ``dt`` [s] it reads ``snapshot`` and applies the plan's first switch whose condition
    holds. Outputs ``mission_state`` (abstract) and ``phase`` (the current action's index in
    ``plan.actions``, for logs).

    With a ``stall`` rule it also holds a :class:`StallWatch` and adds the value
    :data:`~controllers.mission.STALLED` (the watch as it stood before this tick) to the snapshot
    its plan reads. Without a link, "full speed" is the watched action's transition done:
    ``full_speed_after_s`` [s] after the switch into it (the tasks' ramp, usually the scenario's
    ``transition_time_s``).
    """

    def __init__(
        self, plan: MissionPlan, dt: float, stall: StallRule | None = None, full_speed_after_s: float = 0.0
    ):
        super().__init__()
        self.plan = plan
        self.stall = stall
        self._full_speed_after_s = float(full_speed_after_s)
        self._snapshot = self.DeclareAbstractInputPort(
            "snapshot", AbstractValue.Make(Snapshot(0.0, 0, np.zeros(0)))
        )
        index = self.DeclareAbstractState(AbstractValue.Make(plan.initial_state()))
        self._watch = self.DeclareAbstractState(AbstractValue.Make(NO_STALL)) if stall is not None else None
        self.DeclarePeriodicUnrestrictedUpdateEvent(dt, 0.0, self.Update)
        self.DeclareStateOutputPort("mission_state", index)
        self._index = index
        self._phases = _phase_indices(plan)
        self.DeclareVectorOutputPort("phase", 1, self.CalcPhase)

    def full_speed(self, mission: MissionState, s: Snapshot) -> bool:
        """The watched action's ramp is over (its switch ``full_speed_after_s`` or more ago)."""
        return s.t - mission.action.t_switch_s >= self._full_speed_after_s - 1e-9

    def Update(self, context: Context, state: State) -> EventStatus:
        current = context.get_abstract_state(self._index).get_value()
        s = self._snapshot.Eval(context)
        if self.stall is None:
            new = self.plan.step(current, s)
            if new is current:
                # Nothing to write: the state (and everything computed from it) stays valid.
                return EventStatus.DidNothing()
            state.get_mutable_abstract_state(self._index).set_value(new)
            return EventStatus.Succeeded()
        watch = context.get_abstract_state(self._watch).get_value()
        informed = replace(s, values={**s.values, STALLED: np.array([float(watch.stalled)])})
        new = self.plan.step(current, informed)
        state.get_mutable_abstract_state(self._watch).set_value(
            self.stall.next(watch, current, s, self.full_speed(current, s))
        )
        if new is not current:
            state.get_mutable_abstract_state(self._index).set_value(new)
        return EventStatus.Succeeded()

    def CalcPhase(self, context: Context, output: BasicVector) -> None:
        action = context.get_abstract_state(self._index).get_value().action.current
        phase = self._phases.get(action)
        output.SetAtIndex(0, self.plan.phase_index(action) if phase is None else phase)

    def stall_watch(self, context: Context) -> StallWatch:
        """The watch's state in ``context`` (:data:`NO_STALL` without a stall rule)."""
        return NO_STALL if self._watch is None else context.get_abstract_state(self._watch).get_value()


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
        self.stall = StallRule(watched, "object", float(stall_distance_m), float(stall_time_s))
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
        self._watch = self.DeclareAbstractState(AbstractValue.Make(NO_STALL))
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
        """The stall window after this tick: :class:`StallRule`, at full speed when the link's
        speed factor is 1 (a link stop or its ramp is no stall)."""
        return self.stall.next(watch, mission, s, not reception.speed < 1.0)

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
