"""The dynamic UVMS's low-level controller: computed torque at the plant rate tracking the TPIK's command."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from controllers.se3 import rotation_log
from controllers.thrust_allocation import allocate, allocation_matrix
from diagrams.plants.uvms_dynamics import ARM_BUOYANCY_RATIO, GRAVITY_M_S2, DynamicUvms, ThrusterLayout
from diagrams.systems.hydrodynamics import HullWater, hull_state


@dataclass(frozen=True)
class LowLevelGains:
    """Per-axis PI on the velocity error, as accelerations: ``a = kp e + ki int(e)`` (units in the names)."""

    vehicle_kp_1_s: float = 2.0
    vehicle_ki_1_s2: float = 1.0
    arm_kp_1_s: float = 20.0
    arm_ki_1_s2: float = 100.0
    landed_ramp_s: float = 1.0
    """Once the skids carry load, the hull's heave (and, unless ``hold_attitude``, roll and pitch) rows
    ramp off over this time [s] (and back on when the load goes): a landed hull rests on the seabed
    under its net weight."""
    press_n: float = 0.0
    """Landed, the thrusters push the hull down along -z_V with this force [N], ramped with the landing."""
    hold_attitude: bool = False
    """Landed, roll and pitch stay the thrusters' (their integrals kept): only heave goes to the seabed."""
    hold_kp_1_s2: float = 0.0
    """Landed, the hull's pose at its first load is held: the yaw, surge and sway rows (and roll and
    pitch with ``hold_attitude``) add ``landed (hold_kp e - hold_kd v)`` [1/s^2 times m or rad],
    ``e`` the world-frame rotation (x, y, z) and horizontal offset (x, y) from the hull's pose to the
    held one, ``v`` the hull's world twist: a stiff hold against the seabed's moment on the few pads
    that carry it, the current and the arm's reaction (the velocity PI alone holds a pose with the
    stiffness ``vehicle_ki`` only, and the seabed's friction lets it creep at SAP's stiction
    tolerance). Heave stays the seabed's. 0: off."""
    hold_kd_1_s: float = 0.0
    """The hold's rate gain [1/s] (see ``hold_kp_1_s2``)."""
    heave_kd_1_s: float = 0.0
    """Landed, the thrusters damp the hull's heave (along z_V) with ``landed heave_kd m v_z`` [N], ``m``
    the UVMS's mass with its heave added mass: a damper carries no load at rest (the seabed still
    carries the whole net weight) but stops the hull bouncing on its stiff pads. 0: off."""
    landed_zero_twist: bool = False
    """Landed, the hull's twist reference is the TPIK's times ``1 - landed``: a hull on its skids is held
    still by the thrusters whatever the TPIK's landing tasks still ask (the frozen vehicle's zero)."""
    integral_limit: float = 0.5
    """Bound on each integrated velocity error [m, rad]."""


class WholeBodyController(LeafSystem):
    """Inputs ``state`` (the dynamic plant's), ``skid_load_n`` (the seabed's vertical force on the hull
    [N], read by the update only: it starts the landing ramp) and ``ydot`` (the TPIK's command
    ``[qdot (7); omega_V; v_V]``, the vehicle twist in the vehicle frame, held over the 5 ms control
    period). Every plant step (``time_step_s``) it computes

        a = kp (v_ref - v) + ki int (v_ref - v)            (per generalized velocity)
        tau = M(q) a + C(q, v) v - tau_g(q) - J^T F_water,ff  (Drake's inverse dynamics)

    with ``v_ref`` the command as plant velocities and ``F_water,ff`` the hull's hydrodynamic wrench
    at the measured twist *in still water* (the controller does not know the current: its drag is
    the integral's to reject) and the arm links' buoyancy. The arm's rows go to its actuators
    (clipped at their effort limits), the hull's six rows, expressed in the vehicle frame, to the
    thrusters by :func:`controllers.thrust_allocation.allocate`; the heave (and roll and pitch, unless
    ``hold_attitude``) rows scaled by ``1 - landed`` (the skids' ramp, :class:`LowLevelGains`), and
    ``- landed press_n`` added to heave: once landed the seabed carries the hull (and the press),
    while surge, sway and yaw keep holding it against the current and the arm's reaction (the
    horizontal thrusters push along the seabed, not into it). Optionally, once landed (the gains'
    docstrings): the pose at the first load held stiffly (``hold_kp_1_s2``, ``hold_kd_1_s``, added to
    ``a``), heave damped after the release (``heave_kd_1_s``: no force at rest), and the vehicle's
    reference scaled by ``1 - landed`` (``landed_zero_twist``). The integral stops while a part
    saturates; the released rows' integrals reset once landed.

    Outputs ``arm_torque`` (7) [N m], ``thrust`` (one per thruster) [N], ``saturated`` (2: thrusters,
    arm torques clipped this step), ``hull_wrench_B`` (the wrench asked of the thrusters [N m; N],
    vehicle frame), ``v_ref`` (plant velocities) and ``landed`` (the ramp, in [0, 1]).
    """

    def __init__(
        self,
        dyn: DynamicUvms,
        layout: ThrusterLayout,
        gains: LowLevelGains,
        time_step_s: float,
    ):
        super().__init__()
        self._dyn = dyn
        plant = dyn.plant
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._forces = MultibodyForces(plant)
        self._water = HullWater(dyn)
        self._B = allocation_matrix(layout.positions_m, layout.directions, layout.moment_ratios_m)
        self._B_pinv = np.linalg.pinv(self._B)
        # [roll, pitch, yaw, surge, sway, heave]: the rows the seabed takes over once landed
        self._released = np.array(
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0] if gains.hold_attitude else [1.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        )
        self._released_v = self._released.astype(bool)  # world-frame rows, the hull near level
        self._press_B = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -float(gains.press_n)])
        self._u_max = np.asarray(layout.max_thrust_n, dtype=float)
        split = dyn.hull.split()
        total_kg = float(plant.CalcTotalMass(plant.CreateDefaultContext()))
        self._m_heave_kg = total_kg + float(split.residual_kg[2])
        self._gains = gains
        self._h = float(time_step_s)
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._nq = nq
        self._arm_v = dyn.arm_velocity_indices
        self._veh_v = dyn.vehicle_velocity_indices
        kp, ki = np.zeros(nv), np.zeros(nv)
        kp[self._arm_v], ki[self._arm_v] = gains.arm_kp_1_s, gains.arm_ki_1_s2
        kp[self._veh_v], ki[self._veh_v] = gains.vehicle_kp_1_s, gains.vehicle_ki_1_s2
        self._kp, self._ki = kp, ki
        self._effort = dyn.effort_limit_n_m
        # the actuation port orders the actuators as added: arm_joint1..7
        self._arm_bodies = []
        for body in dyn.arm_bodies:
            M = body.CalcSpatialInertiaInBodyFrame(self._ctx)
            self._arm_bodies.append((body, M.get_com(), ARM_BUOYANCY_RATIO * M.get_mass() * GRAVITY_M_S2))
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._ydot = self.DeclareVectorInputPort("ydot", 13)
        self._load = self.DeclareVectorInputPort("skid_load_n", 1)
        self._integral = self.DeclareDiscreteState(nv)
        self._landed = self.DeclareDiscreteState(1)
        # the hull's pose at its first load (R_WV row-major, p_WV), held once landed (hold_kp_1_s2)
        self._hold = self.DeclareDiscreteState(np.concatenate([np.eye(3).reshape(9), np.zeros(3)]))
        # the held rows: world angular x, y (with hold_attitude), z; linear x, y (never heave)
        self._hold_e = [0, 1, 2, 3, 4] if gains.hold_attitude else [2, 3, 4]
        self._hold_rows = self._veh_v[self._hold_e]
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._memo: tuple = (None, None)
        n_thr = self._B.shape[1]
        # the outputs do not read the skids' load (it depends on the thrust through the plant's contact)
        deps = {
            self.time_ticket(),
            self.input_port_ticket(self._state.get_index()),
            self.input_port_ticket(self._ydot.get_index()),
            self.all_state_ticket(),
        }

        def out(name, size, key):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o: o.SetFromVector(self.compute(c)[key]), prerequisites_of_calc=deps
            )

        out("arm_torque", 7, "tau_arm")
        out("thrust", n_thr, "thrust")
        out("saturated", 2, "saturated")
        out("hull_wrench_B", 6, "wrench_B")
        out("v_ref", nv, "v_ref")
        self.DeclareStateOutputPort("landed", self._landed)

    @property
    def allocation_matrix(self) -> np.ndarray:
        return self._B

    def compute(self, context: Context) -> dict:
        x = self._state.Eval(context)
        ydot = self._ydot.Eval(context)
        integral = context.get_discrete_state(self._integral).get_value()
        landed = float(context.get_discrete_state(self._landed).get_value()[0])
        X_hold = context.get_discrete_state(self._hold).get_value()
        key = (context.get_time(), x.tobytes(), ydot.tobytes(), integral.tobytes(), landed, X_hold.tobytes())
        if self._memo[0] == key:
            return self._memo[1]
        plant, ctx = self._plant, self._ctx
        q, v = x[: self._nq], x[self._nq :]
        R, p_WV, nu = hull_state(x, self._dyn)
        v_ref = np.zeros_like(v)
        v_ref[self._arm_v] = ydot[:7]
        v_ref[self._veh_v] = np.concatenate([R @ ydot[7:10], R @ ydot[10:13]])
        g = self._gains
        if g.landed_zero_twist:
            v_ref[self._veh_v] *= 1.0 - landed
        e = v_ref - v
        a = self._kp * e + self._ki * integral
        if g.hold_kp_1_s2 > 0.0 and landed > 0.0:
            e_W = np.concatenate(
                [rotation_log(X_hold[:9].reshape(3, 3) @ R.T), X_hold[9:] - p_WV]  # to the held pose, W
            )[self._hold_e]
            rows = self._hold_rows
            a[rows] += landed * (g.hold_kp_1_s2 * e_W - g.hold_kd_1_s * v[rows])
        plant.SetPositionsAndVelocities(ctx, x)
        forces = self._forces
        forces.SetZero()
        plant.CalcForceElementsContribution(ctx, forces)  # gravity
        w_ff = self._water.wrench_B(R, nu, np.zeros(3), np.zeros(3))
        world = plant.world_frame()
        self._dyn.vehicle_body.AddInForce(
            ctx, np.zeros(3), SpatialForce(R @ w_ff[:3], R @ w_ff[3:]), world, forces
        )
        for body, p_com, lift in self._arm_bodies:  # AddInForce takes the point and force in frame E = W
            R_WL = body.EvalPoseInWorld(ctx).rotation().matrix()
            body.AddInForce(
                ctx, R_WL @ p_com, SpatialForce(np.zeros(3), np.array([0.0, 0.0, lift])), world, forces
            )
        tau = plant.CalcInverseDynamics(ctx, a, forces)
        tau_v = tau[self._veh_v]
        wrench_B = np.concatenate([R.T @ tau_v[:3], R.T @ tau_v[3:]]) * (1.0 - landed * self._released)
        wrench_B = wrench_B + landed * self._press_B
        if g.heave_kd_1_s > 0.0:  # after the release: the seabed carries the weight, the thrusters damp
            wrench_B[5] -= landed * g.heave_kd_1_s * self._m_heave_kg * nu[5]
        thrust, thr_sat = allocate(self._B, wrench_B, self._u_max, self._B_pinv)
        tau_arm_asked = tau[self._arm_v]
        tau_arm = np.clip(tau_arm_asked, -self._effort, self._effort)
        arm_sat = bool(np.any(tau_arm != tau_arm_asked))
        out = {
            "tau_arm": tau_arm,
            "thrust": thrust,
            "saturated": np.array([float(thr_sat), float(arm_sat)]),
            "wrench_B": wrench_B,
            "v_ref": v_ref,
            "e": e,
            "q": q,
        }
        self._memo = (key, out)
        return out

    def _update(self, context: Context, state: DiscreteValues) -> None:
        out = self.compute(context)
        g = self._gains
        landed_before = float(context.get_discrete_state(self._landed).get_value()[0])
        target = 1.0 if float(self._load.Eval(context)[0]) > 0.0 else 0.0
        step = self._h / g.landed_ramp_s
        if target > landed_before:
            landed = min(landed_before + step, target)
        else:
            landed = max(landed_before - step, target)
        if landed_before == 0.0 and landed > 0.0:  # the first load: the attitude to hold
            R, p_WV, _ = hull_state(self._state.Eval(context), self._dyn)
            state.set_value(self._hold, np.concatenate([R.reshape(9), p_WV]))
        integral = context.get_discrete_state(self._integral).get_value().copy()
        grow = np.ones_like(integral, dtype=bool)
        if out["saturated"][0] > 0.5:
            grow[self._veh_v] = False
        if out["saturated"][1] > 0.5:
            grow[self._arm_v] = False
        integral[grow] += self._h * out["e"][grow]
        if landed > 0.0:
            integral[self._veh_v[self._released_v]] = 0.0
        np.clip(integral, -g.integral_limit, g.integral_limit, out=integral)
        state.set_value(self._integral, integral)
        state.set_value(self._landed, [landed])
