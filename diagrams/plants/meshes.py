"""The Panda's ``.dae`` visuals converted once to glTF (trimesh + pycollada), decimated, cached,
colours kept.

RenderEngineVtk reads only ``.obj`` and ``.gltf``, and Meshcat recordings with glTF are about a third
of the size with ``.dae``. Every part of more than ``DECIMATE_ABOVE_FACES`` triangles keeps
``KEEP_FACES`` of them (quadric decimation, fast-simplification): one Panda's meshes go from 14 MB
to 1.9 MB, and a recording of the two-Panda cell from 18 MB to about 5 MB. glTF is y-up by
specification and Drake turns it z-up on load, so each mesh is rotated (x, y, z) -> (x, z, -y)
before export: Drake's rotation then gives back the ``.dae`` frame.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

CONVERTER_VERSION = "3"
"""Bump to invalidate every cache when the conversion changes."""
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])
"""(x, y, z) -> (x, z, -y): undone by Drake's y-up -> z-up conversion of glTF files."""


def cache_root() -> Path:
    """``$TPIK_LAB_CACHE`` if set, else ``$XDG_CACHE_HOME/tpik-lab`` (default ``~/.cache/tpik-lab``)."""
    env = os.environ.get("TPIK_LAB_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "tpik-lab"


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256(CONVERTER_VERSION.encode())
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


DECIMATE_ABOVE_FACES = 500
KEEP_FACES = 0.25
"""Parts of more triangles than this keep this fraction of them (a visual: the collision shapes are
the URDF's own, untouched)."""


def decimated(mesh, keep: float = KEEP_FACES):
    """``mesh`` with ``keep`` of its triangles (quadric decimation), its colour kept: decimation
    drops the visual, so the part gets back its material (or its main colour) without texture
    coordinates (the Panda's parts have none that an image uses)."""
    import trimesh

    if len(mesh.faces) <= DECIMATE_ABOVE_FACES:
        return mesh
    # The .dae parts are triangle soups (three vertices of their own per triangle): merged first,
    # or decimation collapses each triangle alone and leaves holes.
    merged = mesh.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    out = merged.simplify_quadric_decimation(percent=1.0 - keep)
    trimesh.repair.fix_normals(out)
    visual = mesh.visual
    if getattr(visual, "kind", None) == "texture" and getattr(visual.material, "image", None) is None:
        out.visual = trimesh.visual.TextureVisuals(material=visual.material)
    else:
        color = visual.main_color if hasattr(visual, "main_color") else visual.material.main_color
        out.visual = trimesh.visual.TextureVisuals(
            material=trimesh.visual.material.PBRMaterial(baseColorFactor=color)
        )
    return out


def convert_dae(dae: Path, gltf: Path) -> None:
    """One ``.dae`` -> one self-contained, decimated ``.gltf`` (buffers embedded), colours kept."""
    import trimesh

    scene = trimesh.load(dae, force="scene")
    for name, mesh in list(scene.geometry.items()):
        scene.geometry[name] = decimated(mesh)
    scene.apply_transform(Z_UP_TO_Y_UP)
    gltf.write_bytes(trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True)["model.gltf"])


@functools.cache
def converted_meshes(source_dir: Path) -> Path:
    """The folder of ``<name>.gltf`` for every ``<name>.dae`` in ``source_dir``, converted on first
    use and cached under :func:`cache_root` by a digest of the sources (written atomically)."""
    source_dir = Path(source_dir)
    daes = sorted(source_dir.glob("*.dae"))
    if not daes:
        raise FileNotFoundError(f"no .dae meshes in {source_dir}")
    target = cache_root() / "meshes" / f"{source_dir.parent.parent.name}-{_digest(daes)}"
    if all((target / f"{d.stem}.gltf").is_file() for d in daes):
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        for dae in daes:
            convert_dae(dae, tmp / f"{dae.stem}.gltf")
        try:
            tmp.rename(target)
        except OSError:  # another process converted the same sources first: keep its copy
            if not target.is_dir():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
