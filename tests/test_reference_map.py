"""The reference map K of a task (d ydot / d xdot_task) that mission 3's agents report: exact
from the iCAT recursion, checked against finite differences of the solve and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import icat
from controllers.hierarchy import Action, ActionState, SolverParams, UnifiedHierarchy, Variant
from controllers.snapshot import FrameState, Snapshot
from controllers.task import TaskKind
from controllers.tasks import FrameTwistTask, JointLimitsTask, JointVelocityZeroTask, MinAltitudeTask
from tests.profiles import examples

N = 7
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def hierarchy() -> UnifiedHierarchy:
    levels = [
        [FrameTwistTask("coop_twist", "object", "coop_twist", activation_value="coop_active")],
        [JointLimitsTask("joint_limits", np.arange(N), Q_MIN, Q_MAX, N, 0.1, 1.0, 0.5)],
        [MinAltitudeTask("min_altitude", "object", 0.15, 0.05)],
        [FrameTwistTask("object_twist", "object", "object_twist")],
        [JointVelocityZeroTask("stop", N)],
    ]
    actions = [
        Action("carry", ("coop_twist", "joint_limits", "min_altitude", "object_twist")),
        Action("hold", ("joint_limits", "min_altitude", "stop")),
    ]
    return UnifiedHierarchy(levels, actions)


def snapshot(rng, joints_in_buffer: int = 0, height_m: float = 0.5, coop: float = 0.0) -> Snapshot:
    q = 0.5 * (Q_MIN + Q_MAX) + rng.uniform(-0.3, 0.3, N)
    for j in rng.choice(N, joints_in_buffer, replace=False):
        q[j] = Q_MAX[j] - rng.uniform(0.01, 0.09)  # inside the 0.1 rad buffer: partly active
    X = np.eye(4)
    X[2, 3] = height_m
    J = rng.standard_normal((6, N))
    values = {
        "object_twist": rng.standard_normal(6) * 0.1,
        "coop_twist": rng.standard_normal(6) * 0.1,
        "coop_active": np.array([coop]),
    }
    return Snapshot(0.0, N, q, {"object": FrameState(X, J)}, values)


CARRY = ActionState("carry")


@settings(max_examples=examples(40))
@given(st.integers(0, 2**31 - 1))
def test_level_gain_is_the_level_of_icat(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 8))
    J = rng.standard_normal((m, N))
    a = rng.uniform(0, 1, m)
    Q = np.eye(N) - icat.reg_pinv(rng.standard_normal((2, N))) @ rng.standard_normal((2, N)) * 0.3
    rho = rng.standard_normal(N)
    xdot = rng.standard_normal(m)
    Q_ref, rho_ref = icat.icat_level(a, J, Q, rho, xdot)
    Q_new, G = icat.icat_level_gain(a, J, Q)
    np.testing.assert_allclose(Q_new, Q_ref, atol=1e-12)
    np.testing.assert_allclose(rho + G @ (xdot - J @ rho), rho_ref, atol=1e-10)


@settings(max_examples=examples(40))
@given(
    st.integers(0, 2**31 - 1), st.integers(0, 3), st.sampled_from([0.17, 0.5]), st.sampled_from([0.0, 1.0])
)
def test_map_matches_finite_differences_of_the_solve(seed, in_buffer, height, coop):
    rng = np.random.default_rng(seed)
    h = hierarchy()
    s = snapshot(rng, in_buffer, height, coop)
    for task, value in (("object_twist", "object_twist"), ("coop_twist", "coop_twist")):
        if task == "coop_twist" and coop == 0.0:
            continue
        solution, K = h.solve_with_map(s, CARRY, task)
        np.testing.assert_allclose(solution.ydot, h.solve(s, CARRY).ydot, atol=1e-12)
        step = 1e-3
        for j in range(6):
            plus, minus = dict(s.values), dict(s.values)
            plus[value] = s.values[value] + step * np.eye(6)[j]
            minus[value] = s.values[value] - step * np.eye(6)[j]
            y_plus = h.solve(Snapshot(s.t, N, s.q, s.frames, plus), CARRY).ydot
            y_minus = h.solve(Snapshot(s.t, N, s.q, s.frames, minus), CARRY).ydot
            # The solve is affine in each reference: central differences are exact up to rounding.
            np.testing.assert_allclose(K[:, j], (y_plus - y_minus) / (2 * step), atol=1e-8)


def test_map_without_active_safety_is_the_pseudo_inverse():
    rng = np.random.default_rng(0)
    s = snapshot(rng, 0, 0.5, 0.0)
    _, K = hierarchy().solve_with_map(s, CARRY, "object_twist")
    J = s.frame("object").J_WF
    assert np.linalg.svd(J, compute_uv=False)[-1] > 0.01  # no damping at play
    np.testing.assert_allclose(K, np.linalg.pinv(J), atol=1e-10)
    np.testing.assert_allclose(J @ K, np.eye(6), atol=1e-10)


def test_active_joint_limits_shrink_what_the_arm_can_do():
    rng = np.random.default_rng(1)
    s = snapshot(rng, 0, 0.5, 0.0)
    s.q[[1, 3]] = Q_MAX[[1, 3]] - 0.001  # two joints deep in their buffers: nearly fully active
    _, K = hierarchy().solve_with_map(s, CARRY, "object_twist")
    H = s.frame("object").J_WF @ K
    sv = np.linalg.svd(H, compute_uv=False)
    # 7 joints minus 2 held: the object can move in about 5 of its 6 directions.
    assert sv[4] > 0.5 and sv[5] < 0.05, sv
    # Those joints barely follow any object-twist reference.
    assert np.max(np.abs(K[[1, 3]])) < 0.05 * np.max(np.abs(K))


def test_map_of_a_task_outside_the_action_is_zero():
    rng = np.random.default_rng(2)
    solution, K = hierarchy().solve_with_map(snapshot(rng), ActionState("hold"), "object_twist")
    assert not K.any()
    with pytest.raises(KeyError, match="unknown task"):
        hierarchy().solve_with_map(snapshot(rng), CARRY, "nope")


def test_inactive_cooperative_constraint_leaves_the_solve_untouched():
    rng = np.random.default_rng(4)
    s = snapshot(rng, 2, 0.17, 0.0)
    h = hierarchy()
    without = UnifiedHierarchy(
        h.levels[1:], [Action("carry", ("joint_limits", "min_altitude", "object_twist"))]
    )
    np.testing.assert_array_equal(h.solve(s, CARRY).ydot, without.solve(s, CARRY).ydot)


def stacked_hierarchy() -> UnifiedHierarchy:
    """The task whose map is taken shares its level, after another task, with rows that may be
    inactive (joint limits outside their buffers) stacked in the same level."""
    levels = [
        [
            JointLimitsTask("joint_limits", np.arange(N), Q_MIN, Q_MAX, N, 0.1, 1.0, 0.5),
            FrameTwistTask("coop_twist", "object", "coop_twist", activation_value="coop_active"),
        ],
        [
            MinAltitudeTask("min_altitude", "object", 0.15, 0.05),
            FrameTwistTask("object_twist", "object", "object_twist"),
        ],
        [JointVelocityZeroTask("stop", N)],
    ]
    return UnifiedHierarchy(
        levels, [Action("carry", ("joint_limits", "coop_twist", "min_altitude", "object_twist"))]
    )


@pytest.mark.skipif(not icat.COMPILED, reason="numba is not installed: only the numpy path exists")
@settings(max_examples=examples(60))
@given(
    st.integers(0, 2**31 - 1),
    st.integers(0, 3),
    st.sampled_from([0.17, 0.5]),
    st.sampled_from([0.0, 0.4, 1.0]),
    st.booleans(),
    st.sampled_from([None, 1.0, 0.3]),
)
def test_compiled_map_equals_the_numpy_map(seed, in_buffer, height, coop, stacked, task_factor):
    """The numba kernel's (ydot, K) against the level-by-level numpy recursion, to 1e-12 or ten
    times the numpy map's own one-ulp spread (as tests/test_icat_reference.py does), for either
    task, with rows dropped and stacked."""
    rng = np.random.default_rng(seed)
    h = stacked_hierarchy() if stacked else hierarchy()
    s = snapshot(rng, in_buffer, height, coop)
    # Unstacked: inside a transition from hold, so transition factors below 1 scale the rows.
    state = CARRY if stacked else ActionState("carry", "hold", s.t - 0.4)
    params = SolverParams()
    for task in ("object_twist", "coop_twist"):
        got, K = h._solve_with_map_compiled(s, state, task, params, task_factor)
        want, K_ref = h._solve_with_map_numpy(s, state, task, params, task_factor)
        # Where RegPinv damps (slope 1/lambda = 1e4) the numpy map itself moves by ~1e-12 when the
        # Jacobian changes by one ulp: the tolerance is ten times that spread, at least 1e-12.
        spread_y, spread_K = 0.0, 0.0
        for sign in (-1.0, 1.0):
            J = s.frame("object").J_WF * (1.0 + sign * 2.3e-16 * rng.choice([-1.0, 1.0], (6, N)))
            bumped = Snapshot(s.t, N, s.q, {"object": FrameState(s.frame("object").X_WF, J)}, s.values)
            y_b, K_b = h._solve_with_map_numpy(bumped, state, task, params, task_factor)
            spread_y = max(spread_y, float(np.abs(y_b.ydot - want.ydot).max()))
            spread_K = max(spread_K, float(np.abs(K_b - K_ref).max()))
        np.testing.assert_allclose(got.ydot, want.ydot, rtol=0.0, atol=max(1e-12, 10.0 * spread_y))
        np.testing.assert_allclose(K, K_ref, rtol=0.0, atol=max(1e-12, 10.0 * spread_K))
        assert np.abs(K_ref).max() > 0.0 or task == "coop_twist"
        assert set(got.records) == set(want.records)


class _Counted(FrameTwistTask):
    """A real twist task that counts its evaluations (solve_variants must evaluate each once)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = 0

    def evaluate(self, s):
        self.calls += 1
        return super().evaluate(s)


def _with(s: Snapshot, **values) -> Snapshot:
    return Snapshot(
        s.t, s.n, s.q, s.frames, {**s.values, **{k: np.asarray(v, float) for k, v in values.items()}}
    )


@pytest.mark.parametrize("compiled", [False, True] if icat.COMPILED else [False])
@settings(max_examples=examples(30), deadline=None)
@given(
    st.integers(0, 2**31 - 1),
    st.integers(0, 3),
    st.sampled_from([0.17, 0.5]),
    st.sampled_from(["settled", "ramp_in", "ramp_out", "ramp_out_done"]),
    st.sampled_from([1.0, 0.3]),
)
def test_variants_are_the_separate_solves(compiled, seed, in_buffer, height, when, factor):
    """solve_variants on one snapshot (the cooperative twist active) gives, per variant, the
    numbers of solve_with_map / solve on a snapshot whose value switches the twist off, with a
    task's factor replaced: what mission 3's first solve did in two or three separate calls,
    to 1e-12. Each task is evaluated once for all the variants."""
    rng = np.random.default_rng(seed)
    h = hierarchy()
    # The object task an equality here, so that it ramps (a constraint switches in one step).
    coop = _Counted("coop_twist", "object", "coop_twist", activation_value="coop_active")
    obj = FrameTwistTask("object_twist", "object", "object_twist", TaskKind.EQUALITY)
    levels = [[coop], *h.levels[1:3], [obj], *h.levels[4:]]
    h = UnifiedHierarchy(levels, h.actions.values())
    s = _with(snapshot(rng, in_buffer, height), coop_active=[1.0])
    off = _with(s, coop_active=[0.0])
    # object_twist ramps in (hold -> carry), ramps out (carry -> hold), or has ramped out.
    state = {
        "settled": CARRY,
        "ramp_in": ActionState("carry", "hold", s.t - 0.4),
        "ramp_out": ActionState("hold", "carry", s.t - 0.4),
        "ramp_out_done": ActionState("hold", "carry", s.t - 2.0),
    }[when]
    variants = [
        Variant("object_twist", {"object_twist": factor}, {"coop_twist": np.zeros(6)}),
        Variant("coop_twist"),
        Variant(None, {}, {"coop_twist": np.zeros(6)}),
        Variant("min_altitude", {"min_altitude": 0.5}),
    ]
    original = icat.COMPILED
    icat.COMPILED = compiled
    try:
        coop.calls = 0
        got = h.solve_variants(s, state, variants)
        evaluations = coop.calls
        want = [
            h.solve_with_map(off, state, "object_twist", task_factor=factor),
            h.solve_with_map(s, state, "coop_twist"),
            (h.solve(off, state), None),
            h.solve_with_map(s, state, "min_altitude", task_factor=0.5),
        ]
    finally:
        icat.COMPILED = original
    assert evaluations == (1 if any("coop_twist" in sol.records for sol, _ in want) else 0)
    assert len(got) == len(want)
    for (sol, K), (sol_ref, K_ref) in zip(got, want, strict=True):
        np.testing.assert_allclose(sol.ydot, sol_ref.ydot, rtol=0.0, atol=1e-12)
        assert (K is None) == (K_ref is None)
        if K is not None:
            np.testing.assert_allclose(K, K_ref, rtol=0.0, atol=1e-12)
        assert set(sol.records) == set(sol_ref.records)
        for name, r in sol.records.items():
            for x, y in zip(r, sol_ref.records[name], strict=True):
                np.testing.assert_allclose(x, y, rtol=0.0, atol=1e-12)
    # The variants differ where they should (the test would not see a variant dropped).
    ramping = when.startswith("ramp_") and when != "ramp_out_done"
    assert np.abs(got[0][0].ydot - got[2][0].ydot).max() > 1e-6 or (factor == 1.0 and not ramping)
    if "coop_twist" in got[1][0].records:
        assert np.abs(got[0][0].ydot - got[1][0].ydot).max() > 1e-6


def test_variants_name_unknown_tasks():
    h = hierarchy()
    s = snapshot(np.random.default_rng(0), coop=1.0)
    with pytest.raises(KeyError, match="no_such_task"):
        h.solve_variants(s, CARRY, [Variant("no_such_task")])
    with pytest.raises(KeyError, match="no_such_task"):
        h.solve_variants(s, CARRY, [Variant(None, {"no_such_task": 1.0})])


def test_variants_follow_the_factors_through_switches():
    """One hierarchy over a sequence of states (settled, ramping in, settled, ramping out, the
    other action settled): each step's variants are that step's separate solves (a plan kept
    from an earlier step or action would not be)."""
    rng = np.random.default_rng(3)
    base = hierarchy()
    obj = FrameTwistTask("object_twist", "object", "object_twist", TaskKind.EQUALITY)
    h = UnifiedHierarchy([*base.levels[:3], [obj], *base.levels[4:]], base.actions.values())
    s0 = _with(snapshot(rng, 2, 0.5), coop_active=[1.0])
    carry = ActionState("hold").switched_to("carry", 10.0)
    hold = carry.switched_to("hold", 20.0)
    # The first two replace the factor of one task (object_twist; stop, whose ramp has no effect
    # below the stack above it), so their plans must follow the others' ramps and actions.
    variants = [
        Variant("object_twist", {"object_twist": 1.0}, {"coop_twist": np.zeros(6)}),
        Variant("stop", {"stop": 1.0}, {"coop_twist": np.zeros(6)}),
        Variant(None),
    ]
    steps = [(5.0, ActionState("hold")), (10.3, carry), (10.6, carry), (12.0, carry), (20.5, hold)]
    steps += [(25.0, hold), (12.0, carry), (10.3, carry)]
    for t, state in steps:
        s = Snapshot(t, N, s0.q, s0.frames, s0.values)
        (sol, K), (stop, K_stop), (plain, _) = h.solve_variants(s, state, variants)
        off = _with(s, coop_active=[0.0])
        fresh = UnifiedHierarchy(h.levels, h.actions.values())  # no plan of an earlier step
        want, K_ref = fresh.solve_with_map(off, state, "object_twist", task_factor=1.0)
        np.testing.assert_allclose(sol.ydot, want.ydot, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(K, K_ref, rtol=0.0, atol=1e-12)
        want, K_ref = fresh.solve_with_map(off, state, "stop", task_factor=1.0)
        np.testing.assert_allclose(stop.ydot, want.ydot, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(K_stop, K_ref, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(plain.ydot, fresh.solve(s, state).ydot, rtol=0.0, atol=1e-12)
        assert set(plain.records) == set(fresh.solve(s, state).records)
