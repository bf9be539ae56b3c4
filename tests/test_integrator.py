"""The kinematic integrator against closed-form motions, stepped alone and inside a Drake Simulator.

UVMS (``VehicleArmCommandMap``, ``ydot = [qdot(7); omega_V; v_V]``, the vehicle twist in V):

* a constant body twist ``xi = (omega_V, v_V)`` has the exact solution ``X_WV(t) = X_WV(0) exp(t xi^)``;
* forward Euler with a renormalised quaternion turns the vehicle by ``2 atan(|w| dt / 2)`` about the
  same body axis each step, so its rotation error after ``T`` is ``N (|w| dt - 2 atan(|w| dt / 2))
  <= T |w|^3 dt^2 / 12`` (second order), and its position is the left Riemann sum of
  ``p_dot = R(t) v_V``, whose error is at most ``(dt / 2) T max|R [w]x v| = (dt / 2) T |w x v|``
  (first order), plus what the rotation error moves: ``<= T |v| * T |w|^3 dt^2 / 12``.
  Its leading term is ``(dt / 2) |(R(T) - R(0)) v_V|``, so halving dt halves the error.

Panda cell (``JointCommandMap``): only the arm joints move, the object's floating joint stays put.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.plants.panda_cell import ARMS, PANDA_Q0_RAD, make_panda_cell
from diagrams.plants.uvms import ETA0, ROBUST_ARM_Q0_RAD, make_uvms
from diagrams.systems.command_map import JointCommandMap, VehicleArmCommandMap
from diagrams.systems.integrator import KinematicIntegrator
from diagrams.systems.plant_view import PlantView
from tests.reference import hat, se3_exp

T_S = 1.0
DT_S = 0.005
OMEGA_V = np.array([0.1, -0.2, 0.4])  # rad/s, in the vehicle frame
V_V = np.array([0.5, 0.2, -0.1])  # m/s, velocity of the vehicle origin, in the vehicle frame
QDOT_ARM = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2, -0.15])  # rad/s


# ----- independent SE(3) helpers (numpy only) ---------------------------------------------------
def expm_series(A: np.ndarray, terms: int = 40) -> np.ndarray:
    out, term = np.eye(len(A)), np.eye(len(A))
    for k in range(1, terms):
        term = term @ A / k
        out = out + term
    return out


def rotation_angle(R: np.ndarray) -> float:
    """Angle of R [rad], accurate for small angles (atan2 of sin and cos)."""
    axial = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return math.atan2(0.5 * np.linalg.norm(axial), 0.5 * (np.trace(R) - 1.0))


def quat_to_R(wxyz) -> np.ndarray:
    w, x, y, z = np.asarray(wxyz) / np.linalg.norm(wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_se3_exp_matches_the_matrix_series():
    A = np.zeros((4, 4))
    A[:3, :3], A[:3, 3] = hat(OMEGA_V), V_V
    np.testing.assert_allclose(se3_exp(OMEGA_V, V_V), expm_series(A), atol=1e-14)


# ----- fixtures ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def uvms():
    return make_uvms()


@pytest.fixture(scope="module")
def uvms_map(uvms):
    return VehicleArmCommandMap(
        uvms.plant, uvms.vehicle_body, uvms.arm_velocity_indices, uvms.vehicle_velocity_indices
    )


@pytest.fixture(scope="module")
def cell():
    return make_panda_cell()


def simulate_constant(plant, command_map, q0, ydot, dt, t_final=T_S) -> np.ndarray:
    """The integrator fed by a ``ConstantVectorSource`` in a Simulator; its state at ``t_final``."""
    builder = DiagramBuilder()
    integrator = builder.AddSystem(KinematicIntegrator(plant, command_map, q0, dt))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(ydot, dtype=float)))
    builder.Connect(source.get_output_port(), integrator.GetInputPort("ydot"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(t_final)
    context = integrator.GetMyContextFromRoot(simulator.get_context())
    # The output port is the state: check both agree.
    q_out = integrator.GetOutputPort("q").Eval(context)
    q_state = context.get_discrete_state_vector().CopyToVector()
    np.testing.assert_array_equal(q_out, q_state)
    return q_state


def vehicle_pose(uvms, q) -> np.ndarray:
    qv = q[uvms.vehicle_position_indices]
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = quat_to_R(qv[:4]), qv[4:]
    return X


def pose_errors(X, X_ref) -> tuple[float, float]:
    return rotation_angle(X_ref[:3, :3].T @ X[:3, :3]), float(np.linalg.norm(X[:3, 3] - X_ref[:3, 3]))


# ----- UVMS ----------------------------------------------------------------------------------------
def test_constant_body_twist_matches_the_exponential_within_the_euler_bound(uvms, uvms_map):
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    ydot = np.concatenate([QDOT_ARM, OMEGA_V, V_V])
    X0 = vehicle_pose(uvms, q0)
    X_exact = X0 @ se3_exp(T_S * OMEGA_V, T_S * V_V)

    errors = {}
    for dt in (DT_S, DT_S / 2):
        q = simulate_constant(uvms.plant, uvms_map, q0, ydot, dt)
        errors[dt] = pose_errors(vehicle_pose(uvms, q), X_exact)
        # The arm integrates independently of the vehicle: q += N dt qdot.
        np.testing.assert_allclose(
            q[uvms.arm_position_indices], ROBUST_ARM_Q0_RAD + T_S * QDOT_ARM, rtol=0, atol=1e-12
        )

    w, v = np.linalg.norm(OMEGA_V), np.linalg.norm(V_V)
    for dt, (e_rad, e_m) in errors.items():
        rot_bound = T_S * w**3 * dt**2 / 12.0
        pos_bound = 0.5 * dt * T_S * np.linalg.norm(np.cross(OMEGA_V, V_V)) + T_S * v * rot_bound
        exact_rad = T_S / dt * (w * dt - 2.0 * math.atan(w * dt / 2.0))
        assert e_rad <= rot_bound + 1e-12, (dt, e_rad, rot_bound)
        assert e_rad == pytest.approx(exact_rad, rel=1e-3, abs=1e-12)
        assert e_m <= pos_bound, (dt, e_m, pos_bound)
        # ... and the error is really the first-order term, not a lucky cancellation.
        leading = 0.5 * dt * np.linalg.norm((X_exact[:3, :3] - X0[:3, :3]) @ V_V)
        assert 0.9 * leading <= e_m <= 1.1 * leading, (dt, e_m, leading)
    ratio_m = errors[DT_S][1] / errors[DT_S / 2][1]
    assert 1.9 <= ratio_m <= 2.1, ratio_m
    ratio_rad = errors[DT_S][0] / errors[DT_S / 2][0]
    assert 3.9 <= ratio_rad <= 4.1, ratio_rad  # the rotation error is second order


def test_body_twist_is_expressed_in_the_vehicle_frame(uvms, uvms_map):
    """A surge command moves the vehicle along its own x axis (R_WV[:, 0]), not world x."""
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    ydot = np.zeros(13)
    ydot[10] = 1.0  # vx_V
    q = simulate_constant(uvms.plant, uvms_map, q0, ydot, DT_S)
    X0 = vehicle_pose(uvms, q0)
    np.testing.assert_allclose(q[uvms.vehicle_position_indices[4:]], X0[:3, 3] + T_S * X0[:3, 0], atol=1e-12)
    ydot = np.zeros(13)
    ydot[9] = 0.3  # wz_V: yaw about the vehicle's own z axis
    q = simulate_constant(uvms.plant, uvms_map, q0, ydot, DT_S)
    R = vehicle_pose(uvms, q)[:3, :3]
    R_exact = X0[:3, :3] @ se3_exp(np.array([0.0, 0.0, 0.3 * T_S]), np.zeros(3))[:3, :3]
    assert rotation_angle(R_exact.T @ R) < 1e-6
    np.testing.assert_allclose(q[uvms.vehicle_position_indices[4:]], X0[:3, 3], atol=1e-15)


def test_pure_translation_is_exact(uvms, uvms_map):
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    ydot = np.concatenate([np.zeros(7), np.zeros(3), V_V])
    q = simulate_constant(uvms.plant, uvms_map, q0, ydot, DT_S)
    X0 = vehicle_pose(uvms, q0)
    np.testing.assert_allclose(
        q[uvms.vehicle_position_indices[4:]], X0[:3, 3] + T_S * X0[:3, :3] @ V_V, atol=1e-12
    )
    np.testing.assert_allclose(
        q[uvms.vehicle_position_indices[:4]], q0[uvms.vehicle_position_indices[:4]], atol=1e-15
    )
    np.testing.assert_array_equal(q[uvms.arm_position_indices], q0[uvms.arm_position_indices])


def test_quaternion_stays_unit_and_arm_steps_are_exact(uvms, uvms_map):
    """Stepping by hand: |quat| = 1 to 1e-12 after every step, arm q += dt qdot exactly."""
    integrator = KinematicIntegrator(uvms.plant, uvms_map, uvms.positions(ETA0, ROBUST_ARM_Q0_RAD), DT_S)
    rng = np.random.default_rng(7)
    q = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    arm, quat = uvms.arm_position_indices, uvms.vehicle_position_indices[:4]
    for k in range(400):
        ydot = np.concatenate([rng.uniform(-1, 1, 7), rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3)])
        q_next = integrator.step(q, ydot, k * DT_S)
        assert abs(np.linalg.norm(q_next[quat]) - 1.0) <= 1e-12
        np.testing.assert_array_equal(q_next[arm], q[arm] + DT_S * ydot[:7])
        q = q_next


def test_simulator_matches_manual_steps(uvms, uvms_map):
    """AdvanceTo(1 s) at dt = 5 ms performs exactly the 200 updates at t = 0, dt, ..., 1 - dt."""
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    ydot = np.concatenate([QDOT_ARM, OMEGA_V, V_V])
    integrator = KinematicIntegrator(uvms.plant, uvms_map, q0, DT_S)
    q = q0.copy()
    for k in range(round(T_S / DT_S)):
        q = integrator.step(q, ydot, k * DT_S)
    np.testing.assert_allclose(simulate_constant(uvms.plant, uvms_map, q0, ydot, DT_S), q, rtol=0, atol=1e-14)


def test_integrator_rejects_bad_arguments(uvms, uvms_map):
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    with pytest.raises(ValueError, match="dt"):
        KinematicIntegrator(uvms.plant, uvms_map, q0, 0.0)
    with pytest.raises(ValueError, match="dt"):
        KinematicIntegrator(uvms.plant, uvms_map, q0, -0.005)
    with pytest.raises(ValueError, match="q0"):
        KinematicIntegrator(uvms.plant, uvms_map, q0[:-1], DT_S)


def test_disturbance_adds_a_world_velocity(uvms, uvms_map):
    """A disturbance is a plant velocity: [0; v_W] drifts the vehicle along world axes."""
    q0 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    current = np.zeros(uvms.num_velocities)
    current[uvms.vehicle_velocity_indices[3:]] = [0.2, -0.1, 0.0]
    integrator = KinematicIntegrator(uvms.plant, uvms_map, q0, DT_S, disturbance=lambda q, t: current)
    q = q0.copy()
    for k in range(200):
        q = integrator.step(q, np.zeros(13), k * DT_S)
    np.testing.assert_allclose(
        q[uvms.vehicle_position_indices[4:]],
        q0[uvms.vehicle_position_indices[4:]] + [0.2, -0.1, 0.0],
        atol=1e-12,
    )


# ----- Panda cell ----------------------------------------------------------------------------------
def cell_map(cell):
    return JointCommandMap(cell.plant, np.concatenate([cell.arm_velocity_indices(arm) for arm in ARMS]))


def cell_q0(cell):
    from pydrake.math import RigidTransform, RollPitchYaw

    X_WO = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.5, 0.0, 0.59])
    return cell.positions(PANDA_Q0_RAD, PANDA_Q0_RAD, X_WO)


def test_cell_moves_arm_joints_only_in_a_simulator(cell):
    q0 = cell_q0(cell)
    qdot = np.concatenate([QDOT_ARM, -QDOT_ARM[::-1]])
    q = simulate_constant(cell.plant, cell_map(cell), q0, qdot, DT_S)
    o = cell.object_position_indices()
    # The still object's quaternion is only renormalised (to the last bit), its position untouched.
    np.testing.assert_allclose(q[o[:4]], q0[o[:4]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(q[o[4:]], q0[o[4:]])
    for i, arm in enumerate(ARMS):
        idx = cell.arm_position_indices(arm)
        np.testing.assert_allclose(q[idx], q0[idx] + T_S * qdot[7 * i : 7 * i + 7], rtol=0, atol=1e-12)


def test_cell_steps_are_exact(cell):
    command_map = cell_map(cell)
    q = cell_q0(cell)
    integrator = KinematicIntegrator(cell.plant, command_map, q, DT_S)
    o = cell.object_position_indices()
    arm = np.concatenate([cell.arm_position_indices(a) for a in ARMS])
    rng = np.random.default_rng(3)
    for k in range(50):
        ydot = rng.uniform(-2, 2, 14)
        q_next = integrator.step(q, ydot, k * DT_S)
        np.testing.assert_allclose(q_next[o[:4]], q[o[:4]], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(q_next[o[4:]], q[o[4:]])
        np.testing.assert_array_equal(q_next[arm], q[arm] + DT_S * ydot)
        q = q_next


def test_cell_object_with_identity_orientation_is_bit_exact(cell):
    from pydrake.math import RigidTransform

    q = cell.positions(PANDA_Q0_RAD, PANDA_Q0_RAD, RigidTransform([0.5, 0.0, 0.59]))
    q0 = q.copy()
    integrator = KinematicIntegrator(cell.plant, cell_map(cell), q, DT_S)
    for k in range(20):
        q = integrator.step(q, np.full(14, 0.1), k * DT_S)
    o = cell.object_position_indices()
    np.testing.assert_array_equal(q[o], q0[o])


def test_a_shared_plant_view_answers_for_the_positions_it_is_given(uvms, uvms_map):
    """One PlantView shared by the loop's systems: its context and command map always belong to
    the q asked for (a stale M, kept across a change of q, would move the vehicle along its old
    heading), and the integrator steps exactly as with its own view."""
    view = PlantView(uvms.plant)
    q1 = uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    turned = np.array(ETA0, dtype=float)
    turned[5] += 0.7  # yaw [rad]
    q2 = uvms.positions(turned, ROBUST_ARM_Q0_RAD)
    own = VehicleArmCommandMap(uvms.plant, uvms.vehicle_body, uvms_map.arm, np.r_[uvms_map.w, uvms_map.v])
    for q in (q1, q2, q1):
        ctx = view.at(q)
        np.testing.assert_array_equal(uvms.plant.GetPositions(ctx), q)
        fresh = uvms.plant.CreateDefaultContext()
        uvms.plant.SetPositions(fresh, q)
        np.testing.assert_array_equal(view.velocity_matrix(own, q), own.velocity_matrix(fresh))
    assert not view.velocity_matrix(own, q1).flags.writeable
    ydot = np.linspace(-0.2, 0.3, uvms_map.n)
    shared = KinematicIntegrator(uvms.plant, uvms_map, q1, DT_S, plant_view=view)
    alone = KinematicIntegrator(uvms.plant, uvms_map, q1, DT_S)
    view.at(q2)  # another system left the view elsewhere
    np.testing.assert_array_equal(shared.step(q1, ydot, 0.0), alone.step(q1, ydot, 0.0))
