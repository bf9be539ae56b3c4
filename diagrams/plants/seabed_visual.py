"""Mission 1's seabed and nodule as the eye sees them: the terrain mesh with a sediment texture (colour by
height, baked hill shading so the relief reads under any light, fine speckle), and the nodule as a rough
rock of its real size (radius ``NODULE_RADIUS_M``). Both are glTF files with a lit PBR material (glTF is
read alike by Meshcat's three.js viewer and by RenderEngineVtk, so the recording and the report's
screenshots show the same models).

Visual geometry only: the terrain function, the range sensors and the contact model use the analytic
``Terrain`` and are untouched. Files are written once per machine under the mesh cache
(``meshes.cache_root()``), named by what they are made of.
"""

from __future__ import annotations

import hashlib
import io
import tempfile
from pathlib import Path

import numpy as np

from diagrams.plants.meshes import Z_UP_TO_Y_UP, cache_root

VERSION = "1"
"""Bump when the models change (the cached files are named by it)."""
TEXTURE_PX = 512
"""Side of the seabed's square texture [px] (12 m of seabed: about 2.3 cm per pixel)."""
SEDIMENT_LOW_RGB = np.array([0.56, 0.50, 0.41])
"""Sediment colour (linear 0..1) at the lowest point of the modelled seabed: a darker grey-brown mud."""
SEDIMENT_HIGH_RGB = np.array([0.90, 0.82, 0.64])
"""Sediment colour at the highest point: pale sand."""
SUN_DIRECTION_W = np.array([-0.45, -0.35, 0.82])
"""Direction towards the light the texture's hill shading is baked with (world frame, up and from -x, -y)."""
NODULE_RGBA = (0.20, 0.15, 0.11, 1.0)
"""A manganese nodule's dark brown."""
NODULE_ROUGHNESS = 0.35
"""Radial roughness of the rock: its surface lies within (1 +- this) of the nodule's radius."""


def _write_atomically(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("wb", dir=path.parent, suffix=".tmp", delete=False) as f:
        f.write(data)
    Path(f.name).chmod(0o644)
    Path(f.name).replace(path)
    return path


def _export(scene) -> bytes:
    import trimesh

    scene.apply_transform(Z_UP_TO_Y_UP)  # glTF is y-up; Drake turns it back on load
    return trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True, merge_buffers=True)["model.gltf"]


def sediment_texture(terrain, x_range, y_range, px: int = TEXTURE_PX) -> np.ndarray:
    """The seabed's texture (px x px x 3, uint8; row 0 at ``y_range[1]``, column 0 at ``x_range[0]``):
    colour by height between ``SEDIMENT_LOW_RGB`` and ``SEDIMENT_HIGH_RGB``, times a Lambert shading
    from ``SUN_DIRECTION_W`` (0.65..1), with a fixed-seed speckle of +-4 %."""
    (x0, x1), (y0, y1) = x_range, y_range
    xs = np.linspace(x0, x1, px)
    ys = np.linspace(y1, y0, px)  # image rows run top (v = 1) to bottom (v = 0)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    h = np.asarray(terrain.height_m(X, Y), dtype=float)
    s = (h - h.min()) / max(float(np.ptp(h)), 1e-9)
    albedo = SEDIMENT_LOW_RGB + s[..., None] * (SEDIMENT_HIGH_RGB - SEDIMENT_LOW_RGB)
    n = terrain.normal(X, Y)
    sun = SUN_DIRECTION_W / np.linalg.norm(SUN_DIRECTION_W)
    # the flat floor's own shading is the reference: slopes facing the light brighten, the others darken
    lambert = np.clip(n @ sun, 0.0, 1.0) / sun[2]
    shade = np.clip(0.65 + 0.35 * lambert, 0.65, 1.0)
    rng = np.random.default_rng(20)
    speckle = 1.0 + 0.04 * rng.standard_normal((px, px, 1))
    rgb = np.clip(albedo * shade[..., None] * speckle, 0.0, 1.0)
    return (255 * rgb).round().astype(np.uint8)


def _key(*parts) -> str:
    return hashlib.sha256(" ".join([VERSION, *map(str, parts)]).encode()).hexdigest()[:16]


def seabed_gltf(terrain, x_range, y_range, resolution_m: float) -> Path:
    """The glTF file of ``terrain`` tessellated as ``Terrain.mesh`` does, textured by
    :func:`sediment_texture` (a matte PBR material: metallic 0, roughness 0.95)."""
    key = _key(
        repr(terrain),
        repr(terrain.ridges),
        list(x_range),
        list(y_range),
        resolution_m,
        TEXTURE_PX,
        SEDIMENT_LOW_RGB.tolist(),
        SEDIMENT_HIGH_RGB.tolist(),
        SUN_DIRECTION_W.tolist(),
    )
    path = cache_root() / "seabed" / f"seabed-{key}.gltf"
    if path.is_file():
        return path
    import trimesh  # only to write the file (imported, it costs seconds of a process that only reads it)
    from PIL import Image

    V, N, T = terrain.mesh(x_range, y_range, resolution_m)
    (x0, x1), (y0, y1) = x_range, y_range
    uv = np.column_stack([(V[:, 0] - x0) / (x1 - x0), (V[:, 1] - y0) / (y1 - y0)])
    image = Image.fromarray(sediment_texture(terrain, x_range, y_range))
    buffer = io.BytesIO()
    image.save(buffer, format="JPEG", quality=85)  # a JPEG texture: a fifth of the PNG's bytes
    buffer.seek(0)
    image = Image.open(buffer)
    mesh = trimesh.Trimesh(V, T, vertex_normals=N, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(
        uv=uv,
        material=trimesh.visual.material.PBRMaterial(
            baseColorTexture=image,
            baseColorFactor=[255, 255, 255, 255],
            metallicFactor=0.0,
            roughnessFactor=0.95,
        ),
    )
    scene = trimesh.Scene()
    scene.add_geometry(mesh, geom_name="seabed")
    return _write_atomically(path, _export(scene))


def nodule_rock(radius_m: float, seed: int = 7):
    """A rough, irregular rock (trimesh) of mean radius ``radius_m`` about its centre: an icosphere
    whose radius varies smoothly with direction (a few random lobes and bumps) within
    ``1 +- NODULE_ROUGHNESS``, its lowest point at ``-radius_m`` (it rests where the sphere did)."""
    import trimesh

    rock = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    d = rock.vertices / np.linalg.norm(rock.vertices, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    r = np.ones(len(d))
    for frequency, amplitude in ((1.0, 0.12), (2.0, 0.08), (4.0, 0.035), (7.0, 0.01)):
        for _ in range(3):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            r += amplitude * np.sin(frequency * np.pi * (d @ axis) + rng.uniform(0, 2 * np.pi))
    r = 1.0 + np.clip(r - 1.0, -NODULE_ROUGHNESS, NODULE_ROUGHNESS)
    r *= np.array([1.1, 0.95, 0.9]) @ np.abs(d.T) ** 2 / np.sum(d**2, axis=1)  # a flattened potato
    v = d * r[:, None] * radius_m
    v[:, 2] -= v[:, 2].min() + radius_m  # the lowest point where the sphere's was
    return trimesh.Trimesh(v, rock.faces, process=False)


def nodule_gltf(radius_m: float) -> Path:
    """The glTF file of :func:`nodule_rock` in ``NODULE_RGBA`` (rough, slightly glossy)."""
    path = cache_root() / "seabed" / f"nodule-{_key(float(radius_m), NODULE_RGBA, NODULE_ROUGHNESS)}.gltf"
    if path.is_file():
        return path
    import trimesh  # only to write the file

    rock = nodule_rock(radius_m)
    rock.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[int(round(255 * c)) for c in NODULE_RGBA],
            metallicFactor=0.0,
            roughnessFactor=0.7,
        )
    )
    scene = trimesh.Scene()
    scene.add_geometry(rock, geom_name="nodule")
    return _write_atomically(path, _export(scene))
