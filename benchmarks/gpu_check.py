"""Run the scenes on cuda:0 and on the CPU, check that the results agree, and time both.

Nothing in wsph assumes the CPU: ``device`` flows through every allocation and launch and ``Solver.step`` has no
host synchronisation.  This script is the check of that claim on a machine with an NVIDIA GPU; without one it says
so and exits 0.  Results agree to float32 round-off grown over the steps, not bit for bit (the GPU sums in
another order and fuses multiply-adds).

The two-rank case: the dam break split over two MPI ranks, each on a GPU of its node (``--device cuda`` of ``wsph
run``: ``cuda:<local rank mod the GPUs>``, the halo through host memory), against one process on cuda:0, by
``mpiexec -n 2`` beside this Python (the ``mpi`` extra); skipped where that is missing.

Usage:  python benchmarks/gpu_check.py [--steps 50] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import warp as wp

CASES = (
    ("shock-tube", {"particles": 1000}),
    ("sedov", {"dim": 2, "particles": 10000}),
    ("dam-break", {"dim": 2, "particles": 5000}),
    ("dam-break", {"dim": 3, "particles": 62500}),
    ("taylor-green", {"particles": 2500}),
    ("gresho", {"particles": 2500}),
    ("floating-body", {"particles": 800}),  # a dynamic rigid body: the body kernels
    ("wave-tank", {"particles": 1000}),  # a kinematic body driven from the host, an absorbing zone
    ("channel", {"particles": 2000}),  # open boundaries: particles created and removed
)


def run(name, kwargs, device, steps):
    from wsph import scenes
    from wsph.solver import Solver

    scene = scenes.get(name)(**kwargs)
    cfg, state = scene.build(device)
    solver = Solver(cfg, state)
    dt = solver.stable_dt()
    times = []
    for _ in range(steps):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        solver.step(dt)  # a fixed step, the same on both devices
        wp.synchronize_device(device)
        times.append(time.perf_counter() - t0)
    solver.check()
    order = np.argsort(state.ids.numpy())
    return {"x": state.x.numpy()[order], "rho": state.rho.numpy()[order], "ms": 1e3 * statistics.median(times),
            "n": state.n_active}


SPLIT = ("dam-break", {"dim": 2, "particles": 5000})  # the two-rank case


def split(steps: int, device: str = "cuda") -> dict:
    """Under ``mpiexec -n 2``: SPLIT over the ranks, on ``device`` (``"cuda"``: a GPU each), and in one process
    (on cuda:0); on rank 0 the row, else {}."""
    from mpi4py import MPI

    from wsph import scenes
    from wsph.distributed import DistributedRun, distributed_config, rank_device
    from wsph.solver import Solver

    comm = MPI.COMM_WORLD
    name, kwargs = SPLIT
    one, single = None, "cuda:0" if device == "cuda" else device
    if comm.rank == 0:  # the one-GPU run first: it compiles the kernels the other rank loads
        cfg, state = scenes.get(name)(**kwargs).build(single)
        solver = Solver(distributed_config(cfg), state)
        start = time.perf_counter()
        for _ in range(steps):
            solver.step(solver.stable_dt())
        wp.synchronize_device(single)
        one = (time.perf_counter() - start, state.x.numpy()[np.argsort(state.ids.numpy())][: state.n_active])
    comm.Barrier()
    device = rank_device(comm, device)
    cfg, state = scenes.get(name)(**kwargs).build(device)
    run = DistributedRun(comm, distributed_config(cfg), state)
    start = time.perf_counter()
    for _ in range(steps):
        run.step()
    wp.synchronize_device(device)
    seconds = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    x = run.gather("x")
    devices = comm.gather(device, root=0)
    if comm.rank != 0:
        return {}
    scale = max(float(np.ptp(one[1])), 1e-30)
    dx = float(np.max(np.abs(one[1] - x))) / scale
    return {"scene": f"{name} on 2 ranks", **kwargs, "devices": ",".join(devices), "particles": len(x),
            "one_gpu_ms_per_step": round(1e3 * one[0] / steps, 3),
            "two_ranks_ms_per_step": round(1e3 * seconds / steps, 3), "max_position_difference": dx, "agree": dx < 1e-3}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--split", action="store_true", help="(under mpiexec -n 2) the two-rank case alone")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    if args.split:
        row = split(args.steps) if wp.get_cuda_device_count() else {}
        if row:
            print(json.dumps(row))
        return 0
    if wp.get_cuda_device_count() == 0:
        print("no CUDA device: nothing to check")
        return 0
    rows, ok = [], True
    for name, kwargs in CASES:
        cpu = run(name, kwargs, "cpu", args.steps)
        gpu = run(name, kwargs, "cuda:0", args.steps)
        scale = max(float(np.ptp(cpu["x"])), 1e-30)
        dx = float(np.max(np.abs(cpu["x"] - gpu["x"]))) / scale
        drho = float(np.max(np.abs(cpu["rho"] - gpu["rho"]) / np.abs(cpu["rho"])))
        agree = dx < 1e-3 and drho < 1e-2
        ok &= agree
        rows.append({"scene": name, **kwargs, "particles": cpu["n"], "cpu_ms_per_step": round(cpu["ms"], 3),
                     "gpu_ms_per_step": round(gpu["ms"], 3), "speedup": round(cpu["ms"] / gpu["ms"], 2),
                     "max_position_difference": dx, "max_density_difference": drho, "agree": agree})
    mpiexec = os.path.join(os.path.dirname(sys.executable), "mpiexec")
    if os.path.exists(mpiexec):  # the two-rank case, a GPU per rank
        done = subprocess.run([mpiexec, "-n", "2", sys.executable, "-m", "mpi4py", os.path.abspath(__file__),
                               "--split", "--steps", str(args.steps)], capture_output=True, text=True, timeout=600)
        lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
        row = json.loads(lines[-1]) if done.returncode == 0 and lines else {
            "scene": f"{SPLIT[0]} on 2 ranks", "particles": 0, "agree": False, "error": done.stderr[-500:]}
        ok &= row["agree"]
        rows.append(row)
    for row in rows:
        if "two_ranks_ms_per_step" in row or "error" in row:
            print(json.dumps(row) if args.json else
                  f"{row['scene']:<13} {row['particles']:>7}  one gpu {row.get('one_gpu_ms_per_step', 0):8.2f} ms  "
                  f"two ranks {row.get('two_ranks_ms_per_step', 0):8.2f} ms ({row.get('devices', '')})  dx "
                  f"{row.get('max_position_difference', float('nan')):.1e}  {'ok' if row['agree'] else 'DIFFERENT'}"
                  + (f"  {row['error']}" if "error" in row else ""))
            continue
        print(json.dumps(row) if args.json else
              f"{row['scene']:<13} {row['particles']:>7}  cpu {row['cpu_ms_per_step']:9.2f} ms  gpu "
              f"{row['gpu_ms_per_step']:8.2f} ms  x{row['speedup']:<7} dx {row['max_position_difference']:.1e} "
              f"drho {row['max_density_difference']:.1e}  {'ok' if row['agree'] else 'DIFFERENT'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
