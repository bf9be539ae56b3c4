"""The dynamic UVMS's time-step study: one scripted segment (a descent onto the lab's seabed, resting, then
the arm swinging) at several plant steps; each step's deviation from the finest, its contact force at rest,
the largest thrust, and its cost in CPU seconds per simulated second.

``python -m benchmarks.uvms_time_step [--steps-ms 1 2.5 5] [--out results/bench/uvms_time_step.json]``;
prints a table; asserts nothing. The segment uses the TPIK's command port directly (no TPIK) so that
only the plant, the water, the thrusters and the low-level controller are timed."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import machine, table, write_json

SEGMENT_S = 8.0
"""0-2 s: descend at 5 cm/s from 5 cm above a flat seabed (the lab's slopes 8-12 deg under the hull: a level
hull set down there tips onto it, which is the landing's business, not the step's); 2-4 s: rest (thrusters
ramp off); 4-8 s: arm joints 1 and 2 at 0.3 rad/s for 2 s, then back, the 0.1 m/s current on."""


def command(t: float) -> np.ndarray:
    ydot = np.zeros(13)
    if t < 2.0:
        ydot[12] = -0.05
    elif 4.0 <= t < 6.0:
        ydot[0], ydot[1] = 0.3, 0.3
    elif 6.0 <= t < 8.0:
        ydot[0], ydot[1] = -0.3, -0.3
    return ydot


def segment(time_step_s: float) -> dict:
    from pydrake.systems.analysis import Simulator

    from diagrams.missions.uvms_motion import make_uvms_dynamics
    from diagrams.plants.hull_contact import HullContact
    from diagrams.plants.terrain import Terrain
    from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, make_uvms
    from diagrams.scenario import Scenario, UvmsConfig

    u = UvmsConfig(current_m_s=[0.0, 0.1, 0.0])
    u.plant.mode = "dynamic"
    u.plant.time_step_s = time_step_s
    scenario = Scenario(mission="uvms", name="time_step", uvms=u)
    kinematic = make_uvms(None, Terrain.flat(-39.8))
    contact = HullContact(kinematic.terrain, HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V)
    x, y, yaw = 11.0, 37.4, 0.0
    # level, 5 cm above the seabed's highest point under the hull
    xs, ys = x + np.linspace(-1.3, 0.7, 9)[:, None], y + np.linspace(-0.6, 0.6, 5)[None, :]
    z = 0.05 + 0.42 + float(np.max(kinematic.terrain.height_m(xs, ys)))
    q0 = kinematic.positions([x, y, z, 0.0, 0.0, yaw], u.q0_rad)
    diagram = make_uvms_dynamics(scenario, kinematic, contact, q0)
    simulator = Simulator(diagram)
    ctx = simulator.get_mutable_context()
    port = diagram.GetInputPort("ydot")
    port.FixValue(ctx, command(0.0))
    simulator.Initialize()
    rows = []
    cpu = time.process_time()
    for t in np.arange(0.0, SEGMENT_S + 1e-9, 0.005):
        port.FixValue(ctx, command(float(t)))
        simulator.AdvanceTo(float(t))
        rows.append(
            (
                diagram.GetOutputPort("q").Eval(ctx).copy(),
                float(diagram.GetOutputPort("contact_force_n").Eval(ctx)[0]),
                float(np.max(np.abs(diagram.GetOutputPort("thrust").Eval(ctx)))),
            )
        )
    cpu = time.process_time() - cpu
    q = np.array([r[0] for r in rows])
    return {
        "q": q,
        "contact_force_n": np.array([r[1] for r in rows]),
        "max_thrust_n": max(r[2] for r in rows),
        "cpu_s_per_sim_s": cpu / SEGMENT_S,
    }


def study(steps_ms: list[float]) -> dict:
    runs = {h: segment(h / 1e3) for h in steps_ms}
    ref = runs[min(steps_ms)]
    out = {"segment_s": SEGMENT_S, "machine": machine(), "runs": {}}
    for h, r in runs.items():
        dp = np.max(np.linalg.norm(r["q"][:, 4:7] - ref["q"][:, 4:7], axis=1))
        dq = np.max(np.abs(r["q"][:, 7:] - ref["q"][:, 7:]))
        rest = r["contact_force_n"][int(3.0 / 0.005) : int(4.0 / 0.005)]
        out["runs"][f"{h:g} ms"] = {
            "time_step_s": h / 1e3,
            "max_vehicle_deviation_m": float(dp),
            "max_joint_deviation_rad": float(dq),
            "contact_force_at_rest_n": [float(rest.min()), float(rest.max())],
            "max_thrust_n": r["max_thrust_n"],
            "cpu_s_per_sim_s": r["cpu_s_per_sim_s"],
            "finite": bool(np.all(np.isfinite(r["q"]))),
        }
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps-ms", type=float, nargs="+", default=[1.0, 2.5, 5.0])
    ap.add_argument("--out", type=Path, default=Path("results/bench/uvms_time_step.json"))
    args = ap.parse_args(argv)
    out = study(args.steps_ms)
    rows = [
        [
            k,
            f"{r['max_vehicle_deviation_m'] * 1e3:.2f}",
            f"{r['max_joint_deviation_rad'] * 1e3:.2f}",
            f"{r['contact_force_at_rest_n'][0]:.1f}-{r['contact_force_at_rest_n'][1]:.1f}",
            f"{r['max_thrust_n']:.1f}",
            f"{r['cpu_s_per_sim_s']:.2f}",
        ]
        for k, r in out["runs"].items()
    ]
    header = [
        "step",
        "vehicle dev [mm]",
        "joint dev [mrad]",
        "rest force [N]",
        "max thrust [N]",
        "CPU s / sim s",
    ]
    print(table(rows, header))
    write_json(args.out, out)


if __name__ == "__main__":
    main()
