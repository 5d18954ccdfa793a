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
in two phases as every half-list pass does (:mod:`.pairs`): the same sums for any thread count.
"""

from __future__ import annotations

import warp as wp

from ..state import ParticleArrays
from ..terms import density_gradient_pair, renormalisation_pair, renormalised_gradient
from .key import GRID, LISTED, Spec, SphParams
from .pairs import Pair, PairPass, create_pair_kernel, support_radius

__all__ = ["create_density_gradient", "create_density_gradient_finish"]


@wp.struct
class Particle:
    """A particle as the density gradient reads it: position [m], h [m] and 1/h, mass [kg], density [kg/m^d]."""

    x: wp.vec3
    h: float
    inv_h: float
    m: float
    rho: float
    inv_rho: float


@wp.struct
class Sums:
    """A particle's sums: the renormalisation matrix ``B_a`` and the raw gradient."""

    renorm: wp.mat33
    grad: wp.vec3


@wp.func(inline=True)
def particle(params: SphParams, state: ParticleArrays, k: int) -> Particle:
    a = Particle()
    a.x = state.x[k]
    h = state.h[k]
    a.h = h
    a.inv_h = 1.0 / h
    a.m = state.m[k]
    rho = state.rho_pred[k]
    a.rho = rho
    a.inv_rho = 1.0 / rho
    return a


@wp.func(inline=True)
def no_sums() -> Sums:
    return Sums()


@wp.func(inline=True)
def start(params: SphParams, a: Particle) -> Sums:
    return Sums()


@wp.func(inline=True)
def gradient_pair(params: SphParams, state: ParticleArrays, a: Particle, b: Particle, g: Pair, d: int, s: Sums) -> Sums:
    s.renorm = s.renorm + renormalisation_pair(b.m, b.inv_rho, g.f_a, g.inv_r, g.dx)
    s.grad = s.grad + density_gradient_pair(b.m, b.inv_rho, a.rho, b.rho, g.f_a, g.inv_r, g.dx)
    return s


@wp.func(inline=True)
def add(params: SphParams, state: ParticleArrays, k: int, s: Sums):
    state.renorm[k] = state.renorm[k] + s.renorm
    state.grad_rho[k] = state.grad_rho[k] + s.grad


@wp.func(inline=True)
def clear(params: SphParams, state: ParticleArrays, k: int):
    state.renorm[k] = wp.mat33(0.0)
    state.grad_rho[k] = wp.vec3(0.0, 0.0, 0.0)


@wp.func(inline=True)
def add_own(params: SphParams, state: ParticleArrays, i: int, a: Particle, s: Sums):
    add(params, state, i, s)  # to what earlier pairs' reactions gave i


@wp.func(inline=True)
def write(params: SphParams, state: ParticleArrays, i: int, a: Particle, s: Sums):
    state.renorm[i] = s.renorm
    state.grad_rho[i] = s.grad


def create_density_gradient(spec: Spec, mode: int = GRID):
    """``B_a`` and the raw gradient per active particle, over the active neighbours within the support."""
    half = mode == LISTED and spec.key.half_list  # the sums are added to the reactions' (clear, add)
    return create_pair_kernel(spec, mode, PairPass(
        "density_gradient", particle, support_radius, start, gradient_pair, add_own if half else write,
        values=("rhat", "f"), active_only=True, add=add, zero=no_sums, clear=clear))


def create_density_gradient_finish(spec: Spec):
    """``grad_rho = renorm^-1 grad_rho`` per active particle, the hydrostatic gradient where it cannot be solved."""
    dim = spec.key.dim

    def density_gradient_finish(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        c = state.c[i]
        hydrostatic = params.gravity * (params.eos.rho0 / (c * c))  # grad P = rho g, dP = c^2 drho
        state.grad_rho[i] = renormalised_gradient(state.renorm[i], state.grad_rho[i], dim, hydrostatic)

    return spec.kernel(density_gradient_finish, "density_gradient_finish")
