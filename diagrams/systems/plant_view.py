"""One model-only context of a plant at the positions last asked for, shared by a loop's systems."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context


class PlantView:
    """A plant context set to the positions ``q`` of the last :meth:`at` call.

    The kinematics, the integrator and the drift observer each evaluate the plant at the step's
    ``q`` (the integrator's state): sharing one view sets the positions and evaluates the poses
    and the command map once per step instead of once per system. A view only ever answers for
    the ``q`` it is given (compared bit for bit), so sharing cannot change any system's result.
    """

    def __init__(self, plant: MultibodyPlant):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self._q = b""
        self._M: dict[int, np.ndarray] = {}
        self._v: dict[int, tuple[bytes, np.ndarray]] = {}

    def at(self, q: np.ndarray) -> Context:
        """The context with positions ``q`` (all the plant's)."""
        if not (type(q) is np.ndarray and q.dtype.type is np.float64 and q.flags.c_contiguous):
            q = np.ascontiguousarray(q, dtype=float)
        key = q.tobytes()
        if key != self._q:
            self.plant.SetPositions(self.context, q)
            self._q = key
            self._M.clear()
            self._v.clear()
        return self.context

    def velocity_matrix(self, command_map, q: np.ndarray) -> np.ndarray:
        """``command_map``'s ``M`` (read-only) at positions ``q``."""
        context = self.at(q)
        M = self._M.get(id(command_map))
        if M is None:
            M = np.array(command_map.velocity_matrix(context))
            M.setflags(write=False)
            self._M[id(command_map)] = M
        return M

    def velocity(self, command_map, q: np.ndarray, ydot: np.ndarray) -> np.ndarray:
        """``M ydot`` (read-only) at positions ``q``: the plant velocities ``command_map`` gives the
        command (the integrator and the drift observer ask for the same product every step)."""
        M = self.velocity_matrix(command_map, q)
        key = ydot.tobytes()
        last = self._v.get(id(command_map))
        if last is None or last[0] != key:
            v = M @ ydot
            v.setflags(write=False)
            last = self._v[id(command_map)] = (key, v)
        return last[1]
