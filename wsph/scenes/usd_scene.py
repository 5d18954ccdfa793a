"""A liquid scene authored in USD: ``wsph run FILE.usda`` (or .usdc, .usd).

Prims carrying the attribute ``wsph:role`` (a string) pose the problem, in their world transforms:

* ``"container"``, ``"obstacle"``, ``"fluid"``: a ``Cube``, ``Sphere``, ``Cylinder``, ``Capsule`` or closed
  ``Mesh`` (:mod:`wsph.geometry`; spheres, cylinders and capsules under uniform scaling only). The fluid prim may
  carry ``wsph:spacing`` (a double, in stage units), the particle spacing, unless ``--spacing`` is given.
* ``"probe"`` and ``"gauge"``: an ``Xform`` (or any ``Xformable``) whose world translation is the point; its
  name is the prim's name. A gauge reads at its horizontal position.

The stage's ``metersPerUnit`` and ``upAxis`` are honoured: lengths are converted to metres and gravity acts
along the up axis (a Z-up stage is turned into wsph's y-up frame: ``(x, y, z) -> (x, z, -y)``). The output stage
references the input's default prim as ``/World/input/<its name>``, under an Xform that scales and turns it into
wsph's frame, so a viewer shows the input geometry with the fluid.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..geometry import Box, Capsule, Cylinder, Sphere, Transformed, TriangleMesh
from .liquid import LiquidOptions, liquid

__all__ = ["UsdScene", "ROLES", "USD_SUFFIXES"]

ROLES = ("container", "obstacle", "fluid", "probe", "gauge")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
_TO_Y_UP = {"Y": np.eye(3), "Z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


def _world_matrix(prim) -> np.ndarray:
    """The 4 x 4 local-to-world matrix, column-vector convention (USD's is row-vector: transposed)."""
    from pxr import Usd, UsdGeom

    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    return np.array(m, dtype=np.float64).T


def _split(matrix: np.ndarray, name: str):
    """(rotation, per-axis scale, translation) of an affine matrix without shear."""
    linear = matrix[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    if np.any(scale <= 0.0):
        raise ValueError(f"{name}: its transform is singular")
    rotation = linear / scale
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0.0:
        raise ValueError(f"{name}: its transform shears or mirrors the shape")
    return rotation, scale, matrix[:3, 3]


def _axis(prim) -> int:
    return "XYZ".index(str(prim.GetAttribute("axis").Get() or "Z"))


def _shape(prim, to_wsph: np.ndarray, unit: float):
    """The wsph.geometry shape of a gprim, in metres and wsph's frame."""
    from pxr import UsdGeom

    name = str(prim.GetPath())
    world = _world_matrix(prim)
    frame = np.eye(4)
    frame[:3, :3] = to_wsph * unit
    m = frame @ world
    kind = prim.GetTypeName()
    if kind == "Mesh":
        mesh = UsdGeom.Mesh(prim)
        points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
        indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
        faces, start = [], 0
        for c in counts:  # fans of each polygon
            faces += [(indices[start], indices[start + k], indices[start + k + 1]) for k in range(1, c - 1)]
            start += c
        moved = points @ m[:3, :3].T + m[:3, 3]
        try:
            return TriangleMesh(moved, np.array(faces))
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    rotation, scale, translation = _split(m, name)
    if kind == "Cube":
        half = 0.5 * float(prim.GetAttribute("size").Get() or 2.0) * scale
        return Transformed(Box(tuple(-half), tuple(half)), rotation=rotation, translation=tuple(translation))
    if not np.allclose(scale, scale[0], rtol=1e-6):
        raise ValueError(f"{name}: a {kind} takes uniform scaling only, got scales {scale.tolist()}")
    s = float(scale[0])
    radius = float(prim.GetAttribute("radius").Get() or 1.0) * s
    if kind == "Sphere":
        return Transformed(Sphere((0.0, 0.0, 0.0), radius), rotation=rotation, translation=tuple(translation))
    if kind in ("Cylinder", "Capsule"):
        height = float(prim.GetAttribute("height").Get() or 2.0) * s
        axis = _axis(prim)
        end = np.zeros(3)
        end[axis] = 0.5 * height
        local = (Cylinder(tuple(-end), radius, height, axis=axis) if kind == "Cylinder"
                 else Capsule(tuple(-end), tuple(end), radius))
        return Transformed(local, rotation=rotation, translation=tuple(translation))
    raise ValueError(f"{name}: wsph:role on a {kind or 'typeless prim'}; a shape must be a Cube, Sphere, Cylinder, "
                     "Capsule or Mesh")


@dataclass(frozen=True)
class UsdScene(LiquidOptions):
    """A liquid problem read from a USD stage (see the module docstring).

    Attributes (and the liquid's, :class:`~wsph.scenes.liquid.LiquidOptions`; gravity along -up):
        path: the stage file (keyword only; the scene's name on the command line).
        spacing: particle spacing [m], > 0 (default: the fluid prim's wsph:spacing, in stage units).
        t_end: end time [s], > 0.
        c0_factor: c0 = c0_factor x sqrt(2 g H), H the liquid's height [-], > 0.
        settle_time: a damped settling phase at the start [s], >= 0 (0: none).
    """

    path: str = field(kw_only=True)
    spacing: float | None = None
    t_end: float = 1.0
    settle_time: float = 0.0

    def __post_init__(self):
        self._info  # noqa: B018 - read the stage now: every error before any work

    dim = 3

    def _read(self) -> dict:
        return self._info

    @cached_property
    def _info(self) -> dict:
        from pxr import Usd, UsdGeom

        if not os.path.isfile(self.path):
            raise ValueError(f"scene file {self.path!r} does not exist")
        stage = Usd.Stage.Open(self.path)
        if stage is None:
            raise ValueError(f"scene file {self.path!r} is not a USD stage")
        unit = float(UsdGeom.GetStageMetersPerUnit(stage))
        up = str(UsdGeom.GetStageUpAxis(stage))
        to_wsph = _TO_Y_UP[up]
        parts = {role: [] for role in ROLES}
        spacing = self.spacing
        for prim in stage.Traverse():
            attr = prim.GetAttribute("wsph:role")
            if not attr or not attr.HasAuthoredValue():
                continue
            role = str(attr.Get())
            if role not in ROLES:
                raise ValueError(f"{prim.GetPath()}: wsph:role must be one of {', '.join(ROLES)}, got {role!r}")
            if role in ("probe", "gauge"):
                point = to_wsph @ _world_matrix(prim)[:3, 3] * unit
                parts[role].append((prim.GetName(), point))
                continue
            parts[role].append(_shape(prim, to_wsph, unit))
            given = prim.GetAttribute("wsph:spacing")
            if role == "fluid" and spacing is None and given and given.HasAuthoredValue():
                spacing = float(given.Get()) * unit
        if len(parts["fluid"]) != 1:
            raise ValueError(f"{self.path}: needs exactly one prim with wsph:role = \"fluid\", found "
                             f"{len(parts['fluid'])}")
        if not parts["container"]:
            raise ValueError(f"{self.path}: needs a prim with wsph:role = \"container\"")
        if spacing is None or not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"{self.path}: no spacing: give --spacing or a positive wsph:spacing on the fluid prim")
        root = stage.GetDefaultPrim() or next(iter(stage.GetPseudoRoot().GetChildren()), None)
        return {"parts": parts, "spacing": spacing, "unit": unit, "up": up, "root": root.GetPath() if root else None}

    @property
    def particles(self) -> int:
        """An estimate of the fluid particle count (the region's bounding volume / spacing^3)."""
        info = self._read()
        lo, hi = info["parts"]["fluid"][0].bounds()
        return int(np.prod(hi - lo) / info["spacing"] ** 3)

    def build(self, device=None):
        info = self._read()
        p = info["parts"]
        return liquid(p["fluid"][0], p["container"], info["spacing"], obstacles=p["obstacle"], rho0=self.rho0,
                      g=self.g, kernel=self.kernel, h_factor=self.h_factor, alpha=self.alpha, delta=self.delta,
                      c0_factor=self.c0_factor, courant=self.courant, settle_time=self.settle_time, device=device)

    def measures(self) -> list:
        """The stage's probes and gauges, ``(kind, name, coordinates)`` in wsph's frame."""
        p = self._read()["parts"]
        return ([("probe", name, tuple(point)) for name, point in p["probe"]]
                + [("gauge", name, (point[0], point[2])) for name, point in p["gauge"]])

    def probe_domain(self):
        """The containers' bounds (lo, hi) [m]."""
        boxes = [c.bounds() for c in self._read()["parts"]["container"]]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def add_to_stage(self, stage, out_path: str) -> None:
        """Reference the input's default prim as ``/World/input/<its name>`` (keeping its own transform), under
        an Xform that turns stage units and up axis into metres and y up."""
        from pxr import Gf, UsdGeom

        info = self._read()
        if info["root"] is None:
            return
        xform = UsdGeom.Xform.Define(stage, "/World/input")
        m = np.eye(4)
        m[:3, :3] = _TO_Y_UP[info["up"]] * info["unit"]
        xform.AddTransformOp().Set(Gf.Matrix4d(m.T.tolist()))
        relative = os.path.relpath(os.path.abspath(self.path), os.path.dirname(os.path.abspath(out_path)))
        child = stage.DefinePrim(xform.GetPath().AppendChild(info["root"].name))
        child.GetReferences().AddReference(relative.replace(os.sep, "/"), info["root"])
