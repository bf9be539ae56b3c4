"""The numbers each mission's section of the report prints (``report.mission1/2/3.numbers``) against the
same numbers computed here, independently, from short real runs' ``log.npz`` and ``summary.json``; and
each section's text, rendered through the report's own Jinja environment, from a results folder altered
by a known amount (the new number appears where the old one stood).

Twists are ``[omega; v]`` (``controllers.task.TWIST_LABELS``, ``controllers/se3.py``): the rows are
read here by their labels, angular ``w*`` and linear ``v*``, never by a typed index.

The short runs: missions 2 and 3 at a 10 ms period with the tool-pose gain doubled and a 0.5 s
transition, so that the grasp comes near 3.6 s and ``carry`` / ``cooperate`` holds a ramp and about
1.5 s of fully active object pose; mission 1 starts a few centimetres above the seabed at its waypoint
(near the nodule), so that it lands and reaches ``fixed_base_manipulation`` in about 3 s."""

from __future__ import annotations

import copy
import html
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from controllers.task import TWIST_LABELS
from diagrams.plants.hull_contact import ContactParams, HullContact
from diagrams.plants.terrain import Terrain
from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, NODULE_P_W, X_WV_from_eta
from diagrams.run import run_scenario
from diagrams.scenario import load_scenario
from report import compare, dynamics, mission1, mission2, mission3, uvms_dynamics
from report.build import _environment
from report.ex1_runs import Q4_HEADINGS, Q4_RUNS, scenario_for
from report.figures import FigureBook
from report.results import Run, load_runs

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
ANGULAR = [i for i, label in enumerate(TWIST_LABELS) if label.startswith("w")]
LINEAR = [i for i, label in enumerate(TWIST_LABELS) if label.startswith("v")]
ARMS = ("left", "right")
REL = 1e-12
"""The section's numbers and the test's come from the same float64 arrays by the same kind of
reduction (max of norms, sums of masks times the period): equal to rounding, 1e-12 relative."""
ABS = 1e-15
"""[unit of the number]: the absolute floor under ``REL`` for numbers that are exactly zero."""
DEG_REL = 1e-9
"""Q4's degrees: the summary's from ``np.rad2deg`` of the logged radians, the test's from
``math.degrees`` of the same sample: equal to rounding (1e-9 relative, 1e-12 deg absolute)."""

CELL_RUNS = {"ex2": 5.5, "ex2_stress": 4.5, "ex3": 5.5, "ex3_lossy": 5.5}
"""Mission 2 and 3 runs and their durations [s] (grasp at 3.62, 2.6, 3.72, 3.75 s)."""
Q4_CELLS = {
    ("gate_floor", 1.0, "h0"): (0.3, 0.10, 4.0),
    ("lab", 0.001, "h0"): (0.3, 0.10, 3.0),
    ("gate", 0.001, "h0"): (0.3, 0.10, 1.5),
}
"""Q4's cells run here: (variant, gain [1/s], heading) -> (misalignment at the start [rad], hull
clearance at the start [m], duration [s]): one touches down aligned (about 3.4 s), one misaligned (the
lab's landing does not wait for the alignment), one not at all in its 1.5 s (the gate waits for a
gain of 0.001 1/s)."""
COPIES = {"ex1_q6_workspace": "ex1", "ex1_q6_no_workspace": "ex1_q5_lab"}
"""Q6's pair as copies of the runs with and without the workspace task (Q6's own waypoint is 3 m
away, too far for a short run): only which run the section reads for which slot is checked with them."""


# ---------------------------------------------------------------------------------- short real runs
def _near_seabed(
    scenario, offset_rad: float, h0_m: float, bearing_rad: float = 0.3, distance_m: float = 1.45
):
    """Start (and waypoint) ``distance_m`` from the nodule on bearing ``bearing_rad``, the hull's lowest
    point ``h0_m`` above the seabed, heading ``offset_rad`` off the nodule; low safety thresholds."""
    p = NODULE_P_W[:2] - distance_m * np.array([math.cos(bearing_rad), math.sin(bearing_rad)])
    eta = [float(p[0]), float(p[1]), -39.0, 0.0, 0.0, bearing_rad - offset_rad]
    X = X_WV_from_eta(eta)
    h, _ = HullContact(Terrain(), HULL_SIZE_M, ContactParams(), HULL_CENTRE_V).clearance(
        X.rotation().matrix(), X.translation()
    )
    eta[2] += h0_m - h
    u = scenario.uvms
    u.eta0, u.navigation_goal = list(eta), list(eta)
    u.min_altitude.h_min_m, u.min_altitude.buffer_m = 0.05, 0.05
    u.landing.gain_1_s = 1.0
    scenario.dt_s, scenario.transition_time_s = 0.01, 0.5
    scenario.recording.meshcat_recording = False
    return scenario


def _uvms_runs(out: Path) -> None:
    s = _near_seabed(load_scenario(SCENARIOS / "ex1.yaml"), 0.1, 0.05)
    s.uvms.alignment.min_rate_rad_s = 0.1
    s.duration_s = 4.5
    run_scenario(s, out / "ex1")
    s = _near_seabed(load_scenario(SCENARIOS / "ex1_q5_lab.yaml"), 0.0, 0.03)
    s.uvms.alignment.min_rate_rad_s = 0.1
    s.duration_s = 3.5
    run_scenario(s, out / "ex1_q5_lab")
    for cell, (offset, h0, duration) in Q4_CELLS.items():
        name = Q4_RUNS[cell]
        s = _near_seabed(scenario_for(name, SCENARIOS), offset, h0)
        s.duration_s = duration
        run_scenario(s, out / name)
    for copy_name, source in COPIES.items():
        shutil.copytree(out / source, out / copy_name)


def _cell_runs(out: Path) -> None:
    for name, duration in CELL_RUNS.items():
        s = load_scenario(SCENARIOS / f"{name}.yaml")
        s.recording.meshcat_recording = False
        s.dt_s, s.transition_time_s, s.duration_s = 0.01, 0.5, duration
        s.cell.tool_pose.gain_1_s = 2.0
        run_scenario(s, out / name, compare_variants=False)


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("section-results")
    _uvms_runs(out)
    _cell_runs(out)
    return out


@pytest.fixture(scope="module")
def runs(results):
    return load_runs(results)


def _load(folder: Path) -> tuple[dict, dict]:
    """``summary.json`` and every array of ``log.npz`` of one results folder, read here."""
    summary = json.loads((folder / "summary.json").read_text())
    with np.load(folder / "log.npz") as f:
        log = {k: f[k] for k in f.files}
    return summary, log


def _altered(results: Path, tmp: Path, name: str, change) -> Path:
    """A copy of run ``name``'s folder under ``tmp`` (same name), ``change(summary, log)`` applied in
    place and written back."""
    folder = tmp / name
    shutil.copytree(results / name, folder)
    summary, log = _load(folder)
    change(summary, log)
    (folder / "summary.json").write_text(json.dumps(summary))
    np.savez(folder / "log.npz", **log)
    return folder


def _runs_with(runs, altered_root: Path, names) -> dict:
    """``runs`` with the runs ``names`` read from ``altered_root`` instead; the rebuilt diagram (the
    controller objects, from the unchanged scenario) is shared with the original run."""
    out = dict(runs)
    for name, run in load_runs(altered_root).items():
        if name in names:
            run.__dict__["sim"] = runs[name].sim
            out[name] = run
    return out


def _render(template: str, key: str, ctx: dict) -> str:
    """The section's text as the report writes it (figures unnumbered, no screenshots), entities
    unescaped and whitespace collapsed."""
    text = _environment().get_template(template).render(**{key: ctx}, screenshots={}, screenshot_errors={})
    return re.sub(r"\s+", " ", html.unescape(text))


def _section(module, runs) -> dict:
    ctx = module.section(runs, FigureBook(), lambda run: None)
    assert ctx["available"], ctx.get("error")
    return ctx


# ---------------------------------------------------------------------------------- independent values
def _gap(a: np.ndarray, b: np.ndarray, mask: np.ndarray, dt: float, radius_m: float) -> dict:
    """Largest ``|a - b|`` over ``mask`` of the angular rows [rad/s] and of the linear rows [m/s], the
    peaks of ``b`` there, the time compared [s]; as the speed of a point ``radius_m`` from the object's
    origin, ``|v| + radius_m |omega|`` [m/s], the largest gap and ``b``'s peak, and whether they agree
    (the gap within ``AGREE_RELATIVE`` of the peak, floored at the linear floor)."""
    if not mask.any():
        keys = ("angular_rad_s", "linear_m_s", "peak_angular_rad_s", "peak_linear_m_s", "relative", "agree")
        return dict.fromkeys((*keys, "point_speed_m_s", "peak_point_speed_m_s")) | {"time_s": 0.0}
    d, ref = (a - b)[mask], b[mask]
    dw, dv = np.sqrt((d[:, ANGULAR] ** 2).sum(axis=1)), np.sqrt((d[:, LINEAR] ** 2).sum(axis=1))
    rw, rv = np.sqrt((ref[:, ANGULAR] ** 2).sum(axis=1)), np.sqrt((ref[:, LINEAR] ** 2).sum(axis=1))
    point, peak = float((dv + radius_m * dw).max()), float((rv + radius_m * rw).max())
    floor = compare.AGREE_FLOOR["linear"]  # [m/s]: a point speed
    return {
        "angular_rad_s": float(dw.max()),
        "linear_m_s": float(dv.max()),
        "peak_angular_rad_s": float(rw.max()),
        "peak_linear_m_s": float(rv.max()),
        "time_s": int(mask.sum()) * dt,
        "point_speed_m_s": point,
        "peak_point_speed_m_s": peak,
        "relative": point / max(peak, floor),
        "agree": point <= max(compare.AGREE_RELATIVE * peak, floor),
    }


def _phase(log: dict, action: str) -> np.ndarray:
    names = [str(n) for n in log["phase_names"]]
    return log["phase"] == names.index(action) if action in names else np.zeros(len(log["t"]), bool)


def _fully_active(log: dict, keys, within: np.ndarray) -> np.ndarray:
    """``within`` and every row of each task of ``keys`` at or above ``FULLY_ACTIVE``."""
    mask = within.copy()
    for key in keys:
        mask &= np.all(log[key] >= compare.FULLY_ACTIVE, axis=1)
    return mask


def _assert_close(got, want, where: str) -> None:
    """``got == want`` for nested dicts and lists; floats to ``REL`` (``ABS`` near zero)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) >= set(want), (where, sorted(want), sorted(got or {}))
        for k, v in want.items():
            _assert_close(got[k], v, f"{where}.{k}")
    elif isinstance(want, list | tuple):
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_close(g, w, f"{where}[{i}]")
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, (where, got, want)
    else:
        assert got == pytest.approx(want, rel=REL, abs=ABS), (where, got, want)


def _passthrough(got: dict, name: str, summary: dict) -> None:
    """What a section quotes of a run's summary as it is: metrics, run stats, switches, scenario."""
    assert got["name"] == name
    assert got["description"] == summary["scenario"]["description"]
    for key in ("metrics", "run", "switches", "scenario"):
        assert got[key] == summary[key], (name, key)


def _bimanual(folder: Path, name: str) -> dict:
    """Mission 2's per-run numbers from the folder's files."""
    summary, log = _load(folder)
    dt = summary["scenario"]["dt_s"]
    carry = _phase(log, "carry")
    assert carry.any(), f"{name}: the short run must reach carry"
    active = _fully_active(log, ["A/object_pose"], carry)
    assert active.any() and (carry & ~active).any(), f"{name}: carry must hold a ramp and a fully active part"
    t = log["t"]
    r = summary["scenario"]["cell"]["object_length_m"] / 2  # [m]: a grasp point's distance from O
    gaps = {key: _gap(log[key], log["V_WO_desired"], active, dt, r) for key in ("V_WO", "V_WO_right")}
    dist = log["tool_distance_m"][carry]
    return {
        "summary": summary,
        "carry_s": int(carry.sum()) * dt,
        "ramp_s": float(t[np.argmax(active)] - t[np.argmax(carry)]),
        "twist_gap": gaps,
        "radius_m": r,
        "tools_apart": _gap(log["V_WO_right"], log["V_WO"], carry, dt, r),
        "agree": all(g["agree"] for g in gaps.values()),
        "tool_distance_span_m": float(dist.max() - dist.min()),
        "tool_distance_mean_m": float(dist.sum() / len(dist)),
        "safety_high": [r for r in summary["metrics"]["safety_during_carry"] if r["max_activation"] >= 0.5],
    }


def _cooperative(folder: Path, name: str) -> dict:
    """Mission 3's per-run numbers from the folder's files."""
    summary, log = _load(folder)
    dt = summary["scenario"]["dt_s"]
    coop = _phase(log, "cooperate")
    assert coop.any(), f"{name}: the short run must reach cooperate"
    active = _fully_active(log, [f"A/{arm}/object_pose" for arm in ARMS], coop)
    assert active.any() and (coop & ~active).any(), (
        f"{name}: cooperate must hold a ramp and a fully active part"
    )
    t = log["t"]
    desired = log["V_WO_desired"]
    r = summary["scenario"]["cell"]["object_length_m"] / 2  # [m]: a grasp point's distance from O
    gaps = {
        stage: {arm: _gap(log[f"V_WO_{stage}_{arm}"], desired, active, dt, r) for arm in ARMS}
        for stage in ("noncoop", "sent", "achieved")
    }
    pair = _gap(log["V_WO_achieved_right"], log["V_WO_achieved_left"], coop, dt, r)
    broker = summary["scenario"]["cooperative"]["broker"]
    return {
        "summary": summary,
        "radius_m": r,
        "lossy": broker["loss_probability"] > 0 or name == "ex3_lossy",
        "cooperate_s": int(coop.sum()) * dt,
        "ramp_s": float(t[np.argmax(active)] - t[np.argmax(coop)]),
        "gaps": gaps,
        "tracking": {
            arm: _gap(log[f"V_WO_achieved_{arm}"], log[f"V_WO_sent_{arm}"], coop, dt, r) for arm in ARMS
        },
        "pair": pair,
        "one_twist": pair["agree"],
        "coop_agrees": gaps["sent"]["left"]["agree"] and gaps["sent"]["right"]["agree"],
        "safety_high": {
            arm: [r for r in summary["metrics"]["safety_during_cooperate"][arm] if r["max_activation"] >= 0.5]
            for arm in ARMS
        },
    }


def _manipulation(folder: Path) -> dict:
    """Q5's numbers of one mission-1 run during ``fixed_base_manipulation``: the vehicle's twist
    command ``nu`` (``[omega; v]``) and the arm's joint rates."""
    summary, log = _load(folder)
    manip = _phase(log, "fixed_base_manipulation")
    assert manip.any(), f"{folder.name}: the short run must reach fixed_base_manipulation"
    nu = log["nu"][manip]
    return {
        "max_vehicle_linear_m_s": float(np.sqrt((nu[:, LINEAR] ** 2).sum(axis=1)).max()),
        "max_vehicle_angular_rad_s": float(np.sqrt((nu[:, ANGULAR] ** 2).sum(axis=1)).max()),
        "max_joint_rate_rad_s": float(np.abs(log["qdot"][manip]).max()),
        "duration_s": int(manip.sum()) * summary["scenario"]["dt_s"],
    }


def _q4_cell(folder: Path) -> dict:
    """One Q4 cell from the log: touchdown is the first sample from the landing on with the hull's
    lowest point within the contact tolerance; misalignments in degrees."""
    summary, log = _load(folder)
    u = summary["scenario"]["uvms"]
    landing = _phase(log, "landing")
    names = [str(n) for n in log["phase_names"]]
    touching = (log["hull_clearance_m"] <= u["contact"]["tolerance_m"]) & (
        log["phase"] >= names.index("landing")
    )
    k0 = int(np.argmax(landing))
    cell = {
        "start_deg": math.degrees(float(log["misalignment_rad"][k0])),
        "landed": bool(touching.any()),
        "duration_s": summary["scenario"]["duration_s"],
    }
    if touching.any():
        k = int(np.argmax(touching))
        mis = float(log["misalignment_rad"][k])
        cell |= {
            "aligned": abs(mis) <= u["landing"]["aligned_tolerance_rad"],
            "time_s": float(log["t"][k] - log["t"][k0]),
            "misalignment_deg": math.degrees(mis),
        }
    else:
        cell |= {"aligned": False, "time_s": None, "misalignment_deg": None}
    return cell


def _assert_ramp_and_durations(got: dict, want: dict, phase_key: str, name: str) -> None:
    assert got[phase_key] == pytest.approx(want[phase_key], rel=REL), (name, phase_key)
    assert got["ramp_s"] == pytest.approx(want["ramp_s"], rel=REL, abs=1e-12), (name, "ramp_s")


# ---------------------------------------------------------------------------------- mission 2
def test_mission2_numbers_equal_the_logs(runs, results):
    ctx = mission2.numbers(runs)
    assert ctx["available"] and ctx["missing"] == []
    assert ctx["nominal"] is ctx["runs"]["ex2"] and ctx["stress"] is ctx["runs"]["ex2_stress"]
    assert ctx["nominal"]["what"] == "nominal" and ctx["stress"]["what"] == "stress"
    for name in ("ex2", "ex2_stress"):
        got, want = ctx["runs"][name], _bimanual(results / name, name)
        _passthrough(got, name, want["summary"])
        _assert_ramp_and_durations(got, want, "carry_s", name)
        for key in ("V_WO", "V_WO_right"):
            w = want["twist_gap"][key]
            # the angular and the linear parts differ here: a row mix-up cannot pass unseen
            assert not math.isclose(w["linear_m_s"], w["angular_rad_s"], rel_tol=1e-3), (name, key)
            _assert_close(got["twist_gap"][key], w, f"{name}.twist_gap.{key}")
        assert not math.isclose(
            want["twist_gap"]["V_WO"]["linear_m_s"],
            want["twist_gap"]["V_WO_right"]["linear_m_s"],
            rel_tol=1e-6,
        ), "the two tools' gaps differ: a tool mix-up cannot pass unseen"
        for key in (
            "radius_m",
            "tools_apart",
            "agree",
            "tool_distance_span_m",
            "tool_distance_mean_m",
            "safety_high",
        ):
            _assert_close(got[key], want[key], f"{name}.{key}")


def _after_carry(summary: dict, log: dict) -> None:
    """The last 20 samples become ``end``: the tool distance there jumps by 5 cm and the object twists
    by 1 m/s and 1 rad/s, none of which the carry's numbers may see."""
    names = [str(n) for n in log["phase_names"]]
    tail = slice(len(log["t"]) - 20, None)
    log["phase"][tail] = names.index("end")
    log["tool_distance_m"][tail] += 0.05
    for key in ("V_WO", "V_WO_right"):
        log[key][tail] += 1.0


def test_mission2_numbers_stop_at_the_end_of_carry(runs, results, tmp_path):
    _altered(results, tmp_path, "ex2", _after_carry)
    ctx = mission2.numbers(_runs_with(runs, tmp_path, ["ex2"]))
    got, want = ctx["runs"]["ex2"], _bimanual(tmp_path / "ex2", "ex2")
    for key in ("carry_s", "tool_distance_span_m", "tool_distance_mean_m", "tools_apart", "twist_gap"):
        _assert_close(got[key], want[key], f"ex2.{key}")
    assert got["tool_distance_span_m"] < 0.05 and got["tools_apart"]["linear_m_s"] < 1.0


def _m2_offsets(k_right: int, k_left: int):
    def change(summary: dict, log: dict) -> None:
        log["V_WO_right"][k_right, LINEAR] += [0.0, 0.0123, 0.0]
        log["V_WO"][k_left, ANGULAR] += [0.0, 0.0, 0.0456]
        m = summary["metrics"]
        m["joint_limit_margin_rad"] = {"left": 0.4321, "right": 0.8766}
        m["min_tool_height_m"] = {"left": 0.11111, "right": 0.22222}
        m["safety_during_carry"] = [
            {"task": "min_altitude_right", "row": "h", "max_activation": 0.75, "time_above_half_s": 0.42}
        ]

    return change


M2_GAPS = re.compile(
    r"left tool differs from it by at most (\S+) m/s and (\S+) rad/s, the one carried by the right tool by "
    r"(\S+) m/s and (\S+) rad/s"
)
M2_SAFETY = re.compile(
    r"margin to a datasheet limit over the run is (\S+) rad \(left\) and (\S+) rad \(right\); "
    r"the lowest tool heights are (\S+) m and (\S+) m"
)


def _matches_printed(text: str, value: float) -> bool:
    """``text`` (a plain decimal, two or more significant digits) is ``value`` rounded to its last digit."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    digits = len(text.replace(".", "").lstrip("0"))
    return digits >= 2 and abs(float(text) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


def _section_text(text: str, run: str) -> str:
    """The part of a mission section's text about one run (from its heading to the next one)."""
    start = text.index(f'<h3 id="m{2 if run.startswith("ex2") else 3}-{run}">')
    end = text.find("<h3 ", start + 1)
    return text[start : end if end > 0 else None]


def test_mission2_text_follows_altered_results(runs, results, tmp_path):
    log = _load(results / "ex2")[1]
    active = np.flatnonzero(_fully_active(log, ["A/object_pose"], _phase(log, "carry")))
    _altered(results, tmp_path, "ex2", _m2_offsets(int(active[len(active) // 2]), int(active[-3])))
    before = _section_text(_render("mission2.html.j2", "mission2", _section(mission2, runs)), "ex2")
    after = _section_text(
        _render("mission2.html.j2", "mission2", _section(mission2, _runs_with(runs, tmp_path, ["ex2"]))),
        "ex2",
    )
    want = _bimanual(tmp_path / "ex2", "ex2")
    gl, gr = want["twist_gap"]["V_WO"], want["twist_gap"]["V_WO_right"]
    expected = (
        f"{gl['linear_m_s']:.2e}",
        f"{gl['angular_rad_s']:.2e}",
        f"{gr['linear_m_s']:.2e}",
        f"{gr['angular_rad_s']:.2e}",
    )
    assert gr["linear_m_s"] >= 0.0123 - 1e-3 and gl["angular_rad_s"] >= 0.0456 - 1e-3
    old = M2_GAPS.search(before).groups()
    assert M2_GAPS.search(after).groups() == expected
    assert old[2] != expected[2] and old[1] != expected[1], "the altered slots changed"
    assert old[0] == expected[0] and old[3] == expected[3], "the slots not altered did not"
    assert M2_SAFETY.search(after).groups() == ("0.432", "0.877", "0.1111", "0.2222")
    assert M2_SAFETY.search(before).groups() != M2_SAFETY.search(after).groups()
    assert "<code>min_altitude_right</code> h (peak 0.75, 0.42 s above 0.5)" in after
    assert "No safety-task row reaches" in before and "No safety-task row reaches" not in after
    # the percentage to the digits the text prints (the template's precision may change)
    printed = re.search(r"do not agree \((\S+) % of the peak\): safety tasks act", after)
    assert not want["agree"] and printed, "the disagreement branch with safety tasks acting"
    assert _matches_printed(printed.group(1), 100 * max(gl["relative"], gr["relative"]))


# ---------------------------------------------------------------------------------- mission 3
def _m3_active_rows(log: dict) -> np.ndarray:
    coop = _phase(log, "cooperate")
    return np.flatnonzero(_fully_active(log, [f"A/{a}/object_pose" for a in ARMS], coop))


def _m3_offsets(k_sent: int, k_noncoop: int, k_pair: int):
    """Known changes of one agent's series each, at fully active cooperate rows: the right agent's sent
    twist gets +0.0234 m/s in v_z, the left agent's non-cooperative twist +0.0345 m/s in v_x, the
    left agent's achieved twist +0.0567 rad/s in omega_x (the symmetric nominal run's agents then differ)."""

    def change(summary: dict, log: dict) -> None:
        log["V_WO_sent_right"][k_sent, LINEAR] += [0.0, 0.0, 0.0234]
        log["V_WO_noncoop_left"][k_noncoop, LINEAR] += [0.0345, 0.0, 0.0]
        log["V_WO_achieved_left"][k_pair, ANGULAR] += [0.0567, 0.0, 0.0]

    return change


def _alter_ex3(results: Path, tmp: Path) -> None:
    k = _m3_active_rows(_load(results / "ex3")[1])
    _altered(results, tmp, "ex3", _m3_offsets(int(k[5]), int(k[-5]), int(k[len(k) // 2])))


def test_mission3_numbers_equal_the_logs(runs, results, tmp_path):
    """ex3 and ex3_lossy as run, then ex3 with each agent's series changed by a known amount (the
    nominal run is symmetric: its agents' numbers agree to 1e-12, and an agent mix-up hides there)."""
    _alter_ex3(results, tmp_path / "altered")
    for label, source, every in (("as run", results, runs), ("altered", tmp_path / "altered", None)):
        if every is None:
            every = _runs_with(runs, source, ["ex3"])
        ctx = mission3.numbers(every)
        assert ctx["available"] and ctx["missing"] == ["ex3_stress"]
        assert set(ctx["runs"]) == {"ex3", "ex3_lossy"}
        _check_mission3(
            ctx, {"ex3": source / "ex3", "ex3_lossy": results / "ex3_lossy"}, distinct=label == "altered"
        )


def _check_mission3(ctx: dict, folders: dict, distinct: bool) -> None:
    rows = {r[0]: r for r in ctx["twists_table"].rows}
    header = ctx["twists_table"].header
    assert header[1] == "desired peak" and all(h.endswith("- desired") for h in header[2:])
    for name, folder in folders.items():
        got, want = ctx["runs"][name], _cooperative(folder, name)
        _passthrough(got, name, want["summary"])
        assert got["what"] == mission3.WHAT[name] and got["lossy"] is want["lossy"]
        _assert_ramp_and_durations(got, want, "cooperate_s", name)
        for stage, per_arm in want["gaps"].items():
            a, b = per_arm["left"], per_arm["right"]
            assert not math.isclose(a["linear_m_s"], a["angular_rad_s"], rel_tol=1e-3), (name, stage)
            if distinct and name == "ex3":
                assert not all(
                    math.isclose(a[k], b[k], rel_tol=1e-3) for k in ("linear_m_s", "angular_rad_s")
                ), (name, stage)
            _assert_close(got["gaps"][stage], per_arm, f"{name}.gaps.{stage}")
        if distinct and name == "ex3":
            t = want["tracking"]
            assert not math.isclose(t["left"]["linear_m_s"], t["right"]["linear_m_s"], rel_tol=1e-3)
        for key in ("radius_m", "tracking", "pair", "one_twist", "coop_agrees", "safety_high"):
            _assert_close(got[key], want[key], f"{name}.{key}")
        # the table: per run and agent, the desired peak [m/s], then "linear m/s; angular rad/s" per stage
        for arm in ARMS:
            row = rows[f"{name}, {arm}"]
            assert row[1] == f"{want['gaps']['sent'][arm]['peak_linear_m_s']:.3g} m/s"
            for cell, stage in zip(row[2:], ("noncoop", "sent", "achieved"), strict=True):
                g = want["gaps"][stage][arm]
                assert cell == f"{g['linear_m_s']:.2e} m/s; {g['angular_rad_s']:.2e} rad/s", (
                    name,
                    arm,
                    stage,
                )


M3_TWISTS = re.compile(
    r"departs? from the desired one by up to (\S+) m/s \(left\) and (\S+) m/s \(right\), "
    r"the feasible twists the broker sent by (\S+) m/s and (\S+) m/s"
)
M3_PAIR = re.compile(
    r"differs between them by at most (\S+) m/s and (\S+) rad/s .*?as a grasp point's speed, a difference "
    r"of (\S+) m/s against (\S+) m/s"
)
M3_TRACKING = re.compile(r"achieved its sent twist within (\S+) m/s \(left\) and (\S+) m/s \(right\)")
M3_LINK = re.compile(
    r"reply of the left agent was at most (\S+) s old, of the right one (\S+) s; their replies were older "
    r"than the timeout for (\S+) s and (\S+) s"
)


def _lossy_link(summary: dict, log: dict) -> None:
    link = summary["metrics"]["link"]
    link["left"].update(max_age_s=0.123, timed_out_s=0.78)
    link["right"].update(max_age_s=0.456, timed_out_s=0.91)


def test_mission3_text_follows_altered_results(runs, results, tmp_path):
    _alter_ex3(results, tmp_path)
    _altered(results, tmp_path, "ex3_lossy", _lossy_link)
    text = _render("mission3.html.j2", "mission3", _section(mission3, runs))
    before, lossy_before = _section_text(text, "ex3"), _section_text(text, "ex3_lossy")
    text = _render(
        "mission3.html.j2", "mission3", _section(mission3, _runs_with(runs, tmp_path, ["ex3", "ex3_lossy"]))
    )
    after, lossy_after = _section_text(text, "ex3"), _section_text(text, "ex3_lossy")
    want = _cooperative(tmp_path / "ex3", "ex3")
    gn, gs = want["gaps"]["noncoop"], want["gaps"]["sent"]
    expected = tuple(
        f"{x:.2e}"
        for x in (
            gn["left"]["linear_m_s"],
            gn["right"]["linear_m_s"],
            gs["left"]["linear_m_s"],
            gs["right"]["linear_m_s"],
        )
    )
    old = M3_TWISTS.search(before).groups()
    assert M3_TWISTS.search(after).groups() == expected
    assert (old[0], old[3]) != (expected[0], expected[3]) and (old[1], old[2]) == (expected[1], expected[2])
    p = want["pair"]
    pair = (
        f"{p['linear_m_s']:.2e}",
        f"{p['angular_rad_s']:.2e}",
        f"{p['point_speed_m_s']:.2e}",
        f"{p['peak_point_speed_m_s']:.3g}",
    )
    assert M3_PAIR.search(after).groups() == pair and M3_PAIR.search(before).groups()[1] != pair[1]
    tracking = tuple(f"{want['tracking'][a]['linear_m_s']:.2e}" for a in ARMS)
    assert M3_TRACKING.search(after).groups() == tracking
    assert M3_TRACKING.search(before).groups()[1] != tracking[1]
    assert M3_LINK.search(lossy_after).groups() == ("0.123", "0.456", "0.78", "0.91")
    assert M3_LINK.search(lossy_before).groups() != ("0.123", "0.456", "0.78", "0.91")


# ---------------------------------------------------------------------------------- mission 1
def _vehicle_commands(summary: dict, log: dict) -> None:
    """During manipulation the vehicle's twist command, frozen at zero, gets a 0.05 m/s linear sample
    (v = [0.03, 0, 0.04]) and a 0.007 rad/s angular one; one arm joint rate becomes -0.987 rad/s."""
    manip = np.flatnonzero(_phase(log, "fixed_base_manipulation"))
    log["nu"][manip[3], LINEAR] = [0.03, 0.0, 0.04]
    log["nu"][manip[-3], ANGULAR] = [0.0, 0.0, 0.007]
    log["qdot"][manip[5], 2] = -0.987


def _nominal_metrics(summary: dict, log: dict) -> None:
    m = summary["metrics"]
    m["min_true_altitude_m"] = 7.654
    m["manipulation"]["current_on_fraction"] = 0.42
    m["landing"]["touchdown_t_s"] = 1.2345


def _q4_misaligned(summary: dict, log: dict) -> None:
    summary["metrics"]["landing"]["landed_misalignment_deg"] = 1.111


def test_mission1_numbers_equal_the_logs(runs, results, tmp_path):
    _altered(results, tmp_path, "ex1_q5_lab", _vehicle_commands)
    ctx = mission1.numbers(_runs_with(runs, tmp_path, ["ex1_q5_lab"]))
    assert ctx["available"]
    summary, log = _load(results / "ex1")
    _passthrough(ctx["nominal"], "ex1", summary)
    c = summary["scenario"]["uvms"]["contact"]
    # [m/s] = [-] x [N] / [N s/m]
    assert ctx["friction_speed_m_s"] == pytest.approx(
        c["friction_coefficient"] * c["submerged_weight_n"] / c["linear_drag_n_s_m"], rel=REL
    )
    never = sorted(k[2:] for k in log if k.startswith("A/") and not np.nanmax(log[k]) > 0.0)
    assert ctx["never_active"] == never and never and len(never) < sum(k.startswith("A/") for k in log)
    _assert_close(ctx["nominal"]["manipulation"], _manipulation(results / "ex1"), "ex1.manipulation")
    # Q5 from the altered copy: the frozen vehicle's zero commands made distinct by a known amount
    q5 = ctx["q5"]
    _passthrough(q5, "ex1_q5_lab", _load(tmp_path / "ex1_q5_lab")[0])
    want = _manipulation(tmp_path / "ex1_q5_lab")
    assert want["max_vehicle_linear_m_s"] == pytest.approx(0.05, rel=1e-12)
    assert want["max_vehicle_angular_rad_s"] == pytest.approx(0.007, rel=1e-12)
    _assert_close(q5["manipulation"], want, "ex1_q5_lab.manipulation")
    # Q4: each cell against its own log, by variant, gain and heading; absent cells None
    q4 = ctx["q4"]
    assert q4["headings"] == [h for h, _ in Q4_HEADINGS]
    cells = {
        (r["variant"], r["gain"], h): c
        for r in q4["rows"]
        for h, c in zip(q4["headings"], r["cells"], strict=True)
    }
    assert set(cells) == set(Q4_RUNS)
    for key, cell in cells.items():
        if key not in Q4_CELLS:
            assert cell is None, key
            continue
        want = _q4_cell(results / Q4_RUNS[key])
        for field in ("landed", "aligned", "duration_s"):
            assert cell[field] == want[field], (key, field)
        for field in ("start_deg", "time_s", "misalignment_deg"):
            if want[field] is None:
                assert cell[field] is None, (key, field)
            else:
                assert cell[field] == pytest.approx(want[field], rel=DEG_REL, abs=1e-12), (key, field)
    assert [cells[k]["landed"] and cells[k]["aligned"] for k in Q4_CELLS] == [True, False, False]
    assert cells[("lab", 0.001, "h0")]["landed"], "the lab's landing touches down, misaligned"
    for variant, s in q4["summary"].items():
        mine = [_q4_cell(results / Q4_RUNS[k]) for k in Q4_CELLS if k[0] == variant]
        landed = [c for c in mine if c["landed"]]
        assert s == {
            "runs": len(mine),
            "landed": len(landed),
            "aligned": sum(c["aligned"] for c in landed),
            "max_abs_misalignment_deg": s["max_abs_misalignment_deg"],
        }, variant
        if landed:
            assert s["max_abs_misalignment_deg"] == pytest.approx(
                max(abs(c["misalignment_deg"]) for c in landed), rel=DEG_REL
            )
        else:
            assert s["max_abs_misalignment_deg"] is None
    # Q6: the run with the workspace task in "with", the one without in "without"
    for which, name in (("with", "ex1_q6_workspace"), ("without", "ex1_q6_no_workspace")):
        _passthrough(ctx["q6"][which], name, _load(results / name)[0])
    assert ctx["safety"] == {} and ctx["dropout"]["runs"] == []


M1_Q5 = re.compile(
    r"vehicle's twist command stays at most (\S+) m/s and (\S+) rad/s, "
    r"the arm's joint rates reach (\S+) rad/s"
)


def test_mission1_text_follows_altered_results(runs, results, tmp_path):
    for name, change in (("ex1_q5_lab", _vehicle_commands), ("ex1", _nominal_metrics)):
        _altered(results, tmp_path, name, change)
    gf = Q4_RUNS[("gate_floor", 1.0, "h0")]
    _altered(results, tmp_path, gf, _q4_misaligned)
    before = _render("mission1.html.j2", "mission1", _section(mission1, runs))
    after = _render(
        "mission1.html.j2",
        "mission1",
        _section(mission1, _runs_with(runs, tmp_path, ["ex1", "ex1_q5_lab", gf])),
    )
    want = _manipulation(tmp_path / "ex1_q5_lab")
    expected = (
        f"{want['max_vehicle_linear_m_s']:.2e}",
        f"{want['max_vehicle_angular_rad_s']:.2e}",
        f"{want['max_joint_rate_rad_s']:.3g}",
    )
    assert expected[:2] == ("5.00e-02", "7.00e-03")
    assert M1_Q5.search(after).groups() == expected
    old = M1_Q5.search(before).groups()
    assert old[0] != expected[0] and old[1] != expected[1]
    assert "stays at or above 7.65 m" in after and "stays at or above 7.65 m" not in before
    assert "current on in 42 % of the manipulation" in after and "42 %" not in before
    assert "from touchdown at 1.23 s" in after and "from touchdown at 1.23 s" not in before
    time_s = _load(results / gf)[0]["metrics"]["landing"]["time_to_land_s"]
    cell = f"<b>1.11 deg, {time_s:.3g} s</b>"
    assert cell in after and cell not in before
    # Q4's sentence over the table: counts per landing, the worst touchdown from the (altered) cells
    lab = _q4_cell(results / Q4_RUNS[("lab", 0.001, "h0")])
    assert (
        f"{mission1.LANDING_NAMES['lab']}: touched down in 1 of 1 runs, aligned in 0 (worst touchdown "
        f"misalignment {abs(lab['misalignment_deg']):.3g} deg)"
    ) in after
    worst = (
        f"{mission1.LANDING_NAMES['gate_floor']}: touched down in 1 of 1 runs, aligned in 1 "
        "(worst touchdown misalignment "
    )
    assert worst + "1.11 deg)" in after and worst + "1.11 deg)" not in before
    assert f"{mission1.LANDING_NAMES['gate']}: touched down in 0 of 1 runs, aligned in 0;" in after


# ---------------------------------------------------------------------------------- task tables' units
def _expected_task_cells(cfg: dict, names: dict) -> dict[str, list[str]]:
    """Per task name, the "label [unit] value" entries its row must hold, from the scenario section's
    field names (``_1_s``, ``_m``, ``_rad``, ``_m_s``, ``_rad_s``)."""

    def v(x):
        return f"{float(x):.6g}"

    out = {}
    for task, (section, kind) in names.items():
        c = cfg[section]
        if kind == "pose":
            out[task] = [
                f"gain [1/s] {v(c['gain_1_s'])}",
                f"saturation [m/s] {v(c['max_linear_m_s'])}",
                f"saturation [rad/s] {v(c['max_angular_rad_s'])}",
            ]
        elif kind == "joint_limits":
            out[task] = [
                f"gain [1/s] {v(c['gain_1_s'])}",
                f"buffer [rad] {v(c['buffer_rad'])}",
                f"aim beyond the buffer [rad] {v(c['aim_beyond_rad'])}",
                f"saturation [rad/s] {v(c['max_rate_rad_s'])}",
            ]
        elif kind == "min_altitude":
            out[task] = [
                f"gain [1/s] {v(c['gain_1_s'])}",
                f"threshold [m] {v(c['h_min_m'])}",
                f"buffer [m] {v(c['buffer_m'])}",
                f"aim beyond the buffer [m] {v(c['aim_beyond_m'])}",
                f"saturation [m/s] {v(c['max_speed_m_s'])}",
            ]
        elif kind == "workspace":
            out[task] = [
                f"gain [1/s] {v(c['gain_1_s'])}",
                f"threshold [m] {v(c['max_distance_m'])}",
                f"buffer [m] {v(c['buffer_m'])}",
                f"saturation [m/s] {v(c['max_speed_m_s'])}",
            ]
        elif kind == "horizontal_attitude":
            out[task] = [
                f"gain [1/s] {v(c['gain_1_s'])}",
                f"threshold [rad] {v(c['max_rad'])}",
                f"buffer [rad] {v(c['buffer_rad'])}",
                f"saturation [rad/s] {v(c['max_rate_rad_s'])}",
            ]
    return out


CELL_TASKS = {
    "mission2": {
        "object_pose": ("object_pose", "pose"),
        "tool_pose_left": ("tool_pose", "pose"),
        "joint_limits_right": ("joint_limits", "joint_limits"),
        "min_altitude_left": ("min_altitude", "min_altitude"),
    },
    "mission3": {
        "object_pose": ("object_pose", "pose"),
        "tool_pose": ("tool_pose", "pose"),
        "joint_limits": ("joint_limits", "joint_limits"),
        "min_altitude": ("min_altitude", "min_altitude"),
    },
}
UVMS_TASKS = {
    "joint_limits": ("joint_limits", "joint_limits"),
    "min_altitude": ("min_altitude", "min_altitude"),
    "horizontal_attitude": ("horizontal_attitude", "horizontal_attitude"),
}
UVMS_WORKSPACE = {"workspace": ("workspace", "workspace")}


def _task_cells(table) -> dict[str, list[str]]:
    return {row[0]: row[4].split("; ") if row[4] else [] for row in table.rows}


def test_task_tables_put_each_number_under_its_unit(runs):
    """Each task's numbers with the unit its scenario field names (0.2 m/s and 0.5 rad/s saturations:
    swapped units print the other number)."""
    for key, module, name in (("mission2", mission2, "ex2"), ("mission3", mission3, "ex3")):
        cells = _task_cells(module.numbers(runs)["tasks"])
        cfg = runs[name].summary["scenario"]["cell"]
        assert cfg["object_pose"]["max_linear_m_s"] != cfg["object_pose"]["max_angular_rad_s"]
        for task, want in _expected_task_cells(cfg, CELL_TASKS[key]).items():
            assert cells[task] == want, (key, task, cells[task])
    cells = _task_cells(mission1.numbers(runs)["tasks"])
    for task, want in _expected_task_cells(runs["ex1"].summary["scenario"]["uvms"], UVMS_TASKS).items():
        assert cells[task] == want, ("mission1", task, cells[task])


def test_mission1_workspace_buffer_is_in_metres(runs):
    """The workspace task's limit and buffer in metres (the table once printed its buffer in rad)."""
    cells = _task_cells(mission1.numbers(runs)["tasks"])
    for task, want in _expected_task_cells(runs["ex1"].summary["scenario"]["uvms"], UVMS_WORKSPACE).items():
        assert cells[task] == want, ("mission1", task, cells[task])


# ---------------------------------------------------------------------------------- kinematic vs dynamic
# No numbers function: the sections print their comparison tables (and mission 2/3's "hides" sentence)
# straight from the two runs' summaries. A dynamic run of the cell costs ~30 s even for 1 s simulated,
# so the dynamic side is the kinematic run's summary with a ``dynamics`` part of known values injected
# (and its shared numbers moved by known amounts): what is checked is which run, key and unit each cell
# reads, not the dynamic plant.
CELL_DYNAMICS = {
    "max_tracking_error_rad": 0.00276390684769634,
    "max_torque_use": 0.6224262831736913,
    "internal_wrench": {"phase": "carry", "finite": True, "max_force_N": 3.4567, "max_torque_N_m": 0.04321},
    "object_final_error_m": 0.0123456,
    "effort_limit_N_m": [87.0] * 4 + [12.0] * 3,
}
UVMS_DYNAMICS = {
    "max_thrust_use": 0.8284182483883736,
    "thrust_saturated_steps": 3,
    "max_torque_use": 0.20846840873405637,
    "landed": {
        "contact_force_mean_n": 91.7,
        "contact_force_min_n": 85.2,
        "contact_force_max_n": 99.4,
        "max_depth_in_terrain_m": 0.0042,
        "from_rest": {"vehicle_position_change_m": 0.0031, "vehicle_rotation_change_deg": 0.27},
    },
}


def _dynamic_twin(run: Run, name: str, dyn: dict, changes: dict) -> Run:
    """A Run named ``name`` whose summary is ``run``'s with ``metrics.dynamics = dyn`` and each dotted
    metrics path of ``changes`` set."""
    summary = copy.deepcopy(run.summary)
    summary["metrics"]["dynamics"] = copy.deepcopy(dyn)
    summary["run"]["real_time_factor"] = 0.0321
    for path, value in changes.items():
        *parents, leaf = path.split(".")
        d = summary["metrics"]
        for p in parents:
            d = d[p]
        d[leaf] = value
    return Run(name, run.path, summary)


def _g3(x) -> str:
    return f"{x:.3g}"


def test_cell_dynamics_tables_quote_each_run_in_its_unit(runs):
    for mission, (kin_name, dyn_name, phase) in dynamics.PAIRS.items():
        kin = runs[kin_name]
        drift = "rigid_grasp.max_drift_m" if mission == "mission2" else "relative_pose_drift.cooperate_max_m"
        dyn = _dynamic_twin(kin, dyn_name, CELL_DYNAMICS, {drift: 0.000777})
        table = dynamics.comparison_table(mission, kin, dyn, phase)
        assert table.header == ("", kin_name, dyn_name)
        k, d = kin.metrics, CELL_DYNAMICS
        k_drift = (
            k["rigid_grasp"]["max_drift_m"]
            if mission == "mission2"
            else k["relative_pose_drift"]["cooperate_max_m"]
        )
        want = {  # label: (kinematic cell, dynamic cell); [mm] cells from metres x 1e3
            "object final error [mm]": (
                _g3(1e3 * k["object_final_error_m"]),
                _g3(1e3 * d["object_final_error_m"]),
            ),
            f"tools' relative pose change in {phase} [mm]": (_g3(1e3 * k_drift), _g3(1e3 * 0.000777)),
            "largest joint tracking error [rad]": (
                "0 (by construction)",
                f"{d['max_tracking_error_rad']:.2e}",
            ),
            "largest torque / effort limit [-]": ("not modelled", f"{d['max_torque_use']:.3f}"),
            f"largest internal force in {phase} [N]": (
                "not modelled",
                _g3(d["internal_wrench"]["max_force_N"]),
            ),
            f"largest internal torque in {phase} [N m]": (
                "not modelled",
                _g3(d["internal_wrench"]["max_torque_N_m"]),
            ),
            "real-time factor of the loop [-]": (_g3(kin.summary["run"]["real_time_factor"]), _g3(0.0321)),
        }
        assert {r[0]: r[1:] for r in table.rows} == want, mission
        hides = dynamics.hides(kin, dyn, phase)
        mass = kin.summary["scenario"]["cell"]["plant"]["object_mass_kg"]
        assert f"relative-pose drift of {1e3 * k_drift:.3g} mm in {phase}" in hides
        assert f"up to {d['max_tracking_error_rad']:.2g} rad behind" in hides
        assert f"up to {100 * d['max_torque_use']:.0f} % of a joint's torque limit" in hides
        assert (
            f"the {mass:g} kg bar with up to {d['internal_wrench']['max_force_N']:.2g} N and "
            f"{d['internal_wrench']['max_torque_N_m']:.2g} N m"
        ) in hides


def test_uvms_dynamics_table_quotes_each_run_in_its_unit(runs):
    kin = runs["ex1"]
    dyn = _dynamic_twin(
        kin,
        "ex1_dynamic",
        UVMS_DYNAMICS,
        {
            "landing.touchdown_t_s": 12.5,
            "landing.landed_misalignment_deg": 0.345,
            "landed.vehicle_position_change_m": 0.0061,
            "landed.vehicle_rotation_change_deg": 0.21,
            "tool_final_distance_m": 0.0071,
        },
    )
    table = uvms_dynamics.comparison_table(kin, dyn)
    assert table.header[1].startswith("ex1 ") and table.header[2].startswith("ex1_dynamic ")
    rows = {r[0]: r[1:] for r in table.rows}

    def value(run, path):
        v = run.metrics
        for key in path.split("."):
            if not isinstance(v, dict) or key not in v:
                return None
            v = v[key]
        return v

    def text(v, unit=""):
        if v is None:
            return "-"
        return ("yes" if v else "no") if isinstance(v, bool) else f"{v:.3g}{unit}"

    unit_of = {"_m": "m", "_deg": "deg", "_s": "s", "_n": "N"}

    def unit(path):
        return next(u for suffix, u in unit_of.items() if path.endswith(suffix))

    single = {  # label: the metrics path it quotes; the label's unit is the key's suffix
        "touchdown [s]": "landing.touchdown_t_s",
        "misalignment at touchdown [deg]": "landing.landed_misalignment_deg",
        "hull clearance at the landing's end [m]": "landing.hull_clearance_at_landing_end_m",
        "joints within limits": "joint_limits_respected",
        "deepest hull point in the seabed [m]": "dynamics.landed.max_depth_in_terrain_m",
    }
    pairs = {  # label: (metres path, degrees path), each value followed by its key's unit
        "vehicle motion from touchdown": (
            "landed.vehicle_position_change_m",
            "landed.vehicle_rotation_change_deg",
        ),
        "vehicle motion from rest": (
            "dynamics.landed.from_rest.vehicle_position_change_m",
            "dynamics.landed.from_rest.vehicle_rotation_change_deg",
        ),
        "vehicle motion in manipulation": (
            "manipulation.vehicle_position_change_m",
            "manipulation.vehicle_rotation_change_deg",
        ),
        "tool at the end: distance, axis from down": ("tool_final_distance_m", "tool_final_axis_angle_deg"),
    }
    for label, path in single.items():
        if label.endswith("]"):
            assert unit(path) == label[label.rfind("[") + 1 : -1], (label, path)
        assert rows[label] == (text(value(kin, path)), text(value(dyn, path))), label
    for label, (a, b) in pairs.items():
        want = tuple(
            "-"
            if value(r, a) is None
            else f"{text(value(r, a), ' ' + unit(a))}, {text(value(r, b), ' ' + unit(b))}"
            for r in (kin, dyn)
        )
        assert rows[label] == want, label
    for label in ("touchdown [s]", "misalignment at touchdown [deg]", "vehicle motion from touchdown"):
        assert rows[label][0] != rows[label][1], f"{label}: the two runs differ here"
    d = UVMS_DYNAMICS
    assert rows["largest thrust, arm torque / limit [-]"] == (
        "-",
        f"{d['max_thrust_use']:.3g}, {d['max_torque_use']:.3g}",
    )
    landed = d["landed"]
    assert rows["contact force at rest: mean, min-max [N]"] == (
        "-",
        f"{landed['contact_force_mean_n']:.3g}, "
        f"{landed['contact_force_min_n']:.3g}-{landed['contact_force_max_n']:.3g}",
    )
    assert rows["real-time factor"] == (_g3(kin.summary["run"]["real_time_factor"]), _g3(0.0321))
    assert set(rows) == set(single) | set(pairs) | {
        "largest thrust, arm torque / limit [-]",
        "contact force at rest: mean, min-max [N]",
        "real-time factor",
    }
