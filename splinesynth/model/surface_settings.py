"""``[surface]`` in the settings: a B-spline patch to synthesize instead of a curve.

The patch's corners (u, v) = (0, 0), (1, 0), (1, 1), (0, 1) are fixed; the other boundary
control points are ``"sliding"`` along the straight lines that join the corners (one degree of
freedom each: the paper's setup for its Fig. 15) or ``"fixed"``; interior control points move
freely in 3D. The initial net is the bilinear patch of the corners, or ``control_net`` (nu rows
of nv points, u-major); with ``edges = "fixed"`` its boundary rows and columns are the boundary
curves, with ``"sliding"`` they must lie on the segments joining its corners."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from splinesynth.errors import InputError
from splinesynth.model.setting_values import knot_spec, point_list

EDGE_MODES = ("sliding", "fixed")


@dataclass(frozen=True)
class SurfaceSettings:
    """orders and control-point counts along u and v (counts default to the orders: a Bezier
    patch), knots (``"clamped"``, ``"bezier"`` or values), corners or control_net, edges, and
    the sample grid samples_u x samples_v the cost is measured on."""

    order_u: int = 4
    order_v: int = 4
    control_points_u: int | None = None
    control_points_v: int | None = None
    knots_u: str | tuple[float, ...] = "clamped"
    knots_v: str | tuple[float, ...] = "clamped"
    corners: tuple[tuple[float, ...], ...] | None = None
    control_net: tuple[tuple[tuple[float, ...], ...], ...] | None = None
    edges: str = "sliding"
    samples_u: int = 13
    samples_v: int = 13


def check_surface_value(key: str, value: Any, name: str) -> Any:
    """Type and range checks of one ``[surface]`` setting; returns it normalized."""
    if key in ("order_u", "order_v", "control_points_u", "control_points_v", "samples_u", "samples_v"):
        low = 3 if key.startswith("samples") else 2
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
        return int(value)
    if key in ("knots_u", "knots_v"):
        return knot_spec(value, name)
    if key == "corners":
        corners = point_list(value, name, (3,))
        if len(corners) != 4:
            raise InputError(f"{name} must list 4 corners (u,v = 0,0 1,0 1,1 0,1), got {len(corners)}")
        return tuple(corners)
    if key == "control_net":
        if not isinstance(value, (list, tuple)) or len(value) < 2:
            raise InputError(f"{name} must be a list of at least 2 rows of [x, y, z] points")
        rows = [point_list(row, f"{name} row {i + 1}", (3,)) for i, row in enumerate(value)]
        if len({len(r) for r in rows}) != 1 or len(rows[0]) < 2:
            raise InputError(f"{name}: every row needs the same number (>= 2) of points")
        return tuple(tuple(row) for row in rows)
    if key == "edges":
        if value not in EDGE_MODES:
            raise InputError(f"{name} must be one of {', '.join(EDGE_MODES)}, got {value!r}")
        return value
    raise AssertionError(f"unchecked setting surface.{key}")  # pragma: no cover
