"""Mission 1's runs: the list ``nox -s ex1`` runs (``EX1_RUNS``), Q4's grid of landing variants
(``scenarios/q4/``, generated from ``scenarios/ex1_q4.yaml`` by ``python -m report.ex1_runs
--write-q4``), and each run in one line read from its results folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

Q4_BASE = "ex1_q4"
"""Q4's base scenario file: the landing alone, from the lab's waypoint, ending at touchdown."""
Q4_VARIANTS = {
    "lab": (False, 0.0),
    "floor": (False, 0.05),
    "gate": (True, 0.0),
    "gate_floor": (True, 0.05),
}
"""Q4's landing variants: (descent gated by the misalignment, alignment-rate floor [rad/s]): the
lab's (neither), the reference report's trick (the floor only), the gate only, both."""
Q4_GAINS = (("0001", 0.001), ("01", 0.1), ("10", 1.0))
"""Q4's alignment gains [1/s], as the run names spell them."""
Q4_HEADINGS = (("h0", 0.0), ("h1", -1.1065), ("h2", 0.4654))
"""Q4's initial headings: offsets [rad] added to the waypoint's yaw (0.5 rad): misalignments of
about -33 deg (the lab's), +30 deg and -60 deg to the nodule at the start of the landing."""


def q4_name(variant: str, gain_tag: str, heading_tag: str) -> str:
    return f"ex1_q4_{variant}_{gain_tag}_{heading_tag}"


Q4_RUNS = {
    (variant, gain, heading): q4_name(variant, tag, heading)
    for variant in Q4_VARIANTS
    for tag, gain in Q4_GAINS
    for heading, _ in Q4_HEADINGS
}
"""(variant, gain [1/s], heading tag) -> run name: the 36 runs of Q4's table."""

EX1_RUNS = (
    "ex1",
    "ex1_dynamic",
    "ex1_q5_lab",
    "ex1_q6_no_workspace",
    "ex1_q6_workspace",
    "ex1_relief",
    "ex1_tilted",
    *Q4_RUNS.values(),
)
"""The runs of ``nox -s ex1``: the nominal mission, Q5 (the lab's setup), the Q6 pair, the relief
and tilted-start navigations (the safety tasks acting), and Q4's grid (generated from ``Q4_BASE``)."""


def scenario_for(name: str, scenarios_dir: str | Path = "scenarios"):
    """The scenario of run ``name``: its file, or, for Q4's grid, the base file with the run's
    variant, gain and heading."""
    from diagrams.scenario import load_scenario

    for (variant, gain, heading), run in Q4_RUNS.items():
        if run == name:
            s = load_scenario(Path(scenarios_dir) / f"{Q4_BASE}.yaml")
            s.name = name
            s.uvms.landing.gated, s.uvms.alignment.min_rate_rad_s = Q4_VARIANTS[variant]
            s.uvms.alignment.gain_1_s = gain
            offset = dict(Q4_HEADINGS)[heading]
            s.uvms.eta0[5] += offset
            s.uvms.navigation_goal[5] += offset
            s.description = f"Q4: {variant} landing, alignment gain {gain:g} 1/s, heading {heading}."
            return s
    return load_scenario(Path(scenarios_dir) / f"{name}.yaml")


def _num(x, fmt: str, unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def run_line(summary: dict) -> str:
    """One line: switch times, touchdown, the landed vehicle's motion, the tool, the safety tasks."""
    m = summary["metrics"]
    name = summary["scenario"]["name"]
    switches = " ".join(f"{a}@{t:.1f}s" for a, t in m.get("switch_times_s", {}).items()) or "no switch"
    parts = [f"{name}:", switches]
    landing = m.get("landing")
    if landing is not None:
        parts.append(
            f"| touchdown {_num(landing.get('touchdown_t_s'), '.1f', ' s')}"
            f" misaligned {_num(landing.get('landed_misalignment_deg'), '+.2f', ' deg')}"
            f" | hull clearance min {m['min_hull_clearance_m'] * 1e3:.1f} mm"
        )
    landed = m.get("landed")
    if landed:
        parts.append(
            f"| moved {landed['vehicle_position_change_m'] * 1e3:.3f} mm"
            f" {landed['vehicle_rotation_change_deg']:.3f} deg after touchdown"
            f" (misalignment within {landed['max_misalignment_deg']:.2f} deg)"
        )
    manip = m.get("manipulation")
    if manip:
        parts.append(
            f"| current on {manip['current_on_fraction']:.0%} of manipulation"
            f" | nodule {'reachable' if manip['nodule_reachable'] else 'OUT OF REACH'}"
            f" | tool {_num(m.get('tool_final_distance_m'), '.4f', ' m')} from its goal"
        )
    dyn = m.get("dynamics")
    if dyn:
        rest = dyn.get("landed") or {}
        parts.append(
            f"| dynamic: thrust {dyn['max_thrust_use']:.0%} of limit"
            f" ({dyn['thrust_saturated_steps']} saturated), torque {dyn['max_torque_use']:.0%},"
            f" contact {_num(rest.get('contact_force_mean_n'), '.1f', ' N')}"
            f" vs weight in water {dyn['net_weight_in_water_n']:.1f} N"
        )
    act = m.get("max_activation", {})
    parts.append(
        f"| A max: min_altitude {act.get('min_altitude', 0.0):.2f},"
        f" horizontal_attitude {act.get('horizontal_attitude', 0.0):.2f}"
        f" | min nav altitude {m['min_true_altitude_m']:.2f} m | {m['goal']['status']}"
    )
    return " ".join(parts)


Q4_DIR = "q4"
"""Q4's generated scenario files, under the scenarios folder (a test checks they equal the grid)."""


def scenario_path(name: str, scenarios_dir: str | Path = "scenarios") -> Path:
    """The scenario file of run ``name``: ``scenarios/q4/<name>.yaml`` for Q4's grid."""
    folder = Path(scenarios_dir)
    return folder / Q4_DIR / f"{name}.yaml" if name in Q4_RUNS.values() else folder / f"{name}.yaml"


def q4_yaml(name: str, scenarios_dir: str | Path = "scenarios") -> str:
    """Q4 run ``name`` as a scenario file: the base file's scenario with the run's variant, gain and
    heading, every field written out; the gate-and-floor landings expect to touch down (the spec's
    claim: aligned whatever the gains and initial headings), the other variants state nothing."""
    import yaml

    from diagrams.scenario import Scenario

    scenario = scenario_for(name, Path(scenarios_dir))
    variant = next(v for (v, _, _), run in Q4_RUNS.items() if run == name)
    if variant == "gate_floor":
        scenario.expect.goal = "reached"
        scenario.expect.because = "gate and floor land aligned whatever the gain and heading (Q4)"
    header = f"# Generated by python -m report.ex1_runs --write-q4 from {Q4_BASE}.yaml: do not edit.\n"
    return header + yaml.safe_dump(_changed(scenario, Scenario()), sort_keys=False, width=100)


def _changed(obj, default) -> dict:
    """The fields of a (nested) dataclass that differ from ``default``'s: a file that loads back to
    ``obj`` through the schema's defaults, with nothing else in it."""
    import dataclasses

    out = {}
    for f in dataclasses.fields(obj):
        value, base = getattr(obj, f.name), getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            sub = _changed(value, base)
            if sub:
                out[f.name] = sub
        elif value != base:
            out[f.name] = value
    return out


def write_q4(scenarios_dir: str | Path = "scenarios") -> list[Path]:
    """Write Q4's grid into ``scenarios/q4/`` (stale files removed)."""
    folder = Path(scenarios_dir) / Q4_DIR
    folder.mkdir(exist_ok=True)
    names = set(Q4_RUNS.values())
    for old in folder.glob("*.yaml"):
        if old.stem not in names:
            old.unlink()
    paths = []
    for name in Q4_RUNS.values():
        path = folder / f"{name}.yaml"
        path.write_text(q4_yaml(name, scenarios_dir))
        paths.append(path)
    return paths


def main(folders: list[str]) -> int:
    for folder in folders:
        path = Path(folder) / "summary.json"
        if not path.is_file():
            print(f"{folder}: no summary.json")
            continue
        print(run_line(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--write-q4"]:
        print(f"wrote {len(write_q4())} files into scenarios/{Q4_DIR}/")
        sys.exit(0)
    sys.exit(main(sys.argv[1:] or [f"results/{name}" for name in EX1_RUNS]))
