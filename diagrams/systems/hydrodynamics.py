"""The water on the dynamic UVMS: Fossen's hull forces and the arm links' buoyancy as Drake spatial forces."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from controllers.hydrodynamics import (
    added_mass_current_force_B,
    damping_wrench_B,
    relative_twist_B,
    residual_added_mass_force_B,
    restoring_wrench_B,
)
from controllers.se3 import cross3
from diagrams.plants.hull_contact import pose_from_floating
from diagrams.plants.uvms_dynamics import ARM_BUOYANCY_RATIO, GRAVITY_M_S2, DynamicUvms, hull_buoyancy_n

_LAST_HULL_STATE: list = [None, b"", None]  # the last call's plant, state bytes and answer


def hull_state(x: np.ndarray, dyn: DynamicUvms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R_WV, p_WV, nu_V = [omega_V; v_V])`` of the plant state ``x`` (twist in the vehicle frame),
    read-only: the water, the whole-body controller and their updates ask it of the same state about
    five times a plant step, and the last answer is kept."""
    key = x.tobytes()
    if _LAST_HULL_STATE[0] is dyn and _LAST_HULL_STATE[1] == key:
        return _LAST_HULL_STATE[2]
    nq = dyn.plant.num_positions()
    qv = x[dyn.vehicle_position_indices]
    R, p_WV = pose_from_floating(qv)
    V_W = x[nq + dyn.vehicle_velocity_indices]
    out = (R, p_WV, np.concatenate([R.T @ V_W[:3], R.T @ V_W[3:]]))
    for a in out:
        a.setflags(write=False)
    _LAST_HULL_STATE[:] = [dyn, key, out]
    return out


class HullWater:
    """The hull's hydrodynamic wrench in plain numpy, about the body origin in the body frame [N m; N]."""

    def __init__(self, dyn: DynamicUvms):
        h = dyn.hull
        self.split = h.split()
        self.linear = np.asarray(h.linear_damping, dtype=float)
        self.quadratic = np.asarray(h.quadratic_damping, dtype=float)
        self.r_G = np.asarray(h.r_G_m, dtype=float)
        self.r_B = np.asarray(h.r_B_m, dtype=float)
        self.buoyancy_n = hull_buoyancy_n(h)
        # the plant weighs the isotropic added mass with the hull: the water's mass weighs nothing
        self.iso_weight_n = self.split.isotropic_kg * GRAVITY_M_S2

    def static_wrench_B(self, R_WV: np.ndarray) -> np.ndarray:
        """Buoyancy at the centre of buoyancy and the added mass's weight taken back at G."""
        return restoring_wrench_B(R_WV, 0.0, self.buoyancy_n, self.r_G, self.r_B) + restoring_wrench_B(
            R_WV, -self.iso_weight_n, 0.0, self.r_G, self.r_B
        )

    def wrench_B(self, R_WV, nu_V, current_W, a_r_B) -> np.ndarray:
        nu_r = relative_twist_B(R_WV, nu_V, current_W)
        w = damping_wrench_B(nu_r, self.linear, self.quadratic) + self.static_wrench_B(R_WV)
        f_added = residual_added_mass_force_B(self.split, a_r_B) + added_mass_current_force_B(
            self.split, nu_V[:3], current_W, R_WV
        )
        w[3:] += f_added
        w[:3] += cross3(self.r_G, f_added)  # the added mass is carried at G
        return w


class Hydrodynamics(LeafSystem):
    """Input ``state`` (the dynamic plant's); outputs ``spatial_forces`` (the hull's Fossen wrench at its
    origin and each arm link's buoyancy at its centre of mass, as ``ExternallyAppliedSpatialForce``) and
    ``hull_wrench_B`` (the hull's hydrodynamic wrench [N m; N], about its origin, vehicle frame).

    The current ``current_W`` [m/s, world] is uniform and constant (the scenario's, always on). The
    residual added mass (:func:`controllers.hydrodynamics.added_mass_split`) reads the relative linear
    acceleration of the last plant step from the discrete state (the relative velocity a step ago),
    updated every ``time_step_s``."""

    def __init__(self, dyn: DynamicUvms, current_W, time_step_s: float):
        super().__init__()
        self._dyn = dyn
        self._water = HullWater(dyn)
        self._current = np.asarray(current_W, dtype=float).reshape(3)
        self._h = float(time_step_s)
        plant = dyn.plant
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._previous = self.DeclareDiscreteState(3)  # v_r (vehicle frame) at the previous step
        self._started = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._vehicle_index = dyn.vehicle_body.index()
        ctx = plant.CreateDefaultContext()
        self._arm = []
        for body in dyn.arm_bodies:
            M = body.CalcSpatialInertiaInBodyFrame(ctx)
            lift = ARM_BUOYANCY_RATIO * M.get_mass() * GRAVITY_M_S2
            self._arm.append((body.index(), M.get_com(), lift))
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_forces
        )
        self._wrench_port = self.DeclareVectorOutputPort("hull_wrench_B", 6, self._calc_wrench)

    def _relative_linear(self, context: Context):
        R, _, nu = hull_state(self._state.Eval(context), self._dyn)
        return R, nu, relative_twist_B(R, nu, self._current)[3:]

    def _update(self, context: Context, state: DiscreteValues) -> None:
        _, _, v_r = self._relative_linear(context)
        state.set_value(self._previous, v_r)
        state.set_value(self._started, [1.0])

    def wrench_B(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        R, nu, v_r = self._relative_linear(context)
        started = context.get_discrete_state(self._started).get_value()[0] > 0.5
        prev = context.get_discrete_state(self._previous).get_value()
        a_r = (v_r - prev) / self._h if started else np.zeros(3)
        return R, self._water.wrench_B(R, nu, self._current, a_r)

    def _calc_wrench(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.wrench_B(context)[1])

    def _calc_forces(self, context: Context, output) -> None:
        # the wrench from its (cached) output port: computed once a step for both outputs
        w = self._wrench_port.Eval(context)
        R = hull_state(self._state.Eval(context), self._dyn)[0]
        hull = ExternallyAppliedSpatialForce()
        hull.body_index = self._vehicle_index
        hull.p_BoBq_B = np.zeros(3)
        hull.F_Bq_W = SpatialForce(R @ w[:3], R @ w[3:])
        forces = [hull]
        for index, p_com, lift in self._arm:
            f = ExternallyAppliedSpatialForce()
            f.body_index = index
            f.p_BoBq_B = p_com
            f.F_Bq_W = SpatialForce(np.zeros(3), np.array([0.0, 0.0, lift]))
            forces.append(f)
        output.set_value(forces)
