"""The ``tpik-lab run`` command: exit codes, one-line errors, and a good result folder that no failed
run can damage (invalid scenario, failure mid-simulation, failure while writing).

Exit codes: 0 ran, 1 the run failed, 2 invalid input.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import diagrams.results
from diagrams.cli import EXIT_FAILED, EXIT_INVALID, EXIT_OK, main
from diagrams.systems.integrator import KinematicIntegrator

REPO = Path(__file__).resolve().parents[1]
QUIET = "recording:\n  meshcat_recording: false\n"
GOOD_UVMS = "mission: uvms\nduration_s: 0.5\n" + QUIET


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "diagrams.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip()]


def assert_one_line_error(stderr: str, *fragments: str) -> str:
    lines = error_lines(stderr)
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


# ----- invalid input, as a user runs it (subprocess) ---------------------------------------------
@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("cell:\n  joint_limits:\n    bufer_rad: 0.1\n", "cell.joint_limits.bufer_rad"),
        ("dt_s: .nan\n", "dt_s"),
        ("mission: uvms\nuvms:\n  eta0: [1.0, 2.0]\n", "uvms.eta0"),
    ],
    ids=["unknown_nested_key", "nan", "short_list"],
)
def test_invalid_scenario_exits_2_with_one_line(tmp_path, text, field):
    path = write(tmp_path / "bad.yaml", text)
    out = tmp_path / "out"
    result = cli("run", path, "--out", out, cwd=tmp_path)
    assert result.returncode == EXIT_INVALID, result.stderr
    line = assert_one_line_error(result.stderr, "invalid scenario", field, "bad.yaml")
    assert line.startswith("tpik-lab:")
    assert result.stdout == ""
    assert not out.exists()
    assert not (tmp_path / "results").exists()


def test_missing_scenario_file_exits_2(tmp_path):
    result = cli("run", tmp_path / "absent.yaml", "--out", tmp_path / "out", cwd=tmp_path)
    assert result.returncode == EXIT_INVALID
    assert_one_line_error(result.stderr, "absent.yaml")


def test_build_time_error_exits_2_with_one_line(tmp_path):
    """Joint positions outside the limits are found when the diagram is built."""
    path = write(
        tmp_path / "limits.yaml",
        "mission: bimanual\ncell:\n  q0_left_rad: [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n" + QUIET,
    )
    result = cli("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert result.returncode == EXIT_INVALID, result.stderr
    assert_one_line_error(result.stderr, "invalid scenario", "cell.q0_left_rad")
    assert not (tmp_path / "out").exists()


def test_build_time_error_names_the_file(tmp_path):
    path = write(
        tmp_path / "limits.yaml",
        "mission: bimanual\ncell:\n  q0_left_rad: [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n" + QUIET,
    )
    result = cli("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert result.returncode == EXIT_INVALID
    assert_one_line_error(result.stderr, "cell.q0_left_rad", "limits.yaml")


def test_build_time_error_with_recording_is_one_line(tmp_path):
    path = write(
        tmp_path / "limits.yaml",
        "mission: bimanual\ncell:\n  q0_left_rad: [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n",
    )
    result = cli("run", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert result.returncode == EXIT_INVALID
    assert_one_line_error(result.stderr, "invalid scenario", "cell.q0_left_rad")


def test_bad_broker_section_exits_2(tmp_path, capsys):
    # Every mission has its diagram now: mission 3's link parameters are checked at load.
    path = write(
        tmp_path / "coop.yaml", "mission: cooperative\ncooperative:\n  broker:\n    timeout_s: -1.0\n" + QUIET
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_INVALID
    assert_one_line_error(capsys.readouterr().err, "cooperative.broker.timeout_s")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv", [[], ["run"], ["fly", "x.yaml"]], ids=["nothing", "no_scenario", "bad_command"]
)
def test_bad_command_line_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == EXIT_INVALID
    assert "usage" in capsys.readouterr().err


# ----- a good result survives failed runs (in-process) ---------------------------------------------
def folder_state(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


@pytest.fixture
def good_result(tmp_path, capsys):
    """A results folder written by a successful run, and its bytes."""
    scenario = write(tmp_path / "good.yaml", GOOD_UVMS)
    out = tmp_path / "results" / "good"
    assert main(["run", str(scenario), "--out", str(out)]) == EXIT_OK
    captured = capsys.readouterr()
    assert str(out) in captured.out
    state = folder_state(out)
    assert set(state) == {"log.npz", "summary.json"}
    return out, state, os.stat(out).st_ino


def assert_untouched(out: Path, state: dict, inode: int) -> None:
    assert folder_state(out) == state  # byte-identical summary.json and log.npz
    assert os.stat(out).st_ino == inode  # the very same folder, not a copy
    assert sorted(os.listdir(out.parent)) == [out.name]  # no temporary or backup folders left


def test_invalid_scenario_leaves_the_good_result(tmp_path, good_result, capsys):
    out, state, inode = good_result
    bad = write(tmp_path / "bad.yaml", "mission: uvms\nduration_s: 0\n")
    assert main(["run", str(bad), "--out", str(out)]) == EXIT_INVALID
    assert_one_line_error(capsys.readouterr().err, "duration_s")
    assert_untouched(out, state, inode)


def test_failure_mid_run_exits_1_and_leaves_the_good_result(tmp_path, good_result, capsys, monkeypatch):
    out, state, inode = good_result
    calls = {"n": 0}
    step = KinematicIntegrator.step

    def failing_step(self, q, ydot, t):
        calls["n"] += 1
        if calls["n"] > 50:
            raise RuntimeError("integrator exploded")
        return step(self, q, ydot, t)

    monkeypatch.setattr(KinematicIntegrator, "step", failing_step)
    assert main(["run", str(tmp_path / "good.yaml"), "--out", str(out)]) == EXIT_FAILED
    assert calls["n"] == 51  # it did fail mid-way, after 50 steps
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, "run failed", "integrator exploded")
    assert "results:" not in captured.out
    assert_untouched(out, state, inode)


def test_failure_while_writing_exits_1_and_leaves_the_good_result(tmp_path, good_result, capsys, monkeypatch):
    """A failure after the temporary folder holds log.npz: it is removed, the old folder kept."""
    out, state, inode = good_result

    def broken_summary(x):
        assert any(p.name.endswith(".tmp") for p in out.parent.iterdir())  # mid-write indeed
        raise OSError("disk full")

    monkeypatch.setattr(diagrams.results, "_jsonable", broken_summary)
    assert main(["run", str(tmp_path / "good.yaml"), "--out", str(out)]) == EXIT_FAILED
    assert_one_line_error(capsys.readouterr().err, "run failed", "disk full")
    assert_untouched(out, state, inode)


def test_failure_at_the_final_rename_leaves_the_good_result(tmp_path, good_result, capsys, monkeypatch):
    out, state, inode = good_result
    rename = Path.rename

    def failing_rename(self, target):
        if self.name.endswith(".tmp"):
            raise OSError("rename failed")
        return rename(self, target)

    monkeypatch.setattr(Path, "rename", failing_rename)
    assert main(["run", str(tmp_path / "good.yaml"), "--out", str(out)]) == EXIT_FAILED
    capsys.readouterr()
    assert_untouched(out, state, inode)


def test_multiline_failure_is_one_line(tmp_path, good_result, capsys, monkeypatch):
    out, state, inode = good_result

    def failing_step(self, q, ydot, t):
        raise RuntimeError("first line\nsecond line")

    monkeypatch.setattr(KinematicIntegrator, "step", failing_step)
    assert main(["run", str(tmp_path / "good.yaml"), "--out", str(out)]) == EXIT_FAILED
    assert_one_line_error(capsys.readouterr().err, "run failed")


def test_successful_rerun_replaces_the_result_cleanly(tmp_path, good_result, capsys):
    out, state, _ = good_result
    longer = write(tmp_path / "longer.yaml", GOOD_UVMS.replace("duration_s: 0.5", "duration_s: 0.25"))
    assert main(["run", str(longer), "--out", str(out)]) == EXIT_OK
    capsys.readouterr()
    assert folder_state(out)["summary.json"] != state["summary.json"]
    assert sorted(os.listdir(out.parent)) == [out.name]


# ----- several scenarios in one command (what nox -s ex2 / ex3 run) ------------------------------
def test_several_scenarios_run_on_two_workers_into_their_folders(tmp_path):
    """Two files, two worker processes: each run's folder under --results, each summary the one a
    single run of that file writes (same simulated time, same metrics)."""
    a = write(tmp_path / "a.yaml", GOOD_UVMS)
    b = write(tmp_path / "b.yaml", "mission: uvms\nduration_s: 0.25\n" + QUIET)
    result = cli("run", a, b, "--results", tmp_path / "res", "--workers", "2", cwd=tmp_path)
    assert result.returncode == EXIT_OK, result.stderr

    summaries = {n: json.loads((tmp_path / "res" / n / "summary.json").read_text()) for n in ("a", "b")}
    assert summaries["a"]["run"]["sim_time_s"] == pytest.approx(0.5)
    assert summaries["b"]["run"]["sim_time_s"] == pytest.approx(0.25)
    assert main(["run", str(b), "--out", str(tmp_path / "single")]) == EXIT_OK
    single = json.loads((tmp_path / "single" / "summary.json").read_text())
    assert single["metrics"] == summaries["b"]["metrics"]
    assert "results:" in result.stdout and str(tmp_path / "res" / "a") in result.stdout


def test_several_scenarios_one_invalid_runs_none(tmp_path):
    a = write(tmp_path / "a.yaml", GOOD_UVMS)
    bad = write(tmp_path / "bad.yaml", "mission: uvms\ndt_s: -1\n")
    result = cli("run", a, bad, "--results", tmp_path / "res", cwd=tmp_path)
    assert result.returncode == EXIT_INVALID
    assert_one_line_error(result.stderr, "invalid scenario", "bad.yaml", "dt_s")
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [(["--out", "x"], "--results DIR"), (["--workers", "0"], "--workers"), (["--meshcat"], "one scenario")],
    ids=["out_with_several", "zero_workers", "meshcat_with_several"],
)
def test_several_scenarios_bad_options_exit_2(tmp_path, capsys, extra, fragment):
    a = write(tmp_path / "a.yaml", GOOD_UVMS)
    b = write(tmp_path / "b.yaml", GOOD_UVMS)
    assert main(["run", str(a), str(b), *extra]) == EXIT_INVALID
    assert fragment in capsys.readouterr().err


def test_several_scenarios_sharing_a_name_exit_2(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    a = write(tmp_path / "a.yaml", GOOD_UVMS)
    a2 = write(tmp_path / "d" / "a.yaml", GOOD_UVMS)
    assert main(["run", str(a), str(a2), "--results", str(tmp_path / "res")]) == EXIT_INVALID
    assert "share a name" in capsys.readouterr().err
    assert not (tmp_path / "res").exists()


def test_workers_start_the_longest_runs_first():
    """Scheduling on workers: the largest expected cost first (a dynamic run's simulated second
    counts double), ties in the given order."""
    from diagrams.cli import longest_first, run_cost
    from diagrams.scenario import load_scenario

    assert longest_first([10.0, 64.0, 10.0, 45.0]) == [1, 3, 0, 2]
    root = Path(__file__).resolve().parents[1] / "scenarios"
    kinematic, dynamic = load_scenario(root / "ex2.yaml"), load_scenario(root / "ex2_dynamic.yaml")
    assert run_cost(kinematic) == kinematic.duration_s
    assert run_cost(dynamic) == 2.0 * dynamic.duration_s
    uvms = load_scenario(root / "ex1_dynamic.yaml")
    assert run_cost(uvms) == 2.0 * uvms.duration_s
