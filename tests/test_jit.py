"""The compiler switch (controllers/jit.py): the optimisation level it asks of numba."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")


def _opt(env: dict) -> int:
    code = "import controllers.jit, numba; print(int(numba.config.OPT))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


def test_numba_compiles_at_level_2_unless_the_user_says_otherwise():
    """Level 2 halves the kernel's compile time (benchmarks.compile_time) with the same bits; a
    ``NUMBA_OPT`` the user set wins."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_OPT"}
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[1]), env.get("PYTHONPATH", "")])
    assert _opt(env) == 2
    assert _opt({**env, "NUMBA_OPT": "3"}) == 3
