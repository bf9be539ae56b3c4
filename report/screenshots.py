"""Scene screenshots rendered by Drake (RenderEngineVtk, headless) from a run's logged positions:
at the start, at each action switch and at the end."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

WIDTH_PX, HEIGHT_PX, FOV_Y_RAD = 640, 480, np.deg2rad(45.0)
BACKGROUND_RGBA = (0.86, 0.89, 0.93, 1.0)


@dataclass(frozen=True)
class Shot:
    """One rendered instant: the image file (relative to the report), when, and what happens then."""

    path: str
    t_s: float
    label: str


def look_at(eye, target) -> np.ndarray:
    """``X_WC`` of a camera at ``eye`` looking at ``target`` with world z up (Drake's camera frame:
    +x right, +y down, +z forward)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
    X[:3, 3] = eye
    return X


class SceneRenderer:
    """A mission's scene (plant + SceneGraph with a VTK renderer) posed from logged plant positions."""

    def __init__(self, mission: str, scenario):
        from pydrake.geometry import (
            ClippingRange,
            ColorRenderCamera,
            MakeRenderEngineVtk,
            RenderCameraCore,
            RenderEngineVtkParams,
            SceneGraph,
        )
        from pydrake.math import RigidTransform
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.rendering import MultibodyPositionToGeometryPose
        from pydrake.systems.sensors import CameraInfo

        builder = DiagramBuilder()
        self._scene_graph = builder.AddSystem(SceneGraph())
        params = RenderEngineVtkParams()
        params.default_clear_color = np.array(BACKGROUND_RGBA[:3])
        self._scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(params))
        self.mission = mission
        if mission in ("bimanual", "cooperative"):
            from diagrams.plants.panda_cell import make_panda_cell

            c = scenario.cell
            X_WO = np.eye(4)
            X_WO[:3, 3] = c.object_origin_m
            self.cell = make_panda_cell(self._scene_graph, c.object_length_m, RigidTransform(X_WO))
            plant = self.cell.plant
        elif mission == "uvms":
            from diagrams.plants.uvms import make_uvms

            self.uvms = make_uvms(self._scene_graph)
            plant = self.uvms.plant
        else:
            raise ValueError(f"no scene for mission {mission!r}")
        self.plant = plant
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        builder.Connect(
            to_pose.get_output_port(), self._scene_graph.get_source_pose_port(plant.get_source_id())
        )
        builder.ExportInput(to_pose.get_input_port(), "q")
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._sg_context = self._scene_graph.GetMyContextFromRoot(self._context)
        core = RenderCameraCore(
            "vtk",
            CameraInfo(WIDTH_PX, HEIGHT_PX, FOV_Y_RAD),
            ClippingRange(0.02, 100.0),
            RigidTransform(),
        )
        self._camera = ColorRenderCamera(core, False)

    def positions(self, log: dict, k: int) -> np.ndarray:
        """The plant positions at log sample ``k``."""
        from pydrake.math import RigidTransform

        if self.mission == "uvms":
            return self.uvms.positions(log["eta"][k], log["q"][k])
        return self.cell.positions(log["q_left"][k], log["q_right"][k], RigidTransform(log["X_WO"][k]))

    def camera(self, log: dict, k: int) -> np.ndarray:
        """The camera pose ``X_WC`` framing the robots at sample ``k``."""
        if self.mission == "uvms":
            from diagrams.plants.uvms import CAMERA_EYE_V_M, CAMERA_TARGET_V_M, X_WV_from_eta

            X_WV = X_WV_from_eta(log["eta"][k])
            return look_at(X_WV.multiply(CAMERA_EYE_V_M), X_WV.multiply(CAMERA_TARGET_V_M))
        from diagrams.plants.panda_cell import CELL_CAMERA_EYE_M, CELL_CAMERA_TARGET_M

        return look_at(CELL_CAMERA_EYE_M, CELL_CAMERA_TARGET_M)

    def render(self, q: np.ndarray, X_WC: np.ndarray) -> np.ndarray:
        """An RGB image (H x W x 3, uint8) of the scene at plant positions ``q``."""
        from pydrake.math import RigidTransform

        self._diagram.get_input_port(0).FixValue(self._context, q)
        query = self._scene_graph.get_query_output_port().Eval(self._sg_context)
        image = query.RenderColorImage(self._camera, self._scene_graph.world_frame_id(), RigidTransform(X_WC))
        return np.array(image.data[:, :, :3], copy=True)


def key_instants(run) -> list[tuple[int, str]]:
    """Log sample indices of the start, of each action switch and of the end, with a label."""
    t = run.log["t"]
    out = [(0, f"start ({run.summary['phase_names'][0]})")]
    for sw in run.switches:
        k = int(np.searchsorted(t, sw["t_s"]))
        out.append((min(k, len(t) - 1), f"{sw['from']} -> {sw['to']}"))
    out.append((len(t) - 1, f"end ({run.summary['run']['ended_by']})"))
    return out


def _cache_key(run) -> str:
    """What the images depend on: the run's summary and the camera poses."""
    from diagrams.plants import panda_cell, uvms

    h = hashlib.sha256((run.path / "summary.json").read_bytes())
    for a in (
        panda_cell.CELL_CAMERA_EYE_M,
        panda_cell.CELL_CAMERA_TARGET_M,
        uvms.CAMERA_EYE_V_M,
        uvms.CAMERA_TARGET_V_M,
    ):
        h.update(np.asarray(a, dtype=float).tobytes())
    h.update(f"{WIDTH_PX}x{HEIGHT_PX}".encode())
    return h.hexdigest()


def run_screenshots(run, out_dir: Path, renderers: dict | None = None) -> list[Shot]:
    """Render and write ``out_dir/screenshots/<run>-<i>.png`` at the run's key instants (kept from a
    previous build when the run and the cameras are unchanged)."""
    from PIL import Image

    folder = Path(out_dir) / "screenshots"
    folder.mkdir(parents=True, exist_ok=True)
    instants = key_instants(run)
    key, stamp = _cache_key(run), folder / f"{run.name}.key"
    names = [f"{run.name}-{i}.png" for i in range(len(instants))]
    if stamp.is_file() and stamp.read_text() == key and all((folder / n).is_file() for n in names):
        return [
            Shot(f"screenshots/{n}", float(run.log["t"][k]), label)
            for n, (k, label) in zip(names, instants, strict=True)
        ]
    renderers = {} if renderers is None else renderers
    scene = (
        run.mission,
        run.summary["scenario"]["cell"]["object_length_m"] if run.mission != "uvms" else None,
    )
    if scene not in renderers:
        renderers[scene] = SceneRenderer(run.mission, run.scenario)
    renderer = renderers[scene]
    shots = []
    for i, (k, label) in enumerate(instants):
        rgb = renderer.render(renderer.positions(run.log, k), renderer.camera(run.log, k))
        name = f"{run.name}-{i}.png"
        # a 64-colour palette keeps the flat-shaded renders sharp at a fraction of the size
        Image.fromarray(rgb).quantize(64).save(folder / name, optimize=True)
        shots.append(Shot(f"screenshots/{name}", float(run.log["t"][k]), label))
    stamp.write_text(key)
    return shots


def render_runs(results_dir: str, names: list[str], out_dir: str) -> dict[str, list[Shot] | str]:
    """Screenshots of the named runs (a worker process runs this while the figures are made):
    name -> its shots, or the one-line reason they could not be rendered."""
    from report.results import load_runs

    runs = load_runs(results_dir)
    renderers: dict = {}
    out: dict[str, list[Shot] | str] = {}
    for name in names:
        if name not in runs:
            continue
        try:
            out[name] = run_screenshots(runs[name], Path(out_dir), renderers)
        except Exception as e:  # no OpenGL, a broken mesh: the report says so instead of failing
            out[name] = f"{type(e).__name__}: {e}".replace("\n", " ")[:300]
    return out
