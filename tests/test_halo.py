"""A run split over domains gives the one-domain run's numbers bit for bit, with ghosts brought up to date at the
solver's halo-exchange stages (:mod:`wsph.distributed`), here with the domains in threads of one process (over MPI
ranks: tests/test_mpi.py).

At each stage of ``Solver.STAGES`` every domain waits for the others, then copies its ghosts' arrays from their
owners, then waits again before going on. The domains step with one time step, the smallest of theirs.
"""

import dataclasses
import threading

import numpy as np
import pytest

from wsph.distributed import Slabs, per_particle_arrays
from wsph.scenes import DamBreak, TaylorGreen
from wsph.solver import Solver

FIELDS = ("x", "v", "rho", "p", "a")


class ThreadHalo:
    """The domains of ``slabs`` as solvers in threads of this process, each with its halo exchange."""

    def __init__(self, slabs: Slabs, state):
        self.slabs = slabs
        self.states = [slabs.local_state(state, d) for d in range(len(slabs.domains))]
        self.barrier = threading.Barrier(len(self.states))
        self.solvers = [None] * len(self.states)

    def exchange(self, d: int):
        state, ghosts = self.states[d], self.slabs.ghosts(d)

        def at(stage: str) -> None:
            self.barrier.wait()  # every domain's values of this stage are final
            for name in per_particle_arrays(state):
                values = getattr(state, name).numpy()  # a view on the CPU: written in place
                for owner, (mine, theirs) in ghosts.items():
                    values[mine] = getattr(self.states[owner], name).numpy()[theirs]
            self.barrier.wait()  # nobody goes on while another still reads its values

        return at

    def run(self, cfg, steps: int, h_range) -> None:
        def start(d):
            self.solvers[d] = Solver(cfg, self.states[d], halo_exchange=self.exchange(d), h_range=h_range)

        self._in_threads(start)
        for _ in range(steps):
            dt = min(solver.stable_dt() for solver in self.solvers)
            self._in_threads(lambda d, dt=dt: self.solvers[d].step(dt))

    def _in_threads(self, job):
        errors = []

        def work(d):
            try:
                job(d)
            except BaseException as exc:  # the other domains would wait at the barrier for ever
                errors.append(exc)
                self.barrier.abort()

        threads = [threading.Thread(target=work, args=(d,)) for d in range(len(self.states))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        if errors:
            raise errors[0]


@pytest.mark.parametrize("scene, cuts", [
    (DamBreak(particles=1800), (0.5,)),  # walls and the free surface across the cut
    (TaylorGreen(particles=1600), (0.35, 0.7)),  # periodic: the first and last domains are neighbours
])
def test_domains_with_ghosts_give_the_one_domain_numbers(scene, cuts):
    steps = 30
    cfg, state = scene.build(device="cpu")
    cfg = dataclasses.replace(cfg, neighbour_skin=0.0, half_list=False, sort_every=0)
    # one neighbour search and a margin: the walls' state comes from its owner at the "walls" stage
    split = ThreadHalo(Slabs(cfg, state, cuts, reach=1.5 * cfg.support * float(state.h.numpy().max())), state)
    # the one-domain run first: it loads every kernel (Warp loads a module at its first launch, which is not safe
    # from several threads at once; a distributed run's ranks are processes)
    one = Solver(cfg, state)
    for _ in range(steps):
        one.step(one.stable_dt())
    h = state.h.numpy()
    split.run(cfg, steps, h_range=(h.min(), np.median(h), h.max()))  # the grid's cell: the whole run's
    ids = one.state.ids.numpy()[: one.state.n_active]
    for d, (local, dom) in enumerate(zip(split.states, split.slabs.domains, strict=True)):
        owned = dom.owned[: local.n_active]
        assert 0 < owned.sum() < local.n_active < state.n_active  # a real split: part of the fluid, and ghosts
        for name in FIELDS:
            reference = dict(zip(ids.tolist(), getattr(one.state, name).numpy()[: one.state.n_active], strict=True))
            values = getattr(local, name).numpy()[: local.n_active][owned]
            expected = np.array([reference[i] for i in local.ids.numpy()[: local.n_active][owned].tolist()])
            assert np.array_equal(values, expected), (name, d, np.abs(values - expected).max())


def test_slabs_cover_the_fluid_once_and_refuse_bad_cuts():
    cfg, state = TaylorGreen(particles=400).build(device="cpu")
    slabs = Slabs.balanced(cfg, state, 3, reach=0.1)
    owned = np.concatenate([dom.index[dom.owned] for dom in slabs.domains])
    assert np.array_equal(np.sort(owned), np.arange(state.n))  # each particle owned once
    counts = [int(dom.owned[: dom.n_fluid].sum()) for dom in slabs.domains]
    assert max(counts) - min(counts) <= 20 * 1  # equal shares, to a lattice column (20 particles)
    for d in range(3):  # every ghost's owner holds it as owned, and the ghosts lie within reach (periodic)
        for owner, (mine, theirs) in slabs.ghosts(d).items():
            assert owner != d and slabs.domains[owner].owned[theirs].all()
            assert np.array_equal(slabs.domains[d].index[mine], slabs.domains[owner].index[theirs])
    with pytest.raises(ValueError, match="cuts must increase"):
        Slabs(cfg, state, (0.7, 0.3), reach=0.1)
    with pytest.raises(ValueError, match="reach must be > 0"):
        Slabs(cfg, state, (0.5,), reach=0.0)


SMALL = [("dam-break", {"particles": 400}), ("dam-break", {"particles": 1000, "dim": 3}),
         ("hydrostatic", {"particles": 400}), ("shock-tube", {"particles": 100}), ("sedov", {"particles": 400}),
         ("gresho", {"particles": 400}), ("kelvin-helmholtz", {"particles": 800}), ("taylor-green", {"particles": 400})]


@pytest.mark.parametrize("name, options", SMALL)
def test_each_stage_exchanges_every_array_its_passes_change(name, options):
    """``STAGE_FIELDS`` against what each stage of a step changes, in every scene a split run takes: an array a
    stage's passes write, or a particle kind it writes, that the table leaves out would leave ghosts stale (at
    "drifted", what the kicks integrate, which a ghost reproduces)."""
    from wsph.distributed import INTEGRATED, STAGE_FIELDS, distributed_config
    from wsph.scenes import get

    cfg, state = get(name)(**options).build(device="cpu")
    cfg = distributed_config(cfg)
    names = per_particle_arrays(state)
    last = {}
    changed = []

    def snapshot():
        return {n: getattr(state, n).numpy().copy() for n in names}

    def at(stage):
        now = snapshot()
        for n in names:
            rows = np.flatnonzero(np.any((now[n] != last[n]).reshape(state.n, -1), axis=1))
            if rows.size:
                changed.append((stage, n, bool(np.any(rows < state.n_active)), bool(np.any(rows >= state.n_active))))
        last.update(now)

    solver = Solver(cfg, state, halo_exchange=None)
    last.update(snapshot())
    solver.halo_exchange = at
    for _ in range(3):
        solver.step(solver.stable_dt())
    assert {stage for stage, *_ in changed} >= {"drifted", "forces"}
    for stage, array, fluid, fixed in changed:
        which, fields = ("all", INTEGRATED) if stage == "drifted" else STAGE_FIELDS[stage]
        assert array in fields, (stage, array)
        assert (not fluid or which in ("all", "fluid")) and (not fixed or which in ("all", "fixed")), (stage, array)
