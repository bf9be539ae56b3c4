"""Mission 3's cooperation policy in numpy: weights, the weighted twist, the feasible pair, pair scaling.

Two agents a and b each carry the same object frame O. Twists are ``[omega; v]`` in W
[rad/s; m/s]. Each agent reports its non-cooperative object twist ``x_i = J_WO_i qdot_i`` and
``H_i = J_WO_i K_i`` (6 x 6), where ``K_i`` maps an object-twist reference to the joint rates its
hierarchy produces (safety tasks above): ``H_i y`` is the object twist agent i achieves for
reference ``y``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.linalg import _umath_linalg

from controllers.icat import DEFAULT_LAMBDA, DEFAULT_THRESHOLD, reg_pinv_of_svd
from controllers.jit import COMPILED, jit
from controllers.se3 import pose_twist


def weights(xbar: np.ndarray, x_a: np.ndarray, x_b: np.ndarray, mu0: float) -> tuple[float, float]:
    """``mu_i = mu0 + ||xbar - x_i||``: the agent that departs more from the desired twist
    ``xbar`` (because its safety tasks hold it back) weighs more in the compromise."""
    if not mu0 > 0.0:
        raise ValueError(f"mu0 must be > 0 (it keeps the weights positive), got {mu0}")
    return mu0 + float(np.linalg.norm(xbar - x_a)), mu0 + float(np.linalg.norm(xbar - x_b))


def weighted_twist(x_a: np.ndarray, x_b: np.ndarray, mu_a: float, mu_b: float) -> np.ndarray:
    """``xhat = (mu_a x_a + mu_b x_b) / (mu_a + mu_b)`` [rad/s; m/s]."""
    return (mu_a * np.asarray(x_a) + mu_b * np.asarray(x_b)) / (mu_a + mu_b)


def null_space_projector(C: np.ndarray) -> np.ndarray:
    """``I - C^# C``, the orthogonal projector onto the null space of ``C``, from its SVD
    (directions whose singular value is below rounding, ``max(shape) eps s_max``, count as null)."""
    return _null_space_projector_of_svd(C.shape, *np.linalg.svd(C, full_matrices=False)[1:])


_EPS = float(np.finfo(float).eps)
_svd = _umath_linalg.svd_s
"""numpy's thin-SVD kernel, the one ``np.linalg.svd(full_matrices=False)`` calls (finite inputs)."""


def _null_space_projector_of_svd(shape: tuple[int, int], s: np.ndarray, Vt: np.ndarray) -> np.ndarray:
    # The thin SVD holds every direction of the row space (rank <= min(shape)): the rest is null.
    tol = max(shape) * _EPS * (float(s[0]) if s.size else 0.0)
    V_r = Vt[: int(np.count_nonzero(s > tol))].T
    return np.eye(shape[1]) - V_r @ V_r.T


@dataclass(frozen=True)
class FeasiblePair:
    """The broker's cooperative twists: ``x_a = H_a z_a`` and ``x_b = H_b z_b`` with
    ``z = (I - C^# C) [xhat; xhat]`` and ``C = [H_a, -H_b]``, so ``C z = 0``: both agents'
    achievable twists agree (``x_a = x_b``)."""

    x_a: np.ndarray
    x_b: np.ndarray
    z: np.ndarray
    xhat: np.ndarray


def feasible_pair(H_a: np.ndarray, H_b: np.ndarray, xhat: np.ndarray) -> FeasiblePair:
    """``[x_a; x_b] = blkdiag(H_a, H_b) (I - C^# C) [xhat; xhat]`` with ``C = [H_a, -H_b]``."""
    C = np.hstack([H_a, -H_b])
    z = null_space_projector(C) @ np.concatenate([xhat, xhat])
    return FeasiblePair(H_a @ z[:6], H_b @ z[6:], z, np.asarray(xhat, dtype=float))


@dataclass(frozen=True)
class References:
    """The references ``r_i + p_i`` the broker sends, split: the pair part ``r = [r_a; r_b]``
    (scaled with the pair) and the fixed part ``p = [p_a; p_b]`` (offsets and correction)."""

    r_a: np.ndarray
    r_b: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray


def achieving_references(
    M_a: np.ndarray,
    M_b: np.ndarray,
    c_a: np.ndarray,
    c_b: np.ndarray,
    x_a: np.ndarray,
    x_b: np.ndarray,
    dV: np.ndarray,
) -> References:
    """References whose achieved object twists agree, for a cooperative solve that achieves
    ``v_i = c_i + M_i y_i`` for reference ``y_i`` [rad/s; m/s].

    ``M_i = J_WO T_i`` is the identity only where the arm's Jacobian is well conditioned: iCAT
    damps the constraint on top once a singular value of ``J_WO`` falls below ``sqrt(threshold)``
    (0.1 with the course's 0.01; an arm stretched toward an unreachable goal gets there), and
    the tasks below then leak into the object's twist (``c_i``). Sending ``x_i`` itself would
    let the two achieved twists differ by the damped part: the grasp drifts by that difference
    over the correction gain (1.8 mm in mission 3's sweep). Here, with ``C = [M_a, -M_b]``:
    ``r = (I - C^# C) [x_a; x_b]``, the nearest pair of references with ``M_a r_a = M_b r_b``, and
    ``p = C^# (dV + c_b - c_a)``, the least references with ``v_a - v_b = dV`` (the correction);
    so ``v_a - v_b = dV`` at any pair scale ``s`` of ``y_i = s r_i + p_i``. With ``M_i = I`` and
    ``c_i = 0`` this gives ``r = [x_a; x_b]`` and ``p = [dV; -dV] / 2``. ``C^#`` is RegPinv (the
    pair is well conditioned unless both arms are singular along one direction).
    """
    C = np.hstack([M_a, -M_b])
    U, s, Vt = np.linalg.svd(C, full_matrices=False)  # one SVD for the projector and RegPinv
    r = _null_space_projector_of_svd(C.shape, s, Vt) @ np.concatenate([x_a, x_b])
    p = reg_pinv_of_svd(U, s, Vt) @ (np.asarray(dV, dtype=float) + c_b - c_a)
    return References(r[:6], r[6:], p[:6], p[6:])


def pair_scale(
    rate_maps: list[np.ndarray], rate_offsets: list[np.ndarray], twists: list[np.ndarray]
) -> float:
    """The largest ``s`` in [0, 1] with ``|e_i + s D_i x_i| <= 1`` for every agent and joint.

    ``D_i`` (n_i x 6) maps agent i's cooperative twist to its joint rates, ``e_i`` (n_i) is its
    rate with a zero twist (its safety tasks alone), both divided by the joint-rate limits.
    One scale for both agents keeps their twists equal (scaling each arm alone would break the
    grasp). A joint already over its limit with a zero twist gives ``s = 0``.
    """
    s = 1.0
    for D, e, x in zip(rate_maps, rate_offsets, twists, strict=True):
        # Per joint in plain floats (a handful of joints, every control step).
        e_list = e.tolist()
        if any(abs(ei) > 1.0 for ei in e_list):
            return 0.0
        for di, ei in zip((D @ x).tolist(), e_list, strict=True):
            if di > 0.0:
                s = min(s, (1.0 - ei) / di)
            elif di < 0.0:
                s = min(s, (-1.0 - ei) / di)
    return max(s, 0.0)


def rigid_correction(
    X_WO_a: np.ndarray,
    X_WO_b: np.ndarray,
    gain_1_s: float,
    max_angular_rad_s: float = math.inf,
    max_linear_m_s: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Twists [rad/s; m/s] that pull the two estimates of the object frame toward each other.

    Each moves half way: ``dV_a = (k/2) e``, ``dV_b = -(k/2) e`` with ``e = pose_error(X_WO_a,
    X_WO_b)``, so ``dV_a - dV_b = k e`` as in mission 2's rigid grasp (forward Euler lets the
    velocity-level cooperation drift otherwise). Saturated: ``dV_a - dV_b`` is at most
    ``max_angular_rad_s`` and ``max_linear_m_s`` (each half at half of them), so a large error
    (a long outage) never asks more than a bounded pull.
    """
    # (k/2) pose_error, its halves saturated, compiled
    e = pose_twist(X_WO_a, X_WO_b, 0.5 * gain_1_s, 0.5 * max_angular_rad_s, 0.5 * max_linear_m_s)
    return e, -e


class AgentMessage(NamedTuple):
    """What an agent sends the broker at one control step (stamped ``t_s`` [s]).

    ``V_WO_noncoop``: its non-cooperative object twist ``x_i``; ``H``: ``J_WO K_i`` (6 x 6);
    ``V_WO_desired``: its desired object twist ``xbar_i`` (from its own estimate); ``X_WO``: its
    estimate of the object pose; ``rate_map`` (n x 6) and ``rate_offset`` (n): the joint rates
    of its cooperative solve per unit twist and at zero twist, divided by the rate limits;
    ``achieved_map`` (6 x 6) and ``achieved_offset`` (6): the object twist of that solve per
    unit twist and at zero twist (``J_WO T``, ``J_WO ydot_0``; None: exactly ``I`` and ``0``);
    ``held_k``: which reply it holds (the broker learns what reached the agent).
    A named tuple (immutable; built every control step, at a third of a frozen dataclass's cost).
    """

    def __deepcopy__(self, memo):
        # Never mutated once built: Drake's copies of abstract values can share it.
        return self

    t_s: float
    V_WO_noncoop: np.ndarray
    H: np.ndarray
    V_WO_desired: np.ndarray
    X_WO: np.ndarray
    rate_map: np.ndarray
    rate_offset: np.ndarray
    achieved_map: np.ndarray | None = None
    achieved_offset: np.ndarray | None = None
    held_k: int = -1
    """The agent's acknowledgement: the broker step of the reply it holds (-1: none yet)."""


class CooperativeReply(NamedTuple):
    """The broker's answer to one agent: the reference ``V_WO_coop`` [rad/s; m/s] of its
    cooperative constraint (the pair part scaled, plus the fixed part: see
    :func:`achieving_references`; the feasible twist itself where the agent's solve achieves its
    reference exactly), computed from messages stamped ``t_s`` (the older of the two), with the
    agent's weight ``mu``, the desired twist and the pair scale. A named tuple, as :class:`AgentMessage`."""

    def __deepcopy__(self, memo):
        return self

    t_s: float
    V_WO_coop: np.ndarray
    mu: float
    V_WO_desired: np.ndarray
    scale: float
    V_WO_pair: np.ndarray | None = None
    """The pair part ``s r_i`` of ``V_WO_coop`` (what the link's speed plan scales)."""
    V_WO_correction: np.ndarray | None = None
    """The correction part ``s_c q_i`` (applied once, by the reply that carries it); the rest of
    ``V_WO_coop`` is the fixed offset compensation ``o_i``."""
    correction_scale: float = 1.0
    """The scale the joint-rate limits left the correction (1: untouched)."""


@dataclass(frozen=True)
class PolicyParams:
    """``mu0`` [rad/s; m/s mixed, as the twist norm], the rigid correction gain [1/s] and the
    correction's saturation (of ``dV_a - dV_b``) [rad/s], [m/s]."""

    mu0: float = 0.01
    rigid_gain_1_s: float = 20.0
    correction_max_angular_rad_s: float = 0.1
    correction_max_linear_m_s: float = 0.05


def cooperate(
    a: AgentMessage, b: AgentMessage, params: PolicyParams | None = None
) -> tuple[CooperativeReply, CooperativeReply]:
    """One broker computation: weights, weighted twist, feasible pair, the references that make
    both agents' achieved twists agree, one scale for the pair, and each agent's share of the
    correction that pulls the estimates together (only from messages of the same instant).

    Runs the compiled kernel when numba is installed (see :data:`COMPILED`), else
    :func:`cooperate_numpy`: the same math, the same numbers to rounding."""
    params = params or PolicyParams()
    if not COMPILED:
        return cooperate_numpy(a, b, params)
    if not params.mu0 > 0.0:
        weights(a.V_WO_desired, a.V_WO_noncoop, b.V_WO_noncoop, params.mu0)  # raises, naming mu0
    C_H = np.concatenate((a.H, -b.H), axis=1)
    ideal = a.achieved_map is None and b.achieved_map is None
    C_M = C_H if ideal else np.concatenate((_or(a.achieved_map, _EYE6), -_or(b.achieved_map, _EYE6)), axis=1)
    if not (np.isfinite(C_H).all() and np.isfinite(C_M).all()):
        return cooperate_numpy(a, b, params)  # what numpy says of it
    dV_a, dV_b = _correction(a, b, params)
    # The SVDs by numpy's own kernel (the one np.linalg.svd calls, without its checks): compiled
    # in numba they would cost the kernel's compile most of its time (seconds) for no speed.
    _, s_H, Vt_H = _svd(C_H, signature="d->ddd")
    U_M, s_M, Vt_M = _svd(C_M, signature="d->ddd")
    out = _policy_nb(
        a.V_WO_desired,
        b.V_WO_desired,
        a.V_WO_noncoop,
        b.V_WO_noncoop,
        params.mu0,
        a.H,
        b.H,
        s_H,
        Vt_H,
        U_M,
        s_M,
        Vt_M,
        _or(a.achieved_offset, _ZERO6),
        _or(b.achieved_offset, _ZERO6),
        dV_a,
        dV_b,
        ideal,
        a.rate_map,
        a.rate_offset,
        b.rate_map,
        b.rate_offset,
    )
    finite, y, xbar, mu_a, mu_b, s, s_c, pair, corr = out
    if not finite:  # the numpy path says what numpy says of it
        return cooperate_numpy(a, b, params)
    t = min(a.t_s, b.t_s)
    return (
        CooperativeReply(t, y[:6], mu_a, xbar, s, pair[:6], corr[:6], s_c),
        CooperativeReply(t, y[6:], mu_b, xbar, s, pair[6:], corr[6:], s_c),
    )


def _correction(a: AgentMessage, b: AgentMessage, params: PolicyParams) -> tuple[np.ndarray, np.ndarray]:
    """Each agent's share of the correction, saturated and made feasible: ``H_i dV_i``, what the
    arm achieves of it with its safety tasks above (the correction passes through the same
    feasibility map as the pair's twist, so it never asks a joint past its limit's task)."""
    if a.t_s == b.t_s:
        dV_a, dV_b = rigid_correction(
            a.X_WO,
            b.X_WO,
            params.rigid_gain_1_s,
            params.correction_max_angular_rad_s,
            params.correction_max_linear_m_s,
        )
        return a.H @ dV_a, b.H @ dV_b
    # Estimates of different instants differ by the motion in between (1 mm per step at
    # 0.2 m/s): correcting on them would pull the grasp apart. Wait for a matching pair.
    return _ZERO6, _ZERO6


def cooperate_numpy(
    a: AgentMessage, b: AgentMessage, params: PolicyParams | None = None
) -> tuple[CooperativeReply, CooperativeReply]:
    """:func:`cooperate` in numpy, by the documented functions one after the other (the
    reference of the compiled kernel, and the path without numba)."""
    params = params or PolicyParams()
    xbar = 0.5 * (a.V_WO_desired + b.V_WO_desired)
    mu_a, mu_b = weights(xbar, a.V_WO_noncoop, b.V_WO_noncoop, params.mu0)
    pair = feasible_pair(a.H, b.H, weighted_twist(a.V_WO_noncoop, b.V_WO_noncoop, mu_a, mu_b))
    dV_a, dV_b = _correction(a, b, params)
    if a.achieved_map is None and b.achieved_map is None:
        # Both achieve their reference exactly: the twist, the correction, no offset.
        r_a, r_b, q_a, q_b, o_a, o_b = pair.x_a, pair.x_b, dV_a, dV_b, _ZERO6, _ZERO6
    else:
        M_a, M_b = _or(a.achieved_map, _EYE6), _or(b.achieved_map, _EYE6)
        c_a, c_b = _or(a.achieved_offset, _ZERO6), _or(b.achieved_offset, _ZERO6)
        # achieving_references is linear in (dV, c_b - c_a): its fixed part splits into the
        # correction's references q and the offsets' compensation o.
        ref = achieving_references(M_a, M_b, _ZERO6, _ZERO6, pair.x_a, pair.x_b, dV_a - dV_b)
        off = achieving_references(M_a, M_b, c_a, c_b, _ZERO6, _ZERO6, _ZERO6)
        r_a, r_b, q_a, q_b, o_a, o_b = ref.r_a, ref.r_b, ref.p_a, ref.p_b, off.p_a, off.p_b
    # The joint-rate limits scale the correction first (it keeps the grasp), then the pair: the
    # offsets (the agents' safety tasks and the compensation) are never scaled.
    e_a = a.rate_offset + a.rate_map @ o_a
    e_b = b.rate_offset + b.rate_map @ o_b
    s_c = pair_scale([a.rate_map, b.rate_map], [e_a, e_b], [q_a, q_b])
    s = pair_scale(
        [a.rate_map, b.rate_map],
        [e_a + s_c * (a.rate_map @ q_a), e_b + s_c * (b.rate_map @ q_b)],
        [r_a, r_b],
    )
    t = min(a.t_s, b.t_s)
    return (
        CooperativeReply(t, s * r_a + s_c * q_a + o_a, mu_a, xbar, s, s * r_a, s_c * q_a, s_c),
        CooperativeReply(t, s * r_b + s_c * q_b + o_b, mu_b, xbar, s, s * r_b, s_c * q_b, s_c),
    )


_EYE6 = np.eye(6)
_ZERO6 = np.zeros(6)


def _or(value: np.ndarray | None, default: np.ndarray) -> np.ndarray:
    return default if value is None else value


if COMPILED:
    # cooperate_numpy's steps after its two SVDs in one compiled call: numpy's per-call overhead
    # on 6-vectors (some 40 calls) and the dataclasses are most of its time (measured: 110-150 us
    # in numpy, 45-55 us with this kernel, on a loaded machine). The SVDs stay numpy's (as fast
    # as numba's, and 10 s of compile became 4.6 s without them and with plain loops for array
    # expressions; compiled once per checkout, cache=True, then loaded in about 0.3 s).
    @jit
    def _finite_nb(x):  # pragma: no cover - compiled
        for v in x.ravel():
            if not np.isfinite(v):
                return False
        return True

    @jit
    def _matvec_nb(A, x, out, row0):  # pragma: no cover - compiled
        """``out[row0:row0 + m] = A x`` for A (m x k), x (k)."""
        for i in range(A.shape[0]):
            acc = 0.0
            for j in range(A.shape[1]):
                acc += A[i, j] * x[j]
            out[row0 + i] = acc

    @jit
    def _null_projection_nb(s, Vt, w):  # pragma: no cover - compiled
        """``(I - C^# C) w`` from the thin SVD of C (6 x 12; null below ``12 eps s_max``)."""
        tol = 12 * _EPS * (s[0] if s.size else 0.0)
        out = w.copy()
        for k in range(s.size):
            if s[k] > tol:
                c = 0.0
                for j in range(w.size):
                    c += Vt[k, j] * w[j]
                for j in range(w.size):
                    out[j] -= c * Vt[k, j]
        return out

    @jit
    def _bound_nb(D, e, x, x0, scale):  # pragma: no cover - compiled
        """pair_scale's bound of one agent on ``scale``: rates ``e`` (n) at zero, twist part
        ``x[x0:x0+6]``; -1 where a joint is over its limit at zero twist."""
        n = D.shape[0]
        for i in range(n):
            if abs(e[i]) > 1.0:
                return -1.0
        for i in range(n):
            d = 0.0
            for j in range(6):
                d += D[i, j] * x[x0 + j]
            if d > 0.0:
                scale = min(scale, (1.0 - e[i]) / d)
            elif d < 0.0:
                scale = min(scale, (-1.0 - e[i]) / d)
        return scale

    @jit
    def _rates_nb(D, e0, x, x0, factor):  # pragma: no cover - compiled
        """``e0 + factor D x[x0:x0+6]``."""
        out = e0.copy()
        for i in range(D.shape[0]):
            acc = 0.0
            for j in range(6):
                acc += D[i, j] * x[x0 + j]
            out[i] += factor * acc
        return out

    @jit
    def _pair_bound_nb(D_a, e_a, D_b, e_b, x):  # pragma: no cover - compiled
        """pair_scale of the twist parts ``x = [x_a; x_b]`` over both agents."""
        # Offsets from runtime values, not literals: numba compiles a callee once per literal.
        zero = x.shape[0] - x.shape[0]
        scale = _bound_nb(D_a, e_a, x, zero, 1.0)
        if scale >= 0.0:
            scale = _bound_nb(D_b, e_b, x, zero + 6, scale)
        return max(scale, 0.0)

    @jit
    def _policy_nb(
        xbar_a,
        xbar_b,
        x_a,
        x_b,
        mu0,
        H_a,
        H_b,
        s_H,
        Vt_H,
        U_M,
        s_M,
        Vt_M,
        c_a,
        c_b,
        dV_a,
        dV_b,
        ideal,
        D_a,
        e_a,
        D_b,
        e_b,
    ):  # pragma: no cover - compiled
        """cooperate_numpy's numbers from the thin SVDs of ``[H_a, -H_b]`` and ``[M_a, -M_b]``:
        ``(finite inputs, y (12: y_a, y_b), xbar, mu_a, mu_b, scale, correction scale, pair
        part, correction part)``."""
        xbar = np.empty(6)
        y = np.zeros(12)
        zero = y.shape[0] - y.shape[0]  # offsets below: runtime values, not literals (one compile)
        six = zero + 6
        finite = (
            _finite_nb(xbar_a)
            and _finite_nb(xbar_b)
            and _finite_nb(x_a)
            and _finite_nb(x_b)
            and _finite_nb(c_a)
            and _finite_nb(c_b)
            and _finite_nb(dV_a)
            and _finite_nb(dV_b)
            and _finite_nb(e_a)
            and _finite_nb(e_b)
            and _finite_nb(D_a)
            and _finite_nb(D_b)
        )
        if not finite:
            return False, y, xbar, 0.0, 0.0, 0.0, 0.0, y, y
        # Weights and the weighted twist; w = [xhat; xhat].
        ss_a = 0.0
        ss_b = 0.0
        for i in range(6):
            xbar[i] = 0.5 * (xbar_a[i] + xbar_b[i])
            ss_a += (xbar[i] - x_a[i]) ** 2
            ss_b += (xbar[i] - x_b[i]) ** 2
        mu_a = mu0 + np.sqrt(ss_a)
        mu_b = mu0 + np.sqrt(ss_b)
        w = np.empty(12)
        for i in range(6):
            w[i] = w[6 + i] = (mu_a * x_a[i] + mu_b * x_b[i]) / (mu_a + mu_b)
        # The feasible pair: z = (I - C^# C) w, C = [H_a, -H_b]; r = [H_a z_a; H_b z_b].
        z = _null_projection_nb(s_H, Vt_H, w)
        r = np.empty(12)  # the pair part
        q = np.empty(12)  # the correction's references
        o = np.zeros(12)  # the offsets' compensation
        _matvec_nb(H_a, z[:6], r, zero)
        _matvec_nb(H_b, z[6:], r, six)
        # The references whose achieved twists agree (achieving_references).
        if ideal:
            for i in range(6):
                q[i] = dV_a[i]
                q[6 + i] = dV_b[i]
        else:  # C = [M_a, -M_b]
            r = _null_projection_nb(s_M, Vt_M, r)
            # RegPinv of C (icat.reg_pinv_of_svd, course defaults) applied to dV_a - dV_b and
            # to c_b - c_a.
            u = np.empty(6)
            uo = np.empty(6)
            for i in range(6):
                u[i] = dV_a[i] - dV_b[i]
                uo[i] = c_b[i] - c_a[i]
            q[:] = 0.0
            for k in range(s_M.size):
                sk = s_M[k]
                bell = DEFAULT_LAMBDA * 0.5 * (1.0 + np.cos(np.pi * sk / DEFAULT_THRESHOLD))
                denom = sk * sk + (bell if sk < DEFAULT_THRESHOLD else 0.0)
                if denom > 0.0:
                    c = 0.0
                    co = 0.0
                    for i in range(6):
                        c += U_M[i, k] * u[i]
                        co += U_M[i, k] * uo[i]
                    c *= sk / denom
                    co *= sk / denom
                    for j in range(12):
                        q[j] += c * Vt_M[k, j]
                        o[j] += co * Vt_M[k, j]
        # The correction scaled first, then the pair (pair_scale), the offsets never.
        e_a1 = _rates_nb(D_a, e_a, o, zero, 1.0)
        e_b1 = _rates_nb(D_b, e_b, o, six, 1.0)
        s_c = _pair_bound_nb(D_a, e_a1, D_b, e_b1, q)
        e_a2 = _rates_nb(D_a, e_a1, q, zero, s_c)
        scale = _pair_bound_nb(D_a, e_a2, D_b, _rates_nb(D_b, e_b1, q, six, s_c), r)
        pair = np.empty(12)
        corr = np.empty(12)
        for i in range(12):
            pair[i] = scale * r[i]
            corr[i] = s_c * q[i]
            y[i] = pair[i] + corr[i] + o[i]
        return True, y, xbar, mu_a, mu_b, scale, s_c, pair, corr
