"""The scene registry: each scene builds its particles and solver configuration and scores a run.

A scene is a frozen dataclass with ``build(device) -> (SolverConfig, ParticleState)``,
``score(state, t) -> dict`` against its reference, ``t_end`` and ``particles``, and
optionally ``monitor(state, t)``, called after every step to record what the score needs;
its configuration declares exactly the physics it models, and nothing else is
compiled or run.
"""

from __future__ import annotations

from .dam_break import DamBreak
from .hydrostatic import Hydrostatic
from .sedov import Sedov
from .shock_tube import ShockTube

__all__ = ["names", "get", "DEFAULT"]

_REGISTRY = {
    "dam-break": DamBreak,
    "hydrostatic": Hydrostatic,
    "shock-tube": ShockTube,
    "sedov": Sedov,
}
DEFAULT = "dam-break"


def names() -> list[str]:
    """The registered scene names."""
    return list(_REGISTRY)


def get(name: str):
    """The scene class called ``name``; ``ValueError`` listing the names otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"scene must be one of {', '.join(_REGISTRY)}; got {name!r}") from None
