"""The robustness section: the sweeps' totals table from ``results/robustness/robustness.json``."""

from __future__ import annotations

import json
from pathlib import Path

from diagrams.sweep import TABLE_COLUMNS, table_cell
from report.tables import Table

ROBUSTNESS_JSON = Path("robustness") / "robustness.json"
"""Where ``nox -s robustness`` (``tpik-lab sweep``) writes its counts, under the results folder."""


def section(results_dir: Path) -> dict:
    """The context of the robustness template; ``available`` False gives the "not run" note."""
    path = Path(results_dir) / ROBUSTNESS_JSON
    if not path.is_file():
        return {"available": False}
    try:
        doc = json.loads(path.read_text())
        rows = doc["table"]
        sweeps = doc["sweeps"]
        seeds = sorted({str(s["master_seed"]) for s in sweeps.values()})
        # One column per sweep, one row per count: fifteen counts side by side overflow a page.
        table = Table(
            ("", *(r["sweep"].replace("_", " ") for r in rows)),
            tuple((h, *(table_cell(r.get(k)) for r in rows)) for k, h in TABLE_COLUMNS if k != "sweep"),
            f"The sweeps of {path.parent.name}/{path.name} (master seed {', '.join(seeds)}): totals over "
            "every draw. Targets: 0 joint-limit crossings, 0 altitude breaches, 0 NaN commands, 0 errors.",
            "tab-robustness",
        )
        return {
            "available": True,
            "table": table,
            "targets_met": bool(doc.get("targets_met")),
            "descriptions": {name: s.get("description", "") for name, s in sweeps.items()},
            "failed": {
                name: s["totals"]["failed_draws"] for name, s in sweeps.items() if s["totals"]["failed_draws"]
            },
        }
    except (OSError, ValueError, KeyError, TypeError) as e:  # written by another version: say so
        return {"available": False, "error": f"{type(e).__name__}: {e}"}
