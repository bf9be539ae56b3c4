"""Every frame Jacobian the tasks read, against finite differences of the plant's forward kinematics.

The snapshots come from the missions' own ``kinematics`` systems (built by ``diagrams.run.build``
from the scenarios), and the perturbations go through the missions' own ``integrator`` (so through
the same command map): ``q(+-h e_i)`` is one integrator step under the command ``+-(h / dt) e_i``.
Column i of ``J_WF`` must then equal the central difference of F's pose, the rotation log for the
angular rows and the origin for the linear rows. The UVMS vehicle columns are also checked against
an independent meaning: the vehicle moved by ``X_WV exp(h e_i^)``, a twist in the vehicle frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from diagrams.plants.panda_cell import PANDA_Q0_RAD
from diagrams.plants.uvms import ETA0, ROBUST_ARM_Q0_RAD
from diagrams.run import build
from diagrams.scenario import load_scenario
from tests.reference import se3_exp

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
H = 1e-6
ATOL = 1e-6


def rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of R (small angles are all this file needs)."""
    axial = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(axial)
    theta = math.atan2(s, 0.5 * (np.trace(R) - 1.0))
    return axial if s < 1e-300 else axial * (theta / s)


def fd_column(X_plus: np.ndarray, X_minus: np.ndarray, h: float) -> np.ndarray:
    """Central difference of a pose: ``[log(R+ R-^T); p+ - p-] / 2h`` (angular first, in W)."""
    return np.concatenate([rot_log(X_plus[:3, :3] @ X_minus[:3, :3].T), X_plus[:3, 3] - X_minus[:3, 3]]) / (
        2.0 * h
    )


def frame_pose(plant, ctx, frame, q) -> np.ndarray:
    plant.SetPositions(ctx, q)
    return plant.CalcRelativeTransform(ctx, plant.world_frame(), frame).GetAsMatrix4()


def check_against_fd(sim, agent, q, memory, fk, n):
    """Compare every frame of the snapshot at q with central differences through the integrator."""
    kinematics = sim.diagram.GetSubsystemByName("kinematics")
    integrator = sim.diagram.GetSubsystemByName("integrator")
    dt = sim.scenario.dt_s
    s = kinematics.snapshot(q, 0.0, agent, memory)
    assert s.n == n
    assert set(s.frames) == set(fk)
    for name, pose_of in fk.items():
        np.testing.assert_allclose(s.frame(name).X_WF, pose_of(q), rtol=0, atol=1e-12, err_msg=name)
        assert s.frame(name).J_WF.shape == (6, n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = H / dt
        q_plus, q_minus = integrator.step(q, e, 0.0), integrator.step(q, -e, 0.0)
        for name, pose_of in fk.items():
            col = fd_column(pose_of(q_plus), pose_of(q_minus), H)
            np.testing.assert_allclose(
                s.frame(name).J_WF[:, i], col, rtol=0, atol=ATOL, err_msg=f"{agent}: {name}, column {i}"
            )
    return s


# ----- the cell (mission 2, bimanual agent) --------------------------------------------------------
@pytest.fixture(scope="module")
def cell_sim():
    scenario = load_scenario(SCENARIOS / "ex2.yaml")
    scenario.recording.meshcat_recording = False
    return build(scenario)


def cell_configurations(cell, count=3):
    rng = np.random.default_rng(11)
    out = [cell.positions(PANDA_Q0_RAD, PANDA_Q0_RAD, RigidTransform([0.5, 0.0, 0.59]))]
    for _ in range(count - 1):
        lo, hi = cell.q_min_rad("left"), cell.q_max_rad("left")
        q_l = rng.uniform(lo + 0.2, hi - 0.2)
        q_r = rng.uniform(lo + 0.2, hi - 0.2)
        X_WO = RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.uniform(-0.5, 0.5, 3))
        out.append(cell.positions(q_l, q_r, X_WO))
    return out


def cell_memory(cell, q) -> dict:
    """Offsets X_TO of the object in each tool frame: the bar's two grasp points, tilted."""
    plant, ctx = cell.plant, cell.plant.CreateDefaultContext()
    memory = {}
    for sign, arm in ((-1.0, "left"), (1.0, "right")):
        X_WT = frame_pose(plant, ctx, cell.tool_frames[arm], q)
        X_WO = RigidTransform(RollPitchYaw(0.2, -0.1, 0.4), [0.5 + 0.05 * sign, 0.1, 0.5]).GetAsMatrix4()
        memory[f"X_TO_{arm}"] = np.linalg.inv(X_WT) @ X_WO
    return memory


@pytest.mark.parametrize("k", range(3))
def test_cell_jacobians_match_finite_differences(cell_sim, k):
    cell = cell_sim.extra["cell"]
    plant, ctx = cell.plant, cell.plant.CreateDefaultContext()
    q = cell_configurations(cell)[k]
    memory = cell_memory(cell, q)

    def tool(arm):
        return lambda qq: frame_pose(plant, ctx, cell.tool_frames[arm], qq)

    def carried(arm):
        return lambda qq: frame_pose(plant, ctx, cell.tool_frames[arm], qq) @ memory[f"X_TO_{arm}"]

    fk = {
        "tool_left": tool("left"),
        "tool_right": tool("right"),
        "object_left": carried("left"),
        "object_right": carried("right"),
    }
    s = check_against_fd(cell_sim, "bimanual", q, memory, fk, 14)
    np.testing.assert_array_equal(
        s.q, np.concatenate([q[cell.arm_position_indices(a)] for a in ("left", "right")])
    )
    # One arm's motion cannot move the other arm's frames: exactly zero columns.
    for arm, other in (("left", slice(7, 14)), ("right", slice(0, 7))):
        for frame in (f"tool_{arm}", f"object_{arm}"):
            J = s.frame(frame).J_WF
            assert not J[:, other].any(), frame
            assert np.abs(J[:, slice(0, 7) if arm == "left" else slice(7, 14)]).max() > 0.1, frame


def test_cell_attached_frames_appear_only_with_their_memory(cell_sim):
    cell = cell_sim.extra["cell"]
    kinematics = cell_sim.diagram.GetSubsystemByName("kinematics")
    q = cell_configurations(cell)[1]
    assert set(kinematics.snapshot(q, 0.0, "bimanual", {}).frames) == {"tool_left", "tool_right"}
    memory = cell_memory(cell, q)
    s = kinematics.snapshot(q, 0.0, "bimanual", {"X_TO_left": memory["X_TO_left"]})
    assert set(s.frames) == {"tool_left", "tool_right", "object_left"}


def test_cell_snapshot_port_matches_the_callable(cell_sim):
    """The diagram's snapshot output at t = 0 is the one ``snapshot()`` builds at the initial q."""
    diagram = cell_sim.diagram
    context = diagram.CreateDefaultContext()
    kinematics = diagram.GetSubsystemByName("kinematics")
    integrator = diagram.GetSubsystemByName("integrator")
    q0 = integrator.GetOutputPort("q").Eval(integrator.GetMyContextFromRoot(context))
    port = kinematics.GetOutputPort("snapshot_bimanual").Eval(kinematics.GetMyContextFromRoot(context))
    ref = kinematics.snapshot(q0, 0.0, "bimanual", {})
    assert set(port.frames) == set(ref.frames)
    for name in ref.frames:
        np.testing.assert_array_equal(port.frame(name).X_WF, ref.frame(name).X_WF)
        np.testing.assert_array_equal(port.frame(name).J_WF, ref.frame(name).J_WF)


# ----- the UVMS (mission 1) -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def uvms_sim():
    scenario = load_scenario(SCENARIOS / "ex1_navigation.yaml")
    scenario.recording.meshcat_recording = False
    scenario.uvms.current_m_s = [0.1, -0.05, 0.0]  # a disturbance must not leak into the differences
    return build(scenario)


def uvms_configurations(uvms, count=3):
    rng = np.random.default_rng(5)
    out = [uvms.positions(ETA0, ROBUST_ARM_Q0_RAD)]
    for _ in range(count - 1):
        eta = np.concatenate(
            [rng.uniform([5, 35, -38], [12, 40, -34]), rng.uniform(-0.6, 0.6, 2), rng.uniform(-3, 3, 1)]
        )
        out.append(uvms.positions(eta, rng.uniform(uvms.q_min_rad + 0.1, uvms.q_max_rad - 0.1)))
    return out


@pytest.mark.parametrize("k", range(3))
def test_uvms_jacobians_match_finite_differences(uvms_sim, k):
    uvms = uvms_sim.extra["uvms"]
    plant, ctx = uvms.plant, uvms.plant.CreateDefaultContext()
    q = uvms_configurations(uvms)[k]
    fk = {
        "vehicle": lambda qq: frame_pose(plant, ctx, uvms.vehicle_body.body_frame(), qq),
        "tool": lambda qq: frame_pose(plant, ctx, uvms.tool_frame, qq),
        "arm_base": lambda qq: frame_pose(plant, ctx, uvms.arm_base_frame, qq),
    }
    s = check_against_fd(uvms_sim, "uvms", q, {}, fk, 13)
    np.testing.assert_array_equal(s.q, q[uvms.arm_position_indices])
    J_V = s.frame("vehicle").J_WF
    assert not J_V[:, :7].any()  # the arm does not move the vehicle
    R_WV = s.frame("vehicle").X_WF[:3, :3]
    np.testing.assert_allclose(J_V[:3, 7:10], R_WV, atol=1e-14)
    np.testing.assert_allclose(J_V[3:, 10:13], R_WV, atol=1e-14)
    assert not J_V[:3, 10:13].any() and not J_V[3:, 7:10].any()


@pytest.mark.parametrize("k", range(3))
def test_uvms_vehicle_columns_are_vehicle_frame_twists(uvms_sim, k):
    """Independently of the command map: moving the vehicle by exp(+-h e_j^) in its own frame."""
    uvms = uvms_sim.extra["uvms"]
    plant, ctx = uvms.plant, uvms.plant.CreateDefaultContext()
    kinematics = uvms_sim.diagram.GetSubsystemByName("kinematics")
    q = uvms_configurations(uvms)[k]
    s = kinematics.snapshot(q, 0.0, "uvms", {})
    X_WV = frame_pose(plant, ctx, uvms.vehicle_body.body_frame(), q)

    def moved(xi):
        X = X_WV @ se3_exp(xi[:3], xi[3:])
        qq = q.copy()
        quat = RotationMatrix(X[:3, :3]).ToQuaternion()
        qq[uvms.vehicle_position_indices] = np.concatenate([quat.wxyz(), X[:3, 3]])
        return qq

    for j in range(6):
        xi = np.zeros(6)
        xi[j] = H
        for name, frame in (("vehicle", uvms.vehicle_body.body_frame()), ("tool", uvms.tool_frame)):
            col = fd_column(
                frame_pose(plant, ctx, frame, moved(xi)), frame_pose(plant, ctx, frame, moved(-xi)), H
            )
            np.testing.assert_allclose(
                s.frame(name).J_WF[:, 7 + j], col, rtol=0, atol=ATOL, err_msg=f"{name} {j}"
            )
