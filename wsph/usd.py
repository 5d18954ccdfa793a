"""USD export of particle point clouds, one time sample per frame.

The writer takes plain arrays (NumPy or ``wp.array``) and knows no solver, so it
serves any Warp pipeline.  Layout of a stage:

* ``/World`` (the ``defaultPrim``), ``upAxis`` Y, ``metersPerUnit`` 1;
* ``/World/fluid``: ``UsdGeom.Points`` with per-frame ``points`` [m],
  ``velocities`` [m/s], ``widths`` (diameters) [m], ``ids``, ``extent`` and one
  float ``vertex`` primvar per field (e.g. ``density``, ``pressure``), plus a
  constant ``mass`` primvar;
* ``/World/boundary``: the same for boundary/ghost particles, where there are any.

Time: ``timeCodesPerSecond = framesPerSecond = fps`` and a frame at simulation
time t [s] has time code ``t * fps``, so time code / timeCodesPerSecond is the
simulation time.  ``customLayerData`` carries the caller's metadata (scene,
parameters, versions) so that a run can be reproduced from its file alone.

The stage is saved every ``flush_seconds`` of wall time and on :meth:`close`,
so an interrupted run leaves a file holding every frame up to the last save.
"""

from __future__ import annotations

import os
import time as _time

import numpy as np
import warp as wp
from pxr import Sdf, Usd, UsdGeom, Vt

__all__ = ["UsdWriter", "USD_EXTENSIONS", "check_output_path"]

USD_EXTENSIONS = (".usd", ".usdc", ".usda")


def check_output_path(path) -> str:
    """Validate an output path: a USD extension and an existing, writable folder. Returns it as str."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise ValueError(f"output path must end in one of {', '.join(USD_EXTENSIONS)}, got {path!r}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"output folder {folder!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"output folder {folder!r} is not writable")
    return path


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
    def __init__(self, stage, path, fields, masses, ids):
        self.prim = UsdGeom.Points.Define(stage, path)
        api = UsdGeom.PrimvarsAPI(self.prim)
        self.fields = {
            name: api.CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
            for name in fields
        }
        mass = api.CreatePrimvar("mass", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        mass.Set(Vt.FloatArray.FromNumpy(_host(masses)))
        self.ids = Vt.Int64Array.FromNumpy(_host(ids, np.int64))
        self.n = len(masses)

    def write(self, code, positions, velocities, widths, fields):
        pts = _host(positions)
        if pts.shape != (self.n, 3):
            raise ValueError(f"positions must have shape ({self.n}, 3), got {pts.shape}")
        p = self.prim
        p.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), code)
        p.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(_host(velocities)), code)
        p.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(_host(widths)), code)
        p.GetIdsAttr().Set(self.ids, code)
        half = 0.5 * float(np.max(_host(widths))) if self.n else 0.0
        lo, hi = pts.min(axis=0) - half, pts.max(axis=0) + half
        p.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32)), code)
        if set(fields) != set(self.fields):
            raise ValueError(f"fields must be exactly {sorted(self.fields)}, got {sorted(fields)}")
        for name, values in fields.items():
            self.fields[name].Set(Vt.FloatArray.FromNumpy(_host(values)), code)


class UsdWriter:
    """Writes particle frames to a USD stage.

    Args:
        path: ``.usd``, ``.usdc`` or ``.usda`` file; its folder must exist.
        fps: frames per second of simulation time (> 0); sets timeCodesPerSecond.
        masses: fluid particle masses [kg], written once as the ``mass`` primvar.
        fields: names of the per-frame float fields of the fluid (e.g. ``["density", "pressure"]``).
        ids: stable fluid particle ids (default 0..n-1).
        boundary_masses, boundary_ids: the same for boundary particles (None: no boundary prim).
        metadata: dict stored in the layer's customLayerData.
        flush_seconds: save the stage at least this often [s of wall time].
    """

    def __init__(self, path, fps, masses, fields=(), ids=None, boundary_masses=None, boundary_ids=None,
                 metadata=None, flush_seconds=5.0):
        self.path = check_output_path(path)
        fps = float(fps)
        if not (np.isfinite(fps) and fps > 0.0):
            raise ValueError(f"fps must be positive and finite, got {fps!r}")
        self.fps = fps
        masses = _host(masses)
        self.stage = Usd.Stage.CreateNew(self.path)
        stage = self.stage
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        if metadata:
            stage.GetRootLayer().customLayerData = _to_custom(metadata)
        self.fluid = _PointsPrim(stage, "/World/fluid", list(fields), masses,
                                 np.arange(len(masses)) if ids is None else ids)
        self.boundary = None
        if boundary_masses is not None and len(boundary_masses):
            bm = _host(boundary_masses)
            self.boundary = _PointsPrim(stage, "/World/boundary", list(fields), bm,
                                        np.arange(len(bm)) if boundary_ids is None else boundary_ids)
        self.frames = 0
        self._first = None
        self._last = None
        self.flush_seconds = float(flush_seconds)
        self._last_save = _time.monotonic()

    def time_code(self, t: float) -> float:
        """The time code of simulation time ``t`` [s] (rounded to 1e-9 so frame k/fps gets code k)."""
        return round(float(t) * self.fps, 9)

    def write_frame(self, t, positions, velocities, widths, fields=None, boundary=None):
        """Add a frame at simulation time ``t`` [s].

        Args:
            positions, velocities: (n, 3) arrays [m], [m/s].
            widths: (n,) particle diameters [m].
            fields: dict name -> (n,) values, exactly the names given at construction.
            boundary: for the boundary prim, a dict with the same keys
                ``positions``, ``velocities``, ``widths``, ``fields``.
        """
        code = self.time_code(t)
        self.fluid.write(code, positions, velocities, widths, fields or {})
        if self.boundary is not None:
            if boundary is None:
                raise ValueError("this stage has a boundary prim: pass boundary=... with every frame")
            self.boundary.write(code, boundary["positions"], boundary["velocities"], boundary["widths"],
                                boundary.get("fields") or {})
        self._first = code if self._first is None else self._first
        self._last = code
        self.stage.SetStartTimeCode(self._first)
        self.stage.SetEndTimeCode(self._last)
        self.frames += 1
        if _time.monotonic() - self._last_save >= self.flush_seconds:
            self.save()

    def save(self) -> None:
        """Write everything so far to disk."""
        self.stage.GetRootLayer().Save()
        self._last_save = _time.monotonic()

    def close(self) -> None:
        """Save and release the stage."""
        if self.stage is not None:
            self.save()
            self.stage = None
