"""The task in a run's recording: goals as triads (the object's goal also as a translucent ghost), the
path actually travelled as a line, and triads on the tool frames that move with them.

Added after the simulation from the run's own log (so the marks show what happened, not what was
planned), into the Meshcat scene under ``/task`` and into the recording's animation; visual only.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix

ROOT = "/task"
AXIS_COLOURS = (Rgba(0.9, 0.1, 0.1, 1.0), Rgba(0.1, 0.75, 0.1, 1.0), Rgba(0.1, 0.3, 0.95, 1.0))
"""x red, y green, z blue (as Drake's and most viewers' triads)."""
GOAL_COLOUR = Rgba(1.0, 0.75, 0.0, 0.35)
PATH_COLOURS = {
    "tool": Rgba(0.1, 0.3, 0.95, 1.0),
    "object": Rgba(0.95, 0.45, 0.05, 1.0),
    "vehicle": Rgba(1.0, 0.9, 0.1, 1.0),
}


def set_triad(meshcat: Meshcat, path: str, length_m: float, radius_m: float, opacity: float = 1.0) -> None:
    """Three thin cylinders along the x, y, z axes of the frame at ``path`` (set its pose with
    ``SetTransform(path, X)``)."""
    # A Cylinder lies along its z axis: turn it onto each axis, its base at the origin.
    turns = (
        RotationMatrix.MakeYRotation(np.pi / 2),
        RotationMatrix.MakeXRotation(-np.pi / 2),
        RotationMatrix(),
    )
    for i, (name, turn) in enumerate(zip("xyz", turns, strict=True)):
        c = AXIS_COLOURS[i]
        meshcat.SetObject(f"{path}/{name}", Cylinder(radius_m, length_m), Rgba(c.r(), c.g(), c.b(), opacity))
        offset = np.zeros(3)
        offset[i] = length_m / 2
        meshcat.SetTransform(f"{path}/{name}", RigidTransform(turn, offset))


def _path_line(meshcat: Meshcat, name: str, p_W: np.ndarray, colour: Rgba) -> None:
    finite = np.all(np.isfinite(p_W), axis=1)
    p = p_W[finite]
    if len(p) >= 2:
        step = max(1, len(p) // 2000)  # a 5 ms log: a point every ~10 cm of a 0.2 m/s path is plenty
        vertices = np.vstack([p[::step], p[-1:]]).T
        meshcat.SetLine(f"{ROOT}/path/{name}", vertices, 2.0, colour)


def _animate(visualizer, t: np.ndarray, path: str, X_W: np.ndarray) -> None:
    """Move ``path`` along the poses ``X_W`` (N x 4 x 4 at times ``t``) in the recording."""
    animation = visualizer.get_mutable_recording()
    fps = animation.frames_per_second()
    n = int(np.floor(t[-1] * fps)) + 1
    k = np.clip(np.searchsorted(t, np.arange(n) / fps), 0, len(t) - 1)
    for frame, i in enumerate(k):
        if np.all(np.isfinite(X_W[i])):
            animation.SetTransform(frame, path, RigidTransform(X_W[i]))


def add_task_marks(sim, log: dict[str, np.ndarray]) -> bool:
    """Mark the goals, the travelled paths and the tools in ``sim``'s Meshcat and its recording;
    returns whether it did (a run without a recording has nothing to mark)."""
    meshcat, visualizer = sim.meshcat, sim.visualizer
    if meshcat is None or visualizer is None or "t" not in log or len(log["t"]) == 0:
        return False
    t = log["t"]
    mission = sim.scenario.mission
    if mission == "uvms":
        tools = {"tool": log.get("X_WT")}
        X_goal = sim.extra.get("X_WV_goal")
        if X_goal is not None:
            set_triad(meshcat, f"{ROOT}/goal/waypoint", 0.6, 0.02, 0.6)
            meshcat.SetTransform(f"{ROOT}/goal/waypoint", X_goal)
        if "p_nodule" in log:  # the tool's goal: at the nodule's centre (inside the rock), z axis down
            from diagrams.plants.uvms import TOOL_GOAL_R_W

            set_triad(meshcat, f"{ROOT}/goal/nodule", 0.3, 0.008, 0.8)
            X_goal_nodule = RigidTransform(RotationMatrix(np.array(TOOL_GOAL_R_W)), log["p_nodule"][-1])
            meshcat.SetTransform(f"{ROOT}/goal/nodule", X_goal_nodule)
        if "X_WV" in log:
            _path_line(meshcat, "vehicle", log["X_WV"][:, :3, 3], PATH_COLOURS["vehicle"])
        length_m = 0.35
    else:
        tools = {f"tool_{arm}": log.get(f"X_WT_{arm}") for arm in ("left", "right")}
        X_goal = sim.extra.get("X_WO_goal")
        if X_goal is not None:
            c = sim.scenario.cell
            meshcat.SetObject(f"{ROOT}/goal/object", Box(c.object_length_m, 0.03, 0.03), GOAL_COLOUR)
            meshcat.SetTransform(f"{ROOT}/goal/object", RigidTransform(X_goal))
            set_triad(meshcat, f"{ROOT}/goal/object_frame", 0.08, 0.003, 0.6)
            meshcat.SetTransform(f"{ROOT}/goal/object_frame", RigidTransform(X_goal))
        if "X_WO" in log:
            _path_line(meshcat, "object", log["X_WO"][:, :3, 3], PATH_COLOURS["object"])
        length_m = 0.12
    for name, X in tools.items():
        if X is None:
            continue
        _path_line(meshcat, name, X[:, :3, 3], PATH_COLOURS["tool"])
        set_triad(meshcat, f"{ROOT}/{name}", length_m, length_m / 20)
        _animate(visualizer, t, f"{ROOT}/{name}", X)
    return True
