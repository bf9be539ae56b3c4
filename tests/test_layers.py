"""The package layers: pure math below Drake, plants and systems below missions and the app."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, at any depth of its code (function bodies included)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def offenders(package: str, forbidden: tuple[str, ...], root: Path = ROOT) -> list[str]:
    files = sorted((root / package).rglob("*.py"))
    assert files, package
    return [
        f"{path.relative_to(root)} imports {name}"
        for path in files
        for name in sorted(imported_modules(path))
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    ]


APP = ("diagrams.cli", "diagrams.run", "report")


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("controllers", ("pydrake", "diagrams", "report")),
        ("diagrams/plants", ("diagrams.missions", "diagrams.systems", *APP)),
        ("diagrams/systems", ("diagrams.missions", *APP)),
        ("diagrams/missions", APP),
    ],
)
def test_no_import_from_a_higher_layer(package, forbidden):
    assert offenders(package, forbidden) == []


def test_the_check_sees_an_import_inside_a_function(tmp_path):
    (tmp_path / "controllers").mkdir()
    planted = tmp_path / "controllers" / "planted.py"
    planted.write_text("def f():\n    from pydrake.math import RigidTransform\n    return RigidTransform\n")
    assert offenders("controllers", ("pydrake",), tmp_path) == [
        "controllers/planted.py imports pydrake.math",
        "controllers/planted.py imports pydrake.math.RigidTransform",
    ]
    assert offenders("controllers", ("diagrams",), tmp_path) == []
