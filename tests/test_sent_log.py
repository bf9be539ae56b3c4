"""The log records what was sent: over a whole mission-2 run, switch steps included, row k holds
the command that produced ``q[k+1]`` and the phase and activations that produced that command."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.mission import STALLED
from diagrams.run import build
from diagrams.scenario import load_scenario
from diagrams.simulation import run_simulation
from diagrams.systems.controller import compute_command

ROOT = Path(__file__).resolve().parents[1]

NOT_STALLED = np.array([0.0])
"""The stall watch's verdict the supervisor adds to the plan's snapshot in a run that never stalls."""


@pytest.fixture(scope="module")
def run():
    scenario = load_scenario(ROOT / "scenarios" / "ex2.yaml")
    scenario.recording.meshcat_recording = False
    sim = build(scenario)
    stats, logs, context = run_simulation(sim)
    integrator = sim.diagram.GetSubsystemByName("integrator")
    q_final = integrator.GetOutputPort("q").Eval(integrator.GetMyContextFromRoot(context))
    return sim, sim.assemble_log(sim, logs), np.vstack([logs["q"][1], q_final])


def test_every_logged_command_is_the_step_it_made(run):
    sim, log, q = run
    assert {"carry", "end"} <= {str(log["phase_names"][p]) for p in log["phase"]}, "both switches in the run"
    arm_q = sim.extra["arm_q"]
    dq_dt = np.diff(q[:, arm_q], axis=0) / sim.scenario.dt_s
    ydot = np.hstack([log["qdot_left"], log["qdot_right"]])
    assert ydot.shape == dq_dt.shape == (len(log["t"]), 14)
    np.testing.assert_allclose(ydot, dq_dt, rtol=0, atol=1e-12)


def test_logged_phase_and_activations_are_those_that_produced_the_command(run):
    """Replay the plan on the logged positions, independently of the diagram's event order."""
    sim, log, q = run
    kinematics = sim.diagram.GetSubsystemByName("kinematics")
    hierarchy = sim.hierarchies["tpik"]
    state = sim.plan.initial_state()
    names = list(log["phase_names"])
    switch_rows = []
    for k, t in enumerate(log["t"]):
        snapshot = kinematics.snapshot(q[k], t, "bimanual", state.memory)
        # the supervisor's stall watch adds its verdict to the plan's snapshot (this run never stalls)
        new = sim.plan.step(state, replace(snapshot, values={**snapshot.values, STALLED: NOT_STALLED}))
        if new is not state:
            switch_rows.append(k)
            state = new
            snapshot = kinematics.snapshot(q[k], t, "bimanual", state.memory)
        assert names[log["phase"][k]] == state.action.current, f"row {k}, t = {t:.3f} s"
        out = compute_command(hierarchy, snapshot, state.action, sim.extra["ydot_max"])
        sent = np.hstack([log["qdot_left"][k], log["qdot_right"][k]])
        np.testing.assert_allclose(out.ydot, sent, rtol=0, atol=1e-12, err_msg=f"row {k}")
        for name, task in hierarchy.tasks.items():
            record = out.solution.records.get(name)
            a = np.zeros(task.dim) if record is None else record.a
            np.testing.assert_allclose(log[f"A/{name}"][k], a, atol=1e-12, err_msg=f"{name}, row {k}")
            if record is None:
                assert np.all(np.isnan(log[f"achieved/{name}"][k])), f"{name}, row {k}"
                continue
            # The monitor's "achieved" is J times the sent command, J from the task itself.
            np.testing.assert_allclose(
                log[f"achieved/{name}"][k], task.evaluate(snapshot).J @ sent, rtol=0, atol=1e-12
            )
        for arm in ("left", "right"):
            V = snapshot.frame(f"tool_{arm}").J_WF @ sent
            np.testing.assert_allclose(log[f"V_WT_{arm}"][k], V, rtol=0, atol=1e-12)
    assert len(switch_rows) == 2
    # At a switch row the new action's ramps start from 0; its constraint is on at once.
    k_carry = switch_rows[0]
    assert log["A/object_pose"][k_carry].max() == 0.0
    assert log["A/object_pose"][k_carry + 1].max() > 0.0
    assert np.all(log["A/rigid_grasp"][k_carry] == 1.0) and np.all(log["A/rigid_grasp"][k_carry - 1] == 0.0)


def test_sent_signals_split_one_hold_back_into_each_signal_and_refuse_a_logger_without_hold():
    """Two signals of sizes 2 and 3 share the hold and the logger: each comes back in its own
    columns, row k what held at step k (ramps in time tell the rows apart); a logger that reads
    the signals without the hold is refused."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, Multiplexer, TrajectorySource, VectorLogSink
    from pydrake.trajectories import PiecewisePolynomial

    from diagrams.simulation import SentSignals

    dt = 0.1
    builder = DiagramBuilder()
    times = np.array([0.0, 1.0])
    a = builder.AddSystem(
        TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, np.array([[0, 1], [0, 2.0]])))
    )
    b = builder.AddSystem(
        TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, -np.ones((3, 2)) * times))
    )
    sent = SentSignals(dt)
    sent.add("a", a.get_output_port())
    sent.add("b", b.get_output_port())
    with pytest.raises(ValueError, match="'a' is logged twice"):
        sent.add("a", b.get_output_port())
    sent.build(builder)
    diagram = builder.Build()
    sent.check(diagram)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.5)
    logs = sent.logs(simulator.get_context())
    t, A = logs["a"]
    np.testing.assert_allclose(t, dt * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(A, np.stack([t, 2 * t], axis=1), atol=1e-12)
    np.testing.assert_allclose(logs["b"][1], -np.repeat(t[:, None], 3, axis=1), atol=1e-12)

    builder = DiagramBuilder()
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, np.zeros((2, 2)))))
    unheld = SentSignals(dt)
    unheld.add("a", src.get_output_port())
    mux = builder.AddSystem(Multiplexer([2]))
    builder.Connect(src.get_output_port(), mux.get_input_port(0))
    unheld.logger = LogVectorOutput(mux.get_output_port(0), builder, dt)
    assert isinstance(unheld.logger, VectorLogSink)
    with pytest.raises(RuntimeError, match="does not record a hold"):
        unheld.check(builder.Build())
