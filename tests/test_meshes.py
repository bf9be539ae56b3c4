"""The Panda's visuals converted to glTF (geometry in the .dae frame, decimated, colours kept, cached) and the
scene rendered by RenderEngineVtk from them (the report's screenshots)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from diagrams.plants.meshes import DECIMATE_ABOVE_FACES, Z_UP_TO_Y_UP, converted_meshes
from diagrams.plants.panda_cell import example_robot_data_share_dir

VISUAL = "robots/panda_description/meshes/visual"


@pytest.fixture(scope="module")
def gltf_dir(tmp_path_factory):
    """A conversion into a fresh cache (the tests check the converter, not an old cached copy)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TPIK_LAB_CACHE", str(tmp_path_factory.mktemp("cache")))
        converted_meshes.cache_clear()
        try:
            yield converted_meshes(example_robot_data_share_dir() / VISUAL)
        finally:
            converted_meshes.cache_clear()


def _colours(scene) -> set[tuple[int, ...]]:
    out = set()
    for g in scene.geometry.values():
        material = g.visual.material
        colour = getattr(material, "baseColorFactor", None)
        if colour is None:
            colour = material.main_color
        out.add(tuple(int(round(c)) for c in np.asarray(colour, dtype=float)[:3]))
    return out


def test_every_mesh_keeps_its_shape_and_colours_with_fewer_triangles(gltf_dir):
    """Decimated (a quarter of the triangles of every large part), the meshes keep their extent to
    2 mm, their surface area to 5 % (a triangle soup decimated unmerged loses most of it: holes) and
    every colour; one Panda's meshes fit in 2.5 MB (a cell recording holds two)."""
    daes = sorted((example_robot_data_share_dir() / VISUAL).glob("*.dae"))
    assert len(daes) == 10
    for dae in daes:
        source = trimesh.load(dae, force="scene")
        converted = trimesh.load(gltf_dir / f"{dae.stem}.gltf", force="scene")
        # Drake turns glTF y-up into z-up: undoing the export's rotation must give the .dae frame back
        converted.apply_transform(np.linalg.inv(Z_UP_TO_Y_UP))
        np.testing.assert_allclose(converted.bounds, source.bounds, atol=2e-3, err_msg=dae.name)
        area = sum(g.area for g in converted.geometry.values())
        assert area == pytest.approx(sum(g.area for g in source.geometry.values()), rel=0.05), dae.name
        faces = sum(len(g.faces) for g in converted.geometry.values())
        large = sum(len(g.faces) for g in source.geometry.values() if len(g.faces) > DECIMATE_ABOVE_FACES)
        small = sum(len(g.faces) for g in source.geometry.values() if len(g.faces) <= DECIMATE_ABOVE_FACES)
        assert faces <= small + 0.3 * large, dae.name
        assert _colours(converted) == _colours(source), dae.name
    assert sum(p.stat().st_size for p in gltf_dir.glob("*.gltf")) < 2.5e6


def test_conversion_is_cached(gltf_dir, monkeypatch):
    monkeypatch.setenv("TPIK_LAB_CACHE", str(gltf_dir.parent.parent))
    mtimes = {p: p.stat().st_mtime_ns for p in gltf_dir.glob("*.gltf")}
    converted_meshes.cache_clear()
    try:
        assert converted_meshes(example_robot_data_share_dir() / VISUAL) == gltf_dir
    finally:
        converted_meshes.cache_clear()
    assert {p: p.stat().st_mtime_ns for p in gltf_dir.glob("*.gltf")} == mtimes


def test_the_cell_renders_with_its_panda_meshes():
    """RenderEngineVtk ignores .dae visuals: with the glTF ones the arms appear in the image."""
    from diagrams.scenario import Scenario
    from report.screenshots import BACKGROUND_RGBA, SceneRenderer

    scenario = Scenario()
    renderer = SceneRenderer("bimanual", scenario)
    c = scenario.cell
    X_WO = np.eye(4)
    X_WO[:3, 3] = c.object_origin_m
    log = {"q_left": [c.q0_left_rad], "q_right": [c.q0_right_rad], "X_WO": [X_WO]}
    rgb = renderer.render(renderer.positions(log, 0), renderer.camera(log, 0)).astype(int)
    background = np.round(np.array(BACKGROUND_RGBA[:3]) * 255).astype(int)
    table = np.round(np.array([0.55, 0.42, 0.30]) * 255).astype(int)
    far_from = [np.max(np.abs(rgb - ref), axis=2) > 40 for ref in (background, table)]
    # the Panda links are white and grey: bright, unsaturated pixels that are neither sky nor table
    bright = (rgb.min(axis=2) > 120) & (rgb.max(axis=2) - rgb.min(axis=2) < 30)
    robot = far_from[0] & far_from[1] & bright
    assert robot.mean() > 0.02, f"only {robot.mean():.4f} of the image looks like the arms"
