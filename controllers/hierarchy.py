"""Actions and the unified hierarchy: priority levels, action transitions, solving, the lab table."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from controllers import icat
from controllers.activation import decreasing_bell, increasing_bell
from controllers.snapshot import Snapshot
from controllers.task import Task


@dataclass(frozen=True)
class Action:
    """A named set of tasks of the unified hierarchy: those that are active together."""

    name: str
    tasks: tuple[str, ...]


@dataclass(frozen=True)
class ActionState:
    """The current action, the one before it (None at the start), and when the switch happened [s]."""

    current: str
    previous: str | None = None
    t_switch_s: float = 0.0


@dataclass(frozen=True)
class SolverParams:
    """iCAT numerical parameters (course defaults)."""

    lam: float = icat.DEFAULT_LAMBDA
    threshold: float = icat.DEFAULT_THRESHOLD
    eta: float = icat.DEFAULT_ETA


@dataclass(frozen=True)
class TaskRecord:
    """A task as it entered the solver: total activation ``a`` (internal x transition), ``J``, ``xdot``."""

    a: np.ndarray
    J: np.ndarray
    xdot: np.ndarray


@dataclass(frozen=True)
class Solution:
    """The command ``ydot`` (n) and, for every task that was evaluated, what it asked."""

    ydot: np.ndarray
    records: dict[str, TaskRecord]

    def achieved(self, task: str, ydot: np.ndarray | None = None) -> np.ndarray | None:
        """``J ydot`` of a task (with this solution's command unless another is given)."""
        r = self.records.get(task)
        if r is None:
            return None
        return r.J @ (self.ydot if ydot is None else ydot)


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

    def action(self, name: str) -> Action:
        try:
            return self.actions[name]
        except KeyError:
            raise KeyError(f"unknown action {name!r}; the hierarchy has {list(self.actions)}") from None

    def transition_factor(self, task: Task, state: ActionState, t: float) -> float:
        """The external activation of ``task`` at time ``t`` [s] under ``state``."""
        in_current = task.name in self._members[state.current]
        in_previous = state.previous is not None and task.name in self._members[state.previous]
        if task.kind.binary or state.previous is None:
            return 1.0 if in_current else 0.0
        if in_current and in_previous:
            return 1.0
        t1 = state.t_switch_s + self.transition_time_s
        if in_current:
            return float(increasing_bell(t, state.t_switch_s, t1, check=False))
        if in_previous:
            return float(decreasing_bell(t, state.t_switch_s, t1, check=False))
        return 0.0

    def solve(self, s: Snapshot, state: ActionState, params: SolverParams | None = None) -> Solution:
        """Evaluate the tasks with a non-zero transition factor and run iCAT over the levels."""
        params = params or SolverParams()
        n = s.n
        records: dict[str, TaskRecord] = {}
        levels: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
        for level in self.levels:
            parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
            for task in level:
                factor = self.transition_factor(task, state, s.t)
                if factor <= 0.0:
                    continue
                value = task.evaluate(s)
                a = value.a * factor
                records[task.name] = TaskRecord(a, value.J, value.xdot)
                parts.append((a, value.J, value.xdot))
            if parts:
                levels.append(parts)
        rho = icat.solve_levels(levels, n, params.lam, params.threshold, params.eta)
        return Solution(rho, records)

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
