"""Scenario files: every committed one loads (and builds); malformed ones raise ``ScenarioError``
naming the file and the field (a dotted path), in one line.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

from diagrams.run import build
from diagrams.scenario import MISSIONS, Scenario, ScenarioError, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIO_FILES = sorted(SCENARIOS.glob("*.yaml"))
M = "mission: bimanual\n"


def write(tmp_path: Path, text: str, name: str = "case.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def assert_names(message: str, path: Path, field: str | None) -> None:
    assert "\n" not in message, message
    assert str(path) in message, message
    if field is not None:
        # The field as a whole dotted path followed by its explanation ("a.b.c: ...").
        assert re.search(rf"(^|[\s'\"]){re.escape(field)}:", message), (field, message)


# ----- the committed scenarios -------------------------------------------------------------------
def test_there_are_scenarios():
    assert len(SCENARIO_FILES) >= 2


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_committed_scenario_loads_and_builds(path):
    s = load_scenario(path)
    assert isinstance(s, Scenario)
    assert s.mission in MISSIONS
    assert s.name == path.stem
    assert s.dt_s > 0 and s.duration_s > 0
    s.recording.meshcat_recording = False
    sim = build(s)
    # The robots' motion: the kinematic integrator, or a dynamic plant's subsystem.
    if s.mission == "uvms":
        motion = "uvms_dynamics" if s.uvms.plant.mode == "dynamic" else "integrator"
    else:
        motion = "cell_dynamics" if s.cell.plant.mode == "dynamic" else "integrator"
    assert sim.diagram.GetSubsystemByName(motion) is not None


def test_ex2_values_come_from_the_file():
    s = load_scenario(SCENARIOS / "ex2.yaml")
    assert s.mission == "bimanual"
    assert s.cell.object_origin_m == [0.5, 0.0, 0.59]
    assert s.cell.object_goal_m == [0.65, -0.35, 0.28]
    assert s.cell.object_length_m == 0.10
    assert s.dt_s == 0.005


def test_ex1_values_come_from_the_file():
    s = load_scenario(SCENARIOS / "ex1_navigation.yaml")
    assert s.mission == "uvms"
    assert s.uvms.eta0 == [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
    assert s.uvms.navigation_goal == [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]


def test_nested_values_override_only_what_they_name(tmp_path):
    s = load_scenario(write(tmp_path, M + "cell:\n  joint_limits:\n    buffer_rad: 0.2\n"))
    assert s.cell.joint_limits.buffer_rad == 0.2
    assert s.cell.joint_limits.gain_1_s == 1.0
    assert s.cell.q0_left_rad == Scenario().cell.q0_left_rad


# ----- malformed files: (id, YAML, field named in the message, what the message says) -------------
MALFORMED = [
    ("unknown_top_key", "durration_s: 1.0\n", "durration_s", "unknown field"),
    (
        "unknown_nested_key",
        "cell:\n  joint_limits:\n    bufer_rad: 0.1\n",
        "cell.joint_limits.bufer_rad",
        "unknown field",
    ),
    (
        "unknown_uvms_key",
        "mission: uvms\nuvms:\n  altimeter:\n    rate: 5.0\n",
        "uvms.altimeter.rate",
        "unknown field",
    ),
    ("string_for_float", "dt_s: fast\n", "dt_s", "expected a number"),
    (
        "nested_string_for_float",
        "cell:\n  min_altitude:\n    h_min_m: low\n",
        "cell.min_altitude.h_min_m",
        "expected a number",
    ),
    ("bool_for_float", "duration_s: true\n", "duration_s", "expected a number"),
    ("null_for_float", "dt_s:\n", "dt_s", "expected a number"),
    ("mapping_for_float", "dt_s: {value: 0.005}\n", "dt_s", "expected a number"),
    ("scalar_for_list", "cell:\n  q0_left_rad: 0.5\n", "cell.q0_left_rad", "expected a list"),
    (
        "string_in_list",
        "cell:\n  object_goal_m: [0.6, x, 0.3]\n",
        "cell.object_goal_m[1]",
        "expected a number",
    ),
    ("list_for_mapping", "cell:\n  joint_limits: [0.1, 1.0]\n", "cell.joint_limits", "expected a mapping"),
    ("scalar_for_mapping", "solver: 3\n", "solver", "expected a mapping"),
    ("string_for_int", "seed: abc\n", "seed", "expected an integer"),
    ("float_for_int", "seed: 1.5\n", "seed", "expected an integer"),
    (
        "string_for_bool",
        "recording:\n  meshcat_recording: maybe\n",
        "recording.meshcat_recording",
        "expected true or false",
    ),
    ("nan", "duration_s: .nan\n", "duration_s", "finite"),
    ("nan_nested", "solver:\n  lam: .NaN\n", "solver.lam", "finite"),
    ("inf", "cell:\n  object_length_m: .inf\n", "cell.object_length_m", "finite"),
    (
        "minus_inf_in_list",
        "cell:\n  object_origin_m: [0.5, -.inf, 0.59]\n",
        "cell.object_origin_m[1]",
        "finite",
    ),
    ("negative_dt", "dt_s: -0.005\n", "dt_s", "> 0"),
    ("zero_dt", "dt_s: 0\n", "dt_s", "> 0"),
    ("zero_duration", "duration_s: 0\n", "duration_s", "> 0"),
    ("negative_duration", "duration_s: -1.0\n", "duration_s", "> 0"),
    ("negative_hold", "hold_s: -1.0\n", "hold_s", ">= 0"),
    ("zero_transition", "transition_time_s: 0.0\n", "transition_time_s", "> 0"),
    (
        "q0_six_entries",
        "cell:\n  q0_left_rad: [0.0, -0.76, 0.0, -2.34, 0.0, 1.54]\n",
        "cell.q0_left_rad",
        "7 joint",
    ),
    ("goal_two_entries", "cell:\n  object_goal_m: [0.6, 0.4]\n", "cell.object_goal_m", "3 coordinates"),
    (
        "eta0_five_entries",
        "mission: uvms\nuvms:\n  eta0: [8.5, 38.5, -36.0, 0.0, -0.06]\n",
        "uvms.eta0",
        "6 values",
    ),
    ("unknown_mission", "mission: swim\n", "mission", "expected one of"),
    ("object_goal_out_of_reach", "cell:\n  object_goal_m: [3.0, 0.0, 0.5]\n", "cell.object_goal_m", "reach"),
    (
        "object_origin_out_of_reach",
        "cell:\n  object_origin_m: [0.5, 2.5, 0.59]\n",
        "cell.object_origin_m",
        "reach",
    ),
    (
        "object_goal_under_table",
        "cell:\n  object_goal_m: [0.6, 0.0, -0.1]\n",
        "cell.object_goal_m",
        "above the table",
    ),
    ("zero_object_length", "cell:\n  object_length_m: 0.0\n", "cell.object_length_m", "> 0"),
    (
        "dropout_one",
        "mission: uvms\nuvms:\n  altimeter:\n    dropout_probability: 1.0\n",
        "uvms.altimeter.dropout_probability",
        "[0, 1)",
    ),
    (
        "zero_altimeter_rate",
        "mission: uvms\nuvms:\n  altimeter:\n    rate_hz: 0.0\n",
        "uvms.altimeter.rate_hz",
        "> 0",
    ),
    (
        "pitch_singular",
        "mission: uvms\nuvms:\n  eta0: [8.5, 38.5, -36.0, 0.0, 1.57, 0.5]\n",
        "uvms.eta0",
        "pitch",
    ),
    ("top_level_list", "- mission: bimanual\n", None, "mapping"),
]


@pytest.mark.parametrize(("text", "field", "why"), [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED])
def test_malformed_scenario_names_file_and_field(tmp_path, text, field, why):
    # A file must name its mission; these cases are about the other fields.
    path = write(tmp_path, text if "mission:" in text else M + text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, field)
    assert why in str(info.value)


def test_there_are_enough_malformed_cases():
    assert len(MALFORMED) >= 15


def test_top_level_list_says_a_mapping_is_expected(tmp_path):
    path = write(tmp_path, "- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(path)


def test_bad_yaml_syntax(tmp_path):
    path = write(tmp_path, "cell:\n  q0_left_rad: [0.0, 1.0\n  object_length_m: 0.1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, None)
    assert "YAML" in str(info.value)
    assert "line" in str(info.value)  # where the syntax breaks


def test_tab_indentation_is_a_yaml_error(tmp_path):
    path = write(tmp_path, "cell:\n\tobject_length_m: 0.1\n")
    with pytest.raises(ScenarioError, match="YAML"):
        load_scenario(path)


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "absent.yaml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, None)


def test_a_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_wrong_mission_sections_are_not_checked_against_the_other_robot(tmp_path):
    """A UVMS scenario does not validate the (unused) cell section's physical sanity."""
    s = load_scenario(write(tmp_path, "mission: uvms\ncell:\n  object_goal_m: [5.0, 0.0, 0.5]\n"))
    assert s.mission == "uvms"


# ----- physical errors that need the robots' limits ------------------------------------------------
LIMIT_ERRORS = [
    (
        "left_joint4_zero",
        "cell:\n  q0_left_rad: [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n",
        "cell.q0_left_rad",
    ),
    (
        "right_joint1_beyond",
        "cell:\n  q0_right_rad: [3.0, -0.76, 0.0, -2.34, 0.0, 1.54, 0.75]\n",
        "cell.q0_right_rad",
    ),
    (
        "uvms_joint4_beyond",
        "mission: uvms\nuvms:\n  q0_rad: [0.0, 0.0, 0.0, 0.5, 0.0, -1.48, 0.0]\n",
        "uvms.q0_rad",
    ),
    (
        "cooperative_certain_loss",
        "mission: cooperative\ncooperative:\n  broker:\n    loss_probability: 1.0\n",
        "cooperative.broker.loss_probability",
    ),
    (
        "cooperative_timeout_within_delay",
        "mission: cooperative\ncooperative:\n  broker:\n    delay_periods: 10\n    timeout_s: 0.1\n",
        "cooperative.broker.timeout_s",
    ),
    (
        "cooperative_backwards_outage",
        "mission: cooperative\ncooperative:\n  broker:\n    outages_s: [[2.0, 1.0]]\n",
        "cooperative.broker.outages_s[0]",
    ),
    ("cooperative_zero_mu0", "mission: cooperative\ncooperative:\n  mu0: 0.0\n", "cooperative.mu0"),
]


@pytest.mark.parametrize(("text", "field"), [c[1:] for c in LIMIT_ERRORS], ids=[c[0] for c in LIMIT_ERRORS])
def test_loading_rejects_configurations_outside_the_limits(tmp_path, text, field):
    path = write(
        tmp_path, (text if "mission:" in text else M + text) + "recording:\n  meshcat_recording: false\n"
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    assert re.search(rf"(^|\s){re.escape(field)}:", message), message


def test_joint_limit_error_lists_the_joints(tmp_path):
    path = write(tmp_path, M + "cell:\n  q0_left_rad: [3.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]\n")
    with pytest.raises(ScenarioError, match=r"joints \[1, 4\]"):
        load_scenario(path)


def test_build_rejects_a_scenario_made_in_code_outside_the_limits():
    # Scenarios built in code skip load_scenario: the diagram checks against the plant's limits.
    scenario = Scenario(name="code")
    scenario.recording.meshcat_recording = False
    scenario.cell.q0_left_rad = [0.0, -0.76, 0.0, 0.0, 0.0, 1.54, 0.75]
    with pytest.raises(ScenarioError, match=r"cell\.q0_left_rad: joints \[4\]"):
        build(scenario)


# ----- regressions of defects found and fixed -------------------------------------------------
def test_exponent_without_a_dot_is_a_number(tmp_path):
    s = load_scenario(write(tmp_path, M + "solver:\n  lam: 1e-4\ndt_s: 5e-3\n"))
    assert s.solver.lam == 1e-4
    assert s.dt_s == 0.005


def test_negative_seed_is_rejected_when_loading(tmp_path):
    path = write(tmp_path, "mission: uvms\nseed: -1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, "seed")


@pytest.mark.parametrize("text", ["", "# a scenario with every default\n"], ids=["empty", "comments_only"])
def test_empty_file_is_an_error_naming_the_mission(tmp_path, text):
    """It used to run mission 2 with every default (exit 0): a scenario must name its mission."""
    path = write(tmp_path, text, "defaults.yaml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, "mission")
    assert "required" in str(info.value)


def test_a_file_naming_only_its_mission_is_the_defaults(tmp_path):
    s = load_scenario(write(tmp_path, M, "defaults.yaml"))
    assert s == Scenario(name="defaults")


def test_uvms_navigation_tolerance_must_be_positive(tmp_path):
    path = write(tmp_path, "mission: uvms\nuvms:\n  navigation_tolerance:\n    position_m: -1.0\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert_names(str(info.value), path, "uvms.navigation_tolerance.position_m")


def test_missions_the_loader_accepts_are_the_ones_with_a_diagram():
    from diagrams.run import MISSION_BUILDERS
    from diagrams.scenario import AVAILABLE_MISSIONS

    assert set(AVAILABLE_MISSIONS) == set(MISSION_BUILDERS)
