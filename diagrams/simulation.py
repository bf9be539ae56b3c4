"""Running a built mission: Meshcat visualization, the simulator loop with progress, raw logs."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink, ZeroOrderHold
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from controllers.hierarchy import SolverParams, UnifiedHierarchy
from controllers.mission import MissionPlan


@dataclass
class Simulation:
    """A built mission: the diagram, its loggers (:class:`SentSignals`), the controllers'
    hierarchies and monitor layouts, the plan, how its raw logs become the named log and its
    metrics, and mission-specific extras for those."""

    scenario: object
    diagram: object
    loggers: SentSignals
    hierarchies: dict[str, UnifiedHierarchy]
    monitors: dict[str, list[tuple[str, int]]]
    plan: MissionPlan
    assemble_log: Callable[[Simulation, dict], dict] | None = None
    compute_metrics: Callable[[Simulation, dict], dict] | None = None
    visualizer: MeshcatVisualizer | None = None
    meshcat: Meshcat | None = None
    extra: dict = field(default_factory=dict)


MESHCAT_HOST = "localhost"
"""Meshcat listens on the loopback interface only (Drake's default, ``*``, is every interface)."""


def local_meshcat() -> Meshcat:
    """A Meshcat server reachable from this machine only (the port: the first free from 7000)."""
    params = MeshcatParams()
    params.host = MESHCAT_HOST
    return Meshcat(params)


def solver_params(scenario) -> SolverParams:
    """The iCAT numerical parameters of a scenario's ``solver`` section."""
    return SolverParams(scenario.solver.lam, scenario.solver.threshold, scenario.solver.eta)


def add_visualization(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph,
    positions: OutputPort,
    meshcat: Meshcat | None,
    scenario,
) -> MeshcatVisualizer | None:
    """Plant positions -> geometry poses -> SceneGraph, and a Meshcat visualizer if given."""
    to_pose = builder.AddNamedSystem("to_geometry_pose", MultibodyPositionToGeometryPose(plant))
    builder.Connect(positions, to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
    if meshcat is None:
        return None
    params = MeshcatVisualizerParams()
    params.role = Role.kIllustration
    params.publish_period = 1.0 / scenario.recording.frames_per_second
    return MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)


def connect_tpik_loop(
    builder: DiagramBuilder, integrator, kinematics, controller, supervisor, agent: str
) -> None:
    """The kinematic loop of one agent: integrator -> kinematics -> controller -> integrator,
    with the supervisor reading the agent's snapshot and feeding its mission state back."""
    snapshot = kinematics.GetOutputPort(f"snapshot_{agent}")
    builder.Connect(integrator.GetOutputPort("q"), kinematics.GetInputPort("q"))
    builder.Connect(supervisor.GetOutputPort("mission_state"), kinematics.GetInputPort("mission_state"))
    builder.Connect(snapshot, controller.GetInputPort("snapshot"))
    builder.Connect(snapshot, supervisor.GetInputPort("snapshot"))
    builder.Connect(supervisor.GetOutputPort("mission_state"), controller.GetInputPort("mission_state"))
    builder.Connect(controller.GetOutputPort("ydot"), integrator.GetInputPort("ydot"))


class SentSignals:
    """The loggers of a mission: every signal it records, as it was when the integrator stepped.

    Drake runs a step's publish events (the loggers) before that step's updates (the
    supervisor's switch, then the integrator), so a logger wired to a port would record, at a
    switch, a command that was never sent. All signals go through one multiplexer into one
    zero-order hold, which samples them in the integrator's own discrete update (same context),
    and one logger records the hold one step later; :meth:`logs` puts each sample back on the
    row of the step that sent it and splits the columns by signal. One hold and one logger for
    all: a hold and a logger per signal cost the loop about 3.5 us per signal and step.
    """

    def __init__(self, dt: float):
        self.dt = float(dt)
        self.ports: dict[str, OutputPort] = {}
        self.columns: dict[str, slice] = {}
        self.hold: ZeroOrderHold | None = None
        self.logger: VectorLogSink | None = None

    def add(self, name: str, port: OutputPort) -> None:
        """Record ``port`` under ``name`` (before :meth:`build`)."""
        if self.logger is not None:
            raise RuntimeError(f"signal {name!r} added after the loggers were built")
        if name in self.ports:
            raise ValueError(f"signal {name!r} is logged twice")
        self.ports[name] = port

    def build(self, builder: DiagramBuilder) -> None:
        """Add the multiplexer, the hold and the logger, once every signal is added."""
        sizes = [port.size() for port in self.ports.values()]
        column = 0
        for name, size in zip(self.ports, sizes, strict=True):
            self.columns[name] = slice(column, column + size)
            column += size
        mux = builder.AddNamedSystem("sent_signals", Multiplexer(sizes))
        for i, port in enumerate(self.ports.values()):
            builder.Connect(port, mux.get_input_port(i))
        self.hold = builder.AddNamedSystem("sent", ZeroOrderHold(self.dt, column))
        builder.Connect(mux.get_output_port(0), self.hold.get_input_port())
        self.logger = LogVectorOutput(self.hold.get_output_port(), builder, self.dt)

    def check(self, diagram) -> None:
        """The logger records the hold, and the hold samples the multiplexer of the signals."""
        sources = {id(dst): src for (dst, _), (src, _) in diagram.connection_map().items()}
        if self.logger is None or not isinstance(sources.get(id(self.logger)), ZeroOrderHold):
            raise RuntimeError("the logger does not record a hold: build it with SentSignals.build()")
        if not isinstance(sources.get(id(self.hold)), Multiplexer):
            raise RuntimeError("the hold does not sample the multiplexer of the logged signals")

    def logs(self, context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """name -> (times [s], samples N x size), row k what step k sent."""
        log = self.logger.FindLog(context)
        # Sample j records the hold latched at step j - 1 (sample 0 is the hold's initial zero).
        t = log.sample_times()[:-1].copy()
        data = log.data().T[1:]
        return {name: (t, data[:, cols].copy()) for name, cols in self.columns.items()}


def log_loop_signals(sent: SentSignals, integrator, kinematics, controller, supervisor) -> None:
    """Add to ``sent`` what every mission records: positions, command, scale, monitor, phase, frames."""
    for name, port in {
        "q": integrator.GetOutputPort("q"),
        "ydot": controller.GetOutputPort("ydot"),
        "velocity_scale": controller.GetOutputPort("velocity_scale"),
        "monitor": controller.GetOutputPort("monitor"),
        "phase": supervisor.GetOutputPort("phase"),
        "frame_poses": kinematics.GetOutputPort("frame_poses"),
        "frame_twists": controller.GetOutputPort("frame_twists"),
    }.items():
        sent.add(name, port)


def check_sampling(logs: dict[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The common sample times of all loggers (raises if a logger was sampled differently)."""
    t = logs["q"][0]
    for name, (tt, _) in logs.items():
        if len(tt) != len(t) or not np.allclose(tt, t):
            raise RuntimeError(f"logger {name!r} is not sampled like q ({len(tt)} vs {len(t)} samples)")
    return t


@dataclass
class RunStats:
    """What the simulator loop measured: simulated and wall time [s], and the end condition."""

    sim_time_s: float
    wall_time_s: float
    steps: int
    ended_by: str
    cpu_time_s: float = float("nan")
    """This process's CPU time in the simulator loop [s] (``time.process_time``: on a loaded machine the
    wall time counts the other processes' share too)."""

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @property
    def cpu_real_time_factor(self) -> float:
        """Simulated seconds per CPU second of the loop."""
        return self.sim_time_s / self.cpu_time_s if self.cpu_time_s > 0 else float("inf")


def run_simulation(
    sim: Simulation,
    progress: Callable[[float, float, str], None] | None = None,
    chunk_s: float = 0.25,
    realtime_rate: float = 0.0,
) -> tuple[RunStats, dict[str, tuple[np.ndarray, np.ndarray]], object]:
    """Simulate until ``duration_s``, or until the plan's last action has held ``hold_s``.

    ``progress(t_s, wall_s, action)`` is called after every ``chunk_s`` of simulated time.
    Returns the stats, the raw logs (name -> (times, data N x size)) and the final context.
    Row k of every log is step k: at time ``t_k``, what the integrator stepped from and the
    command, phase and monitor that produced ``q[k+1]``. The final positions, which no
    command followed, are only in the context.
    """
    scenario = sim.scenario
    sim.loggers.check(sim.diagram)
    simulator = Simulator(sim.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    # Every supervisor of the mission (one per agent in mission 3) must hold the final action.
    names = sim.extra.get("supervisors", ["supervisor"])
    supervisors = [sim.diagram.GetSubsystemByName(name) for name in names]
    sup_contexts = [sup.GetMyContextFromRoot(context) for sup in supervisors]
    if sim.visualizer is not None and scenario.recording.meshcat_recording:
        sim.visualizer.StartRecording(False)
    simulator.Initialize()
    final_action = sim.plan.actions[-1]
    t_end = scenario.duration_s
    start = time.perf_counter()
    cpu_start = time.process_time()
    ended_by = "duration"
    t = 0.0
    while t < t_end - 1e-12:
        t = min(t + chunk_s, t_end)
        simulator.AdvanceTo(t)
        actions = [
            sup.GetOutputPort("mission_state").Eval(c).action
            for sup, c in zip(supervisors, sup_contexts, strict=True)
        ]
        if progress is not None:
            progress(t, time.perf_counter() - start, actions[0].current)
        held = scenario.hold_s + scenario.transition_time_s
        if all(action.current == final_action and t - action.t_switch_s >= held for action in actions):
            ended_by = f"{final_action} held"
            break
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    if sim.visualizer is not None and scenario.recording.meshcat_recording:
        sim.visualizer.StopRecording()
        sim.visualizer.PublishRecording()
    logs = sim.loggers.logs(context)
    steps = int(round(context.get_time() / scenario.dt_s))
    return RunStats(context.get_time(), wall, steps, ended_by, cpu), logs, context
