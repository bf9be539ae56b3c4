"""What a user sees on opening a recording (issue 20), measured in the browser: short real runs of the
UVMS (ex1) and of the Panda cell (ex2) write their recordings, Debian's chromium (driven by Playwright)
opens each, the animation is put at its start, and the opening view is rendered three times: as it
is, without the robot, and without the robot and the seabed (Meshcat's ``visible`` property). The
pixels that change are the robot's and the seabed's:

- the robot fills at least ``MIN_ROBOT_FRACTION`` of the view and spans at least a third of its height;
- the seabed fills at least ``MIN_SEABED_FRACTION`` of the UVMS view and its mean luminance (Rec. 709
  weights on the displayed 0..1 values) is at least ``MIN_SEABED_LUMINANCE`` (the near-black seabed the
  issue reports measured about 0.1).

Without a browser: a fitted view spans what it was asked to and centres it, and the report's per-phase
shots (VTK) of the same run exist for the phases it ran and are not blank.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from diagrams.run import run_scenario
from diagrams.scenario import load_scenario
from diagrams.scene_views import MAX_WIDTH_FILL, fit_view, image_extent, look_at

ROOT = Path(__file__).resolve().parents[1]
SHORT_S = 0.5
"""Simulated time of each run [s]: the opening view is the first frame."""
VIEWPORT = {"width": 1000, "height": 750}
MIN_ROBOT_FRACTION = 0.10
"""The robot's share of the opening view's pixels (issue 20's done-when)."""
MIN_ROBOT_HEIGHT_FRACTION = 1 / 3
"""The robot's rows from its top to its bottom pixel, as a share of the view's height."""
MIN_SEABED_FRACTION = 0.10
MIN_SEABED_LUMINANCE = 0.30
"""Mean luminance (0..1) of the seabed's pixels; the textured sediment measures about 0.7."""
DIFFERS = 24
"""A pixel belongs to what was hidden when some channel changed by more than this (of 255)."""
ROBOTS = {
    "ex1": ["drake/visualizer/uvms"],
    "ex2": ["drake/visualizer/panda_left", "drake/visualizer/panda_right"],
}
"""The Meshcat paths of each recording's robot (the scene's other paths stay drawn)."""
SEABED = {"ex1": ["drake/visualizer/seabed"]}
SETTLED_JS = """() => { let n = 0, maps = 0, ready = 0;
  viewer.scene.traverse(o => { if (o.isMesh) { n++; const m = o.material;
    if (m && m.map) { maps++; if (m.map.image && m.map.image.width > 0) ready++; } } });
  return [n, maps, ready]; }"""
"""Meshes in the scene, textured materials, textures decoded (glTF files load asynchronously)."""


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("views")
    paths = {}
    for name in ROBOTS:
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        scenario.duration_s = SHORT_S
        scenario.recording.meshcat_recording = True
        run_scenario(scenario, out / name, compare_variants=False)
        paths[name] = out / name / "recording.html"
    return paths


def _wait_until_loaded(page, timeout_s: float = 60.0) -> None:
    """Until the scene's mesh count holds for a second and every texture is decoded."""
    last, steady = None, 0
    for _ in range(int(timeout_s / 0.25)):
        n, maps, ready = page.evaluate(SETTLED_JS)
        steady = steady + 1 if (n, maps, ready) == last and ready == maps and n > 0 else 0
        last = (n, maps, ready)
        if steady >= 4:
            return
        page.wait_for_timeout(250)
    raise AssertionError(f"the recording's scene did not settle: {last} (meshes, textures, decoded)")


def _render(page, hidden: list[str]) -> np.ndarray:
    """The view (H x W x 3, uint8) with the scene paths ``hidden`` (and the task marks) not drawn."""
    from PIL import Image

    page.evaluate(
        """(hidden) => {
          viewer.animator.seek(0); viewer.animator.pause();
          for (const p of ['task', 'drake/visualizer/uvms', 'drake/visualizer/seabed',
                           'drake/visualizer/panda_left', 'drake/visualizer/panda_right'])
            viewer.set_property(p.split('/'), 'visible', !hidden.includes(p) && p !== 'task');
          viewer.set_dirty(); viewer.render(); }""",
        hidden,
    )
    page.wait_for_timeout(300)
    canvas = page.locator("canvas").first
    return np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB"))


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.any(np.abs(a.astype(int) - b.astype(int)) > DIFFERS, axis=2)


def opening_view_measures(browser, recording: Path, name: str, out_png: Path) -> dict[str, float]:
    """The robot's and the seabed's shares of the opening view, the robot's height share and the
    seabed's mean luminance (0..1); the view is saved as ``out_png``."""
    from PIL import Image

    view = browser.new_page(viewport=VIEWPORT)
    try:
        view.goto(recording.resolve().as_uri(), wait_until="load", timeout=120_000)
        _wait_until_loaded(view)
        full = _render(view, [])
        no_robot = _render(view, ROBOTS[name])
        bare = _render(view, ROBOTS[name] + SEABED.get(name, []))
    finally:
        view.close()
    Image.fromarray(full).save(out_png)
    robot = _changed(full, no_robot)
    rows = np.nonzero(robot.any(axis=1))[0]
    seabed = _changed(no_robot, bare)
    rgb = no_robot[seabed].astype(float) / 255.0
    return {
        "robot_fraction": float(robot.mean()),
        "robot_height_fraction": float((rows[-1] - rows[0] + 1) / robot.shape[0]) if len(rows) else 0.0,
        "seabed_fraction": float(seabed.mean()),
        "seabed_luminance": float((rgb @ [0.2126, 0.7152, 0.0722]).mean()) if len(rgb) else 0.0,
    }


@pytest.mark.parametrize("name", list(ROBOTS))
def test_opening_view_shows_the_robot_large_and_the_seabed_lit(browser, recordings, tmp_path, name):
    m = opening_view_measures(browser, recordings[name], name, tmp_path / f"{name}-opening.png")
    print(name, {k: round(v, 3) for k, v in m.items()})
    assert m["robot_fraction"] >= MIN_ROBOT_FRACTION, m
    assert m["robot_height_fraction"] >= MIN_ROBOT_HEIGHT_FRACTION, m
    if name in SEABED:
        assert m["seabed_fraction"] >= MIN_SEABED_FRACTION, m
        assert m["seabed_luminance"] >= MIN_SEABED_LUMINANCE, m


def test_a_fitted_view_spans_its_fill_and_centres_the_points():
    rng = np.random.default_rng(1)
    points = rng.uniform([-1.0, -0.3, -0.2], [1.0, 0.3, 0.4], size=(30, 3)) + [10.0, 40.0, -38.0]
    for direction, fill in (([-0.4, -1.0, 1.1], 0.6), ([1.0, -1.0, 0.75], 0.3), ([0.0, 0.0, 1.0], 0.5)):
        view = fit_view(points, direction, fill, np.deg2rad(60.0), pad_m=0.0)
        h, w = image_extent(points, view.eye_W, view.target_W, np.deg2rad(60.0))
        assert (h == pytest.approx(fill, abs=1e-3) and w <= MAX_WIDTH_FILL + 1e-9) or (
            w == pytest.approx(MAX_WIDTH_FILL, abs=1e-3) and h <= fill
        ), (direction, h, w)
        X = look_at(view.eye_W, view.target_W)
        p_C = (points - X[:3, 3]) @ X[:3, :3]
        u, v = p_C[:, 0] / p_C[:, 2], p_C[:, 1] / p_C[:, 2]
        assert abs(u.min() + u.max()) < 1e-3 and abs(v.min() + v.max()) < 1e-3  # centred in the image


def test_report_phase_shots_exist_for_the_phases_run(recordings, tmp_path):
    from PIL import Image

    from report.results import load_runs
    from report.screenshots import landing_shot, navigation_shot, phase_shot

    runs = load_runs(recordings["ex1"].parent.parent)
    renderers: dict = {}
    shot = navigation_shot(runs["ex1"], tmp_path, renderers)
    assert shot is not None and shot.t_s <= SHORT_S
    image = np.asarray(Image.open(tmp_path / shot.path).convert("RGB")).reshape(-1, 3)
    assert len(np.unique(image, axis=0)) > 16  # a scene, not a blank
    assert landing_shot(runs["ex1"], tmp_path, renderers) is None  # a 0.5 s run never lands
    assert phase_shot(runs["ex2"], "opening", tmp_path, renderers) is not None
    with pytest.raises(ValueError, match="landing"):
        phase_shot(runs["ex2"], "landing", tmp_path, renderers)
