"""Mission 1's "Kinematic vs dynamic" part: ex1 (the lab's kinematic world) beside ex1_dynamic (the hull
with mass in water, thrusters, the current dragging it and the seabed holding it)."""

from __future__ import annotations

import numpy as np

from report import figures as F
from report.results import Run
from report.tables import Table

KINEMATIC, DYNAMIC = "ex1", "ex1_dynamic"


def _since(run: Run, action: str):
    log = run.plot_log
    names = [str(n) for n in log["phase_names"]]
    if action not in names:
        return log, np.zeros(len(log["t"]), bool)
    return log, log["phase"] >= names.index(action)


def trajectories_figure(kin: Run, dyn: Run) -> F.Figure:
    """The vehicle's horizontal path and depth in both worlds."""
    fig, axes = F.new_figure(1, 2, 1.9, sharex=False)
    for run, style in ((kin, "-"), (dyn, "--")):
        log = run.plot_log
        p = log["X_WV"][:, :3, 3]
        axes[0].plot(p[:, 0], p[:, 1], linestyle=style, label=run.name)
        axes[1].plot(log["t"], p[:, 2], linestyle=style, label=run.name)
    p_N = kin.plot_log["p_nodule"][0]
    axes[0].plot([p_N[0]], [p_N[1]], "k*", label="nodule")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("vehicle depth z [m]")
    for ax in axes:
        F.finish(ax, loc="best")
    return fig


def landed_motion_figure(kin: Run, dyn: Run) -> F.Figure:
    """From touchdown on: the vehicle's displacement and rotation, both worlds, with the 0.1 m/s
    current on and the vehicle-frozen command at zero."""
    fig, axes = F.new_figure(2, 1, 1.1)
    from controllers.se3 import rotation_log

    for run, style in ((kin, "-"), (dyn, "--")):
        landed = run.metrics.get("landed") or {}
        t0 = landed.get("from_t_s")
        if t0 is None:
            continue
        log = run.plot_log
        m = log["t"] >= t0
        X = log["X_WV"][m]
        t = log["t"][m]
        axes[0].plot(
            t, 1e3 * np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1), linestyle=style, label=run.name
        )
        rot = [np.rad2deg(np.linalg.norm(rotation_log(X[0, :3, :3].T @ Xk[:3, :3]))) for Xk in X]
        axes[1].plot(t, rot, linestyle=style, label=run.name)
    axes[0].axhline(10.0, **F.THRESHOLD_STYLE, label="1 cm")
    axes[1].axhline(0.5, **F.THRESHOLD_STYLE, label="0.5 deg")
    F.time_axes(axes[0], "displacement [mm]", [], xlabel=False)
    F.time_axes(axes[1], "rotation [deg]", [])
    for ax in axes:
        F.finish(ax, loc="best")
    return fig


def _fmt(x, unit: str = "", digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.{digits}g}{unit}"


def comparison_table(kin: Run, dyn: Run) -> Table:
    rows = []

    def row(label, f, unit="", digits=3):
        rows.append((label, *(_fmt(f(r), unit, digits) for r in (kin, dyn))))

    def g(*keys):
        def get(run):
            v = run.metrics
            for k in keys:
                if not isinstance(v, dict) or k not in v:
                    return None
                v = v[k]
            return v

        return get

    def pair(label, f1, f2, u1, u2):
        rows.append(
            (
                label,
                *(
                    "-" if f1(r) is None else f"{_fmt(f1(r), ' ' + u1)}, {_fmt(f2(r), ' ' + u2)}"
                    for r in (kin, dyn)
                ),
            )
        )

    row("touchdown [s]", g("landing", "touchdown_t_s"))
    row("misalignment at touchdown [deg]", g("landing", "landed_misalignment_deg"))
    row("hull clearance at the landing's end [m]", g("landing", "hull_clearance_at_landing_end_m"))
    pair(
        "vehicle motion from touchdown",
        g("landed", "vehicle_position_change_m"),
        g("landed", "vehicle_rotation_change_deg"),
        "m",
        "deg",
    )
    pair(
        "vehicle motion from rest",
        g("dynamics", "landed", "from_rest", "vehicle_position_change_m"),
        g("dynamics", "landed", "from_rest", "vehicle_rotation_change_deg"),
        "m",
        "deg",
    )
    pair(
        "vehicle motion in manipulation",
        g("manipulation", "vehicle_position_change_m"),
        g("manipulation", "vehicle_rotation_change_deg"),
        "m",
        "deg",
    )
    pair(
        "tool at the end: distance, axis from down",
        g("tool_final_distance_m"),
        g("tool_final_axis_angle_deg"),
        "m",
        "deg",
    )
    row("joints within limits", g("joint_limits_respected"))
    row("largest thrust, arm torque / limit [-]", lambda r: None)
    use = (_fmt(g("dynamics", "max_thrust_use")(dyn)), _fmt(g("dynamics", "max_torque_use")(dyn)))
    rows[-1] = (rows[-1][0], "-", ", ".join(use))
    row("contact force at rest: mean [N]", g("dynamics", "landed", "contact_force_mean_n"))
    rows[-1] = (
        "contact force at rest: mean, min-max [N]",
        "-",
        f"{rows[-1][2]}, "
        + _range(
            g("dynamics", "landed", "contact_force_min_n")(dyn),
            g("dynamics", "landed", "contact_force_max_n")(dyn),
        ),
    )
    row("deepest hull point in the seabed [m]", g("dynamics", "landed", "max_depth_in_terrain_m"))
    row("real-time factor", lambda r: r.summary["run"]["real_time_factor"])
    return Table(
        ("", KINEMATIC + " (kinematic)", DYNAMIC + " (dynamic)"),
        tuple(rows),
        f"Mission 1 in both worlds: {KINEMATIC} integrates the TPIK's command (the current added, the seabed "
        f"a friction rule); {DYNAMIC} tracks it with thrusters and arm motors on a hull with mass in water.",
        "tab-ex1-kinematic-dynamic",
    )


def _range(a, b) -> str:
    return "-" if a is None or b is None else f"{a:.3g}-{b:.3g}"


def section(runs: dict[str, Run], book: F.FigureBook) -> dict:
    """The context of the part; ``available`` False gives the "not run" note."""
    if KINEMATIC not in runs or DYNAMIC not in runs:
        return {"available": False, "missing": [n for n in (KINEMATIC, DYNAMIC) if n not in runs]}
    kin, dyn = runs[KINEMATIC], runs[DYNAMIC]
    try:
        d = dyn.metrics["dynamics"]
        scen = dyn.scenario.uvms.plant
        ctx = {
            "available": True,
            "table": comparison_table(kin, dyn),
            "dynamics": d,
            "time_step_ms": 1e3 * scen.time_step_s,
            "n_thrusters": len(scen.thrusters),
            "figures": {
                "trajectories": book.add(
                    "fig-ex1-dyn-trajectories",
                    trajectories_figure(kin, dyn),
                    f"{KINEMATIC} and {DYNAMIC}: the vehicle's horizontal path and depth.",
                ),
                "landed": book.add(
                    "fig-ex1-dyn-landed",
                    landed_motion_figure(kin, dyn),
                    "From touchdown to the end (the vehicle-frozen command at zero, the 0.1 m/s current on): "
                    "how far the vehicle moves and turns in each world.",
                ),
            },
        }
        return ctx
    except (KeyError, TypeError, ValueError) as e:  # a results folder of another version
        return {"available": False, "error": f"{type(e).__name__}: {e}", "missing": []}
