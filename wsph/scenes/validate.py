"""Argument checks shared by the scenes: each error names the parameter and the allowed range."""

from __future__ import annotations

import math

import numpy as np

from .. import kernels as _kernels
from ..solver import RANGES, check_setting

__all__ = ["check_count", "check_positive", "check_flags", "check_solver_options", "check_liquid_options", "Floats",
           "Boxes", "Paths", "Path", "parse_floats", "parse_box"]

# annotations of scene fields that the command line parses: ``Floats`` from "a,b[,c]", ``Boxes`` from repeated
# "x0,y0[,z0]:x1,y1[,z1]" options (a tuple of (lo, hi) corner pairs), ``Paths`` from repeated FILE options (a tuple
# of paths), ``Path`` from one FILE option
Floats = tuple
Boxes = tuple
Paths = tuple
Path = str


def parse_floats(text: str, name: str) -> tuple:
    """``"a,b[,c]"`` -> a tuple of 2 or 3 finite floats; ``ValueError`` naming ``name`` otherwise."""
    try:
        values = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        values = ()
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} expects 2 or 3 comma-separated numbers (x,y[,z]), got {text!r}")
    return values


def parse_box(text: str, name: str) -> tuple:
    """``"x0,y0[,z0]:x1,y1[,z1]"`` -> ((lo), (hi)) with hi > lo on every axis."""
    lo_text, sep, hi_text = str(text).partition(":")
    if not sep:
        raise ValueError(f"{name} expects x0,y0[,z0]:x1,y1[,z1] (two corners), got {text!r}")
    lo, hi = parse_floats(lo_text, name), parse_floats(hi_text, name)
    if len(lo) != len(hi) or not all(b > a for a, b in zip(lo, hi, strict=True)):
        raise ValueError(f"{name} expects two corners of as many coordinates with x1 > x0, y1 > y0 (, z1 > z0), "
                         f"got {text!r}")
    return lo, hi


def check_count(name: str, value, minimum: int) -> None:
    """``value`` must be an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def check_positive(scene, *names: str) -> None:
    """Each named attribute of ``scene`` must be a positive finite number, not a bool (None is allowed for optional
    ones)."""
    for name in names:
        value = getattr(scene, name)
        if value is None:
            continue
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")


def check_flags(scene, *names: str) -> None:
    """``ValueError`` naming the first of the scene's options ``names`` that is not true or false."""
    for name in names:
        value = getattr(scene, name)
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be true or false, got {value!r}")


def check_liquid_options(scene) -> None:
    """A liquid scene's own options (``t_end`` > 0, ``settle_time`` >= 0, the positive ``rho0``, ``g`` and
    ``c0_factor``) and its solver settings (:func:`check_solver_options`)."""
    check_positive(scene, "t_end", "rho0", "g", "c0_factor")
    settle = scene.settle_time
    if isinstance(settle, bool) or not isinstance(settle, (int, float)) or not (math.isfinite(settle) and settle >= 0):
        raise ValueError(f"settle_time must be >= 0 [s], got {settle!r}")
    check_solver_options(scene)


def check_solver_options(scene) -> None:
    """The solver settings a scene takes as options (``kernel``, and ``courant``, ``h_factor``, ``alpha``,
    ``delta`` where it has them) in :class:`~wsph.solver.SolverConfig`'s ranges, before the scene sizes anything
    from them."""
    if hasattr(scene, "kernel"):
        _kernels.get(scene.kernel)
    for name in RANGES:
        value = getattr(scene, name, None)
        if value is not None:
            check_setting(name, value)
