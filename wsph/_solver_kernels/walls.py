"""The wall pass: wall particles take the pressure, density and (no-slip) velocity extrapolated from the fluid
around them (Adami, Hu & Adams 2012, JCP 231, 7057), and, with Verlet lists, the record of that fluid.

One thread per wall particle ``w = offset + tid`` (``offset >= n_active``) gathers the fluid particles (grid
group 0) within its support; with open boundaries the inflow buffer's too, not the outflow buffer's (its
pressure lies between the fluid's and the outlet's while a compression leaves, and walls beside it that averaged
it let the fluid into them at the outlet's corners). With a neighbour list, mode ``RECORD`` counts every active
particle within ``(1 + skin) H`` while it gathers and ``wall_record`` (the template's ``ROWS`` mode, the same
tests) then lists them in compressed rows (a particle's kind changes between recordings: the gather checks it);
mode ``LISTED`` loops over those rows (no grid query); each mode is a kernel of its own (:mod:`.pairs`).
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import OUTLET
from ..state import ParticleArrays
from ..terms import adami_wall_pressure, adami_wall_velocity
from .key import GRID, ROWS, Spec, SphParams
from .pairs import WALL_ROWS, Pair, PairPass, create_pair_kernel, support_radius

__all__ = ["create_wall_state", "create_wall_finish", "create_wall_record"]


@wp.struct
class Particle:
    """A particle as the wall pass reads it: position [m], h [m] and 1/h, pressure [Pa], density [kg/m^d], velocity
    [m/s] and (open boundaries) its kind."""

    x: wp.vec3
    h: float
    inv_h: float
    p: float
    rho: float
    v: wp.vec3
    kind: int


@wp.struct
class Sums:
    """A wall particle's kernel-weighted sums of its fluid: ``sum W``, ``sum P W``, ``sum rho W r`` and ``sum W v``."""

    w: float
    p: float
    rho_r: wp.vec3
    v: wp.vec3


def wall_pass(spec: Spec) -> PairPass:
    key = spec.key

    @wp.func(inline=True)
    def particle(params: SphParams, state: ParticleArrays, k: int) -> Particle:
        s = Particle()
        s.x = state.x[k]
        h = state.h[k]
        s.h = h
        s.inv_h = 1.0 / h
        s.p = state.p[k]
        if wp.static(key.continuity):  # the density the force pass sees: predicted to the end of the step
            s.rho = state.rho_pred[k]
        else:
            s.rho = state.rho[k]
        s.v = state.v[k]
        if wp.static(key.open_boundaries):
            s.kind = state.kind[k]
        return s

    @wp.func(inline=True)
    def start(params: SphParams, a: Particle) -> Sums:
        return Sums()

    @wp.func(inline=True)
    def gathered(params: SphParams, a: Particle, b: Particle, r2: float, r: float) -> bool:
        # not the outflow buffer's: it holds a pressure between the fluid's and the outlet's while a compression
        # leaves, and walls beside it that averaged it let the fluid into them (the inflow's is the fluid's own)
        return b.kind != OUTLET

    @wp.func(inline=True)
    def pair(params: SphParams, state: ParticleArrays, a: Particle, b: Particle, g: Pair, d: int, s: Sums) -> Sums:
        s.w = s.w + g.w
        s.p = s.p + b.p * g.w
        s.rho_r = s.rho_r + b.rho * g.w * g.dx
        if wp.static(key.no_slip):
            s.v = s.v + g.w * b.v
        return s

    set_wall = wall_values(spec)

    @wp.func(inline=True)
    def finish(params: SphParams, state: ParticleArrays, i: int, a: Particle, s: Sums):
        if wp.static(spec.backward):  # the sums are used non-linearly: a kernel of their own finishes them
            state.wall_sum_w[i] = wp.vec2(s.w, s.p)
            state.wall_sum_r[i] = s.rho_r
            if wp.static(key.no_slip):
                state.wall_sum_v[i] = s.v
        else:
            set_wall(params, state, i, s)

    return PairPass("wall_state", particle, support_radius, start, pair, finish, values=("w",), rows=WALL_ROWS,
                    fluid_group=True, active_only=True, self_pair=True,
                    accept=gathered if key.open_boundaries else None)


def wall_values(spec: Spec):
    """``(params, state, i, s)``: wall particle i's pressure, density, sound speed and (no-slip) mirrored velocity
    from its sums ``s`` of the fluid (Adami, Hu & Adams 2012)."""
    key, sound_speed, density_of = spec.key, spec.sound_speed, spec.density_of

    @wp.func(inline=True)
    def set_wall(params: SphParams, state: ParticleArrays, i: int, s: Sums):
        pw = float(0.0)
        vw = state.v[i]
        if s.w > 0.0:
            pw = adami_wall_pressure(s.p, s.rho_r, s.w, params.gravity, state.a[i])
            if wp.static(key.no_slip):
                vw = adami_wall_velocity(state.v[i], s.v, s.w)
        state.p[i] = pw
        rw = density_of(pw, params.eos)
        if wp.static(key.continuity):
            state.rho_pred[i] = rw
        else:
            state.rho[i] = rw
        state.c[i] = sound_speed(rw, 0.0, pw, params.eos)
        if wp.static(key.no_slip):
            state.v_wall[i] = vw

    return set_wall


def create_wall_state(spec: Spec, mode: int = GRID):
    """The wall pass's kernel in ``mode``: a thread per wall particle (``offset >= n_active``)."""
    return create_pair_kernel(spec, mode, wall_pass(spec))


def create_wall_finish(spec: Spec):
    """``wall_finish(offset, params, state)``: with adjoints (``spec.backward``), the wall state from the sums the
    wall pass stored (``state.wall_sum_*``), a thread per wall particle (``offset >= n_active``): Warp's adjoint of
    the pass's neighbour loop holds the sums' final values only in their stored arrays."""
    set_wall = wall_values(spec)

    def wall_finish(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        s = Sums()
        sums = state.wall_sum_w[i]
        s.w = sums[0]
        s.p = sums[1]
        s.rho_r = state.wall_sum_r[i]
        if wp.static(spec.key.no_slip):
            s.v = state.wall_sum_v[i]
        set_wall(params, state, i, s)

    return spec.kernel(wall_finish, "wall_finish")


def create_wall_record(spec: Spec):
    """``wall_record``: writes each wall particle's row of its fluid, as the wall pass's ``RECORD`` mode counted it."""
    return create_pair_kernel(spec, ROWS, wall_pass(spec), name="wall_record")
