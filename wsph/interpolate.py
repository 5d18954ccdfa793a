"""SPH interpolation over a particle set: density, interpolant and gradients.

With a kernel W of scale length h (for the compact kernels the support radius,
see :mod:`wsph.kernels`), and particles b of mass m_b, density rho_b and field
value A_b (Monaghan 1992, ARA&A 30, 543; the seed notes):

* density summation      ``rho_a = sum_b m_b W_ab``
* interpolant            ``A_a = sum_b m_b A_b / rho_b W_ab``
* standard gradient      ``(grad A)_a = sum_b m_b A_b / rho_b grad_a W_ab``
* difference gradient    ``(grad A)_a = 1/rho_a sum_b m_b (A_b - A_a) grad_a W_ab``

The difference form comes from ``rho grad A = grad(rho A) - A grad(rho)``: it is
exact for a constant field and, on a regular lattice, far more accurate for a
linear one, because it cancels the error of ``grad(sum m_b/rho_b W_ab) != 0``.

Each function builds (once per kernel, dimension and periodicity) a Warp kernel
that gathers over the neighbours of every particle found with a
:class:`wsph.neighbours.NeighbourGrid` whose radius is the kernel's support.
"""

from __future__ import annotations

import math
from functools import lru_cache

import warp as wp

from . import kernels as _kernels
from . import parallel
from .neighbours import NeighbourGrid, Periodicity, separation

__all__ = ["density", "interpolate", "gradient", "GRADIENT_FORMS"]

GRADIENT_FORMS = ("standard", "difference")


@wp.struct
class Gather:
    """What a gather loop needs: the grid, the query radius [m], h [m] and the periodic box."""

    grid: wp.uint64
    radius: float
    h: float
    per: Periodicity


VISITS = 50.0  # neighbour visits of a point, for the thread count: a 2D or 3D support's, the spacing unknown here


@lru_cache(maxsize=None)
def _gather_kernels(kernel_name: str, dim: int, periodic: bool) -> dict:
    kernel = _kernels.get(kernel_name)
    w = kernel.w(dim)
    grad_w = kernel.grad(dim)
    sep = separation(periodic)

    def interpolate_kernel(
        offset: int,
        g: Gather,
        x: wp.array(dtype=wp.vec3),
        m: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        a: wp.array(dtype=float),
        out: wp.array(dtype=float),
    ):
        i = wp.tid() + offset
        xi = x[i]
        s = float(0.0)
        query = wp.hash_grid_query(g.grid, xi, g.radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            r = wp.length(sep(xi - x[j], g.per))
            if r <= g.radius:
                s += m[j] * a[j] / rho[j] * w(r, g.h)
        out[i] = s

    def make_gradient(difference: bool):
        def gradient_kernel(
            offset: int,
            g: Gather,
            x: wp.array(dtype=wp.vec3),
            m: wp.array(dtype=float),
            rho: wp.array(dtype=float),
            a: wp.array(dtype=float),
            out: wp.array(dtype=wp.vec3),
        ):
            i = wp.tid() + offset
            xi = x[i]
            s = wp.vec3(0.0, 0.0, 0.0)
            query = wp.hash_grid_query(g.grid, xi, g.radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):
                dx = sep(xi - x[j], g.per)
                if wp.length(dx) <= g.radius:
                    if wp.static(difference):
                        s += m[j] * (a[j] - a[i]) / rho[i] * grad_w(dx, g.h)
                    else:
                        s += m[j] * a[j] / rho[j] * grad_w(dx, g.h)
            out[i] = s

        gradient_kernel.__name__ = f"{'difference' if difference else 'standard'}_gradient_kernel"
        return gradient_kernel

    suffix = f"{kernel_name}_{dim}d_{'periodic' if periodic else 'open'}"
    built = {}
    for fn in (interpolate_kernel, make_gradient(False), make_gradient(True)):
        key = fn.__name__.removesuffix("_kernel")
        fn.__name__ = fn.__qualname__ = f"{key}_{suffix}"
        built[key] = wp.kernel(fn, enable_backward=False, module="unique")
    return built


def _setup(grid: NeighbourGrid, positions: wp.array, h: float, kernel: str, arrays: dict):
    k = _kernels.get(kernel)
    h = float(h)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"h must be a positive finite length, got {h!r}")
    if not isinstance(positions, wp.array) or positions.dtype != wp.vec3:
        raise TypeError("positions must be a wp.array of wp.vec3")
    n = positions.shape[0]
    for name, arr in arrays.items():
        if not isinstance(arr, wp.array) or arr.dtype != wp.float32 or arr.shape[0] != n:
            raise ValueError(f"{name} must be a float32 wp.array of length {n} (one value per particle)")
        if arr.device != positions.device:
            raise ValueError(f"{name} is on {arr.device}, positions on {positions.device}")
    if grid.radius < k.support * h * (1 - 1e-6):
        raise ValueError(
            f"grid radius {grid.radius} is smaller than the support of {kernel} at h = {h} ({k.support * h})"
        )
    g = Gather()
    g.grid = grid.id
    g.radius = k.support * h
    g.h = h
    g.per = grid.periodicity
    return _gather_kernels(k.name, grid.dim, grid.is_periodic), g, n


def density(grid, positions, masses, h, kernel=_kernels.DEFAULT, out=None):
    """Density by summation, ``rho_a = sum_b m_b W(|r_a - r_b|, h)`` [kg/m^dim].

    Args:
        grid: a :class:`NeighbourGrid` already built over ``positions``.
        positions: ``wp.array(dtype=wp.vec3)`` [m].
        masses: ``wp.array(dtype=float)`` [kg].
        h: kernel scale length [m] (support radius for the compact kernels).
        kernel: kernel name.
        out: optional output array; allocated when None.
    """
    # the interpolant of A = rho: sum_b m_b (A_b / rho_b) W_ab with A_b / rho_b = 1
    ones = wp.ones(positions.shape[0], dtype=float, device=positions.device)
    return interpolate(grid, positions, masses, ones, ones, h, kernel, out)


def interpolate(grid, positions, masses, densities, values, h, kernel=_kernels.DEFAULT, out=None):
    """SPH interpolant ``A_a = sum_b m_b A_b / rho_b W_ab`` of the field ``values`` at every particle."""
    arrays = {"masses": masses, "densities": densities, "values": values}
    kernels, g, n = _setup(grid, positions, h, kernel, arrays)
    out = out if out is not None else wp.empty(n, dtype=float, device=positions.device)
    parallel.launch(kernels["interpolate"], n, [g, positions, masses, densities, values, out], positions.device,
                    work=VISITS)
    return out


def gradient(grid, positions, masses, densities, values, h, kernel=_kernels.DEFAULT, form="difference", out=None):
    """SPH gradient of the field ``values`` at every particle, as ``wp.vec3``.

    Args:
        form: ``"difference"`` (default; the seed's higher-accuracy form
            ``1/rho_a sum_b m_b (A_b - A_a) grad W_ab``) or ``"standard"``
            (``sum_b m_b A_b/rho_b grad W_ab``).
    """
    if form not in GRADIENT_FORMS:
        raise ValueError(f"form must be one of {GRADIENT_FORMS}, got {form!r}")
    arrays = {"masses": masses, "densities": densities, "values": values}
    kernels, g, n = _setup(grid, positions, h, kernel, arrays)
    out = out if out is not None else wp.empty(n, dtype=wp.vec3, device=positions.device)
    inputs = [g, positions, masses, densities, values, out]
    parallel.launch(kernels[f"{form}_gradient"], n, inputs, positions.device, work=VISITS)
    return out

