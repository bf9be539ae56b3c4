"""The loop with binding velocity limits: the sent command is the hierarchy's, scaled uniformly
(its direction kept) so that every joint is within its limit, one joint on it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.mission import STALLED
from diagrams.run import simulate
from diagrams.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]

NOT_STALLED = np.array([0.0])
"""The stall watch's verdict the supervisor adds to the plan's snapshot in a run that never stalls."""


@pytest.fixture(scope="module")
def fast():
    """Mission 2's go_to with tool tasks asking far more than the Pandas' joint speeds."""
    scenario = load_scenario(ROOT / "scenarios" / "ex2.yaml")
    scenario.recording.meshcat_recording = False
    scenario.duration_s = 0.5
    scenario.cell.compare_lab_variant = False
    scenario.cell.tool_pose.gain_1_s = 20.0
    scenario.cell.tool_pose.max_linear_m_s = 5.0
    scenario.cell.tool_pose.max_angular_rad_s = 10.0
    return simulate(scenario)


def test_limits_bind(fast):
    scale = fast.log["velocity_scale"]
    assert np.sum(scale < 1.0) > 20 and fast.metrics["min_velocity_scale"] == scale.min() < 0.5


def test_sent_command_is_the_hierarchys_scaled_uniformly_within_the_limits(fast):
    sim, log = fast.sim, fast.log
    kinematics = sim.diagram.GetSubsystemByName("kinematics")
    hierarchy = sim.hierarchies["tpik"]
    ydot_max = sim.extra["ydot_max"]
    integrator = sim.diagram.GetSubsystemByName("integrator")
    q0 = integrator.CreateDefaultContext().get_discrete_state_vector().CopyToVector()
    q = np.tile(q0, (len(log["t"]), 1))  # the bar's positions stay where they start
    q[:, sim.extra["arm_q"]] = np.hstack([log["q_left"], log["q_right"]])
    state = sim.plan.initial_state()
    sent = np.hstack([log["qdot_left"], log["qdot_right"]])
    for k, t in enumerate(log["t"]):
        snapshot = kinematics.snapshot(q[k], t, "bimanual", state.memory)
        # the supervisor's stall watch adds its verdict to the plan's snapshot (this run never stalls)
        new = sim.plan.step(state, replace(snapshot, values={**snapshot.values, STALLED: NOT_STALLED}))
        if new is not state:  # a switch: the controller sees the new memory (the grasp)
            state = new
            snapshot = kinematics.snapshot(q[k], t, "bimanual", state.memory)
        wanted = hierarchy.solve(snapshot, state.action).ydot  # before any limit
        ratio = np.max(np.abs(wanted) / ydot_max)
        expected_scale = 1.0 / ratio if ratio > 1.0 else 1.0
        assert log["velocity_scale"][k] == pytest.approx(expected_scale, rel=1e-12)
        # Same direction, every joint within its limit, and the fastest one on it.
        np.testing.assert_allclose(sent[k], expected_scale * wanted, rtol=0, atol=1e-12)
        assert np.all(np.abs(sent[k]) <= ydot_max * (1.0 + 1e-12))
        if expected_scale < 1.0:
            assert np.max(np.abs(sent[k]) / ydot_max) == pytest.approx(1.0, rel=1e-12)
