"""Randomized sweeps: seeded, reproducible draws; counts that see what they count; the same records
serially, on worker processes and on a Dask cluster; a 10-run sweep that meets the targets.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from controllers.hierarchy import ActionState
from diagrams.cli import EXIT_FAILED, EXIT_INVALID, EXIT_OK, main
from diagrams.run import simulate
from diagrams.scenario import PANDA_REACH_M, PANDA_SHOULDERS_M, load_scenario
from diagrams.sweep import (
    MEASURES,
    SWEEPS,
    command_steps,
    count_non_finite,
    count_outside,
    draw_seed,
    dump_scenarios,
    in_force,
    make_draws,
    measure_cell,
    run_draw,
    run_draws,
    totals,
)

SPEC = SWEEPS["mission2_goals"]
SHORT_S = 0.5
"""Simulated time of the test sweeps' runs [s] (the full sweep: ``nox -s robustness``)."""


def reach(p):
    return [float(np.linalg.norm(np.subtract(p, s))) for s in PANDA_SHOULDERS_M]


# ----- draws ---------------------------------------------------------------------------------------
def test_draws_are_a_function_of_master_seed_and_index():
    a = make_draws(SPEC, master_seed=7, runs=6)
    b = make_draws(SPEC, master_seed=7, runs=3)
    assert [d.scenario for d in a[:3]] == [d.scenario for d in b]
    assert [d.seed for d in a] == [draw_seed(7, i) for i in range(6)]
    assert len({d.seed for d in a}) == 6
    other = make_draws(SPEC, master_seed=8, runs=3)
    assert all(x.values != y.values for x, y in zip(b, other, strict=True))
    assert all(d.scenario.seed == d.seed for d in a)
    assert not any(d.scenario.recording.meshcat_recording for d in a)


def test_goals_are_drawn_inside_and_outside_the_workspace():
    draws = make_draws(SPEC, master_seed=0, runs=SPEC.runs)
    assert len(draws) == 100
    inside = [d for d in draws if d.label == "inside"]
    outside = [d for d in draws if d.label == "outside"]
    assert len(inside) == len(outside) == 50
    for d in draws:
        p = d.scenario.cell.object_goal_m
        assert d.values["object_goal_m"] == p
        assert min(reach(p)) < PANDA_REACH_M and p[2] > 0.0  # a valid scenario
        if d.label == "inside":
            assert max(reach(p)) < PANDA_REACH_M - 0.15 and p[2] > 0.2
        else:
            assert max(reach(p)) > PANDA_REACH_M or p[2] < 0.1
    spread = np.ptp([d.scenario.cell.object_goal_m for d in draws], axis=0)
    assert np.all(spread > 0.5)  # not all in one corner


def test_a_dumped_draw_loads_back_to_the_same_scenario(tmp_path):
    draws = make_draws(SPEC, master_seed=3, runs=4)[2:]
    paths = dump_scenarios(draws, tmp_path / "failures")
    assert [p.name for p in paths] == ["mission2_goals_002.yaml", "mission2_goals_003.yaml"]
    for d, p in zip(draws, paths, strict=True):
        assert load_scenario(p) == d.scenario
        assert f"draw seed {d.seed}" in p.read_text()


# ----- counting ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_cell_run():
    s = copy.deepcopy(make_draws(SPEC, runs=1)[0].scenario)
    s.duration_s = 0.5
    return simulate(s)


def test_counters_count_planted_violations(short_cell_run):
    outcome = copy.copy(short_cell_run)
    outcome.log = {k: np.array(v, copy=True) for k, v in short_cell_run.log.items()}
    clean = measure_cell(outcome)
    assert clean["joint_limit_crossings"] == 0 and clean["altitude_breaches"] == 0
    assert clean["nan_commands"] == 0
    cell = outcome.sim.extra["cell"]
    log = outcome.log
    log["q_left"][[10, 20, 30], 3] = cell.q_max_rad("left")[3] + 1e-9  # three samples just across
    log["q_right"][40, 0] = cell.q_min_rad("right")[0] - 1e-9
    log["tool_height_right_m"][[50, 51]] = outcome.sim.scenario.cell.min_altitude.h_min_m - 1e-6
    log["qdot_left"][60, 2] = np.nan
    log["qdot_right"][61, 6] = np.inf
    planted = measure_cell(outcome)
    assert planted["joint_limit_crossings"] == 4
    assert planted["min_joint_margin_rad"] == pytest.approx(-1e-9)
    assert planted["altitude_breaches"] == 2
    assert planted["min_altitude_margin_m"] == pytest.approx(-1e-6)
    assert planted["nan_commands"] == 2


def test_count_helpers_against_hand_counts():
    q = np.array([[0.0, 0.0], [1.1, 0.0], [0.0, -1.2], [1.0, -1.0]])
    assert count_outside(q, np.array([-1.0, -1.0]), np.array([1.0, 1.0])) == (2, pytest.approx(-0.2))
    assert count_non_finite(np.array([[0.0], [np.nan]]), np.array([[np.inf], [1.0]])) == 2


def test_in_force_follows_the_transitions(short_cell_run):
    """go_to -> carry at t = 1 s with T = 1 s: a go_to-only task is enforced until the switch, a
    carry-only task from t = 2 s, a task of both throughout, the binary rigid grasp from the switch."""
    h = short_cell_run.sim.hierarchies["tpik"]
    t = np.arange(0.0, 3.0, 0.005)
    names = np.array(["go_to", "carry", "end"])
    phase = np.where(t < 1.0, 0, 1)
    log = {"t": t, "phase": phase, "phase_names": names}
    k = np.arange(len(t))
    k_switch = int(np.argmax(phase == 1))
    t_switch = t[k_switch]
    assert np.array_equal(in_force(log, h, "tool_pose_left"), k <= k_switch)  # ramps down after it
    assert np.array_equal(in_force(log, h, "object_pose"), t >= t_switch + 1.0 - 1e-9)
    assert in_force(log, h, "joint_limits_left").all()
    assert np.array_equal(in_force(log, h, "rigid_grasp"), k >= k_switch)
    # mid-ramp the hierarchy's own factor is indeed below 1
    assert h.transition_factor(h.tasks["object_pose"], ActionState("carry", "go_to", t_switch), 1.5) < 1.0


# ----- serial, worker processes and a Dask cluster: identical ------------------------------------
@pytest.fixture(scope="module")
def ten_serial():
    draws = make_draws(SPEC, master_seed=11, runs=10, duration_s=SHORT_S)
    return draws, run_draws(draws, workers=1)


def test_ten_run_sweep_meets_the_targets(ten_serial):
    draws, records = ten_serial
    assert [r["index"] for r in records] == list(range(10))
    assert all(r["status"] == "ok" for r in records), [r.get("error") for r in records]
    t = totals(SPEC, records)
    assert t["runs"] == 10
    assert t["joint_limit_crossings"] == 0 and t["altitude_breaches"] == 0 and t["nan_commands"] == 0
    assert t["errors"] == 0 and t["failed_draws"] == []
    assert all(r["sim_time_s"] == pytest.approx(SHORT_S) for r in records)
    assert t["min_joint_margin_rad"] > 0.0 and t["min_altitude_margin_m"] > 0.0


def test_worker_processes_and_dask_give_the_serial_records(ten_serial):
    from dask.distributed import LocalCluster

    draws, serial = ten_serial
    assert run_draws(draws, workers=2) == serial
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        seen = []
        address = cluster.scheduler_address
        dask = run_draws(draws, scheduler=address, on_done=lambda d, r: seen.append(d.index))
    assert dask == serial
    assert sorted(seen) == list(range(10))


# ----- the command ---------------------------------------------------------------------------------
def test_sweep_command_prints_seeds_and_writes_the_table(tmp_path, capsys):
    out = tmp_path / "robustness"
    argv = ["sweep", "mission2_goals", "--runs", "2", "--duration", "0.3", "--workers", "1"]
    argv += ["--out", str(out)]
    assert main(argv + ["--seed", "5"]) == EXIT_OK
    stdout = capsys.readouterr().out
    for i in range(2):
        assert f"mission2_goals #{i:03d} seed {draw_seed(5, i)} object_goal_m" in stdout
    doc = json.loads((out / "robustness.json").read_text())
    entry = doc["sweeps"]["mission2_goals"]
    assert entry["master_seed"] == 5 and len(entry["draws"]) == 2
    assert doc["targets_met"] is True
    assert doc["table"][0]["sweep"] == "mission2_goals" and doc["table"][0]["runs"] == 2
    assert doc["table_markdown"].splitlines()[2].startswith("| mission2_goals | 2 |")
    # --only reruns one draw alone, with the same record
    assert main(argv + ["--seed", "5", "--only", "1"]) == EXIT_OK
    capsys.readouterr()
    again = json.loads((out / "robustness.json").read_text())["sweeps"]["mission2_goals"]["draws"]
    assert again == [entry["draws"][1]]


def test_failing_draws_are_dumped_and_the_command_fails(tmp_path, capsys, monkeypatch):
    def crossing(outcome):  # a planted failure: every run reports a limit crossing
        return {**measure_cell(outcome), "joint_limit_crossings": 1}

    monkeypatch.setitem(MEASURES, "bimanual", crossing)
    argv = ["sweep", "mission2_goals", "--runs", "2", "--duration", "0.2", "--workers", "1"]
    dump = tmp_path / "failures"
    assert main(argv + ["--out", str(tmp_path / "r"), "--dump-failures", str(dump)]) == EXIT_FAILED
    stdout = capsys.readouterr().out
    assert "FAILED" in stdout
    files = sorted(p.name for p in dump.iterdir())
    assert files == ["mission2_goals_000.yaml", "mission2_goals_001.yaml"]
    s = load_scenario(dump / files[1])
    assert s == make_draws(SPEC, master_seed=0, runs=2, duration_s=0.2)[1].scenario
    doc = json.loads((tmp_path / "r" / "robustness.json").read_text())
    assert doc["targets_met"] is False


@pytest.mark.parametrize(
    ("args", "why"),
    [
        (["swim"], "unknown sweep 'swim'"),
        (["--workers", "0"], "--workers: expected >= 1"),
        (["--runs", "0"], "--runs: expected >= 1"),
        (["--duration", "-1"], "--duration: expected > 0"),
        (["--scheduler", "localhost:8786"], "--scheduler: expected a Dask address"),
    ],
    ids=["unknown", "workers", "runs", "duration", "scheduler"],
)
def test_bad_sweep_arguments_exit_2(args, why, capsys, tmp_path):
    assert main(["sweep", *args, "--out", str(tmp_path)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and why in err
    assert not (tmp_path / "robustness.json").exists()


# ----- command continuity and singular configurations ---------------------------------------------
def test_command_steps_against_a_hand_made_command():
    t = np.arange(6) * 0.005
    phase = np.array([0, 0, 0, 1, 1, 1])
    ydot = np.array([[0.0, 0.0], [0.01, 0.0], [0.03, 0.0], [0.03, 0.5], [0.03, 0.52], [2.5, 0.52]])
    ydot_max = np.array([2.0, 1.0])
    out = command_steps({"t": t, "phase": phase}, ydot, ydot_max, 0.005, 1.0)
    assert out["speed_limit_exceedances"] == 1  # 2.5 > 2.0 at the last sample
    assert out["max_speed_ratio"] == pytest.approx(1.25)
    assert out["max_command_step_ratio"] == pytest.approx((2.5 - 0.03) / 2.0)
    assert out["max_command_step_t_s"] == pytest.approx(t[5])
    assert out["max_command_step_component"] == 0
    assert out["max_command_step_at_switch"] is False
    assert out["bell_bound_ratio"] == pytest.approx(np.pi / 2 * 0.005 * 2)
    ydot[5, 0] = 0.03  # now the largest step is the switch step 2 -> 3 (0.5 on joint 2)
    out = command_steps({"t": t, "phase": phase}, ydot, ydot_max, 0.005, 1.0)
    assert out["max_command_step_ratio"] == pytest.approx(0.5)
    assert out["max_command_step_at_switch"] is True
    assert out["max_command_step_outside_switches_ratio"] == pytest.approx(0.02)  # 0.02 / 1.0 on joint 2


def test_singular_cases_are_singular_and_valid():
    from diagrams.sweep import PANDA_SINGULAR_CASES

    draws = make_draws(SWEEPS["mission2_singular"])
    assert len(draws) == len(PANDA_SINGULAR_CASES) >= 5
    assert [d.values["case"] for d in draws] == [c[0] for c in PANDA_SINGULAR_CASES]
    assert draws[2].scenario.cell.q0_left_rad[1] == 0.0 and draws[2].scenario.cell.q0_left_rad[5] == 0.0


@pytest.mark.parametrize(
    ("case", "duration_s"), [(2, 2.5), (4, 6.0)], ids=["shoulder_elbow_wrist_start", "right_arm_stretched"]
)
def test_near_singular_the_command_stays_bounded_and_smooth(case, duration_s):
    """Case 2 starts where the left tool Jacobian's smallest singular value is 0.044 (q2 = 0,
    q4 = -0.075, q6 = 0); case 4 stretches the right arm toward a goal beyond its reach, through
    the go_to -> carry switch. Speeds within the datasheet limits, no NaN, and no step changes the
    command by more than 5 % of a joint's speed limit (the sweep reports the largest step)."""
    draw = make_draws(SWEEPS["mission2_singular"], duration_s=duration_s)[case]
    record = run_draw(draw)
    assert record["status"] == "ok", record.get("error")
    assert record["nan_commands"] == 0 and record["speed_limit_exceedances"] == 0
    assert record["joint_limit_crossings"] == 0
    assert record["max_speed_ratio"] <= 1.0
    assert 0.0 < record["max_command_step_ratio"] < 0.05
    if case == 4:  # the go_to -> carry transition is inside the run
        assert record["action_switches"] == 1


def test_uvms_arm_stretched_to_its_reach_stays_bounded_and_smooth():
    """Case 0 of mission1_singular (the Q6 waypoint without the workspace task: the nodule lies
    2.1 m from the arm base), started low over the landing spot facing the nodule so that it lands
    at once: the tool task then drives the arm to its reach for the rest of the run. The arm's
    smallest singular value drops to 0.05 (iCAT damps below 0.1). Speeds within the limits, no NaN,
    and no step changes the command by more than a bell transition allows (0.0157 x limit)."""
    from diagrams.missions.uvms import arm_can_reach
    from diagrams.run import simulate
    from diagrams.sweep import measure_uvms

    draw = make_draws(SWEEPS["mission1_singular"], duration_s=16.0)[0]
    u = draw.scenario.uvms
    assert not u.workspace.enabled and u.navigation_goal[:2] == [9.3321, 38.2471]
    u.navigation_goal[2], u.navigation_goal[5] = -38.36, -0.295  # 0.85 m up, facing the nodule
    u.eta0 = list(u.navigation_goal)
    out = simulate(draw.scenario)
    log = out.log
    manipulating = log["phase"] == list(log["phase_names"]).index("fixed_base_manipulation")
    assert manipulating.sum() * draw.scenario.dt_s > 5.0
    uvms = out.sim.extra["uvms"]
    assert not arm_can_reach(uvms, log["X_WB"][-1], uvms.nodule_p_W)
    counts = measure_uvms(out)
    assert counts["nan_commands"] == 0 and counts["speed_limit_exceedances"] == 0
    assert counts["joint_limit_crossings"] == 0 and counts["max_speed_ratio"] <= 1.0
    assert counts["max_command_step_ratio"] <= counts["bell_bound_ratio"]
    # Still reaching for it at the end, as far as the arm goes: the tool has stopped short,
    # the arm (nearly) singular.
    assert log["tool_goal_distance_m"][-1] > 1.0
    kin = out.sim.diagram.GetSubsystemByName("kinematics")
    snapshot = kin.snapshot(uvms.positions(log["eta"][-1], log["q"][-1]), log["t"][-1], "uvms", {})
    assert np.linalg.svd(snapshot.frame("tool").J_WF[:, :7], compute_uv=False)[-1] < 0.1


def test_uvms_starts_are_valid_and_varied():
    draws = make_draws(SWEEPS["mission1_starts"])
    assert len(draws) == 50
    eta = np.array([d.scenario.uvms.eta0 for d in draws])
    current = np.array([d.scenario.uvms.current_m_s for d in draws])
    assert np.all(np.abs(eta[:, 3:5]) <= 0.15)
    assert np.ptp(eta[:, 5]) > 5.0  # headings all around
    assert np.all(
        (np.linalg.norm(current, axis=1) >= 0.05 - 1e-4) & (np.linalg.norm(current, axis=1) <= 0.15 + 1e-4)
    )
    assert np.all(current[:, 2] == 0.0)


def test_a_short_uvms_draw_is_counted():
    record = run_draw(make_draws(SWEEPS["mission1_starts"], duration_s=1.0, runs=1)[0])
    assert record["status"] == "ok", record.get("error")
    assert record["joint_limit_crossings"] == 0 and record["altitude_breaches"] == 0
    assert record["nan_commands"] == 0 and record["speed_limit_exceedances"] == 0
    assert record["min_altitude_margin_m"] > 0.0  # enforced during safe navigation


def test_frozen_vehicle_drift_against_a_hand_made_log():
    from diagrams.sweep import _frozen_vehicle_drift

    names = np.array(["safe_navigation", "landing", "fixed_base_manipulation", "end"])
    phase = np.array([0, 1, 1, 2, 2, 2, 3])
    X = np.tile(np.eye(4), (7, 1, 1))
    X[:, 0, 3] = [5.0, 4.0, 3.0, 1.0, 1.004, 1.001, 0.997]  # moved before the freeze: not drift
    c, s = np.cos(0.002), np.sin(0.002)
    X[5, :2, :2] = [[c, -s], [s, c]]
    out = _frozen_vehicle_drift({"phase_names": names, "phase": phase, "X_WV": X})
    assert out["max_constraint_drift_m"] == pytest.approx(0.004)
    assert out["max_constraint_drift_rad"] == pytest.approx(0.002, rel=1e-6)


def test_broker_faults_and_mission3_goals_are_valid_draws():
    faults = make_draws(SWEEPS["mission3_broker"])
    brokers = [d.scenario.cooperative.broker for d in faults]
    assert [b.loss_probability for b in brokers[:2]] == [0.1, 0.3]
    assert [b.delay_periods for b in brokers[2:7]] == [1, 2, 3, 4, 5]
    assert brokers[7].outages_s == [[8.0, 8.5]] and 0.5 > brokers[7].timeout_s
    goals = make_draws(SWEEPS["mission3_goals"], runs=4)
    assert [d.label for d in goals] == ["inside", "outside", "inside", "outside"]


def test_a_short_mission3_draw_is_counted():
    record = run_draw(make_draws(SWEEPS["mission3_broker"], duration_s=1.0, runs=2)[1])
    assert record["status"] == "ok", record.get("error")
    assert record["joint_limit_crossings"] == 0 and record["altitude_breaches"] == 0
    assert record["nan_commands"] == 0 and record["speed_limit_exceedances"] == 0
    assert record["min_altitude_margin_m"] > 0.0


def test_dropout_draws_are_valid_and_their_stale_samples_are_counted():
    """Every draw's outages are ordered, 0.5-3 s long and within the run; a short run of the draw
    with the earliest outage counts exactly the stale samples its summary's altimeter block does,
    and the vehicle holds its depth while stale (descent below the 5 mm of the dropout tests)."""
    draws = make_draws(SWEEPS["mission1_dropout"])
    assert len(draws) == 20 and {d.scenario.uvms.altimeter.outage_mode for d in draws} == {"none", "nan"}
    for d in draws:
        w = np.array(d.scenario.uvms.altimeter.outages_s)
        assert np.all((w[:, 1] - w[:, 0] >= 0.5 - 1e-9) & (w[:, 1] - w[:, 0] <= 3.0 + 1e-9))
        assert np.all(w[1:, 0] > w[:-1, 1]) and w[-1, 1] < 120.0
    first = min(draws, key=lambda d: d.scenario.uvms.altimeter.outages_s[0][1])
    end = first.scenario.uvms.altimeter.outages_s[0][1] + 0.5
    (short,) = [d for d in make_draws(SWEEPS["mission1_dropout"], duration_s=end) if d.index == first.index]
    record = run_draw(short)
    assert record["status"] == "ok", record.get("error")
    window = np.diff(first.scenario.uvms.altimeter.outages_s[0])[0]
    # Stale from max_age_s after the last reading (none) or at once (nan), up to the window's end.
    assert (
        0.5 * window / short.scenario.dt_s
        <= record["stale_altimeter_samples"]
        <= (window + 0.1) / short.scenario.dt_s
    )
    assert record["max_descent_while_stale_m"] < 5e-3
    assert record["nan_commands"] == 0 and record["joint_limit_crossings"] == 0
