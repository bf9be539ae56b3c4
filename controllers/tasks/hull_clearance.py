"""The hull's predicted clearance over the seabed, from downward range beams and the known hull geometry.

Each beam i starts at ``o_i`` (in the vehicle frame V, on the hull bottom) and looks along -z_V; with its
held range ``r_i`` it hits the seabed at ``p_i = p_WV + R_WV (o_i - r_i e_z)``. A plane
``z = a + b x + c y`` is fitted to the fresh hits (least squares, at least three not in a line); the
predicted clearance is the smallest height of a hull-bottom corner ``k_j`` above that plane,
``h = min_j (z_j - a - b x_j - c y_j)`` (the bottom face is flat, so over a plane its lowest point is a
corner), or a beam origin's height above its own hit (carried under it along the plane's slope) if
smaller (a bulge under the hull, which the plane smooths out, is seen by the beam over it), and its
Jacobian over the command is ``[-b, -c, 1] J_v(k*)`` at the lowest point ``k*``
(``J_v(k) = J_WV[v] - [p_k - p_WV]x J_WV[omega]``): the plane is fixed in the world.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from controllers.jit import jit
from controllers.snapshot import Snapshot


class Clearance(NamedTuple):
    """A prediction: ``clearance_m`` [m], its Jacobian ``J`` (1 x n) over the command, the lowest corner
    ``p_WK`` [m], the plane's slopes ``(b, c)`` (dz/dx, dz/dy) and how many beams it used."""

    clearance_m: float
    J: np.ndarray
    p_WK: np.ndarray
    slope: tuple[float, float]
    beams_used: int


def hull_bottom_corners_V(hull_size_m, hull_centre_V=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The four bottom corners of a box hull ``[lx, ly, lz]`` centred at ``hull_centre_V``, (4, 3) [m]."""
    lx, ly, lz = (float(c) / 2 for c in hull_size_m)
    c = np.asarray(hull_centre_V, dtype=float)
    return c + np.array([[sx * lx, sy * ly, -lz] for sx in (1.0, -1.0) for sy in (1.0, -1.0)])


@jit
def _predict(X_WV, J_WV, origins_V, ranges_m, usable, corners_V, J_out):  # pragma: no cover - compiled
    """:meth:`HullClearanceEstimate.predict`'s numbers, compiled: ``(clearance_m, b, c, beams used,
    lowest point index, p_WK)`` with ``J_out`` (1 x n) filled; ``beams used < 3`` or a degenerate
    plane give a NaN clearance. Points: the corners first, then the usable beams' origins."""
    n_beams = origins_V.shape[0]
    hits = np.empty((n_beams, 3))
    origins_W = np.empty((n_beams, 3))
    m = 0
    mx = my = mz = 0.0
    for i in range(n_beams):
        if not usable[i]:
            continue
        for r in range(3):
            o = X_WV[r, 3]
            for k in range(3):
                o += X_WV[r, k] * origins_V[i, k]
            origins_W[m, r] = o
            hits[m, r] = o - ranges_m[i] * X_WV[r, 2]
        mx += hits[m, 0]
        my += hits[m, 1]
        mz += hits[m, 2]
        m += 1
    nan3 = np.full(3, np.nan)
    if m < 3:
        return np.nan, 0.0, 0.0, m, -1, nan3
    mx, my, mz = mx / m, my / m, mz / m
    sxx = sxy = syy = sxz = syz = 0.0
    for i in range(m):
        dx, dy, dz = hits[i, 0] - mx, hits[i, 1] - my, hits[i, 2] - mz
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
        sxz += dx * dz
        syz += dy * dz
    det = sxx * syy - sxy * sxy
    if not det > 1e-12 * max(1.0, (sxx + syy) ** 2) or sxx + syy < 1e-6:
        return np.nan, 0.0, 0.0, m, -1, nan3
    b = (syy * sxz - sxy * syz) / det
    c = (sxx * syz - sxy * sxz) / det
    a = mz - b * mx - c * my
    best, best_j = np.inf, -1
    p_best = np.zeros(3)
    for j in range(corners_V.shape[0] + m):
        p = np.empty(3)
        if j < corners_V.shape[0]:
            for r in range(3):
                v = X_WV[r, 3]
                for k in range(3):
                    v += X_WV[r, k] * corners_V[j, k]
                p[r] = v
            gap = p[2] - (a + b * p[0] + c * p[1])
        else:  # a beam's origin over its own hit, carried under it along the plane's slope
            i = j - corners_V.shape[0]
            for r in range(3):
                p[r] = origins_W[i, r]
            under = hits[i, 2] + b * (p[0] - hits[i, 0]) + c * (p[1] - hits[i, 1])
            gap = p[2] - under
        if gap < best:
            best, best_j = gap, j
            for r in range(3):  # not p_best[:] = p: numba's slice assignment compiles ~2 s of error path
                p_best[r] = p[r]
    # J = [-b, -c, 1] (J_v - [r]x J_w), r = p_WK - p_WV: v_K = v_V + w x r
    rx, ry, rz = p_best[0] - X_WV[0, 3], p_best[1] - X_WV[1, 3], p_best[2] - X_WV[2, 3]
    for col in range(J_WV.shape[1]):
        wx, wy, wz = J_WV[0, col], J_WV[1, col], J_WV[2, col]
        vx = J_WV[3, col] + wy * rz - wz * ry
        vy = J_WV[4, col] + wz * rx - wx * rz
        vz = J_WV[5, col] + wx * ry - wy * rx
        J_out[0, col] = -b * vx - c * vy + vz
    return best, b, c, m, best_j, p_best


@jit
def _predict_rows(X_VW_T, origins_V, ranges_m, usable, corners_V):  # pragma: no cover - compiled
    """:func:`_predict`'s clearance for every row of a log (``X_VW_T`` N x 4 x 4: each row's pose
    ``X_WV`` transposed, so that ``X_VW_T[k].T`` is column-major like Drake's live poses and
    :func:`_predict` compiles once; ranges and usable N x n)."""
    out = np.empty(X_VW_T.shape[0])
    J0 = np.zeros((6, 1))
    J = np.zeros((1, 1))
    for k in range(X_VW_T.shape[0]):
        out[k] = _predict(X_VW_T[k].T, J0, origins_V, ranges_m[k], usable[k], corners_V, J)[0]
    return out


class HullClearanceEstimate:
    """The predicted hull clearance (module docstring) of snapshot frame ``frame`` (the vehicle), from
    snapshot values ``range_value`` (each beam's held range [m]) and ``age_value`` (their ages [s]);
    a beam older than ``max_age_s`` or without a return is left out."""

    def __init__(
        self,
        frame: str,
        range_value: str,
        age_value: str | None,
        origins_V,
        hull_size_m,
        max_age_s: float = math.inf,
        hull_centre_V=(0.0, 0.0, 0.0),
    ):
        self.frame = frame
        self.range_value = range_value
        self.age_value = age_value
        self.origins_V = np.array(origins_V, dtype=float).reshape(-1, 3)
        self.corners_V = hull_bottom_corners_V(hull_size_m, hull_centre_V)
        if not max_age_s > 0.0:
            raise ValueError(f"max_age_s must be > 0, got {max_age_s}")
        self.max_age_s = float(max_age_s)

    def fresh(self, s: Snapshot) -> np.ndarray:
        """Mask of the beams whose held range is usable."""
        r = s.value(self.range_value)
        ok = np.isfinite(r)
        if self.age_value is not None:
            ok &= s.value(self.age_value) <= self.max_age_s
        return ok

    def predict(self, s: Snapshot) -> Clearance | None:
        """The prediction, or None when fewer than three usable beams span a plane."""
        f = s.frame(self.frame)
        J = np.empty((1, f.J_WF.shape[1]))
        h, b, c, used, _, p_WK = _predict(
            f.X_WF, f.J_WF, self.origins_V, s.value(self.range_value), self.fresh(s), self.corners_V, J
        )
        if not math.isfinite(h):
            return None
        return Clearance(float(h), J, p_WK, (float(b), float(c)), int(used))

    def clearance_rows_m(self, X_WV: np.ndarray, ranges_m: np.ndarray, ages_s: np.ndarray) -> np.ndarray:
        """The predicted clearance [m] of every row of a log (NaN where no plane can be fitted)."""
        usable = np.isfinite(ranges_m)
        if self.age_value is not None:
            usable &= ages_s <= self.max_age_s
        return _predict_rows(
            np.ascontiguousarray(np.transpose(np.asarray(X_WV, dtype=float), (0, 2, 1))),
            self.origins_V,
            np.ascontiguousarray(ranges_m, dtype=float),
            usable,
            self.corners_V,
        )

    def clearance_m(self, s: Snapshot) -> float:
        """The predicted clearance [m] (NaN when no plane can be fitted)."""
        c = self.predict(s)
        return math.nan if c is None else c.clearance_m
