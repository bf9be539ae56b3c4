"""The kinematics system: evaluates the plant once per step into each agent's numpy snapshot."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from controllers.mission import MissionState
from controllers.se3 import shift_jacobian
from controllers.snapshot import FrameState, Snapshot
from diagrams.systems.plant_view import PlantView

_ORIGIN = np.zeros(3)


@dataclass
class AgentView:
    """What one controller sees of the plant.

    ``command_map``: its command's columns (``v = M ydot``); ``q_indices``: plant positions that
    form ``snapshot.q``; ``frames``: snapshot frame name -> plant frame; ``attached``: derived
    frames fixed to a snapshot frame once the mission memory holds their offset
    (name -> (parent frame name, memory key of ``X_PF`` 4 x 4)); ``values``: snapshot value
    name -> vector input port name of the kinematics system.
    """

    name: str
    command_map: object
    q_indices: np.ndarray
    frames: Mapping[str, Frame]
    attached: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    values: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Attachment:
    """A free body of the plant that follows a frame once grasped (shown where it is carried).

    ``frame``: the snapshot frame (of agent ``agent``) whose pose is the body's pose; until the
    memory holds ``memory_key``, the body stays at its positions in ``q``.
    """

    body_name: str
    agent: str
    frame: str
    memory_key: str


class KinematicsSystem(LeafSystem):
    """Inputs ``q`` (plant positions), ``mission_state`` (abstract) and named vector inputs;
    outputs ``snapshot_<agent>`` (abstract :class:`Snapshot`) per agent, ``scene_q`` (plant
    positions with carried bodies placed at their grasp) and ``frame_poses`` (the logged
    frames' 4 x 4 poses, row-major, 16 entries each, in ``logged_frames`` order).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        agents: list[AgentView],
        vector_inputs: Mapping[str, int] | None = None,
        logged_frames: list[tuple[str, str]] | None = None,
        attachment: Attachment | None = None,
        plant_view: PlantView | None = None,
    ):
        super().__init__()
        self._plant = plant
        self._view = plant_view or PlantView(plant)
        self._world = plant.world_frame()
        self._agents = {a.name: a for a in agents}
        self._last: dict[str, tuple] = {}
        self._value_ports: dict[str, list] = {}
        self._q = self.DeclareVectorInputPort("q", plant.num_positions())
        self._mission = self.DeclareAbstractInputPort("mission_state", AbstractValue.Make(MissionState(None)))
        self._inputs = {
            name: self.DeclareVectorInputPort(name, size) for name, size in (vector_inputs or {}).items()
        }
        self._snapshots = {
            agent.name: self.DeclareAbstractOutputPort(
                f"snapshot_{agent.name}",
                lambda: AbstractValue.Make(Snapshot(0.0, 0, np.zeros(0))),
                lambda context, output, agent=agent: output.set_value(self.CalcSnapshot(context, agent)),
            )
            for agent in agents
        }
        self._attachment = attachment
        if attachment is not None:
            body = plant.GetBodyByName(attachment.body_name)
            self._attached_q = np.arange(body.floating_positions_start(), body.floating_positions_start() + 7)
        self.DeclareVectorOutputPort("scene_q", plant.num_positions(), self.CalcSceneQ)
        self.logged_frames = list(logged_frames or [])
        self.DeclareVectorOutputPort("frame_poses", 16 * len(self.logged_frames), self.CalcFramePoses)

    def snapshot(
        self, q: np.ndarray, t: float, agent: str, memory: Mapping[str, np.ndarray], values=None
    ) -> Snapshot:
        """The snapshot of ``agent`` at plant positions ``q`` (usable outside a diagram)."""
        return self._build(self._agents[agent], q, t, memory, values or {})

    def CalcSnapshot(self, context: Context, agent: AgentView) -> Snapshot:
        q = self._q.Eval(context)
        mission = self._mission.Eval(context)
        ports = self._value_ports.get(agent.name)
        if ports is None:
            ports = self._value_ports[agent.name] = [(n, self._inputs[p]) for n, p in agent.values.items()]
        values = {name: port.Eval(context) for name, port in ports}
        # Drake invalidates this after every state update, the supervisor's included, even
        # when nothing changed: rebuild only when an input did (same inputs, same object).
        key = (context.get_time(), q.tobytes(), mission.version, tuple(v.tobytes() for v in values.values()))
        last = self._last.get(agent.name)
        if last is not None and last[0] == key:
            return last[1]
        s = self._build(agent, q, context.get_time(), mission.memory, values)
        self._last[agent.name] = (key, s)
        return s

    def _build(self, agent: AgentView, q, t, memory, values) -> Snapshot:
        plant, world = self._plant, self._world
        ctx = self._view.at(q)
        frames: dict[str, FrameState] = {}
        # One M for every frame (J_WF = J_v M): for the UVMS it holds R_WV, read from the plant once.
        M = None if agent.command_map.identity else self._view.velocity_matrix(agent.command_map, q)
        for name, frame in agent.frames.items():
            X = plant.CalcRelativeTransform(ctx, world, frame).GetAsMatrix4()
            J_v = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, _ORIGIN, world, world)
            # Drake's Jacobian is column-major (Eigen's order): row-major like every other array here.
            frames[name] = FrameState(X, np.ascontiguousarray(J_v) if M is None else J_v @ M)
        for name, (parent, key) in agent.attached.items():
            if key in memory:
                P = frames[parent]
                X = P.X_WF @ memory[key]
                frames[name] = FrameState(X, shift_jacobian(P.J_WF, X[:3, 3] - P.X_WF[:3, 3]))
        return Snapshot(t, agent.command_map.n, q[agent.q_indices], frames, dict(values))

    def CalcSceneQ(self, context: Context, output: BasicVector) -> None:
        q = self._q.Eval(context).copy()
        att = self._attachment
        if att is not None:
            s = self._snapshots[att.agent].Eval(context)
            if att.frame in s.frames:
                X = RigidTransform(s.frames[att.frame].X_WF)
                quat = X.rotation().ToQuaternion()
                q[self._attached_q] = np.concatenate([quat.wxyz(), X.translation()])
        output.SetFromVector(q)

    def CalcFramePoses(self, context: Context, output: BasicVector) -> None:
        out = np.empty(16 * len(self.logged_frames))
        snapshots: dict[str, Snapshot] = {}  # each agent's snapshot evaluated once
        for i, (agent, frame) in enumerate(self.logged_frames):
            s = snapshots.get(agent)
            if s is None:
                s = snapshots[agent] = self._snapshots[agent].Eval(context)
            out[16 * i : 16 * (i + 1)] = s.frame(frame).X_WF.reshape(-1) if frame in s.frames else np.nan
        output.SetFromVector(out)
