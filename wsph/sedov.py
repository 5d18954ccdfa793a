"""The Sedov-Taylor point explosion: the self-similar solution, computed from its ODEs.

Energy E released at the origin of a cold uniform gas of density rho0 drives a
strong shock at ``R(t) = xi0 (E t^2 / rho0)^(1/(j+2))`` (j = 1, 2, 3: planar,
cylindrical, spherical; Sedov 1959, Taylor 1950).  With ``lambda = r/R``,
``delta = 2/(j+2)``, ``u = R' U``, ``rho = rho0 G``, ``p = rho0 R'^2 P``, the
Euler equations become (derived from mass, momentum and entropy conservation)::

    (U - lambda) G' + G U' = -(j - 1) G U / lambda
    delta (U - lambda) U' + delta P'/G = -(delta - 1) U
    -gamma delta (U - lambda) G'/G + delta (U - lambda) P'/P = -2 (delta - 1)

integrated inward from the strong-shock jump ``G = (gamma+1)/(gamma-1)``,
``U = P = 2/(gamma+1)`` at lambda = 1.  Energy conservation,
``E = rho0 delta^2 s_j I R^(j+2) / t^2`` with ``I = int_0^1 (G U^2/2 + P/(gamma-1)) lambda^(j-1)``
and ``s_j = 2, 2 pi, 4 pi``, gives ``xi0 = (delta^2 s_j I)^(-1/(j+2))``.
Checks: xi0 = 1.15167 (3D, gamma 5/3), 1.03278 (3D, 1.4), 1.15379 (2D, 5/3),
1.00402 (2D, 1.4) (Kamm & Timmes 2007).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["SedovSolution", "solve"]

_SHELL = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


def _rhs(lam, y, j, gamma, delta):
    g, u, p = y
    a = np.array([
        [u - lam, g, 0.0],
        [0.0, delta * (u - lam), delta / g],
        [-gamma * delta * (u - lam) / g, 0.0, delta * (u - lam) / p],
    ])
    b = np.array([-(j - 1) * g * u / lam, -(delta - 1) * u, -2.0 * (delta - 1)])
    return np.linalg.solve(a, b)


@dataclass(frozen=True)
class SedovSolution:
    """Tabulated similarity profiles G(lambda), U(lambda), P(lambda) and the constant xi0."""

    dim: int
    gamma: float
    xi0: float
    lam: np.ndarray
    G: np.ndarray
    U: np.ndarray
    P: np.ndarray

    def shock_radius(self, energy: float, t: float, rho0: float = 1.0) -> float:
        """R(t) [m] for energy ``energy`` [J (per unit length/area in 2D/1D)]."""
        return self.xi0 * (energy * t * t / rho0) ** (1.0 / (self.dim + 2))

    def density(self, r, energy: float, t: float, rho0: float = 1.0) -> np.ndarray:
        """Density at radii ``r`` (rho0 outside the shock)."""
        lam = np.asarray(r, dtype=np.float64) / self.shock_radius(energy, t, rho0)
        inside = np.interp(lam, self.lam, self.G)
        return rho0 * np.where(lam <= 1.0, inside, 1.0)

    @property
    def peak_density_ratio(self) -> float:
        """(gamma + 1)/(gamma - 1): the density just behind the shock over rho0."""
        return (self.gamma + 1.0) / (self.gamma - 1.0)


@lru_cache(maxsize=None)
def solve(dim: int, gamma: float, steps: int = 20000) -> SedovSolution:
    """Integrate the similarity equations for dimension ``dim`` (1, 2, 3) and ``gamma`` (> 1)."""
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    if not (math.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma!r}")
    delta = 2.0 / (dim + 2)
    y = np.array([(gamma + 1) / (gamma - 1), 2 / (gamma + 1), 2 / (gamma + 1)])
    lam = 1.0
    stop = 1e-4
    h = -(1.0 - stop) / steps
    lams, ys = [lam], [y.copy()]
    for _ in range(steps):  # classical RK4 inward from the shock
        k1 = _rhs(lam, y, dim, gamma, delta)
        k2 = _rhs(lam + 0.5 * h, y + 0.5 * h * k1, dim, gamma, delta)
        k3 = _rhs(lam + 0.5 * h, y + 0.5 * h * k2, dim, gamma, delta)
        k4 = _rhs(lam + h, y + h * k3, dim, gamma, delta)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[0] = max(y[0], 1e-300)
        lam += h
        lams.append(lam)
        ys.append(y.copy())
    lam_arr = np.array(lams[::-1])
    g, u, p = np.array(ys[::-1]).T
    integrand = (0.5 * g * u * u + p / (gamma - 1)) * lam_arr ** (dim - 1)
    integral = float(np.trapezoid(integrand, lam_arr))
    xi0 = (delta * delta * _SHELL[dim] * integral) ** (-1.0 / (dim + 2))
    return SedovSolution(dim, float(gamma), xi0, lam_arr, g, u, p)
