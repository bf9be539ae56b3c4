"""An observer of a body's drift: the part of its measured velocity that the command did not ask for."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from diagrams.systems.plant_view import PlantView


class DriftObserver(LeafSystem):
    """Estimates the world velocity [m/s] of ``body``'s origin that its command does not explain
    (the sea current on the vehicle, from successive position fixes).

    Inputs ``q`` (plant positions) and ``ydot`` (the command); output ``drift`` (3) [m/s], discrete
    state. Every ``dt`` [s]: ``measured = (p_k - p_{k-1}) / dt``, ``drift_k = measured - v_cmd_{k-1}``
    (``v_cmd`` the origin's world velocity that ``command_map`` gives the command), low-pass filtered
    with time constant ``time_constant_s``. The first step only records ``p`` and ``v_cmd``.

    With ``contact=True`` an input ``in_contact`` (1) says whether the seabed held or slid the
    vehicle during the step (the plant's contact): then the command was not what moved it, and the
    step's drift is what it measurably did, ``measured`` (zero for a held vehicle). A landed vehicle
    is thus seen not to drift, and no task keeps compensating a current that no longer moves it.
    """

    def __init__(
        self,
        plant,
        command_map,
        body,
        velocity_indices,
        dt: float,
        time_constant_s: float = 0.5,
        plant_view: PlantView | None = None,
        contact: bool = False,
    ):
        super().__init__()
        if not dt > 0.0 or not time_constant_s > 0.0:
            raise ValueError(f"need dt > 0 and time_constant_s > 0, got {dt}, {time_constant_s}")
        self._plant = plant
        self._view = plant_view or PlantView(plant)
        self._map = command_map
        self._body = body
        self._v_idx = np.asarray(velocity_indices, dtype=int)
        self._dt = float(dt)
        self._alpha = min(1.0, self._dt / float(time_constant_s))
        self._q = self.DeclareVectorInputPort("q", plant.num_positions())
        self._ydot = self.DeclareVectorInputPort("ydot", command_map.n)
        self._contact = self.DeclareVectorInputPort("in_contact", 1) if contact else None
        self._memory = self.DeclareDiscreteState(BasicVector(np.zeros(7)))  # p_prev, v_cmd_prev, started
        self._drift = self.DeclareDiscreteState(BasicVector(np.zeros(3)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareStateOutputPort("drift", self._drift)

    def _update(self, context: Context, state: DiscreteValues) -> None:
        q = self._q.Eval(context)
        p = self._plant.EvalBodyPoseInWorld(self._view.at(q), self._body).translation().tolist()
        if self._contact is not None and self._contact.Eval(context)[0] > 0.5:
            v_cmd = [0.0, 0.0, 0.0]  # this step the seabed, not the command, decides the motion
        else:  # the integrator's M ydot (the same product, shared through the view)
            v_cmd = self._view.velocity(self._map, q, self._ydot.Eval(context))[self._v_idx].tolist()
        # Plain floats on these 3-vectors: the same operations as numpy's, without its per-call cost.
        memory = context.get_discrete_state(self._memory).get_value().tolist()
        if memory[6] > 0.0:
            dt, alpha = self._dt, self._alpha
            drift = context.get_discrete_state(self._drift).get_value().tolist()
            rows = zip(p, memory[:3], memory[3:6], drift, strict=True)
            state.get_mutable_vector(self._drift).SetFromVector(
                [d + alpha * ((pi - m) / dt - c - d) for pi, m, c, d in rows]
            )
        state.get_mutable_vector(self._memory).SetFromVector([*p, *v_cmd, 1.0])
