"""Rigid-body helpers (``controllers.se3``), tested against independent math.

Conventions of the spec: twists and Jacobian rows are ``[omega; v]`` in the world frame W,
``v`` the velocity of the frame's origin; poses are 4 x 4 ``X_WF``.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.se3 import (
    inverse,
    pose,
    pose_error,
    pose_twist,
    rotation_exp,
    rotation_log,
    saturate,
    saturated_twist,
    shift_jacobian,
    skew,
)
from tests.profiles import examples

seeds = st.integers(min_value=0, max_value=2**32 - 1)


# --------------------------------------------------------------------------- helpers


def unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation from a QR factorisation (independent of rotation_exp)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0.0:
        q[:, 0] = -q[:, 0]
    return q


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues written out element by element (an independent transcription)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def angle_between(R1: np.ndarray, R2: np.ndarray) -> float:
    """Geodesic distance between two rotations [rad], via a numerically safe atan2."""
    E = R1.T @ R2
    s = 0.5 * np.linalg.norm([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    c = 0.5 * (np.trace(E) - 1.0)
    return math.atan2(s, c)


# --------------------------------------------------------------------------- skew, exp, log


@given(seeds)
def test_skew_is_the_cross_product(seed):
    rng = np.random.default_rng(seed)
    w, u = rng.standard_normal(3), rng.standard_normal(3)
    np.testing.assert_allclose(skew(w) @ u, np.cross(w, u), atol=1e-12)
    np.testing.assert_allclose(skew(w), -skew(w).T, atol=0.0)


@given(seeds, st.floats(min_value=0.0, max_value=math.pi))
def test_rotation_exp_matches_rodrigues_and_is_a_rotation(seed, angle):
    rng = np.random.default_rng(seed)
    axis = unit(rng)
    R = rotation_exp(angle * axis)
    np.testing.assert_allclose(R, axis_angle_matrix(axis, angle), atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    # The axis is fixed by the rotation.
    np.testing.assert_allclose(R @ axis, axis, atol=1e-12)


@given(seeds, st.floats(min_value=1e-6, max_value=math.pi - 1e-2))
def test_log_exp_roundtrip_generic_angles(seed, angle):
    rng = np.random.default_rng(seed)
    w = angle * unit(rng)
    np.testing.assert_allclose(rotation_log(rotation_exp(w)), w, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-15, 1e-12, 1e-9, 5e-7, 1e-6, 2e-6, 1e-5, 1e-3])
def test_log_exp_roundtrip_near_zero(angle):
    rng = np.random.default_rng(7)
    for _ in range(50):
        w = angle * unit(rng)
        w_back = rotation_log(rotation_exp(w))
        np.testing.assert_allclose(w_back, w, atol=1e-12 + 1e-9 * angle)


def test_log_of_identity_is_zero():
    np.testing.assert_array_equal(rotation_log(np.eye(3)), np.zeros(3))


@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-4 * 1.5, 1e-3, 1e-2])
def test_log_exp_roundtrip_near_pi(gap):
    """At pi and at pi - gap (the band just below pi is tested separately, below) the log
    gives a rotation vector whose exponential is the same rotation, of angle pi - gap."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        axis = unit(rng)
        R = axis_angle_matrix(axis, math.pi - gap)
        w = rotation_log(R)
        assert np.linalg.norm(w) == pytest.approx(math.pi - gap, abs=1e-6)
        assert abs(abs(w @ axis) - (math.pi - gap)) < 1e-6  # along +-axis
        assert angle_between(rotation_exp(w), R) < 1e-6


def test_log_at_exactly_pi_about_coordinate_axes():
    for axis in np.eye(3):
        R = axis_angle_matrix(axis, math.pi)
        w = rotation_log(R)
        np.testing.assert_allclose(np.abs(w), math.pi * axis, atol=1e-7)


# Regression (rotation_log, near-pi branch, fixed in 6fc4e9a): for angles in
# (pi - 1e-4, pi) the axis was read from column k of B = (R + I)/2, which still holds the skew
# part sin(theta)/2 [a]x, so the axis was wrong by O(pi - theta): the roundtrip error reached
# ~1e-4 rad at theta = pi - 1e-4 (~1e-9 just outside the band). Fix: the symmetric part,
# B = ((R + R^T)/2 - cos(theta) I) / (1 - cos(theta)) = a a^T, and theta = atan2(|axial|/2, cos).
# Fixed in 6fc4e9a (while this test was being written); this test fails on 9d01e4f's
# rotation_log (worst error 1.2e-4 rad) and guards the fix.
def test_log_exp_roundtrip_just_below_pi():
    rng = np.random.default_rng(3)
    worst = 0.0
    for gap in (1e-6, 1e-5, 5e-5, 9e-5):
        for _ in range(200):
            R = axis_angle_matrix(unit(rng), math.pi - gap)
            worst = max(worst, angle_between(rotation_exp(rotation_log(R)), R))
    assert worst < 1e-6


@given(seeds)
def test_exp_log_of_random_rotations(seed):
    R = random_rotation(np.random.default_rng(seed))
    w = rotation_log(R)
    assert np.linalg.norm(w) <= math.pi + 1e-12
    assert angle_between(rotation_exp(w), R) < 1e-6


# --------------------------------------------------------------------------- poses


@given(seeds)
def test_inverse_and_pose(seed):
    rng = np.random.default_rng(seed)
    R, p = random_rotation(rng), rng.standard_normal(3)
    X = pose(R, p)
    np.testing.assert_allclose(X[:3, :3], R)
    np.testing.assert_allclose(X[:3, 3], p)
    np.testing.assert_allclose(X[3], [0, 0, 0, 1])
    np.testing.assert_allclose(X @ inverse(X), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(inverse(X) @ X, np.eye(4), atol=1e-12)


@given(seeds, st.floats(min_value=0.0, max_value=math.pi - 1e-2))
def test_pose_error_is_world_rotation_vector_and_position_difference(seed, angle):
    """Goal built as ``R_G = exp(w) R_A``, ``p_G = p_A + d``: the error is exactly ``[w; d]``."""
    rng = np.random.default_rng(seed)
    X_WA = pose(random_rotation(rng), rng.standard_normal(3))
    w, d = angle * unit(rng), rng.standard_normal(3)
    X_WG = pose(axis_angle_matrix(w / max(np.linalg.norm(w), 1e-300), angle) @ X_WA[:3, :3], X_WA[:3, 3] + d)
    e = pose_error(X_WA, X_WG)
    np.testing.assert_allclose(e[:3], w, atol=1e-9)
    np.testing.assert_allclose(e[3:], d, atol=1e-12)
    np.testing.assert_allclose(pose_error(X_WG, X_WG), np.zeros(6), atol=1e-12)


@settings(max_examples=examples(15))
@given(seeds, st.floats(min_value=1.0, max_value=5.0))
def test_pose_error_drives_a_frame_to_its_goal(seed, k):
    """Integrating ``R <- exp(dt k e_w) R``, ``p <- p + dt k e_v`` (a twist ``k e`` held for dt)
    contracts the error by exactly ``1 - k dt`` per step and converges to the goal."""
    rng = np.random.default_rng(seed)
    X = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
    X_WG = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
    dt = 0.02
    e = pose_error(X, X_WG)
    if np.linalg.norm(e[:3]) > math.pi - 0.05:  # the log's branch cut: keep clear of it
        X_WG = pose(rotation_exp(-0.1 * e[:3] / np.linalg.norm(e[:3])) @ X_WG[:3, :3], X_WG[:3, 3])
        e = pose_error(X, X_WG)
    steps = int(math.ceil(22.0 / (k * dt)))
    for _ in range(steps):
        twist = k * e
        X = pose(rotation_exp(dt * twist[:3]) @ X[:3, :3], X[:3, 3] + dt * twist[3:])
        e_new = pose_error(X, X_WG)
        assert np.linalg.norm(e_new[:3]) == pytest.approx((1 - k * dt) * np.linalg.norm(e[:3]), abs=1e-9)
        np.testing.assert_allclose(e_new[3:], (1 - k * dt) * e[3:], atol=1e-12)
        e = e_new
    assert np.linalg.norm(e) < 1e-7
    assert angle_between(X[:3, :3], X_WG[:3, :3]) < 1e-7
    np.testing.assert_allclose(X[:3, 3], X_WG[:3, 3], atol=1e-7)


# --------------------------------------------------------------------------- Jacobian shift


class RandomChain:
    """A random spatial chain of revolute joints (product of exponentials), with its geometric
    Jacobian written from first principles: column i = ``[a_i; a_i x (p_F - c_i)]``."""

    def __init__(self, rng: np.random.Generator, n: int):
        self.axes = [unit(rng) for _ in range(n)]  # joint axes in the zero configuration
        self.points = [rng.uniform(-0.5, 0.5, 3) for _ in range(n)]  # points on the axes
        self.X_tip0 = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
        self.n = n

    def _joint_transform(self, i: int, angle: float) -> np.ndarray:
        R = axis_angle_matrix(self.axes[i], angle)
        c = self.points[i]
        return pose(R, c - R @ c)

    def fk(self, q: np.ndarray) -> np.ndarray:
        X = np.eye(4)
        for i in range(self.n):
            X = X @ self._joint_transform(i, q[i])
        return X @ self.X_tip0

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        J = np.zeros((6, self.n))
        X_tip = self.fk(q)
        X = np.eye(4)
        for i in range(self.n):
            a = X[:3, :3] @ self.axes[i]  # the axis and its point, moved by the joints before i
            c = X[:3, :3] @ self.points[i] + X[:3, 3]
            J[:3, i] = a
            J[3:, i] = np.cross(a, X_tip[:3, 3] - c)
            X = X @ self._joint_transform(i, q[i])
        return J


@settings(max_examples=examples(30))
@given(seeds, st.integers(min_value=1, max_value=7))
def test_shift_jacobian_matches_finite_differences_of_an_attached_point(seed, n):
    rng = np.random.default_rng(seed)
    chain = RandomChain(rng, n)
    q = rng.uniform(-math.pi, math.pi, n)
    X_WA = chain.fk(q)
    J_WA = chain.jacobian(q)
    p_AB_A = rng.uniform(-0.5, 0.5, 3)  # point B, rigidly attached to A (in A's axes)
    J_WB = shift_jacobian(J_WA, X_WA[:3, :3] @ p_AB_A)
    assert J_WB.shape == (6, n)
    h = 1e-6
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        Xp, Xm = chain.fk(q + dq), chain.fk(q - dq)
        # Angular velocity from the rotation difference; point velocity by central difference.
        omega_fd = rotation_log(Xp[:3, :3] @ Xm[:3, :3].T) / (2 * h)
        pB_p = Xp[:3, 3] + Xp[:3, :3] @ p_AB_A
        pB_m = Xm[:3, 3] + Xm[:3, :3] @ p_AB_A
        v_fd = (pB_p - pB_m) / (2 * h)
        # The chain's own Jacobian is right (checks the helper) ...
        np.testing.assert_allclose(J_WA[:3, i], omega_fd, atol=1e-7)
        np.testing.assert_allclose(J_WA[3:, i], (Xp[:3, 3] - Xm[:3, 3]) / (2 * h), atol=1e-7)
        # ... and the shifted one gives B's velocity; the angular rows are unchanged.
        np.testing.assert_allclose(J_WB[:3, i], omega_fd, atol=1e-7)
        np.testing.assert_allclose(J_WB[3:, i], v_fd, atol=1e-7)
    np.testing.assert_array_equal(J_WB[:3], J_WA[:3])


def test_shift_jacobian_does_not_modify_its_input():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((6, 4))
    J0 = J.copy()
    shift_jacobian(J, np.array([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(J, J0)


def test_shift_jacobian_by_zero_is_identity():
    J = np.random.default_rng(1).standard_normal((6, 5))
    np.testing.assert_array_equal(shift_jacobian(J, np.zeros(3)), J)


# --------------------------------------------------------------------------- saturate


@given(seeds, st.floats(min_value=1e-3, max_value=10.0), st.floats(min_value=1e-3, max_value=10.0))
def test_saturate_bounds_the_norm_and_keeps_the_direction(seed, scale, limit):
    x = scale * np.random.default_rng(seed).standard_normal(3)
    y = saturate(x, limit)
    assert np.linalg.norm(y) <= limit * (1 + 1e-12) or np.array_equal(y, x)
    if np.linalg.norm(x) <= limit:
        np.testing.assert_array_equal(y, x)
    else:
        assert np.linalg.norm(y) == pytest.approx(limit, rel=1e-12)
        np.testing.assert_allclose(y / np.linalg.norm(y), x / np.linalg.norm(x), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.5, 2.0, math.pi - 0.2, math.pi - 1e-5, math.pi])
@pytest.mark.parametrize("limits", [(math.inf, math.inf), (0.5, 0.2), (1e-3, 1e3), (1e3, 1e-3)])
def test_compiled_pose_twist_is_the_saturated_pose_error(angle, limits):
    """``pose_twist`` (compiled, the pose tasks' hot path) gives ``saturated_twist(pose_error)``
    to rounding: every branch of the rotation log (small, generic, near pi), each half saturated
    or not."""
    rng = np.random.default_rng(int(angle * 1e6))
    for _ in range(20):
        X_WA = pose(rotation_exp(rng.uniform(-2, 2, 3)), rng.uniform(-1, 1, 3))
        axis = rng.standard_normal(3)
        X_WG = pose(rotation_exp(angle * axis / np.linalg.norm(axis)) @ X_WA[:3, :3], rng.uniform(-1, 1, 3))
        for gain in (1.0, 50.0):
            expected = saturated_twist(pose_error(X_WA, X_WG), gain, *limits)
            np.testing.assert_allclose(
                pose_twist(X_WA, X_WG, gain, *limits), expected, rtol=1e-13, atol=1e-13
            )
