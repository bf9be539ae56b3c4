"""Mission 1's tasks: Jacobians against finite differences of the task variable along the motion the
frame Jacobians describe, activations and references against the spec's formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.snapshot import FrameState, Snapshot
from controllers.tasks import (
    AlignmentTask,
    AttitudeTask,
    DescentGate,
    FrameAxisTask,
    FramePositionTask,
    HeadingTask,
    HorizontalAttitudeTask,
    LandingTask,
    VehicleFrozenTask,
    WorkspaceTask,
)
from controllers.tasks.min_altitude import StaleDepthHoldTask, altitude_trust
from controllers.tasks.vehicle_tasks import (
    horizontal_distance_m,
    misalignment_rad,
    roll_pitch_rad,
    tilt_rad,
    yaw_rad,
)
from tests.profiles import examples
from tests.reference import random_rotation, se3_exp, unit

N = 13
EPS = 1e-6


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rpy(roll, pitch, yaw):
    return rz(yaw) @ ry(pitch) @ rx(roll)


def pose(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


def moved(X, V, dt):
    """Pose after the world twist ``V = [omega; v]`` of the frame's origin held for ``dt``."""
    Xn = X.copy()
    Xn[:3, :3] = se3_exp(V[:3] * dt, np.zeros(3))[:3, :3] @ X[:3, :3]
    Xn[:3, 3] = X[:3, 3] + V[3:] * dt
    return Xn


def snap(frames: dict[str, tuple[np.ndarray, np.ndarray]], values=None) -> Snapshot:
    return Snapshot(0.0, N, np.zeros(7), {k: FrameState(X, J) for k, (X, J) in frames.items()}, values or {})


def fd_rate(variable, X, J, ydot):
    """Central difference of ``variable(X)`` along the frame motion ``V = J ydot``."""
    V = J @ ydot
    return (np.asarray(variable(moved(X, V, EPS))) - np.asarray(variable(moved(X, V, -EPS)))) / (2 * EPS)


def random_case(seed, max_tilt=0.6):
    rng = np.random.default_rng(seed)
    R = rpy(
        rng.uniform(-max_tilt, max_tilt), rng.uniform(-max_tilt, max_tilt), rng.uniform(-math.pi, math.pi)
    )
    X = pose(R, rng.uniform(-5, 5, 3))
    return rng, X, rng.standard_normal((6, N)), rng.standard_normal(N)


# ------------------------------------------------------------------------------ geometry functions
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.1, 3.1))
def test_yaw_roll_pitch_read_back_the_angles_of_rz_ry_rx(roll, pitch, yaw):
    R = rpy(roll, pitch, yaw)
    assert yaw_rad(R) == pytest.approx(yaw, abs=1e-9)
    assert roll_pitch_rad(R) == pytest.approx((roll, pitch), abs=1e-9)
    # tilt: the angle between z_V and world z, independently from the dot product
    assert tilt_rad(R) == pytest.approx(math.acos(np.clip(R[2, 2], -1, 1)), abs=1e-7)


def test_misalignment_is_the_signed_bearing_about_world_z():
    X = pose(rz(0.5), [1.0, 2.0, -3.0])
    # target straight ahead along a heading of 0.8 rad, and lower: the height does not matter
    p = np.array([1.0, 2.0, -5.0]) + 3.0 * np.array([math.cos(0.8), math.sin(0.8), 0.0])
    assert misalignment_rad(X, p) == pytest.approx(0.3, abs=1e-12)
    p2 = np.array([1.0, 2.0, -3.0]) + np.array([math.cos(0.1), math.sin(0.1), 0.0])
    assert misalignment_rad(X, p2) == pytest.approx(-0.4, abs=1e-12)
    # a pitched vehicle: its x axis' horizontal projection keeps the yaw
    Xp = pose(rpy(0.2, -0.3, 0.5), [1.0, 2.0, -3.0])
    assert misalignment_rad(Xp, p) == pytest.approx(0.3, abs=1e-12)
    assert horizontal_distance_m(np.zeros(3), np.array([3.0, 4.0, 10.0])) == pytest.approx(5.0)


# ------------------------------------------------------------------------------ Jacobians vs FD
@pytest.mark.parametrize("seed", range(8))
def test_horizontal_attitude_jacobian_matches_finite_differences(seed):
    _, X, J, ydot = random_case(seed)
    v = HorizontalAttitudeTask("ha", "vehicle", 0.3, 0.1).evaluate(snap({"vehicle": (X, J)}))
    np.testing.assert_allclose(v.J @ ydot, fd_rate(lambda X: tilt_rad(X[:3, :3]), X, J, ydot), atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_heading_jacobian_matches_finite_differences(seed):
    _, X, J, ydot = random_case(seed)
    v = HeadingTask("h", "vehicle", 0.0).evaluate(snap({"vehicle": (X, J)}))
    np.testing.assert_allclose(v.J @ ydot, fd_rate(lambda X: yaw_rad(X[:3, :3]), X, J, ydot), atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_attitude_jacobian_matches_finite_differences(seed):
    _, X, J, ydot = random_case(seed)
    v = AttitudeTask("att", "vehicle", 0.0, 0.0).evaluate(snap({"vehicle": (X, J)}))
    np.testing.assert_allclose(
        v.J @ ydot, fd_rate(lambda X: roll_pitch_rad(X[:3, :3]), X, J, ydot), atol=1e-6
    )


@pytest.mark.parametrize("seed", range(8))
def test_alignment_jacobian_matches_finite_differences_including_the_linear_velocity(seed):
    rng, X, J, ydot = random_case(seed)
    p_N = X[:3, 3] + np.concatenate([rng.uniform(-3, 3, 2), [-2.0]])
    v = AlignmentTask("align", "vehicle", p_N).evaluate(snap({"vehicle": (X, J)}))
    fd = fd_rate(lambda X: misalignment_rad(X, p_N), X, J, ydot)
    np.testing.assert_allclose(v.J @ ydot, fd, atol=1e-6)
    # a pure translation sideways changes the bearing: the linear part matters
    J_lin = np.zeros((6, N))
    J_lin[3:, 10:13] = np.eye(3)
    side = np.zeros(N)
    side[10:13] = np.cross([0, 0, 1.0], p_N - X[:3, 3])
    v2 = AlignmentTask("align", "vehicle", p_N).evaluate(snap({"vehicle": (X, J_lin)}))
    fd2 = fd_rate(lambda X: misalignment_rad(X, p_N), X, J_lin, side)
    assert abs(float(fd2)) > 0.1
    np.testing.assert_allclose(v2.J @ side, fd2, atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_workspace_jacobian_matches_finite_differences(seed):
    rng, X, J, ydot = random_case(seed)
    p_N = X[:3, 3] + np.concatenate([rng.uniform(-3, 3, 2), [-1.0]])
    v = WorkspaceTask("ws", "arm_base", p_N, 1.0, 0.2).evaluate(snap({"arm_base": (X, J)}))
    fd = fd_rate(lambda X: horizontal_distance_m(X[:3, 3], p_N), X, J, ydot)
    np.testing.assert_allclose(v.J @ ydot, fd, atol=1e-6)


@pytest.mark.parametrize("seed", range(6))
def test_alignment_and_workspace_references_cancel_the_rate_the_drift_alone_causes(seed):
    """With ``drift_value`` (a world drift ``c`` of the vehicle [m/s]) the reference is the one
    without drift minus the rate of the task variable that ``c`` alone causes (finite differences
    of the bearing and the distance with the frame carried by ``c``): command plus drift turn and
    move as asked."""
    rng, X, J, _ = random_case(seed)
    p_N = X[:3, 3] + np.concatenate([rng.uniform(-3, 3, 2), [-1.5]])
    c = np.concatenate([rng.uniform(-0.3, 0.3, 2), [0.05]])
    carried = np.zeros((6, N))
    carried[3:, :3] = np.eye(3)  # the drift moves the origin, without rotation
    drift_only = np.concatenate([c, np.zeros(N - 3)])
    for make, variable in (
        (lambda **k: AlignmentTask("align", "vehicle", p_N, 0.1, 0.3, 0.05, **k), misalignment_rad),
        (
            lambda **k: WorkspaceTask("ws", "vehicle", p_N, 1.0, 0.2, 0.5, 0.3, 0.05, **k),
            lambda X, p: horizontal_distance_m(X[:3, 3], p),
        ),
    ):
        plain = make().evaluate(snap({"vehicle": (X, J)}))
        with_drift = make(drift_value="drift_m_s").evaluate(snap({"vehicle": (X, J)}, {"drift_m_s": c}))
        rate = fd_rate(lambda X, v=variable: v(X, p_N), X, carried, drift_only)
        assert abs(float(rate)) > 1e-3  # the drift does change the variable here
        np.testing.assert_allclose(with_drift.xdot, plain.xdot - rate, atol=1e-7)
        np.testing.assert_array_equal(with_drift.J, plain.J)


@pytest.mark.parametrize("seed", range(8))
def test_workspace_with_a_lever_is_exact_for_its_own_variable_and_is_the_base_distance_when_aligned(seed):
    rng, X_V, J_V, ydot = random_case(seed)
    bearing, reach = rng.uniform(-math.pi, math.pi), rng.uniform(1.2, 3.0)
    p_N = X_V[:3, 3] + np.array([reach * math.cos(bearing), reach * math.sin(bearing), -1.0])
    lever = 0.87
    task = WorkspaceTask("ws", "vehicle", p_N, 1.0, 0.2, lever_m=lever)
    v = task.evaluate(snap({"vehicle": (X_V, J_V)}))
    # The exact derivative of the variable itself (rotation included in the motion), not of a simpler one.
    fd = fd_rate(lambda X: horizontal_distance_m(X[:3, 3], p_N) - lever, X_V, J_V, ydot)
    np.testing.assert_allclose(v.J @ ydot, fd, atol=1e-6)
    # A base at that lever on the line towards the target is at distance d from it.
    u = (p_N - X_V[:3, 3])[:2] / np.linalg.norm((p_N - X_V[:3, 3])[:2])
    p_B = X_V[:3, 3] + np.concatenate([lever * u, [-0.4]])
    d = task.distance_m(snap({"vehicle": (X_V, J_V)}))
    assert d == pytest.approx(horizontal_distance_m(p_B, p_N), abs=1e-12)


def test_altitude_trust_ramps_before_stale_and_after_the_return():
    def trust(h, age, resumed=math.inf, ramp_in=0.2, ramp_out=0.5):
        values = {"h": np.array([h]), "age": np.array([age]), "back": np.array([resumed])}
        return altitude_trust(snap({}, values), "h", "age", 0.3, ramp_in, "back", ramp_out)

    assert trust(1.0, 0.0) == trust(1.0, 0.1) == 1.0  # between two samples: trusted
    assert trust(1.0, 0.2) == pytest.approx(0.5, abs=1e-15)  # half way through the bell
    assert trust(1.0, 0.3) == pytest.approx(0.0, abs=1e-15)  # gone when it goes stale
    assert trust(1.0, 0.31) == 0.0 and trust(math.nan, 0.0) == 0.0  # stale: old, or NaN at once
    assert trust(1.0, 0.29, ramp_in=0.0) == 1.0 and trust(1.0, 0.31, ramp_in=0.0) == 0.0  # a step
    assert trust(1.0, math.nan, ramp_in=0.0) == 0.0  # an unknown age is stale
    assert trust(1.0, 0.0, resumed=0.0) == 0.0
    assert trust(1.0, 0.0, resumed=0.25) == pytest.approx(0.5, abs=1e-15)
    assert trust(1.0, 0.0, resumed=0.5) == 1.0
    assert trust(1.0, 0.2, ramp_in=0.0) == 1.0 and trust(1.0, 0.0, resumed=0.0, ramp_out=0.0) == 1.0
    hold = StaleDepthHoldTask("hold", "vehicle", "h", "age", 0.3, None, 0.2, "back", 0.5)
    X = pose(np.eye(3), np.zeros(3))
    for age, resumed in ((0.0, math.inf), (0.22, math.inf), (0.0, 0.1), (0.4, 0.0)):
        values = {"h": np.array([1.0]), "age": np.array([age]), "back": np.array([resumed])}
        s = snap({"vehicle": (X, np.eye(6, N))}, values)
        assert hold.evaluate(s).a[0] == pytest.approx(1.0 - trust(1.0, age, resumed), abs=1e-15)


@pytest.mark.parametrize("axes", [(0, 1, 2), (0, 1), (2,)])
def test_frame_position_jacobian_and_reference(axes):
    _, X, J, ydot = random_case(3)
    goal = X[:3, 3] + np.array([0.03, -0.02, 0.01])
    task = FramePositionTask("p", "tool", goal, gain_1_s=2.0, max_speed_m_s=10.0, axes=axes)
    v = task.evaluate(snap({"tool": (X, J)}))
    fd = fd_rate(lambda X: X[:3, 3][list(axes)], X, J, ydot)
    np.testing.assert_allclose(v.J @ ydot, fd, atol=1e-6)
    np.testing.assert_allclose(v.xdot, 2.0 * np.array([0.03, -0.02, 0.01])[list(axes)], atol=1e-12)
    slow = FramePositionTask("p", "tool", X[:3, 3] + [3.0, 4.0, 0.0], 1.0, 0.5, axes=(0, 1))
    np.testing.assert_allclose(slow.evaluate(snap({"tool": (X, J)})).xdot, [0.3, 0.4], atol=1e-12)
    just_over = FramePositionTask("p", "tool", X[:3, 3] + [0.6, 0.45, 0.0], 1.0, 0.5, axes=(0, 1))
    np.testing.assert_allclose(just_over.evaluate(snap({"tool": (X, J)})).xdot, [0.4, 0.3], atol=1e-12)
    # The drift [m/s, world] is subtracted on the controlled axes, whichever they are.
    c = np.array([0.01, -0.02, 0.03])
    drifting = FramePositionTask("p", "tool", goal, 2.0, 10.0, axes=axes, drift_value="c")
    expected = (2.0 * np.array([0.03, -0.02, 0.01]) - c)[list(axes)]
    np.testing.assert_allclose(drifting.evaluate(snap({"tool": (X, J)}, {"c": c})).xdot, expected, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_frame_axis_reference_turns_the_axis_at_the_gain_and_leaves_the_spin_free(seed):
    rng = np.random.default_rng(seed)
    R = random_rotation(rng)
    d = unit(rng)
    X = pose(R, np.zeros(3))
    J = np.zeros((6, N))
    J[:3, :3] = np.eye(3)  # ydot[:3] is the frame's world angular velocity
    task = FrameAxisTask("axis", "tool", 2, d, gain_1_s=0.7, max_rate_rad_s=100.0)
    v = task.evaluate(snap({"tool": (X, J)}))
    np.testing.assert_allclose(v.J[:, :3], R[:, [0, 1]].T, atol=1e-12)

    def angle(X):
        return math.atan2(np.linalg.norm(np.cross(X[:3, 2], d)), X[:3, 2] @ d)

    theta = angle(X)
    omega = np.zeros(N)
    omega[:3] = R[:, [0, 1]] @ v.xdot  # the smallest angular velocity achieving the reference
    assert fd_rate(angle, X, J, omega) == pytest.approx(-0.7 * theta, abs=1e-6)
    spin = np.zeros(N)
    spin[:3] = R[:, 2]
    np.testing.assert_allclose(v.J @ spin, 0.0, atol=1e-12)
    assert abs(fd_rate(angle, X, J, spin)) < 1e-6


# ------------------------------------------------------------------------------ activations, references
def test_horizontal_attitude_activation_and_reference_aim_beyond_the_safe_edge():
    task = HorizontalAttitudeTask(
        "ha", "vehicle", 0.2, 0.1, gain_1_s=1.0, max_rate_rad_s=1.0, beyond_rad=0.02
    )
    J = np.zeros((6, N))
    J[:3, 7:10] = np.eye(3)
    for tilt, a in [(0.05, 0.0), (0.1, 0.0), (0.15, 0.5), (0.2, 1.0), (0.3, 1.0)]:
        v = task.evaluate(snap({"vehicle": (pose(rx(tilt), np.zeros(3)), J)}))
        assert v.a[0] == pytest.approx(a, abs=1e-12)
        assert v.xdot[0] == pytest.approx(0.08 - tilt, abs=1e-12)
    # rolled by +tilt about x: tilt decreases with omega_x < 0, so J's x entry is +1
    v = task.evaluate(snap({"vehicle": (pose(rx(0.15), np.zeros(3)), J)}))
    np.testing.assert_allclose(v.J[0, 7:10], [1.0, 0.0, 0.0], atol=1e-12)
    upright = task.evaluate(snap({"vehicle": (np.eye(4), J)}))
    assert np.all(np.isfinite(upright.J)) and upright.a[0] == 0.0


def test_heading_and_attitude_references_wrap_and_saturate():
    J = np.zeros((6, N))
    X = pose(rpy(0.0, 0.0, 3.0), np.zeros(3))
    v = HeadingTask("h", "vehicle", -3.0, gain_1_s=1.0, max_rate_rad_s=1.0).evaluate(
        snap({"vehicle": (X, J)})
    )
    assert v.xdot[0] == pytest.approx(2 * math.pi - 6.0, abs=1e-12)  # the short way round
    v = HeadingTask("h", "vehicle", 0.0, gain_1_s=1.0, max_rate_rad_s=0.3).evaluate(snap({"vehicle": (X, J)}))
    assert v.xdot[0] == pytest.approx(-0.3)
    Xa = pose(rpy(0.1, -0.2, 0.7), np.zeros(3))
    va = AttitudeTask("att", "vehicle", 0.0, -0.06, gain_1_s=0.5, max_rate_rad_s=1.0).evaluate(
        snap({"vehicle": (Xa, J)})
    )
    np.testing.assert_allclose(va.xdot, [-0.05, 0.5 * 0.14], atol=1e-12)


def test_alignment_reference_is_proportional_and_the_floor_bounds_it_from_below():
    lab = AlignmentTask("a", "vehicle", np.zeros(3), gain_1_s=0.001, max_rate_rad_s=0.3)
    assert lab.rate_rad_s(0.5) == pytest.approx(-0.0005)
    assert lab.rate_rad_s(-0.5) == pytest.approx(0.0005)
    floored = AlignmentTask("a", "vehicle", np.zeros(3), 0.001, 0.3, min_rate_rad_s=0.05, floor_full_rad=0.02)
    assert floored.rate_rad_s(0.5) == pytest.approx(-0.05)
    assert floored.rate_rad_s(-0.02) == pytest.approx(0.05)
    assert floored.rate_rad_s(0.01) == pytest.approx(-0.025, abs=1e-12)  # half way up the bell
    assert floored.rate_rad_s(0.0) == 0.0
    fast = AlignmentTask("a", "vehicle", np.zeros(3), 1.0, 0.3, min_rate_rad_s=0.05)
    assert fast.rate_rad_s(0.2) == pytest.approx(-0.2)
    assert fast.rate_rad_s(2.0) == pytest.approx(-0.3)


def test_alignment_straight_above_the_target_asks_nothing():
    v = AlignmentTask("a", "vehicle", [1.0, 2.0, -5.0]).evaluate(
        snap({"vehicle": (pose(np.eye(3), [1.0, 2.0, 0.0]), np.ones((6, N)))})
    )
    assert np.all(v.J == 0.0) and v.xdot[0] == 0.0


def test_landing_reference_saturates_and_the_gate_stops_the_descent():
    J = np.zeros((6, N))
    J[5, 12] = 1.0
    X = np.eye(4)
    task = LandingTask("landing", "vehicle", "altitude_m", contact_m=0.02, gain_1_s=0.5, max_speed_m_s=0.3)
    s = snap({"vehicle": (X, J)}, {"altitude_m": np.array([0.42])})
    v = task.evaluate(s)
    np.testing.assert_allclose(v.J[0], J[5])
    assert v.xdot[0] == pytest.approx(-0.2)
    assert task.evaluate(snap({"vehicle": (X, J)}, {"altitude_m": np.array([3.0])})).xdot[0] == pytest.approx(
        -0.3
    )
    theta = {"value": 0.0}
    gate = DescentGate("aligned", lambda s: theta["value"], 0.01, 0.03)
    gated = LandingTask("landing", "vehicle", "altitude_m", 0.02, 0.5, 0.3, gates=[gate])
    for th, factor in [(0.0, 1.0), (0.01, 1.0), (0.02, 0.5), (0.03, 0.0), (0.5, 0.0)]:
        theta["value"] = th
        assert gated.evaluate(s).xdot[0] == pytest.approx(-0.2 * factor, abs=1e-12)
    with pytest.raises(ValueError, match="gate 'aligned'"):
        LandingTask("landing", "vehicle", "altitude_m", gates=[DescentGate("aligned", abs, 0.03, 0.01)])


def test_workspace_activation_and_reference():
    task = WorkspaceTask(
        "ws", "arm_base", [0.0, 0.0, -1.0], 0.8, 0.2, gain_1_s=1.0, max_speed_m_s=0.3, beyond_m=0.05
    )
    J = np.zeros((6, N))
    for d, a in [(0.5, 0.0), (0.6, 0.0), (0.7, 0.5), (0.8, 1.0), (3.0, 1.0)]:
        v = task.evaluate(snap({"arm_base": (pose(np.eye(3), [d, 0.0, 0.0]), J)}))
        assert v.a[0] == pytest.approx(a, abs=1e-12)
        assert v.xdot[0] == pytest.approx(max(0.55 - d, -0.3), abs=1e-12)
    with pytest.raises(ValueError, match="buffer_m"):
        WorkspaceTask("ws", "arm_base", np.zeros(3), 0.2, 0.3)


def test_vehicle_frozen_is_a_constraint_on_the_vehicle_columns():
    v = VehicleFrozenTask("vehicle_frozen", N, np.arange(7, 13)).evaluate(snap({}))
    np.testing.assert_array_equal(v.J, np.hstack([np.zeros((6, 7)), np.eye(6)]))
    np.testing.assert_array_equal(v.xdot, np.zeros(6))
    assert VehicleFrozenTask("f", N, np.arange(7, 13)).kind.binary


@settings(max_examples=examples(30), deadline=None)
@given(st.integers(0, 10_000))
def test_alignment_law_closed_loop_converges_with_the_floor_whatever_the_gain(seed):
    """Integrating theta' = rate(theta) (the task achieved exactly): the floor reaches the
    floor band in at most |theta0| / min_rate, whatever the gain."""
    rng = np.random.default_rng(seed)
    gain = 10 ** rng.uniform(-3, 0)
    task = AlignmentTask("a", "vehicle", np.zeros(3), gain, 0.3, min_rate_rad_s=0.05, floor_full_rad=0.0175)
    theta = rng.uniform(-math.pi, math.pi)
    dt = 0.01
    for _ in range(int((abs(theta) / 0.05 + 10.0) / dt)):
        theta += dt * task.rate_rad_s(theta)
    assert abs(theta) < math.radians(0.5)


def test_the_descent_fades_with_the_altitude_reading_s_trust():
    """The landing's descent is the saturated law times the reading's trust, by the spec's bells
    written out here: over the last ``ramp_in`` seconds before the reading goes stale
    (``(1 + cos(pi s)) / 2``, s the fraction of the ramp elapsed), 0 once stale, and back in over
    ``ramp_out`` seconds after it returns (``(1 - cos(pi s)) / 2``). The drift's cancellation is
    not faded (issue 24: the fade's timing changes the run's numbers)."""
    J = np.zeros((6, N))
    J[5, 12] = 1.0
    max_age, ramp_in, ramp_out = 0.3, 0.2, 0.5
    task = LandingTask(
        "landing",
        "vehicle",
        "altitude_m",
        contact_m=0.02,
        gain_1_s=0.5,
        max_speed_m_s=0.3,
        drift_value="drift",
        age_value="age_s",
        max_age_s=max_age,
        ramp_in_s=ramp_in,
        resumed_value="since_s",
        ramp_out_s=ramp_out,
    )
    law = -0.2  # 0.5 1/s x (0.02 - 0.42) m, under the 0.3 m/s saturation
    drift_z = 0.01

    def xdot(age, since):
        values = {
            "altitude_m": np.array([0.42]),
            "age_s": np.array([age]),
            "since_s": np.array([since]),
            "drift": np.array([0.0, 0.0, drift_z]),
        }
        return task.evaluate(snap({"vehicle": (np.eye(4), J)}, values)).xdot[0]

    for age in (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.29, 0.3, 0.35):
        frac = min(max((age - (max_age - ramp_in)) / ramp_in, 0.0), 1.0)
        fade = 0.0 if age >= max_age else (1.0 + math.cos(math.pi * frac)) / 2.0
        assert xdot(age, 10.0) == pytest.approx(fade * law - drift_z, abs=1e-12), age
    for since in (0.0, 0.1, 0.25, 0.4, 0.5, 1.0):
        back = (1.0 - math.cos(math.pi * min(since / ramp_out, 1.0))) / 2.0
        assert xdot(0.0, since) == pytest.approx(back * law - drift_z, abs=1e-12), since
