"""ParaView output: a stage that ``wsph run`` wrote (:mod:`wsph.usd`, :mod:`wsph.frames`) as VTK files.

:func:`export_vtk` reads the stage frame by frame and writes, for each frame and each part of the scene, one VTK XML
unstructured grid (``.vtu``) of ``vertex`` cells, one per particle, through ``meshio`` (pure Python); and one
``.pvd`` collection that lists every file with its simulation time, so that ParaView opens the whole run, every
part, as one time-dependent multiblock dataset (File > Open ``STEM.pvd``).

Parts, numbered in this order as the collection's ``part`` attribute and named by its ``name`` attribute (the block
names ParaView shows):

* ``fluid``: ``/World/fluid``, the fluid particles of each frame (with open boundaries, their number changes from
  frame to frame);
* ``boundary``: ``/World/boundary``, the walls' or ghosts' particles, where the stage has them: written every frame,
  as the stage holds them (their pressure and density change);
* ``body_<name>``: each rigid body ``/World/bodies/<name>``, its wall particles moved from the body frame to the
  world by the frame's pose (translate and orient);
* ``surface``: ``/World/surface``, the liquid's free surface (:mod:`wsph.surface`), where the stage has it: its
  triangles as ``triangle`` cells;
* ``probes``: ``/World/probes``, a point per probe or gauge (in the order of ``STEM.probes.csv``'s columns), where
  the stage has them.

Point data, SI units as in the stage: ``velocity`` [m/s] (3 components), ``id`` (stable across frames) and
``width`` (the particle's diameter) [m] from the Points' ``velocities``, ``ids`` and ``widths``, and every vertex
primvar under its own name: ``density`` [kg/m^dim], ``pressure`` [Pa], ``mass`` [kg], ``internalEnergy`` [J/kg] and
``temperature`` [K] with an energy equation, a probe's ``reading`` [Pa, or m for a gauge]. The bodies' particles
carry ``width`` only (the stage holds nothing else for them; their forces are in ``STEM.bodies.csv``), the surface
its ``normal`` where the stage has normals. Positions are in metres (``metersPerUnit`` 1), in the stage's frame
(``upAxis`` Y; a 2-D run lies in the plane z = 0). Values are written as the stage stores them (float32; ids int64),
so a field read back equals the stage's bit for bit.

Time: a frame at time code c has the time c / ``timeCodesPerSecond`` [s] in the collection, the simulation time
(:mod:`wsph.usd`).

Memory: one frame at a time is read and written; a stage of value-clip chunks is composed by USD, which reads a
chunk's samples as they are asked for.
"""

from __future__ import annotations

import os
from xml.etree import ElementTree

import meshio
import numpy as np
from pxr import Usd, UsdGeom

from .usd import world_points

__all__ = ["export_vtk", "check_vtk_dir"]


def _open(usd_path):
    """The stage at ``usd_path`` and its fluid Points prim, or a ``ValueError`` naming ``usd_path``."""
    path = os.fspath(usd_path)
    if not os.path.isfile(path):
        raise ValueError(f"usd_path: no file at {path!r}")
    try:
        stage = Usd.Stage.Open(path)
    except Exception as error:  # pxr raises Tf.ErrorException for a file it cannot read
        raise ValueError(f"usd_path: {path!r} is not a USD stage ({str(error).strip().splitlines()[-1]})") from None
    prim = stage.GetPrimAtPath("/World/fluid") if stage is not None else None
    if prim is None or not prim.IsValid() or not prim.IsA(UsdGeom.Points):
        raise ValueError(f"usd_path: {path!r} is not a wsph stage (it has no /World/fluid Points prim)")
    return stage, UsdGeom.Points(prim)


def check_vtk_dir(out_dir) -> str:
    """``out_dir`` as an absolute path (str) where it is an existing writable folder or one that can be made (its
    nearest existing ancestor a writable folder; :func:`export_vtk` makes it); a ``ValueError`` naming ``out_dir``
    otherwise. For a caller that refuses a bad folder before a run whose stage it will export."""
    out = os.path.abspath(os.fspath(out_dir))
    existing = out
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise ValueError(f"out_dir: {os.fspath(out_dir)!r} cannot be a folder: {existing!r} is a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"out_dir: {existing!r} is not writable")
    return out


def _frames(frames, count: int) -> list[int]:
    if frames is None:
        return list(range(count))
    chosen = list(frames)
    for k in chosen:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < count:
            raise ValueError(f"frames: each must be a frame index from 0 to {count - 1} (the stage has {count} "
                             f"frames), got {k!r}")
    return sorted(set(int(k) for k in chosen))


def _vertices(n: int) -> list:
    """meshio's cell blocks of ``n`` points as ``vertex`` cells, one per point."""
    return [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]


def _points_part(points: UsdGeom.Points, code) -> tuple[np.ndarray, dict, list]:
    """A Points prim's positions and point data at time code ``code``, in the stage's order and dtypes."""
    x = np.asarray(points.GetPointsAttr().Get(code), dtype=np.float32).reshape(-1, 3)
    n = len(x)
    data = {"velocity": np.asarray(points.GetVelocitiesAttr().Get(code), dtype=np.float32).reshape(n, 3)}
    for primvar in UsdGeom.PrimvarsAPI(points).GetAuthoredPrimvars():
        if primvar.GetInterpolation() == UsdGeom.Tokens.vertex:
            values = np.asarray(primvar.Get(code))
            if len(values) == n:
                data[primvar.GetPrimvarName()] = values
    data["id"] = np.asarray(points.GetIdsAttr().Get(code), dtype=np.int64)
    data["width"] = np.asarray(points.GetWidthsAttr().Get(code), dtype=np.float32)
    return x, data, _vertices(n)


def _body_part(geometry: UsdGeom.Points, code) -> tuple[np.ndarray, dict, list]:
    """A body's wall particles in the world at time code ``code``: the body-frame points through the prim's
    local-to-world transform (the body's translate and orient; USD's row-vector convention, x_world = x M)."""
    x = world_points(geometry, code).astype(np.float32)
    return x, {"width": np.asarray(geometry.GetWidthsAttr().Get(code), dtype=np.float32)}, _vertices(len(x))


def _surface_part(mesh: UsdGeom.Mesh, code) -> tuple[np.ndarray, dict, list]:
    """The free surface's vertices, point data (``normal`` where the stage has normals) and faces at time code
    ``code``, the faces as meshio's cell blocks (triangles, as :mod:`wsph.surface` makes them; faces of other
    vertex counts in a block per count)."""
    x = np.asarray(mesh.GetPointsAttr().Get(code), dtype=np.float32).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(code), dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(code), dtype=np.int64)
    starts = np.cumsum(counts) - counts
    cells = [({3: "triangle", 4: "quad"}.get(int(c), "polygon"), indices[starts[counts == c, None] + np.arange(c)])
             for c in np.unique(counts)]
    normals = mesh.GetNormalsAttr().Get(code)
    data = {"normal": np.asarray(normals, dtype=np.float32).reshape(-1, 3)} if normals is not None else {}
    return x, data, cells


def _prim_at(stage, path: str, schema=UsdGeom.Points):
    prim = stage.GetPrimAtPath(path)
    return schema(prim) if prim.IsValid() and prim.IsA(schema) else None


def _parts(stage, fluid) -> list[tuple]:
    """(name, reader, prim) for each part the stage holds, in the collection's order; ``reader(prim, code)`` gives
    its points, point data and cells at a time code."""
    boundary, probes = _prim_at(stage, "/World/boundary"), _prim_at(stage, "/World/probes")
    surface = _prim_at(stage, "/World/surface", UsdGeom.Mesh)
    bodies = stage.GetPrimAtPath("/World/bodies")
    shapes = [(body.GetName(), _prim_at(stage, f"{body.GetPath()}/geometry"))
              for body in (bodies.GetChildren() if bodies.IsValid() else ())]
    return ([("fluid", _points_part, fluid)] + ([("boundary", _points_part, boundary)] if boundary is not None else [])
            + [(f"body_{name}", _body_part, shape) for name, shape in shapes if shape is not None]
            + ([("surface", _surface_part, surface)] if surface is not None else [])
            + ([("probes", _points_part, probes)] if probes is not None else []))


def _write_vtu(path: str, x: np.ndarray, data: dict, cells: list, binary: bool) -> None:
    meshio.write(path, meshio.Mesh(x, cells, point_data=data), file_format="vtu", binary=binary)


def _write_pvd(path: str, entries: list[tuple[float, int, str, str]]) -> None:
    """The collection: a ``DataSet`` per (time [s], part, name, file), written to a scratch file, then moved."""
    root = ElementTree.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ElementTree.SubElement(root, "Collection")
    for t, part, name, file in entries:
        ElementTree.SubElement(collection, "DataSet", timestep=repr(t), group="", part=str(part), name=name,
                               file=file)
    ElementTree.indent(root)
    scratch = path + ".writing"
    ElementTree.ElementTree(root).write(scratch, encoding="utf-8", xml_declaration=True)
    os.replace(scratch, path)


def export_vtk(usd_path, out_dir, frames=None, binary=True) -> list[str]:
    """Write a wsph stage as VTK files for ParaView: a ``.vtu`` per part and frame and a ``.pvd`` collection.

    For the stage ``DIR/STEM.usdc`` (``.usd``, ``.usda``), files go to ``out_dir``: ``STEM_<part>_<frame>.vtu``
    (``<frame>`` the frame's index in the stage, six digits; parts ``fluid``, ``boundary``, ``body_<name>``,
    ``surface``, ``probes``, as the stage has them) and ``STEM.pvd``, which lists each file with its simulation
    time [s] as ``timestep`` and its part's number and name; open ``STEM.pvd`` in ParaView. Fields and units: the
    module docstring (:mod:`wsph.vtk`). Frames are read and written one at a time.

    Args:
        usd_path: a stage written by ``wsph run`` or :class:`wsph.frames.StageWriter` (value-clip chunks or one
            layer).
        out_dir: the folder for the files; made where it is missing. Files of the same names are replaced.
        frames: indices of the stage's frames to write (0 to the number of frames - 1, in time order), or None
            for every frame.
        binary: base64-encoded zlib-compressed data (True) or ASCII (False).

    Returns:
        The paths written: the ``.vtu`` files, frame by frame in part order, then the ``.pvd``.

    Raises:
        ValueError: naming ``usd_path`` where it is not a file or not a wsph stage (no ``/World/fluid`` Points
            prim, or one with no frames), ``out_dir`` where it is a file or cannot be written, ``frames`` where
            an index is outside the stage's frames; each before any file is written.
    """
    stage, fluid = _open(usd_path)
    codes = fluid.GetPointsAttr().GetTimeSamples()
    if not codes:
        raise ValueError(f"usd_path: {os.fspath(usd_path)!r} holds no frames (its fluid points have no time samples)")
    chosen = _frames(frames, len(codes))
    out = check_vtk_dir(out_dir)
    parts = _parts(stage, fluid)
    os.makedirs(out, exist_ok=True)
    stem = os.path.splitext(os.path.basename(os.fspath(usd_path)))[0]
    per_second = stage.GetTimeCodesPerSecond()
    written, entries = [], []
    for k in chosen:
        code = codes[k]
        for number, (name, read, prim) in enumerate(parts):
            file = f"{stem}_{name}_{k:06d}.vtu"
            _write_vtu(os.path.join(out, file), *read(prim, code), binary)
            written.append(os.path.join(out, file))
            entries.append((code / per_second, number, name, file))
    pvd = os.path.join(out, f"{stem}.pvd")
    _write_pvd(pvd, entries)
    return [*written, pvd]
