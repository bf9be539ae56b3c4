"""What ``tpik-lab run`` shows in the terminal: a progress bar per run, then at most three lines per run.

A run's bar shows its simulated time against its duration, the real-time factor and the current
action. Bars go to stderr when it is a terminal (``TPIK_LAB_PROGRESS=1`` forces them, ``0`` turns
them off). Runs on worker processes send their progress to the parent through a queue
(:class:`ProgressSender`); the parent's :class:`Board` draws every bar, so bars and lines never
interleave. When a run ends its bar goes and its lines are printed: the run line (status,
distance to the goal, simulated time, real-time factor, the scenario's expectation), for
mission 1 a line of its landing, and where the results are.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from dataclasses import dataclass, field

PROGRESS_ENV = "TPIK_LAB_PROGRESS"
"""``1``: progress bars even when stderr is not a terminal; ``0``: never."""

TICK_PERIOD_S = 0.2
"""A run sends its progress at most this often [s, wall]."""


def quiet_drake() -> None:
    """Drake's INFO lines (``Meshcat listening for connections at ...``) off: only ``--meshcat``
    serves Meshcat to a user, and that run prints its own URL. After pydrake's import, which sets
    the level of its logger from Drake's own."""
    import pydrake.common  # noqa: F401

    logging.getLogger("drake").setLevel(logging.WARNING)


def bars_enabled(stream=None) -> bool:
    """Whether to draw progress bars on ``stream`` (default stderr)."""
    forced = os.environ.get(PROGRESS_ENV, "")
    if forced in ("0", "1"):
        return forced == "1"
    stream = stream or sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)())


@dataclass
class RunLines:
    """What a finished run prints: its exit code, its lines for stdout and for stderr."""

    code: int
    out: list[str] = field(default_factory=list)
    err: list[str] = field(default_factory=list)


def _factor(x: float) -> str:
    return f"{x:.1f}" if x >= 1.0 else f"{x:.2f}"


def _distance(x_m: float) -> str:
    return f"{1e3 * x_m:.1f} mm" if abs(x_m) < 1.0 else f"{x_m:.2f} m"


GOAL_WORDS = {"uvms": "tool {d} from the nodule", "bimanual": "object {d} from its goal"}
"""How each mission says how far its run ended from the goal (the others as ``bimanual``)."""


def run_line(
    name: str,
    mission: str,
    goal: dict | None,
    sim_time_s: float,
    rtf: float,
    expect: dict,
    words: dict[str, str] | None = None,
) -> str:
    """``ex1  reached  tool 4.2 mm from the nodule  44.8 s simulated, 11.7x real time`` and the
    expectation (``expected: not reached, the workspace task is off (Q6)``) when the scenario has one."""
    from diagrams.expect import expectation_text

    if goal is None:
        status, where = "ended", ""
    else:
        status = "reached" if goal["reached"] else "not reached"
        phrases = {**GOAL_WORDS, **(words or {})}
        where = phrases.get(mission, GOAL_WORDS["bimanual"]).format(d=_distance(goal["final_distance_m"]))
    parts = [
        f"{name:<22}",
        f"{status:<11}",
        f"{where:<30}",
        f"{sim_time_s:5.1f} s simulated, {_factor(rtf)}x real time",
    ]
    text = expectation_text(expect)
    if text:
        parts.append(f"| {text}")
    return "  ".join(parts)


def uvms_line(metrics: dict) -> str:
    """Mission 1's landing in one line: switch times, landed misalignment, base-nodule distance at
    touchdown, the vehicle's motion while manipulating, whether the nodule is within reach."""

    def num(x, fmt: str, unit: str = "") -> str:
        return "-" if x is None else f"{x:{fmt}}{unit}"

    switches = " ".join(f"{a}@{t:.1f}s" for a, t in metrics.get("switch_times_s", {}).items()) or "no switch"
    landing = metrics.get("landing") or {}
    manip = metrics.get("manipulation") or {}
    parts = [
        f"{'':<23}",
        switches,
        f"| misalignment {num(landing.get('landed_misalignment_deg'), '+.2f', ' deg')} landed",
        f"| base-nodule {num(landing.get('workspace_distance_at_touchdown_m'), '.2f', ' m')}",
    ]
    if manip:
        parts.append(
            f"| vehicle moved {manip['vehicle_position_change_m'] * 1e3:.3f} mm manipulating"
            f" | nodule {'in reach' if manip['nodule_reachable'] else 'out of reach'}"
        )
    return " ".join(parts)


def _bar_columns() -> int | None:
    """A bar's width on a terminal: its width less one (a full-width line wraps in some terminals),
    at most 150; elsewhere (bars forced on a pipe) no limit, so nothing is cut off."""
    import shutil

    if not sys.stderr.isatty():
        return None
    return max(40, min(150, shutil.get_terminal_size((120, 24)).columns - 1))


class Board:
    """The progress bars of the runs in flight and the lines of the finished ones (parent process).

    Every method takes the board's lock: with worker processes, a thread feeds it their progress
    while the main thread prints the runs that end."""

    def __init__(self, enabled: bool | None = None):
        self.enabled = bars_enabled() if enabled is None else enabled
        self._bars: dict[int, object] = {}
        self._done: set[int] = set()
        self._lock = threading.RLock()

    def handle(self, event: tuple) -> None:
        """One event of run ``i``: ``("start", i, name, duration_s)``, ``("tick", i, t_s, wall_s,
        action)`` or ``("stage", i, text)``."""
        with self._lock:
            kind, i = event[0], event[1]
            if not self.enabled or i in self._done:
                return
            if kind == "start":
                self._start(i, *event[2:])
            elif kind == "tick" and i in self._bars:
                _, _, t, wall, action = event
                bar = self._bars[i]
                bar.n = min(t, bar.total)
                rtf = f"{_factor(t / wall)}x real time" if wall > 0 else ""
                bar.set_postfix_str(f"{rtf}, {action}" if action else rtf, refresh=False)
                bar.refresh()
            elif kind == "stage" and i in self._bars:
                self._bars[i].set_postfix_str(event[2])

    def _start(self, i: int, name: str, duration_s: float) -> None:
        from tqdm import tqdm

        if i in self._bars:  # told again once the run has loaded its scenario
            return
        self._bars[i] = tqdm(
            total=duration_s,
            desc=f"{name:<22}",
            file=sys.stderr,
            leave=False,
            ncols=_bar_columns(),
            mininterval=0.0,
            bar_format="{desc}  {bar}  {n:5.1f}/{total:.1f} s simulated{postfix}",
            postfix="building the diagram",
        )

    def finish(self, i: int, lines: RunLines) -> None:
        """Remove run ``i``'s bar and print its lines (stdout, then stderr)."""
        with self._lock:
            self._done.add(i)
            bar = self._bars.pop(i, None)
            if bar is not None:
                bar.close()
                # tqdm clears a bar below the first line without returning the cursor to column 0
                sys.stderr.write("\r")
            for text, stream in [(t, sys.stdout) for t in lines.out] + [(t, sys.stderr) for t in lines.err]:
                if self._bars:
                    from tqdm import tqdm

                    tqdm.write(text, file=stream)
                else:
                    print(text, file=stream)
            sys.stdout.flush()
            sys.stderr.flush()

    def close(self) -> None:
        with self._lock:
            for bar in self._bars.values():
                bar.close()
            self._bars.clear()


class ProgressSender:
    """A run's side: tells the board (directly, or through a queue from a worker process) that the
    run started, and its simulated time, real-time factor and action as it goes (at most every
    ``TICK_PERIOD_S``)."""

    def __init__(self, send, index: int):
        self._send = send
        self._index = index
        self._last = -float("inf")

    def start(self, name: str, duration_s: float) -> None:
        self._send(("start", self._index, name, float(duration_s)))

    def stage(self, text: str) -> None:
        self._send(("stage", self._index, text))

    def __call__(self, t: float, wall: float, action: str = "") -> None:
        now = time.monotonic()
        if now - self._last >= TICK_PERIOD_S:
            self._last = now
            self._send(("tick", self._index, float(t), float(wall), str(action)))


def pump(queue, board: Board) -> threading.Thread:
    """A thread that hands the workers' progress events from ``queue`` to ``board`` until it
    reads ``None``."""

    def loop() -> None:
        while (event := queue.get()) is not None:
            board.handle(event)

    thread = threading.Thread(target=loop, name="progress", daemon=True)
    thread.start()
    return thread
