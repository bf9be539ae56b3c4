"""The UVMS's world in the kinematic plant: the current acts at every altitude, the seabed stops the hull
and static friction holds a landed vehicle; the range beams, the predicted clearance, the drift observer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.snapshot import FrameState, Snapshot
from controllers.tasks.hull_clearance import HullClearanceEstimate, hull_bottom_corners_V
from diagrams.plants.hull_contact import ContactParams, HullContact, SeaWorld, pose_from_floating
from diagrams.plants.hull_sensors import MultiBeamSensor
from diagrams.plants.terrain import Terrain
from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, ROBUST_ARM_Q0_RAD, make_uvms, rpy_to_rotation
from diagrams.scenario import RangeBeamsConfig

CURRENT_W = np.array([0.0, 0.1, 0.0])
PARAMS = ContactParams(friction_coefficient=0.5, submerged_weight_n=200.0, linear_drag_n_s_m=500.0)
BEAMS_V = np.array([b.origin_m for b in RangeBeamsConfig().beams])


@pytest.fixture(scope="module")
def uvms():
    return make_uvms()


def _world(uvms, params=PARAMS, current=CURRENT_W, terrain=None):
    contact = HullContact(terrain or uvms.terrain, HULL_SIZE_M, params, HULL_CENTRE_V)
    return SeaWorld(contact, current, uvms.vehicle_position_indices, uvms.vehicle_velocity_indices)


def _resting(uvms, clearance_m: float, rpy=(0.0, -0.06, 0.5), xy=(10.5, 37.5), terrain=None):
    """Plant q with the hull's lowest bottom point ``clearance_m`` above the seabed."""
    terrain = terrain or uvms.terrain
    contact = HullContact(terrain, HULL_SIZE_M, PARAMS, HULL_CENTRE_V)
    R = rpy_to_rotation(*rpy)
    p = np.array([*xy, terrain.height_m(*xy) + 1.0])
    h, _ = contact.clearance(R, p)
    p[2] += clearance_m - h
    return uvms.positions(np.concatenate([p, rpy]), ROBUST_ARM_Q0_RAD)


def _vehicle_v(uvms, v):
    return v[uvms.vehicle_velocity_indices[:3]], v[uvms.vehicle_velocity_indices[3:]]


def test_the_current_moves_the_vehicle_at_every_altitude_above_contact(uvms):
    world = _world(uvms)
    for clearance in (2.0, 0.05, 0.01, 0.003):  # the old switch cut the current below 0.05 m
        v, signals = world.velocity(_resting(uvms, clearance), np.zeros(uvms.num_velocities), 0.0)
        w, lin = _vehicle_v(uvms, v)
        np.testing.assert_array_equal(lin, CURRENT_W)
        np.testing.assert_array_equal(w, 0.0)
        np.testing.assert_array_equal(signals[:3], CURRENT_W)
        assert signals[3] == 0.0 and signals[4] == pytest.approx(clearance, abs=1e-9)


def test_a_landed_vehicle_is_held_by_friction_with_the_current_still_acting(uvms):
    world = _world(uvms)
    v, signals = world.velocity(_resting(uvms, 0.0), np.zeros(uvms.num_velocities), 0.0)
    np.testing.assert_array_equal(v[uvms.vehicle_velocity_indices], 0.0)
    np.testing.assert_array_equal(signals[:3], CURRENT_W)  # what acts, though it does not move it
    assert signals[3] == 1.0


def test_without_friction_the_current_slides_a_landed_vehicle(uvms):
    q = _resting(uvms, 0.0)
    for mu in (0.0, 0.1):  # friction limits 0 and 0.04 m/s: below the 0.1 m/s current
        world = _world(uvms, ContactParams(mu, 200.0, 500.0))
        v, signals = world.velocity(q, np.zeros(uvms.num_velocities), 0.0)
        w, lin = _vehicle_v(uvms, v)
        assert signals[3] == 1.0 and np.linalg.norm(lin) > 0.03
        np.testing.assert_array_equal(w, 0.0)
        assert lin @ CURRENT_W > 0.0  # along the current


def test_a_command_above_the_friction_limit_slides_and_one_that_lifts_off_frees(uvms):
    world = _world(uvms, current=np.zeros(3))
    q = _resting(uvms, 0.0, rpy=(0.0, 0.0, 0.0))
    i_v = uvms.vehicle_velocity_indices[3:]
    v_cmd = np.zeros(uvms.num_velocities)
    v_cmd[i_v] = [0.15, 0.0, 0.0]  # below mu W / D = 0.2 m/s: held
    assert np.all(world.velocity(q, v_cmd, 0.0)[0][i_v] == 0.0)
    v_cmd[i_v] = [0.5, 0.0, 0.0]  # above: slides with the excess
    slid = world.velocity(q, v_cmd, 0.0)[0][i_v]
    assert 0.2 < slid[0] < 0.5 and abs(slid[2]) < 0.05
    v_cmd[i_v] = [0.0, 0.0, 0.5]  # pulls off harder than the 0.4 m/s weight presses: free
    v, signals = world.velocity(q, v_cmd, 0.0)
    np.testing.assert_array_equal(v[i_v], [0.0, 0.0, 0.5])
    assert signals[3] == 0.0


def test_a_step_into_the_seabed_ends_on_it(uvms):
    world = _world(uvms)
    q = _resting(uvms, 0.001, rpy=(0.05, -0.06, 0.5))
    q_next = q.copy()
    q_next[uvms.vehicle_position_indices[6]] -= 0.01  # 1 cm down in one step
    corrected = world.correct(q_next, 0.001)
    R, p = pose_from_floating(corrected[uvms.vehicle_position_indices])
    h, _ = world.contact.clearance(R, p)
    assert h == pytest.approx(0.0, abs=1e-12)


def test_clearance_is_the_lowest_corner_over_a_slope_not_the_centre():
    terrain = Terrain.plane(-40.0, 0.1, -0.05)
    contact = HullContact(terrain, HULL_SIZE_M, PARAMS, HULL_CENTRE_V)
    R = rpy_to_rotation(0.08, -0.1, 0.7)
    p = np.array([1.0, 2.0, -38.0])
    corners = p + hull_bottom_corners_V(HULL_SIZE_M, HULL_CENTRE_V) @ R.T
    expected = min(c[2] - terrain.height_m(c[0], c[1]) for c in corners)
    centre = p + R @ np.array([*HULL_CENTRE_V[:2], -HULL_SIZE_M[2] / 2])
    h, _ = contact.clearance(R, p)
    assert h == pytest.approx(expected, abs=1e-12)
    assert abs(h - (centre[2] - terrain.height_m(centre[0], centre[1]))) > 0.05


def _beam_snapshot(X_WV, ranges, ages=None):
    J = np.zeros((6, 13))
    J[3:, 10:] = X_WV[:3, :3]  # v_WV = R v_V
    J[:3, 7:10] = X_WV[:3, :3]
    ages = np.zeros(len(ranges)) if ages is None else ages
    return Snapshot(0.0, 13, np.zeros(7), {"vehicle": FrameState(X_WV, J)}, {"r": ranges, "age": ages})


@pytest.mark.parametrize("seed", range(4))
def test_predicted_clearance_is_the_lowest_corners_over_a_tilted_plane(seed):
    rng = np.random.default_rng(seed)
    terrain = Terrain.plane(-40.0, *rng.uniform(-0.15, 0.15, 2))
    X = np.eye(4)
    X[:3, :3] = rpy_to_rotation(*rng.uniform(-0.12, 0.12, 2), rng.uniform(-math.pi, math.pi))
    X[:3, 3] = [rng.uniform(-3, 3), rng.uniform(-3, 3), -40.0]
    R, p = X[:3, :3], X[:3, 3]
    h0, _ = HullContact(terrain, HULL_SIZE_M, PARAMS, HULL_CENTRE_V).clearance(R, p)
    p[2] += rng.uniform(0.2, 1.0) - h0  # the lowest corner 0.2-1.0 m above the seabed
    ranges = np.array([terrain.ray_intersection(p + R @ o, -R[:, 2]) for o in BEAMS_V])
    estimate = HullClearanceEstimate("vehicle", "r", "age", BEAMS_V, HULL_SIZE_M, 0.3, HULL_CENTRE_V)
    predicted = estimate.predict(_beam_snapshot(X, ranges))
    true_h, _ = HullContact(terrain, HULL_SIZE_M, PARAMS, HULL_CENTRE_V).clearance(R, p)
    assert predicted.clearance_m == pytest.approx(true_h, abs=1e-9)
    # the centre beam alone (the altimeter's view) does not see the lowest corner
    centre = ranges[-1] * R[2, 2]
    assert abs(centre - true_h) > 0.01
    # the Jacobian: the lowest corner's rate along the plane's normal, by finite differences
    ydot = rng.standard_normal(13)
    V = _beam_snapshot(X, ranges).frame("vehicle").J_WF @ ydot
    eps = 1e-6

    def true_clearance(sign):
        w, v = V[:3] * sign * eps, V[3:] * sign * eps
        angle = np.linalg.norm(w)
        K = np.eye(3)
        if angle > 0:
            k = w / angle
            Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            K = np.eye(3) + math.sin(angle) * Kx + (1 - math.cos(angle)) * Kx @ Kx
        return HullContact(terrain, HULL_SIZE_M, PARAMS, HULL_CENTRE_V).clearance(K @ R, p + v)[0]

    fd = (true_clearance(1) - true_clearance(-1)) / (2 * eps)
    assert float((predicted.J @ ydot)[0]) == pytest.approx(fd, abs=1e-5)


def test_stale_beams_are_left_out_and_too_few_give_no_prediction():
    terrain = Terrain.plane(-40.0, 0.05, 0.0)
    X = np.eye(4)
    X[:3, 3] = [0.0, 0.0, -39.0]
    ranges = np.array([terrain.ray_intersection(X[:3, 3] + o, [0, 0, -1.0]) for o in BEAMS_V])
    estimate = HullClearanceEstimate("vehicle", "r", "age", BEAMS_V, HULL_SIZE_M, 0.3, HULL_CENTRE_V)
    wrong = ranges.copy()
    wrong[0] += 0.5  # a stale, wrong reading: left out when old
    ages = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    good = estimate.predict(_beam_snapshot(X, ranges)).clearance_m
    assert estimate.predict(_beam_snapshot(X, wrong, ages)).clearance_m == pytest.approx(good, abs=1e-9)
    assert estimate.predict(_beam_snapshot(X, wrong, ages * 0.0)).clearance_m != pytest.approx(good, abs=1e-3)
    assert estimate.predict(_beam_snapshot(X, ranges, np.array([1.0, 1.0, 1.0, 0.0, 0.0]))) is None


def test_each_beam_reads_the_range_from_its_own_corner_at_its_own_rate(uvms):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    q = _resting(uvms, 0.4, rpy=(0.1, -0.08, 0.9))
    rates = [10.0, 5.0, 4.0, 8.0, 10.0]
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(q))
    sensor = builder.AddSystem(MultiBeamSensor(uvms, BEAMS_V, rates, 0.005))
    builder.Connect(source.get_output_port(), sensor.GetInputPort("q"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.Initialize()
    ctx = sensor.GetMyContextFromRoot(sim.get_context())
    R, p = pose_from_floating(q[uvms.vehicle_position_indices])
    expected = [uvms.terrain.ray_intersection(p + R @ o, -R[:, 2]) for o in BEAMS_V]
    np.testing.assert_allclose(sensor.GetOutputPort("range_m").Eval(ctx), expected, atol=1e-9)
    assert len(set(np.round(expected, 6))) == len(expected)  # a beam read from another corner would show
    sim.AdvanceTo(0.24)
    ages = sensor.GetOutputPort("age_s").Eval(ctx)
    # last samples: 10 Hz at 0.2 s, 5 Hz at 0.2 s, 4 Hz at 0 s, 8 Hz at 0.125 s
    np.testing.assert_allclose(ages, [0.04, 0.04, 0.24, 0.115, 0.04], atol=1e-9)


def test_the_drift_observer_sees_a_held_vehicle_not_drifting():
    from diagrams.systems.command_map import VehicleArmCommandMap
    from diagrams.systems.drift_observer import DriftObserver

    uvms = make_uvms()
    plant = uvms.plant
    cmap = VehicleArmCommandMap(
        plant, uvms.vehicle_body, uvms.arm_velocity_indices, uvms.vehicle_velocity_indices
    )
    q = _resting(uvms, 0.0)
    results = {}
    for contact in (True, False):
        obs = DriftObserver(
            plant, cmap, uvms.vehicle_body, uvms.vehicle_velocity_indices[3:], 0.005, 0.5, contact=contact
        )
        ctx = obs.CreateDefaultContext()
        obs.GetInputPort("q").FixValue(ctx, q)
        # the command compensates the current it believes in: -c, in the vehicle frame
        ydot = np.zeros(13)
        R = pose_from_floating(q[uvms.vehicle_position_indices])[0]
        ydot[10:13] = R.T @ -CURRENT_W
        obs.GetInputPort("ydot").FixValue(ctx, ydot)
        if contact:
            obs.GetInputPort("in_contact").FixValue(ctx, [1.0])
        ctx.get_mutable_discrete_state().get_mutable_vector(1).SetFromVector(CURRENT_W)  # before touchdown
        for _ in range(400):  # 2 s held still by the contact
            ctx.SetDiscreteState(obs.EvalUniquePeriodicDiscreteUpdate(ctx))
        results[contact] = obs.GetOutputPort("drift").Eval(ctx)
    assert np.linalg.norm(results[True]) < 0.005  # the contact: the vehicle does not drift (e^-4 left)
    np.testing.assert_allclose(results[False], CURRENT_W, atol=1e-9)  # blind to it: -c + c = 0 motion


def test_the_logged_prediction_is_the_landing_task_s_own():
    rng = np.random.default_rng(7)
    terrain = Terrain()
    estimate = HullClearanceEstimate("vehicle", "r", "age", BEAMS_V, HULL_SIZE_M, 0.3, HULL_CENTRE_V)
    X = np.tile(np.eye(4), (6, 1, 1))
    ranges, ages = np.empty((6, 5)), rng.uniform(0.0, 0.5, (6, 5))
    for k in range(6):
        X[k, :3, :3] = rpy_to_rotation(*rng.uniform(-0.1, 0.1, 2), rng.uniform(-3, 3))
        X[k, :3, 3] = [rng.uniform(9, 11), rng.uniform(37, 38), -39.0]
        R, p = X[k, :3, :3], X[k, :3, 3]
        ranges[k] = [terrain.ray_intersection(p + R @ o, -R[:, 2]) for o in BEAMS_V]
    rows = estimate.clearance_rows_m(X, ranges, ages)
    for k in range(6):
        expected = estimate.predict(_beam_snapshot(X[k], ranges[k], ages[k]))
        want = math.nan if expected is None else expected.clearance_m
        assert rows[k] == pytest.approx(want, abs=0.0, nan_ok=True)
