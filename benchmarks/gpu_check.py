"""Run the scenes on cuda:0 and on the CPU, check that the results agree, and time both.

Nothing in wsph assumes the CPU: ``device`` flows through every allocation and launch and ``Solver.step`` has no
host synchronisation.  This script is the check of that claim on a machine with an NVIDIA GPU; without one it says
so and exits 0.  Results agree to float32 round-off grown over the steps, not bit for bit (the GPU sums in
another order and fuses multiply-adds).

Usage:  python benchmarks/gpu_check.py [--steps 50] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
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
    for row in rows:
        print(json.dumps(row) if args.json else
              f"{row['scene']:<13} {row['particles']:>7}  cpu {row['cpu_ms_per_step']:9.2f} ms  gpu "
              f"{row['gpu_ms_per_step']:8.2f} ms  x{row['speedup']:<7} dx {row['max_position_difference']:.1e} "
              f"drho {row['max_density_difference']:.1e}  {'ok' if row['agree'] else 'DIFFERENT'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
