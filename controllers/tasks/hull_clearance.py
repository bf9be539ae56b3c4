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

from controllers.se3 import skew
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


def seabed_hits_W(X_WV: np.ndarray, origins_V: np.ndarray, ranges_m: np.ndarray) -> np.ndarray:
    """Where each beam hits the seabed, (n, 3) [m] (rows of ``inf`` ranges are not finite)."""
    R, p = X_WV[:3, :3], X_WV[:3, 3]
    return p + (origins_V - np.outer(ranges_m, [0.0, 0.0, 1.0])) @ R.T


def fit_plane(points_W: np.ndarray) -> tuple[float, float, float] | None:
    """``(a, b, c)`` of the least-squares plane ``z = a + b x + c y`` through ``points_W`` (n, 3), or
    None with fewer than three points or points (nearly) in a line (spread below 1 mm^2)."""
    if len(points_W) < 3:
        return None
    # Centred normal equations (3 x 3 becomes 2 x 2): a control step's worth, not an SVD's.
    m = points_W.mean(axis=0)
    d = points_W - m
    sxx, sxy, syy = float(d[:, 0] @ d[:, 0]), float(d[:, 0] @ d[:, 1]), float(d[:, 1] @ d[:, 1])
    sxz, syz = float(d[:, 0] @ d[:, 2]), float(d[:, 1] @ d[:, 2])
    det = sxx * syy - sxy * sxy
    if not det > 1e-12 * max(1.0, (sxx + syy) ** 2) or sxx + syy < 1e-6:
        return None
    b = (syy * sxz - sxy * syz) / det
    c = (sxx * syz - sxy * sxz) / det
    return float(m[2] - b * m[0] - c * m[1]), float(b), float(c)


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
        ok = self.fresh(s)
        ranges = s.value(self.range_value)[ok]
        origins = self.origins_V[ok]
        hits = seabed_hits_W(f.X_WF, origins, ranges)
        plane = fit_plane(hits)
        if plane is None:
            return None
        a, b, c = plane
        R, p = f.X_WF[:3, :3], f.X_WF[:3, 3]
        # Candidates: the corners over the plane, and every beam's own origin over its measured hit
        # (a bulge of the seabed under the hull, which the plane smooths out, is seen by the beam there).
        K = np.vstack([p + self.corners_V @ R.T, p + origins @ R.T])
        # a beam's own hit, carried to the point above it along the plane's slope
        under = hits[:, 2] + b * (K[4:, 0] - hits[:, 0]) + c * (K[4:, 1] - hits[:, 1])
        gaps = np.concatenate([K[:4, 2] - (a + b * K[:4, 0] + c * K[:4, 1]), K[4:, 2] - under])
        j = int(np.argmin(gaps))
        r = K[j] - p
        J_w, J_v = f.J_WF[:3], f.J_WF[3:]
        J_k = J_v - skew(r) @ J_w  # v_K = v_V + w x r = v_V - r x w
        J = (np.array([-b, -c, 1.0]) @ J_k)[None, :]
        return Clearance(float(gaps[j]), J, K[j], (b, c), int(np.count_nonzero(ok)))

    def clearance_m(self, s: Snapshot) -> float:
        """The predicted clearance [m] (NaN when no plane can be fitted)."""
        c = self.predict(s)
        return math.nan if c is None else c.clearance_m
