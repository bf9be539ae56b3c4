"""Scenario files: the dataclass schema of a run, its YAML loading and its validation.

Errors name the file, the field (as a dotted path) and what was expected: Drake's
``yaml_load_typed`` omits the field for some mistakes, so the raw YAML is checked against the
schema first, then loaded with ``yaml_load_typed``, then checked for physical sanity.
(No ``from __future__ import annotations`` here: ``yaml_load_typed`` reads real field types.)
"""

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from diagrams.expect import GOAL_EXPECTATIONS, SAFETY_MISSIONS, safety_row_problem

MISSIONS = ("bimanual", "cooperative", "uvms")
AVAILABLE_MISSIONS = ("bimanual", "cooperative", "uvms")
CELL_PLANT_MODES = ("kinematic", "dynamic")
"""``cell.plant.mode``: how the Panda cell of missions 2 and 3 moves."""
"""Missions whose diagram exists in this version."""

# Datasheet / robust-arm.md joint ranges [rad], to reject initial configurations before any
# plant is built (the plants' own limits are tested to equal these).
_PANDA_RANGE_RAD = (
    [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
)
PANDA_SHOULDERS_M = ((0.0, 0.0, 0.333), (1.06, -0.01, 0.333))
"""Shoulders (joint 2 axes) of the left and right Panda in world [m]."""
PANDA_REACH_M = 0.855 + 0.2104
"""Datasheet reach from the shoulder plus the tool offset [m]: beyond it from both arms, a goal is
far out of reach (an error); beyond it from one arm, unreachable (the run says so)."""
_ROBUST_ARM_RANGE_RAD = ([-2.9, -1.6, -2.9, -2.95, -2.9, -1.65, -2.8], [2.9, 1.65, 2.9, 0.01, 2.9, 1.25, 2.8])


_HULL_BOTTOM_DEPTH_M = 0.42
"""Depth of the hull bottom below the vehicle origin [m] (``HULL_BOTTOM_P_V``; a test checks it)."""

_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")
"""A scenario name is its results folder's name: no path separators, no hidden folders."""


class _Yaml12Loader(yaml.SafeLoader):
    """PyYAML follows YAML 1.1, where ``1e-4`` is a string; Drake's loader (YAML 1.2) reads a
    float. Resolve floats as YAML 1.2 does, so both readings agree. A key given twice in one
    mapping is an error (PyYAML would keep the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen and key != "<<":
                raise yaml.constructor.ConstructorError(
                    None, None, f"field {key!r} is given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


class ScenarioError(ValueError):
    """A scenario file that cannot run: the message names the file and the field."""


@dataclass
class SolverConfig:
    """iCAT numerical parameters (course defaults)."""

    lam: float = 1e-4
    """Peak damping of vanishing singular values."""
    threshold: float = 0.01
    """Singular values below this are damped."""
    eta: float = 10.0
    """Weight keeping higher levels' space untouched."""


@dataclass
class JointLimitsConfig:
    buffer_rad: float = 0.1
    """Width of the activation buffer inside each limit [rad]."""
    gain_1_s: float = 1.0
    max_rate_rad_s: float = 0.5
    aim_beyond_rad: float = 0.05
    """The reference aims this far past the buffer's safe edge, out of the buffer [rad]."""


@dataclass
class MinAltitudeConfig:
    h_min_m: float = 0.15
    """Minimum height of each tool origin above the table top (z = 0) [m]."""
    buffer_m: float = 0.05
    """The task activates over [h_min, h_min + buffer] [m]."""
    gain_1_s: float = 1.0
    max_speed_m_s: float = 0.2
    aim_beyond_m: float = 0.02
    """The reference aims this far above the buffer's safe edge ``h_min + buffer`` [m]."""


@dataclass
class PoseTaskConfig:
    gain_1_s: float = 1.0
    max_linear_m_s: float = 0.2
    max_angular_rad_s: float = 0.5


@dataclass
class ToleranceConfig:
    position_m: float = 0.002
    orientation_rad: float = 0.01


@dataclass
class JointControllerConfig:
    """The dynamic cell's per-arm inverse-dynamics PID (the same gains on every joint; the controller
    cancels the arm's modelled inertia, so the gains are per unit inertia). The defaults put the error's
    three poles at -40 rad/s: ``kd = 3 w``, ``kp = 3 w^2``, ``ki = w^3`` for ``w`` = 40 rad/s (6.4 Hz); a
    step of ``q_ref`` settles to 1 % in 0.21 s."""

    kp_1_s2: float = 4800.0
    """Position gain [1/s^2]."""
    ki_1_s3: float = 64000.0
    """Integral gain [1/s^3] (0: none)."""
    kd_1_s: float = 120.0
    """Velocity gain [1/s]."""


@dataclass
class GripConfig:
    """Each grip of the bar (and its fixture before the grasp): a 6-DOF spring-damper whose rest pose is
    the tool's pose in the bar at the grasp; its wrench is what the logs read."""

    stiffness_N_m: float = 2.0e4
    damping_N_s_m: float = 20.0
    stiffness_N_m_rad: float = 2.0
    damping_N_m_s_rad: float = 0.002


@dataclass
class CellPlantConfig:
    """How the cell moves: ``kinematic`` (the lab's: the joints integrate the command exactly) or
    ``dynamic`` (a discrete SAP plant with gravity and effort limits, the bar a body held by grips, each
    arm tracking the command through its joint controller)."""

    mode: str = "kinematic"
    time_step_s: float = 0.0025
    """The dynamic plant's step [s]; it must divide ``dt_s`` (the TPIK's period). 2.5 ms from the study
    in the README (``python -m benchmarks.dynamic_time_step``): 0.5, 1 and 2.5 ms agree, 5 ms diverges."""
    object_mass_kg: float = 0.5
    """The bar's mass [kg] (the lab gives none); its inertia is a uniform box of the bar's length and
    0.02 m square section."""
    joint_controller: JointControllerConfig = field(default_factory=JointControllerConfig)
    grip: GripConfig = field(default_factory=GripConfig)


@dataclass
class CellConfig:
    """The two-Panda cell of missions 2 and 3."""

    q0_left_rad: list[float] = field(
        default_factory=lambda: [0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872]
    )
    q0_right_rad: list[float] = field(
        default_factory=lambda: [0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872]
    )
    object_origin_m: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.59])
    """Origin of the bar's frame O in world; O is world-aligned, its x axis along the bar."""
    object_length_m: float = 0.10
    grasp_tilt_deg: float = 30.0
    """Tool goal orientation: initial orientation rotated this much about the tool's y axis."""
    object_goal_m: list[float] = field(default_factory=lambda: [0.65, -0.35, 0.28])
    joint_limits: JointLimitsConfig = field(default_factory=JointLimitsConfig)
    min_altitude: MinAltitudeConfig = field(default_factory=MinAltitudeConfig)
    tool_pose: PoseTaskConfig = field(default_factory=PoseTaskConfig)
    object_pose: PoseTaskConfig = field(default_factory=PoseTaskConfig)
    rigid_grasp_gain_1_s: float = 20.0
    """Feedback of the two object frames' relative pose error in the rigid grasp (0 = the lab's)."""
    compare_lab_variant: bool = False
    """Also simulate the lab's zero-reference grasp (gain 0) and report its drift in the summary
    (``rigid_grasp.lab_variant_zero_reference``): a second simulation, doubling the run's time."""
    grasp_tolerance: ToleranceConfig = field(default_factory=ToleranceConfig)
    """go_to -> carry when both tools are this close to their grasp poses (the nominal scenarios
    set 0.25 mm each: the grasp is captured where the bar's ends are, the tools hold it within
    0.5 mm of its length)."""
    goal_tolerance: ToleranceConfig = field(default_factory=ToleranceConfig)
    """carry -> end when the object is this close to its goal."""
    plant: CellPlantConfig = field(default_factory=CellPlantConfig)
    """Kinematic (default) or dynamic motion of the cell."""


@dataclass
class AltimeterConfig:
    rate_hz: float = 10.0
    noise_std_m: float = 0.0
    dropout_probability: float = 0.0
    outages_s: list[list[float]] = field(default_factory=list)
    """Scheduled altimeter outages, windows ``[t_start_s, t_end_s]`` [s] of simulation time."""
    outage_mode: str = "none"
    """In an outage: ``none`` (no reading, the last value is held) or ``nan`` (NaN readings)."""
    max_age_s: float = 0.3
    """A reading older than this [s] (or NaN) is stale: the vehicle holds its depth until a fresh one."""
    hold_ramp_in_s: float = 0.2
    """The depth hold ramps in (bell) over the reading's last this-many seconds before max_age_s,
    complete when it goes stale (a NaN reading is stale at once: no ramp); 0 is a step."""
    hold_ramp_out_s: float = 0.5
    """The depth hold ramps out (bell) over this time [s] once the reading is fresh again; 0 is a step."""


@dataclass
class HorizontalAttitudeConfig:
    max_rad: float = 0.2
    """Largest angle between the vehicle's z axis and world z [rad]."""
    buffer_rad: float = 0.1
    """The task activates over [max - buffer, max] [rad]."""
    gain_1_s: float = 0.5
    max_rate_rad_s: float = 0.2
    beyond_rad: float = 0.02
    """The reference aims this far past the buffer's safe edge [rad]."""


@dataclass
class AlignmentConfig:
    gain_1_s: float = 0.1
    """Gain of the misalignment reference [1/s] (Q4: 0.001, 0.1, 1.0)."""
    max_rate_rad_s: float = 0.3
    min_rate_rad_s: float = 0.05
    """Floor of the reference's magnitude [rad/s] (0 = the lab's plain proportional law)."""
    floor_full_rad: float = 0.0175
    """The floor rises (bell) from 0 at zero misalignment to ``min_rate_rad_s`` here [rad]."""


@dataclass
class LandingConfig:
    gated: bool = True
    """Descent gated by the misalignment (and by the reach, with the workspace task); false:
    the lab's landing, independent of the alignment."""
    target_clearance_m: float = -0.04
    """The landing task drives the hull's predicted clearance (from the range beams) towards this [m]:
    below 0, so that the descent ends pressed on the seabed, which stops it, even where the prediction
    (a plane through the beams' hits) misses the seabed's curvature under the hull by a few cm."""
    gain_1_s: float = 0.5
    max_speed_m_s: float = 0.3
    gate_open_rad: float = 0.00873
    """Misalignment below which the descent is free [rad] (0.5 deg)."""
    gate_closed_rad: float = 0.0262
    """Misalignment above which the descent stops [rad] (1.5 deg)."""
    aligned_tolerance_rad: float = 0.0349
    """landing -> fixed_base_manipulation once the hull touches the seabed (the skids' switch) and
    the misalignment is below this [rad] (2 deg)."""
    settled_drift_m_s: float = 0.005
    """... and the drift observer's estimate is below this [m/s] (the seabed holds the vehicle)."""
    min_altitude_until_descent: bool = True
    """Keep the minimum altitude in the landing until the descent begins (its activation times one
    minus the descent gates' factor); false: the landing drops it at once."""
    hold_gain_1_s: float = 0.5
    """Horizontal position hold at the waypoint's x, y while descending [1/s]."""
    attitude: str = "waypoint"
    """What the landing holds the hull's tilt to: ``waypoint`` (the waypoint's roll and pitch, the lab's)
    or ``seabed`` (parallel to the plane the range beams see: a hull with mass lands on its skids)."""
    hold_max_speed_m_s: float = 0.3


@dataclass
class WorkspaceConfig:
    enabled: bool = True
    """Q6: keep the nodule within the arm's reach during the landing."""
    max_distance_m: float = 0.6
    """Largest horizontal distance from the arm base to the nodule [m] (reach minus a margin: with the
    hull resting on the seabed the base is about level with the nodule's top, and beyond about
    0.65 m joint 2 meets its limit before the tool reaches it)."""
    buffer_m: float = 0.1
    gain_1_s: float = 0.5
    max_speed_m_s: float = 0.3
    beyond_m: float = 0.05
    gate_band_m: float = 0.1
    """With a gated landing the descent stops beyond max_distance_m + gate_band_m [m]."""


@dataclass
class DriftObserverConfig:
    enabled: bool = True
    """Estimate the vehicle's drift (the sea current) from its positions and commands; the vehicle
    tasks' references compensate it. false: the current is an unmodelled disturbance."""
    time_constant_s: float = 0.5
    """Low-pass filter of the estimate [s]."""


@dataclass
class ContactConfig:
    """The hull's contact with the seabed (diagrams.plants.hull_contact)."""

    friction_coefficient: float = 0.5
    """Friction coefficient of the hull's skids on the seabed [-]."""
    submerged_weight_n: float = 200.0
    """The vehicle's weight minus its buoyancy [N]: what presses it on the seabed."""
    linear_drag_n_s_m: float = 500.0
    """Linear drag [N s/m]: a velocity v (a command, the current) stands for a force D v."""
    tolerance_m: float = 0.002
    """The hull touches (the skids' switch closes) within this clearance [m]."""


@dataclass
class BeamConfig:
    origin_m: list[float] = field(default_factory=lambda: [0.7, 0.6, -0.42])
    """Where the beam starts, on the hull's bottom face, in the vehicle frame [m]; it looks along -z_V."""
    rate_hz: float = 10.0
    """Its sampling rate [Hz]."""


def _corner_beams() -> list[BeamConfig]:
    # the corners of the hull's bottom face (x_V in [-1.3, 0.7], y_V in [-0.6, 0.6], z_V = -0.42)
    corners = [BeamConfig([x, y, -0.42], 10.0) for x in (0.7, -1.3) for y in (0.6, -0.6)]
    return [*corners, BeamConfig([0.0, 0.0, -0.42], 10.0)]


@dataclass
class RangeBeamsConfig:
    """The downward range beams the landing predicts the hull's clearance from."""

    beams: list[BeamConfig] = field(default_factory=_corner_beams)
    """Default: one beam at each corner of the hull's bottom face and one at its centre, 10 Hz each."""
    max_age_s: float = 0.3
    """A beam's reading older than this [s] is left out of the clearance prediction."""
    noise_std_m: float = 0.0


@dataclass
class RidgeConfig:
    height_m: float = 1.0
    width_m: float = 0.5
    """Standard deviation of the ridge's Gaussian cross-section [m]."""
    point_m: list[float] = field(default_factory=lambda: [9.5, 38.0])
    """A point (x, y) of its crest [m]."""
    direction_rad: float = 0.0
    """Direction of the crest from world x [rad]."""


@dataclass
class TerrainConfig:
    ridges: list[RidgeConfig] = field(default_factory=list)
    """Ridges added to the lab's seabed (none: the lab's seabed)."""


@dataclass
class ThrusterConfig:
    """One thruster on the hull (vehicle frame V)."""

    position_m: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.0])
    """Where it pushes, in V [m]."""
    direction: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    """Its thrust axis in V (normalised when used)."""
    max_thrust_n: float = 40.0
    """Its saturation [N], both directions."""
    moment_ratio_m: float = 0.0
    """Reaction moment per unit thrust about its axis [m] (Drake's Propeller moment ratio)."""


def _vectored_eight() -> list[ThrusterConfig]:
    from diagrams.plants.uvms_dynamics import vectored_eight

    t = vectored_eight()
    return [
        ThrusterConfig([float(c) for c in p], [float(c) for c in d], float(f), float(k))
        for p, d, f, k in zip(t.positions_m, t.directions, t.max_thrust_n, t.moment_ratios_m, strict=True)
    ]


def _default_quadratic_damping() -> list[float]:
    from diagrams.plants.uvms_dynamics import default_quadratic_damping

    return default_quadratic_damping()


@dataclass
class HullDynamicsConfig:
    """The hull's rigid-body and Fossen parameters (diagrams.plants.uvms_dynamics cites each default)."""

    mass_kg: float = 180.0
    linear_damping: list[float] = field(default_factory=lambda: [20.0, 40.0, 40.0, 30.0, 50.0, 70.0])
    """Diagonal linear damping ``[K_p, M_q, N_r, X_u, Y_v, Z_w]`` [N m s/rad x3, N s/m x3], >= 0."""
    quadratic_damping: list[float] = field(default_factory=_default_quadratic_damping)
    """Diagonal quadratic damping, same order [N m s^2/rad^2 x3, N s^2/m^2 x3], >= 0."""
    added_mass: list[float] = field(default_factory=lambda: [15.0, 40.0, 35.0, 70.0, 150.0, 200.0])
    """Diagonal added mass ``[K_p, M_q, N_r, X_u, Y_v, Z_w]`` (dotted derivatives), >= 0
    [kg m^2 x3, kg x3]."""
    net_weight_in_water_n: float = 98.1
    """The whole UVMS's weight minus its buoyancy [N] (10 kg heavy): what a landed hull rests on."""


@dataclass
class LowLevelConfig:
    """The whole-body controller at the plant rate (diagrams.systems.whole_body_controller)."""

    vehicle_kp_1_s: float = 2.0
    vehicle_ki_1_s2: float = 1.0
    arm_kp_1_s: float = 20.0
    arm_ki_1_s2: float = 100.0
    landed_ramp_s: float = 1.0
    """The thrusters' heave (and, unless ``landed_hold_attitude``, roll and pitch) ramp off over this
    time once the skids carry load [s]."""
    landed_press_n: float = 0.0
    """Once landed, the vertical thrusters push the hull down with this force [N] (ramped in with the
    landing), so the seabed's friction holds it harder against the arm's reaction and the current."""
    landed_hold_attitude: bool = False
    """Once landed, the thrusters keep holding roll and pitch (only heave is left to the seabed): the
    hull stays at the attitude it touched down in, its net weight still on the seabed."""
    landed_hold_kp_1_s2: float = 0.0
    """With ``landed_hold_attitude``: the stiffness of the hold [rad/s^2 per rad] (the roll and pitch rows
    pull the hull back to its attitude at the first load; 0: the velocity PI alone)."""
    landed_hold_kd_1_s: float = 0.0
    """With ``landed_hold_attitude``: the hold's rate gain [1/s]."""
    landed_heave_kd_1_s: float = 0.0
    """Once landed, the thrusters damp heave (a damper: no load at rest, the seabed carries the net weight)
    [1/s, times the UVMS's heave mass]: the hull does not bounce on its stiff pads. 0: off."""
    landed_zero_twist: bool = False
    """Once landed, the thrusters hold the hull still (its twist reference the TPIK's times 1 - landed)."""


@dataclass
class SettleConfig:
    """When the dynamic hull counts as settled on the seabed (the landing's end, from the measured state):
    the skids carry at least ``min_load_fraction`` of the net weight in water, the hull's speed is at
    most ``max_speed_m_s`` and its angular rate at most ``max_rate_rad_s``, all for ``dwell_s``."""

    max_speed_m_s: float = 0.002
    max_rate_rad_s: float = 0.0017
    """[rad/s] (0.1 deg/s)."""
    dwell_s: float = 1.0
    min_load_fraction: float = 0.8


@dataclass
class UvmsPlantConfig:
    """How the UVMS moves: ``kinematic`` (the lab's: the command integrated) or ``dynamic`` (a discrete
    MultibodyPlant in water with thrusters, arm actuators and the seabed's contact)."""

    mode: str = "kinematic"
    time_step_s: float = 0.005
    """The dynamic plant's step [s]; it must divide ``dt_s``."""
    hull: HullDynamicsConfig = field(default_factory=HullDynamicsConfig)
    thrusters: list[ThrusterConfig] = field(default_factory=_vectored_eight)
    """Default: eight Blue Robotics T200 in a vectored layout (four horizontal at 45 deg, four vertical)."""
    controller: LowLevelConfig = field(default_factory=LowLevelConfig)
    settle: SettleConfig = field(default_factory=SettleConfig)
    """Dynamic mode: the landing ends (landing -> fixed_base_manipulation) only once the hull is settled."""


@dataclass
class UvmsConfig:
    """The vehicle-manipulator system of mission 1."""

    eta0: list[float] = field(default_factory=lambda: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5])
    """Initial vehicle pose [x, y, z (m), roll, pitch, yaw (rad)]."""
    q0_rad: list[float] = field(
        default_factory=lambda: [-0.0031, 0.0, 0.0128, -1.2460, 0.0137, 0.0853 - math.pi / 2, 0.0137]
    )
    navigation_goal: list[float] = field(default_factory=lambda: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5])
    """Safe-navigation waypoint [x, y, z (m), roll, pitch, yaw (rad)]."""
    navigation_tolerance: ToleranceConfig = field(default_factory=lambda: ToleranceConfig(0.05, 0.02))
    vehicle_pose: PoseTaskConfig = field(default_factory=lambda: PoseTaskConfig(0.5, 0.5, 0.3))
    min_altitude: MinAltitudeConfig = field(default_factory=lambda: MinAltitudeConfig(0.8, 0.3, 0.5, 0.5))
    """Minimum altitude of the hull bottom above the seabed, from the altimeter [m]."""
    joint_limits: JointLimitsConfig = field(default_factory=JointLimitsConfig)
    altimeter: AltimeterConfig = field(default_factory=AltimeterConfig)
    current_m_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Sea current, a constant world-frame velocity added to the vehicle's at all times [m/s]
    (a landed vehicle is held by friction, ``contact``)."""
    contact: ContactConfig = field(default_factory=ContactConfig)
    range_beams: RangeBeamsConfig = field(default_factory=RangeBeamsConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    plan: str = "complete"
    """``complete`` (safe_navigation -> landing -> fixed_base_manipulation -> end),
    ``navigation`` (safe_navigation -> end) or ``landing`` (safe_navigation -> landing -> end at
    touchdown, aligned or not: Q4's runs)."""
    horizontal_attitude: HorizontalAttitudeConfig = field(default_factory=HorizontalAttitudeConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    landing: LandingConfig = field(default_factory=LandingConfig)
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    drift_observer: DriftObserverConfig = field(default_factory=DriftObserverConfig)
    tool_pose: PoseTaskConfig = field(default_factory=lambda: PoseTaskConfig(0.5, 0.2, 0.3))
    """Tool to the nodule (position) and tool z axis down (gain, linear and angular saturations)."""
    tool_tolerance: ToleranceConfig = field(default_factory=lambda: ToleranceConfig(0.005, 0.0349))
    """fixed_base_manipulation -> end when the tool is this close to the nodule, axis down."""
    plant: UvmsPlantConfig = field(default_factory=UvmsPlantConfig)


@dataclass
class BrokerConfig:
    """Mission 3's communication link between the agents (ideal by default)."""

    delay_periods: int = 0
    """Whole control periods from the agents' messages to the replies they receive."""
    loss_probability: float = 0.0
    """Each message (every uplink and downlink, every step) is lost with this probability,
    drawn from the scenario's ``seed``."""
    timeout_s: float = 0.1
    """An agent whose newest reply is older than this stops (joints still, safety on) [s]."""
    outages_s: list[list[float]] = field(default_factory=list)
    """``[t_start, t_end]`` windows [s] in which every message is lost."""
    left_outages_s: list[list[float]] = field(default_factory=list)
    """``[t_start, t_end]`` windows [s] in which the left agent's messages (up and down) are lost."""
    right_outages_s: list[list[float]] = field(default_factory=list)
    """The same for the right agent."""
    stop_time_s: float = 0.1
    """A silent link stops the pair by decelerating it over this time [s] (and resumes it the same way)."""


@dataclass
class CooperativeConfig:
    """Mission 3's cooperation policy (the cell, its tasks and tolerances are ``cell``'s)."""

    mu0: float = 0.01
    """Base of the weights ``mu_i = mu0 + ||xbar - x_i||`` [rad/s; m/s, as the twist norm]."""
    rigid_gain_1_s: float = 20.0
    """Gain pulling the two agents' object-frame estimates toward each other [1/s]."""
    correction_max_linear_m_s: float = 0.05
    """Saturation of that pull's linear part (between the two estimates) [m/s]."""
    correction_max_angular_rad_s: float = 0.1
    """Saturation of its angular part [rad/s]."""
    stall_distance_m: float = 0.001
    stall_time_s: float = 2.0
    """An agent ends cooperation (stalled) when its estimate of the object moved less than
    ``stall_distance_m`` [m] over ``stall_time_s`` [s] at full link speed, short of the goal."""
    broker: BrokerConfig = field(default_factory=BrokerConfig)


@dataclass
class BimanualConfig:
    """Mission 2's own settings (the cell, its tasks and tolerances are ``cell``'s)."""

    stall_distance_m: float = 0.001
    stall_time_s: float = 2.0
    """The supervisor ends the carry (stalled) when the object moved less than
    ``stall_distance_m`` [m] over ``stall_time_s`` [s] once the carry's transition is done, short
    of the goal (mission 3's ``cooperative`` fields, with the same rule)."""


@dataclass
class RecordingConfig:
    meshcat_recording: bool = True
    """Write a self-contained Meshcat recording (recording.html)."""
    frames_per_second: float = 32.0


@dataclass
class ExpectConfig:
    """What the run is expected to show; a run that does not meet it exits 1 (``diagrams/expect.py``)."""

    goal: str = ""
    """``reached``, ``not_reached`` (a run that demonstrates a failure on purpose) or empty: either."""
    because: str = ""
    """Why: printed on the run's line and in the report (required with ``not_reached``)."""
    safety_active: list[str] = field(default_factory=list)
    """Safety rows that must reach activation 0.5 during the carry / cooperation (missions 2 and 3),
    e.g. ``[right_q4, right_min_altitude]``: a stress run that stops stressing exits 1."""


@dataclass
class Scenario:
    """One run: the mission, its world and controller parameters, integration and duration."""

    mission: str = "bimanual"
    """One of ``bimanual`` (mission 2), ``cooperative`` (mission 3), ``uvms`` (mission 1)."""
    name: str = ""
    """Defaults to the file's stem; names the results folder."""
    description: str = ""
    dt_s: float = 0.005
    """Control and integration period [s] (the lab's 5 ms)."""
    duration_s: float = 30.0
    """Simulated time [s]; the run ends earlier once the final action has held for ``hold_s``."""
    hold_s: float = 2.0
    transition_time_s: float = 1.0
    """Duration of the smooth action transitions [s]."""
    seed: int = 0
    solver: SolverConfig = field(default_factory=SolverConfig)
    cell: CellConfig = field(default_factory=CellConfig)
    uvms: UvmsConfig = field(default_factory=UvmsConfig)
    bimanual: BimanualConfig = field(default_factory=BimanualConfig)
    cooperative: CooperativeConfig = field(default_factory=CooperativeConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)
    expect: ExpectConfig = field(default_factory=ExpectConfig)


# --- checking the raw YAML against the schema ---------------------------------------------------


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is list:
        return f"a list of {_type_name(typing.get_args(tp)[0])}"
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(tp, str(tp))


def _check(value, tp, path: str) -> None:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return
        return _check(value, args[0], path)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ScenarioError(f"{path or 'the file'}: expected {_type_name(tp)}, got {value!r}")
        hints = typing.get_type_hints(tp)
        names = {f.name for f in dataclasses.fields(tp)}
        for key, sub in value.items():
            sub_path = f"{path}.{key}" if path else str(key)
            if key not in names:
                raise ScenarioError(
                    f"{sub_path}: unknown field; {path or 'the top level'} has {sorted(names)}"
                )
            _check(sub, hints[key], sub_path)
        return
    if origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{path}: expected {_type_name(tp)}, got {value!r}")
        for i, item in enumerate(value):
            _check(item, typing.get_args(tp)[0], f"{path}[{i}]")
        return
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{path}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{path}: expected a finite number, got {value!r}")
        return
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}: expected an integer, got {value!r}")
        return
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        return
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {value!r}")
        return


def _sanity(s: Scenario) -> None:
    def need(cond: bool, where: str, what: str) -> None:
        if not cond:
            raise ScenarioError(f"{where}: {what}")

    need(s.mission in MISSIONS, "mission", f"expected one of {list(MISSIONS)}, got {s.mission!r}")
    need(
        s.mission in AVAILABLE_MISSIONS,
        "mission",
        f"{s.mission!r} has no diagram in this version (available: {list(AVAILABLE_MISSIONS)})",
    )
    need(0 <= s.seed < 2**32, "seed", f"expected an integer in [0, 2**32), got {s.seed}")
    need(
        _NAME.fullmatch(s.name) is not None and s.name not in (".", ".."),
        "name",
        f"expected a folder name of letters, digits, '_', '-', '.' (at most 100, not starting with '.'), "
        f"got {s.name!r}",
    )
    need(s.dt_s > 0.0, "dt_s", f"must be > 0, got {s.dt_s}")
    need(s.dt_s <= 0.1, "dt_s", f"must be <= 0.1 s for a stable forward-Euler loop, got {s.dt_s}")
    need(s.duration_s > 0.0, "duration_s", f"must be > 0, got {s.duration_s}")
    need(s.duration_s / s.dt_s <= 2e6, "duration_s", "more than 2e6 steps: shorten it or raise dt_s")
    need(s.hold_s >= 0.0, "hold_s", f"must be >= 0, got {s.hold_s}")
    need(s.transition_time_s > 0.0, "transition_time_s", f"must be > 0, got {s.transition_time_s}")
    need(s.solver.lam >= 0.0, "solver.lam", f"must be >= 0, got {s.solver.lam}")
    need(s.solver.threshold > 0.0, "solver.threshold", f"must be > 0, got {s.solver.threshold}")
    need(s.solver.eta >= 0.0, "solver.eta", f"must be >= 0, got {s.solver.eta}")
    need(s.recording.frames_per_second > 0.0, "recording.frames_per_second", "must be > 0")
    need(
        s.expect.goal in GOAL_EXPECTATIONS,
        "expect.goal",
        f"expected one of {[g for g in GOAL_EXPECTATIONS if g]} (or none), got {s.expect.goal!r}",
    )
    need(
        s.expect.goal != "not_reached" or s.expect.because.strip() != "",
        "expect.because",
        'a run expected not to reach its goal says why (e.g. "the workspace task is off (Q6)")',
    )
    if s.expect.safety_active:
        need(
            s.mission in SAFETY_MISSIONS,
            "expect.safety_active",
            f"only missions {list(SAFETY_MISSIONS)} report their safety rows, not {s.mission!r}",
        )
        for i, row in enumerate(s.expect.safety_active):
            problem = safety_row_problem(row)
            need(problem is None, f"expect.safety_active[{i}]", problem or "")
        need(
            len(set(s.expect.safety_active)) == len(s.expect.safety_active),
            "expect.safety_active",
            f"names a row twice: {s.expect.safety_active}",
        )
    if s.mission in ("bimanual", "cooperative"):
        c = s.cell
        for name in ("q0_left_rad", "q0_right_rad"):
            q = getattr(c, name)
            need(len(q) == 7, f"cell.{name}", f"expected 7 joint positions, got {len(q)}")
            bad = [j + 1 for j in range(7) if not _PANDA_RANGE_RAD[0][j] <= q[j] <= _PANDA_RANGE_RAD[1][j]]
            need(not bad, f"cell.{name}", f"joints {bad} are outside the Panda's limits")
        for name in ("object_origin_m", "object_goal_m"):
            need(
                len(getattr(c, name)) == 3,
                f"cell.{name}",
                f"expected 3 coordinates, got {len(getattr(c, name))}",
            )
        need(c.object_length_m > 0.0, "cell.object_length_m", f"must be > 0, got {c.object_length_m}")
        need(
            c.object_length_m < 1.0,
            "cell.object_length_m",
            f"a bar the arms can hold is < 1 m, got {c.object_length_m}",
        )
        _check_joint_limits(c.joint_limits, _PANDA_RANGE_RAD, "cell.joint_limits", need)
        _sanity_cell_plant(c.plant, s.dt_s, need)
        _check_min_altitude(c.min_altitude, "cell.min_altitude", need)
        need(
            c.object_origin_m[2] > 0.0,
            "cell.object_origin_m",
            f"the object must start above the table (z > 0), got z = {c.object_origin_m[2]}",
        )
        need(c.rigid_grasp_gain_1_s >= 0.0, "cell.rigid_grasp_gain_1_s", "must be >= 0")
        for task in ("tool_pose", "object_pose"):
            cfg = getattr(c, task)
            need(cfg.gain_1_s > 0.0, f"cell.{task}.gain_1_s", "must be > 0")
            need(cfg.max_linear_m_s > 0.0, f"cell.{task}.max_linear_m_s", "must be > 0")
            need(cfg.max_angular_rad_s > 0.0, f"cell.{task}.max_angular_rad_s", "must be > 0")
        for tol in ("grasp_tolerance", "goal_tolerance"):
            cfg = getattr(c, tol)
            need(cfg.position_m > 0.0, f"cell.{tol}.position_m", "must be > 0")
            need(cfg.orientation_rad > 0.0, f"cell.{tol}.orientation_rad", "must be > 0")
        need(c.object_goal_m[2] > 0.0, "cell.object_goal_m", "the goal must be above the table (z > 0)")
        for name in ("object_origin_m", "object_goal_m"):
            p = getattr(c, name)
            reach = min(math.dist(p, shoulder) for shoulder in PANDA_SHOULDERS_M)
            need(reach < PANDA_REACH_M, f"cell.{name}", f"{p} is out of both arms' reach")
    if s.mission == "bimanual":
        b = s.bimanual
        need(b.stall_distance_m > 0.0, "bimanual.stall_distance_m", f"must be > 0, got {b.stall_distance_m}")
        need(b.stall_time_s > 0.0, "bimanual.stall_time_s", f"must be > 0, got {b.stall_time_s}")
    if s.mission == "cooperative":
        _sanity_cooperative(s.cooperative, s.dt_s, need)
    if s.mission == "uvms":
        _sanity_uvms(s.uvms, need, s.dt_s)


def _sanity_cell_plant(p: CellPlantConfig, dt_s: float, need) -> None:
    need(
        p.mode in CELL_PLANT_MODES,
        "cell.plant.mode",
        f"expected one of {list(CELL_PLANT_MODES)}, got {p.mode!r}",
    )
    need(p.time_step_s > 0.0, "cell.plant.time_step_s", f"must be > 0, got {p.time_step_s}")
    ratio = dt_s / p.time_step_s
    need(
        abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1,
        "cell.plant.time_step_s",
        f"must divide the control period dt_s = {dt_s} s, got {p.time_step_s}",
    )
    need(p.object_mass_kg > 0.0, "cell.plant.object_mass_kg", f"must be > 0, got {p.object_mass_kg}")
    g = p.joint_controller
    need(g.kp_1_s2 > 0.0, "cell.plant.joint_controller.kp_1_s2", f"must be > 0, got {g.kp_1_s2}")
    need(g.kd_1_s > 0.0, "cell.plant.joint_controller.kd_1_s", f"must be > 0, got {g.kd_1_s}")
    need(g.ki_1_s3 >= 0.0, "cell.plant.joint_controller.ki_1_s3", f"must be >= 0, got {g.ki_1_s3}")
    for name in ("stiffness_N_m", "stiffness_N_m_rad"):
        need(
            getattr(p.grip, name) > 0.0,
            f"cell.plant.grip.{name}",
            f"must be > 0, got {getattr(p.grip, name)}",
        )
    for name in ("damping_N_s_m", "damping_N_m_s_rad"):
        need(
            getattr(p.grip, name) >= 0.0,
            f"cell.plant.grip.{name}",
            f"must be >= 0, got {getattr(p.grip, name)}",
        )


def _sanity_cooperative(c: CooperativeConfig, dt_s: float, need) -> None:
    need(c.mu0 > 0.0, "cooperative.mu0", f"must be > 0 (it keeps the weights positive), got {c.mu0}")
    need(c.rigid_gain_1_s >= 0.0, "cooperative.rigid_gain_1_s", f"must be >= 0, got {c.rigid_gain_1_s}")
    need(
        c.rigid_gain_1_s * dt_s < 1.0,
        "cooperative.rigid_gain_1_s",
        f"gain x dt_s must be < 1 for a stable correction, got {c.rigid_gain_1_s * dt_s}",
    )
    need(c.correction_max_linear_m_s > 0.0, "cooperative.correction_max_linear_m_s", "must be > 0")
    need(c.correction_max_angular_rad_s > 0.0, "cooperative.correction_max_angular_rad_s", "must be > 0")
    need(c.stall_distance_m > 0.0, "cooperative.stall_distance_m", "must be > 0")
    need(c.stall_time_s > 0.0, "cooperative.stall_time_s", "must be > 0")
    b = c.broker
    need(b.delay_periods >= 0, "cooperative.broker.delay_periods", f"must be >= 0, got {b.delay_periods}")
    need(
        b.delay_periods <= 1000,
        "cooperative.broker.delay_periods",
        f"expected at most 1000 control periods, got {b.delay_periods}",
    )
    # The correction closes a loop through the link: e(k+1) = e(k) - k dt e(k - d) is stable
    # only for k dt < 2 sin(pi / (2 (2 d + 1))).
    d = b.delay_periods
    bound = 2.0 * math.sin(math.pi / (2.0 * (2 * d + 1)))
    kdt = c.rigid_gain_1_s * dt_s
    if not kdt < bound:
        stable = (n for n in range(0, 1001) if kdt < 2.0 * math.sin(math.pi / (2.0 * (2 * n + 1))))
        largest = max(stable, default=None)
        need(
            False,
            "cooperative.broker.delay_periods",
            f"{d} periods makes the correction unstable: cooperative.rigid_gain_1_s x dt_s = "
            f"{c.rigid_gain_1_s:g} x {dt_s:g} = {kdt:.4g} must be < 2 sin(pi / (2 (2 d + 1))) = {bound:.4g}"
            + (f" (at this gain at most {largest} periods)" if largest is not None else ""),
        )
    need(
        0.0 <= b.loss_probability < 1.0,
        "cooperative.broker.loss_probability",
        f"must be in [0, 1), got {b.loss_probability}",
    )
    need(b.timeout_s > 0.0, "cooperative.broker.timeout_s", f"must be > 0, got {b.timeout_s}")
    need(
        math.floor(b.timeout_s / dt_s + 1e-9) >= 2 * d + 3,
        "cooperative.broker.timeout_s",
        f"must cover the round trip of the delay and a step ({2 * d + 3} x {dt_s} s = "
        f"{(2 * d + 3) * dt_s:.4g} s), else the agents never move, got {b.timeout_s}",
    )
    need(b.stop_time_s > 0.0, "cooperative.broker.stop_time_s", f"must be > 0, got {b.stop_time_s}")
    for name in ("outages_s", "left_outages_s", "right_outages_s"):
        for i, window in enumerate(getattr(b, name)):
            need(
                len(window) == 2 and window[0] < window[1],
                f"cooperative.broker.{name}[{i}]",
                f"expected [t_start, t_end] with t_start < t_end [s], got {window}",
            )


def _sanity_uvms_plant(p: UvmsPlantConfig, dt_s: float, need) -> None:
    """The dynamic mode's parameters (checked in either mode: a file stays valid when its mode changes)."""
    import numpy as np

    from controllers.hydrodynamics import added_mass_split
    from controllers.thrust_allocation import actuated_rank, allocation_matrix

    where = "uvms.plant"
    need(
        p.mode in ("kinematic", "dynamic"), f"{where}.mode", f"expected kinematic or dynamic, got {p.mode!r}"
    )
    need(p.time_step_s > 0.0, f"{where}.time_step_s", f"must be > 0, got {p.time_step_s}")
    ratio = dt_s / p.time_step_s
    need(
        abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1,
        f"{where}.time_step_s",
        f"must divide the control period dt_s = {dt_s:g} s, got {p.time_step_s:g}",
    )
    h = p.hull
    need(h.mass_kg > 0.0, f"{where}.hull.mass_kg", f"must be > 0, got {h.mass_kg}")
    for name in ("linear_damping", "quadratic_damping", "added_mass"):
        values = getattr(h, name)
        need(
            len(values) == 6, f"{where}.hull.{name}", f"expected 6 values (angular first), got {len(values)}"
        )
        bad = [i for i, c in enumerate(values) if not c >= 0.0]
        need(not bad, f"{where}.hull.{name}", f"entries {bad} must be >= 0, got {values}")
    ratio_lag = added_mass_split(np.asarray(h.added_mass)).lag_ratio(h.mass_kg)
    need(
        ratio_lag < 0.9,
        f"{where}.hull.added_mass",
        f"the translational added masses differ by too much for the lagged treatment "
        f"(max residual / (mass + min) = {ratio_lag:.2f}, must be < 0.9)",
    )
    need(
        abs(h.net_weight_in_water_n) <= 0.2 * h.mass_kg * 9.81,
        f"{where}.hull.net_weight_in_water_n",
        f"a near-neutral vehicle: at most 20 % of the hull's weight, got {h.net_weight_in_water_n}",
    )
    n = len(p.thrusters)
    need(n >= 6, f"{where}.thrusters", f"need at least 6 thrusters for 6 DOF, got {n}")
    for i, t in enumerate(p.thrusters):
        tw = f"{where}.thrusters[{i}]"
        need(len(t.position_m) == 3, f"{tw}.position_m", f"expected [x, y, z] [m], got {t.position_m}")
        need(len(t.direction) == 3, f"{tw}.direction", f"expected [x, y, z], got {t.direction}")
        need(len(t.direction) != 3 or math.hypot(*t.direction) > 1e-9, f"{tw}.direction", "must not be zero")
        need(t.max_thrust_n > 0.0, f"{tw}.max_thrust_n", f"must be > 0, got {t.max_thrust_n}")
    B = allocation_matrix(
        [t.position_m for t in p.thrusters],
        [t.direction for t in p.thrusters],
        [t.moment_ratio_m for t in p.thrusters],
    )
    rank = actuated_rank(B)
    need(rank == 6, f"{where}.thrusters", f"the layout actuates only {rank} of the hull's 6 DOF")
    c = p.controller
    for name in ("vehicle_kp_1_s", "vehicle_ki_1_s2", "arm_kp_1_s", "arm_ki_1_s2", "landed_ramp_s"):
        need(getattr(c, name) > 0.0, f"{where}.controller.{name}", f"must be > 0, got {getattr(c, name)}")
    for name in ("landed_press_n", "landed_hold_kp_1_s2", "landed_hold_kd_1_s", "landed_heave_kd_1_s"):
        need(getattr(c, name) >= 0.0, f"{where}.controller.{name}", f"must be >= 0, got {getattr(c, name)}")
    need(
        (max(c.landed_hold_kd_1_s, c.landed_heave_kd_1_s) + c.vehicle_kp_1_s) * p.time_step_s < 0.5
        and c.landed_hold_kp_1_s2 * p.time_step_s**2 < 0.1,
        f"{where}.controller.landed_hold_kp_1_s2",
        "the landed attitude hold is too stiff for the plant's time step (kd h < 0.5, kp h^2 < 0.1)",
    )
    st = p.settle
    for name in ("max_speed_m_s", "max_rate_rad_s", "dwell_s"):
        need(getattr(st, name) > 0.0, f"{where}.settle.{name}", f"must be > 0, got {getattr(st, name)}")
    need(
        0.0 < st.min_load_fraction <= 1.0,
        f"{where}.settle.min_load_fraction",
        f"must be in (0, 1], got {st.min_load_fraction}",
    )
    need(
        c.arm_kp_1_s * p.time_step_s < 0.5,
        f"{where}.controller.arm_kp_1_s",
        f"kp x time_step_s must be < 0.5 for a stable discrete loop, got {c.arm_kp_1_s * p.time_step_s:g}",
    )


def _sanity_uvms(u: UvmsConfig, need, dt_s: float = 0.005) -> None:
    need(len(u.eta0) == 6, "uvms.eta0", f"expected 6 values [x, y, z, roll, pitch, yaw], got {len(u.eta0)}")
    need(
        len(u.navigation_goal) == 6,
        "uvms.navigation_goal",
        f"expected 6 values, got {len(u.navigation_goal)}",
    )
    need(len(u.q0_rad) == 7, "uvms.q0_rad", f"expected 7 joint positions, got {len(u.q0_rad)}")
    lo, hi = _ROBUST_ARM_RANGE_RAD
    bad = [j + 1 for j in range(7) if not lo[j] <= u.q0_rad[j] <= hi[j]]
    need(not bad, "uvms.q0_rad", f"joints {bad} are outside the arm's limits")
    need(u.navigation_tolerance.position_m > 0.0, "uvms.navigation_tolerance.position_m", "must be > 0")
    need(
        u.navigation_tolerance.orientation_rad > 0.0,
        "uvms.navigation_tolerance.orientation_rad",
        "must be > 0",
    )
    need(len(u.current_m_s) == 3, "uvms.current_m_s", f"expected 3 components, got {len(u.current_m_s)}")
    need(u.altimeter.rate_hz > 0.0, "uvms.altimeter.rate_hz", "must be > 0")
    need(u.altimeter.noise_std_m >= 0.0, "uvms.altimeter.noise_std_m", "must be >= 0")
    need(
        0.0 <= u.altimeter.dropout_probability < 1.0,
        "uvms.altimeter.dropout_probability",
        "must be in [0, 1)",
    )
    alt = u.altimeter
    need(alt.outage_mode in ("none", "nan"), "uvms.altimeter.outage_mode", "must be one of ['none', 'nan']")
    for i, w in enumerate(alt.outages_s):
        where = f"uvms.altimeter.outages_s[{i}]"
        need(len(w) == 2, where, f"expected [t_start_s, t_end_s], got {w}")
        need(len(w) != 2 or 0.0 <= w[0] < w[1], where, f"need 0 <= t_start_s < t_end_s, got {w}")
    need(
        alt.max_age_s > 1.0 / alt.rate_hz,
        "uvms.altimeter.max_age_s",
        f"must be > the sample period 1/rate_hz = {1.0 / alt.rate_hz:g} s",
    )
    need(
        0.0 <= alt.hold_ramp_in_s <= alt.max_age_s - 1.0 / alt.rate_hz + 1e-9,
        "uvms.altimeter.hold_ramp_in_s",
        f"must be in [0, max_age_s - 1/rate_hz] = [0, {alt.max_age_s - 1.0 / alt.rate_hz:g}] s"
        " (a reading is never distrusted between two samples)",
    )
    need(alt.hold_ramp_out_s >= 0.0, "uvms.altimeter.hold_ramp_out_s", "must be >= 0")
    _check_min_altitude(u.min_altitude, "uvms.min_altitude", need)
    need(u.min_altitude.h_min_m > 0.0, "uvms.min_altitude.h_min_m", "must be > 0 above the seabed")
    _check_joint_limits(u.joint_limits, _ROBUST_ARM_RANGE_RAD, "uvms.joint_limits", need)
    need(u.vehicle_pose.gain_1_s > 0.0, "uvms.vehicle_pose.gain_1_s", "must be > 0")
    need(
        u.plan in ("complete", "navigation", "landing"),
        "uvms.plan",
        f"expected complete, navigation or landing, got {u.plan!r}",
    )
    _sanity_uvms_world(u, need)
    _sanity_uvms_plant(u.plant, dt_s, need)
    ha = u.horizontal_attitude
    need(
        0.0 < ha.buffer_rad <= ha.max_rad, "uvms.horizontal_attitude.buffer_rad", "need 0 < buffer <= max_rad"
    )
    need(ha.beyond_rad >= 0.0, "uvms.horizontal_attitude.beyond_rad", "must be >= 0")
    need(
        math.acos(math.cos(u.navigation_goal[3]) * math.cos(u.navigation_goal[4]))
        < ha.max_rad - ha.buffer_rad,
        "uvms.navigation_goal",
        "the waypoint's roll and pitch must keep the tilt below horizontal_attitude.max_rad - buffer_rad",
    )
    al = u.alignment
    need(al.gain_1_s >= 0.0, "uvms.alignment.gain_1_s", "must be >= 0")
    need(al.max_rate_rad_s > 0.0, "uvms.alignment.max_rate_rad_s", "must be > 0")
    need(al.min_rate_rad_s >= 0.0, "uvms.alignment.min_rate_rad_s", "must be >= 0")
    need(al.floor_full_rad > 0.0, "uvms.alignment.floor_full_rad", "must be > 0")
    la = u.landing
    need(
        -0.1 <= la.target_clearance_m <= 0.0,
        "uvms.landing.target_clearance_m",
        f"must be in [-0.1, 0] m (at or just below contact), got {la.target_clearance_m}",
    )
    need(la.gain_1_s > 0.0, "uvms.landing.gain_1_s", "must be > 0")
    need(la.max_speed_m_s > 0.0, "uvms.landing.max_speed_m_s", "must be > 0")
    need(
        la.gate_closed_rad > la.gate_open_rad >= 0.0,
        "uvms.landing.gate_closed_rad",
        "need gate_closed_rad > gate_open_rad >= 0",
    )
    need(la.aligned_tolerance_rad > 0.0, "uvms.landing.aligned_tolerance_rad", "must be > 0")
    need(la.settled_drift_m_s > 0.0, "uvms.landing.settled_drift_m_s", "must be > 0")
    need(la.hold_gain_1_s > 0.0, "uvms.landing.hold_gain_1_s", "must be > 0")
    need(
        la.attitude in ("waypoint", "seabed"),
        "uvms.landing.attitude",
        f"expected waypoint or seabed, got {la.attitude!r}",
    )
    ws = u.workspace
    need(
        0.0 < ws.buffer_m < ws.max_distance_m, "uvms.workspace.buffer_m", "need 0 < buffer_m < max_distance_m"
    )
    need(ws.max_distance_m < 1.29, "uvms.workspace.max_distance_m", "must be below the arm's reach, 1.29 m")
    need(ws.beyond_m >= 0.0, "uvms.workspace.beyond_m", "must be >= 0")
    need(ws.gate_band_m > 0.0, "uvms.workspace.gate_band_m", "must be > 0")
    need(u.drift_observer.time_constant_s > 0.0, "uvms.drift_observer.time_constant_s", "must be > 0")
    need(u.tool_pose.gain_1_s > 0.0, "uvms.tool_pose.gain_1_s", "must be > 0")
    need(u.tool_pose.max_linear_m_s > 0.0, "uvms.tool_pose.max_linear_m_s", "must be > 0")
    need(u.tool_tolerance.position_m > 0.0, "uvms.tool_tolerance.position_m", "must be > 0")
    need(u.tool_tolerance.orientation_rad > 0.0, "uvms.tool_tolerance.orientation_rad", "must be > 0")
    for name in ("eta0", "navigation_goal"):
        eta = getattr(u, name)
        need(
            abs(eta[4]) < math.pi / 2 - 0.1,
            f"uvms.{name}",
            "pitch must stay away from +-pi/2 (roll-pitch-yaw singularity)",
        )
        _check_above_seabed(
            eta[:3], f"uvms.{name}", need, clearance_m=_HULL_BOTTOM_DEPTH_M, terrain=uvms_terrain(u)
        )


def _sanity_uvms_world(u: UvmsConfig, need) -> None:
    """The contact, the range beams and the terrain's ridges."""
    from diagrams.plants.hull_sensors import beam_origin_error

    c = u.contact
    need(
        c.friction_coefficient >= 0.0,
        "uvms.contact.friction_coefficient",
        f"must be >= 0, got {c.friction_coefficient}",
    )
    need(
        c.submerged_weight_n >= 0.0,
        "uvms.contact.submerged_weight_n",
        f"must be >= 0, got {c.submerged_weight_n}",
    )
    need(
        c.linear_drag_n_s_m > 0.0, "uvms.contact.linear_drag_n_s_m", f"must be > 0, got {c.linear_drag_n_s_m}"
    )
    need(
        0.0 < c.tolerance_m <= 0.01,
        "uvms.contact.tolerance_m",
        f"must be in (0, 0.01] m, got {c.tolerance_m}",
    )
    rb = u.range_beams
    need(
        len(rb.beams) >= 3,
        "uvms.range_beams.beams",
        f"need at least 3 beams for a plane, got {len(rb.beams)}",
    )
    for i, b in enumerate(rb.beams):
        where = f"uvms.range_beams.beams[{i}]"
        need(len(b.origin_m) == 3, f"{where}.origin_m", f"expected [x, y, z] [m], got {b.origin_m}")
        why = beam_origin_error(b.origin_m)
        need(why is None, f"{where}.origin_m", f"the beam must start on the hull's bottom face: {why}")
        need(b.rate_hz > 0.0, f"{where}.rate_hz", f"must be > 0, got {b.rate_hz}")
        need(
            rb.max_age_s > 1.0 / b.rate_hz if b.rate_hz > 0.0 else True,
            "uvms.range_beams.max_age_s",
            f"must be > beam {i}'s sample period 1/rate_hz = {1.0 / b.rate_hz:g} s",
        )
    need(rb.noise_std_m >= 0.0, "uvms.range_beams.noise_std_m", f"must be >= 0, got {rb.noise_std_m}")
    for i, r in enumerate(u.terrain.ridges):
        where = f"uvms.terrain.ridges[{i}]"
        need(r.width_m > 0.0, f"{where}.width_m", f"must be > 0, got {r.width_m}")
        need(abs(r.height_m) <= 3.0, f"{where}.height_m", f"expected at most 3 m, got {r.height_m}")
        need(len(r.point_m) == 2, f"{where}.point_m", f"expected [x, y] [m], got {r.point_m}")


def uvms_terrain(u: UvmsConfig):
    """The seabed of a scenario: the lab's, with ``u.terrain.ridges`` added."""
    from diagrams.plants.terrain import Ridge, Terrain

    ridges = tuple(Ridge(r.height_m, r.width_m, tuple(r.point_m), r.direction_rad) for r in u.terrain.ridges)
    return Terrain(ridges=ridges)


def _check_above_seabed(p_W, where: str, need, clearance_m: float = 0.0, terrain=None) -> None:
    """``p_W`` [m] over the modelled seabed (its x, y range), ``clearance_m`` above the terrain
    (default: the lab's) and below the surface."""
    from diagrams.plants.terrain import Terrain
    from diagrams.plants.uvms import SEABED_X_RANGE_M, SEABED_Y_RANGE_M

    (x0, x1), (y0, y1) = SEABED_X_RANGE_M, SEABED_Y_RANGE_M
    x, y, z = p_W
    need(
        x0 <= x <= x1 and y0 <= y <= y1,
        where,
        f"({x}, {y}) is outside the seabed: expected x in [{x0}, {x1}] m and y in [{y0}, {y1}] m",
    )
    h = float((terrain or Terrain()).height_m(x, y))
    need(
        z > h + clearance_m,
        where,
        f"z = {z} m is {'under' if z <= h else 'too close to'} the seabed (at z = {h:.3f} m there); "
        f"expected z > {h + clearance_m:.3f} m",
    )
    need(z < 0.0, where, f"z = {z} m is above the sea surface (z = 0)")


def _check_joint_limits(cfg: JointLimitsConfig, ranges, where: str, need) -> None:
    """Positive buffer, gain and rate; the two buffers of a joint must not cross (the lower
    limit's safe edge ``q_min + buffer`` above the upper one's ``q_max - buffer``)."""
    need(cfg.buffer_rad > 0.0, f"{where}.buffer_rad", f"must be > 0 (an empty buffer), got {cfg.buffer_rad}")
    width = [hi - lo for lo, hi in zip(*ranges, strict=True)]
    j = min(range(len(width)), key=width.__getitem__)
    need(
        2.0 * cfg.buffer_rad < width[j],
        f"{where}.buffer_rad",
        f"expected < {width[j] / 2:.4f} rad: joint {j + 1}'s range is {width[j]:.4f} rad, so the buffers "
        f"cross (lower limit + buffer above upper limit - buffer), got {cfg.buffer_rad}",
    )
    need(cfg.gain_1_s > 0.0, f"{where}.gain_1_s", f"must be > 0, got {cfg.gain_1_s}")
    need(cfg.max_rate_rad_s > 0.0, f"{where}.max_rate_rad_s", f"must be > 0, got {cfg.max_rate_rad_s}")
    need(cfg.aim_beyond_rad >= 0.0, f"{where}.aim_beyond_rad", f"must be >= 0, got {cfg.aim_beyond_rad}")
    need(
        2.0 * (cfg.buffer_rad + cfg.aim_beyond_rad) < width[j],
        f"{where}.aim_beyond_rad",
        f"expected buffer + aim_beyond < {width[j] / 2:.4f} rad (half of joint {j + 1}'s range), "
        f"got {cfg.buffer_rad} + {cfg.aim_beyond_rad}",
    )


def _check_min_altitude(cfg: MinAltitudeConfig, where: str, need) -> None:
    need(cfg.h_min_m >= 0.0, f"{where}.h_min_m", f"must be >= 0, got {cfg.h_min_m}")
    need(cfg.buffer_m > 0.0, f"{where}.buffer_m", f"must be > 0 (an empty buffer), got {cfg.buffer_m}")
    need(cfg.gain_1_s > 0.0, f"{where}.gain_1_s", f"must be > 0, got {cfg.gain_1_s}")
    need(cfg.max_speed_m_s > 0.0, f"{where}.max_speed_m_s", f"must be > 0, got {cfg.max_speed_m_s}")
    need(cfg.aim_beyond_m >= 0.0, f"{where}.aim_beyond_m", f"must be >= 0, got {cfg.aim_beyond_m}")


MAX_SCENARIO_BYTES = 1_000_000
"""A scenario file is a few kB; anything over 1 MB is refused before it is read or parsed."""
MAX_YAML_NODES = 20_000
"""Nodes of the YAML document with every alias expanded (a YAML bomb expands to billions)."""


def _expanded_size(node, sizes: dict, open_: set) -> int:
    """Number of nodes of ``node`` with aliases expanded, without expanding them (memoised on
    identity, so shared anchors cost nothing); a node inside itself is a recursive alias."""
    key = id(node)
    if key in sizes:
        return sizes[key]
    if key in open_:
        raise ScenarioError("a YAML alias refers to itself (recursive anchor)")
    open_.add(key)
    if isinstance(node, yaml.MappingNode):
        children = [n for pair in node.value for n in pair]
    elif isinstance(node, yaml.SequenceNode):
        children = node.value
    else:
        children = []
    total = 1
    for child in children:
        total += _expanded_size(child, sizes, open_)
        if total > MAX_YAML_NODES:
            raise ScenarioError(
                f"the YAML expands to more than {MAX_YAML_NODES} nodes (aliases of aliases: a YAML bomb?); "
                "a scenario is a few hundred"
            )
    open_.discard(key)
    sizes[key] = total
    return total


def _read_text(path: Path) -> str:
    """The file's text: a regular file of at most ``MAX_SCENARIO_BYTES``, UTF-8."""
    if not path.exists():
        raise ScenarioError("no such scenario file")
    if path.is_dir():
        raise ScenarioError("is a directory; expected a scenario file (YAML)")
    if not path.is_file():
        raise ScenarioError("is not a regular file; expected a scenario file (YAML)")
    try:
        size = path.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"is {size} bytes; a scenario file is at most {MAX_SCENARIO_BYTES} bytes (refused unread)"
            )
        with path.open("rb") as f:
            data = f.read(MAX_SCENARIO_BYTES + 1)
    except OSError as e:
        raise ScenarioError(f"cannot be read: {e.strerror or e}") from None
    if len(data) > MAX_SCENARIO_BYTES:  # it grew after the stat
        raise ScenarioError(f"is over {MAX_SCENARIO_BYTES} bytes; refused")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise ScenarioError(
            f"is not UTF-8 text: byte 0x{data[e.start]:02x} at line {line} (offset {e.start}); "
            "save the file as UTF-8"
        ) from None
    return text


def _parse(text: str):
    """The YAML document as plain Python values, refusing bombs, recursion and deep nesting."""
    loader = _Yaml12Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, {}, set())
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        context = ""
        if e.problem and e.context and e.context_mark is not None:
            context = f" ({e.context} at line {e.context_mark.line + 1})"
        raise ScenarioError(f"not valid YAML: {e.problem or e.context}{where}{context}") from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"not valid YAML: {e}".replace("\n", " ")) from None
    except RecursionError:
        raise ScenarioError("not a scenario: the YAML is nested too deeply") from None
    finally:
        loader.dispose()


def check_sanity(scenario: Scenario) -> None:
    """The physical checks of a loaded file, for a scenario made in code (raises ``ScenarioError``)."""
    _sanity(scenario)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file; raises :class:`ScenarioError` naming file and field.

    Refused before parsing: a missing path, a directory, a file over ``MAX_SCENARIO_BYTES``, text
    that is not UTF-8. Then the YAML (safe loader: plain values only, no object construction;
    aliases expanding beyond ``MAX_YAML_NODES`` refused), checked against the schema, loaded with
    ``yaml_load_typed`` and checked for physical sanity. ``mission`` is required.
    """
    path = Path(path)
    try:
        text = _read_text(path)
        raw = _parse(text)
        if raw is None:
            raise ScenarioError(f"the file is empty; mission: required, one of {list(MISSIONS)}")
        _check(raw, Scenario, "")
        if "mission" not in raw:
            raise ScenarioError(f"mission: required (the file names none), one of {list(MISSIONS)}")
        scenario = yaml_load_typed(schema=Scenario, data=text)
        if not scenario.name:
            scenario.name = path.stem
        _sanity(scenario)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}".replace("\n", " ")) from None
    except Exception as e:  # Drake's loader: keep its message, name the file
        raise ScenarioError(f"{path}: {type(e).__name__}: {e}".replace("\n", " ")) from None
    return scenario
