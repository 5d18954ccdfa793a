"""Gradient descent through wsph: a piston's stroke and phase that make a wave gauge read target heights.

The still tank's right wall (:class:`wsph.scenes.hydrostatic.Hydrostatic`, Adami walls) is a piston moving along x
from rest at its place, ``X(t) = a (1 - cos(omega t)) + b sin(omega t)`` (half a period over the run: a stroke
``sqrt(a^2 + b^2)`` about ``a`` and a phase ``atan2(-a, b)``, as the motion's two quadrature amplitudes); a wave
gauge (:meth:`wsph.gradients.TapedRun.gauge_height`) 1.2 support radii from it reads the free surface's height
half-way through and at the end of ``--steps`` fixed steps. The run is taped with the walls' motion as its input
(``TapedRun(..., wall_motion=True)``): a kernel on the pipeline's tape writes the walls' rows from ``a`` and ``b``,
so the backward pass of the loss ``sum_k ((eta_k - eta_k*) / 1 mm)^2`` gives d loss / d a and d loss / d b, and
Adam (Kingma & Ba 2015, ICLR, Algorithm 1; beta1 = 0.5, its step decaying geometrically) finds them from rest for
the heights that ``--target`` gives. A plain :class:`~wsph.solver.Solver` run (half lists, re-sorts) whose walls
the host moves before each step by the found motion then reads the gauge again. The two heights fix the motion
only weakly (they are nearly one combination of ``a`` and ``b``): the search matches the heights long before it
finds the target's ``a`` and ``b``.

    python examples/inverse_piston.py --particles 200 --steps 50 --iterations 30
"""

import argparse
import dataclasses
import math

import numpy as np
import warp as wp

from wsph.gradients import TapedRun, gauge_height
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.solver import Solver

MM = 1e-3


@wp.kernel
def piston_rows(cosine: wp.array(dtype=float), sine: wp.array(dtype=float), omega: float, dt: float,
                start: wp.array(dtype=wp.vec3), moving: wp.array(dtype=float), wall_x: wp.array2d(dtype=wp.vec3),
                wall_v: wp.array2d(dtype=wp.vec3), wall_a: wp.array2d(dtype=wp.vec3)):
    """The walls' rows at t = (k + 1) dt: the piston's (``moving`` 1) at ``X(t)``, ``X'(t)``, ``X''(t)``, with
    ``a`` and ``b`` in mm."""
    k, j = wp.tid()
    t = float(k + 1) * dt
    a, b = moving[j] * cosine[0] * MM, moving[j] * sine[0] * MM
    c, s = wp.cos(omega * t), wp.sin(omega * t)
    wall_x[k, j] = start[j] + wp.vec3(a * (1.0 - c) + b * s, 0.0, 0.0)
    wall_v[k, j] = wp.vec3(omega * (a * s + b * c), 0.0, 0.0)
    wall_a[k, j] = wp.vec3(omega * omega * (a * c - b * s), 0.0, 0.0)


@wp.kernel
def add_misfit(eta: wp.array(dtype=float), target: wp.array(dtype=float), k: int, loss: wp.array(dtype=float)):
    """``loss += ((eta - target[k]) / 1 mm)^2``."""
    d = (eta[0] - target[k]) / MM
    wp.atomic_add(loss, 0, d * d)


def tank(particles: int, device: str):
    """The still tank without its settling phase, with the plain pressure gradient and no artificial viscosity,
    lists with a skin of 0.3."""
    scene = Hydrostatic(particles=particles, settle_time=0.0, pressure_normalised=False, alpha=0.0)
    cfg, state = scene.build(device=device)
    return scene, dataclasses.replace(cfg, neighbour_skin=0.3), state


def motion(a: float, b: float, omega: float, t: float) -> tuple[float, float, float]:
    """The piston's ``X``, ``X'``, ``X''`` [m, m/s, m/s^2] at ``t`` [s] (``a`` and ``b`` in mm)."""
    a, b, c, s = a * MM, b * MM, math.cos(omega * t), math.sin(omega * t)
    return a * (1.0 - c) + b * s, omega * (a * s + b * c), omega * omega * (a * c - b * s)


def plain_run(particles, cfg, a, b, omega, dt, steps, stages, gauge_x, device) -> list[float]:
    """The gauge's heights [m] after the steps ``stages`` of an ordinary solver whose walls the host
    moves before each step: their velocity the piston's mean over the step (so their positions are the motion's),
    their predicted velocity and acceleration at its end."""
    scene, _, state = tank(particles, device)
    n = state.n_active
    start = state.x.numpy()[n:].copy()  # the walls in id order (the solver re-sorts them among themselves)
    moving = start[:, 0] > 2.0 * scene.depth
    solver = Solver(cfg, state)
    heights = []
    for k in range(steps):
        x0, _, _ = motion(a, b, omega, k * dt)
        x1, v1, a1 = motion(a, b, omega, (k + 1) * dt)
        walls = state.ids.numpy()[n:] - n
        for name, value in (("v", (x1 - x0) / dt), ("v_pred", v1), ("a", a1)):
            host = getattr(state, name).numpy()
            host[n:, 0] = np.where(moving[walls], value, 0.0)
            getattr(state, name).assign(host)
        solver.step(dt)
        if k + 1 in stages:
            heights.append(float(gauge_height(solver.key, solver.params, state.arrays, n, (gauge_x,),
                                              device).numpy()[0]))
    return heights


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=200, help="fluid particles (about)")
    parser.add_argument("--steps", type=int, default=50, help="fixed time steps of the taped run")
    parser.add_argument("--iterations", type=int, default=30, help="Adam iterations")
    parser.add_argument("--readings", type=int, default=2, help="the gauge's readings, evenly over the run")
    parser.add_argument("--rate", type=float, default=0.5, help="Adam's first step [mm]")
    parser.add_argument("--decay", type=float, default=0.95, help="the step's factor per iteration")
    parser.add_argument("--target", type=float, nargs=2, default=(3.0, 2.0), help="the motion's a and b [mm] whose "
                        "gauge heights are the targets")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)

    scene, cfg, state = tank(args.particles, args.device)
    dt = 0.5 * Solver(cfg, tank(args.particles, args.device)[2]).stable_dt()
    run = TapedRun(cfg, state, dt, args.steps, wall_motion=True)
    n, n_all, dev = state.n_active, state.n, args.device
    omega = 2.0 * math.pi / (2.0 * args.steps * dt)  # half a period over the run
    start = wp.array(state.x.numpy()[n:], dtype=wp.vec3, device=dev)
    moving = wp.array((state.x.numpy()[n:, 0] > 2.0 * scene.depth).astype(np.float32), dtype=float, device=dev)
    gauge_x = 2.0 * scene.depth - 1.2 * cfg.support * cfg.h_factor * scene.spacing  # a support from the piston
    stages = [round(args.steps * (k + 1) / args.readings) for k in range(args.readings)]
    cosine = wp.zeros(1, dtype=float, device=dev, requires_grad=True)
    sine = wp.zeros(1, dtype=float, device=dev, requires_grad=True)

    tape = wp.Tape()

    def heights(params, target=None):
        tape.zero()  # the pipeline's tape: its gradients (the run's among them) are the pipeline's to clear
        tape.reset()
        cosine.assign([params[0]])
        sine.assign([params[1]])
        with tape:
            wp.launch(piston_rows, (args.steps, n_all - n), inputs=[cosine, sine, omega, dt, start, moving,
                                                                     run.wall_x, run.wall_v, run.wall_a], device=dev)
        run.forward(tape=tape)
        with tape:
            etas = [run.gauge_height((gauge_x,), stage=k) for k in stages]
            loss = None
            if target is not None:
                loss = wp.zeros(1, dtype=float, device=dev, requires_grad=True)
                for k, eta in enumerate(etas):
                    wp.launch(add_misfit, 1, inputs=[eta, target, k, loss], device=dev)
        return tape, [float(e.numpy()[0]) for e in etas], loss

    targets = wp.array(heights(args.target)[1], dtype=float, device=dev)
    p, m, s = np.zeros(2), np.zeros(2), np.zeros(2)
    beta1, beta2 = 0.5, 0.999
    history = []
    for it in range(1, args.iterations + 1):
        tape, _, loss = heights(p, targets)
        tape.backward(loss)
        grad = np.array([cosine.grad.numpy()[0], sine.grad.numpy()[0]], dtype=np.float64)
        history.append(float(loss.numpy()[0]))
        m = beta1 * m + (1.0 - beta1) * grad
        s = beta2 * s + (1.0 - beta2) * grad * grad
        p = p - args.rate * args.decay ** (it - 1) * (m / (1.0 - beta1**it)) / (np.sqrt(s / (1.0 - beta2**it)) + 1e-12)
        print(f"iteration {it:3d}: loss {history[-1]:.4e}, a = {p[0]:+.4f} mm, b = {p[1]:+.4f} mm")
    _, taped, loss = heights(p, targets)
    history.append(float(loss.numpy()[0]))
    check = plain_run(args.particles, cfg, p[0], p[1], omega, dt, args.steps, stages, gauge_x, dev)
    target = targets.numpy()
    print(f"loss fell {history[0] / history[-1]:.3g}x in {args.iterations} iterations "
          f"({history[0]:.4e} -> {history[-1]:.4e}); found a = {p[0]:+.4f} mm, b = {p[1]:+.4f} mm (stroke "
          f"{math.hypot(*p):.4f} mm, phase {math.atan2(-p[0], p[1]):+.4f} rad); target a = {args.target[0]:+.4f} mm, "
          f"b = {args.target[1]:+.4f} mm")
    print("taped run at the found motion: gauge " + ", ".join(f"{c:.6f}" for c in taped) + " m; plain run: gauge "
          + ", ".join(f"{c:.6f}" for c in check) + " m; targets " + ", ".join(f"{t:.6f}" for t in target)
          + f" m; largest misfit {np.max(np.abs(np.array(check) - target)) / MM:.4f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
