"""The scene registry: each scene builds its particles and solver configuration and scores a run.

A scene is a frozen dataclass with ``build(device) -> (SolverConfig, ParticleState)``,
``score(state, t) -> dict`` against its reference, ``t_end`` and ``particles``, and
optionally ``monitor(state, t)``, called after every step to record what the score needs;
its configuration declares exactly the physics it models, and nothing else is
compiled or run.
"""

from __future__ import annotations

import dataclasses

from .dam_break import DamBreak
from .gresho import Gresho
from .hydrostatic import Hydrostatic
from .kelvin_helmholtz import KelvinHelmholtz
from .sedov import Sedov
from .shock_tube import ShockTube, parse_state
from .taylor_green import TaylorGreen
from .usd_scene import USD_SUFFIXES, UsdScene
from .validate import parse_box, parse_floats

__all__ = ["names", "get", "DEFAULT", "parse_value", "fields", "from_parameters", "DamBreak", "Hydrostatic",
           "ShockTube", "Sedov", "Gresho", "KelvinHelmholtz", "TaylorGreen", "UsdScene"]

_REGISTRY = {
    "dam-break": DamBreak,
    "hydrostatic": Hydrostatic,
    "shock-tube": ShockTube,
    "sedov": Sedov,
    "gresho": Gresho,
    "kelvin-helmholtz": KelvinHelmholtz,
    "taylor-green": TaylorGreen,
}
DEFAULT = "dam-break"


def names() -> list[str]:
    """The registered scene names."""
    return list(_REGISTRY)


def get(name: str):
    """The scene class called ``name`` (:class:`UsdScene` for a USD file's path); ``ValueError`` listing the names
    otherwise."""
    if str(name).lower().endswith(USD_SUFFIXES):
        return UsdScene
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"scene must be one of {', '.join(_REGISTRY)}; got {name!r}") from None


def fields(cls) -> list:
    """The dataclass fields of a scene that are its options (a USD scene's ``path`` is its name)."""
    return [f for f in dataclasses.fields(cls) if f.init and f.name != "path"]


def parse_value(type_name: str, text: str, name: str):
    """Convert ``text`` to a scene parameter annotated ``type_name`` ("int", "float | None", "State", ...).

    Raises ``ValueError`` naming ``name`` (the option or parameter).
    """
    text = str(text)
    if "None" in type_name and text == "None":
        return None
    if type_name == "State":
        return parse_state(text, name)
    if type_name.startswith("Floats"):
        return parse_floats(text, name)
    if type_name.startswith("Boxes"):  # "box;box;..."
        return tuple(parse_box(part, name) for part in text.split(";") if part)
    try:
        if type_name.startswith("int"):
            return int(text)
        if type_name.startswith("float"):
            return float(text)
        if type_name == "bool":
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return text.lower() in ("true", "1", "yes")
    except ValueError:
        raise ValueError(f"{name} expects {type_name.split()[0]}, got {text!r}") from None
    return text


def from_parameters(name: str, parameters: dict):
    """Rebuild scene ``name`` from the parameters a run recorded (strings or values)."""
    cls = get(name)
    kwargs = {}
    for f in fields(cls):
        if f.name in parameters:
            value = parameters[f.name]
            kwargs[f.name] = parse_value(str(f.type), value, f.name) if isinstance(value, str) else value
    return cls(**kwargs)
