"""Value checks shared by the settings sections (``settings.py`` for [curve] and the rest,
``surface_settings.py`` for [surface]): knot vectors and point lists, each returned normalized
or refused with an InputError naming the setting."""

from __future__ import annotations

import math
from typing import Any

from splinesynth.errors import InputError


def knot_spec(value: Any, name: str) -> str | tuple[float, ...]:
    """``"clamped"``, ``"bezier"`` (any string: make_knots names the unknown ones) or a list of
    numbers, as a tuple of floats."""
    if isinstance(value, str):
        return value
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
    ):
        raise InputError(f"{name} must be 'clamped', 'bezier' or a list of numbers, got {value!r}")
    return tuple(float(x) for x in value)


def point_list(value: Any, name: str, dims: tuple[int, ...] = (2, 3)) -> list[tuple[float, ...]]:
    """A list of points of ``dims`` finite coordinates (all alike), or InputError."""
    shape = "[x, y, z]" if dims == (3,) else "[x, y(, z)]"
    if not isinstance(value, (list, tuple)) or not all(isinstance(p, (list, tuple)) for p in value):
        raise InputError(f"{name} must be a point {shape} (a path, corners or a row: a list of them), got {value!r}")
    points = []
    for p in value:
        if len(p) not in dims or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p):
            raise InputError(f"{name} must hold points of {' or '.join(map(str, dims))} numbers, got {p!r}")
        if not all(math.isfinite(x) for x in p):
            raise InputError(f"{name} holds NaN or infinite coordinates")
        points.append(tuple(float(x) for x in p))
    if len({len(p) for p in points}) > 1:
        raise InputError(f"{name} mixes 2D and 3D points")
    return points
