"""The UVMS vehicle's visual model, built procedurally: a rounded hull on two skids, four horizontal and
two vertical thrusters in ducts, a camera and two lights at the bow (trimesh primitives, one glTF file).

Visual geometry only: the hull's size, its bottom (the skids' underside, where the altimeter sits) and
the vehicle frame are the model's (``HULL_SIZE_M``, ``HULL_BOTTOM_P_V``); collisions, masses and the
arm are untouched. The file is written once per machine under the mesh cache (``meshes.cache_root()``).
"""

from __future__ import annotations

import hashlib
import re
import tempfile
from pathlib import Path

import numpy as np

from diagrams.plants.meshes import Z_UP_TO_Y_UP, cache_root

VERSION = "1"
"""Bump when the model changes (the cached file is named by it and the hull size)."""
COLOURS = {
    "hull": (0.95, 0.72, 0.10, 1.0),  # the ROBUST vehicle's yellow
    "frame": (0.20, 0.21, 0.23, 1.0),
    "thruster": (0.12, 0.12, 0.13, 1.0),
    "camera": (0.02, 0.02, 0.03, 1.0),
    "light": (0.95, 0.95, 0.88, 1.0),
    "bow": (0.85, 0.15, 0.10, 1.0),
}


def _place(mesh, R=None, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    mesh.apply_transform(T)
    return mesh


_Y_TO_X = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
"""Rotation taking a primitive's z axis onto x (about y by +90 deg)."""


def iauv_scene(hull_size_m, bottom_z_m: float):
    """The parts (trimesh meshes, name -> (mesh, colour)) in the vehicle frame V (x forward, z up):
    a capsule hull ``hull_size_m = (length, width, height)`` whose lowest point, the skids', is
    ``bottom_z_m``."""
    import trimesh

    length, width, height = (float(v) for v in hull_size_m)
    skid_h = 0.12 * height
    body_h = height - skid_h
    z_body = bottom_z_m + skid_h + body_h / 2
    parts = {}
    r = body_h / 2
    hull = trimesh.creation.capsule(height=max(length - 2 * r, 0.01), radius=r, count=[24, 12])
    hull.apply_scale([1.0, (0.8 * width / 2) / r, 1.0])  # an oval section, narrower than the frame
    parts["hull"] = (_place(hull, _Y_TO_X, (0.0, 0.0, z_body)), COLOURS["hull"])
    for side in (-1, 1):  # skids: two runners under the hull
        skid = trimesh.creation.box((0.9 * length, 0.06, skid_h))
        parts[f"skid_{side}"] = (
            _place(skid, None, (0.0, side * 0.38 * width, bottom_z_m + skid_h / 2)),
            COLOURS["frame"],
        )
        for x in (-0.3 * length, 0.3 * length):  # struts from the runners to the hull
            strut = trimesh.creation.box((0.05, 0.05, skid_h + 0.2 * body_h))
            parts[f"strut_{side}_{x:+.2f}"] = (
                _place(strut, None, (x, side * 0.38 * width, bottom_z_m + (skid_h + 0.2 * body_h) / 2)),
                COLOURS["frame"],
            )
    duct_r = 0.09 * height + 0.02
    for sx in (-1, 1):  # horizontal thrusters in ducts at the four corners, axes along x
        for sy in (-1, 1):
            duct = trimesh.creation.annulus(r_min=0.8 * duct_r, r_max=duct_r, height=0.16, sections=24)
            p = (sx * 0.36 * length, sy * 0.5 * width, z_body)
            parts[f"thruster_h_{sx}_{sy}"] = (_place(duct, _Y_TO_X, p), COLOURS["thruster"])
            hub = trimesh.creation.cylinder(radius=0.3 * duct_r, height=0.14, sections=12)
            parts[f"hub_h_{sx}_{sy}"] = (_place(hub, _Y_TO_X, p), COLOURS["frame"])
    for sy in (-1, 1):  # vertical thrusters on the top, axes along z
        duct = trimesh.creation.annulus(r_min=0.8 * duct_r, r_max=duct_r, height=0.12, sections=24)
        parts[f"thruster_v_{sy}"] = (
            _place(duct, None, (0.0, sy * 0.25 * width, z_body + r)),
            COLOURS["thruster"],
        )
    camera = trimesh.creation.cylinder(radius=0.07, height=0.16, sections=20)  # camera housing at the bow
    parts["camera"] = (_place(camera, _Y_TO_X, (length / 2, 0.0, z_body - 0.25 * r)), COLOURS["camera"])
    for sy in (-1, 1):  # two lights beside it
        light = trimesh.creation.icosphere(subdivisions=2, radius=0.06)
        parts[f"light_{sy}"] = (
            _place(light, None, (length / 2 - 0.05, sy * 0.25 * width, z_body - 0.2 * r)),
            COLOURS["light"],
        )
    bow = trimesh.creation.box((0.04, 0.4 * width, 0.25 * body_h))  # the bow marker the scenes had
    parts["bow"] = (_place(bow, None, (length / 2 - 0.02, 0.0, z_body + 0.55 * r)), COLOURS["bow"])
    return parts


def iauv_gltf(hull_size_m, bottom_z_m: float) -> Path:
    """The glTF file of :func:`iauv_scene` (written once, atomically, named by its parameters)."""
    key = hashlib.sha256(
        f"{VERSION} {list(map(float, hull_size_m))} {float(bottom_z_m)}".encode()
    ).hexdigest()[:16]
    path = cache_root() / "iauv" / f"iauv-{key}.gltf"
    if path.is_file():
        return path
    import trimesh  # only to write the file (imported, it costs seconds of a process that only reads it)

    scene = trimesh.Scene()
    for name, (mesh, colour) in iauv_scene(hull_size_m, bottom_z_m).items():
        mesh.visual = trimesh.visual.TextureVisuals(
            material=trimesh.visual.material.PBRMaterial(
                baseColorFactor=[int(round(255 * c)) for c in colour], metallicFactor=0.1, roughnessFactor=0.6
            )
        )
        scene.add_geometry(mesh, geom_name=name)
    scene.apply_transform(Z_UP_TO_Y_UP)  # glTF is y-up; Drake turns it back on load
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("wb", dir=path.parent, suffix=".tmp", delete=False) as f:
        f.write(
            trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True, merge_buffers=True)["model.gltf"]
        )
    Path(f.name).replace(path)
    return path


_POSE = re.compile(r"<pose>[^<]*</pose>")
_HULL_VISUAL = re.compile(r'<visual name="(hull|bow_marker)">.*?</visual>', re.S)


def with_iauv_visual(sdf_text: str, hull_size_m, bottom_z_m: float) -> str:
    """The vehicle's SDFormat with its box hull (and bow marker) visuals replaced by the I-AUV mesh."""
    found = {m[1] for m in _HULL_VISUAL.finditer(sdf_text)}
    if "hull" not in found:
        raise ValueError('uvms.sdf: no <visual name="hull"> to replace with the I-AUV model')
    uri = iauv_gltf(hull_size_m, bottom_z_m).as_uri()
    # The mesh is built about the hull box's centre: it takes the box visual's pose in V.
    box = next(m[0] for m in _HULL_VISUAL.finditer(sdf_text) if m[1] == "hull")
    pose = _POSE.search(box)
    pose_xml = pose[0] if pose else ""
    visual = f'<visual name="hull">{pose_xml}<geometry><mesh><uri>{uri}</uri></mesh></geometry></visual>'
    return _HULL_VISUAL.sub(lambda m: visual if m[1] == "hull" else "", sdf_text)
