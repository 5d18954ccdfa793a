"""The force pass: one fused loop over each fluid particle's neighbours that calls every pair term the key
turns on (:mod:`wsph.terms`) and writes the rates (dv/dt, du/dt, drho/dt, grad C) and the stable time step.

Momentum ``dv_a/dt = g - sum_b m_b [A_a F_ab(h_a) + A_b F_ab(h_b)] r_ab/|r_ab| + laminar``, with
``A = (P + q)/(Omega rho^2)`` and the viscous pressures q (or the seed's difference form); energy
``du_a/dt = sum_b m_b A_a F_ab(h_a) w + conductivity`` (Price 2012, JCP 231, 759). With adaptive h the pairs
that interact are those with ``r < max(H_a, H_b)`` and ``r < s min(H_a, H_b)`` (s the search factor): a set
symmetric in a and b, so momentum and energy stay conserved to round-off while each particle queries ``s H_a``.

Neighbours come from the grid (mode ``GRID``), or, with ``key.neighbour_list``, mode ``RECORD`` queries the grid
out to ``(1 + skin) H`` and records those pairs in a Verlet list while it computes the forces of the pairs within
H, and mode ``LISTED`` loops over the list; each mode is a kernel of its own. A list stays valid while no
particle has moved more than ``skin H / 2`` since it was recorded (the solver checks before each pass); it
visits about 1.4 entries per neighbour where the grid scan inspects 6.4 candidates in 3D.
"""

from __future__ import annotations

import warp as wp

from ..state import ParticleArrays
from ..terms import (
    balsara,
    concentration_gradient,
    conductivity_rate,
    conductivity_signal_velocity,
    continuity_rate,
    courant_dt,
    delta_sph_coefficient,
    delta_sph_diffusion,
    energy_rate,
    force_dt,
    full_support_factor,
    full_support_normalised,
    kernel_moment,
    moment_factor,
    moment_normalised,
    momentum_pair,
    morris_laminar,
    pair_signal_velocity,
    viscous_dt,
    viscous_pressures,
)
from .key import GRID, LISTED, MODE_NAMES, RECORD, NeighbourLists, Spec, SphParams

__all__ = ["create_force"]


def create_force(spec: Spec, mode: int = GRID):
    key, DWDR, DWDR_INV, sep, DIM = spec.key, spec.dwdr, spec.dwdr_inv, spec.sep, spec.dim

    def force(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        i = wp.tid() + offset
        rho = state.rho
        if wp.static(key.continuity):  # predicted to the end of the step, as v_pred and u_pred
            rho = state.rho_pred
        # the arrays the pair loop reads, from their structs once (a field read in the loop copies an array header)
        x, v_pred, m, h, omega, p, c = state.x, state.v_pred, state.m, state.h, state.omega, state.p, state.c
        alpha, div_v, curl_v, u_pred, v_wall = state.alpha, state.div_v, state.curl_v, state.u_pred, state.v_wall
        nbr = lists.nbr
        xi, vi, hi, rhoi, ci = x[i], v_pred[i], h[i], rho[i], c[i]
        big_hi = params.support * hi
        ell = 0.5 * big_hi
        inv_hi, inv_rhoi = 1.0 / hi, 1.0 / rhoi
        inv_orho2_i = inv_rhoi * inv_rhoi / omega[i]  # 1 / (Omega_a rho_a^2)
        pa = (p[i] + params.p_background) * inv_orho2_i
        diffusion_i = delta_sph_coefficient(params.delta, ell, params.eos.c0)
        rho_h_i = params.eos.rho0 / (ci * ci)
        alpha_i = params.alpha
        if wp.static(key.switch):
            alpha_i = alpha[i]
        if wp.static(key.balsara):
            alpha_i = alpha_i * balsara(div_v[i], curl_v[i], ci, ell)
        ui = float(0.0)
        if wp.static(key.energy):
            ui = u_pred[i]
        a_sum, gc_sum, visc_sum = wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)
        du_sum, drho_sum, moment = float(0.0), float(0.0), float(0.0)
        v_sig_max = ci
        radius = big_hi
        if wp.static(key.adaptive_h):
            radius = params.search * big_hi
        reach = radius  # the query: the interaction radius, or (1 + skin) times it where the list is recorded
        if wp.static(mode == RECORD):
            reach = params.list_reach * radius
        query = wp.hash_grid_query(params.grid, xi, reach)
        j, slot, listed = int(0), int(0), int(0)
        base = i * params.list_cap
        if wp.static(mode == LISTED):
            listed = lists.nbr_count[i]
        while True:
            if wp.static(mode == LISTED):
                if slot >= listed:
                    break
                j = nbr[base + slot]
                slot += 1
            elif not wp.hash_grid_query_next(query, j):
                break
            dx = sep(xi - x[j], params.per)
            r2 = wp.dot(dx, dx)
            if wp.static(mode == RECORD):
                if r2 <= reach * reach:
                    if slot < params.list_cap:
                        nbr[base + slot] = j
                    slot += 1  # counts past the capacity, so the host sees an overflow
            if r2 <= radius * radius and r2 > 0.0:  # cheap rejection first: no sqrt for non-neighbours
                r = wp.sqrt(r2)
                hj = hi
                if wp.static(key.adaptive_h or key.balsara):  # h_b is read
                    hj = h[j]
                big_hj = params.support * hj
                inside = True
                if wp.static(key.adaptive_h):
                    inside = (r <= wp.max(big_hi, big_hj)) and (r <= params.search * wp.min(big_hi, big_hj))
                if inside:
                    inv_r = 1.0 / r
                    rhat = dx * inv_r  # r_ab / |r_ab|
                    fi = DWDR_INV(r, inv_hi)
                    fj = fi
                    if wp.static(key.adaptive_h):
                        fj = DWDR(r, hj)
                    rhoj = rho[j]
                    inv_rhoj = 1.0 / rhoj
                    inv_orho2_j = inv_rhoj * inv_rhoj
                    if wp.static(key.adaptive_h):
                        inv_orho2_j = inv_orho2_j / omega[j]
                    mj, vij = m[j], vi - v_pred[j]
                    w = wp.dot(vij, rhat)
                    fluid_j = True
                    if wp.static(key.walls):
                        fluid_j = j < params.n_active
                    if wp.static(key.shifting):
                        gc_sum += concentration_gradient(mj, inv_rhoj, fi, rhat)
                    if wp.static(key.continuity):
                        drho_sum += continuity_rate(mj, w, fi)
                        if wp.static(key.density_diffusion):
                            if fluid_j:
                                drho_sum += delta_sph_diffusion(diffusion_i, mj, inv_rhoj, rhoi, rhoj, rho_h_i,
                                                                params.gravity, dx, fi, inv_r)
                    # viscous velocity difference: walls count only with no-slip, with their mirrored velocity
                    vis_v = vij
                    viscous = True
                    if wp.static(key.walls):
                        if not fluid_j:
                            viscous = False
                            if wp.static(key.no_slip):
                                viscous = True
                                vis_v = vi - v_wall[j]
                    if wp.static(key.laminar):
                        if viscous:
                            visc_sum += morris_laminar(mj, params.nu, rhoi, rhoj, inv_rhoi, inv_rhoj, fi, inv_r,
                                                       vis_v)
                    if wp.static(key.laminar_normalised or key.pressure_normalised):  # M_a is summed
                        moment += kernel_moment(mj, inv_rhoj, r, fi)
                    w_visc = wp.where(viscous, wp.dot(vis_v, rhat), 0.0)
                    q = wp.vec2(0.0, 0.0)  # the viscous pressures (q_a, q_b)
                    if wp.static(key.viscosity):
                        alpha_j = params.alpha
                        if wp.static(key.switch):
                            alpha_j = alpha[j]
                        if wp.static(key.balsara):
                            alpha_j = alpha_j * balsara(div_v[j], curl_v[j], c[j], 0.5 * big_hj)
                        q = viscous_pressures(alpha_i, alpha_j, ci, c[j], rhoi, rhoj, params.beta, w_visc)
                    pair = wp.vec2(pa, (p[j] + params.p_background) * inv_orho2_j)  # (A_a, A_b) without q
                    if wp.static(key.pressure_difference):  # the seed's (P_b - P_a) / (rho_a rho_b), fixed h
                        pair = wp.vec2(0.0, (p[j] - p[i]) * (inv_rhoi * inv_rhoj))
                    ai = pair[0] + q[0] * inv_orho2_i
                    aj = pair[1] + q[1] * inv_orho2_j
                    a_sum -= momentum_pair(mj, ai, fi, aj, fj, rhat)
                    if wp.static(key.energy):
                        du_sum += energy_rate(mj, ai, fi, w)
                        if wp.static(key.conductivity):
                            vsu = conductivity_signal_velocity(p[i], p[j], rhoi, rhoj)
                            du_sum += conductivity_rate(mj, params.alpha_u, vsu, ui, u_pred[j], fi, inv_rhoi,
                                                        omega[i], fj, inv_rhoj, omega[j])
                    v_sig_max = wp.max(v_sig_max, pair_signal_velocity(ci, c[j], params.beta, w))
        if wp.static(key.pressure_normalised):
            a_sum = full_support_normalised(a_sum, moment, DIM)
        if wp.static(key.laminar_normalised):
            visc_sum = moment_normalised(visc_sum, moment, DIM)
        if wp.static(key.bodies):  # the walls' reactions are scaled as the fluid's sums (wsph.bodies)
            scale = wp.vec2(1.0, 1.0)
            if wp.static(key.pressure_normalised):
                scale[0] = full_support_factor(moment, DIM)
            if wp.static(key.laminar_normalised):
                scale[1] = moment_factor(moment, DIM)
            state.force_scale[i] = scale
        a_sum += visc_sum
        if wp.static(key.gravity):
            a_sum += params.gravity
        state.a[i] = a_sum
        if wp.static(key.energy):
            state.du[i] = du_sum
        if wp.static(key.continuity):
            state.drho[i] = drho_sum
        if wp.static(key.shifting):
            state.grad_c[i] = gc_sum
        if wp.static(mode == RECORD):
            lists.nbr_count[i] = slot
        dt_i = courant_dt(params.courant, ell, v_sig_max)
        if wp.static(key.laminar):
            dt_i = viscous_dt(dt_i, ell, params.nu)
        state.dt_p[i] = force_dt(dt_i, params.force_factor, ell, a_sum)

    return spec.kernel(force, "force" + MODE_NAMES[mode])
