"""The task: the unit of the library, with its kind, Jacobian, reference and internal activation."""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from controllers.snapshot import Snapshot


class TaskKind(enum.Enum):
    """Equality and inequality objectives; constraints are equalities that switch in one step."""

    EQUALITY = "equality"
    INEQUALITY = "inequality"
    CONSTRAINT = "constraint"

    @property
    def letter(self) -> str:
        """The lab table's type column: E (equality, constraint) or I (inequality)."""
        return "I" if self is TaskKind.INEQUALITY else "E"

    @property
    def binary(self) -> bool:
        """A constraint exists or does not: its action transition has no ramp."""
        return self is TaskKind.CONSTRAINT


class TaskValue(NamedTuple):
    """A task evaluated at one snapshot: ``J`` (m x n), reference ``xdot`` (m), activation ``a`` (m).

    A named tuple: every task builds one per control step, at a third of a frozen dataclass's cost.
    """

    J: np.ndarray
    xdot: np.ndarray
    a: np.ndarray


class Task(ABC):
    """A control objective of dimension ``dim`` over the command ``ydot``.

    Subclasses compute, from a :class:`Snapshot`, the Jacobian, the reference (a desired
    ``J ydot``, in the task's units, documented per task) and the internal activation (m
    entries in [0, 1]; ones for equality tasks). The solver sees only these three.
    """

    kind: TaskKind = TaskKind.EQUALITY

    def __init__(self, name: str, dim: int, row_labels: tuple[str, ...] | None = None):
        if not name or not name.replace("_", "").isalnum():
            raise ValueError(f"task name must be a non-empty identifier, got {name!r}")
        self.name = name
        self.dim = int(dim)
        self.row_labels = tuple(row_labels) if row_labels is not None else tuple(str(i) for i in range(dim))
        if len(self.row_labels) != self.dim:
            raise ValueError(f"task {name!r}: {len(self.row_labels)} row labels for dimension {dim}")

    @abstractmethod
    def evaluate(self, s: Snapshot) -> TaskValue:
        """Jacobian, reference and internal activation at snapshot ``s``."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, dim={self.dim})"


TWIST_LABELS = ("wx", "wy", "wz", "vx", "vy", "vz")
"""Row labels of a 6-D spatial task, ``[omega; v]``."""
