"""Mission 2's summary numbers (``bimanual_metrics`` and its parts, the dynamic cell's
``dynamics_metrics``) each equal their definition on a synthetic log whose answer is known by hand
(tests/synthetic_logs.py); the Simulation is the real one built from the scenario's YAML."""

from __future__ import annotations

import numpy as np
import pytest

from diagrams.missions.bimanual import bimanual_metrics
from diagrams.missions.cell_motion import dynamics_metrics
from diagrams.plants.panda_dynamics import PANDA_EFFORT_LIMIT_N_M
from tests.synthetic_logs import bimanual_log, cell_dynamic_keys, moved, simulation

COUNTS = {"go_to": 40, "carry": 60, "end": 30}
"""Rows 0-39 go to the grasp, 40-99 carry (the grasp at row 40), 100-129 end; dt = 5 ms."""
EXACT = 1e-12


@pytest.fixture(scope="module")
def sim():
    return simulation("ex2")


@pytest.fixture
def log(sim):
    return bimanual_log(sim, COUNTS)


def test_object_error_and_goal_from_the_last_row(sim, log):
    """The last row decides (1 mm / 5 mrad, within the 2 mm / 10 mrad tolerance): reached, with the
    time the run entered ``end``; one row before it 1 m off does not count."""
    X = sim.extra["X_WO_goal"]
    log["X_WO"][-2] = moved(X, (1.0, 0.0, 0.0))
    log["X_WO"][-1] = moved(X, (0.0, 0.0006, 0.0008), yaw_rad=0.005)
    m = bimanual_metrics(sim, log)
    assert m["object_final_error_m"] == pytest.approx(0.001, abs=EXACT)
    assert m["object_final_error_rad"] == pytest.approx(0.005, abs=EXACT)
    assert m["goal"]["reached"] is True and m["goal"]["stalled"] is False
    assert m["goal"]["time_to_reach_s"] == pytest.approx(100 * sim.scenario.dt_s, abs=EXACT)
    assert m["goal"]["final_distance_m"] == pytest.approx(0.001, abs=EXACT)
    assert m["reached"] == {"carry": True, "end": True}


def test_end_entered_short_of_the_goal_is_a_stall(sim, log):
    """``end`` entered with the object 5 mm / 0.05 rad off (the stall watch ended the carry): not
    reached, "stalled", the errors still those of the last row."""
    X = sim.extra["X_WO_goal"]
    log["X_WO"][-1] = moved(X, (0.0, 0.003, 0.004), yaw_rad=0.05)
    m = bimanual_metrics(sim, log)
    assert m["object_final_error_m"] == pytest.approx(0.005, abs=EXACT)
    assert m["object_final_error_rad"] == pytest.approx(0.05, abs=EXACT)
    assert m["goal"]["reached"] is False and m["goal"]["stalled"] is True
    assert m["goal"]["status"] == "goal not reached: stalled"
    assert m["reached"] == {"carry": True, "end": True}


def test_rigid_grasp_drift_during_carry_and_to_the_end_of_the_run(sim, log):
    """The relative pose drifts 1 mm / 2 mrad during carry (row 50), 4 mm / 8 mrad after the
    release (row 110, end): the carry numbers exclude the release, the run-end ones include it."""
    log["rigid_error_m"][50], log["rigid_error_rad"][50] = 0.001, 0.002
    log["rigid_error_m"][110], log["rigid_error_rad"][110] = 0.004, 0.008
    r = bimanual_metrics(sim, log)["rigid_grasp"]
    assert r["max_drift_m"] == 0.001 and r["max_drift_rad"] == 0.002
    assert r["max_drift_to_run_end_m"] == 0.004 and r["max_drift_to_run_end_rad"] == 0.008
    assert r["feedback_gain_1_s"] == sim.scenario.cell.rigid_grasp_gain_1_s


def test_no_drift_numbers_without_a_carry(sim):
    log = bimanual_log(sim, {"go_to": 40})
    r = bimanual_metrics(sim, log)["rigid_grasp"]
    assert r["max_drift_m"] is None and r["max_drift_to_run_end_m"] is None


def test_joint_limit_margin_per_arm_with_its_joint_and_time(sim, log):
    """The right arm's joint 5 at 0.03 rad below its upper limit at row 77; the left arm untouched
    (its margin the smallest half-range of its joints)."""
    cell = sim.extra["cell"]
    log["q_right"][77, 4] = cell.q_max_rad("right")[4] - 0.03
    m = bimanual_metrics(sim, log)
    half = 0.5 * (cell.q_max_rad("left") - cell.q_min_rad("left"))
    assert m["joint_limit_margin_rad"]["right"] == pytest.approx(0.03, abs=EXACT)
    assert m["joint_limit_margin_rad"]["left"] == pytest.approx(float(np.min(half)), abs=EXACT)
    where = m["joint_limit_margin_where"]["right"]
    assert where["joint"] == "right_q5"
    assert where["t_s"] == pytest.approx(77 * sim.scenario.dt_s, abs=EXACT)
    assert m["joint_limits_respected"] is True
    log["q_left"][12, 0] = cell.q_min_rad("left")[0] - 0.005
    m = bimanual_metrics(sim, log)
    assert m["joint_limit_margin_rad"]["left"] == pytest.approx(-0.005, abs=EXACT)
    assert m["joint_limit_margin_where"]["left"]["joint"] == "left_q1"
    assert m["joint_limits_respected"] is False


def test_tool_heights_and_speeds_per_arm_from_the_linear_rows(sim, log):
    """Left tool: 0.05 m high at row 20; its twist ``[omega; v]`` with omega 2 rad/s (not a speed)
    and v = (0.3, 0.4, 0) m/s at row 60. Right tool: 0.2 m/s along z at row 70, NaN at row 0."""
    log["tool_height_left_m"][20] = 0.05
    log["V_WT_left"][60] = [2.0, 0.0, 0.0, 0.3, 0.4, 0.0]
    log["V_WT_right"][70, 5] = 0.2
    log["V_WT_right"][0] = np.nan
    m = bimanual_metrics(sim, log)
    assert m["min_tool_height_m"] == {"left": 0.05, "right": 0.4}
    assert m["max_tool_speed_m_s"]["left"] == pytest.approx(0.5, abs=EXACT)
    assert m["max_tool_speed_m_s"]["right"] == pytest.approx(0.2, abs=EXACT)


def test_command_continuity_names_the_step_the_joint_and_the_action(sim, log):
    """Left joint 1 ramps 1 mrad/s per step; the right joint 2 jumps by 0.4 rad/s between rows 90
    and 91 (carry): the largest change is 0.4 rad/s at t[91], the median 1 mrad/s."""
    log["qdot_left"][:, 0] = 0.001 * np.arange(len(log["t"]))
    log["qdot_right"][91:, 1] = 0.4
    c = bimanual_metrics(sim, log)["command_continuity"]
    assert c["max_step_change_rad_s"] == pytest.approx(0.4, abs=1e-9)
    assert c["t_s"] == pytest.approx(91 * sim.scenario.dt_s, abs=EXACT)
    assert c["action"] == "carry"
    assert c["joint"] == "right_q2"
    assert c["median_step_change_rad_s"] == pytest.approx(0.001, abs=1e-12)


def test_end_phase_peak_speed_and_still_from(sim, log):
    """End from row 100: a 0.02 rad/s command at row 105, the last non-zero one at row 110, so still
    from row 111; 0.5 rad/s during carry (row 90) is not the end's."""
    dt = sim.scenario.dt_s
    log["qdot_left"][90, 2] = 0.5
    log["qdot_left"][105, 2] = -0.02
    log["qdot_right"][110, 6] = 0.001
    m = bimanual_metrics(sim, log)
    assert m["end"]["t_start_s"] == pytest.approx(100 * dt, abs=EXACT)
    assert m["end"]["max_joint_speed_rad_s"] == 0.02
    assert m["end_max_joint_speed_rad_s"] == 0.02
    assert m["end"]["still_from_s"] == pytest.approx(111 * dt, abs=EXACT)
    log["qdot_right"][-1, 0] = 1e-6  # moving on the last row: never still
    assert bimanual_metrics(sim, log)["end"]["still_from_s"] is None
    log["qdot_right"][100:] = 0.0
    log["qdot_left"][100:] = 0.0  # still before the end began: still from its start
    assert bimanual_metrics(sim, log)["end"]["still_from_s"] == pytest.approx(100 * dt, abs=EXACT)


def test_no_end_numbers_before_the_end(sim):
    log = bimanual_log(sim, {"go_to": 40, "carry": 60})
    m = bimanual_metrics(sim, log)
    assert m["end"] is None and m["end_max_joint_speed_rad_s"] is None
    assert m["goal"]["reached"] is False


def test_safety_during_carry_counts_rows_above_half_in_seconds_with_the_row_label(sim, log):
    """Left joint-limit row 4 above 0.5 on 12 carry rows (peak 0.9): 60 ms; 1.0 on 20 go_to rows
    and an object-pose activation (not a safety task) are not counted; the right minimum altitude
    peaks at 0.3 (never above half)."""
    dt = sim.scenario.dt_s
    log["A/joint_limits_left"][50:62, 3] = 0.6
    log["A/joint_limits_left"][55, 3] = 0.9
    log["A/joint_limits_left"][0:20, 3] = 1.0
    log["A/min_altitude_right"][70, 0] = 0.3
    log["A/object_pose"][60] = 1.0
    rows = bimanual_metrics(sim, log)["safety_during_carry"]
    assert rows == [
        {
            "task": "joint_limits_left",
            "row": "left_q4",
            "max_activation": 0.9,
            "time_above_half_s": pytest.approx(12 * dt, abs=EXACT),
        },
        {"task": "min_altitude_right", "row": "h", "max_activation": 0.3, "time_above_half_s": 0.0},
    ]


def test_min_velocity_scale(sim, log):
    log["velocity_scale"][17] = 0.61
    assert bimanual_metrics(sim, log)["min_velocity_scale"] == 0.61


# --- the dynamic cell (ex2_dynamic): cell_motion.dynamics_metrics ---------------------------------


@pytest.fixture(scope="module")
def dyn_sim():
    return simulation("ex2_dynamic")


@pytest.fixture
def dyn_log(dyn_sim):
    return cell_dynamic_keys(bimanual_log(dyn_sim, COUNTS), dyn_sim)


def test_dynamics_only_in_the_dynamic_cell(sim, log):
    assert "dynamics" not in bimanual_metrics(sim, log)
    assert dynamics_metrics(sim, log, "carry") is None


def test_tracking_error_and_torque_use_per_arm_with_joint_and_time(dyn_sim, dyn_log):
    """Left joint 3 lags 0.05 rad (row 30); right joint 7 0.08 rad (row 40). Left joint 1 at 80 of
    87 N m (0.92) beats left joint 5 at 6 of 12 N m (0.5); right joint 6 at 11.4 of 12 N m (0.95)."""
    dt = dyn_sim.scenario.dt_s
    dyn_log["tracking_error_left_rad"][30, 2] = -0.05
    dyn_log["tracking_error_right_rad"][40, 6] = 0.08
    dyn_log["tau_left"][50, 0] = 80.0
    dyn_log["tau_left"][51, 4] = 6.0
    dyn_log["tau_right"][52, 5] = -11.4
    d = bimanual_metrics(dyn_sim, dyn_log)["dynamics"]
    assert d["left"]["max_tracking_error_rad"] == 0.05
    assert d["left"]["max_tracking_error_where"] == {"joint": "left_q3", "t_s": pytest.approx(30 * dt)}
    assert d["right"]["max_tracking_error_rad"] == 0.08
    assert d["right"]["max_tracking_error_where"]["joint"] == "right_q7"
    assert d["max_tracking_error_rad"] == 0.08
    assert d["left"]["max_torque_use"] == pytest.approx(80.0 / PANDA_EFFORT_LIMIT_N_M[0], abs=EXACT)
    assert d["left"]["max_torque_use_where"] == {"joint": "left_q1", "t_s": pytest.approx(50 * dt)}
    assert d["right"]["max_torque_use"] == pytest.approx(0.95, abs=EXACT)
    assert d["right"]["max_torque_use_where"]["joint"] == "right_q6"
    assert d["max_torque_use"] == pytest.approx(0.95, abs=EXACT)
    assert d["left"]["max_torque_N_m"] == [80.0, 0.0, 0.0, 0.0, 6.0, 0.0, 0.0]


def test_internal_wrench_during_the_phase_torque_rows_then_force_rows(dyn_sim, dyn_log):
    """``F_internal = [torque; force]``: during carry (row 60) torque (0, 0, 2) N m and force
    (3, 4, 0) N (the squeeze: the bar-axis force, 3 N); 100 N at row 5 (go_to) is not carry's."""
    dyn_log["F_internal"][60] = [0.0, 0.0, 2.0, 3.0, 4.0, 0.0]
    dyn_log["F_internal"][5] = [0.0, 0.0, 0.0, 100.0, 0.0, 0.0]
    w = bimanual_metrics(dyn_sim, dyn_log)["dynamics"]["internal_wrench"]
    assert w["phase"] == "carry"
    assert w["max_force_N"] == pytest.approx(5.0, abs=EXACT)
    assert w["max_torque_N_m"] == pytest.approx(2.0, abs=EXACT)
    assert w["max_squeeze_N"] == pytest.approx(3.0, abs=EXACT)
    assert w["finite"] is True
    dyn_log["F_internal"][2, 0] = np.nan
    assert bimanual_metrics(dyn_sim, dyn_log)["dynamics"]["internal_wrench"]["finite"] is False


def test_measured_bar_error_and_grip_state_at_the_end(dyn_sim, dyn_log):
    X = dyn_sim.extra["X_WO_goal"]
    dyn_log["X_WB"][-1] = moved(X, (0.0, 0.0, -0.002), yaw_rad=0.01)
    dyn_log["X_WO"][-1] = moved(X, (1.0, 0.0, 0.0))  # the kinematic estimate: not the measured bar
    dyn_log["grasped"][-1] = 0.0
    d = bimanual_metrics(dyn_sim, dyn_log)["dynamics"]
    assert d["object_final_error_m"] == pytest.approx(0.002, abs=EXACT)
    assert d["object_final_error_rad"] == pytest.approx(0.01, abs=EXACT)
    assert d["grasped"] is False
    assert d["object_mass_kg"] == dyn_sim.scenario.cell.plant.object_mass_kg
