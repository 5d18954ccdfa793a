"""Runs split over domains: a slab decomposition of the particles, each domain's state with its ghosts, and the
halo exchange between the domains at the solver's stages, over MPI (``mpi4py``, the ``mpi`` extra).

A domain owns the fluid (and the walls) in its slab of x and holds, as ordinary particles, the fluid and walls within
``reach`` of its slab too (its ghosts: the other domains' particles, across a periodic boundary as well), all in the
one-domain run's order: a pair sum runs in the grid's cell order, then in index order within a cell (Warp's CPU hash
grid keeps index order), so an owned particle meets its neighbours in the order it meets them in one domain. At
each stage of :data:`wsph.solver.Solver.STAGES` the ghosts take their owners' values (:class:`MpiHalo`): what a
pair pass reads of any neighbour of an owned particle is then the owner's value, and the owned particles' results
are the one-domain run's bit for bit, on the grid (``neighbour_skin = 0``) with one smoothing length (the grid's
cell is the domain's median h) and without sorting (``sort_every = 0``): ``tests/test_halo.py`` (domains in one
process) and ``tests/test_mpi.py`` (``mpiexec -n 2`` and ``-n 3``). A ghost's own results, wrong where its
neighbourhood leaves the halo, are overwritten at the next stage; ``reach`` must hold a neighbourhood of a
neighbourhood (2 supports, the walls' state included) and what the particles move during the run.

The slabs are cut at quantiles of the fluid's x (equal particle counts: the work of a liquid, whose particles all
have about the same neighbours); particles keep their domain for the run (no migration yet), so a run must be short
against the time a particle takes to cross the margin of ``reach``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .state import OPTIONAL, PER_PARTICLE, ParticleState

__all__ = ["Slabs", "Domain", "MpiHalo", "per_particle_arrays"]


def per_particle_arrays(state: ParticleState) -> list[str]:
    """The names of ``state``'s arrays with one value per particle (those its configuration allocates)."""
    return [name for name in PER_PARTICLE if getattr(state, name).shape[0] == state.n]


@dataclass(frozen=True)
class Domain:
    """One domain of a :class:`Slabs` decomposition (indices into the whole state's fluid and walls).

    Attributes:
        fluid: the fluid particles it holds (owned and ghosts), ascending.
        walls: the wall particles it holds (indices among the fixed particles), ascending.
        owned: (len(fluid),) bool: which of ``fluid`` it owns.
    """

    fluid: np.ndarray
    walls: np.ndarray
    owned: np.ndarray


class Slabs:
    """The particles of ``state`` split into slabs of x at ``cuts`` [m], each domain with its ghosts within
    ``reach`` [m] of its slab (across the box's period along x where ``config`` makes x periodic)."""

    def __init__(self, config, state: ParticleState, cuts, reach: float):
        if not reach > 0.0:
            raise ValueError(f"reach must be > 0 m, got {reach!r}")
        cuts = [float(c) for c in cuts]
        if cuts != sorted(cuts):
            raise ValueError(f"cuts must increase, got {cuts}")
        x = state.x.numpy()
        fluid_x, wall_x = x[: state.n_active, 0], x[state.n_active:, 0]
        periodic = bool(config.is_periodic and config.periodic[0])
        self.period = config.box_hi[0] - config.box_lo[0] if periodic else None
        ends = (config.box_lo[0], config.box_hi[0]) if periodic else (-np.inf, np.inf)
        self.edges = [ends[0], *cuts, ends[1]]
        self.domains = []
        for lo, hi in zip(self.edges[:-1], self.edges[1:], strict=True):
            fluid = np.flatnonzero(self._within(fluid_x, lo, hi, reach))
            walls = np.flatnonzero(self._within(wall_x, lo, hi, reach))
            owned = (fluid_x[fluid] >= lo) & (fluid_x[fluid] < hi)
            self.domains.append(Domain(fluid, walls, owned))
        self.owner = np.full(state.n_active, -1)  # whole-state fluid index -> its domain, and its index there
        self.local = np.full(state.n_active, -1)
        for d, dom in enumerate(self.domains):
            mine = dom.fluid[dom.owned]
            self.owner[mine] = d
            self.local[mine] = np.flatnonzero(dom.owned)
        if np.any(self.owner < 0):
            raise ValueError("the slabs do not cover every fluid particle (positions outside the periodic box?)")

    @classmethod
    def balanced(cls, config, state: ParticleState, domains: int, reach: float) -> Slabs:
        """``domains`` slabs with equal shares of the fluid, cut at the quantiles of its x."""
        if isinstance(domains, bool) or not isinstance(domains, int) or domains < 1:
            raise ValueError(f"domains must be an integer >= 1, got {domains!r}")
        x = np.sort(state.x.numpy()[: state.n_active, 0].astype(np.float64))
        cuts = [0.5 * (x[k * len(x) // domains - 1] + x[k * len(x) // domains]) for k in range(1, domains)]
        return cls(config, state, cuts, reach)

    def _within(self, x, lo, hi, reach):
        near = (x >= lo - reach) & (x < hi + reach)
        if self.period is not None:
            for shift in (-self.period, self.period):
                near |= (x + shift >= lo - reach) & (x + shift < hi + reach)
        return near

    def local_state(self, state: ParticleState, d: int) -> ParticleState:
        """Domain d's particles (its fluid, then its walls) with every per-particle array of ``state``."""
        dom = self.domains[d]
        index = np.concatenate([dom.fluid, state.n_active + dom.walls])
        present = per_particle_arrays(state)
        x, v, m, rho, h = (getattr(state, name).numpy()[index] for name in ("x", "v", "m", "rho", "h"))
        local = ParticleState(x, v, m, rho, h, n_fixed=len(dom.walls), device=state.device,
                              arrays=[name for name in present if name in OPTIONAL])
        for name in present:
            getattr(local, name).assign(getattr(state, name).numpy()[index])
        return local

    def ghosts(self, d: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """owner -> (local indices in domain d of the ghosts it owns, their local indices in the owner's domain)."""
        dom = self.domains[d]
        ghost = np.flatnonzero(~dom.owned)
        owners = self.owner[dom.fluid[ghost]]
        return {int(q): (ghost[owners == q], self.local[dom.fluid[ghost[owners == q]]]) for q in np.unique(owners)}


class MpiHalo:
    """Domain ``comm.rank``'s halo exchange over MPI: at each stage every per-particle array of its ghosts takes its
    owner's values (one ``alltoall`` per array), a ``halo_exchange`` for :class:`wsph.solver.Solver`."""

    def __init__(self, comm, slabs: Slabs, state: ParticleState):
        if comm.size != len(slabs.domains):
            raise ValueError(f"{comm.size} ranks for {len(slabs.domains)} domains: one rank a domain")
        self.comm, self.state = comm, state
        self.names = per_particle_arrays(state)
        me = comm.rank
        self.receive = {q: mine for q, (mine, _) in slabs.ghosts(me).items()}
        self.send = {}  # rank -> my local indices of the particles it holds as ghosts, in its order
        for q in range(comm.size):
            if q != me:
                theirs = slabs.ghosts(q).get(me)
                if theirs is not None:
                    self.send[q] = theirs[1]

    def __call__(self, stage: str) -> None:
        for name in self.names:
            array = getattr(self.state, name)
            values = array.numpy()
            received = self.comm.alltoall([values[self.send[q]] if q in self.send else None
                                           for q in range(self.comm.size)])
            for q, mine in self.receive.items():
                values[mine] = received[q]
            if not self.state.device.is_cpu:  # numpy() is a copy there
                array.assign(values)
