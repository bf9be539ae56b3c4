"""The Panda's ``.dae`` visuals converted once to glTF (trimesh + pycollada), cached, colours kept.

RenderEngineVtk reads only ``.obj`` and ``.gltf``, and Meshcat recordings with glTF are about a third
of the size with ``.dae``. glTF is y-up by specification and Drake turns it z-up on load, so each mesh
is rotated (x, y, z) -> (x, z, -y) before export: Drake's rotation then gives back the ``.dae`` frame.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

CONVERTER_VERSION = "1"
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


def convert_dae(dae: Path, gltf: Path) -> None:
    """One ``.dae`` -> one self-contained ``.gltf`` (buffers embedded), materials and colours kept."""
    import trimesh

    scene = trimesh.load(dae, force="scene")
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
