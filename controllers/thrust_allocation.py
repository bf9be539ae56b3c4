"""Thruster allocation in plain numpy: a body wrench to per-thruster thrusts within their saturation.

Wrenches ``[tau_B; f_B]`` [N m; N] in the body frame about its origin. Thruster i at ``p_i`` [m],
pushing along the unit ``d_i`` with thrust ``u_i`` [N] and the reaction moment ``k_i u_i d_i``
(``k_i`` [m]: Drake's ``Propeller`` moment ratio), gives the column ``[p_i x d_i + k_i d_i; d_i]``
of the allocation matrix ``B`` (6 x n): ``wrench = B u``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def allocation_matrix(positions_B, directions_B, moment_ratios_m) -> np.ndarray:
    """``B`` (6 x n) of thrusters at ``positions_B`` (n x 3) [m] along ``directions_B`` (n x 3, normalised
    here) with moment ratios ``moment_ratios_m`` (n) [m]."""
    p = np.asarray(positions_B, dtype=float).reshape(-1, 3)
    d = np.asarray(directions_B, dtype=float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    k = np.asarray(moment_ratios_m, dtype=float).reshape(-1)
    return np.vstack([(np.cross(p, d) + k[:, None] * d).T, d.T])


def actuated_rank(B: np.ndarray, tol: float = 1e-6) -> int:
    """How many independent body directions (of 6) the thrusters push: 6 actuates every DOF."""
    s = np.linalg.svd(np.asarray(B, dtype=float), compute_uv=False)
    return int(np.sum(s > tol * max(1.0, float(s[0]))))


class Allocation(NamedTuple):
    thrust_n: np.ndarray
    """Per-thruster thrust [N], each within its limit."""
    saturated: bool
    """The asked wrench needed more than a thruster gives: some thrust was clipped."""


def allocate(
    B: np.ndarray, wrench: np.ndarray, max_thrust_n: np.ndarray, B_pinv: np.ndarray | None = None
) -> Allocation:
    """Thrusts giving ``wrench`` (``B u = w``, least-norm) within ``|u_i| <= max_thrust_n[i]``.

    The pseudo-inverse first; if it asks too much of some thrusters, those are fixed at their limit
    (the sign asked) and the rest of the wrench goes to the others by their own pseudo-inverse,
    repeated until none exceeds its limit or none is left; what is still beyond is clipped. A
    feasible wrench the least-norm solution gives within limits comes back exactly; otherwise
    ``saturated`` is set (the realised wrench is then ``B u``, not ``w``). ``B_pinv``: ``B``'s
    pseudo-inverse if the caller keeps it (a fixed layout: computed once)."""
    B = np.asarray(B, dtype=float)
    w = np.asarray(wrench, dtype=float)
    u_max = np.broadcast_to(np.asarray(max_thrust_n, dtype=float), (B.shape[1],))
    u = (np.linalg.pinv(B) if B_pinv is None else B_pinv) @ w
    if np.all(np.abs(u) <= u_max):
        return Allocation(u, False)
    free = np.ones(B.shape[1], dtype=bool)
    fixed = np.zeros(B.shape[1])
    for _ in range(B.shape[1]):
        over = free & (np.abs(u) > u_max)
        if not over.any():
            break
        fixed[over] = np.sign(u[over]) * u_max[over]
        free &= ~over
        u = fixed.copy()
        if not free.any():
            break
        u[free] = np.linalg.pinv(B[:, free]) @ (w - B[:, ~free] @ fixed[~free])
    return Allocation(np.clip(u, -u_max, u_max), True)
