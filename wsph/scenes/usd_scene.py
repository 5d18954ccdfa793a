"""A liquid scene authored in USD: ``wsph run FILE.usda`` (or .usdc, .usd).

Prims carrying the attribute ``wsph:role`` (a string) pose the problem, in their world transforms:

* ``"container"``, ``"obstacle"``, ``"fluid"``: a ``Cube``, ``Sphere``, ``Cylinder``, ``Capsule`` or closed
  ``Mesh`` (:mod:`wsph.geometry`; spheres, cylinders and capsules under uniform scaling only). The fluid prim may
  carry ``wsph:spacing`` (a double, in stage units), the particle spacing, unless ``--spacing`` is given.
* ``"probe"`` and ``"gauge"``: an ``Xform`` (or any ``Xformable``) whose world translation is the point; its
  name is the prim's name. A gauge reads at its horizontal position.
* ``"body"``: a rigid body (:mod:`wsph.bodies`) of one of the shape prims above, named after the prim, with a
  string ``wsph:motion``: ``"fixed"`` (the default: its load is measured), ``"dynamic"`` (wsph moves it; a
  double ``wsph:density`` [kg/m^3] or ``wsph:mass`` [kg], SI whatever the stage's units) or ``"kinematic"``
  (it follows the prim's own time-sampled world transform, time code = start time code + t x
  timeCodesPerSecond; the animation must be rigid: no scale changes).

Every transform is read at the stage's start time code (the value of an unanimated attribute at any time).

**A run described by its stage**: the run's options may be authored as ``wsph:NAME`` attributes, ``NAME`` an
option's Python name (``wsph:t_end``, ``wsph:kernel``, ``wsph:h_factor``, ``wsph:fps``, ...:
:data:`RUN_OPTIONS` and the scene's options), on the fluid prim or on a settings prim named ``wsph`` (a typeless
prim or ``Scope``, anywhere; at most one), so that one file holds the whole run: a number for a number, a string
for a name, a bool for a switch. :func:`stage_options` reads them; on the command line ``wsph run FILE.usda`` takes
them, options given there override them, and the output stage records where each option came from
(``customLayerData["wsph"]["option_sources"]``: ``"command line"``, the prim's path, or ``"default"``). An option
given on both prims, an unknown ``wsph:`` attribute there, a ``wsph:`` attribute on a prim that takes none, or a
value of the wrong type is refused, naming the prim and the attribute.

The stage's ``metersPerUnit`` and ``upAxis`` are honoured: lengths are converted to metres and gravity acts
along the up axis (a Z-up stage is turned into wsph's y-up frame: ``(x, y, z) -> (x, z, -y)``). The output stage
references the input's default prim as ``/World/input/<its name>``, under an Xform that scales and turns it into
wsph's frame, so a viewer shows the input geometry with the fluid.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..bodies import Body, mass_properties
from ..geometry import Box, Capsule, Cylinder, Sphere, Transformed, TriangleMesh, format_point
from .liquid import GeometryWarning, LiquidOptions, liquid, warn_clipped
from .validate import check_liquid_options

__all__ = ["UsdScene", "GeometryWarning", "ROLES", "USD_SUFFIXES", "RUN_OPTIONS", "SETTINGS_PRIM", "stage_options"]

ROLES = ("container", "obstacle", "fluid", "probe", "gauge", "body")
BODY_MOTIONS = ("fixed", "dynamic", "kinematic")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
_SHAPES = ("Cube", "Sphere", "Cylinder", "Capsule", "Mesh")
# the options of ``wsph run`` (not the scene's) that a stage may carry: (annotation, as the scene's fields; default)
RUN_OPTIONS = {"fps": ("float", 50.0), "probe_fit": ("str", "shepard"), "probe_every_step": ("bool", False),
               "single_file": ("bool", False), "surface": ("bool", False)}
SETTINGS_PRIM = "wsph"  # the name of a stage's settings prim
_TO_Y_UP = {"Y": np.eye(3), "Z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


def _open(path: str):
    """The stage at ``path``; ValueError naming it where it is missing, a folder, or not a USD stage."""
    from pxr import Tf, Usd

    if os.path.isdir(path):
        raise ValueError(f"scene file {path!r} is a folder, not a USD file")
    if not os.path.isfile(path):
        raise ValueError(f"scene file {path!r} does not exist")
    try:
        return Usd.Stage.Open(path)
    except Tf.ErrorException as exc:  # every file USD cannot read (garbage, empty, truncated) ends here
        raise ValueError(f"scene file {path!r} is not a valid USD stage: {_usd_error(exc)}") from None


_ROLE_ATTRIBUTES = {"body": ("motion", "density", "mass")}  # a role's own wsph: attributes besides wsph:role


def _option_value(value, annotation: str, label: str):
    """An authored value of the type its option's annotation names (a number for ``float``, a whole number for
    ``int``, a string for ``str``, a bool for ``bool``; ``None`` annotations take the same), as the option takes it;
    ValueError naming ``label`` otherwise."""
    from .. import scenes

    kind = annotation.split(" |")[0]
    fits = {"float": isinstance(value, (int, float)) and not isinstance(value, bool),
            "int": isinstance(value, int) and not isinstance(value, bool),
            "bool": isinstance(value, bool), "str": isinstance(value, str)}.get(kind, isinstance(value, str))
    if not fits:
        wanted = {"float": "a number", "int": "a whole number", "bool": "a bool"}.get(kind, "a string")
        raise ValueError(f"{label} must be {wanted}, got {type(value).__name__} {value!r}")
    return scenes.parse_value(annotation, repr(value) if kind in ("float", "int") else str(value), label)


def _settings_prim(prim) -> bool:
    """Whether ``prim`` is a stage's settings prim: named :data:`SETTINGS_PRIM`, without a ``wsph:role`` (its type,
    a Scope or none, is checked by :func:`stage_options`)."""
    role = prim.GetAttribute("wsph:role")
    return prim.GetName() == SETTINGS_PRIM and not (role and role.HasAuthoredValue())


def stage_options(path) -> dict:
    """The run's options authored on a stage (module docstring): ``{name: (value, prim path)}``, each value as its
    annotation reads it (:data:`RUN_OPTIONS` and :class:`UsdScene`'s options). ValueError naming the prim and the
    attribute for an unknown option, one given on both prims, a value of the wrong type, a ``wsph:`` attribute on
    a prim that takes none (a prim without a role, or a role that takes no such attribute), a settings prim of
    another type than Scope, or two settings prims."""
    from .. import scenes

    stage = _open(os.fspath(path))
    types = {f.name: str(f.type) for f in scenes.fields(UsdScene)} | {k: t for k, (t, _) in RUN_OPTIONS.items()}
    settings = [p for p in stage.Traverse() if _settings_prim(p)]
    if len(settings) > 1:
        raise ValueError(f"{path}: at most one settings prim named {SETTINGS_PRIM!r}, found "
                         f"{', '.join(str(p.GetPath()) for p in settings)}")
    for prim in settings:
        if prim.GetTypeName() not in ("", "Scope"):
            raise ValueError(f"{prim.GetPath()}: a settings prim must be a Scope or typeless, got "
                             f"{_a(prim.GetTypeName())}")
    roles = {}
    for prim in stage.Traverse():
        attr = prim.GetAttribute("wsph:role")
        if attr and attr.HasAuthoredValue():
            roles[prim.GetPath()] = str(attr.Get())
            if roles[prim.GetPath()] not in ROLES:  # (the stage's own errors first, as UsdScene says them)
                raise ValueError(f"{prim.GetPath()}: wsph:role must be one of {', '.join(ROLES)}, got "
                                 f"{roles[prim.GetPath()]!r}")
    fluids = sum(role == "fluid" for role in roles.values())
    if fluids != 1:
        raise ValueError(f"{path}: needs exactly one prim with wsph:role = \"fluid\", found {fluids}")
    found: dict = {}
    for prim in stage.Traverse():
        role = roles.get(prim.GetPath())
        takes_options = role == "fluid" or (role is None and _settings_prim(prim))
        for attr in prim.GetAuthoredAttributes():
            name = attr.GetName()
            if not name.startswith("wsph:") or name == "wsph:role":
                continue
            option, label = name[len("wsph:"):], f"{prim.GetPath()}.{name}"
            if option in _ROLE_ATTRIBUTES.get(role, ()):
                continue
            if not takes_options:
                where = f"{_a(role)} prim" if role else "a prim without a wsph:role"
                raise ValueError(f"{label}: {where} takes no {name} (the run's options go on the fluid prim or a "
                                 f"{SETTINGS_PRIM!r} settings prim)")
            if option not in types:
                raise ValueError(f"{label}: not an option of a USD scene's run; they are {', '.join(sorted(types))}")
            if option in found:
                raise ValueError(f"{label}: {option} is given on {found[option][1]} too: give it once")
            found[option] = (_option_value(attr.Get(), types[option], label), str(prim.GetPath()))
    return found


def _usd_error(exc) -> str:
    """The gist of a USD error: the parser's ``FILE:LINE:COLUMN: what`` of each reported error, one line."""
    import re

    found = re.findall(r"Error in '[^']*' at line \d+ in file \S+ : '(.*?)'\s*(?=Error in|$)", str(exc), re.S)
    text = "; ".join(f for f in found if "Failed to open layer" not in f)
    text = text or ("USD cannot read it as a layer" if found else str(exc))  # no reason given beyond that
    text = re.sub(r"\bpxrInternal\w*::", "", text)  # USD's C++ namespace, no help to a user
    return " ".join(text.split())


def _world_matrix(prim, time: float | None = None) -> np.ndarray:
    """The 4 x 4 local-to-world matrix at time code ``time`` (default the stage's start), column-vector convention
    (USD's is row-vector: transposed)."""
    from pxr import Usd, UsdGeom

    code = prim.GetStage().GetStartTimeCode() if time is None else time
    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(code))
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


def _a(kind: str) -> str:
    """``kind`` with its indefinite article: "a Scope", "an Xform", "a typeless prim" (``kind`` empty)."""
    kind = kind or "typeless prim"
    return f"{'an' if kind[0] in 'AEIOXaeiou' else 'a'} {kind}"


def _axis(prim) -> int:
    axis = str(prim.GetAttribute("axis").Get() or "Z")
    if axis not in ("X", "Y", "Z"):
        raise ValueError(f"{prim.GetPath()}: axis must be one of X, Y, Z, got {axis!r}")
    return "XYZ".index(axis)


def _length(prim, attr: str) -> float:
    """A shape's ``size``, ``radius`` or ``height`` (stage units): the authored value, else the schema's, > 0."""
    value = prim.GetAttribute(attr).Get()  # the schema's fallback where none is authored
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{prim.GetPath()}: {attr} must be a number > 0, got {value!r}")
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{prim.GetPath()}: {attr} must be {'finite' if value > 0.0 else '> 0'}, got {value:g}")
    return float(value)


def _shape(prim, frame: np.ndarray):
    """The wsph.geometry shape of a gprim, in metres and wsph's frame (``frame``: stage to wsph, 4 x 4)."""
    from pxr import UsdGeom

    name = str(prim.GetPath())
    m = frame @ _world_matrix(prim)
    kind = prim.GetTypeName()
    if kind == "Mesh":
        mesh = UsdGeom.Mesh(prim)
        arrays = {"points": mesh.GetPointsAttr().Get(), "faceVertexCounts": mesh.GetFaceVertexCountsAttr().Get(),
                  "faceVertexIndices": mesh.GetFaceVertexIndicesAttr().Get()}
        missing = [attr for attr, values in arrays.items() if values is None or len(values) == 0]
        if missing:
            raise ValueError(f"{name}: a Mesh needs points, faceVertexCounts and faceVertexIndices; missing or "
                             f"empty: {', '.join(missing)}")
        points = np.array(arrays["points"], dtype=np.float64)
        counts = np.array(arrays["faceVertexCounts"], dtype=np.int64)
        indices = np.array(arrays["faceVertexIndices"], dtype=np.int64)
        faces, start = [], 0
        for c in counts:  # fans of each polygon
            faces += [(indices[start], indices[start + k], indices[start + k + 1]) for k in range(1, c - 1)]
            start += c
        moved = points @ m[:3, :3].T + m[:3, 3]
        try:
            return TriangleMesh(moved, np.array(faces))
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    if kind not in _SHAPES:
        raise ValueError(f"{name}: wsph:role on {_a(kind)}; a shape must be a Cube, Sphere, Cylinder, Capsule or "
                         "Mesh")
    rotation, scale, translation = _split(m, name)
    if kind == "Cube":
        half = 0.5 * _length(prim, "size") * scale
        return Transformed(Box(tuple(-half), tuple(half)), rotation=rotation, translation=tuple(translation))
    if not np.allclose(scale, scale[0], rtol=1e-6):
        staged = scale / np.linalg.norm(frame[:3, 0])  # the stage's own scales, without its unit
        raise ValueError(f"{name}: a {kind} takes uniform scaling only, got scales {format_point(staged, '')}")
    s = float(scale[0])
    radius = _length(prim, "radius") * s
    if kind == "Sphere":
        return Transformed(Sphere((0.0, 0.0, 0.0), radius), rotation=rotation, translation=tuple(translation))
    height = _length(prim, "height") * s  # a Cylinder or a Capsule
    axis = _axis(prim)
    end = np.zeros(3)
    end[axis] = 0.5 * height
    local = (Cylinder(tuple(-end), radius, height, axis=axis) if kind == "Cylinder"
             else Capsule(tuple(-end), tuple(end), radius))
    return Transformed(local, rotation=rotation, translation=tuple(translation))


def _time_samples(prim) -> list[float]:
    """The time codes at which the prim's world transform is sampled (its own and its ancestors' xform ops)."""
    from pxr import UsdGeom

    codes = set()
    while prim and prim.IsValid() and not prim.IsPseudoRoot():
        if prim.IsA(UsdGeom.Xformable):
            codes.update(UsdGeom.Xformable(prim).GetTimeSamples())
        prim = prim.GetParent()
    return sorted(codes)


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method, column vectors)."""
    r = rotation
    trace = np.trace(r)
    k = int(np.argmax([trace, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        w = 0.5 * math.sqrt(1.0 + trace)
        q = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1], 0.0]) / (4.0 * w)
        q[3] = w
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        v = 0.5 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m])
        q = np.zeros(4)
        q[i] = v
        q[j] = (r[j, i] + r[i, j]) / (4.0 * v)
        q[m] = (r[m, i] + r[i, m]) / (4.0 * v)
        q[3] = (r[m, j] - r[j, m]) / (4.0 * v)
    return q if q[3] >= 0.0 else -q


class PrimMotion:
    """A kinematic body's trajectory (:class:`wsph.bodies.Body`): its prim's world transform over time, relative to
    the start, in wsph's frame and metres.

    At time ``t`` [s] (time code ``start + t x timeCodesPerSecond``) the relative motion is
    ``F M(t) M(start)^-1 F^-1`` (``M`` the prim's local-to-world matrix, ``F`` the stage-to-wsph frame), applied to
    the centre of mass at the start; the velocities are central differences over ``DT`` (exact between samples,
    where USD interpolates linearly).
    """

    DT = 1.0e-3  # [s]

    def __init__(self, prim, frame: np.ndarray, com: np.ndarray):
        stage = prim.GetStage()
        self.stage = stage  # holds the stage open while the run reads the prim
        self.prim, self.frame, self.com = prim, frame, np.asarray(com, dtype=np.float64)
        self.start = float(stage.GetStartTimeCode())
        self.per_second = float(stage.GetTimeCodesPerSecond())
        self._back = np.linalg.inv(frame @ _world_matrix(prim, self.start))
        name = str(prim.GetPath())
        for code in _time_samples(prim):
            rotation, scale, _ = _split(self._relative_at(code), name)
            if not np.allclose(scale, 1.0, rtol=0.0, atol=1e-6):
                raise ValueError(f"{name}: a kinematic body's animation must be rigid; at time code {code:g} it is "
                                 f"scaled by {np.round(scale, 6).tolist()}")

    def _relative_at(self, code: float) -> np.ndarray:
        return self.frame @ _world_matrix(self.prim, code) @ self._back

    def _pose(self, t: float):
        m = self._relative_at(self.start + t * self.per_second)
        return m[:3, :3] @ self.com + m[:3, 3], m[:3, :3]

    def __call__(self, t: float):
        """``(position, velocity, orientation, angular_velocity)`` of the centre of mass at ``t`` [s]."""
        x, r = self._pose(t)
        x_back, r_back = self._pose(t - self.DT)
        x_ahead, r_ahead = self._pose(t + self.DT)
        turn = _quaternion(r_ahead @ r_back.T)  # the rotation over 2 DT
        sine = float(np.linalg.norm(turn[:3]))
        omega = turn[:3] * (2.0 * math.atan2(sine, turn[3]) / sine / (2.0 * self.DT)) if sine > 0.0 else np.zeros(3)
        return x, (x_ahead - x_back) / (2.0 * self.DT), _quaternion(r), omega


def _body(prim, shape, frame: np.ndarray) -> Body:
    """The rigid body of a prim with ``wsph:role = "body"``."""
    name = str(prim.GetPath())

    def value(attr):
        a = prim.GetAttribute(attr)
        return a.Get() if a and a.HasAuthoredValue() else None

    motion = str(value("wsph:motion") or "fixed")
    if motion not in BODY_MOTIONS:
        raise ValueError(f"{name}: wsph:motion must be one of {', '.join(BODY_MOTIONS)}, got {motion!r}")
    density, mass = value("wsph:density"), value("wsph:mass")
    if motion == "dynamic" and density is None and mass is None:
        raise ValueError(f"{name}: a dynamic body needs wsph:density [kg/m^3] or wsph:mass [kg]")
    for attr, v in (("wsph:density", density), ("wsph:mass", mass)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}: {attr} must be a positive number, got {v!r}")
    trajectory = PrimMotion(prim, frame, mass_properties(shape, 1.0)[1]) if motion == "kinematic" else None
    return Body(prim.GetName(), shape, motion, density=None if density is None else float(density),
                mass=None if mass is None else float(mass), trajectory=trajectory)


@dataclass(frozen=True)
class UsdScene(LiquidOptions):
    """A liquid problem read from a USD stage (see the module docstring).

    The liquid's options (:class:`~wsph.scenes.liquid.LiquidOptions`) apply too, with gravity along -up.

    Attributes:
        path: the stage file (keyword only; the scene's name on the command line).
        spacing: particle spacing [stage units], > 0 (default: the fluid prim's wsph:spacing, also in stage units).
        t_end: end time [s], > 0.
        c0_factor: c0 = c0_factor x sqrt(2 g H), H the liquid's height [-], > 0.
        settle_time: a damped settling phase at the start [s], >= 0 (0: none).
    """

    path: str = field(kw_only=True)
    spacing: float | None = None
    t_end: float = 1.0
    settle_time: float = 0.0

    def __post_init__(self):
        if self.spacing is not None and not (isinstance(self.spacing, (int, float)) and math.isfinite(self.spacing)
                                             and self.spacing > 0.0):
            raise ValueError(f"spacing must be a positive length [stage units], got {self.spacing!r}")
        check_liquid_options(self)
        self._info  # noqa: B018 - read the stage now: every error before any work

    dim = 3

    @classmethod
    def with_stage_options(cls, path, **given) -> UsdScene:
        """The scene of the stage at ``path`` with the options authored on it (:func:`stage_options`; ``wsph run``'s
        own, such as ``fps``, left out) and ``given`` over them, as ``wsph run FILE`` takes them (``UsdScene(path=...)``
        takes its options as given, the stage's ``wsph:spacing`` on the fluid prim aside)."""
        names = {f.name for f in dataclasses.fields(cls) if f.init and f.name != "path"}
        staged = {k: v for k, (v, _) in stage_options(path).items() if k in names}
        return cls(path=os.fspath(path), **{**staged, **given})

    def _read(self) -> dict:
        return self._info

    @cached_property
    def _info(self) -> dict:
        from pxr import UsdGeom

        stage = _open(self.path)
        unit = float(UsdGeom.GetStageMetersPerUnit(stage))
        up = str(UsdGeom.GetStageUpAxis(stage))
        to_wsph = _TO_Y_UP[up]
        parts = {role: [] for role in ROLES}
        frame = np.eye(4)
        frame[:3, :3] = to_wsph * unit
        spacing = None if self.spacing is None else float(self.spacing) * unit
        labels = {role: [] for role in ("fluid", "container", "obstacle", "body")}
        for prim in stage.Traverse():
            attr = prim.GetAttribute("wsph:role")
            if not attr or not attr.HasAuthoredValue():
                continue
            role = str(attr.Get())
            if role not in ROLES:
                raise ValueError(f"{prim.GetPath()}: wsph:role must be one of {', '.join(ROLES)}, got {role!r}")
            if role in ("probe", "gauge"):
                if not prim.IsA(UsdGeom.Xformable):
                    raise ValueError(f"{prim.GetPath()}: a {role} needs an Xformable prim (an Xform, say) for its "
                                     f"position, got {_a(prim.GetTypeName())}")
                staged = _world_matrix(prim)[:3, 3]
                parts[role].append((prim.GetName(), to_wsph @ staged * unit, staged))
                continue
            shape = _shape(prim, frame)
            parts[role].append(_body(prim, shape, frame) if role == "body" else shape)
            labels[role].append(str(prim.GetPath()))
            given = prim.GetAttribute("wsph:spacing")
            if role == "fluid" and spacing is None and given and given.HasAuthoredValue():
                value = given.Get()
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value)
                                                                                         and value > 0.0):
                    raise ValueError(f"{prim.GetPath()}: wsph:spacing must be a positive number [stage units], got "
                                     f"{value!r}")
                spacing = float(value) * unit
        if len(parts["fluid"]) != 1:
            raise ValueError(f"{self.path}: needs exactly one prim with wsph:role = \"fluid\", found "
                             f"{len(parts['fluid'])}")
        if not parts["container"]:
            raise ValueError(f"{self.path}: needs a prim with wsph:role = \"container\"")
        if spacing is None or not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"{self.path}: no spacing: give --spacing or a positive wsph:spacing on the fluid prim")
        root = stage.GetDefaultPrim() or next(iter(stage.GetPseudoRoot().GetChildren()), None)
        return {"parts": parts, "spacing": spacing, "unit": unit, "up": up, "root": root.GetPath() if root else None,
                "start": float(stage.GetStartTimeCode()), "per_second": float(stage.GetTimeCodesPerSecond()),
                "labels": {"fluid": labels["fluid"][0], "containers": labels["container"],
                           "obstacles": labels["obstacle"], "bodies": labels["body"]}}

    @property
    def particles(self) -> int:
        """An estimate of the fluid particle count (the region's bounding volume / spacing^3)."""
        info = self._read()
        lo, hi = info["parts"]["fluid"][0].bounds()
        return int(np.prod(hi - lo) / info["spacing"] ** 3)

    def build(self, device=None):
        """The liquid's ``(SolverConfig, ParticleState)``; warns (:class:`GeometryWarning`) where part of the fluid
        prim lies outside the containers and is left out (the liquid fills their common interior)."""
        info = self._read()
        p = info["parts"]
        warn_clipped(info["labels"]["fluid"], p["fluid"][0], info["spacing"], p["container"])
        return liquid(p["fluid"][0], p["container"], info["spacing"], obstacles=p["obstacle"], bodies=p["body"],
                      rho0=self.rho0,
                      g=self.g, kernel=self.kernel, h_factor=self.h_factor, alpha=self.alpha, delta=self.delta,
                      c0_factor=self.c0_factor, courant=self.courant, settle_time=self.settle_time,
                      labels=info["labels"], device=device)

    def measures(self) -> list:
        """The stage's probes and gauges, ``(kind, name, coordinates)`` in wsph's frame."""
        p = self._read()["parts"]
        return ([("probe", name, tuple(point)) for name, point, _ in p["probe"]]
                + [("gauge", name, (point[0], point[2])) for name, point, _ in p["gauge"]])

    def stage_measures(self) -> list:
        """The stage's probes and gauges, ``(kind, name, coordinates)`` in the stage's units and axes (a gauge its
        two horizontal coordinates), as :meth:`from_stage` takes them."""
        p = self._read()["parts"]
        across = [a for a in range(3) if a != self.up_index]
        return ([("probe", name, tuple(staged)) for name, _, staged in p["probe"]]
                + [("gauge", name, tuple(staged[across])) for name, _, staged in p["gauge"]])

    def probe_domain(self):
        """The containers' bounds (lo, hi) [m]."""
        boxes = [c.bounds() for c in self._read()["parts"]["container"]]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    @property
    def up_index(self) -> int:
        """The stage's up axis: 1 (Y up) or 2 (Z up)."""
        return "XYZ".index(self._read()["up"])

    def stage_domain(self):
        """The containers' bounds (lo, hi) in the stage's units and axes."""
        info = self._read()
        corners = np.array(np.meshgrid(*zip(*self.probe_domain(), strict=True), indexing="ij")).reshape(3, -1).T
        staged = corners @ _TO_Y_UP[info["up"]] / info["unit"]  # the inverse of the rotation is its transpose
        return staged.min(axis=0), staged.max(axis=0)

    def from_stage(self, kind: str, name: str, coords) -> tuple:
        """A probe (x, y, z) or a gauge (its two horizontal coordinates: x, z on a Y-up stage, x, y on a Z-up one)
        given in the stage's units and axes, as ``(kind, name, coordinates)`` in wsph's (metres, y up)."""
        info = self._read()
        point = np.zeros(3)
        if kind == "probe":
            point[:] = coords
        else:
            point[[a for a in range(3) if a != self.up_index]] = coords
        moved = _TO_Y_UP[info["up"]] @ point * info["unit"]
        return kind, name, tuple(float(v) for v in (moved if kind == "probe" else moved[[0, 2]]))

    def add_to_stage(self, stage, out_path: str) -> None:
        """Reference the input's default prim as ``/World/input/<its name>`` (keeping its own transform), under
        an Xform that turns stage units and up axis into metres and y up, its start time code at the output's time
        0 (so an animated prim plays where the simulation ran it)."""
        from pxr import Gf, Sdf, UsdGeom

        info = self._read()
        if info["root"] is None:
            return
        xform = UsdGeom.Xform.Define(stage, "/World/input")
        m = np.eye(4)
        m[:3, :3] = _TO_Y_UP[info["up"]] * info["unit"]
        xform.AddTransformOp().Set(Gf.Matrix4d(m.T.tolist()))
        relative = os.path.relpath(os.path.abspath(self.path), os.path.dirname(os.path.abspath(out_path)))
        child = stage.DefinePrim(xform.GetPath().AppendChild(info["root"].name))
        # the input's start time code at the output's 0: its animation plays where the simulation ran it (USD
        # scales the time codes by the layers' timeCodesPerSecond itself)
        offset = -info["start"] * stage.GetTimeCodesPerSecond() / info["per_second"]
        child.GetReferences().AddReference(Sdf.Reference(relative.replace(os.sep, "/"), info["root"],
                                                         Sdf.LayerOffset(offset)))
