"""Kick-drift-kick leapfrog: the half kick and drift before the force pass, the closing half kick after it.

The state at the start of a step is (x, v, u, rho); ``kick_drift`` advances v, u and (with the continuity
equation) rho by half a step, predicts them to the end of the step for the force pass (``v_pred``, ``u_pred``,
``rho_pred``) and drifts x by a full step; ``kick`` closes the step with the new rates. Both read the state they
advance from ``state`` and write what they advance to ``out``: the solver passes one state as both (in place);
:mod:`wsph.gradients` passes a state per stage of each step, so that no array a tape recorded is overwritten.
"""

from __future__ import annotations

import warp as wp

from ..neighbours import wrap_into_box
from ..open_boundaries import DEAD, FLUID
from ..state import ParticleArrays
from ..terms import absorbing_damping, morris_monaghan_alpha, settling_damping, shifting_displacement
from .key import Spec, SphParams

__all__ = ["create_kick_drift", "create_kick"]


@wp.func
def clamped_energy(u: float, clamps: wp.array(dtype=wp.int32), i: int) -> float:
    """An internal energy [J/kg] held at 0 from below; each clamp counted in particle i's slot of ``clamps`` (the
    host sums them: one writer a slot, since Warp's CPU atomics are plain adds and the host threads would race
    on one counter), so that a run reports the energy it was given."""
    if u < 0.0:
        clamps[i] = clamps[i] + 1
        return 0.0
    return u


def create_kick_drift(spec: Spec):
    """With the continuity equation, the equation of state at the predicted density follows here (the force pass
    reads it), in the same pass; density summation has it in the density pass."""
    key, pressure, sound_speed = spec.key, spec.pressure, spec.sound_speed

    def kick_drift(offset: int, params: SphParams, dt: float, state: ParticleArrays, out: ParticleArrays):
        i = wp.tid() + offset
        vi = state.v[i]
        evolves = i < params.n_active
        if wp.static(key.open_boundaries):  # buffers drift at the velocity they were given; free slots stay put
            if evolves:
                if state.kind[i] == DEAD:
                    return
                evolves = state.kind[i] == FLUID
        if evolves:
            vi = vi + (0.5 * dt) * state.a[i]
            out.v[i] = vi
            out.v_pred[i] = vi + (0.5 * dt) * state.a[i]
            if wp.static(key.energy):
                ui = clamped_energy(state.u[i] + 0.5 * dt * state.du[i], params.clamps, i)
                out.u[i] = ui
                out.u_pred[i] = clamped_energy(ui + 0.5 * dt * state.du[i], params.clamps, i)
            if wp.static(key.continuity):
                ri = state.rho[i] + 0.5 * dt * state.drho[i]
                out.rho[i] = ri
                out.rho_pred[i] = ri + 0.5 * dt * state.drho[i]
        if wp.static(key.continuity):
            if i < params.n_active:  # fluid and the buffers (which the open boundaries then set), not the walls
                ui = float(0.0)
                if wp.static(key.energy):
                    ui = out.u_pred[i]
                pi = pressure(out.rho_pred[i], ui, params.eos)
                out.p[i] = pi
                out.c[i] = sound_speed(out.rho_pred[i], ui, pi, params.eos)
        xi = state.x[i] + dt * vi
        if wp.static(key.shifting):
            shift = wp.vec3(0.0, 0.0, 0.0)
            if evolves:
                shift = shifting_displacement(params.shift, params.support, state.h[i], dt, state.grad_c[i])
                xi = xi - shift
            if wp.static(key.shifting_continuity):  # the shifting velocity the next continuity equation sees
                out.v_shift[i] = shift * (-1.0 / dt)
        if wp.static(key.periodic):
            xi = wrap_into_box(xi, params.box_lo, params.per)
        out.x[i] = xi

    return spec.kernel(kick_drift, "kick_drift")


def create_kick(spec: Spec):
    key = spec.key

    def kick(offset: int, params: SphParams, dt: float, state: ParticleArrays, out: ParticleArrays):
        i = wp.tid() + offset
        if wp.static(key.open_boundaries):
            if state.kind[i] != FLUID:
                return
        vi = state.v[i] + (0.5 * dt) * state.a[i]
        if wp.static(key.damping):
            vi = settling_damping(vi, dt, params.damping)
        if wp.static(key.absorbing):
            vi = absorbing_damping(vi, state.x[i][0], params.absorb_start, params.absorb_end, params.absorb_rate, dt)
        out.v[i] = vi
        if wp.static(key.energy):
            out.u[i] = clamped_energy(state.u[i] + 0.5 * dt * state.du[i], params.clamps, i)
        if wp.static(key.continuity):
            out.rho[i] = state.rho[i] + 0.5 * dt * state.drho[i]
        if wp.static(key.switch):
            ell = 0.5 * params.support * state.h[i]
            out.alpha[i] = morris_monaghan_alpha(state.alpha[i], state.div_v[i], state.c[i], ell, params.alpha_min,
                                                 params.alpha_max, dt)

    return spec.kernel(kick, "kick")
