"""What the second core buys: the 3D dam break stepped on 1 and on K threads, alternately in one process.

One solver steps the same particles in rounds, switching ``wsph.parallel.set_num_threads`` between 1 and K each
round, so that both counts see the same machine load and the same particle state (the results are bit-identical
for any K, which the tests check). Prints the median time per step of each and their ratio.

Usage:  python benchmarks/threads.py [--particles 65536] [--threads 2] [--rounds 5] [--steps 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

import warp as wp


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=65536, help="fluid particles of the 3D dam break")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="K, the thread count against 1")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="steps per round and thread count")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.threads < 2:
        parser.error(f"--threads must be >= 2 to compare with 1, got {args.threads}")
    wp.config.log_level = wp.LOG_WARNING
    from wsph.bench import step_times
    from wsph.parallel import set_num_threads
    from wsph.scenes import DamBreak
    from wsph.solver import Solver

    cfg, state = DamBreak(dim=3, particles=args.particles).build("cpu")
    solver = Solver(cfg, state)
    times = {1: [], args.threads: []}
    step_times(solver, 2)  # compile and warm up
    for _ in range(args.rounds):
        for k in times:
            set_num_threads(k)
            for _ in range(args.steps):
                times[k] += step_times(solver, 1)
                if solver.config.sort_every and solver.steps % solver.config.sort_every == 0:
                    solver.sort()
    ms = {k: 1e3 * statistics.median(t) for k, t in times.items()}
    out = {"fluid_particles": state.n_active, "ms_per_step": ms, "speedup": ms[1] / ms[args.threads]}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"3D dam break, {out['fluid_particles']} fluid particles")
        for k, value in ms.items():
            print(f"  {k} thread{'s' if k > 1 else ' '}  {value:8.1f} ms/step")
        print(f"  speed-up x{out['speedup']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
