"""A user's own Warp kernel pushing wsph's particles each step: wind over a collapsing water column.

wsph's state is plain ``wp.array``s, so any Warp kernel can read and change it between steps.  Here a
horizontal wind acceleration acts on the water above a given height (operator splitting: wsph's step,
then the user's kick).

    python examples/external_force.py --particles 800 --t-end 0.2
"""

import argparse

import numpy as np
import warp as wp

from wsph.scenes.dam_break import DamBreak
from wsph.solver import Solver


@wp.kernel
def wind(v: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32),
         n_fluid: int, height: float, strength: float, dt: float):
    i = wp.tid()
    if ids[i] < n_fluid and x[i][1] > height:  # fluid particles above the wind line
        v[i] = v[i] + dt * wp.vec3(strength, 0.0, 0.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=2000)
    parser.add_argument("--t-end", type=float, default=0.3)
    parser.add_argument("--wind", type=float, default=20.0, help="wind acceleration [m/s^2]")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)

    fronts = {}
    for strength in (0.0, args.wind):
        scene = DamBreak(particles=args.particles, t_end=args.t_end)
        cfg, state = scene.build(args.device)
        solver = Solver(cfg, state)
        while solver.time < args.t_end:
            dt = min(solver.stable_dt(), args.t_end - solver.time)
            solver.step(dt)
            wp.launch(wind, state.n, inputs=[state.v, state.x, state.ids, state.n_active, 1.0, strength, dt],
                      device=state.device)
        fronts[strength] = float(state.numpy("x")[:, 0].max())
        print(f"wind {strength:5.1f} m/s^2: surge front at x = {fronts[strength]:.3f} m after {solver.steps} steps")
    assert np.isfinite(list(fronts.values())).all()
    gain, drift = fronts[args.wind] - fronts[0.0], 0.5 * args.wind * args.t_end**2
    if args.wind > 0.0:  # the wind drags the surface water along, and the front with it
        print(f"the wind moved the front {gain:.3f} m further ({gain / drift:.0%} of a free particle's drift "
              f"{drift:.3f} m)")
        assert gain > 0.05 * drift, f"the wind moved the front by {gain:.4f} m only"
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
