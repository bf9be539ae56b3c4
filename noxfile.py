"""Sessions of tpik-lab: each installs what it needs into its own virtual environment."""

import nox

nox.options.sessions = ["tests"]
nox.options.reuse_existing_virtualenvs = True


@nox.session(python="3.11")
def tests(session: nox.Session) -> None:
    """Run the test suite (pytest + hypothesis) on two workers."""
    session.install("-e", ".[test]")
    session.run("pytest", "-n", "2", *session.posargs)


def _run_scenarios(session: nox.Session, *names: str) -> None:
    for name in names:
        session.run(
            "tpik-lab", "run", f"scenarios/{name}.yaml", "--out", f"results/{name}", "--print-summary"
        )


@nox.session(python="3.11")
def ex2(session: nox.Session) -> None:
    """Mission 2 (bimanual): the nominal carry and the stress run; writes results/ex2*/."""
    session.install("-e", ".")
    _run_scenarios(session, "ex2", "ex2_stress")


@nox.session(python="3.11")
def lint(session: nox.Session) -> None:
    """Check style and common mistakes with ruff."""
    session.install("ruff>=0.17,<0.18")  # formatting changes between minor versions
    session.run("ruff", "check", ".")
    session.run(
        "ruff", "format", "--check", "--diff", "controllers", "diagrams", "report", "tests", "noxfile.py"
    )
