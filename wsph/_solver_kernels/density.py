"""The density pass (summation, with the grad-h iteration for adaptive h) and the per-particle EOS pass.

Density by summation ``rho_a = sum_b m_b W_ab(h_a)``; with adaptive h, ``h_a = eta (m_a/rho_a)^(1/d)`` solved with
it by Newton-Raphson and ``Omega_a`` from ``sum_b m_b dW_ab/dh`` (Price 2012, JCP 231, 759). Where a viscosity
switch or limiter needs them, the same loop sums ``div v`` and ``|curl v|``
(``-(1/(Omega_a rho_a)) sum_b m_b v_ab . grad_a W_ab``, and the cross product).
"""

from __future__ import annotations

import warp as wp

from ..state import ParticleArrays
from ..terms import dw_dh, grad_h_omega, grad_h_update
from .key import Spec, SphParams

__all__ = ["create_density", "create_equation_of_state", "MAX_H_ITERATIONS"]

MAX_H_ITERATIONS = 30


def create_density(spec: Spec):
    """Density summation (with adaptive h, the grad-h iteration), the velocity divergence and curl the switch and
    limiter need, and the equation of state at the new density, in one pass."""
    key, pressure, sound_speed = spec.key, spec.pressure, spec.sound_speed
    W, DWDR, sep, DIM = spec.w, spec.dwdr, spec.sep, spec.dim
    need_div = key.switch or key.balsara

    def density(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        # the arrays the pair loop reads, taken from their structs once (a field read inside the loop copies the
        # array's header at every pair)
        x = state.x
        m = state.m
        v_pred = state.v_pred
        xi = state.x[i]
        vi = state.v_pred[i]
        hi = state.h[i]
        rho_s = float(0.0)
        drho_dh = float(0.0)
        sum_div = float(0.0)
        sum_curl = wp.vec3(0.0, 0.0, 0.0)
        iterations = int(1)
        if wp.static(key.adaptive_h):
            iterations = MAX_H_ITERATIONS
        for it in range(iterations):
            radius = params.support * hi
            rho_s = float(0.0)
            drho_dh = float(0.0)
            sum_div = float(0.0)
            sum_curl = wp.vec3(0.0, 0.0, 0.0)
            query = wp.hash_grid_query(params.grid, xi, radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):
                dx = sep(xi - x[j], params.per)
                r2 = wp.dot(dx, dx)
                if r2 <= radius * radius:
                    r = wp.sqrt(r2)
                    mj = m[j]
                    wij = W(r, hi)
                    rho_s += mj * wij
                    if wp.static(key.adaptive_h or need_div):
                        fij = DWDR(r, hi)
                        if wp.static(key.adaptive_h):
                            drho_dh += mj * dw_dh(wij, fij, r, hi, DIM)
                        if wp.static(need_div):
                            if r > 0.0:
                                g = dx * (fij / r)
                                vij = vi - v_pred[j]
                                sum_div += mj * wp.dot(vij, g)
                                sum_curl += mj * wp.cross(vij, g)
            if wp.static(key.adaptive_h):
                h_new = grad_h_update(state.m[i], hi, rho_s, drho_dh, params.h_factor, DIM, params.h_max)
                if wp.abs(h_new - hi) < params.h_tolerance * hi:
                    break
                if it < iterations - 1:
                    hi = h_new
        om = float(1.0)
        if wp.static(key.adaptive_h):
            om = grad_h_omega(hi, rho_s, drho_dh, DIM)
        state.h[i] = hi
        state.rho[i] = rho_s
        state.omega[i] = om
        ui = float(0.0)
        if wp.static(key.energy):
            ui = state.u_pred[i]
        pi = pressure(rho_s, ui, params.eos)
        state.p[i] = pi
        state.c[i] = sound_speed(rho_s, ui, pi, params.eos)
        if wp.static(need_div):
            scale = -1.0 / (om * rho_s)
            state.div_v[i] = scale * sum_div
            if wp.static(key.balsara):
                state.curl_v[i] = wp.length(scale * sum_curl)

    return spec.kernel(density, "density")


def create_equation_of_state(spec: Spec):
    """``(rho, u) -> (P, c)`` per particle, at the density and energy the force pass sees."""
    key, pressure, sound_speed = spec.key, spec.pressure, spec.sound_speed

    def equation_of_state(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        ui = float(0.0)
        if wp.static(key.energy):
            ui = state.u_pred[i]
        rho = state.rho
        if wp.static(key.continuity):  # the density the force pass sees: predicted to the end of the step
            rho = state.rho_pred
        rhoi = rho[i]
        pi = pressure(rhoi, ui, params.eos)
        state.p[i] = pi
        state.c[i] = sound_speed(rhoi, ui, pi, params.eos)

    return spec.kernel(equation_of_state, "equation_of_state")
