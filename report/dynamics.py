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


def dynamics_figure(dyn: Run) -> F.Figure:
    """What the kinematic run cannot show, per arm: the largest joint tracking error ``|q_ref - q|``
    [rad] against its bound, the largest torque as a fraction of its joint's effort limit [-], and the
    bar's internal force [N] and torque [N m] (the left grip's part, object frame; zero before the grasp)."""
    log = dyn.plot_log
    limits = np.asarray(dyn.metrics["dynamics"]["effort_limit_N_m"])
    fig, axes = F.new_figure(3, 1, 1.0)
    for arm in ARMS:
        err = np.max(np.abs(log[f"tracking_error_{arm}_rad"]), axis=1)
        axes[0].semilogy(log["t"], np.maximum(err, 1e-9), color=F.colour(arm), label=f"{arm} arm")
        use = np.max(np.abs(log[f"tau_{arm}"]) / limits, axis=1)
        axes[1].plot(log["t"], use, color=F.colour(arm), label=f"{arm} arm")
    axes[0].axhline(TRACKING_BOUND_RAD, **F.THRESHOLD_STYLE, label=f"bound {TRACKING_BOUND_RAD:g} rad")
    axes[1].axhline(1.0, **F.THRESHOLD_STYLE, label="effort limit")
    W = log["F_internal"]
    axes[2].plot(log["t"], np.linalg.norm(W[:, 3:], axis=1), color="tab:brown", label="|force| [N]")
    axes[2].plot(log["t"], np.linalg.norm(W[:, :3], axis=1), color="tab:gray", label="|torque| [N m]")
    F.time_axes(axes[0], "max_j |q_ref - q| [rad]", dyn.switches, xlabel=False)
    F.time_axes(axes[1], "max_j |tau| / limit [-]", dyn.switches, xlabel=False)
    F.time_axes(axes[2], "internal wrench [N], [N m]", dyn.switches)
    for ax in axes:
        F.finish(ax)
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
            figs = {}
            if not any(m.get("figures") for m in ctx["missions"].values()):  # one figure: the first pair's
                figs["dynamics"] = (
                    dynamics_figure(dyn),
                    "per arm, the largest joint tracking error and torque use, and the bar's internal "
                    "wrench (left grip's part, object frame O; zero before the grasp).",
                )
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
