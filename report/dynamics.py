"""The report's section "Kinematic vs dynamic": missions 2 and 3 on both cells, side by side."""

from __future__ import annotations

import numpy as np

from report import figures as F
from report.results import Run
from report.tables import Table

PAIRS = {"mission2": ("ex2", "ex2_dynamic", "carry"), "mission3": ("ex3", "ex3_dynamic", "cooperate")}
"""Per mission: the kinematic run, the dynamic run, the phase the bar is carried in."""
ARMS = ("left", "right")
TRACKING_BOUND_RAD = 5e-3
"""The joint tracking error the dynamic runs must stay within [rad]."""
MODE_STYLE = {"kinematic": "-", "dynamic": "--"}


def paths_figure(kin: Run, dyn: Run) -> F.Figure:
    """Both tools' paths in the top (x, y) and side (x, z) views, kinematic solid, dynamic dashed, and the
    bar (kinematic: carried by the left tool; dynamic: the measured body)."""
    fig, axes = F.new_figure(1, 2, 3.2, sharex=False)
    for mode, run in (("kinematic", kin), ("dynamic", dyn)):
        log = run.plot_log
        for arm, colour in zip(ARMS, ("tab:blue", "tab:orange"), strict=True):
            p = log[f"X_WT_{arm}"][:, :3, 3]
            for ax, (i, j) in zip(axes, ((0, 1), (0, 2)), strict=True):
                ax.plot(
                    p[:, i], p[:, j], color=colour, linestyle=MODE_STYLE[mode], label=f"{arm} tool, {mode}"
                )
        bar = log["X_WB" if "X_WB" in log else "X_WO"][:, :3, 3]
        for ax, (i, j) in zip(axes, ((0, 1), (0, 2)), strict=True):
            ax.plot(bar[:, i], bar[:, j], color="0.3", linestyle=MODE_STYLE[mode], label=f"bar, {mode}")
    for ax, ylabel in zip(axes, ("y [m]", "z [m]"), strict=True):
        ax.set_xlabel("x [m]")
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.3)
        F.finish(ax, ncol=1, loc="best")
    return fig


def tracking_figure(dyn: Run) -> F.Figure:
    """Each arm's largest joint tracking error ``|q_ref - q|`` over its joints [rad], and the bound."""
    log = dyn.plot_log
    fig, (ax,) = F.new_figure(1, 1, 2.2)
    for arm in ARMS:
        ax.plot(log["t"], np.max(np.abs(log[f"tracking_error_{arm}_rad"]), axis=1), label=f"{arm} arm")
    ax.axhline(TRACKING_BOUND_RAD, **F.THRESHOLD_STYLE, label=f"bound {TRACKING_BOUND_RAD:g} rad")
    ax.set_yscale("log")
    F.time_axes(ax, "max_j |q_ref - q| [rad]", dyn.switches)
    F.finish(ax)
    return fig


def torque_figure(dyn: Run) -> F.Figure:
    """Each joint's torque as a fraction of its effort limit [-], one panel per arm."""
    log = dyn.plot_log
    limits = np.asarray(dyn.metrics["dynamics"]["effort_limit_N_m"])
    fig, axes = F.new_figure(2, 1, 2.0)
    for ax, arm in zip(axes, ARMS, strict=True):
        use = log[f"tau_{arm}"] / limits
        for j in range(use.shape[1]):
            ax.plot(log["t"], use[:, j], linewidth=0.9, label=f"joint {j + 1} ({limits[j]:g} N m)")
        for bound in (-1.0, 1.0):
            ax.axhline(bound, **F.THRESHOLD_STYLE)
        F.time_axes(ax, f"{arm}: tau / limit [-]", dyn.switches, xlabel=arm == "right")
        F.finish(ax, ncol=4, loc="lower left")
    return fig


def internal_wrench_figure(dyn: Run, phase: str) -> F.Figure:
    """The bar's internal wrench (the left grip's part, object frame): force [N] and torque [N m]."""
    log = dyn.plot_log
    fig, axes = F.new_figure(2, 1, 2.0)
    W = log["F_internal"]
    for row, (ax, label, unit) in enumerate(zip(axes, ("force", "torque"), ("N", "N m"), strict=True)):
        cols = slice(3, 6) if row == 0 else slice(0, 3)
        for c, colour, axis in zip(range(3), F.COMPONENT_COLOURS, "xyz", strict=True):
            ax.plot(log["t"], W[:, cols][:, c], color=colour, label=f"{label} along O's {axis}")
        F.time_axes(ax, f"internal {label} [{unit}]", dyn.switches, xlabel=row == 1)
        F.finish(ax, ncol=3)
    F.annotate_actions(axes[0], log["t"], dyn.switches, str(log["phase_names"][0]))
    return fig


def _drift(run: Run) -> tuple[float | None, float | None]:
    m = run.metrics
    if "rigid_grasp" in m:
        return m["rigid_grasp"]["max_drift_m"], m["rigid_grasp"]["max_drift_rad"]
    return m["relative_pose_drift"]["cooperate_max_m"], m["relative_pose_drift"]["cooperate_max_rad"]


def comparison_table(mission: str, kin: Run, dyn: Run, phase: str) -> Table:
    d = dyn.metrics["dynamics"]
    w = d["internal_wrench"]

    def mm(x):
        return "n/a" if x is None else f"{1e3 * x:.3g}"

    rows = [
        ["object final error [mm]", mm(kin.metrics["object_final_error_m"]), mm(d["object_final_error_m"])],
        [f"tools' relative pose change in {phase} [mm]", mm(_drift(kin)[0]), mm(_drift(dyn)[0])],
        ["largest joint tracking error [rad]", "0 (by construction)", f"{d['max_tracking_error_rad']:.2e}"],
        ["largest torque / effort limit [-]", "not modelled", f"{d['max_torque_use']:.3f}"],
        [f"largest internal force in {phase} [N]", "not modelled", f"{w['max_force_N']:.3g}"],
        [f"largest internal torque in {phase} [N m]", "not modelled", f"{w['max_torque_N_m']:.3g}"],
        [
            "real-time factor of the loop [-]",
            f"{kin.summary['run']['real_time_factor']:.3g}",
            f"{dyn.summary['run']['real_time_factor']:.3g}",
        ],
    ]
    return Table(
        ("", kin.name, dyn.name),
        tuple(tuple(r) for r in rows),
        f"{mission.replace('mission', 'Mission ')}: {kin.name} (kinematic) and {dyn.name} (dynamic). The "
        "kinematic object error is the left tool's estimate; the dynamic one is the bar's measured pose.",
        f"tab-{mission}-kin-dyn",
    )


def hides(kin: Run, dyn: Run, phase: str) -> str:
    """The sentence on what the kinematic run hides, from the two runs' numbers."""
    d = dyn.metrics["dynamics"]
    w = d["internal_wrench"]
    drift_k = _drift(kin)[0]
    mass = dyn.summary["scenario"]["cell"]["plant"]["object_mass_kg"]
    return (
        f"The kinematic run reports a relative-pose drift of {1e3 * drift_k:.3g} mm in {phase} and "
        f"nothing else; on the dynamic cell the same TPIK leaves the joints up to "
        f"{d['max_tracking_error_rad']:.2g} rad behind their reference, uses up to "
        f"{100 * d['max_torque_use']:.0f} % of a joint's torque limit, and the two grips squeeze or twist "
        f"the {mass:g} kg bar with up to {w['max_force_N']:.2g} N and {w['max_torque_N_m']:.2g} N m: "
        "forces a kinematic model cannot show, which on a real cell load the object and the grippers."
    )


def _poles(g: dict) -> list[complex]:
    roots = np.roots([1.0, g["kd_1_s"], g["kp_1_s2"], g["ki_1_s3"]])
    out: list[complex] = []
    for z in sorted(roots, key=lambda z: (z.real, z.imag)):
        if z.imag >= -1e-9 and not any(abs(z - w) < 1e-3 * abs(z) for w in out):
            out.append(complex(z))
    return out


def section(runs: dict[str, Run], book: F.FigureBook, links) -> dict:
    """The context of the template ``dynamics.html.j2``: per mission whose two runs are present."""
    ctx: dict = {"missions": {}, "expected": [n for pair in PAIRS.values() for n in pair[:2]]}
    for mission, (kin_name, dyn_name, phase) in PAIRS.items():
        if kin_name not in runs or dyn_name not in runs:
            ctx["missions"][mission] = {
                "available": False,
                "missing": [n for n in (kin_name, dyn_name) if n not in runs],
            }
            continue
        kin, dyn = runs[kin_name], runs[dyn_name]
        n_figures = len(book.figures)
        try:
            p = dyn.summary["scenario"]["cell"]["plant"]
            figs = {
                "paths": (
                    paths_figure(kin, dyn),
                    "tool and bar paths, kinematic (solid) and dynamic (dashed).",
                ),
                "tracking": (tracking_figure(dyn), "each arm's largest joint tracking error and its bound."),
                "torques": (torque_figure(dyn), "joint torques against their effort limits (dashed)."),
                "internal": (
                    internal_wrench_figure(dyn, phase),
                    "the bar's internal wrench (left grip's part, object frame O); zero before the grasp.",
                ),
            }
            ctx["missions"][mission] = {
                "available": True,
                "kinematic": kin_name,
                "dynamic": dyn_name,
                "phase": phase,
                "plant": p,
                # The error's closed-loop poles: roots of s^3 + kd s^2 + kp s + ki.
                "poles_rad_s": ", ".join(
                    f"{z.real:.3g}" if abs(z.imag) < 1e-4 * abs(z) else f"{z.real:.3g} ± {abs(z.imag):.3g}j"
                    for z in _poles(p["joint_controller"])
                ),
                "metrics": dyn.metrics["dynamics"],
                "table": comparison_table(mission, kin, dyn, phase),
                "hides": hides(kin, dyn, phase),
                "figures": {
                    k: book.add(f"fig-{dyn_name}-{k}", fig, f"{dyn_name} vs {kin_name}: {caption}")
                    for k, (fig, caption) in figs.items()
                },
            }
        except Exception as e:  # results of another version: say so, build the rest
            del book.figures[n_figures:]
            ctx["missions"][mission] = {
                "available": False,
                "error": f"{type(e).__name__}: {e}",
                "missing": [],
            }
    return ctx
