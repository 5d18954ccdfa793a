"""Recording the Verlet lists' compressed rows, after a ``RECORD`` pass has counted them.

A ``RECORD`` force or wall pass counts each particle's row while it gathers from the grid; the solver turns the
counts into row starts (an exclusive scan) and ``list_record`` / ``wall_record`` query the grid again to write
the rows, in the same order and with the same tests as the count (the reach is computed with the same
arithmetic, so the two agree to the last bit). Compressed rows hold exactly the recorded pairs: a particle
with many neighbours takes no room from one with few.
"""

from __future__ import annotations

import warp as wp

from ..state import ParticleArrays
from .key import NeighbourLists, Spec, SphParams

__all__ = ["create_list_record"]


def create_list_record(spec: Spec, walls: bool):
    """``list_record`` (``walls`` False): fluid particle i's row, every particle within ``(1 + skin) H`` or, with
    half lists, those of them that are not a near pair recorded by the other; ``wall_record`` (True): wall
    particle w's fluid within ``(1 + skin) H``."""
    key, sep = spec.key, spec.sep

    def list_record(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        i = wp.tid() + offset
        count = int(0)
        base = int(0)
        rows = lists.nbr
        if wp.static(walls):
            count = lists.wall_count[i - params.n_active]
            base = lists.wall_start[i - params.n_active]
            rows = lists.wall_nbr
        else:
            count = lists.nbr_count[i]
            base = lists.nbr_start[i]
        if count == 0:
            return
        x = state.x
        xi = x[i]
        reach = params.list_reach * (params.support * state.h[i])  # as the counting pass
        query = wp.hash_grid_query(params.grid, xi, reach)
        if wp.static(walls):
            query = wp.hash_grid_query(params.grid, xi, reach, 0)  # group 0: the fluid particles only
        slot = int(0)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            listed = True
            if wp.static(walls):
                listed = j < params.n_active
            elif wp.static(key.half_list):
                listed = j != i and not (j < i and i - j <= lists.chunk)  # not j's near pair
            if listed:
                dx = sep(xi - x[j], params.per)
                if wp.dot(dx, dx) <= reach * reach and slot < count:
                    rows[base + slot] = j
                    slot += 1
        for k in range(slot, count):  # never a stale index: i itself, which every pass skips (r = 0, not fluid)
            rows[base + k] = i

    return spec.kernel(list_record, "wall_record" if walls else "list_record")
