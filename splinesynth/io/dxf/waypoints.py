"""Waypoints drawn in the drawing: POINT entities on layer ``PATH_THROUGH`` (case-insensitive),
read in the path's coordinates (block references expanded, units converted like the path's),
then put in route order and handed to the curve problem as ``[curve] through`` (``with_drawn``):
sorted by where their nearest point on the route lies along it. A ``[curve] through`` in the
settings wins over the drawn ones, with a warning, as ``[curve] path`` wins over the drawn PATH."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from splinesynth.io.dxf.entities import ANNOTATION, Found, Skip

THROUGH_LAYER = "PATH_THROUGH"


def waypoint_location(found: Found) -> np.ndarray:
    """The WCS location (3,) of a POINT; Skip (silent for annotation, such as a label beside the
    point, with a warning for anything else) when the entity is no POINT."""
    kind = found.dxftype
    if kind == "POINT":
        return np.asarray(tuple(found.entity.dxf.location), dtype=float).reshape(3)
    if kind in ANNOTATION:
        raise Skip("annotation", warn=False)
    raise Skip("on the waypoint layer but not a POINT (only POINTs are waypoints)")


def drawn_waypoints(
    points: list[tuple[np.ndarray, Found]], *, solid: bool, scale: float
) -> tuple[np.ndarray | None, str]:
    """The drawn waypoints in drawing order, (w, 3) around solids else (w, 2) like the path, in
    output units (``scale``); a POINT drawn twice counts once. Also a phrase saying where they
    come from, for messages (``2 POINTs on layer PATH_THROUGH``); (None, "") without any."""
    if not points:
        return None, ""
    xyz = np.array([p for p, _ in points], dtype=float)
    xyz = xyz if solid else xyz[:, :2]
    _, first = np.unique(xyz, axis=0, return_index=True)
    xyz = xyz[np.sort(first)]
    layer = points[0][1].layer
    return xyz * scale, f"{len(xyz)} POINT{'s' if len(xyz) > 1 else ''} on layer {layer}"


def route_positions(points: np.ndarray, route: np.ndarray) -> np.ndarray:
    """Where each point's nearest point on the route polyline (m, d) lies along it (arc length);
    the first of equally near segments counts."""
    seg = np.diff(route, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    arc = np.r_[0.0, np.cumsum(np.sqrt(length2))]
    out = []
    for w in points:
        along = np.clip(np.einsum("ij,ij->i", w - route[:-1], seg) / length2, 0.0, 1.0)
        gap = np.linalg.norm(route[:-1] + along[:, None] * seg - w, axis=1)
        k = int(np.argmin(gap))
        out.append(arc[k] + along[k] * (arc[k + 1] - arc[k]))
    return np.array(out)


def with_drawn(
    settings: dict[str, dict[str, Any]], through: np.ndarray, source: str, route: np.ndarray | None, where: str
) -> dict[str, dict[str, Any]]:
    """The settings with the drawn waypoints as ``[curve] through``, in route order (stable: equal
    positions keep the drawing order). ``[curve] through`` already set (even to ``[]``) wins: the
    drawn ones are ignored with a warning; a surface problem ignores them with a warning too."""
    if "surface" in settings:
        warnings.warn(f"{where}: a surface problem ignores the waypoints ({source})", UserWarning, stacklevel=3)
        return settings
    curve = settings.get("curve", {})
    if "through" in curve:
        warnings.warn(
            f"{where}: [curve] through is set and wins: the drawn waypoints ({source}) are ignored; "
            f"remove [curve] through to use them",
            UserWarning,
            stacklevel=3,
        )
        return settings
    if route is None or len(route) < 2 or route.shape[1] != through.shape[1]:
        return settings  # no route, or a 3D route on a planar drawing (or back): refused next
    order = np.argsort(route_positions(through, np.asarray(route, dtype=float)), kind="stable")
    points = tuple(tuple(float(x) for x in p) for p in through[order])
    return {**settings, "curve": {**curve, "through": points}}
