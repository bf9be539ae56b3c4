"""nox sessions run on the interpreter nox runs under: a pinned version fails before it starts on
a machine without it (Ubuntu 24.04's Python is 3.12); README lists the supported versions."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_session_pins_a_python_version():
    tree = ast.parse((ROOT / "noxfile.py").read_text())
    sessions = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for deco in node.decorator_list:
                target = deco.func if isinstance(deco, ast.Call) else deco
                if isinstance(target, ast.Attribute) and target.attr == "session":
                    sessions.append(node.name)
                    keywords = [k.arg for k in deco.keywords] if isinstance(deco, ast.Call) else []
                    assert "python" not in keywords and "py" not in keywords, node.name
    assert {"tests", "lint", "ex2"} <= set(sessions)
