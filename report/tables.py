"""Hierarchy tables of the missions, generated from the controllers (never typed by hand)."""

from __future__ import annotations

import re
from pathlib import Path

from diagrams.run import build
from diagrams.scenario import load_scenario

MARKER = re.compile(r"<!-- hierarchy:(?P<name>[\w-]+) -->\n(?P<table>.*?)\n<!-- /hierarchy -->", re.S)


def scenario_table(scenario_path: str | Path, controller: str = "tpik") -> str:
    """The Markdown hierarchy table of the controller ``controller`` built for a scenario."""
    scenario = load_scenario(scenario_path)
    scenario.recording.meshcat_recording = False
    return build(scenario).hierarchies[controller].table_markdown()


def readme_tables(readme: str | Path) -> dict[str, str]:
    """The tables between ``<!-- hierarchy:NAME -->`` and ``<!-- /hierarchy -->`` in a file."""
    return {m["name"]: m["table"].strip() for m in MARKER.finditer(Path(readme).read_text())}


def update_readme(readme: str | Path, scenarios_dir: str | Path = "scenarios") -> None:
    """Rewrite each marked table of the README from its scenario's controller."""
    path = Path(readme)
    text = path.read_text()

    def fill(m: re.Match) -> str:
        table = scenario_table(Path(scenarios_dir) / f"{m['name']}.yaml")
        return f"<!-- hierarchy:{m['name']} -->\n{table}\n<!-- /hierarchy -->"

    path.write_text(MARKER.sub(fill, text))


if __name__ == "__main__":
    update_readme("README.md")
