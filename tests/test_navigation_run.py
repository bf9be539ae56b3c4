"""Mission 1's safe navigation run to its end, to a waypoint whose heading differs from the start:
the waypoint switch holds both tolerances, exactly, and the metrics are the log's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.se3 import rotation_log
from diagrams.run import simulate
from diagrams.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TURN_RAD = 2.0
"""The waypoint's heading minus the start's: the vehicle turns while it travels."""


@pytest.fixture(scope="module")
def nav():
    scenario = load_scenario(ROOT / "scenarios" / "ex1_navigation.yaml")
    scenario.recording.meshcat_recording = False
    scenario.uvms.navigation_goal[5] = scenario.uvms.eta0[5] + TURN_RAD
    return simulate(scenario)


def _errors(outcome):
    """Per row, the vehicle's distance [m] and rotation angle [rad] to the waypoint, from the log."""
    G = outcome.sim.extra["X_WV_goal"].GetAsMatrix4()
    X = outcome.log["X_WV"]
    e_m = np.linalg.norm(X[:, :3, 3] - G[:3, 3], axis=1)
    e_rad = np.array([np.linalg.norm(rotation_log(G[:3, :3] @ Xk[:3, :3].T)) for Xk in X])
    return e_m, e_rad


def test_runs_to_its_end(nav):
    assert nav.stats.ended_by.endswith("held")
    assert nav.metrics["goal"]["reached"]


def test_waypoint_switch_needs_both_position_and_orientation(nav):
    tol = nav.sim.scenario.uvms.navigation_tolerance
    e_m, e_rad = _errors(nav)
    k = int(np.flatnonzero(np.diff(nav.log["phase"]))[0]) + 1
    assert e_m[k] <= tol.position_m and e_rad[k] <= tol.orientation_rad
    assert not (e_m[k - 1] <= tol.position_m and e_rad[k - 1] <= tol.orientation_rad)
    # The turn finishes after the travel: on the way the position was within tolerance while
    # the heading was not, and no switch happened then.
    early = (e_m <= tol.position_m) & (e_rad > tol.orientation_rad)
    assert early.any() and np.all(nav.log["phase"][early] == 0)


@pytest.mark.parametrize("which", ["position", "orientation"])
def test_waypoint_switch_sits_exactly_on_the_tolerances(nav, which):
    """0.99 of a tolerance switches, 1.01 does not (the other error zero)."""
    sim = nav.sim
    u = sim.scenario.uvms
    uvms = sim.extra["uvms"]
    kinematics = sim.diagram.GetSubsystemByName("kinematics")
    for factor, switches in ((0.99, True), (1.01, False)):
        eta = np.array(u.navigation_goal, dtype=float)
        if which == "position":
            eta[:3] += factor * u.navigation_tolerance.position_m * np.array([0.6, 0.0, -0.8])
        else:
            eta[5] += factor * u.navigation_tolerance.orientation_rad
        q = uvms.positions(eta, np.asarray(u.q0_rad, dtype=float))
        snapshot = kinematics.snapshot(q, 1.0, "uvms", {}, {"altitude_m": np.array([5.0])})
        state = sim.plan.step(sim.plan.initial_state(), snapshot)
        assert (state is not sim.plan.initial_state() and state.version == 1) is switches, (which, factor)


def test_metrics_are_the_logs(nav):
    """Navigation numbers over the navigation action (the first), from the log."""
    log, m = nav.log, nav.metrics
    e_m, e_rad = _errors(nav)
    nav_rows = log["phase"] == 0
    k_last = int(np.flatnonzero(nav_rows)[-1])
    h = log["true_altitude_m"][nav_rows]
    assert np.ptp(h) > 0.5  # the vehicle descends: the smallest and the largest differ
    assert m["min_true_altitude_m"] == np.min(h)
    uvms = nav.sim.extra["uvms"]
    q = log["q"]
    assert m["joint_limit_margin_rad"] == np.min(np.minimum(q - uvms.q_min_rad, uvms.q_max_rad - q))
    k_switch = min(k_last + 1, len(log["t"]) - 1)  # the row whose pose met the switch condition
    assert m["vehicle_final_error_m"] == pytest.approx(e_m[k_switch], abs=1e-12)
    assert m["vehicle_final_error_rad"] == pytest.approx(e_rad[k_switch], abs=1e-9)
    assert m["vehicle_final_error_m"] <= nav.sim.scenario.uvms.navigation_tolerance.position_m
    assert m["min_velocity_scale"] == np.min(log["velocity_scale"])
