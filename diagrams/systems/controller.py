"""The TPIK controller system: a unified hierarchy evaluated on a snapshot, velocity-limited."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from controllers.hierarchy import ActionState, Solution, SolverParams, UnifiedHierarchy
from controllers.limits import scale_to_limits
from controllers.mission import MissionState
from controllers.snapshot import Snapshot

DEFAULT_SOLVER = SolverParams()


class NonFiniteCommandError(RuntimeError):
    """The hierarchy produced a NaN or infinite command: the cause is named, nothing is sent."""


@dataclass(frozen=True)
class ControllerOutput:
    """One step's result: the sent command, the scale applied for velocity limits, the solution."""

    def __deepcopy__(self, memo):
        # Never mutated once built: Drake's copies of abstract values can share it.
        return self

    ydot: np.ndarray
    scale: float
    solution: Solution


def monitor_layout(hierarchy: UnifiedHierarchy) -> list[tuple[str, int]]:
    """``(task, dim)`` in hierarchy order: the priority monitor's blocks."""
    return [(t.name, t.dim) for level in hierarchy.levels for t in level]


def compute_command(
    hierarchy: UnifiedHierarchy,
    s: Snapshot,
    action: ActionState,
    ydot_max: np.ndarray,
    params: SolverParams = DEFAULT_SOLVER,
) -> ControllerOutput:
    """Solve the hierarchy and scale the command into the velocity limits (direction kept)."""
    solution = hierarchy.solve(s, action, params)
    if not np.isfinite(solution.ydot).all():
        bad = [
            name
            for name, r in solution.records.items()
            if not (np.all(np.isfinite(r.J)) and np.all(np.isfinite(r.xdot)))
        ]
        cause = f"non-finite Jacobian or reference in tasks {bad}" if bad else "singular hierarchy"
        raise NonFiniteCommandError(f"at t = {s.t:.3f} s in action {action.current!r}: {cause}")
    ydot, scale = scale_to_limits(solution.ydot, ydot_max)
    return ControllerOutput(ydot, scale, solution)


class TpikController(LeafSystem):
    """Inputs ``snapshot`` (abstract) and ``mission_state`` (abstract, from the supervisor);
    outputs ``ydot`` (n, the velocity-limited command), ``velocity_scale`` (1),
    ``frame_twists``: ``V_WF = J_WF ydot`` [rad/s; m/s] of ``twist_frames`` (NaN while a frame
    is absent from the snapshot), and ``monitor``: for every task in hierarchy order, its total
    activation, reference and achieved ``J ydot`` (3 blocks of the task's dim; activation 0 and
    NaN reference and achieved where the task was not evaluated, i.e. outside its actions).
    """

    def __init__(
        self,
        hierarchy: UnifiedHierarchy,
        n: int,
        ydot_max: np.ndarray,
        params: SolverParams = DEFAULT_SOLVER,
        twist_frames: tuple[str, ...] = (),
    ):
        super().__init__()
        self.hierarchy = hierarchy
        self.twist_frames = tuple(twist_frames)
        self._n = int(n)
        self._ydot_max = np.asarray(ydot_max, dtype=float).reshape(self._n)
        if np.any(self._ydot_max <= 0.0):
            raise ValueError("every velocity limit must be > 0")
        self._params = params
        self.layout = monitor_layout(hierarchy)
        self._monitor_index: dict[tuple[str, ...], tuple] = {}
        self._last_inputs = None
        self._last = None
        self._snapshot = self.DeclareAbstractInputPort(
            "snapshot", AbstractValue.Make(Snapshot(0.0, 0, np.zeros(0)))
        )
        self._mission = self.DeclareAbstractInputPort("mission_state", AbstractValue.Make(MissionState(None)))
        self._result = self.DeclareAbstractOutputPort(
            "result",
            lambda: AbstractValue.Make(
                ControllerOutput(np.zeros(self._n), 1.0, Solution(np.zeros(self._n), {}))
            ),
            self.CalcResult,
        )
        self.DeclareVectorOutputPort("ydot", self._n, self.CalcCommand)
        self.DeclareVectorOutputPort("velocity_scale", 1, self.CalcScale)
        self.DeclareVectorOutputPort("monitor", 3 * sum(d for _, d in self.layout), self.CalcMonitor)
        self.DeclareVectorOutputPort("frame_twists", 6 * len(self.twist_frames), self.CalcFrameTwists)

    def CalcResult(self, context: Context, output) -> None:
        s = self._snapshot.Eval(context)
        mission = self._mission.Eval(context)
        # Drake re-evaluates after every state update (the supervisor's included) even when
        # nothing changed; the command is a pure function of these inputs, so reuse it.
        if (
            self._last_inputs is None
            or self._last_inputs[0] is not s
            or self._last_inputs[1] != mission.version
        ):
            self._last = compute_command(self.hierarchy, s, mission.action, self._ydot_max, self._params)
            self._last_inputs = (s, mission.version)
        output.set_value(self._last)

    def CalcCommand(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._result.Eval(context).ydot)

    def CalcScale(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._result.Eval(context).scale)

    def CalcMonitor(self, context: Context, output: BasicVector) -> None:
        result = self._result.Eval(context)
        records = result.solution.records
        # The records hold the evaluated tasks in hierarchy order (a subset of the layout's):
        # their names say which blocks are present.
        names = tuple(records)
        scatter = self._monitor_index.get(names)
        if scatter is None:
            present = tuple(name in records for name, _ in self.layout)
            ordered = tuple(name for (name, _), here in zip(self.layout, present, strict=True) if here)
            # (None: the records are the present tasks in layout order, as the hierarchy builds them)
            scatter = (None if ordered == names else ordered, *self._monitor_scatter(present))
            self._monitor_index[names] = scatter
        ordered, template, a_idx, x_idx, achieved_idx = scatter
        out = template.copy()
        if a_idx.size:
            # Every evaluated task in one stack: one product J ydot for all of them.
            stacked = records.values() if ordered is None else [records[name] for name in ordered]
            out[a_idx] = np.concatenate([r.a for r in stacked])
            out[x_idx] = np.concatenate([r.xdot for r in stacked])
            out[achieved_idx] = np.concatenate([r.J for r in stacked]) @ result.ydot
        output.SetFromVector(out)

    def _monitor_scatter(self, present: tuple[bool, ...]):
        """Where each block of the monitor goes, for one set of evaluated tasks: the activation
        entries of absent tasks (0), and the activation, reference and achieved entries of the
        present ones, in layout order."""
        zeros, a_idx, x_idx, achieved_idx = [], [], [], []
        i = 0
        for (_, dim), here in zip(self.layout, present, strict=True):
            rows = list(range(i, i + dim))
            if here:
                a_idx += rows
                x_idx += [r + dim for r in rows]
                achieved_idx += [r + 2 * dim for r in rows]
            else:
                zeros += rows
            i += 3 * dim
        template = np.full(3 * sum(d for _, d in self.layout), np.nan)
        template[np.array(zeros, dtype=np.int64)] = 0.0
        template.setflags(write=False)
        return (template, *(np.array(ix, dtype=np.int64) for ix in (a_idx, x_idx, achieved_idx)))

    def CalcFrameTwists(self, context: Context, output: BasicVector) -> None:
        s = self._snapshot.Eval(context)
        ydot = self._result.Eval(context).ydot
        out = np.full(output.size(), np.nan)
        for i, name in enumerate(self.twist_frames):
            f = s.frames.get(name)
            if f is not None:
                out[6 * i : 6 * i + 6] = f.J_WF @ ydot
        output.SetFromVector(out)
