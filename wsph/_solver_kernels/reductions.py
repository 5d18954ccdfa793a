"""Reductions the host reads: the stable time step, the health check, the neighbour lists' status.

Each runs in :data:`REDUCE_BLOCKS` blocks of consecutive particles (:func:`block_start`: B blocks of ``n / B``
particles, the first ``n mod B`` one longer, in index order), one thread a block writing its own row; the host reduces
the rows (a minimum, a maximum, the first bad block). The blocks are fixed, so the results do not depend on the
thread count, and the CPU launch splits the blocks over its threads.
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import DEAD
from ..state import ParticleArrays
from .key import NeighbourLists, Spec, SphParams

__all__ = ["create_min_dt", "create_health", "create_list_status", "HEALTH_CAUSES", "REDUCE_BLOCKS"]

# blocks of a reduction: enough that 2 to 16 threads share them evenly, few enough that the host's read stays
# one small copy
REDUCE_BLOCKS = 64

# codes of the health kernel's first bad particle
HEALTH_CAUSES = {
    1: "a position, velocity or acceleration is not finite",
    2: "a density is not finite or not positive",
    3: "a pressure or internal energy is negative or not finite",
    4: "a particle left the closed domain",
}


@wp.func
def block_start(b: int, n: int) -> int:
    """The first particle of reduction block ``b`` of particles 0..n-1 (block b ends where b + 1 starts): the
    first ``n mod B`` blocks one particle longer (``b n / B`` without its overflow past 2^31 / B particles)."""
    return b * (n // REDUCE_BLOCKS) + wp.min(b, n % REDUCE_BLOCKS)


def create_min_dt(spec: Spec):
    key = spec.key

    def min_dt(offset: int, n: int, state: ParticleArrays, out: wp.array(dtype=float)):
        b = wp.tid() + offset
        best = float(1.0e30)
        for k in range(block_start(b, n), block_start(b + 1, n)):
            if wp.static(key.open_boundaries):
                if state.kind[k] == DEAD:
                    continue
            best = wp.min(best, state.dt_p[k])
        out[b] = best

    return spec.kernel(min_dt, "min_dt")


def create_health(spec: Spec):
    key = spec.key

    def health(offset: int, n: int, lo: wp.vec3, hi: wp.vec3, state: ParticleArrays, out: wp.array2d(dtype=int)):
        # out[b] = (code, particle) of block b's first bad particle (HEALTH_CAUSES); code 0 = healthy
        b = wp.tid() + offset
        rho = state.rho
        if wp.static(key.continuity):  # the density the force pass saw
            rho = state.rho_pred
        for i in range(block_start(b, n), block_start(b + 1, n)):
            if wp.static(key.open_boundaries):
                if state.kind[i] == DEAD:
                    continue
            xi = state.x[i]
            rhoi = rho[i]
            code = int(0)
            if not (wp.isfinite(xi) and wp.isfinite(state.v[i]) and wp.isfinite(state.a[i])):
                code = 1
            elif not (wp.isfinite(rhoi) and rhoi > 0.0):
                code = 2
            elif not wp.isfinite(state.p[i]):
                code = 3
            else:
                if wp.static(key.energy):
                    if state.p[i] < 0.0 or not (wp.isfinite(state.u[i]) and state.u[i] >= 0.0):
                        code = 3
                for k in range(3):
                    if xi[k] < lo[k] or xi[k] > hi[k]:
                        code = 4
            if code != 0:
                out[b, 0] = code
                out[b, 1] = i
                return
        out[b, 0] = 0
        out[b, 1] = -1

    return spec.kernel(health, "health")


def create_list_status(spec: Spec):
    key, sep = spec.key, spec.sep

    def list_status(offset: int, n: int, params: SphParams, state: ParticleArrays, x_ref: wp.array(dtype=wp.vec3),
                    lists: NeighbourLists, out: wp.array2d(dtype=float)):
        # out[b] = (block b's largest displacement since the list was recorded [m] of particles 0..n-1 (the
        # fluid, and the walls where bodies move), with half lists the largest index gap up to max_chunk of
        # its fluid's pairs)
        b = wp.tid() + offset
        moved = float(0.0)
        gap = int(0)
        for k in range(block_start(b, n), block_start(b + 1, n)):
            if wp.static(key.open_boundaries):  # a slot freed since is parked far away; a new particle resets
                if k < params.n_active:       # the lists (the solver's transfer)
                    if state.kind[k] == DEAD:
                        continue
            moved = wp.max(moved, wp.length(sep(state.x[k] - x_ref[k], params.per)))
        if wp.static(key.half_list):
            for k in range(block_start(b, params.n_active), block_start(b + 1, params.n_active)):
                gap = wp.max(gap, lists.gap[k])
        out[b, 0] = moved
        out[b, 1] = float(gap)

    return spec.kernel(list_status, "list_status")
