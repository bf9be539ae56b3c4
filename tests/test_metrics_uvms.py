"""Mission 1's summary numbers (``uvms_metrics``, ``stale_report``, the dynamic ``dynamics_metrics``)
each equal their definition on a synthetic log whose answer is known by hand (tests/synthetic_logs.py);
the Simulation is the real one built from the scenario's YAML."""

from __future__ import annotations

import numpy as np
import pytest

from diagrams.missions.uvms import (
    ROBUST_SHOULDER_P_B,
    ROBUST_SHOULDER_TO_WRIST_MAX_M,
    ROBUST_WRIST_TO_TOOL_M,
    tool_goal_W,
    uvms_metrics,
)
from diagrams.missions.uvms_motion import RESTING_SETTLE_S, dynamics_metrics
from tests.synthetic_logs import moved, rows_of, simulation, uvms_dynamic_log, uvms_log

COMPLETE = {"safe_navigation": 40, "landing": 40, "fixed_base_manipulation": 40, "end": 10}
"""Rows 0-39 navigate, 40-79 land, 80-119 manipulate, 120-129 end (dt = 5 ms: t = 0.2, 0.4, 0.6 s)."""
EXACT = 1e-12


@pytest.fixture(scope="module")
def sim():
    return simulation("ex1")


@pytest.fixture
def log(sim):
    return uvms_log(sim, COMPLETE)


def _goal(sim):
    return sim.extra["X_WV_goal"].GetAsMatrix4()


def test_the_quiet_log_gives_the_quiet_numbers(sim, log):
    m = uvms_metrics(sim, log)
    assert m["vehicle_final_error_m"] == pytest.approx(0.0, abs=EXACT)
    assert m["min_true_altitude_m"] == 3.0
    assert m["final_action"] == "end"
    assert m["landing"]["touchdown_t_s"] is None and m["landed"] is None
    assert m["landing"]["time_to_land_s"] is None


def test_vehicle_error_is_taken_at_the_row_that_met_the_switch(sim, log):
    """The pose that met navigation's switch condition is the first landing row (40), not the last
    navigation row (39) nor the end of the run."""
    X = _goal(sim)
    log["X_WV"][39] = moved(X, (1.0, 0.0, 0.0))
    log["X_WV"][40] = moved(X, (0.03, 0.04, 0.0), yaw_rad=0.1)
    log["X_WV"][-1] = moved(X, (2.0, 0.0, 0.0))
    m = uvms_metrics(sim, log)
    assert m["vehicle_final_error_m"] == pytest.approx(0.05, abs=1e-12)
    assert m["vehicle_final_error_rad"] == pytest.approx(0.1, abs=1e-12)


def test_min_true_altitude_counts_navigation_only_and_the_all_run_one_everything(sim, log):
    log["true_altitude_m"][10] = 1.7
    log["true_altitude_m"][50] = 0.1  # landing: the seabed is the goal there
    m = uvms_metrics(sim, log)
    assert m["min_true_altitude_m"] == 1.7
    assert m["min_true_altitude_m_all"] == 0.1
    ma = sim.scenario.uvms.min_altitude
    assert m["min_altitude_threshold_m"] == ma.h_min_m
    assert m["min_altitude_floor_m"] == pytest.approx(ma.h_min_m - ma.buffer_m, abs=EXACT)


def test_joint_limit_margin_is_the_nearest_limit_and_goes_negative_past_it(sim, log):
    uvms = sim.extra["uvms"]
    log["q"][20, 3] = uvms.q_max_rad[3] - 0.02
    m = uvms_metrics(sim, log)
    assert m["joint_limit_margin_rad"] == pytest.approx(0.02, abs=1e-12)
    assert m["joint_limits_respected"] is True
    log["q"][21, 1] = uvms.q_min_rad[1] - 0.01
    m = uvms_metrics(sim, log)
    assert m["joint_limit_margin_rad"] == pytest.approx(-0.01, abs=1e-12)
    assert m["joint_limits_respected"] is False


def test_horizontal_attitude_peak_excludes_the_first_transient(sim, log):
    """Rows 0-9 tilted 0.5 rad (above the 0.3 rad threshold: the first transient, excluded), then a
    0.12 rad peak at row 60, 0.07 rad at the end."""
    log["horizontal_attitude_rad"][:10] = 0.5
    log["horizontal_attitude_rad"][60] = 0.12
    log["horizontal_attitude_rad"][-1] = 0.07
    m = uvms_metrics(sim, log)
    assert m["max_horizontal_attitude_rad"] == 0.12
    assert m["final_horizontal_attitude_rad"] == 0.07
    assert m["horizontal_attitude_threshold_rad"] == sim.scenario.uvms.horizontal_attitude.max_rad


def test_switch_times_are_the_first_rows_of_each_action_in_seconds(sim, log):
    m = uvms_metrics(sim, log)
    assert m["switch_times_s"] == pytest.approx(
        {"landing": 0.2, "fixed_base_manipulation": 0.4, "end": 0.6}, abs=1e-12
    )


def test_velocity_scale_activations_and_clearance_minima(sim, log):
    log["velocity_scale"][33] = 0.42
    log["A/min_altitude"][12, 0] = 0.7
    log["A/horizontal_attitude"][70, 0] = 0.3
    log["hull_clearance_m"][90] = 0.25
    m = uvms_metrics(sim, log)
    assert m["min_velocity_scale"] == 0.42
    assert m["max_activation"] == {
        "min_altitude": 0.7,
        "landing_min_altitude": 0.0,
        "horizontal_attitude": 0.3,
    }
    assert m["min_hull_clearance_m"] == 0.25


def test_stale_report_counts_stretches_in_seconds_and_the_descent_from_the_last_fresh_row(sim, log):
    """Two stale stretches: rows 10-16 (7 samples = 35 ms) and 30-32 (3); the first three NaN. The
    vehicle is 0.05 m below row 9's depth at row 10 (the stretch's first), 0.2 m at row 14: 0.2 m from
    row 9; a 1 m dip at row 20, while fresh, is not counted."""
    dt = sim.scenario.dt_s
    log["altitude_stale"][10:17] = True
    log["altitude_stale"][30:33] = True
    log["altitude_m"][10:13] = np.nan
    z0 = log["X_WV"][0, 2, 3]
    log["X_WV"][10, 2, 3] = z0 - 0.05
    log["X_WV"][14, 2, 3] = z0 - 0.2
    log["X_WV"][20, 2, 3] = z0 - 1.0
    a = uvms_metrics(sim, log)["altimeter"]
    assert a["stale_samples"] == 10
    assert a["stale_stretches"] == 2
    assert a["longest_stale_s"] == pytest.approx(7 * dt, abs=1e-12)
    assert a["max_descent_while_stale_m"] == pytest.approx(0.2, abs=1e-12)
    assert a["nan_readings"] == 3
    assert a["max_age_s"] == sim.scenario.uvms.altimeter.max_age_s


def _landing_log(sim, log):
    """Touchdown (clearance <= tolerance) at row 60, t = 0.3 s, 0.1 s after landing began; a touch
    during navigation (row 5) is not a touchdown. Misalignment 10 deg at landing's start, 0.01 rad at
    touchdown, 0.005 rad at landing's last row (79), -0.03 rad at row 100."""
    tol = sim.scenario.uvms.contact.tolerance_m
    log["hull_clearance_m"][5] = 0.0
    log["hull_clearance_m"][40:60] = np.linspace(1.0, 2 * tol, 20)
    log["hull_clearance_m"][60:] = 0.0
    log["hull_clearance_m"][80] = 0.0015
    log["predicted_clearance_m"][79] = 0.5
    log["predicted_clearance_m"][80] = 0.004
    log["misalignment_rad"][40] = np.deg2rad(10.0)
    log["misalignment_rad"][60] = 0.01
    log["misalignment_rad"][79] = 0.005
    log["misalignment_rad"][100] = -0.03
    log["workspace_distance_m"][60] = 0.33
    return log


def test_landing_numbers_from_touchdown_and_from_the_row_after_landing(sim, log):
    L = uvms_metrics(sim, _landing_log(sim, log))["landing"]
    assert L["touchdown_t_s"] == pytest.approx(0.3, abs=1e-12)
    assert L["time_to_land_s"] == pytest.approx(0.1, abs=1e-12)
    assert L["landed_misalignment_rad"] == 0.01
    assert L["landed_misalignment_deg"] == pytest.approx(np.rad2deg(0.01), abs=1e-12)
    assert L["landed_aligned"] is True  # 0.01 rad <= 2 deg
    assert L["misalignment_at_landing_start_deg"] == pytest.approx(10.0, abs=1e-12)
    assert L["misalignment_at_landing_end_deg"] == pytest.approx(np.rad2deg(0.005), abs=1e-12)
    assert L["max_landed_misalignment_deg"] == pytest.approx(np.rad2deg(0.03), abs=1e-12)
    assert L["hull_clearance_at_landing_end_m"] == 0.0015
    assert L["predicted_clearance_at_landing_end_m"] == 0.004
    assert L["workspace_distance_at_touchdown_m"] == 0.33
    assert L["gated"] == sim.scenario.uvms.landing.gated


def test_landed_aligned_follows_the_tolerance(sim, log):
    log = _landing_log(sim, log)
    log["misalignment_rad"][60] = -1.5 * sim.scenario.uvms.landing.aligned_tolerance_rad
    assert uvms_metrics(sim, log)["landing"]["landed_aligned"] is False


def test_landed_motion_and_contact_fraction_from_touchdown(sim, log):
    """From touchdown (row 60, 70 rows to the end): in contact for 35 of them (0.5); the vehicle
    moved 0.01 m at row 70 and turned 0.02 rad at row 90; its 1 m offset at row 50 is before."""
    log = _landing_log(sim, log)
    X = log["X_WV"][60].copy()
    log["X_WV"][50] = moved(X, (1.0, 0.0, 0.0))
    log["X_WV"][70] = moved(X, (0.01, 0.0, 0.0))
    log["X_WV"][90] = moved(X, yaw_rad=0.02)
    log["in_contact"][60:95] = 1.0
    landed = uvms_metrics(sim, log)["landed"]
    assert landed["from_t_s"] == pytest.approx(0.3, abs=1e-12)
    assert landed["vehicle_position_change_m"] == pytest.approx(0.01, abs=1e-12)
    assert landed["vehicle_rotation_change_deg"] == pytest.approx(np.rad2deg(0.02), abs=1e-9)
    assert landed["in_contact_fraction"] == pytest.approx(0.5, abs=1e-12)
    assert landed["max_misalignment_deg"] == pytest.approx(np.rad2deg(0.03), abs=1e-12)


def test_manipulation_numbers_over_manipulation_and_end_rows(sim, log):
    """Manipulation from row 80 (t = 0.4 s) to the end (50 rows): the vehicle moves 0.02 m (row 100),
    its twist peaks at 0.07 (row 110; 0.5 at row 50, landing, not counted); the current is 0.04 m/s
    for 10 of the 50 rows (below 0.05: off) and 0.1 m/s otherwise."""
    X = log["X_WV"][80].copy()
    log["X_WV"][50] = moved(X, (0.5, 0.0, 0.0))
    log["X_WV"][100] = moved(X, (0.0, 0.02, 0.0), yaw_rad=-0.01)
    log["nu"][50, 4] = 0.5
    log["nu"][110, 1] = -0.07
    log["current_m_s"][85:95] = [0.0, 0.04, 0.0]
    log["misalignment_rad"][80] = np.deg2rad(1.5)
    log["workspace_distance_m"][80] = 0.21
    man = uvms_metrics(sim, log)["manipulation"]
    assert man["start_t_s"] == pytest.approx(0.4, abs=1e-12)
    assert man["vehicle_position_change_m"] == pytest.approx(0.02, abs=1e-12)
    assert man["vehicle_rotation_change_rad"] == pytest.approx(0.01, abs=1e-12)
    assert man["vehicle_rotation_change_deg"] == pytest.approx(np.rad2deg(0.01), abs=1e-9)
    assert man["max_vehicle_twist"] == 0.07
    assert man["current_on_fraction"] == pytest.approx(0.8, abs=1e-12)
    assert man["min_current_m_s"] == pytest.approx(0.04, abs=1e-12)
    assert man["misalignment_at_start_deg"] == pytest.approx(1.5, abs=1e-12)
    assert man["workspace_distance_m"] == 0.21


@pytest.mark.parametrize(("reach_fraction", "reachable"), [(0.9, True), (1.1, False)])
def test_nodule_reachable_from_the_arm_base_at_manipulation_start(sim, log, reach_fraction, reachable):
    """The arm base placed (row 80) so the wrist centre lies along B's x axis at 0.9 / 1.1 of the
    shoulder's reach from the shoulder, the tool pointing down at the nodule's top."""
    uvms = sim.extra["uvms"]
    p_BN = (
        ROBUST_SHOULDER_P_B
        + np.array([reach_fraction * ROBUST_SHOULDER_TO_WRIST_MAX_M, 0.0, 0.0])
        + np.array([0.0, 0.0, -ROBUST_WRIST_TO_TOOL_M])
    )
    X_WB = np.eye(4)
    X_WB[:3, 3] = tool_goal_W(uvms) - p_BN
    log["X_WB"][80] = X_WB
    log["X_WB"][79] = np.eye(4)  # far: must not be the one read
    assert uvms_metrics(sim, log)["manipulation"]["nodule_reachable"] is reachable


def test_tool_at_the_nodule_and_the_goal(sim, log):
    log["tool_goal_distance_m"][-1] = 0.004
    log["tool_axis_angle_rad"][-1] = np.deg2rad(3.0)
    log["tool_goal_distance_m"][-2] = 0.5
    m = uvms_metrics(sim, log)
    assert m["tool_final_distance_m"] == 0.004
    assert m["tool_final_axis_angle_deg"] == pytest.approx(3.0, abs=1e-12)
    assert m["tool_reached_nodule"] is True
    assert m["goal"]["reached"] is True
    assert m["goal"]["time_to_reach_s"] == pytest.approx(0.6, abs=1e-12)
    assert m["goal"]["final_distance_m"] == 0.004
    assert m["goal"]["final_distance_rad"] == pytest.approx(np.deg2rad(3.0), abs=1e-15)
    log["tool_goal_distance_m"][-1] = 0.02
    assert uvms_metrics(sim, log)["tool_reached_nodule"] is False


def test_goal_not_reached_when_the_final_action_is_not_entered(sim):
    log = uvms_log(sim, {"safe_navigation": 40, "landing": 40, "fixed_base_manipulation": 50})
    m = uvms_metrics(sim, log)
    assert m["goal"]["reached"] is False and m["goal"]["time_to_reach_s"] is None
    assert m["final_action"] == "fixed_base_manipulation"


def test_navigation_plan_goal_is_the_last_pose_and_its_error_the_switch_pose():
    sim = simulation("ex1_navigation")
    log = uvms_log(sim, {"safe_navigation": 40, "end": 10})
    X = _goal(sim)
    log["X_WV"][40] = moved(X, (0.0, 0.0, 0.03))
    log["X_WV"][-1] = moved(X, (0.06, 0.08, 0.0), yaw_rad=-0.2)
    m = uvms_metrics(sim, log)
    assert m["vehicle_final_error_m"] == pytest.approx(0.03, abs=1e-12)
    assert m["goal"]["final_distance_m"] == pytest.approx(0.1, abs=1e-12)
    assert m["goal"]["final_distance_rad"] == pytest.approx(0.2, abs=1e-12)
    assert "landing" not in m


def test_landing_plan_goal_is_the_hull_height_and_misalignment_at_the_end():
    sim = simulation("ex1_q4")
    log = uvms_log(sim, {"safe_navigation": 40, "landing": 40, "end": 10})
    log["hull_clearance_m"][-1] = 0.0007
    log["misalignment_rad"][-1] = -0.02
    m = uvms_metrics(sim, log)
    assert m["goal"]["final_distance_m"] == 0.0007
    assert m["goal"]["final_distance_rad"] == 0.02
    assert m["manipulation"] is None


# --- the dynamic world (ex1_dynamic): uvms_motion.dynamics_metrics --------------------------------

N_DYN = {"safe_navigation": 40, "landing": 40, "fixed_base_manipulation": 300, "end": 20}
"""400 rows (2 s): long enough for the resting settle (1 s after the first landed row)."""


@pytest.fixture(scope="module")
def dyn_sim():
    return simulation("ex1_dynamic")


def test_dynamics_only_in_the_dynamic_world(sim, log):
    assert "dynamics" not in uvms_metrics(sim, log)
    assert dynamics_metrics(sim, log, None) is None


def test_thrust_and_torque_use_each_of_its_own_limit(dyn_sim):
    """Thruster 3 at 30 N of its 40 N (0.75); arm joint 7 at 8 of its 10 N m (0.8) beats joint 1 at
    40 of 80 N m (0.5) though larger in N m; 10 saturated thrust steps of 400."""
    log = uvms_dynamic_log(dyn_sim, N_DYN)
    log["thrust_n"][100, 3] = -30.0
    log["arm_torque_n_m"][120, 6] = 8.0
    log["arm_torque_n_m"][130, 0] = -40.0
    log["thrust_saturated"][200:210] = 1.0
    log["torque_saturated"][300:303] = 1.0
    d = uvms_metrics(dyn_sim, log)["dynamics"]
    assert d["max_thrust_use"] == pytest.approx(0.75, abs=1e-12)
    assert d["max_thrust_n"] == [0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    assert d["max_torque_use"] == pytest.approx(0.8, abs=1e-12)
    assert d["max_torque_n_m"][0] == 40.0 and d["max_torque_n_m"][6] == 8.0
    assert d["thrust_saturated_steps"] == 10
    assert d["thrust_saturated_fraction"] == pytest.approx(10 / 400, abs=1e-12)
    assert d["torque_saturated_steps"] == 3
    assert d["within_saturation"] is True
    log["arm_torque_n_m"][140, 6] = 10.5
    assert uvms_metrics(dyn_sim, log)["dynamics"]["within_saturation"] is False


def test_twist_tracking_rms_per_row_of_omega_then_v(dyn_sim):
    """The measured twist 0.02 m/s above the command in v_x (row 3 of [omega; v]) on every row,
    0.01 rad/s in omega_z (row 2) on a quarter of the rows."""
    log = uvms_dynamic_log(dyn_sim, N_DYN)
    log["nu_measured"][:, 3] += 0.02
    log["nu_measured"][:100, 2] += 0.01
    rms = uvms_metrics(dyn_sim, log)["dynamics"]["twist_tracking_rms"]
    assert rms == pytest.approx([0.0, 0.0, 0.01 * np.sqrt(0.25), 0.02, 0.0, 0.0], abs=1e-12)


def test_landed_contact_force_from_rest_and_motion_from_touchdown_first_force_and_rest(dyn_sim):
    """Hull clearance 0 from row 60, the skids' first load at row 65 (touchdown: the first positive
    contact force in landing), the landing's end at row 80 (fixed_base_manipulation's first row),
    landed from row 70, so resting from 1 s later (row 270). While landed (from row 80) the force is the
    net weight W except 1.1 W (row 300) and 0.95 W (row 310); 5 W at row 75 is before the landing's
    end. The vehicle: x + 0.03 m on rows 62-64 (before the first load), + 0.01 m from row 65, + 0.02 m
    at row 75, + 0.017 m at row 150, + 0.014 m at row 350. The hull 3 mm into the seabed at row 150."""
    log = uvms_dynamic_log(dyn_sim, N_DYN)
    dt = dyn_sim.scenario.dt_s
    W = dyn_sim.scenario.uvms.plant.hull.net_weight_in_water_n
    log["hull_clearance_m"][60:] = 0.0
    log["hull_clearance_m"][150] = -0.003
    log["contact_force_n"][65:] = W
    log["contact_force_n"][75] = 5 * W
    log["contact_force_n"][300] = 1.1 * W
    log["contact_force_n"][310] = 0.95 * W
    log["landed"][70:] = 1.0
    X = log["X_WV"][0].copy()
    moves = ((slice(62, 65), 0.03), (slice(65, None), 0.01), (75, 0.02), (150, 0.017), (350, 0.014))
    for rows, dx in moves:
        log["X_WV"][rows] = moved(X, (dx, 0.0, 0.0))
    d = uvms_metrics(dyn_sim, log)["dynamics"]
    L = d["landed"]
    k_end = N_DYN["safe_navigation"] + N_DYN["landing"]
    assert k_end == 80 and 70 + round(RESTING_SETTLE_S / dt) == 270
    assert L["touchdown_t_s"] == pytest.approx(65 * dt, abs=1e-12)
    assert L["first_contact_force_t_s"] == pytest.approx(65 * dt, abs=1e-12)
    assert L["landing_end_t_s"] == pytest.approx(k_end * dt, abs=1e-12)
    assert L["settle_time_s"] == pytest.approx(15 * dt, abs=1e-12)
    assert L["resting_from_t_s"] == pytest.approx(k_end * dt, abs=1e-12)
    n_landed = 400 - k_end
    assert L["contact_force_mean_n"] == pytest.approx(W * (1 + (0.1 - 0.05) / n_landed), rel=1e-12)
    assert L["contact_force_min_n"] == pytest.approx(0.95 * W, rel=1e-12)
    assert L["contact_force_max_n"] == pytest.approx(1.1 * W, rel=1e-12)
    assert L["contact_force_max_error_fraction"] == pytest.approx(0.1, abs=1e-12)
    assert L["contact_force_mean_error_fraction"] == pytest.approx(0.05 / n_landed, abs=1e-12)
    assert L["max_depth_in_terrain_m"] == pytest.approx(0.003, abs=1e-12)
    assert L["vehicle_position_change_m"] == pytest.approx(0.01, abs=1e-12)
    assert L["from_first_contact_force"]["vehicle_position_change_m"] == pytest.approx(0.01, abs=1e-12)
    assert L["from_landing_end"]["vehicle_position_change_m"] == pytest.approx(0.007, abs=1e-12)
    assert L["from_rest"]["vehicle_position_change_m"] == pytest.approx(0.004, abs=1e-12)
    assert L["within_bound"] is True
    assert d["net_weight_in_water_n"] == W
    assert d["time_step_s"] == dyn_sim.scenario.uvms.plant.time_step_s


def test_no_landed_numbers_without_touchdown(dyn_sim):
    log = uvms_dynamic_log(dyn_sim, N_DYN)
    log["landed"][70:] = 1.0  # landed flag but the hull never within the contact tolerance
    assert uvms_metrics(dyn_sim, log)["dynamics"]["landed"] is None


def test_rows_helper_matches_the_plan(sim, log):
    assert rows_of(log, "landing")[0] == 40 and rows_of(log, "end")[-1] == 129
