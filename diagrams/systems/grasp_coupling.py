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

from controllers.mission import MissionState
from controllers.se3 import rotation_log


@dataclass(frozen=True)
class GripParams:
    """One grip (or the fixture): a 6-DOF spring-damper between two frames, rest at the pose they had
    when it closed. The plant applies it explicitly (SAP treats external forces explicitly), so its
    stiffness is bounded by the bar's smallest inertia at the plant step: the defaults give the bar's
    stiffest modes ``w h`` of 0.3 (along the bar), 0.5 (about y, z) and 0.55 (about x, inertia
    3.3e-5 kg m^2 for 0.5 kg) at ``h`` = 1 ms."""

    stiffness_N_m: float = 2.0e4
    damping_N_s_m: float = 100.0
    stiffness_N_m_rad: float = 5.0
    damping_N_m_s_rad: float = 0.01


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class GraspCoupling(LeafSystem):
    """Inputs ``body_poses``, ``body_spatial_velocities`` (the plant's) and ``mission_state``.

    Until the mission memory holds ``grasp_key`` the bar is held by a fixture (a grip to the world at the
    bar's initial pose, plus its weight); from the first plant step after, each tool holds it by a grip
    whose rest pose is the tools' pose relative to the bar at that step (discrete state, latched once;
    the grips stay closed to the end of the run). Outputs ``spatial_forces`` (to the plant's applied
    spatial force input), ``grip_wrenches`` (12: each tool's wrench on the bar ``[torque; force]`` at the
    object origin, expressed in the object frame, left then right [N m; N]), ``F_internal`` (6: half their
    difference ``(h_left - h_right) / 2``, the part that squeezes or twists the bar and does not carry it:
    the left grip's internal wrench, the right's is its opposite) and ``grasped`` (1).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        bar: RigidBody,
        tool_frames: dict[str, Frame],
        X_WO0: RigidTransform,
        params: GripParams,
        grasp_key: str,
        time_step_s: float,
    ):
        super().__init__()
        self._bar = bar
        self._arms = tuple(tool_frames)
        self._tool_body = {arm: f.body() for arm, f in tool_frames.items()}
        self._X_LT = {arm: f.GetFixedPoseInBodyFrame().GetAsMatrix4() for arm, f in tool_frames.items()}
        self._X_WO0 = X_WO0.GetAsMatrix4()
        self._p = params
        self._key = grasp_key
        self._weight_N = -bar.default_mass() * plant.gravity_field().gravity_vector()
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self._mission = self.DeclareAbstractInputPort("mission_state", AbstractValue.Make(MissionState(None)))
        # [grasped, X_OG_left (16), X_OG_right (16)]: each grip's rest pose, the tool frame in the bar's.
        self._state = self.DeclareDiscreteState(np.zeros(1 + 16 * len(self._arms)))
        self.DeclarePeriodicDiscreteUpdateEvent(time_step_s, 0.0, self.Update)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self.CalcForces
        )
        self.DeclareVectorOutputPort("grip_wrenches", 6 * len(self._arms), self.CalcGripWrenches)
        self.DeclareVectorOutputPort("F_internal", 6, self.CalcInternal)
        self.DeclareVectorOutputPort("grasped", 1, lambda c, o: o.SetFromVector(self._x(c)[:1]))

    def _x(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._state).value()

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._x(context)
        if x[0] != 0.0 or self._key not in self._mission.Eval(context).memory:
            return
        X_WO = self._poses.Eval(context)[self._bar.index()].GetAsMatrix4()
        out = x.copy()
        out[0] = 1.0
        for i, arm in enumerate(self._arms):
            X_WT = self._X_WT(context, arm)
            out[1 + 16 * i : 17 + 16 * i] = (np.linalg.inv(X_WO) @ X_WT).reshape(-1)
        discrete_state.set_value(self._state, out)

    def _X_WT(self, context: Context, arm: str) -> np.ndarray:
        X_WL = self._poses.Eval(context)[self._tool_body[arm].index()].GetAsMatrix4()
        return X_WL @ self._X_LT[arm]

    def _grips(self, context: Context) -> list[tuple[str | None, np.ndarray, np.ndarray]]:
        """Per closed grip: (arm, or None for the fixture; the grip point ``p_WG``; the wrench on the bar
        at that point, world-expressed ``[torque; force]``) from the present plant state."""
        x = self._x(context)
        poses = self._poses.Eval(context)
        velocities = self._velocities.Eval(context)
        X_WO = poses[self._bar.index()].GetAsMatrix4()
        V_WO = velocities[self._bar.index()]
        w_WO, v_WO = V_WO.rotational(), V_WO.translational()
        p = self._p
        grips = []
        for i, arm in enumerate([None] if x[0] == 0.0 else self._arms):
            if arm is None:  # the fixture: anchored in the world at the bar's initial pose
                X_WA, X_OG = self._X_WO0, np.eye(4)
            else:  # the bar's grip frame G: where the tool frame was, in the bar, when the grip closed
                X_WA, X_OG = self._X_WT(context, arm), x[1 + 16 * i : 17 + 16 * i].reshape(4, 4)
            X_WG = X_WO @ X_OG
            p_WG = X_WG[:3, 3]
            v_WG = v_WO + _cross(w_WO, p_WG - X_WO[:3, 3])
            w_WA, v_WA = np.zeros(3), np.zeros(3)
            if arm is not None:
                body = self._tool_body[arm]
                V = velocities[body.index()]
                w_WA = V.rotational()
                v_WA = V.translational() + _cross(w_WA, p_WG - poses[body.index()].translation())
            # The rotation from the anchor A to G, world-expressed.
            theta_W = rotation_log(X_WG[:3, :3] @ X_WA[:3, :3].T)
            force = -p.stiffness_N_m * (p_WG - X_WA[:3, 3]) - p.damping_N_s_m * (v_WG - v_WA)
            torque = -p.stiffness_N_m_rad * theta_W - p.damping_N_m_s_rad * (w_WO - w_WA)
            if arm is None:
                force = force + self._weight_N
            grips.append((arm, p_WG, np.concatenate([torque, force])))
        return grips

    def CalcForces(self, context: Context, output) -> None:
        forces = []
        poses = self._poses.Eval(context)
        X_WO = poses[self._bar.index()]
        for arm, p_WG, wrench in self._grips(context):
            on_bar = ExternallyAppliedSpatialForce()
            on_bar.body_index = self._bar.index()
            on_bar.p_BoBq_B = X_WO.inverse().multiply(p_WG)
            on_bar.F_Bq_W = SpatialForce(wrench[:3], wrench[3:])
            forces.append(on_bar)
            if arm is not None:
                body = self._tool_body[arm]
                on_tool = ExternallyAppliedSpatialForce()
                on_tool.body_index = body.index()
                on_tool.p_BoBq_B = poses[body.index()].inverse().multiply(p_WG)
                on_tool.F_Bq_W = SpatialForce(-wrench[:3], -wrench[3:])
                forces.append(on_tool)
        output.set_value(forces)

    def grip_wrenches_O(self, context: Context) -> dict[str, np.ndarray]:
        """Each tool's wrench on the bar at the object origin, in the object frame [N m; N] (zeros
        before the grasp)."""
        X_WO = self._poses.Eval(context)[self._bar.index()].GetAsMatrix4()
        R_OW = X_WO[:3, :3].T
        out = {arm: np.zeros(6) for arm in self._arms}
        for arm, p_WG, wrench in self._grips(context):
            if arm is None:
                continue
            torque_O = wrench[:3] + _cross(p_WG - X_WO[:3, 3], wrench[3:])
            out[arm] = np.concatenate([R_OW @ torque_O, R_OW @ wrench[3:]])
        return out

    def CalcGripWrenches(self, context: Context, output: BasicVector) -> None:
        w = self.grip_wrenches_O(context)
        output.SetFromVector(np.concatenate([w[arm] for arm in self._arms]))

    def CalcInternal(self, context: Context, output: BasicVector) -> None:
        w = self.grip_wrenches_O(context)
        a, b = self._arms
        output.SetFromVector(0.5 * (w[a] - w[b]))
