"""Mission 3's cooperation policy alone: weights, weighted twist, feasible pair, pair scale, correction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.cooperation import (
    COMPILED,
    AgentMessage,
    PolicyParams,
    achieving_references,
    cooperate,
    cooperate_numpy,
    feasible_pair,
    null_space_projector,
    pair_scale,
    rigid_correction,
    weighted_twist,
    weights,
)
from controllers.se3 import pose, pose_error, rotation_exp
from tests.profiles import examples
from tests.reference import random_rotation

seeds = st.integers(0, 2**31 - 1)


def _projector(rng, rank: int) -> np.ndarray:
    """An orthogonal projector of the given rank in the 6-D twist space."""
    Q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    return Q[:, :rank] @ Q[:, :rank].T


def _message(x, H, xbar, X_WO=None, n=7, t=0.0) -> AgentMessage:
    X_WO = np.eye(4) if X_WO is None else X_WO
    return AgentMessage(
        t, np.asarray(x, float), H, np.asarray(xbar, float), X_WO, np.zeros((n, 6)), np.zeros(n)
    )


def test_weights_follow_the_formula():
    xbar = np.array([0.0, 0.0, 0.1, 0.2, 0.0, 0.0])
    x_a = np.array([0.0, 0.0, 0.1, 0.05, 0.0, 0.0])  # held back by its safety tasks
    x_b = xbar.copy()
    mu_a, mu_b = weights(xbar, x_a, x_b, 0.01)
    assert mu_a == pytest.approx(0.01 + 0.15, abs=1e-15)
    assert mu_b == pytest.approx(0.01, abs=1e-15)
    xhat = weighted_twist(x_a, x_b, mu_a, mu_b)
    np.testing.assert_allclose(xhat, (0.16 * x_a + 0.01 * x_b) / 0.17, atol=1e-15)
    # The held-back agent dominates: the compromise sits near what it can do.
    assert np.linalg.norm(xhat - x_a) < 0.1 * np.linalg.norm(xhat - x_b)
    with pytest.raises(ValueError, match="mu0"):
        weights(xbar, x_a, x_b, 0.0)


@settings(max_examples=examples(50))
@given(seeds)
def test_broker_weights_are_those_of_the_formula(seed):
    rng = np.random.default_rng(seed)
    x_a, x_b, xa_bar, xb_bar = rng.standard_normal((4, 6)) * 0.2
    a = _message(x_a, np.eye(6), xa_bar)
    b = _message(x_b, np.eye(6), xb_bar)
    ra, rb = cooperate(a, b, PolicyParams(mu0=0.05, rigid_gain_1_s=0.0))
    xbar = 0.5 * (xa_bar + xb_bar)
    mu_a = 0.05 + np.sqrt(np.sum((xbar - x_a) ** 2))
    mu_b = 0.05 + np.sqrt(np.sum((xbar - x_b) ** 2))
    assert ra.mu == pytest.approx(mu_a, rel=1e-14)
    assert rb.mu == pytest.approx(mu_b, rel=1e-14)
    # Both arms can do any twist (H = I): the reply is the weighted twist itself.
    np.testing.assert_allclose(ra.V_WO_coop, (mu_a * x_a + mu_b * x_b) / (mu_a + mu_b), atol=1e-12)
    np.testing.assert_allclose(rb.V_WO_coop, ra.V_WO_coop, atol=1e-12)


@settings(max_examples=examples(50))
@given(seeds, st.integers(1, 6))
def test_equal_noncooperative_twists_pass_through_unchanged(seed, rank):
    rng = np.random.default_rng(seed)
    # Both agents can do the twist: it lies in both ranges (here, projectors sharing it).
    P = _projector(rng, rank)
    x = P @ rng.standard_normal(6)
    extra = _projector(rng, 6 - rank) if rank < 6 else np.zeros((6, 6))
    H_a = P
    H_b = P + (np.eye(6) - P) @ extra @ (np.eye(6) - P)
    ra, rb = cooperate(_message(x, H_a, 1.3 * x), _message(x, H_b, 1.3 * x), PolicyParams(rigid_gain_1_s=0.0))
    np.testing.assert_allclose(ra.V_WO_coop, x, atol=1e-12)
    np.testing.assert_allclose(rb.V_WO_coop, x, atol=1e-12)
    assert ra.scale == 1.0


@settings(max_examples=examples(100))
@given(seeds)
def test_the_pair_is_always_feasible(seed):
    rng = np.random.default_rng(seed)
    # General maps (any rank, not projectors) and any compromise twist.
    H_a = rng.standard_normal((6, 6)) @ np.diag(rng.integers(0, 2, 6)) @ rng.standard_normal((6, 6))
    H_b = rng.standard_normal((6, 6)) @ np.diag(rng.integers(0, 2, 6)) @ rng.standard_normal((6, 6))
    xhat = rng.standard_normal(6)
    pair = feasible_pair(H_a, H_b, xhat)
    C = np.hstack([H_a, -H_b])
    scale = max(1.0, np.linalg.norm(C) * np.linalg.norm(xhat))
    # z lies in the null space of C, so what the two agents achieve from it is the same twist.
    np.testing.assert_allclose(C @ pair.z, 0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(pair.x_a - pair.x_b, 0.0, atol=1e-9 * scale)
    # z is the closest such point to [xhat; xhat] (an orthogonal projection).
    w = np.concatenate([xhat, xhat])
    np.testing.assert_allclose((w - pair.z) @ pair.z, 0.0, atol=1e-9 * scale)


@settings(max_examples=examples(100))
@given(seeds, st.integers(0, 6), st.integers(0, 6))
def test_pair_is_feasible_for_projector_maps(seed, rank_a, rank_b):
    # With H_i = J_i J_i^# (no safety task active: a projector), C [x_a; x_b] = 0 literally.
    rng = np.random.default_rng(seed)
    H_a, H_b = _projector(rng, rank_a), _projector(rng, rank_b)
    pair = feasible_pair(H_a, H_b, rng.standard_normal(6))
    np.testing.assert_allclose(np.hstack([H_a, -H_b]) @ np.concatenate([pair.x_a, pair.x_b]), 0.0, atol=1e-9)
    # Each reply lies in its agent's range.
    np.testing.assert_allclose(H_a @ pair.x_a, pair.x_a, atol=1e-9)
    np.testing.assert_allclose(H_b @ pair.x_b, pair.x_b, atol=1e-9)


def test_blocked_direction_is_removed_for_both():
    # Agent a cannot move along world x (linear): neither may the pair.
    H_a = np.diag([1, 1, 1, 0, 1, 1.0])
    H_b = np.eye(6)
    xhat = np.array([0.0, 0.0, 0.1, 0.2, 0.1, 0.0])
    pair = feasible_pair(H_a, H_b, xhat)
    np.testing.assert_allclose(pair.x_a, [0, 0, 0.1, 0, 0.1, 0], atol=1e-12)
    np.testing.assert_allclose(pair.x_b, pair.x_a, atol=1e-12)


def test_null_space_projector_is_orthogonal_and_exact():
    rng = np.random.default_rng(3)
    C = rng.standard_normal((6, 4)) @ rng.standard_normal((4, 12))
    N = null_space_projector(C)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    np.testing.assert_allclose(C @ N, 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(N) == 8


def test_pair_scale_slows_both_agents_to_the_slower_one():
    rng = np.random.default_rng(5)
    D_a = rng.standard_normal((7, 6)) * 2.0  # agent a needs large joint rates
    D_b = rng.standard_normal((7, 6)) * 0.1
    e_a = rng.uniform(-0.2, 0.2, 7)
    e_b = rng.uniform(-0.2, 0.2, 7)
    x = rng.standard_normal(6)
    s = pair_scale([D_a, D_b], [e_a, e_b], [x, x])
    assert 0.0 < s < 1.0
    # The binding joint sits exactly on its limit, no joint beyond.
    rates = np.concatenate([e_a + s * D_a @ x, e_b + s * D_b @ x])
    assert np.max(np.abs(rates)) == pytest.approx(1.0, abs=1e-12)
    assert pair_scale([D_a, D_b], [e_a, e_b], [0.01 * x / np.linalg.norm(D_a @ x), x * 0]) == 1.0
    # A joint already beyond its limit without any twist: the pair stops.
    # (even one the twist does not move).
    D_still = D_a.copy()
    D_still[0] = 0.0
    assert pair_scale([D_still], [np.r_[1.5, np.zeros(6)]], [x]) == 0.0


def test_cooperate_scales_the_pair_together():
    D_a = np.zeros((7, 6))
    D_a[0, 3] = 10.0  # 0.2 m/s along x would need 2.0 x the rate limit of joint 1
    a = AgentMessage(
        0.0,
        np.array([0, 0, 0, 0.2, 0, 0.0]),
        np.eye(6),
        np.array([0, 0, 0, 0.2, 0, 0.0]),
        np.eye(4),
        D_a,
        np.zeros(7),
    )
    b = _message([0, 0, 0, 0.2, 0, 0], np.eye(6), [0, 0, 0, 0.2, 0, 0])
    ra, rb = cooperate(a, b, PolicyParams(rigid_gain_1_s=0.0))
    assert ra.scale == rb.scale == pytest.approx(0.5)
    np.testing.assert_allclose(ra.V_WO_coop, [0, 0, 0, 0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rb.V_WO_coop, ra.V_WO_coop, atol=1e-15)


@settings(max_examples=examples(30))
@given(seeds)
def test_rigid_correction_pulls_the_estimates_together_at_its_gain(seed):
    rng = np.random.default_rng(seed)
    R = random_rotation(rng)
    X_a = pose(R, rng.uniform(-1, 1, 3))
    X_b = pose(rotation_exp(rng.uniform(-1e-3, 1e-3, 3)) @ R, X_a[:3, 3] + rng.uniform(-1e-3, 1e-3, 3))
    k = 20.0
    dV_a, dV_b = rigid_correction(X_a, X_b, k)
    np.testing.assert_allclose(dV_a - dV_b, k * pose_error(X_a, X_b), atol=1e-15)
    # Integrated with small steps the error decays as exp(-k t) (closed form, first order).
    dt, T = 1e-4, 0.05
    e0 = np.linalg.norm(pose_error(X_a, X_b)[3:])
    for _ in range(int(round(T / dt))):
        dV_a, dV_b = rigid_correction(X_a, X_b, k)
        X_a = pose(rotation_exp(dt * dV_a[:3]) @ X_a[:3, :3], X_a[:3, 3] + dt * dV_a[3:])
        X_b = pose(rotation_exp(dt * dV_b[:3]) @ X_b[:3, :3], X_b[:3, 3] + dt * dV_b[3:])
    e = np.linalg.norm(pose_error(X_a, X_b)[3:])
    assert e == pytest.approx(e0 * np.exp(-k * T), rel=2e-2)
    zero_a, zero_b = rigid_correction(X_a, X_a, k)
    assert not zero_a.any() and not zero_b.any()


def test_no_correction_from_estimates_of_different_instants():
    # A lost uplink leaves the broker with an older estimate of one agent: the estimates then
    # differ by the motion in between, which is no drift to correct.
    X_a = np.eye(4)
    X_b = pose(np.eye(3), [1e-3, 0.0, 0.0])
    x = np.array([0, 0, 0, 0.2, 0, 0.0])
    a = _message(x, np.eye(6), x, X_a, t=1.0)
    b = _message(x, np.eye(6), x, X_b, t=1.0)
    ra, rb = cooperate(a, b, PolicyParams(rigid_gain_1_s=20.0))
    np.testing.assert_allclose(ra.V_WO_coop - rb.V_WO_coop, 20.0 * pose_error(X_a, X_b), atol=1e-15)
    ra, rb = cooperate(a, _message(x, np.eye(6), x, X_b, t=0.995), PolicyParams(rigid_gain_1_s=20.0))
    np.testing.assert_allclose(ra.V_WO_coop, rb.V_WO_coop, atol=1e-15)
    assert ra.t_s == rb.t_s == 0.995


def _damped_map(rng, factor: float) -> np.ndarray:
    """A cooperative solve that does only ``factor`` of its reference along one direction (iCAT
    damping the constraint on top near a singularity), exactly elsewhere."""
    u = rng.standard_normal(6)
    u /= np.linalg.norm(u)
    return np.eye(6) - (1.0 - factor) * np.outer(u, u)


@settings(max_examples=examples(50))
@given(seeds, st.floats(0.05, 1.0), st.floats(0.0, 1.0))
def test_references_make_the_achieved_twists_agree_at_any_pair_scale(seed, factor, s):
    rng = np.random.default_rng(seed)
    M_a, M_b = _damped_map(rng, factor), np.eye(6) + 0.05 * rng.standard_normal((6, 6))
    c_a, c_b = rng.standard_normal((2, 6)) * 0.01  # the tasks below leak into the object's twist
    x = rng.standard_normal(6) * 0.2
    dV = rng.standard_normal(6) * 0.02
    ref = achieving_references(M_a, M_b, c_a, c_b, x, x, dV)
    v_a = c_a + M_a @ (s * ref.r_a + ref.p_a)
    v_b = c_b + M_b @ (s * ref.r_b + ref.p_b)
    np.testing.assert_allclose(v_a - v_b, dV, atol=1e-12)
    # The pair part is the nearest pair with equal achieved twists (a projection: idempotent).
    again = achieving_references(M_a, M_b, c_a, c_b, ref.r_a, ref.r_b, dV)
    np.testing.assert_allclose(np.r_[again.r_a, again.r_b], np.r_[ref.r_a, ref.r_b], atol=1e-12)


@settings(max_examples=examples(30))
@given(seeds)
def test_references_of_ideal_solves_are_the_twist_and_half_the_correction(seed):
    rng = np.random.default_rng(seed)
    x, dV = rng.standard_normal((2, 6))
    ref = achieving_references(np.eye(6), np.eye(6), np.zeros(6), np.zeros(6), x, x, dV)
    for got, want in ((ref.r_a, x), (ref.r_b, x), (ref.p_a, dV / 2), (ref.p_b, -dV / 2)):
        np.testing.assert_allclose(got, want, atol=1e-13)


def test_broker_sends_a_damped_agent_the_references_that_match_the_other():
    # Agent a does 30 % of its reference along x (stretched): with the twist itself, a would
    # move the object at 0.06 m/s and b at 0.2 m/s (the grasp drifts); with the references
    # both achieved twists are equal, slower along x, unchanged elsewhere.
    M_a = np.diag([1, 1, 1, 0.3, 1, 1.0])
    x = np.array([0, 0, 0.1, 0.2, 0.1, 0.0])
    a = _message(x, np.eye(6), x)._replace(achieved_map=M_a, achieved_offset=np.zeros(6))
    b = _message(x, np.eye(6), x)
    ra, rb = cooperate(a, b, PolicyParams(rigid_gain_1_s=0.0))
    v_a, v_b = M_a @ ra.V_WO_coop, rb.V_WO_coop
    np.testing.assert_allclose(v_a, v_b, atol=1e-15)
    # Along x: the nearest (r_a, r_b) with 0.3 r_a = r_b, in closed form.
    assert v_b[3] == pytest.approx(0.3 * 0.2 * 1.3 / 1.09, rel=1e-12)
    np.testing.assert_allclose(np.delete(v_a, 3), np.delete(x, 3), atol=1e-15)


def _conditioned(rng, smallest: float, zeros: int) -> np.ndarray:
    """A random 6 x 6 map whose singular values spread log-evenly from 1 down to ``smallest``,
    the last ``zeros`` of them exactly 0 (rank deficient)."""
    U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    V, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    s = np.logspace(0.0, np.log10(smallest), 6)
    s[6 - zeros :] = 0.0
    return (U * s) @ V.T


def _random_message(
    rng, t: float, X_WO: np.ndarray, H: np.ndarray, damped: bool, rates: float, over: bool
) -> AgentMessage:
    rate_offset = rng.uniform(-0.9, 0.9, 7)
    if over:  # one joint beyond its limit at zero twist
        rate_offset[rng.integers(7)] = rng.choice([-1.2, 1.2])
    if damped:  # the cooperative solve does part of its reference (singular values crossing 0.01)
        achieved_map = _conditioned(rng, 1e-3, 0) + np.eye(6) * rng.uniform(0.0, 0.02)
        achieved_offset = rng.standard_normal(6) * 1e-3
    else:
        achieved_map = achieved_offset = None
    return AgentMessage(
        t,
        rng.standard_normal(6) * 0.2,
        H,
        rng.standard_normal(6) * 0.2,
        X_WO,
        rng.standard_normal((7, 6)) * rates,
        rate_offset,
        achieved_map,
        achieved_offset,
    )


@settings(max_examples=examples(300), deadline=None)
@given(
    seeds,
    st.sampled_from([1.0, 1e-3, 1e-8, 1e-12]),
    st.integers(0, 3),
    st.sampled_from([(False, False), (True, False), (False, True), (True, True)]),
    st.sampled_from([0.0, 1.0, 3.0, 10.0]),
    st.sampled_from([(False, False)] * 4 + [(True, False), (False, True)]),
    st.booleans(),
    st.booleans(),
)
def test_compiled_policy_gives_the_numpy_policy_numbers(
    seed, smallest, zeros, damped, rates, over, same_instant, shared
):
    """cooperate (the compiled kernel when numba is there) against cooperate_numpy, the documented
    functions in turn: well- and ill-conditioned and rank-deficient H, damped achieved maps
    (singular values across RegPinv's threshold) or ideal ones, joint-rate limits that do not
    bind, bind, or are already exceeded, estimates of one instant or two. (Measured, 4,000 draws:
    the scale is 0, 1 and strictly between in about 37, 46 and 17 % of them; at most 2e-16 apart.)"""
    rng = np.random.default_rng(seed)
    X_WO = pose(random_rotation(rng), rng.uniform(-1.0, 1.0, 3))
    # The other's estimate within 0.1 mm and 0.1 mrad (the grasp's drift in mission 3).
    w, p = rng.uniform(-1e-4, 1e-4, (2, 3))
    X_WO_b = pose(rotation_exp(w) @ X_WO[:3, :3], X_WO[:3, 3] + p)
    H_a = _conditioned(rng, smallest, zeros)
    # Both arms weak along the same directions (a large feasible pair), or each its own.
    H_b = (
        H_a @ (np.eye(6) + 0.1 * rng.standard_normal((6, 6)))
        if shared
        else _conditioned(rng, smallest, zeros)
    )
    t_b = 1.0 if same_instant else 0.995
    a = _random_message(rng, 1.0, X_WO, H_a, damped[0], rates, over[0])
    b = _random_message(rng, t_b, X_WO_b, H_b, damped[1], rates, over[1])
    params = PolicyParams(mu0=0.02, rigid_gain_1_s=20.0)
    got, want = cooperate(a, b, params), cooperate_numpy(a, b, params)
    for g, w in zip(got, want, strict=True):
        size = max(1.0, float(np.max(np.abs(w.V_WO_coop))))
        np.testing.assert_allclose(g.V_WO_coop, w.V_WO_coop, rtol=0.0, atol=1e-12 * size)
        assert abs(g.mu - w.mu) <= 1e-12 and abs(g.scale - w.scale) <= 1e-12
        np.testing.assert_array_equal(g.V_WO_desired, w.V_WO_desired)
        assert g.t_s == w.t_s


def test_compiled_policy_runs_and_checks_mu0():
    # Without numba the two are one path: say so rather than compare a path with itself.
    if not COMPILED:
        pytest.skip("numba is not installed (or TPIK_LAB_NO_NUMBA is set)")
    a = _message(np.ones(6) * 0.1, np.eye(6), np.ones(6) * 0.1)
    with pytest.raises(ValueError, match="mu0"):
        cooperate(a, a, PolicyParams(mu0=0.0))
    # A non-finite message gives what the numpy path gives (the kernel does not hide it).
    bad = a._replace(H=np.full((6, 6), np.nan))
    with pytest.raises(np.linalg.LinAlgError):
        cooperate_numpy(bad, a)
    with pytest.raises(np.linalg.LinAlgError):
        cooperate(bad, a)
