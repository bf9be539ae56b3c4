"""The grip's spring-damper wrench (controllers/grasp_wrench.py) against its formula in numpy."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.grasp_wrench import grip_wrench
from controllers.se3 import pose, pose_error, rotation_exp

GAINS = np.array([2.0e4, 80.0, 400.0, 3.0])  # k [N/m], c [N s/m], k_r [N m/rad], c_r [N m s/rad]


def _reference(X_WO, w_WO, v_WO, X_OG, X_WL, w_WL, v_WL, X_LA, gains):
    """The docstrings' formula: both frames' poses, their points' velocities at G, the spring-damper."""
    k, c, k_r, c_r = gains
    X_WG, X_WA = X_WO @ X_OG, X_WL @ X_LA
    p_WG = X_WG[:3, 3]
    v_WG = v_WO + np.cross(w_WO, p_WG - X_WO[:3, 3])
    v_WA = v_WL + np.cross(w_WL, p_WG - X_WL[:3, 3])
    theta_W = pose_error(X_WA, X_WG)[:3]  # rotation vector of R_WG R_WA^T [rad]
    torque = -k_r * theta_W - c_r * (w_WO - w_WL)
    force = -k * (p_WG - X_WA[:3, 3]) - c * (v_WG - v_WA)
    return p_WG, np.concatenate([torque, force])


def _pose(rng, angle_rad=None):
    w = rng.normal(size=3)
    if angle_rad is not None:
        w *= angle_rad / np.linalg.norm(w)
    return pose(rotation_exp(w), rng.normal(scale=0.5, size=3))


@pytest.mark.parametrize("angle_rad", [None, 1e-10, 0.3, 2.9, 3.1])
def test_grip_wrench_matches_its_formula(angle_rad):
    """Random grips, and misalignments from none to near pi (the branch that reads the axis from the
    symmetric part): within 1e-12 relative of the numpy formula."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        X_WO, X_OG, X_WL = _pose(rng), _pose(rng), _pose(rng)
        # the anchor A placed so that R_WG R_WA^T turns by angle_rad (any angle when None)
        X_WA = (X_WO @ X_OG) @ _pose(rng, angle_rad) if angle_rad is not None else _pose(rng)
        X_LA = np.linalg.inv(X_WL) @ X_WA
        w_WO, v_WO, w_WL, v_WL = (rng.normal(size=3) for _ in range(4))
        args = (X_WO, w_WO, v_WO, X_OG, np.asfortranarray(X_WL), w_WL, v_WL, X_LA, GAINS)
        p_WG, wrench = grip_wrench(*args)
        p_ref, wrench_ref = _reference(*args)
        np.testing.assert_allclose(p_WG, p_ref, rtol=0, atol=1e-12)
        scale = np.abs(wrench_ref).max()
        np.testing.assert_allclose(wrench, wrench_ref, rtol=0, atol=1e-12 * scale)
