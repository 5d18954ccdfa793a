"""What the second core buys: each built-in scene at its default size stepped on 1 thread, on K threads and with
the automatic choice (each launch on as many threads as its work repays), alternately in one process.

One solver per scene steps the same particles in rounds, switching ``wsph.parallel.set_num_threads`` between 1,
K and None (automatic) each round, so that all three see the same machine load and the same kind of state (the
results are bit-identical for any count, which the tests check). A step is timed whole, as ``advance_to`` takes
it: the stable time step (one host read) and the step. Prints the median time per step of each, the automatic
choice over the faster of 1 and K, and K threads' speed-up.

Usage:  python benchmarks/threads.py [--scene NAME ...] [--dim 3 --particles 65536] [--threads 2] [--rounds 5]
            [--steps 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import warp as wp


def step_seconds(solver) -> float:
    """One adaptive step, timed whole (the stable time step, the step, the sort when due)."""
    t0 = time.perf_counter()
    solver.step(solver.stable_dt())
    if solver.config.sort_every and solver.steps % solver.config.sort_every == 0:
        solver.sort()
    return time.perf_counter() - t0


def measure(scene, threads: int, rounds: int, steps: int) -> dict:
    from wsph.parallel import set_num_threads
    from wsph.solver import Solver

    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    modes = {"1": 1, str(threads): threads, "auto": None}
    times = {m: [] for m in modes}
    for count in modes.values():  # compile, and the first list recording, outside the timing
        set_num_threads(count)
        for _ in range(2):
            step_seconds(solver)
    for _ in range(rounds):
        for mode, count in modes.items():
            set_num_threads(count)
            times[mode] += [step_seconds(solver) for _ in range(steps)]
    set_num_threads(None)
    ms = {m: 1e3 * statistics.median(t) for m, t in times.items()}
    best = min(ms["1"], ms[str(threads)])
    return {"particles": state.n_active, "ms_per_step": ms, "auto_over_best": ms["auto"] / best,
            "speedup": ms["1"] / ms[str(threads)], "auto_speedup": ms["1"] / ms["auto"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", action="append", help="a built-in scene (repeatable; default: every one)")
    parser.add_argument("--dim", type=int, help="the scenes' dimension, where they take one (e.g. 3)")
    parser.add_argument("--particles", type=int, help="the scenes' particle count (default: each one's own)")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="K, the thread count against 1")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="steps per round and thread choice")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    from wsph import scenes

    if args.threads < 2:
        parser.error(f"--threads must be >= 2 to compare with 1, got {args.threads}")
    names = args.scene or scenes.names()
    unknown = [n for n in names if n not in scenes.names()]
    if unknown:
        parser.error(f"--scene must be one of {', '.join(scenes.names())}; got {', '.join(unknown)}")
    rows = {}
    for name in names:
        cls = scenes.get(name)
        kwargs = {}
        if args.dim is not None and "dim" in [f.name for f in scenes.fields(cls)]:
            kwargs["dim"] = args.dim
        if args.particles is not None:
            kwargs["particles"] = args.particles
        rows[name] = measure(cls(**kwargs), args.threads, args.rounds, args.steps)
        if not args.json:
            r, k = rows[name], str(args.threads)
            ms = r["ms_per_step"]
            print(f"{name:18s} {r['particles']:7d} particles   1: {ms['1']:8.3f}  {k}: {ms[k]:8.3f}  auto: "
                  f"{ms['auto']:8.3f} ms/step   auto / best {r['auto_over_best']:.3f}   {k} threads x"
                  f"{r['speedup']:.2f}, auto x{r['auto_speedup']:.2f}", flush=True)
    if args.json:
        print(json.dumps({"threads": args.threads, "rounds": args.rounds, "steps": args.steps, "scenes": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
