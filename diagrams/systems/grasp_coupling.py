"""The bar's fixture and the two grips in the dynamic cell: stiff spring-dampers whose wrenches are
applied to the plant and read, and the bar's internal wrench from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import Frame, RigidBody
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from controllers.grasp_wrench import grip_wrench, internal_wrenches
from controllers.mission import MissionState


@dataclass(frozen=True)
class GripParams:
    """One grip (or the fixture): a 6-DOF spring-damper between two frames, rest at the pose they had
    when it closed. The plant applies it explicitly (SAP treats external forces explicitly), so its gains
    are bounded at the plant step ``h`` by the bar's stiffest modes (``w h < 2`` and ``c h / I < 2``).
    For the 0.5 kg, 0.10 m bar at ``h`` = 2.5 ms: along its axis between the grips
    ``sqrt(2 k / m) h`` = 0.71; about y and z (``I`` = 4.3e-4 kg m^2) by the two springs at ``+-L/2``
    ``sqrt(2 k (L/2)^2 / I) h`` = 1.2 and ``2 c (L/2)^2 h / I`` = 0.58; about its own axis (``I`` =
    3.3e-5 kg m^2) ``sqrt(2 k_r / I) h`` = 0.87 and ``2 c_r h / I`` = 0.30 (the 0.06 m bar of mission 3:
    1.2 and 0.54 about y, z). With ``c`` = 100 N s/m the damping term about y, z was 3.0 at 2.5 ms and
    the run diverged at the grasp; at 1 ms it was 1.2."""

    stiffness_N_m: float = 2.0e4
    damping_N_s_m: float = 20.0
    stiffness_N_m_rad: float = 2.0
    damping_N_m_s_rad: float = 0.002


_I4 = np.eye(4)
_Z3 = np.zeros(3)


class GraspCoupling(LeafSystem):
    """Inputs ``state`` (the plant's) and ``mission_state``.

    Until the mission memory holds ``grasp_key`` the bar is held by a fixture (a grip to the world at
    the bar's initial pose, plus its weight); from the next ``latch_period_s`` tick after, each tool
    holds it by a grip whose rest pose is the tool's pose relative to the bar at that tick (discrete
    state, latched once; the grips stay closed to the end of the run).

    Outputs ``spatial_forces`` (to the plant's applied spatial force input), ``grip_wrenches`` (12:
    each tool's wrench on the bar ``[torque; force]`` at its grip point, expressed in the object frame,
    left then right [N m; N]), ``F_internal`` (6: the left grip's internal wrench,
    :func:`controllers.grasp_wrench.internal_wrenches`, the part of the grip wrenches that squeezes or
    twists the bar and does not carry it; the right grip's balances it) and ``grasped`` (1).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        bar: RigidBody,
        tool_frames: dict[str, Frame],
        X_WO0: RigidTransform,
        params: GripParams,
        grasp_key: str,
        latch_period_s: float,
    ):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._bodies = {None: bar, **{arm: f.body() for arm, f in tool_frames.items()}}
        self._bar = bar
        self._arms = tuple(tool_frames)
        self._X_LT = {arm: f.GetFixedPoseInBodyFrame().GetAsMatrix4() for arm, f in tool_frames.items()}
        self._X_WO0 = X_WO0.GetAsMatrix4()
        self._gains = np.array(
            [params.stiffness_N_m, params.damping_N_s_m, params.stiffness_N_m_rad, params.damping_N_m_s_rad]
        )
        self._key = grasp_key
        self._weight_N = -bar.default_mass() * plant.gravity_field().gravity_vector()
        self._last: tuple[bytes, dict] | None = None
        # One applied force per (grip, body it acts on), refilled at each evaluation (the output copies).
        self._applied = {}
        for grip in self._bodies:
            for name in {None, grip}:
                f = self._applied[grip, name] = ExternallyAppliedSpatialForce()
                f.body_index = self._bodies[name].index()
        self._plant_state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._mission = self.DeclareAbstractInputPort("mission_state", AbstractValue.Make(MissionState(None)))
        # [grasped, X_OG_left (16), X_OG_right (16)]: each grip's rest pose, the tool frame in the bar's.
        self._state = self.DeclareDiscreteState(np.zeros(1 + 16 * len(self._arms)))
        # The grasp switch is decided at the TPIK's period: latch at that period, not every plant step.
        self.DeclarePeriodicDiscreteUpdateEvent(latch_period_s, 0.0, self.Update)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self.CalcForces
        )
        self.DeclareVectorOutputPort("grip_wrenches", 6 * len(self._arms), self.CalcGripWrenches)
        self.DeclareVectorOutputPort("F_internal", 6, self.CalcInternal)
        self.DeclareVectorOutputPort("grasped", 1, lambda c, o: o.SetFromVector(self._x(c)[:1]))

    def _x(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._state).value()

    def _motion(self, context: Context) -> dict:
        """Per body (None: the bar; arm: its tool body): ``X_WB`` (4 x 4), ``w_WB``, ``v_WB`` at the
        plant's present state (computed once per state)."""
        x = self._plant_state.Eval(context)
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        plant, ctx = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(ctx, x)
        out = {}
        for name, body in self._bodies.items():
            V = plant.EvalBodySpatialVelocityInWorld(ctx, body)
            out[name] = (
                plant.EvalBodyPoseInWorld(ctx, body).GetAsMatrix4(),
                V.rotational(),
                V.translational(),
            )
        self._last = (key, out)
        return out

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._x(context)
        if x[0] != 0.0 or self._key not in self._mission.Eval(context).memory:
            return
        motion = self._motion(context)
        X_OW = np.linalg.inv(motion[None][0])
        out = x.copy()
        out[0] = 1.0
        for i, arm in enumerate(self._arms):
            out[1 + 16 * i : 17 + 16 * i] = (X_OW @ motion[arm][0] @ self._X_LT[arm]).reshape(-1)
        discrete_state.set_value(self._state, out)

    def _grips(self, context: Context) -> list[tuple[str | None, np.ndarray, np.ndarray]]:
        """Per closed grip: (arm, or None for the fixture; the grip point ``p_WG``; the wrench on the bar
        at that point, world-expressed ``[torque; force]``) from the present plant state."""
        x = self._x(context)
        motion = self._motion(context)
        X_WO, w_WO, v_WO = motion[None]
        if x[0] == 0.0:  # the fixture: a grip anchored in the world at the bar's initial pose
            p_WG, wrench = grip_wrench(X_WO, w_WO, v_WO, _I4, self._X_WO0, _Z3, _Z3, _I4, self._gains)
            wrench[3:] += self._weight_N
            return [(None, p_WG, wrench)]
        grips = []
        for i, arm in enumerate(self._arms):
            # The bar's grip frame G: where the tool frame was, in the bar, when the grip closed.
            X_OG = x[1 + 16 * i : 17 + 16 * i].reshape(4, 4)
            X_WL, w_WL, v_WL = motion[arm]
            p_WG, wrench = grip_wrench(X_WO, w_WO, v_WO, X_OG, X_WL, w_WL, v_WL, self._X_LT[arm], self._gains)
            grips.append((arm, p_WG, wrench))
        return grips

    def CalcForces(self, context: Context, output) -> None:
        forces = []
        motion = self._motion(context)
        for arm, p_WG, wrench in self._grips(context):
            for name, sign in ((None, 1.0), (arm, -1.0)) if arm is not None else ((None, 1.0),):
                X_WB = motion[name][0]
                f = self._applied[arm, name]
                f.p_BoBq_B = X_WB[:3, :3].T @ (p_WG - X_WB[:3, 3])
                f.F_Bq_W = SpatialForce(sign * wrench[:3], sign * wrench[3:])
                forces.append(f)
        output.set_value(forces)

    def grip_wrenches_O(self, context: Context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per tool: its grip point in the object frame ``p_OG`` [m] and its wrench on the bar at that
        point, in the object frame [N m; N] (zeros before the grasp)."""
        X_WO = self._motion(context)[None][0]
        R_OW = X_WO[:3, :3].T
        out = {arm: (np.zeros(3), np.zeros(6)) for arm in self._arms}
        for arm, p_WG, wrench in self._grips(context):
            if arm is not None:
                p_OG = R_OW @ (p_WG - X_WO[:3, 3])
                out[arm] = (p_OG, np.concatenate([R_OW @ wrench[:3], R_OW @ wrench[3:]]))
        return out

    def CalcGripWrenches(self, context: Context, output: BasicVector) -> None:
        w = self.grip_wrenches_O(context)
        output.SetFromVector(np.concatenate([w[arm][1] for arm in self._arms]))

    def CalcInternal(self, context: Context, output: BasicVector) -> None:
        w = self.grip_wrenches_O(context)
        if not self._x(context)[0]:
            output.SetFromVector(np.zeros(6))
            return
        internal = internal_wrenches([w[arm][0] for arm in self._arms], [w[arm][1] for arm in self._arms])
        output.SetFromVector(internal[0])
