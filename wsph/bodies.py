"""Rigid bodies in the fluid: walls that move as a whole, their pose and velocity, and the fluid's force on them.

A body is a rigid set of wall particles (its shape sampled as an obstacle, :func:`wsph.geometry.wall_points`;
the channel scenes fit a circle's with :func:`wsph.geometry.ring_points`)
with a pose — the position ``X`` of its centre of mass and its orientation ``q`` (a unit quaternion; in 2D a
rotation about z, the angle ``2 atan2(q_z, q_w)``) — and a velocity — linear ``V`` and angular ``W`` (in 2D
``(0, 0, W_z)``). A wall particle at ``r`` in the body frame sits at ``X + R(q) r`` and moves at
``V + W x R(q) r``; the wall boundary condition (Adami et al. 2012) sees that velocity (free-slip and no-slip)
and the wall's acceleration ``A + dW/dt x R r + W x (W x R r)`` in its pressure. Three kinds (``motion``):

* ``"fixed"``: never moves; its force is measured (an obstacle whose load a user wants);
* ``"kinematic"``: the pipeline sets the pose and velocity: before :meth:`wsph.solver.Solver.step` ``(dt)``,
  write the pose and velocity the body has at the end of that step into :attr:`Bodies.position`,
  :attr:`Bodies.orientation`, :attr:`Bodies.velocity`, :attr:`Bodies.angular_velocity` (a Warp kernel of
  one's own, or :meth:`Bodies.set_state`), or give the body a ``trajectory(t)`` that the solver evaluates at
  ``t + dt``; the walls follow exactly;
* ``"dynamic"``: wsph integrates the Newton-Euler equations ``M dV/dt = M g + F``,
  ``d(I W)/dt = T`` (``I`` the inertia tensor about the centre of mass, turned with the body) in the same
  kick-drift-kick leapfrog as the fluid, on the degrees of freedom the body leaves free (``dofs``).

The fluid's force ``F`` and torque ``T`` (about the centre of mass) on each body, every step, are the sums over
its wall particles of the pair forces of the fluid on them: equal and opposite to the forces the walls put on
the fluid (the same pair terms, scaled as the fluid's), so fluid plus bodies conserve momentum to round-off
where the fluid's own pair forces are antisymmetric. In 2D they are per unit depth [N/m] and [N].

Bodies do not touch each other or the containers: there is no solid contact, only the fluid between them.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .geometry import Shape, lattice_points, smallest_extent

__all__ = ["Body", "Bodies", "BodyArrays", "MOTIONS", "DOFS", "mass_properties", "angle_of", "quat_of_angle"]

MOTIONS = ("fixed", "kinematic", "dynamic")
DOFS = ("x", "y", "z", "rx", "ry", "rz")  # translations along, rotations about the world axes
MOTION_CODE = {name: k for k, name in enumerate(MOTIONS)}
MAX_SAMPLES = 4_000_000  # lattice cells of mass_properties' integration, at most


def quat_of_angle(angle: float) -> tuple:
    """The unit quaternion (x, y, z, w) of a rotation by ``angle`` [rad] about z (2D)."""
    return (0.0, 0.0, math.sin(0.5 * angle), math.cos(0.5 * angle))


def angle_of(q) -> np.ndarray:
    """The rotation angle about z [rad], in (-pi, pi], of quaternions (..., 4) (x, y, z, w) that turn about z."""
    q = np.asarray(q, dtype=np.float64)
    angle = 2.0 * np.arctan2(q[..., 2], q[..., 3])
    return np.where(angle > math.pi, angle - 2.0 * math.pi, np.where(angle <= -math.pi, angle + 2.0 * math.pi, angle))


def mass_properties(shape: Shape, density: float, samples: int | None = None):
    """Mass [kg] (2D: per unit depth [kg/m]), centre of mass [m] (dim,) and inertia tensor about it (3, 3)
    [kg m^2] (2D: per unit depth, only ``I_zz`` used) of ``shape`` filled at ``density`` [kg/m^dim].

    Integrated on a cell-centred lattice of ``samples`` cells across the shape's smallest extent (default 200
    in 2D, 60 in 3D; coarser where the bounding box would hold more than 4 million cells), each cell counted with
    its own inertia (``m dx^2 / 6`` about each axis in 3D): exact for a box whose sides the lattice divides, second
    order in the cell size otherwise.
    """
    dim = shape.dim
    samples = samples or (200 if dim == 2 else 60)
    lo, hi = shape.bounds()
    extent = smallest_extent(shape)
    dx = max(extent / samples, (float(np.prod(hi - lo)) / MAX_SAMPLES) ** (1.0 / dim))
    points = lattice_points(lo, hi, dx, origin=lo)
    points = points[shape.signed_distance(points) < 0.0]
    if len(points) == 0:
        if dx > extent / samples:
            raise ValueError(f"the body's shape holds no volume at its sampling: no centre of its cells of {dx:.3g} m "
                             f"falls inside it (coarsened from {extent / samples:.3g} m, {samples} across its smallest "
                             f"extent {extent:.3g} m, to keep its bounding box to {MAX_SAMPLES:,} cells): the shape "
                             "must be thicker than a cell, or smaller across")
        raise ValueError(f"the body's shape holds no volume at its sampling: no centre of its cells of {dx:.3g} m "
                         f"({samples} across its smallest extent {extent:.3g} m) falls inside it")
    cell = density * dx**dim
    mass = cell * len(points)
    com = points.mean(axis=0)
    r = np.zeros((len(points), 3))
    r[:, :dim] = points - com
    inertia = cell * (np.sum(r * r) * np.eye(3) - r.T @ r)
    own = cell * dx * dx / 6.0 * len(points)  # each cell's inertia about its own centre
    inertia += own * np.eye(3) if dim == 3 else np.diag([0.0, 0.0, own])
    return float(mass), com, inertia


def _triple(name, value, dim, default=0.0) -> tuple:
    """``value``, ``dim`` finite numbers (1: a 2D angle or angular velocity), padded with zeros to three."""
    if value is None:
        return (default,) * 3
    try:
        v = np.atleast_1d(np.asarray(value, dtype=np.float64)).reshape(-1)
    except (TypeError, ValueError):
        v = np.array([])
    if v.size != dim or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {'one finite number in 2D' if dim == 1 else f'{dim} finite numbers'}, "
                         f"got {value!r}")
    return tuple(np.pad(v, (0, 3 - dim)).tolist())


@dataclass(frozen=True)
class Body:
    """A rigid body of the fluid's walls.

    Attributes:
        name: its name in outputs (``NAME.x`` ... in ``STEM.bodies.csv``, the prim ``/World/bodies/NAME``): letters,
            digits and ``_``, not starting with a digit (a USD prim name).
        shape: its shape (:mod:`wsph.geometry`) at the start [m]; the wall particles fill it ``layers`` deep.
        motion: ``"fixed"``, ``"kinematic"`` or ``"dynamic"`` (see the module docstring).
        density: its density [kg/m^dim] (dynamic: this or ``mass``), > 0.
        mass: its mass [kg] (2D: per unit depth [kg/m]), > 0; with ``density`` None the density is mass/volume.
        inertia: its inertia about the centre of mass [kg m^2] (2D: ``I_zz`` per unit depth, a number; 3D: a
            3x3 tensor in the world axes at the start); default from the shape at the body's density.
        dofs: the degrees of freedom a dynamic body keeps, names of :data:`DOFS` (default all of the dimension:
            x, y, rz in 2D); e.g. ``("y",)`` heave only.
        velocity: initial velocity of the centre of mass [m/s] (dim numbers).
        angular_velocity: initial angular velocity [rad/s] (2D a number, 3D three).
        trajectory: kinematic only, optional: ``t -> (position, velocity)`` or ``t -> (position, velocity,
            orientation, angular_velocity)`` [m, m/s, angle rad (2D) or quaternion x, y, z, w (3D), rad/s] of the
            centre of mass at time t [s]; the solver sets the body to it at the end of every step.
    """

    name: str
    shape: Shape
    motion: str = "fixed"
    density: float | None = None
    mass: float | None = None
    inertia: object = None
    dofs: tuple | None = None
    velocity: tuple | None = None
    angular_velocity: object = None
    trajectory: Callable | None = field(default=None, compare=False)

    def __post_init__(self):
        if not (isinstance(self.name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.name)):
            raise ValueError(f"body name must be letters, digits and '_', not starting with a digit, got {self.name!r}")
        if not isinstance(self.shape, Shape):
            raise TypeError(f"body {self.name!r}: shape must be a wsph.geometry shape, got {type(self.shape).__name__}")
        if self.motion not in MOTIONS:
            raise ValueError(f"body {self.name!r}: motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        for name in ("density", "mass"):
            value = getattr(self, name)
            number = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            if value is not None and not (number and math.isfinite(value) and value > 0.0):
                raise ValueError(f"body {self.name!r}: {name} must be positive, got {value!r}")
        if self.motion == "dynamic" and self.density is None and self.mass is None:
            raise ValueError(f"body {self.name!r}: a dynamic body needs a density or a mass")
        dofs = self.dofs if self.dofs is not None else self.default_dofs
        if isinstance(dofs, str) or not isinstance(dofs, (tuple, list)):
            raise TypeError(f"body {self.name!r}: dofs must be a tuple of names among {', '.join(self.default_dofs)} "
                            f"(('y',) for one), got {dofs!r}")
        bad = [d for d in dofs if d not in self.default_dofs]
        if bad:
            raise ValueError(f"body {self.name!r}: dofs must be among {', '.join(self.default_dofs)} in "
                             f"{self.dim}D, got {bad[0]!r}")
        if self.motion != "dynamic" and set(dofs) != set(self.default_dofs):
            raise ValueError(f"body {self.name!r}: dofs are for a dynamic body, not a {self.motion} one")
        object.__setattr__(self, "dofs", tuple(dofs))
        if self.trajectory is not None and self.motion != "kinematic":
            raise ValueError(f"body {self.name!r}: a trajectory is for a kinematic body, not a {self.motion} one")
        if self.trajectory is not None and not callable(self.trajectory):
            raise TypeError(f"body {self.name!r}: trajectory must be a function of t, got "
                            f"{type(self.trajectory).__name__}")
        v = _triple("velocity", self.velocity, self.dim)
        w = _triple("angular_velocity", self.angular_velocity, 1 if self.dim == 2 else 3)
        if self.motion == "dynamic":
            spin = (0.0, 0.0, w[0]) if self.dim == 2 else w
            locked = [d for d, value in zip(DOFS, (*v, *spin), strict=True) if value != 0.0 and d not in self.dofs]
            if locked:
                raise ValueError(f"body {self.name!r}: an initial velocity along the locked degree of freedom "
                                 f"{locked[0]!r} (dofs {', '.join(self.dofs)})")

    @property
    def dim(self) -> int:
        return self.shape.dim

    @property
    def default_dofs(self) -> tuple:
        return ("x", "y", "rz") if self.dim == 2 else DOFS

    def properties(self):
        """``(mass, centre of mass (dim,), inertia (3, 3))`` [kg, m, kg m^2]: given or from the shape."""
        volume_density = self.density
        if volume_density is None:
            unit_mass, _, _ = mass_properties(self.shape, 1.0)
            volume_density = (self.mass or unit_mass) / unit_mass
        mass, com, inertia = mass_properties(self.shape, volume_density)
        if self.mass is not None:
            inertia *= self.mass / mass
            mass = float(self.mass)
        if self.inertia is not None:
            given = np.asarray(self.inertia, dtype=np.float64)
            if self.dim == 2:
                if given.size != 1 or not (math.isfinite(float(given)) and float(given) > 0.0):
                    raise ValueError(f"body {self.name!r}: inertia must be a positive number (I_zz) in 2D")
                inertia = np.diag([0.0, 0.0, float(given)])
            else:
                if (given.shape != (3, 3) or not np.all(np.isfinite(given)) or not np.allclose(given, given.T)
                        or np.any(np.linalg.eigvalsh(given) <= 0)):
                    raise ValueError(f"body {self.name!r}: inertia must be a symmetric positive-definite 3x3 tensor "
                                     "of finite numbers")
                inertia = given
        return mass, com, inertia


@wp.struct
class BodyArrays:
    """The bodies' arrays (one entry per body, :class:`Bodies` documents them), as one kernel argument."""

    position: wp.array(dtype=wp.vec3)
    orientation: wp.array(dtype=wp.quat)
    velocity: wp.array(dtype=wp.vec3)
    angular_velocity: wp.array(dtype=wp.vec3)
    velocity_pred: wp.array(dtype=wp.vec3)
    angular_velocity_pred: wp.array(dtype=wp.vec3)
    acceleration: wp.array(dtype=wp.vec3)
    angular_acceleration: wp.array(dtype=wp.vec3)
    force: wp.array(dtype=wp.vec3)
    shear_force: wp.array(dtype=wp.vec3)
    torque: wp.array(dtype=wp.vec3)
    mass: wp.array(dtype=float)
    inertia: wp.array(dtype=wp.mat33)
    linear_free: wp.array(dtype=wp.vec3)
    angular_free: wp.array(dtype=wp.vec3)
    motion: wp.array(dtype=int)


class Bodies:
    """The bodies of a particle set and their arrays, on one device (one entry per body, in ``names`` order).

    Attributes:
        position: centre of mass [m], (nb,) wp.vec3.
        orientation: orientation, unit quaternion (x, y, z, w), (nb,) wp.quat (2D: about z).
        velocity: velocity of the centre of mass [m/s], (nb,) wp.vec3.
        angular_velocity: angular velocity [rad/s], (nb,) wp.vec3 (2D: z only).
        force: the fluid's force on the body [N] (2D: [N/m]) at the last evaluation, (nb,) wp.vec3.
        shear_force: the laminar viscosity's part of ``force`` [N] (2D: [N/m]), (nb,) wp.vec3: the shear's
            traction where the walls are no-slip; the rest, ``force - shear_force``, is the pressure's (with the
            artificial viscosity's, where that is on).
        torque: the fluid's torque about the centre of mass [N m] (2D: [N], z only), (nb,) wp.vec3.
        acceleration, angular_acceleration: dV/dt [m/s^2] and dW/dt [rad/s^2] at the last evaluation (dynamic:
            from gravity, force and torque; kinematic: from the change of the velocities the pipeline set).
        mass: [kg] (2D [kg/m]), (nb,); inertia: about the centre of mass in the body frame (the world axes at
            the start) [kg m^2], (nb,) wp.mat33.
        linear_free, angular_free: 1 on the world axes a dynamic body may move along / turn about, else 0.
        arrays: all of them as one :class:`BodyArrays` struct (what the solver's kernels take).
        bodies: the :class:`Body` descriptions; names: their names; dim: 2 or 3.

    Args:
        bodies: the descriptions (names distinct, one dimension).
        device: Warp device.
    """

    def __init__(self, bodies, device=None):
        self.bodies = list(bodies)
        if not self.bodies:
            raise ValueError("bodies: at least one body is needed")
        for k, b in enumerate(self.bodies):
            if not isinstance(b, Body):
                raise TypeError(f"bodies[{k}] must be a wsph.bodies.Body, got {type(b).__name__}")
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f"bodies: names must be distinct, got {names}")
        dims = {b.dim for b in self.bodies}
        if len(dims) != 1:
            raise ValueError("bodies: every body must have the same dimension")
        self.names = names
        self.dim = dims.pop()
        self.device = wp.get_device(device)
        props = [b.properties() for b in self.bodies]
        d = self.device
        nb = len(self.bodies)

        def vec3s(rows):
            return wp.array(np.asarray(rows, dtype=np.float32).reshape(nb, 3), dtype=wp.vec3, device=d)

        com = [np.pad(c, (0, 3 - self.dim)) for _, c, _ in props]
        self.position = vec3s(com)
        self.orientation = wp.array(np.tile(np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32), (nb, 1)),
                                    dtype=wp.quat, device=d)
        self.velocity = vec3s([_triple("velocity", b.velocity, self.dim) for b in self.bodies])
        if self.dim == 2:
            spin = [(0.0, 0.0, _triple("angular_velocity", b.angular_velocity, 1)[0]) for b in self.bodies]
        else:
            spin = [_triple("angular_velocity", b.angular_velocity, 3) for b in self.bodies]
        self.angular_velocity = vec3s(spin)
        self.velocity_pred = wp.clone(self.velocity)
        self.angular_velocity_pred = wp.clone(self.angular_velocity)
        for name in ("acceleration", "angular_acceleration", "force", "shear_force", "torque"):
            setattr(self, name, wp.zeros(nb, dtype=wp.vec3, device=d))
        self.mass = wp.array(np.array([m for m, _, _ in props], dtype=np.float32), dtype=float, device=d)
        self.inertia = wp.array(np.array([i for _, _, i in props], dtype=np.float32), dtype=wp.mat33, device=d)
        free = [[self._free(b, axis) for axis in ("x", "y", "z")] for b in self.bodies]
        turn = [[self._free(b, axis) for axis in ("rx", "ry", "rz")] for b in self.bodies]
        self.linear_free = vec3s(free)
        self.angular_free = vec3s(turn)
        self.motion = wp.array(np.array([MOTION_CODE[b.motion] for b in self.bodies], dtype=np.int32), dtype=int,
                               device=d)
        self.arrays = BodyArrays()
        for name in BodyArrays.vars:
            setattr(self.arrays, name, getattr(self, name))

    @staticmethod
    def _free(body: Body, dof: str) -> float:
        return 1.0 if body.motion == "dynamic" and dof in body.dofs else 0.0

    @property
    def count(self) -> int:
        return len(self.bodies)

    @property
    def moving(self) -> bool:
        """Whether any body moves (kinematic or dynamic)."""
        return any(b.motion != "fixed" for b in self.bodies)

    def index(self, name: str) -> int:
        """The index of the body called ``name``."""
        if name not in self.names:
            raise KeyError(f"no body called {name!r}; the bodies are {', '.join(self.names)}")
        return self.names.index(name)

    def set_state(self, name: str, position=None, velocity=None, orientation=None, angular_velocity=None) -> None:
        """Set a body's pose or velocity from the host (kinematic bodies: before a step, the values at its end).

        ``position`` [m] and ``velocity`` [m/s]: dim numbers; ``orientation``: an angle [rad] in 2D, a
        quaternion (x, y, z, w) in 3D; ``angular_velocity`` [rad/s]: a number in 2D, three in 3D.
        """
        k = self.index(name)
        if position is not None:
            _assign(self.position, k, _triple("position", position, self.dim))
        if velocity is not None:
            _assign(self.velocity, k, _triple("velocity", velocity, self.dim))
        if orientation is not None:
            if self.dim == 2:
                q = quat_of_angle(_triple("orientation", orientation, 1)[0])
            else:
                q = np.asarray(orientation, dtype=np.float64).reshape(-1)
                norm = float(np.linalg.norm(q)) if q.size == 4 else 0.0
                if q.size != 4 or not math.isfinite(norm) or norm == 0.0:
                    raise ValueError(f"orientation must be a quaternion (x, y, z, w), got {orientation!r}")
                q = tuple((q / norm).tolist())
            _assign(self.orientation, k, q)
        if angular_velocity is not None:
            w = ((0.0, 0.0, _triple("angular_velocity", angular_velocity, 1)[0]) if self.dim == 2
                 else _triple("angular_velocity", angular_velocity, 3))
            _assign(self.angular_velocity, k, w)

    def attach(self, state, members) -> None:
        """Make the fixed particles ``members[k]`` (indices into ``state``) the wall particles of body k.

        Sets ``state.body``, ``state.x_body`` (positions relative to the centre of mass; the body frame is the
        world frame at the start) and ``state.bodies``. ``ValueError`` where an index is not a fixed particle,
        a particle is in two bodies, a body has none, or the state lacks the body arrays.
        """
        if state.body.shape[0] != state.n:
            raise ValueError("the state has no body arrays: build it with ParticleState.for_config(config, ...) "
                             "for a configuration with bodies=True")
        if len(members) != self.count:
            raise ValueError(f"members: one index array per body ({self.count}), got {len(members)}")
        body = np.full(state.n, -1, dtype=np.int32)
        x = state.x.numpy()
        x_body = np.zeros((state.n, 3), dtype=np.float32)
        com = self.position.numpy()
        for k, idx in enumerate(members):
            idx = np.asarray(idx, dtype=np.int64)
            if idx.size == 0:
                raise ValueError(f"body {self.names[k]!r} has no wall particles")
            if idx.min() < state.n_active or idx.max() >= state.n:
                raise ValueError(f"body {self.names[k]!r}: its particles must be fixed ones "
                                 f"(indices {state.n_active}..{state.n - 1})")
            if np.any(body[idx] >= 0):
                raise ValueError(f"body {self.names[k]!r} shares wall particles with body "
                                 f"{self.names[int(body[idx][body[idx] >= 0][0])]!r}")
            body[idx] = k
            x_body[idx] = x[idx] - com[k]
        state.body.assign(body)
        state.x_body.assign(x_body)
        state.bodies = self

    def follow_trajectories(self, t: float) -> None:
        """Set every kinematic body that has a ``trajectory`` to its pose and velocity at time ``t`` [s]."""
        for b in self.bodies:
            if b.trajectory is None:
                continue
            values = b.trajectory(t)
            if len(values) not in (2, 4):
                raise ValueError(f"body {b.name!r}: trajectory(t) must return (position, velocity) or (position, "
                                 "velocity, orientation, angular_velocity)")
            self.set_state(b.name, *values)

    def table(self) -> dict:
        """The bodies' pose, velocity, force and torque now, as ``{column: value}`` in the columns of
        ``STEM.bodies.csv`` (see :class:`BodyLog`)."""
        x, q, v = self.position.numpy(), self.orientation.numpy(), self.velocity.numpy()
        f, t = self.force.numpy(), self.torque.numpy()
        axes = "xyz"[: self.dim]
        row = {}
        for k, name in enumerate(self.names):
            row.update({f"{name}.{a}": float(x[k, i]) for i, a in enumerate(axes)})
            if self.dim == 2:
                row[f"{name}.angle"] = float(angle_of(q[k]))
            else:
                row.update({f"{name}.q{a}": float(q[k, i]) for i, a in enumerate("xyzw")})
            row.update({f"{name}.v{a}": float(v[k, i]) for i, a in enumerate(axes)})
            row.update({f"{name}.f{a}": float(f[k, i]) for i, a in enumerate(axes)})
            if self.dim == 2:
                row[f"{name}.tz"] = float(t[k, 2])
            else:
                row.update({f"{name}.t{a}": float(t[k, i]) for i, a in enumerate(axes)})
        return row


def _assign(array: wp.array, k: int, value) -> None:
    host = array.numpy()
    host[k] = value
    array.assign(host)


class BodyLog:
    """Rows of the bodies' :meth:`Bodies.table`, one per recorded time, and their CSV.

    ``STEM.bodies.csv``: header ``time [s]`` then, per body NAME, ``NAME.x, NAME.y[, NAME.z]`` [m] (the centre of
    mass), ``NAME.angle`` [rad] (2D) or ``NAME.qx, NAME.qy, NAME.qz, NAME.qw`` [-] (3D), ``NAME.vx ...`` [m/s],
    ``NAME.fx ...`` the fluid force [N] (2D [N/m]), ``NAME.tz`` (2D, [N]) or ``NAME.tx, NAME.ty, NAME.tz`` (3D,
    [N m]) the fluid torque about the centre of mass; each column's unit in brackets in the header (``box.fx [N]``).
    Coordinates in wsph's frame: metres, y up (a USD scene's stage turned into it, its ``/World/input``).
    """

    def __init__(self, bodies: Bodies):
        self.bodies = bodies
        self.times: list[float] = []
        self.rows: list[dict] = []

    def record(self, t: float) -> dict:
        row = self.bodies.table()
        self.times.append(float(t))
        self.rows.append(row)
        return row

    def columns(self) -> list[str]:
        return ["time", *self.rows[0]] if self.rows else ["time", *self.bodies.table()]

    def array(self, column: str) -> np.ndarray:
        """The recorded values of one column (``time`` or ``NAME.field``)."""
        if column == "time":
            return np.array(self.times)
        return np.array([row[column] for row in self.rows])

    def unit(self, column: str) -> str:
        """The unit of a column of :meth:`columns` (``[m]``, ``[rad]``, ``[N]``, ...)."""
        field = column.rsplit(".", 1)[-1]
        plane = self.bodies.dim == 2  # per unit depth
        units = {"time": "s", "angle": "rad", "v": "m/s", "f": "N/m" if plane else "N", "t": "N" if plane else "N m",
                 "q": "-"}
        return f"[{units.get(field, units.get(field[0], 'm'))}]"

    def write_csv(self, path) -> None:
        cols = self.columns()
        with open(path, "w") as f:
            f.write(",".join(f"{c} {self.unit(c)}" for c in cols) + "\n")
            for t, row in zip(self.times, self.rows, strict=True):
                f.write(",".join([repr(t)] + [repr(row[c]) for c in cols[1:]]) + "\n")
