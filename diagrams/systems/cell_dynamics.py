"""The dynamic cell as one subsystem of a mission: the TPIK's command in, the measured positions out (the
kinematic integrator's ports), with the plant, the joint controllers and the grips inside."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain, Multiplexer

from diagrams.plants.panda_cell import ARMS, PandaCell
from diagrams.plants.panda_dynamics import DynamicCell, make_dynamic_cell
from diagrams.systems.grasp_coupling import GraspCoupling, GripParams
from diagrams.systems.joint_controller import JointGains, JointReference, add_joint_controller


class MeasuredCell(LeafSystem):
    """Input ``state`` (the dynamic plant's); outputs ``q`` (the positions in the *kinematic* cell's
    layout: both arms measured, the object at the bar's measured pose), ``q_arms`` and ``v_arms``
    (both arms' joints, left then right [rad], [rad/s]) and ``X_WB`` (the bar's pose, 16, row-major)."""

    def __init__(self, dynamic: DynamicCell, kinematic: PandaCell):
        super().__init__()
        plant = dynamic.plant
        nq = plant.num_positions()
        self._dq = np.concatenate([dynamic.arm_position_indices(arm) for arm in ARMS])
        self._dv = nq + np.concatenate([dynamic.arm_velocity_indices(arm) for arm in ARMS])
        self._db = dynamic.bar_position_indices()
        self._kq = np.concatenate([kinematic.arm_position_indices(arm) for arm in ARMS])
        self._kb = kinematic.object_position_indices()
        self._nk = kinematic.plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self.DeclareVectorOutputPort("q", self._nk, self.CalcQ)
        self.DeclareVectorOutputPort(
            "q_arms", self._dq.size, lambda c, o: o.SetFromVector(self._x(c)[self._dq])
        )
        self.DeclareVectorOutputPort(
            "v_arms", self._dv.size, lambda c, o: o.SetFromVector(self._x(c)[self._dv])
        )
        self.DeclareVectorOutputPort("X_WB", 16, self.CalcBarPose)

    def _x(self, context: Context) -> np.ndarray:
        return self._state.Eval(context)

    def CalcQ(self, context: Context, output: BasicVector) -> None:
        x = self._x(context)
        q = np.empty(self._nk)
        q[self._kq] = x[self._dq]
        q[self._kb] = x[self._db]
        output.SetFromVector(q)

    def CalcBarPose(self, context: Context, output: BasicVector) -> None:
        b = self._x(context)[self._db]
        X = RigidTransform(Quaternion(b[:4] / np.linalg.norm(b[:4])), b[4:])
        output.SetFromVector(X.GetAsMatrix4().reshape(-1))


def make_cell_dynamics(
    kinematic: PandaCell,
    q0: np.ndarray,
    X_WO: np.ndarray,
    object_length_m: float,
    object_mass_kg: float,
    time_step_s: float,
    control_period_s: float,
    gains: JointGains,
    grip: GripParams,
    grasp_key: str,
) -> Diagram:
    """The dynamic cell started at the kinematic cell's positions ``q0`` (arms at rest), the bar at
    ``X_WO`` in its fixture. Inputs ``ydot`` (both arms' joint command, left then right [rad/s]) and
    ``mission_state``; outputs ``q`` (kinematic layout, measured), ``q_arms``, ``v_arms``, ``q_ref``,
    ``qdot_ref``, ``tau`` (both arms' applied joint torques [N m]), ``F_internal``, ``grip_wrenches``,
    ``grasped`` and ``X_WB`` (the bar's measured pose)."""
    dynamic = make_dynamic_cell(time_step_s, object_length_m, object_mass_kg, RigidTransform(X_WO))
    q0_arms = np.concatenate([q0[kinematic.arm_position_indices(arm)] for arm in ARMS])
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", dynamic.plant)
    for i, arm in enumerate(ARMS):
        plant.SetDefaultPositions(dynamic.arms[arm], q0_arms[7 * i : 7 * i + 7])
    reference = builder.AddNamedSystem(
        "joint_reference", JointReference(q0_arms, ARMS, time_step_s, control_period_s)
    )
    tau = builder.AddNamedSystem("tau", Multiplexer([7] * len(ARMS)))
    for i, arm in enumerate(ARMS):
        selector = builder.AddNamedSystem(
            f"desired_state_{arm}", MatrixGain(reference.desired_state_selector(arm))
        )
        builder.Connect(reference.GetOutputPort("reference"), selector.get_input_port())
        add_joint_controller(
            builder,
            f"joint_controller_{arm}",
            dynamic.control_plant,
            gains,
            selector.get_output_port(),
            plant.get_state_output_port(dynamic.arms[arm]),
            plant.get_actuation_input_port(dynamic.arms[arm]),
        )
        builder.Connect(plant.get_net_actuation_output_port(dynamic.arms[arm]), tau.get_input_port(i))
    coupling = builder.AddNamedSystem(
        "grips",
        GraspCoupling(
            dynamic.plant,
            dynamic.bar,
            dynamic.tool_frames,
            RigidTransform(X_WO),
            grip,
            grasp_key,
            control_period_s,
        ),
    )
    builder.Connect(plant.get_state_output_port(), coupling.GetInputPort("state"))
    builder.Connect(coupling.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    measured = builder.AddNamedSystem("measured", MeasuredCell(dynamic, kinematic))
    builder.Connect(plant.get_state_output_port(), measured.GetInputPort("state"))

    builder.ExportInput(reference.GetInputPort("ydot"), "ydot")
    builder.ExportInput(coupling.GetInputPort("mission_state"), "mission_state")
    for port in ("q", "q_arms", "v_arms", "X_WB"):
        builder.ExportOutput(measured.GetOutputPort(port), port)
    builder.ExportOutput(reference.GetOutputPort("q_ref"), "q_ref")
    builder.ExportOutput(reference.GetOutputPort("qdot_ref"), "qdot_ref")
    builder.ExportOutput(tau.get_output_port(0), "tau")
    for port in ("F_internal", "grip_wrenches", "grasped"):
        builder.ExportOutput(coupling.GetOutputPort(port), port)
    diagram = builder.Build()
    diagram.set_name("cell_dynamics")
    # The inverse dynamics holds a non-owning reference to the control plant: keep it alive.
    diagram.dynamic_cell = dynamic
    return diagram
