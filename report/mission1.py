"""Mission 1's section (UVMS, Q1-Q6): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from report import figures as F
from report.ex1_runs import Q4_GAINS, Q4_HEADINGS, Q4_RUNS, Q4_VARIANTS
from report.results import Run
from report.tables import hierarchy_table, switch_table, task_table

NOMINAL = "ex1"
Q5_RUN = "ex1_q5_lab"
"""Q5: the lab's setup (the lab's waypoint, no workspace task)."""
Q6_RUNS = {"without": "ex1_q6_no_workspace", "with": "ex1_q6_workspace"}
SAFETY_RUNS = {"relief": "ex1_relief", "tilted": "ex1_tilted"}
"""Navigations where the minimum altitude (a ridge on the route) and the horizontal attitude (a tilted
start) act."""
DROPOUT_RUNS = ("ex1_dropout", "ex1_dropout_nan")
"""Altimeter outages during the descent (``nox -s robustness`` runs them: optional here)."""
EXPECTED = (NOMINAL, Q5_RUN, *Q6_RUNS.values(), *SAFETY_RUNS.values(), *Q4_RUNS.values())
SCREENSHOTS = [NOMINAL, Q5_RUN, Q6_RUNS["with"]]
"""Runs whose scene is rendered at the key instants (the report shows a few of them: ``SHOWN``)."""
SHOWN = {NOMINAL: None, Q5_RUN: -1, Q6_RUNS["with"]: -1}
"""Which screenshots the report shows: every key instant of the nominal run (start, each switch,
end), the end of Q5's and of Q6's run (where the arm stops short of, or reaches, the nodule)."""
LANDING_NAMES = {
    "lab": "the lab's landing (no gate, no floor)",
    "floor": "the alignment-rate floor only (the reference report's trick)",
    "gate": "the descent gate only",
    "gate_floor": "gate and floor",
}
GAIN_COLOURS = ("tab:blue", "tab:orange", "tab:green")


def _tasks(run: Run):
    return run.sim.hierarchies["tpik"].tasks


def _uvms(run: Run) -> dict:
    """The run's UVMS scenario section as loaded (thresholds without rebuilding the run's diagram:
    the task objects take these numbers as they are)."""
    return run.summary["scenario"]["uvms"]


def navigation_figure(run: Run) -> F.Figure:
    """Vehicle position and attitude against the waypoint, altitudes against the minimum altitude."""
    log = run.plot_log
    goal = run.summary["scenario"]["uvms"]["navigation_goal"]
    t, eta = log["t"], log["eta"]
    fig, axes = F.new_figure(3, 1, 1.2)
    for i, c in enumerate("xyz"):
        (line,) = axes[0].plot(
            t, eta[:, i] - goal[i], color=F.COMPONENT_COLOURS[i], label=f"{c} - {c}_waypoint"
        )
    F.time_axes(axes[0], "position error [m]", run.switches, xlabel=False)
    for i, c in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(
            t, eta[:, 3 + i] - goal[3 + i], color=F.COMPONENT_COLOURS[i], label=f"{c} - waypoint {c}"
        )
    axes[1].plot(
        t, log["horizontal_attitude_rad"], color=F.colour("horizontal_attitude"), label="tilt angle(z_V, z_W)"
    )
    ha = _uvms(run)["horizontal_attitude"]
    axes[1].axhline(ha["max_rad"], **F.THRESHOLD_STYLE, label=f"tilt threshold {ha['max_rad']:g} rad")
    F.time_axes(axes[1], "attitude [rad]", run.switches, xlabel=False)
    ma = _uvms(run)["min_altitude"]
    axes[2].plot(
        t,
        log["altitude_m"],
        color=F.PALETTE["measured"],
        label="altimeter (held reading)",
        drawstyle="steps-post",
    )
    axes[2].plot(t, log["true_altitude_m"], color=F.PALETTE["true"], linestyle="--", label="true altitude")
    axes[2].axhline(ma["h_min_m"], **F.THRESHOLD_STYLE, label=f"h_min = {ma['h_min_m']:g} m")
    axes[2].axhline(
        ma["h_min_m"] + ma["buffer_m"],
        **F.BUFFER_STYLE,
        label=f"h_min + buffer = {ma['h_min_m'] + ma['buffer_m']:g} m",
    )
    F.time_axes(axes[2], "altitude [m]", run.switches)
    for ax in axes:
        F.finish(ax, ncol=3)
    F.annotate_actions(axes[0], t, run.switches, str(log["phase_names"][0]))
    return fig


def activations_figure(run: Run) -> F.Figure:
    """Total activations [-] of every task of the hierarchy (max over its rows), one small panel
    each: the tasks that stay at 0 (the safety tasks on the lab's route) are drawn too."""
    log = run.plot_log
    series = {
        name: np.max(log[f"A/{name}"], axis=1)
        for name in run.task_names()
        if f"A/{name}" in log
    }
    return F.small_multiples(log["t"], series, "A [-]", run.switches, ncols=5, row_in=0.45)


def _since_landing(run: Run):
    """Time since the landing started [s] and the mask of landing samples of the plot log."""
    log = run.plot_log
    t0 = run.metrics["switch_times_s"].get("landing", float(log["t"][0]))
    mask = log["t"] >= t0
    return log["t"][mask] - t0, mask


def q4_figure(runs: dict[str, Run], heading: str = Q4_HEADINGS[0][0]) -> F.Figure:
    """Small multiples, one column per landing variant: misalignment [deg] and the hull's clearance
    above the landing's target [m] from the start of the landing, three gains, one initial heading."""
    variants = list(Q4_VARIANTS)
    fig, axes = F.new_figure(2, len(variants), 1.35, legends=False, sharey=False)
    fig.subplots_adjust(right=1 - (F.RIGHT_IN + 1.05) / F.WIDTH_IN, wspace=0.45)
    for col, variant in enumerate(variants):
        top, bottom = axes[col], axes[len(variants) + col]
        top.set_title(LANDING_NAMES[variant].split(" (")[0], fontsize=7.5, loc="left", pad=2)
        for (_, gain), colour in zip(Q4_GAINS, GAIN_COLOURS, strict=True):
            run = runs.get(Q4_RUNS[(variant, gain, heading)])
            if run is None:
                continue
            t, mask = _since_landing(run)
            log = run.plot_log
            target = _uvms(run)["landing"]["target_clearance_m"]
            label = f"gain {gain:g} 1/s"
            top.plot(t, np.rad2deg(log["misalignment_rad"][mask]), color=colour, label=label)
            bottom.plot(t, log["predicted_clearance_m"][mask] - target, color=colour, label=label)
        top.axhline(0.0, color="0.3", linewidth=0.6)
        for ax in (top, bottom):
            ax.grid(True, linewidth=0.3)
            ax.tick_params(labelsize=7)
        top.set_ylabel("misalignment [deg]", fontsize=7.5)
        bottom.set_ylabel("clearance - target [m]", fontsize=7.5)
        bottom.set_xlabel("t - t_landing [s]", fontsize=7.5)
    for ax in (axes[len(variants) - 1], axes[-1]):
        F.finish(ax)
    return fig


def q4_table(runs: dict[str, Run]) -> list[dict]:
    """Q4's rows: per variant and gain, per heading: touched down, aligned at touchdown, time to land
    [s], misalignment at touchdown [deg]."""
    rows = []
    for variant in Q4_VARIANTS:
        for _, gain in Q4_GAINS:
            cells = []
            for heading, _ in Q4_HEADINGS:
                run = runs.get(Q4_RUNS[(variant, gain, heading)])
                if run is None:
                    cells.append(None)
                    continue
                la = run.metrics["landing"]
                cells.append(
                    {
                        "start_deg": la["misalignment_at_landing_start_deg"],
                        "landed": la["touchdown_t_s"] is not None,
                        "aligned": bool(la["landed_aligned"]),
                        "time_s": la["time_to_land_s"],
                        "misalignment_deg": la["landed_misalignment_deg"],
                        "duration_s": run.summary["scenario"]["duration_s"],
                    }
                )
            rows.append({"variant": variant, "gain": gain, "cells": cells})
    return rows


def q4_summary(rows: list[dict]) -> dict:
    """Per variant: cells run, touched down, touched down aligned (within the switch's tolerance)."""
    out = {}
    for variant in Q4_VARIANTS:
        cells = [c for r in rows if r["variant"] == variant for c in r["cells"] if c is not None]
        out[variant] = {
            "runs": len(cells),
            "landed": sum(c["landed"] for c in cells),
            "aligned": sum(c["landed"] and c["aligned"] for c in cells),
            "max_abs_misalignment_deg": max(
                (abs(c["misalignment_deg"]) for c in cells if c["landed"]), default=None
            ),
        }
    return out


def safety_figure(relief: Run | None, tilted: Run | None) -> F.Figure:
    """The safety tasks acting: minimum altitude over the ridge (activation, true altitude and the
    altimeter against the threshold) and horizontal attitude from the tilted start (activation, tilt)."""
    fig, axes = F.new_figure(2, 1, 1.3)
    if relief is not None:
        log, ma = relief.plot_log, _uvms(relief)["min_altitude"]
        ax = axes[0]
        true = f"{relief.name}: true altitude [m]"
        ax.plot(log["t"], log["true_altitude_m"], color=F.PALETTE["true"], label=true)
        ax.plot(
            log["t"],
            log["altitude_m"],
            color=F.PALETTE["measured"],
            drawstyle="steps-post",
            linewidth=0.8,
            label="altimeter [m]",
        )
        A = log["A/min_altitude"][:, 0]
        ax.plot(log["t"], A, color=F.colour("min_altitude"), label="A min_altitude [-]")
        ax.axhline(ma["h_min_m"], **F.THRESHOLD_STYLE, label=f"h_min = {ma['h_min_m']:g} m")
        edge = ma["h_min_m"] + ma["buffer_m"]
        ax.axhline(edge, **F.BUFFER_STYLE, label=f"h_min + buffer = {edge:g} m")
        F.time_axes(ax, "altitude [m], activation [-]", relief.switches, xlabel=False)
        F.finish(ax, ncol=3)
    if tilted is not None:
        log, ha = tilted.plot_log, _uvms(tilted)["horizontal_attitude"]
        ax = axes[1]
        tilt = f"{tilted.name}: tilt [rad]"
        ax.plot(log["t"], log["horizontal_attitude_rad"], color=F.PALETTE["true"], label=tilt)
        ax.plot(
            log["t"],
            log["A/horizontal_attitude"][:, 0],
            color=F.colour("horizontal_attitude"),
            label="A horizontal_attitude [-]",
        )
        ax.axhline(ha["max_rad"], **F.THRESHOLD_STYLE, label=f"threshold {ha['max_rad']:g} rad")
        edge = ha["max_rad"] - ha["buffer_rad"]
        ax.axhline(edge, **F.BUFFER_STYLE, label=f"activation starts {edge:g} rad")
        F.time_axes(ax, "tilt [rad], activation [-]", tilted.switches)
        F.finish(ax, ncol=3)
    return fig


def landing_figure(run: Run) -> F.Figure:
    """The descent to contact: the hull's true and predicted clearance, whether the contact holds the
    vehicle, the current the plant applies and the drift the observer estimates."""
    log = run.plot_log
    t0 = run.metrics["switch_times_s"].get("landing", float(log["t"][0]))
    mask = log["t"] >= t0
    t = log["t"][mask]
    switches = [sw for sw in run.switches if sw["t_s"] >= t0]
    fig, axes = F.new_figure(2, 1, 1.25)
    ax = axes[0]
    true = "hull clearance (true: lowest bottom point)"
    ax.plot(t, log["hull_clearance_m"][mask], color=F.PALETTE["true"], label=true)
    ax.plot(
        t,
        log["predicted_clearance_m"][mask],
        color=F.colour("landing"),
        linestyle="--",
        label="predicted from the beams",
    )
    ax.plot(
        t,
        log["true_altitude_m"][mask],
        color=F.PALETTE["measured"],
        linestyle=":",
        label="bottom centre (the altimeter's point)",
    )
    ax.axhline(0.0, **F.THRESHOLD_STYLE, label="seabed")
    F.time_axes(ax, "clearance [m]", switches, xlabel=False)
    F.finish(ax, ncol=2)
    ax = axes[1]
    contact = "in contact (held) [-]"
    ax.plot(t, log["in_contact"][mask], color=F.PALETTE["true"], drawstyle="steps-post", label=contact)
    ax.plot(
        t,
        np.linalg.norm(log["current_m_s"][mask], axis=1),
        color=F.PALETTE["measured"],
        label="current applied |c| [m/s]",
    )
    ax.plot(
        t,
        np.linalg.norm(log["drift_m_s"][mask], axis=1),
        color=F.colour("position_hold"),
        linestyle="--",
        label="drift estimate [m/s]",
    )
    F.time_axes(ax, "contact [-], speed [m/s]", switches)
    F.finish(ax, ncol=3)
    return fig


Q5_Q6_RUNS = (
    (Q5_RUN, "lab's waypoint, without", "tab:red", "--"),
    (NOMINAL, "lab's waypoint, with", "tab:red", "-"),
    (Q6_RUNS["without"], "far waypoint, without", "tab:blue", "--"),
    (Q6_RUNS["with"], "far waypoint, with", "tab:blue", "-"),
)
"""Q5 and Q6's runs in one figure: name, legend (waypoint, workspace task), colour, style."""


def q5_figure(run: Run) -> F.Figure:
    """Q5 in fixed-base manipulation, side by side: the tool's distance to its goal [m] and the arm's
    largest joint rate [rad/s] (the vehicle's command is zero: the text quotes it)."""
    log = run.plot_log
    mask = run.plot_mask("fixed_base_manipulation")
    t = log["t"][mask]
    fig, axes = F.new_figure(1, 2, 1.7, sharex=False)
    c = F.colour("tool_position")
    axes[0].plot(t, log["tool_goal_distance_m"][mask], color=c, label="tool to its goal")
    axes[0].axhline(0.01, **F.THRESHOLD_STYLE, label="1 cm")
    axes[1].plot(t, np.max(np.abs(log["qdot"][mask]), axis=1), color=c, label="max_j |qdot_j|")
    F.time_axes(axes[0], "tool-goal distance [m]", [])
    F.time_axes(axes[1], "max_j |qdot_j| [rad/s]", [])
    for ax in axes:
        F.finish(ax)
    return fig


def q6_figure(runs: dict[str, Run]) -> F.Figure:
    """Base-to-nodule horizontal distance and tool-to-goal distance of Q5's and Q6's runs, without
    (dashed) and with (solid) the workspace task."""
    fig, axes = F.new_figure(2, 1, 1.3)
    limit = None
    for name, label, colour, style in Q5_Q6_RUNS:
        run = runs.get(name)
        if run is None:
            continue
        log = run.plot_log
        kw = {"color": colour, "linestyle": style, "label": f"{label} ({name})"}
        axes[0].plot(log["t"], log["workspace_distance_m"], **kw)
        axes[1].semilogy(log["t"], np.maximum(log["tool_goal_distance_m"], 1e-4), **kw)
        if _uvms(run)["workspace"]["enabled"]:
            limit = _uvms(run)["workspace"]["max_distance_m"]
    if limit is not None:
        axes[0].axhline(limit, **F.THRESHOLD_STYLE, label=f"workspace limit {limit:g} m")
    F.time_axes(axes[0], "base-nodule distance [m]", [], xlabel=False)
    F.time_axes(axes[1], "tool-goal distance [m]", [])
    for ax in axes:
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


def manipulation_numbers(run: Run) -> dict | None:
    """Q5's numbers of one run during ``fixed_base_manipulation`` (from the full log): the largest
    vehicle twist command [m/s], [rad/s] and arm joint rate [rad/s]; ``None`` if it never got there."""
    names = [str(n) for n in run.log["phase_names"]]
    if "fixed_base_manipulation" not in names:
        return None
    mask = run.phase_mask("fixed_base_manipulation")
    if not mask.any():
        return None
    nu, qdot = run.log["nu"][mask], run.log["qdot"][mask]
    return {
        "max_vehicle_linear_m_s": float(np.max(np.linalg.norm(nu[:, 3:], axis=1))),
        "max_vehicle_angular_rad_s": float(np.max(np.linalg.norm(nu[:, :3], axis=1))),
        "max_joint_rate_rad_s": float(np.max(np.abs(qdot))),
        "duration_s": float(np.sum(mask) * run.summary["scenario"]["dt_s"]),
    }


def numbers(runs: dict[str, Run]) -> dict:
    """Every number and table mission 1's text prints, from the results alone (no figure): the
    tests call this. ``available`` False when the nominal run is missing."""
    ctx: dict = {
        "available": NOMINAL in runs,
        "expected": list(EXPECTED),
        "missing": [n for n in EXPECTED if n not in runs],
    }
    if not ctx["available"]:
        return ctx
    nominal = runs[NOMINAL]
    h = nominal.sim.hierarchies["tpik"]
    ctx["hierarchy"] = hierarchy_table(
        h,
        "Mission 1: the unified hierarchy (from the controller); tasks on one number share a level.",
        "tab-m1-hierarchy",
    )
    ctx["tasks"] = task_table(h, "Mission 1: the task objects and their numbers.", "tab-m1-tasks")
    ctx["switch_table"] = switch_table(nominal.sim.plan, "Mission 1: the action switches.", "tab-m1-switches")
    ctx["nominal"] = _run_numbers(nominal)
    ctx["nominal"]["manipulation"] = manipulation_numbers(nominal)
    c = nominal.scenario.uvms.contact
    ctx["friction_speed_m_s"] = c.friction_coefficient * c.submerged_weight_n / c.linear_drag_n_s_m
    ctx["never_active"] = sorted(
        name
        for name in h.tasks
        if f"A/{name}" in nominal.log and not np.nanmax(nominal.log[f"A/{name}"]) > 0.0
    )
    rows = q4_table(runs)
    ctx["q4"] = None
    if any(c is not None for r in rows for c in r["cells"]):
        ctx["q4"] = {
            "rows": rows,
            "headings": [h for h, _ in Q4_HEADINGS],
            "summary": q4_summary(rows),
            "names": LANDING_NAMES,
        }
    ctx["q5"] = None
    if Q5_RUN in runs:
        ctx["q5"] = _run_numbers(runs[Q5_RUN])
        ctx["q5"]["manipulation"] = manipulation_numbers(runs[Q5_RUN])
    ctx["safety"] = {k: _run_numbers(runs[name]) for k, name in SAFETY_RUNS.items() if name in runs}
    ctx["q6"] = {which: _run_numbers(runs[name]) for which, name in Q6_RUNS.items() if name in runs}
    ctx["dropout"] = {"runs": [_run_numbers(runs[n]) for n in DROPOUT_RUNS if n in runs]}
    return ctx


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 1's template: ``numbers`` and the figures; ``available`` False gives
    the "not run" note."""
    if NOMINAL not in runs:
        return numbers(runs)
    n_figures = len(book.figures)
    try:
        ctx = numbers(runs)
        nominal = runs[NOMINAL]
        ctx["nominal"]["recording"] = links(nominal)
        ctx["figures"] = {
            "navigation": book.add(
                "fig-ex1-navigation",
                navigation_figure(nominal),
                f"{NOMINAL}: vehicle position and attitude errors to the waypoint, tilt, and altitudes "
                "(altimeter and true) against the minimum altitude.",
            ),
            "activations": book.add(
                "fig-ex1-activations",
                activations_figure(nominal),
                f"{NOMINAL}: the total activation of every task (max over its rows), one panel each; "
                "dash-dotted: the action switches.",
            ),
        }
        if nominal.metrics.get("landed"):
            ctx["figures"]["landing"] = book.add(
                "fig-ex1-landing",
                landing_figure(nominal),
                f"{NOMINAL}, from the landing on: the hull's clearance (true: the lowest point of its bottom "
                "face; predicted: from the five beams), the contact, the current the plant applies and the "
                "drift the observer estimates.",
            )
        if ctx["q4"]:
            ctx["q4"]["figure"] = book.add(
                "fig-ex1-q4",
                q4_figure(runs),
                f"Q4, heading {Q4_HEADINGS[0][0]} (the lab's): misalignment and the hull's predicted "
                "clearance above the landing's target from the start of the landing, the three gains, one "
                "column per landing.",
            )
        if ctx["q5"] and ctx["q5"]["manipulation"]:
            ctx["q5"]["figure"] = book.add(
                "fig-ex1-q5",
                q5_figure(runs[Q5_RUN]),
                f"Q5, {Q5_RUN} (the lab's waypoint, no workspace task), fixed-base manipulation: the tool's "
                "distance to its goal and the arm's joint rates (the vehicle's commands are zero).",
            )
        safety = {k: runs.get(name) for k, name in SAFETY_RUNS.items()}
        if ctx["safety"]:
            ctx["safety"]["figure"] = book.add(
                "fig-ex1-safety",
                safety_figure(safety["relief"], safety["tilted"]),
                "The navigation safety tasks acting: over the ridge (ex1_relief) the minimum altitude's "
                "activation, the true altitude and the altimeter against the threshold; from the tilted "
                "start (ex1_tilted) the horizontal attitude's activation and the tilt against its threshold.",
            )
        if ctx["q6"]:
            ctx["q6"]["figure"] = book.add(
                "fig-ex1-q6",
                q6_figure(runs),
                "Q5 and Q6: horizontal base-to-nodule distance and tool-to-goal distance, without (dashed) "
                "and with (solid) the workspace task, from the lab's waypoint and from a waypoint 3 m from "
                "the nodule.",
            )
        dropout = [runs[name] for name in DROPOUT_RUNS if name in runs]
        if dropout:
            ctx["dropout"]["figure"] = book.add(
                "fig-ex1-dropout",
                dropout_figure(dropout),
                "Altimeter outages during the descent: reading and true altitude; the vehicle's heave "
                "command and the stale depth hold's activation (grey: reading stale).",
            )
    except Exception as e:  # results written by another version of mission 1: say so, build the rest
        del book.figures[n_figures:]
        ctx = {
            "available": False,
            "expected": list(EXPECTED),
            "missing": [n for n in EXPECTED if n not in runs],
            "error": f"{type(e).__name__}: {e}",
        }
    return ctx
