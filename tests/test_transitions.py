"""Action transitions for any sequence of switches: factors continuous, slope bounded by the bell's,
ramps starting from the factor at the switch, constraints binary and held while others fade."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.hierarchy import Action, ActionState, UnifiedHierarchy
from controllers.snapshot import Snapshot
from controllers.task import Task, TaskKind, TaskValue
from tests.profiles import examples

ACTIONS = ("a", "b", "c")
T = 1.5
SLOPE = math.pi / (2.0 * T)  # largest slope of a bell over T [1/s]


class Unit(Task):
    def __init__(self, name: str, kind: TaskKind):
        super().__init__(name, 1)
        self.kind = kind

    def evaluate(self, s: Snapshot) -> TaskValue:
        return TaskValue(np.eye(1, 2), np.zeros(1), np.ones(1))


def every_membership():
    """One task per kind and per subset of the actions (the empty one included)."""
    tasks, members = [], {a: [] for a in ACTIONS}
    for kind in TaskKind:
        for r in range(len(ACTIONS) + 1):
            for subset in itertools.combinations(ACTIONS, r):
                task = Unit(f"{kind.value}_{''.join(subset) or 'none'}", kind)
                tasks.append(task)
                for a in subset:
                    members[a].append(task.name)
    h = UnifiedHierarchy([[t] for t in tasks], [Action(a, tuple(members[a])) for a in ACTIONS], T)
    return h, tasks


H, TASKS = every_membership()

switches = st.lists(
    st.tuples(
        st.one_of(st.just(0.0), st.floats(1e-4, 0.2 * T), st.floats(0.0, 3.0 * T)),
        st.sampled_from(ACTIONS),
    ),
    min_size=1,
    max_size=8,
)


def states_of(first: str, sequence) -> list[ActionState]:
    states = [ActionState(first)]
    t = 0.0
    for gap, target in sequence:
        t += gap
        states.append(states[-1].switched_to(target, t))
    return states


def factor_at(states: list[ActionState], task: Task, t: float) -> float:
    """The factor at ``t`` under the state in force then (the last switch at or before ``t``)."""
    state = states[0]
    for s in states[1:]:
        if s.t_switch_s <= t:
            state = s
    return H.transition_factor(task, state, t)


@settings(max_examples=examples(150), deadline=None)
@given(first=st.sampled_from(ACTIONS), sequence=switches)
def test_factors_are_continuous_for_any_sequence_of_switches(first, sequence):
    states = states_of(first, sequence)
    t_last = states[-1].t_switch_s
    grid = np.union1d(np.linspace(0.0, t_last + 1.5 * T, 400), [s.t_switch_s for s in states[1:]])
    for task in TASKS:
        f = np.array([factor_at(states, task, t) for t in grid])
        assert np.all((f >= 0.0) & (f <= 1.0)), task.name
        last = states[-1]
        settled = 1.0 if task.name in H.action(last.current).tasks else 0.0
        assert H.transition_factor(task, last, t_last + T) == settled, task.name
        if task.kind.binary:
            assert set(np.unique(f)) <= {0.0, 1.0}, task.name
            continue
        # At every switch the new state starts where the old one was ...
        for old, new in itertools.pairwise(states):
            t0 = new.t_switch_s
            assert abs(H.transition_factor(task, new, t0) - H.transition_factor(task, old, t0)) <= 1e-12
        # ... and no step of the grid, across switches too, is steeper than one bell.
        assert np.all(np.abs(np.diff(f)) <= SLOPE * np.diff(grid) + 1e-12), task.name


@settings(max_examples=examples(100), deadline=None)
@given(first=st.sampled_from(ACTIONS), sequence=switches)
def test_a_constraint_is_on_in_its_actions_and_holds_through_the_transition_out(first, sequence):
    states = states_of(first, sequence)
    for task in (t for t in TASKS if t.kind.binary):
        for i, state in enumerate(states):
            t_next = states[i + 1].t_switch_s if i + 1 < len(states) else state.t_switch_s + 2 * T
            for t in np.linspace(state.t_switch_s, t_next, 7)[:-1]:
                f = H.transition_factor(task, state, t)
                if task.name in H.action(state.current).tasks:
                    assert f == 1.0
                elif i > 0 and t >= state.t_switch_s + T:
                    assert f == 0.0
                elif i > 0:
                    # leaving: the factor it had at the switch, held until the transition ends
                    assert f == factor_at(states[:i], task, state.t_switch_s)


def test_a_ramp_interrupted_halfway_continues_from_where_it_was():
    """The issue's case: a task ramping in, at factor 0.5, when the action switches again."""
    enter = next(t for t in TASKS if t.name == "equality_b")
    into_b = ActionState("a").switched_to("b", 10.0)
    t_half = 10.0 + T / 2
    assert abs(H.transition_factor(enter, into_b, t_half) - 0.5) < 1e-12
    out = into_b.switched_to("c", t_half)  # b -> c: the task leaves, from 0.5 down to 0
    assert abs(H.transition_factor(enter, out, t_half) - 0.5) < 1e-12
    assert abs(H.transition_factor(enter, out, t_half + 0.005) - 0.5) < SLOPE * 0.005
    assert abs(H.transition_factor(enter, out, t_half + T / 2) - 0.25) < 1e-12
    assert H.transition_factor(enter, out, t_half + T) == 0.0
    back = into_b.switched_to("b", t_half)  # b -> b: it keeps ramping in, from 0.5 up to 1
    assert abs(H.transition_factor(enter, back, t_half + T / 2) - 0.75) < 1e-12


def test_action_state_names_the_state_before_it():
    s0 = ActionState("a")
    s1 = s0.switched_to("b", 2.0)
    assert (s1.current, s1.previous, s1.t_switch_s, s1.before) == ("b", "a", 2.0, s0)
    try:
        ActionState("c", "a", 3.0, before=s1)
    except ValueError as e:
        assert "'a'" in str(e) and "'b'" in str(e)
    else:
        raise AssertionError("a previous action that is not the state before's current must be refused")
