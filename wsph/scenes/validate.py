"""Argument checks shared by the scenes: each error names the parameter and the allowed range."""

from __future__ import annotations

import math

__all__ = ["check_count", "check_positive"]


def check_count(name: str, value, minimum: int) -> None:
    """``value`` must be an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def check_positive(scene, *names: str) -> None:
    """Each named attribute of ``scene`` must be a positive finite number (None is allowed for optional ones)."""
    for name in names:
        value = getattr(scene, name)
        if value is None:
            continue
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
