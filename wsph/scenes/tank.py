"""Shared geometry of the liquid scenes: lattices of fluid particles and layers of wall particles."""

from __future__ import annotations

import math

import numpy as np

from .. import kernels as _kernels

__all__ = ["lattice", "wall_layers", "layers_for", "pad3", "wall_thickness", "hydrostatic_density"]


def lattice(lo, hi, dx) -> np.ndarray:
    """Cell-centred lattice points of spacing ``dx`` filling the box [lo, hi] (any dimension)."""
    axes = [(np.arange(int(round((b - a) / dx))) + 0.5) * dx + a for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(lo))


def wall_layers(lo, hi, dx, layers, open_top=True) -> np.ndarray:
    """Wall particles in ``layers`` lattice layers outside the box [lo, hi] (axis 1 is up).

    The walls cover every face but, with ``open_top``, the top (max of axis 1); the box interior is
    left free for the fluid.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    pad = layers * dx
    outer_lo = lo - pad
    outer_hi = hi + pad
    if open_top:
        outer_hi[1] = hi[1]
    pts = lattice(outer_lo, outer_hi, dx)
    inside = np.all((pts > lo) & (pts < hi), axis=1)
    return pts[~inside]


def layers_for(support_radius: float, dx: float) -> int:
    """Wall layers needed so a fluid particle at the wall sees a full kernel support of wall."""
    return int(math.ceil(support_radius / dx - 1e-9))


def pad3(points) -> np.ndarray:
    out = np.zeros((points.shape[0], 3))
    out[:, : points.shape[1]] = points
    return out


def wall_thickness(kernel: str, h_factor: float | None, dx: float) -> float:
    """Thickness [m] of the wall-particle layers for a kernel at spacing ``dx``: what a closed tank's
    walls occupy outside its inner faces (a particle beyond them has escaped)."""
    k = _kernels.get(kernel)  # ValueError naming the kernels for an unknown one
    hf = k.default_h_factor if h_factor is None else h_factor
    return layers_for(k.support * hf * dx, dx) * dx


def hydrostatic_density(eos, depth, g: float) -> np.ndarray:
    """Hydrostatic density [kg/m^dim] of a Tait liquid ``depth`` [m] below its surface under gravity ``g``.

    ``rho0 (1 + rho0 g depth / B)^(1/gamma)``, the density at pressure rho0 g depth. A lattice particle
    of cell volume dx^dim then gets the mass ``rho dx^dim``, so that its volume m/rho is its cell.
    """
    b = eos.rho0 * eos.c0**2 / eos.gamma
    return eos.rho0 * (1.0 + eos.rho0 * g * np.asarray(depth, dtype=np.float64) / b) ** (1.0 / eos.gamma)
