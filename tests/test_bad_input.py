"""Bad input, as a new user feeds it to ``tpik-lab run``: every malformed or inconsistent scenario
exits 2 with one line naming the file, the field and what was expected, no traceback, and an
existing good result in the output folder stays byte-identical. An unreachable goal is not an
error: the run goes to its duration, says "goal not reached" and how far, and safety holds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from diagrams.cli import EXIT_INVALID, EXIT_OK, main
from diagrams.plants.panda_cell import PANDA_QDOT_MAX_RAD_S
from diagrams.plants.uvms import HULL_BOTTOM_P_V, ROBUST_ARM_QDOT_MAX_RAD_S
from diagrams.scenario import _HULL_BOTTOM_DEPTH_M, MAX_SCENARIO_BYTES

REPO = Path(__file__).resolve().parents[1]
M = "mission: bimanual\n"
U = "mission: uvms\n"
QUIET = "recording:\n  meshcat_recording: false\n"

# (id, file text (str, or bytes written as they are), field named in the message or None, what
# the message must say it expected). Each is run through the CLI into a folder holding a good result.
CASES = [
    # the two defects found by trying it as a new user
    ("empty_file", "", "mission", "required"),
    ("comments_only", "# every default, please\n", "mission", "required"),
    ("no_mission", "duration_s: 1.0\n", "mission", "required"),
    ("latin1_file", M.encode() + "description: caf\xe9\n".encode("latin-1"), None, "not UTF-8"),
    ("utf16_file", (M + "duration_s: 1.0\n").encode("utf-16"), None, "not UTF-8"),
    # unknown key, wrong type, missing or unknown values
    ("unknown_mission", "mission: swim\n", "mission", "expected one of"),
    ("mission_number", "mission: 3\n", "mission", "expected a string"),
    ("unknown_top_key", M + "durration_s: 1.0\n", "durration_s", "unknown field"),
    (
        "unknown_nested_key",
        M + "cell:\n  joint_limits:\n    bufer_rad: 0.1\n",
        "cell.joint_limits.bufer_rad",
        "unknown field",
    ),
    ("unknown_uvms_key", U + "uvms:\n  altimeter:\n    rate: 5.0\n", "uvms.altimeter.rate", "unknown field"),
    # mission 1's dynamic mode
    ("unknown_plant_mode", U + "uvms:\n  plant:\n    mode: wet\n", "uvms.plant.mode", "kinematic or dynamic"),
    (
        "negative_hull_mass",
        U + "uvms:\n  plant:\n    hull:\n      mass_kg: -5.0\n",
        "uvms.plant.hull.mass_kg",
        "> 0",
    ),
    (
        "negative_damping",
        U + "uvms:\n  plant:\n    hull:\n      linear_damping: [20, 40, 40, -30, 50, 70]\n",
        "uvms.plant.hull.linear_damping",
        "must be >= 0",
    ),
    (
        "negative_quadratic_damping",
        U + "uvms:\n  plant:\n    hull:\n      quadratic_damping: [1, 1, 1, 1, -1, 1]\n",
        "uvms.plant.hull.quadratic_damping",
        "must be >= 0",
    ),
    ("zero_time_step", U + "uvms:\n  plant:\n    time_step_s: 0.0\n", "uvms.plant.time_step_s", "> 0"),
    (
        "time_step_not_dividing",
        U + "uvms:\n  plant:\n    time_step_s: 0.003\n",
        "uvms.plant.time_step_s",
        "must divide the control period",
    ),
    (
        "thrusters_cannot_heave",
        U
        + "uvms:\n  plant:\n    thrusters:\n"
        + "".join(
            f"      - {{position_m: [{x}, {y}, 0.0], direction: [{dx}, {dy}, 0.0]}}\n"
            for x, y, dx, dy in [
                (0.5, 0.5, 1, 1),
                (0.5, -0.5, 1, -1),
                (-1, 0.5, 1, -1),
                (-1, -0.5, 1, 1),
                (0, 0.5, 1, 0),
                (0, -0.5, 0, 1),
            ]
        ),
        "uvms.plant.thrusters",
        "actuates only 3 of the hull's 6 DOF",
    ),
    (
        "zero_thrust_limit",
        U + "uvms:\n  plant:\n    thrusters:\n" + "      - {max_thrust_n: 0.0}\n" * 6,
        "uvms.plant.thrusters[0].max_thrust_n",
        "> 0",
    ),
    # mission 1's world: contact, range beams, ridges
    (
        "negative_friction",
        U + "uvms:\n  contact:\n    friction_coefficient: -0.1\n",
        "uvms.contact.friction_coefficient",
        "must be >= 0",
    ),
    (
        "zero_drag",
        U + "uvms:\n  contact:\n    linear_drag_n_s_m: 0.0\n",
        "uvms.contact.linear_drag_n_s_m",
        "> 0",
    ),
    (
        "beam_outside_the_hull",
        U + "uvms:\n  range_beams:\n    beams: [{origin_m: [1.0, 0.0, -0.42]}, {}, {}]\n",
        "uvms.range_beams.beams[0].origin_m",
        "outside the hull's bottom face",
    ),
    (
        "beam_above_the_bottom",
        U + "uvms:\n  range_beams:\n    beams: [{origin_m: [0.0, 0.0, 0.0]}, {}, {}]\n",
        "uvms.range_beams.beams[0].origin_m",
        "not on the hull's bottom face",
    ),
    (
        "beam_rate_zero",
        U + "uvms:\n  range_beams:\n    beams: [{}, {rate_hz: 0.0}, {}]\n",
        "uvms.range_beams.beams[1].rate_hz",
        "must be > 0",
    ),
    (
        "beam_rate_negative",
        U + "uvms:\n  range_beams:\n    beams: [{}, {}, {rate_hz: -5.0}]\n",
        "uvms.range_beams.beams[2].rate_hz",
        "must be > 0",
    ),
    ("two_beams", U + "uvms:\n  range_beams:\n    beams: [{}, {}]\n", "uvms.range_beams.beams", "at least 3"),
    (
        "ridge_width_zero",
        U + "uvms:\n  terrain:\n    ridges: [{width_m: 0.0}]\n",
        "uvms.terrain.ridges[0].width_m",
        "must be > 0",
    ),
    (
        "old_landed_altitude",
        U + "uvms:\n  landed_altitude_m: 0.05\n",
        "uvms.landed_altitude_m",
        "unknown field",
    ),
    ("string_for_float", M + "dt_s: fast\n", "dt_s", "expected a number"),
    ("bool_for_float", M + "duration_s: true\n", "duration_s", "expected a number"),
    ("null_for_float", M + "dt_s:\n", "dt_s", "expected a number"),
    ("scalar_for_list", M + "cell:\n  q0_left_rad: 0.5\n", "cell.q0_left_rad", "expected a list"),
    (
        "string_in_list",
        M + "cell:\n  object_goal_m: [0.6, x, 0.3]\n",
        "cell.object_goal_m[1]",
        "expected a number",
    ),
    (
        "list_for_mapping",
        M + "cell:\n  joint_limits: [0.1, 1.0]\n",
        "cell.joint_limits",
        "expected a mapping",
    ),
    ("float_for_int", M + "seed: 1.5\n", "seed", "expected an integer"),
    (
        "string_for_bool",
        M + "recording:\n  meshcat_recording: maybe\n",
        "recording.meshcat_recording",
        "true or false",
    ),
    ("top_level_list", "- mission: bimanual\n", None, "expected a mapping"),
    (
        "short_q0",
        M + "cell:\n  q0_left_rad: [0.0, -0.76, 0.0, -2.34, 0.0, 1.54]\n",
        "cell.q0_left_rad",
        "7 joint",
    ),
    ("short_goal", M + "cell:\n  object_goal_m: [0.6, 0.4]\n", "cell.object_goal_m", "3 coordinates"),
    ("short_eta0", U + "uvms:\n  eta0: [8.5, 38.5, -36.0, 0.0, -0.06]\n", "uvms.eta0", "6 values"),
    # NaN and inf, zero or negative periods
    ("nan_dt", M + "dt_s: .nan\n", "dt_s", "finite"),
    ("inf_duration", M + "duration_s: .inf\n", "duration_s", "finite"),
    (
        "minus_inf_in_list",
        M + "cell:\n  object_origin_m: [0.5, -.inf, 0.59]\n",
        "cell.object_origin_m[1]",
        "finite",
    ),
    ("nan_in_eta0", U + "uvms:\n  eta0: [8.5, 38.5, .NaN, 0.0, -0.06, 0.5]\n", "uvms.eta0[2]", "finite"),
    ("negative_dt", M + "dt_s: -0.005\n", "dt_s", "> 0"),
    ("zero_dt", M + "dt_s: 0\n", "dt_s", "> 0"),
    ("zero_duration", U + "duration_s: 0\n", "duration_s", "> 0"),
    ("negative_duration", M + "duration_s: -1.0\n", "duration_s", "> 0"),
    ("too_many_steps", M + "duration_s: 1.0e+9\n", "duration_s", "2e6 steps"),
    ("zero_transition", M + "transition_time_s: 0.0\n", "transition_time_s", "> 0"),
    # inverted limits, empty buffers
    (
        "panda_buffers_cross",
        M + "cell:\n  joint_limits:\n    buffer_rad: 1.6\n",
        "cell.joint_limits.buffer_rad",
        "cross",
    ),
    (
        "arm_buffers_cross",
        U + "uvms:\n  joint_limits:\n    buffer_rad: 1.5\n",
        "uvms.joint_limits.buffer_rad",
        "cross",
    ),
    (
        "empty_joint_buffer",
        M + "cell:\n  joint_limits:\n    buffer_rad: 0.0\n",
        "cell.joint_limits.buffer_rad",
        "empty buffer",
    ),
    (
        "empty_height_buffer",
        M + "cell:\n  min_altitude:\n    buffer_m: 0\n",
        "cell.min_altitude.buffer_m",
        "empty buffer",
    ),
    (
        "empty_altitude_buffer",
        U + "uvms:\n  min_altitude:\n    buffer_m: 0.0\n",
        "uvms.min_altitude.buffer_m",
        "empty buffer",
    ),
    (
        "negative_min_height",
        M + "cell:\n  min_altitude:\n    h_min_m: -0.1\n",
        "cell.min_altitude.h_min_m",
        ">= 0",
    ),
    (
        "dropout_always",
        U + "uvms:\n  altimeter:\n    dropout_probability: 1.0\n",
        "uvms.altimeter.dropout_probability",
        "[0, 1)",
    ),
    (
        "q0_beyond_limits",
        M + "cell:\n  q0_left_rad: [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n",
        "cell.q0_left_rad",
        "joints [4]",
    ),
    (
        "arm_q0_beyond_limits",
        U + "uvms:\n  q0_rad: [0.0, 0.0, 0.0, 0.5, 0.0, -1.48, 0.0]\n",
        "uvms.q0_rad",
        "joints [4]",
    ),
    # goals the robots cannot even approach
    (
        "goal_under_table",
        M + "cell:\n  object_goal_m: [0.6, 0.0, -0.1]\n",
        "cell.object_goal_m",
        "above the table",
    ),
    ("goal_far_out_of_reach", M + "cell:\n  object_goal_m: [3.0, 0.0, 0.5]\n", "cell.object_goal_m", "reach"),
    (
        "object_under_table",
        M + "cell:\n  object_origin_m: [0.5, 0.0, -0.2]\n",
        "cell.object_origin_m",
        "above the table",
    ),
    (
        "waypoint_off_the_seabed",
        U + "uvms:\n  navigation_goal: [30.0, 37.5, -38.0, 0.0, -0.06, 0.5]\n",
        "uvms.navigation_goal",
        "outside the seabed",
    ),
    (
        "waypoint_under_the_seabed",
        U + "uvms:\n  navigation_goal: [10.5, 37.5, -45.0, 0.0, -0.06, 0.5]\n",
        "uvms.navigation_goal",
        "under the seabed",
    ),
    (
        "waypoint_above_the_sea",
        U + "uvms:\n  navigation_goal: [10.5, 37.5, 5.0, 0.0, -0.06, 0.5]\n",
        "uvms.navigation_goal",
        "above the sea surface",
    ),
    (
        "start_off_the_seabed",
        U + "uvms:\n  eta0: [8.5, 60.0, -36.0, 0.0, -0.06, 0.5]\n",
        "uvms.eta0",
        "outside the seabed",
    ),
    (
        "start_in_the_seabed",
        U + "uvms:\n  eta0: [8.5, 38.5, -39.3, 0.0, -0.06, 0.5]\n",
        "uvms.eta0",
        "too close to the seabed",
    ),
    ("pitch_singular", U + "uvms:\n  eta0: [8.5, 38.5, -36.0, 0.0, 1.57, 0.5]\n", "uvms.eta0", "pitch"),
    # names and seeds
    ("name_escapes_results", M + "name: ../../elsewhere\n", "name", "folder name"),
    ("hidden_name", M + "name: .hidden\n", "name", "folder name"),
    ("negative_seed", M + "seed: -1\n", "seed", "[0, 2**32)"),
    ("huge_seed", M + "seed: 1099511627776\n", "seed", "[0, 2**32)"),
    # YAML that is not plain data, or not YAML
    ("yaml_syntax", M + "cell:\n  q0_left_rad: [0.0, 1.0\n  object_length_m: 0.1\n", None, "line 3"),
    ("tab_indent", M + "cell:\n\tobject_length_m: 0.1\n", None, "not valid YAML"),
    ("duplicate_key", M + "dt_s: 0.005\ndt_s: 0.01\n", None, "'dt_s' is given twice"),
    ("python_object_tag", M + "description: !!python/object/apply:os.system ['true']\n", None, "constructor"),
    (
        "yaml_bomb",
        "a: &a [x, x, x, x, x, x, x, x, x]\n"
        + "".join(
            f"{k}: &{k} [{', '.join([f'*{j}'] * 9)}]\n" for j, k in zip("abcdefgh", "bcdefghi", strict=True)
        )
        + M,
        None,
        "YAML bomb",
    ),
    ("bomb_inside_a_field", M + "cell: &c\n  joint_limits: *c\n", None, "refers to itself"),
    ("deep_nesting", M + "description: " + "[" * 50_000 + "]" * 50_000 + "\n", None, "nested too deeply"),
]
assert len({c[0] for c in CASES}) == len(CASES)


def write_case(folder: Path, name: str, content: str | bytes) -> Path:
    path = folder / f"{name}.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def folder_state(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


@pytest.fixture(scope="module")
def good_result(tmp_path_factory):
    """A results folder written by a successful short run, and its bytes."""
    base = tmp_path_factory.mktemp("good")
    scenario = write_case(base, "good", U + "duration_s: 0.1\n" + QUIET)
    out = base / "results" / "good"
    assert main(["run", str(scenario), "--out", str(out)]) == EXIT_OK
    return out, folder_state(out), os.stat(out).st_ino


def assert_one_line(stderr: str, *fragments: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def assert_untouched(good) -> None:
    out, state, inode = good
    assert folder_state(out) == state
    assert os.stat(out).st_ino == inode
    assert sorted(os.listdir(out.parent)) == [out.name]  # nothing temporary left beside it


def test_there_are_at_least_40_cases():
    assert len(CASES) >= 40


@pytest.mark.parametrize(("content", "field", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario_exits_2_with_one_line_and_the_good_result_stays(
    tmp_path, good_result, capsys, content, field, expected, request
):
    path = write_case(tmp_path, request.node.callspec.id, content)
    assert main(["run", str(path), "--out", str(good_result[0])]) == EXIT_INVALID
    captured = capsys.readouterr()
    line = assert_one_line(captured.err, "tpik-lab: invalid scenario:", f"{path}: ", expected)
    if field is not None:
        assert f"{field}: " in line or f" {field} " in line, (field, line)
    assert captured.out == ""
    assert_untouched(good_result)


# ----- the file itself: as a user runs it, a separate process --------------------------------------
def cli(*args, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "diagrams.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )


FILE_CASES = ["empty_file", "latin1_file", "yaml_bomb", "python_object_tag", "deep_nesting", "no_mission"]


@pytest.mark.parametrize("name", FILE_CASES)
def test_bad_file_in_a_process_of_its_own(tmp_path, good_result, name):
    _, content, field, expected = next(c for c in CASES if c[0] == name)
    path = write_case(tmp_path, name, content)
    result = cli("run", path, "--out", good_result[0], cwd=tmp_path)
    assert result.returncode == EXIT_INVALID, result.stderr
    line = assert_one_line(result.stderr, str(path), expected)
    if field is not None:
        assert f"{field}: " in line
    assert result.stdout == ""
    assert_untouched(good_result)
    assert not (tmp_path / "results").exists()


def test_huge_file_is_refused_before_it_is_read(tmp_path, good_result):
    """A 20 GB file (sparse: it costs no disk) would take minutes and all memory to read."""
    path = tmp_path / "huge.yaml"
    with path.open("wb") as f:
        f.write(M.encode())
        f.truncate(20 * 10**9)
    result = cli("run", path, "--out", good_result[0], cwd=tmp_path, timeout=30)
    assert result.returncode == EXIT_INVALID, result.stderr
    assert_one_line(result.stderr, str(path), "20000000000 bytes", f"at most {MAX_SCENARIO_BYTES} bytes")
    assert_untouched(good_result)


def test_just_over_the_size_limit_is_refused_and_just_under_loads(tmp_path, capsys):
    body = M + QUIET + "duration_s: 0.05\n# "
    over = write_case(tmp_path, "over", body + "x" * (MAX_SCENARIO_BYTES + 1 - len(body)) + "\n")
    assert main(["run", str(over), "--out", str(tmp_path / "o")]) == EXIT_INVALID
    assert_one_line(capsys.readouterr().err, "at most")
    under = write_case(tmp_path, "under", body + "x" * (MAX_SCENARIO_BYTES - 1 - len(body)) + "\n")
    assert under.stat().st_size == MAX_SCENARIO_BYTES
    assert main(["run", str(under), "--out", str(tmp_path / "u")]) == EXIT_OK


def test_directory_instead_of_a_file(tmp_path, good_result):
    result = cli("run", tmp_path, "--out", good_result[0], cwd=tmp_path)
    assert result.returncode == EXIT_INVALID
    assert_one_line(result.stderr, str(tmp_path), "is a directory", "expected a scenario file")
    assert_untouched(good_result)


def test_missing_file_and_device(tmp_path, good_result, capsys):
    assert main(["run", str(tmp_path / "absent.yaml"), "--out", str(good_result[0])]) == EXIT_INVALID
    assert_one_line(capsys.readouterr().err, "absent.yaml", "no such scenario file")
    assert main(["run", "/dev/zero", "--out", str(good_result[0])]) == EXIT_INVALID  # would never end
    assert_one_line(capsys.readouterr().err, "/dev/zero", "not a regular file")
    assert_untouched(good_result)


def test_out_is_a_file(tmp_path, capsys):
    path = write_case(tmp_path, "ok", U + "duration_s: 0.05\n" + QUIET)
    target = tmp_path / "a_file"
    target.write_text("keep me\n")
    assert main(["run", str(path), "--out", str(target)]) == EXIT_INVALID
    assert_one_line(capsys.readouterr().err, "--out", str(target), "expected a results folder")
    assert target.read_text() == "keep me\n"


def test_a_byte_order_mark_is_fine(tmp_path):
    from diagrams.scenario import load_scenario

    path = write_case(tmp_path, "bom", "\ufeff".encode() + (U + "duration_s: 1.5\n").encode())
    assert load_scenario(path).duration_s == 1.5


def test_anchors_and_merge_keys_within_the_limit_still_load(tmp_path):
    from diagrams.scenario import load_scenario

    text = M + "cell:\n  q0_left_rad: &q [0.0, -0.76, 0.0, -2.34, 0.0, 1.54, 0.75]\n  q0_right_rad: *q\n"
    s = load_scenario(write_case(tmp_path, "anchors", text))
    assert s.cell.q0_right_rad == s.cell.q0_left_rad == [0.0, -0.76, 0.0, -2.34, 0.0, 1.54, 0.75]


def test_hull_depth_used_by_the_loader_is_the_model_s():
    assert _HULL_BOTTOM_DEPTH_M == pytest.approx(-HULL_BOTTOM_P_V[2])


# ----- unreachable goals: not an error -------------------------------------------------------------
def run_through_cli(tmp_path, capsys, text: str) -> tuple[dict, dict, str]:
    path = write_case(tmp_path, "unreachable", text + QUIET)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == EXIT_OK
    stdout = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "log.npz") as npz:
        log = {k: npz[k] for k in npz.files}
    return summary, log, stdout


def test_object_goal_beyond_the_right_arm_s_reach(tmp_path):
    """The goal is within the left arm's reach only: the bar goes as far as the right arm allows.
    (Run without the summary's lab-variant comparison, a second simulation.)"""
    from diagrams.run import run_scenario
    from diagrams.scenario import load_scenario

    path = write_case(
        tmp_path, "unreachable", M + QUIET + "duration_s: 7.0\ncell:\n  object_goal_m: [-0.35, 0.0, 0.5]\n"
    )
    outcome = run_scenario(load_scenario(path), tmp_path / "out", compare_variants=False)
    summary = json.loads((outcome.out_dir / "summary.json").read_text())
    log = outcome.log
    assert summary["run"]["ended_by"] == "duration"
    assert summary["run"]["sim_time_s"] == pytest.approx(7.0)
    goal = summary["goal"]
    assert goal["status"] == "goal not reached" and goal["reached"] is False
    assert goal["time_to_reach_s"] is None
    assert goal["final_distance_m"] > 0.3  # far: the right arm is stretched out
    X_goal = np.array([-0.35, 0.0, 0.5])
    assert goal["final_distance_m"] == pytest.approx(np.linalg.norm(log["X_WO"][-1, :3, 3] - X_goal))
    assert "carry" in [s["to"] for s in summary["switches"]]  # it did try: grasped, then carried
    # Safety throughout: limits, heights, speeds, finite commands.
    from diagrams.plants.panda_cell import PANDA_Q_MAX_RAD, PANDA_Q_MIN_RAD

    for arm in ("left", "right"):
        q, qdot = log[f"q_{arm}"], log[f"qdot_{arm}"]
        assert np.all(np.isfinite(qdot))
        assert np.all(q >= PANDA_Q_MIN_RAD) and np.all(q <= PANDA_Q_MAX_RAD)
        assert np.all(np.abs(qdot) <= PANDA_QDOT_MAX_RAD_S + 1e-9)
        assert np.min(log[f"tool_height_{arm}_m"]) >= 0.15 - 1e-3


def test_waypoint_below_the_minimum_altitude(tmp_path, capsys):
    """The waypoint puts the hull 0.34 m over the seabed; minimum altitude (0.8 m) wins."""
    summary, log, stdout = run_through_cli(
        tmp_path,
        capsys,
        U + "duration_s: 6.0\nuvms:\n  navigation_goal: [10.5, 37.5, -38.9, 0.0, -0.06, 0.5]\n",
    )
    assert summary["run"]["ended_by"] == "duration"
    goal = summary["goal"]
    assert goal["status"] == "goal not reached"
    assert goal["final_distance_m"] > 0.3
    (line,) = [x for x in stdout.splitlines() if x.startswith("unreachable ")]
    assert "not reached" in line and f"tool {goal['final_distance_m']:.2f} m from the nodule" in line
    assert np.min(log["true_altitude_m"]) >= 0.8 - 0.02  # the altimeter samples at 10 Hz
    assert np.all(np.isfinite(log["qdot"])) and np.all(np.isfinite(log["nu"]))
    assert np.all(np.abs(log["qdot"]) <= ROBUST_ARM_QDOT_MAX_RAD_S + 1e-9)


def test_reached_goal_says_so_with_its_time(tmp_path, capsys):
    summary, log, stdout = run_through_cli(
        tmp_path,
        capsys,
        U
        + "duration_s: 12.0\nhold_s: 0.2\nuvms:\n  plan: navigation\n"
        + "  navigation_goal: [8.6, 38.5, -36.1, 0.0, -0.06, 0.5]\n",
    )
    goal = summary["goal"]
    assert goal["reached"] is True and goal["status"] == "goal reached"
    end = list(log["phase_names"]).index("end")
    assert goal["time_to_reach_s"] == pytest.approx(log["t"][np.argmax(log["phase"] == end)])
    (line,) = [x for x in stdout.splitlines() if x.startswith("unreachable ")]
    assert " reached " in line and "not reached" not in line and "from the waypoint" in line
