"""Mission 2's section (bimanual manipulation, Q1-Q4): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from controllers.snapshot import Snapshot
from report import figures as F
from report.results import Run
from report.tables import hierarchy_table, parameter_table, switch_table, task_table

NOMINAL, STRESS = "ex2", "ex2_stress"
ARMS = ("left", "right")
EQUALITY_TASKS = ("tool_pose_left", "rigid_grasp", "object_pose", "stop")

SCREENSHOTS = [NOMINAL, STRESS]
"""Runs whose scene is rendered at the key instants."""


def joints_figure(run: Run, limit_tasks: dict | None = None) -> F.Figure:
    """Joint positions of both arms [rad], each joint's nearer limit and buffer edge dashed
    (``limit_tasks``: arm -> its JointLimitsTask; default mission 2's)."""
    log = run.plot_log
    if limit_tasks is None:
        h = run.sim.hierarchies["tpik"]
        limit_tasks = {arm: h.tasks[f"joint_limits_{arm}"] for arm in ARMS}
    fig, axes = F.new_figure(2, 1, 2.4)
    for ax, arm in zip(axes, ARMS, strict=True):
        task = limit_tasks[arm]
        q = log[f"q_{arm}"]
        for j in range(q.shape[1]):
            (line,) = ax.plot(log["t"], q[:, j], linewidth=1.1, label=f"q{j + 1}")
            near_max = np.max(q[:, j]) - task.q_mid[j] > task.q_mid[j] - np.min(q[:, j])
            limit = task.q_max[j] if near_max else task.q_min[j]
            edge = limit - task.buffer if near_max else limit + task.buffer
            ax.axhline(
                limit,
                color=line.get_color(),
                linestyle="--",
                linewidth=0.8,
                label="nearer limit" if j == 0 else None,
            )
            ax.axhline(
                edge,
                color=line.get_color(),
                linestyle=":",
                linewidth=0.7,
                label=f"buffer edge ({task.buffer:g} rad)" if j == 0 else None,
            )
        F.time_axes(ax, f"{arm} arm q [rad]", run.switches, xlabel=arm == "right")
        F.finish(ax, ncol=5, loc="upper left")
    F.annotate_actions(axes[0], log["t"], run.switches, str(log["phase_names"][0]))
    return fig


def activations_figure(run: Run) -> F.Figure:
    """Total activations (internal x transition) [-]: the equality tasks' transitions, the joint-limit
    rows that ever activate, minimum altitude."""
    log, h = run.plot_log, run.sim.hierarchies["tpik"]
    t = log["t"]
    fig, axes = F.new_figure(3, 1, 1.9)
    for name in EQUALITY_TASKS:
        key = f"A/{name}"
        if key in log:
            kind = h.tasks[name].kind.value
            axes[0].plot(t, log[key][:, 0], label=f"{name} ({kind})")
    F.time_axes(axes[0], "activation [-]", run.switches, xlabel=False)
    axes[0].set_title(
        "equality and constraint tasks (tool_pose_right as tool_pose_left)", fontsize=8, loc="left"
    )
    for arm in ARMS:
        A = log[f"A/joint_limits_{arm}"]
        labels = h.tasks[f"joint_limits_{arm}"].row_labels
        axes[1].plot(t, A.max(axis=1), linewidth=1.6, alpha=0.5, label=f"{arm}: max over joints")
        for j in np.flatnonzero(A.max(axis=0) > 1e-3):
            axes[1].plot(t, A[:, j], linewidth=0.9, label=labels[j])
    F.time_axes(axes[1], "joint limits [-]", run.switches, xlabel=False)
    for arm in ARMS:
        axes[2].plot(t, log[f"A/min_altitude_{arm}"][:, 0], label=f"min_altitude_{arm}")
    F.time_axes(axes[2], "min altitude [-]", run.switches)
    for ax in axes:
        ax.set_ylim(-0.05, 1.1)
        F.finish(ax, ncol=3, loc="center left")
    F.annotate_actions(axes[0], t, run.switches, str(log["phase_names"][0]))
    return fig


def heights_figure(run: Run, task=None) -> F.Figure:
    """Tool heights above the table [m] with the minimum-altitude threshold and its buffer
    (``task``: a MinAltitudeTask; default mission 2's left one, both arms share its numbers)."""
    log = run.plot_log
    task = task or run.sim.hierarchies["tpik"].tasks["min_altitude_left"]
    fig, (ax,) = F.new_figure(1, 1, 2.3)
    for arm in ARMS:
        ax.plot(log["t"], log[f"tool_height_{arm}_m"], label=f"tool {arm}")
    ax.axhline(task.h_min, **F.THRESHOLD_STYLE, label=f"h_min = {task.h_min:g} m")
    ax.axhline(
        task.h_min + task.buffer, **F.BUFFER_STYLE, label=f"h_min + buffer = {task.h_min + task.buffer:g} m"
    )
    F.time_axes(ax, "tool height h [m]", run.switches)
    F.finish(ax, ncol=2)
    F.annotate_actions(ax, log["t"], run.switches, str(log["phase_names"][0]))
    return fig


TWIST_SOURCES = (
    ("V_WO_desired", "desired", "-", 2.2),
    ("V_WO", "via left tool", "--", 1.2),
    ("V_WO_right", "via right tool", ":", 1.2),
)
"""Mission 2's object twists: log key, legend, line style, width."""


def twists_figure(run: Run, action: str = "carry", sources=TWIST_SOURCES) -> F.Figure:
    """During ``action``: the object twists of ``sources`` (desired vs achieved), by component."""
    log = run.plot_log
    carry = run.plot_mask(action)
    t = log["t"][carry]
    fig, axes = F.new_figure(2, 1, 2.4)
    for ax, rows, unit, sym in ((axes[0], slice(0, 3), "rad/s", "omega"), (axes[1], slice(3, 6), "m/s", "v")):
        for key, what, style, width in sources:
            V = log[key][carry][:, rows]
            for c, colour in enumerate(F.COMPONENT_COLOURS):
                ax.plot(
                    t,
                    V[:, c],
                    color=colour,
                    linestyle=style,
                    linewidth=width,
                    alpha=0.9,
                    label=f"{sym}_{'xyz'[c]} {what}",
                )
        F.time_axes(ax, f"object {sym} [{unit}]", [], xlabel=ax is axes[1])
        F.finish(ax, ncol=3)
    return fig


def grasp_figure(run: Run) -> F.Figure:
    """Tool-to-tool distance [m] over the run, and the rigid-grasp error since the grasp."""
    log = run.plot_log
    t = log["t"]
    fig, axes = F.new_figure(2, 1, 2.2)
    axes[0].plot(t, log["tool_distance_m"], label="tool-to-tool distance")
    length = run.summary["scenario"]["cell"]["object_length_m"]
    axes[0].axhline(length, **F.THRESHOLD_STYLE, label=f"object length {length:g} m")
    F.time_axes(axes[0], "distance [m]", run.switches, xlabel=False)
    F.finish(axes[0])
    ok = np.isfinite(log["rigid_error_m"])
    axes[1].semilogy(t[ok], np.maximum(log["rigid_error_m"][ok], 1e-12), label="position change [m]")
    axes[1].semilogy(t[ok], np.maximum(log["rigid_error_rad"][ok], 1e-12), label="orientation change [rad]")
    F.time_axes(axes[1], "relative pose change [m], [rad]", run.switches)
    F.finish(axes[1])
    F.annotate_actions(axes[0], t, run.switches, str(log["phase_names"][0]))
    return fig


def joint_limit_curve_figure(run: Run, arm: str = "left", joint: int = 3) -> F.Figure:
    """The real joint-limit task evaluated over a sweep of one joint: activation and reference."""
    task = run.sim.hierarchies["tpik"].tasks[f"joint_limits_{arm}"]
    base = np.asarray(run.summary["scenario"]["cell"][f"q0_{arm}_rad"], dtype=float)
    offset = 0 if arm == "left" else 7
    qs = np.linspace(task.q_min[joint] - 0.05, task.q_max[joint] + 0.05, 600)
    a, xdot = [], []
    for qj in qs:
        q = np.concatenate([base, base])
        q[offset + joint] = qj
        v = task.evaluate(Snapshot(0.0, 14, q))
        a.append(v.a[joint])
        xdot.append(v.xdot[joint])
    fig, axes = F.new_figure(1, 2, 2.3, sharex=False)
    axes[0].plot(qs, a, label="activation a")
    axes[1].plot(qs, xdot, color="tab:purple", label="reference")
    for ax in axes:
        ax.axvline(task.q_min[joint], **F.THRESHOLD_STYLE, label="limits")
        ax.axvline(task.q_max[joint], **F.THRESHOLD_STYLE)
        ax.axvline(
            task.q_min[joint] + task.buffer, **F.BUFFER_STYLE, label=f"buffer edges ({task.buffer:g} rad)"
        )
        ax.axvline(task.q_max[joint] - task.buffer, **F.BUFFER_STYLE)
        ax.axvline(task.q_mid[joint], color="tab:olive", linewidth=0.8, label="middle (q_max + q_min)/2")
        ax.set_xlabel(f"{arm} q{joint + 1} [rad]")
        ax.grid(True, linewidth=0.3)
        F.finish(ax)
    axes[0].set_ylabel("activation [-]")
    axes[1].set_ylabel("reference [rad/s]")
    return fig


def _numbers(run: Run) -> dict:
    """What the text quotes, from summary.json and the log."""
    log, m = run.log, run.metrics
    carry = run.phase_mask("carry")
    d = {
        "metrics": m,
        "run": run.summary["run"],
        "switches": run.switches,
        "scenario": run.summary["scenario"],
    }
    if carry.any():
        desired = log["V_WO_desired"][carry]
        err = {}
        for key in ("V_WO", "V_WO_right"):
            diff = log[key][carry] - desired
            err[key] = {  # nanmax: a row where the task was not evaluated holds NaN
                "angular": float(np.nanmax(np.linalg.norm(diff[:, :3], axis=1))),
                "linear": float(np.nanmax(np.linalg.norm(diff[:, 3:], axis=1))),
            }
        d["twist_gap"] = err
        d["peak_desired_linear_m_s"] = float(np.nanmax(np.linalg.norm(desired[:, 3:], axis=1)))
        dist = log["tool_distance_m"][carry]
        d["tool_distance_span_m"] = float(np.max(dist) - np.min(dist))
        d["tool_distance_mean_m"] = float(np.mean(dist))
    return d


def run_context(run: Run, book: F.FigureBook, what: str) -> dict:
    key = run.name
    ctx = _numbers(run)
    ctx["name"] = run.name
    ctx["description"] = run.summary["scenario"]["description"]
    ctx["figures"] = {
        "joints": book.add(
            f"fig-{key}-joints",
            joints_figure(run),
            f"{key}: joint positions of both arms, each joint's nearer datasheet limit (dashed) "
            "and buffer edge (dotted).",
        ),
        "activations": book.add(
            f"fig-{key}-activations",
            activations_figure(run),
            f"{key}: total activations (internal x action transition) of the tasks.",
        ),
        "heights": book.add(
            f"fig-{key}-heights",
            heights_figure(run),
            f"{key}: tool heights above the table with the minimum-altitude threshold and buffer.",
        ),
        "twists": book.add(
            f"fig-{key}-twists",
            twists_figure(run),
            f"{key}, carry: desired object twist vs the object twist as carried by the left and right tools.",
        ),
        "grasp": book.add(
            f"fig-{key}-grasp",
            grasp_figure(run),
            f"{key}: tool-to-tool distance and the change of the tools' relative pose since the grasp.",
        ),
    }
    ctx["what"] = what
    return ctx


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 2's template; ``available`` False gives the "not run" note."""
    nominal, stress = runs.get(NOMINAL), runs.get(STRESS)
    ctx: dict = {
        "available": nominal is not None or stress is not None,
        "expected": [NOMINAL, STRESS],
        "missing": [n for n in (NOMINAL, STRESS) if n not in runs],
    }
    if not ctx["available"]:
        return ctx
    first = nominal or stress
    h = first.sim.hierarchies["tpik"]
    ctx["hierarchy"] = hierarchy_table(
        h,
        "Mission 2: the unified hierarchy (from the controller); tasks on one number share a priority level.",
        "tab-m2-hierarchy",
    )
    ctx["tasks"] = task_table(
        h,
        "Mission 2: the task objects and their numbers (gains, thresholds, buffers, saturations).",
        "tab-m2-tasks",
    )
    ctx["switch_table"] = switch_table(first.sim.plan, "Mission 2: the action switches.", "tab-m2-switches")
    ctx["jl_curve"] = book.add(
        "fig-m2-jl-curve",
        joint_limit_curve_figure(first),
        "The joint-limit task of left q4 evaluated over its range: activation (left) and reference (right).",
    )
    ctx["n_dof"] = 14
    runs_ctx = {}
    for name, run, what in ((NOMINAL, nominal, "nominal"), (STRESS, stress, "stress")):
        if run is not None:
            rc = run_context(run, book, what)
            rc["parameters"] = parameter_table(
                run.scenario.cell,
                "cell.",
                f"{name}: the cell parameters as loaded.",
                f"tab-{name}-parameters",
            )
            rc["recording"] = links(run)
            runs_ctx[name] = rc
    ctx["runs"] = runs_ctx
    ctx["nominal"] = runs_ctx.get(NOMINAL)
    ctx["stress"] = runs_ctx.get(STRESS)
    return ctx
