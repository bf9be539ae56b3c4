"""The optimised solver gives today's numbers: controllers/icat.py and UnifiedHierarchy.solve
against the frozen copy in tests/reference_icat.py, on random and on the missions' real hierarchies.

Tolerances scale with what is compared (:func:`rounding_tolerance`): two correct orderings of the
same floating-point sums differ by rounding, and rounding grows with the size of the entries and
with how much the level amplifies it. RegPinv's damped inverse ``s / (s^2 + p)`` has a slope up to
``1/lambda`` (``p -> lambda`` as ``s -> 0``), and it inverts ``M = X^T A X`` of norm up to
``||X||_2^2``: a rounding of relative size ``eps`` in ``M`` moves the level's result by up to about
``eps ||X||^2 / lambda`` times the result's own scale, and the levels add up. Measured over 4,000
random hierarchies (seeds 0-3999) the fast paths differ from the frozen reference by at most 0.93
of that estimate on one level and 0.043 on a whole solve; the bound below is 16 times it. A real
difference (a dropped term, a missing level, a wrong activation) is of the order of the entries
themselves, 1e5 to 1e9 times the bound (planted in ``icat_level``: the test fails).

Hypothesis runs derandomized here (``tests/conftest.py``): a run is a function of the code. New
examples are drawn only by ``nox -s explore``; a failure found there becomes an ``@example``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from controllers import icat
from controllers.activation import decreasing_bell, increasing_bell
from controllers.hierarchy import ActionState, SolverParams
from controllers.se3 import rotation_exp, rotation_log
from controllers.snapshot import FrameState, Snapshot
from controllers.tasks import JointLimitsTask, MinAltitudeTask
from tests import reference_icat as ref
from tests.profiles import examples
from tests.reference import PANDA_Q_MAX, PANDA_Q_MIN

LAM, TH, ETA = icat.DEFAULT_LAMBDA, icat.DEFAULT_THRESHOLD, icat.DEFAULT_ETA
TOL = 1e-12
"""Relative tolerance where every level is well conditioned (singular values of ``J Q`` >= 0.5)."""
EPS = float(np.finfo(float).eps)
ROOT = Path(__file__).resolve().parents[1]
seeds = st.integers(min_value=0, max_value=2**32 - 1)

PATHS = {"numpy": icat._solve_numpy}
if icat.COMPILED:

    def _compiled(levels, n, lam, threshold, eta):
        return icat._solve_compiled([(level,) for level in levels], n, lam, threshold, eta)

    PATHS["compiled"] = _compiled


each_path = pytest.mark.parametrize("path", list(PATHS.values()), ids=list(PATHS))
"""Each way ``icat.solve`` can run: numpy, and the numba kernel when numba is installed."""


@pytest.fixture(params=sorted(PATHS))
def solver_path(request, monkeypatch):
    """The path ``UnifiedHierarchy.solve`` takes through ``icat.solve``."""
    monkeypatch.setattr(icat, "COMPILED", request.param == "compiled")
    return request.param


def random_levels(rng: np.random.Generator, n: int, scales=(0.3, 1.0, 3.0)):
    """Levels with fewer and more rows than n, zero and partial activations, all-zero levels,
    repeated rows and zero rows (rank-deficient levels)."""
    levels = []
    for _ in range(int(rng.integers(1, 6))):
        m = int(rng.integers(1, n + 4))
        J = rng.standard_normal((m, n)) * rng.choice(scales)
        if rng.random() < 0.3:
            J[rng.integers(0, m)] = 0.0
        if rng.random() < 0.3 and m > 1:
            J[-1] = J[0]
        a = rng.choice([0.0, 1.0, rng.random()], size=m) if rng.random() < 0.7 else np.ones(m)
        if rng.random() < 0.15:
            a[:] = 0.0
        levels.append((a, J, rng.standard_normal(m)))
    return levels


def rounding_tolerance(levels, *compared: np.ndarray, margin: float = 16.0) -> float:
    """Absolute tolerance for comparing two correct evaluations of ``levels`` (see the module's
    docstring): ``margin * eps * sum_k (1 + ||J_k||_2^2 / lambda) * scale``, with ``scale`` the
    largest entry of the compared arrays and of the references (at least 1)."""
    amplification = sum(1.0 + np.linalg.norm(J, 2) ** 2 / LAM for _, J, _ in levels if np.size(J))
    scale = max([1.0, *(float(np.max(np.abs(c), initial=0.0)) for c in compared)])
    scale = max([scale, *(float(np.max(np.abs(x), initial=0.0)) for _, _, x in levels)])
    return margin * EPS * max(amplification, 1.0) * scale


@each_path
@settings(max_examples=examples(300))
@given(seed=seeds, n=st.integers(1, 14))
def test_solve_equals_reference_on_random_hierarchies(path, seed, n):
    rng = np.random.default_rng(seed)
    levels = random_levels(rng, n)
    expected = ref.solve(levels, n, LAM, TH, ETA)
    got = path(levels, n, LAM, TH, ETA)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=rounding_tolerance(levels, expected))


@each_path
@settings(max_examples=examples(200))
@given(seed=seeds, n=st.integers(1, 14))
def test_solve_equals_reference_to_1e_12_on_well_conditioned_hierarchies(path, seed, n):
    """Every level's projected Jacobian has singular values well above RegPinv's damping zone."""
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.standard_normal((n, n)))[0]
    levels, used = [], 0
    while used < n and len(levels) < 4:
        m = int(rng.integers(1, n - used + 1))
        # Rows on fresh directions of an orthonormal basis (singular values in [0.5, 2]) plus a
        # coupling to the directions above: projected, they stay well conditioned.
        rows = rng.uniform(0.5, 2.0, (m, 1)) * basis[used : used + m]
        if used:
            rows = rows + 0.3 * rng.standard_normal((m, used)) @ basis[:used]
        a = np.where(rng.random(m) < 0.3, 0.0, 1.0)
        levels.append((a, rows, rng.standard_normal(m)))
        used += m
    expected = ref.solve(levels, n, LAM, TH, ETA)
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    np.testing.assert_allclose(path(levels, n, LAM, TH, ETA), expected, rtol=0.0, atol=TOL * scale)


@settings(max_examples=examples(200))
@given(seeds, st.integers(1, 14))
@example(seed=16339, n=12)  # absolute 1e-12 failed here on rounding: 1.05e-12 on an entry of 2.6
def test_each_level_equals_reference(seed, n):
    """``icat_level`` alone: same ``Q`` and ``rho`` from any ``Q`` and ``rho`` (also m x m ``A``).
    The level's amplification is that of ``X = J Q``, the matrix it inverts."""
    rng = np.random.default_rng(seed)
    levels = random_levels(rng, n)
    Q, rho = np.eye(n), np.zeros(n)
    for a, J, x in levels[:-1]:
        Q, rho = ref.icat_level(a, J, Q, rho, x, LAM, TH, ETA)
    a, J, x = levels[-1]
    A = np.diag(a) if rng.random() < 0.5 else a
    Q_ref, rho_ref = ref.icat_level(A, J, Q, rho, x, LAM, TH, ETA)
    Q_new, rho_new = icat.icat_level(A, J, Q, rho, x, LAM, TH, ETA)
    tol = rounding_tolerance([(a, J @ Q, x)], Q_ref, rho_ref, Q, rho)
    np.testing.assert_allclose(Q_new, Q_ref, rtol=0.0, atol=tol)
    np.testing.assert_allclose(rho_new, rho_ref, rtol=0.0, atol=tol)


@pytest.mark.parametrize("compiled", [False, True] if icat.COMPILED else [False])
@settings(max_examples=examples(150))
@given(seed=seeds, n=st.integers(1, 14))
def test_levels_given_as_their_tasks_equal_the_stacked_reference(compiled, seed, n):
    """``solve_levels`` (what the hierarchy calls: each level as its tasks' rows) stacks like the
    reference's ``stack_levels``; empty levels are skipped."""
    rng = np.random.default_rng(seed)
    levels = random_levels(rng, n)
    level_parts = []
    for a, J, x in levels:
        cuts = (
            sorted(rng.choice(np.arange(1, len(a)), size=min(2, len(a) - 1), replace=False))
            if len(a) > 1
            else []
        )
        bounds = [0, *cuts, len(a)]
        level_parts.append([(a[i:j], J[i:j], x[i:j]) for i, j in zip(bounds[:-1], bounds[1:], strict=True)])
        if rng.random() < 0.2:
            level_parts.append([])
    original = icat.COMPILED
    try:
        icat.COMPILED = compiled
        got = icat.solve_levels(level_parts, n, LAM, TH, ETA)
    finally:
        icat.COMPILED = original
    expected = ref.solve(levels, n, LAM, TH, ETA)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=rounding_tolerance(levels, expected))


def test_zero_activation_level_returns_its_inputs_and_nan_rows_still_count():
    rng = np.random.default_rng(3)
    Q, rho = np.eye(5) - 0.1 * np.ones((5, 5)), rng.standard_normal(5)
    J = rng.standard_normal((3, 5))
    Q2, rho2 = icat.icat_level(np.zeros(3), J, Q, rho, np.ones(3))
    np.testing.assert_array_equal(Q2, Q)
    np.testing.assert_array_equal(rho2, rho)
    # An activation that is NaN is not zero: the level is solved and the NaN reaches the command.
    with np.errstate(invalid="ignore"):
        _, rho3 = icat.icat_level(np.array([np.nan, 0.0, 1.0]), J, Q, rho, np.ones(3))
        _, rho_ref = ref.icat_level(np.array([np.nan, 0.0, 1.0]), J, Q, rho, np.ones(3))
    assert np.isnan(rho3).all() and np.isnan(rho_ref).all()


@each_path
def test_residual_damping_of_nothing_is_exactly_zero(path):
    assert not path([(np.zeros(2), np.ones((2, 4)), np.ones(2))], 4, LAM, TH, ETA).any()
    np.testing.assert_array_equal(path([], 3, LAM, TH, ETA), ref.solve([], 3, LAM, TH, ETA))


@each_path
def test_non_finite_jacobian_gives_a_nan_command_not_an_exception(path):
    """The controller names the task from a NaN command (LAPACK refuses NaN in the kernel)."""
    J = np.ones((2, 4))
    J[1, 2] = np.nan
    with np.errstate(invalid="ignore"):
        ydot = path([(np.ones(2), J, np.ones(2))], 4, LAM, TH, ETA)
    assert ydot.shape == (4,) and np.isnan(ydot).any()


def test_compiled_path_is_on_when_numba_is_installed():
    """Without it the numbers are the same but the missions are slower (issue 8)."""
    pytest.importorskip("numba")
    assert icat.COMPILED or os.environ.get("TPIK_LAB_NO_NUMBA")


# --------------------------------------------------------------------------- the missions' hierarchies


def _mission_inputs(name: str, duration_s: float):
    """A short run of a scenario: its hierarchy, kinematics system, and per recorded step the
    snapshot the controller saw and the full plant positions of that step."""
    from diagrams.run import build
    from diagrams.scenario import load_scenario
    from diagrams.simulation import run_simulation

    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    scenario.recording.meshcat_recording = False
    scenario.duration_s = duration_s
    sim = build(scenario, None)
    (hierarchy,) = sim.hierarchies.values()
    seen = []
    solve = hierarchy.solve
    hierarchy.solve = lambda s, state, params=None: seen.append(s) or solve(s, state, params)
    _, logs, _ = run_simulation(sim)
    del hierarchy.solve
    t_q, q = logs["q"]
    q_at = {round(t / scenario.dt_s): qi for t, qi in zip(t_q, q, strict=True)}
    kinematics = sim.diagram.GetSubsystemByName("kinematics")
    agent = next(
        kinematics.get_output_port(i).get_name().removeprefix("snapshot_")
        for i in range(kinematics.num_output_ports())
        if kinematics.get_output_port(i).get_name().startswith("snapshot_")
    )
    steps = [(s, q_at[round(s.t / scenario.dt_s)]) for s in seen if round(s.t / scenario.dt_s) in q_at]
    params = SolverParams(scenario.solver.lam, scenario.solver.threshold, scenario.solver.eta)
    return sim, hierarchy, kinematics, agent, steps, params


def _compare_all_action_states(sim, hierarchy, kinematics, agent, steps, params, every: int = 7):
    """Every recorded step (1 in ``every``), under every action with every previous action and
    a switch time inside the transition, with the mission memory every switch's capture makes."""
    compared = 0
    for k, (s, q) in enumerate(steps[::every]):
        memory: dict = {}
        for switch in sim.plan.switches:
            if switch.capture is not None:
                memory.update(switch.capture(s, memory))
        s_full = kinematics.snapshot(q, s.t, agent, memory, s.values)
        for current in hierarchy.actions:
            for previous in (None, *hierarchy.actions):
                if previous == current:
                    continue
                t_switch = s.t - hierarchy.transition_time_s * ((k % 5) / 4.0)
                state = ActionState(current, previous, t_switch)
                expected, records = ref.hierarchy_solve(hierarchy, s_full, state, params)
                got = hierarchy.solve(s_full, state, params)
                np.testing.assert_allclose(
                    got.ydot, expected, rtol=0.0, atol=TOL, err_msg=f"{current} {state}"
                )
                assert set(got.records) == set(records)
                for name, (a, J, xdot) in records.items():
                    np.testing.assert_array_equal(got.records[name].a, a)
                    np.testing.assert_array_equal(got.records[name].J, J)
                    np.testing.assert_array_equal(got.records[name].xdot, xdot)
                compared += 1
    return compared


@pytest.mark.parametrize("name, duration_s", [("ex2", 1.0), ("ex2_stress", 1.0), ("ex1_navigation", 1.0)])
def test_mission_hierarchies_equal_reference_in_every_action_state(name, duration_s, solver_path):
    inputs = _mission_inputs(name, duration_s)
    assert _compare_all_action_states(*inputs) > 50


# --------------------------------------------------------------------------- the tasks' hot path


@settings(max_examples=examples(300))
@given(seed=seeds, angle=st.sampled_from([0.0, 1e-9, 1e-6, 1e-3, 0.5, 2.0, 2.8, 3.1, np.pi - 1e-7, np.pi]))
def test_rotation_log_equals_reference(seed, angle):
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(3)
    R = rotation_exp(angle * w / np.linalg.norm(w))
    np.testing.assert_allclose(rotation_log(R), ref.rotation_log(R), rtol=0.0, atol=1e-15)


@settings(max_examples=examples(200))
@given(seed=seeds)
def test_joint_limit_activation_equals_the_bells_inside_and_outside_the_buffers(seed):
    """The shortcut (every joint outside its buffers gives exactly 0) changes no number; NaN stays NaN."""
    rng = np.random.default_rng(seed)
    task = JointLimitsTask("jl", np.arange(7), PANDA_Q_MIN, PANDA_Q_MAX, 7, 0.1)
    q = rng.uniform(PANDA_Q_MIN + 0.1, PANDA_Q_MAX - 0.1)
    for j in rng.choice(7, int(rng.integers(0, 3)), replace=False):
        q[j] = rng.choice([PANDA_Q_MIN[j] + rng.uniform(0, 0.1), PANDA_Q_MAX[j] - rng.uniform(0, 0.1)])
    if rng.random() < 0.1:
        q[int(rng.integers(7))] = np.nan
    a = task.evaluate(Snapshot(0.0, 7, q)).a
    expected = increasing_bell(q, PANDA_Q_MAX - 0.1, PANDA_Q_MAX) + decreasing_bell(
        q, PANDA_Q_MIN, PANDA_Q_MIN + 0.1
    )
    np.testing.assert_array_equal(a, expected)


@settings(max_examples=examples(200))
@given(h=st.one_of(st.floats(-1.0, 1.0), st.just(0.15), st.just(0.2), st.just(float("nan"))))
def test_min_altitude_activation_equals_the_bell(h):
    task = MinAltitudeTask("ma", "tool", 0.15, 0.05, altitude_value="h")
    J = np.arange(18.0).reshape(6, 3)
    s = Snapshot(0.0, 3, np.zeros(3), {"tool": FrameState(np.eye(4), J)}, {"h": np.array([h])})
    v = task.evaluate(s)
    np.testing.assert_array_equal(v.J, J[5:6])
    if math.isnan(h):  # no altitude: the task does not act (the depth hold does), no NaN reaches the command
        np.testing.assert_array_equal(v.a, [0.0])
        np.testing.assert_array_equal(v.xdot, [0.0])
        return
    np.testing.assert_allclose(v.a, [decreasing_bell(h, 0.15, 0.2)], rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(v.xdot, [np.clip(task.h_aim - h, -0.2, 0.2)])
