"""Altimeter outages in mission 1: no descent on a stale reading, no NaN command, resume and land, counts."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from diagrams.plants.uvms import NODULE_P_W
from diagrams.run import simulate
from diagrams.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
OUTAGE_S = (5.0, 7.0)
"""During the landing's descent when the run starts at the waypoint facing the nodule (the descent
starts at ~3 s)."""
STALE_DESCENT_TOL_M = 0.005
"""Largest drop of the vehicle's z while the reading is stale [m] (measured: 0 with outage_mode none, the hold
ramping in before the reading goes stale; 1.7 mm with nan, stale at once)."""


def _landing_run(mode: str):
    s = load_scenario(ROOT / "scenarios" / "ex1_dropout.yaml")
    s.recording.meshcat_recording = False
    s.duration_s = 16.0
    # At a waypoint facing the nodule: the descent waits for the alignment (0.05 rad/s from the
    # lab's heading, 11 s).
    x, y = s.uvms.navigation_goal[:2]
    s.uvms.navigation_goal[5] = math.atan2(NODULE_P_W[1] - y, NODULE_P_W[0] - x)
    s.uvms.eta0 = list(s.uvms.navigation_goal)
    s.uvms.altimeter = replace(s.uvms.altimeter, outages_s=[list(OUTAGE_S)], outage_mode=mode)
    return simulate(s)


@pytest.fixture(scope="module", params=["none", "nan"])
def run(request):
    return request.param, _landing_run(request.param)


def _stretches(stale: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stale.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2], strict=True))


def test_outage_is_during_the_descent_and_stale_as_scheduled(run):
    mode, out = run
    log, t = out.log, out.log["t"]
    in_window = (t >= OUTAGE_S[0]) & (t < OUTAGE_S[1])
    z = log["X_WV"][:, 2, 3]
    # the descent is under way when the outage starts: > 0.05 m/s down over the 0.5 s before it
    k0 = np.searchsorted(t, OUTAGE_S[0])
    k_before = np.searchsorted(t, OUTAGE_S[0] - 0.5)
    assert (z[k_before] - z[k0]) / (t[k0] - t[k_before]) > 0.05
    stale = log["altitude_stale"]
    assert stale.any() and not stale[~in_window & (t > OUTAGE_S[1] + 0.1)].any()
    max_age = out.sim.scenario.uvms.altimeter.max_age_s
    if mode == "nan":
        assert np.all(np.isnan(log["altitude_m"][in_window & (t >= OUTAGE_S[0] + 0.1)]))
        # NaN is stale at once (within one sample period after the window opens)
        assert stale[in_window & (t >= OUTAGE_S[0] + 0.1)].all()
    else:
        assert np.isfinite(log["altitude_m"]).all()
        assert stale[in_window & (t >= OUTAGE_S[0] + max_age + 0.1)].all()


def test_no_descent_while_stale(run):
    _, out = run
    log = out.log
    z = log["X_WV"][:, 2, 3]
    for k0, k1 in _stretches(log["altitude_stale"]):
        zs = z[max(k0 - 1, 0) : k1]
        assert zs[0] - np.min(zs) <= STALE_DESCENT_TOL_M, (log["t"][k0], zs[0] - np.min(zs))


def test_no_nan_command(run):
    _, out = run
    assert np.isfinite(out.log["nu"]).all() and np.isfinite(out.log["qdot"]).all()


def test_resumes_and_lands(run):
    _, out = run
    log, t = out.log, out.log["t"]
    z = log["X_WV"][:, 2, 3]
    k1 = np.searchsorted(t, OUTAGE_S[1] + 0.2)
    k2 = np.searchsorted(t, OUTAGE_S[1] + 1.2)
    assert z[k1] - z[k2] > 0.05  # descending again within a second of the readings' return
    touchdown = out.metrics["landing"]["touchdown_t_s"]
    assert touchdown is not None and touchdown > OUTAGE_S[1]
    assert "fixed_base_manipulation" in out.metrics["switch_times_s"]


def _largest_step_ratio(out, t0_s: float, t1_s: float) -> tuple[float, float]:
    """The largest per-step change of the command in ``[t0_s, t1_s]`` [x its limit], and when."""
    log = out.log
    ydot = np.hstack([log["qdot"], log["nu"]])
    steps = np.max(np.abs(np.diff(ydot, axis=0)) / out.sim.extra["ydot_max"], axis=1)
    t = log["t"][1:]
    w = (t >= t0_s) & (t <= t1_s)
    k = int(np.argmax(np.where(w, steps, -1.0)))
    return float(steps[k]), float(t[k])


ONSET_STEP_MAX = 0.05
"""Largest per-step command change [x limit] while the hold ramps in (measured 0.028-0.031 with
hold_ramp_in_s = 0.2 s; 0.30 with the step the hold was)."""


def test_the_hold_ramps_in_and_out_without_a_jump(run):
    mode, out = run
    alt = out.sim.scenario.uvms.altimeter
    dt = out.sim.scenario.dt_s
    # Readings back at OUTAGE_S[1]: the hold fades over hold_ramp_out_s, within what a bell
    # transition of 1 s allows (pi / (2 T) dt 2 = 0.0157 x limit; measured 0.011-0.012, 0.30 before).
    back, _ = _largest_step_ratio(out, OUTAGE_S[1], OUTAGE_S[1] + alt.hold_ramp_out_s + 0.5)
    assert back <= math.pi / 2.0 * dt * 2.0
    onset, t_onset = _largest_step_ratio(out, OUTAGE_S[0] - 0.5, OUTAGE_S[0] + alt.max_age_s + 0.1)
    if mode == "none":
        # The reading ages: the hold is complete when it goes stale, with no jump on the way.
        assert onset <= ONSET_STEP_MAX
    else:
        # A NaN reading is stale at once: nothing to ramp on, the descent stops in one step.
        k = np.searchsorted(out.log["t"], OUTAGE_S[0])
        descent = -out.log["nu"][k - 1, 5] / out.sim.extra["ydot_max"][12]
        assert descent > 0.1 and onset >= 0.9 * descent and t_onset == pytest.approx(OUTAGE_S[0] + dt)


def test_summary_counts_equal_the_log(run):
    mode, out = run
    log, a = out.log, out.metrics["altimeter"]
    stale = ~np.isfinite(log["altitude_m"]) | (log["altitude_age_s"] > a["max_age_s"])
    assert a["stale_samples"] == int(stale.sum()) > 0
    dt = log["t"][1] - log["t"][0]
    spans = _stretches(stale)
    assert a["stale_stretches"] == len(spans) == 1
    assert a["longest_stale_s"] == pytest.approx(max(k1 - k0 for k0, k1 in spans) * dt)
    expected_s = (OUTAGE_S[1] - OUTAGE_S[0]) - (0.0 if mode == "nan" else a["max_age_s"])
    assert a["longest_stale_s"] == pytest.approx(expected_s, abs=0.11)
    assert a["nan_readings"] == (int(np.isnan(log["altitude_m"]).sum()) if mode == "nan" else 0)
    assert 0.0 <= a["max_descent_while_stale_m"] <= STALE_DESCENT_TOL_M


@pytest.mark.parametrize(
    "altimeter, field",
    [
        ("{outages_s: [[3.0]]}", "uvms.altimeter.outages_s[0]"),
        ("{outages_s: [[5.0, 4.0]]}", "uvms.altimeter.outages_s[0]"),
        ("{outages_s: [[-1.0, 4.0]]}", "uvms.altimeter.outages_s[0]"),
        ("{outages_s: [[1.0, .nan]]}", "uvms.altimeter.outages_s[0][1]"),
        ("{outage_mode: zero}", "uvms.altimeter.outage_mode"),
        ("{max_age_s: 0.05}", "uvms.altimeter.max_age_s"),
        ("{hold_ramp_in_s: 0.25}", "uvms.altimeter.hold_ramp_in_s"),
        ("{hold_ramp_in_s: -0.1}", "uvms.altimeter.hold_ramp_in_s"),
        ("{hold_ramp_out_s: -1.0}", "uvms.altimeter.hold_ramp_out_s"),
    ],
)
def test_bad_outage_fields_name_the_field(tmp_path, altimeter, field):
    p = tmp_path / "bad.yaml"
    p.write_text(f"mission: uvms\nuvms:\n  altimeter: {altimeter}\n")
    with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(p)


@pytest.fixture(scope="module")
def navigation_run():
    """Navigation only, a 2 s outage while the waypoint task drives the vehicle down (no NaN)."""
    s = load_scenario(ROOT / "scenarios" / "ex1_dropout.yaml")
    s.recording.meshcat_recording = False
    s.duration_s = 7.0
    s.uvms.plan = "navigation"
    s.uvms.altimeter = replace(s.uvms.altimeter, outages_s=[[2.0, 4.0]], outage_mode="none")
    return simulate(s)


def test_navigation_holds_depth_while_stale_then_resumes(navigation_run):
    log, t = navigation_run.log, navigation_run.log["t"]
    z = log["X_WV"][:, 2, 3]
    k = np.searchsorted(t, [1.5, 2.0, 4.2, 5.2])
    assert (z[k[0]] - z[k[1]]) / 0.5 > 0.05  # going down to the waypoint when the outage starts
    spans = _stretches(log["altitude_stale"])
    assert len(spans) == 1
    k0, k1 = spans[0]
    assert z[k0 - 1] - np.min(z[k0 - 1 : k1]) <= STALE_DESCENT_TOL_M
    assert z[k[2]] - z[k[3]] > 0.05  # resumed
    assert navigation_run.metrics["altimeter"]["stale_samples"] == k1 - k0
