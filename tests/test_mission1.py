"""Mission 1 (UVMS): the hierarchy and plan as the controller builds them, and short runs of what the
mission must hold (landing aligned whatever the gain, a frozen vehicle while the tool reaches the
nodule). The whole missions (ex1, Q4, Q6) are ``slow`` tests and ``nox -s ex1``."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from controllers.hierarchy import ActionState
from controllers.missions.uvms import UvmsParams, build_mission
from controllers.snapshot import FrameState, Snapshot
from controllers.tasks.vehicle_tasks import misalignment_rad
from diagrams.missions.uvms import ROBUST_SHOULDER_TO_WRIST_MAX_M, arm_can_reach
from diagrams.plants.hull_contact import ContactParams, HullContact
from diagrams.plants.terrain import NODULE_RADIUS_M, Terrain
from diagrams.plants.uvms import (
    HULL_CENTRE_V,
    HULL_SIZE_M,
    NODULE_P_W,
    ROBUST_ARM_Q_MAX_RAD,
    ROBUST_ARM_Q_MIN_RAD,
    X_WV_from_eta,
)
from diagrams.run import build, simulate
from diagrams.scenario import load_scenario
from diagrams.sweep import command_steps
from report.tables import MARKER, readme_tables

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
ACTIONS = ["safe_navigation", "landing", "fixed_base_manipulation", "end"]


def params(**changes) -> UvmsParams:
    base = UvmsParams(
        q_min_rad=np.array(ROBUST_ARM_Q_MIN_RAD),
        q_max_rad=np.array(ROBUST_ARM_Q_MAX_RAD),
        joint_buffer_rad=0.1,
        joint_gain_1_s=1.0,
        joint_max_rate_rad_s=0.5,
        h_min_m=0.8,
        h_buffer_m=0.3,
        h_gain_1_s=0.5,
        h_max_speed_m_s=0.5,
        vehicle_gain_1_s=0.5,
        vehicle_max_linear_m_s=0.5,
        vehicle_max_angular_rad_s=0.3,
        waypoint_tolerance_m=0.05,
        waypoint_tolerance_rad=0.02,
        transition_time_s=1.0,
    )
    return replace(base, **changes)


X_GOAL = X_WV_from_eta([10.5, 37.5, -38.0, 0.0, -0.06, 0.5]).GetAsMatrix4()


# ------------------------------------------------------------------------------ hierarchy and plan
def test_hierarchy_table_in_unified_order():
    hierarchy, plan = build_mission(params(), X_GOAL, NODULE_P_W)
    assert list(plan.actions) == ACTIONS
    table = {row.task: (row.type, [row.priorities[a] for a in ACTIONS]) for row in hierarchy.table()}
    assert [row.task for row in hierarchy.table()] == [
        "vehicle_frozen",
        "joint_limits",
        "min_altitude",
        "landing_min_altitude",
        "stale_depth_hold",
        "horizontal_attitude",
        "landing_attitude",
        "workspace",
        "position_hold",
        "alignment",
        "vehicle_heading",
        "landing",
        "vehicle_position",
        "vehicle_attitude",
        "tool_position",
        "tool_axis_down",
        "stop",
    ]
    assert table["vehicle_frozen"] == ("E", [None, None, 1, 1])
    assert table["min_altitude"] == ("I", [2, None, None, None])
    # the landing keeps a minimum altitude (until its descent begins) at the same priority
    assert table["landing_min_altitude"] == ("I", [None, 2, None, None])
    # on a stale altimeter nothing below the depth hold moves the vehicle down
    assert table["stale_depth_hold"] == ("I", [3, 3, None, None])
    assert table["horizontal_attitude"] == ("I", [4, 4, 3, None])
    assert table["workspace"] == ("I", [None, 6, None, None])
    # heading above position above attitude while navigating (the reference report's order)
    assert table["vehicle_heading"][1][0] < table["vehicle_position"][1][0] < table["vehicle_attitude"][1][0]
    # the position hold above the alignment, the alignment above the descent
    assert table["position_hold"][1][1] < table["alignment"][1][1] < table["landing"][1][1]
    assert table["tool_position"][1][2] == table["tool_axis_down"][1][2] == 4
    assert table["stop"] == ("E", [None, None, None, 2])


def test_without_workspace_task_the_landing_has_none():
    hierarchy, _ = build_mission(params(workspace=False), X_GOAL, NODULE_P_W)
    assert "workspace" not in hierarchy.tasks
    assert "workspace" not in hierarchy.action("landing").tasks


def vehicle_snapshot(
    X_WV, altitude_m=1.0, n=13, tool=None, touching=False, drift=(0.0, 0.0, 0.0)
) -> Snapshot:
    J = np.zeros((6, n))
    J[:3, 7:10] = X_WV[:3, :3]
    J[3:, 10:13] = X_WV[:3, :3]
    X_WB = X_WV.copy()
    X_WB[:3, 3] = X_WV[:3, 3] + X_WV[:3, :3] @ np.array([0.85, 0.0, -0.42])
    frames = {
        "vehicle": FrameState(X_WV, J),
        "arm_base": FrameState(X_WB, J),
        "tool": tool or FrameState(X_WB, J),
    }
    return Snapshot(
        0.0,
        n,
        np.zeros(7),
        frames,
        {
            "altitude_m": np.array([altitude_m]),
            "altitude_age_s": np.zeros(1),
            "drift_m_s": np.array(drift, dtype=float),
            "hull_touching": np.array([1.0 if touching else 0.0]),
        },
    )


def aligned_pose(theta_rad: float, distance_m: float = 1.6) -> np.ndarray:
    """A vehicle pose ``distance_m`` from the nodule horizontally, misaligned by ``theta_rad``."""
    bearing = 0.3
    p = NODULE_P_W - distance_m * np.array([math.cos(bearing), math.sin(bearing), 0.0]) + [0, 0, 1.0]
    return X_WV_from_eta([*p, 0.0, 0.0, bearing - theta_rad]).GetAsMatrix4()


@pytest.mark.parametrize("gated", [True, False])
def test_the_gate_holds_the_descent_while_misaligned(gated):
    hierarchy, _ = build_mission(params(landing_gated=gated, workspace=False), X_GOAL, NODULE_P_W)
    state = ActionState("landing", None, 0.0)
    for theta_deg, descends in [(0.2, True), (10.0, not gated), (-10.0, not gated)]:
        X = aligned_pose(math.radians(theta_deg))
        s = vehicle_snapshot(X, altitude_m=1.0)
        assert misalignment_rad(X, NODULE_P_W) == pytest.approx(math.radians(theta_deg), abs=1e-12)
        v_z = float((X[:3, :3] @ hierarchy.solve(s, state).ydot[10:13])[2])
        if descends:
            assert v_z < -0.1, (theta_deg, v_z)
        else:  # held; at 1 m the landing's minimum altitude (0.8 m + 0.3 m buffer) lifts it a little
            assert -1e-6 < v_z < 0.01, (theta_deg, v_z)


def test_landing_switch_needs_the_hull_on_the_seabed_and_alignment_at_the_scenario_thresholds():
    p = params(aligned_tolerance_rad=math.radians(2.0))
    _, plan = build_mission(p, X_GOAL, NODULE_P_W)
    landing = next(sw for sw in plan.switches if sw.source == "landing")
    for touching, h, theta_deg, drift, switches in [
        (True, 0.3, 1.9, 0.004, True),  # the skids touch: the altimeter's reading does not matter
        (False, 0.0, 1.9, 0.0, False),  # an altimeter reading of 0 is not a landing
        (True, 0.0, 2.1, 0.0, False),
        (True, 0.0, -2.1, 0.0, False),
        (True, 0.0, 0.0, 0.006, False),  # not settled: the observer still sees the vehicle drift
    ]:
        s = vehicle_snapshot(
            aligned_pose(math.radians(theta_deg)), altitude_m=h, touching=touching, drift=(0.0, drift, 0.0)
        )
        assert landing.condition(s, {}) is switches, (touching, h, theta_deg, drift)


def test_manipulation_ends_only_with_the_tool_at_the_nodule_and_its_axis_down():
    p = params(tool_tolerance_m=0.005, tool_tolerance_rad=math.radians(2.0))
    _, plan = build_mission(p, X_GOAL, NODULE_P_W)
    done = next(sw for sw in plan.switches if sw.source == "fixed_base_manipulation")
    down = np.diag([1.0, -1.0, -1.0])
    for offset_m, tilt_deg, switches in [(0.0049, 1.9, True), (0.0051, 0.0, False), (0.0, 2.1, False)]:
        c, s_ = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
        R = down @ np.array([[1, 0, 0], [0, c, -s_], [0, s_, c]])
        X_T = np.eye(4)
        X_T[:3, :3], X_T[:3, 3] = R, NODULE_P_W + [offset_m, 0.0, 0.0]
        s = vehicle_snapshot(aligned_pose(0.0), tool=FrameState(X_T, np.zeros((6, 13))))
        assert done.condition(s, {}) is switches, (offset_m, tilt_deg)


def test_reach_check_against_the_arm_geometry():
    """The wrist centre 0.132 m above the tool within 0.8754 m of the shoulder (0.283 m above the base)."""
    X_WB = np.eye(4)
    rho = ROBUST_SHOULDER_TO_WRIST_MAX_M
    assert rho == pytest.approx(math.hypot(0.4315, 0.1455) + 0.42, abs=1e-12)
    dz = 0.132 - 0.283  # tool at the base's height: the wrist 0.151 m below the shoulder
    edge = math.sqrt(rho**2 - dz**2)
    assert arm_can_reach(None, X_WB, np.array([edge - 1e-3, 0.0, 0.0]))
    assert not arm_can_reach(None, X_WB, np.array([edge + 1e-3, 0.0, 0.0]))


def test_an_empty_marked_table_does_not_swallow_the_next_one():
    text = (
        "<!-- hierarchy:a -->\n<!-- /hierarchy -->\nkept\n<!-- hierarchy:b -->\n| x |\n<!-- /hierarchy -->\n"
    )
    assert [(m["name"], m["table"]) for m in MARKER.finditer(text)] == [("a", ""), ("b", "| x |")]


def test_readme_hierarchy_table_is_the_controllers():
    tables = readme_tables(ROOT / "README.md")
    hierarchy = build(_quiet(load_scenario(SCENARIOS / "ex1.yaml"))).hierarchies["tpik"]
    assert tables["ex1"] == hierarchy.table_markdown()


# ------------------------------------------------------------------------------ short runs
def _quiet(scenario):
    scenario.recording.meshcat_recording = False
    return scenario


def run_until(scenario, action: str, max_s: float):
    """Simulate until the supervisor enters ``action`` (or ``max_s``): the named log."""
    sim = build(scenario)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    supervisor = sim.diagram.GetSubsystemByName("supervisor")
    sup = supervisor.GetMyContextFromRoot(context)
    simulator.Initialize()
    t = 0.0
    while t < max_s:
        t += 0.25
        simulator.AdvanceTo(t)
        if supervisor.GetOutputPort("mission_state").Eval(sup).action.current == action:
            break
    return sim.assemble_log(sim, sim.loggers.logs(context))


def near_seabed(heading_offset_rad: float, bearing_rad: float, distance_m: float, gain: float, h0_m: float):
    """A landing-only scenario: the waypoint is the start, the hull's lowest point ``h0_m`` above the
    seabed, ``distance_m`` from the nodule on bearing ``bearing_rad``, heading misaligned by the offset."""
    s = _quiet(load_scenario(SCENARIOS / "ex1.yaml"))
    s.dt_s = 0.01
    s.transition_time_s = 0.5
    p = NODULE_P_W[:2] - distance_m * np.array([math.cos(bearing_rad), math.sin(bearing_rad)])
    eta = [float(p[0]), float(p[1]), -39.0, 0.0, 0.0, bearing_rad - heading_offset_rad]
    X = X_WV_from_eta(eta)
    h, _ = HullContact(Terrain(), HULL_SIZE_M, ContactParams(), HULL_CENTRE_V).clearance(
        X.rotation().matrix(), X.translation()
    )
    eta[2] += h0_m - h
    u = s.uvms
    u.eta0 = eta
    u.navigation_goal = eta
    u.navigation_tolerance.position_m = 0.05
    u.min_altitude.h_min_m, u.min_altitude.buffer_m = 0.05, 0.05
    u.alignment.gain_1_s = gain
    u.alignment.min_rate_rad_s = 0.1
    u.landing.gain_1_s = 1.0
    return s


@settings(max_examples=20, deadline=None, derandomize=True)
@given(
    offset=st.floats(-0.35, 0.35),
    bearing=st.floats(-math.pi, math.pi),
    distance=st.floats(1.25, 1.5),
    log_gain=st.floats(-3.0, 0.0),
)
@example(offset=0.35, bearing=0.0, distance=1.4, log_gain=-3.0)
@example(offset=-0.35, bearing=2.0, distance=1.3, log_gain=0.0)
def test_every_gated_landing_ends_aligned_whatever_the_gain(offset, bearing, distance, log_gain):
    s = near_seabed(offset, bearing, distance, 10.0**log_gain, h0_m=0.25)
    log = run_until(s, "fixed_base_manipulation", max_s=12.0)
    phase = log["phase"]
    assert phase[-1] == ACTIONS.index("fixed_base_manipulation"), "the gated landing must end"
    landed = (phase >= 1) & (log["hull_clearance_m"] <= s.uvms.contact.tolerance_m)
    assert landed.any()
    assert np.min(log["hull_clearance_m"]) >= -0.005
    assert np.max(np.abs(np.rad2deg(log["misalignment_rad"][landed]))) <= 2.0
    assert abs(np.rad2deg(log["misalignment_rad"][-1])) <= 2.0


def test_the_lab_landing_touches_down_misaligned_at_a_small_gain():
    s = near_seabed(0.35, 0.0, 1.4, 0.001, h0_m=0.25)
    s.uvms.landing.gated = False
    s.uvms.alignment.min_rate_rad_s = 0.0
    log = run_until(s, "fixed_base_manipulation", max_s=4.0)
    landed = log["hull_clearance_m"] <= s.uvms.contact.tolerance_m
    assert landed.any(), "the lab's descent does not wait for the alignment"
    assert abs(np.rad2deg(log["misalignment_rad"][np.flatnonzero(landed)[0]])) > 15.0


@pytest.fixture(scope="module")
def manipulation():
    """Landed and aligned from the start, the 0.1 m/s current on: the manipulation action."""
    s = near_seabed(0.0, 0.3, 1.45, 0.1, h0_m=0.02)
    s.dt_s = 0.005
    s.duration_s = 18.0
    return s, simulate(s)


def test_manipulation_freezes_the_vehicle_and_the_tool_reaches_the_nodule(manipulation):
    s, outcome = manipulation
    m, log = outcome.metrics, outcome.log
    assert m["final_action"] == "end"
    manip = m["manipulation"]
    # measured with the current on: it pushes at 0.1 m/s all along, and friction holds the hull
    assert manip["current_on_fraction"] == 1.0 and manip["min_current_m_s"] == pytest.approx(0.1)
    assert np.all(log["in_contact"][log["phase"] >= 2] == 1.0)
    assert manip["vehicle_position_change_m"] <= 1e-3
    assert manip["vehicle_rotation_change_deg"] <= 0.1
    assert m["tool_final_distance_m"] <= 0.01
    assert m["tool_final_axis_angle_deg"] <= 5.0
    # the metrics are what the log says
    k = log["phase"] >= 2
    X = log["X_WV"][k]
    assert manip["vehicle_position_change_m"] == pytest.approx(
        np.max(np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1)), abs=1e-15
    )
    top = NODULE_P_W + [0.0, 0.0, NODULE_RADIUS_M]  # the tool tip touches the top of the sphere
    assert m["tool_final_distance_m"] == pytest.approx(
        np.linalg.norm(log["X_WT"][-1, :3, 3] - top), abs=1e-12
    )
    q = log["q"]
    assert np.all(q >= ROBUST_ARM_Q_MIN_RAD) and np.all(q <= ROBUST_ARM_Q_MAX_RAD)
    assert m["joint_limit_margin_rad"] == pytest.approx(
        np.min(np.minimum(q - ROBUST_ARM_Q_MIN_RAD, ROBUST_ARM_Q_MAX_RAD - q))
    )


def test_logged_mission1_keys_match_their_definitions(manipulation):
    _, outcome = manipulation
    log = outcome.log
    n = len(log["t"])
    np.testing.assert_allclose(log["p_nodule"], np.tile(NODULE_P_W, (n, 1)))
    k = n // 2
    assert log["misalignment_rad"][k] == pytest.approx(
        misalignment_rad(log["X_WV"][k], NODULE_P_W), abs=1e-15
    )
    z = log["X_WV"][k][:3, 2]
    assert log["horizontal_attitude_rad"][k] == pytest.approx(math.acos(min(1.0, z[2])), abs=1e-7)
    p_B = log["X_WB"][k][:3, 3]
    assert log["workspace_distance_m"][k] == pytest.approx(np.hypot(*(NODULE_P_W[:2] - p_B[:2])), abs=1e-12)
    for task in ("vehicle_frozen", "tool_position", "tool_axis_down", "alignment", "landing", "workspace"):
        assert f"A/{task}" in log and log[f"A/{task}"].shape[0] == n


# ------------------------------------------------------------------------------ whole missions (slow)
@pytest.fixture(scope="module")
def ex1():
    return simulate(_quiet(load_scenario(SCENARIOS / "ex1.yaml")))


@pytest.mark.slow
def test_ex1_must_hold(ex1):
    m, log = ex1.metrics, ex1.log
    s = ex1.sim.scenario
    assert list(m["switch_times_s"]) == ACTIONS[1:]
    assert m["min_true_altitude_m"] >= s.uvms.min_altitude.h_min_m - s.uvms.min_altitude.buffer_m
    assert m["max_horizontal_attitude_rad"] <= s.uvms.horizontal_attitude.max_rad
    assert abs(m["landing"]["landed_misalignment_deg"]) <= 2.0
    # issue 18's "done when": on the seabed, not in it; held by friction with the current on
    assert m["min_hull_clearance_m"] >= -0.005
    assert m["landing"]["hull_clearance_at_landing_end_m"] <= 0.02
    assert m["manipulation"]["current_on_fraction"] >= 0.9
    assert m["landed"]["vehicle_position_change_m"] <= 1e-3
    assert m["landed"]["vehicle_rotation_change_deg"] <= 0.1
    assert m["landed"]["max_misalignment_deg"] <= 2.0
    assert m["vehicle_final_error_m"] <= s.uvms.navigation_tolerance.position_m
    assert m["tool_final_distance_m"] <= 0.01 and m["tool_final_axis_angle_deg"] <= 5.0
    assert m["joint_limits_respected"]
    assert np.any(np.abs(log["drift_m_s"][:, 1] - 0.1) < 0.01), "the observer sees the current"


@pytest.mark.slow
@pytest.mark.parametrize("gain", ["0001", "01", "10"])
def test_q4_gate_and_floor_lands_aligned_from_every_heading(gain):
    from report.ex1_runs import Q4_HEADINGS, q4_name, scenario_for

    for heading, _ in Q4_HEADINGS:
        m = simulate(scenario_for(q4_name("gate_floor", gain, heading), SCENARIOS)).metrics
        assert m["landing"]["landed_aligned"], (gain, heading)


def test_q4_lab_small_gain_lands_misaligned():
    from report.ex1_runs import scenario_for

    s = scenario_for("ex1_q4_lab_0001_h0", SCENARIOS)
    s.duration_s = 12.0
    m = simulate(s).metrics
    assert abs(m["landing"]["landed_misalignment_deg"]) > 20.0
    assert m["min_hull_clearance_m"] >= -0.005


def test_landing_command_changes_per_step_within_the_transition_bound():
    # From the lab's waypoint, 33 deg off the nodule. When the workspace task asked the yaw for the
    # base-nodule distance, the yaw rate grew as 1 / lever as the vehicle turned to face the
    # nodule, hit its limit (velocity scale 0.35) and turned to translation within three steps:
    # 0.43 x the yaw-rate limit in one step at 2.17 s.
    s = _quiet(load_scenario(SCENARIOS / "ex1.yaml"))
    s.uvms.eta0 = list(s.uvms.navigation_goal)
    s.duration_s = 3.0
    out = simulate(s)
    log = out.log
    assert list(out.metrics["switch_times_s"]) == ["landing"]
    landing = log["phase"] == list(log["phase_names"]).index("landing")
    assert np.mean(log["A/workspace"][landing, 0] > 0.99) > 0.5  # the workspace task acts
    steps = command_steps(
        log, np.hstack([log["qdot"], log["nu"]]), out.sim.extra["ydot_max"], s.dt_s, s.transition_time_s
    )
    # A bell transition over T = 1 s at dt = 5 ms allows pi / (2 T) dt 2 = 0.0157 x the limit per step.
    assert steps["bell_bound_ratio"] == pytest.approx(math.pi / 2.0 * 0.005 * 2.0)
    assert steps["max_command_step_ratio"] <= steps["bell_bound_ratio"]
    assert np.min(log["velocity_scale"]) == 1.0


@pytest.mark.slow
def test_q6_pair():
    without = simulate(_quiet(load_scenario(SCENARIOS / "ex1_q6_no_workspace.yaml"))).metrics
    with_ws = simulate(_quiet(load_scenario(SCENARIOS / "ex1_q6_workspace.yaml"))).metrics
    assert without["manipulation"]["nodule_reachable"] is False and not without["tool_reached_nodule"]
    assert with_ws["manipulation"]["nodule_reachable"] is True and with_ws["tool_reached_nodule"]


def test_the_drift_observer_sees_the_current_and_the_hold_rejects_it():
    def run(compensated: bool):
        # misaligned: the gated descent waits, hovering; 1.3 m away the workspace task (d = 1.3 m - the
        # base's 0.87 m lever, below its 0.5 m activation) does not pull the vehicle off the waypoint
        s = near_seabed(0.2, 0.3, 1.3, 0.1, h0_m=1.0)
        s.dt_s = 0.005
        s.duration_s = 4.0
        s.uvms.current_m_s = [0.0, 0.1, 0.0]
        s.uvms.drift_observer.enabled = compensated
        log = simulate(s).log
        return log, np.linalg.norm(log["X_WV"][:, :2, 3] - np.array(s.uvms.navigation_goal[:2]), axis=1)

    log, offset = run(True)
    np.testing.assert_allclose(log["drift_m_s"][-1], [0.0, 0.1, 0.0], atol=2e-3)
    _, offset_lab = run(False)
    # a proportional hold alone (gain 0.5 1/s) heads for 0.1 / 0.5 = 0.2 m downstream
    assert offset_lab[-1] > 0.15
    assert np.max(offset) <= 0.05 and offset[-1] <= 0.02
