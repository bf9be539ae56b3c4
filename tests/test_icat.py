"""The iCAT solver, tested against the spec (README, "The iCAT method"), not against the code.

Notation of the spec: per level ``X = J Q``,
``X^{#,A,Q} = RegPinv(X^T A X + eta (I-Q)^T (I-Q), lambda, th) X^T A A``,
``P1 = X^{#,A,Q}``, ``P2 = X^{#,A,I}``, ``W = X P1``, ``Q <- Q (I - P2 X)``,
``rho <- (I - Q_old P2 W J) rho + Q_old P2 W xdot``; a final residual-damping level
(A = I, J = I, xdot = 0); ``ydot = rho``. RegPinv damps singular values ``s < th`` with
``p = lambda (1 + cos(pi s / th)) / 2``, ``s+ = s / (s^2 + p)``.

A note on conditioning, used throughout: the threshold applies to the singular values of
``X^T A X``, i.e. to the *squares* of those of ``J Q``. A level is solved exactly (no damping)
only if its projected Jacobian ``J Q`` has singular values above ``sqrt(th) = 0.1``. Random
Jacobians with singular values >= 0.1 do not guarantee that once projected (a lower-priority
task can then leak into a damped higher one, by design of the method). The hierarchies below are
therefore built in an orthonormal basis so that every higher level's *projected* Jacobian has
singular values in [0.5, 2] while still sharing (conflicting) directions with the levels above.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.icat import icat_level, reg_pinv, solve, stack_levels
from tests.profiles import examples

LAM, TH, ETA = 1e-4, 0.01, 10.0  # course defaults, as in the spec

seeds = st.integers(min_value=0, max_value=2**32 - 1)


# --------------------------------------------------------------------------- helpers


def orthonormal(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def with_singular_values(rng: np.random.Generator, m: int, n: int, s) -> np.ndarray:
    """A random m x n matrix whose singular values are exactly ``s`` (len min(m, n))."""
    s = np.asarray(s, dtype=float)
    k = min(m, n)
    assert s.shape == (k,)
    return orthonormal(rng, m)[:, :k] @ np.diag(s) @ orthonormal(rng, n)[:, :k].T


def spec_damping(s: np.ndarray, lam: float, th: float) -> np.ndarray:
    """``s+`` of the spec, for an array of singular values (independent transcription)."""
    out = np.empty_like(s)
    for i, si in enumerate(s):
        p = lam * (1.0 + math.cos(math.pi * si / th)) / 2.0 if si < th else 0.0
        out[i] = 0.0 if si == 0.0 and p == 0.0 else si / (si * si + p)
    return out


def spec_reg_pinv_svd(M: np.ndarray, lam: float = LAM, th: float = TH) -> np.ndarray:
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    return Vt.T @ np.diag(spec_damping(s, lam, th)) @ U.T


def spec_reg_pinv_eigh(M: np.ndarray, lam: float = LAM, th: float = TH) -> np.ndarray:
    """Same operator for a symmetric PSD matrix, through its eigendecomposition (no SVD)."""
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    w = np.clip(w, 0.0, None)
    return V @ np.diag(spec_damping(w, lam, th)) @ V.T


def spec_solve(levels, n: int, lam: float = LAM, th: float = TH, eta: float = ETA) -> np.ndarray:
    """The spec's recursion, line by line, with full matrices (A as an m x m diagonal)."""
    Q, rho, eye = np.eye(n), np.zeros(n), np.eye(n)
    damping = (np.ones(n), np.eye(n), np.zeros(n))
    for a, J, xdot in [*levels, damping]:
        a = np.asarray(a, dtype=float)
        A = a if a.ndim == 2 else np.diag(a)
        X = J @ Q
        R = eye - Q
        P1 = spec_reg_pinv_svd(X.T @ A @ X + eta * R.T @ R, lam, th) @ X.T @ A @ A
        P2 = spec_reg_pinv_svd(X.T @ A @ X, lam, th) @ X.T @ A @ A
        W = X @ P1
        rho = (eye - Q @ P2 @ W @ J) @ rho + Q @ P2 @ W @ xdot
        Q = Q @ (eye - P2 @ X)
    return rho


def build_hierarchy(rng, n, ranks, extras, lowest_rows, lowest_gain=1.0):
    """Equality levels (A = I) with controlled projected conditioning, plus a random lowest one.

    Higher level k owns ``ranks[k]`` new directions of an orthonormal basis ``V`` and also
    couples (entries in [-1, 1]) with all directions of the levels above: it conflicts with them,
    yet ``J_k Q_{k-1}`` has singular values in [0.5, 2]. ``extras[k]`` additional rows are
    random combinations of that level's rows with their own (inconsistent) references: the level
    then has more rows than rank and is not satisfiable by itself. The lowest level is a plain
    Gaussian ``lowest_rows x n`` matrix (possibly more rows than the remaining DOF).
    """
    V = orthonormal(rng, n)
    levels, used = [], 0
    for r, e in zip(ranks, extras, strict=True):
        D = with_singular_values(rng, r, r, rng.uniform(0.5, 2.0, r))
        C = rng.uniform(-1.0, 1.0, (r, used))
        J = np.hstack([C, D]) @ V[:, : used + r].T
        if e:
            J = np.vstack([J, rng.uniform(-1.0, 1.0, (e, r)) @ J])
        levels.append((np.ones(r + e), J, rng.standard_normal(r + e)))
        used += r
    if lowest_rows:
        J = rng.standard_normal((lowest_rows, n))
        levels.append((np.ones(lowest_rows), J, lowest_gain * rng.standard_normal(lowest_rows)))
    return levels


@st.composite
def feasible_hierarchies(draw, infeasible_middle: bool = False):
    """(levels, number of 'higher' levels) with n in 6..14, 2..4 levels, sum of higher ranks <= n."""
    n = draw(st.integers(6, 14))
    n_levels = draw(st.integers(2, 4))
    n_higher = n_levels - 1 - int(infeasible_middle and n_levels > 2)
    ranks, left = [], n - int(infeasible_middle)  # keep room for the infeasible level to conflict
    for k in range(n_higher):
        r = draw(st.integers(1, max(1, left - (n_higher - 1 - k))))
        ranks.append(r)
        left -= r
    extras = [draw(st.integers(0, 2)) for _ in ranks]
    lowest_rows = draw(st.integers(1, n))
    gain = draw(st.sampled_from([1e-2, 1.0, 1e2]))
    seed = draw(seeds)
    rng = np.random.default_rng(seed)
    levels = build_hierarchy(rng, n, ranks, extras, lowest_rows, gain)
    if infeasible_middle:
        free = n - sum(ranks)
        m = draw(st.integers(free + 1, free + 3))
        bad = (np.ones(m), rng.standard_normal((m, n)), rng.standard_normal(m))
        levels.insert(len(ranks), bad)
    return levels, n, len(ranks), extras


# --------------------------------------------------------------------------- reg_pinv

SHAPES = [(1, 1), (3, 3), (6, 3), (3, 6), (1, 5), (5, 1), (10, 7), (7, 10), (13, 13)]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reg_pinv_equals_pinv_when_all_singular_values_above_threshold(shape, seed):
    rng = np.random.default_rng(seed)
    k = min(shape)
    s = rng.uniform(0.02, 10.0, k)
    s[0] = TH * (1.0 + 1e-6)  # just above the threshold: no damping at all
    M = with_singular_values(rng, *shape, s)
    np.testing.assert_allclose(reg_pinv(M), np.linalg.pinv(M), rtol=1e-9, atol=1e-9)
    assert reg_pinv(M).shape == shape[::-1]


@pytest.mark.parametrize("shape", [(4, 4), (6, 3), (3, 6)])
def test_reg_pinv_equals_pinv_for_exactly_rank_deficient_matrix(shape):
    """Exact zero singular values get s+ = 0 (as in pinv); the others are above th."""
    rng = np.random.default_rng(3)
    k = min(shape)
    s = np.r_[rng.uniform(0.5, 3.0, k - 1), 0.0]
    M = with_singular_values(rng, *shape, s)
    np.testing.assert_allclose(reg_pinv(M), np.linalg.pinv(M), atol=1e-10)


@settings(max_examples=examples(40))
@given(m=st.integers(1, 8), n=st.integers(1, 8), seed=seeds)
def test_reg_pinv_equals_pinv_random_well_conditioned(m, n, seed):
    rng = np.random.default_rng(seed)
    M = with_singular_values(rng, m, n, rng.uniform(0.05, 5.0, min(m, n)))
    np.testing.assert_allclose(reg_pinv(M), np.linalg.pinv(M), rtol=1e-9, atol=1e-9)


# Bound of the damped inverse, for the defaults (lam = th^2): for s >= th, s+ = 1/s <= 1/th;
# for s < th, with t = s/th, cos(pi t / 2) >= 1 - t (concavity) so p >= lam (1 - t)^2 and
# s+ <= (1/th) t / (t^2 + (1 - t)^2) <= (1/th) (1 + sqrt 2) / 2 ~= 120.7. (The true supremum of
# the formula is ~109.5, at s ~= 0.0084; plain pinv would be unbounded.)
REG_PINV_BOUND = (1.0 + math.sqrt(2.0)) / (2.0 * TH)
# Slope of s -> s+: 1/lam = 1e4 at s = 0, 1/th^2 = 1e4 at s = th, measured maximum ~1.86e4
# (s ~= 0.0053). A hard cut at th would jump by 1/th = 100 in one step.
REG_PINV_SLOPE = 2.5e4


def _sweep_values():
    coarse = np.linspace(1.0, 0.02, 981)  # step 1e-3 where the slope is <= 1/s^2 <= 2500
    fine = np.linspace(0.02, 0.0, 20001)[1:]  # step 1e-6 across the threshold down to 0
    return np.r_[coarse, fine]


@pytest.mark.parametrize("shape", [(4, 3), (3, 5)])
def test_reg_pinv_bounded_and_continuous_as_a_singular_value_vanishes(shape):
    rng = np.random.default_rng(11)
    m, n = shape
    k = min(shape)
    U = orthonormal(rng, m)[:, :k]
    V = orthonormal(rng, n)[:, :k]
    others = np.array([0.5, 2.0, 7.0])[: k - 1]
    svals = _sweep_values()
    assert np.any(svals == TH) or (svals.min() < TH < svals.max())
    results = []
    for s in svals:
        M = U @ np.diag(np.r_[s, others]) @ V.T
        R = reg_pinv(M)
        assert np.all(np.isfinite(R))
        results.append(R)
    results = np.array(results)
    norms = np.linalg.norm(results, ord=2, axis=(1, 2))
    assert norms.max() <= REG_PINV_BOUND
    assert norms.max() > 1.0 / TH - 1.0  # the damped range is really reached
    # The other directions are inverted exactly, whatever the vanishing one does.
    for j, o in enumerate(others, start=1):
        np.testing.assert_allclose(V[:, j] @ results @ U[:, j], 1.0 / o, rtol=1e-9)
    # Continuity: consecutive differences bounded by slope * step (no jump anywhere).
    diffs = np.linalg.norm(np.diff(results, axis=0), ord=2, axis=(1, 2))
    steps = np.abs(np.diff(svals))
    assert np.max(diffs / steps) <= REG_PINV_SLOPE
    assert diffs.max() <= REG_PINV_SLOPE * steps.max()
    # At s = 0 the vanishing direction is simply not inverted.
    assert V[:, 0] @ results[-1] @ U[:, 0] == pytest.approx(0.0, abs=1e-12)


def test_reg_pinv_no_jump_at_threshold():
    """Both sides of s = th give 1/th (p -> 0 as s -> th from below)."""
    for eps in [1e-6, 1e-9, 1e-12]:
        below = reg_pinv(np.array([[TH * (1.0 - eps)]]))[0, 0]
        above = reg_pinv(np.array([[TH * (1.0 + eps)]]))[0, 0]
        assert abs(below - above) <= REG_PINV_SLOPE * 2.0 * eps * TH + 1e-9
        assert below == pytest.approx(1.0 / TH, rel=1e-4)
    assert reg_pinv(np.array([[TH]]))[0, 0] == pytest.approx(1.0 / TH, rel=1e-12)


@pytest.mark.parametrize("shape", [(1, 1), (3, 3), (2, 5), (5, 2)])
def test_reg_pinv_of_zero_is_zero(shape):
    R = reg_pinv(np.zeros(shape))
    assert R.shape == shape[::-1]
    assert np.all(np.isfinite(R))
    assert np.all(R == 0.0)


def test_reg_pinv_of_a_tiny_matrix_is_tiny():
    """Near s = 0, p ~= lam, so s+ ~= s / lam: a tiny M gives a tiny result (pinv would blow up)."""
    rng = np.random.default_rng(5)
    M = 1e-12 * rng.standard_normal((4, 3))
    R = reg_pinv(M)
    assert np.linalg.norm(R, 2) <= 1.01 * np.linalg.norm(M, 2) / LAM
    assert np.linalg.norm(np.linalg.pinv(M), 2) > 1e10


@pytest.mark.parametrize("lam,th", [(LAM, TH), (1e-2, 0.1), (1e-6, 1e-3), (0.5, 2.0), (1e-4, 0.1)])
@pytest.mark.parametrize("shape", [(5, 5), (7, 4), (4, 7)])
def test_reg_pinv_matches_independent_damping_formula(lam, th, shape):
    rng = np.random.default_rng(17)
    k = min(shape)
    for _ in range(5):
        s = th * np.exp(rng.uniform(np.log(1e-4), np.log(30.0), k))  # spans the threshold
        M = with_singular_values(rng, *shape, s)
        expected = spec_reg_pinv_svd(M, lam, th)
        got = reg_pinv(M, lam, th)
        np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("n", [3, 6, 10])
def test_reg_pinv_of_psd_matrix_matches_eigendecomposition(n):
    """For the matrices iCAT inverts (X^T A X, symmetric PSD), check against an eigh-based inverse."""
    rng = np.random.default_rng(23 + n)
    for _ in range(5):
        X = with_singular_values(rng, n, n, np.exp(rng.uniform(np.log(1e-3), np.log(3.0), n)))
        M = X.T @ np.diag(rng.uniform(0.0, 1.0, n)) @ X
        np.testing.assert_allclose(reg_pinv(M), spec_reg_pinv_eigh(M), rtol=1e-7, atol=1e-8)


# --------------------------------------------------------------------------- the recursion


@settings(max_examples=examples(60))
@given(
    n=st.integers(1, 12),
    m_frac=st.floats(0.0, 1.0),
    levels_count=st.integers(1, 4),
    seed=seeds,
)
def test_solve_follows_the_spec_recursion(n, m_frac, levels_count, seed):
    """Random hierarchies, random activations in [0, 1] (including 0 and 1), any conditioning."""
    rng = np.random.default_rng(seed)
    levels = []
    for _ in range(levels_count):
        m = max(1, round(m_frac * n * rng.uniform(0.3, 1.5)))
        J = rng.standard_normal((m, n)) * np.exp(rng.uniform(np.log(1e-3), 0.0, (m, 1)))
        a = rng.choice([0.0, 1.0, 0.5, *rng.uniform(0.0, 1.0, 3)], size=m)
        levels.append((a, J, rng.standard_normal(m)))
    expected = spec_solve(levels, n)
    np.testing.assert_allclose(
        solve(levels, n), expected, rtol=1e-7, atol=1e-8 * (1 + np.abs(expected).max())
    )


def test_solve_with_no_levels_is_zero():
    for n in [1, 3, 13]:
        y = solve([], n)
        assert y.shape == (n,)
        assert np.all(y == 0.0)
    assert np.all(solve(iter(()), 4) == 0.0)


@settings(max_examples=examples(60))
@given(n=st.integers(1, 12), m_frac=st.floats(0.0, 1.0), seed=seeds, as_matrix=st.booleans())
def test_single_full_rank_equality_task_is_least_norm_exact(n, m_frac, seed, as_matrix):
    rng = np.random.default_rng(seed)
    m = max(1, round(m_frac * n))
    J = with_singular_values(rng, m, n, rng.uniform(0.2, 5.0, m))
    xdot = rng.standard_normal(m)
    A = np.eye(m) if as_matrix else np.ones(m)
    y = solve([(A, J, xdot)], n)
    y_ls = np.linalg.lstsq(J, xdot, rcond=None)[0]  # minimum-norm exact solution
    np.testing.assert_allclose(J @ y, xdot, atol=1e-8)
    np.testing.assert_allclose(y, y_ls, atol=1e-8)


def test_overdetermined_top_task_gives_least_squares():
    rng = np.random.default_rng(2)
    J = with_singular_values(rng, 9, 5, rng.uniform(0.3, 2.0, 5))
    xdot = rng.standard_normal(9)
    y = solve([(np.ones(9), J, xdot)], 5)
    np.testing.assert_allclose(y, np.linalg.lstsq(J, xdot, rcond=None)[0], atol=1e-8)


# --------------------------------------------------------------------------- strict priority


def test_hierarchy_builder_really_conflicts():
    """Sanity of the fixtures: solving all rows together (no priority) breaks level 1."""
    rng = np.random.default_rng(0)
    levels = build_hierarchy(rng, 8, [3, 3], [0, 0], 6)
    J = np.vstack([lv[1] for lv in levels])
    x = np.concatenate([lv[2] for lv in levels])
    y_flat = np.linalg.lstsq(J, x, rcond=None)[0]
    assert np.abs(levels[0][1] @ y_flat - levels[0][2]).max() > 1e-2
    y = solve(levels, 8)
    np.testing.assert_allclose(levels[0][1] @ y, levels[0][2], atol=1e-6)


@settings(max_examples=examples(80))
@given(feasible_hierarchies())
def test_strict_priority_higher_levels_untouched_by_lower(case):
    levels, n, n_higher, extras = case
    y = solve(levels, n)
    for k in range(n_higher):
        _, J, _ = levels[k]
        y_alone = solve(levels[: k + 1], n)
        np.testing.assert_allclose(J @ y, J @ y_alone, atol=1e-6, err_msg=f"level {k + 1}")
    if extras[0] == 0:  # level 1 is feasible (full row rank, rank <= n): it is met exactly
        np.testing.assert_allclose(levels[0][1] @ y, levels[0][2], atol=1e-6)


@settings(max_examples=examples(60))
@given(feasible_hierarchies(infeasible_middle=True))
def test_infeasible_level_does_not_disturb_higher_levels(case):
    """A level with more rows than the remaining DOF (then possibly one more level below it)."""
    levels, n, n_higher, _ = case
    free = n - sum(np.linalg.matrix_rank(lv[1]) for lv in levels[:n_higher])
    assert levels[n_higher][1].shape[0] > free
    y = solve(levels, n)
    for k in range(n_higher):
        _, J, _ = levels[k]
        np.testing.assert_allclose(J @ y, J @ solve(levels[: k + 1], n), atol=1e-6, err_msg=f"level {k + 1}")


# --------------------------------------------------------------------------- inequality tasks


def _random_activation_hierarchy(rng, n=9):
    levels = build_hierarchy(rng, n, [2, 2, 2], [0, 1, 0], 4)
    return [(rng.uniform(0.0, 1.0, lv[1].shape[0]), lv[1], lv[2]) for lv in levels], n


@pytest.mark.parametrize("position", [0, 1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_zero_activation_is_as_if_the_level_were_absent(position, seed):
    rng = np.random.default_rng(seed)
    levels, n = _random_activation_hierarchy(rng)
    off = list(levels)
    off[position] = (np.zeros_like(levels[position][0]), *levels[position][1:])
    without = levels[:position] + levels[position + 1 :]
    np.testing.assert_allclose(solve(off, n), solve(without, n), atol=1e-9)
    off_matrix = list(off)
    off_matrix[position] = (np.zeros((len(off[position][0]),) * 2), *off[position][1:])
    np.testing.assert_allclose(solve(off_matrix, n), solve(without, n), atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_zero_activation_of_some_rows_is_as_if_those_rows_were_absent(seed):
    rng = np.random.default_rng(seed)
    levels, n = _random_activation_hierarchy(rng)
    a, J, x = levels[1]
    a = a.copy()
    a[0] = 0.0
    with_zero = [levels[0], (a, J, x), *levels[2:]]
    removed = [levels[0], (a[1:], J[1:], x[1:]), *levels[2:]]
    np.testing.assert_allclose(solve(with_zero, n), solve(removed, n), atol=1e-9)


@pytest.mark.parametrize("position", [0, 1, 2])
def test_activation_one_is_an_equality_task(position):
    rng = np.random.default_rng(4)
    levels, n = _random_activation_hierarchy(rng)
    m = levels[position][1].shape[0]
    ones, eye = list(levels), list(levels)
    ones[position] = (np.ones(m), *levels[position][1:])
    eye[position] = (np.eye(m), *levels[position][1:])
    np.testing.assert_allclose(solve(ones, n), solve(eye, n), atol=1e-12)
    if position == 0:  # full activation on a feasible top level: reference met exactly
        np.testing.assert_allclose(levels[0][1] @ solve(ones, n), levels[0][2], atol=1e-8)


def test_activation_as_entries_or_diagonal_matrix_agree():
    rng = np.random.default_rng(8)
    levels, n = _random_activation_hierarchy(rng)
    as_matrix = [(np.diag(a), J, x) for a, J, x in levels]
    np.testing.assert_allclose(solve(levels, n), solve(as_matrix, n), atol=1e-12)


# Lipschitz bound of a -> ydot, for the hierarchies of ``_ramp_case`` (projected singular values
# in [0.5, 2], couplings in [-1, 1]): |dydot/da| <= 40 ||xdot||, with ||xdot|| the norm of all the
# references stacked. Measured maximum over 150 sweeps (all layouts, 25 seeds each): 5.8 ||xdot||;
# it does not change with eta or th for these hierarchies. The sweep step is 1e-3, so a jump of
# size d would show as a quotient of 1000 d.
LIPSCHITZ_PER_UNIT_XDOT = 40.0


def _ramp_case(layout, rows, seed):
    rng = np.random.default_rng(seed)
    n = 9
    if layout == "alone":
        eq = build_hierarchy(rng, n, [3], [0], 0)
        ineq_index, base = 0, eq
    elif layout == "top":
        base = build_hierarchy(rng, n, [3, 3], [0, 0], 0)
        ineq_index = 0
    else:  # "between": equality, inequality, equality
        base = build_hierarchy(rng, n, [2, 3, 3], [0, 0, 0], 0)
        ineq_index = 1
    m = base[ineq_index][1].shape[0]
    shape = np.ones(m) if rows == "all" else np.r_[1.0, np.zeros(m - 1)]

    def levels_at(a):
        act = a * shape + (1.0 - shape)  # the ramped rows go 0 -> 1, the others stay at 1
        lv = list(base)
        lv[ineq_index] = (act, *base[ineq_index][1:])
        return lv

    scale = np.linalg.norm(np.concatenate([lv[2] for lv in base]))
    return base, ineq_index, levels_at, n, scale


@pytest.mark.parametrize("layout", ["alone", "top", "between"])
@pytest.mark.parametrize("rows", ["all", "one"])
@pytest.mark.parametrize("seed", [0, 1])
def test_command_is_lipschitz_in_the_activation(layout, rows, seed):
    base, k, levels_at, n, scale = _ramp_case(layout, rows, seed)
    a = np.linspace(0.0, 1.0, 1001)
    ys = np.array([solve(levels_at(v), n) for v in a])
    quotients = np.linalg.norm(np.diff(ys, axis=0), axis=1) / np.diff(a)
    assert quotients.max() <= LIPSCHITZ_PER_UNIT_XDOT * scale
    # No hidden jump: refining the steepest step tenfold must not raise the quotient (a jump of
    # size d inside it would raise it ~10x); a continuous ramp keeps it about the same.
    i = int(quotients.argmax())
    af = np.linspace(a[i], a[i + 1], 11)
    yf = np.array([solve(levels_at(v), n) for v in af])
    fine = np.linalg.norm(np.diff(yf, axis=0), axis=1) / np.diff(af)
    assert fine.max() <= 1.5 * quotients.max() + 1e-9
    # End points: a = 0 (ramped rows) is as without them, a = 1 is the equality task.
    m = base[k][1].shape[0]
    if rows == "all":
        without = base[:k] + base[k + 1 :]
        np.testing.assert_allclose(ys[0], solve(without, n), atol=1e-9)
    else:
        removed = list(base)
        removed[k] = (np.ones(m - 1), base[k][1][1:], base[k][2][1:])
        np.testing.assert_allclose(ys[0], solve(removed, n), atol=1e-9)
    np.testing.assert_allclose(ys[-1], solve(base, n), atol=1e-12)
    # Whatever the ramp does, an equality level above it keeps its reference.
    if layout == "between":
        J1, x1 = base[0][1], base[0][2]
        np.testing.assert_allclose(ys @ J1.T, np.broadcast_to(x1, (len(a), len(x1))), atol=1e-6)


# --------------------------------------------------------------------------- residual damping


@pytest.mark.parametrize(
    "n,m,r",
    [(6, 3, 3), (10, 4, 4), (13, 1, 1), (8, 5, 3), (7, 6, 2), (12, 4, 4)],
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_residual_damping_keeps_the_command_in_the_row_space(n, m, r, seed):
    rng = np.random.default_rng(seed)
    J = with_singular_values(rng, m, r, rng.uniform(0.5, 2.0, r)) @ orthonormal(rng, n)[:, :r].T
    assert np.linalg.matrix_rank(J) == r < n
    xdot = rng.standard_normal(m)  # inconsistent when m > r
    y = solve([(np.ones(m), J, xdot)], n)
    _, _, Vt = np.linalg.svd(J)
    null_basis = Vt[r:].T
    np.testing.assert_allclose(null_basis.T @ y, 0.0, atol=1e-10)
    np.testing.assert_allclose(y, np.linalg.pinv(J) @ xdot, atol=1e-8)


@pytest.mark.parametrize("a", [0.02, 0.1, 0.3, 0.5, 0.7, 0.9])
def test_residual_damping_of_a_partially_active_task_closed_form(a):
    """One level with orthonormal rows (J J^T = I) and A = a I, th <= a, (1 - a)^2 >= th.

    From the spec: the level gives rho = a^2 J^T xdot and Q = I - a J^T J; the damping level then
    scales the row-space part by eta a^2 / ((1 - a)^2 + eta a^2). So
    ydot = eta a^4 / ((1 - a)^2 + eta a^2) J^T xdot (without the damping level: a^2 J^T xdot).
    """
    rng = np.random.default_rng(21)
    n, m = 7, 3
    J = orthonormal(rng, n)[:, :m].T
    xdot = rng.standard_normal(m)
    y = solve([(np.full(m, a), J, xdot)], n)
    factor = ETA * a**4 / ((1.0 - a) ** 2 + ETA * a**2)
    np.testing.assert_allclose(y, factor * J.T @ xdot, atol=1e-10)
    assert abs(factor - a**2) > 1e-3 * a**2  # the damping level really acts here


def test_residual_damping_level_removes_what_no_task_asked_for():
    """The damping level (A = I, J = I, xdot = 0) maps rho to (I - Q) rho and Q to 0."""
    rng = np.random.default_rng(9)
    n, r = 8, 3
    J = with_singular_values(rng, r, n, rng.uniform(0.5, 2.0, r))
    Q = np.eye(n) - np.linalg.pinv(J) @ J  # null-space projector of the level above
    rho = rng.standard_normal(n)  # has row-space and null-space parts
    Q_new, rho_new = icat_level(np.ones(n), np.eye(n), Q, rho, np.zeros(n))
    np.testing.assert_allclose(rho_new, (np.eye(n) - Q) @ rho, atol=1e-10)
    np.testing.assert_allclose(Q_new, 0.0, atol=1e-10)


# --------------------------------------------------------------------------- stacking


def test_stack_levels_is_one_level_with_the_rows_concatenated():
    rng = np.random.default_rng(12)
    n = 7
    parts = [
        (rng.uniform(0, 1, 2), rng.standard_normal((2, n)), rng.standard_normal(2)),
        (np.ones(1), rng.standard_normal(n), rng.standard_normal(1)),
        (rng.uniform(0, 1, 3), rng.standard_normal((3, n)), rng.standard_normal(3)),
    ]
    a, J, x = stack_levels(parts)
    assert a.shape == (6,) and J.shape == (6, n) and x.shape == (6,)
    np.testing.assert_array_equal(a, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(J, np.vstack([np.atleast_2d(p[1]) for p in parts]))
    np.testing.assert_array_equal(x, np.concatenate([p[2] for p in parts]))
    np.testing.assert_allclose(solve([(a, J, x)], n), spec_solve([(a, J, x)], n), rtol=1e-7, atol=1e-9)
