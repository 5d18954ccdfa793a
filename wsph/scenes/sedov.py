"""The Sedov-Taylor blast in 2D or 3D, scored against the self-similar solution.

Energy E is deposited at the origin (kernel-weighted over the particles within
one support of it) in a uniform, cold (P0 = 1e-5) gas of density 1 on a lattice
filling the periodic box [-0.5, 0.5]^d.  Reference: :mod:`wsph.sedov`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import eos as _eos
from .. import kernels as _kernels
from ..sedov import solve
from ..solver import SolverConfig
from ..state import ParticleState
from .validate import check_count, check_positive

BACKGROUND_PRESSURE = 1e-5


@dataclass(frozen=True)
class Sedov:
    """A point explosion in a uniform gas (2D or 3D).

    Attributes:
        dim: 2 or 3.
        particles: approximate number of particles (a lattice of round(particles^(1/dim)) per side).
        gamma: adiabatic index.
        energy: blast energy [J] (per unit length in 2D).
        t_end: end time [s].
        kernel, h_factor, switch, conductivity, alpha: solver choices.
        mu: mean molecular weight for the temperature written to USD.
    """

    dim: int = 2
    particles: int = 10000
    gamma: float = 5.0 / 3.0
    energy: float = 1.0
    t_end: float = 0.1
    courant: float = 0.3
    kernel: str = "cubic_spline"
    h_factor: float | None = None
    alpha: float = 1.0
    switch: str = "none"
    conductivity: float = 1.0
    mu: float = 0.5

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3 for the sedov scene, got {self.dim!r}")
        check_count("particles", self.particles, 64)
        check_positive(self, "energy", "t_end", "mu")
        self.config()
        if self.reference().shock_radius(self.energy, self.t_end) > 0.45:
            raise ValueError("the shock would reach the box edge (R > 0.45) by t_end: lower t_end or energy")

    @property
    def per_side(self) -> int:
        return max(4, int(round(self.particles ** (1.0 / self.dim))))

    def config(self) -> SolverConfig:
        return SolverConfig(
            courant=self.courant,
            dim=self.dim, eos=_eos.ideal_gas(self.gamma), kernel=self.kernel, h_factor=self.h_factor,
            alpha=self.alpha, switch=self.switch, conductivity=self.conductivity, balsara=False,
            box_lo=(-0.5,) * self.dim, box_hi=(0.5,) * self.dim, periodic=(True,) * self.dim,
        )

    def reference(self):
        return solve(self.dim, self.gamma)

    def build(self, device=None):
        cfg = self.config()
        n = self.per_side
        dx = 1.0 / n
        axes = [(np.arange(n) + 0.5) * dx - 0.5] * self.dim
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.dim)
        x = np.zeros((grid.shape[0], 3))
        x[:, : self.dim] = grid
        m = np.full(grid.shape[0], dx**self.dim)
        rho = np.ones_like(m)
        h = cfg.smoothing_length(m, rho)
        r = np.linalg.norm(grid, axis=1)
        w = _kernels.evaluate(cfg.kernel, r, float(h[0]), self.dim).astype(np.float64)
        u = BACKGROUND_PRESSURE / ((self.gamma - 1.0) * rho) + self.energy * w / np.sum(m * w)
        state = ParticleState.for_config(cfg, x, np.zeros_like(x), m, rho, internal_energy=u, device=device)
        return cfg, state

    def score(self, state, t) -> dict:
        """Shock radius and peak density against the exact values.

        The radius is the peak of the density binned in rings (shells) one lattice spacing wide, located
        to a fraction of a bin by the vertex of the parabola through the largest bin and its neighbours.
        """
        x = state.numpy("x")[:, : self.dim].astype(np.float64)
        r = np.linalg.norm(x, axis=1)
        rho = state.numpy("rho").astype(np.float64)
        width = 1.0 / self.per_side
        bins = np.arange(0.0, 0.5 + width, width)
        idx = np.digitize(r, bins) - 1
        counts = np.bincount(idx, minlength=len(bins))
        sums = np.bincount(idx, weights=rho, minlength=len(bins))
        binned = np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)
        k = int(np.argmax(binned))
        ref = self.reference()
        radius = 0.5 * (bins[k] + bins[k + 1])
        if 0 < k < len(bins) - 1:
            y0, y1, y2 = binned[k - 1], binned[k], binned[k + 1]
            curvature = y0 - 2.0 * y1 + y2
            if curvature < 0.0:
                radius += 0.5 * (y0 - y2) / curvature * width
        exact = ref.shock_radius(self.energy, t)
        return {
            "shock_radius_error": float(radius / exact - 1.0),
            "peak_density_fraction": float(binned[k] / ref.peak_density_ratio),
        }
