"""Independent references shared by the tests: datasheet numbers and SE(3) math written apart
from ``controllers/`` so that the tests do not check the code against itself."""

from __future__ import annotations

import math

import numpy as np

PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
"""Franka Emika Panda datasheet: joint position lower limits [rad]."""
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
"""Franka Emika Panda datasheet: joint position upper limits [rad]."""


def hat(w) -> np.ndarray:
    """``[w]x``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def se3_exp(omega, v) -> np.ndarray:
    """Pose after a constant body twist ``(omega [rad], v [m])`` held for unit time (closed form)."""
    theta = float(np.linalg.norm(omega))
    K = hat(omega)
    if theta < 1e-12:
        R, V = np.eye(3) + K, np.eye(3) + 0.5 * K
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta**2
        R = np.eye(3) + a * K + b * K @ K
        V = np.eye(3) + b * K + (theta - math.sin(theta)) / theta**3 * K @ K
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, V @ v
    return X


def unit(rng) -> np.ndarray:
    """A random unit vector of R^3."""
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def random_rotation(rng) -> np.ndarray:
    """A uniformly random rotation matrix (QR of a Gaussian matrix, sign-fixed, det +1)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q
