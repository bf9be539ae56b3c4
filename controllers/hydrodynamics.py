"""Fossen's rigid hull in water, in plain numpy: damping, restoring forces, added mass, the current.

Body frame B (the vehicle frame V: x forward, y left, z up), twists ``nu = [omega_B; v_B]`` and
wrenches ``[tau_B; f_B]`` angular first, both expressed in B (Drake's order; Fossen writes
``[v; omega]``). With the current ``c_W`` [m/s, world, irrotational and uniform] the hydrodynamic
forces depend on the relative twist ``nu_r = nu - [0; R_WB^T c_W]`` (Fossen 2011, Handbook of
Marine Craft Hydrodynamics and Motion Control, eq. 10.1):

    M_RB nu_dot + M_A nu_r_dot + C(nu) nu + D(nu_r) nu_r + g(eta) = tau

- damping ``D(nu_r) nu_r = (D_l + D_q |nu_r|) nu_r``, diagonal (eq. 6.60 without couplings);
- restoring ``g``: the weight ``W`` at the centre of gravity ``r_G`` and the buoyancy ``B`` at the
  centre of buoyancy ``r_B`` (eq. 4.6), both vertical in W;
- added mass ``M_A = diag(K_p, M_q, N_r, X_u, Y_v, Z_w)`` (the dotted derivatives, positive
  numbers [kg m^2, kg]): see :func:`added_mass_split` for how the plant carries it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.se3 import cross3

E_Z = np.array([0.0, 0.0, 1.0])


def relative_twist_B(R_WB: np.ndarray, nu_B: np.ndarray, current_W: np.ndarray) -> np.ndarray:
    """``nu_r = [omega_B; v_B - R_WB^T c_W]`` [rad/s; m/s]: the hull's twist relative to the water."""
    nu_r = np.array(nu_B, dtype=float)
    nu_r[3:] -= R_WB.T @ np.asarray(current_W, dtype=float)
    return nu_r


def damping_wrench_B(nu_r: np.ndarray, linear: np.ndarray, quadratic: np.ndarray) -> np.ndarray:
    """``-(D_l + D_q |nu_r|) nu_r`` [N m; N]: the water's drag on the hull (opposes ``nu_r``).

    ``linear`` [N m s/rad x3, N s/m x3] and ``quadratic`` [N m s^2/rad^2 x3, N s^2/m^2 x3]: the
    diagonal coefficients, angular first."""
    nu_r = np.asarray(nu_r, dtype=float)
    return -(np.asarray(linear) + np.asarray(quadratic) * np.abs(nu_r)) * nu_r


def restoring_wrench_B(
    R_WB: np.ndarray, weight_n: float, buoyancy_n: float, r_G_B: np.ndarray, r_B_B: np.ndarray
) -> np.ndarray:
    """``-g(eta)`` [N m; N]: weight ``W`` at ``r_G_B`` and buoyancy ``B`` at ``r_B_B`` (body frame,
    [m] from the body origin), about the body origin. With ``r_B`` above ``r_G`` the moment rights a
    tilted hull."""
    down_B = R_WB.T @ -E_Z
    f_G = weight_n * down_B
    f_B = -buoyancy_n * down_B
    tau = cross3(r_G_B, f_G) + cross3(r_B_B, f_B)
    return np.concatenate([tau, f_G + f_B])


def terminal_speed_m_s(force_n: float, linear_n_s_m: float, quadratic_n_s2_m2: float) -> float:
    """The speed [m/s] at which a constant ``force_n`` [N] equals the drag ``d_l v + d_q v |v|``."""
    f, dl, dq = float(force_n), float(linear_n_s_m), float(quadratic_n_s2_m2)
    s = math.copysign(1.0, f)
    f = abs(f)
    if dq == 0.0:
        return s * f / dl
    return s * (-dl + math.sqrt(dl * dl + 4.0 * dq * f)) / (2.0 * dq)


@dataclass(frozen=True)
class AddedMassSplit:
    """How the plant carries ``M_A`` (:func:`added_mass_split`)."""

    isotropic_kg: float
    """Added to the hull body's mass in the plant (at its centre of gravity) [kg]."""
    rotational_kg_m2: np.ndarray
    """Added to the hull body's rotational inertia about its centre of gravity, diagonal [kg m^2]."""
    residual_kg: np.ndarray
    """Translational added mass the plant cannot hold (3, >= 0) [kg]: applied as a force from the
    previous step's relative acceleration."""

    def lag_ratio(self, mass_kg: float) -> float:
        """The lagged force's step-to-step amplification ``max(residual) / (m + isotropic)`` [-]: the
        explicit scheme is stable while it is below 1."""
        return float(np.max(self.residual_kg)) / (mass_kg + self.isotropic_kg)


def added_mass_split(added_mass: np.ndarray) -> AddedMassSplit:
    """Split ``M_A = diag(K_p, M_q, N_r, X_u, Y_v, Z_w)`` [kg m^2 x3, kg x3] into what Drake's
    spatial inertia holds exactly and a residual.

    A rigid body's spatial inertia has one mass for all three translations but a full rotational
    inertia: the rotational added inertia goes into the body's rotational inertia and the smallest
    translational added mass into its mass (both exact, added at the centre of gravity: the added
    mass's own centre, near the centre of buoyancy, is taken at G). The rest of the translational
    added mass, ``diag(X_u, Y_v, Z_w) - min``, acts as ``-residual a_r`` with ``a_r`` the hull's
    relative linear acceleration of the previous plant step (explicit: stable while
    :meth:`AddedMassSplit.lag_ratio` < 1). The added-mass Coriolis and Munk moments are neglected
    (the hull turns at most 0.5 rad/s at under 1 m/s).
    """
    a = np.asarray(added_mass, dtype=float).reshape(6)
    if np.any(a < 0.0):
        raise ValueError(f"added masses must be >= 0, got {a}")
    iso = float(np.min(a[3:]))
    return AddedMassSplit(iso, a[:3].copy(), a[3:] - iso)


def residual_added_mass_force_B(split: AddedMassSplit, a_r_B: np.ndarray) -> np.ndarray:
    """``-residual a_r`` [N] from the relative linear acceleration ``a_r_B`` [m/s^2] (body frame)."""
    return -split.residual_kg * np.asarray(a_r_B, dtype=float)


def added_mass_current_force_B(split: AddedMassSplit, omega_B: np.ndarray, current_W, R_WB) -> np.ndarray:
    """The isotropic added mass's force for the current [N, body frame]: the plant accelerates it
    with ``nu_dot``, the water with ``nu_r_dot = nu_dot - d/dt(R_WB^T c_W) = nu_dot + omega x c_B``;
    the difference ``-m_iso (omega x c_B)``."""
    c_B = R_WB.T @ np.asarray(current_W, dtype=float)
    return -split.isotropic_kg * cross3(omega_B, c_B)
