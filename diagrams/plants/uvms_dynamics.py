"""The UVMS with mass in water (mission 1's dynamic mode): a discrete ``MultibodyPlant`` of the hull and
the ROBUST arm with the inertias of an I-AUV of the ROBUST class, arm actuators, the hull's skids and the
seabed as Drake contact geometry, and the hydrodynamic and thruster parameters.

The class: the Girona 500 I-AUV with its intervention arm (D. Ribas, N. Palomeras, P. Ridao,
M. Carreras, A. Mallios, "Girona 500 AUV: from survey to intervention", IEEE/ASME Trans.
Mechatronics 17(1), 2012, the source [R12] below; and D. Ribas et al., "I-AUV mechatronics
integration for the TRIDENT FP7 project", IEEE/ASME Trans. Mechatronics 20(5), 2015, [R15]).
The lab's hull is a 2.0 x 1.2 x 0.84 m box (a Girona 500 is 1.5 x 1.0 x 1.0 m [R12]); the numbers
below are those of a Girona-500-class vehicle scaled to the lab's box, and each says where it comes
from. **Estimate** marks a number no source gives (chosen by the stated rule).

Hull (body ``vehicle``, frame V):

- mass 180 kg: [R12] gives "less than 200 kg" in air for the vehicle with its payload; 180 kg
  leaves room for the arm within the class (estimate inside the published bound).
- rotational inertia: a solid 180 kg box of the lab's hull size about its centre (estimate:
  ``m (b^2 + c^2) / 12``).
- centre of gravity ``r_G = (-0.3, 0, -0.05)`` m: the hull box's centre lowered 5 cm; centre of
  buoyancy 10 cm above G (estimate; [R12]: the Girona 500's floats sit in its upper hulls and its
  heavy parts below, making it passively stable in roll and pitch), and horizontally where it trims
  the whole vehicle level with the arm at its initial configuration (:func:`trimmed_centre_of_buoyancy`:
  a real I-AUV is trimmed so with its foam and ballast).
- weight ``m g``, buoyancy: the vehicle with its arm is 10 kg heavy in water (``NET_WEIGHT_IN_WATER_N``,
  estimate: 3 % of its weight, near neutral; heavy enough that friction holds a landed hull on the
  8.5 deg slope under the landing spot against the 0.1 m/s current and the arm's reaction: measured,
  6 kg let it creep 8 cm during the manipulation).
- damping: quadratic ``rho C_d A / 2`` with ``C_d = 1`` (a bluff box, estimate) and the box's face
  areas (surge 1.2 x 0.84, sway 2.0 x 0.84, heave 2.0 x 1.2 m^2); the angular ones from the same
  areas at a quarter of the hull's half lengths (estimate); linear terms a few percent of the
  quadratic ones at 1 m/s (estimate).
- added mass: estimates of the order of the displaced mass for a bluff box (DNV-RP-H103's box
  coefficients give 0.4-1.3 x the displaced mass along the faces; the displaced mass here is about
  200 kg): ``X_u = 70, Y_v = 150, Z_w = 200`` kg, ``K_p = 15, M_q = 40, N_r = 35`` kg m^2.

Thrusters: eight in a vectored layout (four horizontal at 45 deg at the hull's corners, four
vertical; the BlueROV2 Heavy's arrangement scaled to the hull), each a Blue Robotics T200 at 16 V:
its datasheet gives 5.25 kgf forward and 4.1 kgf reverse thrust; the symmetric limit is the weaker,
4.1 kgf = 40 N (``T200_MAX_THRUST_N``). Reaction moment ratio 0.01 m, alternating sign
(counter-rotating propellers; estimate). The Girona 500 itself carries 5-8 SeaBotix BTD150s [R12];
the T200's datasheet is the one at hand.

Arm: the ROBUST arm's geometry (robust-arm.md), about 27 kg in air, the order of the TRIDENT
I-AUV's electric arm [R15] (the link masses below are estimates spread along the links by their
lengths; inertias of solid cylinders of the links' visuals); the links' buoyancy 0.6 of their weight
(an aluminium-housed arm, estimate), at their centres of mass. Effort limits 80/80/50/50/20/20/10 N m
(estimates: above the 40 N m the shoulder needs to hold the stretched arm in water, with margin
for its acceleration).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    CoulombFriction,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.multibody.tree import ModelInstanceIndex, RigidBody
from pydrake.systems.framework import DiagramBuilder

from controllers.hydrodynamics import AddedMassSplit, added_mass_split
from diagrams.plants.terrain import Terrain
from diagrams.plants.uvms import (
    HULL_CENTRE_V,
    HULL_SIZE_M,
    ROBUST_ARM_JOINT_NAMES,
    SEABED_RESOLUTION_M,
    SEABED_X_RANGE_M,
    SEABED_Y_RANGE_M,
    UVMS_SDF,
)

WATER_DENSITY_KG_M3 = 1025.0
"""Sea water [kg/m^3]."""
GRAVITY_M_S2 = 9.81
HULL_MASS_KG = 180.0
HULL_R_G_V = (-0.3, 0.0, -0.05)
NET_WEIGHT_IN_WATER_N = 10.0 * GRAVITY_M_S2
"""The whole UVMS's weight minus its buoyancy [N] (estimate, module docstring)."""
ARM_LINK_MASSES_KG = {
    "arm_base": 3.0,
    "arm_link1": 4.5,
    "arm_link2": 4.0,
    "arm_link3": 4.5,
    "arm_link4": 3.5,
    "arm_link5": 3.5,
    "arm_link6": 2.5,
    "arm_link7": 1.5,
}
"""Estimates (module docstring): about 27 kg in air."""
ARM_LINK_CYLINDERS_M = {
    "arm_base": (0.09, 0.04),
    "arm_link1": (0.06, 0.283),
    "arm_link2": (0.06, 0.105),
    "arm_link3": (0.055, 0.3265),
    "arm_link4": (0.05, 0.095),
    "arm_link5": (0.045, 0.325),
    "arm_link6": (0.04, 0.132),
    "arm_link7": (0.05, 0.03),
}
"""(radius, length) [m] of each link's visual cylinder (uvms.sdf), for its inertia."""
ARM_BUOYANCY_RATIO = 0.6
ARM_EFFORT_LIMIT_N_M = (80.0, 80.0, 50.0, 50.0, 20.0, 20.0, 10.0)
T200_MAX_THRUST_N = 40.0
"""Blue Robotics T200 at 16 V: 4.1 kgf reverse (the weaker direction) [N]."""
THRUSTER_MOMENT_RATIO_M = 0.01


def _box_face_areas_m2() -> np.ndarray:
    lx, ly, lz = (float(c) for c in HULL_SIZE_M)
    return np.array([ly * lz, lx * lz, lx * ly])


def default_quadratic_damping() -> list[float]:
    """``[K_pp, M_qq, N_rr, X_uu, Y_vv, Z_ww]`` [N m s^2/rad^2 x3, N s^2/m^2 x3] (module docstring)."""
    lx, ly, lz = (float(c) for c in HULL_SIZE_M)
    A = _box_face_areas_m2()
    lin = 0.5 * WATER_DENSITY_KG_M3 * 1.0 * A
    # a face of area A at the lever r turning at omega: force rho A (omega r)^2 / 2 at r, lever r / 4
    ang = (
        0.5
        * WATER_DENSITY_KG_M3
        * np.array(
            [
                A[2] * (ly / 4) ** 3 + A[1] * (lz / 4) ** 3,
                A[2] * (lx / 4) ** 3,
                A[1] * (lx / 4) ** 3 + A[0] * (ly / 4) ** 3,
            ]
        )
    )
    return [*np.round(ang, 1).tolist(), *np.round(lin, 1).tolist()]


@dataclass
class HullHydro:
    """The hull's parameters in water (units in the names; the module docstring cites them)."""

    mass_kg: float = HULL_MASS_KG
    r_G_m: tuple = HULL_R_G_V
    r_B_m: tuple | None = None
    """Centre of buoyancy in V [m]; None: trimmed (:func:`trimmed_centre_of_buoyancy`)."""
    metacentric_height_m: float = 0.1
    """How far the trimmed centre of buoyancy lies above G [m]."""
    linear_damping: tuple = (20.0, 40.0, 40.0, 30.0, 50.0, 70.0)
    quadratic_damping: tuple = field(default_factory=lambda: tuple(default_quadratic_damping()))
    added_mass: tuple = (15.0, 40.0, 35.0, 70.0, 150.0, 200.0)
    net_weight_in_water_n: float = NET_WEIGHT_IN_WATER_N

    def split(self) -> AddedMassSplit:
        return added_mass_split(np.asarray(self.added_mass))


def hull_rotational_inertia_kg_m2(mass_kg: float) -> np.ndarray:
    """Solid box of the hull's size about its centre (estimate), diagonal [kg m^2]."""
    lx, ly, lz = (float(c) for c in HULL_SIZE_M)
    return mass_kg / 12.0 * np.array([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])


def _cylinder_inertia(m: float, r: float, h: float) -> tuple[float, float, float]:
    ixx = m * (3 * r * r + h * h) / 12.0
    return ixx, ixx, 0.5 * m * r * r


def arm_weight_n() -> float:
    return sum(ARM_LINK_MASSES_KG.values()) * GRAVITY_M_S2


def hull_buoyancy_n(hull: HullHydro) -> float:
    """The hull's buoyancy [N] making the whole UVMS ``net_weight_in_water_n`` heavy in water."""
    arm_net = arm_weight_n() * (1.0 - ARM_BUOYANCY_RATIO)
    return hull.mass_kg * GRAVITY_M_S2 + arm_net - hull.net_weight_in_water_n


def dynamic_sdf_text(hull: HullHydro) -> str:
    """uvms.sdf with the inertias of this module (the hull's mass and rotational inertia augmented by
    the added mass the plant carries: :func:`controllers.hydrodynamics.added_mass_split`)."""
    tree = ET.parse(UVMS_SDF)
    model = tree.getroot().find("model")
    split = hull.split()
    for link in model.findall("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        if name == "vehicle":
            m = hull.mass_kg + split.isotropic_kg
            I = hull_rotational_inertia_kg_m2(hull.mass_kg) + split.rotational_kg_m2
            pose = " ".join(f"{c:g}" for c in hull.r_G_m) + " 0 0 0"
        elif name in ARM_LINK_MASSES_KG:
            m = ARM_LINK_MASSES_KG[name]
            I = np.array(_cylinder_inertia(m, *ARM_LINK_CYLINDERS_M[name]))
            old = inertial.find("pose")
            pose = old.text if old is not None else "0 0 0 0 0 0"
        else:
            continue
        for child in list(inertial):
            inertial.remove(child)
        ET.SubElement(inertial, "pose").text = pose
        ET.SubElement(inertial, "mass").text = f"{m:.6g}"
        inertia = ET.SubElement(inertial, "inertia")
        for tag, value in zip(("ixx", "iyy", "izz"), I, strict=True):
            ET.SubElement(inertia, tag).text = f"{value:.6g}"
        for tag in ("ixy", "ixz", "iyz"):
            ET.SubElement(inertia, tag).text = "0"
    # the kinematic model's effort limits (100 N m) would make the parser add actuators: this module adds them
    for effort in model.iter("effort"):
        effort.text = "0"
    return ET.tostring(tree.getroot(), encoding="unicode")


@dataclass(frozen=True)
class ContactGeometry:
    """The skids (compliant hydroelastic boxes under the hull) and the seabed (rigid hydroelastic mesh)."""

    skid_points_xy_m: tuple = tuple(
        (x, y) for x in (0.65, 0.175, -0.3, -0.775, -1.25) for y in (0.55, 0.0, -0.55)
    )
    """Pads under the hull's bottom face, (x, y) in V [m]: a 5 x 3 grid from corner to corner (the seabed
    under a 2 x 1.2 m hull is not flat: with pads along the sides only, a bump under the middle went
    2 cm into the hull)."""
    skid_radius_m: float = 0.05
    """Each pad a sphere [m], its bottom flush with the hull's bottom face."""
    hydroelastic_modulus_pa: float = 2e7
    """The pads' hydroelastic modulus [Pa] (hard rubber; estimate). Measured on ex1_dynamic: 5e6 Pa let the
    seabed's force swing 73-119 N (net weight 98 N) as the arm started and the pads sank 5 mm; 2e7 Pa,
    87-116 N and 2 mm."""
    resolution_hint_m: float = 0.05
    """The pads' tetrahedral mesh [m]: coarse (measured: 0.025 m costs 3x more per step for the same rest)."""
    dissipation_s_m: float = 5.0
    """Hunt-Crossley dissipation [s/m]."""
    friction_coefficient: float = 0.5


@dataclass(eq=False)
class DynamicUvms:
    """The dynamic plant (in ``builder``) with its indices and the parameters it was made with."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    instance: ModelInstanceIndex
    vehicle_body: RigidBody
    arm_bodies: list
    arm_position_indices: np.ndarray
    arm_velocity_indices: np.ndarray
    vehicle_position_indices: np.ndarray
    vehicle_velocity_indices: np.ndarray
    hull: HullHydro
    effort_limit_n_m: np.ndarray
    skid_geometries: list


def add_dynamic_uvms(
    builder: DiagramBuilder,
    time_step_s: float,
    terrain: Terrain | None = None,
    hull: HullHydro | None = None,
    contact: ContactGeometry | None = ContactGeometry(),
    effort_limit_n_m=ARM_EFFORT_LIMIT_N_M,
    q_trim: np.ndarray | None = None,
) -> DynamicUvms:
    """Add the discrete plant (``time_step_s``, SAP) and its own SceneGraph to ``builder``: the UVMS
    with this module's inertias, one actuator per arm joint at ``effort_limit_n_m``, and, with
    ``contact``, the skids and the seabed ``terrain`` (default ``Terrain()``) as hydroelastic geometry.
    The hull's centre of buoyancy, if not given, trims the vehicle at plant positions ``q_trim``
    (default: the plant's default positions)."""
    hull = HullHydro() if hull is None else hull
    terrain = Terrain() if terrain is None else terrain
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step_s)
    plant.set_name("uvms_plant")
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kLagged)
    # Live output ports: the state (and contact results) the plant outputs at t are its state at t.
    # Drake's default samples them at the last step, so that the water's force, the controller and the
    # lagged added mass (which differences two steps' velocities: it read zero) would act a step late.
    plant.SetUseSampledOutputPorts(False)
    parser = Parser(plant)
    parser.package_map().Remove("drake_models")
    (instance,) = parser.AddModelsFromString(dynamic_sdf_text(hull), "sdf")
    vehicle = plant.GetBodyByName("vehicle", instance)
    effort = np.asarray(effort_limit_n_m, dtype=float).reshape(7)
    for name, limit in zip(ROBUST_ARM_JOINT_NAMES, effort, strict=True):
        plant.AddJointActuator(f"{name}_motor", plant.GetJointByName(name, instance), float(limit))
    skids = []
    if contact is not None:
        bottom_z = float(HULL_CENTRE_V[2] - HULL_SIZE_M[2] / 2)
        r = contact.skid_radius_m
        for i, (x, y) in enumerate(contact.skid_points_xy_m):
            props = ProximityProperties()
            AddCompliantHydroelasticProperties(
                contact.resolution_hint_m, contact.hydroelastic_modulus_pa, props
            )
            AddContactMaterial(
                contact.dissipation_s_m,
                None,
                CoulombFriction(contact.friction_coefficient, contact.friction_coefficient),
                props,
            )
            X_VS = RigidTransform([float(x), float(y), bottom_z + r])
            skids.append(plant.RegisterCollisionGeometry(vehicle, X_VS, Sphere(r), f"skid_{i}", props))
        mesh = Mesh(
            InMemoryMesh(
                mesh_file=MemoryFile(
                    terrain.obj_text(SEABED_X_RANGE_M, SEABED_Y_RANGE_M, SEABED_RESOLUTION_M),
                    ".obj",
                    "seabed.obj",
                )
            )
        )
        props = ProximityProperties()
        AddRigidHydroelasticProperties(SEABED_RESOLUTION_M, props)
        AddContactMaterial(
            None, None, CoulombFriction(contact.friction_coefficient, contact.friction_coefficient), props
        )
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), mesh, "seabed", props)
    plant.Finalize()
    joints = [plant.GetJointByName(name, instance) for name in ROBUST_ARM_JOINT_NAMES]
    q0, v0 = vehicle.floating_positions_start(), vehicle.floating_velocities_start_in_v()
    arm_bodies = [plant.GetBodyByName(n, instance) for n in ARM_LINK_MASSES_KG]
    if hull.r_B_m is None:
        hull = replace(hull, r_B_m=trimmed_centre_of_buoyancy(plant, vehicle, arm_bodies, hull, q_trim))
    return DynamicUvms(
        plant=plant,
        scene_graph=scene_graph,
        instance=instance,
        vehicle_body=vehicle,
        arm_bodies=arm_bodies,
        arm_position_indices=np.array([j.position_start() for j in joints]),
        arm_velocity_indices=np.array([j.velocity_start() for j in joints]),
        vehicle_position_indices=np.arange(q0, q0 + 7),
        vehicle_velocity_indices=np.arange(v0, v0 + 6),
        hull=hull,
        effort_limit_n_m=effort,
        skid_geometries=skids,
    )


def trimmed_centre_of_buoyancy(plant, vehicle, arm_bodies, hull: HullHydro, q=None) -> tuple:
    """The hull's centre of buoyancy in V [m] that levels the vehicle in water with the arm at plant
    positions ``q``: its horizontal position balances the moments of every weight and buoyancy about
    the vehicle origin, ``metacentric_height_m`` above the hull's G."""
    ctx = plant.CreateDefaultContext()
    if q is not None:
        plant.SetPositions(ctx, np.asarray(q, dtype=float))
    X_VW = vehicle.EvalPoseInWorld(ctx).inverse()
    moment = hull.mass_kg * GRAVITY_M_S2 * np.asarray(hull.r_G_m, dtype=float)
    for body in arm_bodies:
        M = body.CalcSpatialInertiaInBodyFrame(ctx)
        p_V = X_VW @ body.EvalPoseInWorld(ctx) @ M.get_com()
        moment += (1.0 - ARM_BUOYANCY_RATIO) * M.get_mass() * GRAVITY_M_S2 * p_V
    B = hull_buoyancy_n(hull)
    x, y = moment[:2] / B
    return (float(x), float(y), float(hull.r_G_m[2] + hull.metacentric_height_m))


@dataclass(frozen=True)
class ThrusterLayout:
    """Thrusters on the hull (body frame V): positions [m], unit directions, moment ratios [m], limits [N]."""

    positions_m: np.ndarray
    directions: np.ndarray
    moment_ratios_m: np.ndarray
    max_thrust_n: np.ndarray


def vectored_eight() -> ThrusterLayout:
    """Four horizontal thrusters at 45 deg at the hull's corners (z_V = 0, around the hull's centre
    x_V = -0.3 m) and four vertical ones (z_V = 0.3 m, x_V = +-0.5 m): the module docstring's layout."""
    cx = float(HULL_CENTRE_V[0])
    s = 1.0 / math.sqrt(2.0)
    horizontal = [
        ((cx + 0.8, 0.5, 0.0), (s, -s, 0.0)),
        ((cx + 0.8, -0.5, 0.0), (s, s, 0.0)),
        ((cx - 0.8, 0.5, 0.0), (s, s, 0.0)),
        ((cx - 0.8, -0.5, 0.0), (s, -s, 0.0)),
    ]
    # symmetric about the vehicle origin, where the trimmed net weight acts: each carries a quarter
    vertical = [
        ((x, y, 0.3), (0.0, 0.0, 1.0)) for x, y in ((0.5, 0.45), (0.5, -0.45), (-0.5, 0.45), (-0.5, -0.45))
    ]
    p = np.array([h[0] for h in horizontal + vertical])
    d = np.array([h[1] for h in horizontal + vertical])
    k = THRUSTER_MOMENT_RATIO_M * np.array([1, -1, -1, 1, 1, -1, -1, 1], dtype=float)
    return ThrusterLayout(p, d, k, np.full(8, T200_MAX_THRUST_N))
