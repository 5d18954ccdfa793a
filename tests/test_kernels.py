"""Smoothing kernels: the seed's cubic spline, normalisation, derivatives, support, delta limit."""

import math

import numpy as np
import pytest
import warp as wp

from wsph import interpolate, kernels
from wsph.neighbours import NeighbourGrid, pad_positions

ALL = kernels.names()
SHELL = {1: lambda r: 2.0 * np.ones_like(r), 2: lambda r: 2 * np.pi * r, 3: lambda r: 4 * np.pi * r**2}

# fraction of the normalisation the Gaussian loses by its truncation at 3h (module docstring)
GAUSS_LOSS = {1: math.erfc(3.0), 2: math.exp(-9.0), 3: math.erfc(3.0) + 6 * math.exp(-9.0) / math.sqrt(math.pi)}


def seed_cubic(r, h, dim):
    """The seed notes' cubic spline, written independently in NumPy."""
    sigma = {1: 4 / 3, 2: 40 / (7 * np.pi), 3: 8 / np.pi}[dim]
    q = r / h
    f = np.where(q < 0.5, 6 * q**3 - 6 * q**2 + 1, np.where(q <= 1.0, 2 * (1 - q) ** 3, 0.0))
    return sigma / h**dim * f


def test_names_and_get():
    assert {"cubic_spline", "quintic_spline", "wendland_c2", "wendland_c4", "wendland_c6", "gaussian"} <= set(ALL)
    with pytest.raises(ValueError, match="kernel must be one of"):
        kernels.get("no_such_kernel")


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cubic_spline_is_the_seed_form(dim):
    h = 0.7
    r = np.linspace(0.0, 1.2 * h, 1001)
    got = kernels.evaluate("cubic_spline", r, h, dim)
    np.testing.assert_allclose(got, seed_cubic(r, h, dim), rtol=2e-6, atol=1e-6 * seed_cubic(0.0, h, dim))


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_normalisation(name, dim):
    h = 0.5
    support = kernels.get(name).support * h
    r = np.linspace(0.0, support, 400001)
    w = kernels.evaluate(name, r, h, dim).astype(np.float64)
    integral = np.trapezoid(w * SHELL[dim](r), r)
    assert abs(integral - 1.0) < 1e-3
    expected_loss = GAUSS_LOSS[dim] if name == "gaussian" else 0.0
    assert abs((1.0 - integral) - expected_loss) < 2e-6


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_derivative_matches_finite_difference(name, dim):
    h = 1.0
    support = kernels.get(name).support * h
    r = np.linspace(0.01, support - 0.01, 997)
    eps = 1e-3
    fd = (kernels.evaluate(name, r + eps, h, dim) - kernels.evaluate(name, r - eps, h, dim)) / (2 * eps)
    dw = kernels.evaluate(name, r, h, dim, derivative=True)
    scale = np.max(np.abs(dw))
    assert np.max(np.abs(dw - fd)) < 2e-3 * scale


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compact_support(name, dim):
    h = 0.3
    support = kernels.get(name).support * h
    outside = np.linspace(support * 1.0001, 3 * support, 100)
    assert np.all(kernels.evaluate(name, outside, h, dim) == 0.0)
    assert np.all(kernels.evaluate(name, outside, h, dim, derivative=True) == 0.0)
    inside = np.linspace(0.0, support * 0.999, 100)
    assert np.all(kernels.evaluate(name, inside, h, dim) > 0.0)
    # monotone decreasing: dW/dr <= 0 everywhere
    assert np.all(kernels.evaluate(name, inside, h, dim, derivative=True) <= 0.0)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cubic_continuous_at_half(dim):
    h = 1.0
    e = 1e-6
    w = kernels.evaluate("cubic_spline", np.array([0.5 - e, 0.5 + e]), h, dim)
    dw = kernels.evaluate("cubic_spline", np.array([0.5 - e, 0.5 + e]), h, dim, derivative=True)
    sigma = kernels.get("cubic_spline").sigma[dim - 1]
    assert w == pytest.approx([0.25 * sigma] * 2, rel=1e-5)
    # the derived gradient: dW/dr = sigma/h^(d+1) (18 q^2 - 12 q) below 1/2, -6 (1-q)^2 above; -1.5 sigma at 1/2
    assert dw == pytest.approx([-1.5 * sigma] * 2, rel=1e-5)


@wp.kernel
def _grad_kernel(dx: wp.array(dtype=wp.vec3), h: float, out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = wp.static(kernels.get("cubic_spline").grad(3))(dx[i], h)


def test_gradient_vector_and_safe_at_zero():
    dx = np.array([[0, 0, 0], [0.3, 0, 0], [0.1, -0.2, 0.15], [2.0, 0, 0]], dtype=np.float32)
    out = wp.empty(4, dtype=wp.vec3, device="cpu")
    wp.launch(_grad_kernel, 4, inputs=[wp.array(dx, dtype=wp.vec3, device="cpu"), 1.0, out], device="cpu")
    g = out.numpy()
    r = np.linalg.norm(dx, axis=1)
    dwdr = kernels.evaluate("cubic_spline", r, 1.0, 3, derivative=True)
    expected = np.zeros_like(dx)
    expected[1:] = dx[1:] * (dwdr[1:] / r[1:])[:, None]
    np.testing.assert_allclose(g, expected, rtol=1e-5, atol=1e-7)
    assert np.all(np.isfinite(g)) and np.all(g[0] == 0.0)


def _periodic_interpolation_error(name, dim, n):
    """Max error of the SPH interpolant of f = prod sin(2 pi x_k) on a periodic unit lattice, h = 4 dx."""
    dx = 1.0 / n
    axes = [np.arange(n) * dx] * dim
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    kernel = kernels.get(name)
    h = 4.0 * dx / kernel.support
    x = wp.array(pad_positions(pts), dtype=wp.vec3, device="cpu")
    grid = NeighbourGrid(len(pts), kernel.support * h, dim, box_lo=[0.0] * dim, box_hi=[1.0] * dim,
                        periodic=[True] * dim, device="cpu")
    grid.build(x)
    m = wp.full(len(pts), dx**dim, dtype=float, device="cpu")
    rho = interpolate.density(grid, x, m, h, name)
    f = np.prod(np.sin(2 * np.pi * pts), axis=1)
    a = interpolate.interpolate(grid, x, m, rho, wp.array(f.astype(np.float32), device="cpu"), h, name).numpy()
    return np.max(np.abs(a - f))


@pytest.mark.parametrize("name", ALL)
def test_delta_limit_interpolant_converges_second_order(name):
    """W -> delta as h -> 0 (seed): the interpolant of a smooth field converges at order 2 in h."""
    ns = [32, 64, 128, 256]
    errors = [_periodic_interpolation_error(name, 1, n) for n in ns]
    orders = np.diff(np.log(errors)) / np.diff(np.log(1.0 / np.array(ns)))
    assert errors[-1] < errors[0] / 30
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_delta_limit_2d():
    errors = [_periodic_interpolation_error("wendland_c4", 2, n) for n in (16, 32, 64)]
    orders = np.diff(np.log(errors)) / math.log(0.5)
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_evaluate_rejects_bad_input():
    with pytest.raises(ValueError, match="h must be"):
        kernels.evaluate("cubic_spline", [0.1], -1.0, 2)
    with pytest.raises(ValueError, match="dim must be"):
        kernels.evaluate("cubic_spline", [0.1], 1.0, 4)
    with pytest.raises(ValueError, match="r must"):
        kernels.evaluate("cubic_spline", [np.nan], 1.0, 2)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_cubic_spline_is_the_seed_form_to_double_round_off(dim):
    """The float64 variant of the cubic spline equals the seed's form to 1e-14 (the float32 one to 2e-6 only:
    tests/test_kernels.py)."""
    h = 0.7
    r = np.linspace(0.0, 1.2 * h, 1001)
    got = kernels.evaluate("cubic_spline", r, h, dim, precision="float64")
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, seed_cubic(r, h, dim), rtol=1e-14, atol=1e-14 * seed_cubic(0.0, h, dim))
    assert kernels.evaluate("cubic_spline", r, h, dim).dtype == np.float32  # the float32 module untouched


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_kernels_are_normalised_to_the_quadratures_error(name, dim):
    """Every kernel in float64 integrates to 1 (the Gaussian to 1 less its truncation) to 1e-9: the trapezoid rule's
    error over 400001 points, where float32 kernels reach 2e-6."""
    h = 0.5
    r = np.linspace(0.0, kernels.get(name).support * h, 400001)
    w = kernels.evaluate(name, r, h, dim, precision="float64")
    integral = np.trapezoid(w * SHELL[dim](r), r)
    expected_loss = GAUSS_LOSS[dim] if name == "gaussian" else 0.0
    assert abs((1.0 - integral) - expected_loss) < 1e-9, 1.0 - integral - expected_loss


@pytest.mark.parametrize("name", ALL)
def test_double_derivative_matches_finite_difference(name):
    """dW/dr in float64 against a central difference at eps = 1e-5 h: to 1e-8 of its largest value (the
    difference's eps^2 error; float32 reaches 2e-3 at eps = 1e-3)."""
    h, dim = 1.0, 2
    r = np.linspace(0.01, kernels.get(name).support * h - 0.01, 997)
    eps = 1e-5

    def w(x):
        return kernels.evaluate(name, x, h, dim, precision="float64")

    fd = (w(r + eps) - w(r - eps)) / (2 * eps)
    dw = kernels.evaluate(name, r, h, dim, derivative=True, precision="float64")
    assert np.max(np.abs(dw - fd)) < 1e-8 * np.max(np.abs(dw))
