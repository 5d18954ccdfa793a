"""Runs split over domains: a slab decomposition of the particles, each domain's state with its ghosts, and the
halo exchange between the domains at the solver's stages, over MPI (``mpi4py``, the ``mpi`` extra).

A domain owns the particles, fluid and fixed, in its slab of x and holds, as ordinary particles, those within
``reach`` of its slab too (its ghosts: the other domains' particles, across a periodic boundary as well), all in the
one-domain run's order: a pair sum runs in the grid's cell order (every domain's grid has the one-domain run's cell),
then in index order within a cell (Warp's CPU hash grid keeps index order), so an owned particle meets its
neighbours in the order it meets them in one domain. At each stage of :data:`wsph.solver.Solver.STAGES` the ghosts
take their owners' values (:class:`MpiHalo`): what a pair pass reads of any neighbour of an owned particle is then
the owner's value, and the owned particles' results are the one-domain run's bit for bit, with fixed h on full
Verlet lists (recorded at the one-domain run's steps) or on the grid, with adaptive h on the grid, and without
re-sorting (``sort_every = 0``: the particles keep their order): ``tests/test_halo.py`` (domains in one process)
and ``tests/test_mpi.py`` (``mpiexec -n 2`` and ``-n 3``). A ghost's own results, wrong where its neighbourhood
leaves the halo, are overwritten at the next stage, so ``reach`` must hold one neighbour search (at the largest h)
and what the particles move between migrations.

The slabs are cut at quantiles of x weighted by each particle's work (:func:`pair_work`: its neighbour visits in a
step and its passes over particles), so that a domain with the walls of a long tank holds less fluid.
:class:`DistributedRun` steps the ranks at one time step and migrates the particles
to the ranks whose slabs hold them, with every particle owned once (:meth:`DistributedRun.check`), every
``migrate_every`` steps and before any step whose motion the halo would not hold, the Verlet lists' rows going
with their particles.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time
from dataclasses import dataclass

import numpy as np

from .solver import SimulationDiverged, Solver
from .state import ENERGY_ARRAYS, OPTIONAL, PER_PARTICLE, ParticleState

__all__ = ["Slabs", "Domain", "MpiHalo", "DistributedRun", "distributed_config", "rank_device", "pair_work",
           "per_particle_arrays", "state_of", "PARTICLE_WORK", "STAGE_FIELDS", "INTEGRATED"]


def per_particle_arrays(state: ParticleState) -> list[str]:
    """The names of ``state``'s arrays with one value per particle (those its configuration allocates)."""
    return [name for name in PER_PARTICLE if getattr(state, name).shape[0] == state.n]


def state_of(values: dict, n_fixed: int, device, bodies=None) -> ParticleState:
    """A state holding ``values`` (name -> per-particle array, :func:`per_particle_arrays` of a state), the last
    ``n_fixed`` particles fixed, with ``bodies`` (:class:`wsph.bodies.Bodies`: a split run's domains share the
    whole run's) where it has any."""
    energy = values.get("u")
    local = ParticleState(*(values[name] for name in ("x", "v", "m", "rho", "h")), n_fixed=n_fixed, device=device,
                          internal_energy=energy,
                          arrays=[name for name in values if name in OPTIONAL and name not in ENERGY_ARRAYS])
    for name, array in values.items():
        getattr(local, name).assign(array)
    local.bodies = bodies
    return local


PARTICLE_WORK = 6.0  # a particle's passes of a step that visit no neighbour (kick-drift, kick, EOS, grid, time step,
# health), in neighbour visits [-]


def pair_work(config, state: ParticleState) -> np.ndarray:
    """The work of each particle of ``state`` in a step, in neighbour visits: ``PARTICLE_WORK`` and its neighbours
    within the support (a fluid particle's pair passes visit all of them, a fixed particle's wall pass the fluid
    ones)."""
    import warp as wp

    from .neighbours import NeighbourGrid, count_neighbours

    h = state.h.numpy()
    boxed = config.box_lo is not None and config.box_hi is not None
    grid = NeighbourGrid(state.n, float(np.median(h)) * config.support, config.dim,
                         box_lo=config.box_lo if boxed else None, box_hi=config.box_hi if boxed else None,
                         periodic=config.periodic if config.is_periodic else None, device=state.device)
    groups = np.zeros(state.n, dtype=np.int32)
    groups[state.n_active:] = 1
    grid.build(state.x, wp.array(groups, dtype=wp.int32, device=state.device))
    radius = wp.array((config.support * h).astype(np.float32), dtype=float, device=state.device)
    visits = count_neighbours(grid, state.x, radius, n=state.n_active).astype(np.float64)
    if state.n_fixed:
        fixed = count_neighbours(grid, state.x, radius, n=state.n_fixed, start=state.n_active, group=0)
        visits = np.concatenate([visits, fixed.astype(np.float64)])
    return PARTICLE_WORK + visits


@dataclass(frozen=True)
class Domain:
    """One domain of a :class:`Slabs` decomposition.

    Attributes:
        index: the whole state's particles it holds, owned ones and ghosts: its fluid, then its fixed particles,
            each in the whole state's order.
        n_fluid: how many of ``index`` are fluid.
        owned: (len(index),) bool: which of them it owns (those in its slab).
    """

    index: np.ndarray
    n_fluid: int
    owned: np.ndarray


class Slabs:
    """The particles of ``state`` (fluid and fixed alike) split into slabs of x at ``cuts`` [m], each domain with
    its ghosts within ``reach`` [m] of its slab (across the box's period along x where ``config`` makes x
    periodic)."""

    def __init__(self, config, state: ParticleState, cuts, reach: float):
        if not reach > 0.0:
            raise ValueError(f"reach must be > 0 m, got {reach!r}")
        cuts = clear_of_buffers(config, [float(c) for c in cuts], reach, float(state.h.numpy().max()))
        if cuts != sorted(cuts):
            raise ValueError(f"cuts must increase, got {cuts}")
        x = state.x.numpy()[:, 0]
        periodic = bool(config.is_periodic and config.periodic[0])
        self.period = config.box_hi[0] - config.box_lo[0] if periodic else None
        ends = (config.box_lo[0], config.box_hi[0]) if periodic else (-np.inf, np.inf)
        self.edges = [ends[0], *cuts, ends[1]]
        self.home = None if config.inlet_x is None else float(config.inlet_x)  # whose slab holds the free slots
        dead = free_slots(state)
        self.owner = self.owner_of(x, dead)  # whole-state particle -> its domain, and its index there
        self.local = np.full(state.n, -1)
        self.domains = []
        for d in range(len(self.edges) - 1):
            index = np.flatnonzero(self.held(x, dead, self.owner, d, reach))
            owned = self.owner[index] == d
            self.domains.append(Domain(index, int(np.count_nonzero(index < state.n_active)), owned))
            self.local[index[owned]] = np.flatnonzero(owned)

    @classmethod
    def balanced(cls, config, state: ParticleState, domains: int, reach: float,
                 work: np.ndarray | None = None) -> Slabs:
        """``domains`` slabs with equal shares of the work, cut at the weighted quantiles of x: ``work`` per
        particle (every one of ``state``), None for :func:`pair_work`'s; all ones balance the particle counts."""
        if isinstance(domains, bool) or not isinstance(domains, int) or domains < 1:
            raise ValueError(f"domains must be an integer >= 1, got {domains!r}")
        work = pair_work(config, state) if work is None else np.asarray(work, dtype=np.float64)
        work = np.where(free_slots(state), 0.0, work)  # a free slot is parked outside: no share of the cuts
        if work.shape != (state.n,) or not np.all(np.isfinite(work) & (work >= 0.0)) or not work.sum() > 0.0:
            raise ValueError(f"work must be {state.n} finite values >= 0, not all 0")
        x = state.x.numpy()[:, 0].astype(np.float64)
        order = np.argsort(x, kind="stable")
        share = np.cumsum(work[order]) / work.sum()
        cuts = []
        for k in range(1, domains):
            at = min(int(np.searchsorted(share, k / domains)), len(x) - 2)  # the first particle past the share
            cuts.append(0.5 * (x[order[at]] + x[order[at + 1]]))
        return cls(config, state, cuts, reach)

    def owner_of(self, x: np.ndarray, dead: np.ndarray) -> np.ndarray:
        """The slab owning each particle at x [m]: its position's, a free slot (``dead``) the inlet's."""
        owner = self.slab_of(x)
        if self.home is not None:
            owner[dead] = self.slab_of(np.array([self.home]))[0]
        return owner

    def held(self, x: np.ndarray, dead: np.ndarray, owner: np.ndarray, d: int, reach: float) -> np.ndarray:
        """Which particles domain d holds: those it owns, and the live ones within ``reach`` [m] of its slab."""
        return (owner == d) | (self.within(x, d, reach) & ~dead)

    def move_cuts(self, cuts) -> None:
        """New cuts [m], as many as before and increasing, for :meth:`slab_of` and :meth:`within` (the domains
        listed at construction stay as they were)."""
        cuts = [float(c) for c in cuts]
        if len(cuts) != len(self.edges) - 2 or cuts != sorted(cuts):
            raise ValueError(f"cuts must be {len(self.edges) - 2} increasing positions [m], got {cuts}")
        self.edges = [self.edges[0], *cuts, self.edges[-1]]

    def slab_of(self, x: np.ndarray) -> np.ndarray:
        """The slab holding each x [m] (taken into the period where x is periodic)."""
        if self.period is not None:
            x = self.edges[0] + np.mod(x - self.edges[0], self.period)
        return np.clip(np.searchsorted(self.edges, x, side="right") - 1, 0, len(self.edges) - 2)

    def within(self, x: np.ndarray, d: int, reach: float) -> np.ndarray:
        """Which x [m] lie in slab d or within ``reach`` [m] of it (through the period too)."""
        lo, hi = self.edges[d], self.edges[d + 1]
        near = (x >= lo - reach) & (x < hi + reach)
        if self.period is not None:
            for shift in (-self.period, self.period):
                near |= (x + shift >= lo - reach) & (x + shift < hi + reach)
        return near

    def local_state(self, state: ParticleState, d: int) -> ParticleState:
        """Domain d's particles (its fluid, then its fixed ones) with every per-particle array of ``state``."""
        dom = self.domains[d]
        values = {name: getattr(state, name).numpy()[dom.index] for name in per_particle_arrays(state)}
        return state_of(values, len(dom.index) - dom.n_fluid, state.device, state.bodies)

    def ghosts(self, d: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """owner -> (local indices in domain d of the ghosts it owns, their local indices in the owner's domain)."""
        dom = self.domains[d]
        ghost = np.flatnonzero(~dom.owned)
        owners = self.owner[dom.index[ghost]]
        return {int(q): (ghost[owners == q], self.local[dom.index[ghost[owners == q]]]) for q in np.unique(owners)}


# what each halo-exchange stage brings up to date (Solver.STAGES): the arrays the passes before it write, and which
# ghosts (the fluid, the fixed particles or all): "density" follows the density pass or the EOS, "walls" the wall
# state, "gradient" the density gradient, "forces" the force pass. Nothing at "drifted": a ghost's own kick and
# kick-drift (INTEGRATED), from its owner's state and the rates exchanged at the other stages, give its owner's
# numbers bit for bit. What no pass writes (m, ids, the bodies' and open boundaries' bookkeeping) is never
# exchanged. tests/test_halo.py checks the table against what each stage changes in every scene a split run takes,
# tests/test_mpi.py that leaving an array out shows in the numbers.
STAGE_FIELDS = {
    "drifted": ("all", ()),
    "density": ("fluid", ("rho", "h", "omega", "p", "c", "div_v", "curl_v")),
    "walls": ("fixed", ("rho", "rho_pred", "p", "c", "v_wall")),
    "gradient": ("fluid", ("grad_rho", "renorm")),
    "forces": ("fluid", ("a", "drho", "dt_p", "du", "force_scale", "grad_c", "v_sig")),
}
INTEGRATED = ("x", "v", "v_pred", "u", "u_pred", "rho", "rho_pred", "alpha", "v_shift", "p", "c")  # what the kicks
# write (integrate.py)


class MpiHalo:
    """A rank's halo exchange over MPI, a ``halo_exchange`` for :class:`wsph.solver.Solver`: at each stage the
    arrays that stage's passes wrote (:data:`STAGE_FIELDS`) take their owners' values in its ghosts, packed in one
    byte buffer per rank and sent in one ``Alltoallv``.

    Args:
        comm: the mpi4py communicator.
        state: this rank's particles.
        receive: rank -> the local indices of this rank's ghosts it owns (in the order it sends them).
        send: rank -> the local indices of the particles it holds as ghosts (in the order it receives them).
    """

    def __init__(self, comm, state: ParticleState, receive: dict, send: dict):
        self.comm, self.state, self.receive, self.send = comm, state, receive, send
        present = set(per_particle_arrays(state))
        self.seconds = 0.0  # wall time spent in the exchanges [s]
        self.sent = 0  # bytes sent to the other ranks in the exchanges
        self.waited = 0.0  # of seconds, the time in Alltoallv: the transfer, and waiting for the slowest rank [s]
        self._plans = {}
        for stage, (which, fields) in STAGE_FIELDS.items():
            names = [name for name in fields if name in present]
            width = sum(self._row_bytes(name) for name in names)
            pick = {"all": lambda i: np.ones(len(i), dtype=bool), "fluid": lambda i: i < state.n_active,
                    "fixed": lambda i: i >= state.n_active}[which]
            out = [send.get(q, np.zeros(0, dtype=np.int64)) for q in range(comm.size)]
            into = [receive.get(q, np.zeros(0, dtype=np.int64)) for q in range(comm.size)]
            out, into = [i[pick(i)] for i in out], [i[pick(i)] for i in into]
            self._plans[stage] = ([(name, self._row_bytes(name)) for name in names], width,
                                  np.concatenate(out).astype(np.int64),
                                  np.concatenate(into).astype(np.int64), [len(i) * width for i in out],
                                  [len(i) * width for i in into])

    def _row_bytes(self, name: str) -> int:
        import warp as wp

        return int(wp.types.type_size_in_bytes(getattr(self.state, name).dtype))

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
        from mpi4py import MPI

        start = time.perf_counter()
        names, width, out, into, out_bytes, into_bytes = self._plans[stage]
        if names:
            values = [getattr(self.state, name).numpy() for name, _ in names]
            packed = np.empty((len(out), width), dtype=np.uint8)
            column = 0
            for v, (_, size) in zip(values, names, strict=True):
                packed[:, column:column + size] = v[out].view(np.uint8).reshape(len(out), size)
                column += size
            self.sent += packed.nbytes
            unpacked = np.empty((len(into), width), dtype=np.uint8)
            sending = time.perf_counter()
            self.comm.Alltoallv([packed, (out_bytes, np.cumsum(out_bytes) - out_bytes), MPI.BYTE],
                                [unpacked, (into_bytes, np.cumsum(into_bytes) - into_bytes), MPI.BYTE])
            self.waited += time.perf_counter() - sending
            column = 0
            for v, (name, size) in zip(values, names, strict=True):
                v[into] = np.ascontiguousarray(unpacked[:, column:column + size]).view(v.dtype).reshape(
                    (len(into), *v.shape[1:]))
                column += size
                if not self.state.device.is_cpu:  # numpy() is a copy there
                    getattr(self.state, name).assign(v)
        self.seconds += time.perf_counter() - start


def rank_device(comm, device: str) -> str:
    """The Warp device of this rank for a run split over ``comm``'s ranks: ``"cuda"`` (no ordinal) gives each rank
    a GPU of its node, ``cuda:<local rank mod the node's visible GPUs>`` (the local rank among the ranks that share
    the node's memory, ``MPI_COMM_TYPE_SHARED``), so that the ranks of a node spread over its GPUs; any other device
    is every rank's as given. ``ValueError`` for ``"cuda"`` where this node has no CUDA device. The halo goes
    through host memory (:class:`MpiHalo` copies each stage's rows to NumPy and back)."""
    if device != "cuda":
        return device
    import warp as wp
    from mpi4py import MPI

    visible = wp.get_cuda_device_count()
    if visible == 0:
        raise ValueError("device 'cuda' (a GPU per rank): this node has no CUDA device")
    local = comm.Split_type(MPI.COMM_TYPE_SHARED).Get_rank()
    return f"cuda:{local % visible}"


def free_slots(state: ParticleState) -> np.ndarray:
    """(n,) bool: the open boundaries' free slots (``DEAD``) among a state's particles (none without)."""
    from .open_boundaries import DEAD

    dead = np.zeros(state.n, dtype=bool)
    if state.kind.shape[0] == state.n:
        dead[: state.n_active] = state.kind.numpy()[: state.n_active] == DEAD
    return dead


def clear_of_buffers(config, cuts: list[float], reach: float, h_max: float) -> list[float]:
    """``cuts`` [m] moved out of the open boundaries' zones (none without): each buffer with the fluid its particles
    read across their plane (their mirror points' supports) and ``reach`` about it, wholly inside one slab, so that
    a buffer particle and all it reads are one rank's and no rank holds another's buffer particles as ghosts;
    ``ValueError`` where the slabs cannot keep them clear."""
    if config.inlet_x is None or not cuts:
        return cuts
    length, support = config.buffer_length, config.support * h_max
    zones = ((config.inlet_x - length - reach, config.inlet_x + length + support + reach),
             (config.outlet_x - length - support - reach, config.outlet_x + length + reach))
    moved = []
    for cut in cuts:
        for lo, hi in zones:
            if lo < cut < hi:
                cut = lo if cut - lo < hi - cut else hi
        moved.append(cut)
    if any(b <= a for a, b in zip(moved, moved[1:], strict=False)) or any(lo < c < hi for c in moved
                                                                         for lo, hi in zones):
        raise ValueError(f"{len(cuts) + 1} slabs cannot keep the open boundaries' buffers and the fluid they read "
                         f"({zones[0][0]:.3g}..{zones[0][1]:.3g} m, {zones[1][0]:.3g}..{zones[1][1]:.3g} m) each in "
                         "one slab: split the run over fewer ranks")
    return moved


def distributed_config(config):
    """``config`` as a run split over ranks takes it: full neighbour lists (no half lists) and no re-sorting
    (``sort_every = 0``)."""
    return dataclasses.replace(config, half_list=False, sort_every=0)


H_GROWTH = 1.25  # adaptive h: the largest growth of h in one step the halo allows for [-]
REBALANCE = 1.10  # at a migration, the busiest rank's load over the mean above which the cuts move [-] (with
# balance="time", above the timing noise of shared machines, some 5%)
BALANCE_AFTER = 5  # the steps after which the ranks first compare their loads (and migrate where they differ)
BALANCES = ("work", "time")  # what the re-balancing evens out (DistributedRun's balance)
BINS_PER_RANK = 64  # the resolution of the work histogram the cuts are moved by [-]
MARGIN = 0.5  # the halo beyond the neighbour search at a migration, in supports at the largest h [-]


class DistributedRun:
    """A run split over the ranks of ``comm``: each rank steps its slab of the particles with its ghosts, one time
    step for all (the smallest), and migrates: the particles move to the rank whose slab holds them and every rank
    takes its ghosts anew (no particle lost or held twice: :meth:`check`), every ``migrate_every`` steps or sooner
    where the halo would not hold the next neighbour search, the cuts moving where the ranks' loads differ by more
    than ``REBALANCE`` (their work, or their busy times: ``balance``; first after ``BALANCE_AFTER`` steps). With
    Verlet lists (fixed h on the CPU) the ranks re-record their lists at the steps one process would (the largest
    displacement over all ranks decides), and a migrating particle takes its list row along (its neighbours by id:
    within the lists' reach and twice half the skin of it, so held by its new rank).

    The halo condition, checked before every step with the step's own bound on the motion: every particle within
    the neighbour search of an owned particle is held, ``S h_max + 2 (D + dt (|v|_max + dt |a|_max / 2)) <= reach``,
    with S the search in lengths of h (the support, times ``search_factor`` and ``H_GROWTH`` with adaptive h), D
    the largest displacement since the last migration and h_max the largest h, over all ranks; with lists, S is
    the lists' reach (``1 + neighbour_skin`` supports) and D holds what the particles may move until the next
    recording (half the skin and two steps more). It rests on the step's velocity and acceleration, and on h
    growing less than ``H_GROWTH`` times in a step (checked: ``RuntimeError`` past it). A failure on one rank
    while the particles migrate is raised on every rank.

    The particles are keyed by their index in the whole run's state (``slot``): the one-process order, which open
    boundaries keep while they hand a freed slot a new id. Their transfer runs over the whole run's slots in that
    order on every rank alike (:meth:`_open_transfer`: the free slots, the next id and the mass ledger in
    :attr:`open_flow`, alike on every rank); a free slot belongs to the inlet's rank, the cuts keep each buffer and
    the fluid it reads in one slab (:func:`clear_of_buffers`), and a new particle in a slot another rank held
    migrates to the inlet's rank within its step, before the rates.

    Args:
        comm: an mpi4py communicator; one domain per rank.
        config: the configuration, without half lists or re-sorting (``sort_every = 0``; ``ValueError`` naming the
            setting otherwise: :func:`distributed_config` sets them).
        state: the whole scene's particles, alike on every rank (each keeps its part), in the order one process
            steps them.
        reach: the halo [m], > 0, or None (the default) for the search ``S h_max``, with lists twice half the skin,
            and a margin of ``MARGIN`` supports at h_max (8 steps' motion where that is more), taken anew at each
            migration; a given reach below the search (and skin) is refused.
        migrate_every: the most steps between migrations, >= 1.
        balance: what the re-balancing evens out: ``"work"`` (the default) — each rank's owned particles' work in a
            step in neighbour visits (:func:`pair_work`: particles times neighbours, the same on any machine, so the
            cuts are reproducible) — or ``"time"``, each rank's measured busy time since the last migration (what
            the work misses too: the walls' passes, the ghosts' integration, a slower node).
        resume: ``(values, arrays)`` of a checkpoint (:meth:`snapshot`, or a one-domain solver's
            :meth:`wsph.solver.Solver.snapshot`) whose particles ``state`` holds, in its order: the run goes on from
            its time, steps and first time step with its h range, and takes its full Verlet lists (rows of slots)
            where it has them, so that it steps as the run that wrote it would have, on any number of ranks.
            None (the default): a new run.
    """

    def __init__(self, comm, config, state: ParticleState, reach: float | None = None, migrate_every: int = 50,
                 resume=None, balance: str = "work"):
        for name, bad, why in (("half_list", config.half_list is not False, "False"),
                               ("sort_every", config.sort_every != 0, "0")):
            if bad:
                raise ValueError(f"a run split over ranks needs {name} = {why} (distributed_config(config) sets it)")
        if balance not in BALANCES:
            raise ValueError(f"balance must be one of {', '.join(BALANCES)}, got {balance!r}")
        self.balance = balance
        if isinstance(migrate_every, bool) or not isinstance(migrate_every, int) or migrate_every < 1:
            raise ValueError(f"migrate_every must be an integer >= 1, got {migrate_every!r}")
        if reach is not None and not (isinstance(reach, numbers.Real) and math.isfinite(reach) and reach > 0.0):
            raise ValueError(f"reach must be None or a positive, finite length [m], got {reach!r}")
        self.comm, self.config, self.migrate_every = comm, config, migrate_every
        self._given_reach = reach
        h = state.h.numpy()
        self.h_range = (float(h.min()), float(np.median(h)), float(h.max()))  # the whole run's, on every rank
        values, arrays = resume if resume is not None else ({}, {})
        if resume is not None:
            self.h_range = tuple(float(v) for v in values["h_range"])
            for name in Solver.BODY_STATE if state.bodies is not None else ():  # alike on every rank
                getattr(state.bodies, name).assign(arrays[f"bodies/{name}"])
        self._walls = config.kernel_key().walls
        self._moving = state.bodies is not None and state.bodies.moving  # the lists follow the walls too
        self._whole_walls = _WholeWalls(comm, state) if state.bodies is not None else None
        self._lists = config.kernel_key().neighbour_list  # Verlet lists, where the solver keeps them (the CPU)
        if self._lists:
            self._search = (1.0 + config.neighbour_skin) * config.support
            self._skin_slack = 0.5 * config.neighbour_skin * config.support * self.h_range[0]
        else:
            self._search = config.support * (config.search_factor * H_GROWTH if config.adaptive_h else 1.0)
            self._skin_slack = 0.0
        least = self._search * self.h_range[2] + 2.0 * self._skin_slack
        if reach is not None and reach < least:
            raise ValueError(f"reach must be at least {least:.4g} m (the neighbour search at the largest h"
                             f"{' and the lists skin' if self._lists else ''}), got {reach!r}")
        self.reach = self._reach_for(self.h_range[2], 0.0)
        self.n_fluid, self.n = state.n_active, state.n
        slabs = Slabs.balanced(config, state, comm.size, self.reach)
        self._slabs = slabs
        lengths = [(a, config.box_hi[a] - config.box_lo[a]) for a in range(config.dim)
                   if config.is_periodic and config.periodic[a]]
        self._periods = lengths  # the periodic axes and their lengths [m], for the displacements
        self.steps = int(values.get("steps", 0))
        self.migrations = 0  # migrations so far
        self.rebalances = 0  # migrations at which the cuts moved
        self._h_max = None  # the largest h at the last step [m]
        self._balanced_once = False
        self.migrated = 0  # particles that changed rank, all migrations together
        # energy clamp events of the solvers before the last migration, owned particles (a restart's on rank 0)
        self._clamps = int(values.get("clamp_events", 0)) if comm.rank == 0 else 0
        self._dt0 = values.get("dt0")
        if comm.rank == 0:  # the kernels compiled by one process, then loaded by the others (Warp builds a module
            import warp as wp  # in a folder of its own and renames it into the cache: N ranks would compile N times)

            from ._solver_kernels import build

            for kernel in build(config.kernel_key()).values():
                wp.load_module(kernel.module, device=state.device)
        comm.Barrier()
        self.open_flow = None  # the open boundaries' bookkeeping over the whole run, alike on every rank
        if config.inlet_x is not None:
            from .open_boundaries import OpenFlow

            self.open_flow = state.open = OpenFlow(state)
            for name in Solver.OPEN_STATE if resume is not None else ():
                getattr(self.open_flow, name).assign(arrays[f"open/{name}"])
            names = per_particle_arrays(state)
            self._scratch = state_of({name: getattr(state, name).numpy()[: state.n_active] for name in names}, 0,
                                     state.device)
            self._scratch_host = {name: getattr(self._scratch, name).numpy().copy() for name in names}
        local = slabs.local_state(state, comm.rank)
        owned = slabs.domains[comm.rank].owned
        lists = None
        if values.get("lists") == "full" and self._lists:  # the whole run's rows, to the ids this rank holds
            lists = self._local_rows(*_held_rows(arrays, state, slabs.domains[comm.rank].index, owned))
            if comm.allreduce(lists is None):  # a row names a particle no halo holds: every rank records anew
                lists = None
                if comm.rank == 0:
                    import warnings

                    warnings.warn("resume: the checkpoint's neighbour lists reach past this run's halo; they are "
                                  "recorded anew (the run goes on to round-off, not bit for bit)", stacklevel=2)
        self._start(local, owned, MpiHalo.from_slabs(comm, slabs, local), values.get("time"), lists,
                    slabs.domains[comm.rank].index)
        self._lists = self.solver.key.neighbour_list

    def _open_transfer(self, t: float, dt: float) -> tuple[int, int]:
        """The particles across the open boundaries in a step of ``dt`` [s] to ``t``, over the whole run's slots in
        their order as one process does it (the solver's ``open_transfer``; collective): every rank gathers the
        buffer particles and the fluid by the planes that the ranks own into a whole-run scratch state, runs the
        one-thread ``open_transfer`` pass on it with the whole run's free slots, ids and mass ledger (alike on every
        rank), and takes back what it changed into the particles it holds; a new particle takes a free slot of the
        inlet's rank. Returns (created, an inflow that found no slot: 1) as the whole run counts them."""
        from . import parallel
        from .open_boundaries import DEAD, FLUID, INLET, OUTLET, CapacityExhausted

        cfg, s, of, n = self.config, self.state, self.open_flow, self.state.n_active
        kind, x = s.kind.numpy()[:n], s.x.numpy()[:n, 0]
        near = (kind == INLET) | (kind == OUTLET) | ((kind == FLUID) & (
            (x >= cfg.outlet_x - cfg.buffer_length) | (x < cfg.inlet_x - cfg.buffer_length)))
        mine = np.flatnonzero(near & self.owned[:n])
        names = list(self._scratch_host)
        start = time.perf_counter()
        parts = self.comm.allgather((self.slot[mine], {name: getattr(s, name).numpy()[mine] for name in names}))
        self._waited += time.perf_counter() - start
        host, scratch = self._scratch_host, self._scratch
        host["kind"][:] = FLUID  # every other slot: fluid that crosses nothing, outside the outlet's section
        host["x"][:] = (cfg.inlet_x, 0.0, 0.0)
        counts = of.count.numpy()
        free = of.free.numpy()[: counts[0]].copy()
        host["kind"][free] = DEAD
        slots = np.concatenate([p[0] for p in parts]).astype(np.int64)
        for name in names:
            host[name][slots] = np.concatenate([p[1][name] for p in parts])
            getattr(scratch, name).assign(host[name])
        inputs = [self._whole_params, t, dt, scratch.arrays, scratch.ids, of.free, of.count, of.flow, of.outlet]
        parallel.launch_plain(self.solver.kernels["open_transfer"], 1, inputs, s.device)
        _, _, created, exhausted = (int(v) for v in of.count.numpy())
        if exhausted:  # on every rank alike
            raise CapacityExhausted(f"open boundaries: no free slot for an inflow particle at t = {t:.6g} s "
                                    f"(capacity {of.capacity} active slots, all live): build the state with more "
                                    "free slots")
        kinds = scratch.kind.numpy()
        changed = np.union1d(slots, free[kinds[free] != DEAD])
        where = np.minimum(np.searchsorted(self.slot, changed), len(self.slot) - 1)
        held = self.slot[where] == changed
        local, whole = where[held], changed[held]
        for name in names:  # every copy this rank holds
            values = getattr(s, name).numpy()
            values[local] = getattr(scratch, name).numpy()[whole]
            if not s.device.is_cpu:
                getattr(s, name).assign(values)
        self._x0[local] = s.x.numpy()[local]  # a slot filled or freed moved by the transfer, not by the flow
        self.solver.open.outlet.assign(of.outlet)
        live = s.kind.numpy()[local] != DEAD
        moved = local[live & self.owned[local]]
        misplaced = np.any(self._slabs.slab_of(s.x.numpy()[moved, 0]) != self.comm.rank) if len(moved) else False
        self._misplaced = bool(self.comm.allreduce(bool(misplaced)))
        return created, exhausted

    def _largest(self, value: float) -> float:
        from mpi4py import MPI

        start = time.perf_counter()
        value = float(self.comm.allreduce(value, op=MPI.MAX))
        self._waited += time.perf_counter() - start
        return value

    def _reach_for(self, h_max: float, motion: float) -> float:
        """The halo [m] at a migration: the search at the largest h [m] and a margin (``motion``: the largest
        distance a particle moves in a step [m])."""
        if self._given_reach is not None:
            return float(self._given_reach)
        return self._search * h_max + 2.0 * self._skin_slack + max(MARGIN * self.config.support * h_max, 8.0 * motion)

    def _start(self, local: ParticleState, owned: np.ndarray, halo: MpiHalo, at, lists, slot: np.ndarray) -> None:
        if hasattr(self, "halo"):  # a migration: what the last solver counted carries on
            halo.seconds, halo.sent, halo.waited = self.halo.seconds, self.halo.sent, self.halo.waited
            self._clamps += self._owned_clamps()
        self.state, self.owned, self.halo = local, owned, halo
        self.slot = np.asarray(slot, dtype=np.int64)  # each particle's index in the whole run (ascending)
        self._waited = 0.0  # this rank's waits at collectives since the migration [s]
        walls = None
        if self._whole_walls is not None:
            self._whole_walls.hold(local, owned, self.slot)
            walls = self._whole_walls
        self.solver = Solver(self.config, local, halo_exchange=halo, time=at, h_range=self.h_range,
                             largest=self._largest, ghosts=~owned, body_walls=walls,
                             open_transfer=self._open_transfer if self.open_flow is not None else None)
        if self.open_flow is not None:  # the transfer over the whole run's slots: its n_active the whole run's
            from ._solver_kernels import SphParams

            self._whole_params = SphParams()
            for name in SphParams.vars:
                setattr(self._whole_params, name, getattr(self.solver.params, name))
            self._whole_params.n_active = self.n_fluid
            self.solver.open.outlet.assign(self.open_flow.outlet)
        self._busy_from = time.perf_counter()  # this rank's time since the migration, less its waits
        self._waited = 0.0
        self._halo_waited = halo.waited
        self.solver.steps = self.steps
        if lists is not None and self.solver.key.neighbour_list:
            self.solver.adopt_lists(lists)
        self._x0 = local.x.numpy().copy()  # the positions at the migration
        self._since = 0  # steps since the migration

    def _owned_clamps(self) -> int:
        """The energy clamp events of the fluid this rank owns (a ghost's are its owner's)."""
        if not self.solver.key.energy:
            return 0
        n = self.state.n_active
        return int(self.solver.params.clamps.numpy()[:n][self.owned[:n]].sum())

    @property
    def ghost_fraction(self) -> float:
        """This rank's ghosts (fluid and fixed) per particle it owns [-]."""
        return float(np.count_nonzero(~self.owned)) / max(1, int(np.count_nonzero(self.owned)))

    @property
    def time(self) -> float:
        """The run's time [s]."""
        return self.solver.time

    def _bounds(self, dt: float) -> tuple[float, float]:
        """This rank's (halo its particles need in a step of ``dt`` [s] [m], the largest distance one moves in it
        [m])."""
        s = self.state
        d = s.x.numpy() - self._x0
        for a, length in self._periods:
            d[:, a] -= length * np.round(d[:, a] / length)
        moved = math.sqrt(float(np.max(np.einsum("ij,ij->i", d, d))))
        v, acc = s.v.numpy(), s.a.numpy()
        motion = dt * (math.sqrt(float(np.max(np.einsum("ij,ij->i", v, v))))
                       + 0.5 * dt * math.sqrt(float(np.max(np.einsum("ij,ij->i", acc, acc)))))
        if s.v_shift.shape[0] == s.n:  # the shifting's drift
            motion += dt * math.sqrt(float(np.max(np.einsum("ij,ij->i", s.v_shift.numpy(), s.v_shift.numpy()))))
        if self._lists:  # until the next recording: half the skin, and two steps to see it
            moved += self._skin_slack + motion
        return self._search * float(s.h.numpy().max()) + 2.0 * (moved + motion), motion

    def _next_dt(self) -> float:
        """The ranks' smallest stable time step [s], the particles migrated first where the step needs it."""
        dt = self.solver.stable_dt()
        both = self._need(dt)
        if self._h_max is not None and both[3] > H_GROWTH * self._h_max:  # every rank alike
            raise RuntimeError(f"h grew from {self._h_max:.4g} to {both[3]:.4g} m in a step, past the {H_GROWTH:g} "
                               "times the halo allows for: give a larger reach")
        self._h_max = float(both[3])
        due = self._since >= self.migrate_every or both[1] > self.reach
        if not due and self._since >= BALANCE_AFTER and not self._balanced_once:
            self._balanced_once = True  # the first cuts from measured times, as soon as there are some
            due = self._imbalance() > REBALANCE
        if due:  # with lists, each particle takes its row along
            self.reach = self._reach_for(float(both[3]), float(both[2]))
            self._rebalance()
            self.migrated += self.migrate()
            self.migrations += 1
            if self._need(dt)[1] > self.reach:  # every rank alike
                raise RuntimeError(f"a step of {-both[0]:.3g} s moves the particles further than the halo (reach "
                                   f"{self.reach:.4g} m) holds: give a larger reach")
        return float(-both[0])

    def _imbalance(self) -> float:
        """The busiest rank's load over the mean [-] (collective), in ``balance``'s measure: its owned particles'
        work (kept per particle in ``_weights``) or its busy time since the last migration, outside the collectives
        (``_busy``)."""
        if self.balance == "work":
            self._weights = self.work()
            load = float(self._weights.sum())
        else:
            self._busy = max(0.0, time.perf_counter() - self._busy_from - self._waited
                             - (self.halo.waited - self._halo_waited))
            load = self._busy
        loads = np.array(self.comm.allgather(load))
        return float(loads.max() / max(loads.mean(), 1e-300))

    def work(self) -> np.ndarray:
        """The work of each particle this rank owns in a step, in neighbour visits (:func:`pair_work`), in index
        order."""
        return pair_work(self.config, self.state)[self.owned]

    def work_imbalance(self) -> float:
        """The busiest rank's work (particles times neighbours, :meth:`work`) over the mean [-] (collective)."""
        loads = np.array(self.comm.allgather(float(self.work().sum())))
        return float(loads.max() / max(loads.mean(), 1e-300))

    def _rebalance(self) -> None:
        """Move the cuts (collective) where the busiest rank's load exceeds the mean by ``REBALANCE``
        (:meth:`_imbalance`): each rank's owned particles weighted by their work (or with ``balance="time"`` its
        busy time spread over them by their work: ``PARTICLE_WORK`` and their recorded neighbours, with lists),
        summed in a histogram of x over all ranks, the cuts at its quantiles (rank 0's, sent to all), where every
        slab keeps fluid."""
        from mpi4py import MPI

        comm = self.comm
        if comm.size == 1 or not self._imbalance() > REBALANCE:
            return
        s, mine = self.state, np.flatnonzero(self.owned)
        if self.balance == "work":
            work = self._weights
        else:
            work = np.full(s.n, PARTICLE_WORK)
            if self._lists:
                lists = self.solver.lists
                work[: s.n_active] += lists.nbr_count.numpy()
                if self.solver.key.walls:
                    work[s.n_active:] += lists.wall_count.numpy()
            work = work[mine] * (self._busy / max(float(work[mine].sum()), 1e-300))
        live = ~free_slots(s)[mine]  # (parked outside: no part of the histogram)
        mine, work = mine[live], work[live]
        x = s.x.numpy()[mine, 0].astype(np.float64)
        slabs = self._slabs
        if slabs.period is not None:
            lo, hi = slabs.edges[0], slabs.edges[0] + slabs.period
            x = lo + np.mod(x - lo, slabs.period)
        else:
            lo = -comm.allreduce(-float(x.min()) if len(x) else -np.inf, op=MPI.MAX)
            hi = comm.allreduce(float(x.max()) if len(x) else -np.inf, op=MPI.MAX)
        bins = BINS_PER_RANK * comm.size
        fluid = mine < s.n_active
        histogram = np.stack([np.histogram(x, bins, range=(lo, hi), weights=work)[0],
                              np.histogram(x[fluid], bins, range=(lo, hi))[0].astype(np.float64)])
        histogram = comm.reduce(histogram, op=MPI.SUM, root=0)
        cuts = None
        if comm.rank == 0 and hi > lo and histogram[0].sum() > 0.0:
            edges = np.linspace(lo, hi, bins + 1)
            share = np.concatenate([[0.0], np.cumsum(histogram[0])]) / histogram[0].sum()
            cuts = np.interp(np.arange(1, comm.size) / comm.size, share, edges)
            fluid_share = np.concatenate([[0.0], np.cumsum(histogram[1])])
            bounds = np.interp(np.concatenate([[lo], cuts, [hi]]), edges, fluid_share)
            if not (np.all(np.isfinite(cuts)) and np.all(np.diff(cuts) > 0.0) and np.all(np.diff(bounds) >= 1.0)):
                cuts = None  # a slab without fluid, or cuts that do not increase: keep the old ones
            try:
                cuts = None if cuts is None else clear_of_buffers(self.config, list(cuts), self.reach, self._h_max
                                                                  or self.h_range[2])
            except ValueError:
                cuts = None
        cuts = comm.bcast(cuts, root=0)
        if cuts is not None:
            slabs.move_cuts(cuts)
            self.rebalances += 1

    def _need(self, dt: float) -> np.ndarray:
        """(-dt [s], the halo the next step needs [m], a step's largest motion [m], the largest h [m]), the
        largest over the ranks."""
        from mpi4py import MPI

        need, motion = self._bounds(dt if math.isfinite(dt) else 0.0)
        both = np.array([-dt, need, motion, float(self.state.h.numpy().max())])
        both[~np.isfinite(both)] = np.inf  # every rank reduces the same numbers (a NaN's MAX is not defined)
        start = time.perf_counter()
        self.comm.Allreduce(MPI.IN_PLACE, both, op=MPI.MAX)
        self._waited += time.perf_counter() - start
        return both

    def stable_dt(self) -> float:
        """The ranks' smallest stable time step [s] (collective), the particles migrated first where the halo
        needs it: the bound a following :meth:`step` may take, or less (a coupled integrator's step)."""
        self._checked = self._next_dt()
        return self._checked

    def step(self, dt: float | None = None) -> float:
        """One step of ``dt`` [s], at most the last :meth:`stable_dt` (``ValueError`` past it: the halo holds that
        step's motion), or by default at the ranks' smallest stable time step; returns it [s]."""
        if dt is None:
            dt = self.stable_dt()
        elif not (isinstance(dt, numbers.Real) and 0.0 < dt <= getattr(self, "_checked", 0.0)):
            raise ValueError(f"dt must be in (0, stable_dt()] = (0, {getattr(self, '_checked', 0.0):.4g}] s (call "
                             f"stable_dt() first), got {dt!r}")
        self._checked = 0.0
        self._step(float(dt))
        return float(dt)

    @property
    def bodies(self):
        """The rigid bodies (:class:`wsph.bodies.Bodies`, alike on every rank), or None."""
        return self.solver.bodies

    def _step(self, dt: float) -> None:
        self._misplaced = False
        self.solver.drift(dt)
        if self._misplaced:  # a new particle in a free slot another rank held: to the inlet's rank before the rates
            self.migrated += self.migrate()
            self.migrations += 1
            self.solver.invalidate_lists()  # as one process records them anew after a new particle
        self.solver.finish(dt)
        self.steps += 1
        self._since += 1

    def migrate(self) -> int:
        """Every particle to the rank whose slab holds it, the ghosts anew within :attr:`reach` (with lists, each
        owned particle's row along); returns how many changed rank."""
        self._check()  # a particle with no finite position would belong to no slab
        s, comm, me = self.state, self.comm, self.comm.rank
        names = per_particle_arrays(s)
        mine = np.flatnonzero(self.owned)
        records = {name: getattr(s, name).numpy()[mine].copy() for name in names} | {"slot": self.slot[mine]}
        rows = self._rows_by_id()
        if rows is not None:
            records["x_ref"] = rows[3][mine]
        slabs = self._slabs
        x = records["x"][:, 0]
        dead = np.zeros(len(x), dtype=bool)
        if "kind" in records:  # the free slots stay with the inlet's rank
            from .open_boundaries import DEAD

            dead = (records["kind"] == DEAD) & (mine < s.n_active)
        owner = slabs.owner_of(x, dead)
        moved = int(np.count_nonzero(owner != me))
        outgoing = []
        for q in range(comm.size):
            near = slabs.held(x, dead, owner, q, self.reach)
            part = {"owner": owner[near]} | {name: values[near] for name, values in records.items()}
            if rows is not None:  # the rows of the particles q will own
                counts, starts, flat = rows[0][mine[near]], rows[1][mine[near]], rows[2]
                counts = np.where((owner[near] == q) & ~dead[near], counts, 0)  # a free slot's row: none
                part["row_count"], part["rows"] = counts, flat[_ragged(starts, counts)]
            outgoing.append(part)
        kept = outgoing[me]  # this rank's own part stays here, unpickled
        outgoing[me] = None
        incoming = comm.alltoall(outgoing)
        incoming[me] = kept
        flat = np.concatenate([part.pop("rows") for part in incoming]) if rows is not None else None
        held = {key: np.concatenate([part[key] for part in incoming]) for key in incoming[0]}
        order = np.argsort(held["slot"], kind="stable")  # the one-process order: slots ascending, fluid first
        lists = None
        if rows is not None:
            counts = held.pop("row_count")
            lists = self._local_rows(held["slot"][order], counts[order],
                                     flat[_ragged((np.cumsum(counts) - counts)[order], counts[order])],
                                     held.pop("x_ref")[order])
            if self._largest(float(lists is None)) > 0.0:  # on every rank alike
                raise RuntimeError("a recorded neighbour is not held after the migration: the halo (reach "
                                   f"{self.reach:.4g} m) is too thin for the neighbour lists")
        held = {key: values[order] for key, values in held.items()}
        owned = held.pop("owner") == me
        slot = held.pop("slot")
        local = self._collectively(lambda: state_of(held, int(np.count_nonzero(slot >= self.n_fluid)), s.device,
                                                     s.bodies))
        ghost = np.flatnonzero(~owned)
        ghost_owner = slabs.slab_of(held["x"][ghost, 0])
        asked = comm.alltoall([slot[ghost[ghost_owner == q]] for q in range(comm.size)])
        send = {q: np.searchsorted(slot, wanted) for q, wanted in enumerate(asked) if q != me and len(wanted)}
        receive = {q: ghost[ghost_owner == q] for q in range(comm.size) if q != me and np.any(ghost_owner == q)}
        self._collectively(lambda: self._start(local, owned, MpiHalo(comm, local, receive, send), self.solver.time,
                                               lists, slot))
        return int(comm.allreduce(moved))

    def _collectively(self, make):
        """``make()``, its exception raised on every rank alike (the others would wait for the failing one at the
        next collective): :class:`~wsph.solver.SimulationDiverged` as such, anything else as ``RuntimeError``
        naming the rank."""
        failure, made = None, None
        try:
            made = make()
        except SimulationDiverged as exc:
            failure = ("diverged", exc.time, int(self.state.ids.numpy()[exc.particle]) if 0 <= exc.particle <
                       self.state.n else -1, exc.cause)
        except Exception as exc:  # noqa: BLE001 - raised again on every rank below
            failure = ("error", f"{type(exc).__name__}: {exc}")
        failures = [(q, f) for q, f in enumerate(self.comm.allgather(failure)) if f is not None]
        if failures:
            q, f = failures[0]
            if f[0] == "diverged":
                raise SimulationDiverged(self.steps, f[1], f[2], f[3] + " (particle: its id)")
            raise RuntimeError(f"rank {q}: {f[1]}")
        return made

    def _rows_by_id(self):
        """The solver's lists as one row of ids per particle (a fluid particle's neighbours, a fixed one's fluid
        neighbours): (counts, starts, rows, x_ref), or None without lists."""
        recorded = self.solver.recorded_lists() if self._lists else None
        if recorded is None:
            return None
        s = self.state
        ids = self.slot
        wall_count = recorded["wall_count"] if self.solver.key.walls else np.zeros(s.n_fixed, dtype=np.int32)
        counts = np.concatenate([recorded["count"], wall_count]).astype(np.int64)
        flat = ids[np.concatenate([recorded["rows"], recorded["wall_rows"]]).astype(np.int64)]
        x_ref = recorded["x_ref"]  # the walls' too where bodies move them, else their positions
        if len(x_ref) != s.n:
            x_ref = np.concatenate([x_ref, s.x.numpy()[s.n_active:]])
        return counts, np.cumsum(counts) - counts, flat, x_ref

    def _local_rows(self, ids: np.ndarray, counts: np.ndarray, flat: np.ndarray, x_ref: np.ndarray) -> dict | None:
        """:meth:`wsph.solver.Solver.adopt_lists`' lists from rows of slots (whole-run indices), for the particles
        ``ids`` (their slots, ascending); None where a row names a particle not among them. An entry of a slot
        freed since the recording is left out (parked far away, it adds nothing to a sum; a new particle there
        has the lists recorded anew)."""
        lookup = np.full(self.n, -1, dtype=np.int64)  # whole-run slot -> its index here
        lookup[ids] = np.arange(len(ids))
        where = lookup[flat]
        missing = where < 0
        if np.any(missing) and self.open_flow is not None:
            counts_now = self.open_flow.count.numpy()
            freed = np.isin(flat, self.open_flow.free.numpy()[: counts_now[0]]) & missing
            if np.any(freed):
                row = np.repeat(np.arange(len(counts)), counts)
                counts = counts - np.bincount(row[freed], minlength=len(counts))
                where, missing = where[~freed], missing[~freed]
        if np.any(missing):
            return None
        n = int(np.count_nonzero(ids < self.n_fluid))
        split = int(counts[:n].sum())
        return {"count": counts[:n], "rows": where[:split], "wall_count": counts[n:] if self._walls else
                np.zeros(0, dtype=np.int64), "wall_rows": where[split:], "x_ref": x_ref if self._moving else x_ref[:n]}

    def advance_to(self, t_end: float, callback=None, check_every: int = 10) -> None:
        """Step until ``time == t_end`` (the last step cut to land on it), as :meth:`wsph.solver.Solver.advance_to`:
        ``callback(run)`` after every step, the particles checked every ``check_every`` steps and at the end, and
        a time step that collapses below 1e-6 of the first one stops the run. A rank's
        :class:`~wsph.solver.SimulationDiverged` is raised on every rank alike (so each ends as it would alone,
        its output saved)."""
        if not (isinstance(t_end, numbers.Real) and math.isfinite(t_end)):
            raise ValueError(f"t_end must be a finite time [s], got {t_end!r}")
        while self.time < t_end * (1.0 - 1e-12):
            dt = self._next_dt()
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
        start = time.perf_counter()
        failures = [f for f in self.comm.allgather(found) if f is not None]
        self._waited += time.perf_counter() - start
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

    def snapshot(self) -> tuple[dict, dict[str, np.ndarray]] | None:
        """The run's own state beyond the particles, as :meth:`wsph.solver.Solver.snapshot` gives a one-domain
        solver's, for the whole run in slot order (the lists' rows are slots), on rank 0 (None on the others;
        collective): with :meth:`refresh`'s whole state, a checkpoint that ``resume`` continues on any number of
        ranks."""
        values = {"time": self.time, "t_rates": self.time, "steps": self.steps, "dt0": self._dt0,
                  "h_range": list(self.h_range), "clamp_events": self.clamp_events, "lists": None}
        rows = self._rows_by_id() if self._lists else None
        mine = np.flatnonzero(self.owned)
        part = None
        if rows is not None:
            counts, starts, flat, x_ref = rows
            part = (self.slot[mine], counts[mine], flat[_ragged(starts[mine], counts[mine])], x_ref[mine])
        parts = self.comm.gather(part, root=0)
        if parts is None:
            return None
        if rows is None:
            return values, self._body_arrays()
        ids = np.concatenate([p[0] for p in parts])
        counts = np.concatenate([p[1] for p in parts])
        flat = np.concatenate([p[2] for p in parts])
        x_ref = np.concatenate([p[3] for p in parts])
        order = np.argsort(ids)
        counts, flat = counts[order], flat[_ragged((np.cumsum(counts) - counts)[order], counts[order])]
        n, split = self.n_fluid, int(counts[: self.n_fluid].sum())
        values["lists"] = "full"
        arrays = {"lists/count": counts[:n], "lists/rows": flat[:split],
                  "lists/wall_count": counts[n:] if self._walls else np.zeros(0, dtype=counts.dtype),
                  "lists/wall_rows": flat[split:], "lists/x_ref": x_ref[order] if self._moving else x_ref[order][:n]}
        return values, arrays | self._body_arrays()

    def _body_arrays(self) -> dict[str, np.ndarray]:
        """The bodies' and the open boundaries' arrays a checkpoint holds (alike on every rank)."""
        out = {}
        if self.solver.bodies is not None:
            out |= {f"bodies/{name}": getattr(self.solver.bodies, name).numpy().copy() for name in Solver.BODY_STATE}
        if self.open_flow is not None:
            out |= {f"open/{name}": getattr(self.open_flow, name).numpy().copy() for name in Solver.OPEN_STATE}
        return out

    def refresh(self, whole: ParticleState) -> None:
        """Every per-particle array of ``whole`` (the scene's particles in slot order, on rank 0; None elsewhere)
        from the particles each rank owns."""
        s = self.state
        mine = np.flatnonzero(self.owned)
        names = per_particle_arrays(s)
        parts = self.comm.gather((self.slot[mine], {name: getattr(s, name).numpy()[mine] for name in names}), root=0)
        if parts is None:
            return
        index = np.concatenate([p[0] for p in parts])
        for name in names:
            values = getattr(whole, name).numpy()
            values[index] = np.concatenate([p[1][name] for p in parts])
            if not whole.device.is_cpu:
                getattr(whole, name).assign(values)

    def check(self) -> None:
        """Raise ``RuntimeError`` unless every particle (fluid and fixed) is owned by exactly one rank (collective)."""
        ids = self.comm.allgather(self.slot[self.owned])
        every = np.sort(np.concatenate(ids))
        if len(every) != self.n or np.any(every != np.arange(self.n)):
            raise RuntimeError(f"{len(every)} owned particles for {self.n}, or an id owned twice")

    def gather(self, name: str) -> np.ndarray | None:
        """The owned fluid's array ``name``, in slot order (the one-process run's), on rank 0 (None on the
        others)."""
        s = self.state
        owned = self.owned[: s.n_active]
        parts = self.comm.gather((self.slot[: s.n_active][owned], getattr(s, name).numpy()[: s.n_active][owned]),
                                 root=0)
        if parts is None:
            return None
        ids = np.concatenate([p[0] for p in parts])
        return np.concatenate([p[1] for p in parts])[np.argsort(ids)]


class _WholeWalls:
    """The whole run's body wall particles, in slot order (one process's order), on every rank: each step each rank
    writes the positions and fluid forces of the wall particles it owns into its rows, zero elsewhere, and one
    ``Allreduce`` sums them (a sum with zeros is exact), so that every rank sums the bodies' force and torque over
    the same particles in the same order as one process does (:class:`wsph.solver.Solver`'s ``body_walls``): the
    bodies' motion, alike on every rank, is the one-process run's bit for bit."""

    def __init__(self, comm, state: ParticleState):
        import warp as wp

        from .state import ParticleArrays

        self.comm, self.device = comm, state.device
        self.ids = np.flatnonzero(state.body.numpy() >= 0)  # their slots: indices in the whole state
        n = len(self.ids)
        self.x = wp.zeros(n, dtype=wp.vec3, device=state.device)
        self.f_wall = wp.zeros(n, dtype=wp.vec3, device=state.device)
        self.f_shear = wp.zeros(n, dtype=wp.vec3, device=state.device)
        self.arrays = ParticleArrays()
        self.arrays.x, self.arrays.f_wall, self.arrays.f_shear = self.x, self.f_wall, self.f_shear
        self.arrays.body = wp.array(state.body.numpy()[self.ids], dtype=wp.int32, device=state.device)
        self._rows = np.zeros((n, 9), dtype=np.float32)

    def hold(self, local: ParticleState, owned: np.ndarray, slot: np.ndarray) -> None:
        """The domain's state after a migration (``slot``: each particle's index in the whole run): its owned wall
        particles and their rows."""
        self.local = local
        self.mine = np.flatnonzero(owned & (local.body.numpy() >= 0))
        self.slots = np.searchsorted(self.ids, slot[self.mine])

    def __call__(self):
        from mpi4py import MPI

        s, rows = self.local, self._rows
        rows[:] = 0.0
        for k, array in enumerate((s.f_wall, s.f_shear, s.x)):
            rows[self.slots, 3 * k: 3 * k + 3] = array.numpy()[self.mine]
        self.comm.Allreduce(MPI.IN_PLACE, rows, op=MPI.SUM)
        for k, array in enumerate((self.f_wall, self.f_shear, self.x)):
            array.assign(rows[:, 3 * k: 3 * k + 3])
        return self.arrays, 0, len(self.ids)


def _held_rows(arrays: dict, whole: ParticleState, ids: np.ndarray, owned: np.ndarray):
    """(slots, counts, rows, x_ref) of the particles at slots ``ids`` a rank holds, from a checkpoint's whole-run
    lists (rows of slots, the state in slot order): an owned particle's row, none for a ghost or a free slot; the
    fixed particles' x_ref their positions."""
    counts = np.concatenate([arrays["lists/count"], arrays["lists/wall_count"]]).astype(np.int64)
    counts = np.pad(counts, (0, whole.n - len(counts)))  # no wall rows without walls
    flat = np.concatenate([arrays["lists/rows"], arrays["lists/wall_rows"]]).astype(np.int64)
    x_ref = arrays["lists/x_ref"]  # the walls' too where bodies move them
    if len(x_ref) != whole.n:
        x_ref = np.concatenate([x_ref, whole.x.numpy()[whole.n_active:]])
    held = np.where(owned & ~free_slots(whole)[ids], counts[ids], 0)
    return ids, held, flat[_ragged((np.cumsum(counts) - counts)[ids], held)], x_ref[ids]


def _ragged(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The positions of rows ``starts[k] : starts[k] + counts[k]`` of a flat array, one row after the other."""
    total = int(counts.sum())
    return np.repeat(starts - (np.cumsum(counts) - counts), counts) + np.arange(total)
