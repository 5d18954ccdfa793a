"""Equations of state as pure Warp functions, chosen in Python.

Every EOS offers ``pressure(rho, u, p: EosParams) -> P`` [Pa] and
``sound_speed(rho, u, P, p: EosParams) -> c`` [m/s] as ``@wp.func``s, plus the
flag ``has_energy``: whether the specific internal energy u [J/kg] is a state
variable whose evolution (the energy equation) must be integrated.

* ideal gas (the seed):  ``P = (gamma - 1) rho u``,  ``c = sqrt(gamma P / rho)``,
  with ``gamma = (f + 2) / f`` from ``f`` degrees of freedom (f = 3: a monatomic
  gas such as He or ionised hydrogen, gamma = 5/3);
* isothermal:  ``P = c_s^2 rho``, no energy equation;
* Tait (Monaghan 1994; Batchelor 1967):  ``P = B ((rho/rho0)^gamma - 1)``,
  ``B = rho0 c0^2 / gamma``, no energy equation;
* linear:  ``P = c0^2 (rho - rho0)``, no energy equation.

Temperature follows from u through the mean molecular weight mu (the seed:
``e = k_B T / (mu m_H)`` per degree of freedom pair), ``T = (gamma - 1) mu m_H u / k_B``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import warp as wp

__all__ = [
    "EosParams",
    "EquationOfState",
    "ideal_gas",
    "isothermal",
    "tait",
    "linear",
    "gamma_from_dof",
    "temperature",
    "K_B",
    "M_H",
]

K_B = 1.380649e-23  # Boltzmann constant [J/K] (SI 2019, exact)
M_H = 1.6735575e-27  # mass of the hydrogen atom [kg] (CODATA 2018)


@wp.struct
class EosParams:
    """Constants of an EOS (unused fields are ignored).

    Attributes:
        gamma: adiabatic index (ideal gas) or Tait exponent [-].
        c0: sound speed [m/s] (isothermal, Tait, linear).
        rho0: reference density [kg/m^dim] (Tait, linear).
    """

    gamma: float
    c0: float
    rho0: float


@wp.func
def _ideal_pressure(rho: float, u: float, p: EosParams) -> float:
    return (p.gamma - 1.0) * rho * u


@wp.func
def _ideal_sound_speed(rho: float, u: float, pressure: float, p: EosParams) -> float:
    return wp.sqrt(wp.max(p.gamma * pressure / rho, 0.0))


@wp.func
def _isothermal_pressure(rho: float, u: float, p: EosParams) -> float:
    return p.c0 * p.c0 * rho


@wp.func
def _constant_sound_speed(rho: float, u: float, pressure: float, p: EosParams) -> float:
    return p.c0


@wp.func
def _tait_pressure(rho: float, u: float, p: EosParams) -> float:
    b = p.rho0 * p.c0 * p.c0 / p.gamma
    return b * (wp.pow(rho / p.rho0, p.gamma) - 1.0)


@wp.func
def _tait_sound_speed(rho: float, u: float, pressure: float, p: EosParams) -> float:
    # c^2 = dP/drho = c0^2 (rho/rho0)^(gamma - 1)
    return p.c0 * wp.pow(rho / p.rho0, 0.5 * (p.gamma - 1.0))


@wp.func
def _linear_pressure(rho: float, u: float, p: EosParams) -> float:
    return p.c0 * p.c0 * (rho - p.rho0)


@wp.func
def _tait_density(pressure: float, p: EosParams) -> float:
    # inverse of the Tait EOS: rho = rho0 (1 + P/B)^(1/gamma), P clamped above -B
    b = p.rho0 * p.c0 * p.c0 / p.gamma
    return p.rho0 * wp.pow(wp.max(1.0 + pressure / b, 1.0e-6), 1.0 / p.gamma)


@wp.func
def _linear_density(pressure: float, p: EosParams) -> float:
    return p.rho0 + pressure / (p.c0 * p.c0)


@wp.func
def _isothermal_density(pressure: float, p: EosParams) -> float:
    return pressure / (p.c0 * p.c0)


# name -> (pressure, sound_speed, density from pressure or None), the funcs generated kernels capture
FUNCTIONS = {
    "ideal_gas": (_ideal_pressure, _ideal_sound_speed, None),
    "isothermal": (_isothermal_pressure, _constant_sound_speed, _isothermal_density),
    "tait": (_tait_pressure, _tait_sound_speed, _tait_density),
    "linear": (_linear_pressure, _constant_sound_speed, _linear_density),
}


@dataclass(frozen=True)
class EquationOfState:
    """An EOS: its Warp funcs, whether it needs the energy equation, and its constants."""

    name: str
    gamma: float
    c0: float
    rho0: float
    has_energy: bool

    @property
    def pressure(self):
        """``@wp.func (rho, u, EosParams) -> P``."""
        return FUNCTIONS[self.name][0]

    @property
    def sound_speed(self):
        """``@wp.func (rho, u, P, EosParams) -> c``."""
        return FUNCTIONS[self.name][1]

    @property
    def density(self):
        """``@wp.func (P, EosParams) -> rho`` for the barotropic EOSs (None for the ideal gas)."""
        return FUNCTIONS[self.name][2]

    def params(self) -> EosParams:
        p = EosParams()
        p.gamma = self.gamma
        p.c0 = self.c0
        p.rho0 = self.rho0
        return p

    def pressure_np(self, rho, u):
        """NumPy pressure [Pa], for set-up and reference solutions."""
        if self.name == "ideal_gas":
            return (self.gamma - 1.0) * rho * u
        if self.name == "isothermal":
            return self.c0**2 * rho
        if self.name == "tait":
            return self.rho0 * self.c0**2 / self.gamma * ((rho / self.rho0) ** self.gamma - 1.0)
        return self.c0**2 * (rho - self.rho0)


def _positive(name, value):
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return value


def gamma_from_dof(dof: float) -> float:
    """Adiabatic index ``gamma = (f + 2) / f`` of an ideal gas with ``f`` degrees of freedom (f > 0)."""
    return (_positive("dof", dof) + 2.0) / float(dof)


def ideal_gas(gamma: float | None = None, dof: float | None = None) -> EquationOfState:
    """Ideal gas, ``P = (gamma - 1) rho u``; give ``gamma`` (> 1) or the degrees of freedom ``dof``."""
    if gamma is None:
        gamma = gamma_from_dof(3.0 if dof is None else dof)
    elif dof is not None:
        raise ValueError("give gamma or dof, not both")
    gamma = float(gamma)
    if not (math.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma!r}")
    return EquationOfState("ideal_gas", gamma, 0.0, 0.0, True)


def isothermal(sound_speed: float) -> EquationOfState:
    """Isothermal gas, ``P = c_s^2 rho`` with ``c_s`` = ``sound_speed`` [m/s] (> 0)."""
    c = _positive("sound_speed", sound_speed)
    return EquationOfState("isothermal", 1.0, c, 0.0, False)


def tait(rho0: float, c0: float, gamma: float = 7.0) -> EquationOfState:
    """Tait liquid, ``P = B ((rho/rho0)^gamma - 1)``, ``B = rho0 c0^2 / gamma``."""
    gamma = _positive("gamma", gamma)
    return EquationOfState("tait", gamma, _positive("c0", c0), _positive("rho0", rho0), False)


def linear(rho0: float, c0: float) -> EquationOfState:
    """Linear weakly compressible liquid, ``P = c0^2 (rho - rho0)``."""
    return EquationOfState("linear", 1.0, _positive("c0", c0), _positive("rho0", rho0), False)


def temperature(u, gamma: float, mu: float):
    """Temperature [K] of an ideal gas from its specific internal energy ``u`` [J/kg].

    ``T = (gamma - 1) mu m_H u / k_B`` with the mean molecular weight ``mu`` (mean
    particle mass in units of m_H: 0.5 for fully ionised hydrogen, 4 for neutral
    helium, about 0.6 for ionised solar gas).
    """
    if not (math.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma!r}")
    _positive("mu", mu)
    return (gamma - 1.0) * mu * M_H * u / K_B
