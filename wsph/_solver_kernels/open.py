"""Open boundaries (:mod:`wsph.open_boundaries`): the buffers' state extrapolated from the fluid, and the
particles that cross the inlet and outlet planes.

``open_state``: one thread per active particle; an inlet particle (``INLET``) gathers the fluid (``FLUID``)
around its mirror image across the inlet plane (a grid query), takes the extrapolated pressure and the inflow
velocity ``u(x, t)`` of the configuration (a Warp function the kernel is specialised on); an outlet particle
(``OUTLET``) keeps the velocity it crossed with and takes the outlet pressure. ``open_transfer``: one thread,
in index order, so the new particles' slots and ids do not depend on the thread count.
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import DEAD, FLUID, INLET, OUTLET
from ..state import ParticleArrays
from ..terms import mirror_across, parked_position
from .key import Spec, SphParams

__all__ = ["create_open_state", "create_open_transfer"]


def create_open_state(spec: Spec, inflow):
    key = spec.key
    W, sound_speed, density_of = spec.w, spec.sound_speed, spec.density_of

    def open_state(offset: int, params: SphParams, t: float, state: ParticleArrays):
        i = wp.tid() + offset
        kind = state.kind[i]
        if kind == OUTLET:
            state.v_pred[i] = state.v[i]
            state.p[i] = params.p_outlet
            ro = density_of(params.p_outlet, params.eos)
            state.rho[i] = ro
            if wp.static(key.continuity):
                state.rho_pred[i] = ro
            state.c[i] = sound_speed(ro, 0.0, params.p_outlet, params.eos)
            return
        if kind != INLET:
            return
        x = state.x
        p = state.p
        m = state.m
        rho = state.rho
        if wp.static(key.continuity):
            rho = state.rho_pred
        xm = mirror_across(x[i], params.inlet_x)
        hi = state.h[i]
        radius = params.support * hi
        sum_w = float(0.0)
        sum_p = float(0.0)
        query = wp.hash_grid_query(params.grid, xm, radius, 0)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j < params.n_active:
                if state.kind[j] == FLUID:
                    d = xm - x[j]
                    r2 = wp.dot(d, d)
                    if r2 <= radius * radius:
                        wv = W(wp.sqrt(r2), hi) * m[j] / rho[j]
                        sum_w += wv
                        sum_p += wv * p[j]
        pi = p[i]
        if sum_w > 0.0:
            pi = sum_p / sum_w
        vi = inflow(x[i], t)
        ri = density_of(pi, params.eos)
        state.v[i] = vi
        state.v_pred[i] = vi
        state.p[i] = pi
        rho[i] = ri
        if wp.static(key.continuity):
            state.rho[i] = ri
        state.c[i] = sound_speed(ri, 0.0, pi, params.eos)

    fn_name = f"open_state_{inflow.key}" if hasattr(inflow, "key") else "open_state"
    return spec.kernel(open_state, fn_name)


def create_open_transfer(spec: Spec):
    key = spec.key

    def open_transfer(params: SphParams, state: ParticleArrays, ids: wp.array(dtype=wp.int32),
                      free: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32),
                      flow: wp.array(dtype=wp.float64)):
        # count = (free slots, next id, particles created, 1 if an inflow found no slot); flow = (mass in, out)
        created = int(0)
        for i in range(params.n_active):
            kind = state.kind[i]
            xi = state.x[i]
            if kind == INLET and xi[0] >= params.inlet_x:
                state.kind[i] = FLUID
                flow[0] = flow[0] + wp.float64(state.m[i])
                top = count[0]
                if top == 0:
                    count[3] = 1
                else:
                    k = free[top - 1]
                    count[0] = top - 1
                    state.x[k] = xi - wp.vec3(params.buffer, 0.0, 0.0)
                    state.v[k] = state.v[i]
                    state.v_pred[k] = state.v[i]
                    state.a[k] = wp.vec3(0.0, 0.0, 0.0)
                    state.m[k] = state.m[i]
                    state.rho[k] = state.rho[i]
                    state.h[k] = state.h[i]
                    state.omega[k] = state.omega[i]
                    state.p[k] = state.p[i]
                    state.c[k] = state.c[i]
                    state.dt_p[k] = state.dt_p[i]
                    if wp.static(key.continuity):
                        state.rho_pred[k] = state.rho_pred[i]
                        state.drho[k] = 0.0
                    if wp.static(key.shifting):
                        state.grad_c[k] = wp.vec3(0.0, 0.0, 0.0)
                    state.kind[k] = INLET
                    ids[k] = count[1]
                    count[1] = count[1] + 1
                    created += 1
            elif kind == FLUID and xi[0] >= params.outlet_x:
                state.kind[i] = OUTLET
                flow[1] = flow[1] + wp.float64(state.m[i])
            elif kind == OUTLET and xi[0] < params.outlet_x:  # flowed back into the domain
                state.kind[i] = FLUID
                flow[1] = flow[1] - wp.float64(state.m[i])
            elif (kind == OUTLET and xi[0] >= params.outlet_x + params.buffer) or (
                    kind == FLUID and xi[0] < params.inlet_x - params.buffer):  # left the buffers: a free slot
                state.kind[i] = DEAD
                state.x[i] = parked_position(params.grave, params.grave_step, i)
                state.v[i] = wp.vec3(0.0, 0.0, 0.0)
                state.v_pred[i] = wp.vec3(0.0, 0.0, 0.0)
                state.a[i] = wp.vec3(0.0, 0.0, 0.0)
                free[count[0]] = i
                count[0] = count[0] + 1
        count[2] = created

    return spec.kernel(open_transfer, "open_transfer")
