"""Rings (closed polygons as (m, 2) vertex arrays): area, cleaning and orientation, convexity,
point membership. Shared by the obstacles, their decomposition, the route scenes and the
importer's geometry."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from splinesynth.errors import InputError

EPS = float(np.finfo(float).eps)


def signed_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring (last vertex joins the first): > 0 when counter-clockwise."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def clean_ring(ring: np.ndarray | Sequence, *, ccw: bool = True, what: str = "contour") -> np.ndarray:
    """A ring as an (m, 2) array: closing duplicate, repeated and collinear vertices removed,
    oriented counter-clockwise (``ccw``) or clockwise. Raises InputError for degenerate rings."""
    pts = np.asarray(ring, dtype=float)
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise InputError(f"{what}: expected an (m, 2) array of vertices, got shape {pts.shape}")
    pts = pts[:, :2]
    if not np.all(np.isfinite(pts)):
        raise InputError(f"{what}: coordinates hold NaN or infinite values")
    # a vertex this close to its neighbour, or to the chord of its two, is repeated or collinear;
    # a share of |x| (what rounding can do far from the origin) when dropping it adds material (a
    # dent of an outline, a bump into a hole), a share of the ring's own size plus a few ulps when
    # it takes material away: far from the origin a share of |x| would cut real tips off
    size, far = float(np.ptp(pts, axis=0).max(initial=0.0)), float(np.abs(pts).max(initial=0.0))
    near = max(1e-12 * size + 16 * EPS * far, 1e-300)
    loose = max(near, 1e-12 * far)
    keep = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1) > near
    pts = pts[keep]
    material_left = (signed_area(pts) > 0) == ccw if len(pts) >= 3 else True  # outlines: inside; holes: outside
    changed = True
    while changed and len(pts) >= 3:
        prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
        cross = (pts[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) - (pts[:, 1] - prev[:, 1]) * (
            nxt[:, 0] - prev[:, 0]
        )
        span = np.linalg.norm(nxt - prev, axis=1)
        takes = (cross > 0) == material_left  # dropping a vertex that turns toward the material cuts it off
        collinear = np.abs(cross) <= np.where(takes, near, loose) * np.maximum(span, 1e-300)
        changed = bool(collinear.any())
        if changed:  # not two neighbours at once: a near-duplicate pair at a corner would cut the corner off
            pts = pts[~(collinear if collinear.all() else collinear & ~np.roll(collinear, 1))]
    if len(pts) < 3:
        raise InputError(f"{what}: fewer than 3 distinct, non-collinear vertices (zero area)")
    area = signed_area(pts)
    if area == 0.0:
        raise InputError(f"{what}: zero area")
    if (area > 0) != ccw:
        pts = pts[::-1].copy()
    return pts


def _corners(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cross, dot) of each vertex's incoming and outgoing edge: its turn's sine and cosine, scaled."""
    prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
    a, b = ring - prev, nxt - ring
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.einsum("ij,ij->i", a, b)


def _turns(cross: np.ndarray, dot: np.ndarray) -> float:
    return float(np.arctan2(cross, dot).sum()) / (2 * math.pi)


def turns(ring: np.ndarray) -> float:
    """How many times a ring turns around (its exterior angles over 2 pi): +1 for a simple
    counter-clockwise ring, -1 clockwise; a pentagram turns twice, a bow tie not at all."""
    return _turns(*_corners(ring))


def is_convex(ring: np.ndarray) -> bool:
    """True when a counter-clockwise ring turns left (or goes straight) at every vertex and once
    around in all (a pentagram turns left everywhere, twice around)."""
    cross, dot = _corners(ring)
    return bool(np.all(cross >= 0)) and abs(_turns(cross, dot) - 1.0) < 1e-9


def points_inside(points: np.ndarray, rings: Sequence[np.ndarray]) -> np.ndarray:
    """Even-odd test of points (p, 2) against rings (each (e, 2)) together: (p,) bool."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    count = np.zeros(len(points), dtype=np.int64)
    py = points[:, 1][:, None]
    for ring in rings:
        a, b = ring, np.roll(ring, -1, axis=0)
        straddle = (a[None, :, 1] > py) != (b[None, :, 1] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
        count += np.count_nonzero(straddle & (x > points[:, 0][:, None]), axis=1)
    return (count % 2).astype(bool)
