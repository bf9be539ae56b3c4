"""The one timing harness every benchmark problem uses: warm-up, timed steps, medians and tails."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Timing:
    """Per-step wall times [us] of one measured loop: median, tail percentiles, mean, count, and
    the process CPU time per step [us] (on a shared machine, wall minus CPU is time spent waiting)."""

    median_us: float
    p95_us: float
    p99_us: float
    mean_us: float
    count: int
    cpu_mean_us: float | None = None

    @staticmethod
    def of(samples_ns, cpu_ns: int | None = None) -> Timing:
        us = np.asarray(samples_ns, dtype=float) / 1e3
        if us.size == 0:
            return Timing(float("nan"), float("nan"), float("nan"), float("nan"), 0)
        p50, p95, p99 = np.percentile(us, [50.0, 95.0, 99.0])
        cpu = None if cpu_ns is None else cpu_ns / 1e3 / us.size
        return Timing(float(p50), float(p95), float(p99), float(us.mean()), int(us.size), cpu)

    def as_dict(self) -> dict:
        return asdict(self)


class Samples(np.ndarray):
    """Wall ns per timed step, carrying the process CPU ns of all timed steps (``cpu_ns``)."""

    cpu_ns: int = 0


def time_steps(step: Callable[[int], None], warmup: int, steps: int) -> Samples:
    """Call ``step(i)`` for ``warmup`` untimed then ``steps`` timed indices; returns ns per step."""
    for i in range(warmup):
        step(i)
    out = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    cpu0 = time.process_time_ns()
    for k in range(steps):
        t0 = clock()
        step(warmup + k)
        out[k] = clock() - t0
    samples = out.view(Samples)
    samples.cpu_ns = time.process_time_ns() - cpu0
    return samples


def timing(samples: Samples) -> Timing:
    """The :class:`Timing` of :func:`time_steps`' samples, CPU time included."""
    return Timing.of(samples, samples.cpu_ns)


class SplitClock:
    """Accumulates the time of one part of a step (e.g. the solve alone), per step, in ns."""

    def __init__(self) -> None:
        self.samples: list[int] = []

    def __enter__(self) -> SplitClock:
        self._t0 = time.perf_counter_ns()
        return self

    def __exit__(self, *exc) -> None:
        self.samples.append(time.perf_counter_ns() - self._t0)

    def last(self, count: int) -> list[int]:
        """The last ``count`` samples (the timed steps after the warm-up)."""
        return self.samples[-count:] if count else []


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


VERSIONED = ("tpik-lab", "drake", "numpy", "pin", "pin-pink", "qpsolvers", "daqp", "quadprog", "numba")


def machine() -> dict:
    """The machine and the versions the numbers were measured with."""
    versions = {}
    for name in VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "cpu_model": cpu_model(),
        "cpu_cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=_jsonable) + "\n")
    tmp.replace(path)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def table(rows: list[list[str]], header: list[str]) -> str:
    """A plain-text table with right-aligned numeric columns."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        cells = [
            str(c).ljust(w) if i == 0 else str(c).rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ]
        lines.append("  ".join(cells))
    return "\n".join(lines)


def fmt(x: float, digits: int = 1) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"
