"""Two-way coupling through the arrays: the user's own integrator moves a body from wsph's fluid force.

A box hangs on a vertical spring (stiffness k, natural length set so it rests half submerged in still water)
and is pushed down and released. wsph treats it as a kinematic body; each step the user's Warp kernel reads
the fluid's force on it (``solver.bodies.force``), integrates ``M dV/dt = F_fluid - M g - k (y - y_rest)``
with symplectic Euler, and writes the new pose and velocity for wsph's next step. Any rigid-body library on
Warp (newton, warp.sim) couples the same way: its body state in, wsph's force out.

    python examples/spring_mounted_body.py --spacing 0.04 --t-end 0.5
"""

import argparse

import numpy as np
import warp as wp

from wsph import geometry
from wsph.bodies import Body
from wsph.scenes.liquid import liquid
from wsph.solver import Solver


@wp.kernel
def spring_step(dt: float, mass: float, g: float, k: float, y_rest: float, force: wp.array(dtype=wp.vec3),
                position: wp.array(dtype=wp.vec3), velocity: wp.array(dtype=wp.vec3)):
    """Heave only: V += dt (F_y / M - g - k (y - y_rest) / M); y += dt V (the pose wsph puts the body at)."""
    y = position[0][1]
    vy = velocity[0][1] + dt * (force[0][1] / mass - g - k * (y - y_rest) / mass)
    velocity[0] = wp.vec3(0.0, vy, 0.0)
    position[0] = wp.vec3(position[0][0], y + dt * vy, position[0][2])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.02, help="particle spacing [m]")
    parser.add_argument("--t-end", type=float, default=1.5, help="end time [s]")
    parser.add_argument("--stiffness", type=float, default=2000.0, help="spring stiffness k [N/m per m depth]")
    parser.add_argument("--push", type=float, default=0.03, help="initial push below the rest height [m]")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)

    rho0, g, width, height, water = 1000.0, 9.81, 0.4, 0.2, 0.5
    bottom = water - 0.5 * height - args.push  # the rest pose is half submerged
    box = geometry.Box((0.8, bottom), (0.8 + width, bottom + height))
    cfg, state = liquid(geometry.Box((0.0, 0.0), (2.0, water)), [geometry.Box((0.0, 0.0), (2.0, 1.0))],
                        args.spacing, bodies=[Body("float", box, "kinematic")], rho0=rho0, g=g, device=args.device)
    solver = Solver(cfg, state)
    bodies = solver.bodies
    mass = 0.3 * rho0 * width * height  # lighter than the water it displaces at rest: the spring holds it down
    y_rest = water  # the centre at the still-water line: buoyancy 0.5 rho0 g W H = M g + the spring's pull
    buoyancy = 0.5 * rho0 * g * width * height
    natural = y_rest - (buoyancy - mass * g) / args.stiffness  # the spring's force vanishes here (it pulls down)
    heights = []
    while solver.time < args.t_end:
        dt = min(solver.stable_dt(), args.t_end - solver.time)
        wp.launch(spring_step, 1, inputs=[dt, mass, g, args.stiffness, natural, bodies.force, bodies.position,
                                          bodies.velocity], device=state.device)
        solver.step(dt)
        heights.append(float(bodies.position.numpy()[0][1]))
    heights = np.array(heights)
    print(f"t = {solver.time:.3f} s after {solver.steps} steps: centre height in [{heights.min():.4f}, "
          f"{heights.max():.4f}] m about the rest height {y_rest:.4f} m (released at {y_rest - args.push:.4f} m)")
    assert np.all(np.isfinite(heights)) and heights.max() > y_rest - args.push  # the water and spring lift it
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
