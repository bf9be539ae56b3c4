"""The mission supervisor system: holds the mission state and switches actions on conditions."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from controllers.mission import MissionPlan
from controllers.snapshot import Snapshot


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
