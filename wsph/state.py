"""Per-particle state: one documented Warp array (``wp.array``) per quantity.

The first ``n_active`` particles evolve; the remaining ``n_fixed`` (ghosts that
keep a far-field state, or wall particles) move with their given velocity and
keep their density, smoothing length, pressure and sound speed.  Arrays of
physics a configuration does not model (internal energy without an energy
equation, viscosity switches without a switch) have length 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import warp as wp

__all__ = ["ParticleState"]

# always allocated, length n
CORE = ("x", "v", "a", "v_pred", "m", "rho", "h", "omega", "p", "c", "dt_p", "ids")
# allocated by name (length n) where a term needs them (wsph.terms.OPTIONS), else length 0: name -> dtype
OPTIONAL = {"u": float, "u_pred": float, "du": float, "alpha": float, "div_v": float, "curl_v": float,
            "drho": float, "rho_pred": float, "v_wall": wp.vec3, "grad_c": wp.vec3, "v_shift": wp.vec3,
            "body": wp.int32, "x_body": wp.vec3, "f_wall": wp.vec3, "f_shear": wp.vec3,
            "force_scale": wp.vec2, "kind": wp.int32,
            "drift": wp.vec3, "v_sig": float, "grad_rho": wp.vec3, "renorm": wp.mat33,
            "wall_sum_w": wp.vec2, "wall_sum_r": wp.vec3, "wall_sum_v": wp.vec3, "a_laminar": wp.vec3}
PER_PARTICLE = CORE + tuple(OPTIONAL)
ENERGY_ARRAYS = ("u", "u_pred", "du")


@wp.struct
class ParticleArrays:
    """Every array of a :class:`ParticleState`, as one kernel argument (fields as documented there)."""

    x: wp.array(dtype=wp.vec3)
    v: wp.array(dtype=wp.vec3)
    a: wp.array(dtype=wp.vec3)
    v_pred: wp.array(dtype=wp.vec3)
    m: wp.array(dtype=float)
    rho: wp.array(dtype=float)
    h: wp.array(dtype=float)
    omega: wp.array(dtype=float)
    p: wp.array(dtype=float)
    c: wp.array(dtype=float)
    dt_p: wp.array(dtype=float)
    u: wp.array(dtype=float)
    u_pred: wp.array(dtype=float)
    du: wp.array(dtype=float)
    alpha: wp.array(dtype=float)
    div_v: wp.array(dtype=float)
    curl_v: wp.array(dtype=float)
    drho: wp.array(dtype=float)
    rho_pred: wp.array(dtype=float)
    v_wall: wp.array(dtype=wp.vec3)
    grad_c: wp.array(dtype=wp.vec3)
    v_shift: wp.array(dtype=wp.vec3)
    body: wp.array(dtype=wp.int32)
    x_body: wp.array(dtype=wp.vec3)
    f_wall: wp.array(dtype=wp.vec3)
    f_shear: wp.array(dtype=wp.vec3)
    force_scale: wp.array(dtype=wp.vec2)
    kind: wp.array(dtype=wp.int32)
    drift: wp.array(dtype=wp.vec3)
    v_sig: wp.array(dtype=float)
    grad_rho: wp.array(dtype=wp.vec3)
    renorm: wp.array(dtype=wp.mat33)
    wall_sum_w: wp.array(dtype=wp.vec2)
    wall_sum_r: wp.array(dtype=wp.vec3)
    wall_sum_v: wp.array(dtype=wp.vec3)
    a_laminar: wp.array(dtype=wp.vec3)


@wp.kernel(enable_backward=False)
def _gather(src: wp.array(dtype=Any), order: wp.array(dtype=wp.int32), dst: wp.array(dtype=Any)):
    i = wp.tid()
    dst[i] = src[order[i]]


def _finite(name, arr):
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or Inf)")
    return arr


class ParticleState:
    """Arrays of a particle set, all on one device.

    Order: a :class:`~wsph.solver.Solver` reorders every per-particle array by grid cell (memory locality) when
    it is built and every ``config.sort_every`` steps after (:meth:`~wsph.solver.Solver.sort`; the active
    particles among themselves, the fixed ones among themselves), so index i is not the same particle from one
    sort to the next, and ``x.numpy()`` as it stands comes in no fixed order. ``ids`` follows each particle: it
    is the particle's name. :meth:`in_id_order` gives a field in id order (:meth:`id_order` the indices), the
    order :class:`wsph.frames.StageWriter` writes in.

    Attributes:
        x: positions [m], shape (n,), wp.vec3 (unused components 0 in 1D/2D).
        v: velocities [m/s], (n,), wp.vec3.
        a: accelerations [m/s^2], (n,), wp.vec3.
        m: masses [kg] (per unit length/area in 1D/2D), (n,), float32.
        rho: densities [kg/m^dim], (n,), float32.
        h: smoothing lengths [m] (the kernel scale; support radius for compact kernels), (n,), float32.
        omega: grad-h correction Omega = 1 - dh/drho sum dW/dh [-], (n,), float32 (1 with fixed h).
        p: pressures [Pa], (n,), float32.
        c: sound speeds [m/s], (n,), float32.
        u: specific internal energies [J/kg], (n,) with an energy equation, else (0,).
        du: du/dt [W/kg], like ``u``.
        alpha: artificial viscosity parameters [-], (n,) with a switch, else (0,).
        div_v: velocity divergence [1/s], (n,) where a switch or limiter needs it, else (0,).
        curl_v: ``|curl v|`` [1/s], like ``div_v`` but only with the Balsara limiter.
        v_pred, u_pred: velocities and energies predicted to the end of the step for the force pass.
        drho, rho_pred: drho/dt [kg/m^dim/s] and the predicted density, with the continuity equation, else (0,).
        v_wall: mirrored wall velocities [m/s] (Adami et al. 2012), with no-slip walls, else (0,).
        grad_c: gradient of the particle concentration [1/m], with particle shifting, else (0,).
        v_shift: the shifting velocity of the last drift [m/s] (the particle moved at ``v + v_shift``; 0 for
            walls and for buffers that drifted as buffers), with ``shift_continuity``, else (0,).
        body, x_body: with rigid bodies (:mod:`wsph.bodies`), the body a wall particle belongs to (-1: none) and
            its position in the body frame [m] (relative to the centre of mass), else (0,).
        f_wall: with rigid bodies, the fluid's force on each wall particle of a body [N] (2D [N/m]), else (0,).
        f_shear: with rigid bodies, the laminar viscosity's part of ``f_wall`` [N] (2D [N/m]), else (0,).
        force_scale: with rigid bodies, the factors a fluid particle's pressure and laminar pair sums were
            scaled by (the moment corrections; 1 without), so the walls' reactions match, else (0,).
        kind: with open boundaries (:mod:`wsph.open_boundaries`), what each active particle is: fluid, inflow or
            outflow buffer, or a free slot (``FLUID``, ``INLET``, ``OUTLET``, ``DEAD``), else (0,).
        drift: with open boundaries, an outflow buffer particle's x-velocity as it crossed the outlet plane [m/s],
            the flow's estimate there then (the inflow's x-velocity plus the fluid's departure from it at its
            mirror point) [m/s], and 1 once those are set (0: just
            crossed), from which it drifts (:mod:`wsph.open_boundaries`), else (0,).
        v_sig: with half neighbour lists, the largest signal velocity of each fluid particle's pairs [m/s] (the
            force pass gathers it from both sides of a pair; the solver allocates it), else (0,).
        grad_rho, renorm: with delta-SPH's renormalised gradients, each active particle's renormalised density
            gradient [kg/m^(d+1)] and the renormalisation matrix it was solved with [-]
            (:mod:`wsph._solver_kernels.density_gradient`), else (0,).
        wall_sum_w, wall_sum_r, wall_sum_v: in a taped run (:mod:`wsph.gradients`), each wall particle's sums of
            its fluid, ``(sum W, sum P W)`` [1/m^d, Pa/m^d], ``sum rho W r_wf`` [kg/m^(2d-1)] and ``sum W v``
            [1/(m^(d-1) s)], which the wall pass stores for a kernel of its own to finish, else (0,).
        a_laminar: in a taped run with laminar viscosity, each fluid particle's laminar acceleration [m/s^2] (the
            part of ``a`` proportional to ``nu``, which gives d loss / d nu), else (0,).
        dt_p: per-particle stable time step [s], (n,).
        ids: stable particle ids, (n,), int32.
        arrays: all of the above as one :class:`ParticleArrays` struct (what the solver's kernels take).
        bodies: the rigid bodies among the fixed particles (:class:`wsph.bodies.Bodies`, set by its
            :meth:`~wsph.bodies.Bodies.attach`), or None.
        open: with open boundaries, their bookkeeping (:class:`wsph.open_boundaries.OpenFlow`, set by the
            solver), or None.

    Args:
        positions, velocities: (n, 3) [m], [m/s]; masses, densities, smoothing_lengths: (n,) or scalars.
        internal_energy: (n,) [J/kg] for an energy equation (allocates ``u``, ``u_pred``, ``du``), or None.
        n_fixed: the last ``n_fixed`` particles are fixed (ghosts or walls).
        arrays: names of the optional arrays to allocate (keys of :data:`OPTIONAL`); :meth:`for_config` picks
            those a configuration's terms need.
        alpha0: initial viscosity parameter of the ``alpha`` array.
        device: Warp device.
    """

    def __init__(
        self,
        positions,
        velocities,
        masses,
        densities,
        smoothing_lengths,
        internal_energy=None,
        n_fixed: int = 0,
        arrays=(),
        alpha0: float = 1.0,
        device=None,
    ):
        x = _finite("positions", np.asarray(positions, dtype=np.float32))
        n = x.shape[0]
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {x.shape}")
        if n == 0:
            raise ValueError("the particle set is empty")
        if not (0 <= n_fixed < n):
            raise ValueError(f"n_fixed must be in [0, {n - 1}], got {n_fixed}")

        def per_particle(name, values, shape=()):
            arr = np.asarray(values, dtype=np.float32)
            if arr.ndim == 0:
                arr = np.full((n, *shape), arr, dtype=np.float32)
            if arr.shape != (n, *shape):
                raise ValueError(f"{name} must have shape {(n, *shape)}, got {arr.shape}")
            return _finite(name, arr)

        vel = per_particle("velocities", velocities, (3,))
        m = per_particle("masses", masses)
        rho = per_particle("densities", densities)
        h = per_particle("smoothing_lengths", smoothing_lengths)
        for name, arr in (("masses", m), ("densities", rho), ("smoothing_lengths", h)):
            if np.any(arr <= 0.0):
                raise ValueError(f"{name} must be positive")
        self.device = wp.get_device(device)
        self.n = n
        self.n_fixed = int(n_fixed)
        self.n_active = n - self.n_fixed
        d = self.device

        def arr(values, dtype=float):
            return wp.array(values, dtype=dtype, device=d)

        def empty(dtype=float):
            return wp.zeros(0, dtype=dtype, device=d)

        self.x = arr(x, wp.vec3)
        self.v = arr(vel, wp.vec3)
        self.a = wp.zeros(n, dtype=wp.vec3, device=d)
        self.v_pred = arr(vel, wp.vec3)
        self.m = arr(m)
        self.rho = arr(rho)
        self.h = arr(h)
        self.omega = wp.ones(n, dtype=float, device=d)
        self.p = wp.zeros(n, dtype=float, device=d)
        self.c = wp.zeros(n, dtype=float, device=d)
        self.dt_p = wp.zeros(n, dtype=float, device=d)
        wanted = set(arrays)
        unknown = sorted(wanted - set(OPTIONAL))
        if unknown:
            raise ValueError(f"arrays: unknown name {unknown[0]!r}; the optional arrays are {', '.join(OPTIONAL)}")
        initial = {"alpha": float(alpha0), "rho_pred": rho, "body": -1}
        if internal_energy is not None:
            u = per_particle("internal_energy", internal_energy)
            if np.any(u < 0.0):
                raise ValueError("internal_energy must be non-negative")
            initial["u"] = initial["u_pred"] = u
            wanted |= set(ENERGY_ARRAYS)
        elif wanted & set(ENERGY_ARRAYS):
            raise ValueError("internal_energy is needed for the energy equation's arrays (u, u_pred, du)")
        for name, dtype in OPTIONAL.items():
            if name not in wanted:
                setattr(self, name, empty(dtype))
            elif isinstance(initial.get(name), (float, int)):
                setattr(self, name, wp.full(n, initial[name], dtype=dtype, device=d))
            elif name in initial:
                setattr(self, name, arr(initial[name], dtype))
            else:
                setattr(self, name, wp.zeros(n, dtype=dtype, device=d))
        self.ids = wp.array(np.arange(n, dtype=np.int32), dtype=wp.int32, device=d)
        self.bodies = None
        self.open = None
        self.arrays = ParticleArrays()
        for name in ParticleArrays.vars:
            setattr(self.arrays, name, getattr(self, name))

    def __setattr__(self, name, value):
        # an array assigned to the state is the one its kernels' struct passes too
        object.__setattr__(self, name, value)
        if name in ParticleArrays.vars and "arrays" in self.__dict__:
            setattr(self.arrays, name, value)

    @classmethod
    def for_config(cls, config, positions, velocities, masses, densities, *, internal_energy=None, n_fixed=0,
                   smoothing_lengths=None, device=None):
        """A state carrying exactly the arrays the terms of ``config`` need (:data:`wsph.terms.OPTIONS`).

        ``smoothing_lengths`` [m] default to ``config.smoothing_length(masses, densities)``.
        """
        from .terms import OPTIONS, resolve

        on = resolve(config)
        needed = tuple(dict.fromkeys(name for o in OPTIONS if on[o.flag] for name in o.arrays
                                     if name not in ENERGY_ARRAYS))
        h = config.smoothing_length(masses, densities) if smoothing_lengths is None else smoothing_lengths
        return cls(positions, velocities, masses, densities, h, internal_energy=internal_energy, n_fixed=n_fixed,
                   arrays=needed, alpha0=config.alpha, device=device)

    def permute(self, order: wp.array) -> None:
        """Reorder every per-particle array: new particle k is old particle ``order[k]``.

        ``order`` must map the active particles among themselves and the fixed ones among themselves.
        """
        scratch = {}
        for name in PER_PARTICLE:
            arr = getattr(self, name)
            if arr.shape[0] != self.n:
                continue
            key = arr.dtype
            if key not in scratch:
                scratch[key] = wp.empty(self.n, dtype=arr.dtype, device=self.device)
            tmp = scratch[key]
            wp.launch(_gather, self.n, inputs=[arr, order, tmp], device=self.device)
            wp.copy(arr, tmp)

    @property
    def has_energy(self) -> bool:
        return self.u.shape[0] > 0

    def numpy(self, name: str, active_only: bool = True) -> np.ndarray:
        """A copy of array ``name`` on the host (the active particles only by default)."""
        values = getattr(self, name).numpy()
        return values[: self.n_active] if active_only and values.shape[0] == self.n else values

    def id_order(self, where=None) -> np.ndarray:
        """Indices of the particles (all, or those where the boolean (n,) mask ``where`` holds) in the order of
        their ``ids``: ``state.x.numpy()[state.id_order()]`` are the positions in id order (class docstring)."""
        if where is not None and np.shape(where) != (self.n,):
            raise ValueError(f"where must be a boolean mask of shape ({self.n},), got shape {np.shape(where)}")
        index = np.arange(self.n) if where is None else np.flatnonzero(np.asarray(where, dtype=bool))
        return index[np.argsort(self.ids.numpy()[index], kind="stable")]

    def in_id_order(self, name: str, active_only: bool = True) -> np.ndarray:
        """A host copy of per-particle array ``name`` (e.g. ``"x"``, ``"rho"``) in the order of ``ids``, unchanged
        by the solver's re-sorts (class docstring): the active particles only by default (with open
        boundaries they include the buffers and the free slots, ``kind``), else every particle.

        Raises:
            ValueError: for a name that is no per-particle array of this state (an optional array of length 0).
        """
        if name not in PER_PARTICLE or getattr(self, name).shape[0] != self.n:
            raise ValueError(f"{name!r} is no per-particle array of this state; those of length n are "
                             f"{', '.join(k for k in PER_PARTICLE if getattr(self, k).shape[0] == self.n)}")
        order = self.id_order(np.arange(self.n) < self.n_active if active_only else None)
        return getattr(self, name).numpy()[order]
