"""USD export of particle point clouds, one time sample per frame.

The writer takes plain arrays (NumPy or ``wp.array``) and knows no solver, so it
serves any Warp pipeline.  Layout of a stage:

* ``/World`` (the ``defaultPrim``), ``upAxis`` Y, ``metersPerUnit`` 1;
* ``/World/fluid``: ``UsdGeom.Points`` with per-frame ``points`` [m],
  ``velocities`` [m/s], ``widths`` (diameters) [m], ``ids``, ``extent`` and one
  float ``vertex`` primvar per field (e.g. ``density``, ``pressure``), plus a
  constant ``mass`` primvar;
* ``/World/boundary``: the same for boundary/ghost particles, where there are any;
* ``/World/bodies/<name>``: each rigid body an ``Xform`` with time-sampled ``xformOp:translate`` (its centre of
  mass) [m] and ``xformOp:orient`` (a quaternion), over a ``geometry`` Points prim of its wall particles in the
  body frame (constant), so a viewer shows the body moving with the fluid;
* ``/World/surface``: where asked for, the liquid's free surface, a ``UsdGeom.Mesh`` of triangles with per-frame
  ``points`` [m], ``faceVertexCounts``, ``faceVertexIndices``, ``extent`` and, where given, ``normals`` (``vertex``
  interpolation), ``subdivisionScheme`` none and a water-blue ``displayColor`` (:mod:`wsph.surface` makes it).

Time: ``timeCodesPerSecond = framesPerSecond = fps`` and a frame at simulation
time t [s] has time code ``t * fps``, so time code / timeCodesPerSecond is the
simulation time.  ``customLayerData`` carries the caller's metadata (scene,
parameters, versions) so that a run can be reproduced from its file alone.

The stage is saved every ``flush_seconds`` of wall time and on :meth:`close`,
so an interrupted run leaves a file holding every frame up to the last save.

Memory: one USD layer keeps every time sample in RAM until it is released.
With ``frames_per_chunk`` the per-frame samples go to chunk layers
``<name>.frames/chunk.NNNNN.usdc`` of that many frames, each saved and
released when full, and the root file composes them as explicit value clips
(``clipAssetPaths``, one ``clipActive`` entry per chunk, identity ``clipTimes``),
so memory stays bounded by one chunk however long the run.
"""

from __future__ import annotations

import os
import time as _time

import numpy as np
import warp as wp
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

__all__ = ["UsdWriter", "USD_EXTENSIONS", "check_output_path", "SURFACE", "world_points"]

USD_EXTENSIONS = (".usd", ".usdc", ".usda")
SURFACE = "/World/surface"  # the free surface's Mesh prim
WATER = (0.25, 0.5, 0.85)  # the surface's displayColor (linear RGB) [-]


def check_output_path(path, missing_folder_ok: bool = False) -> str:
    """Validate an output path: a USD extension and a writable folder. Returns it as str.

    The folder must exist, or with ``missing_folder_ok`` be one that can be made (its nearest existing ancestor
    a writable folder; the caller makes it, e.g. with ``os.makedirs``, once its other checks have passed).
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise ValueError(f"output path must end in one of {', '.join(USD_EXTENSIONS)}, got {path!r}")
    folder = os.path.dirname(os.path.abspath(path))
    existing = folder
    while missing_folder_ok and not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise ValueError(f"output folder {folder!r} does not exist" if existing == folder else
                         f"output folder {folder!r} cannot be made: {existing!r} is not a folder")
    if not os.access(existing, os.W_OK):
        raise ValueError(f"output folder {existing!r} is not writable")
    return path


def world_points(points: UsdGeom.Points, code) -> np.ndarray:
    """A Points prim's ``points`` at time code ``code`` moved to the world by its local-to-world transform at that
    code (a body's wall particles, in its frame, by the body's pose), (k, 3) float64 [m]. USD's matrices act on row
    vectors: ``x_world = x M``."""
    local = np.asarray(points.GetPointsAttr().Get(code), dtype=np.float64).reshape(-1, 3)
    m = np.array(UsdGeom.Xformable(points).ComputeLocalToWorldTransform(code))
    return local @ m[:3, :3] + m[3, :3]


def _host(values, dtype=np.float32) -> np.ndarray:
    if isinstance(values, wp.array):
        values = values.numpy()
    return np.ascontiguousarray(np.asarray(values, dtype=dtype))


def _to_custom(value):
    """customLayerData accepts str, numbers, bools and dicts of them; everything else becomes str."""
    if isinstance(value, dict):
        return {str(k): _to_custom(v) for k, v in value.items()}
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return ",".join(str(v) for v in value)
    return str(value)


class _PointsPrim:
    """A Points prim on one stage; ``masses`` (constant) are written only where given. With ``ids`` None the
    count varies: every frame gives its ids and masses (time-sampled)."""

    def __init__(self, stage, path, fields, ids, masses=None):
        self.prim = UsdGeom.Points.Define(stage, path)
        api = UsdGeom.PrimvarsAPI(self.prim)
        self.fields = {
            name: api.CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
            for name in fields
        }
        self.mass = None
        if masses is not None or ids is None:
            self.mass = api.CreatePrimvar("mass", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
            if masses is not None:
                self.mass.Set(Vt.FloatArray.FromNumpy(_host(masses)))
        self.ids = None if ids is None else Vt.Int64Array.FromNumpy(_host(ids, np.int64))
        self.n = None if ids is None else len(ids)

    def check(self, positions, velocities, widths, fields, ids=None, masses=None) -> tuple:
        """A frame's arrays, checked against this prim (``ValueError`` naming the wrong one) and ready for
        :meth:`write`: nothing is written until every part of a frame has passed."""
        if set(fields) != set(self.fields):
            raise ValueError(f"fields must be exactly {sorted(self.fields)}, got {sorted(fields)}")
        pts = _host(positions)
        varying = self.ids is None
        if varying and (ids is None or masses is None):
            raise ValueError(f"{self.prim.GetPath()}: its count varies: pass ids= and masses= with every frame")
        n = len(ids) if varying else self.n
        if pts.shape != (n, 3):
            raise ValueError(f"positions must have shape ({n}, 3), got {pts.shape}")
        for name, values, shape in (("velocities", velocities, (n, 3)), ("widths", widths, (n,))):
            if _host(values).shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {_host(values).shape}")
        for name, values in fields.items():
            if _host(values).shape != (n,):
                raise ValueError(f"field {name!r} must have shape ({n},), got {_host(values).shape}")
        if varying and (_host(ids).shape != (n,) or _host(masses).shape != (n,)):
            raise ValueError(f"ids and masses must have shape ({n},), got {_host(ids).shape}, {_host(masses).shape}")
        extent = _extent(pts, 0.5 * float(np.max(_host(widths))) if n else 0.0)
        return pts, velocities, widths, fields, ids, masses, extent

    def write(self, code, frame: tuple) -> None:
        """Write a frame that :meth:`check` returned at time code ``code``."""
        pts, velocities, widths, fields, ids, masses, extent = frame
        p = self.prim
        p.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), code)
        p.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(_host(velocities)), code)
        p.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(_host(widths)), code)
        p.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(_host(ids, np.int64)) if self.ids is None else self.ids, code)
        if self.ids is None:
            self.mass.Set(Vt.FloatArray.FromNumpy(_host(masses)), code)
        p.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(extent), code)
        for name, values in fields.items():
            self.fields[name].Set(Vt.FloatArray.FromNumpy(_host(values)), code)


def _extent(points, half: float = 0.0) -> np.ndarray:
    """The (2, 3) float32 box around ``points`` grown by ``half`` [m]; the empty box, as UsdGeom computes it, where
    there are none."""
    if len(points):
        extent = np.stack([points.min(axis=0) - half, points.max(axis=0) + half])
    else:
        extent = np.array([[np.inf] * 3, [-np.inf] * 3])
    return np.clip(extent, -np.finfo(np.float32).max, np.finfo(np.float32).max).astype(np.float32)


class _MeshPrim:
    """The surface's Mesh prim on one stage (the root's or a chunk's): topology and points time-sampled, as the
    triangles change from frame to frame."""

    def __init__(self, stage, path, normals: bool, root: bool = False):
        self.prim = UsdGeom.Mesh.Define(stage, path)
        self.normals = normals
        if root:  # constant, so in the root layer only
            self.prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            self.prim.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
            self.prim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(*WATER)]))
            if normals:
                self.prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)

    def check(self, surface) -> tuple:
        """A frame's ``(vertices, triangles, normals)``, checked (``ValueError`` naming the wrong one) and ready for
        :meth:`write`."""
        if hasattr(surface, "triangles"):  # a wsph.surface.Surface
            surface = (surface.vertices, surface.triangles, surface.normals)
        if not isinstance(surface, (tuple, list)) or len(surface) != 3:
            raise ValueError(f"this stage has a surface prim: pass surface=(vertices, triangles, normals) with every "
                             f"frame, got {type(surface).__name__}")
        vertices, triangles, normals = surface
        pts = _host(vertices)
        tri = _host(triangles, np.int32)
        if pts.ndim != 2 or pts.shape[1:] != (3,):
            raise ValueError(f"surface vertices must have shape (k, 3), got {pts.shape}")
        if tri.ndim != 2 or tri.shape[1:] != (3,):
            raise ValueError(f"surface triangles must have shape (f, 3), got {tri.shape}")
        if tri.size and (tri.min() < 0 or tri.max() >= len(pts)):
            raise ValueError(f"surface triangles must index the {len(pts)} vertices, got indices "
                             f"{tri.min()}..{tri.max()}")
        if self.normals != (normals is not None):
            raise ValueError("surface normals must be given with every frame (this stage's surface has normals)"
                             if self.normals else "surface normals must be None (this stage's surface has none)")
        n = None if normals is None else _host(normals)
        if n is not None and n.shape != pts.shape:
            raise ValueError(f"surface normals must have shape {pts.shape}, got {n.shape}")
        return pts, tri, n, _extent(pts)

    def write(self, code, frame: tuple) -> None:
        """Write a frame that :meth:`check` returned at time code ``code``."""
        pts, tri, normals, extent = frame
        p = self.prim
        p.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), code)
        p.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(tri), 3, np.int32)), code)
        p.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(tri.reshape(-1))), code)
        p.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(extent), code)
        if normals is not None:
            p.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(normals), code)


class UsdWriter:
    """Writes particle frames to a USD stage.

    Args:
        path: ``.usd``, ``.usdc`` or ``.usda`` file; its folder must exist.
        fps: frames per second of simulation time (> 0); sets timeCodesPerSecond.
        masses: fluid particle masses [kg], written once as the ``mass`` primvar.
        fields: names of the per-frame float fields of the fluid (e.g. ``["density", "pressure"]``).
        ids: stable fluid particle ids (default 0..n-1).
        varying: the fluid's count changes from frame to frame (open boundaries): ``masses`` and ``ids`` are not
            given here but with every frame (:meth:`write_frame`), both time-sampled.
        boundary_masses, boundary_ids: the same for boundary particles (None: no boundary prim).
        probes: names of probes and gauges (:mod:`wsph.probes`): a ``/World/probes`` Points prim, one point per
            name (a probe at its point, a gauge at the surface it reads), its reading in the ``reading`` primvar
            [Pa or m] and the names in the ``wsph:names`` attribute (None: no probes prim).
        bodies: rigid bodies, ``{name: (points (k, 3) in the body frame [m], widths (k,) [m])}``: an Xform per body
            whose pose every frame gives (None: no bodies).
        surface: a ``/World/surface`` Mesh of the liquid's free surface, whose triangles every frame gives
            (:meth:`write_frame`'s ``surface``); False: none.
        surface_normals: the surface has vertex normals, given with every frame.
        metadata: dict stored in the layer's customLayerData.
        flush_seconds: save the stage at least this often [s of wall time].
        frames_per_chunk: None to keep every sample in the root layer; else the number of frames per
            chunk layer (bounded memory, see the module docstring).
        resume: ``(frames, t)``: continue the stage at ``path`` that a writer with the same arguments wrote, whose
            first ``frames`` frames end at time ``t`` [s] (a run restarted from a checkpoint): the frames up to t
            stay as they are, what the file holds after t is dropped (a later chunk no longer listed, a body's later
            samples cleared) and the next frame goes to a new chunk. Needs ``frames_per_chunk``; None (the
            default): a new stage.
    """

    def __init__(self, path, fps, masses, fields=(), ids=None, boundary_masses=None, boundary_ids=None,
                 metadata=None, flush_seconds=5.0, frames_per_chunk=None, probes=None, bodies=None, varying=False,
                 resume=None, surface=False, surface_normals=False):
        self.path = check_output_path(path)
        fps = float(fps)
        if not (np.isfinite(fps) and fps > 0.0):
            raise ValueError(f"fps must be positive and finite, got {fps!r}")
        if frames_per_chunk is not None and not (isinstance(frames_per_chunk, (int, np.integer))
                                                 and not isinstance(frames_per_chunk, bool) and frames_per_chunk >= 1):
            raise ValueError(f"frames_per_chunk must be None or an integer >= 1, got {frames_per_chunk!r}")
        self.fps = fps
        if not varying and masses is None:
            raise ValueError("masses must be the fluid's particle masses [kg] (None only with varying=True, where "
                             "every frame gives them)")
        masses = None if varying else _host(masses)
        if masses is not None and masses.ndim != 1:
            raise ValueError(f"masses must be a 1-D array of the fluid's particle masses [kg], got shape "
                             f"{masses.shape}")
        self.fields = list(fields)
        if resume is not None and frames_per_chunk is None:
            raise ValueError("resume needs frames_per_chunk (a stage of chunk layers)")
        if resume is not None and not os.path.isfile(self.path):
            raise ValueError(f"resume: {self.path} is not there to continue")
        for name, (points, widths) in (bodies or {}).items():
            if not Sdf.Path.IsValidIdentifier(str(name)):
                raise ValueError(f"body {name!r}: its name must be a valid USD prim name (letters, digits and _, "
                                 "not starting with a digit)")
            pts, w = _host(points), _host(widths)
            if pts.ndim != 2 or pts.shape[1] != 3 or not len(pts) or w.shape != (len(pts),):
                raise ValueError(f"body {name!r}: needs points of shape (k, 3), k >= 1, and widths of shape (k,), got "
                                 f"{pts.shape} and {w.shape}")
        self.stage = Usd.Stage.Open(self.path) if resume is not None else Usd.Stage.CreateNew(self.path)
        stage = self.stage
        if resume is not None and stage.GetTimeCodesPerSecond() != fps:
            raise ValueError(f"resume: {self.path} has {stage.GetTimeCodesPerSecond():g} frames per second, not "
                             f"{fps:g}")
        if resume is None:
            UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
            UsdGeom.SetStageMetersPerUnit(stage, 1.0)
            stage.SetTimeCodesPerSecond(fps)
            stage.SetFramesPerSecond(fps)
            world = UsdGeom.Xform.Define(stage, "/World")
            stage.SetDefaultPrim(world.GetPrim())
            if metadata:
                stage.GetRootLayer().customLayerData = _to_custom(metadata)
        self._ids = {"/World/fluid": None if varying else np.arange(len(masses)) if ids is None else ids}
        self._masses = {"/World/fluid": masses}
        if boundary_masses is not None and len(boundary_masses):
            bm = _host(boundary_masses)
            self._ids["/World/boundary"] = np.arange(len(bm)) if boundary_ids is None else boundary_ids
            self._masses["/World/boundary"] = bm
        self._fields = {p: self.fields for p in self._ids}
        if probes:
            self._ids["/World/probes"] = np.arange(len(probes))
            self._masses["/World/probes"] = None
            self._fields["/World/probes"] = ["reading"]
        self.root_prims = {p: _PointsPrim(stage, p, self._fields[p], self._ids[p], self._masses[p])
                           for p in self._ids}
        self.surface_normals = bool(surface_normals) if surface else None  # None: no surface prim
        if surface:
            self.root_prims[SURFACE] = _MeshPrim(stage, SURFACE, self.surface_normals, root=True)
        if probes:
            names = self.root_prims["/World/probes"].prim.GetPrim().CreateAttribute(
                "wsph:names", Sdf.ValueTypeNames.StringArray, custom=True)
            names.Set(list(probes))
        self._bodies = {}
        if bodies:
            UsdGeom.Xform.Define(stage, "/World/bodies")
        for name, (points, widths) in (bodies or {}).items():
            xform = UsdGeom.Xform.Define(stage, f"/World/bodies/{name}")
            ops = tuple(xform.GetOrderedXformOps()) if resume is not None else (xform.AddTranslateOp(),
                                                                                 xform.AddOrientOp())
            shape = UsdGeom.Points.Define(stage, f"/World/bodies/{name}/geometry")
            shape.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(_host(points)))
            shape.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(_host(widths)))
            half = 0.5 * float(np.max(_host(widths)))
            pts = _host(points)
            shape.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0) - half, pts.max(0) + half])
                                                              .astype(np.float32)))
            self._bodies[name] = ops
        self.frames_per_chunk = None if frames_per_chunk is None else int(frames_per_chunk)
        self._chunk = None  # (stage, prims, frames in it)
        self._clip_assets: list[str] = []
        self._clip_active: list[tuple[float, int]] = []
        if self.frames_per_chunk is not None:
            base, _ = os.path.splitext(self.path)
            self.chunk_dir = base + ".frames"
            os.makedirs(self.chunk_dir, exist_ok=True)
        self.frames = 0
        self._first = None
        self._last = None
        self.flush_seconds = float(flush_seconds)
        self._last_save = _time.monotonic()
        if resume is not None:
            self._resume(int(resume[0]), self.time_code(resume[1]))

    def _resume(self, frames: int, last: float) -> None:
        """Continue after the stage's frames up to time code ``last``: its chunks that start after it unlisted,
        every later sample of a body's pose cleared, the next frame in a new chunk."""
        clips = Usd.ClipsAPI(self.root_prims["/World/fluid"].prim.GetPrim())
        assets, active = clips.GetClipAssetPaths(), clips.GetClipActive()
        kept = [(float(code), int(k)) for code, k in active if float(code) <= last]
        if not kept or [k for _, k in kept] != list(range(len(kept))):
            raise ValueError(f"resume: {self.path} holds no frame at time code {last:g} to continue from")
        self._clip_assets = [a.path for a in assets][: len(kept)]
        self._clip_active = kept
        self._first, self._last, self.frames = float(self.stage.GetStartTimeCode()), last, frames
        for ops in self._bodies.values():
            for op in ops:
                for code in op.GetAttr().GetTimeSamples():
                    if code > last:
                        op.GetAttr().ClearAtTime(code)

    @property
    def has_boundary(self) -> bool:
        return "/World/boundary" in self._ids

    @property
    def has_probes(self) -> bool:
        return "/World/probes" in self._ids

    @property
    def has_surface(self) -> bool:
        return self.surface_normals is not None

    def time_code(self, t: float) -> float:
        """The time code of simulation time ``t`` [s] (rounded to 1e-9 so frame k/fps gets code k)."""
        return round(float(t) * self.fps, 9)

    def _target(self, code):
        """The prims that receive this frame's samples: the root's, or the current chunk's."""
        if self.frames_per_chunk is None:
            return self.root_prims
        if self._chunk is None or self._chunk[2] >= self.frames_per_chunk:
            self._finish_chunk()
            name = f"chunk.{len(self._clip_assets):05d}.usdc"
            file = os.path.join(self.chunk_dir, name)
            if os.path.exists(file):  # a chunk after the frame a resumed stage continues from: its frames go
                os.remove(file)
            chunk = Usd.Stage.CreateNew(file)
            prims = {p: _PointsPrim(chunk, p, self._fields[p], self._ids[p]) for p in self._ids}
            if self.has_surface:
                prims[SURFACE] = _MeshPrim(chunk, SURFACE, self.surface_normals)
            self._chunk = [chunk, prims, 0]
            self._clip_assets.append(f"./{os.path.basename(self.chunk_dir)}/{name}")
            self._clip_active.append((code, len(self._clip_assets) - 1))
        self._chunk[2] += 1
        return self._chunk[1]

    def _finish_chunk(self):
        if self._chunk is not None:
            self._chunk[0].GetRootLayer().Save()
            self._chunk = None  # releases the layer and its samples

    def _update_clips(self):
        assets = Sdf.AssetPathArray([Sdf.AssetPath(a) for a in self._clip_assets])
        active = [Gf.Vec2d(t, k) for t, k in self._clip_active]
        times = [Gf.Vec2d(self._first, self._first), Gf.Vec2d(self._last, self._last)]
        for prim in self.root_prims.values():
            clips = Usd.ClipsAPI(prim.prim.GetPrim())
            clips.SetClipAssetPaths(assets)
            clips.SetClipActive(active)
            clips.SetClipTimes(times)
            clips.SetClipPrimPath(str(prim.prim.GetPath()))

    def write_frame(self, t, positions, velocities, widths, fields=None, boundary=None, probes=None, bodies=None,
                    ids=None, masses=None, surface=None):
        """Add a frame at simulation time ``t`` [s], later than the frame before (``ValueError`` otherwise).

        Args:
            positions, velocities: (n, 3) arrays [m], [m/s].
            ids, masses: the fluid's ids and masses [kg] this frame (a ``varying`` stage only).
            widths: (n,) particle diameters [m].
            fields: dict name -> (n,) values, exactly the names given at construction.
            boundary: for the boundary prim, a dict with the same keys
                ``positions``, ``velocities``, ``widths``, ``fields``.
            probes: for the probes prim, (positions (k, 3) [m], readings (k,)).
            bodies: for the bodies' Xforms, ``{name: (position (3,) [m], orientation (x, y, z, w))}``.
            surface: for the surface Mesh, ``(vertices (k, 3) [m], triangles (f, 3) vertex indices, normals (k, 3)
                or None)``, or a :class:`wsph.surface.Surface`.
        """
        if self.has_boundary and boundary is None:
            raise ValueError("this stage has a boundary prim: pass boundary=... with every frame")
        if self.has_probes and probes is None:
            raise ValueError("this stage has a probes prim: pass probes=(positions, readings) with every frame")
        if self._bodies and set(bodies or {}) != set(self._bodies):
            raise ValueError(f"this stage has the bodies {sorted(self._bodies)}: pass bodies=... for each, every frame")
        code = self.time_code(t)
        if self._last is not None and not code > self._last:
            raise ValueError(f"t = {t:g} s is not after the last frame's {self._last / self.fps:g} s: each frame must "
                             "come later than the one before (a time sample per frame)")
        # every part checked before any is written: a refused frame leaves no sample behind
        poses = {}
        for name, (position, q) in (bodies or {}).items():
            position, q = np.asarray(position, dtype=np.float64), np.asarray(q, dtype=np.float64)
            if position.shape != (3,) or q.shape != (4,):
                raise ValueError(f"body {name!r}: its pose must be a position of shape (3,) and an orientation "
                                 f"(x, y, z, w) of shape (4,), got {position.shape} and {q.shape}")
            poses[name] = (Gf.Vec3d(*position.tolist()), Gf.Quatf(*q[[3, 0, 1, 2]].tolist()))
        frames = {"/World/fluid": self.root_prims["/World/fluid"].check(positions, velocities, widths, fields or {},
                                                                        ids, masses)}
        if self.has_boundary:
            missing = {"positions", "velocities", "widths"} - set(boundary)
            if missing:
                raise ValueError(f"boundary needs the keys positions, velocities, widths (and fields), missing "
                                 f"{', '.join(sorted(missing))}")
            frames["/World/boundary"] = self.root_prims["/World/boundary"].check(
                boundary["positions"], boundary["velocities"], boundary["widths"], boundary.get("fields") or {})
        if self.has_probes:
            points, readings = _host(probes[0]), _host(probes[1])
            size = float(np.max(_host(widths))) if len(_host(widths)) else 1.0  # drawn at the particles' size
            frames["/World/probes"] = self.root_prims["/World/probes"].check(
                points, np.zeros_like(points), np.full(len(points), size), {"reading": readings})
        if self.has_surface:
            frames[SURFACE] = self.root_prims[SURFACE].check(surface)
        for name, (translate, orient) in poses.items():
            ops = self._bodies[name]
            ops[0].Set(translate, code)
            ops[1].Set(orient, code)
        prims = self._target(code)
        for path, frame in frames.items():
            prims[path].write(code, frame)
        self._first = code if self._first is None else self._first
        self._last = code
        self.stage.SetStartTimeCode(self._first)
        self.stage.SetEndTimeCode(self._last)
        self.frames += 1
        full = self.frames_per_chunk is not None and self._chunk[2] >= self.frames_per_chunk
        if full or _time.monotonic() - self._last_save >= self.flush_seconds:
            self.save()

    def save(self) -> None:
        """Write everything so far to disk (the current chunk, then the root that lists it)."""
        if self.frames_per_chunk is not None:
            if self._chunk is not None:
                self._chunk[0].GetRootLayer().Save()
            if self._clip_assets:
                self._update_clips()
        self.stage.GetRootLayer().Save()
        self._last_save = _time.monotonic()

    def close(self) -> None:
        """Save and release the stage."""
        if self.stage is not None:
            self.save()
            self._chunk = None
            self.stage = None

    def flatten(self) -> None:
        """After :meth:`close`: rewrite the file as one layer holding every frame (the chunks' value clips
        resolved into time samples, for readers that ignore clips) and remove the chunk folder. The whole run is
        then in memory once, while it is written."""
        import shutil

        if self.stage is not None:
            raise RuntimeError("flatten() needs a closed writer: call close() first")
        base, ext = os.path.splitext(self.path)
        scratch = f"{base}.flattening{ext}"
        Usd.Stage.Open(self.path).Export(scratch)
        os.replace(scratch, self.path)
        if self.frames_per_chunk is not None and os.path.isdir(self.chunk_dir):
            shutil.rmtree(self.chunk_dir)
