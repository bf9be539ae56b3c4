"""The kinematic loop's integrator: plant positions stepped by forward Euler from the command."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from diagrams.systems.plant_view import PlantView

# A disturbance adds a generalized velocity (plant v) given the plant positions and time,
# e.g. the sea current on the floating vehicle while it is not landed.
Disturbance = Callable[[np.ndarray, float], np.ndarray]


class KinematicIntegrator(LeafSystem):
    """Discrete state ``q`` (all plant positions); every ``dt`` [s]:
    ``q += dt * N(q) (M(q) ydot + v_disturbance)`` with Drake's ``MapVelocityToQDot`` for ``N``
    and the command map for ``M``; quaternions are renormalised after each step.

    Input ``ydot`` (the command, n); output ``q`` (plant positions). ``plant_view``: the
    :class:`PlantView` shared with the loop's other systems (its own by default).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        command_map,
        q0: np.ndarray,
        dt: float = 0.005,
        disturbance: Disturbance | None = None,
        plant_view: PlantView | None = None,
    ):
        super().__init__()
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self._plant = plant
        self._map = command_map
        self._dt = float(dt)
        self._disturbance = disturbance
        self._view = plant_view or PlantView(plant)
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (plant.num_positions(),):
            raise ValueError(f"q0 has shape {q0.shape}, the plant has {plant.num_positions()} positions")
        self._quaternion_starts = [
            plant.get_body(b).floating_positions_start()
            for b in plant.GetFloatingBaseBodies()
            if plant.get_body(b).has_quaternion_dofs()
        ]
        self._ydot = self.DeclareVectorInputPort("ydot", command_map.n)
        state = self.DeclareDiscreteState(q0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self.Update)
        self.DeclareStateOutputPort("q", state)

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        q = context.get_discrete_state_vector().CopyToVector()
        ydot = self._ydot.Eval(context)
        discrete_state.set_value(0, self.step(q, ydot, context.get_time()))

    def step(self, q: np.ndarray, ydot: np.ndarray, t: float) -> np.ndarray:
        """One forward-Euler step from positions ``q`` under command ``ydot`` at time ``t``."""
        ctx = self._view.at(q)
        v = self._view.velocity_matrix(self._map, q) @ ydot
        if self._disturbance is not None:
            v = v + self._disturbance(q, t)
        qdot = self._plant.MapVelocityToQDot(ctx, v)
        q_next = q + self._dt * qdot
        for i in self._quaternion_starts:
            q_next[i : i + 4] /= np.linalg.norm(q_next[i : i + 4])
        return q_next
