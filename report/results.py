"""The runs the report reads: each results folder's summary, log and the scenario as loaded."""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

RESULT_FILES = ("summary.json", "log.npz")
"""A results folder holds at least these (``recording.html`` is optional)."""
PLOT_POINTS = 400
"""Samples per plotted line: a 5 ms log of 30 s has 6000; the figures (and the PDF, whose time grows with
every point of every SVG path) need far fewer: 400 over a 6.4 in wide panel."""


class LazyLog(Mapping):
    """A read-only mapping of one ``log.npz``: an array is read (and kept) when first asked for."""

    def __init__(self, path: Path):
        self._path = path
        self._npz = None
        self._arrays: dict[str, np.ndarray] = {}

    def _file(self):
        if self._npz is None:
            self._npz = np.load(self._path)
        return self._npz

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._arrays:
            self._arrays[key] = self._file()[key]
        return self._arrays[key]

    def __contains__(self, key) -> bool:
        return key in self._arrays or key in self._file().files

    def __iter__(self):
        return iter(self._file().files)

    def __len__(self) -> int:
        return len(self._file().files)


class ThinnedLog(Mapping):
    """Every ``len(t) / points``-th sample (first and last kept) of each time series of a log; other
    arrays as they are. Read-only, each array thinned once, when first asked for."""

    def __init__(self, log: Mapping[str, np.ndarray], points: int):
        self._log = log
        self._n = n = len(log["t"])
        self._k = np.unique(np.r_[np.arange(0, n, max(1, -(-n // points))), n - 1])
        self._arrays: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._arrays:
            v = self._log[key]
            self._arrays[key] = v[self._k] if v.ndim >= 1 and v.shape[0] == self._n else v
        return self._arrays[key]

    def __contains__(self, key) -> bool:
        return key in self._log

    def __iter__(self):
        return iter(self._log)

    def __len__(self) -> int:
        return len(self._log)


@dataclass
class Run:
    """One results folder: ``summary.json`` (scenario, run stats, switches, metrics) and ``log.npz``."""

    name: str
    path: Path
    summary: dict
    _log: LazyLog | None = field(default=None, repr=False)

    @property
    def metrics(self) -> dict:
        return self.summary["metrics"]

    @property
    def mission(self) -> str:
        return self.summary["scenario"]["mission"]

    @property
    def switches(self) -> list[dict]:
        return self.summary["switches"]

    @property
    def recording(self) -> Path | None:
        p = self.path / "recording.html"
        return p if p.is_file() else None

    @property
    def log(self) -> Mapping[str, np.ndarray]:
        """The arrays of ``log.npz`` by key, each read from the file when first asked for (the summary
        needs a run's activations only: reading all of 49 runs' logs cost seconds of a build)."""
        if self._log is None:
            self._log = LazyLog(self.path / "log.npz")
        return self._log

    @functools.cached_property
    def plot_log(self) -> Mapping[str, np.ndarray]:
        """The log thinned to at most ``PLOT_POINTS`` samples (first and last kept), for figures only:
        numbers quoted in the text come from the full ``log``. Each array thinned when asked for."""
        return ThinnedLog(self.log, PLOT_POINTS)

    def plot_mask(self, action: str) -> np.ndarray:
        names = [str(n) for n in self.log["phase_names"]]
        return self.plot_log["phase"] == names.index(action)

    @functools.cached_property
    def scenario(self):
        """The scenario as the run loaded it (rebuilt from ``summary.json`` through the schema)."""
        from pydrake.common.yaml import yaml_load_typed

        from diagrams.scenario import Scenario

        return yaml_load_typed(schema=Scenario, data=yaml.safe_dump(self.summary["scenario"]))

    @functools.cached_property
    def sim(self):
        """The run's diagram rebuilt from its scenario: the controller objects the tables come from."""
        import copy

        from diagrams.run import build

        scenario = copy.deepcopy(self.scenario)
        scenario.recording.meshcat_recording = False
        return build(scenario)

    def task_names(self, controller: str = "tpik") -> list[str]:
        """The tasks of one controller's hierarchy in priority order, from ``summary.json`` (no
        diagram rebuilt; the diagram's, for results written before the summary held the table)."""
        rows = self.summary.get("hierarchy", {}).get(controller)
        if rows is None:
            return list(self.sim.hierarchies[controller].tasks)
        return [r["task"] for r in rows]

    def phase_mask(self, action: str) -> np.ndarray:
        names = [str(n) for n in self.log["phase_names"]]
        return self.log["phase"] == names.index(action)


def load_runs(results_dir: str | Path) -> dict[str, Run]:
    """Every complete results folder under ``results_dir`` by name (missing folder: none)."""
    root = Path(results_dir)
    runs: dict[str, Run] = {}
    if not root.is_dir():
        return runs
    for d in sorted(root.iterdir()):
        if d.name.startswith(".") or not d.is_dir():
            continue  # a run being written (".name.tmp") or kept aside (".name.old")
        if not all((d / f).is_file() for f in RESULT_FILES):
            continue
        runs[d.name] = Run(d.name, d, json.loads((d / "summary.json").read_text()))
    return runs
