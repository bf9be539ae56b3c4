"""Mission 2 end to end: what the nominal and the stress runs must hold (issue's "must hold")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.se3 import rotation_log
from diagrams.missions.bimanual import bimanual_metrics
from diagrams.run import simulate
from diagrams.scenario import load_scenario
from report.tables import readme_tables, scenario_table

ROOT = Path(__file__).resolve().parents[1]
RIGID_TOL_M = 1e-4
RIGID_TOL_RAD = 1e-3


def _run(name: str):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    scenario.recording.meshcat_recording = False
    return simulate(scenario)


@pytest.fixture(scope="module")
def nominal():
    return _run("ex2")


@pytest.fixture(scope="module")
def stress():
    return _run("ex2_stress")


def _mask(log, action):
    return log["phase"] == list(log["phase_names"]).index(action)


def test_nominal_visits_every_action_in_order(nominal):
    phases = nominal.log["phase"]
    assert phases[0] == 0
    assert np.all(np.diff(phases) >= 0), "actions only move forward"
    assert set(phases) == {0, 1, 2}


def test_grasp_goals_come_from_the_object_geometry(nominal):
    c = nominal.sim.scenario.cell
    goals = nominal.sim.extra["tool_goals"]
    p_O = np.array(c.object_origin_m)
    np.testing.assert_allclose(goals["left"][:3, 3], p_O - [c.object_length_m / 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(goals["right"][:3, 3], p_O + [c.object_length_m / 2, 0, 0], atol=1e-12)
    # Goal orientation: the initial tool orientation rotated 30 deg about the tool's own y axis.
    for arm in ("left", "right"):
        R0 = nominal.log[f"X_WT_{arm}"][0][:3, :3]
        R_rel = R0.T @ goals[arm][:3, :3]
        np.testing.assert_allclose(rotation_log(R_rel), [0, np.deg2rad(c.grasp_tilt_deg), 0], atol=1e-12)


def _tools_within(outcome, k) -> bool:
    """Both tools within the grasp tolerances at row ``k``."""
    log, tol = outcome.log, outcome.sim.scenario.cell.grasp_tolerance
    for arm in ("left", "right"):
        X, G = log[f"X_WT_{arm}"][k], outcome.sim.extra["tool_goals"][arm]
        e_m = np.linalg.norm(X[:3, 3] - G[:3, 3])
        e_rad = np.linalg.norm(rotation_log(G[:3, :3] @ X[:3, :3].T))
        if not (e_m <= tol.position_m and e_rad <= tol.orientation_rad):
            return False
    return True


def test_tools_reach_the_grasp_poses_before_carrying(nominal):
    """The switch happens on the first step where both tools are within the tolerances: at the
    switch row both are (exactly, no slack), one step before at least one was not."""
    k = np.flatnonzero(_mask(nominal.log, "carry"))[0]
    assert _tools_within(nominal, k) and not _tools_within(nominal, k - 1)


def test_nominal_object_ends_at_its_goal(nominal):
    m = nominal.metrics
    assert m["object_final_error_m"] <= 5e-3
    assert m["object_final_error_rad"] <= 0.02


def test_end_phase_holds_the_arms_still(nominal):
    log = nominal.log
    scenario = nominal.sim.scenario
    end = _mask(log, "end")
    t_end = log["t"][end][0]
    settled = end & (log["t"] >= t_end + scenario.transition_time_s)
    assert settled.sum() > 100
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    altitude_active = (log["A/min_altitude_left"][:, 0] > 0) | (log["A/min_altitude_right"][:, 0] > 0)
    still = settled & ~altitude_active
    assert still.any()
    assert np.all(ydot[still] == 0.0), (
        "joint velocities must be exactly zero where minimum altitude is inactive"
    )
    # The end metrics cover the whole end phase, its transition included, against the log.
    m = nominal.metrics["end"]
    assert m["t_start_s"] == t_end
    assert m["max_joint_speed_rad_s"] == np.max(np.abs(ydot[end])) > 0.0  # the transition moves
    k_still = np.flatnonzero(log["t"] == m["still_from_s"])[0]
    assert np.all(ydot[k_still:] == 0.0) and np.any(ydot[k_still - 1] != 0.0)
    assert m["still_from_s"] <= t_end + scenario.transition_time_s + 1e-9


@pytest.mark.parametrize("run", ["nominal", "stress"])
def test_command_changes_little_between_steps(run, request):
    """No jump at the switches nor anywhere else: the largest change of the sent command
    between two steps is within 0.01 rad/s, and the summary reports it (value, time, action)."""
    outcome = request.getfixturevalue(run)
    log = outcome.log
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    per_step = np.abs(np.diff(ydot, axis=0)).max(axis=1)
    k = int(np.argmax(per_step))
    m = outcome.metrics["command_continuity"]
    assert m["max_step_change_rad_s"] == per_step[k] <= 0.01
    assert m["t_s"] == log["t"][k + 1]
    assert m["action"] == log["phase_names"][log["phase"][k + 1]]


@pytest.mark.parametrize("run", ["nominal", "stress"])
def test_tools_hold_their_relative_pose_from_grasp_to_the_end(run, request):
    """Carry and the release at carry -> end: the arms never move relative to each other."""
    outcome = request.getfixturevalue(run)
    log = outcome.log
    k0 = np.flatnonzero(_mask(log, "carry"))[0]
    X_LR = np.einsum("nij,njk->nik", np.linalg.inv(log["X_WT_left"][k0:]), log["X_WT_right"][k0:])
    change_m = np.linalg.norm(X_LR[:, :3, 3] - X_LR[0, :3, 3], axis=1)
    assert change_m.max() <= RIGID_TOL_M
    assert outcome.metrics["rigid_grasp"]["max_drift_to_run_end_m"] <= RIGID_TOL_M
    d = log["tool_distance_m"][k0:]
    assert np.ptp(d) <= RIGID_TOL_M


@pytest.mark.parametrize("run", ["nominal", "stress"])
def test_rigid_grasp_holds_during_carry(run, request):
    outcome = request.getfixturevalue(run)
    log = outcome.log
    carry = _mask(log, "carry")
    assert carry.sum() > 200
    assert np.nanmax(log["rigid_error_m"][carry]) <= RIGID_TOL_M
    assert np.nanmax(log["rigid_error_rad"][carry]) <= RIGID_TOL_RAD
    # The constraint sits on top: what the command achieves is what it asks, to solver precision.
    np.testing.assert_allclose(log["achieved/rigid_grasp"][carry], log["xdot/rigid_grasp"][carry], atol=1e-6)
    # The tool-to-tool distance is constant while carrying.
    d = log["tool_distance_m"][carry]
    assert np.ptp(d) <= RIGID_TOL_M


def test_zero_reference_variant_drifts_more_than_feedback():
    scenario = load_scenario(ROOT / "scenarios" / "ex2.yaml")
    scenario.recording.meshcat_recording = False
    scenario.duration_s = 11.0  # the grasp happens near 6.8 s: a few seconds of carry suffice
    scenario.cell.rigid_grasp_gain_1_s = 0.0
    lab = simulate(scenario).log
    carry = _mask(lab, "carry")
    assert carry.sum() > 100
    # The lab's zero reference lets forward Euler pull the tools apart; the feedback does not.
    assert np.nanmax(lab["rigid_error_m"][carry]) > 3 * RIGID_TOL_M


@pytest.mark.parametrize("run", ["nominal", "stress"])
def test_joint_limits_are_never_crossed(run, request):
    outcome = request.getfixturevalue(run)
    cell = outcome.sim.extra["cell"]
    for arm in ("left", "right"):
        q = outcome.log[f"q_{arm}"]
        assert np.all(q >= cell.q_min_rad(arm)) and np.all(q <= cell.q_max_rad(arm))
        speed = np.abs(outcome.log[f"qdot_{arm}"])
        assert np.all(speed <= cell.qdot_max_rad_s(arm) + 1e-12)


def test_joint_limit_metrics_are_the_logs(nominal):
    """On the run's log, then on the same log with one joint pushed 0.01 rad past its limit at
    one step: the margins and ``joint_limits_respected`` follow the log, not a constant."""
    cell = nominal.sim.extra["cell"]
    m = nominal.metrics
    for arm in ("left", "right"):
        q = nominal.log[f"q_{arm}"]
        margin = np.minimum(q - cell.q_min_rad(arm), cell.q_max_rad(arm) - q)
        assert m["joint_limit_margin_rad"][arm] == margin.min()
        k, j = np.unravel_index(np.argmin(margin), margin.shape)
        assert m["joint_limit_margin_where"][arm] == {"joint": f"{arm}_q{j + 1}", "t_s": nominal.log["t"][k]}
    assert m["joint_limits_respected"] is True
    crossed = dict(nominal.log)
    crossed["q_right"] = nominal.log["q_right"].copy()
    crossed["q_right"][100, 3] = cell.q_max_rad("right")[3] + 0.01
    bad = bimanual_metrics(nominal.sim, crossed)
    assert bad["joint_limits_respected"] is False
    assert bad["joint_limit_margin_rad"]["right"] == pytest.approx(-0.01, abs=1e-12)
    assert bad["joint_limit_margin_where"]["right"]["joint"] == "right_q4"


@pytest.mark.parametrize("run", ["nominal", "stress"])
def test_tool_height_never_below_minimum(run, request):
    outcome = request.getfixturevalue(run)
    log = outcome.log
    scenario = outcome.sim.scenario
    h_min = scenario.cell.min_altitude.h_min_m
    for arm in ("left", "right"):
        reach = scenario.dt_s * np.nanmax(np.abs(log[f"V_WT_{arm}"][:, 5]))
        assert np.min(log[f"tool_height_{arm}_m"]) >= h_min - reach


def test_stress_drives_one_arm_into_several_safety_tasks(stress):
    # Activation above 0.25: the joint is over a third into its buffer (with references aimed
    # beyond the buffer's edge, the joints no longer settle deep inside it).
    rows = [r for r in stress.metrics["safety_during_carry"] if r["max_activation"] > 0.25]
    per_arm = {arm: [r for r in rows if r["task"].endswith(arm)] for arm in ("left", "right")}
    assert max(len(v) for v in per_arm.values()) >= 2, stress.metrics["safety_during_carry"]
    # The report's numbers are the log's.
    log, carry = stress.log, _mask(stress.log, "carry")
    labels = {name: task.row_labels for name, task in stress.sim.hierarchies["tpik"].tasks.items()}
    for r in stress.metrics["safety_during_carry"]:
        A = log[f"A/{r['task']}"][carry][:, labels[r["task"]].index(r["row"])]
        assert r["max_activation"] == A.max()
        assert r["time_above_half_s"] == pytest.approx(np.sum(A > 0.5) * stress.sim.scenario.dt_s, abs=1e-12)


def test_stress_joint_limit_margin_does_not_shrink(stress):
    """Inequality references aim beyond the buffer's safe edge: the smallest margin of the
    stress run stays above the 0.0351 rad it had when they aimed at the edge itself."""
    cell = stress.sim.extra["cell"]
    q = stress.log["q_right"]
    margin = np.min(np.minimum(q - cell.q_min_rad("right"), cell.q_max_rad("right") - q))
    assert stress.metrics["joint_limit_margin_rad"]["right"] == margin
    assert margin >= 0.0351


def test_stress_object_velocity_differs_from_desired(stress):
    # Safety above the object task: what the object does departs from what it was asked.
    log = stress.log
    carry = _mask(log, "carry")
    gap = np.linalg.norm(log["V_WO"][carry] - log["V_WO_desired"][carry], axis=1)
    assert np.nanmax(gap) > 0.01


def test_readme_table_is_the_controllers_table():
    tables = readme_tables(ROOT / "docs" / "missions.md")
    assert tables["ex2"] == scenario_table(ROOT / "scenarios" / "ex2.yaml")
