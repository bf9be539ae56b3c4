"""Mission 3's section (cooperative manipulation, Q1-Q2): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from report import figures as F
from report.mission2 import grasp_figure, heights_figure, joints_figure
from report.results import Run
from report.tables import hierarchy_table, parameter_table, switch_table, task_table

NOMINAL, STRESS, LOSSY = "ex3", "ex3_stress", "ex3_lossy"
EXPECTED = (NOMINAL, STRESS, LOSSY)
SCREENSHOTS = [NOMINAL, STRESS]
"""Runs whose scene is rendered at the key instants."""
AGENTS = ("left", "right")
WHAT = {NOMINAL: "nominal", STRESS: "stress", LOSSY: "lossy link"}
SOURCES = (
    ("V_WO_desired", "desired", "black", "-", 2.0),
    ("V_WO_noncoop_left", "non-coop. left", "tab:blue", "--", 1.0),
    ("V_WO_noncoop_right", "non-coop. right", "tab:orange", "--", 1.0),
    ("V_WO_sent_left", "sent left", "tab:green", "-", 1.4),
    ("V_WO_sent_right", "sent right", "tab:red", ":", 1.6),
    ("V_WO_achieved_left", "achieved left", "tab:olive", "-.", 1.0),
    ("V_WO_achieved_right", "achieved right", "tab:purple", (0, (1, 3)), 1.4),
)
"""The object twists of the policy: log key, legend, colour, style, width (sent: the reference each
agent acted on; achieved: ``J_WO_i qdot_i``, what its arm did to the object)."""
ONE_TWIST_RELATIVE = 0.01
"""The text says the pair carried one twist only when the two achieved twists never differed by
more than this fraction of the largest twist."""


def policy_twists_figure(run: Run) -> F.Figure:
    """During ``cooperate``: desired vs non-cooperative vs cooperative object twists (linear components
    and the angular norm)."""
    log = run.plot_log
    mask = run.plot_mask("cooperate")
    t = log["t"][mask]
    fig, axes = F.new_figure(4, 1, 1.7)
    for row, ax in enumerate(axes):
        for key, label, colour, style, width in SOURCES:
            V = log[key][mask]
            y = V[:, 3 + row] if row < 3 else np.linalg.norm(V[:, :3], axis=1)
            ax.plot(t, y, color=colour, linestyle=style, linewidth=width, label=label)
        ylabel = f"object v_{'xyz'[row]} [m/s]" if row < 3 else "object |omega| [rad/s]"
        F.time_axes(ax, ylabel, [], xlabel=row == 3)
        F.finish(ax, ncol=4, loc="upper right")
    return fig


def achieved_figure(run: Run) -> F.Figure:
    """The two arms' achieved object twists apart: ``|J_WO_l qdot_l - J_WO_r qdot_r|`` [m/s] and
    [rad/s], and the link's speed factor of each agent."""
    log = run.plot_log
    fig, axes = F.new_figure(2, 1, 2.0)
    diff = log["V_WO_achieved_difference"]
    axes[0].plot(log["t"], np.linalg.norm(diff[:, 3:], axis=1), label="linear [m/s]")
    axes[0].plot(log["t"], np.linalg.norm(diff[:, :3], axis=1), label="angular [rad/s]", linestyle="--")
    F.time_axes(axes[0], "|left - right| [m/s, rad/s]", run.switches, xlabel=False)
    F.finish(axes[0])
    for arm in AGENTS:
        axes[1].plot(log["t"], log[f"speed_{arm}"], color=F.colour(arm), label=f"{arm} agent")
    F.time_axes(axes[1], "link speed factor [-]", run.switches)
    axes[1].set_ylim(-0.05, 1.1)
    F.finish(axes[1])
    return fig


def weights_figure(run: Run) -> F.Figure:
    """The broker's weights and how far the cooperative twist is from the desired one."""
    log = run.plot_log
    metrics = run.metrics["coop_differs_from_desired"]
    fig, axes = F.new_figure(2, 1, 2.0)
    for arm in AGENTS:
        axes[0].plot(log["t"], log[f"mu_{arm}"], color=F.colour(arm), label=f"mu_{arm}")
    F.time_axes(axes[0], "weight mu [m/s]", run.switches, xlabel=False)
    F.finish(axes[0])
    desired = log["V_WO_desired"]
    norm = np.linalg.norm(desired, axis=1)
    ok = norm > metrics["desired_floor"]
    for arm in AGENTS:
        gap = np.linalg.norm(log[f"V_WO_sent_{arm}"] - desired, axis=1)
        rel = np.full_like(gap, np.nan)
        rel[ok] = gap[ok] / norm[ok]
        axes[1].plot(log["t"], rel, color=F.colour(arm), label=f"sent {arm}")
    axes[1].axhline(
        metrics["fraction"], **F.THRESHOLD_STYLE, label=f"{100 * metrics['fraction']:g} % threshold"
    )
    F.time_axes(axes[1], "||sent - desired|| / ||desired|| [-]", run.switches)
    F.finish(axes[1])
    F.annotate_actions(axes[0], log["t"], run.switches, str(log["phase_names"][0]))
    return fig


def activations_figure(run: Run) -> F.Figure:
    """Each agent's total activations [-] (max over a task's rows)."""
    log = run.plot_log
    fig, axes = F.new_figure(2, 1, 2.0)
    for ax, arm in zip(axes, AGENTS, strict=True):
        h = run.sim.hierarchies[arm]
        for name in h.tasks:
            key = f"A/{arm}/{name}"
            if key in log and np.nanmax(log[key]) > 0.0:
                ax.plot(log["t"], np.max(log[key], axis=1), label=name)
        F.time_axes(ax, f"{arm} activation [-]", run.switches, xlabel=arm == "right")
        ax.set_ylim(-0.05, 1.1)
        F.finish(ax, ncol=3, loc="center left")
    F.annotate_actions(axes[0], log["t"], run.switches, str(log["phase_names"][0]))
    return fig


def link_figure(run: Run) -> F.Figure:
    """Age of the newest broker reply each agent holds [s], with the timeout."""
    log = run.plot_log
    fig, (ax,) = F.new_figure(1, 1, 2.0)
    for arm in AGENTS:
        ax.plot(log["t"], log[f"broker_age_s_{arm}"], label=f"{arm} agent")
    timeout = run.summary["scenario"]["cooperative"]["broker"]["timeout_s"]
    ax.axhline(timeout, **F.THRESHOLD_STYLE, label=f"timeout {timeout:g} s")
    F.time_axes(ax, "reply age [s]", run.switches)
    F.finish(ax)
    return fig


def run_context(run: Run, book: F.FigureBook, links) -> dict:
    key = run.name
    h = run.sim.hierarchies
    ctx = {
        "name": key,
        "what": WHAT.get(key, key),
        "description": run.summary["scenario"]["description"],
        "metrics": run.metrics,
        "run": run.summary["run"],
        "switches": run.switches,
        "scenario": run.summary["scenario"],
        "recording": links(run),
    }
    log = run.log
    coop = run.phase_mask("cooperate")
    if coop.any():
        desired = log["V_WO_desired"][coop]
        ctx["peak_desired_m_s"] = float(np.nanmax(np.linalg.norm(desired[:, 3:], axis=1)))
        achieved = run.metrics.get("achieved_twists", {})
        ctx["achieved"] = achieved
        ctx["one_twist"] = achieved.get("max_difference") is not None and achieved[
            "max_difference"
        ] <= ONE_TWIST_RELATIVE * max(achieved["max_twist"], 1e-9)
        ctx["one_twist_fraction"] = ONE_TWIST_RELATIVE
        ctx["safety_high"] = {
            arm: [
                r
                for r in run.metrics.get("safety_during_cooperate", {}).get(arm, [])
                if r["max_activation"] >= 0.5
            ]
            for arm in AGENTS
        }
        ctx["noncoop_gap_max"] = {
            arm: float(np.nanmax(np.linalg.norm(log[f"V_WO_noncoop_{arm}"][coop] - desired, axis=1)))
            for arm in AGENTS
        }
    figs = {
        "twists": (
            policy_twists_figure(run),
            "cooperate: desired, non-cooperative and cooperative object twists.",
        ),
        "achieved": (
            achieved_figure(run),
            "the two arms' achieved object twists apart, and each agent's link speed factor.",
        ),
        "weights": (
            weights_figure(run),
            "the broker's weights and the cooperative twist's gap to the desired one.",
        ),
        "grasp": (
            grasp_figure(run),
            "tool-to-tool distance and the change of the tools' relative pose since the grasp.",
        ),
        "joints": (
            joints_figure(run, {arm: h[arm].tasks["joint_limits"] for arm in AGENTS}),
            "joint positions, each joint's nearer limit (dashed) and buffer edge (dotted).",
        ),
        "activations": (activations_figure(run), "each agent's task activations (max over a task's rows)."),
        "heights": (
            heights_figure(run, h["left"].tasks["min_altitude"]),
            "tool heights and the minimum altitude.",
        ),
    }
    if run.summary["scenario"]["cooperative"]["broker"]["loss_probability"] > 0 or key == LOSSY:
        figs["link"] = (link_figure(run), "age of the newest broker reply of each agent, and the timeout.")
    ctx["figures"] = {
        k: book.add(f"fig-{key}-{k}", fig, f"{key}: {caption}") for k, (fig, caption) in figs.items()
    }
    ctx["parameters"] = parameter_table(
        run.scenario.cooperative,
        "cooperative.",
        f"{key}: the cooperation parameters as loaded.",
        f"tab-{key}-coop",
    )
    return ctx


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 3's template; ``available`` False gives the "not run" note."""
    present = [n for n in EXPECTED if n in runs]
    ctx: dict = {
        "available": bool(present),
        "expected": list(EXPECTED),
        "missing": [n for n in EXPECTED if n not in runs],
    }
    if not present:
        return ctx
    first = runs[present[0]]
    n_figures = len(book.figures)
    try:
        h = first.sim.hierarchies
        ctx["hierarchies"] = {
            arm: hierarchy_table(
                h[arm],
                f"Mission 3, {arm} agent: its unified hierarchy (from its controller).",
                f"tab-m3-hierarchy-{arm}",
            )
            for arm in AGENTS
        }
        ctx["tasks"] = task_table(
            h["left"], "Mission 3: each agent's task objects and their numbers.", "tab-m3-tasks"
        )
        ctx["switch_table"] = switch_table(
            first.sim.plan, "Mission 3: the action switches.", "tab-m3-switches"
        )
        ctx["cell"] = parameter_table(
            first.scenario.cell, "cell.", f"{first.name}: the cell parameters as loaded.", "tab-m3-cell"
        )
        ctx["runs"] = {n: run_context(runs[n], book, links) for n in present}
    except Exception as e:  # results written by another version of mission 3: say so, build the rest
        del book.figures[n_figures:]
        ctx = {**ctx, "available": False, "error": f"{type(e).__name__}: {e}"}
    return ctx
