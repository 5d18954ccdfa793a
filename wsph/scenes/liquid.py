"""Your own liquid problem: a region of water, the containers that hold it and the obstacles in it, as
``(SolverConfig, ParticleState)`` for the weakly compressible solver (the physics of the tank scenes)::

    from wsph import geometry
    from wsph.scenes.liquid import liquid

    tank = geometry.Box((0, 0), (4, 3))
    cfg, state = liquid(fluid=geometry.Box((0, 0), (1, 2)), containers=[tank],
                        obstacles=[geometry.Sphere((2.5, 0.3), 0.25)], spacing=0.02)

The shapes (:mod:`wsph.geometry`) are sampled on one lattice of the given spacing: the containers' walls outside
them and the obstacles' inside, as many layers as the kernel support needs (Adami walls), and the fluid region
clipped to the containers' interior and the obstacles' and bodies' exterior; a rigid body's walls on a lattice of
its own, fitted to its shape (:func:`wsph.geometry.body_points`), so that its wall surface is its shape's. Each
fluid particle starts at the hydrostatic density of its depth below the free surface above it (the top of its
lattice column plus half a spacing) and holds its lattice cell (mass ``rho dx^d``), so the lattice starts at
equilibrium as in the tank scenes. (Under an obstacle or an overhang that caps a column, that top is the solid's
underside: such a start is not at equilibrium, and a settling phase lets it relax.)
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import eos as _eos
from .. import kernels as _kernels
from ..bodies import Bodies, Body
from ..geometry import SNAP, Box, Shape, body_points, fill_points, format_point, inside, smallest_extent, wall_points
from ..particle_files import FluidPoints, lattice_origin, nearest_distances
from ..solver import SolverConfig
from ..state import ParticleState
from .tank import hydrostatic_density, layers_for, pad3
from .validate import Boxes, Path, Paths, check_liquid_options, check_positive

__all__ = ["liquid", "Liquid", "LiquidOptions", "GeometryWarning", "warn_clipped", "check_resolved",
           "MIN_CELLS_ACROSS", "BODY_SAMPLINGS"]

MIN_CELLS_ACROSS = 3  # a shape must be at least this many spacings across to be resolved
class GeometryWarning(UserWarning):
    """A region sampled otherwise than it reads: a fluid region (or prim) partly outside the containers, clipped to
    them."""


def warn_clipped(label: str, region: Shape, spacing: float, containers, stacklevel: int = 3) -> int:
    """Warn (:class:`GeometryWarning`, naming ``label``) where part of a fluid ``region`` lies outside the
    ``containers`` and is left out; returns the number of its particles kept (none kept: :func:`liquid` refuses it)."""
    every = len(fill_points(region, spacing))
    kept = len(fill_points(region, spacing, containers))
    if 0 < kept < every:
        warnings.warn(f"{label}: {every - kept} of its {every} particles lie outside the containers and are left out",
                      GeometryWarning, stacklevel=stacklevel)
    return kept


GIVEN_ROOM = 0.5  # [dx] a given particle's least distance to a wall particle
GIVEN_SPACING_MISMATCH = 1.2  # a given spacing within this factor of the given particles' own
BODY_SAMPLINGS = ("fitted", "fluid_lattice")  # a body's wall particles: on its own lattice, or on the fluid's


@dataclass(frozen=True)
class LiquidOptions:
    """The weakly compressible liquid's parameters, shared by the liquid scenes (their first options).

    Attributes:
        rho0: water density [kg/m^3], > 0.
        g: gravity [m/s^2] along -y, > 0.
        courant: Courant factor C of the time step dt = C (H/2) / v_sig [-], in (0, 10].
        kernel: smoothing kernel [-], a name of ``wsph kernels``.
        h_factor: smoothing length over the particle spacing [-], in (0, 20] (default: the kernel's
            default_h_factor).
        alpha: artificial viscosity coefficient [-], in [0, 10] (signal-velocity form, beta = 0).
        delta: delta-SPH density diffusion coefficient [-], in [0, 1].
        c0_factor: sound speed over the scene's speed scale [-], > 0 (each scene says which).
    """

    rho0: float = 1000.0
    g: float = 9.81
    courant: float = 0.4
    kernel: str = "wendland_c4"
    h_factor: float | None = None
    alpha: float = 0.1
    delta: float = 0.1
    c0_factor: float = 10.0


def _check_shapes(role: str, shapes, dim: int, spacing: float, labels=None) -> list:
    """The shapes, each of the fluid's dimension and resolved at ``spacing``; ``labels`` name them in errors
    (default ``role[k]``)."""
    shapes = list(shapes)
    for k, s in enumerate(shapes):
        label = labels[k] if labels is not None else f"{role}[{k}]"
        if not isinstance(s, Shape):
            raise TypeError(f"{label} must be a wsph.geometry shape, got {type(s).__name__}")
        if s.dim != dim:
            raise ValueError(f"{label} is {s.dim}D, the fluid region {dim}D")
        check_resolved(label, smallest_extent(s), spacing)
    return shapes


def check_resolved(label: str, extent: float, spacing: float) -> None:
    """A shape (or a scene's size) ``extent`` [m] across must span at least :data:`MIN_CELLS_ACROSS` spacings to be
    resolved (to the sampling's snap: each of two faces may lie within ``SNAP dx`` of the lattice's); ``ValueError``
    naming ``label``, the extent and the spacing otherwise."""
    if extent < (MIN_CELLS_ACROSS - 2.0 * SNAP) * spacing:
        raise ValueError(f"{label}: spacing {spacing:.4g} m is too coarse to resolve it ({extent:.4g} m across: at "
                         f"least {MIN_CELLS_ACROSS} spacings needed)")


def _body_walls(body: Body, spacing: float, layers: int, sampling: str) -> tuple[np.ndarray, np.ndarray]:
    """A body's wall particles and the volume each stands for [m^dim] (``sampling``: :data:`BODY_SAMPLINGS`)."""
    if sampling == "fitted":
        return body_points(body.shape, spacing, layers)
    points = wall_points(body.shape, "obstacle", spacing, layers)
    return points, np.full(len(points), spacing**body.dim)


def _check_bodies(bodies, dim: int, spacing: float, containers, obstacles, labels=None,
                  sampling: str = "fitted") -> list:
    """The bodies, each resolvable, inside every container, and clear of the obstacles and of each other;
    ``labels`` name the bodies and the obstacles in errors (default ``body 'NAME'``, ``obstacles[k]``)."""
    bodies = list(bodies)
    for k, b in enumerate(bodies):
        if not isinstance(b, Body):
            raise TypeError(f"bodies[{k}] must be a wsph.bodies.Body, got {type(b).__name__}")
    labels = dict(labels or {})
    names = labels.get("bodies") or [f"body {b.name!r}" for b in bodies]
    obstacle_names = labels.get("obstacles") or [f"obstacles[{k}]" for k in range(len(obstacles))]
    _check_shapes("bodies", [b.shape for b in bodies], dim, spacing, names)
    surfaces = [_body_walls(b, spacing, 1, sampling)[0] for b in bodies]  # each body's outer layer
    for name, b, surface in zip(names, bodies, surfaces, strict=True):
        lo, hi = b.shape.bounds()
        if any(not np.all(inside(c.signed_distance(surface), spacing)) for c in containers):
            raise ValueError(f"{name} (bounds {format_point(lo, '')} .. {format_point(hi)}) is not inside the "
                             "containers")
    for k, (name, surface) in enumerate(zip(names, surfaces, strict=True)):
        others = list(zip(names[k + 1:], [o.shape for o in bodies[k + 1:]], strict=True))
        for other_name, other in others + list(zip(obstacle_names, obstacles, strict=True)):
            if np.any(inside(other.signed_distance(surface), spacing)):
                raise ValueError(f"{name} overlaps {other_name} (bodies touch nothing: no solid contact)")
    return bodies


def _given_points(fluid: FluidPoints, dx: float, holding, keeping_out) -> np.ndarray:
    """The given particles, each inside every shape of ``holding`` and outside every one of ``keeping_out`` (lists
    of ``(shape, name)``; :func:`inside`, the samplings' one rule); ``ValueError`` naming the first particle that is
    not, the shape, and how many are not."""
    points = fluid.positions
    for shape, name, held in [(s, n, True) for s, n in holding] + [(s, n, False) for s, n in keeping_out]:
        wrong = inside(shape.signed_distance(points), dx) != held
        if np.any(wrong):
            first = int(np.argmax(wrong))
            raise ValueError(f"{fluid.source}: {int(np.sum(wrong))} of its {len(points)} particles lie "
                             f"{'outside' if held else 'inside'} {name}, the first, particle {first}, at "
                             f"{format_point(points[first])}")
    return points


def _check_room(fluid: FluidPoints, points: np.ndarray, walls: np.ndarray, dx: float) -> None:
    """Given particles need :data:`GIVEN_ROOM` spacings to the nearest wall particle (a particle nearer than that
    starts in the wall's repulsion and the still water blows up); ``ValueError`` naming the first that has not."""
    if not len(walls):
        return
    room = nearest_distances(points, walls, radius=dx)
    if np.any(room < GIVEN_ROOM * dx):
        first = int(np.argmin(room))
        raise ValueError(f"{fluid.source}: {int(np.sum(room < GIVEN_ROOM * dx))} of its {len(points)} particles lie "
                         f"within {GIVEN_ROOM:g} spacings of a wall particle, the nearest, particle {first} at "
                         f"{format_point(points[first])}, {room[first] / dx:.3g} spacings from one (the walls lie on "
                         "the particles' own lattice: particles on no lattice need this room)")


def liquid(fluid: Shape | FluidPoints, containers, spacing: float | None = None, obstacles=(), rho0: float = 1000.0,
           g: float = 9.81, kernel: str = "wendland_c4", h_factor: float | None = None, alpha: float = 0.1,
           delta: float = 0.1, c0: float | None = None, c0_factor: float = 10.0, courant: float = 0.4,
           settle_time: float = 0.0, settle_rate: float | None = None, pressure_normalised: bool = True, bodies=(),
           body_sampling: str = "fitted", absorb=None, labels=None, device=None):
    """``(SolverConfig, ParticleState)`` of a liquid ``fluid`` region held by ``containers`` around ``obstacles``.

    Args:
        fluid: the region to fill [m] (2D or 3D; y up), or the liquid's particles as
            :class:`wsph.particle_files.FluidPoints` (generated elsewhere, :func:`wsph.particle_files.read_points`),
            taken as they are, with their velocities, each standing for ``dx^dim`` of liquid; every one must lie
            inside the containers and outside the obstacles and bodies, at least :data:`GIVEN_ROOM` spacings from
            every wall particle. The containers' and obstacles' walls are sampled on the particles' own lattice
            (:func:`wsph.particle_files.lattice_origin`), so a lattice shifted from wsph's holds still water as
            wsph's own does.
        containers: shapes that hold the liquid inside (at least one); the liquid fills their common interior.
        spacing: particle spacing dx [m]; None only with ``FluidPoints``, whose own (given, or estimated as the
            median nearest-neighbour distance) it then is; with ``FluidPoints`` within a factor
            :data:`GIVEN_SPACING_MISMATCH` of that median.
        obstacles: shapes the liquid stays out of.
        rho0: rest density [kg/m^dim]; g: gravity [m/s^2] along -y.
        kernel, h_factor: smoothing kernel and ``h = h_factor dx`` (default the kernel's).
        alpha, delta: artificial viscosity (beta = 0) and delta-SPH coefficients.
        c0: sound speed [m/s]; default ``c0_factor sqrt(2 g H)``, H the liquid's height (10x the fastest
            free-fall speed, so the density varies by about 1%).
        courant: Courant factor.
        settle_time, settle_rate: a damped settling phase [s], [1/s] (rate default ``4 sqrt(g / H)``).
        pressure_normalised: the moment-corrected pressure gradient (:class:`~wsph.solver.SolverConfig`), so
            that the liquid at rest has the pressure gradient rho g.
        bodies: rigid bodies (:class:`wsph.bodies.Body`): sampled as obstacles, their wall particles last (in
            this order), attached to the state as ``state.bodies``.
        body_sampling: where the bodies' wall particles sit: ``"fitted"``, on each body's own lattice fitted to
            its shape (:func:`wsph.geometry.body_points`: a box's outer layer half a cell inside its faces, so its
            wall surface is its shape's), or ``"fluid_lattice"``, the fluid's lattice points inside it (a face a
            fraction f of a spacing off that lattice walled as if moved by f dx: a floating box's draft off
            Archimedes' by f dx). A body's particles stand for ``rho0`` times the volume of their cells.
        absorb: ``(start, end, rate)`` an absorbing zone along x [m, m, 1/s] (:class:`~wsph.solver.SolverConfig`)
            or None.
        labels: what errors call the shapes: ``{"fluid": str, "containers": [str], "obstacles": [str],
            "bodies": [str]}``, any of them (default ``fluid``, ``containers[k]``, ``obstacles[k]``,
            ``body 'NAME'``; e.g. a USD scene's prim paths).
        device: Warp device.

    Raises:
        ValueError: naming what is wrong, before any particle is built: a shape too small for the spacing, no
        container, a region that leaves no liquid inside the containers and outside the obstacles, given
        particles outside a container or inside an obstacle or body, or a body outside a container or overlapping
        another body or an obstacle.
    """
    given = isinstance(fluid, FluidPoints)
    if not (given or isinstance(fluid, Shape)):
        raise TypeError(f"fluid must be a wsph.geometry shape or wsph.particle_files.FluidPoints, got "
                        f"{type(fluid).__name__}")
    dim = fluid.dim
    if dim not in (2, 3):
        raise ValueError(f"the fluid region must be 2D or 3D, got {dim}D")
    if spacing is None and not given:
        raise ValueError("spacing must be a positive length [m] (None only with fluid points, which give their own)")
    dx = fluid.resolved_spacing() if spacing is None else float(spacing)
    if not (math.isfinite(dx) and dx > 0.0):
        raise ValueError(f"spacing must be a positive length [m], got {spacing!r}")
    if given and spacing is not None and len(fluid.positions) > 1:
        own = float(np.median(nearest_distances(fluid.positions)))
        if not 1.0 / GIVEN_SPACING_MISMATCH <= dx / own <= GIVEN_SPACING_MISMATCH:
            raise ValueError(f"spacing {dx:.4g} m does not fit {fluid.source}: its particles lie {own:.4g} m from "
                             f"their nearest (the median), and each stands for spacing^{dim} of liquid; give a "
                             f"spacing within a factor {GIVEN_SPACING_MISMATCH:g} of it")
    origin = lattice_origin(fluid.positions, dx) if given else None  # the walls on the given particles' lattice
    for name, value in (("rho0", rho0), ("g", g), ("c0_factor", c0_factor)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be positive, got {value!r}")
    k = _kernels.get(kernel)
    hf = k.default_h_factor if h_factor is None else float(h_factor)
    labels = dict(labels or {})
    fluid_label = labels.get("fluid", "fluid")
    containers = _check_shapes("containers", containers, dim, dx, labels.get("containers"))
    obstacles = _check_shapes("obstacles", obstacles, dim, dx, labels.get("obstacles"))
    if not given:
        _check_shapes("fluid", [fluid], dim, dx, [fluid_label])
    if not containers:
        raise ValueError("containers: at least one container must hold the liquid")
    if body_sampling not in BODY_SAMPLINGS:
        raise ValueError(f"body_sampling must be one of {', '.join(BODY_SAMPLINGS)}, got {body_sampling!r}")
    bodies = _check_bodies(bodies, dim, dx, containers, obstacles, labels, body_sampling)
    solids = list(obstacles) + [b.shape for b in bodies]
    if given:
        names = [labels.get(key) or [f"{key}[{k}]" for k in range(len(shapes))]
                 for key, shapes in (("containers", containers), ("obstacles", obstacles))]
        names.append(labels.get("bodies") or [f"body {b.name!r}" for b in bodies])
        points = _given_points(fluid, dx, list(zip(containers, names[0], strict=True)),
                               list(zip(solids, names[1] + names[2], strict=True)))
    else:
        points = fill_points(fluid, dx, containers, solids)
    if len(points) == 0:
        raise ValueError(f"{fluid_label}: the region holds no liquid inside the containers and outside the obstacles "
                         f"(it spans {format_point(fluid.bounds()[0], '')} .. {format_point(fluid.bounds()[1])})")
    layers = layers_for(k.support * hf * dx, dx)
    walls = np.concatenate([wall_points(s, "container", dx, layers, origin) for s in containers]
                           + [wall_points(s, "obstacle", dx, layers, origin) for s in obstacles])
    shift = 0.0 if origin is None else origin  # one particle a site of the walls' lattice
    walls = np.unique(np.round((walls - shift) / (0.5 * dx)).astype(np.int64), axis=0) * (0.5 * dx) + shift
    sampled = [_body_walls(b, dx, layers, body_sampling) for b in bodies]
    body_walls, body_volumes = [w for w, _ in sampled], [v for _, v in sampled]
    if given:
        _check_room(fluid, points, np.concatenate([walls, *body_walls]), dx)
    # depth below the free surface: the top of each lattice column of liquid, plus half a spacing
    columns = np.floor(np.delete(points, 1, axis=1) / dx).astype(np.int64)  # (k + 1/2) dx -> k
    column = np.unique(columns, axis=0, return_inverse=True)[1].reshape(-1)
    top = np.full(column.max() + 1, -np.inf)
    np.maximum.at(top, column, points[:, 1])
    depth = top[column] + 0.5 * dx - points[:, 1]
    height = float(points[:, 1].max() - points[:, 1].min() + dx)
    sound = float(c0) if c0 is not None else c0_factor * math.sqrt(2.0 * g * height)
    eos = _eos.tait(rho0, sound)
    rho_fluid = hydrostatic_density(eos, depth, g)
    everything = np.concatenate([points, walls, *body_walls])
    lo = everything.min(axis=0) - 0.5 * dx
    hi = everything.max(axis=0) + 0.5 * dx
    cfg = SolverConfig(
        dim=dim, eos=eos, kernel=kernel, h_factor=hf, adaptive_h=False, density="continuity", delta=delta,
        alpha=alpha, beta=0.0, walls=True, gravity=(0.0, -g) + ((0.0,) if dim == 3 else ()), courant=courant,
        box_lo=tuple(lo), box_hi=tuple(hi), settle_time=settle_time, pressure_normalised=pressure_normalised,
        settle_rate=(4.0 * math.sqrt(g / height) if settle_rate is None else settle_rate) if settle_time else 0.0,
        bodies=bool(bodies), **({} if absorb is None else dict(zip(("absorb_start", "absorb_end", "absorb_rate"),
                                                                   absorb, strict=True))),
    )
    x = pad3(everything)
    n_walls = len(walls) + sum(len(w) for w in body_walls)
    rho = np.concatenate([rho_fluid, np.full(n_walls, rho0)])
    volume = np.concatenate([np.full(len(points) + len(walls), dx**dim), *body_volumes])
    v = np.zeros_like(x)
    if given and fluid.velocities is not None:
        v[: len(points), :dim] = fluid.velocities
    state = ParticleState.for_config(cfg, x, v, rho * volume, rho, n_fixed=n_walls,
                                     smoothing_lengths=np.full(len(x), hf * dx), device=device)
    if bodies:
        first = len(points) + len(walls)
        ends = first + np.cumsum([len(w) for w in body_walls])
        members = [np.arange(a, b) for a, b in zip(np.concatenate([[first], ends[:-1]]), ends, strict=True)]
        Bodies(bodies, device=state.device).attach(state, members)
    return cfg, state


DEFAULT_SPACING = 0.02  # [m] Liquid's spacing where no fluid points give theirs
DEFAULT_COLUMN = ((0.0, 0.0), (1.0, 2.0))  # [m] Liquid's fluid where none is given: a dam-break column
DEFAULT_TANK = ((0.0, 0.0), (4.0, 3.0))  # [m] and its tank where no container is given


@dataclass(frozen=True)
class Liquid(LiquidOptions):
    """Your own liquid problem: water in containers around obstacles, from boxes, mesh files and particle files.

    The liquid fills the fluid boxes and meshes (inside the containers, outside the obstacles), or is the particles
    of a points file, taken as they are; containers and obstacles are boxes or closed STL, OBJ or PLY meshes
    (:mod:`wsph.mesh_files`: the closed-surface checks of :class:`~wsph.geometry.TriangleMesh`). Sampled by
    :func:`liquid`, with gravity along -y. Given none of them, a water column of 1 m x 2 m in a 4 m x 3 m tank.

    Attributes:
        spacing: particle spacing [m], > 0 (default: a points file's own, its median nearest-neighbour distance;
            else 0.02).
        fluids: a box [m] the liquid fills (default: a 1 m x 2 m column at the origin where no fluid mesh or
            points are given).
        fluid_meshes: a closed STL, OBJ or PLY file [file units x mesh_scale m] whose inside the liquid fills (3D).
        fluid_points: a .csv or .npy file of the liquid's particles (wsph.particle_files): positions [m] and
            optionally velocities [m/s] (default: none, the liquid fills the fluid boxes and meshes).
        containers: a box [m] that holds the liquid inside (default: a 4 m x 3 m tank at the origin where no
            container mesh is given).
        container_meshes: a closed STL, OBJ or PLY file [file units x mesh_scale m] that holds the liquid inside.
        obstacles: a box [m] that the liquid flows around.
        obstacle_meshes: a closed STL, OBJ or PLY file [file units x mesh_scale m] that the liquid flows around.
        c0_factor: c0 = c0_factor x sqrt(2 g H), H the liquid's height [-], > 0.
        mesh_scale: metres per unit of the mesh files' coordinates [m], > 0 (0.001 for files in millimetres).
        t_end: end time [s], > 0.
        settle_time: a damped settling phase at the start [s], >= 0 (0: none).
    """

    DIMENSIONS = "2 or 3 (from the shapes and files given)"

    spacing: float | None = None
    fluids: Boxes = ()
    fluid_meshes: Paths = ()
    fluid_points: Path | None = None
    containers: Boxes = ()
    container_meshes: Paths = ()
    obstacles: Boxes = ()
    obstacle_meshes: Paths = ()
    mesh_scale: float = 1.0
    t_end: float = 1.0
    settle_time: float = 0.0

    def __post_init__(self):
        check_positive(self, "spacing", "mesh_scale")
        check_liquid_options(self)
        for name in ("fluid_meshes", "container_meshes", "obstacle_meshes"):  # recorded as absolute paths: a run
            object.__setattr__(self, name, tuple(os.path.abspath(p) for p in getattr(self, name)))  # reproduced
        if self.fluid_points is not None:  # from any folder
            object.__setattr__(self, "fluid_points", os.path.abspath(self.fluid_points))
        self._parts  # noqa: B018 - read the files now: every error before any work

    @cached_property
    def _parts(self) -> dict:
        """The shapes and particles the options name, with the labels errors call them by."""
        from ..mesh_files import read_mesh
        from ..particle_files import read_points

        def boxes(name, values, default=False):
            def corner(point):
                return ",".join(f"{v:g}" for v in point)

            return [(Box(lo, hi), f"{'the default ' if default else ''}--{name} {corner(lo)}:{corner(hi)}")
                    for lo, hi in values]

        def meshes(name, paths):
            return [(read_mesh(p, self.mesh_scale, f"--{name}"), f"--{name} {p}") for p in paths]

        given_fluid = self.fluids or self.fluid_meshes or self.fluid_points
        tank = self.containers or self.container_meshes
        parts = {
            "fluids": (boxes("fluid", self.fluids) if given_fluid else boxes("fluid", (DEFAULT_COLUMN,), True))
            + meshes("fluid-mesh", self.fluid_meshes),
            "containers": (boxes("container", self.containers) if tank else boxes("container", (DEFAULT_TANK,), True))
            + meshes("container-mesh", self.container_meshes),
            "obstacles": boxes("obstacle", self.obstacles) + meshes("obstacle-mesh", self.obstacle_meshes),
            "points": None,
        }
        if self.fluid_points is not None:
            try:
                parts["points"] = read_points(self.fluid_points, spacing=self.spacing)
            except ValueError as exc:
                raise ValueError(f"--fluid-points: {exc}") from None
        named = [(n, s.dim) for key in ("fluids", "containers", "obstacles") for s, n in parts[key]]
        if parts["points"] is not None:
            named.append((f"--fluid-points {self.fluid_points}", parts["points"].dim))
        if len({d for _, d in named}) != 1:
            defaulted = any(n.startswith("the default") for n, _ in named)
            hint = " (a default stands where none is given: give your own)" if defaulted else ""
            raise ValueError("the fluid, containers and obstacles must all be 2D or all 3D, got "
                             + ", ".join(f"{n} {d}D" for n, d in named) + hint)
        return parts

    @property
    def dim(self) -> int:
        p = self._parts
        return p["points"].dim if p["points"] is not None else p["containers"][0][0].dim

    @property
    def resolved_spacing(self) -> float:
        """The spacing [m]: given, a points file's own, or :data:`DEFAULT_SPACING`."""
        if self.spacing is not None:
            return float(self.spacing)
        return self._parts["points"].resolved_spacing() if self._parts["points"] is not None else DEFAULT_SPACING

    def _fluid(self):
        """The liquid's particles, as :func:`liquid` takes them: the one fluid shape, or the points of them all;
        warns (:class:`GeometryWarning`) where part of a fluid box or mesh lies outside the containers."""
        p, dx = self._parts, self.resolved_spacing
        for shape, label in p["fluids"]:
            warn_clipped(label, shape, dx, [s for s, _ in p["containers"]], stacklevel=4)
        if len(p["fluids"]) == 1 and p["points"] is None:
            return p["fluids"][0][0]
        containers = [s for s, _ in p["containers"]]
        obstacles = [s for s, _ in p["obstacles"]]
        sampled = [fill_points(s, dx, containers, obstacles) for s, _ in p["fluids"]]
        if p["points"] is not None:
            sampled.append(p["points"].positions)
        points = np.concatenate(sampled)
        velocities = None if p["points"] is None or p["points"].velocities is None else np.concatenate(
            [np.zeros((len(points) - len(p["points"].positions), self.dim)), p["points"].velocities])
        if p["fluids"]:  # a region's lattice points inside another's (or a given particle's site) once
            keys = np.round(points / (SNAP * dx)).astype(np.int64)
            first = np.sort(np.unique(keys, axis=0, return_index=True)[1])
            points, velocities = points[first], None if velocities is None else velocities[first]
        source = p["points"].source if p["points"] is not None else "the fluid regions"
        return FluidPoints(points, velocities, spacing=dx, source=source)

    @property
    def particles(self) -> int:
        """An estimate of the fluid particle count (the fluid's bounding volumes / spacing^dim)."""
        p = self._parts
        boxes = sum(float(np.prod(np.subtract(*s.bounds()[::-1]))) for s, _ in p["fluids"])
        return int(boxes / self.resolved_spacing**self.dim) + (0 if p["points"] is None else len(p["points"].positions))

    def build(self, device=None):
        """The liquid's ``(SolverConfig, ParticleState)`` (:func:`liquid`)."""
        p = self._parts
        return liquid(self._fluid(), [s for s, _ in p["containers"]], self.resolved_spacing,
                      obstacles=[s for s, _ in p["obstacles"]], rho0=self.rho0, g=self.g, kernel=self.kernel,
                      h_factor=self.h_factor, alpha=self.alpha, delta=self.delta, c0_factor=self.c0_factor,
                      courant=self.courant, settle_time=self.settle_time,
                      labels={"fluid": p["fluids"][0][1] if len(p["fluids"]) == 1 and p["points"] is None else
                              "the fluid", "containers": [n for _, n in p["containers"]],
                              "obstacles": [n for _, n in p["obstacles"]]}, device=device)

    def config(self) -> SolverConfig:
        """The solver configuration (its particles built on the CPU to size it)."""
        return self.build("cpu")[0]

    def probe_domain(self):
        """The containers' bounds (lo, hi) [m]."""
        bounds = [s.bounds() for s, _ in self._parts["containers"]]
        return np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)
