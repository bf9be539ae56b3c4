"""Sessions of tpik-lab: each installs what it needs into its own virtual environment under .nox/.

Sessions run on the interpreter nox runs under (no pinned version): README lists the
supported ones. With uv beside nox (``pip install 'nox[uv]'``, as the README's commands do) every
environment is made by uv from its package cache with hard links: the six main sessions' environments
then share one copy of Drake and the rest on disk (``du -sh .nox`` counts it once), and setting one
up from a warm cache takes seconds. Without uv, nox falls back to virtualenv and pip (a full copy
per session).
"""

import hashlib
import os
from pathlib import Path

import nox

nox.options.sessions = ["tests"]
nox.options.reuse_existing_virtualenvs = True
nox.options.default_venv_backend = "uv|virtualenv"
# Hard links from uv's cache (uv's default on Linux, said here because .nox's size depends on it);
# on another file system than the cache uv copies instead, and says so.
os.environ.setdefault("UV_LINK_MODE", "hardlink")
# Installed packages' bytecode compiled once at set-up, as pip does by default (uv does not): where
# Python may not write .pyc files (PYTHONDONTWRITEBYTECODE, a read-only environment), every process
# would otherwise compile numpy's, Drake's and matplotlib's sources again, ~1 s per process (measured:
# importing the simulation 2.1-2.4 s -> 0.8-1.4 s wall). Set-up takes ~10 s longer per environment.
os.environ.setdefault("UV_COMPILE_BYTECODE", "1")


def _install_project(session: nox.Session, extras: str = "") -> None:
    """``pip install -e .[extras]`` unless this environment already holds that install of this
    ``pyproject.toml`` (a stamp in the environment says so): an editable install follows the sources
    by itself, and re-installing costs every session about 2 s. A changed ``pyproject.toml`` (new
    dependencies, entry points) installs again; ``nox --reinstall`` starts from a fresh environment."""
    spec = f".[{extras}]" if extras else "."
    stamp = Path(session.virtualenv.location) / ".tpik-lab-install"
    key = hashlib.sha256(Path("pyproject.toml").read_bytes() + spec.encode()).hexdigest()
    if stamp.is_file() and stamp.read_text() == key:
        session.log(f"tpik-lab ({spec}) is installed from this pyproject.toml: not installing again")
        return
    session.install("-e", spec)
    stamp.write_text(key)


@nox.session
def tests(session: nox.Session) -> None:
    """Run the test suite (pytest + hypothesis) on two workers."""
    _install_project(session, "test")
    session.run("pytest", "-n", "2", *session.posargs)


@nox.session
def explore(session: nox.Session) -> None:
    """The property tests with new random examples on every run, ten times as many as ``tests``
    (Hypothesis profile ``explore``, tests/profiles.py); pin a failure found here as an ``@example``."""
    _install_project(session, "test")
    explore_env = {"HYPOTHESIS_PROFILE": "explore"}
    session.run("pytest", "-n", "2", "-m", "not slow", *session.posargs, env=explore_env)


def _run_scenarios(session: nox.Session, *names: str, options: tuple[str, ...] = ()) -> None:
    """Every named scenario into results/<name>/, on one worker process per core: a progress bar
    per run, then its line (``options``: more ``tpik-lab run`` options, e.g. ``--print-summary``)."""
    files = [f"scenarios/{name}.yaml" for name in names]
    session.run("tpik-lab", "run", *files, "--results", "results", *options)


@nox.session
def ex2(session: nox.Session) -> None:
    """Mission 2 (bimanual): the nominal carry, the stress run and the nominal carry on the dynamic
    cell; writes results/ex2*/."""
    _install_project(session)
    _run_scenarios(session, "ex2", "ex2_stress", "ex2_dynamic", options=tuple(session.posargs))


@nox.session
def ex3(session: nox.Session) -> None:
    """Mission 3 (cooperative): nominal, stress, lossy-link runs and the nominal run on the dynamic
    cell; writes results/ex3*/."""
    _install_project(session)
    _run_scenarios(session, "ex3", "ex3_stress", "ex3_lossy", "ex3_dynamic", options=tuple(session.posargs))


@nox.session
def robustness(session: nox.Session) -> None:
    """Seeded randomized sweeps of every mission on worker processes (``-- --workers N``,
    ``-- --scheduler tcp://...``); writes results/robustness/robustness.json and its table, and
    each failing draw's scenario file to results/robustness/failures/; then mission 1 with altimeter
    outages (results/ex1_dropout*/, ~20 s each: too slow for ``ex1``)."""
    _install_project(session, "sweep")
    session.run("tpik-lab", "sweep", "--dump-failures", "results/robustness/failures", *session.posargs)
    _run_scenarios(session, "ex1_dropout", "ex1_dropout_nan")


def _q4_grid() -> list[str]:
    """Q4's generated landing variants (``scenarios/q4/``, ``python -m report.ex1_runs --write-q4``)."""
    return sorted(f"q4/{p.stem}" for p in Path("scenarios/q4").glob("*.yaml"))


@nox.session
def ex1(session: nox.Session) -> None:
    """Mission 1 (UVMS): the nominal mission, Q5 (the lab's setup), the Q6 pair (workspace task
    off/on), the safety tasks acting (a ridge on the route, a tilted start) and Q4's grid (four
    landing variants x three alignment gains x three headings); writes results/ex1*/ (the list is
    report.ex1_runs.EX1_RUNS; ``python -m report.ex1_runs`` prints their landings again)."""
    _install_project(session)
    _run_scenarios(
        session,
        "ex1",
        "ex1_q5_lab",
        "ex1_q6_no_workspace",
        "ex1_q6_workspace",
        "ex1_relief",
        "ex1_tilted",
        "ex1_dynamic",
        *_q4_grid(),
        options=tuple(session.posargs),
    )


BENCH_PACKAGES = (
    "pin-pink>=4.4,<5",
    "pin>=4.1,<5",
    "qpsolvers>=4.13,<5",
    "daqp>=0.11,<0.12",
    "quadprog>=0.1.14,<0.2",
)
"""The other contenders of problem A: installed here only, never project dependencies."""


@nox.session
def bench(session: nox.Session) -> None:
    """Benchmarks vs pink and Drake's differential IK, per-step TPIK times, real-time factors;
    writes results/bench/bench.json and prints a table (asserts nothing about time)."""
    _install_project(session)
    session.install(*BENCH_PACKAGES)
    session.run("python", "-m", "benchmarks", *session.posargs)
    session.run("python", "-m", "benchmarks.compile_time")  # numba's optimisation level: compile vs call


@nox.session
def report(session: nox.Session) -> None:
    """The lab report from results/ (run the missions first): report/build/report.html and .pdf."""
    _install_project(session)
    session.run("tpik-lab", "report", "--results", "results", "--out", "report/build", *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """Check style and common mistakes with ruff."""
    session.install("ruff>=0.17,<0.18")  # formatting changes between minor versions
    session.run("ruff", "check", ".")
    session.run(
        "ruff",
        "format",
        "--check",
        "--diff",
        "controllers",
        "diagrams",
        "report",
        "tests",
        "benchmarks",
        "noxfile.py",
    )
