"""The two-Panda cell of missions 2 and 3: datasheet constants, the URDF load and the model-only plant."""

from __future__ import annotations

import functools
import os
import re
import site
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, Frame, ModelInstanceIndex, RigidBody, SpatialInertia

from diagrams.plants.meshes import converted_meshes

# --- Franka Emika Panda datasheet --------------------------------------------------------------------

PANDA_Q_MIN_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
"""Joint position lower limits (rad), joints 1..7."""
PANDA_Q_MAX_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
"""Joint position upper limits (rad), joints 1..7."""
PANDA_QDOT_MAX_RAD_S = np.array([2.175] * 4 + [2.61] * 3)
"""Joint speed limits (rad/s), symmetric, joints 1..7."""
PANDA_Q0_RAD = np.array([0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872])
"""The lab's initial configuration of both arms (rad)."""

PANDA_NUM_JOINTS = 7
ARMS = ("left", "right")
"""Arm keys, in the order of the bimanual control vector ``[qdot_L; qdot_R]``."""
ARM_MODEL_NAMES = {"left": "panda_left", "right": "panda_right"}

LEFT_BASE_POSE = RigidTransform()
"""X_W_left_base: the left ``panda_link0`` is the world frame."""
RIGHT_BASE_POSE = RigidTransform(RotationMatrix.MakeZRotation(np.pi), [1.06, -0.01, 0.0])
"""X_W_right_base: rotated pi about world z, at [1.06, -0.01, 0] m."""
X_EE_TOOL = RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(-44.9949)), [0.0, 0.0, 0.2104])
"""X_link7_tool: 0.2104 m along ``panda_link7`` z (the hand's TCP), rotated -44.9949 deg about z."""

TABLE_SIZE_M = np.array([1.6, 1.2, 0.04])
"""Table box (visual only); its top face is the plane z = 0."""
TABLE_CENTER_M = np.array([0.53, 0.0, -TABLE_SIZE_M[2] / 2])
"""Table box centre in world, under both bases (x from -0.27 to 1.33 m)."""
OBJECT_SECTION_M = 0.02
"""Side of the carried bar's square cross-section (m)."""
OBJECT_MASS_KG = 0.2
OBJECT_DEFAULT_POSE = RigidTransform([0.5, 0.0, 0.59])
FINGER_OPENING_M = 0.02
"""Each finger's (fixed) distance from the hand's centre plane: a 0.04 m gap around the 0.02 m bar."""

FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
EXAMPLE_ROBOT_DATA_PACKAGE = "example-robot-data"
_PANDA_URDF_RELPATH = Path("robots/panda_description/urdf/panda.urdf")


# --- Locating and cleaning the URDF -------------------------------------------------------------------


def _site_dirs() -> list[Path]:
    dirs: list[str] = []
    for key in ("purelib", "platlib"):
        dirs.append(sysconfig.get_paths()[key])
    try:
        dirs.extend(site.getsitepackages())
    except AttributeError:  # some virtualenv flavours lack it
        pass
    dirs.append(site.getusersitepackages())
    out: list[Path] = []
    for d in dirs:
        p = Path(d)
        if p not in out:
            out.append(p)
    return out


@functools.cache
def example_robot_data_share_dir() -> Path:
    """The ``share/example-robot-data`` directory that example-robot-data (cmeel) installs.

    Searched under ``cmeel.prefix`` in every site-packages directory of this interpreter; the
    environment variable ``EXAMPLE_ROBOT_DATA_DIR`` overrides the search.
    """
    candidates: list[Path] = []
    override = os.environ.get("EXAMPLE_ROBOT_DATA_DIR")
    if override:
        candidates.append(Path(override))
    candidates.extend(d / "cmeel.prefix" / "share" / "example-robot-data" for d in _site_dirs())
    for c in candidates:
        if (c / _PANDA_URDF_RELPATH).is_file():
            return c
    tried = "\n  ".join(str(c) for c in candidates)
    raise FileNotFoundError(
        "example-robot-data's panda.urdf was not found (pip install 'example-robot-data>=6,<7');"
        f" looked for {_PANDA_URDF_RELPATH} under:\n  {tried}"
    )


def panda_urdf_path() -> Path:
    """Path of example-robot-data's ``panda.urdf`` (data only: the package has no Python module)."""
    return example_robot_data_share_dir() / _PANDA_URDF_RELPATH


def _clean_panda_urdf(text: str, robot_name: str, finger_opening_m: float) -> str:
    """The Panda URDF as Drake wants it: no collisions, no safety controllers, fixed fingers.

    Each prismatic finger joint becomes a fixed joint whose origin is moved ``finger_opening_m``
    along its axis (the axis is expressed in the joint frame, which has no rotation here).
    """
    root = ET.fromstring(text)
    root.set("name", robot_name)
    for link in root.iter("link"):
        for col in link.findall("collision"):
            link.remove(col)
    fingers_seen = []
    for joint in root.iter("joint"):
        for sc in joint.findall("safety_controller"):
            joint.remove(sc)
        if joint.get("name") in FINGER_JOINTS:
            axis_el = joint.find("axis")
            axis = np.array([float(v) for v in axis_el.get("xyz").split()]) if axis_el is not None else 0.0
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            if any(abs(a) > 0 for a in rpy):
                raise ValueError(f"finger joint {joint.get('name')} has a rotated origin: not handled")
            xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) + finger_opening_m * axis
            origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
            for tag in ("axis", "limit", "mimic", "dynamics", "calibration", "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
            joint.set("type", "fixed")
            fingers_seen.append(joint.get("name"))
    if sorted(fingers_seen) != sorted(FINGER_JOINTS):
        raise ValueError(f"panda.urdf: expected finger joints {FINGER_JOINTS}, found {fingers_seen}")
    return ET.tostring(root, encoding="unicode")


@functools.cache
def panda_urdf_text(robot_name: str = "panda", finger_opening_m: float = FINGER_OPENING_M) -> str:
    """The cleaned Panda URDF text (cached), with its robot (model instance) renamed."""
    return _clean_panda_urdf(panda_urdf_path().read_text(), robot_name, finger_opening_m)


_VISUAL_DAE = re.compile(
    r'filename="package://example-robot-data/(robots/panda_description/meshes/visual)/(\w+)\.dae"'
)


@functools.cache
def panda_visual_urdf_text(robot_name: str = "panda", finger_opening_m: float = FINGER_OPENING_M) -> str:
    """The cleaned URDF with the ``.dae`` visuals replaced by their cached glTF conversions
    (:mod:`diagrams.plants.meshes`): RenderEngineVtk can render them and recordings shrink."""
    text = panda_urdf_text(robot_name, finger_opening_m)
    folders = {m[1] for m in _VISUAL_DAE.finditer(text)}
    if len(folders) != 1:
        raise ValueError(f"panda.urdf: expected the visual meshes in one folder, found {sorted(folders)}")
    gltf_dir = converted_meshes(example_robot_data_share_dir() / folders.pop())
    return _VISUAL_DAE.sub(lambda m: f'filename="{(gltf_dir / m[2]).as_uri()}.gltf"', text)


def _check_mesh_uris(parser: Parser, text: str) -> None:
    """Every mesh URI of the URDF must resolve to an existing file (fail early and clearly)."""
    root = ET.fromstring(text)
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        path = parser.package_map().ResolveUrl(uri) if "://" in uri else uri
        if not os.path.isfile(path):
            raise FileNotFoundError(f"panda.urdf mesh {uri} resolves to {path}, which does not exist")


def make_parser(plant: MultibodyPlant) -> Parser:
    """A parser on ``plant`` that knows ``package://example-robot-data`` and never downloads."""
    parser = Parser(plant)
    pm = parser.package_map()
    if pm.Contains("drake_models"):
        pm.Remove("drake_models")
    pm.Add(EXAMPLE_ROBOT_DATA_PACKAGE, str(example_robot_data_share_dir()))
    return parser


# --- The cell -----------------------------------------------------------------------------------------


@dataclass
class PandaCell:
    """The model-only plant of the cell and the handles the controllers need.

    Plant positions: both arms' 7 joints (indices from :meth:`arm_position_indices`) and the
    object's quaternion floating joint ``[qw qx qy qz x y z]`` (:meth:`object_position_indices`).
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph | None
    arms: dict[str, ModelInstanceIndex]
    tool_frames: dict[str, Frame]
    ee_frames: dict[str, Frame]
    object_body: RigidBody
    object_instance: ModelInstanceIndex
    _q_idx: dict[str, np.ndarray] = field(init=False, repr=False)
    _o_idx: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # The index vectors are read once: positions() is called every control step.
        self._q_idx = {arm: np.array([j.position_start() for j in self._joints(arm)]) for arm in self.arms}
        start = self.object_body.floating_positions_start()
        self._o_idx = np.arange(start, start + 7)

    def _joints(self, arm: str):
        instance = self.arms[arm]
        return [
            self.plant.GetJointByName(f"panda_joint{i}", instance) for i in range(1, PANDA_NUM_JOINTS + 1)
        ]

    def arm_position_indices(self, arm: str) -> np.ndarray:
        """Indices into the plant's q of ``arm``'s joints 1..7."""
        return self._q_idx[arm].copy()

    def arm_velocity_indices(self, arm: str) -> np.ndarray:
        """Indices into the plant's v of ``arm``'s joints 1..7 (also columns of kV Jacobians)."""
        return np.array([j.velocity_start() for j in self._joints(arm)], dtype=int)

    def object_position_indices(self) -> np.ndarray:
        """Indices into q of the object's floating joint, ``[qw qx qy qz x y z]``."""
        return self._o_idx.copy()

    def object_velocity_indices(self) -> np.ndarray:
        """Indices into v of the object's floating joint, ``[w_WO; v_WO]`` (world-expressed)."""
        start = self.object_body.floating_velocities_start_in_v()
        return np.arange(start, start + 6, dtype=int)

    def q_min_rad(self, arm: str) -> np.ndarray:
        """Position lower limits of ``arm``'s joints, read from the plant."""
        return np.array([j.position_lower_limits()[0] for j in self._joints(arm)])

    def q_max_rad(self, arm: str) -> np.ndarray:
        """Position upper limits of ``arm``'s joints, read from the plant."""
        return np.array([j.position_upper_limits()[0] for j in self._joints(arm)])

    def qdot_max_rad_s(self, arm: str) -> np.ndarray:
        """Speed limits of ``arm``'s joints (the plant's upper velocity limits; symmetric)."""
        return np.array([j.velocity_upper_limits()[0] for j in self._joints(arm)])

    def positions(self, q_left, q_right, X_WO: RigidTransform) -> np.ndarray:
        """The full plant position vector from both arms' joints and the object pose in world."""
        q = np.empty(self.plant.num_positions())
        q[self._q_idx["left"]] = np.asarray(q_left, dtype=float).reshape(PANDA_NUM_JOINTS)
        q[self._q_idx["right"]] = np.asarray(q_right, dtype=float).reshape(PANDA_NUM_JOINTS)
        quat = X_WO.rotation().ToQuaternion()
        o = self._o_idx
        q[o[:4]] = (quat.w(), quat.x(), quat.y(), quat.z())
        q[o[4:]] = X_WO.translation()
        return q


def _add_arm(plant: MultibodyPlant, parser: Parser, arm: str, X_W_base: RigidTransform):
    name = ARM_MODEL_NAMES[arm]
    text = panda_visual_urdf_text(name)
    (instance,) = parser.AddModelsFromString(text, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", instance), X_W_base)
    ee = plant.GetFrameByName("panda_link7", instance)
    tool = plant.AddFrame(FixedOffsetFrame("tool", ee, X_EE_TOOL, instance))
    return instance, ee, tool


def make_panda_cell(
    scene_graph: SceneGraph | None = None,
    object_length_m: float = 0.10,
    object_pose: RigidTransform | None = None,
) -> PandaCell:
    """Build and finalize the cell's continuous, model-only ``MultibodyPlant``.

    With a ``scene_graph`` the plant is registered as its geometry source (visuals only: the
    Panda ``.dae`` meshes, the table, the bar) but is not added to any builder: the caller
    feeds positions to the scene graph through ``MultibodyPositionToGeometryPose``. The bar
    lies along its own x axis, its grasp points at ``+-object_length_m / 2``.
    """
    if object_length_m <= 0:
        raise ValueError(f"object_length_m must be positive, got {object_length_m}")
    plant = MultibodyPlant(time_step=0.0)
    if scene_graph is not None:
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = make_parser(plant)
    _check_mesh_uris(parser, panda_visual_urdf_text(ARM_MODEL_NAMES["left"]))

    arms, ee_frames, tool_frames = {}, {}, {}
    for arm, X_W_base in (("left", LEFT_BASE_POSE), ("right", RIGHT_BASE_POSE)):
        arms[arm], ee_frames[arm], tool_frames[arm] = _add_arm(plant, parser, arm, X_W_base)

    object_instance = plant.AddModelInstance("object")
    size = np.array([object_length_m, OBJECT_SECTION_M, OBJECT_SECTION_M])
    object_body = plant.AddRigidBody(
        "object", object_instance, SpatialInertia.SolidBoxWithMass(OBJECT_MASS_KG, *size)
    )
    if plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(
            plant.world_body(),
            RigidTransform(TABLE_CENTER_M),
            Box(*TABLE_SIZE_M),
            "table",
            np.array([0.55, 0.42, 0.30, 1.0]),
        )
        plant.RegisterVisualGeometry(
            object_body, RigidTransform(), Box(*size), "object", np.array([0.95, 0.45, 0.05, 1.0])
        )
    plant.SetDefaultFloatingBaseBodyPose(
        object_body, OBJECT_DEFAULT_POSE if object_pose is None else object_pose
    )
    plant.Finalize()
    for instance in arms.values():
        plant.SetDefaultPositions(instance, PANDA_Q0_RAD)

    return PandaCell(
        plant=plant,
        scene_graph=scene_graph,
        arms=arms,
        tool_frames=tool_frames,
        ee_frames=ee_frames,
        object_body=object_body,
        object_instance=object_instance,
    )
