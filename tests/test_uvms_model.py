"""The mission-1 plant against robust-arm.md: FK, limits, vehicle pose, Jacobian, index maps, seabed mesh."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from diagrams.plants import uvms as uv
from diagrams.plants.terrain import NODULE_RADIUS_M, Terrain, read_obj_vertices_and_triangles

# ----- the spec, written out independently of the package ---------------------------------------
SPEC_Q_MIN = np.array([-2.9, -1.6, -2.9, -2.95, -2.9, -1.65, -2.8])
SPEC_Q_MAX = np.array([2.9, 1.65, 2.9, 0.01, 2.9, 1.25, 2.8])
SPEC_Q0 = np.array([-0.0031, 0.0, 0.0128, -1.2460, 0.0137, 0.0853 - np.pi / 2, 0.0137])
SPEC_TRANSLATIONS = [
    (0, 0, 0),
    (0, 0, 0.283),
    (0, 0, 0.105),
    (-0.1455, 0, 0.3265),
    (0, 0, 0.095),
    (0, 0, 0.325),
    (0, 0, 0.132),
]
SPEC_AXES = "zyzyzyz"


def rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def table_fk(q) -> np.ndarray:
    """X_BE (4 x 4) from the table: each joint translates from its parent, then rotates about its axis."""
    X = np.eye(4)
    for t, axis, qi in zip(SPEC_TRANSLATIONS, SPEC_AXES, q, strict=True):
        step = np.eye(4)
        step[:3, :3] = rot(axis, qi)
        step[:3, 3] = t
        X = X @ step
    return X


def closed_form_fk(q) -> tuple[np.ndarray, np.ndarray]:
    """R_be = Rz Ry Rz Ry Rz Ry Rz; p_be = 0.283 z0 + 0.4315 z2 - 0.1455 x3 + 0.42 z4 + 0.132 z6."""
    frames = [np.eye(3)]
    for axis, qi in zip(SPEC_AXES, q, strict=True):
        frames.append(frames[-1] @ rot(axis, qi))
    # frames[k] is the orientation of frame k (after joint k), frames[0] the base.
    z = [F[:, 2] for F in frames]
    x = [F[:, 0] for F in frames]
    p = 0.283 * z[0] + 0.4315 * z[2] - 0.1455 * x[3] + 0.42 * z[4] + 0.132 * z[6]
    return frames[7], p


def spec_X_WV(eta) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = rot("z", eta[5]) @ rot("y", eta[4]) @ rot("x", eta[3])
    X[:3, 3] = eta[:3]
    return X


SPEC_X_VB = np.eye(4)
SPEC_X_VB[:3, :3] = rot("z", np.pi)
SPEC_X_VB[:3, 3] = (0.85, 0.0, -0.42)


@pytest.fixture(scope="module")
def uvms():
    return uv.make_uvms()


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20240611)


def random_arm_q(rng):
    return rng.uniform(SPEC_Q_MIN, SPEC_Q_MAX)


def random_eta(rng):
    return np.concatenate([rng.uniform([5, 33, -39], [15, 43, -30]), rng.uniform(-1.2, 1.2, 3) * [1, 1, 2.5]])


def plant_X_WT(uvms, q):
    ctx = uvms.plant.CreateDefaultContext()
    uvms.plant.SetPositions(ctx, q)
    return ctx, uvms.plant.CalcRelativeTransform(
        ctx, uvms.plant.world_frame(), uvms.tool_frame
    ).GetAsMatrix4()


# ----- arm forward kinematics ----------------------------------------------------------------------
def test_closed_form_in_test_agrees_with_table_and_spec_q0():
    X = table_fk(np.zeros(7))
    np.testing.assert_allclose(X[:3, 3], [-0.1455, 0.0, 1.2665], atol=1e-15)
    np.testing.assert_allclose(X[:3, :3], np.eye(3), atol=1e-15)
    for q in np.random.default_rng(1).uniform(-3, 3, (20, 7)):
        R, p = closed_form_fk(q)
        np.testing.assert_allclose(table_fk(q)[:3, :3], R, atol=1e-14)
        np.testing.assert_allclose(table_fk(q)[:3, 3], p, atol=1e-14)


def test_fk_at_zero_with_vehicle_at_identity(uvms):
    q = uvms.positions(np.zeros(6), np.zeros(7))
    ctx, X_WT = plant_X_WT(uvms, q)
    X_WB = uvms.plant.CalcRelativeTransform(ctx, uvms.plant.world_frame(), uvms.arm_base_frame).GetAsMatrix4()
    np.testing.assert_allclose(X_WB, SPEC_X_VB, atol=1e-15)
    X_BE = np.linalg.inv(SPEC_X_VB) @ X_WT
    np.testing.assert_allclose(X_BE[:3, 3], [-0.1455, 0.0, 1.2665], atol=1e-12)
    np.testing.assert_allclose(X_BE[:3, :3], np.eye(3), atol=1e-12)


def test_fk_random_q_matches_table_and_closed_form(uvms, rng):
    worst = 0.0
    for _ in range(50):
        q_arm = random_arm_q(rng)
        ctx, _ = plant_X_WT(uvms, uvms.positions(np.zeros(6), q_arm))
        X_BE = uvms.plant.CalcRelativeTransform(ctx, uvms.arm_base_frame, uvms.tool_frame).GetAsMatrix4()
        R, p = closed_form_fk(q_arm)
        worst = max(worst, np.abs(X_BE - table_fk(q_arm)).max(), np.abs(X_BE[:3, :3] - R).max())
        worst = max(worst, np.abs(X_BE[:3, 3] - p).max())
    assert worst < 1e-12, worst


def test_tool_pose_with_vehicle_pose(uvms, rng):
    for _ in range(20):
        eta, q_arm = random_eta(rng), random_arm_q(rng)
        _, X_WT = plant_X_WT(uvms, uvms.positions(eta, q_arm))
        expected = spec_X_WV(eta) @ SPEC_X_VB @ table_fk(q_arm)
        np.testing.assert_allclose(X_WT, expected, atol=1e-12)


def test_limits_constants_and_indices(uvms):
    np.testing.assert_array_equal(uvms.q_min_rad, SPEC_Q_MIN)
    np.testing.assert_array_equal(uvms.q_max_rad, SPEC_Q_MAX)
    np.testing.assert_array_equal(uv.ROBUST_ARM_Q_MIN_RAD, SPEC_Q_MIN)
    np.testing.assert_array_equal(uv.ROBUST_ARM_Q_MAX_RAD, SPEC_Q_MAX)
    np.testing.assert_allclose(uv.ROBUST_ARM_Q0_RAD, SPEC_Q0, atol=0)
    np.testing.assert_array_equal(uvms.qdot_max_rad_s, uv.ROBUST_ARM_QDOT_MAX_RAD_S)
    assert np.all((SPEC_Q_MIN <= SPEC_Q0) & (SPEC_Q0 <= SPEC_Q_MAX))
    np.testing.assert_allclose(uv.X_VB.GetAsMatrix4(), SPEC_X_VB, atol=1e-15)
    np.testing.assert_array_equal(uv.NODULE_P_W, [12.2025, 37.3748, -39.8860])
    np.testing.assert_array_equal(uv.ETA0, [8.5, 38.5, -36, 0, -0.06, 0.5])
    np.testing.assert_array_equal(uvms.hull_bottom_p_V, [0, 0, -0.42])
    np.testing.assert_allclose(uv.TOOL_GOAL_R_W, rot("z", np.pi / 2) @ rot("y", np.pi), atol=1e-15)
    plant = uvms.plant
    assert plant.num_positions() == 14 and plant.num_velocities() == 13
    names_q = plant.GetPositionNames(add_model_instance_prefix=False)
    names_v = plant.GetVelocityNames(add_model_instance_prefix=False)
    assert [names_q[i] for i in uvms.vehicle_position_indices] == [
        f"vehicle_{c}" for c in ("qw", "qx", "qy", "qz", "x", "y", "z")
    ]
    assert [names_v[i] for i in uvms.vehicle_velocity_indices] == [
        f"vehicle_{c}" for c in ("wx", "wy", "wz", "vx", "vy", "vz")
    ]
    assert [names_q[i] for i in uvms.arm_position_indices] == [f"arm_joint{i}_q" for i in range(1, 8)]
    assert [names_v[i] for i in uvms.arm_velocity_indices] == [f"arm_joint{i}_w" for i in range(1, 8)]
    for i, name in enumerate(uv.ROBUST_ARM_JOINT_NAMES):
        axis = plant.GetJointByName(name).revolute_axis()
        np.testing.assert_array_equal(axis, np.eye(3)[{"y": 1, "z": 2}[SPEC_AXES[i]]])


def test_positions_eta_roundtrip(uvms, rng):
    for _ in range(50):
        eta, q_arm = random_eta(rng), random_arm_q(rng)
        eta[4] = rng.uniform(-1.5, 1.5)
        eta[3:] = (eta[3:] + np.pi) % (2 * np.pi) - np.pi
        q = uvms.positions(eta, q_arm)
        np.testing.assert_allclose(uvms.eta_from_positions(q), eta, atol=1e-12)
        np.testing.assert_array_equal(uvms.arm_positions(q), q_arm)
        ctx = uvms.plant.CreateDefaultContext()
        uvms.plant.SetPositions(ctx, q)
        X_WV = uvms.plant.EvalBodyPoseInWorld(ctx, uvms.vehicle_body).GetAsMatrix4()
        np.testing.assert_allclose(X_WV, spec_X_WV(eta), atol=1e-14)
        np.testing.assert_allclose(uv.X_WV_from_eta(eta).GetAsMatrix4(), spec_X_WV(eta), atol=1e-14)
        np.testing.assert_allclose(uv.rpy_to_rotation(*eta[3:]), spec_X_WV(eta)[:3, :3], atol=1e-15)
    # an un-normalised quaternion is normalised
    q = uvms.positions(uv.ETA0, uv.ROBUST_ARM_Q0_RAD)
    q[uvms.vehicle_position_indices[:4]] *= 1.7
    np.testing.assert_allclose(uvms.eta_from_positions(q), uv.ETA0, atol=1e-12)


# ----- velocities and the tool Jacobian -------------------------------------------------------------
def skew_to_vector(S):
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def twist_from_poses(X_plus, X_minus, h):
    """[omega; v] (world) of a pose path from central differences over +-h."""
    R0 = 0.5 * (X_plus[:3, :3] + X_minus[:3, :3])
    dR = (X_plus[:3, :3] - X_minus[:3, :3]) / (2 * h)
    return np.concatenate([skew_to_vector(dR @ R0.T), (X_plus[:3, 3] - X_minus[:3, 3]) / (2 * h)])


def expm_so3(w):
    th = np.linalg.norm(w)
    if th == 0.0:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def test_vehicle_velocity_order_is_world_omega_then_v(uvms, rng):
    plant = uvms.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, uvms.positions(random_eta(rng), random_arm_q(rng)))
    w, v = rng.normal(size=3), rng.normal(size=3)
    plant.SetVelocities(ctx, uvms.velocities(np.zeros(7), w, v))
    V = uvms.vehicle_body.EvalSpatialVelocityInWorld(ctx)
    np.testing.assert_allclose(V.rotational(), w, atol=1e-15)
    np.testing.assert_allclose(V.translational(), v, atol=1e-15)
    # and through the kinematic map: q + h N(q) v moves the vehicle origin by h v, turns it by h w (world)
    h = 1e-6
    X = {}
    for sign in (1, -1):
        qdot = plant.MapVelocityToQDot(ctx, uvms.velocities(np.zeros(7), w, v))
        q = plant.GetPositions(ctx) + sign * h * qdot
        c2 = plant.CreateDefaultContext()
        plant.SetPositions(c2, q)
        X[sign] = plant.EvalBodyPoseInWorld(c2, uvms.vehicle_body).GetAsMatrix4()
    np.testing.assert_allclose(twist_from_poses(X[1], X[-1], h), np.concatenate([w, v]), atol=1e-7)


def test_tool_jacobian_against_finite_differences(uvms, rng):
    plant, h = uvms.plant, 1e-6
    for _ in range(5):
        eta, q_arm = random_eta(rng), random_arm_q(rng)
        q = uvms.positions(eta, q_arm)
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, q)
        J = plant.CalcJacobianSpatialVelocity(
            ctx,
            JacobianWrtVariable.kV,
            uvms.tool_frame,
            np.zeros(3),
            plant.world_frame(),
            plant.world_frame(),
        )
        assert J.shape == (6, 13)
        # arm joints: perturb q_i
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Xp = plant_X_WT(uvms, uvms.positions(eta, q_arm + dq))[1]
            Xm = plant_X_WT(uvms, uvms.positions(eta, q_arm - dq))[1]
            np.testing.assert_allclose(
                J[:, uvms.arm_velocity_indices[i]], twist_from_poses(Xp, Xm, h), atol=1e-6
            )
        # vehicle: compose small world-frame rotations about the vehicle origin / translations
        X_WV = spec_X_WV(eta)
        X_VT = np.linalg.inv(X_WV) @ plant_X_WT(uvms, q)[1]
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1.0
            Xs = {}
            for sign in (1, -1):
                Xv = X_WV.copy()
                Xv[:3, :3] = expm_so3(sign * h * e[:3]) @ X_WV[:3, :3]
                Xv[:3, 3] = X_WV[:3, 3] + sign * h * e[3:]
                Xs[sign] = Xv @ X_VT
            np.testing.assert_allclose(
                J[:, uvms.vehicle_velocity_indices[j]], twist_from_poses(Xs[1], Xs[-1], h), atol=1e-6
            )


# ----- scene: terrain defaults, seabed mesh and model files ------------------------------------------
def test_default_terrain_scene_numbers():
    t = Terrain()
    assert t.height_m(*uv.NODULE_P_W[:2]) == pytest.approx(uv.NODULE_P_W[2] - NODULE_RADIUS_M, abs=1e-12)
    X, Y = np.meshgrid(np.linspace(9.5, 11.5, 21), np.linspace(36.5, 38.5, 21))
    assert np.all((t.height_m(X, Y) > -40.0) & (t.height_m(X, Y) < -39.6 + 0.1))
    assert -39.8 < t.height_m(10.5, 37.5) < -39.6
    hull_bottom_z = uv.ETA0[2] - 0.42
    assert hull_bottom_z - t.height_m(*uv.ETA0[:2]) > 3.0
    # smooth and not flat: a gentle slope, and the height varies
    g = np.linalg.norm(t.gradient(X, Y), axis=-1)
    assert g.max() < 0.35 and np.ptp(t.height_m(X, Y)) > 0.1


def test_seabed_mesh_matches_terrain_within_sag():
    t = Terrain()
    V, T = read_obj_vertices_and_triangles(uv.SEABED_OBJ)
    # covers the region at the resolution
    assert V[:, 0].min() == 4.0 and V[:, 0].max() == 16.0 and V[:, 1].min() == 32.0 and V[:, 1].max() == 44.0
    spacing = np.diff(np.unique(V[:, 0]))
    assert spacing.max() <= uv.SEABED_RESOLUTION_M + 1e-9
    assert len(T) == 2 * (np.unique(V[:, 0]).size - 1) * (np.unique(V[:, 1]).size - 1)
    # vertices on the terrain (printed to 1e-6 m)
    np.testing.assert_allclose(V[:, 2], t.height_m(V[:, 0], V[:, 1]), atol=5.1e-7)
    # triangles face up
    P = V[T]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    assert np.all(n[:, 2] > 0)
    # inside triangles: |interpolation - h| <= (M / 2) sum_i l_i |v_i - x|^2 (Taylor bound, M: Hessian bound)
    rng = np.random.default_rng(3)
    lam = rng.dirichlet(np.ones(3), size=len(T))
    x = np.einsum("ti,tij->tj", lam, P)
    err = np.abs(x[:, 2] - t.height_m(x[:, 0], x[:, 1]))
    dist2 = np.einsum("ti,ti->t", lam, np.sum((P[:, :, :2] - x[:, None, :2]) ** 2, axis=-1))
    bound = 0.5 * t.curvature_bound_1_m * dist2 + 5.1e-7
    assert np.all(err <= bound), (err - bound).max()
    assert err.max() > 1e-5  # a real tessellation, and the check is not vacuous


def test_committed_seabed_sdf_is_generated_text():
    assert uv.SEABED_SDF.read_text() == uv.seabed_sdf_text(uv.nodule_resting_on(Terrain()), "seabed.obj")
    np.testing.assert_allclose(uv.nodule_resting_on(Terrain()), uv.NODULE_P_W, atol=1e-12)
    text = Terrain().obj_text(uv.SEABED_X_RANGE_M, uv.SEABED_Y_RANGE_M, uv.SEABED_RESOLUTION_M)
    assert uv.SEABED_OBJ.read_text() == text


def test_make_uvms_with_scene_graph_registers_geometry():
    sg = SceneGraph()
    u = uv.make_uvms(sg)
    inspector = sg.model_inspector()
    names = {inspector.GetName(g) for g in inspector.GetAllGeometryIds()}
    assert any(n.endswith("seabed_visual") for n in names) and any(n.endswith("nodule_visual") for n in names)
    assert any(n.endswith("hull") for n in names)
    ctx = u.plant.CreateDefaultContext()
    X_WN = u.plant.EvalBodyPoseInWorld(ctx, u.nodule_body)
    np.testing.assert_allclose(X_WN.translation(), uv.NODULE_P_W, atol=1e-12)
    # another terrain: in-memory mesh, the nodule rests on it
    sg2 = SceneGraph()
    u2 = uv.make_uvms(sg2, Terrain.flat(-40.0))
    np.testing.assert_allclose(u2.nodule_p_W, [12.2025, 37.3748, -40.0 + NODULE_RADIUS_M], atol=1e-12)
    X_WN2 = u2.plant.EvalBodyPoseInWorld(u2.plant.CreateDefaultContext(), u2.nodule_body)
    np.testing.assert_allclose(X_WN2.translation(), u2.nodule_p_W, atol=1e-12)
    assert sg2.model_inspector().num_geometries() == inspector.num_geometries()
    # model-only: no scene graph is fine too
    u3 = uv.make_uvms()
    assert u3.scene_graph is None and u3.plant.is_finalized()


def test_x_vb_is_the_spec_mounting():
    """robust-arm.md: the arm base is 0.85 m forward of and 0.42 m below the vehicle origin, its
    x axis pointing backwards (Rz(pi)); the matrix is written out by hand, not built from rot()."""
    X_VB_spec = np.array(
        [[-1.0, 0.0, 0.0, 0.85], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, -0.42], [0.0, 0.0, 0.0, 1.0]]
    )
    for X in (uv.X_VB.GetAsMatrix4(), RigidTransform(RotationMatrix(uv.R_VB), uv.p_VB).GetAsMatrix4()):
        np.testing.assert_allclose(X, X_VB_spec, atol=1e-15)
    # A point 1 m along the base's x axis lies 0.15 m behind the vehicle origin, 0.42 m below it.
    np.testing.assert_allclose(uv.X_VB.multiply([1.0, 0.0, 0.0]), [-0.15, 0.0, -0.42], atol=1e-15)


def test_scalar_height_equals_the_vectorised_height():
    """height_at_m (plain floats, the sea current's per-step check) is height_m at one point."""

    rng = np.random.default_rng(3)
    for terrain in (Terrain(), Terrain.plane(-3.0, 0.05, -0.02, (1.0, 2.0)), Terrain.flat(-2.0)):
        x, y = rng.uniform(-20.0, 20.0, 200), rng.uniform(-20.0, 20.0, 200)
        expected = terrain.height_m(x, y)
        got = np.array([terrain.height_at_m(float(a), float(b)) for a, b in zip(x, y, strict=True)])
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)
        assert np.ptp(expected) > 0.0 or terrain.undulations == ()


def test_no_arm_link_is_inside_the_hull_box_at_q0(uvms):
    """The lab's mounting (base 0.85 m forward, at the hull bottom's height) with the hull's bow at
    x_V = 0.7 m: every joint origin of the arm, and the segments between them, lie outside the hull box
    by more than a link's radius (0.05 m) at the lab's initial configuration."""
    plant = uvms.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, uvms.positions(np.zeros(6), uv.ROBUST_ARM_Q0_RAD))
    points = [plant.CalcRelativeTransform(ctx, plant.world_frame(), uvms.arm_base_frame).translation()]
    for i in range(1, 8):
        points.append(plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(f"arm_link{i}")).translation())
    points.append(plant.CalcRelativeTransform(ctx, plant.world_frame(), uvms.tool_frame).translation())
    lo = uv.HULL_CENTRE_V - uv.HULL_SIZE_M / 2
    hi = uv.HULL_CENTRE_V + uv.HULL_SIZE_M / 2
    for a, b in zip(points[:-1], points[1:], strict=True):
        for s in np.linspace(0.0, 1.0, 11):
            p = a + s * (b - a)  # the vehicle frame is the world frame here (eta = 0)
            outside = np.max(np.maximum(lo - p, p - hi))
            assert outside > 0.05, (p, outside)
    # the hull's bottom face keeps the altimeter and is at the base's height (robust-arm.md)
    assert lo[0] <= uvms.hull_bottom_p_V[0] <= hi[0] and lo[2] == pytest.approx(uv.p_VB[2])
