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


def _noxfile_module(monkeypatch):
    """noxfile.py imported with a stand-in ``nox`` module (nox is the runner, not a dependency)."""
    import importlib.util
    import sys
    import types

    fake = types.ModuleType("nox")
    fake.options = types.SimpleNamespace()
    fake.session = lambda fn=None, **kw: fn if fn is not None else (lambda f: f)
    fake.Session = object
    monkeypatch.setitem(sys.modules, "nox", fake)
    spec = importlib.util.spec_from_file_location("tpik_noxfile", ROOT / "noxfile.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Session:
    """What ``_install_project`` uses of a nox session: its environment's folder, install and log."""

    def __init__(self, location):
        import types

        self.virtualenv = types.SimpleNamespace(location=str(location))
        self.installs = []

    def install(self, *args):
        self.installs.append(args)

    def log(self, *args):
        pass


def test_a_session_installs_the_project_again_only_when_pyproject_changes(tmp_path, monkeypatch):
    """The editable install follows the sources by itself: a reused environment skips it (~2 s per
    session) unless pyproject.toml or the extras changed."""
    noxfile = _noxfile_module(monkeypatch)
    project, env = tmp_path / "project", tmp_path / "env"
    project.mkdir()
    env.mkdir()
    (project / "pyproject.toml").write_text('[project]\nname = "x"\n')
    monkeypatch.chdir(project)
    session = _Session(env)
    noxfile._install_project(session)
    noxfile._install_project(session)
    assert session.installs == [("-e", ".")]
    noxfile._install_project(session, "test")
    assert session.installs[-1] == ("-e", ".[test]")
    noxfile._install_project(session, "test")
    assert len(session.installs) == 2
    (project / "pyproject.toml").write_text('[project]\nname = "x"\ndependencies = ["numpy"]\n')
    noxfile._install_project(session, "test")
    assert len(session.installs) == 3
    fresh = _Session(tmp_path / "env2")
    (tmp_path / "env2").mkdir()
    noxfile._install_project(fresh, "test")
    assert fresh.installs == [("-e", ".[test]")]
