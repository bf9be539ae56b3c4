"""The Panda cell model: datasheet limits, kinematics against Franka's DH table, frames, Jacobians."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Role, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from diagrams.plants import panda_cell as pc

FK_TOL = 1e-9
JAC_TOL = 1e-6

# Franka's published kinematics, modified (Craig) DH: frame i from frame i-1 is
#   RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i);
# the flange is frame 7 moved d = 0.107 m along z, theta = 0.
DH_A = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]
DH_D = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]
DH_ALPHA = [0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]
DH_FLANGE_D = 0.107


def _rot_x(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def dh_fk(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Homogeneous X_link0_frame7 and X_link0_flange from the modified DH table (independent of Drake)."""
    T = np.eye(4)
    for a, d, alpha, theta in zip(DH_A, DH_D, DH_ALPHA, q, strict=True):
        T = T @ _rot_x(alpha) @ _trans(a, 0, 0) @ _rot_z(theta) @ _trans(0, 0, d)
    return T, T @ _trans(0, 0, DH_FLANGE_D)


@pytest.fixture(scope="module")
def cell() -> pc.PandaCell:
    return pc.make_panda_cell()


@pytest.fixture(scope="module")
def context(cell):
    return cell.plant.CreateDefaultContext()


def _random_q(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(pc.PANDA_Q_MIN_RAD, pc.PANDA_Q_MAX_RAD)


def _set_arm(cell, context, arm, q_arm):
    q = cell.plant.GetPositions(context)
    q[cell.arm_position_indices(arm)] = q_arm
    cell.plant.SetPositions(context, q)


def _X(cell, context, frame, base=None) -> np.ndarray:
    base = cell.plant.world_frame() if base is None else base
    return cell.plant.CalcRelativeTransform(context, base, frame).GetAsMatrix4()


# --- structure and limits ------------------------------------------------------------------------------


def test_constants_shape():
    for v in (pc.PANDA_Q_MIN_RAD, pc.PANDA_Q_MAX_RAD, pc.PANDA_QDOT_MAX_RAD_S, pc.PANDA_Q0_RAD):
        assert isinstance(v, np.ndarray) and v.shape == (7,)
    assert np.all(pc.PANDA_Q_MIN_RAD < pc.PANDA_Q0_RAD) and np.all(pc.PANDA_Q0_RAD < pc.PANDA_Q_MAX_RAD)


@pytest.mark.parametrize("arm", ["left", "right"])
def test_plant_limits_equal_datasheet(cell, arm):
    np.testing.assert_array_equal(
        cell.q_min_rad(arm), [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    )
    np.testing.assert_array_equal(
        cell.q_max_rad(arm), [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    )
    np.testing.assert_array_equal(cell.qdot_max_rad_s(arm), [2.175] * 4 + [2.61] * 3)
    np.testing.assert_array_equal(cell.q_min_rad(arm), pc.PANDA_Q_MIN_RAD)
    np.testing.assert_array_equal(cell.q_max_rad(arm), pc.PANDA_Q_MAX_RAD)
    np.testing.assert_array_equal(cell.qdot_max_rad_s(arm), pc.PANDA_QDOT_MAX_RAD_S)
    # the plant-wide vectors agree with the per-joint reading (symmetric speed limits)
    v = cell.arm_velocity_indices(arm)
    np.testing.assert_array_equal(cell.plant.GetVelocityLowerLimits()[v], -pc.PANDA_QDOT_MAX_RAD_S)
    np.testing.assert_array_equal(
        cell.plant.GetPositionUpperLimits()[cell.arm_position_indices(arm)], pc.PANDA_Q_MAX_RAD
    )


def test_dofs_and_object_floating(cell):
    plant = cell.plant
    assert set(cell.arms) == {"left", "right"}
    assert plant.GetModelInstanceName(cell.arms["left"]) == "panda_left"
    assert plant.GetModelInstanceName(cell.arms["right"]) == "panda_right"
    for arm in ("left", "right"):
        assert plant.num_positions(cell.arms[arm]) == 7
        assert plant.num_velocities(cell.arms[arm]) == 7
        assert cell.ee_frames[arm].name() == "panda_link7"
        assert cell.tool_frames[arm].name() == "tool"
        assert cell.tool_frames[arm].model_instance() == cell.arms[arm]
    idx = np.concatenate(
        [
            cell.arm_position_indices("left"),
            cell.arm_position_indices("right"),
            cell.object_position_indices(),
        ]
    )
    assert sorted(idx) == list(range(plant.num_positions()))  # a partition of q
    assert plant.num_positions() == 21 and plant.num_velocities() == 20
    assert plant.GetModelInstanceName(cell.object_body.model_instance()) == "object"
    assert cell.object_body.name() == "object"
    assert cell.object_body.is_floating_base_body()
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(cell.object_body.model_instance())]
    assert [j.type_name() for j in joints] == ["quaternion_floating"]
    assert plant.time_step() == 0.0 and plant.is_finalized()


def test_default_positions(cell, context):
    q = cell.plant.GetDefaultPositions()
    for arm in ("left", "right"):
        np.testing.assert_array_equal(q[cell.arm_position_indices(arm)], pc.PANDA_Q0_RAD)
    np.testing.assert_allclose(q[cell.object_position_indices()], [1, 0, 0, 0, 0.5, 0.0, 0.59])


def test_object_pose_and_length_options():
    X = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.6, 0.1, 0.3])
    sg = SceneGraph()
    c = pc.make_panda_cell(sg, object_length_m=0.06, object_pose=X)
    ctx = c.plant.CreateDefaultContext()
    X_got = c.plant.EvalBodyPoseInWorld(ctx, c.object_body)
    assert X_got.IsNearlyEqualTo(X, 1e-12)
    inspector = sg.model_inspector()
    (gid,) = c.plant.GetVisualGeometriesForBody(c.object_body)
    np.testing.assert_allclose(
        [inspector.GetShape(gid).width(), inspector.GetShape(gid).depth()], [0.06, 0.02]
    )
    with pytest.raises(ValueError):
        pc.make_panda_cell(object_length_m=0.0)


def test_geometry_is_visual_only():
    sg = SceneGraph()
    c = pc.make_panda_cell(sg)
    inspector = sg.model_inspector()
    assert inspector.NumGeometriesWithRole(Role.kProximity) == 0
    # 11 bodies with meshes per arm (link0..7, hand, 2 fingers) + table + object
    assert inspector.NumGeometriesWithRole(Role.kIllustration) == 24
    world = c.plant.GetBodyFrameIdOrThrow(c.plant.world_body().index())
    (table,) = inspector.GetGeometries(world, Role.kIllustration)
    box = inspector.GetShape(table)
    top = inspector.GetPoseInFrame(table).translation()[2] + box.height() / 2
    assert top == pytest.approx(0.0, abs=1e-12)


def test_cleaned_urdf_text():
    text = pc.panda_urdf_text("panda_left")
    assert "<collision" not in text and "safety_controller" not in text
    assert "prismatic" not in text and "mimic" not in text
    assert text.count(".dae") == 11 and ".stl" not in text
    assert 'name="panda_left"' in text


def test_missing_data_gives_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(pc, "_site_dirs", lambda: [tmp_path])
    monkeypatch.delenv("EXAMPLE_ROBOT_DATA_DIR", raising=False)
    pc.example_robot_data_share_dir.cache_clear()
    try:
        with pytest.raises(FileNotFoundError, match="example-robot-data"):
            pc.example_robot_data_share_dir()
    finally:
        monkeypatch.undo()
        pc.example_robot_data_share_dir.cache_clear()
    assert pc.panda_urdf_path().is_file()


# --- kinematics -----------------------------------------------------------------------------------------


def _fk_cases():
    rng = np.random.default_rng(20260)
    return [np.zeros(7)] + [_random_q(rng) for _ in range(20)]


@pytest.mark.parametrize("arm", ["left", "right"])
def test_fk_matches_franka_dh(cell, context, arm):
    """Drake's panda_link7 is exactly DH frame 7 (no offset): the URDF's joint origins are the
    modified-DH transforms with TransZ(d_i) moved before RotZ(theta_i) (they commute)."""
    plant = cell.plant
    link0 = plant.GetFrameByName("panda_link0", cell.arms[arm])
    flange = plant.GetFrameByName("panda_link8", cell.arms[arm])
    X_W_base = (pc.LEFT_BASE_POSE if arm == "left" else pc.RIGHT_BASE_POSE).GetAsMatrix4()
    worst = 0.0
    for q in _fk_cases():
        _set_arm(cell, context, arm, q)
        T7, Tf = dh_fk(q)
        for frame, T_dh in ((cell.ee_frames[arm], T7), (flange, Tf)):
            X_base = _X(cell, context, frame, link0)
            X_world = _X(cell, context, frame)
            worst = max(worst, np.abs(X_base - T_dh).max(), np.abs(X_world - X_W_base @ T_dh).max())
    assert worst < FK_TOL, worst


def test_fk_at_zero_is_the_known_pose(cell, context):
    """A hand-checkable value: at q = 0 the flange is at (0.088, 0, 0.926) pointing down."""
    _set_arm(cell, context, "left", np.zeros(7))
    X = _X(cell, context, cell.plant.GetFrameByName("panda_link8", cell.arms["left"]))
    np.testing.assert_allclose(X[:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-12)
    np.testing.assert_allclose(X[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)


def test_right_base_transform(cell, context):
    plant = cell.plant
    X_right = plant.CalcRelativeTransform(
        context, plant.world_frame(), plant.GetFrameByName("panda_link0", cell.arms["right"])
    )
    expected = np.array([[-1.0, 0, 0, 1.06], [0, -1.0, 0, -0.01], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    np.testing.assert_allclose(X_right.GetAsMatrix4(), expected, atol=1e-15)
    X_left = plant.CalcRelativeTransform(
        context, plant.world_frame(), plant.GetFrameByName("panda_link0", cell.arms["left"])
    )
    np.testing.assert_array_equal(X_left.GetAsMatrix4(), np.eye(4))


@pytest.mark.parametrize("arm", ["left", "right"])
def test_tool_frame(cell, context, arm):
    plant = cell.plant
    inst = cell.arms[arm]
    X_link7_tool_expected = RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(-44.9949)), [0, 0, 0.2104])
    hand = plant.GetFrameByName("panda_hand", inst)
    tcp = plant.GetFrameByName("panda_hand_tcp", inst)
    rng = np.random.default_rng(7)
    for q in (pc.PANDA_Q0_RAD, _random_q(rng), _random_q(rng)):
        _set_arm(cell, context, arm, q)
        X_W7 = _X(cell, context, cell.ee_frames[arm])
        X_Wt = _X(cell, context, cell.tool_frames[arm])
        np.testing.assert_allclose(X_Wt, X_W7 @ X_link7_tool_expected.GetAsMatrix4(), atol=1e-12)
        np.testing.assert_allclose(X_Wt, X_W7 @ pc.X_EE_TOOL.GetAsMatrix4(), atol=1e-12)
    # the URDF's own hand and TCP frames
    X_7h = plant.CalcRelativeTransform(context, cell.ee_frames[arm], hand)
    assert X_7h.IsNearlyEqualTo(
        RigidTransform(RotationMatrix.MakeZRotation(-np.pi / 4), [0, 0, 0.107]), 1e-12
    )
    X_7tcp = plant.CalcRelativeTransform(context, cell.ee_frames[arm], tcp)
    X_ttcp = plant.CalcRelativeTransform(context, cell.tool_frames[arm], tcp)
    np.testing.assert_allclose(X_7tcp.translation(), [0, 0, 0.107 + 0.1034], atol=1e-12)
    np.testing.assert_allclose(X_ttcp.translation(), 0.0, atol=1e-12)  # tool origin = hand TCP
    angle = X_ttcp.rotation().ToAngleAxis()
    # the lab's -44.9949 deg differs from the hand's -45 deg by 0.0051 deg about z
    assert abs(np.rad2deg(angle.angle()) - 0.0051) < 1e-6
    np.testing.assert_allclose(np.abs(angle.axis()), [0, 0, 1], atol=1e-9)


def _log_so3(R: np.ndarray) -> np.ndarray:
    aa = RotationMatrix(R).ToAngleAxis()
    return aa.angle() * aa.axis()


@pytest.mark.parametrize("arm", ["left", "right"])
def test_tool_jacobian_matches_finite_differences(cell, context, arm):
    plant = cell.plant
    other = "right" if arm == "left" else "left"
    rng = np.random.default_rng(11 if arm == "left" else 12)
    h = 1e-6
    tool = cell.tool_frames[arm]
    v_idx = cell.arm_velocity_indices(arm)
    q_idx = cell.arm_position_indices(arm)
    worst = 0.0
    for _ in range(5):
        q_full = cell.positions(
            _random_q(rng),
            _random_q(rng),
            RigidTransform(RollPitchYaw(rng.normal(size=3)), rng.normal(size=3)),
        )
        plant.SetPositions(context, q_full)
        J = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, tool, np.zeros(3), plant.world_frame(), plant.world_frame()
        )
        assert J.shape == (6, plant.num_velocities())
        # the tool does not move with the other arm nor the object
        mask = np.ones(plant.num_velocities(), dtype=bool)
        mask[v_idx] = False
        assert np.all(J[:, mask] == 0.0)
        assert np.all(J[:, cell.arm_velocity_indices(other)] == 0.0)
        J_fd = np.zeros((6, 7))
        for k in range(7):
            X = []
            for sgn in (+1, -1):
                q = q_full.copy()
                q[q_idx[k]] += sgn * h
                plant.SetPositions(context, q)
                X.append(_X(cell, context, tool))
            R_p, R_m = X[0][:3, :3], X[1][:3, :3]
            J_fd[:3, k] = _log_so3(R_p @ R_m.T) / (2 * h)  # world-expressed angular rate
            J_fd[3:, k] = (X[0][:3, 3] - X[1][:3, 3]) / (2 * h)
        worst = max(worst, np.abs(J[:, v_idx] - J_fd).max())
    assert worst < JAC_TOL, worst


# --- positions() ---------------------------------------------------------------------------------------


def test_positions_roundtrip(cell, context):
    plant = cell.plant
    rng = np.random.default_rng(3)
    for _ in range(10):
        qL, qR = _random_q(rng), _random_q(rng)
        X_WO = RigidTransform(RollPitchYaw(rng.uniform(-3, 3, size=3)), rng.uniform(-1, 1, size=3))
        q = cell.positions(qL, qR, X_WO)
        assert q.shape == (plant.num_positions(),)
        plant.SetPositions(context, q)
        assert plant.EvalBodyPoseInWorld(context, cell.object_body).IsNearlyEqualTo(X_WO, 1e-12)
        np.testing.assert_array_equal(plant.GetPositions(context, cell.arms["left"]), qL)
        np.testing.assert_array_equal(plant.GetPositions(context, cell.arms["right"]), qR)
        # and the same vector as Drake composes it
        ctx2 = plant.CreateDefaultContext()
        plant.SetPositions(ctx2, cell.arms["left"], qL)
        plant.SetPositions(ctx2, cell.arms["right"], qR)
        plant.SetFloatingBaseBodyPoseInWorldFrame(ctx2, cell.object_body, X_WO)
        np.testing.assert_allclose(plant.GetPositions(ctx2), q, atol=1e-15)
    with pytest.raises(ValueError):
        cell.positions(np.zeros(6), np.zeros(7), RigidTransform())
