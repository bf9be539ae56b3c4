"""Mission 3's summary numbers (``cooperative_metrics`` and its parts, the dynamic cell's
``dynamics_metrics`` over ``cooperate``) each equal their definition on a synthetic log whose answer is
known by hand (tests/synthetic_logs.py); the Simulation is the real one built from the scenario's YAML.
The pair's goal verdict itself is tested in tests/test_mission3_link.py."""

from __future__ import annotations

import numpy as np
import pytest

from diagrams.missions.cooperative import DESIRED_FLOOR, DIFFERS_FRACTION, cooperative_metrics
from tests.synthetic_logs import cell_dynamic_keys, cooperative_log, moved, simulation

COUNTS = {"go_to": 20, "cooperate": 300, "end": 250}
"""Rows 0-19 go to the grasp, 20-319 cooperate (the first 200, 1 s, its ramp-in), 320-569 end (the
first 200 its transition); dt = 5 ms."""
EXACT = 1e-12


@pytest.fixture(scope="module")
def sim():
    return simulation("ex3")


@pytest.fixture
def log(sim):
    return cooperative_log(sim, COUNTS)


@pytest.fixture
def dt(sim):
    return sim.scenario.dt_s


def test_the_plan_and_the_ramp_in_the_rows_assume(sim):
    assert sim.scenario.transition_time_s == 1.0 and sim.scenario.dt_s == 0.005


def test_object_error_per_agent_from_its_own_estimate_and_the_goal_the_larger(sim, log):
    X = sim.extra["X_WO_goal"]
    tol = sim.scenario.cell.goal_tolerance
    log["X_WO"][-1] = moved(X, (0.2 * tol.position_m, 0.0, 0.0))
    log["X_WO_right"][-1] = moved(X, (0.0, 0.6 * tol.position_m, 0.0), yaw_rad=0.5 * tol.orientation_rad)
    m = cooperative_metrics(sim, log)
    assert m["object_final_error_m"] == pytest.approx(0.2 * tol.position_m, abs=EXACT)
    assert m["object_final_error_rad"] == pytest.approx(0.0, abs=EXACT)
    assert m["object_final_error_right_m"] == pytest.approx(0.6 * tol.position_m, abs=EXACT)
    assert m["object_final_error_right_rad"] == pytest.approx(0.5 * tol.orientation_rad, abs=EXACT)
    assert m["goal"]["final_distance_m"] == pytest.approx(0.6 * tol.position_m, abs=EXACT)
    assert m["goal"]["status"] == "goal reached"
    log["X_WO_right"][-1] = moved(X, (0.0, 2.0 * tol.position_m, 0.0))
    assert cooperative_metrics(sim, log)["goal"]["status"] == "goal not reached: stalled"
    assert m["reached"] == {"cooperate": True, "end": True}


def test_relative_pose_drift_during_cooperate_and_to_the_end_of_the_run(sim, log):
    """0.7 mm / 3 mrad during cooperate (row 100), 1.5 mm / 4 mrad in end (row 400); the tools 0.6 m
    apart from the grasp with +0.4 mm (row 300) and -0.2 mm (row 450); 0.9 m before it (row 5)."""
    log["rigid_error_m"][100], log["rigid_error_rad"][100] = 0.0007, 0.003
    log["rigid_error_m"][400], log["rigid_error_rad"][400] = 0.0015, 0.004
    log["tool_distance_m"][5] = 0.9
    log["tool_distance_m"][300] = 0.6004
    log["tool_distance_m"][450] = 0.5998
    d = cooperative_metrics(sim, log)["relative_pose_drift"]
    assert d["cooperate_max_m"] == 0.0007 and d["cooperate_max_rad"] == 0.003
    assert d["grasp_to_end_of_run_max_m"] == 0.0015 and d["grasp_to_end_of_run_max_rad"] == 0.004
    assert d["tool_distance_range_m"] == pytest.approx(0.0006, abs=1e-12)
    assert d["correction_gain_1_s"] == sim.scenario.cooperative.rigid_gain_1_s


def test_sent_twist_gap_counted_after_the_ramp_in_only_and_per_agent(sim, log, dt):
    """Desired 0.1 m/s. Left sent: 0.05 m/s off on rows 50-69 (ramp-in: reported apart), 0.03 m/s off
    on rows 250-259 (counted: 0.3 of the desired, above 0.2), 0.05 m/s off on rows 400-409 (end: not
    cooperate); on rows 280-284 the desired is below its floor and the 0.5 mm/s sent not counted.
    Right sent: 0.01 m/s off on rows 260-264 (0.1: under the fraction, never counted)."""
    for rows in (slice(50, 70), slice(400, 410)):
        log["V_WO_sent_left"][rows, 4] = 0.05
    log["V_WO_desired"][400:410, 3] = 0.1
    log["V_WO_sent_left"][400:410, 3] = 0.1
    log["V_WO_sent_left"][250:260, 4] = 0.03
    log["V_WO_desired"][280:285] = 0.0
    log["V_WO_sent_left"][280:285] = [0.0, 0.0, 0.0, 0.0005, 0.0, 0.0]
    log["V_WO_sent_right"][280:285] = 0.0
    log["V_WO_sent_right"][260:265, 5] = -0.01
    g = cooperative_metrics(sim, log)["coop_differs_from_desired"]
    assert g["left"]["time_during_ramp_in_s"] == pytest.approx(20 * dt, abs=EXACT)
    assert g["left"]["time_s"] == pytest.approx(10 * dt, abs=EXACT)
    assert g["left"]["max_relative"] == pytest.approx(0.3, abs=1e-12)
    assert g["right"]["time_s"] == 0.0 and g["right"]["time_during_ramp_in_s"] == 0.0
    assert g["right"]["max_relative"] == pytest.approx(0.1, abs=1e-12)
    assert g["fraction"] == DIFFERS_FRACTION and g["desired_floor"] == DESIRED_FLOOR
    assert g["counted_from_s_after_switch"] == sim.scenario.transition_time_s


def test_achieved_against_sent_per_agent_during_cooperate(sim, log):
    """Left sent 0.09 m/s where 0.1 m/s was desired and achieved 4 mrad/s about z more than it sent
    (row 150: 4 mrad/s from the sent, not from the desired); right (3, 4, 0) mm/s more (row 160);
    1 m/s off in end (row 400) is not cooperate's."""
    log["V_WO_sent_left"][150, 3] = 0.09
    log["V_WO_achieved_left"][150, 3] = 0.09
    log["V_WO_achieved_left"][150, 2] += 0.004
    log["V_WO_achieved_right"][160, 3:] += [0.003, 0.004, 0.0]
    log["V_WO_achieved_left"][400, 3] = 1.0
    m = cooperative_metrics(sim, log)["coop_twist_tracking_max"]
    assert m["left"] == pytest.approx(0.004, abs=1e-12)
    assert m["right"] == pytest.approx(0.005, abs=1e-12)


def test_achieved_twists_of_the_two_arms_and_their_sent_references(sim, log):
    """The arms' achieved twists differ by 6 mm/s at row 100 only; the sent ones by 2 mm/s at row
    120; the left achieved twist peaks at 0.2 m/s (row 130): relative difference 0.06 at row 100."""
    log["V_WO_achieved_right"][100, 4] = 0.006
    log["V_WO_achieved_left"][130, 3] = 0.2
    log["V_WO_achieved_right"][130, 3] = 0.2
    log["V_WO_achieved_difference"] = log["V_WO_achieved_left"] - log["V_WO_achieved_right"]
    log["V_WO_sent_right"][120, 5] = 0.002
    a = cooperative_metrics(sim, log)["achieved_twists"]
    assert a["max_difference"] == pytest.approx(0.006, abs=1e-12)
    assert a["median_difference"] == 0.0
    assert a["max_sent_difference"] == pytest.approx(0.002, abs=1e-12)
    assert a["max_twist"] == pytest.approx(0.2, abs=1e-12)
    assert a["max_relative_difference"] == pytest.approx(0.06, abs=1e-12)


def test_link_ages_timeouts_and_stops_per_agent(sim, log, dt):
    """Left: the reply 50 ms old at row 200 (9 s at row 5, go_to, not counted); timed out on rows
    100-104 (5 periods) and 200-201 (2): 2 timeouts, 35 ms; speed 0 on rows 102-110 and 300-305 (2
    stops, 2 resumptions, 75 ms) and on rows 5-7 (go_to: not counted). Right: never timed out, its
    speed down to 0.5 at row 150 without stopping."""
    log["broker_age_s_left"][200] = 0.05
    log["broker_age_s_left"][5] = 9.0
    log["timed_out_left"][100:105] = 1.0
    log["timed_out_left"][200:202] = 1.0
    log["speed_left"][102:111] = 0.0
    log["speed_left"][300:306] = 0.0
    log["speed_left"][5:8] = 0.0
    log["speed_right"][150] = 0.5
    link = cooperative_metrics(sim, log)["link"]
    n_masked = 550
    assert link["left"]["max_age_s"] == 0.05
    assert link["left"]["mean_age_s"] == pytest.approx((dt * (n_masked - 1) + 0.05) / n_masked, abs=1e-12)
    assert link["left"]["timed_out_s"] == pytest.approx(7 * dt, abs=EXACT)
    assert link["left"]["stopped_s"] == pytest.approx(15 * dt, abs=EXACT)
    ev = link["events"]["left"]
    assert ev["timeouts"] == 2 and ev["stops"] == 2 and ev["resumptions"] == 2
    assert ev["stop_times_s"] == pytest.approx([102 * dt, 300 * dt], abs=EXACT)
    assert ev["min_speed"] == 0.0
    right = link["events"]["right"]
    assert right == {"timeouts": 0, "stops": 0, "resumptions": 0, "stop_times_s": [], "min_speed": 0.5}
    assert link["right"]["max_age_s"] == dt and link["right"]["timed_out_s"] == 0.0
    b = sim.scenario.cooperative.broker
    assert (link["delay_periods"], link["timeout_s"], link["stop_time_s"]) == (
        b.delay_periods,
        b.timeout_s,
        b.stop_time_s,
    )


def test_pair_scale_velocity_scale_limits_and_heights_per_agent(sim, log):
    """Pair scale: left 0.8 (row 150), right 0.6 (row 151) in cooperate, left 0.1 in go_to (not
    counted). Velocity scale: left 0.7 (row 5, whole run). Right joint 6 0.04 rad above its lower
    limit (row 200); right tool 0.07 m high (row 210)."""
    cell = sim.extra["cell"]
    log["pair_scale_left"][150] = 0.8
    log["pair_scale_right"][151] = 0.6
    log["pair_scale_left"][5] = 0.1
    log["velocity_scale_left"][5] = 0.7
    log["q_right"][200, 5] = cell.q_min_rad("right")[5] + 0.04
    log["tool_height_right_m"][210] = 0.07
    m = cooperative_metrics(sim, log)
    assert m["min_pair_scale"] == 0.6
    assert m["min_velocity_scale"] == {"left": 0.7, "right": 1.0}
    half = 0.5 * (cell.q_max_rad("left") - cell.q_min_rad("left"))
    assert m["joint_limit_margin_rad"]["right"] == pytest.approx(0.04, abs=EXACT)
    assert m["joint_limit_margin_rad"]["left"] == pytest.approx(float(np.min(half)), abs=EXACT)
    assert m["joint_limits_respected"] is True
    assert m["min_tool_height_m"] == {"left": 0.4, "right": 0.07}
    log["q_left"][3, 6] = cell.q_max_rad("left")[6] + 0.001
    m = cooperative_metrics(sim, log)
    assert m["joint_limit_margin_rad"]["left"] == pytest.approx(-0.001, abs=EXACT)
    assert m["joint_limits_respected"] is False


def test_end_speeds_after_the_transition_and_over_the_whole_phase(sim, log):
    """End from row 320 (t = 1.6 s), settled from 1 s later (row 520): 0.3 rad/s at row 400 counts
    for the whole phase only, 0.01 rad/s at row 530 after it; 0.9 rad/s at row 300 is cooperate's."""
    log["qdot_left"][300, 0] = 0.9
    log["qdot_left"][400, 3] = 0.3
    log["qdot_right"][530, 6] = -0.01
    m = cooperative_metrics(sim, log)
    assert m["end_max_joint_speed_rad_s"] == 0.01
    assert m["end_max_joint_speed_whole_phase_rad_s"] == 0.3


def test_command_continuity_names_both_agents_joints(sim, log, dt):
    log["qdot_right"][231:, 2] = 0.25
    c = cooperative_metrics(sim, log)["command_continuity"]
    assert c["joint"] == "right_q3"
    assert c["t_s"] == pytest.approx(231 * dt, abs=EXACT)
    assert c["max_step_change_rad_s"] == 0.25 and c["action"] == "cooperate"


def test_safety_during_cooperate_per_agent_from_its_own_activations(sim, log, dt):
    """Left joint-limit row 3 above 0.5 on 8 cooperate rows (peak 0.7); the right's minimum altitude
    at 0.9 on row 400 (end: not counted)."""
    log["A/left/joint_limits"][60:68, 2] = 0.7
    log["A/right/min_altitude"][400, 0] = 0.9
    s = cooperative_metrics(sim, log)["safety_during_cooperate"]
    assert s["left"] == [
        {
            "task": "joint_limits",
            "row": "q3",
            "max_activation": 0.7,
            "time_above_half_s": pytest.approx(8 * dt, abs=EXACT),
        }
    ]
    assert s["right"] == []


def test_dynamic_cell_numbers_over_cooperate():
    """ex3_dynamic: the internal wrench over ``cooperate`` (row 100: (3, 4, 0) N), not go_to's
    (row 5: 100 N)."""
    sim = simulation("ex3_dynamic")
    log = cell_dynamic_keys(cooperative_log(sim, COUNTS), sim)
    log["F_internal"][100] = [0.0, 0.0, 0.0, 3.0, 4.0, 0.0]
    log["F_internal"][5] = [0.0, 0.0, 0.0, 100.0, 0.0, 0.0]
    w = cooperative_metrics(sim, log)["dynamics"]["internal_wrench"]
    assert w["phase"] == "cooperate"
    assert w["max_force_N"] == pytest.approx(5.0, abs=EXACT)
    assert "dynamics" not in cooperative_metrics(
        simulation("ex3"), cooperative_log(simulation("ex3"), COUNTS)
    )
