"""SPH interpolation on uniform and perturbed lattices in 1D/2D/3D."""

import numpy as np
import pytest
import warp as wp

from wsph import interpolate, kernels
from wsph.neighbours import NeighbourGrid, pad_positions

SIZES = {1: 200, 2: 50, 3: 20}


def lattice(dim, jitter, rng, device):
    """A unit cube of particles at spacing dx (density 1), optionally perturbed by +-jitter dx."""
    n = SIZES[dim]
    dx = 1.0 / n
    axes = [(np.arange(n) + 0.5) * dx] * dim
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    pts = pts + rng.uniform(-jitter, jitter, pts.shape) * dx
    return pts, dx


def setup(name, dim, jitter, rng, device):
    pts, dx = lattice(dim, jitter, rng, device)
    k = kernels.get(name)
    h = 3.0 * dx / k.support  # support radius 3 dx for every kernel
    x = wp.array(pad_positions(pts), dtype=wp.vec3, device=device)
    grid = NeighbourGrid(len(pts), k.support * h, dim, device=device)
    grid.build(x)
    m = wp.full(len(pts), dx**dim, dtype=float, device=device)
    interior = np.all((pts > 0.25) & (pts < 0.75), axis=1)  # more than one support from every edge
    return pts, x, grid, m, h, interior


@pytest.mark.parametrize("name", kernels.names())
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_lattice_density(name, dim, rng, device):
    pts, x, grid, m, h, interior = setup(name, dim, 0.0, rng, device)
    rho = interpolate.density(grid, x, m, h, name).numpy()
    # uniform lattice, support 3 dx: measured worst 0.6% (cubic spline 1D), so 1% is a real bound
    assert np.max(np.abs(rho[interior] - 1.0)) < 1e-2
    # perturbed by +-10% of the spacing: the summation still recovers the mean density
    pts, x, grid, m, h, interior = setup(name, dim, 0.1, rng, device)
    rho = interpolate.density(grid, x, m, h, name).numpy()
    assert abs(np.mean(rho[interior]) - 1.0) < 1e-2
    assert np.mean(np.abs(rho[interior] - 1.0)) < 5e-2


@pytest.mark.parametrize("name", ["cubic_spline", "wendland_c4", "gaussian"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_interpolant_of_linear_field(name, dim, rng, device):
    pts, x, grid, m, h, interior = setup(name, dim, 0.0, rng, device)
    rho = interpolate.density(grid, x, m, h, name)
    f = (1.0 + pts @ np.arange(1, dim + 1)).astype(np.float32)
    a = interpolate.interpolate(grid, x, m, rho, wp.array(f, device=device), h, name).numpy()
    # symmetric kernel on a symmetric lattice: a linear field is reproduced up to the density error
    assert np.max(np.abs(a[interior] - f[interior]) / f[interior]) < 1e-2


@pytest.mark.parametrize("name", kernels.names())
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_difference_gradient(name, dim, rng, device):
    pts, x, grid, m, h, interior = setup(name, dim, 0.1, rng, device)
    rho = interpolate.density(grid, x, m, h, name)
    const = wp.full(len(pts), 3.0, dtype=float, device=device)
    g0 = interpolate.gradient(grid, x, m, rho, const, h, name, form="difference").numpy()
    assert np.all(g0 == 0.0)  # exact: every term has A_b - A_a = 0
    slope = np.arange(1.0, dim + 1)
    lin = wp.array((pts @ slope).astype(np.float32), device=device)
    errors = {}
    for form in interpolate.GRADIENT_FORMS:
        g = interpolate.gradient(grid, x, m, rho, lin, h, name, form=form).numpy()[:, :dim]
        errors[form] = np.sqrt(np.mean(np.sum((g[interior] - slope) ** 2, axis=1)))
    # measured on this set-up: 15x to 300x more accurate; the standard form's error grows with |A|
    assert errors["standard"] > 10 * errors["difference"], errors


def test_bad_arguments(rng):
    pts, x, grid, m, h, interior = setup("cubic_spline", 2, 0.0, rng, "cpu")
    with pytest.raises(ValueError, match="h must be"):
        interpolate.density(grid, x, m, 0.0, "cubic_spline")
    with pytest.raises(ValueError, match="masses must be"):
        interpolate.density(grid, x, wp.zeros(3, dtype=float), h, "cubic_spline")
    with pytest.raises(ValueError, match="smaller than the support"):
        interpolate.density(grid, x, m, 2 * h, "cubic_spline")
    with pytest.raises(ValueError, match="form must be"):
        interpolate.gradient(grid, x, m, m, m, h, "cubic_spline", form="nope")


# worst over the kernels on the set-up below, measured: density, linear interpolant, linear gradient (relative),
# quadratic gradient (absolute, [1/m]); the bounds are 1.3x these (issue 16)
VARYING_MEASURED = {1: (0.0043, 0.0002, 0.0166, 0.0241), 2: (0.0072, 0.0024, 0.0128, 0.0146),
                    3: (0.0157, 0.0131, 0.0124, 0.0495)}


@pytest.mark.parametrize("name", kernels.names())
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_interpolation_on_a_density_that_varies_in_space(name, dim, rng, device):
    """Issue 16: masses and densities far from 1 and varying in space, rho = 1000 (1 + 0.3 sin 2 pi x) on the
    lattice (m = rho dx^d): the summation recovers rho, the interpolant a linear field, the difference-form gradient
    the exact gradients of a linear and a quadratic field, each within 1.3x the worst error measured over the
    kernels (VARYING_MEASURED)."""
    pts, x, grid, _, h, interior = setup(name, dim, 0.0, rng, device)
    dx = 1.0 / SIZES[dim]
    rho_true = 1000.0 * (1.0 + 0.3 * np.sin(2.0 * np.pi * pts[:, 0]))
    m = wp.array((rho_true * dx**dim).astype(np.float32), device=device)
    rho = interpolate.density(grid, x, m, h, name)
    bound = 1.3 * np.array(VARYING_MEASURED[dim])
    assert np.max(np.abs(rho.numpy()[interior] / rho_true[interior] - 1.0)) < bound[0]
    slope = np.arange(1.0, dim + 1)
    f = (2.0 + pts @ slope).astype(np.float32)
    a = interpolate.interpolate(grid, x, m, rho, wp.array(f, device=device), h, name).numpy()
    assert np.max(np.abs(a[interior] - f[interior]) / f[interior]) < bound[1]
    g = interpolate.gradient(grid, x, m, rho, wp.array(f, device=device), h, name, form="difference").numpy()
    assert np.max(np.linalg.norm(g[interior, :dim] - slope, axis=1)) / np.linalg.norm(slope) < bound[2]
    q = (pts[:, 0] ** 2).astype(np.float32)  # exact gradient (2 x, 0, 0)
    gq = interpolate.gradient(grid, x, m, rho, wp.array(q, device=device), h, name, form="difference").numpy()
    assert np.max(np.abs(gq[interior, 0] - 2.0 * pts[interior, 0])) < bound[3]
