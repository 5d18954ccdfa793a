"""A liquid's initial particles from a file: positions, and optionally velocities, generated elsewhere.

Formats:

* ``.npy``: an ``(n, dim)`` array of positions [m], or ``(n, 2 dim)``: positions then velocities [m/s];
* ``.csv``: one particle a line, comma-separated, with a header line (``# x,y`` as ``numpy.savetxt`` writes it, or
  plain; a byte-order mark ignored) naming the columns ``x, y[, z]`` [m] and,
  optionally, ``u, v[, w]`` (or ``vx, vy[, vz]``) [m/s] in any order (other columns are refused, so that a
  mistyped name is not dropped silently); without a header, ``dim`` or ``2 dim`` columns as for ``.npy``.

``dim`` is 2 or 3 (y up, as every wsph scene); a file's column count decides it where none is given.
:class:`FluidPoints` holds what was read, and :func:`wsph.scenes.liquid.liquid` takes it as its ``fluid``: each
particle stands for ``spacing^dim`` of liquid (``spacing`` given, or estimated as the median distance to the
nearest other particle, which is the spacing of a lattice).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np
import warp as wp

from .geometry import SNAP
from .neighbours import NeighbourGrid, pad_positions

__all__ = ["FluidPoints", "read_points", "nearest_distances", "lattice_origin", "POINT_SUFFIXES"]

POINT_SUFFIXES = (".csv", ".npy")
_VELOCITY_NAMES = (("u", "v", "w"), ("vx", "vy", "vz"))


@dataclass(frozen=True, eq=False)
class FluidPoints:
    """A liquid region given as particles.

    Attributes:
        positions: (n, dim) positions [m], dim 2 or 3 (y up).
        velocities: (n, dim) initial velocities [m/s], or None (at rest).
        spacing: the spacing dx [m] each particle stands for (``dx^dim`` of liquid), or None: the median
            nearest-neighbour distance (:meth:`resolved_spacing`).
        source: where the points came from (a file's path), for errors.
    """

    positions: np.ndarray
    velocities: np.ndarray | None = None
    spacing: float | None = None
    source: str = "fluid points"

    def __post_init__(self):
        x = np.asarray(self.positions, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] not in (2, 3) or len(x) == 0:
            raise ValueError(f"{self.source}: positions must be an (n, 2) or (n, 3) array with n >= 1 [m], got shape "
                             f"{x.shape}")
        if not np.all(np.isfinite(x)):
            first = int(np.argmin(np.isfinite(x).all(axis=1)))
            raise ValueError(f"{self.source}: positions must be finite; particle {first} is not")
        object.__setattr__(self, "positions", x)
        if self.velocities is not None:
            v = np.asarray(self.velocities, dtype=np.float64)
            if v.shape != x.shape or not np.all(np.isfinite(v)):
                raise ValueError(f"{self.source}: velocities must be finite and of the positions' shape {x.shape} "
                                 f"[m/s], got shape {v.shape}")
            object.__setattr__(self, "velocities", v)
        if self.spacing is not None and (isinstance(self.spacing, bool) or not isinstance(self.spacing, (int, float))
                                         or not (math.isfinite(self.spacing) and self.spacing > 0.0)):
            raise ValueError(f"{self.source}: spacing must be a positive length [m], got {self.spacing!r}")

    @property
    def dim(self) -> int:
        return int(self.positions.shape[1])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The positions' bounding box (lo, hi) [m]."""
        return self.positions.min(axis=0), self.positions.max(axis=0)

    def resolved_spacing(self) -> float:
        """``spacing``, or the median distance from each particle to its nearest other one [m]: a lattice's spacing
        exactly, a disordered set's less (a lattice jittered by +-0.1 dx gives 0.92 dx: give such a set its
        spacing); ``ValueError`` where two particles coincide or there is only one."""
        if self.spacing is not None:
            return float(self.spacing)
        if len(self.positions) < 2:
            raise ValueError(f"{self.source}: one particle gives no spacing: give the spacing")
        distance = nearest_distances(self.positions)
        if np.min(distance) <= 0.0:
            raise ValueError(f"{self.source}: particle {int(np.argmin(distance))} coincides with another")
        return float(np.median(distance))


@wp.kernel
def _nearest_kernel(grid: wp.uint64, radius: float, x: wp.array(dtype=wp.vec3), first: int,
                    out: wp.array(dtype=int)):
    i = wp.tid()
    best = radius
    nearest = int(-1)
    query = wp.hash_grid_query(grid, x[i], radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        r = wp.length(x[i] - x[j])
        if j >= first and j != i and r <= best:
            best = r
            nearest = j
    out[i] = nearest


def nearest_distances(positions, others=None, radius: float | None = None, device="cpu") -> np.ndarray:
    """Each point's distance [m] to its nearest other point, or with ``others`` to the nearest of those, searched
    within ``radius`` [m] (default twice the mean spacing of the points' bounding box, ``2 (V / n)^(1/dim)``; that
    radius where none is nearer): the nearest found in float32 relative to the points' centre (``wp.HashGrid``), its
    distance in float64, so that a lattice's spacing comes out exact."""
    x = np.asarray(positions, dtype=np.float64)
    lo, hi = x.min(axis=0), x.max(axis=0)
    if radius is None:
        extent = np.maximum(hi - lo, 1e-12 * max(float(np.max(hi - lo)), 1e-300))
        radius = 2.0 * float(np.prod(extent) / len(x)) ** (1.0 / x.shape[1])
    every = x if others is None else np.concatenate([x, np.asarray(others, dtype=np.float64).reshape(-1, x.shape[1])])
    grid = NeighbourGrid(len(every), radius, x.shape[1], device=device)
    local = wp.array(pad_positions(every - 0.5 * (lo + hi)).astype(np.float32), dtype=wp.vec3, device=device)
    grid.build(local)
    nearest = wp.empty(len(x), dtype=int, device=device)
    wp.launch(_nearest_kernel, len(x), inputs=[grid.id, float(radius), local, 0 if others is None else len(x),
                                              nearest], device=device)
    j = nearest.numpy()
    return np.where(j >= 0, np.linalg.norm(x - every[np.maximum(j, 0)], axis=1), radius)


def lattice_origin(positions, spacing: float) -> np.ndarray:
    """The origin ``o`` [m] of the cell-centred lattice ``(k + 1/2) dx + o`` the points lie on (each axis's phase of
    ``x / dx``, its circular mean), in ``(-dx/2, dx/2]``; 0 on an axis within ``geometry.SNAP dx`` of it (the
    lattice of :mod:`wsph.geometry`). For points on no lattice it is some offset, harmless to the walls."""
    phase = np.exp(2j * np.pi * np.asarray(positions, dtype=np.float64) / spacing).mean(axis=0)
    origin = (np.angle(phase) / (2.0 * np.pi) - 0.5) * spacing
    origin = (origin + 0.5 * spacing) % spacing - 0.5 * spacing
    return np.where(np.abs(origin) <= SNAP * spacing, 0.0, origin)


def _header(line: str) -> list[str] | None:
    """The column names of a CSV header line, or None where the line holds numbers."""
    cells = [c.strip().lower() for c in line.lstrip("\ufeff").lstrip("#").split(",")]
    try:
        [float(c) for c in cells]
        return None
    except ValueError:
        return cells


def _columns(names: list[str], path: str, dim: int | None) -> tuple[list[int], list[int] | None]:
    """Indices of the position and velocity columns named in a header."""
    wanted = ["x", "y", "z"][: dim or (3 if "z" in names else 2)]
    allowed = set(wanted) | {n for names_ in _VELOCITY_NAMES for n in names_[: len(wanted)]}
    unknown = [n for n in names if n not in allowed]
    if unknown or any(n not in names for n in wanted) or len(set(names)) != len(names):
        raise ValueError(f"points file {path!r}: its header must name the columns {', '.join(wanted)} and optionally "
                         f"{', '.join(_VELOCITY_NAMES[0][: len(wanted)])} (or "
                         f"{', '.join(_VELOCITY_NAMES[1][: len(wanted)])}), each once; got {', '.join(names)}")
    velocity = None
    for group in _VELOCITY_NAMES:
        present = [n for n in group[: len(wanted)] if n in names]
        if present and len(present) != len(wanted):
            raise ValueError(f"points file {path!r}: velocities need all of {', '.join(group[: len(wanted)])}, got "
                             f"{', '.join(present)}")
        if present:
            velocity = [names.index(n) for n in group[: len(wanted)]]
    return [names.index(n) for n in wanted], velocity


def read_points(path, dim: int | None = None, spacing: float | None = None) -> FluidPoints:
    """The particles in a ``.csv`` or ``.npy`` file (formats in the module docstring) as :class:`FluidPoints`.

    Args:
        path: the file.
        dim: 2 or 3, or None to take it from the file (a header's ``z``, or the column count: 2 or 4 columns are
            2D, 3 or 6 3D).
        spacing: the spacing each particle stands for [m], or None (estimated, :meth:`FluidPoints.resolved_spacing`).

    Raises:
        ValueError: naming the file: missing, another suffix, unreadable, a column count or header that fits no
        layout, or non-finite values.
    """
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in POINT_SUFFIXES:
        raise ValueError(f"points file {path!r}: must end in one of {', '.join(POINT_SUFFIXES)}, got "
                         f"{suffix or 'no suffix'!r}")
    if not os.path.isfile(path):
        raise ValueError(f"points file {path!r} does not exist" + (" (it is a folder)" if os.path.isdir(path) else ""))
    if dim is not None and dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    position_columns = velocity_columns = names = None
    try:
        if suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        else:
            with open(path, encoding="utf-8-sig") as f:  # (a spreadsheet's byte-order mark dropped)
                first = f.readline()
                names = _header(first)
                commented = first.lstrip("\ufeff").startswith("#")  # a "# x,y,z" header: a comment to loadtxt
                f.seek(0)
                with warnings.catch_warnings():  # no rows: said below
                    warnings.simplefilter("ignore", UserWarning)
                    data = np.loadtxt(f, delimiter=",", ndmin=2, comments="#",
                                      skiprows=1 if names is not None and not commented else 0)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"points file {path!r} cannot be read as {suffix[1:].upper()}: {exc}") from None
    if names is not None:
        position_columns, velocity_columns = _columns(names, path, dim)
    data = np.asarray(data)
    if data.size == 0:
        raise ValueError(f"points file {path!r} holds no particles")
    if data.dtype.kind not in "iuf" or data.ndim != 2:
        raise ValueError(f"points file {path!r}: needs an (n, columns) array of numbers, got shape {data.shape} of "
                         f"{data.dtype}")
    if position_columns is None:
        layouts = {2: (2, None), 4: (2, 2), 3: (3, None), 6: (3, 3)}
        columns = data.shape[1]
        if columns not in layouts or (dim is not None and layouts[columns][0] != dim):
            fits = [c for c, (d, _) in layouts.items() if dim is None or d == dim]
            need = " or ".join(map(str, sorted(fits)))
            raise ValueError(f"points file {path!r}: has {columns} columns; positions [and velocities] of "
                             f"{'2 or 3' if dim is None else dim} dimensions need {need}")
        d = layouts[columns][0]
        position_columns = list(range(d))
        velocity_columns = list(range(d, 2 * d)) if layouts[columns][1] else None
    velocities = None if velocity_columns is None else data[:, velocity_columns]
    return FluidPoints(data[:, position_columns], velocities, spacing=spacing, source=f"points file {path!r}")
