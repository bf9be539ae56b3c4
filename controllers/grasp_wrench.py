"""The internal part of the wrenches several grips apply to one object: what squeezes or twists it."""

from __future__ import annotations

import math

import numpy as np

from controllers.jit import ANY_1D, ANY_2D, VECTOR, jit, jit_once, signature


def shift_to_origin(p_OG: np.ndarray) -> np.ndarray:
    """``W`` (6 x 6): a wrench ``[torque; force]`` at point ``p_OG`` becomes the same wrench at the
    object origin, ``[torque + p_OG x force; force]`` (same frame)."""
    x, y, z = p_OG
    W = np.eye(6)
    W[:3, 3:] = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
    return W


def grasp_matrix(points_OG: list[np.ndarray]) -> np.ndarray:
    """``G = [W_1 ... W_k]`` (6 x 6k): the grips' wrenches at their points -> their resultant at O."""
    return np.hstack([shift_to_origin(np.asarray(p, dtype=float)) for p in points_OG])


def internal_wrenches(points_OG: list[np.ndarray], wrenches_G: list[np.ndarray]) -> list[np.ndarray]:
    """Each grip's internal wrench [N m; N] at its point: the grips' wrenches minus the minimum-norm
    distribution ``G^+ G h`` of their resultant. The internal parts add up to no resultant
    (``G h_int = 0``): they squeeze, stretch or twist the object and neither carry nor accelerate it.
    A resultant carried by forces alone (the weight of a bar held at both ends) has no internal part."""
    G = grasp_matrix(points_OG)
    h = np.concatenate([np.asarray(w, dtype=float) for w in wrenches_G])
    internal = h - np.linalg.pinv(G) @ (G @ h)
    return [internal[6 * i : 6 * i + 6] for i in range(len(wrenches_G))]


# Written in scalars: numba's np.cross, matrix products and slice assignment each compile their own
# machinery, several seconds of a fresh checkout's first dynamic run. grip_wrench has one signature
# (jit_once: any layout, read-only or not), so its callees see one set of argument types too.


@jit
def _point_velocity(v_WB, w_WB, p_WP, X_WB):  # pragma: no cover - compiled
    """``v_WB + w_WB x (p_WP - p_WB)`` [m/s]: the velocity of body B's material point at ``p_WP``."""
    rx, ry, rz = p_WP[0] - X_WB[0, 3], p_WP[1] - X_WB[1, 3], p_WP[2] - X_WB[2, 3]
    out = np.empty(3)
    out[0] = v_WB[0] + (w_WB[1] * rz - w_WB[2] * ry)
    out[1] = v_WB[1] + (w_WB[2] * rx - w_WB[0] * rz)
    out[2] = v_WB[2] + (w_WB[0] * ry - w_WB[1] * rx)
    return out


@jit
def spring_damper_wrench(
    X_WG: np.ndarray,
    w_WG: np.ndarray,
    v_WG: np.ndarray,
    X_WA: np.ndarray,
    w_WA: np.ndarray,
    v_WA: np.ndarray,
    gains: np.ndarray,
) -> np.ndarray:
    """The wrench ``[torque; force]`` [N m; N] (world-expressed, at G's origin) that a 6-DOF
    spring-damper with rest at ``X_WG == X_WA`` applies to the body of frame G: ``force = -k (p_G - p_A)
    - c (v_G - v_A)``, ``torque = -k_r theta - c_r (w_G - w_A)`` with ``theta`` the rotation vector of
    ``R_WG R_WA^T``. ``v_WG``, ``v_WA``: the velocities of the two bodies' material points at G's origin;
    ``gains = [k, c, k_r, c_r]`` [N/m, N s/m, N m/rad, N m s/rad]."""
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = X_WG[i, 0] * X_WA[j, 0] + X_WG[i, 1] * X_WA[j, 1] + X_WG[i, 2] * X_WA[j, 2]
    axial = np.empty(3)
    axial[0], axial[1], axial[2] = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    cos_theta = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5, -1.0), 1.0)
    sin_theta = 0.5 * math.sqrt(axial[0] ** 2 + axial[1] ** 2 + axial[2] ** 2)
    theta = math.atan2(sin_theta, cos_theta)
    theta_W = np.empty(3)
    if cos_theta > -0.9:  # theta / (2 sin theta) -> 1/2 at 0
        k = 0.5 if theta < 1e-9 else theta / (2.0 * sin_theta)
        for i in range(3):
            theta_W[i] = k * axial[i]
    else:  # near pi the axial part vanishes: the axis from the symmetric part's largest diagonal entry
        j = 0  # the first largest of S's diagonal, S = (R + R^T) / 2 - cos_theta I (as np.argmax)
        for i in range(1, 3):
            if R[i, i] - cos_theta > R[j, j] - cos_theta:
                j = i
        # S = (1 - cos theta) u u^T: its column j over sqrt(S_jj) is u scaled by sqrt(1 - cos theta),
        # so it is normalised (before stop 28 it was not: near pi the torque was ~1.4 times too large).
        axis = np.empty(3)
        for i in range(3):
            axis[i] = 0.5 * (R[i, j] + R[j, i]) - (cos_theta if i == j else 0.0)
        norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        if axial[0] * axis[0] + axial[1] * axis[1] + axial[2] * axis[2] < 0.0:
            norm = -norm
        for i in range(3):
            theta_W[i] = theta * (axis[i] / norm)
    k_lin, c_lin, k_rot, c_rot = gains[0], gains[1], gains[2], gains[3]
    out = np.empty(6)
    for i in range(3):
        out[i] = -k_rot * theta_W[i] - c_rot * (w_WG[i] - w_WA[i])
        out[3 + i] = -k_lin * (X_WG[i, 3] - X_WA[i, 3]) - c_lin * (v_WG[i] - v_WA[i])
    return out


@jit_once(signature((VECTOR, VECTOR), ANY_2D, ANY_1D, ANY_1D, ANY_2D, ANY_2D, ANY_1D, ANY_1D, ANY_2D, ANY_1D))
def grip_wrench(
    X_WO: np.ndarray,
    w_WO: np.ndarray,
    v_WO: np.ndarray,
    X_OG: np.ndarray,
    X_WL: np.ndarray,
    w_WL: np.ndarray,
    v_WL: np.ndarray,
    X_LA: np.ndarray,
    gains: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One grip between the object O (its grip frame G, ``X_OG``) and the anchor frame A fixed on body L
    (``X_LA``), from both bodies' poses and spatial velocities (world, at their origins): the grip point
    ``p_WG`` [m] and the wrench on O at that point, world-expressed ``[torque; force]`` [N m; N]
    (:func:`spring_damper_wrench`; the body L receives its opposite)."""
    X_WG = np.empty((4, 4))
    X_WA = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            g = 0.0
            a = 0.0
            for k in range(4):
                g += X_WO[i, k] * X_OG[k, j]
                a += X_WL[i, k] * X_LA[k, j]
            X_WG[i, j] = g
            X_WA[i, j] = a
    p_WG = np.empty(3)
    for i in range(3):
        p_WG[i] = X_WG[i, 3]
    v_WG = _point_velocity(v_WO, w_WO, p_WG, X_WO)
    v_WA = _point_velocity(v_WL, w_WL, p_WG, X_WL)
    return p_WG, spring_damper_wrench(X_WG, w_WO, v_WG, X_WA, w_WL, v_WA, gains)
