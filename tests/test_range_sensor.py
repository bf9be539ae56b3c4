"""Ray-terrain intersection and the altimeter: analytic cases, sampling and hold in a Diagram, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.plants.range_sensor import AltitudeSensor
from diagrams.plants.terrain import Terrain
from diagrams.plants.uvms import ETA0, ROBUST_ARM_Q0_RAD, make_uvms

HULL_BOTTOM_Z_V = -0.42


def R_rpy(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@pytest.fixture(scope="module")
def flat():
    return make_uvms(terrain=Terrain.flat(-40.0))


@pytest.fixture(scope="module")
def default_uvms():
    return make_uvms()


# ----- the terrain's ray intersection ------------------------------------------------------------------
def test_ray_on_flat_and_plane_terrains_is_the_closed_form():
    rng = np.random.default_rng(7)
    for _ in range(200):
        z0, sx, sy = rng.uniform(-41, -39), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
        ref = rng.uniform(-5, 5, 2)
        t = Terrain.plane(z0, sx, sy, reference_xy_m=tuple(ref))
        p_xy = rng.uniform(-5, 5, 2)
        p = np.array([*p_xy, t.height_m(*p_xy) + rng.uniform(0.01, 8.0)])
        d = rng.normal(size=3)
        d[2] = -abs(d[2]) - 0.2
        # plane: n . x = c, n = (-sx, -sy, 1), c = z0 - sx x_ref - sy y_ref
        n = np.array([-sx, -sy, 1.0])
        c = z0 - sx * ref[0] - sy * ref[1]
        du = d / np.linalg.norm(d)
        s_exact = (c - n @ p) / (n @ du)
        if s_exact < 0.0:  # the plane falls away faster than the ray: it crosses behind the origin
            s_exact = math.inf
        expected = s_exact if s_exact <= 100.0 else math.inf  # default max_range_m = 100 m
        assert t.ray_intersection(p, d) == pytest.approx(expected, abs=1e-10)
        if s_exact < 1e4:
            assert t.ray_intersection(p, d, max_range_m=1e4) == pytest.approx(s_exact, abs=1e-10)
    f = Terrain.flat(-40.0)
    assert f.ray_intersection([1, 2, -37.5], [0, 0, -3]) == pytest.approx(2.5, abs=1e-12)
    assert f.ray_intersection([1, 2, -37.5], [1, 0, 0]) == math.inf  # parallel, above
    assert f.ray_intersection([1, 2, -37.5], [0, 0, 1]) == math.inf  # looking up
    assert f.ray_intersection([1, 2, -40.5], [0, 0, -1]) == 0.0  # starts below the floor
    assert f.ray_intersection([0, 0, -37.5], [1, 0, -0.01], max_range_m=100.0) == math.inf  # hits at ~250 m


def test_ray_on_undulating_terrain_hits_the_first_crossing():
    t = Terrain()
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(150):
        p = np.array([rng.uniform(5, 15), rng.uniform(33, 43), rng.uniform(-39.3, -34)])
        d = rng.normal(size=3)
        d[2] = -abs(d[2]) * rng.uniform(0.02, 1.0)
        s = t.ray_intersection(p, d, max_range_m=60.0)
        du = d / np.linalg.norm(d)
        s_end = s if math.isfinite(s) else 60.0
        if math.isfinite(s):
            hits += 1
            x = p + s * du
            f = x[2] - t.height_m(x[0], x[1])
            slope = du[2] - t.gradient(x[0], x[1]) @ du[:2]
            assert abs(f / slope) < 1e-10  # range error, to first order
        ss = np.linspace(0.0, s_end, 5001)[:-1]
        X = p + ss[:, None] * du
        assert np.all(X[:, 2] > t.height_m(X[:, 0], X[:, 1]))  # nothing before it
    assert hits > 100
    # normals: unit, up, orthogonal to the surface tangents
    n = t.normal(10.0, 37.0)
    g = t.gradient(10.0, 37.0)
    assert np.linalg.norm(n) == pytest.approx(1.0) and n[2] > 0
    assert n @ np.array([1.0, 0.0, g[0]]) == pytest.approx(0.0, abs=1e-15)
    assert n @ np.array([0.0, 1.0, g[1]]) == pytest.approx(0.0, abs=1e-15)


# ----- the sensor's geometry ---------------------------------------------------------------------------
def test_flat_floor_level_vehicle(flat):
    sensor = AltitudeSensor(flat)
    for z in (-37.0, -39.0, -39.5):
        q = flat.positions([10.0, 37.0, z, 0.0, 0.0, 0.3], ROBUST_ARM_Q0_RAD)
        r, alt = sensor.ideal_range_and_altitude(q)
        h = (z + HULL_BOTTOM_Z_V) - (-40.0)
        assert r == pytest.approx(h, abs=1e-12) and alt == pytest.approx(h, abs=1e-12)


def test_flat_floor_tilted_vehicle(flat):
    sensor = AltitudeSensor(flat)
    rng = np.random.default_rng(5)
    for _ in range(20):
        eta = np.array([10.0, 37.0, -37.0, *rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3)])
        R = R_rpy(*eta[3:])
        p_WS = eta[:3] + R @ np.array([0, 0, HULL_BOTTOM_Z_V])
        h = p_WS[2] + 40.0
        cos_tilt = R[2, 2]
        r, alt = sensor.ideal_range_and_altitude(flat.positions(eta, ROBUST_ARM_Q0_RAD))
        assert r == pytest.approx(h / cos_tilt, abs=1e-10)
        assert alt == pytest.approx(h, abs=1e-10)
        assert sensor.reading(flat.positions(eta, ROBUST_ARM_Q0_RAD), 0, 0.0) == (
            pytest.approx(h, abs=1e-10),
            1.0,
        )


def test_sloped_plane_tilted_vehicle():
    t = Terrain.plane(-40.0, 0.15, -0.1, reference_xy_m=(10.0, 37.0))
    u = make_uvms(terrain=t)
    sensor = AltitudeSensor(u)
    eta = np.array([9.0, 38.0, -37.5, 0.2, -0.15, 0.7])
    R = R_rpy(*eta[3:])
    p = eta[:3] + R @ np.array([0, 0, HULL_BOTTOM_Z_V])
    d = -R[:, 2]
    n = np.array([-0.15, 0.1, 1.0])
    c = -40.0 - 0.15 * 10.0 + 0.1 * 37.0
    s = (c - n @ p) / (n @ d)
    r, alt = sensor.ideal_range_and_altitude(u.positions(eta, np.zeros(7)))
    assert r == pytest.approx(s, abs=1e-10)
    assert alt == pytest.approx(s * R[2, 2], abs=1e-10)


def test_default_scene_start_altitude(default_uvms):
    sensor = AltitudeSensor(default_uvms)
    q = default_uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)
    r, alt = sensor.ideal_range_and_altitude(q)
    assert 3.0 < alt < r < 3.3


# ----- sampling and hold in a Diagram --------------------------------------------------------------------
def descending_run(uvms, rate_hz, t_end, **sensor_kwargs):
    """The vehicle descends at 0.5 m/s and rolls slowly; returns (diagram, simulator, sensor, q(t))."""
    times = np.array([0.0, t_end])
    eta_a = np.array([10.0, 37.0, -36.0, 0.0, 0.0, 0.2])
    eta_b = eta_a + np.array([0.3, -0.2, -0.5 * t_end, 0.1, -0.05, 0.0])
    qa, qb = uvms.positions(eta_a, ROBUST_ARM_Q0_RAD), uvms.positions(eta_b, ROBUST_ARM_Q0_RAD)
    traj = PiecewisePolynomial.FirstOrderHold(times, np.stack([qa, qb], axis=1))
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(traj))
    sensor = builder.AddSystem(AltitudeSensor(uvms, rate_hz=rate_hz, **sensor_kwargs))
    builder.Connect(source.get_output_port(), sensor.get_input_port(0))
    diagram = builder.Build()
    sim = Simulator(diagram)
    return diagram, sim, sensor, (lambda t: traj.value(t).ravel())


@pytest.mark.parametrize("rate_hz", [10.0, 4.0])
def test_samples_at_rate_and_holds(default_uvms, rate_hz):
    t_end = 3.0
    diagram, sim, sensor, q_of_t = descending_run(default_uvms, rate_hz, t_end)
    sim.Initialize()
    ctx = sensor.GetMyContextFromRoot(sim.get_context())
    alt_port, valid_port = sensor.GetOutputPort("altitude"), sensor.GetOutputPort("valid")
    # a sample exists at t = 0
    assert alt_port.Eval(ctx)[0] == pytest.approx(sensor.ideal_range_and_altitude(q_of_t(0.0))[1], abs=1e-12)
    assert valid_port.Eval(ctx)[0] == 1.0
    dt = 0.01
    ts = np.arange(1, round(t_end / dt)) * dt + 0.003  # never on a sample instant
    values = []
    for t in ts:
        sim.AdvanceTo(t)
        values.append(alt_port.Eval(ctx)[0])
        k = math.floor(t * rate_hz)
        expected = sensor.ideal_range_and_altitude(q_of_t(k / rate_hz))[1]
        assert values[-1] == pytest.approx(expected, abs=1e-10), (t, k)
        assert valid_port.Eval(ctx)[0] == 1.0
    values = np.array(values)
    changed = np.flatnonzero(np.diff(values) != 0.0)
    # the held value changes only across multiples of 1 / rate, and at every one of them
    k_before, k_after = np.floor(ts[changed] * rate_hz), np.floor(ts[changed + 1] * rate_hz)
    assert np.all(k_after == k_before + 1)
    assert changed.size == math.floor(ts[-1] * rate_hz)


def test_constant_source_diagram(flat):
    builder = DiagramBuilder()
    q = flat.positions([10.0, 37.0, -38.0, 0.0, 0.0, 0.0], ROBUST_ARM_Q0_RAD)
    source = builder.AddSystem(ConstantVectorSource(q))
    sensor = builder.AddSystem(AltitudeSensor(flat, rate_hz=20.0))
    builder.Connect(source.get_output_port(), sensor.GetInputPort("q"))
    logger = LogVectorOutput(sensor.GetOutputPort("altitude"), builder, publish_period=0.01)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    log = logger.FindLog(sim.get_context())
    np.testing.assert_allclose(log.data()[0], 2.0 - 0.42, atol=1e-12)


def run_log(uvms, t_end=20.0, **kwargs):
    diagram, sim, sensor, _ = descending_run(uvms, 10.0, t_end, **kwargs)
    # sample just after each sample instant (the log would catch the value before the update at t_k)
    sim.Initialize()
    ctx = sensor.GetMyContextFromRoot(sim.get_context())
    out = []
    for k in range(round(t_end * 10.0)):
        sim.AdvanceTo(k / 10.0 + 0.05)
        out.append(
            (sensor.GetOutputPort("altitude").Eval(ctx)[0], sensor.GetOutputPort("valid").Eval(ctx)[0])
        )
    return np.array(out), sensor


def test_dropout_and_noise_reproducible_by_seed(flat):
    a, sensor = run_log(flat, noise_std_m=0.05, dropout_probability=0.3, seed=1)
    b, _ = run_log(flat, noise_std_m=0.05, dropout_probability=0.3, seed=1)
    c, _ = run_log(flat, noise_std_m=0.05, dropout_probability=0.3, seed=2)
    np.testing.assert_array_equal(a, b)
    assert np.any(a[:, 0] != c[:, 0]) and np.any(a[:, 1] != c[:, 1])
    valid = a[:, 1]
    assert 0 < valid.sum() < valid.size and set(np.unique(valid)) <= {0.0, 1.0}
    assert 0.15 < 1 - valid.mean() < 0.45
    # a dropout keeps the last value
    for k in np.flatnonzero(valid == 0.0):
        if k > 0:
            assert a[k, 0] == a[k - 1, 0]
    # a pure function of (seed, k): another instance, asked out of order, agrees
    other = AltitudeSensor(flat, noise_std_m=0.05, dropout_probability=0.3, seed=1)
    assert [other.draw(k) for k in (7, 3, 7)] == [sensor.draw(7), sensor.draw(3), sensor.draw(7)]


def test_noise_statistics(flat):
    sensor = AltitudeSensor(flat, noise_std_m=0.1, seed=4)
    q = flat.positions([10.0, 37.0, -37.0, 0.0, 0.0, 0.0], ROBUST_ARM_Q0_RAD)
    ideal = sensor.ideal_range_and_altitude(q)[1]
    errors = np.array([sensor.reading(q, k, 0.0)[0] - ideal for k in range(400)])
    assert abs(errors.mean()) < 0.03 and 0.08 < errors.std() < 0.12
    noiseless = AltitudeSensor(flat)
    assert noiseless.reading(q, 3, 0.0) == (pytest.approx(ideal, abs=1e-12), 1.0)


def test_out_of_range_reads_max_range_invalid(flat):
    sensor = AltitudeSensor(flat, max_range_m=5.0)
    q = flat.positions([10.0, 37.0, -30.0, 0.0, 0.0, 0.0], ROBUST_ARM_Q0_RAD)
    assert sensor.reading(q, 0, 1.0) == (5.0, 0.0)
    upside_down = flat.positions([10.0, 37.0, -38.0, math.pi, 0.0, 0.0], ROBUST_ARM_Q0_RAD)
    assert sensor.reading(upside_down, 0, 1.0) == (5.0, 0.0)
