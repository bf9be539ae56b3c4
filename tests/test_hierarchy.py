"""Unified hierarchy, action transitions, the lab's table, mission plans, grasp geometry, and
command limits, tested against the spec (README, "The iCAT method", mission 2)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.hierarchy import Action, ActionState, UnifiedHierarchy
from controllers.limits import scale_to_limits
from controllers.mission import STALLED, MissionPlan, MissionState, Switch
from controllers.missions.bimanual import ACTIONS, BimanualParams, build_bimanual
from controllers.missions.cell import GraspGeometry, grasp_offsets
from controllers.se3 import pose, pose_error, rotation_exp, rotation_log
from controllers.snapshot import FrameState, Snapshot
from controllers.task import Task, TaskKind, TaskValue
from controllers.tasks import (
    FramePoseTask,
    JointLimitsTask,
    JointVelocityZeroTask,
    MinAltitudeTask,
    RigidGraspTask,
)
from tests.profiles import examples
from tests.reference import PANDA_Q_MAX, PANDA_Q_MIN, random_rotation, unit

seeds = st.integers(min_value=0, max_value=2**32 - 1)


# --------------------------------------------------------------------------- helpers


class ConstTask(Task):
    """A task that asks fixed ``J``, ``xdot`` and internal activation ``a`` (any kind)."""

    def __init__(self, name, J, xdot, a=None, kind=TaskKind.EQUALITY):
        J = np.atleast_2d(np.asarray(J, dtype=float))
        super().__init__(name, J.shape[0])
        self.J = J
        self.xdot = np.asarray(xdot, dtype=float).reshape(J.shape[0])
        self.a = np.ones(J.shape[0]) if a is None else np.asarray(a, dtype=float)
        self.kind = kind

    def evaluate(self, s):
        return TaskValue(self.J, self.xdot, self.a)


def snap(n, t=0.0):
    return Snapshot(t, n, np.zeros(n))


def spec_increasing(x, xmin, xmax):
    s = min(max((x - xmin) / (xmax - xmin), 0.0), 1.0)
    return (1.0 - math.cos(math.pi * s)) / 2.0


def rot_y(angle):
    return rotation_exp(np.array([0.0, angle, 0.0]))


def rot_z(angle):
    return rotation_exp(np.array([0.0, 0.0, angle]))


# --------------------------------------------------------------------------- construction


def test_hierarchy_rejects_duplicate_task_names():
    a = ConstTask("dup_task", np.eye(2), np.zeros(2))
    b = ConstTask("dup_task", np.eye(2), np.ones(2))
    with pytest.raises(ValueError, match="dup_task"):
        UnifiedHierarchy([[a], [b]], [Action("x", ("dup_task",))])
    with pytest.raises(ValueError, match="dup_task"):
        UnifiedHierarchy([[a, a]], [Action("x", ("dup_task",))])


def test_hierarchy_rejects_unknown_tasks_in_actions():
    a = ConstTask("known", np.eye(2), np.zeros(2))
    with pytest.raises(ValueError, match="ghost_task"):
        UnifiedHierarchy([[a]], [Action("act", ("known", "ghost_task"))])


def test_hierarchy_rejects_empty_levels_duplicate_actions_and_bad_transition_time():
    a = ConstTask("a", np.eye(2), np.zeros(2))
    with pytest.raises(ValueError, match="level"):
        UnifiedHierarchy([[a], []], [Action("x", ("a",))])
    with pytest.raises(ValueError, match="twice_action"):
        UnifiedHierarchy([[a]], [Action("twice_action", ("a",)), Action("twice_action", ())])
    for T in (0.0, -1.0):
        with pytest.raises(ValueError, match="transition_time"):
            UnifiedHierarchy([[a]], [Action("x", ("a",))], T)
    h = UnifiedHierarchy([[a]], [Action("x", ("a",))])
    assert h.action("x").tasks == ("a",)
    with pytest.raises(KeyError, match="nope"):
        h.action("nope")


# --------------------------------------------------------------------------- transition factors


@pytest.fixture
def four_kinds():
    """Tasks: in both actions, entering (only in b), leaving (only in a), in neither; each kind."""
    tasks = {}
    for kind in TaskKind:
        for role in ("both", "enter", "leave", "none"):
            name = f"{role}_{kind.value}"
            tasks[name] = ConstTask(name, np.eye(1, 3), [0.0], kind=kind)
    a = tuple(n for n in tasks if n.startswith(("both", "leave")))
    b = tuple(n for n in tasks if n.startswith(("both", "enter")))
    h = UnifiedHierarchy([[t] for t in tasks.values()], [Action("a", a), Action("b", b)], 2.0)
    return h, tasks


T0, T = 3.0, 2.0


def test_factor_is_one_in_both_actions_for_every_kind(four_kinds):
    h, tasks = four_kinds
    state = ActionState("b", "a", T0)
    for kind in TaskKind:
        for t in (T0, T0 + 1e-9, T0 + 0.5 * T, T0 + T, T0 + 10 * T):
            assert h.transition_factor(tasks[f"both_{kind.value}"], state, t) == 1.0


@pytest.mark.parametrize("kind", [TaskKind.EQUALITY, TaskKind.INEQUALITY])
def test_factor_entering_and_leaving_are_bells_over_the_transition(four_kinds, kind):
    h, tasks = four_kinds
    state = ActionState("b", "a", T0)
    enter, leave = tasks[f"enter_{kind.value}"], tasks[f"leave_{kind.value}"]
    ts = np.linspace(T0, T0 + T, 201)
    f_in = np.array([h.transition_factor(enter, state, t) for t in ts])
    f_out = np.array([h.transition_factor(leave, state, t) for t in ts])
    expected = np.array([spec_increasing(t, T0, T0 + T) for t in ts])
    np.testing.assert_allclose(f_in, expected, atol=1e-12)
    np.testing.assert_allclose(f_out, 1.0 - expected, atol=1e-12)
    assert f_in[0] == 0.0 and f_in[-1] == 1.0 and f_out[0] == 1.0 and f_out[-1] == 0.0
    assert np.all(np.diff(f_in) > 0.0) and np.all(np.diff(f_out) < 0.0)
    assert h.transition_factor(enter, state, T0 + T / 2) == pytest.approx(0.5)
    # After the transition: settled.
    assert h.transition_factor(enter, state, T0 + 5 * T) == 1.0
    assert h.transition_factor(leave, state, T0 + 5 * T) == 0.0


def test_factor_is_zero_in_neither_action(four_kinds):
    h, tasks = four_kinds
    for kind in TaskKind:
        for state in (ActionState("b", "a", T0), ActionState("a", None, 0.0), ActionState("a", "b", T0)):
            for t in (0.0, T0, T0 + T / 2, T0 + 2 * T):
                assert h.transition_factor(tasks[f"none_{kind.value}"], state, t) == 0.0


def test_constraint_switches_in_one_step(four_kinds):
    """Entering: on from the switch. Leaving: it holds while the other tasks fade, and drops in
    one step when the transition ends."""
    h, tasks = four_kinds
    state = ActionState("b", "a", T0)
    enter, leave = tasks["enter_constraint"], tasks["leave_constraint"]
    for t in (T0, T0 + 1e-9, T0 + 0.01, T0 + T / 2, T0 + T - 1e-9):
        assert h.transition_factor(enter, state, t) == 1.0
        assert h.transition_factor(leave, state, t) == 1.0
    for t in (T0 + T, T0 + T + 1e-9, T0 + 3 * T):
        assert h.transition_factor(enter, state, t) == 1.0
        assert h.transition_factor(leave, state, t) == 0.0


def test_factor_is_membership_without_a_previous_action(four_kinds):
    h, tasks = four_kinds
    for current in ("a", "b"):
        state = ActionState(current, None, 0.0)
        members = set(h.action(current).tasks)
        for name, task in tasks.items():
            for t in (0.0, 0.3, 100.0):
                assert h.transition_factor(task, state, t) == (1.0 if name in members else 0.0)


# --------------------------------------------------------------------------- solve and transitions


def test_solve_records_total_activation_internal_times_transition():
    a_int = np.array([0.3, 1.0])
    t1 = ConstTask("t1", np.eye(2, 4), [1.0, 2.0], a_int)
    t2 = ConstTask("t2", np.eye(4)[2:], [0.5, 0.5])
    h = UnifiedHierarchy([[t1], [t2]], [Action("a", ("t2",)), Action("b", ("t1", "t2"))], 1.0)
    sol = h.solve(snap(4, t=10.25), ActionState("b", "a", 10.0))
    f = spec_increasing(10.25, 10.0, 11.0)
    np.testing.assert_allclose(sol.records["t1"].a, a_int * f)
    np.testing.assert_allclose(sol.records["t2"].a, np.ones(2))
    np.testing.assert_allclose(sol.achieved("t2"), [0.5, 0.5], atol=1e-6)
    assert sol.achieved("absent") is None
    # With another command (the one sent after velocity scaling, say), J times that command.
    other = np.array([0.1, -0.2, 0.3, -0.4])
    np.testing.assert_allclose(sol.achieved("t2", other), [0.3, -0.4], atol=1e-15)
    np.testing.assert_allclose(sol.achieved("t1", 0.5 * sol.ydot), 0.5 * sol.ydot[:2], atol=1e-15)


@given(seeds)
@settings(max_examples=examples(30))
def test_task_in_neither_action_contributes_nothing(seed):
    rng = np.random.default_rng(seed)
    n = 6
    t_hi = ConstTask("hi", rng.standard_normal((2, n)), rng.standard_normal(2))
    t_ghost = ConstTask("ghost", rng.standard_normal((3, n)), rng.standard_normal(3))
    t_lo = ConstTask("lo", rng.standard_normal((3, n)), rng.standard_normal(3))
    t_gone = ConstTask("gone", rng.standard_normal((2, n)), rng.standard_normal(2))  # left long ago
    actions = [Action("a", ("hi", "lo", "gone")), Action("b", ("hi", "lo"))]
    h_with = UnifiedHierarchy([[t_hi], [t_ghost], [t_gone, t_lo]], actions, 1.0)
    h_without = UnifiedHierarchy(
        [[t_hi], [t_lo]], [Action("a", ("hi", "lo")), Action("b", ("hi", "lo"))], 1.0
    )
    s = snap(n, t=7.0)
    state = ActionState("b", "a", 2.0)  # transition over: "gone" has factor 0 as well
    sol = h_with.solve(s, state)
    ref = h_without.solve(s, state)
    np.testing.assert_allclose(sol.ydot, ref.ydot, atol=1e-12)
    assert "ghost" not in sol.records and "gone" not in sol.records
    # ... while the ghost task would change the command if it were active (the test can fail).
    h_active = UnifiedHierarchy([[t_hi], [t_ghost], [t_lo]], [Action("b", ("hi", "ghost", "lo"))])
    assert np.linalg.norm(h_active.solve(s, ActionState("b")).ydot - ref.ydot) > 1e-3


def conflicting_pair(n=4):
    """Two equality tasks that cannot both be satisfied (shared directions, different references)."""
    rng = np.random.default_rng(42)
    Qb, _ = np.linalg.qr(rng.standard_normal((n, n)))
    J1 = Qb[:, :2].T  # 2 x n, orthonormal rows
    J2 = (Qb[:, 1:3] @ np.diag([1.0, 0.8])).T  # shares direction Qb[:, 1] with J1
    return ConstTask("task_a", J1, [0.4, -0.3]), ConstTask("task_b", J2, [-0.5, 0.6])


def test_command_is_continuous_through_a_smooth_switch():
    n = 4
    ta, tb = conflicting_pair(n)
    h = UnifiedHierarchy([[ta], [tb]], [Action("a", ("task_a",)), Action("b", ("task_b",))], T)
    before = ActionState("a", None, 0.0)
    after = ActionState("b", "a", T0)
    dt = 1e-3
    ts = np.arange(T0 - 0.1, T0 + T + 0.1 + dt / 2, dt)
    ydots = np.array([h.solve(snap(n, t), before if t < T0 else after).ydot for t in ts])
    # Endpoints: each action's own command; they are far apart (a jump would be visible).
    y_a = UnifiedHierarchy([[ta]], [Action("a", ("task_a",))]).solve(snap(n), ActionState("a")).ydot
    y_b = UnifiedHierarchy([[tb]], [Action("b", ("task_b",))]).solve(snap(n), ActionState("b")).ydot
    np.testing.assert_allclose(ydots[0], y_a, atol=1e-12)
    np.testing.assert_allclose(ydots[-1], y_b, atol=1e-12)
    total = np.linalg.norm(y_b - y_a)
    assert total > 0.5
    steps = np.linalg.norm(np.diff(ydots, axis=0), axis=1)
    # No jump: the largest step of the sweep is a small fraction of the total change, and at the
    # switch instant the command is still action a's.
    assert steps.max() < 0.005 * total  # ~0.0014 here; a jump would be ~1
    i0 = int(np.searchsorted(ts, T0 - 1e-12))
    np.testing.assert_allclose(ydots[i0], y_a, atol=1e-9)
    assert np.linalg.norm(ydots[i0 + 1] - ydots[i0 - 1]) < 1e-3 * total
    # And task a's achievement moves monotonically from done to abandoned-ish (smoothness).
    err_a = np.linalg.norm(ydots @ ta.J.T - ta.xdot, axis=1)
    assert err_a[0] < 1e-6 and err_a[-1] > 0.1


@pytest.mark.parametrize("consistent", [True, False])
def test_command_jumps_at_a_constraint_switch_only_by_what_the_constraint_asks(consistent):
    """Lower task ydot = r (J = I); a 2-row constraint J_c ydot = x_c enters at T0 in one step.
    The closest command to r that satisfies it is r + J_c^+ (x_c - J_c r): the jump is exactly
    J_c^+ (x_c - J_c r), and none if the old command already satisfied the constraint."""
    rng = np.random.default_rng(8)
    n = 5
    r = rng.uniform(-0.5, 0.5, n)
    J_c = np.diag([1.0, 0.7]) @ np.linalg.qr(rng.standard_normal((n, 2)))[0].T  # 2 x n, s.v. 1, 0.7
    x_c = J_c @ r if consistent else J_c @ r + np.array([0.2, -0.1])
    constraint = ConstTask("grasp_c", J_c, x_c, kind=TaskKind.CONSTRAINT)
    lower = ConstTask("lower", np.eye(n), r)
    h = UnifiedHierarchy(
        [[constraint], [lower]], [Action("free", ("lower",)), Action("held", ("grasp_c", "lower"))]
    )
    y_before = h.solve(snap(n, T0 - 1e-3), ActionState("free", None, 0.0)).ydot
    y_after = h.solve(snap(n, T0 + 1e-6), ActionState("held", "free", T0)).ydot
    np.testing.assert_allclose(y_before, r, atol=1e-6)
    np.testing.assert_allclose(J_c @ y_after, x_c, atol=1e-6)  # in force from the first step
    expected_jump = np.linalg.pinv(J_c) @ (x_c - J_c @ y_before)
    np.testing.assert_allclose(y_after - y_before, expected_jump, atol=1e-6)
    if not consistent:
        assert np.linalg.norm(expected_jump) > 0.1
    # Leaving: it holds through the transition, and is gone in one step when it ends.
    leaving = ActionState("free", "held", T0)
    y_held = h.solve(snap(n, T0 + h.transition_time_s - 1e-6), leaving).ydot
    np.testing.assert_allclose(J_c @ y_held, x_c, atol=1e-6)
    y_left = h.solve(snap(n, T0 + h.transition_time_s), leaving).ydot
    np.testing.assert_allclose(y_left, r, atol=1e-6)


# --------------------------------------------------------------------------- priorities


def random_cell_snapshot(rng, n=14):
    """Two arms' frames with random Jacobians (left columns 0-6, right 7-13) and poses."""
    frames = {}
    for arm, cols in (("left", slice(0, 7)), ("right", slice(7, 14))):
        J_tool = np.zeros((6, n))
        J_tool[:, cols] = rng.standard_normal((6, 7))
        X_tool = pose(random_rotation(rng), rng.uniform([0.2, -0.4, 0.1], [0.8, 0.4, 0.7]))
        frames[f"tool_{arm}"] = FrameState(X_tool, J_tool)
        J_obj = np.zeros((6, n))
        J_obj[:, cols] = rng.standard_normal((6, 7))
        frames[f"object_{arm}"] = FrameState(X_tool, J_obj)
    # The two object frames drift slightly apart (what the feedback of the grasp corrects).
    X_r = frames["object_right"].X_WF.copy()
    X_r[:3, :3] = rotation_exp(0.01 * unit(rng)) @ X_r[:3, :3]
    X_r[:3, 3] += 0.005 * unit(rng)
    frames["object_right"] = FrameState(X_r, frames["object_right"].J_WF)
    q = rng.uniform(np.tile(PANDA_Q_MIN, 2), np.tile(PANDA_Q_MAX, 2))
    # Put some joints in their buffers so that the inequality tasks are partly active.
    for j in rng.choice(14, 4, replace=False):
        q[j] = (
            (np.tile(PANDA_Q_MAX, 2)[j] - rng.uniform(0, 0.1))
            if rng.random() < 0.5
            else (np.tile(PANDA_Q_MIN, 2)[j] + rng.uniform(0, 0.1))
        )
    return Snapshot(0.0, n, q, frames=frames)


def cell_tasks(rng, n=14):
    jl = [
        JointLimitsTask(f"jl_{arm}", np.arange(7) + 7 * i, PANDA_Q_MIN, PANDA_Q_MAX, n, 0.1, 1.0, 0.5)
        for i, arm in enumerate(("left", "right"))
    ]
    ma = [MinAltitudeTask(f"ma_{arm}", f"tool_{arm}", 0.15, 0.6) for arm in ("left", "right")]
    tp = [
        FramePoseTask(f"tp_{arm}", f"tool_{arm}", pose(random_rotation(rng), rng.uniform(-1, 1, 3)))
        for arm in ("left", "right")
    ]
    op = FramePoseTask("op", "object_left", pose(random_rotation(rng), rng.uniform(-1, 1, 3)))
    stop = JointVelocityZeroTask("stop", n)
    return jl, ma, tp, op, stop


@settings(max_examples=examples(40))
@given(seeds)
def test_lower_tasks_never_change_what_a_rigid_constraint_on_top_achieves(seed):
    rng = np.random.default_rng(seed)
    s = random_cell_snapshot(rng)
    rigid = RigidGraspTask("rigid", "object_left", "object_right", 1.0)
    jl, ma, tp, op, stop = cell_tasks(rng)
    levels = [[rigid], jl, ma, tp, [op], [stop]]
    all_names = tuple(t.name for level in levels for t in level)
    h = UnifiedHierarchy(levels, [Action("all", all_names), Action("carry", all_names[:-1])])
    alone = UnifiedHierarchy([[rigid]], [Action("all", ("rigid",))]).solve(s, ActionState("all")).ydot
    J_c = rigid.evaluate(s).J
    for state in (ActionState("all"), ActionState("carry", "all", -0.4)):  # also mid-transition
        sol = h.solve(s, state)
        np.testing.assert_allclose(J_c @ sol.ydot, J_c @ alone, atol=1e-6)
        np.testing.assert_allclose(J_c @ sol.ydot, rigid.evaluate(s).xdot, atol=1e-6)
        # The lower tasks did change the command (otherwise the check above would be vacuous).
        assert np.linalg.norm(sol.ydot - alone) > 1e-3


@settings(max_examples=examples(40))
@given(seeds)
def test_stacked_tasks_on_one_level_equal_one_task_with_stacked_rows(seed):
    rng = np.random.default_rng(seed)
    n = 7
    top = ConstTask("top", rng.standard_normal((2, n)), rng.standard_normal(2))
    p = ConstTask(
        "p",
        rng.standard_normal((2, n)),
        rng.standard_normal(2),
        rng.uniform(0.0, 1.0, 2),
        kind=TaskKind.INEQUALITY,
    )
    r = ConstTask("r", rng.standard_normal((3, n)), rng.standard_normal(3), rng.uniform(0.0, 1.0, 3))
    bottom = ConstTask("bottom", rng.standard_normal((2, n)), rng.standard_normal(2))
    actions_split = [Action("a", ("top", "r", "bottom")), Action("b", ("top", "p", "r", "bottom"))]
    h_split = UnifiedHierarchy([[top], [p, r], [bottom]], actions_split, 1.0)
    t = 0.37
    f_p = spec_increasing(t, 0.0, 1.0)  # p is entering: its rows carry the transition factor
    pr = ConstTask(
        "pr", np.vstack([p.J, r.J]), np.concatenate([p.xdot, r.xdot]), np.concatenate([p.a * f_p, r.a])
    )
    h_one = UnifiedHierarchy([[top], [pr], [bottom]], [Action("b", ("top", "pr", "bottom"))])
    y_split = h_split.solve(snap(n, t), ActionState("b", "a", 0.0)).ydot
    y_one = h_one.solve(snap(n, t), ActionState("b")).ydot
    np.testing.assert_allclose(y_split, y_one, atol=1e-10)
    # Not the same as putting them on two levels (stacking is not a priority order).
    h_two = UnifiedHierarchy([[top], [p], [r], [bottom]], [Action("b", ("top", "p", "r", "bottom"))])
    p.a = p.a * f_p
    y_two = h_two.solve(snap(n, t), ActionState("b")).ydot
    assert np.linalg.norm(y_two - y_one) > 1e-6


# --------------------------------------------------------------------------- mission 2: table


def bimanual_params(**over):
    p = dict(
        q_min_rad=PANDA_Q_MIN,
        q_max_rad=PANDA_Q_MAX,
        joint_buffer_rad=0.1,
        joint_gain_1_s=1.0,
        joint_max_rate_rad_s=0.5,
        joint_aim_beyond_rad=0.05,
        h_min_m=0.15,
        h_buffer_m=0.05,
        h_gain_1_s=1.0,
        h_max_speed_m_s=0.2,
        h_aim_beyond_m=0.02,
        tool_gain_1_s=1.0,
        tool_max_linear_m_s=0.2,
        tool_max_angular_rad_s=0.5,
        object_gain_1_s=1.0,
        object_max_linear_m_s=0.2,
        object_max_angular_rad_s=0.5,
        rigid_grasp_gain_1_s=20.0,
        grasp_tolerance_m=0.002,
        grasp_tolerance_rad=0.01,
        goal_tolerance_m=0.002,
        goal_tolerance_rad=0.01,
        transition_time_s=1.0,
    )
    p.update(over)
    return BimanualParams(**p)


X_WO = pose(np.eye(3), np.array([0.5, 0.0, 0.59]))
GRASP = GraspGeometry(X_WO, 0.10, math.radians(30.0))
# Plausible initial tool poses: z axes pointing down, in front of each base.
X_WT0 = {
    "left": pose(rotation_exp(np.array([math.pi, 0.0, 0.0])) @ rot_z(0.3), np.array([0.31, 0.0, 0.49])),
    "right": pose(
        rot_z(math.pi) @ rotation_exp(np.array([math.pi, 0.0, 0.0])), np.array([0.75, -0.01, 0.49])
    ),
}
X_WO_GOAL = pose(np.eye(3), np.array([0.65, -0.35, 0.28]))

EXPECTED_TABLE = [
    # task, type, go_to, carry, end
    ("rigid_grasp", "E", None, 1, None),
    ("joint_limits_left", "I", 1, 2, None),
    ("joint_limits_right", "I", 1, 2, None),
    ("min_altitude_left", "I", 2, 3, 1),
    ("min_altitude_right", "I", 2, 3, 1),
    ("object_pose", "E", None, 4, None),  # above the tool tasks: they fade out in its null space
    ("tool_pose_left", "E", 3, None, None),
    ("tool_pose_right", "E", 3, None, None),
    ("stop", "E", None, None, 2),
]


@pytest.fixture(scope="module")
def mission2():
    return build_bimanual(bimanual_params(), GRASP, X_WT0, X_WO_GOAL)


def test_mission2_table_rows_types_and_priorities(mission2):
    h, _ = mission2
    assert tuple(h.actions) == ACTIONS == ("go_to", "carry", "end")
    rows = h.table()
    assert [r.task for r in rows] == [t.name for level in h.levels for t in level]  # unified order
    got = [(r.task, r.type, r.priorities["go_to"], r.priorities["carry"], r.priorities["end"]) for r in rows]
    assert got == EXPECTED_TABLE
    # rigid_grasp is a constraint (binary switch) but an equality in the table.
    assert h.tasks["rigid_grasp"].kind is TaskKind.CONSTRAINT
    # Every action's priorities are 1..k without gaps.
    for action in ACTIONS:
        ranks = sorted({r.priorities[action] for r in rows if r.priorities[action] is not None})
        assert ranks == list(range(1, len(ranks) + 1))
    # A subset of the actions.
    sub = h.table(["carry"])
    assert [(r.task, r.priorities) for r in sub] == [(t, {"carry": c}) for t, _, _, c, _ in EXPECTED_TABLE]


def parse_markdown(md):
    lines = md.strip().splitlines()
    cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    header, sep, body = cells[0], cells[1], cells[2:]
    assert all(set(c) <= {"-", ":"} and c for c in sep)
    assert header[:2] == ["task", "type"]
    actions = [c.strip("`") for c in header[2:]]
    rows = []
    for c in body:
        assert len(c) == len(header)
        rows.append((c[0].strip("`"), c[1], *[None if x == "" else int(x) for x in c[2:]]))
    return actions, rows


def test_mission2_table_markdown_parses_back(mission2):
    h, _ = mission2
    actions, rows = parse_markdown(h.table_markdown())
    assert actions == list(ACTIONS)
    assert rows == EXPECTED_TABLE
    actions, rows = parse_markdown(h.table_markdown(["end", "go_to"]))
    assert actions == ["end", "go_to"]
    assert rows == [(t, k, e, g) for t, k, g, _, e in EXPECTED_TABLE]


def test_table_ranks_skip_levels_without_a_task_of_the_action():
    t = {name: ConstTask(name, np.eye(1, 2), [0.0]) for name in ("a", "b", "c", "d")}
    h = UnifiedHierarchy(
        [[t["a"]], [t["b"], t["c"]], [t["d"]]],
        [Action("x", ("a", "d")), Action("y", ("c", "d")), Action("z", ())],
    )
    rows = {r.task: r.priorities for r in h.table()}
    assert rows == {
        "a": {"x": 1, "y": None, "z": None},
        "b": {"x": None, "y": None, "z": None},
        "c": {"x": None, "y": 1, "z": None},
        "d": {"x": 2, "y": 2, "z": None},
    }


# --------------------------------------------------------------------------- mission plans


def test_mission_plan_switches_only_from_their_source_and_at_most_one_per_step():
    calls = []

    def always(s, memory):
        calls.append(s.t)
        return True

    plan = MissionPlan(
        ("a", "b", "c"),
        [
            Switch("b", "c", always, "b to c"),
            Switch("a", "b", always, "a to b", capture=lambda s, m: {"grabbed": np.array([s.t])}),
            Switch("a", "c", always, "a to c (never: the first matching switch wins)"),
        ],
    )
    s0 = plan.initial_state()
    assert s0 == MissionState(ActionState("a", None, 0.0)) and s0.version == 0 and dict(s0.memory) == {}
    s1 = plan.step(s0, snap(2, t=1.5))
    # One switch only, although b -> c also holds at this instant.
    assert s1.action == ActionState("b", "a", 1.5, before=s0.action)
    assert s1.version == 1
    np.testing.assert_array_equal(s1.memory["grabbed"], [1.5])
    assert "grabbed" not in s0.memory  # the old state is not mutated
    s2 = plan.step(s1, snap(2, t=1.505))
    assert s2.action == ActionState("c", "b", 1.505, before=s1.action) and s2.version == 2
    np.testing.assert_array_equal(s2.memory["grabbed"], [1.5])  # memory is kept across switches
    s3 = plan.step(s2, snap(2, t=2.0))
    assert s3 is s2  # no switch leaves "c": nothing changes, not even the version
    assert plan.phase_index("b") == 1


def test_mission_plan_conditions_of_other_actions_are_not_evaluated():
    seen = []

    def watch(name):
        def cond(s, memory):
            seen.append(name)
            return False

        return cond

    plan = MissionPlan(("a", "b"), [Switch("b", "a", watch("from_b")), Switch("a", "b", watch("from_a"))])
    state = plan.step(plan.initial_state(), snap(1))
    assert seen == ["from_a"] and state.action.current == "a" and state.version == 0


def test_mission_plan_capture_sees_the_memory_and_updates_it():
    plan = MissionPlan(
        ("a", "b", "c"),
        [
            Switch(
                "a", "b", lambda s, m: True, capture=lambda s, m: {"k": np.array([1.0]), "x": np.array([0.0])}
            ),
            Switch("b", "c", lambda s, m: m["k"][0] == 1.0, capture=lambda s, m: {"k": m["k"] + 1}),
        ],
    )
    s = plan.step(plan.step(plan.initial_state(), snap(1, 0.1)), snap(1, 0.2))
    assert s.action.current == "c"
    np.testing.assert_array_equal(s.memory["k"], [2.0])
    np.testing.assert_array_equal(s.memory["x"], [0.0])


def test_mission_plan_rejects_unknown_actions():
    with pytest.raises(ValueError, match="ghost"):
        MissionPlan(("a", "b"), [Switch("a", "ghost", lambda s, m: True)])
    with pytest.raises(ValueError, match="ghost"):
        MissionPlan(("a", "b"), [Switch("ghost", "b", lambda s, m: True)])


def tool_snapshot(tool_poses, object_poses=None, t=0.0):
    n = 14
    frames = {f"tool_{arm}": FrameState(X, np.zeros((6, n))) for arm, X in tool_poses.items()}
    for arm, X in (object_poses or {}).items():
        frames[f"object_{arm}"] = FrameState(X, np.zeros((6, n)))
    # what the supervisor's stall watch adds to every snapshot (not stalled)
    return Snapshot(t, n, np.zeros(n), frames=frames, values={STALLED: np.array([0.0])})


def test_mission2_plan_grasp_switch_captures_the_offsets(mission2):
    _, plan = mission2
    goals = {arm: GRASP.tool_goal(arm, X_WT0[arm]) for arm in ("left", "right")}
    state = plan.initial_state()
    assert state.action.current == "go_to"
    # Far from the grasp poses: nothing.
    assert plan.step(state, tool_snapshot(X_WT0, t=1.0)) is state
    # One tool there, the other 5 mm off: nothing.
    off = {"left": goals["left"], "right": goals["right"].copy()}
    off["right"][:3, 3] += [0.005, 0.0, 0.0]
    assert plan.step(state, tool_snapshot(off, t=1.0)) is state
    # Both within tolerance (1 mm, 5 mrad): go_to -> carry, and the offsets are captured.
    near = {
        arm: pose(rotation_exp(np.array([0.0, 0.005, 0.0])) @ X[:3, :3], X[:3, 3] + [0.001, 0, 0])
        for arm, X in goals.items()
    }
    s_grasp = tool_snapshot(near, t=4.2)
    start = state
    state = plan.step(state, s_grasp)
    assert state.action == ActionState("carry", "go_to", 4.2, before=start.action) and state.version == 1
    for arm in ("left", "right"):
        X_TO = state.memory[f"X_TO_{arm}"]
        np.testing.assert_allclose(near[arm] @ X_TO, X_WO, atol=1e-12)
    # carry -> end only when the object (as carried by the left tool) is at its goal.
    assert plan.step(state, tool_snapshot(near, {"left": X_WO}, t=5.0)) is state
    done = plan.step(state, tool_snapshot(near, {"left": X_WO_GOAL}, t=9.0))
    assert done.action == ActionState("end", "carry", 9.0, before=state.action) and done.version == 2
    # From go_to, even with the object already at its goal, only one switch happens in a step.
    first = plan.step(plan.initial_state(), tool_snapshot(near, {"left": X_WO_GOAL}, t=1.0))
    assert first.action.current == "carry"


@pytest.mark.parametrize("which", ["position", "orientation"])
@pytest.mark.parametrize("arm", ["left", "right"])
def test_mission2_grasp_switch_sits_exactly_on_the_tolerances(mission2, which, arm):
    """go_to -> carry at 0.99 of a tolerance, not at 1.01 (2 mm and 0.01 rad here): the
    switch's tolerances are the parameters', not looser."""
    _, plan = mission2
    goals = {a: GRASP.tool_goal(a, X_WT0[a]) for a in ("left", "right")}
    tol = 0.002 if which == "position" else 0.01
    axis = np.array([0.6, -0.8, 0.0])  # a unit vector
    for factor, switches in ((0.99, True), (1.01, False)):
        tools = dict(goals)
        G = goals[arm]
        if which == "position":
            tools[arm] = pose(G[:3, :3], G[:3, 3] + factor * tol * axis)
        else:
            tools[arm] = pose(rotation_exp(factor * tol * axis) @ G[:3, :3], G[:3, 3])
        state = plan.initial_state()
        after = plan.step(state, tool_snapshot(tools, t=2.0))
        assert (after.action.current == "carry") is switches, (which, arm, factor)


# --------------------------------------------------------------------------- grasp geometry


def test_grasp_points_at_half_length_along_the_object_x_axis():
    np.testing.assert_allclose(GRASP.grasp_point_W("left"), [0.45, 0.0, 0.59], atol=1e-15)
    np.testing.assert_allclose(GRASP.grasp_point_W("right"), [0.55, 0.0, 0.59], atol=1e-15)
    # With a rotated object, along its own x axis, not the world's.
    R = rot_z(math.radians(40.0)) @ rot_y(0.2)
    g = GraspGeometry(pose(R, np.array([0.1, 0.2, 0.3])), 0.2, 0.0)
    np.testing.assert_allclose(g.grasp_point_W("left"), [0.1, 0.2, 0.3] - 0.1 * R[:, 0], atol=1e-15)
    np.testing.assert_allclose(g.grasp_point_W("right"), [0.1, 0.2, 0.3] + 0.1 * R[:, 0], atol=1e-15)
    assert np.linalg.norm(g.grasp_point_W("right") - g.grasp_point_W("left")) == pytest.approx(0.2)


@given(seeds, st.floats(min_value=-math.pi / 2, max_value=math.pi / 2))
def test_tool_goal_is_the_initial_orientation_rotated_about_the_tools_own_y(seed, tilt):
    rng = np.random.default_rng(seed)
    R0 = random_rotation(rng)
    X_WT0 = pose(R0, rng.uniform(-1, 1, 3))
    g = GraspGeometry(X_WO, 0.1, tilt)
    for arm in ("left", "right"):
        X_WG = g.tool_goal(arm, X_WT0)
        R = X_WG[:3, :3]
        np.testing.assert_allclose(R, R0 @ rot_y(tilt), atol=1e-12)  # body-fixed: R0 Ry
        np.testing.assert_allclose(R[:, 1], R0[:, 1], atol=1e-12)  # the tool's y axis is kept
        # In world terms, a rotation by tilt about the tool's y axis (not the world's).
        np.testing.assert_allclose(rotation_log(R @ R0.T), tilt * R0[:, 1], atol=1e-9)
        np.testing.assert_allclose(X_WG[:3, 3], g.grasp_point_W(arm), atol=1e-15)


@given(seeds)
def test_grasp_offsets_compose_to_the_object_pose(seed):
    rng = np.random.default_rng(seed)
    X_obj = pose(random_rotation(rng), rng.uniform(-1, 1, 3))
    tools = {arm: pose(random_rotation(rng), rng.uniform(-1, 1, 3)) for arm in ("left", "right")}
    offsets = grasp_offsets(X_obj, tools)
    assert set(offsets) == {"left", "right"}
    for arm, X_WT in tools.items():
        np.testing.assert_allclose(X_WT @ offsets[arm], X_obj, atol=1e-12)
        np.testing.assert_allclose(pose_error(X_WT @ offsets[arm], X_obj), np.zeros(6), atol=1e-9)


# --------------------------------------------------------------------------- command limits


@given(seeds, st.floats(min_value=0.01, max_value=100.0))
def test_scale_to_limits(seed, scale):
    rng = np.random.default_rng(seed)
    n = 14
    limits = rng.uniform(0.5, 3.0, n)
    ydot = scale * rng.standard_normal(n)
    out, factor = scale_to_limits(ydot, limits)
    assert np.all(np.abs(out) <= limits * (1 + 1e-12))
    assert 0.0 < factor <= 1.0
    np.testing.assert_allclose(out, factor * ydot, rtol=1e-12, atol=0.0)  # direction kept
    if np.all(np.abs(ydot) <= limits):
        assert factor == 1.0
        np.testing.assert_array_equal(out, ydot)
    else:
        # The largest ratio is exactly at its limit (the scale is not more than needed).
        assert np.max(np.abs(out) / limits) == pytest.approx(1.0, rel=1e-12)


def test_scale_to_limits_edge_cases():
    limits = np.array([1.0, 2.0])
    out, f = scale_to_limits(np.array([1.0, -2.0]), limits)  # exactly at the limits
    np.testing.assert_array_equal(out, [1.0, -2.0])
    assert f == 1.0
    out, f = scale_to_limits(np.array([4.0, -2.0]), limits)
    np.testing.assert_allclose(out, [1.0, -0.5])
    assert f == pytest.approx(0.25)
    out, f = scale_to_limits(np.zeros(0), np.zeros(0))
    assert out.size == 0 and f == 1.0
