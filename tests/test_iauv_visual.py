"""The vehicle's procedural I-AUV visual: its lowest point is the hull bottom the altimeter and the
landing use, it stays within the hull's box lengthwise, it replaces the box in the plant's scene (the
same model in Meshcat and in the report's VTK screenshots), colours kept through glTF."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Mesh, Role, SceneGraph

from diagrams.plants.iauv_visual import COLOURS, iauv_gltf, iauv_scene, with_iauv_visual
from diagrams.plants.meshes import Z_UP_TO_Y_UP
from diagrams.plants.uvms import HULL_BOTTOM_P_V, HULL_CENTRE_V, HULL_SIZE_M, UVMS_SDF, make_uvms


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TPIK_LAB_CACHE", str(tmp_path))
    return tmp_path


def test_the_skids_are_the_hull_bottom_and_the_model_fits_the_hull():
    parts = iauv_scene(HULL_SIZE_M, HULL_BOTTOM_P_V[2])
    lo = np.min([m.bounds[0] for m, _ in parts.values()], axis=0)
    hi = np.max([m.bounds[1] for m, _ in parts.values()], axis=0)
    assert lo[2] == pytest.approx(HULL_BOTTOM_P_V[2], abs=1e-9)  # what the altimeter and landing measure from
    assert (
        -HULL_SIZE_M[0] / 2 - 1e-9 <= lo[0] and hi[0] <= HULL_SIZE_M[0] / 2 + 0.1
    )  # the camera may protrude
    assert hi[2] <= HULL_SIZE_M[2] / 2 + 0.1
    assert {"hull", "camera", "light_1", "skid_1"} <= set(parts)
    assert sum(1 for n in parts if n.startswith("thruster_")) == 6


def test_gltf_keeps_geometry_and_colours(cache):
    scene = trimesh.load(iauv_gltf(HULL_SIZE_M, HULL_BOTTOM_P_V[2]), force="scene")
    scene.apply_transform(np.linalg.inv(Z_UP_TO_Y_UP))
    assert scene.bounds[0][2] == pytest.approx(HULL_BOTTOM_P_V[2], abs=1e-6)
    colours = {tuple(int(c) for c in g.visual.material.baseColorFactor[:3]) for g in scene.geometry.values()}
    assert {
        tuple(int(round(255 * c)) for c in COLOURS[k][:3]) for k in ("hull", "camera", "light")
    } <= colours


def test_the_plant_shows_the_iauv_instead_of_the_box(cache):
    scene_graph = SceneGraph()
    uvms = make_uvms(scene_graph)
    inspector = scene_graph.model_inspector()
    frame = uvms.plant.GetBodyFrameIdOrThrow(uvms.vehicle_body.index())
    geometries = {inspector.GetName(g): g for g in inspector.GetGeometries(frame, Role.kIllustration)}
    shapes = {n: inspector.GetShape(g) for n, g in geometries.items()}
    hull = [s for n, s in shapes.items() if n.endswith("hull")]
    assert len(hull) == 1 and isinstance(hull[0], Mesh) and hull[0].extension() == ".gltf"
    # where the hull's contact and range beams are (the box moved aft of the arm in issue 18)
    (name,) = [n for n in geometries if n.endswith("hull")]
    p_V = inspector.GetPoseInFrame(geometries[name]).translation()
    np.testing.assert_allclose(p_V, HULL_CENTRE_V, atol=1e-12)
    assert not any(n.endswith("bow_marker") for n in shapes)


def test_a_vehicle_model_without_the_hull_visual_is_refused(cache):
    text = UVMS_SDF.read_text().replace('<visual name="hull">', '<visual name="shell">')
    with pytest.raises(ValueError, match="hull"):
        with_iauv_visual(text, HULL_SIZE_M, HULL_BOTTOM_P_V[2])
