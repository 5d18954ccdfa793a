"""Open boundaries (:mod:`wsph.open_boundaries`): the buffers' state extrapolated from the fluid, and the
particles that cross the inlet and outlet planes.

``open_state``: one thread per active particle; a buffer particle gathers the fluid's (``FLUID``) pressure and
x-velocity around its mirror image across its plane (a grid query, zeroth-order Shepard interpolation). An inlet
particle (``INLET``) takes that pressure and the inflow velocity ``u(x, t)`` of the configuration (a Warp function
the kernel is specialised on). An outlet particle (``OUTLET``) drifts at the x-velocity it crossed with plus the
change since of the flow's estimate at its point (``ParticleState.drift`` keeps both from its crossing) and holds
the outlet pressure (a pressure outlet), or with the characteristic outlet takes the pressure and velocity of the
outgoing characteristic alone (below).
``open_transfer``: one thread, in index order, so the new particles' slots and ids do not depend on the thread
count; it also measures the outlet section's velocity perturbation that the characteristic outlet reads.

The characteristic (non-reflecting) outlet, after Lastiwka, Basa & Quinlan (2009, IJNMF 61, 709) and Negi,
Ramachandran & Haftu (2020, CMAME 367, 113119): of the linearised Euler equations' characteristic variables about
the reference state (``p_ref`` the outlet pressure, ``u_ref`` the mean flow), ``J2 = rho c (u - u_ref) + (p -
p_ref)`` runs out through the outlet at ``u + c`` and ``J3 = -rho c (u - u_ref) + (p - p_ref)`` would run in at
``u - c``. The outlet takes J2 from the fluid and sets J3 = 0 (no incoming wave): its pressure is ``p_ref + J2 /
2`` and its x-velocity perturbation ``J2 / (2 rho c)``, so an outgoing plane wave (``p' = rho c u'``) passes with
its own pressure and velocity, and a steady state relaxes to ``p_ref``. J2's pressure is the fluid's at each
buffer particle's mirror point; its velocity perturbation the outlet section's (the fluid within a buffer length
of the plane, volume-weighted by ``4 s (1 - s)`` across it, its x-velocity less the inflow's at the same y, z)
less that perturbation's exponential average over ``SphParams.outlet_relax`` (the mean flow, whatever the
outflow's profile): the plane acoustic wave's. A buffer particle drifts along the channel at the x-velocity it
crossed with plus the change since of the flow's estimate at its point (the inflow's x-velocity there plus the
fluid's departure from it at its mirror point), less the section's perturbation (at least half its crossing
velocity; :mod:`wsph.open_boundaries`). Measured on a sound pulse
(``tests/test_open_boundaries.py``): +8.7% reflected (in phase), against -34% (inverted) from a pressure outlet.
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import DEAD, FLUID, INLET, OUTLET
from ..state import ParticleArrays
from ..terms import mirror_across, parked_position
from .key import Spec, SphParams

__all__ = ["create_open_state", "create_open_transfer"]


@wp.func
def outlet_drift(drift: wp.vec3, u_mirror: float, wave: float) -> float:
    """An outlet particle's drift along the channel [m/s]: the x-velocity it crossed with, ``drift[0]``, plus the
    change since of the flow's estimate at its point (``u_mirror`` now, ``drift[1]`` then: the inflow's x-velocity
    there plus the fluid's departure from it at the mirror point), less the outlet section's wave (0 at a
    pressure outlet); at least half its crossing velocity (a slow particle by a wall leaves; the buffer drains
    where the flow turns back)."""
    return wp.max(drift[0] + u_mirror - drift[1] - wave, 0.5 * drift[0])


@wp.func
def section_perturbation(outlet: wp.array(dtype=wp.float64)) -> float:
    """The outlet section's velocity perturbation [m/s] at the last transfer (0 before the first): its mean
    x-velocity less the inflow's, less that difference's slow average: the plane acoustic wave's velocity."""
    return float(outlet[0])


def create_open_state(spec: Spec, inflow):
    key = spec.key
    W, sound_speed, density_of = spec.w, spec.sound_speed, spec.density_of

    @wp.func
    def mirror_fluid(params: SphParams, state: ParticleArrays, rho: wp.array(dtype=float),
                     xm: wp.vec3, hi: float, t: float) -> wp.vec3:
        """``(sum W m / rho, pressure [Pa], x-velocity less the inflow's [m/s])`` of the fluid around the mirror
        point ``xm`` of a buffer particle, Shepard-interpolated (weight 0: no fluid there), each fluid particle's
        velocity less the inflow's at its own point at time ``t``. By a wall the support's truncation biases an
        interpolated velocity (the profile's mean over it, not its value: +53% on the first row of a parabola);
        the departure from the inflow's profile has little of it where the flow is like the inflow (a ramped
        start), and an outlet particle's drift takes only its change since the crossing. A first-order
        extrapolation (the kernel-corrected value and gradient, Liu & Liu 2006) of the outlet's pressure reflects
        no less (a pulse's 8%) and makes the channel noisier (velocity error 0.93% against 0.45%)."""
        radius = params.support * hi
        s = wp.vec3()
        query = wp.hash_grid_query(params.grid, xm, radius, 0)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j < params.n_active:
                if state.kind[j] == FLUID:
                    d = xm - state.x[j]
                    r2 = wp.dot(d, d)
                    if r2 <= radius * radius:
                        wv = W(wp.sqrt(r2), hi) * state.m[j] / rho[j]
                        s += wp.vec3(wv, wv * state.p[j], wv * (state.v_pred[j][0] - inflow(state.x[j], t)[0]))
        if s[0] > 0.0:
            return wp.vec3(s[0], s[1] / s[0], s[2] / s[0])
        return s

    def open_state(offset: int, params: SphParams, t: float, state: ParticleArrays,
                   outlet: wp.array(dtype=wp.float64)):
        # outlet = the characteristic outlet's section perturbation (open_transfer's)
        i = wp.tid() + offset
        kind = state.kind[i]
        if kind != OUTLET and kind != INLET:
            return
        x = state.x
        rho = state.rho
        if wp.static(key.continuity):
            rho = state.rho_pred
        vi = state.v[i]
        pi = params.outlet_pressure
        if kind == OUTLET:
            s = mirror_fluid(params, state, rho, mirror_across(x[i], params.outlet_x), state.h[i], t)
            if s[0] > 0.0:  # it drifts along the channel at the x-velocity it crossed with (each height its own,
                u = inflow(x[i], t)[0] + s[2]  # so a steady profile leaves as it came) plus the change since of
                drift = state.drift[i]  # the flow's estimate here (the buffer follows the flow as it changes)
                if drift[2] == 0.0:  # just crossed (or the start): the reference now
                    drift = wp.vec3(vi[0], u, 1.0)
                    state.drift[i] = drift
                wave = float(0.0)  # less the outlet section's wave; the buffer's walls do not act on it
                if wp.static(key.outlet_characteristic):
                    wave = section_perturbation(outlet)
                vi = wp.vec3(outlet_drift(drift, u, wave), 0.0, 0.0)
                state.v[i] = vi
                if wp.static(key.outlet_characteristic):
                    ro = density_of(params.outlet_pressure, params.eos)
                    impedance = ro * sound_speed(ro, 0.0, params.outlet_pressure, params.eos)
                    j2 = impedance * section_perturbation(outlet) + s[1] - params.outlet_pressure
                    pi = params.outlet_pressure + 0.5 * j2
                    vi = vi + wp.vec3(0.5 * j2 / impedance, 0.0, 0.0)
        else:
            s = mirror_fluid(params, state, rho, mirror_across(x[i], params.inlet_x), state.h[i], t)
            pi = state.p[i]
            if s[0] > 0.0:
                pi = s[1]
            vi = inflow(x[i], t)
            state.v[i] = vi
        ri = density_of(pi, params.eos)
        state.v_pred[i] = vi  # what the pair passes see; an outlet particle drifts at its own velocity
        state.p[i] = pi
        state.rho[i] = ri
        if wp.static(key.continuity):
            state.rho_pred[i] = ri
        state.c[i] = sound_speed(ri, 0.0, pi, params.eos)

    fn_name = f"open_state_{inflow.key}" if hasattr(inflow, "key") else "open_state"
    return spec.kernel(open_state, fn_name)


def create_open_transfer(spec: Spec, inflow):
    key = spec.key

    def open_transfer(params: SphParams, t: float, dt: float, state: ParticleArrays, ids: wp.array(dtype=wp.int32),
                      free: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32),
                      flow: wp.array(dtype=wp.float64), outlet: wp.array(dtype=wp.float64)):
        # count = (free slots, next id, particles created, 1 if an inflow found no slot); flow = (mass in, out),
        # each net of what flowed back (fluid that leaves the far end of the inlet buffer, an outlet particle that
        # returns);
        # outlet = (the outlet section's velocity perturbation, its mean velocity's slow average, 1 once set)
        created = int(0)
        volume = wp.float64(0.0)
        flux = wp.float64(0.0)
        for i in range(params.n_active):
            kind = state.kind[i]
            xi = state.x[i]
            if wp.static(key.outlet_characteristic):  # the section: the fluid within a buffer of the plane,
                if kind == FLUID and xi[0] >= params.outlet_x - params.buffer_length and xi[0] < params.outlet_x:
                    # weighted 4 s (1 - s) across it (a particle enters and leaves it smoothly), its velocity
                    # less the inflow's at the same y, z (a particle's own profile is no perturbation)
                    f = (xi[0] - params.outlet_x + params.buffer_length) / params.buffer_length
                    vol = 4.0 * f * (1.0 - f) * state.m[i] / state.rho[i]
                    volume += wp.float64(vol)
                    flux += wp.float64(vol * (state.v[i][0] - inflow(xi, t)[0]))
            if kind == INLET and xi[0] >= params.inlet_x:
                state.kind[i] = FLUID
                flow[0] = flow[0] + wp.float64(state.m[i])
                top = count[0]
                if top == 0:
                    count[3] = 1
                else:
                    k = free[top - 1]
                    count[0] = top - 1
                    state.x[k] = xi - wp.vec3(params.buffer_length, 0.0, 0.0)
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
                    if wp.static(key.shifting_continuity):
                        state.v_shift[k] = wp.vec3(0.0, 0.0, 0.0)
                    state.kind[k] = INLET
                    ids[k] = count[1]
                    count[1] = count[1] + 1
                    created += 1
            elif kind == FLUID and xi[0] >= params.outlet_x:
                state.kind[i] = OUTLET
                state.v[i] = wp.vec3(state.v[i][0], 0.0, 0.0)  # its crossing velocity, for open_state to keep
                state.drift[i] = wp.vec3(0.0, 0.0, 0.0)  # with its mirror point's (not yet set)
                flow[1] = flow[1] + wp.float64(state.m[i])
            elif kind == OUTLET and xi[0] < params.outlet_x:  # flowed back into the domain
                state.kind[i] = FLUID
                flow[1] = flow[1] - wp.float64(state.m[i])
            elif (kind == OUTLET and xi[0] >= params.outlet_x + params.buffer_length) or (
                    (kind == FLUID or kind == INLET) and xi[0] < params.inlet_x - params.buffer_length):
                # left the buffers (an inlet particle behind its buffer: the inflow turned back): a free slot
                if kind == FLUID:  # fluid that flowed back out through the inlet: the net inflow is less by it
                    flow[0] = flow[0] - wp.float64(state.m[i])
                state.kind[i] = DEAD
                state.x[i] = parked_position(params.park_origin, params.park_step, i)
                state.v[i] = wp.vec3(0.0, 0.0, 0.0)
                state.v_pred[i] = wp.vec3(0.0, 0.0, 0.0)
                state.a[i] = wp.vec3(0.0, 0.0, 0.0)
                free[count[0]] = i
                count[0] = count[0] + 1
        count[2] = created
        if wp.static(key.outlet_characteristic):
            if volume > wp.float64(0.0):
                mean = flux / volume
                slow = mean
                if outlet[2] > wp.float64(0.0):  # an exponential average over params.outlet_relax seconds
                    slow = outlet[1] + wp.min(wp.float64(dt / params.outlet_relax), wp.float64(1.0)) * (mean -
                                                                                                       outlet[1])
                outlet[0] = mean - slow
                outlet[1] = slow
                outlet[2] = wp.float64(1.0)

    fn_name = f"open_transfer_{inflow.key}" if hasattr(inflow, "key") else "open_transfer"
    return spec.kernel(open_transfer, fn_name)
