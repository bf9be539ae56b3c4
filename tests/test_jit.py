"""The compiler switch (controllers/jit.py): the optimisation level it asks of numba."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def test_jit_once_compiles_one_signature_for_every_layout_and_writability():
    """``jit_once`` functions take Drake's column-major poses, C-ordered copies and read-only
    constants with one compilation (each extra one costs a fresh checkout ~1-3 s), same values."""
    from controllers.grasp_wrench import grip_wrench
    from controllers.se3 import pose_error, pose_twist, saturated_twist

    rng = np.random.default_rng(7)
    X_WA = np.asfortranarray(_pose(rng))
    X_WG = _pose(rng)
    frozen = X_WG.copy()
    frozen.setflags(write=False)
    for a, g in ((X_WA, X_WG), (np.ascontiguousarray(X_WA), frozen), (X_WG[:, :], np.asfortranarray(X_WA))):
        expected = saturated_twist(pose_error(a, g), 2.0, 0.3, 0.2)
        np.testing.assert_array_equal(pose_twist(a, g, 2.0, 0.3, 0.2), expected)
    assert len(pose_twist.dispatcher.signatures) == 1
    eye = np.eye(4)
    eye.setflags(write=False)
    gains = np.array([1e4, 50.0, 300.0, 2.0])
    for X in (X_WA, X_WG, frozen, eye):
        X_F = np.asfortranarray(X)
        grip_wrench(X, np.ones(3), np.ones(3), eye, X_F, np.zeros(3), frozen[:3, 0], X, gains)
    assert len(grip_wrench.dispatcher.signatures) == 1


def _pose(rng) -> np.ndarray:
    from controllers.se3 import pose, rotation_exp

    return pose(rotation_exp(rng.normal(size=3)), rng.normal(size=3))
