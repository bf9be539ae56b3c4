"""``expect.safety_active``: a stress scenario names the safety rows that must reach 0.5 during its
carry / cooperation, and a run whose rows stay below exits 1 (the logic on synthetic metrics of both
missions' shapes, then through the CLI on short runs)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from diagrams.cli import EXIT_FAILED, EXIT_INVALID, EXIT_OK, main
from diagrams.expect import expectation, expectation_text, safety_peaks

REPO = Path(__file__).resolve().parents[1]

# The shapes of summary.json's safety reports: mission 2 one list (task names carry the arm, joint
# rows too), mission 3 one list per arm (task and row names without it).
M2 = {
    "safety_during_carry": [
        {"task": "joint_limits_right", "row": "right_q2", "max_activation": 0.51, "time_above_half_s": 0.2},
        {"task": "joint_limits_right", "row": "right_q4", "max_activation": 0.49, "time_above_half_s": 0.0},
        {"task": "joint_limits_left", "row": "left_q4", "max_activation": 0.7, "time_above_half_s": 3.0},
        {"task": "min_altitude_left", "row": "h", "max_activation": 0.6, "time_above_half_s": 1.0},
    ]
}
M3 = {
    "safety_during_cooperate": {
        "left": [{"task": "min_altitude", "row": "h", "max_activation": 0.3, "time_above_half_s": 0.0}],
        "right": [
            {"task": "joint_limits", "row": "q4", "max_activation": 0.55, "time_above_half_s": 2.0},
            {"task": "min_altitude", "row": "h", "max_activation": 0.5, "time_above_half_s": 0.0},
        ],
    }
}
NOT_REACHED = {"reached": False}


def test_safety_peaks_name_each_row_by_arm_for_both_missions():
    assert safety_peaks(M2) == {"right_q2": 0.51, "right_q4": 0.49, "left_q4": 0.7, "left_min_altitude": 0.6}
    assert safety_peaks(M3) == {"left_min_altitude": 0.3, "right_q4": 0.55, "right_min_altitude": 0.5}
    assert safety_peaks({"goal": {}}) is None  # mission 1 reports no carry / cooperation rows


@pytest.mark.parametrize(
    ("rows", "peaks", "met", "short"),
    [
        (["right_q4", "right_min_altitude"], safety_peaks(M3), True, {}),  # 0.5 itself counts
        (["right_q2", "right_q4"], safety_peaks(M2), False, {"right_q4": 0.49}),
        (["left_q4", "left_min_altitude"], safety_peaks(M2), True, {}),
        (["right_q4", "right_q6"], safety_peaks(M3), False, {"right_q6": 0.0}),  # never active
        (["right_q4"], None, False, {"right_q4": 0.0}),  # no report: not met
    ],
)
def test_every_named_row_must_reach_half(rows, peaks, met, short):
    e = expectation({"goal": "not_reached", "because": "x", "safety_active": rows}, NOT_REACHED, peaks)
    assert e["met"] is met and e["safety_short"] == short
    text = expectation_text(e)
    assert text.endswith(f"expected: not reached, x; {', '.join(rows)} at >= 0.5")
    assert text.startswith("NOT MET (") == (not met)
    for r, a in short.items():
        assert f"{r} peaked at {a:.2f}" in text


def test_the_goal_and_the_rows_must_both_hold():
    rows = {"goal": "not_reached", "because": "x", "safety_active": ["right_q4"]}
    assert expectation(rows, {"reached": True}, safety_peaks(M3))["met"] is False  # rows met, goal not
    assert expectation({"safety_active": ["right_q4"]}, {"reached": True}, safety_peaks(M3))["met"] is True
    assert expectation({"goal": "reached"}, {"reached": True})["met"] is True  # no rows: goal only
    assert expectation({}, None)["met"] is None and expectation_text(expectation({}, None)) == ""


QUIET = "recording:\n  meshcat_recording: false\n"


@pytest.mark.parametrize(
    ("text", "field", "says"),
    [
        ("mission: uvms\nexpect: {safety_active: [right_q4]}\n", "expect.safety_active", "only missions"),
        ("mission: bimanual\nexpect: {safety_active: [right_q8]}\n", "expect.safety_active[0]", "right_q8"),
        (
            "mission: cooperative\nexpect: {safety_active: [right_q4, left_altitude]}\n",
            "expect.safety_active[1]",
            "left_altitude",
        ),
        ("mission: bimanual\nexpect: {safety_active: [left_q1, left_q1]}\n", "expect.safety_active", "twice"),
        ("mission: bimanual\nexpect: {safety_active: right_q4}\n", "expect.safety_active", "expected a list"),
    ],
    ids=["mission_1", "no_such_joint", "no_such_task", "twice", "not_a_list"],
)
def test_a_bad_safety_expectation_exits_2_naming_the_field(tmp_path, capsys, text, field, says):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "duration_s: 0.5\n" + QUIET)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_INVALID
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{field}:" in err[0] and says in err[0], err
    assert not (tmp_path / "out").exists()


def _stress_head(seconds: float, rows: str) -> str:
    """ex2_stress cut to ``seconds`` (its grasp is at 4.75 s), expecting ``rows`` at 0.5."""
    raw = (REPO / "scenarios" / "ex2_stress.yaml").read_text()
    lines = [x for x in raw.splitlines() if not x.startswith(("expect:", "duration_s:"))]
    return "\n".join(lines) + f"\nduration_s: {seconds}\nexpect: {{safety_active: [{rows}]}}\n" + QUIET


def test_a_stress_run_that_stops_stressing_exits_1(tmp_path, capsys):
    """The first seconds of ex2_stress's carry: its right elbow (q4) is past 0.5 from 12.97 s (the
    grasp is at 4.75 s), its left q4 never is; expecting the right one is met (exit 0), the left one
    not (exit 1, the results written all the same, the line naming the row and its peak)."""
    good, bad = tmp_path / "good.yaml", tmp_path / "bad.yaml"
    good.write_text(_stress_head(14.0, "right_q4"))
    bad.write_text(_stress_head(14.0, "right_q4, left_q4"))
    assert main(["run", str(good), "--out", str(tmp_path / "good")]) == EXIT_OK
    assert "NOT MET" not in capsys.readouterr().out
    assert main(["run", str(bad), "--out", str(tmp_path / "bad")]) == EXIT_FAILED
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("bad ")]
    assert "NOT MET (left_q4 peaked at 0.00), expected: right_q4, left_q4 at >= 0.5" in line
    summary = json.loads((tmp_path / "bad" / "summary.json").read_text())
    assert summary["scenario"]["expect"]["safety_active"] == ["right_q4", "left_q4"]
