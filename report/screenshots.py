"""Scene screenshots rendered by Drake (RenderEngineVtk, headless) from a run's logged positions: at the
start, at each action switch and at the end (``run_screenshots``), each seen by the view of the phase
then running; and one shot per phase (``navigation_shot``, ``landing_shot``, ``manipulation_shot``,
``phase_shot``). The views are ``diagrams.scene_views``' (the recordings' opening views come from the
same functions), fitted to this camera's field of view; the scene is the plant the runs use, so the
models are the recordings' (the I-AUV, the textured seabed, the rock, the Panda meshes)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diagrams.scene_views import look_at  # noqa: F401  (part of this module's API)

WIDTH_PX, HEIGHT_PX, FOV_Y_RAD = 640, 480, np.deg2rad(45.0)
BACKGROUND_RGBA = (0.86, 0.89, 0.93, 1.0)
LIGHTS = (
    ("camera", (0.0, 0.0, 1.0), 1.2),
    ("world", (0.35, 0.25, -1.0), 1.6),
)
"""The VTK scene's lights (frame, direction, intensity): a head light along the view and a light from
above, both directional. The glTF models (the I-AUV, the seabed, the rock) render with VTK's
physically based shading, which under its default single head light of intensity 1 shows them
about half as bright as Meshcat does."""


@dataclass(frozen=True)
class Shot:
    """One rendered instant: the image file (relative to the report), when, and what happens then."""

    path: str
    t_s: float
    label: str


VIEWS_VERSION = "2"
"""Bump when the views change (the cached screenshots are keyed by it)."""
UVMS_PHASE_VIEWS = {
    "safe_navigation": "navigation",
    "landing": "landing",
    "fixed_base_manipulation": "manipulation",
    "end": "manipulation",
}
"""Mission 1's view of each phase: navigation from above and behind, landing from the side,
manipulation close on the arm and the nodule."""
CELL_PHASE_VIEWS = {"go_to": "opening"}
"""The cell's view of each phase: both arms while they go to the grasp, then the object in the hands
close (``manipulation``, every other phase)."""


class SceneRenderer:
    """A mission's scene (plant + SceneGraph with a VTK renderer) posed from logged plant positions."""

    def __init__(self, mission: str, scenario):
        from pydrake.geometry import (
            ClippingRange,
            ColorRenderCamera,
            LightParameter,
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
        params.lights = [
            LightParameter(type="directional", frame=frame, direction=np.array(d, float), intensity=i)
            for frame, d, i in LIGHTS
        ]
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

    def view_name(self, log: dict, k: int) -> str:
        """The view of the phase running at log sample ``k``."""
        phase = log.get("phase", log.get("phase_left"))
        names = [str(n) for n in log.get("phase_names", ())]
        name = names[int(phase[k])] if phase is not None and 0 <= int(phase[k]) < len(names) else ""
        if self.mission == "uvms":
            return UVMS_PHASE_VIEWS.get(name, "navigation")
        return CELL_PHASE_VIEWS.get(name, "manipulation")

    def view(self, log: dict, k: int, name: str) -> np.ndarray:
        """The camera pose ``X_WC`` of view ``name`` (``diagrams.scene_views``) at sample ``k``."""
        from diagrams.scene_views import cell_view, uvms_view

        q = self.positions(log, k)
        if self.mission == "uvms":
            return uvms_view(self.uvms, q, name, FOV_Y_RAD).X_WC()
        return cell_view(self.cell, q, name, FOV_Y_RAD).X_WC()

    def camera(self, log: dict, k: int) -> np.ndarray:
        """The camera pose ``X_WC`` framing the work at sample ``k``: the view of the phase then."""
        return self.view(log, k, self.view_name(log, k))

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
    """What the images depend on: the run's summary, the views and the scene's models."""
    from diagrams import scene_views
    from diagrams.plants import iauv_visual, seabed_visual

    h = hashlib.sha256((run.path / "summary.json").read_bytes())
    for table in (scene_views.UVMS_DIRECTIONS_V, scene_views.CELL_DIRECTIONS_W):
        for a in table.values():
            h.update(np.asarray(a, dtype=float).tobytes())
    views = (scene_views.UVMS_FILL, scene_views.CELL_FILL, UVMS_PHASE_VIEWS, CELL_PHASE_VIEWS)
    h.update(repr(views).encode())
    versions = f"{VIEWS_VERSION} {iauv_visual.VERSION} {seabed_visual.VERSION}"
    h.update(f"{WIDTH_PX}x{HEIGHT_PX} {LIGHTS} {versions}".encode())
    return h.hexdigest()


def _renderer(run, renderers: dict | None) -> SceneRenderer:
    """The run's scene renderer, shared through ``renderers`` by the runs of one scene."""
    renderers = {} if renderers is None else renderers
    scene = (
        run.mission,
        run.summary["scenario"]["cell"]["object_length_m"] if run.mission != "uvms" else None,
    )
    if scene not in renderers:
        renderers[scene] = SceneRenderer(run.mission, run.scenario)
    return renderers[scene]


def _save(rgb: np.ndarray, path: Path) -> None:
    from PIL import Image

    # a 64-colour palette keeps the flat-shaded renders sharp at a fraction of the size
    Image.fromarray(rgb).quantize(64).save(path, optimize=True)


def run_screenshots(run, out_dir: Path, renderers: dict | None = None) -> list[Shot]:
    """Render and write ``out_dir/screenshots/<run>-<i>.png`` at the run's key instants (kept from a
    previous build when the run and the cameras are unchanged)."""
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
    renderer = _renderer(run, renderers)
    shots = []
    for i, (k, label) in enumerate(instants):
        rgb = renderer.render(renderer.positions(run.log, k), renderer.camera(run.log, k))
        name = f"{run.name}-{i}.png"
        _save(rgb, folder / name)
        shots.append(Shot(f"screenshots/{name}", float(run.log["t"][k]), label))
    stamp.write_text(key)
    return shots


PHASE_SAMPLES = {
    "navigation": ("safe_navigation", 0.5),
    "landing": ("landing", 1.0),
    "manipulation": ("fixed_base_manipulation", 1.0),
}
"""Mission 1's shot of each view: the phase it shows and where in that phase (0 its first sample, 1
its last): navigation half-way, landing at touch-down, manipulation at the end."""
CELL_PHASE_SAMPLES = {"opening": ("go_to", 0.0), "manipulation": (("carry", "cooperate"), 1.0)}
"""The cell's: both arms at the start, the object in the hands at the end of the carry (mission 2's
``carry``, mission 3's ``cooperate``)."""


def phase_sample(run, view: str) -> int | None:
    """The log sample shown by ``view`` (``PHASE_SAMPLES`` / ``CELL_PHASE_SAMPLES``), or None if the
    run never ran that phase."""
    table = PHASE_SAMPLES if run.mission == "uvms" else CELL_PHASE_SAMPLES
    if view not in table:
        raise ValueError(f"no {view!r} view for mission {run.mission!r} (views: {sorted(table)})")
    phase_names, where = table[view]
    phase_names = (phase_names,) if isinstance(phase_names, str) else phase_names
    log = run.log
    phase = log.get("phase", log.get("phase_left"))
    names = [str(n) for n in log.get("phase_names", run.summary.get("phase_names", ()))]
    found = [n for n in phase_names if n in names]
    if phase is None or not found:
        return None
    (ks,) = np.nonzero(np.asarray(phase) == names.index(found[0]))
    return None if len(ks) == 0 else int(ks[int(round(where * (len(ks) - 1)))])


def phase_shot(run, view: str, out_dir: Path, renderers: dict | None = None) -> Shot | None:
    """Render and write ``out_dir/screenshots/<run>-<view>.png``: the scene seen by ``view`` at the
    sample of ``phase_sample``; None if the run never ran that phase."""
    k = phase_sample(run, view)
    if k is None:
        return None
    renderer = _renderer(run, renderers)
    folder = Path(out_dir) / "screenshots"
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{run.name}-{view}.png"
    _save(renderer.render(renderer.positions(run.log, k), renderer.view(run.log, k, view)), folder / name)
    return Shot(f"screenshots/{name}", float(run.log["t"][k]), f"{view} ({float(run.log['t'][k]):.1f} s)")


def navigation_shot(run, out_dir: Path, renderers: dict | None = None) -> Shot | None:
    """Mission 1 navigating, seen from above and behind the vehicle (half-way through the phase)."""
    return phase_shot(run, "navigation", out_dir, renderers)


def landing_shot(run, out_dir: Path, renderers: dict | None = None) -> Shot | None:
    """Mission 1 landing, seen from the side, the seabed under the hull (at touch-down)."""
    return phase_shot(run, "landing", out_dir, renderers)


def manipulation_shot(run, out_dir: Path, renderers: dict | None = None) -> Shot | None:
    """The manipulation close: mission 1's arm at the nodule, or the cell's object in the hands (at
    the phase's end)."""
    return phase_shot(run, "manipulation", out_dir, renderers)


def load_modules() -> float:
    """Import what ``render_runs`` needs (the build's worker does this first, while the main process
    imports its own); the CPU time it took [s]."""
    import time

    c = time.process_time()
    import PIL.Image  # noqa: F401
    import pydrake.geometry  # noqa: F401
    import pydrake.systems.rendering  # noqa: F401
    import pydrake.systems.sensors  # noqa: F401
    from pydrake.common.yaml import yaml_load_typed  # noqa: F401

    import diagrams.plants.panda_cell  # noqa: F401
    import diagrams.plants.uvms  # noqa: F401
    import diagrams.scenario  # noqa: F401
    import diagrams.scene_views  # noqa: F401
    import report.results  # noqa: F401

    return time.process_time() - c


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
