"""Two-way coupling with newton: a newton rigid body floats in wsph's water.

A box of half the water's density, tilted by 0.15 rad, is dropped onto still water (2D, per unit depth): it
sinks to its draft and rights itself. newton
(https://github.com/newton-physics/newton, on Warp's CPU device) integrates the body under gravity and the
fluid's wrench; wsph sees it as a kinematic body. Each step, two small Warp kernels move the data across:

* wsph -> newton: ``solver.bodies.force`` and ``solver.bodies.torque`` (world frame, about the centre of mass)
  into newton's ``State.body_f`` (the same convention: a world-frame wrench at the centre of mass, linear first);
* newton -> wsph: newton's ``State.body_q`` (transform at the centre of mass) and ``State.body_qd`` (linear
  velocity of the centre of mass, then angular, world frame) into ``solver.bodies.position``, ``orientation``,
  ``velocity`` and ``angular_velocity``: the pose the body has at the end of the step wsph then takes.

The same drop is run with wsph integrating the body itself (``motion="dynamic"``), and the two heave and roll
histories are compared: they differ only in the integrators (newton's symplectic Euler against wsph's leapfrog)
and in the coupled run's force lagging one step. In 2D every mass, force and inertia is per unit depth, which
newton's 3D body carries unchanged (its motion stays in the plane: no out-of-plane force or torque reaches it).

    pip install "wsph[newton]"
    python examples/newton_floating_body.py --spacing 0.02 --t-end 2

Split over MPI ranks (``mpiexec -n 2 python -m mpi4py examples/newton_floating_body.py``) the fluid goes to
:class:`wsph.distributed.DistributedRun`, whose bodies' force and torque are alike on every rank: each rank runs
the same newton step on them and sets the same pose, and rank 0 prints the comparison.
"""

import argparse
import os

import numpy as np
import warp as wp

from wsph import geometry
from wsph.bodies import Body, angle_of
from wsph.scenes.liquid import liquid
from wsph.solver import Solver

TILT = 0.15  # the box's initial roll [rad]; the body frame starts as the world's (angle 0)


@wp.kernel
def fluid_wrench(force: wp.array(dtype=wp.vec3), torque: wp.array(dtype=wp.vec3),
                 body_f: wp.array(dtype=wp.spatial_vector)):
    """wsph's fluid force and torque on body k into newton's external wrench (linear, angular)."""
    k = wp.tid()
    body_f[k] = wp.spatial_vector(force[k], torque[k])


@wp.kernel
def newton_pose(body_q: wp.array(dtype=wp.transform), body_qd: wp.array(dtype=wp.spatial_vector),
                position: wp.array(dtype=wp.vec3), orientation: wp.array(dtype=wp.quat),
                velocity: wp.array(dtype=wp.vec3), angular_velocity: wp.array(dtype=wp.vec3)):
    """newton's pose and twist of body k into wsph's kinematic body k."""
    k = wp.tid()
    position[k] = wp.transform_get_translation(body_q[k])
    orientation[k] = wp.transform_get_rotation(body_q[k])
    velocity[k] = wp.spatial_top(body_qd[k])
    angular_velocity[k] = wp.spatial_bottom(body_qd[k])


def scene(spacing: float, motion: str, device: str):
    """The tank (1.2 x 0.9 m, water 0.45 m deep) and a 0.3 x 0.15 m box of density 500 kg/m^3, tilted by
    TILT, released with its lowest corner 0.02 m above the water."""
    rho0, water, width, height = 1000.0, 0.45, 0.3, 0.15
    c, s = np.cos(TILT), np.sin(TILT)
    lowest = 0.5 * (height * c + width * s)  # the lowest corner below the centre
    box = geometry.Transformed(geometry.Box((-0.5 * width, -0.5 * height), (0.5 * width, 0.5 * height)),
                               rotation=[[c, -s], [s, c]], translation=(0.6, water + 0.02 + lowest))
    body = Body("box", box, motion, density=0.5 * rho0)  # a kinematic body's density only sizes newton's
    return liquid(geometry.Box((0.0, 0.0), (1.2, water)), [geometry.Box((0.0, 0.0), (1.2, 0.9))], spacing,
                  bodies=[body], rho0=rho0, device=device), body


def fluid_solver(cfg, state, comm):
    """One process's solver, or with ``comm`` (more than one rank) the run split over its ranks."""
    if comm is None:
        return Solver(cfg, state)
    from wsph.distributed import DistributedRun, distributed_config

    return DistributedRun(comm, distributed_config(cfg), state)


def run(spacing: float, t_end: float, coupled: bool, device: str, comm=None):
    """History ``(times, centre heights [m], roll angles [rad])`` of the box, integrated by newton (coupled) or by
    wsph; split over the ranks of ``comm`` where given."""
    (cfg, state), body = scene(spacing, "kinematic" if coupled else "dynamic", device)
    solver = fluid_solver(cfg, state, comm)
    bodies = solver.bodies
    if coupled:
        import newton

        mass, com, inertia = body.properties()  # per unit depth [kg/m, m, kg m]
        i_zz = float(inertia[2, 2])
        builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=(0.0, cfg.gravity[1], 0.0))
        builder.add_body(xform=wp.transform(wp.vec3(float(com[0]), float(com[1]), 0.0), wp.quat_identity()),
                         mass=mass, inertia=wp.mat33(np.eye(3) * i_zz), label="box")
        model = builder.finalize(device=device)
        integrator = newton.solvers.SolverSemiImplicit(model, angular_damping=0.0)
        now, then, control = model.state(), model.state(), model.control()
    times, heights, angles = [0.0], [float(bodies.position.numpy()[0][1])], [0.0]
    while solver.time < t_end:
        dt = min(solver.stable_dt(), t_end - solver.time)
        if coupled:
            wp.launch(fluid_wrench, bodies.count, inputs=[bodies.force, bodies.torque], outputs=[now.body_f],
                      device=device)
            integrator.step(now, then, control, None, dt)
            wp.launch(newton_pose, bodies.count, inputs=[then.body_q, then.body_qd],
                      outputs=[bodies.position, bodies.orientation, bodies.velocity, bodies.angular_velocity],
                      device=device)
            now, then = then, now
        solver.step(dt)
        times.append(solver.time)
        heights.append(float(bodies.position.numpy()[0][1]))
        angles.append(float(angle_of(bodies.orientation.numpy()[0])))
    return np.array(times), np.array(heights), np.array(angles)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", type=float, default=0.02, help="particle spacing [m]")
    parser.add_argument("--t-end", type=float, default=1.0, help="end time [s]")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)
    comm = None
    if any(os.environ.get(size, "1") != "1" for size in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")):  # under mpiexec
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
    t_newton, y_newton, a_newton = run(args.spacing, args.t_end, True, args.device, comm)
    t_wsph, y_wsph, a_wsph = run(args.spacing, args.t_end, False, args.device, comm)
    if comm is not None and comm.rank != 0:
        return 0
    gaps = []
    for name, ours, theirs, unit in (("heave", y_wsph, y_newton, "m"), ("roll", a_wsph, a_newton, "rad")):
        gap = float(np.max(np.abs(theirs - np.interp(t_newton, t_wsph, ours))))
        gaps.append(gap / float(np.ptp(ours)))
        print(f"{name}: from {ours[0]:.4f} to {ours[-1]:.4f} {unit} (wsph's own integrator), {theirs[-1]:.4f} "
              f"{unit} (newton); the histories differ by at most {gap:.2e} {unit}, {gaps[-1]:.1%} of the range")
    assert np.all(np.isfinite(y_newton)) and max(gaps) < 0.02, "the newton-coupled body left wsph's path"
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
