"""The 3D dam break split over MPI ranks against one process: 1 rank x 1 thread, 1 rank x 2 threads and 2 ranks x 1
thread (``mpiexec -n 2``), alternately, medians of the rounds; each on the settings a split run takes (full Verlet
lists, no re-sorting: :func:`wsph.distributed.distributed_config`), and one process with the default settings (half
lists, re-sorting) for what a one-process run does. A round times ``--steps`` steps after ``--warmup`` (in which a
split run takes its first cuts from measured times), list recordings and migrations included. Prints ms per step,
the speed-up against 1 rank x 1 thread, and for the split run (rank 0) the ghosts per owned particle, the
exchange's time per step (and of it the time in ``Alltoallv``: the transfer and the wait for the slower rank; the
rest packs and unpacks) and the bytes it sends.

Usage:  python benchmarks/ranks.py [--particles 60000] [--steps 30] [--rounds 3] [--warmup 25] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")
RUNS = (("1 rank x 1 thread", 1, 1, True), ("1 rank x 2 threads", 1, 2, True), ("2 ranks x 1 thread", 2, 1, True),
        ("1 rank x 2 threads, default settings", 1, 2, False))


def worker(particles: int, steps: int, threads: int, split_settings: bool, warmup: int) -> None:
    import numpy as np
    import warp as wp

    wp.config.quiet = True
    from wsph import parallel
    from wsph.distributed import DistributedRun, distributed_config
    from wsph.scenes import DamBreak
    from wsph.solver import Solver

    parallel.set_num_threads(threads)
    cfg, state = DamBreak(dim=3, particles=particles).build("cpu")
    size = int(os.environ.get("PMI_SIZE", "1"))
    if split_settings:
        cfg = distributed_config(cfg)
    if size > 1:
        from mpi4py import MPI

        run = DistributedRun(MPI.COMM_WORLD, cfg, state)
        step, rank = run.step, MPI.COMM_WORLD.rank
    else:
        solver = Solver(cfg, state)
        run, rank = None, 0

        def step():
            solver.step(solver.stable_dt())

    for _ in range(warmup):  # the kernels loaded, and a split run's first cuts from measured times
        step()
    exchange0 = run.halo.seconds if run is not None else 0.0
    sent0 = run.halo.sent if run is not None else 0
    waited0 = run.halo.waited if run is not None else 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    out = {"ms_per_step": 1e3 * (time.perf_counter() - t0) / steps, "fluid_particles": state.n_active}
    if run is not None:
        out["ghost_fraction"] = run.ghost_fraction
        out["exchange_ms_per_step"] = 1e3 * (run.halo.seconds - exchange0) / steps
        out["kb_sent_per_step"] = (run.halo.sent - sent0) / steps / 1e3
        out["alltoallv_ms_per_step"] = 1e3 * (run.halo.waited - waited0) / steps
        out["ghosts"] = int(np.count_nonzero(~run.owned))
        out["owned"] = int(np.count_nonzero(run.owned))
        out["migrations"] = run.migrations
        out["rebalances"] = run.rebalances
    if rank == 0:
        print(json.dumps(out), flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=60000)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=25, help="steps before the timed ones (default 25)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--worker", nargs=2, metavar=("THREADS", "SPLIT_SETTINGS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.particles, args.steps, int(args.worker[0]), args.worker[1] == "1", args.warmup)
        return 0
    results = {label: [] for label, *_ in RUNS}
    for _ in range(args.rounds):
        for label, ranks, threads, split in RUNS:
            command = [sys.executable, os.path.abspath(__file__), "--particles", str(args.particles), "--steps",
                       str(args.steps), "--warmup", str(args.warmup), "--worker", str(threads), "1" if split else "0"]
            if ranks > 1:
                command = [MPIEXEC, "-n", str(ranks), *command]
            done = subprocess.run(command, capture_output=True, text=True, check=True)
            results[label].append(json.loads(done.stdout.strip().splitlines()[-1]))
    base = statistics.median(r["ms_per_step"] for r in results[RUNS[0][0]])
    table = []
    for label, *_ in RUNS:
        rows = results[label]
        row = {"run": label, "ms_per_step": statistics.median(r["ms_per_step"] for r in rows)}
        row["speedup"] = base / row["ms_per_step"]
        if "ghost_fraction" in rows[0]:
            row["ghost_fraction"] = statistics.median(r["ghost_fraction"] for r in rows)
            for name in ("exchange_ms_per_step", "alltoallv_ms_per_step", "kb_sent_per_step", "ghosts", "owned"):
                row[name] = statistics.median(r[name] for r in rows)
        table.append(row)
    if args.json:
        print(json.dumps({"fluid_particles": results[RUNS[0][0]][0]["fluid_particles"], "rows": table}))
        return 0
    print(f"3D dam break, {results[RUNS[0][0]][0]['fluid_particles']} fluid particles, {args.rounds} rounds of "
          f"{args.steps} steps (medians)")
    for row in table:
        extra = (f", ghosts {row['ghost_fraction']:.2f} per owned, exchange {row['exchange_ms_per_step']:.1f} "
                 f"ms/step ({row['alltoallv_ms_per_step']:.1f} in Alltoallv), {row['kb_sent_per_step']:.0f} kB/step "
                 "sent (rank 0)" if "ghost_fraction" in row else "")
        print(f"  {row['run']:<38} {row['ms_per_step']:8.1f} ms/step  x{row['speedup']:.2f}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
