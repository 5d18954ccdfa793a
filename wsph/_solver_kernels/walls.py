"""The wall pass: wall particles take the pressure, density and (no-slip) velocity extrapolated from the fluid
around them (Adami, Hu & Adams 2012, JCP 231, 7057), and, with Verlet lists, the record of that fluid.

One thread per wall particle ``w = offset + tid`` (``offset >= n_active``) gathers the fluid particles (grid
group 0) within its support; with open boundaries the inflow buffer's too, not the outflow buffer's (its
pressure lies between the fluid's and the outlet's while a compression leaves, and walls beside it that averaged
it let the fluid into them at the outlet's corners). With a neighbour list, mode ``RECORD`` counts every active
particle within ``(1 + skin) H`` while it gathers and ``wall_record`` (:mod:`.lists`) then lists them in compressed
rows (a particle's kind changes between recordings: the gather checks it); mode ``LISTED`` loops over those rows
(no grid query); each mode is a kernel of its own.
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import OUTLET
from ..state import ParticleArrays
from ..terms import adami_wall_pressure, adami_wall_velocity
from .key import GRID, LISTED, MODE_NAMES, RECORD, NeighbourLists, Spec, SphParams

__all__ = ["create_wall_state"]


def create_wall_state(spec: Spec, mode: int = GRID):
    key = spec.key
    W, sep, sound_speed, density_of = spec.w, spec.sep, spec.sound_speed, spec.density_of

    def wall_state(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        i = wp.tid() + offset
        rho = state.rho
        if wp.static(key.continuity):  # the density the force pass sees: predicted to the end of the step
            rho = state.rho_pred
        # the arrays the pair loop reads, taken from their structs once (a field read inside the loop copies the
        # array's header at every pair)
        x = state.x
        p = state.p
        v = state.v
        wall_nbr = lists.wall_nbr
        xi = state.x[i]
        hi = state.h[i]
        radius = params.support * hi
        sum_w = float(0.0)
        sum_p = float(0.0)
        sum_rho_r = wp.vec3(0.0, 0.0, 0.0)
        sum_v = wp.vec3(0.0, 0.0, 0.0)
        reach = radius
        listed = int(0)
        base = int(0)
        if wp.static(mode == RECORD):
            reach = params.list_reach * radius  # as list_record computes it
        if wp.static(mode == LISTED):
            listed = lists.wall_count[i - params.n_active]
            base = lists.wall_start[i - params.n_active]
        query = wp.hash_grid_query(params.grid, xi, reach, 0)  # group 0: the fluid particles only
        j = int(0)
        slot = int(0)
        while True:
            if wp.static(mode == LISTED):
                if slot >= listed:
                    break
                j = wall_nbr[base + slot]
                slot += 1
            elif not wp.hash_grid_query_next(query, j):
                break
            if j < params.n_active:
                dx = sep(xi - x[j], params.per)
                r2 = wp.dot(dx, dx)
                if wp.static(mode == RECORD):  # every particle wall_record lists
                    if r2 <= reach * reach:
                        slot += 1
                gather = r2 <= radius * radius
                if wp.static(key.open_boundaries):  # not the outflow buffer's: it holds a pressure between the
                    if gather:  # fluid's and the outlet's while a compression leaves, and walls beside it that
                        gather = state.kind[j] != OUTLET  # averaged it let the fluid into them (the inflow's is
                if gather:  # the fluid's own)
                    wij = W(wp.sqrt(r2), hi)
                    sum_w += wij
                    sum_p += p[j] * wij
                    sum_rho_r += rho[j] * wij * dx
                    if wp.static(key.no_slip):
                        sum_v += wij * v[j]
        pw = float(0.0)
        vw = state.v[i]
        if sum_w > 0.0:
            pw = adami_wall_pressure(sum_p, sum_rho_r, sum_w, params.gravity, state.a[i])
            if wp.static(key.no_slip):
                vw = adami_wall_velocity(state.v[i], sum_v, sum_w)
        if wp.static(mode == RECORD):
            lists.wall_count[i - params.n_active] = slot
        state.p[i] = pw
        rw = density_of(pw, params.eos)
        rho[i] = rw
        state.c[i] = sound_speed(rw, 0.0, pw, params.eos)
        if wp.static(key.no_slip):
            state.v_wall[i] = vw

    return spec.kernel(wall_state, "wall_state" + MODE_NAMES[mode])
