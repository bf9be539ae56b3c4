"""Mission 2's section (bimanual manipulation, Q1-Q4): its figures and the numbers its text quotes."""

from __future__ import annotations

import numpy as np

from controllers.snapshot import Snapshot
from report import compare as C
from report import figures as F
from report.results import Run
from report.tables import hierarchy_table, switch_table, task_table

NOMINAL, STRESS = "ex2", "ex2_stress"
ARMS = ("left", "right")
EQUALITY_TASKS = ("tool_pose_left", "rigid_grasp", "object_pose", "stop")

SCREENSHOTS = [NOMINAL, STRESS]
"""Runs whose scene is rendered at the key instants."""
SHOWN = {NOMINAL: [0, 1, 2], STRESS: [2]}
"""The screenshots shown: ex2 at its start, at the grasp and at the goal; ex2_stress at its goal."""


def _active_joints(log: dict, key: str, q: np.ndarray, task) -> list[int]:
    """The joints whose limit row activates (above 1e-3) in the run; if none, the one nearest a limit."""
    A = log[key]
    active = [int(j) for j in np.flatnonzero(np.nanmax(A, axis=0) > 1e-3)]
    if active:
        return active
    margin = np.minimum(q - task.q_min, task.q_max - q).min(axis=0)
    return [int(np.argmin(margin))]


def limits_source(run: Run, built: Run | None) -> Run:
    """The run whose rebuilt diagram gives ``run``'s joint-limit tasks: ``built`` (a diagram the report
    rebuilt already) when both runs have the same joint-limit numbers (the limits are the robot's; the
    scenario sets buffer, gain, saturation and aim), else ``run`` itself (its diagram rebuilt)."""
    if built is None:
        return run
    limits = [r.summary["scenario"]["cell"]["joint_limits"] for r in (run, built)]
    return built if limits[0] == limits[1] and run.mission == built.mission else run


def joints_figure(run: Run, limit_tasks: dict | None = None, activation_keys: dict | None = None) -> F.Figure:
    """Per arm, the joints whose limit task activates (else the one nearest a limit) [rad], each
    with its nearer limit (dashed) and buffer edge (dotted), in the arm's colour family
    (``limit_tasks``: arm -> its JointLimitsTask; ``activation_keys``: arm -> its ``A/`` log key;
    default mission 2's)."""
    log = run.plot_log
    if limit_tasks is None:
        h = run.sim.hierarchies["tpik"]
        limit_tasks = {arm: h.tasks[f"joint_limits_{arm}"] for arm in ARMS}
    keys = activation_keys or {arm: f"A/joint_limits_{arm}" for arm in ARMS}
    fig, axes = F.new_figure(2, 1, 1.2)
    for ax, arm in zip(axes, ARMS, strict=True):
        task = limit_tasks[arm]
        q = log[f"q_{arm}"]
        for j in _active_joints(run.log, keys[arm], run.log[f"q_{arm}"], task):
            (line,) = ax.plot(log["t"], q[:, j], linewidth=1.1, label=f"{arm} q{j + 1}")
            near_max = np.max(q[:, j]) - task.q_mid[j] > task.q_mid[j] - np.min(q[:, j])
            limit = task.q_max[j] if near_max else task.q_min[j]
            edge = limit - task.buffer if near_max else limit + task.buffer
            ax.axhline(limit, color=line.get_color(), linestyle="--", linewidth=0.8, label=f"q{j + 1} limit")
            ax.axhline(edge, color=line.get_color(), linestyle=":", linewidth=0.7)
        F.time_axes(ax, f"{arm} arm q [rad]", run.switches, xlabel=arm == "right")
        F.finish(ax)
    F.annotate_actions(axes[0], log["t"], run.switches, str(log["phase_names"][0]))
    return fig


def _limit_tasks(run: Run) -> dict:
    h = run.sim.hierarchies["tpik"]
    return {arm: h.tasks[f"joint_limits_{arm}"] for arm in ARMS}


def activations_figure(run: Run) -> F.Figure:
    """Total activations (internal x transition) [-] of every task, one small panel each (a
    multi-row task: its largest row)."""
    log = run.plot_log
    series = {
        name: np.nanmax(log[f"A/{name}"], axis=1)
        for name in run.task_names()
        if f"A/{name}" in log
    }
    return F.small_multiples(log["t"], series, "A [-]", run.switches, ncols=4, row_in=0.5)


def heights_figure(run: Run, task=None) -> F.Figure:
    """Tool heights above the table [m] with the minimum-altitude threshold and its buffer
    (``task``: a MinAltitudeTask; default mission 2's left one, both arms share its numbers)."""
    log = run.plot_log
    if task is None:
        ma = run.summary["scenario"]["cell"]["min_altitude"]
        h_min, buffer = ma["h_min_m"], ma["buffer_m"]
    else:
        h_min, buffer = task.h_min, task.buffer
    fig, (ax,) = F.new_figure(1, 1, 1.5)
    for arm in ARMS:
        ax.plot(log["t"], log[f"tool_height_{arm}_m"], color=F.colour(arm), label=f"tool {arm}")
    ax.axhline(h_min, **F.THRESHOLD_STYLE, label=f"h_min = {h_min:g} m")
    ax.axhline(h_min + buffer, **F.BUFFER_STYLE, label=f"h_min + buffer = {h_min + buffer:g} m")
    F.time_axes(ax, "tool height h [m]", run.switches)
    F.finish(ax)
    F.annotate_actions(ax, log["t"], run.switches, str(log["phase_names"][0]))
    return fig


TWIST_SOURCES = (
    ("V_WO_desired", "desired (object_pose's reference)", F.PALETTE["desired"], "-", 1.8),
    ("V_WO", "carried by the left tool", F.PALETTE["left"], "--", 1.1),
    ("V_WO_right", "carried by the right tool", F.PALETTE["right"], ":", 1.3),
)
"""Mission 2's object twists: log key, legend, colour, line style, width."""


def twists_figure(
    run: Run, action: str = "carry", sources=TWIST_SOURCES, ramp_key="A/object_pose"
) -> F.Figure:
    """During ``action``: the object twists of ``sources`` (desired vs achieved), one panel per
    component (angular row on top, linear below); the ramp of ``ramp_key`` (activation below
    ``FULLY_ACTIVE``) shaded."""
    log = run.plot_log
    mask = run.plot_mask(action)
    t = log["t"][mask]
    fig, axes = F.new_figure(2, 3, 1.35, legends=False, sharey=False)
    fig.subplots_adjust(right=1 - (F.RIGHT_IN + 1.45) / F.WIDTH_IN, wspace=0.55)
    ramp = ~C.active_mask(log, ramp_key, mask)[mask] if ramp_key in log else np.zeros(len(t), bool)
    for i, ax in enumerate(axes):
        sym, unit = ("omega", "rad/s") if i < 3 else ("v", "m/s")
        for key, label, colour, style, width in sources:
            ax.plot(t, log[key][mask][:, i], color=colour, linestyle=style, linewidth=width, label=label)
        if ramp.any():
            ax.axvspan(t[ramp][0], t[ramp][-1], color="0.85", zorder=0)
        ax.set_title(f"{sym}_{'xyz'[i % 3]}", fontsize=7.5, loc="left", pad=2)
        ax.set_ylabel(f"object {sym} [{unit}]", fontsize=7.5)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.3)
        if i >= 3:
            ax.set_xlabel("time t [s]", fontsize=7.5)
    F.finish(axes[2])
    return fig


def grasp_figure(run: Run) -> F.Figure:
    """Tool-to-tool distance [m] over the run, and the rigid-grasp error since the grasp."""
    log = run.plot_log
    t = log["t"]
    fig, axes = F.new_figure(2, 1, 1.3)
    axes[0].plot(t, log["tool_distance_m"], label="tool-to-tool distance")
    length = run.summary["scenario"]["cell"]["object_length_m"]
    axes[0].axhline(length, **F.THRESHOLD_STYLE, label=f"object length {length:g} m")
    F.time_axes(axes[0], "distance [m]", run.switches, xlabel=False)
    F.finish(axes[0])
    ok = np.isfinite(log["rigid_error_m"])
    axes[1].semilogy(t[ok], np.maximum(log["rigid_error_m"][ok], 1e-12), label="position change [m]")
    axes[1].semilogy(t[ok], np.maximum(log["rigid_error_rad"][ok], 1e-12), label="orientation change [rad]")
    F.time_axes(axes[1], "pose change [m], [rad]", run.switches)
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
    fig, axes = F.new_figure(1, 2, 1.6, sharex=False)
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
    """What the text quotes of one run, from summary.json and the full log. The object twist is
    compared with the desired one only where ``object_pose`` is fully active (after its ramp into
    ``carry``): during the ramp the solver follows ``A * xdot``, not ``xdot``."""
    log, m = run.log, run.metrics
    dt = run.summary["scenario"]["dt_s"]
    carry = run.phase_mask("carry")
    d = {
        "name": run.name,
        "description": run.summary["scenario"]["description"],
        "metrics": m,
        "run": run.summary["run"],
        "switches": run.switches,
        "scenario": run.summary["scenario"],
        "safety_high": [r for r in m.get("safety_during_carry", []) if r["max_activation"] >= 0.5],
    }
    if carry.any():
        active = C.active_mask(log, "A/object_pose", carry)
        desired = log["V_WO_desired"]
        d["carry_s"] = float(np.sum(carry) * dt)
        d["ramp_s"] = C.ramp_s(log, carry, active)
        r = run.summary["scenario"]["cell"]["object_length_m"] / 2
        d["radius_m"] = r
        d["twist_gap"] = {
            key: C.twist_gap(log[key], desired, active, dt, r) for key in ("V_WO", "V_WO_right")
        }
        d["tools_apart"] = C.twist_gap(log["V_WO_right"], log["V_WO"], carry, dt, r)
        d["agree"] = all(g["agree"] for g in d["twist_gap"].values())
        dist = log["tool_distance_m"][carry]
        d["tool_distance_span_m"] = float(np.max(dist) - np.min(dist))
        d["tool_distance_mean_m"] = float(np.mean(dist))
    return d


def numbers(runs: dict[str, Run]) -> dict:
    """Every number and table mission 2's text prints, from the results alone (no figure): the
    tests call this. ``available`` False when neither run is present."""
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
    ctx["n_dof"] = 14
    ctx["fully_active"] = C.FULLY_ACTIVE
    ctx["agree_relative"] = C.AGREE_RELATIVE
    ctx["runs"] = {}
    for name, run, what in ((NOMINAL, nominal, "nominal"), (STRESS, stress, "stress")):
        if run is not None:
            ctx["runs"][name] = {**_numbers(run), "what": what}
    ctx["nominal"] = ctx["runs"].get(NOMINAL)
    ctx["stress"] = ctx["runs"].get(STRESS)
    return ctx


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of mission 2's template: ``numbers`` and the figures; ``available`` False gives
    the "not run" note."""
    ctx = numbers(runs)
    if not ctx["available"]:
        return ctx
    first = runs.get(NOMINAL) or runs[STRESS]
    ctx["jl_curve"] = book.add(
        "fig-m2-jl-curve",
        joint_limit_curve_figure(first),
        "The joint-limit task of left q4 evaluated over its range: activation (left) and reference (right).",
    )
    for name, rc in ctx["runs"].items():
        run = runs[name]
        figs = {}
        if name == NOMINAL or NOMINAL not in ctx["runs"]:  # the stress run's twists: its numbers only
            figs["twists"] = (
                twists_figure(run),
                "carry: the desired object twist and the object twist as carried by the left and the "
                "right tool, one panel per component; grey: object_pose's ramp (activation below "
                f"{C.FULLY_ACTIVE:g}).",
            )
            figs["activations"] = (
                activations_figure(run),
                "total activations (internal x action transition) of every task, one panel each "
                "(joint limits: the largest row of each arm).",
            )
        if name == NOMINAL:
            figs["grasp"] = (
                grasp_figure(run),
                "tool-to-tool distance and the change of the tools' relative pose since the grasp.",
            )
        else:
            figs["joints"] = (
                joints_figure(run, _limit_tasks(limits_source(run, runs.get(NOMINAL)))),
                "the joints whose limit task activates, each with its nearer datasheet limit (dashed) and "
                "buffer edge (dotted).",
            )
            figs["heights"] = (
                heights_figure(run),
                "tool heights above the table with the minimum-altitude threshold and buffer.",
            )
        rc["figures"] = {k: book.add(f"fig-{name}-{k}", f, f"{name}: {c}") for k, (f, c) in figs.items()}
        rc["recording"] = links(run)
    return ctx
