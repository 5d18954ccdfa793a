"""Runs split over domains: a slab decomposition of the particles, each domain's state with its ghosts, and the
halo exchange between the domains at the solver's stages, over MPI (``mpi4py``, the ``mpi`` extra).

A domain owns the fluid (and the walls) in its slab of x and holds, as ordinary particles, the fluid and walls within
``reach`` of its slab too (its ghosts: the other domains' particles, across a periodic boundary as well), all in the
one-domain run's order: a pair sum runs in the grid's cell order, then in index order within a cell (Warp's CPU hash
grid keeps index order), so an owned particle meets its neighbours in the order it meets them in one domain. At
each stage of :data:`wsph.solver.Solver.STAGES` the ghosts take their owners' values (:class:`MpiHalo`): what a
pair pass reads of any neighbour of an owned particle is then the owner's value, and the owned particles' results
are the one-domain run's bit for bit, on the grid (``neighbour_skin = 0``) with one smoothing length (the grid's
cell is the domain's median h) and without re-sorting (``sort_every = 0``: the particles stay in id order):
``tests/test_halo.py`` (domains in one process) and ``tests/test_mpi.py`` (``mpiexec -n 2`` and ``-n 3``). A
ghost's own results, wrong where its neighbourhood leaves the halo, are overwritten at the next stage; ``reach``
must hold a neighbourhood of a neighbourhood (2 supports, the walls' state included) and what the particles move
between migrations.

The slabs are cut at quantiles of the fluid's x (equal particle counts: the work of a liquid, whose particles all
have about the same neighbours). :class:`DistributedRun` steps the ranks at one time step and every
``migrate_every`` steps moves each fluid particle to the rank whose slab holds it and takes the ghosts anew, with
every particle owned once (:meth:`DistributedRun.check`); between migrations a particle must not move further than
the margin of ``reach`` beyond 2 supports.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time
from dataclasses import dataclass

import numpy as np

from .solver import SimulationDiverged, Solver
from .state import OPTIONAL, PER_PARTICLE, ParticleState

__all__ = ["Slabs", "Domain", "MpiHalo", "DistributedRun", "distributed_config", "per_particle_arrays"]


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
        owned_walls: (len(walls),) bool: which of ``walls`` it owns (those in its slab: it writes them out).
    """

    fluid: np.ndarray
    walls: np.ndarray
    owned: np.ndarray
    owned_walls: np.ndarray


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
            owned_walls = (wall_x[walls] >= lo) & (wall_x[walls] < hi)
            self.domains.append(Domain(fluid, walls, owned, owned_walls))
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
    """A rank's halo exchange over MPI, a ``halo_exchange`` for :class:`wsph.solver.Solver`: at each stage every
    per-particle array of its ghosts takes their owners' values (one ``alltoall`` a stage).

    Args:
        comm: the mpi4py communicator.
        state: this rank's particles.
        receive: rank -> the local indices of this rank's ghosts it owns (in the order it sends them).
        send: rank -> the local indices of the particles it holds as ghosts (in the order it receives them).
    """

    def __init__(self, comm, state: ParticleState, receive: dict, send: dict):
        self.comm, self.state, self.receive, self.send = comm, state, receive, send
        self.names = per_particle_arrays(state)
        self.seconds = 0.0  # wall time spent in the exchanges [s]

    @classmethod
    def from_slabs(cls, comm, slabs: Slabs, state: ParticleState) -> MpiHalo:
        """The exchange of rank ``comm.rank``'s domain of ``slabs`` (one rank a domain)."""
        if comm.size != len(slabs.domains):
            raise ValueError(f"{comm.size} ranks for {len(slabs.domains)} domains: one rank a domain")
        me = comm.rank
        receive = {q: mine for q, (mine, _) in slabs.ghosts(me).items()}
        send = {}
        for q in range(comm.size):
            theirs = slabs.ghosts(q).get(me) if q != me else None
            if theirs is not None:
                send[q] = theirs[1]
        return cls(comm, state, receive, send)

    def __call__(self, stage: str) -> None:
        start = time.perf_counter()
        values = {name: getattr(self.state, name).numpy() for name in self.names}
        received = self.comm.alltoall([{name: v[self.send[q]] for name, v in values.items()} if q in self.send
                                       else None for q in range(self.comm.size)])
        for q, mine in self.receive.items():
            for name, v in values.items():
                v[mine] = received[q][name]
        if not self.state.device.is_cpu:  # numpy() is a copy there
            for name, v in values.items():
                getattr(self.state, name).assign(v)
        self.seconds += time.perf_counter() - start


def distributed_config(config):
    """``config`` as a run split over ranks takes it: on the neighbour grid (``neighbour_skin = 0``), without half
    lists or re-sorting (``sort_every = 0``); ``ValueError`` for what it cannot take (adaptive h, bodies, open
    boundaries)."""
    if config.adaptive_h:  # h would outgrow the halo, and each rank's grid cell follow its own h
        raise ValueError("adaptive h is not available in a run split over ranks yet")
    if config.bodies:
        raise ValueError("bodies are not available in a run split over ranks yet")
    if config.inlet_x is not None:
        raise ValueError("open boundaries are not available in a run split over ranks yet")
    return dataclasses.replace(config, neighbour_skin=0.0, half_list=False, sort_every=0)


class DistributedRun:
    """A run split over the ranks of ``comm``: each rank steps its slab of the fluid with its ghosts, one time step
    for all (the smallest), and every ``migrate_every`` steps the fluid particles move to the rank whose slab holds
    them and every rank takes its ghosts anew (no particle lost or held twice: :meth:`check`).

    Args:
        comm: an mpi4py communicator; one domain per rank.
        config: the configuration, on the grid (``neighbour_skin = 0``), without half lists or re-sorting
            (``sort_every = 0``), bodies or open boundaries (``ValueError`` naming the setting otherwise).
        state: the whole scene's particles, alike on every rank (each keeps its part).
        reach: the halo [m], > 0: at least 2 supports and what a particle moves between migrations (default 2.5
            supports).
        migrate_every: the steps between migrations, >= 1.
    """

    def __init__(self, comm, config, state: ParticleState, reach: float | None = None, migrate_every: int = 20):
        for name, bad, why in (("neighbour_skin", config.neighbour_skin != 0.0, "0 (the neighbour grid)"),
                               ("half_list", bool(config.half_list), "False"),
                               ("sort_every", config.sort_every != 0, "0"),
                               ("bodies", bool(config.bodies), "False"),
                               ("inlet_x", config.inlet_x is not None, "None (no open boundaries)")):
            if bad:
                raise ValueError(f"a run split over ranks needs {name} = {why} for now")
        if isinstance(migrate_every, bool) or not isinstance(migrate_every, int) or migrate_every < 1:
            raise ValueError(f"migrate_every must be an integer >= 1, got {migrate_every!r}")
        if reach is None:
            reach = 2.5 * config.support * float(state.h.numpy().max())
        self.comm, self.config, self.reach, self.migrate_every = comm, config, float(reach), migrate_every
        self.n_fluid = state.n_active
        slabs = Slabs.balanced(config, state, comm.size, self.reach)
        self._slabs = slabs
        self.steps = 0
        self.migrated = 0  # fluid particles that changed rank, all migrations together
        self._clamps = 0  # energy clamp events of the solvers before the last migration, owned particles
        self._dt0 = None
        if comm.rank == 0:  # the kernels compiled by one process, then loaded by the others (Warp builds a module
            import warp as wp  # in a folder of its own and renames it into the cache: N ranks would compile N times)

            from ._solver_kernels import build

            for kernel in build(config.kernel_key()).values():
                wp.load_module(kernel.module, device=state.device)
        comm.Barrier()
        local = slabs.local_state(state, comm.rank)
        self.owned_walls = slabs.domains[comm.rank].owned_walls  # the walls never move: their owners neither
        self._start(local, slabs.domains[comm.rank].owned, MpiHalo.from_slabs(comm, slabs, local), None)

    def _start(self, local: ParticleState, owned: np.ndarray, halo: MpiHalo, at) -> None:
        if hasattr(self, "halo"):  # a migration: what the last solver counted carries on
            halo.seconds = self.halo.seconds
            self._clamps += self._owned_clamps()
        self.state, self.owned, self.halo = local, owned, halo
        self.solver = Solver(self.config, local, halo_exchange=halo, time=at)
        self.solver.steps = self.steps

    def _owned_clamps(self) -> int:
        """The energy clamp events of the particles this rank owns (a ghost's are its owner's)."""
        if not self.solver.key.energy:
            return 0
        return int(self.solver.params.clamps.numpy()[: self.state.n_active][self.owned].sum())

    @property
    def ghost_fraction(self) -> float:
        """This rank's ghosts per particle it owns [-]."""
        return float(np.count_nonzero(~self.owned)) / max(1, int(np.count_nonzero(self.owned)))

    @property
    def time(self) -> float:
        """The run's time [s]."""
        return self.solver.time

    def step(self) -> float:
        """One step at the ranks' smallest stable time step; returns it [s]."""
        from mpi4py import MPI

        dt = self.comm.allreduce(self.solver.stable_dt(), op=MPI.MIN)
        self._step(dt)
        return dt

    def _step(self, dt: float) -> None:
        self.solver.step(dt)
        self.steps += 1
        if self.steps % self.migrate_every == 0:
            self.migrated += self.migrate()

    def migrate(self) -> int:
        """Fluid particles to the ranks whose slabs hold them, the ghosts anew; returns how many changed rank."""
        s, comm, me = self.state, self.comm, self.comm.rank
        names = per_particle_arrays(s)
        records = {name: getattr(s, name).numpy()[: s.n_active][self.owned].copy() for name in names}
        x = records["x"][:, 0]
        owner = self._slab_of(x)
        moved = int(np.count_nonzero(owner != me))
        slabs = self._slabs
        outgoing = []
        for q in range(comm.size):
            near = slabs._within(x, slabs.edges[q], slabs.edges[q + 1], self.reach)
            outgoing.append({"owner": owner[near]} | {name: values[near] for name, values in records.items()})
        incoming = comm.alltoall(outgoing)
        fluid = {key: np.concatenate([part[key] for part in incoming]) for key in incoming[0]}
        order = np.argsort(fluid["ids"], kind="stable")  # the one-process order (ids ascending, unsorted runs)
        fluid = {key: values[order] for key, values in fluid.items()}
        owned = fluid.pop("owner") == me
        walls = {name: getattr(s, name).numpy()[s.n_active:] for name in names}
        local = ParticleState(*(np.concatenate([fluid[name], walls[name]]) for name in ("x", "v", "m", "rho", "h")),
                              n_fixed=s.n_fixed, device=s.device, arrays=[name for name in names if name in OPTIONAL])
        for name in names:
            getattr(local, name).assign(np.concatenate([fluid[name], walls[name]]))
        ghost = np.flatnonzero(~owned)
        ghost_owner = self._slab_of(fluid["x"][ghost, 0])
        asked = comm.alltoall([fluid["ids"][ghost[ghost_owner == q]] for q in range(comm.size)])
        mine = fluid["ids"]
        send = {q: np.searchsorted(mine, ids) for q, ids in enumerate(asked) if q != me and len(ids)}
        receive = {q: ghost[ghost_owner == q] for q in range(comm.size) if q != me and np.any(ghost_owner == q)}
        self._start(local, owned, MpiHalo(comm, local, receive, send), self.solver.time)
        return int(comm.allreduce(moved))

    def _slab_of(self, x: np.ndarray) -> np.ndarray:
        """The slab (rank) holding each x [m]."""
        if self._slabs.period is not None:
            lo = self._slabs.edges[0]
            x = lo + np.mod(x - lo, self._slabs.period)
        return np.clip(np.searchsorted(self._slabs.edges, x, side="right") - 1, 0, self.comm.size - 1)

    def advance_to(self, t_end: float, callback=None, check_every: int = 10) -> None:
        """Step until ``time == t_end`` (the last step cut to land on it), as :meth:`wsph.solver.Solver.advance_to`:
        ``callback(run)`` after every step, the particles checked every ``check_every`` steps and at the end, and
        a time step that collapses below 1e-6 of the first one stops the run. A rank's
        :class:`~wsph.solver.SimulationDiverged` is raised on every rank alike (so each ends as it would alone,
        its output saved)."""
        from mpi4py import MPI

        if not (isinstance(t_end, numbers.Real) and math.isfinite(t_end)):
            raise ValueError(f"t_end must be a finite time [s], got {t_end!r}")
        while self.time < t_end * (1.0 - 1e-12):
            dt = self.comm.allreduce(self.solver.stable_dt(), op=MPI.MIN)
            if self._dt0 is None:
                self._dt0 = dt
            if not (math.isfinite(dt) and dt > 1e-6 * self._dt0):
                self._check(f"the time step collapsed to {dt:.3g} s (from {self._dt0:.3g} s)")
            self._step(min(dt, t_end - self.time))
            if callback is not None:
                callback(self)
            if check_every and self.steps % check_every == 0:
                self._check()
        self._check()

    def _check(self, collapsed: str | None = None) -> None:
        """Every rank's particles checked (:meth:`wsph.solver.Solver.check`); the first rank's failure raised on
        all (a collapsed time step, ``collapsed``, where no particle is unhealthy)."""
        found = None
        try:
            self.solver.check()
        except SimulationDiverged as exc:
            found = (exc.time, int(self.state.ids.numpy()[exc.particle]) if exc.particle >= 0 else -1, exc.cause)
        failures = [f for f in self.comm.allgather(found) if f is not None]
        if failures:
            t, particle, cause = failures[0]
            raise SimulationDiverged(self.steps, t, particle, cause + " (particle: its id)")
        if collapsed is not None:
            raise SimulationDiverged(self.steps, self.time, -1, collapsed)

    @property
    def clamp_events(self) -> int:
        """The energy clamp events of the run, every rank's owned particles (:attr:`wsph.solver.Solver.clamp_events`;
        collective)."""
        return int(self.comm.allreduce(self._clamps + self._owned_clamps()))

    @property
    def key(self):
        return self.solver.key

    def refresh(self, whole: ParticleState) -> None:
        """Every per-particle array of ``whole`` (the scene's particles in id order, on rank 0; None elsewhere)
        from the particles each rank owns (its fluid, and the walls in its slab)."""
        s = self.state
        ids = s.ids.numpy()
        mine = np.concatenate([np.flatnonzero(self.owned), s.n_active + np.flatnonzero(self.owned_walls)])
        names = per_particle_arrays(s)
        parts = self.comm.gather((ids[mine], {name: getattr(s, name).numpy()[mine] for name in names}), root=0)
        if parts is None:
            return
        index = np.concatenate([p[0] for p in parts])
        for name in names:
            values = getattr(whole, name).numpy()
            values[index] = np.concatenate([p[1][name] for p in parts])
            if not whole.device.is_cpu:
                getattr(whole, name).assign(values)

    def check(self) -> None:
        """Raise ``RuntimeError`` unless every fluid particle is owned by exactly one rank."""
        ids = self.comm.allgather(self.state.ids.numpy()[: self.state.n_active][self.owned])
        every = np.sort(np.concatenate(ids))
        if len(every) != self.n_fluid or np.any(every != np.arange(self.n_fluid)):
            raise RuntimeError(f"{len(every)} owned fluid particles for {self.n_fluid}, or an id owned twice")

    def gather(self, name: str) -> np.ndarray | None:
        """The owned fluid's array ``name``, in id order, on rank 0 (None on the others)."""
        s = self.state
        parts = self.comm.gather((s.ids.numpy()[: s.n_active][self.owned],
                                  getattr(s, name).numpy()[: s.n_active][self.owned]), root=0)
        if parts is None:
            return None
        ids = np.concatenate([p[0] for p in parts])
        return np.concatenate([p[1] for p in parts])[np.argsort(ids)]
