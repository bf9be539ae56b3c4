"""Rigid-body helpers in numpy: skew matrices, rotation log, pose errors, Jacobian point shifts.

Twists and Jacobian rows are ``[omega; v]`` (angular first), expressed in the world frame W.
Poses are 4 x 4 homogeneous matrices ``X_AB`` (pose of B in A).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.jit import ANY_2D, FLOAT, VECTOR, jit_once, signature


def skew(w: np.ndarray) -> np.ndarray:
    """The 3 x 3 matrix ``[w]x`` with ``[w]x u = w x u``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def cross3(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors (``np.cross`` costs about 20 us a call on 3-vectors, and this runs in
    the tasks' evaluations and at every plant step)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``theta * axis`` [rad] of a rotation matrix, robust near 0 and pi."""
    # Plain floats: this runs several times per control step, where numpy's per-call overhead
    # on 3-vectors costs more than the arithmetic.
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    w = _rotation_log_floats(r00, r01, r02, r10, r11, r12, r20, r21, r22)
    return np.array(w) if w is not None else _rotation_log_near_pi(np.asarray(R, dtype=float))


def _rotation_log_floats(r00, r01, r02, r10, r11, r12, r20, r21, r22) -> tuple[float, float, float] | None:
    """:func:`rotation_log` of the matrix with these entries, or None near pi (read the axis there)."""
    ax, ay, az = r21 - r12, r02 - r20, r10 - r01
    cos_theta = min(max((r00 + r11 + r22 - 1.0) * 0.5, -1.0), 1.0)
    sin_theta = 0.5 * math.sqrt(ax * ax + ay * ay + az * az)
    theta = math.atan2(sin_theta, cos_theta)
    if theta < 1e-6:
        return 0.5 * ax, 0.5 * ay, 0.5 * az
    if cos_theta > -0.9:
        k = theta / (2.0 * sin_theta)
        return k * ax, k * ay, k * az
    return None


def _rotation_log_near_pi(R: np.ndarray) -> np.ndarray:
    # Near pi the axial part vanishes: the symmetric part is a a^T scaled, read the axis there.
    axial = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cos_theta = min(max((np.trace(R) - 1.0) * 0.5, -1.0), 1.0)
    theta = math.atan2(0.5 * float(np.linalg.norm(axial)), cos_theta)
    B = (0.5 * (R + R.T) - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    k = int(np.argmax(np.diagonal(B)))
    axis = B[:, k] / np.sqrt(B[k, k])
    if axial @ axis < 0.0:
        axis = -axis
    return theta * axis / np.linalg.norm(axis)


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector ``w`` [rad] (Rodrigues)."""
    theta = float(np.linalg.norm(w))
    K = skew(w)
    if theta < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * (K @ K)


def pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The 4 x 4 pose of rotation ``R`` and translation ``p`` [m]."""
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def inverse(X: np.ndarray) -> np.ndarray:
    """Inverse of a 4 x 4 rigid transform."""
    R = X[:3, :3]
    return pose(R.T, -R.T @ X[:3, 3])


def pose_error(X_WA: np.ndarray, X_WG: np.ndarray) -> np.ndarray:
    """Error ``[rotation log of R_WG R_WA^T [rad]; p_WG - p_WA [m]]`` from A to goal G, in W.

    A twist of frame A equal to ``k * pose_error`` (with gain ``k`` [1/s]) drives A to G.
    """
    # In plain floats (see rotation_log): R_WG R_WA^T entry (i, j) is row i of G dot row j of A.
    (a0, a1, a2, _) = X_WA.tolist()
    (g0, g1, g2, _) = X_WG.tolist()
    r = [[gi[0] * aj[0] + gi[1] * aj[1] + gi[2] * aj[2] for aj in (a0, a1, a2)] for gi in (g0, g1, g2)]
    w = _rotation_log_floats(*r[0], *r[1], *r[2])
    if w is None:
        w = _rotation_log_near_pi(np.array(r))
    return np.array([w[0], w[1], w[2], g0[3] - a0[3], g1[3] - a1[3], g2[3] - a2[3]])


def shift_jacobian(J_WA: np.ndarray, p_AB_W: np.ndarray) -> np.ndarray:
    """Jacobian of frame B fixed to frame A, from A's (rows ``[omega; v]``, both in W).

    ``v_WB = v_WA + omega x p_AB``, so the linear rows gain ``-[p_AB]x J_omega``.
    """
    J = J_WA.copy()
    J[3:] -= skew(p_AB_W) @ J_WA[:3]
    return J


def saturate(x: np.ndarray, limit: float) -> np.ndarray:
    """Scale ``x`` down uniformly so that its norm is at most ``limit`` (direction kept)."""
    norm = float(np.linalg.norm(x))
    if norm > limit > 0.0:
        return x * (limit / norm)
    return x


def saturated_twist(e: np.ndarray, gain: float, max_angular: float, max_linear: float) -> np.ndarray:
    """``gain * e`` of a ``[rotation; position]`` error, its angular and linear halves each
    :func:`saturate`-d at their limit [rad/s], [m/s] (in plain floats: once per task and step)."""
    w0, w1, w2, v0, v1, v2 = (gain * x for x in e.tolist())
    nw, nv = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2), math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    kw = max_angular / nw if nw > max_angular > 0.0 else 1.0
    kv = max_linear / nv if nv > max_linear > 0.0 else 1.0
    return np.array([w0 * kw, w1 * kw, w2 * kw, v0 * kv, v1 * kv, v2 * kv])


@jit_once(signature(VECTOR, ANY_2D, ANY_2D, FLOAT, FLOAT, FLOAT))
def pose_twist(
    X_WA: np.ndarray, X_WG: np.ndarray, gain: float, max_angular: float, max_linear: float
) -> np.ndarray:
    """:func:`saturated_twist` of :func:`pose_error`: ``gain * pose_error(X_WA, X_WG)``, its angular
    and linear halves saturated at ``max_angular`` [rad/s] and ``max_linear`` [m/s] (``inf``: none),
    compiled: the same floating-point operations as those two, in one call (the hot path of every
    pose task, where the two in Python cost ~4 us)."""
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r[i, j] = X_WG[i, 0] * X_WA[j, 0] + X_WG[i, 1] * X_WA[j, 1] + X_WG[i, 2] * X_WA[j, 2]
    ax, ay, az = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]
    cos_theta = min(max((r[0, 0] + r[1, 1] + r[2, 2] - 1.0) * 0.5, -1.0), 1.0)
    sin_theta = 0.5 * math.sqrt(ax * ax + ay * ay + az * az)
    theta = math.atan2(sin_theta, cos_theta)
    w = np.empty(3)
    if theta < 1e-6:
        w[0], w[1], w[2] = 0.5 * ax, 0.5 * ay, 0.5 * az
    elif cos_theta > -0.9:
        k = theta / (2.0 * sin_theta)
        w[0], w[1], w[2] = k * ax, k * ay, k * az
    else:  # near pi: the axis from the symmetric part, as _rotation_log_near_pi (in scalars)
        B = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                eye_ij = 1.0 if i == j else 0.0
                B[i, j] = (0.5 * (r[i, j] + r[j, i]) - cos_theta * eye_ij) / (1.0 - cos_theta)
        c = 0
        for i in range(1, 3):
            if B[i, i] > B[c, c]:
                c = i
        axis = np.empty(3)
        for i in range(3):
            axis[i] = B[i, c] / np.sqrt(B[c, c])
        if ax * axis[0] + ay * axis[1] + az * axis[2] < 0.0:
            for i in range(3):
                axis[i] = -axis[i]
        norm = np.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        for i in range(3):
            w[i] = theta * axis[i] / norm
    out = np.empty(6)
    w0, w1, w2 = gain * w[0], gain * w[1], gain * w[2]
    v0, v1, v2 = (
        gain * (X_WG[0, 3] - X_WA[0, 3]),
        gain * (X_WG[1, 3] - X_WA[1, 3]),
        gain * (X_WG[2, 3] - X_WA[2, 3]),
    )
    nw, nv = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2), math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    kw = max_angular / nw if nw > max_angular > 0.0 else 1.0
    kv = max_linear / nv if nv > max_linear > 0.0 else 1.0
    out[0], out[1], out[2] = w0 * kw, w1 * kw, w2 * kw
    out[3], out[4], out[5] = v0 * kv, v1 * kv, v2 * kv
    return out
