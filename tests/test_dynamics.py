"""The dynamic cell (``cell.plant.mode: dynamic``): the arms hold still under gravity without a command,
track a step of their reference, the bar's internal wrench responds to the grasp's disagreement, the
mission runs and logs its keys, and bad dynamic input exits 2 naming the field."""

from __future__ import annotations

import copy

import markupsafe
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from controllers.grasp_wrench import grasp_matrix, internal_wrenches
from controllers.hierarchy import ActionState
from controllers.mission import MissionState
from diagrams.cli import EXIT_INVALID, main
from diagrams.plants.panda_cell import ARMS, PANDA_Q0_RAD, make_panda_cell
from diagrams.plants.panda_dynamics import PANDA_EFFORT_LIMIT_N_M
from diagrams.run import simulate
from diagrams.scenario import CellPlantConfig, Scenario
from diagrams.systems.cell_dynamics import make_cell_dynamics
from diagrams.systems.grasp_coupling import GripParams
from diagrams.systems.joint_controller import JointGains

X_WO = np.eye(4)
X_WO[:3, 3] = [0.5, 0.0, 0.59]


def cell_alone(gains: JointGains | None = None, time_step_s: float = CellPlantConfig().time_step_s):
    """The dynamic cell with a zero command and the bar in its fixture: (simulator, dynamics, q0)."""
    kinematic = make_panda_cell(None, 0.10, RigidTransform(X_WO))
    q0 = kinematic.positions(PANDA_Q0_RAD, PANDA_Q0_RAD, RigidTransform(X_WO))
    dynamics = make_cell_dynamics(
        kinematic, q0, X_WO, 0.10, 0.5, time_step_s, 0.005, gains or JointGains(), GripParams(), "X_TO_left"
    )
    builder = DiagramBuilder()
    builder.AddSystem(dynamics)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(14)))
    builder.Connect(zero.get_output_port(), dynamics.GetInputPort("ydot"))
    mission = builder.AddSystem(
        ConstantValueSource(AbstractValue.Make(MissionState(ActionState("go_to", None, 0.0))))
    )
    builder.Connect(mission.get_output_port(), dynamics.GetInputPort("mission_state"))
    diagram = builder.Build()
    return Simulator(diagram), diagram, dynamics, q0


def test_zero_command_holds_both_arms_still_under_gravity():
    simulator, diagram, dynamics, _ = cell_alone()
    context = simulator.get_mutable_context()
    sub = dynamics.GetMyContextFromRoot(context)
    q_start = dynamics.GetOutputPort("q_arms").Eval(sub).copy()
    drift, torque = 0.0, np.zeros(14)
    for t in np.arange(0.1, 2.0 + 1e-9, 0.1):
        simulator.AdvanceTo(t)
        drift = max(drift, float(np.max(np.abs(dynamics.GetOutputPort("q_arms").Eval(sub) - q_start))))
        torque = np.maximum(torque, np.abs(dynamics.GetOutputPort("tau").Eval(sub)))
    assert drift <= 1e-3, drift
    # Gravity is really there and carried by the motors: each elbow (joint 4) holds about 22 N m.
    assert torque[3] > 10.0 and torque[10] > 10.0, torque
    assert np.all(torque <= np.tile(PANDA_EFFORT_LIMIT_N_M, 2) + 1e-9)


def test_a_step_of_q_ref_is_tracked_within_half_a_second():
    simulator, diagram, dynamics, _ = cell_alone()
    context = simulator.get_mutable_context()
    reference = dynamics.GetSubsystemByName("joint_reference")
    ref_context = reference.GetMyMutableContextFromRoot(context)
    x = ref_context.get_discrete_state(0).value().copy()
    step = np.tile([0.05, -0.05, 0.05, 0.05, -0.05, 0.05, 0.05], 2)
    x[:14] += step
    ref_context.SetDiscreteState(0, x)
    q_ref = x[:14]
    sub = dynamics.GetMyContextFromRoot(context)
    simulator.AdvanceTo(0.5)
    error = np.abs(q_ref - dynamics.GetOutputPort("q_arms").Eval(sub))
    assert np.max(error) <= 1e-3, error
    # The step is not trivially small: it moved every joint by 0.05 rad.
    assert np.all(np.abs(dynamics.GetOutputPort("q_arms").Eval(sub) - (q_ref - step)) > 0.04)


def quick_grasp(rigid_gain_1_s: float = 20.0) -> Scenario:
    """Mission 2 with the bar between the tools' initial positions (the grasp at the first steps) and a
    goal 0.1 m aside: 1.5 s simulated, the carry from about 0.01 s."""
    s = Scenario()
    s.name = "quick_grasp"
    s.duration_s = 1.5
    s.recording.meshcat_recording = False
    c = s.cell
    c.object_origin_m = [0.53, -0.005, 0.4832]
    c.object_length_m = 0.449
    c.grasp_tilt_deg = 0.0
    c.object_goal_m = [0.53, -0.105, 0.4832]
    c.grasp_tolerance.position_m = 0.005
    c.rigid_grasp_gain_1_s = rigid_gain_1_s
    c.plant.mode = "dynamic"
    return s


@pytest.fixture(scope="module")
def quick_runs():
    nominal = simulate(quick_grasp())
    no_correction = simulate(quick_grasp(rigid_gain_1_s=0.0))
    return nominal, no_correction


def test_the_dynamic_run_logs_its_keys_and_numbers(quick_runs):
    nominal, _ = quick_runs
    log = nominal.log
    n = len(log["t"])
    for arm in ARMS:
        for key in ("q", "v", "q_ref", "qdot_ref", "tau", "qdot"):
            assert log[f"{key}_{arm}"].shape == (n, 7), key
        assert np.array_equal(log[f"tracking_error_{arm}_rad"], log[f"q_ref_{arm}"] - log[f"q_{arm}"])
        # The reference is the exact integral of the sent command (one command per 5 ms period).
        dq_ref = np.diff(log[f"q_ref_{arm}"], axis=0)
        assert np.allclose(dq_ref, 0.005 * log[f"qdot_{arm}"][:-1], atol=1e-12)
        # The measured motion is not the reference: the arms have mass.
        assert np.max(np.abs(log[f"tracking_error_{arm}_rad"])) > 1e-5
    assert log["F_internal"].shape == (n, 6) and np.all(np.isfinite(log["F_internal"]))
    d = nominal.metrics["dynamics"]
    assert d["grasped"] and nominal.metrics["reached"]["carry"]
    assert d["max_tracking_error_rad"] <= 5e-3
    assert d["max_torque_use"] <= 1.0
    # The bar is carried: it moved toward its goal, measured on the body, not the tool's estimate.
    assert log["X_WB"][-1][1, 3] < log["X_WB"][0][1, 3] - 0.02


def late_internal_force_N(outcome, last_s: float = 0.5) -> float:
    """Mean norm of the internal force [N] over the run's last ``last_s``."""
    log = outcome.log
    late = log["t"] >= log["t"][-1] - last_s
    return float(np.mean(np.linalg.norm(log["F_internal"][late, 3:], axis=1)))


def test_the_internal_wrench_grows_without_the_rigid_grasp_correction(quick_runs):
    nominal, no_correction = quick_runs
    f_nominal, f_planted = late_internal_force_N(nominal), late_internal_force_N(no_correction)
    # With the correction the squeeze left by the start of the carry decays; without it the drift of
    # the tools' relative pose (the lab's zero reference) loads the bar more and more.
    assert f_planted > 3.0 * f_nominal, (f_nominal, f_planted)
    assert no_correction.log["rigid_error_m"][-1] > 3.0 * nominal.log["rigid_error_m"][-1]


def test_the_grips_carry_the_bar(quick_runs):
    log = quick_runs[0].log
    left, right = log["grip_wrench_left"][-1], log["grip_wrench_right"][-1]
    # Nearly at rest at the end of the run: the grips' sum carries the bar's 0.5 kg against gravity.
    total_W = log["X_WB"][-1][:3, :3] @ (left[3:] + right[3:])
    assert abs(total_W[2] - 0.5 * 9.81) < 0.3, total_W
    assert np.linalg.norm(total_W[:2]) < 0.3, total_W


def test_the_weight_of_a_bar_held_at_both_ends_is_not_internal():
    p = [np.array([-0.2, 0.0, 0.0]), np.array([0.2, 0.0, 0.0])]
    carry = [np.array([0, 0, 0, 0, 0, 2.45]), np.array([0, 0, 0, 0, 0, 2.45])]
    assert np.allclose(internal_wrenches(p, carry), 0.0, atol=1e-12)
    # A squeeze along the bar and an opposite twist about it are internal, whole.
    squeeze = [np.array([0.3, 0, 0, 5.0, 0, 0]), np.array([-0.3, 0, 0, -5.0, 0, 0])]
    both = internal_wrenches(p, [c + q for c, q in zip(carry, squeeze, strict=True)])
    assert np.allclose(both[0], squeeze[0]) and np.allclose(both[1], squeeze[1])
    # Whatever the wrenches, the internal parts have no resultant at the origin.
    rng = np.random.default_rng(0)
    h = [rng.normal(size=6), rng.normal(size=6)]
    internal = np.concatenate(internal_wrenches(p, h))
    assert np.allclose(grasp_matrix(p) @ internal, 0.0, atol=1e-12)


DYNAMIC = "mission: bimanual\nrecording:\n  meshcat_recording: false\ncell:\n  plant:\n"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("    mode: dynamical\n", "cell.plant.mode"),
        ("    mode: dynamic\n    time_step_s: 0.0\n", "cell.plant.time_step_s"),
        ("    mode: dynamic\n    time_step_s: -0.001\n", "cell.plant.time_step_s"),
        ("    mode: dynamic\n    time_step_s: 0.003\n", "cell.plant.time_step_s"),
        ("    mode: dynamic\n    object_mass_kg: -0.5\n", "cell.plant.object_mass_kg"),
        ("    joint_controller:\n      kp_1_s2: -1.0\n", "cell.plant.joint_controller.kp_1_s2"),
        ("    joint_controller:\n      ki_1_s3: -1.0\n", "cell.plant.joint_controller.ki_1_s3"),
        ("    joint_controller:\n      kd_1_s: -1.0\n", "cell.plant.joint_controller.kd_1_s"),
        ("    grip:\n      stiffness_N_m: -1.0\n", "cell.plant.grip.stiffness_N_m"),
        ("    grip:\n      damping_N_m_s_rad: -1.0\n", "cell.plant.grip.damping_N_m_s_rad"),
    ],
)
def test_bad_dynamic_input_exits_2_naming_the_field(tmp_path, capsys, body, field):
    path = tmp_path / "bad.yaml"
    path.write_text(DYNAMIC + body)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert f"{field}: " in err, err
    assert not (tmp_path / "out").exists()


def test_the_default_mode_is_kinematic_and_its_run_has_no_dynamic_keys():
    s = copy.deepcopy(quick_grasp())
    s.cell.plant.mode = "kinematic"
    s.duration_s = 0.05
    outcome = simulate(s)
    assert Scenario().cell.plant.mode == "kinematic"
    assert "F_internal" not in outcome.log and "dynamics" not in outcome.metrics
    assert outcome.sim.diagram.HasSubsystemNamed("integrator")


@pytest.fixture(scope="module")
def dynamics_section(quick_runs, tmp_path_factory):
    """The report's "Kinematic vs dynamic" context and HTML from the quick runs written as results
    (the kinematic run: the same scenario, kinematic), named as the section expects them."""
    from diagrams.results import write_results
    from report import dynamics
    from report.build import _environment
    from report.figures import FigureBook
    from report.results import load_runs

    out = tmp_path_factory.mktemp("results")
    kinematic = copy.deepcopy(quick_grasp())
    kinematic.cell.plant.mode = "kinematic"
    outcomes = {"ex2": simulate(kinematic), "ex2_dynamic": quick_runs[0]}
    for name, o in outcomes.items():
        write_results(out / name, o.sim, o.stats, o.log, o.metrics, None)
    runs = load_runs(out)
    book = FigureBook()
    ctx = dynamics.section(runs, book, lambda run: None)
    html = _environment().get_template("dynamics.html.j2").render(dynamics=ctx)
    return ctx, book, html, runs


def test_the_report_section_compares_the_modes_with_the_runs_numbers(dynamics_section):
    ctx, book, html, runs = dynamics_section
    m2 = ctx["missions"]["mission2"]
    assert m2["available"] and not ctx["missions"]["mission3"]["available"]
    assert "ex3_dynamic" in html and "Not run" in html  # mission 3's note names what is missing
    d = runs["ex2_dynamic"].metrics["dynamics"]
    assert f"{d['max_tracking_error_rad']:.2g} rad" in m2["hides"]
    assert f"{d['internal_wrench']['max_force_N']:.2g} N" in m2["hides"]
    assert str(markupsafe.escape(m2["hides"])) in html and "Kinematic vs dynamic" in html
    assert m2["poles_rad_s"] == "-40"
    keys = {f.key for f in book.figures}
    assert keys == {"fig-ex2_dynamic-dynamics"}
    for f in book.figures:
        for ax in f.figure.get_axes():
            assert "[" in ax.get_ylabel(), (f.key, ax.get_ylabel())
            lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
            if len(lines) > 1:
                assert ax.get_legend() is not None, f.key
