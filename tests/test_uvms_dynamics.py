"""Mission 1's dynamic UVMS: Fossen's hull forces, the thruster allocation, and the plant in water
(terminal speed, neutral buoyancy, added-mass stability, a landed hull held against the current)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from controllers.hydrodynamics import (
    added_mass_split,
    damping_wrench_B,
    relative_twist_B,
    restoring_wrench_B,
    terminal_speed_m_s,
)
from controllers.missions.uvms import build_mission
from controllers.thrust_allocation import actuated_rank, allocate, allocation_matrix
from diagrams.missions.uvms_motion import RESTING_SETTLE_S, make_uvms_dynamics, thruster_layout
from diagrams.plants.hull_contact import HullContact
from diagrams.plants.terrain import Terrain
from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, X_WV_from_eta, make_uvms, rpy_to_rotation
from diagrams.plants.uvms_dynamics import vectored_eight
from diagrams.scenario import Scenario, UvmsConfig


# ----- Fossen's math alone -------------------------------------------------------------------------
def test_damping_opposes_the_relative_velocity_not_the_absolute_one():
    R = rpy_to_rotation(0.0, 0.0, 0.5)
    current = np.array([0.0, 0.1, 0.0])
    nu = np.concatenate([np.zeros(3), R.T @ current])  # drifting with the water
    nu_r = relative_twist_B(R, nu, current)
    assert np.allclose(nu_r, 0.0, atol=1e-15)
    w = damping_wrench_B(nu_r, np.ones(6), np.ones(6))
    assert np.allclose(w, 0.0, atol=1e-15)
    # held still in the current: the water pushes along the current
    w = damping_wrench_B(relative_twist_B(R, np.zeros(6), current), np.ones(6), np.ones(6))
    assert (R @ w[3:]) @ current > 0.0


@pytest.mark.parametrize("axis", [0, 1])
def test_restoring_moment_rights_a_tilted_hull(axis):
    W = B = 2000.0
    r_G, r_B = np.array([0.1, 0.0, -0.05]), np.array([0.1, 0.0, 0.05])
    for angle in (0.2, -0.3):
        rpy = [0.0, 0.0, 0.7]
        rpy[axis] = angle
        w = restoring_wrench_B(rpy_to_rotation(*rpy), W, B, r_G, r_B)
        # the moment turns the tilt back: opposite to the angle, B BG sin(angle) for a pure roll or pitch
        assert np.sign(w[axis]) == -np.sign(angle)
        assert abs(w[axis]) == pytest.approx(B * 0.1 * abs(np.sin(angle)), rel=1e-9)
        assert np.allclose(w[3:], 0.0, atol=1e-9)  # neutral: no net force


def test_terminal_speed_balances_the_drag():
    for F in (5.0, 113.0, -40.0):
        v = terminal_speed_m_s(F, 30.0, 516.6)
        assert 30.0 * v + 516.6 * v * abs(v) == pytest.approx(F, rel=1e-12)


def test_lagged_added_mass_is_stable_below_ratio_one():
    """The stated treatment's criterion: a 1-DOF hull under a constant force with the residual added
    mass lagged a step converges to the exact response when residual / (m + iso) < 1, and diverges
    above."""

    def response(m, residual, steps=400, h=0.005, F=100.0, d=50.0):
        v, a_prev, out = 0.0, 0.0, []
        for _ in range(steps):
            a = (F - d * v - residual * a_prev) / m
            v += h * a
            a_prev = a
            out.append(a)
        return np.array(out)

    split = added_mass_split(np.array([15.0, 40.0, 35.0, 70.0, 150.0, 200.0]))
    m = 180.0 + split.isotropic_kg
    assert split.lag_ratio(180.0) < 1.0
    a = response(m, float(split.residual_kg.max()))
    exact = response(m + float(split.residual_kg.max()), 0.0)
    assert np.max(np.abs(a[50:] - exact[50:])) < 1e-3
    # the whole added mass lagged (nothing in the plant's inertia): ratio 200 / 180 > 1
    assert np.max(np.abs(response(180.0, 200.0)[-10:])) > 1e3


# ----- thruster allocation ----------------------------------------------------------------------------
def _layout_B():
    t = vectored_eight()
    return allocation_matrix(t.positions_m, t.directions, t.moment_ratios_m), t.max_thrust_n


def test_vectored_layout_actuates_six_dof_and_the_horizontal_four_do_not():
    B, _ = _layout_B()
    assert actuated_rank(B) == 6
    assert actuated_rank(B[:, :4]) == 3  # surge, sway, yaw
    assert actuated_rank(B[:, 4:]) < 6 and np.allclose(B[3:5, 4:], 0.0)  # no surge or sway


def test_allocation_reproduces_a_feasible_wrench():
    B, u_max = _layout_B()
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = rng.uniform(-1, 1, 6) * np.array([10, 10, 10, 30, 30, 30])
        u, saturated = allocate(B, w, u_max)
        assert not saturated
        assert np.max(np.abs(B @ u - w)) <= 1e-9
        assert np.all(np.abs(u) <= u_max)


def test_allocation_reports_saturation_for_an_infeasible_wrench():
    B, u_max = _layout_B()
    w = np.array([0.0, 0.0, 0.0, 500.0, 0.0, 0.0])  # more surge than four T200 give (113 N)
    u, saturated = allocate(B, w, u_max)
    assert saturated
    assert np.all(np.abs(u) <= u_max + 1e-12)
    assert (B @ u)[3] == pytest.approx(4 * 40.0 / np.sqrt(2.0), rel=1e-9)  # all four at their limit
    # a feasible wrench needing one thruster near its limit is not reported
    u, saturated = allocate(B, np.array([0, 0, 0, 0, 0, 150.0]), u_max)  # 37.5 N each
    assert not saturated and np.max(np.abs(u)) <= 40.0


# ----- the plant in water -----------------------------------------------------------------------------
def _dynamic(eta, current=(0.0, 0.0, 0.0), duration_s=5.0, ydot=None, terrain=None, **plant_changes):
    """Simulate the dynamic UVMS from rest at ``eta`` under a constant TPIK command ``ydot``; return
    times, plant positions, measured twists, thrusts and contact forces every 5 ms."""
    u = UvmsConfig(current_m_s=list(current))
    u.plant.mode = "dynamic"
    for key, value in plant_changes.items():
        if key in ("net_weight_in_water_n", "mass_kg", "added_mass"):
            setattr(u.plant.hull, key, value)
        elif key == "friction_coefficient":
            u.contact.friction_coefficient = value
        else:
            setattr(u.plant, key, value)
    scenario = Scenario(mission="uvms", uvms=u)
    kinematic = make_uvms(None, terrain)
    contact = HullContact(kinematic.terrain, HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V)
    q0 = kinematic.positions(eta, u.q0_rad)
    diagram = make_uvms_dynamics(scenario, kinematic, contact, q0)
    simulator = Simulator(diagram)
    ctx = simulator.get_mutable_context()
    diagram.GetInputPort("ydot").FixValue(ctx, np.zeros(13) if ydot is None else np.asarray(ydot, float))
    out = {k: [] for k in ("t", "q", "twist_V", "thrust", "contact_force_n", "landed", "saturated")}
    simulator.Initialize()
    for t in np.arange(0.0, duration_s + 1e-9, 0.005):
        simulator.AdvanceTo(t)
        out["t"].append(t)
        for port in ("q", "twist_V", "thrust", "contact_force_n", "landed", "saturated"):
            out[port].append(diagram.GetOutputPort(port).Eval(ctx).copy())
    return {k: np.array(v) for k, v in out.items()}, diagram


ETA_MIDWATER = [10.5, 37.5, -38.0, 0.0, 0.0, 0.5]


def test_neutral_buoyancy_holds_depth_without_command():
    """Weight and buoyancy balance: with no command and no current the hull holds its depth within
    1 cm over 5 s, and the thrusters are not what holds it (their vertical force stays small)."""
    out, diagram = _dynamic(ETA_MIDWATER, net_weight_in_water_n=0.0, duration_s=5.0)
    z = out["q"][:, 6]
    assert np.max(np.abs(z - z[0])) <= 0.01
    B = diagram.allocation_matrix
    heave = np.array([(B @ u)[5] for u in out["thrust"]])
    assert np.max(np.abs(heave)) < 5.0


def test_constant_thrust_reaches_the_terminal_speed_of_the_damping():
    """A surge command beyond reach saturates the four horizontal thrusters (113 N of surge together):
    the hull settles at the speed the surge damping predicts, to 2 %."""
    ydot = np.zeros(13)
    ydot[10] = 2.0  # surge [m/s], far beyond what the thrusters give
    out, diagram = _dynamic(ETA_MIDWATER, net_weight_in_water_n=0.0, duration_s=5.0, ydot=ydot)
    B = diagram.allocation_matrix
    F = (B @ out["thrust"][-1])[3]
    assert F == pytest.approx(4 * 40.0 / np.sqrt(2.0), rel=1e-6)
    hull = UvmsConfig().plant.hull
    v_terminal = terminal_speed_m_s(F, hull.linear_damping[3], hull.quadratic_damping[3])
    assert out["twist_V"][-1][3] == pytest.approx(v_terminal, rel=0.02)
    assert np.all(out["saturated"][-100:, 0] > 0.5)


def test_added_mass_treatment_is_stable_at_the_plant_step():
    """From rest, a heave command beyond reach: the hull's heave acceleration settles without the
    step-to-step alternation of a lagged added mass too large for the plant's inertia (with all of
    Z_w lagged, residual / inertia = 0.97: the acceleration alternates by 70 % of itself)."""
    ydot = np.zeros(13)
    ydot[12] = 2.0
    out, _ = _dynamic(ETA_MIDWATER, net_weight_in_water_n=0.0, duration_s=0.6, ydot=ydot)
    a = np.diff(out["twist_V"][:, 5]) / 0.005  # heave acceleration [m/s^2]
    window = a[10:100]
    alternation = np.abs(window[1:-1] - 0.5 * (window[:-2] + window[2:]))
    assert np.all(np.isfinite(a))
    assert np.min(window) > 0.1  # it accelerates
    assert np.max(alternation) < 0.05 * np.max(np.abs(window))


ETA_ON_SEABED_XY = (10.8, 37.5)
SETTLE_S = RESTING_SETTLE_S


def _resting_eta(terrain: Terrain, clearance_m=-0.001):
    """A level hull on a flat seabed, its bottom ``clearance_m`` above it (below 0: its pads loaded),
    heading the nodule's way."""
    x, y = ETA_ON_SEABED_XY
    return [x, y, terrain.height_m(x, y) + 0.42 + clearance_m, 0.0, 0.0, -0.07]


@pytest.mark.parametrize("friction", [0.5])
def test_contact_holds_a_landed_hull_against_the_current(friction):
    """A hull set down on a flat seabed with the 0.1 m/s current on and no command: it comes to rest on
    its skids (heave, roll and pitch thrust ramped off), the contact carries its net weight in water
    (within 20 %), and friction, not the thrusters, holds it: it moves under 1 cm and 0.5 deg over the
    3 s after it rests while the thrusters push less than 2 N along the seabed (the current's drag on
    the hull is about 14 N)."""
    terrain = Terrain.flat(-39.7)
    out, diagram = _dynamic(
        _resting_eta(terrain),
        current=(0.0, 0.1, 0.0),
        duration_s=5.0,
        terrain=terrain,
        friction_coefficient=friction,
    )
    rest = np.flatnonzero(out["landed"][:, 0] >= 1.0)
    assert rest.size and out["t"][rest[0]] < 2.0
    k = int(np.searchsorted(out["t"], out["t"][rest[0]] + SETTLE_S))  # thrusters off, then settled
    W = UvmsConfig().plant.hull.net_weight_in_water_n
    F = out["contact_force_n"][k:, 0]
    assert np.all(np.abs(F - W) <= 0.2 * W), (F.min(), F.max(), W)
    p = out["q"][k:, 4:7]
    assert np.max(np.linalg.norm(p - p[0], axis=1)) <= 0.01
    quat = out["q"][k:, :4]
    angle = 2 * np.arccos(np.clip(np.abs(quat @ quat[0]), -1, 1))
    assert np.rad2deg(np.max(angle)) <= 0.5
    thrust_W = np.array([diagram.allocation_matrix @ u for u in out["thrust"][k:]])
    assert np.max(np.linalg.norm(thrust_W[:, 3:5], axis=1)) < 2.0
    # no hull point more than 1 cm inside the seabed
    assert np.min(out["q"][k:, 6]) - 0.42 >= terrain.height_m(*ETA_ON_SEABED_XY) - 0.01


def test_bad_dynamic_parameters_are_refused_by_the_scenario():
    from diagrams.scenario import ScenarioError, check_sanity

    s = Scenario(mission="uvms", name="t")
    s.uvms.plant = dataclasses.replace(s.uvms.plant, time_step_s=0.002)  # 5 ms / 2 ms
    with pytest.raises(ScenarioError, match="uvms.plant.time_step_s"):
        check_sanity(s)
    layout = thruster_layout(Scenario(mission="uvms").uvms.plant)
    assert layout.positions_m.shape == (8, 3)


# ----- landing parallel to the seabed ---------------------------------------------------------------
def test_seabed_attitude_turns_the_hull_towards_the_plane_the_beams_see():
    from controllers.snapshot import FrameState, Snapshot
    from controllers.tasks.hull_clearance import HullClearanceEstimate
    from controllers.tasks.seabed_attitude import SeabedAttitudeTask, seabed_normal_W

    origins = np.array(
        [[0.7, 0.6, -0.42], [0.7, -0.6, -0.42], [-1.3, 0.6, -0.42], [-1.3, -0.6, -0.42], [0, 0, -0.42]]
    )
    b, c = -0.14, 0.05  # the seabed's slopes dz/dx, dz/dy
    est = HullClearanceEstimate("vehicle", "r", None, origins, HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V)
    task = SeabedAttitudeTask("landing_attitude", "vehicle", est, 0.5, 0.15)
    n = seabed_normal_W((b, c))
    R = rpy_to_rotation(0.02, -0.03, 0.4)
    for _ in range(400):  # follow the task's reference (omega_xy, yaw free), 0.05 s steps
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = R, [10.0, 37.0, -38.0]
        hits_z = X[2, 3] + (R @ origins.T)[2]
        P = X[:3, 3][:, None] + R @ origins.T
        plane = -39.0 + b * P[0] + c * P[1]
        ranges = (P[2] - plane) / R[2, 2]  # along -z_V, nearly vertical
        del hits_z
        s = Snapshot(0.0, 1, np.zeros(0), {"vehicle": FrameState(X, np.eye(6))}, {"r": ranges})
        v = task.evaluate(s)
        assert np.allclose(v.J, np.eye(6)[:2])
        omega = np.array([v.xdot[0], v.xdot[1], 0.0])
        th = 0.05 * np.linalg.norm(omega)
        if th > 0:
            k = omega / np.linalg.norm(omega)
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            R = (np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K) @ R
    assert np.degrees(np.arccos(np.clip(R[:, 2] @ n, -1, 1))) < 0.3


# ----- the landing ends once the hull has settled ---------------------------------------------------
def test_the_landing_switch_waits_for_the_settled_hull():
    """With ``landing_settle`` (dynamic mode) the supervisor leaves the landing only when the settle
    watch says so, whatever the skids' switch, the drift and the alignment say."""
    import math

    from tests.test_mission1 import NODULE_P_W, X_GOAL, aligned_pose, params, vehicle_snapshot

    for settle in (True, False):
        _, plan = build_mission(params(landing_settle=settle), X_GOAL, NODULE_P_W)
        landing = next(sw for sw in plan.switches if sw.source == "landing")
        for settled in (0.0, 1.0):
            s = vehicle_snapshot(aligned_pose(math.radians(0.5)), altitude_m=0.0, touching=True)
            s.values["hull_settled"] = np.array([settled])
            assert landing.condition(s, {}) is (settled > 0.5 or not settle), (settle, settled)


def test_settle_watch_needs_load_stillness_and_the_dwell():
    from diagrams.missions.uvms_motion import SkidLoadWatch

    watch = SkidLoadWatch(0.005, min_load_n=80.0, max_speed_m_s=0.002, max_rate_rad_s=0.0017, dwell_s=1.0)
    ctx = watch.CreateDefaultContext()
    still, moving, turning = np.zeros(6), np.r_[0, 0, 0, 0, 0.003, 0], np.r_[0.002, 0, 0, 0, 0, 0]
    sim = Simulator(watch, ctx)
    force, twist = watch.GetInputPort("contact_force_n"), watch.GetInputPort("twist_V")
    settled = watch.GetOutputPort("hull_settled")
    t = 0.0
    for F, V, hold_s, expect in [
        (98.0, moving, 2.0, 0.0),  # loaded but sliding
        (98.0, turning, 2.0, 0.0),  # loaded but rocking
        (50.0, still, 2.0, 0.0),  # still, but the skids carry too little (the thrusters hold it)
        (98.0, still, 0.9, 0.0),  # still and loaded, not yet for the dwell
        (98.0, still, 0.2, 1.0),
        (98.0, turning, 0.05, 0.0),  # a rock resets it at once
        (98.0, still, 0.5, 0.0),  # and the dwell starts again
    ]:
        force.FixValue(ctx, [F])
        twist.FixValue(ctx, V)
        t += hold_s
        sim.AdvanceTo(t)
        assert settled.Eval(ctx)[0] == expect, (F, V, hold_s)
    assert watch.GetOutputPort("hull_touching").Eval(ctx)[0] == 1.0


ETA_OVER_LANDING_SPOT = [10.7819, 37.4793, -39.2255, -0.0441, 0.1099, -0.073]
"""ex1_dynamic's hull 5.7 cm above its landing spot, parallel to the seabed, aligned (its run at 48 s)."""


MANIPULATING_S = 2.0
"""How long the final approach runs on into the manipulation [s] (the arm moving, the hull held)."""


@pytest.fixture(scope="module")
def final_approach():
    """ex1_dynamic from 5.7 cm above its landing spot (at rest, the 0.1 m/s current on) until
    ``MANIPULATING_S`` into the manipulation: the log."""
    from diagrams.run import build
    from diagrams.scenario import load_scenario
    from tests.test_mission1 import ACTIONS, SCENARIOS

    s = load_scenario(SCENARIOS / "ex1_dynamic.yaml")
    s.recording.meshcat_recording = False
    s.uvms.eta0 = list(ETA_OVER_LANDING_SPOT)
    s.uvms.navigation_goal = list(ETA_OVER_LANDING_SPOT)
    s.uvms.min_altitude.h_min_m, s.uvms.min_altitude.buffer_m = 0.02, 0.02
    sim = build(s)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    supervisor = sim.diagram.GetSubsystemByName("supervisor")
    sup = supervisor.GetMyContextFromRoot(context)
    simulator.Initialize()
    t, t_stop = 0.0, 20.0
    while t < t_stop:
        t += 0.25
        simulator.AdvanceTo(t)
        action = supervisor.GetOutputPort("mission_state").Eval(sup).action.current
        if action == "fixed_base_manipulation" and t_stop == 20.0:
            t_stop = t + MANIPULATING_S
    log = sim.assemble_log(sim, sim.loggers.logs(context))
    assert log["phase"][-1] == ACTIONS.index("fixed_base_manipulation"), "the landing never ended"
    return s, log


def test_the_landed_hull_stays_put_from_its_first_skid_load_into_the_manipulation(final_approach):
    """From the skids' first load on (the touchdown), through the settle and 2 s of the arm reaching
    for the nodule with the current on, the hull moves at most 1 cm and 0.5 deg (the done-when bound;
    measured 4.6 mm, its pads compressing after a 4 cm/s touchdown, and 0.08 deg); from the landing's
    end at most 0.5 mm and 0.05 deg (measured 0.06 mm, 0.003 deg); no hull point more than 1 cm inside
    the seabed."""
    from diagrams.missions.uvms_motion import _pose_change

    _, log = final_approach
    k_first = int(np.flatnonzero(log["contact_force_n"] > 0.0)[0])
    k_end = int(np.flatnonzero(log["phase"] == 2)[0])
    dp, dr = _pose_change(log["X_WV"][k_first:])
    assert dp <= 0.01 and np.rad2deg(dr) <= 0.5, (dp, np.rad2deg(dr))
    dp, dr = _pose_change(log["X_WV"][k_end:])
    assert dp <= 0.0005 and np.rad2deg(dr) <= 0.05, (dp, np.rad2deg(dr))
    assert log["t"][-1] - log["t"][k_end] >= MANIPULATING_S - 0.3
    assert np.min(log["hull_clearance_m"][k_first:]) >= -0.01


def test_manipulation_starts_only_once_the_hull_has_settled(final_approach):
    """The first row of fixed_base_manipulation comes after the skids' first load and a dwell in which
    the measured hull was still and loaded (from the plant's state, not a timer)."""
    s, log = final_approach
    st = s.uvms.plant.settle
    t, phase = log["t"], log["phase"]
    k_end = int(np.flatnonzero(phase == 2)[0])
    k_first = int(np.flatnonzero(log["contact_force_n"] > 0.0)[0])
    assert t[k_end] - t[k_first] >= st.dwell_s
    dwell = (t >= t[k_end] - st.dwell_s) & (t < t[k_end] - 0.01)
    V = log["nu_measured"][dwell]
    assert np.max(np.linalg.norm(V[:, 3:], axis=1)) <= st.max_speed_m_s
    assert np.max(np.linalg.norm(V[:, :3], axis=1)) <= st.max_rate_rad_s
    W = s.uvms.plant.hull.net_weight_in_water_n
    assert np.min(log["contact_force_n"][dwell]) >= st.min_load_fraction * W
    # the hull was not still at the skids' first load: the wait is real
    after = log["nu_measured"][(t >= t[k_first]) & (t < t[k_end] - st.dwell_s)]
    moving = (np.linalg.norm(after[:, 3:], axis=1) > st.max_speed_m_s) | (
        np.linalg.norm(after[:, :3], axis=1) > st.max_rate_rad_s
    )
    assert moving.any()


# ----- the landed pose hold ---------------------------------------------------------------------------
SLOPE = 0.01
"""A seabed rising 1 cm per metre along y (0.57 deg): a level hull touches it with one row of pads."""


def _level_over_slope(terrain: Terrain, gap_m: float = 0.002):
    """A level hull whose lowest bottom point is ``gap_m`` above the sloping seabed."""
    eta = [10.8, 37.5, -39.0, 0.0, 0.0, -0.07]
    X = X_WV_from_eta(eta)
    h, _ = HullContact(terrain, HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V).clearance(
        X.rotation().matrix(), X.translation()
    )
    eta[2] += gap_m - h
    return eta


HOLD_KP_1_S2, HOLD_KD_1_S, HEAVE_KD_1_S = 1000.0, 44.0, 10.0
"""ex1_dynamic's landed hold (about 31 rad/s, damping ratio 0.7) and heave damping."""


def _pose_hold_run(hold: bool, duration_s: float = 3.0):
    from diagrams.scenario import LowLevelConfig

    terrain = Terrain.plane(-39.7, 0.0, SLOPE, reference_xy_m=(10.8, 37.5))
    c = LowLevelConfig(landed_hold_attitude=hold, landed_zero_twist=True)
    if hold:
        c.landed_hold_kp_1_s2, c.landed_hold_kd_1_s = HOLD_KP_1_S2, HOLD_KD_1_S
        c.landed_heave_kd_1_s = HEAVE_KD_1_S
    out, _ = _dynamic(
        _level_over_slope(terrain),
        current=(0.0, 0.1, 0.0),
        duration_s=duration_s,
        terrain=terrain,
        controller=c,
        net_weight_in_water_n=40.0,  # a light hull: one row of pads carries it without saturating a thruster
    )
    k = int(np.flatnonzero(out["contact_force_n"][:, 0] > 0.0)[0])
    quat = out["q"][k:, :4]
    angle_deg = np.rad2deg(2 * np.arccos(np.clip(np.abs(quat @ quat[0]), -1, 1)))
    p = out["q"][k:, 4:7]
    horizontal = float(np.max(np.linalg.norm(p[:, :2] - p[0, :2], axis=1)))
    return out, k, float(np.max(angle_deg)), (horizontal, float(np.max(np.abs(p[:, 2] - p[0, 2]))))


def test_landed_pose_hold_keeps_the_hull_from_pivoting_onto_the_seabed():
    """A level hull set down on a 0.57 deg slope touches it with one row of pads. Held (the pose at the
    first load, roll and pitch included), it stays within 0.05 deg and 2.5 mm (horizontally; it sinks
    under 5 mm into its pads) of that pose over 3 s with the current on, its net weight on the seabed
    (within 20 %) and every thruster within its limit;
    free, the same hull pivots onto the slope (more than 0.3 deg): the hold, not the seabed, keeps it."""
    out, k, angle_deg, dp = _pose_hold_run(hold=True)
    assert angle_deg <= 0.05 and dp[0] <= 0.0025 and dp[1] <= 0.005, (angle_deg, dp)
    F = out["contact_force_n"][k + 300 :, 0]  # after the thrusters' 1 s ramp and a settle
    assert np.all(np.abs(F - 40.0) <= 0.2 * 40.0), (F.min(), F.max())
    assert np.max(np.abs(out["thrust"])) <= 40.0 + 1e-9
    _, _, free_deg, _ = _pose_hold_run(hold=False)
    assert free_deg > 0.3, free_deg


# ----- the dynamic summary's numbers on a synthetic log --------------------------------------------------
def _synthetic_log():
    """A landing in numbers: the hull descends (phase 1) and moves 50 mm before its first skid load at
    row 100, then sinks 3 mm and pitches 0.2 deg until the landing ends (row 200, phase 2), then moves
    0.4 mm more. Contact force 98.1 N from the landing's end on, 10 % above in one row."""
    from controllers.missions.uvms import ACTIONS

    n = 300
    t = 0.005 * np.arange(n)
    phase = np.r_[np.zeros(20, int), np.ones(180, int), np.full(100, 2)]
    X = np.tile(np.eye(4), (n, 1, 1))
    X[:100, 2, 3] = np.linspace(0.05, 0.0, 100)  # the descent: before the first load
    sink = np.r_[np.zeros(100), np.linspace(0.0, -0.003, 100), np.full(100, -0.003)]
    X[:, 2, 3] += sink
    X[200:, 0, 3] = np.linspace(0.0, 0.0004, 100)
    pitch = np.r_[np.zeros(100), np.linspace(0.0, np.radians(0.2), 100), np.full(100, np.radians(0.2))]
    for k, a in enumerate(pitch):
        X[k, :3, :3] = rpy_to_rotation(0.0, a, 0.0)
    F = np.r_[np.zeros(100), np.linspace(1.0, 98.1, 100), np.full(100, 98.1)]
    F[250] = 1.1 * 98.1
    nu_measured = np.zeros((n, 6))
    nu_measured[100:200, 5] = -0.003 / 0.5  # the sink's speed
    log = {
        "t": t,
        "phase": phase,
        "phase_names": np.array(ACTIONS),
        "X_WV": X,
        "contact_force_n": F,
        "landed": np.r_[np.zeros(100), np.ones(200)],
        "hull_clearance_m": np.r_[np.full(100, 0.01), np.full(200, -0.004)],
        "thrust_n": np.full((n, 8), 20.0),
        "thrust_saturated": np.zeros(n),
        "torque_saturated": np.zeros(n),
        "arm_torque_n_m": np.ones((n, 7)),
        "nu_measured": nu_measured,
        "nu": np.zeros((n, 6)),
    }
    return log


def test_dynamic_summary_measures_from_the_first_skid_load_and_from_the_landing_end():
    from types import SimpleNamespace

    from diagrams.missions.uvms_motion import dynamics_metrics

    s = Scenario(mission="uvms")
    s.uvms.plant.mode = "dynamic"
    dyn = SimpleNamespace(effort_limit_n_m=np.full(7, 10.0))
    sim = SimpleNamespace(scenario=s, extra={"dynamic_uvms": dyn})
    log = _synthetic_log()
    m = dynamics_metrics(sim, log, k_touch=90)["landed"]
    assert m["first_contact_force_t_s"] == pytest.approx(0.5)
    assert m["landing_end_t_s"] == pytest.approx(1.0)
    assert m["settle_time_s"] == pytest.approx(0.5)
    first, end = m["from_first_contact_force"], m["from_landing_end"]
    assert first["vehicle_position_change_m"] == pytest.approx(np.hypot(0.003, 0.0004), rel=1e-9)
    assert first["vehicle_rotation_change_deg"] == pytest.approx(0.2, rel=1e-9)
    assert end["vehicle_position_change_m"] == pytest.approx(0.0004, rel=1e-9)
    assert end["vehicle_rotation_change_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["within_bound"] is True  # 3 mm and 0.2 deg from the first load: inside 1 cm and 0.5 deg
    assert m["contact_force_max_error_fraction"] == pytest.approx(0.1, rel=1e-9)  # from the landing end
    assert m["contact_force_min_n"] == pytest.approx(98.1)
    assert m["max_depth_in_terrain_m"] == pytest.approx(0.004)
    assert m["max_speed_after_touchdown_m_s"] == pytest.approx(0.006)
    # the bound fails with a larger pivot after the first load
    for k in range(100, 300):
        a = np.radians(0.6) * min(1.0, (k - 100) / 100)
        log["X_WV"][k, :3, :3] = rpy_to_rotation(0.0, a, 0.0)
    m = dynamics_metrics(sim, log, k_touch=90)["landed"]
    assert m["from_first_contact_force"]["vehicle_rotation_change_deg"] == pytest.approx(0.6, rel=1e-9)
    assert m["within_bound"] is False


# ----- the new fields refused ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("section", "name", "value", "field"),
    [
        ("controller", "landed_press_n", -1.0, "uvms.plant.controller.landed_press_n"),
        ("controller", "landed_hold_kp_1_s2", -1.0, "uvms.plant.controller.landed_hold_kp_1_s2"),
        ("controller", "landed_hold_kd_1_s", -1.0, "uvms.plant.controller.landed_hold_kd_1_s"),
        ("controller", "landed_hold_kp_1_s2", 1e5, "uvms.plant.controller.landed_hold_kp_1_s2"),
        ("controller", "landed_heave_kd_1_s", -1.0, "uvms.plant.controller.landed_heave_kd_1_s"),
        ("settle", "max_speed_m_s", 0.0, "uvms.plant.settle.max_speed_m_s"),
        ("settle", "max_rate_rad_s", -0.1, "uvms.plant.settle.max_rate_rad_s"),
        ("settle", "dwell_s", 0.0, "uvms.plant.settle.dwell_s"),
        ("settle", "min_load_fraction", 1.5, "uvms.plant.settle.min_load_fraction"),
    ],
)
def test_bad_landing_fields_exit_2_naming_the_field(tmp_path, capsys, section, name, value, field):
    from diagrams.cli import EXIT_INVALID, main

    path = tmp_path / "bad.yaml"
    path.write_text(
        f"mission: uvms\nrecording:\n  meshcat_recording: false\n"
        f"uvms:\n  plant:\n    mode: dynamic\n    {section}:\n      {name}: {value}\n"
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_INVALID
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err


def test_a_landed_hull_is_held_still_whatever_the_tpik_asks():
    """With ``landed_zero_twist`` the vehicle rows of the controller's reference are the TPIK's times
    ``1 - landed`` (the arm's rows untouched): landed, zero; half-way down the ramp, half."""
    from diagrams.scenario import LowLevelConfig

    u = UvmsConfig()
    u.plant.mode = "dynamic"
    u.plant.controller = LowLevelConfig(landed_zero_twist=True)
    terrain = Terrain.flat(-39.7)
    kinematic = make_uvms(None, terrain)
    contact = HullContact(kinematic.terrain, HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V)
    diagram = make_uvms_dynamics(
        Scenario(mission="uvms", uvms=u), kinematic, contact, kinematic.positions(ETA_MIDWATER, u.q0_rad)
    )
    ctx = diagram.CreateDefaultContext()
    ydot = np.r_[0.1 * np.ones(7), 0.0, 0.0, 0.02, 0.05, 0.0, 0.0]  # joints, yaw and surge
    diagram.GetInputPort("ydot").FixValue(ctx, ydot)
    low = diagram.GetSubsystemByName("low_level")
    lctx = low.GetMyMutableContextFromRoot(ctx)
    dyn = diagram.dynamic_uvms
    for landed, factor in ((0.0, 1.0), (0.5, 0.5), (1.0, 0.0)):
        lctx.get_mutable_discrete_state(1).SetFromVector([landed])  # the landing ramp (group 1)
        v_ref = low.GetOutputPort("v_ref").Eval(lctx)
        assert np.allclose(v_ref[dyn.arm_velocity_indices], 0.1, atol=1e-12)
        veh = v_ref[dyn.vehicle_velocity_indices]
        assert np.linalg.norm(veh[3:]) == pytest.approx(factor * 0.05, abs=1e-12)
        assert np.linalg.norm(veh[:3]) == pytest.approx(factor * 0.02, abs=1e-12)


def test_hull_state_keeps_the_last_answer_and_follows_a_new_state():
    """hull_state is asked about five times a plant step of the same state: the kept answer is the
    same values, read-only (a caller writing into it would corrupt the others'), and a new state or
    another plant gets a new answer."""
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.plants.uvms_dynamics import add_dynamic_uvms
    from diagrams.systems.hydrodynamics import hull_state

    dyn_a = add_dynamic_uvms(DiagramBuilder(), 0.005, contact=None)
    dyn_b = add_dynamic_uvms(DiagramBuilder(), 0.005, contact=None)
    x = np.zeros(dyn_a.plant.num_multibody_states())
    x[dyn_a.vehicle_position_indices[:4]] = [np.cos(0.2), 0.0, 0.0, np.sin(0.2)]  # yawed 0.4 rad
    nq = dyn_a.plant.num_positions()
    x[nq + dyn_a.vehicle_velocity_indices] = [0.0, 0.0, 0.1, 0.3, 0.0, 0.0]  # [omega_W; v_W]
    R, p, nu = hull_state(x, dyn_a)
    again = hull_state(x.copy(), dyn_a)
    assert all(a is b for a, b in zip(again, (R, p, nu), strict=True))
    assert not (R.flags.writeable or p.flags.writeable or nu.flags.writeable)
    np.testing.assert_allclose(nu, [0.0, 0.0, 0.1, 0.3 * np.cos(0.4), -0.3 * np.sin(0.4), 0.0], atol=1e-15)
    moved = x.copy()
    moved[nq + dyn_a.vehicle_velocity_indices[3]] = 0.5
    np.testing.assert_allclose(hull_state(moved, dyn_a)[2][3], 0.5 * np.cos(0.4), atol=1e-15)
    assert hull_state(x, dyn_b)[2] is not nu
