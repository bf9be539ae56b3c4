"""Figures of the report: matplotlib objects (kept for the tests) rendered to inline SVG."""

from __future__ import annotations

import io
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

WIDTH_IN = 7.0
"""Figure width [in]: the text width of an A4 page with the report's margins."""
LEFT_IN, RIGHT_IN, LEGEND_IN = 0.95, 0.1, 1.6
"""Margins [in]: the y label and its ticks on the left; on the right a column for the legends, which
stand beside the data, never on it."""
LEGEND_CHARS = 22
"""Longest line of a legend entry [characters at 7 pt]: longer labels wrap to fit the column."""
PALETTE = {
    # arms and agents: one colour each, the same in every figure
    "left": "#1f77b4",
    "right": "#d62728",
    # tasks, by the name they have in the hierarchy (an agent's or arm's suffix is dropped)
    "rigid_grasp": "#8c564b",
    "coop_twist": "#8c564b",
    "object_pose": "#2ca02c",
    "tool_pose": "#9467bd",
    "joint_limits": "#ff7f0e",
    "min_altitude": "#17becf",
    "landing_min_altitude": "#9edae5",
    "stop": "#7f7f7f",
    "vehicle_frozen": "#8c564b",
    "vehicle_position": "#2ca02c",
    "vehicle_attitude": "#bcbd22",
    "vehicle_heading": "#e377c2",
    "horizontal_attitude": "#ff7f0e",
    "alignment": "#e377c2",
    "landing": "#1f77b4",
    "landing_attitude": "#aec7e8",
    "position_hold": "#98df8a",
    "workspace": "#c5b0d5",
    "tool_position": "#9467bd",
    "tool_axis_down": "#c49c94",
    "stale_depth_hold": "#7b4173",
    # signals compared in one plot
    "desired": "black",
    "achieved": "#2ca02c",
    "sent": "#9467bd",
    "true": "#444444",
    "measured": "#bd9e39",
    "command": "#3182bd",
    "reference": "#9467bd",
    "middle": "#bcbd22",
    # components (angular or linear) of a vector: the same in every plot
    "x": "#d62728",
    "y": "#2ca02c",
    "z": "#1f77b4",
    "linear": "#1f77b4",
    "angular": "#ff7f0e",
    "force": "#8c564b",
    "torque": "#7f7f7f",
    # mission 1's variants: Q4's alignment gains [1/s], Q5/Q6's waypoints, the two worlds
    "gain_0.001": "#1f77b4",
    "gain_0.1": "#ff7f0e",
    "gain_1": "#2ca02c",
    "lab_waypoint": "#d62728",
    "far_waypoint": "#1f77b4",
    "kinematic": "#1f77b4",
    "dynamic": "#ff7f0e",
    "nodule": "black",
    # joints of one arm (q1 ... q7)
    "q1": "#1f77b4",
    "q2": "#ff7f0e",
    "q3": "#2ca02c",
    "q4": "#d62728",
    "q5": "#9467bd",
    "q6": "#8c564b",
    "q7": "#e377c2",
}
"""One colour per arm, agent and task (and per role of a compared signal, component, variant and
joint), defined once: no figure of the report uses matplotlib's colour cycle or a literal colour
(``tests/test_report_palette.py``)."""
COMPONENT_COLOURS = (PALETTE["x"], PALETTE["y"], PALETTE["z"])
"""x, y, z components (angular or linear) in every twist plot."""
NEUTRALS = {
    "threshold": "black",
    "buffer": "grey",
    "switch": "0.55",
    "zero": "0.3",
    "shade": "0.85",
    "stale": "grey",
}
"""The greys that mark rather than plot data: thresholds, buffer edges, action switches, a zero line,
a task's ramp and a stale sensor's stretches (shaded)."""
_FALLBACK = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d", "#31a354")


def colour(name: str) -> str:
    """The palette's colour of an arm, agent, task (``joint_limits_left`` -> ``joint_limits``;
    ``left/joint_limits`` -> ``joint_limits``) or signal role; any other name a fixed colour of
    its own (the same in every figure and every build)."""
    if name in PALETTE:
        return PALETTE[name]
    base = name.split("/")[-1]
    for suffix in ("_left", "_right"):
        base = base.removesuffix(suffix)
    if base in PALETTE:
        return PALETTE[base]
    return _FALLBACK[sum(map(ord, name)) % len(_FALLBACK)]


THRESHOLD_STYLE = {"color": NEUTRALS["threshold"], "linestyle": "--", "linewidth": 0.9}
BUFFER_STYLE = {"color": NEUTRALS["buffer"], "linestyle": ":", "linewidth": 0.9}

_SVG_METADATA = re.compile(r"<metadata>.*?</metadata>\s*|<!DOCTYPE[^>]*>\s*", re.S)


@dataclass
class ReportFigure:
    """A numbered figure: its anchor ``key``, the matplotlib figure, the caption and its SVG."""

    key: str
    figure: Figure
    caption: str
    number: int = 0
    svg: str = ""
    path: str = ""


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    height_in: float = 2.6,
    sharex: bool = True,
    legends: bool = True,
    sharey: bool = False,
):
    """A figure (not registered with pyplot: no global state) and its axes, always a flat list.
    ``legends``: a column for a legend beside each column of axes (``False``: small multiples whose
    panels carry their name as a title, no legend)."""
    height = height_in * nrows
    fig = Figure(figsize=(WIDTH_IN, height))
    # Fixed margins [in] instead of a layout engine: constrained layout doubles the rendering time.
    gap_in = 0.25 if sharex else 0.5
    legend_in = LEGEND_IN if legends else 0.0
    if not legends:
        gap_in += 0.15  # room for each panel's title
    plot_w = (WIDTH_IN - LEFT_IN - RIGHT_IN - legend_in) / ncols
    col_gap = (0.35 if sharey else 0.75) + legend_in
    fig.subplots_adjust(
        left=LEFT_IN / WIDTH_IN,
        right=1 - (RIGHT_IN + legend_in) / WIDTH_IN,
        bottom=0.45 / height,
        top=1 - (0.28 if legends else 0.4) / height,
        hspace=gap_in / ((height - 0.73) / nrows - gap_in) if nrows > 1 else 0.2,
        wspace=0.3 if ncols == 1 else col_gap / (plot_w - col_gap * (ncols - 1) / ncols),
    )
    axes = fig.subplots(nrows, ncols, sharex=sharex, sharey=sharey, squeeze=False)
    return fig, list(axes.flat)


def small_multiples(
    t: np.ndarray,
    series: dict[str, np.ndarray],
    ylabel: str,
    switches: list[dict],
    ncols: int = 3,
    row_in: float = 0.75,
    ylim: tuple[float, float] | None = (-0.05, 1.1),
    colours: dict[str, str] | None = None,
) -> Figure:
    """One small panel per series (its name as the panel's title, its palette colour), shared time
    axis, action switches marked: instead of many overlapping lines in one axes."""
    names = list(series)
    nrows = max(1, -(-len(names) // ncols))
    fig, axes = new_figure(nrows, ncols, row_in + 0.25, legends=False, sharey=ylim is not None)
    for i, ax in enumerate(axes):
        if i >= len(names):
            fig.delaxes(ax)
            continue
        name = names[i]
        y = np.asarray(series[name], dtype=float)
        ax.plot(t, y, color=(colours or {}).get(name, colour(name)), linewidth=1.1, label=name)
        ax.set_title(name, fontsize=7.5, loc="left", pad=2)
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.3)
        mark_switches(ax, switches, label=False)
        ax.set_ylabel(ylabel, fontsize=7 if i % ncols == 0 else 6, labelpad=1)
        last_row = i + ncols >= len(names)
        if last_row:
            ax.set_xlabel("time t [s]", fontsize=7.5)
            ax.tick_params(labelbottom=True)
    return fig


def to_svg(fig: Figure, salt: str) -> str:
    """The figure as an SVG document: no metadata (it names external URLs), fonts as text
    (DejaVu Sans, present wherever matplotlib is), ids salted by ``salt``; rewritten by
    ``svgslim.slim`` (the same drawing, fewer nodes for weasyprint to draw)."""
    from report.svgslim import slim

    buf = io.StringIO()
    style = {"svg.hashsalt": salt, "svg.fonttype": "none", "font.family": "DejaVu Sans"}
    with mpl.rc_context(style):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return slim(_SVG_METADATA.sub("", buf.getvalue()))


class FigureBook:
    """The report's figures in order of appearance; numbers follow the order of ``add``."""

    def __init__(self):
        self.figures: list[ReportFigure] = []

    def add(self, key: str, fig: Figure, caption: str) -> ReportFigure:
        if any(f.key == key for f in self.figures):
            raise ValueError(f"figure {key!r} added twice")
        rf = ReportFigure(key, fig, caption, len(self.figures) + 1)
        self.figures.append(rf)
        return rf

    def render(self, out_dir: Path) -> None:
        """Write each figure to ``out_dir/figures/<key>.svg`` (the report links them: weasyprint
        lays out an ``<img>`` SVG much faster than the same SVG inlined in the HTML)."""
        folder = Path(out_dir) / "figures"
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.svg"):
            old.unlink()
        for f in self.figures:
            f.svg = to_svg(f.figure, f.key)
            (folder / f"{f.key}.svg").write_text(f.svg)
            f.path = f"figures/{f.key}.svg"


def mark_switches(ax: Axes, switches: list[dict], label: bool = True) -> None:
    """Vertical lines at the action switches and the name of each action above the plot."""
    for i, sw in enumerate(switches):
        ax.axvline(
            sw["t_s"],
            color=NEUTRALS["switch"],
            linewidth=0.8,
            linestyle="-.",
            label="action switch" if label and i == 0 else None,
        )


def annotate_actions(ax: Axes, t: np.ndarray, switches: list[dict], first: str) -> None:
    """Action names centred over the interval each action lasts (top axes of a figure)."""
    edges = [float(t[0])] + [sw["t_s"] for sw in switches] + [float(t[-1])]
    names = [first] + [sw["to"] for sw in switches]
    lo, hi = sorted(ax.get_xlim())
    for name, a, b in zip(names, edges[:-1], edges[1:], strict=True):
        a, b = max(a, lo), min(b, hi)  # only the part of the action the axes shows
        if b <= a:
            continue
        ax.text(
            (a + b) / 2, 1.02, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8
        )


def time_axes(ax: Axes, ylabel: str, switches: list[dict], xlabel: bool = True) -> None:
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel("time t [s]")
    ax.grid(True, linewidth=0.3)
    mark_switches(ax, switches)


def finish(ax: Axes, ncol: int = 1, loc: str | None = None) -> None:
    """A legend whenever the axes holds more than one labelled artist, in the column beside the axes
    (never over the data); ``ncol`` columns when the entries would not fit in one; ``loc`` is
    ignored (kept for the callers written before the legends moved out)."""
    handles, labels = ax.get_legend_handles_labels()
    if len(handles) > 1:
        ax.legend(
            handles,
            [textwrap.fill(label, LEGEND_CHARS) for label in labels],
            fontsize=7,
            ncol=1 if len(handles) <= 12 else 2,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
            frameon=False,
            handlelength=1.5,
        )


def labelled_lines(ax: Axes) -> list:
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
