"""Actions and the unified hierarchy: priority levels, action transitions, solving, the lab table."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from controllers import icat
from controllers.snapshot import Snapshot
from controllers.task import Task


@dataclass(frozen=True)
class Action:
    """A named set of tasks of the unified hierarchy: those that are active together."""

    name: str
    tasks: tuple[str, ...]


@dataclass(frozen=True)
class ActionState:
    """The current action, the one before it (None at the start), when the switch happened [s],
    and ``before``, the state that held until the switch.

    A ramp starts from the factor its task had at the switch, which ``before`` determines; with
    ``before = None`` the previous action is taken as settled (factor 1 in it, 0 outside).
    """

    current: str
    previous: str | None = None
    t_switch_s: float = 0.0
    before: ActionState | None = None

    def __post_init__(self):
        if self.before is not None and self.before.current != self.previous:
            raise ValueError(
                f"action state: previous {self.previous!r} is not the current action "
                f"{self.before.current!r} of the state before the switch"
            )

    def switched_to(self, action: str, t_s: float) -> ActionState:
        """The state after switching from this one to ``action`` at ``t_s`` [s]."""
        return ActionState(action, self.current, float(t_s), self)


@dataclass(frozen=True)
class SolverParams:
    """iCAT numerical parameters (course defaults)."""

    lam: float = icat.DEFAULT_LAMBDA
    threshold: float = icat.DEFAULT_THRESHOLD
    eta: float = icat.DEFAULT_ETA


class TaskRecord(NamedTuple):
    """A task as it entered the solver: total activation ``a`` (internal x transition), ``J``, ``xdot``.

    A named tuple: one is built per task per control step, at a third of a frozen dataclass's cost.
    """

    a: np.ndarray
    J: np.ndarray
    xdot: np.ndarray


class _Evaluated(NamedTuple):
    """The tasks of one step as they entered the solver: each record by name (in priority
    order), where a mapped task's rows start (index among the non-empty levels, row; ``(-1, 0)``
    when it was not evaluated), and the rows as :func:`icat.solve_stacked` takes them (``a``,
    ``J``, ``xdot`` of every task with a non-zero activation, in order, and the first row of each
    level with any of them, and the end)."""

    records: dict[str, TaskRecord]
    where: tuple[int, int]
    a_rows: list[np.ndarray]
    J_rows: list[np.ndarray]
    x_rows: list[np.ndarray]
    starts: list[int]
    sizes: list[int]
    """How many tasks each non-empty level holds."""
    stack_where: tuple[int, int] = (-1, 0)
    """``where`` in the stack: tasks whose activations are all zero are left out of it (the
    kernel would drop their rows), so its levels and rows can differ from the records'."""

    def levels(self) -> list[list[TaskRecord]]:
        """The records grouped by non-empty level (what the numpy path takes)."""
        records = list(self.records.values())
        bounds = np.cumsum([0, *self.sizes])
        return [records[i:j] for i, j in zip(bounds[:-1], bounds[1:], strict=True)]


class Solution(NamedTuple):
    """The command ``ydot`` (n) and, for every task that was evaluated, what it asked (a named
    tuple, like :class:`TaskRecord`: one per solve)."""

    ydot: np.ndarray
    records: dict[str, TaskRecord]

    def achieved(self, task: str, ydot: np.ndarray | None = None) -> np.ndarray | None:
        """``J ydot`` of a task (with this solution's command unless another is given)."""
        r = self.records.get(task)
        if r is None:
            return None
        return r.J @ (self.ydot if ydot is None else ydot)


class Variant(NamedTuple):
    """One solve of :meth:`UnifiedHierarchy.solve_variants`: the task whose reference map ``K``
    it returns (None: no map), transition factors replacing some tasks' own (task name ->
    factor, as ``task_factor`` does), and internal activations replacing what some tasks
    evaluate (task name -> activation, before the factor: e.g. a task switched off by a value
    of the snapshot)."""

    map_task: str | None = None
    factors: Mapping[str, float] = MappingProxyType({})
    activations: Mapping[str, np.ndarray] = MappingProxyType({})


@dataclass(frozen=True)
class HierarchyRow:
    """One row of the lab's hierarchy table: task, type (E/I) and its priority in each action."""

    task: str
    type: str
    priorities: dict[str, int | None]


class UnifiedHierarchy:
    """Every task of every action in one priority order; an action is the subset that is active.

    ``levels``: priority levels, highest first; a level holds one task or several stacked.
    When the action switches from ``a`` to ``b`` at ``t0``, a task's transition factor is 1
    if in both, an increasing bell over ``[t0, t0 + T]`` if only in ``b``, a decreasing one
    if only in ``a``, 0 if in neither; constraint tasks switch in one step (1 in ``b``, else 0).
    """

    def __init__(
        self, levels: Sequence[Sequence[Task]], actions: Iterable[Action], transition_time_s: float = 1.0
    ):
        self.levels: tuple[tuple[Task, ...], ...] = tuple(tuple(level) for level in levels)
        self.tasks: dict[str, Task] = {}
        for level in self.levels:
            if not level:
                raise ValueError("a priority level must hold at least one task")
            for task in level:
                if task.name in self.tasks:
                    raise ValueError(f"task {task.name!r} appears twice in the hierarchy")
                self.tasks[task.name] = task
        self.actions: dict[str, Action] = {}
        for action in actions:
            if action.name in self.actions:
                raise ValueError(f"action {action.name!r} is defined twice")
            unknown = [t for t in action.tasks if t not in self.tasks]
            if unknown:
                raise ValueError(f"action {action.name!r} names tasks not in the hierarchy: {unknown}")
            self.actions[action.name] = action
        if transition_time_s <= 0.0:
            raise ValueError(f"transition_time_s must be > 0, got {transition_time_s}")
        self.transition_time_s = float(transition_time_s)
        self._members = {name: frozenset(a.tasks) for name, a in self.actions.items()}
        # Start factors per action state (id -> (state, task -> factor)): fixed at its switch.
        self._starts: dict[int, tuple[ActionState, dict[str, float]]] = {}
        # Per action once settled (no transition running): each level's tasks, all at factor 1.
        self._settled: dict[str, tuple[tuple[tuple[Task, float], ...], ...]] = {}
        # The same with some tasks' factors replaced: (action, replaced factors) -> plan.
        self._settled_with: dict[tuple, tuple[tuple[tuple[Task, float], ...], ...]] = {}

    def action(self, name: str) -> Action:
        try:
            return self.actions[name]
        except KeyError:
            raise KeyError(f"unknown action {name!r}; the hierarchy has {list(self.actions)}") from None

    def transition_factor(self, task: Task, state: ActionState, t: float) -> float:
        """The external activation of ``task`` at time ``t`` [s] under ``state``.

        Over ``[t0, t0 + T]`` after a switch a task ramps by a bell from ``f0``, the factor it
        had at the switch, to 1 if it is in the current action (``f0 + (1 - f0) inc``) or to 0
        if not (``f0 dec``): factors are continuous, with slope at most ``pi / (2 T)``, for any
        sequence of switches. A constraint (binary) is 1 from the switch into an action that
        holds it; leaving, it keeps its factor at the switch until the transition ends, then
        drops to 0 in one step: it holds while the tasks it constrains fade out.
        """
        in_current = task.name in self._members[state.current]
        if state.previous is None:
            return 1.0 if in_current else 0.0
        if task.kind.binary and in_current:
            return 1.0
        if t >= state.t_switch_s + self.transition_time_s:
            return 1.0 if in_current else 0.0
        f0 = self._start_factor(task, state)
        x = (t - state.t_switch_s) / self.transition_time_s
        if task.kind.binary or x <= 0.0:
            return f0
        bell = 0.5 * (1.0 - math.cos(math.pi * x))  # increasing bell over the transition
        return f0 + (1.0 - f0) * bell if in_current else f0 * (1.0 - bell)

    def _start_factor(self, task: Task, state: ActionState) -> float:
        """The factor ``task`` had at the switch into ``state`` (where its ramp starts)."""
        if state.before is None:
            return 1.0 if task.name in self._members[state.previous] else 0.0
        entry = self._starts.get(id(state))
        if entry is None or entry[0] is not state:
            if len(self._starts) > 64:
                self._starts.clear()
            entry = self._starts[id(state)] = (state, {})
        f0 = entry[1].get(task.name)
        if f0 is None:
            f0 = entry[1][task.name] = self.transition_factor(task, state.before, state.t_switch_s)
        return f0

    def factors(self, state: ActionState, t: float) -> tuple[tuple[tuple[Task, float], ...], ...]:
        """Per level, its tasks with a non-zero transition factor at ``t`` [s], with that factor."""
        if state.previous is None or t >= state.t_switch_s + self.transition_time_s:
            plan = self._settled.get(state.current)
            if plan is None:
                members = self._members[state.current]
                plan = tuple(tuple((t, 1.0) for t in level if t.name in members) for level in self.levels)
                self._settled[state.current] = plan
            return plan
        return tuple(
            tuple((task, f) for task in level if (f := self.transition_factor(task, state, t)) > 0.0)
            for level in self.levels
        )

    def _plan(
        self, state: ActionState, t: float, factors: Mapping[str, float] | None = None
    ) -> tuple[tuple[tuple[Task, float], ...], ...]:
        """:meth:`factors`, with ``factors`` (task name -> factor) replacing those tasks' own."""
        if not factors:
            return self.factors(state, t)
        settled = state.previous is None or t >= state.t_switch_s + self.transition_time_s
        if settled:  # the factors do not change until the next switch: one plan per action
            key = (state.current, tuple(factors.items()))
            plan = self._settled_with.get(key)
            if plan is not None:
                return plan

        def factor(task: Task) -> float:
            f = factors.get(task.name)
            return float(f) if f is not None else self.transition_factor(task, state, t)

        plan = tuple(tuple((task, f) for task in level if (f := factor(task)) > 0.0) for level in self.levels)
        if settled:
            if len(self._settled_with) > 64:
                self._settled_with.clear()
            self._settled_with[key] = plan
        return plan

    def _evaluated(
        self,
        s: Snapshot,
        state: ActionState,
        task: str | None = None,
        task_factor: float | None = None,
        plan: tuple[tuple[tuple[Task, float], ...], ...] | None = None,
        values: dict[str, tuple] | None = None,
        activations: Mapping[str, np.ndarray] | None = None,
    ) -> _Evaluated:
        """Every task with a non-zero factor evaluated (see :class:`_Evaluated`); ``task_factor``
        replaces ``task``'s transition factor, and ``where`` says where ``task``'s rows start.
        ``plan``, if given, replaces :meth:`factors`'s; ``values`` (task name -> its ``(a, J,
        xdot)`` on ``s``, conforming) is read and filled instead of evaluating a task twice;
        ``activations`` (task name -> internal activation) replaces those tasks' own."""
        if plan is None:
            override = None if task is None or task_factor is None else {task: task_factor}
            plan = self._plan(state, s.t, override)
        n = s.n
        records: dict[str, TaskRecord] = {}
        a_rows: list[np.ndarray] = []
        J_rows: list[np.ndarray] = []
        x_rows: list[np.ndarray] = []
        starts = [0]
        sizes: list[int] = []
        rows = 0
        where = (-1, 0)
        conforming, count_nonzero = icat.conforming, np.count_nonzero
        stack_where = (-1, 0)
        all_rows = 0
        for level in plan:
            if not level:
                continue
            level_row0, level_all_row0 = rows, all_rows
            for t, f in level:
                checked = False
                if values is None:
                    J, xdot, a = t.evaluate(s)
                else:  # kept checked: a factor keeps a float array one
                    v = values.get(t.name)
                    if v is None:
                        J, xdot, a = t.evaluate(s)
                        v = values[t.name] = conforming(a, J, xdot, n)
                    a, J, xdot = v
                    checked = True
                if activations is not None and t.name in activations:
                    a = activations[t.name]
                    checked = False
                if f != 1.0:
                    a = a * f
                if not checked:
                    a, J, xdot = conforming(a, J, xdot, n)
                records[t.name] = TaskRecord(a, J, xdot)
                m = J.shape[0]
                if t.name == task:
                    where = (len(sizes), all_rows - level_all_row0)
                all_rows += m
                if not count_nonzero(a):
                    # The kernel drops rows of zero activation and skips an empty level: a task that
                    # asks nothing at this step stays out of the stack (its map is then 0, as the
                    # kernel gives it; a NaN activation counts as active).
                    continue
                a_rows.append(a)
                J_rows.append(J)
                x_rows.append(xdot)
                if t.name == task:
                    stack_where = (len(starts) - 1, rows - level_row0)
                rows += m
            if rows > level_row0:
                starts.append(rows)
            sizes.append(len(level))
        return _Evaluated(records, where, a_rows, J_rows, x_rows, starts, sizes, stack_where)

    def solve(self, s: Snapshot, state: ActionState, params: SolverParams | None = None) -> Solution:
        """Evaluate the tasks with a non-zero transition factor and run iCAT over the levels."""
        return self._solved_plain(self._evaluated(s, state), s.n, params or SolverParams())

    def solve_with_map(
        self,
        s: Snapshot,
        state: ActionState,
        task: str,
        params: SolverParams | None = None,
        task_factor: float | None = None,
    ) -> tuple[Solution, np.ndarray]:
        """:meth:`solve`, and ``K = d ydot / d xdot_task`` (n x dim): the linear map from the
        reference of ``task`` to the command that the hierarchy applies at this step, with every
        level above it acting (the iCAT recursion is affine in each reference, and ``K`` is its
        exact linear part: ``G`` of the task's level, then ``I - G J`` of each level below).
        ``K`` is zero when the task is not evaluated (outside its actions). ``task_factor``, if
        given, replaces the task's transition factor (1: what the hierarchy would apply once
        the task has ramped in, not its ramp), in the solution as well."""
        params = params or SolverParams()
        if task not in self.tasks:
            raise KeyError(f"unknown task {task!r}; the hierarchy has {list(self.tasks)}")
        return self._solved(self._evaluated(s, state, task, task_factor), s.n, task, params)

    def solve_variants(
        self, s: Snapshot, state: ActionState, variants: Sequence[Variant], params: SolverParams | None = None
    ) -> list[tuple[Solution, np.ndarray | None]]:
        """Several solves of one snapshot, each task evaluated once for all of them: per
        :class:`Variant`, ``(solution, K)`` as :meth:`solve_with_map` gives them for its
        ``map_task`` (``K`` None and the plain :meth:`solve` without one) on a snapshot whose
        values make the variant's tasks return its ``activations``, with its ``factors``
        replacing those tasks' transition factors. The same numbers as those calls."""
        params = params or SolverParams()
        values: dict[str, tuple] = {}
        out = []
        for v in variants:
            if v.map_task is not None and v.map_task not in self.tasks:
                raise KeyError(f"unknown task {v.map_task!r}; the hierarchy has {list(self.tasks)}")
            unknown = [t for t in (*v.factors, *v.activations) if t not in self.tasks]
            if unknown:
                raise KeyError(f"variant names tasks not in the hierarchy: {unknown}")
            plan = self._plan(state, s.t, v.factors)
            e = self._evaluated(s, state, v.map_task, plan=plan, values=values, activations=v.activations)
            if v.map_task is None:
                out.append((self._solved_plain(e, s.n, params), None))
            else:
                out.append(self._solved(e, s.n, v.map_task, params))
        return out

    def _solved_plain(self, e: _Evaluated, n: int, params: SolverParams) -> Solution:
        if icat.COMPILED:
            rho = icat.solve_stacked(
                e.a_rows, e.J_rows, e.x_rows, e.starts, n, params.lam, params.threshold, params.eta
            )[0]
        else:
            rho = icat.solve_levels(e.levels(), n, params.lam, params.threshold, params.eta)
        return Solution(rho, e.records)

    def _solved(self, e: _Evaluated, n: int, task: str, params: SolverParams) -> tuple[Solution, np.ndarray]:
        if icat.COMPILED:
            return self._map_compiled(e, n, task, params)
        return self._map_numpy(e, n, task, params)

    def _solve_with_map_compiled(self, s, state, task, params, task_factor):
        return self._map_compiled(self._evaluated(s, state, task, task_factor), s.n, task, params)

    def _solve_with_map_numpy(self, s, state, task, params, task_factor):
        return self._map_numpy(self._evaluated(s, state, task, task_factor), s.n, task, params)

    def _map_compiled(self, e: _Evaluated, n: int, task: str, params: SolverParams):
        dim = self.tasks[task].dim
        stacked = (e.a_rows, e.J_rows, e.x_rows, e.starts, n, params.lam, params.threshold, params.eta)
        if e.stack_where[0] < 0:  # not evaluated, or asks nothing: K is 0 and the solve the plain one
            return Solution(icat.solve_stacked(*stacked)[0], e.records), np.zeros((n, dim))
        ydot, K = icat.solve_stacked(*stacked, e.stack_where[0], e.stack_where[1], dim)
        return Solution(ydot, e.records), K

    def _map_numpy(self, e: _Evaluated, n: int, task: str, params: SolverParams):
        dim = self.tasks[task].dim
        Q = icat.identity(n)
        rho = np.zeros(n)
        K = np.zeros((n, dim))
        found = False
        records, levels, where = e.records, e.levels(), e.where
        for i, parts in enumerate(levels):
            rows = slice(where[1], where[1] + dim) if i == where[0] else None
            if len(parts) == 1:
                a, J, xdot = parts[0]
            else:
                a, J, xdot = icat.stack_levels(parts)
            if not found and rows is None:
                Q, rho = icat.icat_level(a, J, Q, rho, xdot, params.lam, params.threshold, params.eta)
                continue
            Q, G = icat.icat_level_gain(a, J, Q, params.lam, params.threshold, params.eta)
            rho = rho + G @ (xdot - J @ rho)
            if found:
                K = K - G @ (J @ K)
            else:
                K = G[:, rows].copy()
                found = True
        _, G = icat.icat_level_gain(np.ones(n), icat.identity(n), Q, params.lam, params.threshold, params.eta)
        rho = icat.residual_damping(Q, rho, params.lam, params.threshold, params.eta)
        K = K - G @ K
        return Solution(rho, records), K

    def table(self, actions: Sequence[str] | None = None) -> list[HierarchyRow]:
        """The lab's hierarchy table, in unified order: a task's priority in an action is the
        rank, among the levels holding a task of that action, of the level that holds it."""
        names = list(self.actions) if actions is None else list(actions)
        ranks: dict[str, dict[str, int]] = {name: {} for name in names}
        for name in names:
            members = self._members[name]
            rank = 0
            for level in self.levels:
                in_action = [t.name for t in level if t.name in members]
                if in_action:
                    rank += 1
                    for t in in_action:
                        ranks[name][t] = rank
        return [
            HierarchyRow(t.name, t.kind.letter, {name: ranks[name].get(t.name) for name in names})
            for level in self.levels
            for t in level
        ]

    def table_markdown(self, actions: Sequence[str] | None = None) -> str:
        """The hierarchy table as a Markdown table (the README and the report print this)."""
        rows = self.table(actions)
        names = list(self.actions) if actions is None else list(actions)
        lines = ["| task | type | " + " | ".join(f"`{a}`" for a in names) + " |"]
        lines.append("|---|---|" + "---|" * len(names))
        for row in rows:
            cells = ["" if row.priorities[a] is None else str(row.priorities[a]) for a in names]
            lines.append(f"| `{row.task}` | {row.type} | " + " | ".join(cells) + " |")
        return "\n".join(lines)
