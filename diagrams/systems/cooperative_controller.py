"""A TPIK controller that solves alone, then commands with the broker's twist (affine), each step."""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context

from controllers.cooperation import AgentMessage
from controllers.hierarchy import ActionState, Solution, SolverParams, TaskRecord, UnifiedHierarchy, Variant
from controllers.limits import scale_to_limits
from controllers.mission import MissionState
from controllers.missions.cooperative import COOP_ACTIVE, COOP_TASK, COOP_TWIST, OBJECT_TASK
from controllers.snapshot import Snapshot
from diagrams.systems.broker import Reception
from diagrams.systems.controller import (
    DEFAULT_SOLVER,
    ControllerOutput,
    NonFiniteCommandError,
    TpikController,
)

_ZERO6 = np.zeros(6)
_OFF6 = np.zeros(6)
_OFF6.setflags(write=False)
_ON = np.ones(1)
# The solves of step (1), on a snapshot with the cooperative twist active at zero: alone (the
# twist switched off; the object task at full activation, with its map), cooperative (the map
# of the twist) and, while the object task ramps, alone with its ramp.
_ALONE_MAP = Variant(OBJECT_TASK, {OBJECT_TASK: 1.0}, {COOP_TASK: _OFF6})
_READY_MAP = Variant(COOP_TASK)
_SETTLED = (_ALONE_MAP, _READY_MAP)
_RAMPING = (_ALONE_MAP, _READY_MAP, Variant(None, {}, {COOP_TASK: _OFF6}))

COOPERATION_SIGNALS = (
    ("V_WO_noncoop", 6),
    ("V_WO_desired", 6),
    ("V_WO_sent", 6),
    ("mu", 1),
    ("broker_age_s", 1),
    ("timed_out", 1),
    ("pair_scale", 1),
    ("speed", 1),
    ("committed", 1),
    ("correction_scale", 1),
)
"""Blocks of the ``cooperation`` output, in order: the non-cooperative, desired and sent
(acted-on) object twists [rad/s; m/s], the reply's weight, the reply's age [s], 0/1 beyond the
timeout, the pair scale, the link's speed factor, 0/1 the reply is the one committed for this step, the scale
the joint-rate limits left the correction (NaN without a reply)."""


def sent_twist(reception: Reception) -> np.ndarray:
    """The reference an agent acts on [rad/s; m/s]: the reply's pair part times the link's speed
    factor, its offsets' compensation, and its correction on the step it was committed for (a
    correction held beyond the plan would be applied several times)."""
    reply = reception.reply
    if reply is None:
        return _ZERO6
    if reply.V_WO_pair is None:  # a reply without parts: all of it at the speed factor
        return reception.speed * reply.V_WO_coop
    fixed = reply.V_WO_coop - reply.V_WO_pair - reply.V_WO_correction
    twist = reception.speed * reply.V_WO_pair + fixed
    return twist + reply.V_WO_correction if reception.committed else twist


class FirstSolve(NamedTuple):
    """The non-cooperative solve of one step and what the agent tells the broker (None when the
    agent's action holds no cooperative twist), with the snapshot and mission version it was
    computed from, and its cooperative solve's offset (the solution at a zero twist) and map
    ``T = d ydot / d V_WO_coop`` (n x 6), from which the second step builds its command. A named
    tuple, as :class:`AgentMessage`."""

    def __deepcopy__(self, memo):
        return self

    message: AgentMessage | None
    V_WO_desired: np.ndarray
    snapshot: Snapshot | None = None
    version: int | None = None
    offset: Solution | None = None
    T: np.ndarray | None = None


class CooperativeTpikController(TpikController):
    """:class:`TpikController` plus input ``reception`` (abstract :class:`Reception`, from the
    broker) and outputs ``message`` (abstract :class:`AgentMessage` or None) and ``cooperation``
    (see :data:`COOPERATION_SIGNALS`).

    In an action with the cooperative twist, each step: (1) solve with the twist inactive and
    send the broker ``x = J_WO ydot``, ``H = J_WO K`` (``K``: the map from the object-pose
    reference to ``ydot``, safety above it), the desired twist, the object estimate, and the
    joint-rate and object-twist maps and offsets of the cooperative solve (so the broker can
    scale the pair, and send references whose achieved twists agree when iCAT damps one);
    (2) the command with the broker's twist on top: the cooperative solve is affine in that
    twist, so it is the offset plus ``T`` times the twist from step (1), not a third solve
    (:meth:`cooperative_command`). ``message`` reads only ``snapshot`` and
    ``mission_state`` (its declared prerequisites), so the loop through the broker is not
    algebraic. The twist it acts on is the reply's pair part times the link's speed factor (the
    committed plan: 0 until replies flow, down to 0 when the link goes silent, back up when it
    returns), its offsets' compensation, and its correction on the step it arrives (:func:`sent_twist`).
    """

    def __init__(
        self,
        hierarchy: UnifiedHierarchy,
        n: int,
        ydot_max: np.ndarray,
        params: SolverParams = DEFAULT_SOLVER,
        twist_frames: tuple[str, ...] = (),
    ):
        super().__init__(hierarchy, n, ydot_max, params, twist_frames)
        self._ydot_max_col = self._ydot_max[:, None]
        self._reception = self.DeclareAbstractInputPort(
            "reception", AbstractValue.Make(Reception(None, 0.0, False))
        )
        self._first: FirstSolve | None = None
        own_inputs = {self._snapshot.ticket(), self._mission.ticket()}
        self._first_port = self.DeclareAbstractOutputPort(
            "first_solve",
            lambda: AbstractValue.Make(FirstSolve(None, _ZERO6)),
            self.CalcFirstSolve,
            prerequisites_of_calc=own_inputs,
        )
        self.DeclareAbstractOutputPort(
            "message",
            lambda: AbstractValue.Make(None),
            self.CalcMessage,
            prerequisites_of_calc=own_inputs | {self._reception.ticket()},
        )
        self.DeclareVectorOutputPort(
            "cooperation", sum(d for _, d in COOPERATION_SIGNALS), self.CalcCooperation
        )

    def cooperating(self, action: ActionState) -> bool:
        return COOP_TASK in self.hierarchy.action(action.current).tasks

    def first_solve(self, s: Snapshot, action: ActionState, version: int | None = None) -> FirstSolve:
        """Step (1): the non-cooperative solve and the message to the broker (``version``: the
        mission state's, kept with the result)."""
        if not self.cooperating(action):
            return FirstSolve(None, _ZERO6, s, version)
        h = self.hierarchy
        # One snapshot with the cooperative twist at zero and active: the first solve switches
        # the twist task off by its activation, so every task is evaluated once for both.
        ready = replace(s, values={**s.values, COOP_TWIST: _ZERO6, COOP_ACTIVE: _ON})
        # H says what the arm can do with its safety tasks above: the object task counts at
        # full activation (its ramp is in the desired twist, not in what the arm can do).
        ramping = h.transition_factor(h.tasks[OBJECT_TASK], action, s.t) != 1.0
        solved = h.solve_variants(ready, action, _RAMPING if ramping else _SETTLED, self._params)
        (solution, K), (offset, T) = solved[0], solved[1]
        if ramping:
            solution = solved[2][0]
        ydot, _ = scale_to_limits(solution.ydot, self._ydot_max)
        obj = s.frame("object")
        J_WO = obj.J_WF
        record = solution.records.get(OBJECT_TASK)
        desired = record.a * record.xdot if record is not None else _ZERO6
        # The cooperative solve is affine in the broker's twist: its map and offset, known before it.
        message = AgentMessage(
            s.t,
            J_WO @ ydot,
            J_WO @ K,
            desired,
            obj.X_WF,
            T / self._ydot_max_col,
            offset.ydot / self._ydot_max,
            J_WO @ T,
            J_WO @ offset.ydot,
        )
        return FirstSolve(message, desired, s, version, offset, T)

    def cooperative_command(
        self, first: FirstSolve, twist: np.ndarray, action: ActionState
    ) -> ControllerOutput:
        """Step (2): the command of the cooperative solve with the broker's ``twist`` [rad/s; m/s],
        ``ydot = offset + T twist`` (exact: iCAT is affine in each reference; equal to a solve with
        the twist up to rounding), scaled into the velocity limits. Its records are the offset's,
        the cooperative task asking ``twist``. A non-finite command raises
        :class:`NonFiniteCommandError` naming the cause, as :func:`compute_command` does."""
        offset = first.offset
        twist = np.asarray(twist, dtype=float)
        ydot = offset.ydot + first.T @ twist
        records = offset.records
        coop = records.get(COOP_TASK)
        if coop is not None:
            records = {**records, COOP_TASK: TaskRecord(coop.a, coop.J, twist)}
        if not np.isfinite(ydot).all():
            bad = [
                name
                for name, r in records.items()
                if not (np.all(np.isfinite(r.J)) and np.all(np.isfinite(r.xdot)))
            ]
            cause = f"non-finite Jacobian or reference in tasks {bad}" if bad else "singular hierarchy"
            raise NonFiniteCommandError(
                f"at t = {first.snapshot.t:.3f} s in action {action.current!r}: {cause}"
            )
        limited, scale = scale_to_limits(ydot, self._ydot_max)
        return ControllerOutput(limited, scale, Solution(ydot, records))

    def _first_of(self, s: Snapshot, mission: MissionState) -> FirstSolve:
        """Step (1) for this snapshot and mission version: the cached one if it is theirs."""
        first = self._first
        if first is None or first.snapshot is not s or first.version != mission.version:
            first = self._first = self.first_solve(s, mission.action, mission.version)
        return first

    def CalcMessage(self, context: Context, output) -> None:
        """The first solve's message, with the acknowledgement of the reply held (the broker's
        receptions depend on its state only: no algebraic loop)."""
        message = self._first_port.Eval(context).message
        if message is not None:
            delivery = self._reception.Eval(context).delivery
            if delivery is not None:
                message = message._replace(held_k=delivery.k)
        output.set_value(message)

    def CalcFirstSolve(self, context: Context, output) -> None:
        output.set_value(self._first_of(self._snapshot.Eval(context), self._mission.Eval(context)))

    def CalcResult(self, context: Context, output) -> None:
        s = self._snapshot.Eval(context)
        mission = self._mission.Eval(context)
        action = mission.action
        if not self.cooperating(action):
            super().CalcResult(context, output)
            return
        reception = self._reception.Eval(context)
        key = (s, mission.version, reception)
        if not _same(self._last_inputs, key):
            self._last = self.cooperative_command(self._first_of(s, mission), sent_twist(reception), action)
            self._last_inputs = key
        output.set_value(self._last)

    def CalcCooperation(self, context: Context, output: BasicVector) -> None:
        first: FirstSolve = self._first_port.Eval(context)
        out = np.full(output.size(), np.nan)
        if first.message is not None:
            reception: Reception = self._reception.Eval(context)
            reply = reception.reply
            out[0:6] = first.message.V_WO_noncoop
            out[6:12] = first.V_WO_desired
            out[12:18] = sent_twist(reception)
            out[18] = reply.mu if reply is not None else np.nan
            out[19] = reception.age_s
            out[20] = float(reception.timed_out)
            out[21] = reply.scale if reply is not None else np.nan
            out[22] = reception.speed
            out[23] = float(reception.committed)
            out[24] = reply.correction_scale if reply is not None else np.nan
        output.SetFromVector(out)


def _same(last, key) -> bool:
    """The cached inputs are these very objects (identity: snapshots are rebuilt when they change)."""
    return (
        last is not None
        and len(last) == len(key)
        and all(a is b or (type(a) is int and a == b) for a, b in zip(last, key, strict=True))
    )
