"""Problem A: one Panda's tool frame tracks an 8 cm circle at 0.5 Hz under its joint position
limits, solved by tpik-lab, pink (daqp, quadprog) and Drake's DoDifferentialInverseKinematics.

Every contender gets the same Panda (example-robot-data's URDF, cleaned as the project loads it),
the same tool frame, the same start, the same targets and the same feedback: a desired tool
twist of ``gain_1_s`` times the pose error, no feed-forward (pink's task gain is the fraction of
the error removed per step, so it gets ``gain_1_s * dt_s``). A step is: target update,
kinematics, solve and forward-Euler integration. The timed steps run in rounds of consecutive
steps, each contender in turn, so that the machine's changes of speed fall on all of them alike
(on a shared machine one contender timed after another saw its median move by 40 %). Tracking
errors are measured afterwards on the positions each contender produced, with one Drake plant,
outside the timed loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from benchmarks.harness import SplitClock, Timing
from controllers.se3 import pose_error
from diagrams.plants.panda_cell import PANDA_Q0_RAD, X_EE_TOOL, make_parser, panda_urdf_text


@dataclass(frozen=True)
class CircleTracking:
    """The problem's numbers (units in the names)."""

    dt_s: float = 0.002
    radius_m: float = 0.08
    frequency_hz: float = 0.5
    gain_1_s: float = 50.0
    """Pose feedback every contender applies [1/s] (pink: ``gain_1_s * dt_s`` per step)."""
    warmup_steps: int = 300
    timed_steps: int = 2000
    rounds: int = 10
    """The timed steps run in this many rounds, each contender in turn (a rotating order), so that
    a change of the machine's speed during the run falls on every contender alike."""
    q0_rad: tuple[float, ...] = tuple(PANDA_Q0_RAD)
    circle_axes: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    """The circle's plane in world (two orthonormal directions); it starts at the initial tool pose."""
    joint_buffer_rad: float = 0.1
    """tpik-lab's joint-limit activation buffer inside each URDF limit [rad]."""

    def targets(self, X_WT0: np.ndarray) -> np.ndarray:
        """The target poses ``X_WG`` (4 x 4) of every step, warm-up included."""
        n = self.warmup_steps + self.timed_steps + 1
        t = np.arange(n) * self.dt_s
        e1, e2 = (np.asarray(a) for a in self.circle_axes)
        w = 2.0 * np.pi * self.frequency_hz
        centre = X_WT0[:3, 3] - self.radius_m * e1
        X = np.repeat(X_WT0[None], n, axis=0)
        X[:, :3, 3] = centre + self.radius_m * (np.cos(w * t)[:, None] * e1 + np.sin(w * t)[:, None] * e2)
        return X


@dataclass
class ContenderResult:
    """One contender's timings [us] (step, and the solve alone when it can be separated) and errors."""

    name: str
    step: Timing
    solve: Timing | None
    q: np.ndarray = field(repr=False)
    final_error_m: float = float("nan")
    max_error_m: float = float("nan")
    final_error_rad: float = float("nan")
    max_error_rad: float = float("nan")
    failures: int = 0
    """Steps where the contender found no solution (Drake's status), the command then held at 0."""

    def as_dict(self) -> dict:
        return {
            "step": self.step.as_dict(),
            "solve": None if self.solve is None else self.solve.as_dict(),
            "final_error_m": self.final_error_m,
            "max_error_m": self.max_error_m,
            "final_error_rad": self.final_error_rad,
            "max_error_rad": self.max_error_rad,
            "failures": self.failures,
        }


@dataclass
class Contender:
    """A contender ready to run: ``step(i)`` does step ``i`` (target update, kinematics, solve,
    integration) and records its positions; ``final()`` records the positions after the last one."""

    name: str
    step: Callable[[int], None]
    final: Callable[[], None]
    q: np.ndarray = field(repr=False)
    solve_clock: SplitClock | None = None
    failures: Callable[[], int] = lambda: 0


def interleaved(contenders: list[Contender], problem: CircleTracking) -> dict[str, ContenderResult]:
    """Warm every contender up, then time ``timed_steps`` steps of each in ``rounds`` rounds of
    consecutive steps, the contenders in a rotating order; returns each one's result."""
    for c in contenders:
        for i in range(problem.warmup_steps):
            c.step(i)
    per_round = -(-problem.timed_steps // problem.rounds)
    samples = {c.name: [] for c in contenders}
    cpu = dict.fromkeys(samples, 0)
    clock = time.perf_counter_ns
    done = 0
    for r in range(problem.rounds):
        n = min(per_round, problem.timed_steps - done)
        if n <= 0:
            break
        order = contenders[r % len(contenders) :] + contenders[: r % len(contenders)]
        for c in order:
            out = samples[c.name]
            cpu0 = time.process_time_ns()
            for i in range(problem.warmup_steps + done, problem.warmup_steps + done + n):
                t0 = clock()
                c.step(i)
                out.append(clock() - t0)
            cpu[c.name] += time.process_time_ns() - cpu0
        done += n
    results = {}
    for c in contenders:
        c.final()
        solve = None if c.solve_clock is None else Timing.of(c.solve_clock.last(problem.timed_steps))
        results[c.name] = ContenderResult(
            c.name, Timing.of(samples[c.name], cpu[c.name]), solve, c.q, failures=c.failures()
        )
    return results


def _drake_panda():
    """A model-only Drake plant of one Panda with the project's tool frame."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame

    plant = MultibodyPlant(time_step=0.0)
    parser = make_parser(plant)
    (instance,) = parser.AddModelsFromString(panda_urdf_text("panda"), "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", instance))
    tool = plant.AddFrame(FixedOffsetFrame("tool", plant.GetFrameByName("panda_link7", instance), X_EE_TOOL))
    plant.Finalize()
    return plant, tool


def _limits(plant) -> tuple[np.ndarray, np.ndarray]:
    return plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()


def tpik_contender(problem: CircleTracking, targets: np.ndarray) -> Contender:
    """tpik-lab: the project's snapshot builder and unified hierarchy (joint limits, tool pose,
    residual damping), forward Euler."""
    from controllers.hierarchy import Action, ActionState, SolverParams, UnifiedHierarchy
    from controllers.tasks import FramePoseTask, JointLimitsTask
    from diagrams.systems.command_map import JointCommandMap
    from diagrams.systems.kinematics import AgentView, KinematicsSystem

    plant, tool = _drake_panda()
    q_min, q_max = _limits(plant)
    kin = KinematicsSystem(
        plant, [AgentView("panda", JointCommandMap(plant, np.arange(7)), np.arange(7), {"tool": tool})]
    )
    limits = JointLimitsTask("joint_limits", np.arange(7), q_min, q_max, 7, problem.joint_buffer_rad)
    track = FramePoseTask("tool_pose", "tool", targets[0], problem.gain_1_s, 1e3, 1e3)
    hierarchy = UnifiedHierarchy([[limits], [track]], [Action("track", ("joint_limits", "tool_pose"))])
    state = ActionState("track")
    params = SolverParams()
    q = np.array(problem.q0_rad)
    qs = np.empty((len(targets), 7))
    solve_clock = SplitClock()
    memory: dict = {}

    def step(i: int) -> None:
        nonlocal q
        qs[i] = q
        track.X_WG = targets[i]
        s = kin.snapshot(q, i * problem.dt_s, "panda", memory)
        with solve_clock:
            ydot = hierarchy.solve(s, state, params).ydot
        q = q + problem.dt_s * ydot

    def final() -> None:
        qs[-1] = q

    return Contender("tpik-lab", step, final, qs, solve_clock)


def pink_contender(problem: CircleTracking, targets: np.ndarray, solver: str) -> Contender:
    """pink (Pinocchio + a QP solver): a FrameTask and the configuration limit, ``integrate_inplace``."""
    import pink
    import pinocchio as pin
    from pink.limits import ConfigurationLimit
    from pink.tasks import FrameTask

    model = pin.buildModelFromXML(panda_urdf_text("panda"))
    parent = model.frames[model.getFrameId("panda_link7")]
    model.addFrame(
        pin.Frame(
            "tool",
            parent.parentJoint,
            model.getFrameId("panda_link7"),
            parent.placement * pin.SE3(X_EE_TOOL.GetAsMatrix4()),
            pin.FrameType.OP_FRAME,
        )
    )
    data = model.createData()
    q = np.array(problem.q0_rad)
    configuration = pink.Configuration(model, data, q)
    task = FrameTask("tool", position_cost=1.0, orientation_cost=1.0, gain=problem.gain_1_s * problem.dt_s)
    limits = [ConfigurationLimit(model)]
    qs = np.empty((len(targets), 7))
    solve_clock = SplitClock()
    se3 = [pin.SE3(X) for X in targets]

    def step(i: int) -> None:
        qs[i] = configuration.q
        task.set_target(se3[i])
        with solve_clock:
            v = pink.solve_ik(configuration, [task], problem.dt_s, solver=solver, limits=limits)
        configuration.integrate_inplace(v, problem.dt_s)

    def final() -> None:
        qs[-1] = configuration.q

    return Contender(f"pink_{solver}", step, final, qs, solve_clock)


def drake_contender(problem: CircleTracking, targets: np.ndarray) -> Contender:
    """Drake's ``DoDifferentialInverseKinematics`` (its QP; kinematics inside the call) with the
    joint position limits, tracking the desired world twist ``gain * pose_error``."""
    from pydrake.multibody.inverse_kinematics import (
        DifferentialInverseKinematicsParameters,
        DifferentialInverseKinematicsStatus,
        DoDifferentialInverseKinematics,
    )

    plant, tool = _drake_panda()
    ctx = plant.CreateDefaultContext()
    params = DifferentialInverseKinematicsParameters(7, 7)
    params.set_time_step(problem.dt_s)
    params.set_joint_position_limits(_limits(plant))
    world = plant.world_frame()
    q = np.array(problem.q0_rad)
    qs = np.empty((len(targets), 7))
    failures = 0

    def step(i: int) -> None:
        nonlocal q, failures
        qs[i] = q
        plant.SetPositions(ctx, q)
        X_WT = plant.CalcRelativeTransform(ctx, world, tool).GetAsMatrix4()
        V_WT = problem.gain_1_s * pose_error(X_WT, targets[i])
        result = DoDifferentialInverseKinematics(plant, ctx, V_WT, tool, params)
        if result.status != DifferentialInverseKinematicsStatus.kSolutionFound:
            failures += 1
            return
        q = q + problem.dt_s * result.joint_velocities

    def final() -> None:
        qs[-1] = q

    return Contender("drake_diffik", step, final, qs, None, lambda: failures)


def tracking_errors(
    problem: CircleTracking, targets: np.ndarray, qs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and rotation [rad] error of the tool vs the target, at every timed step."""
    plant, tool = _drake_panda()
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    idx = range(problem.warmup_steps, problem.warmup_steps + problem.timed_steps + 1)
    e_m, e_rad = [], []
    for i in idx:
        plant.SetPositions(ctx, qs[i])
        e = pose_error(plant.CalcRelativeTransform(ctx, world, tool).GetAsMatrix4(), targets[i])
        e_rad.append(np.linalg.norm(e[:3]))
        e_m.append(np.linalg.norm(e[3:]))
    return np.array(e_m), np.array(e_rad)


def run(problem: CircleTracking | None = None, contenders: tuple[str, ...] | None = None) -> dict:
    """Run every contender on the same problem; returns results and tpik-lab's ratios."""
    problem = problem or CircleTracking()
    plant, tool = _drake_panda()
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.array(problem.q0_rad))
    X_WT0 = plant.CalcRelativeTransform(ctx, plant.world_frame(), tool).GetAsMatrix4()
    targets = problem.targets(X_WT0)
    makers = {
        "tpik-lab": lambda: tpik_contender(problem, targets),
        "pink_daqp": lambda: pink_contender(problem, targets, "daqp"),
        "pink_quadprog": lambda: pink_contender(problem, targets, "quadprog"),
        "drake_diffik": lambda: drake_contender(problem, targets),
    }
    ready: list[Contender] = []
    skipped: dict[str, str] = {}
    for name, make in makers.items():
        if contenders is not None and name not in contenders:
            continue
        try:
            ready.append(make())
        except ImportError as e:  # a contender's package is missing: say so, measure the others
            skipped[name] = f"{type(e).__name__}: {e}"
    results = interleaved(ready, problem)
    for r in results.values():
        e_m, e_rad = tracking_errors(problem, targets, r.q)
        r.final_error_m, r.max_error_m = float(e_m[-1]), float(e_m.max())
        r.final_error_rad, r.max_error_rad = float(e_rad[-1]), float(e_rad.max())
    out = {
        "problem": {k: v for k, v in problem.__dict__.items()},
        "contenders": {name: r.as_dict() for name, r in results.items()},
        "skipped": skipped,
        "ratios": {},
    }
    tpik = results.get("tpik-lab")
    if tpik is not None:
        for name, r in results.items():
            if name != "tpik-lab":
                key = "ratio_tpik_over_" + name.replace("-", "_")
                out["ratios"][key] = tpik.step.median_us / r.step.median_us
    return out
