"""How long the altimeter's readings have been fresh again since its last stale stretch."""

from __future__ import annotations

import math

from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem


class ReadingWatch(LeafSystem):
    """Inputs ``altitude`` (1) [m] and ``age_s`` (1) [s] (the altimeter's); output ``resumed_s`` (1)
    [s]: the time since the reading turned fresh again after it was last stale (NaN, or older than
    ``max_age_s`` [s]), 0 while stale, ``inf`` if it never was.

    The depth hold ramps out over this time (the reading's age alone cannot tell a reading just
    back from one that never left). Its update reads the inputs of the tick before (Drake evaluates
    every discrete update from the same context): the ramp starts one control period late, from 0.
    """

    def __init__(self, max_age_s: float, dt: float):
        super().__init__()
        if not max_age_s > 0.0:
            raise ValueError(f"max_age_s must be > 0, got {max_age_s}")
        self.max_age_s = float(max_age_s)
        self._altitude = self.DeclareVectorInputPort("altitude", 1)
        self._age = self.DeclareVectorInputPort("age_s", 1)
        # The time the reading turned fresh again [s]: -inf before any stale stretch, NaN during one.
        self._resumed_at = self.DeclareDiscreteState(BasicVector([-math.inf]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(dt), 0.0, self._update)
        self.DeclareVectorOutputPort(
            "resumed_s",
            1,
            self._calc_resumed,
            {self.time_ticket(), self.discrete_state_ticket(self._resumed_at)},
        )

    def stale(self, altitude_m: float, age_s: float) -> bool:
        return not math.isfinite(altitude_m) or age_s > self.max_age_s

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        at = context.get_discrete_state(self._resumed_at).GetAtIndex(0)
        if self.stale(self._altitude.Eval(context)[0], self._age.Eval(context)[0]):
            at = math.nan
        elif math.isnan(at):
            at = context.get_time()
        discrete_state.get_mutable_vector(self._resumed_at).SetAtIndex(0, at)

    def _calc_resumed(self, context: Context, output: BasicVector) -> None:
        at = context.get_discrete_state(self._resumed_at).GetAtIndex(0)
        output.SetAtIndex(0, 0.0 if math.isnan(at) else context.get_time() - at)
