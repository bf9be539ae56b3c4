"""The task vocabulary (``controllers.task``, ``controllers.tasks``), on hand-built snapshots.

Every expected Jacobian, reference and activation below is computed independently from the
spec (README, "The iCAT method", "Conventions", "Known errors in the reference report"):
rows ``[omega; v]``; bells ``(1 -+ cos(pi s))/2``; an inequality's reference points to the safe
side of its buffer; the joint-limit side is decided by the middle ``(q_max + q_min)/2``.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.se3 import pose, rotation_exp
from controllers.snapshot import FrameState, Snapshot
from controllers.task import TWIST_LABELS, Task, TaskKind, TaskValue
from controllers.tasks import (
    FramePoseTask,
    FrameTwistTask,
    JointLimitsTask,
    JointVelocityZeroTask,
    MinAltitudeTask,
    RigidGraspTask,
)
from tests.profiles import examples
from tests.reference import PANDA_Q_MAX, PANDA_Q_MIN, random_rotation, unit

seeds = st.integers(min_value=0, max_value=2**32 - 1)


# --------------------------------------------------------------------------- helpers


def spec_increasing(x, xmin, xmax):
    s = min(max((x - xmin) / (xmax - xmin), 0.0), 1.0)
    return (1.0 - math.cos(math.pi * s)) / 2.0


def spec_decreasing(x, xmin, xmax):
    s = min(max((x - xmin) / (xmax - xmin), 0.0), 1.0)
    return (1.0 + math.cos(math.pi * s)) / 2.0


def labelled_jacobian(n: int) -> np.ndarray:
    """A 6 x n Jacobian whose entries say where they are: ``J[r, c] = 100 r + c + 1``."""
    return 100.0 * np.arange(6)[:, None] + np.arange(n)[None, :] + 1.0


def frame_snapshot(n=3, X=None, J=None, t=0.0, q=None, **more_frames) -> Snapshot:
    frames = {"F": FrameState(np.eye(4) if X is None else X, labelled_jacobian(n) if J is None else J)}
    frames.update(more_frames)
    return Snapshot(t, n, np.zeros(n) if q is None else q, frames=frames)


def height_snapshot(z, n=3, J=None) -> Snapshot:
    X = np.eye(4)
    X[:3, 3] = [0.3, -0.2, z]
    return frame_snapshot(n=n, X=X, J=J)


def check_value_shapes(v: TaskValue, m: int, n: int):
    assert v.J.shape == (m, n)
    assert v.xdot.shape == (m,)
    assert v.a.shape == (m,)
    assert np.all(v.a >= 0.0) and np.all(v.a <= 1.0)


# --------------------------------------------------------------------------- Task base and kinds


def test_task_kind_letters_and_binary():
    assert TaskKind.EQUALITY.letter == "E"
    assert TaskKind.INEQUALITY.letter == "I"
    assert TaskKind.CONSTRAINT.letter == "E"
    assert TaskKind.CONSTRAINT.binary
    assert not TaskKind.EQUALITY.binary and not TaskKind.INEQUALITY.binary


@pytest.mark.parametrize("bad", ["", "_", "joint-limits", "min altitude", "a.b", "x/y"])
def test_task_rejects_bad_names(bad):
    with pytest.raises(ValueError, match="task name"):
        JointVelocityZeroTask(bad, 3)
    with pytest.raises(ValueError, match="task name"):
        MinAltitudeTask(bad, "F")
    with pytest.raises(ValueError, match="task name"):
        FramePoseTask(bad, "F", np.eye(4))


def test_task_row_labels_must_match_dimension():
    class Probe(Task):
        def evaluate(self, s):  # pragma: no cover - never called
            raise AssertionError

    with pytest.raises(ValueError, match="probe_task"):
        Probe("probe_task", 3, ("a", "b"))
    assert Probe("probe_task", 2).row_labels == ("0", "1")
    assert "probe_task" in repr(Probe("probe_task", 2))


# --------------------------------------------------------------------------- MinAltitudeTask


def test_min_altitude_jacobian_is_the_linear_z_row():
    n = 5
    J_WF = labelled_jacobian(n)
    v = MinAltitudeTask("min_alt", "F").evaluate(height_snapshot(0.1, n=n, J=J_WF))
    check_value_shapes(v, 1, n)
    np.testing.assert_array_equal(v.J, J_WF[5:6])  # v_z of [omega; v]
    assert not np.array_equal(v.J, J_WF[2:3])  # not omega_z (the lab's wJt(1:3,:) error)


def test_min_altitude_jacobian_predicts_the_height_rate():
    """For a frame moving with V = J ydot, dh/dt = (J_task ydot): the z velocity of its origin."""
    rng = np.random.default_rng(4)
    n = 6
    J_WF = rng.standard_normal((6, n))
    ydot = rng.standard_normal(n)
    task = MinAltitudeTask("min_alt", "F", floor_z_m=-40.0)
    s = height_snapshot(-39.9, n=n, J=J_WF)
    V = J_WF @ ydot
    assert (task.evaluate(s).J @ ydot)[0] == pytest.approx(V[3:][2])
    assert task.height_m(s) == pytest.approx(0.1)


@pytest.mark.parametrize("floor", [0.0, -40.0])
def test_min_altitude_activation_and_reference(floor):
    h_min, buf, gain, vmax, aim = 0.15, 0.05, 2.0, 0.3, 0.02
    task = MinAltitudeTask("min_alt", "F", h_min, buf, floor, gain, vmax, aim_beyond_m=aim)
    assert task.kind is TaskKind.INEQUALITY and task.dim == 1
    for h_nominal in np.linspace(-0.2, 0.4, 121):
        s = height_snapshot(floor + h_nominal)
        h = task.height_m(s)
        assert h == pytest.approx(h_nominal, abs=1e-12)
        v = task.evaluate(s)
        check_value_shapes(v, 1, 3)
        a, x = v.a[0], v.xdot[0]
        if h <= h_min:
            assert a == 1.0
        elif h >= h_min + buf:
            assert a == pytest.approx(0.0, abs=1e-15)
        elif h_min + 1e-9 < h < h_min + buf - 1e-9:
            assert 0.0 < a < 1.0
        assert a == pytest.approx(spec_decreasing(h, h_min, h_min + buf), abs=1e-12)
        # The reference points beyond the top of the buffer: positive inside it, below and at its edge.
        assert x == pytest.approx(np.clip(gain * (h_min + buf + aim - h), -vmax, vmax), abs=1e-12)
        if h < h_min + buf + aim - 1e-12:
            assert x > 0.0
        assert abs(x) <= vmax + 1e-15
    # Halfway through the buffer the activation is one half.
    assert task.evaluate(height_snapshot(floor + h_min + buf / 2)).a[0] == pytest.approx(0.5)
    # At the threshold itself the reference still pushes up (not "pull to the threshold").
    assert task.evaluate(height_snapshot(floor + h_min)).xdot[0] == pytest.approx(gain * (buf + aim))
    # At the buffer's safe edge the activation vanishes but the reference still points out.
    edge = task.evaluate(height_snapshot(floor + h_min + buf))
    assert edge.a[0] == pytest.approx(0.0, abs=1e-15) and edge.xdot[0] == pytest.approx(gain * aim)


@pytest.mark.parametrize("buf", [0.0, -0.01])
def test_min_altitude_rejects_bad_buffer(buf):
    with pytest.raises(ValueError, match="my_altitude"):
        MinAltitudeTask("my_altitude", "F", 0.15, buf)


def test_min_altitude_missing_frame_names_the_frame():
    with pytest.raises(KeyError, match="tool_left"):
        MinAltitudeTask("min_alt", "tool_left").evaluate(height_snapshot(0.3))


# --------------------------------------------------------------------------- JointLimitsTask


AIM = 0.04
"""How far past the buffer's safe edge the joint-limit references aim in these tests [rad]."""


def panda_task(n=7, offset=0, buffer=0.1, gain=1.0, max_rate=10.0, aim=AIM):
    return JointLimitsTask(
        "joint_limits",
        np.arange(7) + offset,
        PANDA_Q_MIN,
        PANDA_Q_MAX,
        n,
        buffer,
        gain,
        max_rate,
        aim_beyond_rad=aim,
    )


def q_snapshot(q, n=None):
    q = np.asarray(q, dtype=float)
    return Snapshot(0.0, len(q) if n is None else n, q)


def test_joint_limits_jacobian_selects_the_arms_columns():
    task = panda_task(n=14, offset=7)
    v = task.evaluate(q_snapshot(np.concatenate([np.zeros(7), 0.5 * (PANDA_Q_MIN + PANDA_Q_MAX)])))
    check_value_shapes(v, 7, 14)
    expected = np.zeros((7, 14))
    expected[:, 7:] = np.eye(7)
    np.testing.assert_array_equal(v.J, expected)
    assert task.kind is TaskKind.INEQUALITY


def test_joint_limits_columns_may_differ_from_joint_indices():
    task = JointLimitsTask("jl", [0, 1], [-1, -1], [1, 1], 13, columns=[2, 5])
    v = task.evaluate(q_snapshot([0.0, 0.95], n=13))
    assert v.J.shape == (2, 13)
    assert v.J[0, 2] == 1.0 and v.J[1, 5] == 1.0 and v.J.sum() == 2.0
    assert v.a[0] == 0.0 and v.a[1] > 0.0


def test_joint_limits_activation_zero_in_the_middle_one_at_the_limits():
    task = panda_task()
    mid = 0.5 * (PANDA_Q_MIN + PANDA_Q_MAX)
    np.testing.assert_array_equal(task.evaluate(q_snapshot(mid)).a, np.zeros(7))
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MAX)).a, np.ones(7))
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MIN)).a, np.ones(7))
    # Past the limits (numerical overshoot) it stays 1.
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MAX + 0.05)).a, np.ones(7))
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MIN - 0.05)).a, np.ones(7))
    # Just outside the buffers it is 0; halfway into a buffer it is 1/2.
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MAX - 0.1001)).a, 0.0, atol=1e-12)
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MIN + 0.1001)).a, 0.0, atol=1e-12)
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MAX - 0.05)).a, 0.5, atol=1e-9)
    np.testing.assert_allclose(task.evaluate(q_snapshot(PANDA_Q_MIN + 0.05)).a, 0.5, atol=1e-9)


def test_joint_limits_reference_points_inside_near_each_limit():
    buf, gain = 0.1, 1.0
    task = panda_task(buffer=buf, gain=gain, max_rate=10.0)
    near_max = PANDA_Q_MAX - 0.03
    v = task.evaluate(q_snapshot(near_max))
    assert np.all(v.xdot < 0.0)
    np.testing.assert_allclose(v.xdot, gain * ((PANDA_Q_MAX - buf - AIM) - near_max), atol=1e-12)
    near_min = PANDA_Q_MIN + 0.03
    v = task.evaluate(q_snapshot(near_min))
    assert np.all(v.xdot > 0.0)
    np.testing.assert_allclose(v.xdot, gain * ((PANDA_Q_MIN + buf + AIM) - near_min), atol=1e-12)


def test_joint_limits_side_is_decided_by_the_middle_for_asymmetric_panda_joints():
    """Panda joint 4 [-3.0718, -0.0698] and joint 6 [-0.0175, 3.7525]: ranges not symmetric about
    0. The lab's "middle" (q_max - q_min)/2 (1.501 for joint 4, 1.885 for joint 6) is wrong."""
    buf, gain = 0.1, 1.0
    task = panda_task(buffer=buf, gain=gain, max_rate=10.0)
    j4, j6 = 3, 5
    q = 0.5 * (PANDA_Q_MIN + PANDA_Q_MAX)
    # Joint 4 in its upper buffer: the lab's middle (1.501 > q_max) would pick the lower side and
    # ask q_min + buffer + aim - q = -2.9 rad/s; the right one is q_max - buffer - aim - q = -0.05 - aim.
    q[j4] = PANDA_Q_MAX[j4] - 0.05
    # Joint 6 between the true middle 1.8675 and the lab's 1.885: upper side (q > middle), so the
    # reference is toward q_max - buffer (> 0); the lab's would be toward q_min + buffer (< 0).
    q[j6] = 1.876
    v = task.evaluate(q_snapshot(q))
    assert v.xdot[j4] == pytest.approx(-0.05 - AIM, abs=1e-12)
    assert v.a[j4] == pytest.approx(0.5, abs=1e-9)
    assert v.xdot[j6] == pytest.approx(PANDA_Q_MAX[j6] - buf - AIM - 1.876, abs=1e-12)
    assert v.xdot[j6] > 0.0
    # Joint 6 just below the true middle: lower side.
    q[j6] = 1.860
    assert task.evaluate(q_snapshot(q)).xdot[j6] == pytest.approx(
        PANDA_Q_MIN[j6] + buf + AIM - 1.860, abs=1e-12
    )
    # Joint 4 in its lower buffer: toward q_min + buffer + aim (> 0).
    q[j4] = PANDA_Q_MIN[j4] + 0.02
    assert task.evaluate(q_snapshot(q)).xdot[j4] == pytest.approx(0.08 + AIM, abs=1e-12)


@given(seeds, st.floats(min_value=0.05, max_value=0.3), st.floats(min_value=0.1, max_value=5.0))
def test_joint_limits_random_configurations_against_an_independent_computation(seed, buf, gain):
    rng = np.random.default_rng(seed)
    max_rate = 0.4
    task = panda_task(buffer=buf, gain=gain, max_rate=max_rate)
    # Sample near the limits often: half the joints within 1.5 buffers of one of them.
    q = rng.uniform(PANDA_Q_MIN - 0.02, PANDA_Q_MAX + 0.02)
    for j in range(7):
        if rng.random() < 0.5:
            q[j] = PANDA_Q_MAX[j] - rng.uniform(-0.02, 1.5 * buf)
        elif rng.random() < 0.5:
            q[j] = PANDA_Q_MIN[j] + rng.uniform(-0.02, 1.5 * buf)
    v = task.evaluate(q_snapshot(q))
    check_value_shapes(v, 7, 7)
    for j in range(7):
        lo, hi = PANDA_Q_MIN[j], PANDA_Q_MAX[j]
        a = spec_increasing(q[j], hi - buf, hi) + spec_decreasing(q[j], lo, lo + buf)
        assert v.a[j] == pytest.approx(a, abs=1e-12)
        nearer_upper = abs(hi - q[j]) < abs(q[j] - lo)  # same as q > (q_max + q_min)/2
        target = hi - buf - AIM if nearer_upper else lo + buf + AIM
        assert v.xdot[j] == pytest.approx(np.clip(gain * (target - q[j]), -max_rate, max_rate), abs=1e-12)
        assert abs(v.xdot[j]) <= max_rate
        if q[j] > hi - buf:
            assert v.xdot[j] < 0.0  # out of the upper buffer
        if q[j] < lo + buf:
            assert v.xdot[j] > 0.0  # out of the lower buffer


def test_joint_limits_reference_aims_past_the_safe_edge():
    """At the buffer's safe edge the activation vanishes; the reference still points out of the
    buffer, by ``gain * aim`` (with no aim it would vanish there too, and a joint held by a
    partial activation creeps on toward its limit)."""
    edge = PANDA_Q_MAX - 0.1
    for aim in (0.0, 0.03, 0.08):
        v = panda_task(buffer=0.1, gain=2.0, aim=aim).evaluate(q_snapshot(edge))
        np.testing.assert_allclose(v.a, 0.0, atol=1e-15)
        np.testing.assert_allclose(v.xdot, -2.0 * aim, atol=1e-12)
    with pytest.raises(ValueError, match="aim_beyond_rad"):
        panda_task(aim=-0.01)
    with pytest.raises(ValueError, match="aim_beyond"):
        JointLimitsTask("wide_aim", [0], [-1.0], [1.0], 1, buffer_rad=0.4, aim_beyond_rad=0.6)


def test_joint_limits_reference_saturates():
    task = panda_task(buffer=0.1, gain=50.0, max_rate=0.25)
    v = task.evaluate(q_snapshot(PANDA_Q_MAX))
    np.testing.assert_allclose(v.xdot, -0.25)
    v = task.evaluate(q_snapshot(PANDA_Q_MIN))
    np.testing.assert_allclose(v.xdot, 0.25)


@pytest.mark.parametrize("buf", [1.0, 2.0])
def test_joint_limits_rejects_ranges_narrower_than_two_buffers(buf):
    with pytest.raises(ValueError, match="narrow_jl"):
        JointLimitsTask("narrow_jl", [0], [-1.0], [1.0], 1, buffer_rad=buf)


def test_joint_limits_rejects_inverted_range():
    with pytest.raises(ValueError, match="inverted_jl"):
        JointLimitsTask("inverted_jl", [0], [1.0], [-1.0], 1, buffer_rad=0.1)


# Regression (JointLimitsTask.__init__, fixed):
# a buffer <= 0 is accepted (only q_max - q_min <= 2 buffer is checked). The task then fails on
# its first evaluate() with the bell's "bell needs xmax > xmin", which does not name the task.
# Suggested fix: `if buffer_rad <= 0.0: raise ValueError(f"task {name!r}: buffer_rad must be > 0 ...")`
# before the range check.
@pytest.mark.parametrize("buf", [0.0, -0.1])
def test_joint_limits_rejects_non_positive_buffer(buf):
    with pytest.raises(ValueError, match="zero_buffer_jl"):
        JointLimitsTask("zero_buffer_jl", [0], [-1.0], [1.0], 1, buffer_rad=buf)


# Regression (JointLimitsTask.__init__, fixed): limits of the
# wrong length fail inside numpy's reshape ("cannot reshape array of size 6 into shape (7,)"),
# a message that does not name the task; a `columns` of another length than `joint_indices`
# fails later with a broadcasting IndexError. Suggested fix: check
# `np.shape(q_min_rad) == np.shape(q_max_rad) == (m,)` and `len(columns) == m` and raise
# ValueError(f"task {name!r}: ...").
def test_joint_limits_rejects_bad_shapes_naming_the_task():
    with pytest.raises(ValueError, match="shape_jl"):
        JointLimitsTask("shape_jl", np.arange(7), PANDA_Q_MIN[:6], PANDA_Q_MAX, 7)
    with pytest.raises(ValueError, match="shape_jl"):
        JointLimitsTask("shape_jl", [0, 1], [-1, -1], [1, 1], 4, columns=[0, 1, 2])


def test_joint_limits_wrong_length_limits_are_rejected_at_construction():
    """Whatever the message, a wrong shape never makes a task (the weaker, current guarantee)."""
    with pytest.raises(ValueError):
        JointLimitsTask("shape_jl", np.arange(7), PANDA_Q_MIN[:6], PANDA_Q_MAX, 7)


# --------------------------------------------------------------------------- JointVelocityZeroTask


def test_joint_velocity_zero_task():
    task = JointVelocityZeroTask("stop", 5)
    v = task.evaluate(q_snapshot(np.ones(5)))
    check_value_shapes(v, 5, 5)
    np.testing.assert_array_equal(v.J, np.eye(5))
    np.testing.assert_array_equal(v.xdot, np.zeros(5))
    np.testing.assert_array_equal(v.a, np.ones(5))
    assert task.kind is TaskKind.EQUALITY and task.row_labels == ("0", "1", "2", "3", "4")

    sub = JointVelocityZeroTask("stop_vehicle", 13, columns=np.arange(7, 13), labels=tuple("abcdef"))
    v = sub.evaluate(q_snapshot(np.zeros(13)))
    check_value_shapes(v, 6, 13)
    np.testing.assert_array_equal(v.J[:, 7:], np.eye(6))
    np.testing.assert_array_equal(v.J[:, :7], np.zeros((6, 7)))


# --------------------------------------------------------------------------- FramePoseTask


@given(seeds, st.floats(min_value=0.0, max_value=3.0))
def test_frame_pose_task_jacobian_and_reference(seed, angle):
    rng = np.random.default_rng(seed)
    n = 7
    J_WF = rng.standard_normal((6, n))
    X_WF = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
    w, d = angle * unit(rng), rng.uniform(-1, 1, 3)
    X_WG = pose(rotation_exp(w) @ X_WF[:3, :3], X_WF[:3, 3] + d)  # so the error is exactly [w; d]
    gain, vmax, wmax = 0.7, 0.2, 0.5
    task = FramePoseTask("tool_pose", "F", X_WG, gain, vmax, wmax)
    assert task.kind is TaskKind.EQUALITY and task.row_labels == TWIST_LABELS
    s = frame_snapshot(n=n, X=X_WF, J=J_WF)
    v = task.evaluate(s)
    check_value_shapes(v, 6, n)
    np.testing.assert_array_equal(v.J, J_WF)
    np.testing.assert_array_equal(v.a, np.ones(6))
    np.testing.assert_allclose(task.error(s), np.concatenate([w, d]), atol=1e-9)

    def sat(x, lim):
        nx = np.linalg.norm(x)
        return x if nx <= lim else x * lim / nx

    np.testing.assert_allclose(v.xdot[:3], sat(gain * w, wmax), atol=1e-9)
    np.testing.assert_allclose(v.xdot[3:], sat(gain * d, vmax), atol=1e-12)
    assert np.linalg.norm(v.xdot[:3]) <= wmax + 1e-12
    assert np.linalg.norm(v.xdot[3:]) <= vmax + 1e-12


def test_frame_pose_task_small_error_is_not_saturated_and_zero_at_goal():
    X_WG = pose(rotation_exp(np.array([0.0, 0.0, 0.01])), np.array([0.5, 0.0, 0.59]))
    task = FramePoseTask("tool_pose", "F", X_WG, gain_1_s=2.0, max_linear_m_s=5.0, max_angular_rad_s=5.0)
    v = task.evaluate(frame_snapshot())
    np.testing.assert_allclose(v.xdot, 2.0 * np.array([0, 0, 0.01, 0.5, 0.0, 0.59]), atol=1e-12)
    v = task.evaluate(frame_snapshot(X=X_WG))
    np.testing.assert_allclose(v.xdot, np.zeros(6), atol=1e-15)


@pytest.mark.parametrize("shape", [(3, 3), (4,), (4, 3), (16,)])
def test_frame_pose_task_rejects_bad_goal_shape(shape):
    with pytest.raises(ValueError, match="object_pose"):
        FramePoseTask("object_pose", "F", np.zeros(shape))


# --------------------------------------------------------------------------- RigidGraspTask


def test_rigid_grasp_jacobian_is_the_difference_6_by_n():
    rng = np.random.default_rng(5)
    n = 14
    J_L = np.zeros((6, n))
    J_L[:, :7] = rng.standard_normal((6, 7))
    J_R = np.zeros((6, n))
    J_R[:, 7:] = rng.standard_normal((6, 7))
    s = Snapshot(
        0.0,
        n,
        np.zeros(n),
        frames={"object_left": FrameState(np.eye(4), J_L), "object_right": FrameState(np.eye(4), J_R)},
    )
    task = RigidGraspTask("rigid_grasp", "object_left", "object_right")
    assert task.kind is TaskKind.CONSTRAINT and task.kind.letter == "E"
    v = task.evaluate(s)
    check_value_shapes(v, 6, n)  # 6 x 14, not 6 x 7 (a known error of the reference report)
    np.testing.assert_array_equal(v.J, np.hstack([J_L[:, :7], -J_R[:, 7:]]))
    np.testing.assert_allclose(v.xdot, np.zeros(6), atol=1e-15)  # coincident frames: nothing to fix
    np.testing.assert_array_equal(v.a, np.ones(6))


def test_rigid_grasp_lab_variant_has_zero_reference():
    X_B = pose(rotation_exp(np.array([0.1, 0.2, 0.0])), np.array([0.01, 0.0, 0.0]))
    s = frame_snapshot(n=4, X=np.eye(4), J=np.ones((6, 4)), B=FrameState(X_B, np.zeros((6, 4))))
    v = RigidGraspTask("rigid_grasp", "F", "B", gain_1_s=0.0).evaluate(s)
    np.testing.assert_array_equal(v.xdot, np.zeros(6))
    v = RigidGraspTask("rigid_grasp", "F", "B", gain_1_s=3.0).evaluate(s)
    assert np.linalg.norm(v.xdot) > 0.0


@settings(max_examples=examples(20))
@given(seeds, st.floats(min_value=1.0, max_value=20.0))
def test_rigid_grasp_feedback_reduces_the_relative_pose_error(seed, gain):
    """Frames A and B driven by V_A - V_B = xdot (B follows any common twist) come together."""
    rng = np.random.default_rng(seed)
    X_A = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
    # B near A: a drift of a few mm and mrad, the case the feedback exists for.
    X_B = pose(rotation_exp(0.05 * unit(rng)) @ X_A[:3, :3], X_A[:3, 3] + 0.01 * unit(rng))
    task = RigidGraspTask("rigid_grasp", "A", "B", gain)
    dt = 0.002
    common = np.concatenate([0.3 * unit(rng), 0.1 * unit(rng)])

    def err(XA, XB):
        E = XB[:3, :3] @ XA[:3, :3].T
        ang = math.atan2(
            0.5 * np.linalg.norm([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]),
            0.5 * (np.trace(E) - 1),
        )
        return ang, np.linalg.norm(XB[:3, 3] - XA[:3, 3])

    ang0, pos0 = err(X_A, X_B)
    prev = ang0 + pos0
    for _ in range(int(5.0 / (gain * dt))):
        n = 1
        s = Snapshot(
            0.0,
            n,
            np.zeros(n),
            frames={"A": FrameState(X_A, np.zeros((6, n))), "B": FrameState(X_B, np.zeros((6, n)))},
        )
        xdot = task.evaluate(s).xdot
        V_B = common
        V_A = common + xdot
        X_A = pose(rotation_exp(dt * V_A[:3]) @ X_A[:3, :3], X_A[:3, 3] + dt * V_A[3:])
        X_B = pose(rotation_exp(dt * V_B[:3]) @ X_B[:3, :3], X_B[:3, 3] + dt * V_B[3:])
        ang, pos = err(X_A, X_B)
        assert ang + pos <= prev + 1e-12
        prev = ang + pos
    assert ang < 0.05 * ang0 and pos < 0.05 * pos0


# --------------------------------------------------------------------------- FrameTwistTask


def test_frame_twist_task_reads_the_value():
    rng = np.random.default_rng(9)
    n = 7
    J = rng.standard_normal((6, n))
    twist = rng.standard_normal(6)
    s = Snapshot(
        0.0,
        n,
        np.zeros(n),
        frames={"object": FrameState(np.eye(4), J)},
        values={"coop_twist": twist.tolist()},
    )
    task = FrameTwistTask("coop_reference", "object", "coop_twist")
    assert task.kind is TaskKind.CONSTRAINT
    v = task.evaluate(s)
    check_value_shapes(v, 6, n)
    np.testing.assert_array_equal(v.J, J)
    np.testing.assert_array_equal(v.xdot, twist)
    assert v.xdot.dtype == float
    np.testing.assert_array_equal(v.a, np.ones(6))
    # A different value, a different reference (it is read, not cached).
    s2 = Snapshot(0.0, n, np.zeros(n), frames=s.frames, values={"coop_twist": -twist})
    np.testing.assert_array_equal(task.evaluate(s2).xdot, -twist)
    # The kind can be chosen; a missing value is reported by name.
    assert FrameTwistTask("coop_eq", "object", "coop_twist", TaskKind.EQUALITY).kind is TaskKind.EQUALITY
    assert FrameTwistTask.kind is TaskKind.CONSTRAINT  # the instance attribute did not leak
    with pytest.raises(KeyError, match="coop_twist"):
        task.evaluate(Snapshot(0.0, n, np.zeros(n), frames=s.frames))
