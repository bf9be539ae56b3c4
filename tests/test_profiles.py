"""The suite is reproducible: property tests draw the same examples on every run of ``nox -s
tests`` (issue 25: a random draw once failed a rounding tolerance on a fresh clone)."""

from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests import profiles

ROOT = Path(__file__).resolve().parents[1]


def _draws() -> list[float]:
    seen: list[float] = []

    @given(st.floats(-1e6, 1e6, allow_nan=False))
    def record(x):
        seen.append(x)

    record()
    return seen


@pytest.mark.skipif(profiles.PROFILE != "repro", reason="the explore profile draws new examples on purpose")
def test_the_default_profile_draws_the_same_examples_every_time():
    assert settings.default.derandomize and settings.default.database is None
    first, second = _draws(), _draws()
    assert len(first) > 10 and first == second


def test_examples_scale_only_under_explore(monkeypatch):
    monkeypatch.setattr(profiles, "PROFILE", "repro")
    assert profiles.examples(30) == 30
    monkeypatch.setattr(profiles, "PROFILE", "explore")
    assert profiles.examples(30) == 30 * profiles.EXPLORE_FACTOR


def test_an_unknown_profile_is_refused_by_name(tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "HYPOTHESIS_PROFILE": "fast"}
    out = subprocess.run(
        [sys.executable, "-c", "import tests.profiles"], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert out.returncode != 0 and "HYPOTHESIS_PROFILE='fast'" in out.stderr


def _session_env(name: str) -> list[str]:
    """The keys of every ``env=`` mapping the named nox session passes to ``session.run``."""
    tree = ast.parse((ROOT / "noxfile.py").read_text())
    (fn,) = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == name]
    names = {
        t.id: v
        for n in ast.walk(fn)
        if isinstance(n, ast.Assign)
        for t in n.targets
        if isinstance(t, ast.Name)
        for v in [n.value]
    }
    keys = []
    for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call)):
        for kw in call.keywords:
            if kw.arg == "env":
                value = names.get(kw.value.id, kw.value) if isinstance(kw.value, ast.Name) else kw.value
                keys += [ast.literal_eval(k) for k in value.keys]
    return keys


def test_the_tests_session_runs_the_default_profile_and_explore_its_own():
    assert "HYPOTHESIS_PROFILE" not in _session_env("tests")
    assert "HYPOTHESIS_PROFILE" in _session_env("explore")
