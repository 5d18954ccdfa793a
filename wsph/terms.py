"""Pair and per-particle physics terms of the SPH equations, one ``@wp.func`` each.

Notation: ``a`` the particle being updated, ``b`` a neighbour, ``r_ab = r_a - r_b``,
``v_ab = v_a - v_b``, ``w = v_ab . r_ab / |r_ab|`` (negative when approaching),
``F_ab(h) = dW/dr(|r_ab|, h)`` (<= 0) so that ``grad_a W_ab = F_ab r_ab/|r_ab|``.
"""

from __future__ import annotations

import warp as wp


@wp.func
def dw_dh(w: float, dwdr: float, r: float, h: float, dim: float) -> float:
    """dW/dh [1/m^(d+1)] of ``W = sigma/h^d f(r/h)``: ``-(d W + r dW/dr) / h``."""
    return -(dim * w + r * dwdr) / h


@wp.func
def viscous_pressure(rho: float, v_sig: float, w: float) -> float:
    """Artificial-viscosity pressure of particle a for one pair [Pa] (Monaghan 1997; Price et al. 2018, eq. 40).

    ``q_a = -1/2 rho_a v_sig,a w`` for approaching pairs (w < 0), else 0, with
    ``v_sig,a = alpha_a c_a + beta |w|``. It enters the momentum and energy
    equations exactly like the pressure, which keeps both conserved.
    """
    if w < 0.0:
        return -0.5 * rho * v_sig * w
    return 0.0


@wp.func
def viscous_signal_velocity(alpha: float, c: float, beta: float, w: float) -> float:
    """``v_sig = alpha c + beta |w|`` [m/s] for approaching pairs, ``alpha c`` otherwise."""
    return alpha * c + beta * wp.max(-w, 0.0)


@wp.func
def conductivity_signal_velocity(p_a: float, p_b: float, rho_a: float, rho_b: float) -> float:
    """Signal velocity of artificial conductivity, ``sqrt(|P_a - P_b| / rho_ab)`` [m/s] (Price 2008, JCP 227)."""
    return wp.sqrt(wp.abs(p_a - p_b) / (0.5 * (rho_a + rho_b)))


@wp.func
def balsara(div_v: float, curl_v: float, c: float, ell: float) -> float:
    """Balsara (1995) limiter ``|div v| / (|div v| + |curl v| + 1e-4 c/ell)``, in [0, 1]."""
    return wp.abs(div_v) / (wp.abs(div_v) + curl_v + 1.0e-4 * c / ell)


@wp.func
def morris_monaghan_alpha(
    alpha: float, div_v: float, c: float, ell: float, alpha_min: float, alpha_max: float, dt: float
) -> float:
    """Advance the viscosity parameter by ``dt`` (Morris & Monaghan 1997).

    ``d alpha/dt = -(alpha - alpha_min)/tau + max(-div v, 0) (alpha_max - alpha)``,
    ``tau = ell / (0.1 c)``; integrated implicitly in the decay, so any dt is stable.
    """
    source = wp.max(-div_v, 0.0) * (alpha_max - alpha)
    inv_tau = 0.1 * c / ell
    new_alpha = (alpha + dt * (source + alpha_min * inv_tau)) / (1.0 + dt * inv_tau)
    return wp.clamp(new_alpha, alpha_min, alpha_max)
