"""One short run of each robot through ``tpik-lab run``, with its Meshcat recording: the results folder
holds what the README documents, and the log agrees with the plant and with the altimeter's sampling.

Bimanual: ``scenarios/ex2.yaml`` cut to 1 s. UVMS: ``scenarios/ex1_navigation.yaml`` cut to 1 s.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform

from diagrams.cli import EXIT_OK, main
from diagrams.plants.range_sensor import AltitudeSensor
from diagrams.run import build
from diagrams.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
DURATION_S = 1.0

CELL_KEYS = {
    "t",
    "phase",
    "phase_names",
    "q_left",
    "q_right",
    "qdot_left",
    "qdot_right",
    "X_WT_left",
    "X_WT_right",
    "X_WO",
    "V_WO_desired",
}
UVMS_KEYS = {"t", "eta", "q", "altitude_m"}


def _reject_constant(name):
    raise ValueError(f"summary.json holds {name}")


def run_short(tmp_path_factory, source: str):
    """Run ``source`` cut to DURATION_S through the CLI; returns (out dir, scenario, log, summary, sim)."""
    base = tmp_path_factory.mktemp(Path(source).stem)
    raw = yaml.safe_load((SCENARIOS / source).read_text())
    raw["duration_s"] = DURATION_S
    raw["name"] = f"smoke_{Path(source).stem}"
    raw.pop("recording", None)  # the default: a Meshcat recording
    raw.pop("expect", None)  # cut short, the run expects nothing of its goal
    path = base / f"{raw['name']}.yaml"
    path.write_text(yaml.safe_dump(raw))
    out = base / "results" / raw["name"]
    assert main(["run", str(path), "--out", str(out)]) == EXIT_OK
    scenario = load_scenario(path)
    assert scenario.recording.meshcat_recording
    with np.load(out / "log.npz", allow_pickle=False) as npz:  # plain arrays only, no pickles
        log = {k: npz[k] for k in npz.files}
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_reject_constant)
    scenario.recording.meshcat_recording = False
    return out, scenario, log, summary, build(scenario)


@pytest.fixture(scope="module")
def cell_run(tmp_path_factory):
    return run_short(tmp_path_factory, "ex2.yaml")


@pytest.fixture(scope="module")
def uvms_run(tmp_path_factory):
    return run_short(tmp_path_factory, "ex1_navigation.yaml")


def check_common(out, scenario, log, summary, sim, documented):
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "recording.html", "summary.json"]
    html = (out / "recording.html").read_text()
    assert len(html) > 1000 and "meshcat" in html.lower()
    n = round(DURATION_S / scenario.dt_s)  # one row per step sent; the final state sent nothing
    t = log["t"]
    assert t.shape == (n,)
    np.testing.assert_allclose(np.diff(t), scenario.dt_s, rtol=0, atol=1e-12)
    assert t[0] == 0.0 and t[-1] == pytest.approx(DURATION_S - scenario.dt_s)
    tasks = list(sim.hierarchies["tpik"].tasks)
    assert [row["task"] for row in summary["hierarchy"]["tpik"]] == tasks
    missing = (documented | {f"A/{task}" for task in tasks}) - set(log)
    assert not missing
    for task in tasks:
        A = log[f"A/{task}"]
        assert A.shape[0] == n and A.ndim == 2 and A.shape[1] >= 1, task
        assert np.all((A >= 0.0) & (A <= 1.0)), task
    assert summary["log_keys"] == sorted(log)
    assert summary["scenario"]["duration_s"] == DURATION_S
    assert summary["run"]["sim_time_s"] == pytest.approx(DURATION_S)
    assert summary["run"]["steps"] == n
    assert summary["phase_names"] == list(log["phase_names"]) == list(sim.plan.actions)
    assert log["phase"].shape == (n,) and np.issubdtype(log["phase"].dtype, np.integer)
    assert set(np.unique(log["phase"])) <= set(range(len(log["phase_names"])))
    # Measured and integrated quantities are always defined (references of inactive tasks may be NaN).
    for key in (documented - {"phase_names", "V_WO_desired"}) | {f"A/{task}" for task in tasks}:
        assert np.all(np.isfinite(log[key])), key
    assert isinstance(summary["metrics"], dict) and summary["metrics"]


# ----- mission 2 --------------------------------------------------------------------------------------
def test_cell_results_folder(cell_run):
    out, scenario, log, summary, sim = cell_run
    check_common(out, scenario, log, summary, sim, CELL_KEYS)
    n = len(log["t"])
    for key in ("q_left", "q_right", "qdot_left", "qdot_right"):
        assert log[key].shape == (n, 7), key
    for key in ("X_WT_left", "X_WT_right", "X_WO"):
        X = log[key]
        assert X.shape == (n, 4, 4), key
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", X[:, :3, :3], X[:, :3, :3]),
            np.broadcast_to(np.eye(3), (n, 3, 3)),
            atol=1e-9,
        )
        np.testing.assert_array_equal(X[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (n, 4)))
    V = log["V_WO_desired"]
    assert V.shape == (n, 6)
    # Defined (finite) exactly while the object task is evaluated, NaN before: never half a twist.
    assert np.all(np.isfinite(V).all(axis=1) | np.isnan(V).all(axis=1))
    m = summary["metrics"]
    for key in (
        "object_final_error_m",
        "rigid_grasp",
        "joint_limit_margin_rad",
        "min_tool_height_m",
        "reached",
    ):
        assert key in m, key
    assert m["joint_limits_respected"] is True
    # ex2.yaml asks for the comparison with the lab's zero-reference grasp (cell.compare_lab_variant).
    assert scenario.cell.compare_lab_variant
    lab = m["rigid_grasp"]["lab_variant_zero_reference"]
    assert lab["feedback_gain_1_s"] == 0.0


def test_cell_log_agrees_with_the_plant(cell_run):
    """Logged tool poses are the FK of the logged joints; logged rates are what the integrator applied."""
    _, scenario, log, _, sim = cell_run
    cell = sim.extra["cell"]
    plant = cell.plant
    ctx = plant.CreateDefaultContext()
    q0 = np.array(scenario.cell.q0_left_rad)
    np.testing.assert_allclose(log["q_left"][0], q0, atol=1e-15)
    for k in (0, 57, len(log["t"]) - 1):
        q = cell.positions(log["q_left"][k], log["q_right"][k], RigidTransform(sim.extra["X_WO0"]))
        plant.SetPositions(ctx, q)
        for arm in ("left", "right"):
            X = plant.CalcRelativeTransform(ctx, plant.world_frame(), cell.tool_frames[arm]).GetAsMatrix4()
            np.testing.assert_allclose(log[f"X_WT_{arm}"][k], X, atol=1e-12, err_msg=f"{arm} at {k}")
    dt = scenario.dt_s
    for arm in ("left", "right"):
        np.testing.assert_allclose(np.diff(log[f"q_{arm}"], axis=0), dt * log[f"qdot_{arm}"][:-1], atol=1e-12)
    assert np.abs(log["qdot_left"]).max() > 1e-3  # the arms do move in the first second
    go_to = log["phase"] == list(log["phase_names"]).index("go_to")
    # Not grasped yet: the object rests at its origin.
    np.testing.assert_allclose(
        log["X_WO"][go_to], np.broadcast_to(sim.extra["X_WO0"], (go_to.sum(), 4, 4)), atol=0
    )


# ----- mission 1 --------------------------------------------------------------------------------------
def test_uvms_results_folder(uvms_run):
    out, scenario, log, summary, sim = uvms_run
    check_common(out, scenario, log, summary, sim, UVMS_KEYS)
    n = len(log["t"])
    assert log["eta"].shape == (n, 6)
    assert log["q"].shape == (n, 7)
    assert log["altitude_m"].shape == (n,)
    np.testing.assert_allclose(log["eta"][0], scenario.uvms.eta0, atol=1e-12)
    np.testing.assert_allclose(log["q"][0], scenario.uvms.q0_rad, atol=1e-15)
    m = summary["metrics"]
    for key in (
        "vehicle_final_error_m",
        "vehicle_final_error_rad",
        "min_true_altitude_m",
        "joint_limit_margin_rad",
    ):
        assert isinstance(m[key], float), key
    # The vehicle heads for the waypoint: closer after a second than at the start.
    goal = np.array(scenario.uvms.navigation_goal[:3])
    assert np.linalg.norm(log["eta"][-1, :3] - goal) < np.linalg.norm(log["eta"][0, :3] - goal) - 0.05


def altimeter_samples(log, scenario):
    """(log index of each sample instant t_j = j / rate, the log indices where sample j is shown)."""
    rate, dt = scenario.uvms.altimeter.rate_hz, scenario.dt_s
    t = log["t"]
    shown = np.maximum(0, np.ceil(t * rate - 1e-9).astype(int) - 1)  # last instant strictly before t (0 at 0)
    return {j: (int(round(j / rate / dt)), np.flatnonzero(shown == j)) for j in np.unique(shown)}


def test_uvms_altimeter_holds_between_samples(uvms_run):
    """10 Hz: the logged altitude only changes right after multiples of 0.1 s, and holds in between.

    Drake's discrete update at t_j takes effect just after t_j: the log at t_j still shows the previous
    sample, the log at t_j + dt the new one, so a change happens between t_j and t_j + dt only.
    """
    _, scenario, log, _, _ = uvms_run
    rate = scenario.uvms.altimeter.rate_hz
    assert rate == 10.0
    t, a = log["t"], log["altitude_m"]
    changes = np.flatnonzero(np.diff(a) != 0.0)  # a changes between t[i] and t[i + 1]
    assert len(changes) >= 5  # the vehicle descends: the reading does change
    for i in changes:
        assert abs(t[i] * rate - round(t[i] * rate)) < 1e-9, f"altitude changed after t = {t[i]}"
    assert np.all(log["altitude_valid"] == 1.0)
    for j, (_, where) in altimeter_samples(log, scenario).items():
        assert np.all(a[where] == a[where[0]]), j


def test_uvms_altimeter_samples_the_pose_at_its_instant(uvms_run):
    """Each held value is the noise-free reading of the pose at its own sample instant (the sensor
    ticks with the control loop, so round-off in its period cannot make it read a step late)."""
    _, scenario, log, _, sim = uvms_run
    uvms = sim.extra["uvms"]
    sensor = AltitudeSensor(uvms, rate_hz=scenario.uvms.altimeter.rate_hz)
    for j, (k, where) in altimeter_samples(log, scenario).items():
        q = uvms.positions(log["eta"][k], log["q"][k])
        assert log["altitude_m"][where[0]] == pytest.approx(
            sensor.ideal_range_and_altitude(q)[1], abs=1e-9
        ), j
