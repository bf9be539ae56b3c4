"""The UVMS of mission 1 on Drake: scene constants and the model-only plant (vehicle, arm, seabed, nodule).

Frames (monogram notation): W world (z up), V vehicle (x forward, y left, z up), B arm base,
E = T the tool (end-effector) frame. ``eta = [x, y, z, roll, pitch, yaw]`` [m, rad] with
``R_WV = Rz(yaw) Ry(pitch) Rx(roll)``.

Plant coordinates (checked on drake 1.51.1, see ``tests/test_uvms_model.py``): Drake gives the free
``vehicle`` body a ``QuaternionFloatingJoint`` whose positions are ``[qw qx qy qz x y z]`` (quaternion
of R_WV, then p_WV) and whose velocities are ``[w_WV; v_WV]`` (angular first, both expressed in
W; v_WV is the velocity of the vehicle origin). Plant q is ``[vehicle(7); arm(7)]`` and plant v is
``[vehicle(6); arm(7)]``, but use the index arrays of ``Uvms`` rather than these offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex, RigidBody

from diagrams.plants.iauv_visual import with_iauv_visual
from diagrams.plants.seabed_visual import nodule_gltf, seabed_gltf
from diagrams.plants.terrain import NODULE_RADIUS_M, Terrain


def _frozen(values) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


MODEL_DIR = Path(__file__).resolve().parent / "models" / "uvms"
"""Directory of the mission-1 model files (installed as package data)."""
UVMS_SDF = MODEL_DIR / "uvms.sdf"
"""Model ``uvms``: the vehicle and the arm."""
SEABED_SDF = MODEL_DIR / "seabed.sdf"
"""Model ``seabed`` (static): the seabed mesh of the default ``Terrain`` and the nodule, as plain SDFormat
for other viewers (``make_uvms`` builds the same model with the textured seabed and the rock)."""
SEABED_OBJ = MODEL_DIR / "seabed.obj"
"""The default ``Terrain`` tessellated by ``Terrain.write_obj`` (generated: ``write_seabed_model``)."""
SEABED_X_RANGE_M = (4.0, 16.0)
SEABED_Y_RANGE_M = (32.0, 44.0)
SEABED_RESOLUTION_M = 0.25

ROBUST_ARM_JOINT_NAMES = tuple(f"arm_joint{i}" for i in range(1, 8))
ROBUST_ARM_Q_MIN_RAD = _frozen([-2.9, -1.6, -2.9, -2.95, -2.9, -1.65, -2.8])
"""Lower joint limits of the ROBUST arm [rad] (robust-arm.md)."""
ROBUST_ARM_Q_MAX_RAD = _frozen([2.9, 1.65, 2.9, 0.01, 2.9, 1.25, 2.8])
"""Upper joint limits of the ROBUST arm [rad] (robust-arm.md)."""
ROBUST_ARM_Q0_RAD = _frozen([-0.0031, 0.0, 0.0128, -1.2460, 0.0137, 0.0853 - math.pi / 2, 0.0137])
"""The lab's initial arm configuration [rad]."""
ROBUST_ARM_QDOT_MAX_RAD_S = _frozen([1.0] * 7)
"""Joint speed limits [rad/s]: the lab gives none; the project's choice, 1.0 rad/s each (also in the SDF)."""
VEHICLE_V_MAX_M_S = 1.0
"""Vehicle linear speed limit [m/s] (project's choice; the lab gives none)."""
VEHICLE_W_MAX_RAD_S = 0.5
"""Vehicle angular speed limit [rad/s] (project's choice; the lab gives none)."""

R_VB = _frozen([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
"""Rotation of the arm base B in the vehicle frame V: Rz(pi) (base x points backwards)."""
p_VB = _frozen([0.85, 0.0, -0.42])
"""Arm base origin in V [m]: 0.85 m forward of and 0.42 m below the vehicle origin."""
X_VB = RigidTransform(RotationMatrix(np.array(R_VB)), np.array(p_VB))
"""Pose of the arm base B in the vehicle frame V (do not mutate; ``R_VB``/``p_VB`` are read-only copies)."""
HULL_BOTTOM_P_V = _frozen([0.0, 0.0, -0.42])
"""Altitude sensor origin at the bottom of the 2.0 x 1.2 x 0.84 m hull, in V [m]; it looks along -z_V."""
HULL_SIZE_M = _frozen([2.0, 1.2, 0.84])
"""Hull box size [m] (its visual, its seabed contact, the range beams' face), centred at ``HULL_CENTRE_V``."""
HULL_CENTRE_V = _frozen([-0.3, 0.0, 0.0])
"""Centre of the hull box in V [m]: its bow at x_V = 0.7 m, so the arm (base at x_V = 0.85 m, the lab's
mounting) stands in front of the hull, none of its links inside it at q0 (``tests/test_uvms_model.py``)."""

NODULE_P_W = _frozen([12.2025, 37.3748, -39.8860])
"""Nodule centre in W [m] (the tool goal); the nodule is a sphere of ``NODULE_RADIUS_M`` on the seabed."""
TOOL_GOAL_R_W = _frozen([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Tool goal orientation in W: Rz(pi/2) Ry(pi) (tool z axis straight down)."""
ETA0 = _frozen([8.5, 38.5, -36.0, 0.0, -0.06, 0.5])
"""Mission 1 start pose of the vehicle, ``[x, y, z] [m]`` and ``[roll, pitch, yaw] [rad]``."""
ETA_NAV_GOAL = _frozen([10.5, 37.5, -38.0, 0.0, -0.06, 0.5])
"""Mission 1 safe-navigation waypoint, same layout as ``ETA0``."""


def rpy_to_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (3 x 3 numpy), angles [rad]."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def X_WV_from_eta(eta) -> RigidTransform:
    """Pose of the vehicle in W from ``eta = [x, y, z, roll, pitch, yaw]`` [m, rad]."""
    eta = np.asarray(eta, dtype=float).reshape(6)
    return RigidTransform(RotationMatrix(rpy_to_rotation(*eta[3:])), eta[:3])


def nodule_resting_on(terrain: Terrain, p_xy_W=NODULE_P_W[:2]) -> np.ndarray:
    """Centre [m] of the nodule sphere resting on ``terrain`` at horizontal position ``p_xy_W``."""
    x, y = (float(c) for c in p_xy_W)
    return np.array([x, y, terrain.height_m(x, y) + NODULE_RADIUS_M])


# ----- the seabed model (generated text, so the committed file can be checked) -----------------
_SEABED_COLOUR = "0.55 0.50 0.38 1.0"
_NODULE_COLOUR = "0.10 0.08 0.07 1.0"


def seabed_sdf_text(nodule_p_W, mesh_uri: str | None = "seabed.obj", nodule_uri: str | None = None) -> str:
    """SDFormat of the static model ``seabed``: links ``seabed`` (mesh ``mesh_uri`` if any), ``nodule``
    (a sphere of ``NODULE_RADIUS_M``, or the mesh ``nodule_uri``). A glTF mesh brings its own material."""
    x, y, z = (float(c) for c in nodule_p_W)

    def material(uri, colour):
        return (
            ""
            if uri.endswith(".gltf")
            else f"""
        <material><diffuse>{colour}</diffuse></material>"""
        )

    mesh_visual = (
        f"""
      <visual name="seabed_visual">
        <geometry><mesh><uri>{mesh_uri}</uri></mesh></geometry>{material(mesh_uri, _SEABED_COLOUR)}
      </visual>"""
        if mesh_uri is not None
        else ""
    )
    nodule_geometry = (
        f"<sphere><radius>{NODULE_RADIUS_M}</radius></sphere>"
        if nodule_uri is None
        else f"<mesh><uri>{nodule_uri}</uri></mesh>"
    )
    nodule_material = material(nodule_uri or "", _NODULE_COLOUR)
    return f"""<?xml version="1.0"?>
<!-- tpik-lab, mission 1: seabed and nodule, welded to the world (static model).
     Generated by diagrams.plants.uvms.write_seabed_model from
     diagrams.plants.terrain.Terrain(); do not edit. -->
<sdf version="1.9">
  <model name="seabed">
    <static>true</static>
    <link name="seabed">{mesh_visual}
    </link>
    <link name="nodule">
      <pose>{x:.6f} {y:.6f} {z:.6f} 0 0 0</pose>
      <visual name="nodule_visual">
        <geometry>{nodule_geometry}</geometry>{nodule_material}
      </visual>
    </link>
  </model>
</sdf>
"""


def write_seabed_model(directory=MODEL_DIR, terrain: Terrain | None = None) -> tuple[Path, Path]:
    """Regenerate ``seabed.obj``, ``seabed.sdf`` of ``terrain`` (default ``Terrain()``) in ``directory``."""
    terrain = Terrain() if terrain is None else terrain
    directory = Path(directory)
    obj = terrain.write_obj(directory / "seabed.obj", SEABED_X_RANGE_M, SEABED_Y_RANGE_M, SEABED_RESOLUTION_M)
    sdf = directory / "seabed.sdf"
    sdf.write_text(seabed_sdf_text(nodule_resting_on(terrain), "seabed.obj"))
    return obj, sdf


# ----- the plant ---------------------------------------------------------------------------------
@dataclass(eq=False)
class Uvms:
    """A finalized model-only ``MultibodyPlant`` of the UVMS and the scene, with its index maps.

    ``arm_position_indices`` / ``arm_velocity_indices``: plant q / v entries of ``arm_joint1..7``.
    ``vehicle_position_indices``: the floating joint's ``[qw qx qy qz x y z]`` in plant q;
    ``vehicle_velocity_indices``: its ``[w_WV; v_WV]`` (world-expressed) in plant v.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph | None
    model_instance: ModelInstanceIndex
    vehicle_body: RigidBody
    arm_base_frame: Frame
    tool_frame: Frame
    nodule_body: RigidBody
    terrain: Terrain
    nodule_p_W: np.ndarray
    arm_position_indices: np.ndarray
    arm_velocity_indices: np.ndarray
    vehicle_position_indices: np.ndarray
    vehicle_velocity_indices: np.ndarray
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    qdot_max_rad_s: np.ndarray
    hull_bottom_p_V: np.ndarray

    @property
    def num_positions(self) -> int:
        return self.plant.num_positions()

    @property
    def num_velocities(self) -> int:
        return self.plant.num_velocities()

    def positions(self, eta, q_arm) -> np.ndarray:
        """Plant q from the vehicle pose ``eta`` [m, rad] and the arm joints ``q_arm`` (7) [rad]."""
        eta = np.asarray(eta, dtype=float).reshape(6)
        q = np.zeros(self.plant.num_positions())
        quat = RollPitchYaw(eta[3:]).ToQuaternion()
        q[self.vehicle_position_indices] = np.concatenate([quat.wxyz(), eta[:3]])
        q[self.arm_position_indices] = np.asarray(q_arm, dtype=float).reshape(7)
        return q

    def eta_from_positions(self, plant_q) -> np.ndarray:
        """``eta = [x, y, z, roll, pitch, yaw]`` of plant q (quaternion normalised first; |pitch| <= pi/2)."""
        qv = np.asarray(plant_q, dtype=float)[self.vehicle_position_indices]
        wxyz = qv[:4] / np.linalg.norm(qv[:4])
        rpy = RollPitchYaw(RotationMatrix(Quaternion(wxyz))).vector()
        return np.concatenate([qv[4:], rpy])

    def arm_positions(self, plant_q) -> np.ndarray:
        """The 7 arm joint angles [rad] of plant q."""
        return np.asarray(plant_q, dtype=float)[self.arm_position_indices].copy()

    def velocities(self, qdot_arm, w_WV, v_WV) -> np.ndarray:
        """Plant v of arm rates [rad/s] and the vehicle twist (world) ``w_WV`` [rad/s], ``v_WV`` [m/s]."""
        v = np.zeros(self.plant.num_velocities())
        v[self.vehicle_velocity_indices] = np.concatenate([np.reshape(w_WV, 3), np.reshape(v_WV, 3)])
        v[self.arm_velocity_indices] = np.reshape(qdot_arm, 7)
        return v


def make_uvms(scene_graph: SceneGraph | None = None, terrain: Terrain | None = None) -> Uvms:
    """Build the finalized model-only plant (``time_step=0``) of the UVMS, the seabed and the nodule.

    The plant is not added to any builder: with ``scene_graph`` it is registered as a geometry
    source (drive its poses through ``MultibodyPositionToGeometryPose``) and shows the seabed of
    ``terrain`` (default ``Terrain()``) textured and the nodule as a rock (``seabed_visual``, glTF
    files in the mesh cache); the nodule rests on the terrain at ``NODULE_P_W``'s horizontal position.
    """
    terrain = Terrain() if terrain is None else terrain
    plant = MultibodyPlant(time_step=0.0)
    if scene_graph is not None:
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    parser.package_map().Remove("drake_models")
    vehicle_sdf = with_iauv_visual(UVMS_SDF.read_text(), HULL_SIZE_M, HULL_BOTTOM_P_V[2])
    (instance,) = parser.AddModelsFromString(vehicle_sdf, "sdf")
    nodule_p_W = nodule_resting_on(terrain)
    if scene_graph is not None:  # what the eye sees: the textured seabed and the nodule as a rock
        seabed = seabed_gltf(terrain, SEABED_X_RANGE_M, SEABED_Y_RANGE_M, SEABED_RESOLUTION_M).as_uri()
        nodule = nodule_gltf(NODULE_RADIUS_M).as_uri()
        parser.AddModelsFromString(seabed_sdf_text(nodule_p_W, seabed, nodule), "sdf")
    else:
        parser.AddModelsFromString(seabed_sdf_text(nodule_p_W, mesh_uri=None), "sdf")
    plant.Finalize()

    vehicle = plant.GetBodyByName("vehicle", instance)
    joints = [plant.GetJointByName(name, instance) for name in ROBUST_ARM_JOINT_NAMES]
    arm_q = np.array([j.position_start() for j in joints], dtype=int)
    arm_v = np.array([j.velocity_start() for j in joints], dtype=int)
    floating = plant.GetJointByName("vehicle", instance) if plant.HasJointNamed("vehicle", instance) else None
    if (
        not vehicle.is_floating_base_body()
        or floating is None
        or floating.type_name() != "quaternion_floating"
    ):
        raise RuntimeError("expected Drake to give the vehicle a quaternion floating joint named 'vehicle'")
    q0, v0 = vehicle.floating_positions_start(), vehicle.floating_velocities_start_in_v()
    q_lo, q_hi = plant.GetPositionLowerLimits()[arm_q], plant.GetPositionUpperLimits()[arm_q]
    return Uvms(
        plant=plant,
        scene_graph=scene_graph,
        model_instance=instance,
        vehicle_body=vehicle,
        arm_base_frame=plant.GetFrameByName("arm_base", instance),
        tool_frame=plant.GetFrameByName("tool", instance),
        nodule_body=plant.GetBodyByName("nodule"),
        terrain=terrain,
        nodule_p_W=nodule_p_W,
        arm_position_indices=arm_q,
        arm_velocity_indices=arm_v,
        vehicle_position_indices=np.arange(q0, q0 + 7),
        vehicle_velocity_indices=np.arange(v0, v0 + 6),
        q_min_rad=q_lo,
        q_max_rad=q_hi,
        qdot_max_rad_s=plant.GetVelocityUpperLimits()[arm_v],
        hull_bottom_p_V=np.array(HULL_BOTTOM_P_V),
    )


if __name__ == "__main__":  # regenerate the committed seabed files
    for path in write_seabed_model():
        print(f"wrote {path}")
