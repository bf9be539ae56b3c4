"""Mission 1's runs in one line each, read from their results folders (``python -m report.ex1_runs
[FOLDER ...]``; ``nox -s ex1`` runs every scenario of ``EX1_RUNS`` into ``results/<name>``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

EX1_RUNS = (
    "ex1",
    "ex1_q4_gain0001_lab",
    "ex1_q4_gain01_lab",
    "ex1_q4_gain10_lab",
    "ex1_q4_gain0001_gated",
    "ex1_q4_gain01_gated",
    "ex1_q4_gain10_gated",
    "ex1_q6_no_workspace",
    "ex1_q6_workspace",
)
"""The scenarios of ``nox -s ex1``: the nominal mission, Q4 (three gains, lab and gated), Q6."""


def _num(x, fmt: str, unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def run_line(summary: dict) -> str:
    """One line: switch times, landed misalignment, vehicle motion while manipulating, tool result."""
    m = summary["metrics"]
    name = summary["scenario"]["name"]
    switches = " ".join(f"{a}@{t:.1f}s" for a, t in m.get("switch_times_s", {}).items()) or "no switch"
    landing = m.get("landing") or {}
    manip = m.get("manipulation") or {}
    parts = [
        f"{name}:",
        switches,
        f"| landed misalignment {_num(landing.get('landed_misalignment_deg'), '+.2f', ' deg')}",
        f"| base-nodule {_num(landing.get('workspace_distance_at_touchdown_m'), '.2f', ' m')}",
    ]
    if manip:
        parts.append(
            f"| vehicle moved {manip['vehicle_position_change_m'] * 1e3:.3f} mm"
            f" {manip['vehicle_rotation_change_deg']:.3f} deg while manipulating"
            f" | nodule {'reachable' if manip['nodule_reachable'] else 'OUT OF REACH'}"
        )
    parts.append(
        f"| tool {_num(m.get('tool_final_distance_m'), '.4f', ' m')},"
        f" axis {_num(m.get('tool_final_axis_angle_deg'), '.2f', ' deg')} from down"
        f" | min nav altitude {m['min_true_altitude_m']:.2f} m | {m['goal']['status']}"
    )
    return " ".join(parts)


def main(folders: list[str]) -> int:
    for folder in folders:
        path = Path(folder) / "summary.json"
        if not path.is_file():
            print(f"{folder}: no summary.json")
            continue
        print(run_line(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or [f"results/{name}" for name in EX1_RUNS]))
