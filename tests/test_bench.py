"""The benchmark command and the particle sort (locality) keep the physics unchanged."""

import json

import numpy as np

from wsph import cli
from wsph.scenes.dam_break import DamBreak
from wsph.solver import Solver


def test_bench_json(capsys):
    assert cli.main(["bench", "--scene", "dam-break", "--particles", "500", "--steps", "2", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("particles", "neighbours", "passes", "ms_per_step", "pair_interactions_per_s", "threads",
                "peak_memory_mb"):
        assert key in row
    assert row["scene"] == "dam-break" and row["particles"] > 400
    assert 15 < row["neighbours"] < 40  # Wendland C4, support 3 dx in 2D: about 28 inside
    assert row["pair_interactions_per_s"] > 0


def test_sorting_moves_every_value_with_its_particle():
    scene = DamBreak(particles=800)
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)  # sorts once at set-up
    before = {name: state.numpy(name, active_only=False) for name in ("x", "v", "rho", "p", "ids")}
    solver.sort()
    after = {name: state.numpy(name, active_only=False) for name in before}
    ib, ia = np.argsort(before["ids"]), np.argsort(after["ids"])
    for name in before:
        assert np.array_equal(before[name][ib], after[name][ia])
    assert set(after["ids"][: state.n_active]) == set(range(state.n_active))  # fluid stays first


def test_sorted_and_unsorted_runs_agree():
    fronts = []
    for sort_every in (0, 5):
        scene = DamBreak(particles=800, t_end=0.1)
        cfg, state = scene.build("cpu")
        import dataclasses

        solver = Solver(dataclasses.replace(cfg, sort_every=sort_every), state)
        solver.advance_to(scene.t_end, dt=2e-4)
        order = np.argsort(state.numpy("ids"))
        fronts.append(state.numpy("x")[order])
    # the same physics summed in another order: equal to float32 round-off growth over 500 steps
    assert np.max(np.abs(fronts[0] - fronts[1])) < 1e-3
