"""What the Verlet neighbour list buys: the 3D dam break with the list and with a grid query every step.

Two solvers step identical particles, one with ``SolverConfig.neighbour_skin`` (default 0.1), one with 0 (the
grid queried every step), alternately in one process so that both see the same machine load. ``--t-mid``
first advances both to that time, where the surge moves fast and the list is re-recorded more often.

Usage:  python benchmarks/neighbour_list.py [--particles 65536] [--t-mid 0] [--skin 0.1] [--rounds 5]
        [--steps 10] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics

import warp as wp


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=65536, help="fluid particles of the 3D dam break")
    parser.add_argument("--t-mid", type=float, default=0.0, help="advance both solvers to this time [s] first")
    parser.add_argument("--skin", type=float, default=0.1, help="neighbour_skin of the list run")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="steps per round and solver")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    from wsph._solver_kernels import RECORD
    from wsph.bench import step_times
    from wsph.scenes import DamBreak
    from wsph.solver import Solver

    scene = DamBreak(dim=3, particles=args.particles)
    solvers = {}
    for name, skin in (("list", args.skin), ("grid", 0.0)):
        cfg, state = scene.build("cpu")
        solvers[name] = Solver(dataclasses.replace(cfg, neighbour_skin=skin), state)
        if args.t_mid > 0.0:
            solvers[name].advance_to(args.t_mid)
    times = {name: [] for name in solvers}
    recorded, stepped = 0, 0
    for _ in range(args.rounds):
        for name, solver in solvers.items():
            for _ in range(args.steps):
                times[name] += step_times(solver, 1)
                if name == "list":
                    recorded += solver.list_mode == RECORD
                    stepped += 1
                if solver.config.sort_every and solver.steps % solver.config.sort_every == 0:
                    solver.sort()
    ms = {name: 1e3 * statistics.median(t) for name, t in times.items()}
    out = {"fluid_particles": solvers["list"].state.n_active, "t": solvers["list"].time, "ms_per_step": ms,
           "speedup": ms["grid"] / ms["list"], "recorded_fraction": recorded / max(1, stepped),
           "list_entries_per_particle": round(float(solvers["list"].lists.nbr_count.numpy().mean()), 1)}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"3D dam break, {out['fluid_particles']} fluid particles, t = {out['t']:.3f} s")
        print(f"  grid query every step  {ms['grid']:8.1f} ms/step")
        print(f"  neighbour list         {ms['list']:8.1f} ms/step  (re-recorded on "
              f"{100 * out['recorded_fraction']:.0f}% of steps, "
              f"{out['list_entries_per_particle']} entries per particle)")
        print(f"  speed-up x{out['speedup']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
