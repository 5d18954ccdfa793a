"""wsph's 3D dam break side by side with Warp's own SPH example, alternately in one process.

Warp ships ``warp/examples/core/example_sph.py`` (62,500 particles by default,
~4 neighbours inside its support).  This script times its steps (one step =
one of its substeps: grid build, density, acceleration, bounds, kick, drift)
and wsph's 3D dam break at the same particle count, alternating rounds so that
both see the same machine load, and prints medians and ratios.

Usage:  python benchmarks/compare_warp_example.py [--rounds 5] [--steps 10] [--particles 62500] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import time

import numpy as np
import warp as wp


def warp_example_step_times(example, steps: int) -> list[float]:
    """Time single substeps of Warp's example (its step() runs many substeps and prints a timer)."""
    ratio = example.sim_step_to_frame_ratio
    example.sim_step_to_frame_ratio = 1
    out = []
    try:
        for _ in range(steps):
            with contextlib.redirect_stdout(io.StringIO()):
                t0 = time.perf_counter()
                example.step()
                wp.synchronize()
                out.append(time.perf_counter() - t0)
    finally:
        example.sim_step_to_frame_ratio = ratio
    return out


def warp_example_neighbours(example) -> float:
    """Mean number of particles within the example's smoothing length (its support), self included."""
    from wsph.neighbours import NeighbourGrid, count_neighbours

    grid = NeighbourGrid(example.n, example.smoothing_length, 3)
    grid.build(example.x)
    radius = wp.full(example.n, example.smoothing_length, dtype=float)
    return float(np.mean(count_neighbours(grid, example.x, radius)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="steps per round and code")
    parser.add_argument("--particles", type=int, default=62500, help="wsph fluid particles (Warp's: 62,500)")
    parser.add_argument("--kernel", default=None, help="wsph kernel (default: the scene's)")
    parser.add_argument("--h-factor", type=float, default=None, help="wsph h / spacing (default: the kernel's)")
    parser.add_argument("--threads", type=int, default=None, help="wsph threads (default: all cores)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    wp.config.log_level = wp.LOG_WARNING
    from warp.examples.core.example_sph import Example

    from wsph import parallel
    from wsph.bench import pair_statistics, step_times
    from wsph.scenes.dam_break import DamBreak
    from wsph.solver import Solver

    example = Example(stage_path=None)
    kwargs = {"dim": 3, "particles": args.particles}
    if args.kernel:
        kwargs["kernel"] = args.kernel
    if args.h_factor:
        kwargs["h_factor"] = args.h_factor
    if args.threads:
        parallel.set_num_threads(args.threads)
    scene = DamBreak(**kwargs)
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    warp_example_step_times(example, 3)  # warm up (compiles)
    step_times(solver, 3)
    t_warp, t_wsph = [], []
    for _ in range(args.rounds):
        t_warp += warp_example_step_times(example, args.steps)
        t_wsph += step_times(solver, args.steps)
    nb_wsph, passes_wsph = pair_statistics(solver)  # force pass + the wall pass's share
    nb_warp = warp_example_neighbours(example)
    ms_warp = statistics.median(t_warp) * 1e3
    ms_wsph = statistics.median(t_wsph) * 1e3
    rows = {
        "warp_example": {"particles": example.n, "neighbours": nb_warp, "passes": 2, "ms_per_step": ms_warp},
        "wsph_dam_break_3d": {"particles": state.n_active, "neighbours": nb_wsph, "passes": passes_wsph,
                              "ms_per_step": ms_wsph, "kernel": cfg.kernel, "wall_particles": state.n_fixed},
    }
    for row in rows.values():
        row["particle_steps_per_s"] = row["particles"] / (row["ms_per_step"] * 1e-3)
        row["pair_interactions_per_s"] = row["particle_steps_per_s"] * row["neighbours"] * row["passes"]
    ratios = {
        "particle_steps_per_s": rows["wsph_dam_break_3d"]["particle_steps_per_s"]
        / rows["warp_example"]["particle_steps_per_s"],
        "pair_interactions_per_s": rows["wsph_dam_break_3d"]["pair_interactions_per_s"]
        / rows["warp_example"]["pair_interactions_per_s"],
    }
    result = {"threads": parallel.get_num_threads() or "auto", "rounds": args.rounds, "steps": args.steps, **rows,
              "ratio_wsph_over_warp": ratios}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{'':<20}{'particles':>10}{'neighbours':>12}{'ms/step':>10}{'particle-steps/s':>18}{'pairs/s':>12}")
        for name, row in rows.items():
            print(f"{name:<20}{row['particles']:>10}{row['neighbours']:>12.1f}{row['ms_per_step']:>10.1f}"
                  f"{row['particle_steps_per_s']:>18.3g}{row['pair_interactions_per_s']:>12.3g}")
        print(f"wsph / warp: particle-steps/s x{ratios['particle_steps_per_s']:.2f}, "
              f"pair interactions/s x{ratios['pair_interactions_per_s']:.2f} ({result['threads']} threads)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
