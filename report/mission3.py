"""Mission 3's section (cooperative manipulation, Q1-Q2): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from controllers.missions.cooperative import COOP_TASK
from report import compare as C
from report import figures as F
from report.mission2 import joints_figure, limits_source
from report.results import Run
from report.tables import Table, switch_table, task_table, two_solve_hierarchy_table

NOMINAL, STRESS, LOSSY = "ex3", "ex3_stress", "ex3_lossy"
EXPECTED = (NOMINAL, STRESS, LOSSY)
SCREENSHOTS = [STRESS]
"""Runs whose scene is rendered at the key instants: ex3 looks as ex2 does (the same cell and bar; its
recording is linked), so only the stress run, where the arms stop short."""
SHOWN = {STRESS: [1, 2]}
"""The screenshots shown: ex3_stress at the grasp and at the end."""
AGENTS = ("left", "right")
WHAT = {NOMINAL: "nominal", STRESS: "stress", LOSSY: "lossy link"}
STAGES = (
    ("noncoop", "non-cooperative x_i (1st solve)"),
    ("sent", "feasible sent (broker)"),
    ("achieved", "achieved J_WO,i qdot_i (2nd solve)"),
)
"""The object twists of one step, side by side: the log key's middle part and the panel's title."""
ONE_TWIST_RELATIVE = C.AGREE_RELATIVE
"""The text says the pair carried one twist only when the two achieved twists never differed by
more than this fraction of the largest twist."""


def policy_twists_figure(run: Run) -> F.Figure:
    """During ``cooperate``, side by side: the non-cooperative, the feasible (sent) and the achieved
    object twists of each agent against the desired one, linear speed [m/s] on top and angular
    speed [rad/s] below; object_pose's ramp shaded."""
    log = run.plot_log
    mask = run.plot_mask("cooperate")
    t = log["t"][mask]
    ramp = ~C.active_mask(log, [f"A/{a}/object_pose" for a in AGENTS], mask)[mask]
    fig, axes = F.new_figure(2, len(STAGES), 1.3, legends=False, sharey=False)
    fig.subplots_adjust(right=1 - (F.RIGHT_IN + 1.25) / F.WIDTH_IN, wspace=0.5)
    for col, (stage, title) in enumerate(STAGES):
        for row, (rows, unit, sym) in enumerate(
            ((slice(3, 6), "m/s", "|v|"), (slice(0, 3), "rad/s", "|omega|"))
        ):
            ax = axes[row * len(STAGES) + col]
            desired = np.linalg.norm(log["V_WO_desired"][mask][:, rows], axis=1)
            ax.plot(t, desired, color=F.PALETTE["desired"], linewidth=1.8, label="desired")
            for arm, style in zip(AGENTS, ("--", ":"), strict=True):
                V = np.linalg.norm(log[f"V_WO_{stage}_{arm}"][mask][:, rows], axis=1)
                ax.plot(t, V, color=F.colour(arm), linestyle=style, linewidth=1.3, label=f"{arm} agent")
            if ramp.any():
                ax.axvspan(t[ramp][0], t[ramp][-1], color="0.85", zorder=0)
            if row == 0:
                ax.set_title(title, fontsize=7, loc="left", pad=2)
            ax.set_ylabel(f"object {sym} [{unit}]", fontsize=7)
            ax.tick_params(labelsize=6.5)
            ax.grid(True, linewidth=0.3)
            if row == 1:
                ax.set_xlabel("time t [s]", fontsize=7)
    F.finish(axes[len(STAGES) - 1])
    return fig


def activations_figure(run: Run) -> F.Figure:
    """Each agent's total activations [-] (max over a task's rows), one small panel per task: a row of
    panels per agent."""
    log = run.plot_log
    series = {}
    for arm in AGENTS:
        for name in run.task_names(arm):
            if f"A/{arm}/{name}" in log:
                series[f"{arm}/{name}"] = np.nanmax(log[f"A/{arm}/{name}"], axis=1)
    ncols = max(len(run.task_names(arm)) for arm in AGENTS)
    return F.small_multiples(log["t"], series, "A [-]", run.switches, ncols=ncols, row_in=0.55)


def link_figure(run: Run) -> F.Figure:
    """Age of the newest broker reply each agent holds [s] with the timeout, and the link's speed
    factor of each agent [-]."""
    log = run.plot_log
    fig, axes = F.new_figure(2, 1, 1.15)
    for arm in AGENTS:
        axes[0].plot(log["t"], log[f"broker_age_s_{arm}"], color=F.colour(arm), label=f"{arm} agent")
        axes[1].plot(log["t"], log[f"speed_{arm}"], color=F.colour(arm), label=f"{arm} agent")
    timeout = run.summary["scenario"]["cooperative"]["broker"]["timeout_s"]
    axes[0].axhline(timeout, **F.THRESHOLD_STYLE, label=f"timeout {timeout:g} s")
    F.time_axes(axes[0], "reply age [s]", run.switches, xlabel=False)
    F.time_axes(axes[1], "link speed factor [-]", run.switches)
    axes[1].set_ylim(-0.05, 1.1)
    for ax in axes:
        F.finish(ax)
    return fig


def _numbers(run: Run) -> dict:
    """What the text quotes of one run, from summary.json and the full log. Every twist is compared
    with the desired one only where both agents' ``object_pose`` is fully active (after its ramp into
    ``cooperate``); the achieved twists with the sent ones and with each other over all of it."""
    key = run.name
    log = run.log
    dt = run.summary["scenario"]["dt_s"]
    ctx = {
        "name": key,
        "what": WHAT.get(key, key),
        "description": run.summary["scenario"]["description"],
        "metrics": run.metrics,
        "run": run.summary["run"],
        "switches": run.switches,
        "scenario": run.summary["scenario"],
        "lossy": run.summary["scenario"]["cooperative"]["broker"]["loss_probability"] > 0 or key == LOSSY,
    }
    coop = run.phase_mask("cooperate")
    if coop.any():
        active = C.active_mask(log, [f"A/{a}/object_pose" for a in AGENTS], coop)
        desired = log["V_WO_desired"]
        ctx["cooperate_s"] = float(np.sum(coop) * dt)
        ctx["ramp_s"] = C.ramp_s(log, coop, active)
        r = run.summary["scenario"]["cell"]["object_length_m"] / 2
        ctx["radius_m"] = r
        ctx["gaps"] = {
            stage: {arm: C.twist_gap(log[f"V_WO_{stage}_{arm}"], desired, active, dt, r) for arm in AGENTS}
            for stage, _ in STAGES
        }
        ctx["tracking"] = {
            arm: C.twist_gap(log[f"V_WO_achieved_{arm}"], log[f"V_WO_sent_{arm}"], coop, dt, r)
            for arm in AGENTS
        }
        ctx["pair"] = C.twist_gap(log["V_WO_achieved_right"], log["V_WO_achieved_left"], coop, dt, r)
        ctx["one_twist"] = bool(ctx["pair"]["agree"])
        ctx["one_twist_fraction"] = ONE_TWIST_RELATIVE
        ctx["coop_agrees"] = all(g["agree"] for g in ctx["gaps"]["sent"].values())
        ctx["safety_high"] = {
            arm: [
                r
                for r in run.metrics.get("safety_during_cooperate", {}).get(arm, [])
                if r["max_activation"] >= 0.5
            ]
            for arm in AGENTS
        }
    return ctx


def twists_table(runs_ctx: dict) -> Table:
    """Q1's twists side by side: per run and agent, the largest gap to the desired twist of the
    non-cooperative, the sent and the achieved object twists after the ramp [m/s; rad/s]."""

    def cell(g):
        if g["linear_m_s"] is None:
            return "n/a"
        return f"{g['linear_m_s']:.2e} m/s; {g['angular_rad_s']:.2e} rad/s"

    rows = []
    for name, r in runs_ctx.items():
        if "gaps" not in r:
            continue
        for arm in AGENTS:
            peak = r["gaps"]["sent"][arm]
            rows.append(
                (
                    f"{name}, {arm}",
                    "n/a" if peak["peak_linear_m_s"] is None else f"{peak['peak_linear_m_s']:.3g} m/s",
                    *(cell(r["gaps"][stage][arm]) for stage, _ in STAGES),
                )
            )
    return Table(
        ("run, agent", "desired peak", *(f"{title} - desired" for _, title in STAGES)),
        tuple(rows),
        "Mission 3: the largest gap of each agent's object twists to the desired one over cooperate after "
        f"object_pose's ramp (activation >= {C.FULLY_ACTIVE:g} on both agents), linear and angular parts.",
        "tab-m3-twists",
    )


def numbers(runs: dict[str, Run]) -> dict:
    """Every number and table mission 3's text prints, from the results alone (no figure): the
    tests call this. ``available`` False when no run of mission 3 is present."""
    present = [n for n in EXPECTED if n in runs]
    ctx: dict = {
        "available": bool(present),
        "expected": list(EXPECTED),
        "missing": [n for n in EXPECTED if n not in runs],
    }
    if not present:
        return ctx
    first = runs[present[0]]
    h = first.sim.hierarchies
    tables = {
        arm: two_solve_hierarchy_table(
            h[arm],
            COOP_TASK,
            f"Mission 3: the unified hierarchy of {'each agent' if arm == 'both' else f'the {arm} agent'} "
            "(from its controller), with the two solves of every step in the actions holding the "
            "cooperative twist.",
            "tab-m3-hierarchy",
        )
        for arm in AGENTS
    }
    if tables["left"].rows == tables["right"].rows:
        ctx["hierarchies"] = {
            "both": two_solve_hierarchy_table(
                h["left"],
                COOP_TASK,
                "Mission 3: the unified hierarchy of each agent (both agents run this one over their own 7 "
                "joints; from their controllers), with the two solves of every step in the actions holding "
                "the cooperative twist.",
                "tab-m3-hierarchy",
            )
        }
    else:
        ctx["hierarchies"] = {
            arm: Table(t.header, t.rows, t.caption, f"tab-m3-hierarchy-{arm}") for arm, t in tables.items()
        }
    ctx["tasks"] = task_table(
        h["left"], "Mission 3: each agent's task objects and their numbers.", "tab-m3-tasks"
    )
    ctx["switch_table"] = switch_table(first.sim.plan, "Mission 3: the action switches.", "tab-m3-switches")
    ctx["fully_active"] = C.FULLY_ACTIVE
    ctx["agree_relative"] = C.AGREE_RELATIVE
    ctx["runs"] = {n: _numbers(runs[n]) for n in present}
    ctx["twists_table"] = twists_table(ctx["runs"])
    return ctx


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 3's template: ``numbers`` and the figures; ``available`` False gives
    the "not run" note."""
    if not any(n in runs for n in EXPECTED):
        return numbers(runs)
    n_figures = len(book.figures)
    try:
        ctx = numbers(runs)
        with_gaps = [n for n in ctx["runs"] if "gaps" in ctx["runs"][n]]
        q1 = STRESS if STRESS in with_gaps else (with_gaps[0] if with_gaps else None)
        acting = STRESS if STRESS in ctx["runs"] else next(iter(ctx["runs"]))
        for name, rc in ctx["runs"].items():
            run = runs[name]
            figs = {}
            if name == q1:  # one run's twists side by side (Q1); the table has every run's
                figs["twists"] = (
                    policy_twists_figure(run),
                    "cooperate, side by side: each agent's non-cooperative, feasible (sent) and achieved "
                    "object twist against the desired one; grey: object_pose's ramp.",
                )
            if name == acting:  # where the safety tasks act (the stress run when present)
                figs["activations"] = (
                    activations_figure(run),
                    "each agent's task activations (max over a task's rows), one panel each.",
                )
            if name == STRESS:
                # the limit tasks' numbers: from ex3's diagram when the two runs' limit numbers agree
                h = limits_source(run, runs.get(NOMINAL)).sim.hierarchies
                figs["joints"] = (
                    joints_figure(
                        run,
                        {arm: h[arm].tasks["joint_limits"] for arm in AGENTS},
                        {arm: f"A/{arm}/joint_limits" for arm in AGENTS},
                    ),
                    "the joints whose limit task activates, with the nearer limit (dashed) and buffer edge "
                    "(dotted).",
                )
            if rc["lossy"]:
                figs["link"] = (
                    link_figure(run),
                    "age of the newest broker reply of each agent, and the timeout.",
                )
            rc["figures"] = {k: book.add(f"fig-{name}-{k}", f, f"{name}: {c}") for k, (f, c) in figs.items()}
            rc["recording"] = links(run)
        ctx["q1_figure"] = ctx["runs"][q1]["figures"]["twists"] if q1 else None
    except Exception as e:  # results written by another version of mission 3: say so, build the rest
        del book.figures[n_figures:]
        ctx = {
            "available": False,
            "expected": list(EXPECTED),
            "missing": [n for n in EXPECTED if n not in runs],
            "error": f"{type(e).__name__}: {e}",
        }
    return ctx
