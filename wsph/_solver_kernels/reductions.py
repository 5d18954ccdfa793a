"""Single-thread reductions the host reads: the stable time step, the health check, the neighbour lists' status.

They run in one thread over the particles in index order, so their results do not depend on the thread count.
"""

from __future__ import annotations

import warp as wp

from ..open_boundaries import DEAD
from ..state import ParticleArrays
from .key import NeighbourLists, Spec, SphParams

__all__ = ["create_min_dt", "create_health", "create_list_status", "HEALTH_CAUSES"]

# codes of the health kernel's first bad particle
HEALTH_CAUSES = {
    1: "a position, velocity or acceleration is not finite",
    2: "a density is not finite or not positive",
    3: "a pressure or internal energy is negative or not finite",
    4: "a particle left the closed domain",
}


def create_min_dt(spec: Spec):
    key = spec.key

    def min_dt(n: int, state: ParticleArrays, out: wp.array(dtype=float)):
        best = float(1.0e30)
        for k in range(n):
            if wp.static(key.open_boundaries):
                if state.kind[k] == DEAD:
                    continue
            best = wp.min(best, state.dt_p[k])
        out[0] = best

    return spec.kernel(min_dt, "min_dt")


def create_health(spec: Spec):
    key = spec.key

    def health(n: int, lo: wp.vec3, hi: wp.vec3, state: ParticleArrays, out: wp.array(dtype=int)):
        # out = (code, particle) of the first bad particle (HEALTH_CAUSES); code 0 = healthy
        rho = state.rho
        if wp.static(key.continuity):  # the density the force pass saw
            rho = state.rho_pred
        for i in range(n):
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
                out[0] = code
                out[1] = i
                return
        out[0] = 0
        out[1] = -1

    return spec.kernel(health, "health")


def create_list_status(spec: Spec):
    key, sep = spec.key, spec.sep

    def list_status(n: int, params: SphParams, state: ParticleArrays, x_ref: wp.array(dtype=wp.vec3),
                    lists: NeighbourLists, out: wp.array(dtype=float)):
        # out = (largest displacement since the list was recorded [m] of particles 0..n-1 (the fluid, and the
        # walls where bodies move), with half lists the largest index gap of a recorded pair up to max_chunk)
        moved = float(0.0)
        gap = int(0)
        for k in range(n):
            if wp.static(key.open_boundaries):  # a slot freed since is parked far away; a new particle resets
                if k < params.n_active:       # the lists (the solver's transfer)
                    if state.kind[k] == DEAD:
                        continue
            moved = wp.max(moved, wp.length(sep(state.x[k] - x_ref[k], params.per)))
        if wp.static(key.half_list):
            for k in range(params.n_active):
                gap = wp.max(gap, lists.gap[k])
        out[0] = moved
        out[1] = float(gap)

    return spec.kernel(list_status, "list_status")
