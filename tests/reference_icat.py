"""Reference for the optimised solver: a frozen copy of the iCAT solver and of the unified
hierarchy's solve loop as they were before the hot-path work of issue 8 (commit 703d698).

Do not optimise this file: tests/test_icat_reference.py checks that controllers/icat.py and
UnifiedHierarchy.solve give the same numbers as these functions, to 1e-12.
"""

from __future__ import annotations

import numpy as np

DEFAULT_LAMBDA = 1e-4
DEFAULT_THRESHOLD = 0.01
DEFAULT_ETA = 10.0


def reg_pinv(M: np.ndarray, lam: float = DEFAULT_LAMBDA, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Regularized pseudo-inverse of ``M`` (k x l), returned as l x k.

    Singular values ``s >= threshold`` are inverted exactly; below, ``1/s`` becomes
    ``s / (s^2 + p)`` with ``p = lam (1 + cos(pi s / threshold)) / 2``, a bell that reaches
    ``lam`` at ``s = 0``. The result is continuous in ``M`` and bounded in norm (with the
    defaults, ``lam = threshold^2``: by ``(1 + sqrt(2)) / (2 threshold)``, about 121; the
    maximum is about 109.5 near ``s = 0.84 threshold``); ``M = 0`` gives 0.
    """
    M = np.asarray(M, dtype=float)
    if M.size == 0:
        return np.zeros(M.shape[::-1])
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    p = np.where(s < threshold, lam * 0.5 * (1.0 + np.cos(np.pi * s / threshold)), 0.0)
    denom = s * s + p
    # s = 0 with lam = 0 would divide 0 by 0: such a direction is simply not inverted.
    s_plus = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return (Vt.T * s_plus) @ U.T


try:  # numpy's eigh without its Python-side checks, as the solver used it
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:  # pragma: no cover - other numpy layouts
    _eigh = np.linalg.eigh


def _reg_pinv_psd(M: np.ndarray, lam: float, threshold: float) -> np.ndarray:
    """``reg_pinv`` of a symmetric positive semi-definite ``M``: its SVD is its eigen-
    decomposition, which ``eigh`` computes several times faster than ``svd``."""
    w, V = _eigh(M)
    s = np.maximum(w, 0.0)
    # The bell vanishes at s = threshold: clamping s there gives p = 0 above it, no branch.
    p = (0.5 * lam) * (1.0 + np.cos((np.pi / threshold) * np.minimum(s, threshold)))
    denom = s * s + p
    if lam > 0.0:
        s_plus = s / denom
    else:
        s_plus = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return (V * s_plus) @ V.T


_IDENTITIES: dict[int, np.ndarray] = {}


def _identity(n: int) -> np.ndarray:
    """A shared, read-only n x n identity (allocated once per size)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = np.eye(n)
        eye.setflags(write=False)
        _IDENTITIES[n] = eye
    return eye


def _activation_vector(A: np.ndarray, m: int) -> np.ndarray:
    a = np.asarray(A, dtype=float)
    if a.ndim == 2:
        a = np.diagonal(a)
    if a.shape != (m,):
        raise ValueError(f"activation has shape {np.shape(A)}, expected ({m},) or ({m}, {m})")
    return a


def _weighted_pinv(
    X: np.ndarray, a: np.ndarray, R: np.ndarray | None, lam: float, threshold: float, eta: float
) -> np.ndarray:
    """``X^{#,A,Q} = RegPinv(X^T A X + eta R^T R) X^T A A`` with ``R = I - Q`` (None: Q = I)."""
    XtA = X.T * a
    M = XtA @ X
    if R is not None:
        M = M + eta * (R.T @ R)
    return _reg_pinv_psd(M, lam, threshold) @ (XtA * a)


def icat_level(
    A: np.ndarray,
    J: np.ndarray,
    Q: np.ndarray,
    rho: np.ndarray,
    xdot: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> tuple[np.ndarray, np.ndarray]:
    """One priority level of iCAT: returns the updated ``(Q, rho)``.

    ``A``: activation (m entries in [0, 1], or m x m diagonal); ``J``: m x n; ``Q``: n x n
    projector of the levels above; ``rho``: n, the command so far; ``xdot``: m reference.
    """
    J = np.atleast_2d(np.asarray(J, dtype=float))
    m, n = J.shape
    a = _activation_vector(A, m)
    xdot = np.asarray(xdot, dtype=float).reshape(m)
    X = J @ Q
    R = _identity(n) - Q
    P2 = _weighted_pinv(X, a, None, lam, threshold, eta)
    # With nothing above (Q = I) the regularisation term vanishes and P1 is P2.
    P1 = P2 if not R.any() else _weighted_pinv(X, a, R, lam, threshold, eta)
    W = X @ P1
    QP2W = Q @ P2 @ W
    rho_new = rho - QP2W @ (J @ rho) + QP2W @ xdot
    Q_new = Q - Q @ (P2 @ X)
    return Q_new, rho_new


def solve(levels, n: int, lam: float, threshold: float, eta: float) -> np.ndarray:
    """``icat.solve`` as it was: every level, then the residual damping."""
    Q = np.eye(n)
    rho = np.zeros(n)
    for A, J, xdot in levels:
        Q, rho = icat_level(A, J, Q, rho, xdot, lam, threshold, eta)
    _, rho = icat_level(np.ones(n), np.eye(n), Q, rho, np.zeros(n), lam, threshold, eta)
    return rho


def stack_levels(parts):
    a = np.concatenate([np.asarray(p[0], dtype=float).reshape(-1) for p in parts])
    J = np.vstack([np.atleast_2d(p[1]) for p in parts])
    xdot = np.concatenate([np.asarray(p[2], dtype=float).reshape(-1) for p in parts])
    return a, J, xdot


def hierarchy_solve(hierarchy, s, state, params) -> tuple[np.ndarray, dict]:
    """``UnifiedHierarchy.solve`` as it was: returns ``ydot`` and, per evaluated task, its
    ``(a, J, xdot)``. The transition factors are the hierarchy's own (not frozen here)."""
    n = s.n
    Q = np.eye(n)
    rho = np.zeros(n)
    records = {}
    for level in hierarchy.levels:
        parts = []
        for task in level:
            factor = hierarchy.transition_factor(task, state, s.t)
            if factor <= 0.0:
                continue
            value = task.evaluate(s)
            records[task.name] = (value.a * factor, value.J, value.xdot)
            parts.append(records[task.name])
        if not parts:
            continue
        if len(parts) == 1:
            a, J, xdot = parts[0]
        else:
            a, J, xdot = stack_levels(parts)
        Q, rho = icat_level(a, J, Q, rho, xdot, params.lam, params.threshold, params.eta)
    _, rho = icat_level(np.ones(n), np.eye(n), Q, rho, np.zeros(n), params.lam, params.threshold, params.eta)
    return rho, records


def rotation_log(R: np.ndarray) -> np.ndarray:
    """``controllers.se3.rotation_log`` as it was (numpy on 3-vectors), for the equality test."""
    axial = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cos_theta = float(np.clip((np.trace(R) - 1.0) * 0.5, -1.0, 1.0))
    sin_theta = 0.5 * float(np.linalg.norm(axial))
    theta = float(np.arctan2(sin_theta, cos_theta))
    if theta < 1e-6:
        return 0.5 * axial
    if cos_theta > -0.9:
        return theta / (2.0 * sin_theta) * axial
    B = (0.5 * (R + R.T) - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    k = int(np.argmax(np.diagonal(B)))
    axis = B[:, k] / np.sqrt(B[k, k])
    if axial @ axis < 0.0:
        axis = -axis
    return theta * axis / np.linalg.norm(axis)
