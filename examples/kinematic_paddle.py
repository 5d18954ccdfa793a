"""A user's Warp kernel drives a kinematic body: a paddle swinging back and forth in a water tank, and the
force the water puts on it, every step, as a ``wp.array``.

wsph's bodies are plain arrays (``solver.bodies.position``, ``.velocity``, ``.orientation``,
``.angular_velocity``, ``.force``, ``.torque``): the pipeline writes a kinematic body's pose and velocity for the
end of each step before :meth:`Solver.step`, and reads the fluid's force after it.

    python examples/kinematic_paddle.py --spacing 0.04 --t-end 0.5
"""

import argparse
import math

import numpy as np
import warp as wp

from wsph import geometry
from wsph.bodies import Body
from wsph.scenes.liquid import liquid
from wsph.solver import Solver


@wp.kernel
def swing(t: float, amplitude: float, omega: float, rest: wp.vec3, position: wp.array(dtype=wp.vec3),
          velocity: wp.array(dtype=wp.vec3)):
    """The paddle's centre at time t: rest + amplitude sin(omega t) along x, and its velocity."""
    position[0] = rest + wp.vec3(amplitude * wp.sin(omega * t), 0.0, 0.0)
    velocity[0] = wp.vec3(amplitude * omega * wp.cos(omega * t), 0.0, 0.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.025, help="particle spacing [m]")
    parser.add_argument("--t-end", type=float, default=1.0, help="end time [s]")
    parser.add_argument("--amplitude", type=float, default=0.1, help="paddle excursion [m]")
    parser.add_argument("--period", type=float, default=1.0, help="paddle period [s]")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)

    tank = geometry.Box((0.0, 0.0), (2.0, 1.0))
    paddle = Body("paddle", geometry.Box((0.7, 0.2), (0.85, 0.8)), "kinematic")
    cfg, state = liquid(geometry.Box((0.0, 0.0), (2.0, 0.5)), [tank], args.spacing, bodies=[paddle],
                        device=args.device)
    solver = Solver(cfg, state)
    bodies = solver.bodies
    rest = wp.vec3(*bodies.position.numpy()[0])
    omega = 2.0 * math.pi / args.period
    peak = 0.0
    while solver.time < args.t_end:
        dt = min(solver.stable_dt(), args.t_end - solver.time)
        wp.launch(swing, 1, inputs=[solver.time + dt, args.amplitude, omega, rest, bodies.position, bodies.velocity],
                  device=state.device)
        solver.step(dt)
        peak = max(peak, abs(float(bodies.force.numpy()[0][0])))
    x = bodies.position.numpy()[0]
    print(f"t = {solver.time:.3f} s after {solver.steps} steps: paddle at x = {x[0]:.4f} m "
          f"(commanded {rest[0] + args.amplitude * math.sin(omega * solver.time):.4f} m), "
          f"largest horizontal water force {peak:.1f} N/m")
    assert np.isfinite(peak) and peak > 0.0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
