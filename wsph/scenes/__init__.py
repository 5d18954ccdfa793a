"""The scene registry: each scene builds its particles and solver configuration and scores a run.

A scene is a frozen dataclass with ``build(device) -> (SolverConfig, ParticleState)``,
``score(state, t) -> dict`` against its reference, ``t_end`` and ``particles``, and
optionally ``monitor(state, t)``, called after every step to record what the score needs;
its configuration declares exactly the physics it models, and nothing else is
compiled or run.
"""

from __future__ import annotations

import dataclasses
import re

from .channel import Channel, Cylinder
from .dam_break import DamBreak
from .floating_body import FloatingBody
from .gresho import Gresho
from .hydrostatic import Hydrostatic
from .kelvin_helmholtz import KelvinHelmholtz
from .liquid import Liquid
from .sedov import Sedov
from .shock_tube import ShockTube, parse_state
from .taylor_green import TaylorGreen
from .usd_scene import USD_SUFFIXES, UsdScene
from .validate import parse_box, parse_floats
from .wave_tank import WaveTank

__all__ = ["names", "get", "DEFAULT", "parse_value", "fields", "from_parameters", "field_docs", "option_help",
           "option_metavar", "Channel", "Cylinder", "DamBreak", "Liquid", "Hydrostatic", "FloatingBody", "WaveTank",
           "ShockTube", "Sedov", "Gresho", "KelvinHelmholtz", "TaylorGreen", "UsdScene"]

_REGISTRY = {
    "dam-break": DamBreak,
    "hydrostatic": Hydrostatic,
    "shock-tube": ShockTube,
    "sedov": Sedov,
    "gresho": Gresho,
    "kelvin-helmholtz": KelvinHelmholtz,
    "taylor-green": TaylorGreen,
    "floating-body": FloatingBody,
    "wave-tank": WaveTank,
    "channel": Channel,
    "cylinder": Cylinder,
    "liquid": Liquid,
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


_ENTRY = re.compile(r"^(\s+)([a-z_][a-z0-9_]*(?:, [a-z_][a-z0-9_]*)*): (.*)$")


def field_docs(cls) -> dict[str, str]:
    """name -> its text in the ``Attributes`` sections of the scene's docstring and its bases' (the one source of
    the options' help: meaning, unit in brackets, allowed range, and what a None default means)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        doc = klass.__dict__.get("__doc__") or ""
        if "Attributes" not in doc:
            continue
        current, indent = [], None
        for line in doc.split("Attributes", 1)[1].splitlines()[1:]:
            entry = _ENTRY.match(line)
            if entry and (indent is None or len(entry.group(1)) == indent):
                indent = len(entry.group(1))
                current = entry.group(2).split(", ")
                for name in current:
                    docs[name] = entry.group(3)
            elif current and line.startswith(" " * (indent + 1)) and line.strip():
                for name in current:
                    docs[name] += " " + line.strip()
            else:
                break
    return docs


def option_help(cls, f) -> str:
    """The help of a scene option: its documentation, then the default (a None default's meaning is in the text)."""
    text = field_docs(cls).get(f.name, "")
    if f.default is None:
        if f.name == "h_factor" and hasattr(cls, "config"):  # the value the default resolves to
            cfg = cls().config()
            return f"{text.rstrip('.')}; {cfg.h_factor:g} with the default kernel {cfg.kernel}"
        return text
    if "(default" in text:  # the text says what the default is
        return text.rstrip(".")
    shown = "none" if f.default == () else f.default
    return f"{text.rstrip('.')} (default {shown})"


def option_metavar(f, cls) -> str | None:
    """The form of an option that takes several numbers (from its documentation), else None."""
    kind = str(f.type)
    if kind == "State":
        return "rho,u,p"
    if kind.startswith("Boxes"):
        return "x0,y0[,z0]:x1,y1[,z1]"
    if kind.startswith("Path"):  # Path, Paths
        return "FILE"
    if kind.startswith("Floats"):
        form = re.search(r"\(([^()]*,[^()]*)\)", field_docs(cls).get(f.name, ""))
        return form.group(1).replace(" ", "") if form else "x,y[,z]"
    return None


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
    if type_name.startswith("Paths"):  # "file;file;..."
        return tuple(part for part in text.split(";") if part)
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
