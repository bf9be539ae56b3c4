"""A mission plan: which action follows which, on what condition of the snapshot, and the
memory a switch captures (for example the grasp transforms at the grasp instant)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from controllers.hierarchy import ActionState
from controllers.snapshot import Snapshot

STALLED = "stalled"
"""Snapshot value (0/1) a supervisor's stall watch adds: the object stopped short of its goal
(its estimate moved less than the watch's distance over its time at full speed)."""


@dataclass(frozen=True)
class Switch:
    """Go from action ``source`` to ``target`` when ``condition(snapshot, memory)`` holds.

    ``capture(snapshot, memory)``, if given, returns entries added to the mission memory at
    the switch instant (values are numpy arrays, read later by the world and the tasks).
    """

    source: str
    target: str
    condition: Callable[[Snapshot, Mapping[str, np.ndarray]], bool]
    description: str = ""
    capture: Callable[[Snapshot, Mapping[str, np.ndarray]], dict[str, np.ndarray]] | None = None


@dataclass(frozen=True)
class MissionState:
    """What the supervisor holds: the action state and the memory captured at switches."""

    def __deepcopy__(self, memo):
        # Never mutated once built: Drake's copies of abstract values can share it.
        return self

    action: ActionState
    memory: Mapping[str, np.ndarray] = field(default_factory=dict)
    version: int = 0
    """Incremented at every switch: equal versions mean equal states (cheap cache keys)."""


@dataclass(frozen=True)
class MissionPlan:
    """The actions in the order a mission visits them and the switches between them."""

    actions: Sequence[str]
    switches: Sequence[Switch]

    def __post_init__(self):
        known = set(self.actions)
        for sw in self.switches:
            for name in (sw.source, sw.target):
                if name not in known:
                    raise ValueError(f"switch {sw.source!r} -> {sw.target!r} names unknown action {name!r}")

    def initial_state(self) -> MissionState:
        return MissionState(ActionState(self.actions[0], None, 0.0))

    def step(self, state: MissionState, s: Snapshot) -> MissionState:
        """The state after one supervisor tick at ``s.t``: at most one switch per tick."""
        current = state.action.current
        for sw in self.switches:
            if sw.source == current and sw.condition(s, state.memory):
                memory = dict(state.memory)
                if sw.capture is not None:
                    memory.update(sw.capture(s, state.memory))
                return MissionState(state.action.switched_to(sw.target, s.t), memory, state.version + 1)
        return state

    def phase_index(self, action: str) -> int:
        return list(self.actions).index(action)
