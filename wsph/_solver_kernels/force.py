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

With half lists (``key.half_list``) the ``LISTED`` kernel evaluates each near pair once and adds its reaction to
the other particle: its pair terms are each side's term of the gather with the roles turned (``r_ba = -r_ab``,
``v_ba . r_ba = w``), so the rates are the gather's up to the order of the additions. A thread takes a chunk of
``lists.chunk`` consecutive particles in index order; a near pair is at most a chunk apart, so a chunk writes
its own particles and the next chunk's only, and the even chunks (launched first: indices ``0 .. n_even - 1``)
and then the odd ones run without two threads writing one particle. Each chunk runs in index order, so the
sums do not depend on the thread count. The even chunks clear the accumulators first; ``force_finish`` adds
gravity and sets the time step once both phases have run.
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
    hydrostatic_density_difference,
    kernel_moment,
    moment_factor,
    moment_normalised,
    momentum_pair,
    morris_laminar,
    pair_signal_velocity,
    renormalised_density_difference,
    shifting_convection,
    viscous_dt,
    viscous_pressures,
)
from .key import GRID, LISTED, MODE_NAMES, RECORD, NeighbourLists, Spec, SphParams, half_chunk

__all__ = ["create_force", "create_force_finish"]


def create_force(spec: Spec, mode: int = GRID):
    key, DWDR, DWDR_INV, sep, DIM = spec.key, spec.dwdr, spec.dwdr_inv, spec.sep, spec.dim
    half = mode == LISTED and key.half_list  # each near pair once, its reaction added to the other particle
    record_half = mode == RECORD and key.half_list  # the gather, counting the half rows

    def force(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        rho = state.rho
        if wp.static(key.continuity):  # predicted to the end of the step, as v_pred and u_pred
            rho = state.rho_pred
        # the arrays the pair loop reads, from their structs once (a field read in the loop copies an array header)
        x, v_pred, m, h, omega, p, c = state.x, state.v_pred, state.m, state.h, state.omega, state.p, state.c
        alpha, div_v, curl_v, u_pred, v_wall = state.alpha, state.div_v, state.curl_v, state.u_pred, state.v_wall
        acc, du, drho, grad_c, v_sig = state.a, state.du, state.drho, state.grad_c, state.v_sig
        grad_rho, v_shift = state.grad_rho, state.v_shift
        nbr = lists.nbr
        first = wp.tid() + offset
        last = first + 1
        if wp.static(half):
            chunk = half_chunk(first, params.n_active, lists.chunk)
            first, last = chunk[1], chunk[2]
            if chunk[0] % 2 == 0:  # no other thread writes this chunk or the next before the odd phase
                for k in range(first, wp.min(first + 2 * lists.chunk, params.n_active)):
                    acc[k] = wp.vec3(0.0, 0.0, 0.0)
                    v_sig[k] = 0.0
                    if wp.static(key.energy):
                        du[k] = 0.0
                    if wp.static(key.continuity):
                        drho[k] = 0.0
                    if wp.static(key.shifting):
                        grad_c[k] = wp.vec3(0.0, 0.0, 0.0)
        for i in range(first, last):
            xi, vi, hi, rhoi, ci, mi = x[i], v_pred[i], h[i], rho[i], c[i], m[i]
            big_hi = params.support * hi
            ell = 0.5 * big_hi
            inv_hi, inv_rhoi = 1.0 / hi, 1.0 / rhoi
            inv_orho2_i = inv_rhoi * inv_rhoi / omega[i]  # 1 / (Omega_a rho_a^2)
            pa = (p[i] + params.background_pressure) * inv_orho2_i
            diffusion_i = delta_sph_coefficient(params.delta, ell, params.eos.c0)
            rho_h_i = params.eos.rho0 / (ci * ci)
            grad_i = wp.vec3(0.0, 0.0, 0.0)
            if wp.static(key.diffusion_renormalised):
                grad_i = grad_rho[i]
            alpha_i = params.alpha
            if wp.static(key.switch):
                alpha_i = alpha[i]
            if wp.static(key.balsara):
                alpha_i = alpha_i * balsara(div_v[i], curl_v[i], ci, ell)
            ui = float(0.0)
            if wp.static(key.energy):
                ui = u_pred[i]
            vs_i = wp.vec3(0.0, 0.0, 0.0)
            if wp.static(key.shifting_continuity):
                vs_i = v_shift[i]
            a_sum, gc_sum, visc_sum = wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)
            shift_sum = wp.vec3(0.0, 0.0, 0.0)  # (v_shift . grad) v, with shifting_momentum
            du_sum, drho_sum, moment = float(0.0), float(0.0), float(0.0)
            v_sig_max = ci
            radius = big_hi
            if wp.static(key.adaptive_h):
                radius = params.search_factor * big_hi
            reach = radius  # the query: the interaction radius, or (1 + skin) times it where the list is recorded
            if wp.static(mode == RECORD):
                reach = params.list_reach * radius
            query = wp.hash_grid_query(params.grid, xi, reach)
            j, slot, listed, gap = int(0), int(0), int(0), int(0)
            base = int(0)
            if wp.static(mode == LISTED):
                listed = lists.nbr_count[i]
                base = lists.nbr_start[i]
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
                if wp.static(mode == RECORD):  # count the row list_record writes
                    if r2 <= reach * reach:
                        if wp.static(record_half):
                            if j != i and not (j < i and i - j <= lists.chunk):  # not j's near pair
                                slot += 1
                            if j > i and j < params.n_active and j - i <= lists.max_chunk:
                                gap = wp.max(gap, j - i)
                        else:
                            slot += 1
                if r2 <= radius * radius and r2 > 0.0:  # cheap rejection first: no sqrt for non-neighbours
                    r = wp.sqrt(r2)
                    hj = hi
                    if wp.static(key.adaptive_h or key.balsara):  # h_b is read
                        hj = h[j]
                    big_hj = params.support * hj
                    inside = True
                    if wp.static(key.adaptive_h):
                        inside = (r <= wp.max(big_hi, big_hj)) and (r <= params.search_factor * wp.min(big_hi, big_hj))
                    if inside:
                        inv_r = 1.0 / r
                        rhat = dx * inv_r  # r_ab / |r_ab|
                        fi = DWDR_INV(r, inv_hi)
                        fj = fi
                        if wp.static(key.adaptive_h):
                            fj = DWDR(r, hj)
                        rhoj, cj = rho[j], c[j]
                        inv_rhoj = 1.0 / rhoj
                        inv_orho2_j = inv_rhoj * inv_rhoj
                        if wp.static(key.adaptive_h):
                            inv_orho2_j = inv_orho2_j / omega[j]
                        mj, vij = m[j], vi - v_pred[j]
                        w = wp.dot(vij, rhat)
                        fluid_j = True
                        if wp.static(key.walls):
                            fluid_j = j < params.n_active
                        # a near pair (half lists): its terms for j too, added to j's sums (r_ba = -r_ab, same w)
                        near = False
                        if wp.static(half):
                            near = j > i and j < params.n_active and j - i <= lists.chunk
                        a_j = wp.vec3(0.0, 0.0, 0.0)
                        if wp.static(key.shifting):
                            gc_sum += concentration_gradient(mj, inv_rhoj, fi, rhat)
                            if near:
                                grad_c[j] = grad_c[j] + concentration_gradient(mi, inv_rhoi, fj, -rhat)
                        if wp.static(key.continuity):
                            w_drift = w  # the velocity the particles drifted at: with shifting, v + v_shift
                            if wp.static(key.shifting_continuity):
                                w_drift = wp.dot(vij + vs_i - v_shift[j], rhat)
                            drho_sum += continuity_rate(mj, w_drift, fi)
                            drho_j = float(0.0)
                            if near:
                                drho_j = continuity_rate(mi, w_drift, fj)
                            if wp.static(key.density_diffusion):
                                if fluid_j:  # a near pair is fluid
                                    linear = float(0.0)  # the part of rho_a - rho_b a smooth gradient explains
                                    if wp.static(key.diffusion_renormalised):
                                        linear = renormalised_density_difference(grad_i, grad_rho[j], dx)
                                    else:
                                        linear = hydrostatic_density_difference(rho_h_i, params.gravity, dx)
                                    drho_sum += delta_sph_diffusion(diffusion_i, mj, inv_rhoj, rhoi, rhoj, linear, fi,
                                                                    inv_r)
                                    if near:  # fixed h: the same coefficient; rho^H_b with c_b
                                        if wp.static(not key.diffusion_renormalised):
                                            linear = -hydrostatic_density_difference(params.eos.rho0 / (cj * cj),
                                                                                     params.gravity, -dx)
                                        drho_j += delta_sph_diffusion(diffusion_i, mi, inv_rhoi, rhoj, rhoi, -linear,
                                                                      fj, inv_r)
                            if near:
                                drho[j] = drho[j] + drho_j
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
                            if near:
                                a_j += morris_laminar(mi, params.nu, rhoj, rhoi, inv_rhoj, inv_rhoi, fj, inv_r, -vis_v)
                        if wp.static(key.shifting_momentum):  # walls with no-slip only, at their mirrored velocity
                            if viscous:
                                shift_sum += shifting_convection(mj, inv_rhoj, fi, vs_i, rhat, vis_v)
                            if near:
                                a_j += shifting_convection(mi, inv_rhoi, fj, v_shift[j], -rhat, -vis_v)
                        if wp.static(key.laminar_normalised or key.pressure_normalised):  # M_a is summed
                            moment += kernel_moment(mj, inv_rhoj, r, fi)
                        w_visc = wp.where(viscous, wp.dot(vis_v, rhat), 0.0)
                        q = wp.vec2(0.0, 0.0)  # the viscous pressures (q_a, q_b)
                        alpha_j = params.alpha
                        if wp.static(key.viscosity):
                            if wp.static(key.switch):
                                alpha_j = alpha[j]
                            if wp.static(key.balsara):
                                alpha_j = alpha_j * balsara(div_v[j], curl_v[j], cj, 0.5 * big_hj)
                            q = viscous_pressures(alpha_i, alpha_j, ci, cj, rhoi, rhoj, params.beta, w_visc)
                        pair = wp.vec2(pa, (p[j] + params.background_pressure) * inv_orho2_j)  # (A_a, A_b) without q
                        if wp.static(key.pressure_difference):  # the seed's (P_b - P_a) / (rho_a rho_b), fixed h
                            pair = wp.vec2(0.0, (p[j] - p[i]) * (inv_rhoi * inv_rhoj))
                        ai = pair[0] + q[0] * inv_orho2_i
                        aj = pair[1] + q[1] * inv_orho2_j
                        a_sum -= momentum_pair(mj, ai, fi, aj, fj, rhat)
                        if near:  # (A_b, A_a) of the pair seen from b
                            pair_j = wp.vec2(pair[1], pair[0])
                            if wp.static(key.pressure_difference):
                                pair_j = wp.vec2(0.0, (p[i] - p[j]) * (inv_rhoj * inv_rhoi))
                            aj_b = pair_j[0] + q[1] * inv_orho2_j
                            ai_b = pair_j[1] + q[0] * inv_orho2_i
                            a_j -= momentum_pair(mi, aj_b, fj, ai_b, fi, -rhat)
                            acc[j] = acc[j] + a_j
                            if wp.static(key.energy):
                                du_j = energy_rate(mi, aj_b, fj, w)
                                if wp.static(key.conductivity):
                                    du_j += conductivity_rate(mi, params.alpha_u,
                                                              conductivity_signal_velocity(p[j], p[i], rhoj, rhoi),
                                                              u_pred[j], ui, fj, inv_rhoj, omega[j], fi, inv_rhoi,
                                                              omega[i])
                                du[j] = du[j] + du_j
                            v_sig[j] = wp.max(v_sig[j], pair_signal_velocity(cj, ci, params.beta, w))
                        if wp.static(key.energy):
                            du_sum += energy_rate(mj, ai, fi, w)
                            if wp.static(key.conductivity):
                                vsu = conductivity_signal_velocity(p[i], p[j], rhoi, rhoj)
                                du_sum += conductivity_rate(mj, params.alpha_u, vsu, ui, u_pred[j], fi, inv_rhoi,
                                                            omega[i], fj, inv_rhoj, omega[j])
                        v_sig_max = wp.max(v_sig_max, pair_signal_velocity(ci, cj, params.beta, w))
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
            a_sum += visc_sum + shift_sum
            if wp.static(half):  # added to what earlier pairs gave i; force_finish completes the rates
                acc[i] = acc[i] + a_sum
                v_sig[i] = wp.max(v_sig[i], v_sig_max)
                if wp.static(key.energy):
                    du[i] = du[i] + du_sum
                if wp.static(key.continuity):
                    drho[i] = drho[i] + drho_sum
                if wp.static(key.shifting):
                    grad_c[i] = grad_c[i] + gc_sum
            else:
                if wp.static(key.gravity):
                    a_sum += params.gravity
                acc[i] = a_sum
                if wp.static(key.energy):
                    du[i] = du_sum
                if wp.static(key.continuity):
                    drho[i] = drho_sum
                if wp.static(key.shifting):
                    grad_c[i] = gc_sum
                if wp.static(mode == RECORD):
                    lists.nbr_count[i] = slot
                    if wp.static(record_half):
                        lists.gap[i] = gap
                dt_i = courant_dt(params.courant, ell, v_sig_max)
                if wp.static(key.laminar):
                    dt_i = viscous_dt(dt_i, ell, params.nu)
                state.dt_p[i] = force_dt(dt_i, params.force_factor, ell, a_sum)

    return spec.kernel(force, "force" + MODE_NAMES[mode])


def create_force_finish(spec: Spec):
    """After both phases of a half-list force pass: gravity added, and each particle's stable time step."""
    key = spec.key

    def force_finish(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        a = state.a[i]
        if wp.static(key.gravity):
            a += params.gravity
            state.a[i] = a
        ell = 0.5 * params.support * state.h[i]
        dt_i = courant_dt(params.courant, ell, state.v_sig[i])
        if wp.static(key.laminar):
            dt_i = viscous_dt(dt_i, ell, params.nu)
        state.dt_p[i] = force_dt(dt_i, params.force_factor, ell, a)

    return spec.kernel(force_finish, "force_finish")
