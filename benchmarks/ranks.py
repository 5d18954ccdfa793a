"""The 3D dam break split over MPI ranks against one process: 1 rank x 1 thread, 1 rank x 2 threads and 2 ranks x 1
thread (``mpiexec -n 2``), alternately, medians of the rounds; each on the settings a split run takes (full Verlet
lists, no re-sorting: :func:`wsph.distributed.distributed_config`), and one process with the default settings (half
lists, re-sorting) for what a one-process run does. A round times ``--steps`` steps after ``--warmup`` (in which a
split run takes its first cuts from measured times), list recordings and migrations included. Prints ms per step,
the speed-up against 1 rank x 1 thread, and for the split run (rank 0) the ghosts per owned particle, the
exchange's time per step (and of it the time in ``Alltoallv``: the transfer and the wait for the slower rank; the
rest packs and unpacks) and the bytes it sends.

Then the balance: the 3D dam break at ``--balance-particles`` over its first ``--balance-seconds`` of simulated
time on 2 ranks and on 4 (oversubscribed on a 2-core machine), with the re-balancing on (the cuts move where the
busiest rank's work exceeds the mean by ``wsph.distributed.REBALANCE``) and off: the busiest rank's work over the
mean (particles times neighbours, :meth:`wsph.distributed.DistributedRun.work_imbalance`), sampled every 50 steps —
its mean and largest — the re-balances and the time per step. And a checkpoint's cost at ``--particles`` (one
process): the seconds to take and write one (:meth:`wsph.solver.Solver.snapshot` and the particles'
arrays, :func:`wsph.checkpoint.write`) and to read it back, and its size, per million particles.

Usage:  python benchmarks/ranks.py [--particles 60000] [--steps 30] [--rounds 3] [--warmup 25]
                                   [--balance-particles 8000] [--balance-seconds 1.0] [--json]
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


def balance_worker(particles: int, seconds: float, rebalance: bool) -> None:
    """Under mpiexec: the run to ``seconds`` [s], the work imbalance every 50 steps; rank 0 prints a JSON row."""
    import math

    import warp as wp

    wp.config.quiet = True
    from mpi4py import MPI

    from wsph import distributed, parallel
    from wsph.distributed import DistributedRun, distributed_config
    from wsph.scenes import DamBreak

    parallel.set_num_threads(1)
    if not rebalance:
        distributed.REBALANCE = math.inf  # the first cuts (from each particle's work) stay
    cfg, state = DamBreak(dim=3, particles=particles).build("cpu")
    comm = MPI.COMM_WORLD
    run = DistributedRun(comm, distributed_config(cfg), state)
    samples = [run.work_imbalance()]
    start = time.perf_counter()
    while run.time < seconds * (1 - 1e-12):
        run.step()
        if run.steps % 50 == 0:
            samples.append(run.work_imbalance())
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    if comm.rank == 0:
        print(json.dumps({"imbalance_mean": statistics.fmean(samples), "imbalance_max": max(samples),
                          "imbalance_end": samples[-1], "rebalances": run.rebalances, "migrations": run.migrations,
                          "steps": run.steps, "ms_per_step": 1e3 * wall / max(run.steps, 1)}), flush=True)


def checkpoint_cost(particles: int) -> dict:
    """Seconds to take and write a checkpoint of the 3D dam break at ``particles`` (after a few steps, with its
    Verlet lists), to read it back, and its bytes, each per million particles (fluid and walls)."""
    import tempfile

    import warp as wp

    wp.config.quiet = True
    from wsph.checkpoint import load, write
    from wsph.distributed import per_particle_arrays
    from wsph.scenes import DamBreak
    from wsph.solver import Solver

    cfg, state = DamBreak(dim=3, particles=particles).build("cpu")
    solver = Solver(cfg, state)
    for _ in range(5):
        solver.step(solver.stable_dt())
    taken, read = [], []
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "bench.checkpoint.npz")
        for _ in range(3):
            t0 = time.perf_counter()
            values, arrays = solver.snapshot()
            arrays.update({f"state/{name}": getattr(state, name).numpy() for name in per_particle_arrays(state)})
            size = write(path, {"solver": values, "time": solver.time}, arrays)
            taken.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            load(path)
            read.append(time.perf_counter() - t0)
    million = state.n / 1e6
    return {"particles": state.n, "fluid_particles": state.n_active,
            "write_s_per_million": statistics.median(taken) / million,
            "read_s_per_million": statistics.median(read) / million, "mb_per_million": size / 1e6 / million,
            "bytes_per_fluid_particle": size / state.n_active}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=60000)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=25, help="steps before the timed ones (default 25)")
    parser.add_argument("--balance-particles", type=int, default=8000,
                        help="the balance runs' fluid particles (default 8000)")
    parser.add_argument("--balance-seconds", type=float, default=1.0,
                        help="the balance runs' simulated time [s] (default 1.0: the dam break's first second)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--worker", nargs=2, metavar=("THREADS", "SPLIT_SETTINGS"), help=argparse.SUPPRESS)
    parser.add_argument("--balance-worker", choices=("on", "off"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.particles, args.steps, int(args.worker[0]), args.worker[1] == "1", args.warmup)
        return 0
    if args.balance_worker:
        balance_worker(args.balance_particles, args.balance_seconds, args.balance_worker == "on")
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
    balance = []
    for ranks in (2, 4):
        for rebalance in ("on", "off"):
            command = [MPIEXEC, "-n", str(ranks), sys.executable, os.path.abspath(__file__), "--balance-particles",
                       str(args.balance_particles), "--balance-seconds", str(args.balance_seconds), "--balance-worker",
                       rebalance]
            done = subprocess.run(command, capture_output=True, text=True, check=True)
            balance.append({"ranks": ranks, "rebalancing": rebalance,
                            **json.loads(done.stdout.strip().splitlines()[-1])})
    cost = checkpoint_cost(args.particles)
    if args.json:
        print(json.dumps({"fluid_particles": results[RUNS[0][0]][0]["fluid_particles"], "rows": table,
                          "balance": balance, "checkpoint": cost}))
        return 0
    print(f"3D dam break, {results[RUNS[0][0]][0]['fluid_particles']} fluid particles, {args.rounds} rounds of "
          f"{args.steps} steps (medians)")
    for row in table:
        extra = (f", ghosts {row['ghost_fraction']:.2f} per owned, exchange {row['exchange_ms_per_step']:.1f} "
                 f"ms/step ({row['alltoallv_ms_per_step']:.1f} in Alltoallv), {row['kb_sent_per_step']:.0f} kB/step "
                 "sent (rank 0)" if "ghost_fraction" in row else "")
        print(f"  {row['run']:<38} {row['ms_per_step']:8.1f} ms/step  x{row['speedup']:.2f}{extra}")
    print(f"balance: 3D dam break, {args.balance_particles} particles, its first {args.balance_seconds:g} s; the "
          "busiest rank's work over the mean, every 50 steps")
    for row in balance:
        print(f"  {row['ranks']} ranks, re-balancing {row['rebalancing']:<3}  mean {row['imbalance_mean']:.3f}  "
              f"largest {row['imbalance_max']:.3f}  at the end {row['imbalance_end']:.3f}  "
              f"{row['rebalances']} re-balances, {row['migrations']} migrations, {row['steps']} steps, "
              f"{row['ms_per_step']:.1f} ms/step")
    print(f"checkpoint: {cost['particles']} particles ({cost['fluid_particles']} fluid), "
          f"{cost['write_s_per_million']:.2f} s to write and {cost['read_s_per_million']:.2f} s to read per million "
          f"particles, {cost['mb_per_million']:.0f} MB per million ({cost['bytes_per_fluid_particle']:.0f} bytes per "
          "fluid particle)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
