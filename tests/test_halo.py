"""A run split over domains gives the one-domain run's numbers bit for bit, with ghosts brought up to date at the
solver's halo-exchange stages (the core of a distributed run, here with the domains in one process).

Each domain is a slab of the fluid along x; its state holds the fluid it owns and, as ordinary active particles,
copies (ghosts) of the fluid within 2 supports and a margin of it, and the walls within that reach, all in the
one-domain run's order (a pair sum runs in the grid's cell order, then in index order within a cell). At each stage
of ``Solver.STAGES`` every domain waits for the others, then copies its ghosts' arrays from their owners: what a
pair pass reads of a neighbour is then the owner's value, and a ghost's own (wrong at the halo's edge) never
reaches an owned particle. The domains step in threads of this process, with one time step, the smallest of theirs.
"""

import dataclasses
import threading

import numpy as np
import pytest

from wsph.scenes import DamBreak, TaylorGreen
from wsph.solver import Solver
from wsph.state import OPTIONAL, PER_PARTICLE, ParticleState

FIELDS = ("x", "v", "rho", "p", "a")


def _subset(state: ParticleState, fluid: np.ndarray, walls: np.ndarray) -> ParticleState:
    """The particles ``fluid`` (indices of active ones) and ``walls`` (of fixed ones), in that order, every array
    copied."""
    index = np.concatenate([fluid, state.n_active + walls])
    present = [name for name in PER_PARTICLE if getattr(state, name).shape[0] == state.n]
    x, v, m, rho, h = (getattr(state, name).numpy()[index] for name in ("x", "v", "m", "rho", "h"))
    local = ParticleState(x, v, m, rho, h, n_fixed=len(walls), device=state.device,
                          arrays=[name for name in present if name in OPTIONAL])
    for name in present:
        getattr(local, name).assign(getattr(state, name).numpy()[index])
    return local


class Slabs:
    """The fluid of ``state`` split at the x-coordinates ``cuts`` into domains, each with its ghosts."""

    def __init__(self, cfg, state: ParticleState, cuts, reach: float):
        x = state.x.numpy()
        fluid_x, wall_x = x[: state.n_active, 0], x[state.n_active:, 0]
        period = cfg.box_hi[0] - cfg.box_lo[0] if cfg.is_periodic and cfg.periodic[0] else None
        ends = (cfg.box_lo[0], cfg.box_hi[0]) if period is not None else (-np.inf, np.inf)
        edges = [ends[0], *cuts, ends[1]]
        self.domains = []  # (state, ghosts' local indices, their global indices)
        self.global_of = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            near = self._within(fluid_x, lo, hi, reach, period)
            owned = (fluid_x >= lo) & (fluid_x < hi)
            fluid = np.flatnonzero(near)
            walls = np.flatnonzero(self._within(wall_x, lo, hi, reach, period))
            ghosts = np.flatnonzero(~owned[fluid])
            self.domains.append((_subset(state, fluid, walls), ghosts, fluid[ghosts], owned))
            self.global_of.append(fluid)
        self.owner = np.empty(state.n_active, dtype=int)  # global fluid index -> (domain, local index)
        self.local = np.empty(state.n_active, dtype=int)
        for d, (_, _, _, owned) in enumerate(self.domains):
            mine = np.flatnonzero(owned)
            self.owner[mine] = d
            self.local[mine] = np.searchsorted(self.global_of[d], mine)
        self.barrier = threading.Barrier(len(self.domains))
        self.solvers = [None] * len(self.domains)

    @staticmethod
    def _within(x, lo, hi, reach, period):
        """Points within ``reach`` of [lo, hi) along x (across the period, if any)."""
        near = (x >= lo - reach) & (x < hi + reach)
        if period is not None:
            near |= (x - period >= lo - reach) & (x - period < hi + reach)
            near |= (x + period >= lo - reach) & (x + period < hi + reach)
        return near

    def exchange(self, d: int):
        """Domain d's halo exchange: once every domain has reached the stage, its ghosts' arrays from their owners."""
        state, ghosts, global_index, _ = self.domains[d]

        def at(stage: str) -> None:
            self.barrier.wait()
            for name in PER_PARTICLE:
                mine = getattr(state, name)
                if mine.shape[0] != state.n:
                    continue
                values = mine.numpy()
                for owner in np.unique(self.owner[global_index]):
                    take = self.owner[global_index] == owner
                    source = getattr(self.domains[owner][0], name).numpy()
                    values[ghosts[take]] = source[self.local[global_index[take]]]
                mine.assign(values)
            self.barrier.wait()

        return at

    def run(self, cfg, steps: int) -> None:
        def each(d, job):
            errors = []

            def work():
                try:
                    job(d)
                except BaseException as exc:  # the other domains would wait at the barrier for ever
                    errors.append(exc)
                    self.barrier.abort()

            return threading.Thread(target=work), errors

        def start(d):
            self.solvers[d] = Solver(cfg, self.domains[d][0], halo_exchange=self.exchange(d))

        self._in_threads(each, start)
        for _ in range(steps):
            dt = min(solver.stable_dt() for solver in self.solvers)
            self._in_threads(each, lambda d, dt=dt: self.solvers[d].step(dt))

    def _in_threads(self, each, job):
        threads = [each(d, job) for d in range(len(self.domains))]
        for thread, _ in threads:
            thread.start()
        for thread, errors in threads:
            thread.join()
            if errors:
                raise errors[0]


def _one_domain(cfg, state, steps):
    solver = Solver(cfg, state)
    for _ in range(steps):
        solver.step(solver.stable_dt())
    return solver


@pytest.mark.parametrize("scene, cuts", [
    (DamBreak(particles=1800), (0.5,)),  # walls and the free surface across the cut
    (TaylorGreen(particles=1600), (0.35, 0.7)),  # periodic: the first and last domains are neighbours
])
def test_domains_with_ghosts_give_the_one_domain_numbers(scene, cuts):
    steps = 30
    cfg, state = scene.build(device="cpu")
    cfg = dataclasses.replace(cfg, neighbour_skin=0.0, half_list=False, sort_every=0)
    split = Slabs(cfg, state, cuts, reach=2.0 * cfg.support * float(state.h.numpy().max()) * 1.25)
    # the one-domain run first: it loads every kernel (Warp loads a module at its first launch, which is not safe
    # from several threads at once; a distributed run's ranks are processes)
    one = _one_domain(cfg, state, steps)
    split.run(cfg, steps)
    for local, ghosts, _, owned in split.domains:  # a real split: each domain holds part of the fluid, and ghosts
        assert 0 < len(ghosts) and local.n_active < state.n_active and 0 < owned.sum() < state.n_active
    ids = one.state.ids.numpy()[: one.state.n_active]
    for name in FIELDS:
        reference = dict(zip(ids.tolist(), getattr(one.state, name).numpy()[: one.state.n_active], strict=True))
        for d, (local, _, _, owned) in enumerate(split.domains):
            mine = owned[split.global_of[d]]
            local_ids = local.ids.numpy()[: local.n_active][mine]
            values = getattr(local, name).numpy()[: local.n_active][mine]
            expected = np.array([reference[i] for i in local_ids.tolist()])
            assert np.array_equal(values, expected), (name, d, np.abs(values - expected).max())
