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
from .key import GRID, Spec, SphParams
from .pairs import Pair, PairPass, create_pair_kernel, support_radius

__all__ = ["create_density", "create_equation_of_state", "MAX_H_ITERATIONS"]

MAX_H_ITERATIONS = 30


@wp.struct
class Particle:
    """A particle as the density pass reads it: position [m], predicted velocity [m/s], mass [kg], h [m] (the
    iterate, with adaptive h) and 1/h, and whether the grad-h iteration has converged."""

    x: wp.vec3
    v: wp.vec3
    m: float
    h: float
    inv_h: float
    done: bool


@wp.struct
class Sums:
    """``sum m W`` [kg/m^d], ``sum m dW/dh``, and ``sum m v_ab . grad W``, ``sum m v_ab x grad W``."""

    rho: float
    drho_dh: float
    div: float
    curl: wp.vec3


def create_density(spec: Spec):
    """Density summation (with adaptive h, the grad-h iteration), the velocity divergence and curl the switch and
    limiter need, and the equation of state at the new density, in one pass."""
    key, pressure, sound_speed, DIM = spec.key, spec.pressure, spec.sound_speed, spec.dim
    need_div = key.switch or key.balsara

    @wp.func(inline=True)
    def particle(params: SphParams, state: ParticleArrays, k: int) -> Particle:
        s = Particle()
        s.x = state.x[k]
        s.v = state.v_pred[k]
        s.m = state.m[k]
        s.h = state.h[k]
        return s

    @wp.func(inline=True)
    def start(params: SphParams, a: Particle) -> Sums:
        return Sums()

    @wp.func(inline=True)
    def pair(params: SphParams, state: ParticleArrays, a: Particle, b: Particle, g: Pair, d: int, s: Sums) -> Sums:
        s.rho = s.rho + b.m * g.w
        if wp.static(key.adaptive_h):
            s.drho_dh = s.drho_dh + b.m * dw_dh(g.w, g.dwdr, g.r, a.h, DIM)
        if wp.static(need_div):
            if g.r > 0.0:
                grad = g.dx * (g.dwdr / g.r)
                vij = a.v - b.v
                s.div = s.div + b.m * wp.dot(vij, grad)
                s.curl = s.curl + b.m * wp.cross(vij, grad)
        return s

    @wp.func(inline=True)
    def update(params: SphParams, state: ParticleArrays, a: Particle, s: Sums, it: int) -> Particle:
        h_new = grad_h_update(a.m, a.h, s.rho, s.drho_dh, params.h_factor, DIM, params.h_max)
        if wp.abs(h_new - a.h) < params.h_tolerance * a.h:
            a.done = True
        elif it < MAX_H_ITERATIONS - 1:
            a.h = h_new
        return a

    @wp.func(inline=True)
    def finish(params: SphParams, state: ParticleArrays, i: int, a: Particle, s: Sums):
        om = float(1.0)
        if wp.static(key.adaptive_h):
            om = grad_h_omega(a.h, s.rho, s.drho_dh, DIM)
        state.h[i] = a.h
        state.rho[i] = s.rho
        state.omega[i] = om
        ui = float(0.0)
        if wp.static(key.energy):
            ui = state.u_pred[i]
        pi = pressure(s.rho, ui, params.eos)
        state.p[i] = pi
        state.c[i] = sound_speed(s.rho, ui, pi, params.eos)
        if wp.static(need_div):
            scale = -1.0 / (om * s.rho)
            state.div_v[i] = scale * s.div
            if wp.static(key.balsara):
                state.curl_v[i] = wp.length(scale * s.curl)

    values = ("w", "dwdr") if key.adaptive_h or need_div else ("w",)
    return create_pair_kernel(spec, GRID, PairPass(
        "density", particle, support_radius, start, pair, finish, values=values, self_pair=True,
        update=update if key.adaptive_h else None, iterations=MAX_H_ITERATIONS))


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
