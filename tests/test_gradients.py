"""Gradients through the liquid solver (wsph.gradients): the tape against central finite differences.

Each check takes directional derivatives of a scalar loss along random unit directions of the initial positions
and velocities (together), the tape's ``<grad, d>`` against ``(L(x + eps d) - L(x - eps d)) / (2 eps)`` over a sweep
of eps, and against its Richardson extrapolation ``(4 D(eps/2) - D(eps)) / 3`` (the eps^2 term removed). The runs
are float32 (the solver's precision): the finite differences' error falls as eps^2 down to a floor where the
forward run's round-off, divided by eps, takes over; that floor bounds what the check resolves.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from wsph import eos, precision
from wsph.gradients import KinematicBody, TapedRun, checkpointed_backward
from wsph.probes import Probes
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.scenes.tank import lattice, pad3
from wsph.solver import Solver, SolverConfig
from wsph.state import ParticleState

TWO_PI = 2.0 * math.pi


@pytest.fixture(autouse=True)
def verify_array_access():
    """Warp's check that no array a tape recorded is overwritten before backward, on for every test here."""
    before = wp.config.verify_autograd_array_access
    wp.config.verify_autograd_array_access = True
    yield
    wp.config.verify_autograd_array_access = before


def taylor_green(n: int = 16, steps: int = 100, dt: float = 2e-4, gravity=None, skin: float = 0.6,
                 delta: float = 0.1, precision: str = "float32") -> TapedRun:
    """The Taylor-Green vortex (U = 1, c0 = 10, nu = 0.01, delta-SPH) on an n x n lattice at h = 2 dx, taped over
    ``steps`` steps of ``dt`` (100 x 2e-4 s: 0.02 s, about a third of the lists' half skin at the largest speed) in
    ``precision``."""
    cfg = SolverConfig(dim=2, eos=eos.linear(1.0, 10.0), kernel="wendland_c4", h_factor=2.0, adaptive_h=False,
                       density="continuity", delta=delta, viscosity="none", nu=0.01, box_lo=(0.0, 0.0),
                       box_hi=(1.0, 1.0), periodic=(True, True), pressure_gradient="difference", neighbour_skin=skin,
                       gravity=gravity)
    pts = lattice([0.0, 0.0], [1.0, 1.0], 1.0 / n)
    x, y = TWO_PI * pts[:, 0], TWO_PI * pts[:, 1]
    v = np.stack([-np.cos(x) * np.sin(y), np.sin(x) * np.cos(y)], axis=1)
    rho = 1.0 - 0.25 * (np.cos(2 * x) + np.cos(2 * y)) / 100.0
    state = ParticleState.for_config(cfg, pad3(pts), pad3(v), np.full(len(pts), 1.0 / len(pts)), rho,
                                     smoothing_lengths=np.full(len(pts), 2.0 / n), device="cpu")
    return TapedRun(cfg, state, dt, steps, precision=precision)


def _field_loss(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), wx: wp.array(dtype=wp.vec3),
                wv: wp.array(dtype=wp.vec3), loss: wp.array(dtype=float)):
    """``sum_i wx_i . sin(2 pi x_i) + wv_i . v_i`` (periodic in x, so a wrap does not jump it)."""
    i = wp.tid()
    s = wp.vec3(wp.sin(6.283185307179586 * x[i][0]), wp.sin(6.283185307179586 * x[i][1]), 0.0)
    wp.atomic_add(loss, 0, wp.dot(wx[i], s) + wp.dot(wv[i], v[i]))


FIELD_LOSS = {p: precision.kernel(_field_loss, p) for p in precision.PRECISIONS}
field_loss = FIELD_LOSS["float32"]


def field_weights(n: int, seed: int):
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((2, n, 3)).astype(np.float32)
    w[:, :, 2] = 0.0
    return w[0], w[1]


def field_value(run: TapedRun, wx: np.ndarray, wv: np.ndarray) -> float:
    """The loss of :func:`field_loss` at the run's last stage, in float64 on the host."""
    x = run.stages[-1].x.numpy().astype(np.float64)
    v = run.stages[-1].v.numpy().astype(np.float64)
    s = np.sin(TWO_PI * x)
    s[:, 2] = 0.0
    return float(np.sum(wx * s) + np.sum(wv * v))


def field_tape_loss(run, wx, wv):
    """A function that launches :func:`field_loss` of the run's last stage with weights ``wx``, ``wv`` (recorded on
    the tape where called inside it) and returns the loss array."""
    arrays = [wp.array(w, dtype=precision.typed(wp.vec3, run.precision), device="cpu") for w in (wx, wv)]

    def tape_loss():
        loss = wp.zeros(1, dtype=precision.scalar(run.precision), device="cpu", requires_grad=True)
        wp.launch(FIELD_LOSS[run.precision], run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss],
                  device="cpu")
        return loss

    return tape_loss


def directional_errors(run: TapedRun, tape_loss, host_loss, count: int, eps: tuple, seed: int, moving: int):
    """Relative errors ``|fd - tape| / |tape|``, shape (count, len(eps)), of the central differences, and of their
    Richardson extrapolations from each eps and the next (half) one, shape (count, len(eps) - 1), along ``count``
    random unit directions of the first ``moving`` particles' initial positions and velocities (2D)."""
    run.forward()
    with run.tape:
        loss = tape_loss()
    run.tape.backward(loss)
    gx, gv = run.x0.grad.numpy().astype(np.float64), run.v0.grad.numpy().astype(np.float64)
    x0, v0 = run.x0.numpy().copy(), run.v0.numpy().copy()
    dtype = x0.dtype  # the run's precision
    rng = np.random.default_rng(seed)
    central = np.zeros((count, len(eps)))
    richardson = np.zeros((count, len(eps) - 1))
    for k in range(count):
        d = np.zeros((2, x0.shape[0], 3))
        d[:, :moving, :2] = rng.standard_normal((2, moving, 2))
        d /= np.linalg.norm(d)
        exact = float(np.sum(gx * d[0]) + np.sum(gv * d[1]))
        fd = []
        for e in eps:
            values = []
            for sign in (1.0, -1.0):
                run.x0.assign((x0 + sign * e * d[0]).astype(dtype))
                run.v0.assign((v0 + sign * e * d[1]).astype(dtype))
                run.forward(record=False)
                values.append(host_loss())
            fd.append((values[0] - values[1]) / (2.0 * e))
        fd = np.array(fd)
        central[k] = np.abs(fd - exact) / abs(exact)
        richardson[k] = np.abs((4.0 * fd[1:] - fd[:-1]) / 3.0 - exact) / abs(exact)
    run.x0.assign(x0)
    run.v0.assign(v0)
    return central, richardson


TG_EPS = (0.04, 0.02, 0.01, 0.005, 0.0025)


@pytest.mark.slow  # (float32's floor; the fast suite checks the tape in float64)
def test_taylor_green_gradient_in_float32():
    """100 steps of the periodic Taylor-Green vortex (256 particles): a field loss's directional derivatives along
    8 random directions. Measured: the central differences' median error falls as eps^2 (9.3e-3 at eps = 0.04,
    2.4e-3 at 0.02, 7.2e-4 at 0.01; largest 1.3e-3 there) to a float32 floor (1.0e-3 at 0.005, 1.3e-3 at 0.0025,
    where round-off over eps takes over); the Richardson extrapolation from eps = 0.02 and 0.01 is within 9.8e-4 of
    the tape in every direction (median 2.8e-4). float32 resolves no better: the loss's round-off over the run is
    ~1e-4 of 21 (the density near rho0 keeps about 4 significant digits of its departure, which is the pressure)."""
    run = taylor_green()
    wx, wv = field_weights(run.state.n, 1)
    tape_loss = field_tape_loss(run, wx, wv)

    central, richardson = directional_errors(run, tape_loss, lambda: field_value(run, wx, wv), 8, TG_EPS, 3,
                                             run.state.n_active)
    median = np.median(central, axis=0)
    assert median[0] > 8.0 * median[2]  # the truncation branch: eps^2 from 0.04 to 0.01 (16x)
    assert median[-1] > median[2]  # the round-off branch below
    assert richardson[:, 1].max() < 1.5e-3, richardson[:, 1]
    assert np.median(richardson[:, 1]) < 6e-4


# eps for the float64 checks: the truncation branch (eps^2) over the first three, the plateau, the round-off branch
F64_EPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


def assert_converges(central: np.ndarray, best: float):
    """The float64 checks' shape: the central differences' median error falls as eps^2 over F64_EPS's first three
    (100x per decade, within a factor 2), reaches its plateau, where the largest over the directions is below
    ``best``, and rises again below it (round-off over eps: at least 3x at the last eps)."""
    median = np.median(central, axis=0)
    for k in (0, 1):
        assert 50.0 < median[k] / median[k + 1] < 200.0, median
    plateau = int(np.argmin(median))
    assert plateau >= 3 and central[:, plateau].max() < best, central[:, plateau]
    assert median[-1] > 3.0 * median[plateau], median


def test_taylor_green_gradient_in_float64():
    """The issue's check: 100 steps of the periodic Taylor-Green vortex (256 particles), kernels in float64
    (``precision="float64"``, wsph.precision), a field loss's directional derivatives along 8 random directions.
    Measured: the central differences' median error 8.9e-4, 8.9e-6 and 8.9e-8 at eps = 1e-2, 1e-3 and 1e-4 (eps^2),
    the plateau at 1e-5 (largest 3.1e-9, median 1.1e-9), then 7.4e-9 at 1e-6 (round-off over eps; 1.6e-7 at 1e-7).
    Bound at the plateau 1e-6: the issue asks 1e-3."""
    run = taylor_green(precision="float64")
    wx, wv = field_weights(run.state.n, 1)
    central, _ = directional_errors(run, field_tape_loss(run, wx, wv), lambda: field_value(run, wx, wv), 8, F64_EPS,
                                    3, run.state.n_active)
    assert_converges(central, 1e-6)


def test_still_tank_probe_gradient_in_float64():
    """The issue's check with walls: 50 steps of the still tank (200 fluid particles, Adami walls), the probe's
    pressure 0.3 H above the bottom's centre, 8 random directions, kernels in float64, eps from 0.1 dx to 1e-5 dx
    (10 F64_EPS in units of the spacing). Measured: median error 9.3e-4, 9.3e-6, 9.3e-8 at 0.1, 0.01 and
    1e-3 dx, the plateau at 1e-4 dx (largest 9.8e-9, median 2.4e-9), then 1.3e-8 at 1e-5 dx (1.5e-7 at 1e-6 dx).
    Bound at the plateau 1e-6."""
    scene, run = still_tank(precision="float64")
    point = (scene.depth, 0.3 * scene.depth)
    eps = tuple(10.0 * e * scene.spacing for e in F64_EPS)
    central, _ = directional_errors(run, lambda: run.probe_pressure(point),
                                    lambda: float(run.probe_pressure(point).numpy()[0]), 8, eps, 5,
                                    run.state.n_active)
    assert_converges(central, 1e-6)


@pytest.mark.slow
def test_larger_taylor_green_gradient_in_float64():
    """The larger case, float64: 1024 particles (32 x 32), 150 steps of 1e-4 s, 8 directions. Measured: median
    error 1.7e-3, 1.7e-5 and 1.7e-7 at eps = 1e-2, 1e-3 and 1e-4, the plateau at 1e-5 (largest 2.9e-8, median
    3.8e-9), then 3.0e-8 at 1e-6 (2.4e-7 at 1e-7)."""
    run = taylor_green(n=32, dt=1e-4, steps=150, precision="float64")
    wx, wv = field_weights(run.state.n, 7)
    central, _ = directional_errors(run, field_tape_loss(run, wx, wv), lambda: field_value(run, wx, wv), 8, F64_EPS,
                                    8, run.state.n_active)
    assert_converges(central, 1e-6)


@pytest.mark.slow  # (the fast suite keeps the vortex's, the tank's, nu's and the gauge's checks)
def test_gravity_gradient_matches_finite_differences():
    """d loss / d g (the uniform body force: the sum of every stage's acceleration adjoints) over 50 steps of the
    vortex without delta-SPH. The pair forces see relative positions and velocities only, so g shifts every
    particle by g t^2 / 2 and g t exactly and the loss's derivative is known in closed form,
    ``T sum wv + pi T^2 sum wx cos(2 pi x(T))``: measured agreement 1e-6 (relative); the central difference at
    eps = 0.5 m/s^2 agrees to 1e-4."""
    run = taylor_green(steps=50, gravity=(0.5, -0.3), delta=0.0)
    wx, wv = field_weights(run.state.n, 2)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]
    run.forward()
    with run.tape:
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss], device="cpu")
    run.tape.backward(loss)
    tape = run.gravity_gradient()
    t = run.steps * run.dt
    x = run.stages[-1].x.numpy().astype(np.float64)
    exact = t * wv.sum(axis=0)[:2] + math.pi * t * t * np.sum(wx * np.cos(TWO_PI * x), axis=0)[:2]
    np.testing.assert_allclose(tape, exact, rtol=1e-5)
    params, g0, eps = run.solver.params, (0.5, -0.3), 0.5
    for axis in range(2):
        values = []
        for sign in (1.0, -1.0):
            g = list(g0) + [0.0]
            g[axis] += sign * eps
            params.gravity = wp.vec3(*g)
            run.forward(record=False)
            values.append(field_value(run, wx, wv))
        params.gravity = wp.vec3(g0[0], g0[1], 0.0)
        fd = (values[0] - values[1]) / (2.0 * eps)
        assert abs(fd - tape[axis]) < 1e-3 * abs(tape[axis]), (axis, fd, tape[axis])
    with pytest.raises(ValueError, match="delta-SPH"):
        taylor_green(steps=1, gravity=(0.5, -0.3)).gravity_gradient()


def still_tank(steps: int = 50, alpha: float = 0.0, c0_factor: float = 10.0, precision: str = "float32"):
    """The still tank (Hydrostatic, 200 fluid particles, Adami walls, Tait EOS with c0 = c0_factor sqrt(g H), delta-SPH
    0.1, artificial viscosity ``alpha`` (none by default), the plain pressure gradient) taped over ``steps`` steps of
    half the stable step in ``precision``."""
    scene = Hydrostatic(particles=200, settle_time=0.0, pressure_normalised=False, alpha=alpha, c0_factor=c0_factor)
    cfg, state = scene.build(device="cpu")
    cfg = dataclasses.replace(cfg, neighbour_skin=0.3)
    probe = TapedRun(cfg, state, 1e-4, 1)
    dt = 0.5 * probe.solver.stable_dt()
    return scene, TapedRun(cfg, state, dt, steps, precision=precision)


@pytest.mark.slow  # (float32's floor; the fast suite checks the tape in float64)
def test_still_tank_probe_gradient_in_float32():
    """50 steps of the still tank with walls: the pressure at a probe 0.3 H above the bottom's centre, directional
    derivatives along 8 random directions of the fluid's positions and velocities, eps in units of the spacing.
    Measured: the central differences' median error falls as eps^2 from 1.5e-2 at eps = 0.4 dx to 4.7e-3 at 0.2 dx
    and 1.5e-3 at 0.1 dx (largest 2.3e-2), then grows (7.4e-3 at 0.025 dx): round-off, the Tait pressure of
    rho/rho0 - 1 ~ 1e-3 keeping ~4 digits in float32. The Richardson extrapolation from 0.4 dx and 0.2 dx: median
    7.3e-4, largest 5.8e-3. float32 resolves no better here; the 1e-3 bound needs float64 kernels."""
    scene, run = still_tank()
    point = (scene.depth, 0.3 * scene.depth)
    dx = scene.spacing
    eps = tuple(f * dx for f in (0.4, 0.2, 0.1, 0.05, 0.025))

    def host_loss():
        return float(run.probe_pressure(point).numpy()[0])

    central, richardson = directional_errors(run, lambda: run.probe_pressure(point), host_loss, 8, eps, 5,
                                             run.state.n_active)
    median = np.median(central, axis=0)
    assert median[0] > 5.0 * median[2]  # eps^2 from 0.4 dx to 0.1 dx
    assert median[-1] > median[2]
    assert median[2] < 3e-3
    assert central[:, 2].max() < 3e-2, central[:, 2]
    assert np.median(richardson[:, 0]) < 1.5e-3
    assert richardson[:, 0].max() < 1e-2, richardson[:, 0]


@pytest.mark.slow  # (a documented failing case; the fast suite keeps the checks that converge)
def test_artificial_viscosity_at_rest_has_no_derivative():
    """A documented failing case: the artificial viscosity acts on approaching pairs only (v_ab . r_ab < 0), a kink
    that a still tank's pairs sit on. With alpha = 0.1 the finite differences do not converge to the tape as eps
    falls (measured, 4 directions: median error 0.11 at eps = 0.4 dx, 0.098 at 0.1 dx, where alpha = 0 gives 1.5e-2
    and 1.5e-3): the tape is the derivative of one side of the kink, the differences straddle it."""
    scene, run = still_tank(alpha=0.1)
    point = (scene.depth, 0.3 * scene.depth)
    eps = tuple(f * scene.spacing for f in (0.4, 0.2, 0.1))
    central, _ = directional_errors(run, lambda: run.probe_pressure(point),
                                    lambda: float(run.probe_pressure(point).numpy()[0]), 4, eps, 5,
                                    run.state.n_active)
    median = np.median(central, axis=0)
    assert median[2] > 2e-2 and median[0] < 3.0 * median[2], central


def test_refuses_what_it_does_not_differentiate():
    """Adaptive h, density summation, shifting and the moment normalisations are refused, each by name."""
    base = dict(dim=2, eos=eos.linear(1.0, 10.0), kernel="wendland_c4", h_factor=2.0, box_lo=(0.0, 0.0),
                box_hi=(1.0, 1.0), periodic=(True, True))
    pts = lattice([0.0, 0.0], [1.0, 1.0], 1.0 / 12)
    for extra, words in ((dict(adaptive_h=True), "adaptive h"), (dict(adaptive_h=False), "density summation"),
                         (dict(adaptive_h=False, density="continuity", shift_coefficient=1.0, shift_speed=1.0),
                          "shifting"),
                         (dict(adaptive_h=False, density="continuity", nu=0.01, laminar_normalised=True),
                          "moment-normalised")):
        cfg = SolverConfig(**base, **extra)
        state = ParticleState.for_config(cfg, pad3(pts), np.zeros((len(pts), 3)), np.full(len(pts), 1.0 / 144),
                                         np.ones(len(pts)), smoothing_lengths=np.full(len(pts), 2.0 / 12),
                                         device="cpu")
        with pytest.raises(ValueError, match=words):
            TapedRun(cfg, state, 1e-4, 10)
    run = taylor_green(steps=1)
    for bad, name in ((0.0, "dt"), (-1.0, "dt")):
        with pytest.raises(ValueError, match=name):
            TapedRun(run.solver.config, run.state, bad, 1)
    with pytest.raises(ValueError, match="steps"):
        TapedRun(run.solver.config, run.state, 1e-4, 0)
    with pytest.raises(ValueError, match="precision must be one of float32, float64, got 'double'"):
        TapedRun(run.solver.config, run.state, 1e-4, 1, precision="double")


def test_a_particle_past_the_lists_skin_is_refused():
    """The documented limit: the tape's neighbour lists are fixed. With a skin of 0.02 H the vortex's fastest
    particles move past half the skin (0.0013 m) in 40 steps of 2e-4 s (0.008 m): the run raises rather than
    return the gradient of a neighbour set that no longer holds, and names the remedies; eight segments of 5 steps
    go the 40 steps."""
    run = taylor_green(steps=40, skin=0.02)
    with pytest.raises(RuntimeError, match="shorter segments"):
        run.forward()
    segment = taylor_green(steps=5, skin=0.02)  # the remedy: segments of 5 steps (0.001 m), lists re-recorded
    segment.forward()
    for _ in range(7):
        segment = TapedRun(segment.solver.config, segment.state, segment.dt, 5, previous=segment)
        segment.forward()


def test_inverse_tank_example_finds_the_velocity(tmp_path):
    """examples/inverse_tank.py at 200 particles, 50 steps, 30 Adam iterations: measured, the loss falls 3.9e3x
    (0.38 to 9.8e-5), u = (0.388, -0.208) m/s for a target of (0.4, -0.2), and the plain solver's run at the found
    u reads the taped run's probe pressures to 0.1 Pa (24789.5 and 15454.1 Pa; targets 24942.8 and 15185.2)."""
    script = Path(__file__).resolve().parent.parent / "examples" / "inverse_tank.py"
    proc = subprocess.run([sys.executable, str(script), "--particles", "200", "--steps", "50", "--iterations", "30"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    fell = float(re.search(r"loss fell ([0-9.e+]+)x in 30 iterations", proc.stdout).group(1))
    assert fell > 100.0, proc.stdout[-1500:]
    taped, plain = re.search(r"taped run at the found u: (.*) Pa; plain run: probe pressures (.*) Pa; targets",
                             proc.stdout).groups()
    np.testing.assert_allclose([float(v) for v in plain.split(",")], [float(v) for v in taped.split(",")], rtol=1e-4)
    misfit = float(re.search(r"largest misfit ([0-9.e+-]+) of rho0 c0", proc.stdout).group(1))
    assert misfit < 0.02


def test_segments_continue_one_run_and_its_gradient():
    """Two taped segments of 50 steps (the lists re-recorded between them, the second started from the first's end
    and last rates) against one segment of 100: the final velocities agree to round-off (the sums' order may change
    with the lists'; measured: bit-identical here), and the loss's gradients by x0 and v0, carried back through
    ``backward_from``, to 1e-5 of their largest component (measured: bit-identical)."""
    whole = taylor_green(steps=100)
    wx, wv = field_weights(whole.state.n, 4)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]

    def loss_of(run):
        with run.tape:
            loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
            wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss],
                      device="cpu")
        return loss

    whole.forward()
    whole.tape.backward(loss_of(whole))
    first = taylor_green(steps=50)
    first.forward()
    second = TapedRun(first.solver.config, first.state, first.dt, 50, previous=first)
    second.forward()
    second.tape.backward(loss_of(second))
    first.backward_from(second)
    v_whole, v_split = whole.stages[-1].v.numpy(), second.stages[-1].v.numpy()
    assert np.abs(v_split - v_whole).max() < 2e-6
    for a, b in ((whole.x0.grad.numpy(), first.x0.grad.numpy()), (whole.v0.grad.numpy(), first.v0.grad.numpy())):
        assert np.abs(a - b).max() < 1e-5 * np.abs(a).max(), np.abs(a - b).max() / np.abs(a).max()
    with pytest.raises(ValueError, match="previous=this one"):
        whole.backward_from(second)


@wp.kernel
def scaled_field(amplitude: wp.array(dtype=float), shape: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    v[i] = amplitude[0] * shape[i]


def test_a_pipeline_tape_reaches_its_own_inputs():
    """A pipeline's own kernel sets the vortex's initial velocity from an amplitude array on its own tape,
    ``forward(tape=...)`` records the run on it and a loss kernel after: ``tape.backward`` gives d loss /
    d amplitude, which a central difference in the amplitude (eps = 0.01) matches to 1e-3 (measured 6.3e-5)."""
    run = taylor_green(steps=30)
    wx, wv = field_weights(run.state.n, 6)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]
    shape = wp.clone(run.v0)
    amplitude = wp.array([1.0], dtype=float, device="cpu", requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(scaled_field, run.state.n, inputs=[amplitude, shape, run.v0], device="cpu")
    run.forward(tape=tape)
    with tape:
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss], device="cpu")
    tape.backward(loss)
    exact = float(amplitude.grad.numpy()[0])
    values = []
    for a in (1.01, 0.99):
        wp.launch(scaled_field, run.state.n, inputs=[wp.array([a], dtype=float, device="cpu"), shape, run.v0],
                  device="cpu")
        run.forward(record=False)
        values.append(field_value(run, wx, wv))
    fd = (values[0] - values[1]) / 0.02
    assert abs(fd - exact) < 1e-3 * abs(exact), (fd, exact)


def test_backward_benchmark_runs(tmp_path):
    """benchmarks/backward.py at a small size: its JSON holds the three timings and the memory per step and
    particle."""
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "backward.py"
    proc = subprocess.run([sys.executable, str(script), "--particles", "100", "--steps", "5", "--rounds", "1",
                           "--json"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["steps"] == 5 and out["backward_us_per_step_particle"] > 0.0
    assert 100.0 < out["bytes_per_step_particle"] < 1000.0


def test_checkpointed_backward_gives_the_whole_runs_gradient():
    """checkpointed_backward over 100 steps of the vortex in segments of 10 (the starts kept, each segment's forward
    run again on the backward pass) against one taped run of 100: the same loss and gradients by x0 and v0 (to 1e-5
    of their largest component; measured: bit-identical) and by nu (the segments' parts added; to 1e-5); one
    segment's taped arrays 10.6% of the whole run's (while one is run again, the next is still held: a peak of about
    twice that)."""
    whole = taylor_green(steps=100)
    wx, wv = field_weights(whole.state.n, 4)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]

    def loss_of(run):
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss], device="cpu")
        return loss

    whole.forward()
    with whole.tape:
        loss = loss_of(whole)
    whole.tape.backward(loss)
    fresh = taylor_green(steps=1)
    first, value = checkpointed_backward(fresh.solver.config, fresh.state, whole.dt, 100, loss_of, segment_steps=10)
    assert abs(value - float(loss.numpy()[0])) <= 1e-6 * abs(value)
    for a, b in ((whole.x0.grad.numpy(), first.x0.grad.numpy()), (whole.v0.grad.numpy(), first.v0.grad.numpy())):
        assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max(), np.abs(a - b).max() / np.abs(a).max()
    assert abs(first.viscosity_gradient() - whole.viscosity_gradient()) <= 1e-5 * abs(whole.viscosity_gradient())
    assert first.allocated_bytes < 0.11 * whole.allocated_bytes
    with pytest.raises(ValueError, match="segment_steps"):
        checkpointed_backward(fresh.solver.config, fresh.state, whole.dt, 100, loss_of, segment_steps=0)


def test_segments_and_checkpoints_in_float64():
    """Segments in float64: checkpointed_backward over 100 steps of the vortex in segments of 10 (each continued with
    ``previous=``, its start taken as float64) against one float64 taped run of 100: the same loss to 1e-12 and the
    gradients by x0 and v0 to 1e-10 of their largest component (measured: bit-identical); a float32 segment is not
    continued in float64."""
    whole = taylor_green(steps=100, precision="float64")
    wx, wv = field_weights(whole.state.n, 4)
    whole_loss = field_tape_loss(whole, wx, wv)
    whole.forward()
    with whole.tape:
        loss = whole_loss()
    whole.tape.backward(loss)
    fresh = taylor_green(steps=1)
    first, value = checkpointed_backward(fresh.solver.config, fresh.state, whole.dt, 100,
                                         lambda run: field_tape_loss(run, wx, wv)(), segment_steps=10,
                                         precision="float64")
    assert first.x0.dtype == wp.vec3d
    assert abs(value - float(loss.numpy()[0])) <= 1e-12 * abs(value)
    for a, b in ((whole.x0.grad.numpy(), first.x0.grad.numpy()), (whole.v0.grad.numpy(), first.v0.grad.numpy())):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max(), np.abs(a - b).max() / np.abs(a).max()
    single = taylor_green(steps=2)
    single.forward(record=False)
    with pytest.raises(ValueError, match="a float32 segment continued in float64"):
        TapedRun(single.solver.config, single.state, single.dt, 2, previous=single, precision="float64")


@pytest.mark.slow  # (the fast suite keeps the vortex's, the tank's, nu's and the gauge's checks)
def test_three_dimensional_periodic_flow_gradient():
    """3D: a periodic vortex on an 8^3 lattice (Tait EOS, delta-SPH, laminar viscosity), 30 steps, the pressure at a
    probe, 4 random directions of the positions' and velocities' x and y components. Measured: median central error
    5.9e-4 at eps = 0.04, 5.3e-4 at 0.02 (largest 1.6e-3), 6.9e-4 at 0.01, 3.2e-3 at 0.005 (the float32 floor)."""
    cfg = SolverConfig(dim=3, eos=eos.tait(1.0, 10.0), kernel="wendland_c4", h_factor=2.0, adaptive_h=False,
                       density="continuity", delta=0.1, viscosity="none", nu=0.01, box_lo=(0.0,) * 3,
                       box_hi=(1.0,) * 3, periodic=(True,) * 3, neighbour_skin=0.5)
    n = 8
    pts = lattice([0.0] * 3, [1.0] * 3, 1.0 / n)
    x, y, z = (TWO_PI * pts[:, k] for k in range(3))
    v = np.stack([np.sin(x) * np.cos(y) * np.cos(z), -np.cos(x) * np.sin(y) * np.cos(z), np.zeros_like(x)], axis=1)
    state = ParticleState.for_config(cfg, pts, v, np.full(len(pts), 1.0 / len(pts)), np.ones(len(pts)),
                                     smoothing_lengths=np.full(len(pts), 2.0 / n), device="cpu")
    run = TapedRun(cfg, state, 2e-4, 30)
    point = (0.3, 0.4, 0.5)
    central, _ = directional_errors(run, lambda: run.probe_pressure(point),
                                    lambda: float(run.probe_pressure(point).numpy()[0]), 4, (0.04, 0.02, 0.01, 0.005),
                                    3, run.state.n_active)
    assert np.median(central[:, 1]) < 1.5e-3
    assert central[:, 1].max() < 5e-3, central[:, 1]


@pytest.mark.slow  # (the fast suite keeps the vortex's, the tank's, nu's and the gauge's checks)
def test_body_force_field_gradient():
    """A body force field on the fluid (``body_force=True``), constant over 50 steps of the vortex without
    delta-SPH: the tape's d loss / d field along 4 random directions of the field against central differences, and
    its sum over the particles is the uniform force's gradient (``gravity_gradient``, the same adjoints summed per
    force pass), to 1e-5. The loss barely feels the field over 0.01 s (a directional derivative of ~1e-3 against a
    float32 round-off of ~1e-5 in the loss) and is linear in it to the differences' resolution, so eps is large,
    8 m/s^2 along a unit direction: measured within 2.4e-3, 1.1e-3, 3.8e-4 and 6.0e-4 of the tape."""
    run = taylor_green(steps=50, delta=0.0)
    run = TapedRun(run.solver.config, run.state, run.dt, 50, body_force=True)
    wx, wv = field_weights(run.state.n, 8)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]
    rng = np.random.default_rng(9)
    field = np.zeros((run.state.n, 3), dtype=np.float32)
    field[:, :2] = rng.standard_normal((run.state.n, 2))
    run.body_force.assign(field)
    run.forward()
    with run.tape:
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss], device="cpu")
    run.tape.backward(loss)
    grad = run.body_force.grad.numpy().astype(np.float64)
    np.testing.assert_allclose(grad[:, :2].sum(axis=0), run.gravity_gradient(), rtol=1e-5)
    errors = []
    for _ in range(4):
        d = np.zeros((run.state.n, 3))
        d[:, :2] = rng.standard_normal((run.state.n, 2))
        d /= np.linalg.norm(d)
        exact = float(np.sum(grad * d))
        values = []
        for sign in (1.0, -1.0):
            run.body_force.assign((field + sign * 8.0 * d).astype(np.float32))
            run.forward(record=False)
            values.append(field_value(run, wx, wv))
        errors.append(abs((values[0] - values[1]) / 16.0 - exact) / abs(exact))
    assert max(errors) < 5e-3, errors


@wp.kernel
def kinetic_energy(m: wp.array(dtype=float), v: wp.array(dtype=wp.vec3), loss: wp.array(dtype=float)):
    """``sum_i m_i |v_i|^2 / 2`` [J] (2D: per unit depth)."""
    i = wp.tid()
    wp.atomic_add(loss, 0, 0.5 * m[i] * wp.dot(v[i], v[i]))


def kinetic_value(run: TapedRun) -> float:
    """The kinetic energy at the run's last stage, in float64 on the host."""
    v = run.stages[-1].v.numpy().astype(np.float64)
    return float(0.5 * np.sum(run.state.m.numpy() * np.sum(v * v, axis=1)))


NU_EPS = (0.4, 0.2, 0.1, 0.025)  # in units of nu


def viscosity_errors(run: TapedRun, losses) -> list[tuple[float, np.ndarray, float]]:
    """For each ``(tape_loss, host_loss)`` of ``losses``: the tape's d loss / d nu (one taped run, a backward pass
    per loss), the relative errors of central differences in nu at each of :data:`NU_EPS` (the same runs), and the
    loss."""
    run.forward()
    exact, value = [], []
    for tape_loss, _ in losses:
        with run.tape:
            loss = tape_loss()
        run.tape.backward(loss)
        exact.append(run.viscosity_gradient())
        value.append(float(loss.numpy()[0]))
        run.tape.zero()
    nu = run.nu
    fd = np.zeros((len(losses), len(NU_EPS)))
    for k, f in enumerate(NU_EPS):
        for sign in (1.0, -1.0):
            run.nu = nu * (1.0 + sign * f)
            run.forward(record=False)
            fd[:, k] += sign * np.array([host() for _, host in losses]) / (2.0 * f * nu)
    run.nu = nu
    return [(e, np.abs(row - e) / abs(e), v) for e, row, v in zip(exact, fd, value, strict=True)]


def test_viscosity_gradient_matches_finite_differences():
    """d loss / d nu (the laminar viscosity, Morris et al. 1997) over 100 steps of the vortex (256 particles,
    nu = 0.01 m^2/s), for its kinetic energy and for a field loss, against central differences in nu (eps a
    fraction of nu). Measured: the kinetic energy's derivative, -0.6344 J s/m^2, within 2.1e-5, 6.3e-5, 1.1e-4
    and 1.1e-4 of the differences at eps = 0.4, 0.2, 0.1 and 0.025 nu (the energy is so nearly linear in nu that no
    eps^2 branch shows above float32's round-off over eps); the field loss's, 4.578, within 9.4e-4 and 1.9e-4 at
    0.4 and 0.2 nu (the eps^2 branch), then 3.9e-3 and 2.5e-2 (round-off: the loss, ~21,
    keeps ~1e-6 of itself in float32 against a change of ~5e-4 per 1e-4 m^2/s). Against the exact solution's
    ``dE/dnu = -16 pi^2 t E`` (the energy decays as ``exp(-16 pi^2 nu t)``): 0.834 of it (0.846 on 32^2 particles
    at the same h / dx = 2: an error of the SPH Laplacian at a fixed h / dx, not of the tape, since the finite
    differences share it)."""
    run = taylor_green()
    t = run.steps * run.dt
    wx, wv = field_weights(run.state.n, 10)
    arrays = [wp.array(w, dtype=wp.vec3, device="cpu") for w in (wx, wv)]

    def energy():
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(kinetic_energy, run.state.n, inputs=[run.state.m, run.stages[-1].v, loss], device="cpu")
        return loss

    def field():
        loss = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
        wp.launch(field_loss, run.state.n, inputs=[run.stages[-1].x, run.stages[-1].v, *arrays, loss], device="cpu")
        return loss

    (e_exact, e_errors, energy_value), (_, f_errors, _) = viscosity_errors(
        run, [(energy, lambda: kinetic_value(run)), (field, lambda: field_value(run, wx, wv))])
    assert e_errors.max() < 1e-3, e_errors
    closed = -16.0 * math.pi ** 2 * t * energy_value
    assert 0.78 < e_exact / closed < 0.9, e_exact / closed
    assert f_errors[:2].max() < 2e-3, f_errors  # the eps^2 branch, then the round-off branch below it
    assert f_errors[0] > 3.0 * f_errors[1] and f_errors[-1] > 10.0 * f_errors[1], f_errors
    with pytest.raises(ValueError, match="nu must be"):
        run.nu = 0.0
    inviscid = dataclasses.replace(run.solver.config, nu=0.0)
    with pytest.raises(ValueError, match="no laminar viscosity"):
        TapedRun(inviscid, run.state, run.dt, 1).viscosity_gradient()


def test_gauge_height_gradient_matches_finite_differences():
    """A differentiable wave gauge (``gauge_height``: where the colour function falls through 1/2, its derivative the
    implicit function's) at the still tank's centre: it reads the depth H at the start and after 50 steps, as
    wsph.probes' gauge does, and its directional derivatives along 8 random directions of the fluid's positions and
    velocities match central differences. Measured: 0.99980 H at the start (wsph.probes' gauge: 0.99974 H) and
    0.99976 H after 50 steps; the central differences' median error 3.2e-4 at eps = 0.4 dx, 2.4e-4 at 0.2 dx
    (largest 2.0e-3), 5.1e-4 at 0.1 dx, then 1.4e-3 and 5.1e-3 at 0.05 and 0.025 dx (float32's floor); the
    Richardson extrapolation from 0.4 dx and 0.2 dx: median 2.6e-4, largest 2.4e-3."""
    scene, run = still_tank()
    position, dx = (scene.depth,), scene.spacing
    run.forward(record=False)
    start = float(run.gauge_height(position, stage=0).numpy()[0])
    probes = Probes(run.state, run.solver.config.kernel, float(run.state.h.numpy()[0]), 2, [("gauge", "g", position)],
                    ([0.0, 0.0], [2.0 * scene.depth, 1.5 * scene.depth]))
    assert abs(probes.sample()[0] - start) < 1e-4 * scene.depth
    end = float(run.gauge_height(position).numpy()[0])
    assert abs(start / scene.depth - 1.0) < 1e-3 and abs(end / scene.depth - 1.0) < 1e-3, (start, end)
    eps = tuple(f * dx for f in (0.4, 0.2, 0.1, 0.05, 0.025))
    central, richardson = directional_errors(run, lambda: run.gauge_height(position),
                                             lambda: float(run.gauge_height(position).numpy()[0]), 8, eps, 11,
                                             run.state.n_active)
    median = np.median(central, axis=0)
    assert median[1] < 1e-3 and central[:, 1].max() < 5e-3, central[:, 1]
    assert median[-1] > median[2]  # the round-off branch
    assert np.median(richardson[:, 0]) < 5e-4 and richardson[:, 0].max() < 5e-3, richardson[:, 0]
    with pytest.raises(ValueError, match="horizontal coordinates"):
        run.gauge_height((1.0, 0.5))


def _piston_rows(amplitude: wp.array(dtype=float), omega: float, dt: float, start: wp.array(dtype=wp.vec3),
                 moving: wp.array(dtype=float), wall_x: wp.array2d(dtype=wp.vec3), wall_v: wp.array2d(dtype=wp.vec3),
                 wall_a: wp.array2d(dtype=wp.vec3)):
    """A piston's rows: ``X(t) = A sin(omega t)`` along x for the walls marked ``moving`` (1), at t = (k + 1) dt."""
    k, j = wp.tid()
    t = float(k + 1) * dt
    s = moving[j] * amplitude[0]
    wall_x[k, j] = start[j] + wp.vec3(s * wp.sin(omega * t), 0.0, 0.0)
    wall_v[k, j] = wp.vec3(s * omega * wp.cos(omega * t), 0.0, 0.0)
    wall_a[k, j] = wp.vec3(-s * omega * omega * wp.sin(omega * t), 0.0, 0.0)


PISTON_ROWS = {p: precision.kernel(_piston_rows, p) for p in precision.PRECISIONS}
piston_rows = PISTON_ROWS["float32"]


def test_wall_motion_gradient_matches_finite_differences():
    """A kinematic wall as an input: the still tank's right wall a piston, ``X(t) = A sin(omega t)``, whose rows
    (``wall_motion=True``) a pipeline kernel writes from an amplitude array on its own tape; the probe's pressure
    beside the piston after 50 steps (a quarter period: A = 5 mm, omega = 67.6 rad/s), d p / d A against central
    differences in A. Measured: d p / d A = -7.11e5 Pa/m (p = 2097 Pa, the piston drawn back by A), within 3.7e-2,
    6.9e-3, 1.2e-3, 1.3e-3 and 1.6e-5 of the differences at eps = 0.4, 0.2, 0.1, 0.05 and 0.025 A: eps^2 to a floor
    of ~1e-3, the float32 positions' resolution (4e-7 m at x = 2 m) over the perturbation (eps A ~ 2.5e-4 m). With
    A = 0 the moving run's velocities are the fixed walls' run's, bit for bit."""
    scene, run = still_tank()
    run = TapedRun(run.solver.config, run.state, run.dt, run.steps, wall_motion=True)
    n, n_all = run.state.n_active, run.state.n
    start = wp.array(run.state.x.numpy()[n:], dtype=wp.vec3, device="cpu")
    moving = wp.array((run.state.x.numpy()[n:, 0] > 2.0 * scene.depth).astype(np.float32), dtype=float,
                      device="cpu")
    omega, a0 = 2.0 * math.pi / (4.0 * run.steps * run.dt), 0.005
    amplitude = wp.array([a0], dtype=float, device="cpu", requires_grad=True)
    point = (2.0 * scene.depth - 2.0 * scene.spacing, 0.3 * scene.depth)
    tape = wp.Tape()
    with tape:
        wp.launch(piston_rows, (run.steps, n_all - n), inputs=[amplitude, omega, run.dt, start, moving, run.wall_x,
                                                                run.wall_v, run.wall_a], device="cpu")
    run.forward(tape=tape)
    with tape:
        loss = run.probe_pressure(point)
    tape.backward(loss)
    exact = float(amplitude.grad.numpy()[0])
    still = float(loss.numpy()[0])
    errors = []
    for f in (0.4, 0.2, 0.1, 0.05, 0.025):
        values = []
        for sign in (1.0, -1.0):
            wp.launch(piston_rows, (run.steps, n_all - n), inputs=[wp.array([a0 * (1 + sign * f)], dtype=float,
                                                                            device="cpu"), omega, run.dt, start,
                                                                   moving, run.wall_x, run.wall_v, run.wall_a],
                      device="cpu")
            run.forward(record=False)
            values.append(float(run.probe_pressure(point).numpy()[0]))
        errors.append(abs((values[0] - values[1]) / (2.0 * f * a0) - exact) / abs(exact))
    assert still < 0.5 * float(scene.rho0 * scene.g * 0.7 * scene.depth)  # drawn back: below the hydrostatic
    assert errors[0] > 3.0 * errors[1] > 9.0 * errors[2], errors  # the eps^2 branch
    assert max(errors[2:]) < 3e-3, errors
    wp.launch(piston_rows, (run.steps, n_all - n), inputs=[wp.zeros(1, dtype=float, device="cpu"), omega, run.dt,
                                                            start, moving, run.wall_x, run.wall_v, run.wall_a],
              device="cpu")
    run.forward(record=False)
    fixed = TapedRun(run.solver.config, run.state, run.dt, run.steps)
    fixed.forward(record=False)
    np.testing.assert_array_equal(run.stages[-1].v.numpy(), fixed.stages[-1].v.numpy())
    periodic = taylor_green(steps=1)
    with pytest.raises(ValueError, match="no fixed particles"):
        TapedRun(periodic.solver.config, periodic.state, 1e-4, 1, wall_motion=True)


def test_wall_force_and_its_gradient_in_float64():
    """A body force as an output: the fluid's force on the still tank's right wall (``wall_force``), a piston
    ``X(t) = A sin(omega t)`` as in the wall-motion check, kernels in float64. At rest its x component is the
    hydrostatic thrust rho g H^2 / 2 (measured 0.979 of it: the walls' SPH pressure at 200 particles) and the
    bottom's vertical force the fluid's weight (0.978); d F_x / d A after 50 steps against central differences in
    A: measured error 1.8e-3 and 3.1e-4 at eps = 0.1 and 0.01 A, then 6.9e-9 and 5.5e-10 at 1e-3 and 1e-4 A (no
    eps^2 branch above 1e-3 A: the larger strokes cross the kink of the walls' pressure clamped at 0; with the
    clamp taken out, 1.2e-4, 1.2e-6, 1.2e-8 and 3.5e-11). The float32 run's force at rest is float64's to 1e-5."""
    scene, run = still_tank(precision="float64")
    run = TapedRun(run.solver.config, run.state, run.dt, run.steps, wall_motion=True, precision="float64")
    n, n_all = run.state.n_active, run.state.n
    walls = run.state.x.numpy()[n:]
    right, bottom = walls[:, 0] > 2.0 * scene.depth, walls[:, 1] < 0.0
    vec3, scalar, rows = wp.vec3d, wp.float64, PISTON_ROWS["float64"]
    start = wp.array(walls, dtype=vec3, device="cpu")
    moving = wp.array(right.astype(np.float64), dtype=scalar, device="cpu")
    omega, a0 = 2.0 * math.pi / (4.0 * run.steps * run.dt), 0.005

    def launch_rows(a):
        wp.launch(rows, (run.steps, n_all - n), inputs=[a, omega, run.dt, start, moving, run.wall_x, run.wall_v,
                                                         run.wall_a], device="cpu")

    launch_rows(wp.zeros(1, dtype=scalar, device="cpu"))
    run.forward(record=False)
    thrust = 0.5 * scene.rho0 * scene.g * scene.depth ** 2
    weight = float(run.state.m.numpy()[:n].sum()) * scene.g
    assert abs(run.wall_force(right).numpy()[0, 0] / thrust - 1.0) < 0.05
    assert abs(-run.wall_force(bottom).numpy()[0, 1] / weight - 1.0) < 0.05
    amplitude = wp.array([a0], dtype=scalar, device="cpu", requires_grad=True)
    tape = wp.Tape()
    with tape:
        launch_rows(amplitude)
    run.forward(tape=tape)
    with tape:
        force = run.wall_force(right)
    tape.backward(grads={force: wp.array([vec3(1.0, 0.0, 0.0)], dtype=vec3, device="cpu")})
    exact = float(amplitude.grad.numpy()[0])
    errors = []
    for f in (0.1, 0.01, 1e-3, 1e-4):
        values = []
        for sign in (1.0, -1.0):
            launch_rows(wp.array([a0 * (1 + sign * f)], dtype=scalar, device="cpu"))
            run.forward(record=False)
            values.append(float(run.wall_force(right).numpy()[0, 0]))
        errors.append(abs((values[0] - values[1]) / (2.0 * f * a0) - exact) / abs(exact))
    assert max(errors[2:]) < 1e-6, errors
    single = TapedRun(run.solver.config, run.state, run.dt, run.steps, wall_motion=True)  # float32, at rest
    single.forward(record=False)
    launch_rows(wp.zeros(1, dtype=scalar, device="cpu"))
    run.forward(record=False)
    np.testing.assert_allclose(single.wall_force(right).numpy(), run.wall_force(right).numpy(), rtol=1e-5,
                               atol=1e-5 * thrust)
    with pytest.raises(ValueError, match="walls must be a boolean per fixed particle"):
        run.wall_force(right[:-1])


def _flap_pose(amplitude: wp.array(dtype=float), omega: float, dt: float, rotation: wp.array(dtype=wp.quat),
               angular_velocity: wp.array(dtype=wp.vec3), angular_acceleration: wp.array(dtype=wp.vec3)):
    """A flap's pose at t = (k + 1) dt: turned about z by ``theta = A sin(omega t)``, its rates theta' and theta''."""
    k = wp.tid()
    t = float(k + 1) * dt
    a = amplitude[0]
    rotation[k] = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), a * wp.sin(omega * t))
    angular_velocity[k] = wp.vec3(0.0, 0.0, a * omega * wp.cos(omega * t))
    angular_acceleration[k] = wp.vec3(0.0, 0.0, -a * omega * omega * wp.sin(omega * t))


FLAP_POSE = {p: precision.kernel(_flap_pose, p) for p in precision.PRECISIONS}


def flap_gradient(scene, run: TapedRun, amplitude: wp.array, omega: float, point) -> tuple[KinematicBody, float]:
    """The flap's d p / d A at ``point`` (``run`` built with ``wall_motion=True``), the pose from ``amplitude`` and
    the rows written on one tape; returns the body and the derivative."""
    right = run.state.x.numpy()[run.state.n_active:, 0] > 2.0 * scene.depth
    flap = KinematicBody(run, right, origin=(2.0 * scene.depth, 0.0))
    tape = wp.Tape()
    with tape:
        wp.launch(FLAP_POSE[run.precision], run.steps, inputs=[amplitude, omega, run.dt, flap.rotation,
                                                              flap.angular_velocity, flap.angular_acceleration],
                  device="cpu")
        flap.write()
    run.forward(tape=tape)
    with tape:
        loss = run.probe_pressure(point)
    tape.backward(loss)
    return flap, float(amplitude.grad.numpy()[0])


def test_kinematic_body_pose_gradient_in_float64():
    """A kinematic body's pose as an input: the still tank's right wall a flap hinged at its foot,
    ``theta(t) = A sin(omega t)`` (A = 5 mrad, a quarter period over 50 steps), the pose written by a pipeline kernel
    from A and the rows by ``KinematicBody.write``, both on the pipeline's tape; the probe's pressure beside the
    flap (0.3 H up), d p / d A against central differences in A, float64. Measured: d p / d A = 4.30e5 Pa/rad (the
    flap turned towards the water raises it), error 1.8e-5, 1.7e-5, 3.6e-6 and 6.2e-10 at eps = 0.1, 0.01, 1e-3 and
    1e-4 A. No eps^2 branch above 1e-4 A: the walls' pressure is clamped at 0 (wsph.terms' Adami wall pressure), a
    kink that wall particles near the free surface cross at the larger strokes; with the clamp taken out the same
    run's errors are 9.6e-6, 9.6e-8, 9.6e-10 and 1.2e-10 (eps^2). At A = 0 the rows are the start's and the run the
    fixed walls' bit for bit. The same flap taped in float32 gives d p / d A within 1.9e-6 of float64's."""
    scene, run = still_tank(precision="float64")
    run = TapedRun(run.solver.config, run.state, run.dt, run.steps, wall_motion=True, precision="float64")
    omega, a0 = 2.0 * math.pi / (4.0 * run.steps * run.dt), 0.005
    point = (2.0 * scene.depth - 2.0 * scene.spacing, 0.3 * scene.depth)
    amplitude = wp.array([a0], dtype=wp.float64, device="cpu", requires_grad=True)
    flap, exact = flap_gradient(scene, run, amplitude, omega, point)
    right = flap._marked.numpy()

    def pressure_at(a):
        wp.launch(FLAP_POSE["float64"], run.steps, inputs=[wp.array([a], dtype=wp.float64, device="cpu"), omega,
                                                          run.dt, flap.rotation, flap.angular_velocity,
                                                          flap.angular_acceleration], device="cpu")
        flap.write()
        run.forward(record=False)
        return float(run.probe_pressure(point).numpy()[0])

    errors = [abs((pressure_at(a0 * (1 + f)) - pressure_at(a0 * (1 - f))) / (2.0 * f * a0) - exact) / abs(exact)
              for f in (0.1, 0.01, 1e-3, 1e-4)]
    assert exact > 0.0
    assert errors[3] < 1e-6 and errors[3] < 1e-3 * errors[0], errors
    pressure_at(0.0)
    fixed = TapedRun(run.solver.config, run.state, run.dt, run.steps, precision="float64")
    fixed.forward(record=False)
    for name in ("x", "v", "rho"):
        np.testing.assert_array_equal(getattr(run.stages[-1], name).numpy(), getattr(fixed.stages[-1], name).numpy())
    single = TapedRun(run.solver.config, run.state, run.dt, run.steps, wall_motion=True)
    _, approximate = flap_gradient(scene, single, wp.array([a0], dtype=float, device="cpu", requires_grad=True),
                                   omega, point)
    assert abs(approximate / exact - 1.0) < 1e-4  # the float32 tape's (measured: 1.9e-6 from float64's)
    mask = np.zeros(run.state.n - run.state.n_active, dtype=bool)
    mask[right] = True
    with pytest.raises(ValueError, match="wall_motion=True"):
        KinematicBody(fixed, mask)
    with pytest.raises(ValueError, match="origin must be 2 finite coordinates"):
        KinematicBody(run, mask, origin=(1.0, 2.0, 3.0))


def test_inverse_piston_example_matches_the_gauge(tmp_path):
    """examples/inverse_piston.py at 200 particles, 50 steps, 30 Adam iterations: a piston's motion found through
    the taped run (the walls' rows its input) so that a gauge beside it reads two target heights. Measured: the loss
    falls 1.8e4x (2.43 to 1.3e-4), the heights within 0.011 mm of the targets (which depart 0.085 and 1.56 mm from
    the readings with the piston at rest), and a plain solver run whose walls the host moves by the found motion
    reads the taped run's heights to the micrometre (printed to 1e-6 m: the same digits). The motion found,
    a = 2.29 mm and b = 2.62 mm, is not the target's (3, 2): the two heights fix it only weakly."""
    script = Path(__file__).resolve().parent.parent / "examples" / "inverse_piston.py"
    proc = subprocess.run([sys.executable, str(script), "--particles", "200", "--steps", "50", "--iterations", "30"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    fell = float(re.search(r"loss fell ([0-9.e+]+)x in 30 iterations", proc.stdout).group(1))
    assert fell > 100.0, proc.stdout[-1500:]
    taped, plain = re.search(r"taped run at the found motion: gauge (.*) m; plain run: gauge (.*) m; targets",
                             proc.stdout).groups()
    np.testing.assert_allclose([float(v) for v in plain.split(",")], [float(v) for v in taped.split(",")],
                               atol=2e-6)
    misfit = float(re.search(r"largest misfit ([0-9.e+-]+) mm", proc.stdout).group(1))
    assert misfit < 0.05


def test_the_plain_solver_refuses_to_step_under_a_tape():
    """Solver.step's kernels have no adjoints: stepped under a wp.Tape it would hand back the loss kernel's own
    gradient only (the free-streaming one), so it refuses, naming TapedRun."""
    cfg, state = Hydrostatic(particles=200, t_end=0.01).build("cpu")
    solver = Solver(cfg, state)
    solver.step(1e-4)  # outside a tape
    with wp.Tape(), pytest.raises(RuntimeError, match="Solver.step under a wp.Tape: .* wsph.gradients.TapedRun"):
        solver.step(1e-4)
