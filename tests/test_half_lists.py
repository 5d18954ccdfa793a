"""Half neighbour lists (issue 17): each pair evaluated once, its reaction added to the other particle.

The half-list force pass must give the full lists' rates up to the order of the additions (float32 round-off),
whatever the particle order (pairs far apart in index order are recorded on both sides), conserve momentum as
the full pass does, and give the same bits for any thread count.
"""

import dataclasses

import numpy as np
import pytest
import warp as wp
from regression_cases import build_case

from wsph import eos, parallel
from wsph.scenes import Channel, Cylinder, DamBreak, FloatingBody, ShockTube
from wsph.solver import Solver, SolverConfig
from wsph.state import ParticleState

RATES = ("a", "drho", "du", "grad_c", "grad_rho", "dt_p")


def _rates(cfg, state, half: bool):
    """The rates of ``state`` from a force pass over the recorded lists (the solver's first pass records them),
    by particle id."""
    solver = Solver(dataclasses.replace(cfg, half_list=half, sort_every=0), state)
    assert solver.key.half_list == half
    solver.evaluate()
    assert solver.list_mode == 2  # LISTED: this pass looped over the lists
    ids = state.ids.numpy()[: state.n_active]
    out = {}
    for name in RATES:
        values = state.numpy(name)
        if values.size:
            out[name] = np.empty_like(values)
            out[name][ids] = values
    return solver, out


def _scene(name):
    if name == "dam-break-3d":
        return DamBreak(dim=3, particles=1500).build("cpu")
    if name == "gas-fixed-h":
        return _gas()
    if name == "floating-body":  # a body's walls (the moment correction off: it needs the full lists)
        cfg, state = FloatingBody(particles=900).build("cpu")
        return dataclasses.replace(cfg, pressure_normalised=False), state
    if name == "channel":
        return Channel(particles=1200).build("cpu")
    if name == "cylinder-renormalised":  # delta-SPH's gradient pass and particle shifting, round a body
        cfg, state = Cylinder(channel=(1.0, 0.41), particles=2000, delta_gradient="renormalised").build("cpu")
        shifted = np.zeros((state.n, 3))  # a drift's shifting velocities, so the continuity equation's term counts
        shifted[: state.n_active, :2] = np.random.default_rng(5).uniform(-0.01, 0.01, (state.n_active, 2))
        wp.copy(state.v_shift, wp.array(shifted, dtype=wp.vec3, device="cpu"))
        return cfg, state
    return build_case(name)


def _gas():
    """A periodic 1D ideal gas at one h (equal masses and spacing, jittered): energy, conductivity, the switch."""
    n = 400
    rng = np.random.default_rng(11)
    x = np.zeros((n, 3))
    x[:, 0] = (np.arange(n) + 0.5 + rng.uniform(-0.2, 0.2, n)) / n
    v = np.zeros((n, 3))
    v[:, 0] = 0.3 * np.sin(2 * np.pi * x[:, 0]) + rng.uniform(-0.05, 0.05, n)
    cfg = SolverConfig(dim=1, eos=eos.ideal_gas(1.4), adaptive_h=False, switch="morris_monaghan", conductivity=1.0,
                       box_lo=(0.0,), box_hi=(1.0,), periodic=(True,))
    state = ParticleState.for_config(cfg, x, v, np.full(n, 1.0 / n), np.ones(n),
                                     internal_energy=2.5 + rng.uniform(-0.5, 0.5, n), device="cpu")
    return cfg, state


CASES = ["dam-break", "dam-break-3d", "hydrostatic", "poiseuille-no-slip", "tensile-gas", "taylor-green-symmetric",
         "gas-fixed-h", "floating-body", "channel", "cylinder-renormalised"]


def _built(name, shuffle: bool):
    cfg, state = _scene(name)
    if shuffle:  # the fluid in a random order (walls stay last)
        order = np.concatenate([np.random.default_rng(3).permutation(state.n_active),
                                np.arange(state.n_active, state.n)]).astype(np.int32)
        state.permute(wp.array(order, dtype=wp.int32, device=state.device))
    return cfg, state


@pytest.mark.parametrize("name", CASES)
def test_half_lists_give_the_full_lists_rates(name):
    """The half lists' rates differ from the full lists' by no more than the full lists' own differ when the same
    sums are added in another order (the particles shuffled: the grid, and so each list, visits the neighbours in
    another order), x4, with a floor of 1e-6 of the rate's largest magnitude; in index order and shuffled (where
    most pairs are far apart in index order and both sides record them)."""
    _, full = _rates(*_built(name, False), half=False)
    _, reordered = _rates(*_built(name, True), half=False)
    for shuffle in (False, True):
        solver, half = _rates(*_built(name, shuffle), half=True)
        assert half.keys() == full.keys()
        assert 1 <= solver.lists.chunk <= solver.lists.max_chunk
        for key in half:
            noise = np.abs(reordered[key] - full[key]).max()
            err = np.abs(half[key] - full[key]).max()
            assert err <= 4.0 * noise + 1e-6 * np.abs(full[key]).max(), (name, shuffle, key, err, noise)


def test_half_lists_need_one_smoothing_length():
    """Sod's tube at a fixed h has an h per side (equal masses): the solver keeps the full lists."""
    cfg, state = ShockTube(particles=200).build("cpu")
    solver = Solver(dataclasses.replace(cfg, adaptive_h=False), state)
    assert solver.key.neighbour_list and not solver.key.half_list


def test_half_lists_are_bit_identical_for_any_thread_count():
    """The chunks' partition depends on the particles only, each chunk runs in index order: 1, 2, 3 threads and
    the automatic choice give the same bits, through re-recordings and a sort."""
    results = []
    try:
        for threads in (1, 2, 3, None):
            parallel.set_num_threads(threads)
            cfg, state = DamBreak(dim=3, particles=1500).build("cpu")
            solver = Solver(dataclasses.replace(cfg, sort_every=10), state)
            assert solver.key.half_list
            recorded = 0
            for _ in range(30):
                solver.step(solver.stable_dt())
                recorded += solver.list_mode == 1
                if solver.steps % 10 == 0:
                    solver.sort()
            assert recorded >= 2  # after each sort
            results.append([state.numpy(name) for name in ("x", "v", "rho", "a")])
    finally:
        parallel.set_num_threads(None)
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            assert np.array_equal(a, b)


def test_renormalised_delta_sph_is_bit_identical_for_any_thread_count():
    """The density-gradient pass runs in the force pass's chunks: 1, 2 and 3 threads give the same bits through
    recordings and listed steps (an open channel: buffers, walls, the characteristic outlet)."""
    results = []
    try:
        for threads in (1, 2, 3):
            parallel.set_num_threads(threads)
            cfg, state = Channel(particles=1200, delta_gradient="renormalised").build("cpu")
            solver = Solver(cfg, state)
            assert solver.key.half_list and solver.key.diffusion_renormalised
            listed = 0
            for _ in range(20):
                solver.step(solver.stable_dt())
                listed += solver.list_mode == 2
            assert listed >= 10
            results.append([state.numpy(name) for name in ("x", "v", "rho", "grad_rho", "drho")])
    finally:
        parallel.set_num_threads(None)
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            assert np.array_equal(a, b)


def test_half_lists_conserve_momentum():
    """A periodic gas with no walls or gravity: each pair's forces on the two particles are opposite to the last
    bit, so sum m a is zero to the round-off of the sum (float32), < 1e-6 of sum |m a|."""
    cfg, state = build_case("tensile-gas-half")
    solver = Solver(cfg, state)
    solver.evaluate()
    assert solver.key.half_list and solver.list_mode == 2
    ma = state.numpy("m")[:, None] * state.numpy("a").astype(np.float64)
    assert np.abs(ma.sum(axis=0)).max() < 1e-6 * np.abs(ma).sum()
