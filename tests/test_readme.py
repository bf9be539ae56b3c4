"""The README is a front door: short, its two commands as CI and nox run them, its example scenario
valid, its links to docs/ alive (the details moved there: docs/missions.md holds the hierarchy tables
that tests/test_mission*.py check against the controllers)."""

from __future__ import annotations

import re
from pathlib import Path

from diagrams.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_is_short():
    assert len(README.splitlines()) <= 200


def test_the_two_commands():
    assert "python3 -m pip install 'nox[uv]' && nox -s ex1 ex2 ex3 report" in README
    assert "python3 -m pip install 'nox[uv]' && nox -s tests" in README
    assert (
        '"nox[uv]"' in (ROOT / ".ci" / "run").read_text()
        and "nox -s tests" in (ROOT / ".ci" / "run").read_text()
    )


def test_example_scenario_loads(tmp_path):
    (block,) = re.findall(r"```yaml\n(.*?)```", README, re.S)
    path = tmp_path / "my_carry.yaml"
    path.write_text(block)
    scenario = load_scenario(path)
    assert scenario.mission == "bimanual" and scenario.expect.goal == "reached"
    assert scenario.cell.object_goal_m == [0.55, 0.25, 0.40]


def test_links_and_images_exist():
    targets = re.findall(r"\]\(((?:docs/)[^)#]+)", README)
    assert {"docs/design.md", "docs/missions.md", "docs/performance.md"} <= set(targets)
    for target in targets:
        assert (ROOT / target).is_file(), target
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README):
        path = ROOT / image
        assert path.suffix == ".png" and path.is_file() and path.stat().st_size < 300_000, image
