"""Gradient descent through wsph: the initial velocity of a tank's water that makes two probes read target pressures.

The water of the still tank (:class:`wsph.scenes.hydrostatic.Hydrostatic`, Adami walls) is given a uniform initial
velocity ``u``; after ``--steps`` fixed steps a probe beside the right wall and one above the bottom read the
pressure (the water hammer of the velocity against each wall, about ``rho0 c0 u``). The run is taped
(:class:`wsph.gradients.TapedRun`), the loss ``sum_k ((p_k - p_k*) / (rho0 c0 1 m/s))^2`` differentiated by ``u``
(the sum of the fluid's ``v0.grad``), and ``u`` found by Adam (Kingma & Ba 2015, ICLR, Algorithm 1; beta1 = 0.5, its
step decaying geometrically) from rest for
targets that ``--target`` m/s gives. A plain :class:`~wsph.solver.Solver` run at the found ``u`` (half lists,
re-sorts and all) then reads the probes again.

    python examples/inverse_tank.py --particles 200 --steps 50 --iterations 30
"""

import argparse
import dataclasses

import numpy as np
import warp as wp

from wsph.gradients import TapedRun, probe_kernels
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.solver import Solver


def tank(particles: int, device: str):
    """The still tank without its settling phase, with the plain pressure gradient and no artificial viscosity
    (whose switch on approaching pairs has no derivative where v_ab . r_ab = 0), lists with a skin of 0.3."""
    scene = Hydrostatic(particles=particles, settle_time=0.0, pressure_normalised=False, alpha=0.0)
    cfg, state = scene.build(device=device)
    return scene, dataclasses.replace(cfg, neighbour_skin=0.3), state


def set_velocity(v: wp.array, n_fluid: int, u) -> None:
    """The fluid's velocity ``u`` [m/s] (2 components), the walls' 0."""
    values = np.zeros((v.shape[0], 3), dtype=np.float32)
    values[:n_fluid, :2] = u
    v.assign(values)


def probe_points(scene):
    h = scene.depth
    return [(2.0 * h - 0.15 * h, 0.3 * h), (h, 0.1 * h)]


def plain_run(scene, cfg, u, dt: float, steps: int, device: str) -> np.ndarray:
    """The probes' pressures [Pa] after ``steps`` steps of ``dt`` [s] of an ordinary solver from velocity ``u``."""
    _, _, state = tank(scene.particles, device)
    set_velocity(state.v, state.n_active, u)
    solver = Solver(cfg, state)
    for _ in range(steps):
        solver.step(dt)
    gather, finish = probe_kernels(solver.key)
    values = []
    for point in probe_points(scene):
        sums, out = wp.zeros(2, dtype=float, device=device), wp.zeros(1, dtype=float, device=device)
        wp.launch(gather, state.n_active, inputs=[solver.params, state.arrays, wp.vec3(*point, 0.0), sums],
                  device=device)
        wp.launch(finish, 1, inputs=[sums, out], device=device)
        values.append(float(out.numpy()[0]))
    return np.array(values)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=200, help="fluid particles (about)")
    parser.add_argument("--steps", type=int, default=50, help="fixed time steps of the taped run")
    parser.add_argument("--iterations", type=int, default=30, help="Adam iterations")
    parser.add_argument("--rate", type=float, default=0.08, help="Adam's first step [m/s]")
    parser.add_argument("--decay", type=float, default=0.95, help="the step's factor per iteration")
    parser.add_argument("--target", type=float, nargs=2, default=(0.4, -0.2), help="the velocity [m/s] whose "
                        "probe pressures are the targets")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)

    scene, cfg, state = tank(args.particles, args.device)
    dt = 0.5 * Solver(cfg, tank(args.particles, args.device)[2]).stable_dt()
    run = TapedRun(cfg, state, dt, args.steps)
    n = state.n_active
    scale = cfg.eos.rho0 * cfg.eos.c0 * 1.0  # the water hammer of 1 m/s [Pa]

    def pressures(u, record: bool):
        set_velocity(run.v0, n, u)
        run.forward(record=record)
        context = run.tape if record else None
        if context is None:
            return [run.probe_pressure(p) for p in probe_points(scene)], None
        with run.tape:
            probes = [run.probe_pressure(p) for p in probe_points(scene)]
            loss = wp.zeros(1, dtype=float, device=args.device, requires_grad=True)
            wp.launch(misfit, 1, inputs=[probes[0], probes[1], targets, scale, loss], device=args.device)
        return probes, loss

    targets = wp.array([p.numpy()[0] for p in pressures(np.array(args.target), False)[0]], dtype=float,
                       device=args.device)
    u, m, s = np.zeros(2), np.zeros(2), np.zeros(2)
    beta1, beta2 = 0.5, 0.999
    history = []
    for it in range(1, args.iterations + 1):
        _, loss = pressures(u, True)
        run.tape.backward(loss)
        grad = run.v0.grad.numpy()[:n, :2].astype(np.float64).sum(axis=0)
        history.append(float(loss.numpy()[0]))
        m = beta1 * m + (1.0 - beta1) * grad
        s = beta2 * s + (1.0 - beta2) * grad * grad
        u = u - args.rate * args.decay ** (it - 1) * (m / (1.0 - beta1**it)) / (np.sqrt(s / (1.0 - beta2**it)) + 1e-12)
        print(f"iteration {it:3d}: loss {history[-1]:.4e}, u = ({u[0]:+.4f}, {u[1]:+.4f}) m/s")
    probes, loss = pressures(u, True)
    history.append(float(loss.numpy()[0]))
    check = plain_run(scene, cfg, u, dt, args.steps, args.device)
    target = targets.numpy()
    print(f"loss fell {history[0] / history[-1]:.3g}x in {args.iterations} iterations "
          f"({history[0]:.4e} -> {history[-1]:.4e}); found u = ({u[0]:+.4f}, {u[1]:+.4f}) m/s, "
          f"target u = ({args.target[0]:+.4f}, {args.target[1]:+.4f}) m/s")
    taped = [p.numpy()[0] for p in probes]
    print("taped run at the found u: " + ", ".join(f"{c:.1f}" for c in taped) + " Pa; plain run: probe pressures "
          + ", ".join(f"{c:.1f}" for c in check) + " Pa; targets "
          + ", ".join(f"{t:.1f}" for t in target) + " Pa; largest misfit "
          + f"{np.max(np.abs(check - target)) / scale:.3e} of rho0 c0 (1 m/s)")
    return 0


@wp.kernel
def misfit(p0: wp.array(dtype=float), p1: wp.array(dtype=float), target: wp.array(dtype=float), scale: float,
           loss: wp.array(dtype=float)):
    a = (p0[0] - target[0]) / scale
    b = (p1[0] - target[1]) / scale
    loss[0] = a * a + b * b


if __name__ == "__main__":
    raise SystemExit(main())
