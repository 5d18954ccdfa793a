"""Today's code against an earlier revision on the same scene, alternately in one process.

The revision's ``wsph/`` is exported with ``git archive`` into a temporary folder as the package ``wsph_base``
(wsph imports itself relatively, so both load side by side), both build the same scene, and rounds of steps
alternate between them, so that both see the same machine load. Prints the median time per step of each and
their ratio (new / base; < 1 is faster). The two runs start from the same particles and step at their own
stable time step, the same number of steps; ``bit_identical`` says whether their positions and velocities
still agree bit for bit at the end (they do where the arithmetic is the same: ``tests/test_regression.py``).

Usage:  python benchmarks/compare_revisions.py --base REV [--scene dam-break] [--dim 3] [--particles 65536]
        [--rounds 5] [--steps 10] [--threads K] [--json]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import warp as wp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def export(rev: str, folder: str) -> None:
    """``wsph/`` of revision ``rev`` as ``folder/wsph_base``."""
    archive = subprocess.run(["git", "-C", ROOT, "archive", rev, "wsph"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", folder], input=archive, check=True)
    os.rename(os.path.join(folder, "wsph"), os.path.join(folder, "wsph_base"))


def solver_of(package: str, scene_name: str, kwargs: dict):
    scenes = importlib.import_module(f"{package}.scenes")
    solver_mod = importlib.import_module(f"{package}.solver")
    cfg, state = scenes.get(scene_name)(**kwargs).build("cpu")
    return solver_mod.Solver(cfg, state), importlib.import_module(f"{package}.parallel")


def timed_steps(solver, steps: int) -> list[float]:
    out = []
    for _ in range(steps):
        t0 = time.perf_counter()
        solver.step(solver.stable_dt())
        wp.synchronize()
        out.append(time.perf_counter() - t0)
        if solver.config.sort_every and solver.steps % solver.config.sort_every == 0:
            solver.sort()
    return out


def same_state(a, b) -> bool:
    """Positions and velocities equal bit for bit, particle by particle (by id: sorting reorders them)."""
    def by_id(state, name):
        return getattr(state, name).numpy()[np.argsort(state.ids.numpy())]

    return all(np.array_equal(by_id(a, name), by_id(b, name)) for name in ("x", "v"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="git revision to compare with (e.g. a commit or HEAD~1)")
    parser.add_argument("--scene", default="dam-break")
    parser.add_argument("--dim", type=int, default=3, help="scene dimension (scenes with a dim option)")
    parser.add_argument("--particles", type=int, default=65536)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="steps per round and code")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads of both (default: all cores)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    kwargs = {"particles": args.particles} | ({"dim": args.dim} if args.dim else {})
    with tempfile.TemporaryDirectory() as folder:
        export(args.base, folder)
        sys.path.insert(0, folder)
        solvers = {}
        for name, package in (("base", "wsph_base"), ("new", "wsph")):
            solver, parallel = solver_of(package, args.scene, kwargs)
            if args.threads:
                parallel.set_num_threads(args.threads)
            timed_steps(solver, 2)  # compile and warm up
            solvers[name] = solver
        times = {name: [] for name in solvers}
        for _ in range(args.rounds):
            for name, solver in solvers.items():
                times[name] += timed_steps(solver, args.steps)
    ms = {name: 1e3 * statistics.median(t) for name, t in times.items()}
    out = {"scene": args.scene, "base": args.base, "fluid_particles": solvers["new"].state.n_active,
           "ms_per_step": ms, "ratio_new_over_base": ms["new"] / ms["base"],
           "bit_identical": same_state(solvers["base"].state, solvers["new"].state)}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{args.scene}, {out['fluid_particles']} fluid particles, {args.rounds} x {args.steps} steps each")
        for name, value in ms.items():
            print(f"  {name:<5} {value:8.1f} ms/step (median)")
        print(f"  new / base x{out['ratio_new_over_base']:.3f}; bit-identical at the end: {out['bit_identical']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
