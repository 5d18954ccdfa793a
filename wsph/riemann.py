"""Exact solution of the Riemann problem of the 1D Euler equations for an ideal gas.

Toro, *Riemann Solvers and Numerical Methods for Fluid Dynamics*, 3rd ed.
(2009), chapter 4: the pressure function (4.5)-(4.8) solved for p* by a
safeguarded Newton iteration, the star-region densities (4.50)-(4.60), the
sampling of section 4.5, and the vacuum cases of section 4.6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["State", "RiemannSolution", "solve"]


@dataclass(frozen=True)
class State:
    """A uniform gas state: density [kg/m], velocity [m/s], pressure [Pa]."""

    rho: float
    u: float
    p: float

    def __str__(self) -> str:
        return f"{self.rho:g},{self.u:g},{self.p:g}"


def _check(name, s: State, allow_vacuum=False):
    for field, value in (("rho", s.rho), ("u", s.u), ("p", s.p)):
        if not math.isfinite(value):
            raise ValueError(f"{name}.{field} must be finite, got {value!r}")
    if s.rho <= 0.0 or s.p <= 0.0:
        raise ValueError(f"{name} density and pressure must be positive, got rho={s.rho!r}, p={s.p!r}")


@dataclass(frozen=True)
class RiemannSolution:
    """The exact self-similar solution; sample it with :meth:`sample` at x/t.

    Attributes:
        p_star, u_star: pressure and velocity of the star region (0 and NaN with vacuum).
        rho_star_left, rho_star_right: densities left and right of the contact.
        vacuum: True when the initial states generate a vacuum.
    """

    left: State
    right: State
    gamma: float
    p_star: float
    u_star: float
    rho_star_left: float
    rho_star_right: float
    vacuum: bool

    @property
    def wave_speeds(self) -> dict:
        """Speeds of the wave fronts [m/s]: the fastest left- and right-going ones bound the fan."""
        g, L, R = self.gamma, self.left, self.right
        cl, cr = math.sqrt(g * L.p / L.rho), math.sqrt(g * R.p / R.rho)
        if self.vacuum:
            return {"left_head": L.u - cl, "left_tail": L.u + 2 * cl / (g - 1),
                    "right_tail": R.u - 2 * cr / (g - 1), "right_head": R.u + cr}
        out = {"contact": self.u_star}
        if self.p_star > L.p:
            out["left_shock"] = L.u - cl * math.sqrt((g + 1) / (2 * g) * self.p_star / L.p + (g - 1) / (2 * g))
        else:
            out["left_head"] = L.u - cl
            out["left_tail"] = self.u_star - cl * (self.p_star / L.p) ** ((g - 1) / (2 * g))
        if self.p_star > R.p:
            out["right_shock"] = R.u + cr * math.sqrt((g + 1) / (2 * g) * self.p_star / R.p + (g - 1) / (2 * g))
        else:
            out["right_head"] = R.u + cr
            out["right_tail"] = self.u_star + cr * (self.p_star / R.p) ** ((g - 1) / (2 * g))
        return out

    def max_speed(self) -> float:
        """The largest ``|speed|`` of any wave front [m/s]."""
        return max(abs(s) for s in self.wave_speeds.values())

    def sample(self, xi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Density, velocity and pressure at similarity coordinates ``xi = (x - x0) / t``."""
        xi = np.asarray(xi, dtype=np.float64)
        g, L, R = self.gamma, self.left, self.right
        rho = np.empty_like(xi)
        u = np.empty_like(xi)
        p = np.empty_like(xi)
        split = xi <= (self.u_star if not self.vacuum else 0.5 * (self.wave_speeds["left_tail"]
                                                                    + self.wave_speeds["right_tail"]))
        for side, mask, sign in ((L, split, -1.0), (R, ~split, 1.0)):
            c = math.sqrt(g * side.p / side.rho)
            s = xi[mask]
            r_out = np.full(s.shape, side.rho, dtype=np.float64)
            u_out = np.full(s.shape, side.u, dtype=np.float64)
            p_out = np.full(s.shape, side.p, dtype=np.float64)
            # rarefaction fan: the Riemann invariant 2c/(g-1) - sign*u is carried from the undisturbed side
            fan_u = 2.0 / (g + 1) * (-sign * c + 0.5 * (g - 1) * side.u + s)
            fan_c = 2.0 / (g + 1) * c - sign * (g - 1) / (g + 1) * (side.u - s)
            if self.vacuum:
                head = side.u + sign * c
                tail = side.u - sign * 2 * c / (g - 1)
                in_fan = (sign * (s - head) <= 0) & (sign * (s - tail) > 0)
                in_vac = sign * (s - tail) <= 0
                star_rho = star_p = 0.0
                in_star = in_vac
                star_u = np.nan
            else:
                star_rho = self.rho_star_left if sign < 0 else self.rho_star_right
                star_p, star_u = self.p_star, self.u_star
                if self.p_star > side.p:  # shock
                    speed = side.u + sign * c * math.sqrt((g + 1) / (2 * g) * self.p_star / side.p + (g - 1) / (2 * g))
                    in_star = sign * (s - speed) < 0
                    in_fan = np.zeros_like(in_star)
                else:
                    head = side.u + sign * c
                    tail = self.u_star + sign * c * (self.p_star / side.p) ** ((g - 1) / (2 * g))
                    in_star = sign * (s - tail) <= 0
                    in_fan = (~in_star) & (sign * (s - head) < 0)
            r_out[in_star] = star_rho
            u_out[in_star] = star_u
            p_out[in_star] = star_p
            fc = np.maximum(fan_c[in_fan], 0.0)
            r_out[in_fan] = side.rho * (fc / c) ** (2 / (g - 1))
            u_out[in_fan] = fan_u[in_fan]
            p_out[in_fan] = side.p * (fc / c) ** (2 * g / (g - 1))
            rho[mask], u[mask], p[mask] = r_out, u_out, p_out
        return rho, u, p


def _pressure_function(p, s: State, gamma):
    """Toro (4.6)-(4.7): f_K(p) and its derivative."""
    c = math.sqrt(gamma * s.p / s.rho)
    if p > s.p:
        a = 2.0 / ((gamma + 1) * s.rho)
        b = (gamma - 1) / (gamma + 1) * s.p
        q = math.sqrt(a / (p + b))
        return (p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (b + p))
    ratio = p / s.p
    f = 2.0 * c / (gamma - 1) * (ratio ** ((gamma - 1) / (2 * gamma)) - 1.0)
    df = 1.0 / (s.rho * c) * ratio ** (-(gamma + 1) / (2 * gamma))
    return f, df


def solve(left: State, right: State, gamma: float) -> RiemannSolution:
    """Solve the Riemann problem between ``left`` and ``right`` (interface at x = 0) for ``gamma``."""
    if not (math.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma!r}")
    _check("left", left)
    _check("right", right)
    cl = math.sqrt(gamma * left.p / left.rho)
    cr = math.sqrt(gamma * right.p / right.rho)
    du = right.u - left.u
    if 2.0 / (gamma - 1) * (cl + cr) <= du:
        return RiemannSolution(left, right, gamma, 0.0, math.nan, 0.0, 0.0, True)

    def f(p):
        fl, dfl = _pressure_function(p, left, gamma)
        fr, dfr = _pressure_function(p, right, gamma)
        return fl + fr + du, dfl + dfr

    # f is monotone increasing in p: bracket the root, then Newton safeguarded by bisection
    lo, hi = 0.0, max(left.p, right.p)
    while f(hi)[0] < 0.0:
        hi *= 2.0
    # two-rarefaction guess (Toro 4.46), exact for two rarefactions
    z = (gamma - 1) / (2 * gamma)
    guess = ((cl + cr - 0.5 * (gamma - 1) * du) / (cl / left.p**z + cr / right.p**z)) ** (1 / z)
    p = min(max(guess, 1e-300), hi)
    for _ in range(200):
        val, der = f(p)
        if val > 0.0:
            hi = p
        else:
            lo = p
        step = p - val / der
        p_new = step if lo < step < hi else 0.5 * (lo + hi)
        if abs(p_new - p) <= 1e-14 * max(p, 1e-300) or hi - lo <= 1e-15 * hi:
            p = p_new
            break
        p = p_new
    fl, _ = _pressure_function(p, left, gamma)
    fr, _ = _pressure_function(p, right, gamma)
    u_star = 0.5 * (left.u + right.u) + 0.5 * (fr - fl)

    def star_density(s: State):
        if p > s.p:
            ratio = p / s.p
            k = (gamma - 1) / (gamma + 1)
            return s.rho * (ratio + k) / (k * ratio + 1.0)
        return s.rho * (p / s.p) ** (1.0 / gamma)

    return RiemannSolution(left, right, gamma, p, u_star, star_density(left), star_density(right), False)
