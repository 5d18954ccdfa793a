"""Containers, obstacles and bodies from mesh files: STL (binary or ASCII), OBJ and PLY.

:func:`read_mesh` reads a file with ``trimesh`` (a well-kept mesh library whose only dependency is NumPy; its
loaders merge the duplicated vertices of an STL's separate facets, so that a closed surface reads as closed) and
returns a :class:`wsph.geometry.TriangleMesh`: the same closed-surface checks as a mesh given as arrays (every edge
shared by exactly two faces, a volume enclosed, faces turned outwards where the file winds them inwards), its
errors naming the file. Quads and polygons are split into triangles by the loader.

Units and axes: a file's coordinates are taken in metres times ``scale`` (``scale = 0.001`` for a file in
millimetres), in wsph's frame (y up): a file exported Z up needs its axes turned before (or a USD stage, which
records its up axis, :mod:`wsph.scenes.usd_scene`).
"""

from __future__ import annotations

import math
import os

import numpy as np

from .geometry import TriangleMesh

__all__ = ["read_mesh", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".stl", ".obj", ".ply")


def read_mesh(path, scale: float = 1.0, name: str = "mesh file", device="cpu") -> TriangleMesh:
    """The closed triangle mesh in an STL, OBJ or PLY file, as a :class:`~wsph.geometry.TriangleMesh` [m].

    Args:
        path: the file (``.stl``, ``.obj`` or ``.ply``; the suffix picks the reader).
        scale: metres per unit of the file's coordinates [m], > 0.
        name: what errors call the file's role (``--container-mesh``, ``container_meshes[0]``, ...).
        device: Warp device of the mesh's queries.

    Raises:
        ValueError: naming ``name`` and the file where it is missing, a folder, of another suffix, unreadable,
            without triangles, or not a closed surface (:class:`~wsph.geometry.TriangleMesh`'s checks).
    """
    path = os.fspath(path)
    label = f"{name} {path!r}"
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"{name}: scale must be a positive number of metres per file unit, got {scale!r}")
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in MESH_SUFFIXES:
        raise ValueError(f"{label}: must end in one of {', '.join(MESH_SUFFIXES)}, got {suffix or 'no suffix'!r}")
    if os.path.isdir(path):
        raise ValueError(f"{label} is a folder, not a mesh file")
    if not os.path.isfile(path):
        raise ValueError(f"{label} does not exist")
    import trimesh

    try:
        mesh = trimesh.load(path, file_type=suffix[1:], force="mesh", process=True)
    except Exception as exc:  # noqa: BLE001 - each loader raises its own kinds: all mean "not a readable mesh"
        raise ValueError(f"{label} cannot be read as {suffix[1:].upper()}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{label} holds no triangles")
    try:
        return TriangleMesh(np.asarray(mesh.vertices, dtype=np.float64) * float(scale),
                            np.asarray(mesh.faces, dtype=np.int64), device=device)
    except ValueError as exc:
        raise ValueError(f"{label}: {exc}") from None
