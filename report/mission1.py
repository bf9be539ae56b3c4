"""Mission 1's section (UVMS, Q1-Q6): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from report import figures as F
from report.results import Run
from report.tables import hierarchy_table, parameter_table, switch_table, task_table

NOMINAL = "ex1"
GAINS = (("0001", 0.001), ("01", 0.1), ("10", 1.0))
"""Q4's alignment gains [1/s] as the scenario names spell them."""
Q4_RUNS = {
    (variant, gain): f"ex1_q4_gain{tag}_{variant}" for tag, gain in GAINS for variant in ("lab", "gated")
}
Q6_RUNS = {"without": "ex1_q6_no_workspace", "with": "ex1_q6_workspace"}
DROPOUT_RUNS = ("ex1_dropout", "ex1_dropout_nan")
"""Altimeter outages during the descent (``nox -s robustness`` runs them: optional here)."""
EXPECTED = (NOMINAL, *Q4_RUNS.values(), *Q6_RUNS.values())
SCREENSHOTS = [NOMINAL, Q6_RUNS["without"]]
"""Runs whose scene is rendered at the key instants."""
LANDING_NAMES = {"lab": "lab landing (descent independent of the alignment)", "gated": "gated landing"}
GAIN_COLOURS = ("tab:blue", "tab:orange", "tab:green")


def _tasks(run: Run):
    return run.sim.hierarchies["tpik"].tasks


def navigation_figure(run: Run) -> F.Figure:
    """Vehicle position and attitude against the waypoint, altitudes against the minimum altitude."""
    log = run.plot_log
    goal = run.summary["scenario"]["uvms"]["navigation_goal"]
    t, eta = log["t"], log["eta"]
    fig, axes = F.new_figure(3, 1, 2.0)
    for i, c in enumerate("xyz"):
        (line,) = axes[0].plot(
            t, eta[:, i] - goal[i], color=F.COMPONENT_COLOURS[i], label=f"{c} - {c}_waypoint"
        )
    F.time_axes(axes[0], "position error [m]", run.switches, xlabel=False)
    for i, c in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(
            t, eta[:, 3 + i] - goal[3 + i], color=F.COMPONENT_COLOURS[i], label=f"{c} - waypoint {c}"
        )
    axes[1].plot(t, log["horizontal_attitude_rad"], color="tab:purple", label="tilt angle(z_V, z_W)")
    ha = _tasks(run)["horizontal_attitude"]
    axes[1].axhline(ha.max, **F.THRESHOLD_STYLE, label=f"tilt threshold {ha.max:g} rad")
    F.time_axes(axes[1], "attitude [rad]", run.switches, xlabel=False)
    ma = _tasks(run)["min_altitude"]
    axes[2].plot(t, log["altitude_m"], label="altimeter (held reading)", drawstyle="steps-post")
    axes[2].plot(t, log["true_altitude_m"], linestyle="--", label="true altitude")
    axes[2].axhline(ma.h_min, **F.THRESHOLD_STYLE, label=f"h_min = {ma.h_min:g} m")
    axes[2].axhline(
        ma.h_min + ma.buffer, **F.BUFFER_STYLE, label=f"h_min + buffer = {ma.h_min + ma.buffer:g} m"
    )
    F.time_axes(axes[2], "altitude [m]", run.switches)
    for ax in axes:
        F.finish(ax, ncol=3)
    F.annotate_actions(axes[0], t, run.switches, str(log["phase_names"][0]))
    return fig


def activations_figure(run: Run) -> F.Figure:
    """Total activations [-] of every task (max over its rows)."""
    log = run.plot_log
    fig, (ax,) = F.new_figure(1, 1, 3.0)
    for name in run.sim.hierarchies["tpik"].tasks:
        key = f"A/{name}"
        if key in log and np.nanmax(log[key]) > 0.0:
            ax.plot(log["t"], np.max(log[key], axis=1), label=name)
    F.time_axes(ax, "activation [-]", run.switches)
    ax.set_ylim(-0.05, 1.1)
    F.finish(ax, ncol=4, loc="lower right")
    F.annotate_actions(ax, log["t"], run.switches, str(log["phase_names"][0]))
    return fig


def velocities_figure(run: Run, action: str | None = None) -> F.Figure:
    """The vehicle twist command (in V) and the arm's joint-rate commands."""
    log = run.plot_log
    mask = run.plot_mask(action) if action else np.ones(len(log["t"]), bool)
    t = log["t"][mask]
    fig, axes = F.new_figure(3, 1, 1.8)
    labels = ("x", "y", "z")
    for i in range(3):
        axes[0].plot(t, log["nu"][mask, i], color=F.COMPONENT_COLOURS[i], label=f"omega_{labels[i]}")
        axes[1].plot(t, log["nu"][mask, 3 + i], color=F.COMPONENT_COLOURS[i], label=f"v_{labels[i]}")
    for j in range(log["qdot"].shape[1]):
        axes[2].plot(t, log["qdot"][mask, j], linewidth=0.9, label=f"q{j + 1}")
    switches = [sw for sw in run.switches if t.size and t[0] <= sw["t_s"] <= t[-1]]
    F.time_axes(axes[0], "vehicle omega_V [rad/s]", switches, xlabel=False)
    F.time_axes(axes[1], "vehicle v_V [m/s]", switches, xlabel=False)
    F.time_axes(axes[2], "arm qdot [rad/s]", switches)
    for ax in axes:
        F.finish(ax, ncol=4)
    return fig


def _since_landing(run: Run):
    """Time since the landing started [s] and the mask of landing samples of the plot log."""
    log = run.plot_log
    t0 = run.metrics["switch_times_s"].get("landing", float(log["t"][0]))
    mask = log["t"] >= t0
    return log["t"][mask] - t0, mask


def q4_figure(runs: dict[str, Run], variant: str) -> F.Figure:
    """Misalignment [deg] and altitude error [m] from the start of the landing, three gains."""
    fig, axes = F.new_figure(2, 1, 2.1)
    for (_, gain), colour in zip(GAINS, GAIN_COLOURS, strict=True):
        run = runs.get(Q4_RUNS[(variant, gain)])
        if run is None:
            continue
        t, mask = _since_landing(run)
        log = run.plot_log
        contact = _tasks(run)["landing"].contact
        axes[0].plot(t, np.rad2deg(log["misalignment_rad"][mask]), color=colour, label=f"gain {gain:g} 1/s")
        axes[1].plot(t, log["altitude_m"][mask] - contact, color=colour, label=f"gain {gain:g} 1/s")
    for ax, ylabel in ((axes[0], "misalignment theta [deg]"), (axes[1], "altitude - contact [m]")):
        ax.set_ylabel(ylabel)
        ax.grid(True, linewidth=0.3)
        F.finish(ax)
    axes[0].axhline(0.0, color="0.3", linewidth=0.6)
    axes[1].set_xlabel("time since the landing started [s]")
    return fig


def altitude_spread_m(runs: list[Run]) -> float:
    """Largest difference between the runs' altimeter readings at equal times since the landing
    started, over the time all of them were landing [m]."""
    series = []
    for run in runs:
        log = run.log
        t0 = run.metrics["switch_times_s"]["landing"]
        landing = log["phase"] == [str(n) for n in log["phase_names"]].index("landing")
        series.append((log["t"][landing] - t0, log["altitude_m"][landing]))
    t_end = min(t[-1] for t, _ in series)
    grid = np.linspace(0.0, t_end, 500)
    values = np.array([np.interp(grid, t, h) for t, h in series])
    return float(np.max(values.max(axis=0) - values.min(axis=0)))


def manipulation_figure(run: Run) -> F.Figure:
    """During fixed-base manipulation: tool-to-nodule distance, tool axis angle from down."""
    log = run.plot_log
    mask = log["phase"] >= [str(n) for n in log["phase_names"]].index("fixed_base_manipulation")
    t = log["t"][mask]
    fig, axes = F.new_figure(2, 1, 1.9)
    axes[0].semilogy(
        t, np.maximum(log["tool_nodule_distance_m"][mask], 1e-6), label="tool-to-nodule distance"
    )
    axes[0].axhline(0.01, **F.THRESHOLD_STYLE, label="1 cm")
    F.time_axes(axes[0], "distance [m]", [], xlabel=False)
    axes[1].plot(t, np.rad2deg(log["tool_axis_angle_rad"][mask]), label="tool z axis from down")
    F.time_axes(axes[1], "angle [deg]", [])
    for ax in axes:
        F.finish(ax)
    return fig


def q6_figure(runs: dict[str, Run]) -> F.Figure:
    """Base-to-nodule horizontal distance and tool-to-nodule distance, without and with the workspace task."""
    fig, axes = F.new_figure(2, 1, 2.1)
    limit = None
    for (which, name), colour in zip(Q6_RUNS.items(), ("tab:red", "tab:blue"), strict=True):
        run = runs.get(name)
        if run is None:
            continue
        log = run.plot_log
        axes[0].plot(log["t"], log["workspace_distance_m"], color=colour, label=f"{which} workspace task")
        axes[1].plot(log["t"], log["tool_nodule_distance_m"], color=colour, label=f"{which} workspace task")
        if "workspace" in _tasks(run):
            limit = _tasks(run)["workspace"].max
    if limit is not None:
        axes[0].axhline(limit, **F.THRESHOLD_STYLE, label=f"workspace limit {limit:g} m")
    axes[0].set_ylabel("base-nodule distance [m]")
    axes[1].set_ylabel("tool-nodule distance [m]")
    axes[1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
        F.finish(ax)
    return fig


def _stale_spans(run: Run) -> list[tuple[float, float]]:
    """``(start, end)`` [s] of every stretch of stale altimeter samples, from the full log."""
    t, stale = run.log["t"], np.asarray(run.log["altitude_stale"], dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stale.astype(int), [0]])))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return [(float(t[k0]), float(t[k1 - 1]) + dt) for k0, k1 in zip(edges[::2], edges[1::2], strict=True)]


def dropout_figure(runs: list[Run]) -> F.Figure:
    """Per dropout run: the altimeter reading and the true altitude, and the vehicle's heave
    command with the stale depth hold's activation, stale stretches shaded."""
    fig, axes = F.new_figure(2 * len(runs), 1, 1.6)
    for i, run in enumerate(runs):
        log = run.plot_log
        t = log["t"]
        top, bottom = axes[2 * i], axes[2 * i + 1]
        top.plot(t, log["altitude_m"], drawstyle="steps-post", label=f"{run.name}: altimeter (held reading)")
        top.plot(t, log["true_altitude_m"], linestyle="--", label="true altitude")
        bottom.plot(t, log["nu"][:, 5], color="tab:blue", label="vehicle v_z command [m/s]")
        bottom.plot(
            t, log["A/stale_depth_hold"][:, 0], color="tab:purple", label="stale_depth_hold activation [-]"
        )
        for t0, t1 in _stale_spans(run):  # the caption names the shading (legends list lines)
            for ax in (top, bottom):
                ax.axvspan(t0, t1, color="grey", alpha=0.25)
        F.time_axes(top, "altitude [m]", run.switches, xlabel=False)
        F.time_axes(bottom, "v_z [m/s], activation [-]", run.switches, xlabel=i == len(runs) - 1)
        for ax in (top, bottom):
            F.finish(ax, ncol=3)
    return fig


def _run_numbers(run: Run) -> dict:
    return {
        "name": run.name,
        "description": run.summary["scenario"]["description"],
        "metrics": run.metrics,
        "run": run.summary["run"],
        "switches": run.switches,
        "scenario": run.summary["scenario"],
    }


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 1's template; ``available`` False gives the "not run" note."""
    present = [n for n in EXPECTED if n in runs]
    ctx: dict = {
        "available": NOMINAL in runs,
        "expected": list(EXPECTED),
        "missing": [n for n in EXPECTED if n not in runs],
    }
    if not ctx["available"]:
        return ctx
    n_figures = len(book.figures)
    try:
        nominal = runs[NOMINAL]
        h = nominal.sim.hierarchies["tpik"]
        ctx["hierarchy"] = hierarchy_table(
            h,
            "Mission 1: the unified hierarchy (from the controller); tasks on one number share a level.",
            "tab-m1-hierarchy",
        )
        ctx["tasks"] = task_table(h, "Mission 1: the task objects and their numbers.", "tab-m1-tasks")
        ctx["switch_table"] = switch_table(
            nominal.sim.plan, "Mission 1: the action switches.", "tab-m1-switches"
        )
        ctx["parameters"] = parameter_table(
            nominal.scenario.uvms, "uvms.", f"{NOMINAL}: the UVMS parameters as loaded.", "tab-ex1-parameters"
        )
        ctx["nominal"] = _run_numbers(nominal)
        ctx["nominal"]["recording"] = links(nominal)
        ctx["figures"] = {
            "navigation": book.add(
                "fig-ex1-navigation",
                navigation_figure(nominal),
                f"{NOMINAL}: vehicle position and attitude errors to the waypoint, tilt, and altitudes "
                "(altimeter "
                "and true) against the minimum altitude.",
            ),
            "activations": book.add(
                "fig-ex1-activations", activations_figure(nominal), f"{NOMINAL}: task activations."
            ),
            "velocities": book.add(
                "fig-ex1-velocities",
                velocities_figure(nominal),
                f"{NOMINAL}: vehicle twist command (in V) and arm joint-rate commands over the mission.",
            ),
        }
        if "fixed_base_manipulation" in nominal.metrics["switch_times_s"]:
            ctx["figures"]["manipulation"] = book.add(
                "fig-ex1-manipulation",
                manipulation_figure(nominal),
                f"{NOMINAL}, fixed-base manipulation: tool-to-nodule distance and the tool axis' angle "
                "from down.",
            )
            ctx["figures"]["manipulation_velocities"] = book.add(
                "fig-ex1-manipulation-velocities",
                velocities_figure(nominal, "fixed_base_manipulation"),
                f"{NOMINAL}, fixed-base manipulation: vehicle twist command and joint rates.",
            )
        q4 = {}
        for variant in ("lab", "gated"):
            rows = []
            for _, gain in GAINS:
                run = runs.get(Q4_RUNS[(variant, gain)])
                if run is not None:
                    rows.append({"gain": gain, **_run_numbers(run)})
            if rows:
                q4[variant] = {
                    "rows": rows,
                    "figure": book.add(
                        f"fig-ex1-q4-{variant}",
                        q4_figure(runs, variant),
                        f"Q4, {LANDING_NAMES[variant]}: misalignment and altitude error for the three "
                        "alignment gains.",
                    ),
                }
        lab = [runs[Q4_RUNS[("lab", g)]] for _, g in GAINS if Q4_RUNS[("lab", g)] in runs]
        if len(lab) > 1:
            ctx["q4_lab_altitude_spread_m"] = altitude_spread_m(lab)
        ctx["q4"] = q4
        q6 = {which: _run_numbers(runs[name]) for which, name in Q6_RUNS.items() if name in runs}
        if q6:
            q6["figure"] = book.add(
                "fig-ex1-q6",
                q6_figure(runs),
                "Q6: horizontal base-to-nodule distance and tool-to-nodule distance, without and with the "
                "workspace task.",
            )
        ctx["q6"] = q6
        dropout = [runs[name] for name in DROPOUT_RUNS if name in runs]
        ctx["dropout"] = {"runs": [_run_numbers(r) for r in dropout]}
        if dropout:
            ctx["dropout"]["figure"] = book.add(
                "fig-ex1-dropout",
                dropout_figure(dropout),
                "Altimeter outages during the descent: reading and true altitude; the vehicle's heave "
                "command and the stale depth hold's activation (grey: reading stale).",
            )
        ctx["present"] = present
    except Exception as e:  # results written by another version of mission 1: say so, build the rest
        del book.figures[n_figures:]
        ctx = {**ctx, "available": False, "error": f"{type(e).__name__}: {e}"}
    return ctx
