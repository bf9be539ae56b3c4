"""The dynamic cell of missions 2 and 3: a discrete (SAP) plant of both Pandas and the bar, with gravity,
one actuator per joint at the datasheet's effort limits, and the control-only model of one arm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, Frame, ModelInstanceIndex, RigidBody, SpatialInertia

from diagrams.plants.panda_cell import (
    ARM_MODEL_NAMES,
    ARMS,
    LEFT_BASE_POSE,
    OBJECT_SECTION_M,
    PANDA_NUM_JOINTS,
    RIGHT_BASE_POSE,
    X_EE_TOOL,
    make_parser,
    panda_urdf_text,
)

PANDA_EFFORT_LIMIT_N_M = np.array([87.0] * 4 + [12.0] * 3)
"""Joint torque limits of the Panda datasheet [N m], joints 1..7 (example-robot-data's URDF agrees)."""
PANDA_JOINT_DAMPING_N_M_S_RAD = 0.003
"""Viscous damping of every joint as example-robot-data's URDF declares it (``<dynamics damping>``)
[N m s/rad]; the URDF declares no Coulomb friction (``friction="0.0"``) and the datasheet gives neither:
the model's value is kept, so the joint controller, not the joints, dissipates."""


@dataclass
class DynamicCell:
    """The discrete plant of the cell and the handles the dynamic loop needs.

    ``plant``: both arms (7 actuated revolute joints each, bases welded as in the kinematic cell),
    the bar a free body (``object``) whose frame is the object frame O; no geometry (no contact).
    ``control_plant``: one arm alone, base at the world origin, continuous: the model the joint
    controllers invert (it does not know the bar).
    """

    plant: MultibodyPlant
    control_plant: MultibodyPlant
    arms: dict[str, ModelInstanceIndex]
    tool_frames: dict[str, Frame]
    bar: RigidBody
    time_step_s: float

    def arm_position_indices(self, arm: str) -> np.ndarray:
        """Indices into the plant's q of ``arm``'s joints 1..7."""
        return np.array([j.position_start() for j in self._joints(arm)], dtype=int)

    def arm_velocity_indices(self, arm: str) -> np.ndarray:
        """Indices into the plant's v of ``arm``'s joints 1..7."""
        return np.array([j.velocity_start() for j in self._joints(arm)], dtype=int)

    def bar_position_indices(self) -> np.ndarray:
        """Indices into q of the bar's floating joint ``[qw qx qy qz x y z]``."""
        start = self.bar.floating_positions_start()
        return np.arange(start, start + 7)

    def _joints(self, arm: str):
        return [
            self.plant.GetJointByName(f"panda_joint{i}", self.arms[arm])
            for i in range(1, PANDA_NUM_JOINTS + 1)
        ]


def _add_actuated_arm(plant: MultibodyPlant, instance_name: str, X_W_base: RigidTransform):
    (instance,) = make_parser(plant).AddModelsFromString(panda_urdf_text(instance_name), "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", instance), X_W_base)
    for i in range(1, PANDA_NUM_JOINTS + 1):
        joint = plant.GetJointByName(f"panda_joint{i}", instance)
        # example-robot-data's URDF has no <transmission>: Drake's parser adds no actuator.
        plant.AddJointActuator(f"panda_motor{i}", joint, PANDA_EFFORT_LIMIT_N_M[i - 1])
    return instance


def bar_inertia(mass_kg: float, length_m: float) -> SpatialInertia:
    """A uniform box ``length_m`` x 0.02 x 0.02 m of ``mass_kg`` about its centre, the bar frame's origin."""
    return SpatialInertia.SolidBoxWithMass(mass_kg, length_m, OBJECT_SECTION_M, OBJECT_SECTION_M)


def make_control_plant() -> MultibodyPlant:
    """One actuated Panda, base at the world origin, continuous: the joint controllers' model.

    Gravity is along world -z in both cells and the right base is turned about z only, so one model
    serves both arms."""
    plant = MultibodyPlant(time_step=0.0)
    _add_actuated_arm(plant, "panda_control", RigidTransform())
    plant.Finalize()
    return plant


def make_dynamic_cell(
    time_step_s: float, object_length_m: float, object_mass_kg: float, X_WO: RigidTransform
) -> DynamicCell:
    """Build and finalize the cell's discrete plant (SAP, gravity on) with the bar at ``X_WO``."""
    if not time_step_s > 0.0:
        raise ValueError(f"time_step_s must be > 0, got {time_step_s}")
    if not object_mass_kg > 0.0:
        raise ValueError(f"object_mass_kg must be > 0, got {object_mass_kg}")
    plant = MultibodyPlant(time_step=time_step_s)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    # Live output ports: what the plant outputs at time t is its state at t. Drake's default (sampled)
    # ports report what the last step computed, and the supervisor and the TPIK, evaluated at one
    # instant, read positions one plant step apart.
    plant.SetUseSampledOutputPorts(False)
    arms, tools = {}, {}
    for arm, X_W_base in (("left", LEFT_BASE_POSE), ("right", RIGHT_BASE_POSE)):
        arms[arm] = _add_actuated_arm(plant, ARM_MODEL_NAMES[arm], X_W_base)
        ee = plant.GetFrameByName("panda_link7", arms[arm])
        tools[arm] = plant.AddFrame(FixedOffsetFrame("tool", ee, X_EE_TOOL, arms[arm]))
    instance = plant.AddModelInstance("object")
    bar = plant.AddRigidBody("object", instance, bar_inertia(object_mass_kg, object_length_m))
    plant.SetDefaultFloatingBaseBodyPose(bar, X_WO)
    plant.Finalize()
    return DynamicCell(plant, make_control_plant(), arms, tools, bar, float(time_step_s))


__all__ = ["ARMS", "DynamicCell", "PANDA_EFFORT_LIMIT_N_M", "make_dynamic_cell", "make_control_plant"]
