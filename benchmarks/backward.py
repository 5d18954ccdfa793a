"""What a taped run costs: the backward pass against the forward step, in time and memory, per step and particle.

The still tank (Hydrostatic, Adami walls, no artificial viscosity) is stepped ``--steps`` fixed steps three ways in
one process: the plain solver (``Solver.step``, half lists where they apply), the taped forward
(:meth:`wsph.gradients.TapedRun.forward`, the kernels with adjoints over full lists, a state per stage) and the
tape's backward pass from the probe pressure. Memory is what the taped run allocates for its stages, with their
gradient arrays, per step and per particle (fluid and walls); one thread (the CPU launches are not split).
``--precision float64`` tapes the run with the kernels in double precision (:mod:`wsph.precision`; the plain step
stays float32, the baseline).

Usage:  python benchmarks/backward.py [--particles 800] [--steps 50] [--rounds 3] [--precision float32] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

import warp as wp


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=800, help="fluid particles of the still tank (about)")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of each timing; the median is reported")
    parser.add_argument("--precision", choices=("float32", "float64"), default="float32",
                        help="the taped run's precision (the plain step is float32)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    from wsph import parallel
    from wsph.gradients import TapedRun
    from wsph.scenes.hydrostatic import Hydrostatic
    from wsph.solver import Solver

    parallel.set_num_threads(1)
    scene = Hydrostatic(particles=args.particles, settle_time=0.0, pressure_normalised=False, alpha=0.0)

    def build():
        cfg, state = scene.build(device="cpu")
        return dataclasses.replace(cfg, neighbour_skin=0.3), state

    cfg, state = build()
    solver = Solver(cfg, state)
    dt = 0.5 * solver.stable_dt()
    run = TapedRun(*build(), dt, args.steps, precision=args.precision)
    point = (scene.depth, 0.3 * scene.depth)

    def plain():
        cfg_p, state_p = build()
        s = Solver(cfg_p, state_p)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            s.step(dt)
        return time.perf_counter() - t0

    def taped():
        t0 = time.perf_counter()
        run.forward()
        with run.tape:
            loss = run.probe_pressure(point)
        t1 = time.perf_counter()
        run.tape.backward(loss)
        return t1 - t0, time.perf_counter() - t1

    plain(), taped()  # compile and load
    t_plain = statistics.median(plain() for _ in range(args.rounds))
    rounds = [taped() for _ in range(args.rounds)]
    t_fwd = statistics.median(r[0] for r in rounds)
    t_bwd = statistics.median(r[1] for r in rounds)
    n = run.state.n
    stage_bytes = run.allocated_bytes
    per = 1e6 / (args.steps * n)
    out = {"particles": n, "fluid": run.state.n_active, "steps": args.steps, "dt": dt, "precision": args.precision,
           "plain_us_per_step_particle": t_plain * per, "taped_forward_us_per_step_particle": t_fwd * per,
           "backward_us_per_step_particle": t_bwd * per, "backward_over_plain": t_bwd / t_plain,
           "taped_forward_over_plain": t_fwd / t_plain,
           "bytes_per_step_particle": stage_bytes / (args.steps * n)}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"still tank, {n} particles ({run.state.n_active} fluid), {args.steps} steps of {dt:.3g} s, 1 thread, "
              f"taped in {args.precision}")
        print(f"  plain step     {out['plain_us_per_step_particle']:.3f} us per step and particle")
        print(f"  taped forward  {out['taped_forward_us_per_step_particle']:.3f} us "
              f"({out['taped_forward_over_plain']:.2f}x the plain step)")
        print(f"  backward       {out['backward_us_per_step_particle']:.3f} us "
              f"({out['backward_over_plain']:.2f}x the plain step)")
        print(f"  memory         {out['bytes_per_step_particle']:.0f} bytes per step and particle (stages and "
              "their gradients)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
