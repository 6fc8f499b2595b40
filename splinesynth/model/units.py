"""Length units: the canonical names (those of DXF's $INSUNITS in ``io/dxf/read.py``), the usual
spellings users type for them (``inch``, ``millimetre``, ``µm``), their size in metres, and
lengths written with a unit (``"0.1in"``, ``"2.5 mm"``) converted into a drawing's units."""

from __future__ import annotations

import re

from splinesynth.errors import InputError

UNITLESS = "unitless"

METRES = {  # canonical name -> metres per unit (exact definitions)
    "in": 0.0254,
    "ft": 0.3048,
    "mi": 1609.344,
    "mm": 1e-3,
    "cm": 1e-2,
    "m": 1.0,
    "km": 1e3,
    "uin": 2.54e-8,
    "mil": 2.54e-5,
    "yd": 0.9144,
    "A": 1e-10,
    "nm": 1e-9,
    "um": 1e-6,
    "dm": 0.1,
}

_SPELLINGS = {  # canonical name -> the other spellings accepted (compared case-insensitively)
    "in": ("inch", "inches", '"'),
    "ft": ("foot", "feet", "'"),
    "mi": ("mile", "miles"),
    "mm": ("millimetre", "millimetres", "millimeter", "millimeters"),
    "cm": ("centimetre", "centimetres", "centimeter", "centimeters"),
    "m": ("metre", "metres", "meter", "meters"),
    "km": ("kilometre", "kilometres", "kilometer", "kilometers"),
    "uin": ("microinch", "microinches", "µin", "μin"),
    "mil": ("mils", "thou"),
    "yd": ("yard", "yards"),
    "A": ("angstrom", "angstroms", "ångström", "Å"),
    "nm": ("nanometre", "nanometres", "nanometer", "nanometers"),
    "um": ("µm", "μm", "micron", "microns", "micrometre", "micrometres", "micrometer", "micrometers"),
    "dm": ("decimetre", "decimetres", "decimeter", "decimeters"),
    UNITLESS: ("none",),
}
ALIASES = {alias.casefold(): name for name, others in _SPELLINGS.items() for alias in (name, *others)}

_LENGTH = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s%][^%]*?)\s*$")


def unit_suffix(units: str | None) -> str:
    """What follows a length in a message: `` mm``, or nothing for a unitless drawing."""
    return "" if not units or units == UNITLESS else f" {units}"


def canonical_unit(text: str) -> str | None:
    """The canonical name of a unit spelling (``"Inches"`` -> ``"in"``), None if unknown."""
    return ALIASES.get(text.strip().casefold())


def known_units() -> str:
    """The canonical names and a few spellings, for messages."""
    return ", ".join(METRES) + " (also e.g. inch, millimetre, micron)"


def split_length(text: str) -> tuple[float, str] | None:
    """``"2.5mm"`` -> (2.5, "mm") for a number followed by a known unit; None when ``text`` is not
    a number with a unit word (a percentage or a bare number is not)."""
    match = _LENGTH.match(text)
    if match is None:
        return None
    unit = canonical_unit(match.group(2))
    if unit is None or unit == UNITLESS:
        return None
    return float(match.group(1)), unit


def looks_like_length(text: str) -> bool:
    """Whether ``text`` is a number followed by a word (a unit, known or not): ``"2.5 mm"``, ``"3 furlongs"``."""
    return _LENGTH.match(text) is not None


def convert_length(value: float, unit: str, to: str, where: str) -> float:
    """``value`` in ``unit`` expressed in the units ``to`` (canonical names). A unitless target
    is refused: a length with a unit cannot be placed in a drawing of unknown scale."""
    if to == UNITLESS or to not in METRES:
        raise InputError(
            f"{where}: a length with a unit ({value:g} {unit}) needs a drawing with units, but the drawing is "
            f"{to}; give the length as a plain number in drawing units, or name the drawing's units with --units"
        )
    if unit == to:
        return value
    return value * METRES[unit] / METRES[to]
