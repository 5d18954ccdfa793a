"""Step a solver in your own loop and write its frames to USD, with the prims and primvars of ``wsph run``.

A box floats in a tank of water; a wall probe and a wave gauge are read at every frame. The solver re-sorts its
particles as it goes; the frames are written in id order, so particle k is the same particle in every frame (as
``state.in_id_order("x")`` gives the positions at the end).

    python examples/write_frames.py --spacing 0.04 --t-end 0.2 --out frames.usdc
"""

import argparse

import numpy as np
import warp as wp

from wsph import Solver, StageWriter, geometry
from wsph.bodies import Body
from wsph.probes import Probes
from wsph.scenes.liquid import liquid


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.02, help="particle spacing [m]")
    parser.add_argument("--t-end", type=float, default=1.0, help="end time [s]")
    parser.add_argument("--fps", type=float, default=50.0)
    parser.add_argument("--out", default="frames.usdc")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING  # a script's choice: Warp's banner and compile lines off


    tank = geometry.Box((0.0, 0.0), (1.6, 0.8))
    box = Body("box", geometry.Box((0.6, 0.42), (1.0, 0.62)), "dynamic", density=500.0)
    cfg, state = liquid(fluid=geometry.Box((0.0, 0.0), (1.6, 0.4)), containers=[tank], spacing=args.spacing,
                        bodies=[box], device=args.device)
    solver = Solver(cfg, state)
    probes = Probes(state, cfg.kernel, cfg.h_factor * args.spacing, 2, [("probe", "wall", (0.0, 0.1)),
                    ("gauge", "level", (0.3,))], tank.bounds(), gravity=cfg.gravity)
    frames = int(np.floor(args.t_end * args.fps + 1e-9))
    with StageWriter(solver, args.out, args.fps, probes=probes) as writer:
        writer.write()  # t = solver.time = 0
        for k in range(1, frames + 1):
            solver.advance_to(k / args.fps)
            writer.write()
    wall, level = probes.rows[-1]
    first = state.in_id_order("x")[0]  # the particle of id 0, wherever the re-sorts put it
    print(f"wrote {args.out}: {writer.frames} frames, {solver.steps} steps; at t = {solver.time:.3g} s the wall "
          f"probe reads {wall:.4g} Pa, the gauge {level:.4g} m; the box is at y = "
          f"{solver.bodies.position.numpy()[0][1]:.4g} m, particle 0 at ({first[0]:.3g}, {first[1]:.3g}) m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
