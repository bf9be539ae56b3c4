"""Issue 23 item 5: one palette defined once. Every figure function of the report, called on runs whose
scenario, hierarchy and task objects are the real ones (the diagrams built from the scenarios) and
whose logs are synthetic (any key the figure asks for, with the shape it expects: colours do not
depend on the numbers), draws every line, patch and collection in a colour of ``PALETTE`` or one of
the named greys of ``NEUTRALS`` (thresholds, buffers, switches, shading); and the same arm, agent,
task, gain, waypoint or world has the same colour in every figure it appears in."""

from __future__ import annotations

import dataclasses
import inspect
import re
from pathlib import Path

import matplotlib as mpl
import numpy as np
import pytest
from cycler import cycler
from matplotlib.colors import to_rgb

from report import dynamics, mission1, mission2, mission3, uvms_dynamics
from report import figures as F
from report.ex1_runs import Q4_GAINS, Q4_HEADINGS, Q4_RUNS, Q4_VARIANTS
from report.results import Run

ROOT = Path(__file__).resolve().parents[1]
N = 120
"""Samples of a synthetic log."""
PHASES = ("navigation", "landing", "fixed_base_manipulation", "carry", "cooperate")
"""The actions of a synthetic log, in consecutive blocks (each figure picks the one it plots)."""
ONE_D = re.compile(
    r"^(t|horizontal_attitude_rad|altitude_m|true_altitude_m|misalignment_rad|predicted_clearance_m|"
    r"hull_clearance_m|in_contact|tool_goal_distance_m|workspace_distance_m|altitude_stale|"
    r"tool_distance_m|rigid_error_m|rigid_error_rad|tool_height_\w+_m|broker_age_s_\w+|speed_\w+)$"
)
"""Log keys holding one number per sample; every other key (but the poses) seven."""
MODULES = (mission1, mission2, mission3, dynamics, uvms_dynamics)
ALLOWED = {to_rgb(c) for c in (*F.PALETTE.values(), *F.NEUTRALS.values())}
CYCLE_SENTINEL = "#010203"
"""matplotlib's colour cycle while the figures are drawn: a line or patch left to the cycle gets this
colour, which no palette entry has (tab10's first colours are palette entries too)."""
LITERAL = re.compile(
    r"""tab:[a-z]+|["']#[0-9a-fA-F]{3,8}["']|(?:face|edge)?colou?r\s*=\s*["']|["'][rgbcmykw](?:--|-\.|[-.:*+^o])["']"""
)
"""A colour written in a report module instead of taken from ``figures.py``: a ``tab:`` name, a hex
string, a keyword ``color="..."`` or a format string with a colour letter (``"k*"``)."""


class SyntheticLog(dict):
    """Any key: a smooth array of the shape the figures index (created when first asked for)."""

    def __missing__(self, key):
        t = np.linspace(0.0, 10.0, N)
        if key == "t":
            v = t
        elif key == "phase":
            v = np.minimum(np.arange(N) * len(PHASES) // N, len(PHASES) - 1)
        elif key == "phase_names":
            v = np.array(PHASES)
        elif key == "X_WV":
            v = np.tile(np.eye(4), (N, 1, 1))
            v[:, 0, 3], v[:, 1, 3], v[:, 2, 3] = np.cos(t), np.sin(t), -t / 10
        elif key == "p_nodule":
            v = np.tile([1.0, 2.0, -3.0], (N, 1))
        elif key == "altitude_stale":
            v = (t > 3) & (t < 5)
        elif ONE_D.match(key):
            v = 0.5 + 0.4 * np.sin(t + len(key))
        else:
            v = 0.5 + 0.4 * np.sin(t[:, None] + np.arange(7)[None, :] + len(key))
        self[key] = v
        return v

    def __contains__(self, key) -> bool:
        return True


@pytest.fixture(scope="module")
def sims():
    from diagrams.run import build
    from diagrams.scenario import load_scenario

    out = {}
    for name in ("ex1", "ex2", "ex3"):
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        scenario.recording.meshcat_recording = False
        out[name] = build(scenario)
    return out


def _run(name: str, sim) -> Run:
    summary = {
        "scenario": dataclasses.asdict(sim.scenario),
        "switches": [{"t_s": 2.0 * (i + 1), "to": p} for i, p in enumerate(PHASES[1:])],
        "metrics": {
            "switch_times_s": {"landing": 2.0},
            "landed": {"from_t_s": 4.0},
            "dynamics": {"effort_limit_N_m": [87.0] * 4 + [12.0] * 3},
        },
    }
    run = Run(name, ROOT, summary, _log=SyntheticLog())
    run.__dict__["sim"] = sim  # the real diagram: its hierarchy and task objects
    return run


@pytest.fixture(scope="module")
def figures(sims) -> dict[str, F.Figure]:
    """Every figure function of the report, by name (each called on the runs it takes)."""
    ex1, ex2, ex3 = (_run(n, sims[n]) for n in ("ex1", "ex2", "ex3"))
    q4 = {Q4_RUNS[(v, g, Q4_HEADINGS[0][0])]: ex1 for v in Q4_VARIANTS for _, g in Q4_GAINS}
    q6 = {name: ex1 for name, *_ in mission1.Q5_Q6_RUNS}
    dyn = _run("ex1_dynamic", sims["ex1"])
    with mpl.rc_context({"axes.prop_cycle": cycler(color=[CYCLE_SENTINEL])}):
        return _all_figures(ex1, ex2, ex3, q4, q6, dyn)


def _all_figures(ex1, ex2, ex3, q4, q6, dyn) -> dict[str, F.Figure]:
    return {
        "mission1.navigation_figure": mission1.navigation_figure(ex1),
        "mission1.activations_figure": mission1.activations_figure(ex1),
        "mission1.q4_figure": mission1.q4_figure(q4),
        "mission1.safety_figure": mission1.safety_figure(ex1, ex1),
        "mission1.landing_figure": mission1.landing_figure(ex1),
        "mission1.q5_figure": mission1.q5_figure(ex1),
        "mission1.q6_figure": mission1.q6_figure(q6),
        "mission1.dropout_figure": mission1.dropout_figure([ex1, ex1]),
        "mission2.joints_figure": mission2.joints_figure(ex2),
        "mission2.activations_figure": mission2.activations_figure(ex2),
        "mission2.heights_figure": mission2.heights_figure(ex2),
        "mission2.twists_figure": mission2.twists_figure(ex2),
        "mission2.grasp_figure": mission2.grasp_figure(ex2),
        "mission2.joint_limit_curve_figure": mission2.joint_limit_curve_figure(ex2),
        "mission3.policy_twists_figure": mission3.policy_twists_figure(ex3),
        "mission3.activations_figure": mission3.activations_figure(ex3),
        "mission3.link_figure": mission3.link_figure(ex3),
        "dynamics.dynamics_figure": dynamics.dynamics_figure(ex2),
        "uvms_dynamics.trajectories_figure": uvms_dynamics.trajectories_figure(ex1, dyn),
        "uvms_dynamics.landed_motion_figure": uvms_dynamics.landed_motion_figure(ex1, dyn),
    }


def _drawn(fig) -> list[tuple[str, tuple, str]]:
    """(what, rgb, label) of every line, patch and collection of the figure's axes (legends and the
    axes' background apart)."""
    out = []
    for ax in fig.get_axes():
        title = ax.get_title(loc="left")
        for ln in ax.get_lines():
            out.append(("line", to_rgb(ln.get_color()), ln.get_label(), title))
            if ln.get_marker() not in ("None", None, ""):
                out.append(("marker", to_rgb(ln.get_markerfacecolor()), ln.get_label(), title))
        for p in ax.patches:
            out.append(("patch", to_rgb(p.get_facecolor()), p.get_label(), title))
        for c in ax.collections:
            out.extend(("collection", to_rgb(rgba), c.get_label(), title) for rgba in c.get_facecolor())
            out.extend(("collection edge", to_rgb(rgba), c.get_label(), title) for rgba in c.get_edgecolor())
    return out


def test_every_figure_function_is_checked(figures):
    """A new ``*_figure`` in a report module without an entry above fails here."""
    defined = {
        f"{m.__name__.split('.')[-1]}.{name}"
        for m in MODULES
        for name, fn in inspect.getmembers(m, inspect.isfunction)
        if name.endswith("_figure") and fn.__module__ == m.__name__
    }
    assert defined == set(figures)


def test_no_report_module_writes_a_colour_of_its_own():
    """Colours are named in ``figures.py`` only (a literal equal to a palette value, such as
    ``"tab:red"``, passes the drawn-colour check below: this one catches it)."""
    bad = [
        f"{path.name}:{i}: {line.strip()}"
        for path in sorted((ROOT / "report").glob("*.py"))
        if path.name != "figures.py"
        for i, line in enumerate(path.read_text().splitlines(), 1)
        if LITERAL.search(line)
    ]
    assert not bad, bad


def test_every_colour_comes_from_the_palette(figures):
    bad = [
        f"{key}: {what} {label!r} ({title}) in {rgb}"
        for key, fig in figures.items()
        for what, rgb, label, title in _drawn(fig)
        if rgb not in ALLOWED
    ]
    assert not bad, bad


NAMED = (
    (re.compile(r"^(left|right) (arm|agent)$"), lambda m: m[1]),
    (re.compile(r"^tool (left|right)$"), lambda m: m[1]),
    (re.compile(r"^carried by the (left|right) tool$"), lambda m: m[1]),
    (re.compile(r"^gain ([0-9.]+) 1/s$"), lambda m: f"gain_{m[1]}"),
    (re.compile(r"^(lab's|far) waypoint"), lambda m: {"lab's": "lab_waypoint", "far": "far_waypoint"}[m[1]]),
    (re.compile(r"^A (\w+) \[-\]$"), lambda m: m[1]),
    (re.compile(r"^(\w+) activation \[-\]$"), lambda m: m[1]),
    (re.compile(r"^ex1_dynamic$"), lambda m: "dynamic"),
    (re.compile(r"^ex1$"), lambda m: "kinematic"),
    (re.compile(r"^(left|right) (q[1-7])$"), lambda m: m[2]),
)
"""Legend labels that name an arm, agent, task, gain, waypoint, world or joint, and that name."""


def _name(label: str, title: str) -> str | None:
    """The palette name a line stands for: a small multiple's task (its panel title), else a label."""
    if label == title and label:
        return label
    for pattern, name in NAMED:
        if m := pattern.match(label):
            return name(m)
    return None


def test_one_name_one_colour_in_every_figure(figures):
    seen: dict[str, dict[tuple, list[str]]] = {}
    for key, fig in figures.items():
        for what, rgb, label, title in _drawn(fig):
            name = _name(label, title)
            if what == "line" and name is not None:
                seen.setdefault(name, {}).setdefault(rgb, []).append(key)
    tasks = {n for n in seen if n.split("/")[-1].removesuffix("_left").removesuffix("_right") in F.PALETTE}
    assert {"left", "right", "kinematic", "dynamic", "lab_waypoint", "far_waypoint"} <= set(seen)
    assert {f"gain_{g:g}" for _, g in Q4_GAINS} <= set(seen)
    assert len(tasks) >= 20, sorted(seen)
    by_palette: dict[str, set[tuple]] = {}
    for name, colours in seen.items():
        assert set(colours) == {to_rgb(F.colour(name))}, (name, colours)
        base = name.split("/")[-1].removesuffix("_left").removesuffix("_right")
        by_palette.setdefault(base, set()).update(colours)
    # a task shared by mission 2's arms and mission 3's agents (joint_limits_left, left/joint_limits
    # and mission 1's joint_limits): one colour
    assert all(len(c) == 1 for c in by_palette.values()), by_palette


def test_every_task_of_every_hierarchy_has_a_palette_entry(sims):
    """No task falls back to ``colour``'s hash colour (one not defined in the palette)."""
    missing = [
        f"{scenario}/{agent}/{task}"
        for scenario, sim in sims.items()
        for agent, h in sim.hierarchies.items()
        for task in h.tasks
        if F.colour(task) not in F.PALETTE.values()
    ]
    assert not missing, missing
