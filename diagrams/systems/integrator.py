"""The kinematic loop's integrator: plant positions stepped by forward Euler from the command."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from diagrams.systems.plant_view import PlantView

# A disturbance adds a generalized velocity (plant v) given the plant positions and time.
Disturbance = Callable[[np.ndarray, float], np.ndarray]


class World(Protocol):
    """What acts on the plant besides the command (e.g. mission 1's current and seabed contact)."""

    size: int
    """Number of signals :meth:`velocity` reports per step (output ``world``)."""

    def velocity(self, q: np.ndarray, v: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The plant velocities the world lets the commanded ``v`` become at ``q``, and its signals;
        the last signal is the clearance [m] that :meth:`correct` is given."""

    def correct(self, q_next: np.ndarray, clearance_before_m: float) -> np.ndarray:
        """The stepped positions after the world's hard constraints (a rigid seabed)."""


class KinematicIntegrator(LeafSystem):
    """Discrete state ``q`` (all plant positions); every ``dt`` [s]:
    ``q += dt * N(q) (M(q) ydot + v_disturbance)`` with Drake's ``MapVelocityToQDot`` for ``N``
    and the command map for ``M``; quaternions are renormalised after each step.

    Input ``ydot`` (the command, n); output ``q`` (plant positions). ``plant_view``: the
    :class:`PlantView` shared with the loop's other systems (its own by default). With ``world``
    (a :class:`World`) the commanded velocities go through ``world.velocity`` and the stepped
    positions through ``world.correct``; output ``world`` gives the world's signals of the step
    from the current state under the current command.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        command_map,
        q0: np.ndarray,
        dt: float = 0.005,
        disturbance: Disturbance | None = None,
        plant_view: PlantView | None = None,
        world: World | None = None,
    ):
        super().__init__()
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self._plant = plant
        self._map = command_map
        self._dt = float(dt)
        self._disturbance = disturbance
        self._world = world
        self._last_step: tuple = (None, None)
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
        if world is not None:
            self.DeclareVectorOutputPort("world", world.size, self._calc_world)

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        q = context.get_discrete_state_vector().CopyToVector()
        ydot = self._ydot.Eval(context)
        discrete_state.set_value(0, self.step(q, ydot, context.get_time()))

    def _calc_world(self, context: Context, output: BasicVector) -> None:
        q = context.get_discrete_state_vector().CopyToVector()
        output.SetFromVector(self.velocity(q, self._ydot.Eval(context), context.get_time())[1])

    def velocity(self, q: np.ndarray, ydot: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray | None]:
        """The plant velocities of the step from ``q`` under ``ydot`` at ``t``, and the world's signals."""
        key = (t, q.tobytes(), ydot.tobytes())
        if self._last_step[0] == key:
            return self._last_step[1]
        v = self._view.velocity(self._map, q, ydot)
        if self._disturbance is not None:
            v = v + self._disturbance(q, t)
        signals = None
        if self._world is not None:
            v, signals = self._world.velocity(q, v, t)
        self._last_step = (key, (v, signals))
        return v, signals

    def step(self, q: np.ndarray, ydot: np.ndarray, t: float) -> np.ndarray:
        """One forward-Euler step from positions ``q`` under command ``ydot`` at time ``t``."""
        ctx = self._view.at(q)
        v, signals = self.velocity(q, ydot, t)
        qdot = self._plant.MapVelocityToQDot(ctx, v)
        q_next = q + self._dt * qdot
        for i in self._quaternion_starts:
            quaternion = q_next[i : i + 4]
            quaternion /= math.sqrt(quaternion.dot(quaternion))  # np.linalg.norm's sum, without its overhead
        if self._world is not None:
            q_next = self._world.correct(q_next, float(signals[-1]))
        return q_next
