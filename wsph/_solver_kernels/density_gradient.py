"""The renormalised density gradient of delta-SPH (Antuono, Colagrossi, Marrone & Molteni 2010, CPC 181, 532):
a pair pass before the force pass, and a per-particle pass that solves it.

Each active particle's ``<grad rho>^L_a = B_a^-1 sum_b V_b (rho_b - rho_a) grad_a W_ab`` with the renormalisation
matrix ``B_a = sum_b V_b (x_b - x_a) (x) grad_a W_ab`` (:func:`wsph.terms.renormalised_gradient`), both sums
over the active particles (the fluid and the buffers: the walls take no part, as in the diffusion's sum), at the
predicted density the force pass reads. ``density_gradient`` sums ``B_a`` and the raw gradient into
``state.renorm`` and ``state.grad_rho``; ``density_gradient_finish`` solves (the hydrostatic gradient
``rho0 g / c_a^2`` where ``B_a`` is nearly singular).

Mode ``GRID`` queries the grid (also in a step whose force pass records the lists); ``LISTED`` loops over the
lists, and with half lists evaluates a near pair once and adds its other side to the other particle, by chunks
in two phases as the force pass does (:mod:`.force`): the same sums for any thread count.
"""

from __future__ import annotations

import warp as wp

from ..state import ParticleArrays
from ..terms import density_gradient_pair, renormalisation_pair, renormalised_gradient
from .key import GRID, LISTED, MODE_NAMES, NeighbourLists, Spec, SphParams, half_chunk

__all__ = ["create_density_gradient", "create_density_gradient_finish"]


def create_density_gradient(spec: Spec, mode: int = GRID):
    key, DWDR_INV, sep = spec.key, spec.dwdr_inv, spec.sep
    half = mode == LISTED and key.half_list

    def density_gradient(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        x, m, rho, h = state.x, state.m, state.rho_pred, state.h
        renorm, grad = state.renorm, state.grad_rho
        nbr = lists.nbr
        first = wp.tid() + offset
        last = first + 1
        if wp.static(half):
            chunk = half_chunk(first, params.n_active, lists.chunk)
            first, last = chunk[1], chunk[2]
            if chunk[0] % 2 == 0:  # no other thread writes this chunk or the next before the odd phase
                for k in range(first, wp.min(first + 2 * lists.chunk, params.n_active)):
                    renorm[k] = wp.mat33(0.0)
                    grad[k] = wp.vec3(0.0, 0.0, 0.0)
        for i in range(first, last):
            xi, rhoi, mi = x[i], rho[i], m[i]
            inv_hi, inv_rhoi = 1.0 / h[i], 1.0 / rhoi
            radius = params.support * h[i]
            # new values each particle: bound to another name's (a zero made once), += would change that one in
            # place (Warp 1.20, measured: the second particle of a chunk summed onto the first one's sums)
            b_sum, g_sum = wp.mat33(0.0), wp.vec3(0.0, 0.0, 0.0)
            query = wp.hash_grid_query(params.grid, xi, radius)
            j, slot, listed, base = int(0), int(0), int(0), int(0)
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
                if j < params.n_active:
                    dx = sep(xi - x[j], params.per)
                    r2 = wp.dot(dx, dx)
                    if r2 <= radius * radius and r2 > 0.0:
                        r = wp.sqrt(r2)
                        inv_r = 1.0 / r
                        f = DWDR_INV(r, inv_hi)
                        rhoj, mj = rho[j], m[j]
                        inv_rhoj = 1.0 / rhoj
                        b_sum += renormalisation_pair(mj, inv_rhoj, f, inv_r, dx)
                        g_sum += density_gradient_pair(mj, inv_rhoj, rhoi, rhoj, f, inv_r, dx)
                        if wp.static(half):
                            if j > i and j - i <= lists.chunk:  # a near pair: j's side, r_ba = -r_ab
                                renorm[j] = renorm[j] + renormalisation_pair(mi, inv_rhoi, f, inv_r, -dx)
                                grad[j] = grad[j] + density_gradient_pair(mi, inv_rhoi, rhoj, rhoi, f, inv_r, -dx)
            if wp.static(half):  # added to what earlier pairs gave i
                renorm[i] = renorm[i] + b_sum
                grad[i] = grad[i] + g_sum
            else:
                renorm[i] = b_sum
                grad[i] = g_sum

    return spec.kernel(density_gradient, "density_gradient" + MODE_NAMES[mode])


def create_density_gradient_finish(spec: Spec):
    """``grad_rho = renorm^-1 grad_rho`` per active particle, the hydrostatic gradient where it cannot be solved."""
    dim = spec.key.dim

    def density_gradient_finish(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        c = state.c[i]
        hydrostatic = params.gravity * (params.eos.rho0 / (c * c))  # grad P = rho g, dP = c^2 drho
        state.grad_rho[i] = renormalised_gradient(state.renorm[i], state.grad_rho[i], dim, hydrostatic)

    return spec.kernel(density_gradient_finish, "density_gradient_finish")
