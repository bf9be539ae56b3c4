"""What ``tpik-lab run`` shows and how it exits: a progress bar per run (also from worker processes),
at most three lines per run after it, no Drake INFO line, the scenario's ``expect:`` on the run's line,
and exit 1 when a run misses it (the worst status of several runs wins, serially and on workers)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from diagrams.cli import EXIT_FAILED, EXIT_INVALID, EXIT_OK, main
from report.results import load_runs
from report.summary import summary_rows

REPO = Path(__file__).resolve().parents[1]
QUIET = "recording:\n  meshcat_recording: false\n"
SHORT = "mission: uvms\nduration_s: 0.5\n"
# 0.5 s of mission 1 reaches nothing: expecting that is met, expecting the goal is not.
MET = SHORT + 'expect: {goal: not_reached, because: "half a second is too short"}\n' + QUIET
MISSED = SHORT + "expect: {goal: reached}\n" + QUIET
NONE = SHORT + QUIET


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return str(path)


def cli(*args, cwd: Path, progress: bool = False) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "TPIK_LAB_PROGRESS": "1" if progress else "0"}
    return subprocess.run(
        [sys.executable, "-m", "diagrams.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


@pytest.fixture
def files(tmp_path):
    return {name: write(tmp_path / f"{name}.yaml", text) for name, text in [("met", MET), ("missed", MISSED)]}


def test_expectation_met_exits_0_and_says_it(tmp_path, files, capsys):
    assert main(["run", files["met"], "--out", str(tmp_path / "out")]) == EXIT_OK
    out = capsys.readouterr().out
    (line,) = [x for x in out.splitlines() if x.startswith("met ")]
    assert "not reached" in line and "expected: not reached, half a second is too short" in line
    assert "NOT MET" not in line


def test_expectation_missed_exits_1_and_keeps_the_results(tmp_path, files, capsys):
    out = tmp_path / "out"
    assert main(["run", files["missed"], "--out", str(out)]) == EXIT_FAILED
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("missed ")]
    assert "NOT MET, expected: reached" in line
    summary = json.loads((out / "summary.json").read_text())  # written: it shows why
    assert summary["scenario"]["expect"] == {"goal": "reached", "because": "", "safety_active": []}


def test_no_expectation_exits_0(tmp_path, capsys):
    assert main(["run", write(tmp_path / "none.yaml", NONE), "--out", str(tmp_path / "out")]) == EXIT_OK
    assert "expected" not in capsys.readouterr().out


def test_worst_status_wins_serially(tmp_path, files, capsys):
    good2 = write(tmp_path / "met2.yaml", MET)
    res = tmp_path / "res"
    assert main(["run", files["met"], good2, "--results", str(res), "--workers", "1"]) == EXIT_OK
    assert (
        main(["run", files["met"], files["missed"], "--results", str(res), "--workers", "1"]) == EXIT_FAILED
    )
    assert (
        main(["run", files["missed"], files["met"], "--results", str(res), "--workers", "1"]) == EXIT_FAILED
    )
    # The report's summary lists each run with its expectation, and the one that missed it.
    rows = {r.scenario: r for r in summary_rows(load_runs(res))}
    assert [name for name, r in rows.items() if not r.met_expectation] == ["missed"]
    assert rows["met"].expected == "goal not reached: half a second is too short"
    assert rows["missed"].outcome == "goal not reached" and rows["missed"].expected == "goal reached"


def test_worst_status_wins_on_workers(tmp_path, files):
    good2 = write(tmp_path / "met2.yaml", MET)
    ok = cli("run", files["met"], good2, "--results", tmp_path / "a", "--workers", "2", cwd=tmp_path)
    assert ok.returncode == EXIT_OK, ok.stderr
    bad = cli(
        "run", files["met"], files["missed"], "--results", tmp_path / "b", "--workers", "2", cwd=tmp_path
    )
    assert bad.returncode == EXIT_FAILED, bad.stderr
    assert "NOT MET, expected: reached" in bad.stdout


def test_progress_bars_from_workers_then_at_most_three_lines_per_run(tmp_path):
    """Two runs on two workers, bars forced on (stderr is a pipe here): each run's bar shows its
    simulated time, real-time factor and action; stdout has three lines per run; Drake's INFO line
    (``Meshcat listening``: one run records) is not printed."""
    a = write(tmp_path / "a.yaml", "mission: uvms\nduration_s: 1.0\n")  # records: Meshcat starts
    b = write(tmp_path / "b.yaml", NONE)
    done = cli("run", a, b, "--results", tmp_path / "res", "--workers", "2", cwd=tmp_path, progress=True)
    assert done.returncode == EXIT_OK, done.stderr
    frames = done.stderr.replace("\r", "\n").splitlines()
    for name, total in (("a", "1.0"), ("b", "0.5")):
        bars = [f for f in frames if f.startswith(f"{name} ") and f"/{total} s simulated" in f]
        assert any("x real time, safe_navigation" in f for f in bars), bars
    assert "Meshcat" not in done.stderr + done.stdout and "INFO" not in done.stderr + done.stdout
    lines = done.stdout.splitlines()
    assert len(lines) == 6, lines
    assert {x.split()[0] for x in lines[0::3]} == {"a", "b"}
    assert all("results:" in x for x in lines[2::3])


def test_progress_bar_of_a_serial_run(tmp_path):
    done = cli(
        "run", write(tmp_path / "b.yaml", NONE), "--out", tmp_path / "out", cwd=tmp_path, progress=True
    )
    assert done.returncode == EXIT_OK, done.stderr
    assert "0.5 s simulated" in done.stderr and "safe_navigation" in done.stderr
    assert len(done.stdout.splitlines()) == 3


def test_print_summary_prints_the_metrics(tmp_path, capsys):
    path = write(tmp_path / "n.yaml", NONE)
    assert main(["run", path, "--out", str(tmp_path / "quiet")]) == EXIT_OK
    assert "{" not in capsys.readouterr().out
    assert main(["run", path, "--out", str(tmp_path / "loud"), "--print-summary"]) == EXIT_OK
    out = capsys.readouterr().out
    metrics = json.loads(out[out.index("{") :])
    assert metrics == json.loads((tmp_path / "loud" / "summary.json").read_text())["metrics"]


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("expect: {goal: maybe}\n", "expect.goal"),
        ("expect: {goal: not_reached}\n", "expect.because"),
        ("expect: {goal: reached, why: x}\n", "expect.why"),
    ],
    ids=["unknown_goal", "no_reason", "unknown_key"],
)
def test_bad_expectation_exits_2_naming_the_field(tmp_path, capsys, text, field):
    path = write(tmp_path / "bad.yaml", SHORT + text + QUIET)
    assert main(["run", path, "--out", str(tmp_path / "out")]) == EXIT_INVALID
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err
    assert not (tmp_path / "out").exists()


def test_scenarios_that_fail_on_purpose_say_why():
    """Every shipped scenario that demonstrates a failure names its reason; the nominal ones expect
    their goal (so a regression exits 1)."""
    from diagrams.scenario import load_scenario

    expect = {p.stem: load_scenario(p).expect for p in sorted((REPO / "scenarios").glob("*.yaml"))}
    on_purpose = {n for n, e in expect.items() if e.goal == "not_reached"}
    assert on_purpose == {
        "ex1_q5_lab",
        "ex1_q6_no_workspace",
        "ex2_stress",
        "ex3_stress",
    }
    assert all(expect[n].because for n in on_purpose)
    assert {
        "ex1",
        "ex1_dynamic",
        "ex1_q6_workspace",
        "ex1_relief",
        "ex1_tilted",
        "ex2",
        "ex3",
        "ex3_lossy",
    } <= {n for n, e in expect.items() if e.goal == "reached"}


def test_a_run_line_names_what_its_goal_measures():
    """Mission 1's goal report measures the vehicle from the waypoint (navigation), the hull above the
    seabed (the landing plan: Q4's runs) or the tool from the nodule (the whole mission)."""
    from diagrams.cli import _goal_words
    from diagrams.scenario import load_scenario

    words = {
        name: _goal_words(load_scenario(REPO / "scenarios" / f"{name}.yaml"))
        for name in ("ex1_navigation", "q4/ex1_q4_gate_floor_01_h0", "ex1", "ex2")
    }
    assert words == {
        "ex1_navigation": "vehicle {d} from the waypoint",
        "q4/ex1_q4_gate_floor_01_h0": "hull {d} above the seabed",
        "ex1": "tool {d} from the nodule",
        "ex2": "object {d} from its goal",
    }
