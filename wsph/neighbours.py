"""Neighbour search: a thin owner of ``wp.HashGrid`` for 1D, 2D and 3D particle sets.

Positions are always ``wp.vec3`` (float32); in 1D and 2D the unused components
are 0.  The grid's cell width is at least the query radius, so a query visits
at most 3 cells per axis.  Candidates from ``wp.hash_grid_query`` include
points of aliased far-away cells, so a loop must always test the distance.

Periodic axes: on an axis of box length L marked periodic the grid has exactly
``n = L / cell`` cells, so the hash repeats with period L and a query near one
face finds the particles near the opposite face; the separation is then mapped
to its minimum image with :func:`minimum_image`.  This needs ``n >= 3`` (box at
least 3 query radii long) and, with several periodic axes, box lengths whose
ratios are ratios of whole numbers of cells.

A user's own kernel loops over the neighbours of particle ``i`` like this
(``grid.id``, ``grid.radius`` and ``grid.periodicity`` passed in)::

    @wp.kernel
    def my_kernel(grid: wp.uint64, radius: float, per: wsph.neighbours.Periodicity,
                  x: wp.array(dtype=wp.vec3), ...):
        i = wp.tid()
        query = wp.hash_grid_query(grid, x[i], radius)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            dx = wsph.neighbours.minimum_image(x[i] - x[j], per)  # omit without periodic axes
            r = wp.length(dx)
            if r <= radius:
                ...  # j is a neighbour of i (j == i included)
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import warp as wp

__all__ = ["Periodicity", "minimum_image", "wrap_into_box", "separation", "NeighbourGrid", "pad_positions",
           "count_neighbours", "expected_neighbours"]

MAX_CELLS = 1 << 20  # cap on the number of hash cells of a grid
# Hash cells per particle of capacity: every build clears all the cells, so a grid far larger than its points
# costs more than its sort (a 1D tube of 1000 particles on 2^20 cells: 393 us a build, 68 us on 64 to 1024 cells,
# this machine); cells beyond the count wrap onto others, which adds candidates the distance test rejects but
# keeps the order of the accepted ones (points in a bucket stay in index order).
CELLS_PER_PARTICLE = 8
MIN_CELLS = 4096


@wp.struct
class Periodicity:
    """Box lengths of the periodic axes.

    Attributes:
        length: box length [m] per axis (0 on non-periodic axes).
        inv_length: 1/length [1/m] on periodic axes, 0 elsewhere.
    """

    length: wp.vec3
    inv_length: wp.vec3


@wp.func
def minimum_image(dx: wp.vec3, per: Periodicity) -> wp.vec3:
    """The separation ``dx`` [m] mapped to its nearest periodic image (unchanged on open axes)."""
    return wp.vec3(
        dx[0] - per.length[0] * wp.round(dx[0] * per.inv_length[0]),
        dx[1] - per.length[1] * wp.round(dx[1] * per.inv_length[1]),
        dx[2] - per.length[2] * wp.round(dx[2] * per.inv_length[2]),
    )


@wp.func
def _open_separation(dx: wp.vec3, per: Periodicity) -> wp.vec3:
    return dx


@wp.func
def wrap_into_box(x: wp.vec3, box_lo: wp.vec3, per: Periodicity) -> wp.vec3:
    """Position ``x`` [m] wrapped into the periodic box that starts at ``box_lo`` (unchanged on open axes)."""
    d = x - box_lo
    d = d - wp.cw_mul(per.length, wp.vec3(
        wp.floor(d[0] * per.inv_length[0]),
        wp.floor(d[1] * per.inv_length[1]),
        wp.floor(d[2] * per.inv_length[2]),
    ))
    return box_lo + d


def separation(periodic: bool):
    """The ``@wp.func (dx: vec3, per: Periodicity) -> vec3`` a generated kernel should use:
    :func:`minimum_image` with periodic axes, the identity (free) without."""
    return minimum_image if periodic else _open_separation


def _periodic_cells(lengths: list[float], radius: float) -> tuple[float, list[int]]:
    """A common cell width >= radius that divides every periodic box length into whole cells."""
    first = lengths[0]
    for n0 in range(int(math.floor(first / radius * (1 + 1e-9))), 2, -1):
        cell = first / n0
        counts = [round(length / cell) for length in lengths]
        if all(n >= 3 and abs(n * cell - length) <= 1e-6 * length for n, length in zip(counts, lengths, strict=True)):
            return cell, counts
    raise ValueError(
        f"periodic box lengths {lengths} cannot be split into whole cells of width >= radius {radius}: "
        "each periodic length must be at least 3 query radii and their ratios ratios of whole numbers"
    )


class NeighbourGrid:
    """Owns a ``wp.HashGrid`` built over particle positions for neighbour queries.

    Args:
        capacity: maximum number of particles (the grid reserves memory for it).
        radius: query radius [m], normally the kernel support (``kernel.support * h``).
        dim: spatial dimension, 1, 2 or 3.
        box_lo, box_hi: the domain's corners [m] (length-``dim`` sequences); required when
            any axis is periodic, optional otherwise.
        periodic: per-axis flags (length ``dim``); periodic positions must lie in [lo, hi).
        device: Warp device (default: Warp's default device).
    """

    def __init__(self, capacity, radius, dim, *, box_lo=None, box_hi=None, periodic=None, device=None):
        if dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
        radius = float(radius)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"radius must be a positive finite length, got {radius!r}")
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
        periodic = tuple(bool(p) for p in (periodic or (False,) * dim))
        if len(periodic) != dim:
            raise ValueError(f"periodic must have {dim} flags, got {len(periodic)}")
        if any(periodic) and (box_lo is None or box_hi is None):
            raise ValueError("box_lo and box_hi are required when an axis is periodic")
        length = [0.0, 0.0, 0.0]
        if box_lo is not None and box_hi is not None:
            lo = np.asarray(box_lo, dtype=np.float64)
            hi = np.asarray(box_hi, dtype=np.float64)
            if lo.shape != (dim,) or hi.shape != (dim,) or not np.all(hi > lo):
                raise ValueError(f"box_lo and box_hi must have {dim} components with box_hi > box_lo")
            length[:dim] = (hi - lo).tolist()
        self.device = wp.get_device(device)
        self.dim = dim
        self.radius = radius
        self.periodic = periodic
        axes = [a for a in range(dim) if periodic[a]]
        if axes:
            cell, counts = _periodic_cells([length[a] for a in axes], radius)
        else:
            cell, counts = radius, []
        self.cell_width = cell
        dims = [1, 1, 1]
        open_axes = [a for a in range(dim) if not periodic[a]]
        cells = min(MAX_CELLS, max(MIN_CELLS, CELLS_PER_PARTICLE * int(capacity)))
        budget = max(1, cells // max(1, math.prod(counts)))
        per_open = int(budget ** (1.0 / len(open_axes))) if open_axes else 1
        for a in range(dim):
            if periodic[a]:
                dims[a] = counts[axes.index(a)]
            elif 0.0 < length[a] < math.inf:
                dims[a] = max(1, min(per_open, int(math.ceil(length[a] / cell)) + 2))
            else:
                dims[a] = max(1, per_open)
        self.dims = tuple(dims)
        self.grid = wp.HashGrid(*dims, device=self.device)
        self.grid.reserve(int(capacity), with_groups=True)
        per = Periodicity()
        per.length = wp.vec3(*[length[a] if a < dim and periodic[a] else 0.0 for a in range(3)])
        per.inv_length = wp.vec3(*[1.0 / length[a] if a < dim and periodic[a] else 0.0 for a in range(3)])
        self.periodicity = per
        self.box_length = tuple(length[:dim])

    @property
    def id(self) -> int:
        """The ``wp.uint64`` handle to pass to ``wp.hash_grid_query``."""
        return self.grid.id

    @property
    def is_periodic(self) -> bool:
        """Whether any axis is periodic."""
        return any(self.periodic)

    @property
    def max_query_radius(self) -> float:
        """The largest query radius [m] whose pairs are each found once, through the nearest periodic image:
        half the shortest periodic length less half a cell, ``(n - 1) cell / 2`` (n cells on that axis);
        infinite if no axis is periodic. Queries up to ``radius`` are always within it."""
        counts = [self.dims[a] for a in range(self.dim) if self.periodic[a]]
        return min(((n - 1) * self.cell_width / 2.0 for n in counts), default=math.inf)

    def build(self, positions: wp.array, groups: wp.array | None = None) -> None:
        """Rebuild the grid over ``positions`` (``wp.array(dtype=wp.vec3)`` on the grid's device).

        ``groups`` (int32 per point) partitions the points so that ``wp.hash_grid_query(id, x, r, group)``
        visits one group only; plain queries still visit every point.
        """
        self.grid.build(positions, self.cell_width, groups=groups)


def expected_neighbours(dim: int, radius: float) -> float:
    """Points of a unit lattice within ``radius`` lattice spacings of one of them, about: the volume of the
    ``dim``-ball (2 r, pi r^2, 4/3 pi r^3)."""
    return (2.0 * radius, math.pi * radius**2, 4.0 / 3.0 * math.pi * radius**3)[dim - 1]


def pad_positions(points) -> np.ndarray:
    """Pad an (n, d) array of coordinates [m], d <= 3, to the (n, 3) float32 layout wsph uses."""
    p = np.asarray(points, dtype=np.float32)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[1] > 3:
        raise ValueError(f"points must have shape (n, d) with d <= 3, got {p.shape}")
    out = np.zeros((p.shape[0], 3), dtype=np.float32)
    out[:, : p.shape[1]] = p
    return out


@lru_cache(maxsize=None)
def _count_kernel(periodic: bool, grouped: bool):
    sep = separation(periodic)

    def count_neighbours_kernel(
        grid: wp.uint64,
        radius: wp.array(dtype=float),
        per: Periodicity,
        x: wp.array(dtype=wp.vec3),
        offset: int,
        group: int,
        count: wp.array(dtype=int),
    ):
        i = wp.tid() + offset
        xi = x[i]
        c = int(0)
        query = wp.hash_grid_query(grid, xi, radius[i])
        if wp.static(grouped):
            query = wp.hash_grid_query(grid, xi, radius[i], group)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if wp.length(sep(xi - x[j], per)) <= radius[i]:
                c += 1
        count[i - offset] = c

    count_neighbours_kernel.__name__ = count_neighbours_kernel.__qualname__ = (
        f"count_neighbours_{'periodic' if periodic else 'open'}{'_grouped' if grouped else ''}"
    )
    return wp.kernel(count_neighbours_kernel, enable_backward=False, module="unique")


def count_neighbours(grid: NeighbourGrid, positions: wp.array, radius: wp.array, n: int | None = None,
                     start: int = 0, group: int | None = None) -> np.ndarray:
    """Number of particles (self included) within ``radius[i]`` [m] of particles ``start .. start+n-1``;
    with ``group``, only the points of that group of a grid built with groups are counted."""
    n = positions.shape[0] - start if n is None else n
    count = wp.zeros(n, dtype=int, device=positions.device)
    inputs = [grid.id, radius, grid.periodicity, positions, start, -1 if group is None else group, count]
    wp.launch(_count_kernel(grid.is_periodic, group is not None), n, inputs=inputs, device=positions.device)
    return count.numpy()
