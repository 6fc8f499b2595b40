"""From flattened contours to obstacle regions: nesting decides what is a hole (a contour inside
another is a hole, one inside that is an island again: even-odd), then every ring is moved away
from its material (conservative flattening) and overlapping or touching obstacles are unioned
(manifold3d CrossSection), so no point of the plane is charged twice."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.flatten import FlatRing, conservative_ring
from splinesynth.geometry.polygon import signed_area

_SAMPLE = 64  # vertices of a ring tested against a possible parent
_GRID = 1000.0  # coordinates are scaled to about +-1000 for the union (Clipper's 1e-8 grid) ...
_MARGIN = 5e-8  # ... and the union is grown by a few grid steps so rounding never shrinks it


@dataclass(frozen=True)
class Region:
    """One connected obstacle: outline (m, 2) counter-clockwise, holes clockwise, and the input
    rings whose material lies in it (``members``, indices into the rings given)."""

    outline: np.ndarray
    holes: tuple[np.ndarray, ...]
    members: tuple[int, ...]
    group: Hashable


def inside(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd test of points (p, 2) against a ring (e, 2): (p,) bool."""
    a, b = ring, np.roll(ring, -1, axis=0)
    py = points[:, 1][:, None]
    straddle = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
    return (np.count_nonzero(straddle & (x > points[:, 0][:, None]), axis=1) % 2).astype(bool)


def nesting(rings: Sequence[np.ndarray]) -> np.ndarray:
    """Parent of each ring (-1: none): the smallest ring that holds it. A ring holds another when it
    is larger and at least half the other's vertices (a sample of them) lie inside it, so rings
    that touch or share an edge still nest, and partly overlapping equal rings do not."""
    n = len(rings)
    area = np.array([abs(signed_area(r)) for r in rings])
    lo = np.array([r.min(axis=0) for r in rings]).reshape(n, 2)
    hi = np.array([r.max(axis=0) for r in rings]).reshape(n, 2)
    slack = 1e-9 * (np.abs(np.concatenate([lo, hi])).max(initial=1.0))
    parent = np.full(n, -1)
    order = np.argsort(area)
    for i in range(n):
        holds = (area > area[i]) & np.all(lo <= lo[i] + slack, axis=1) & np.all(hi >= hi[i] - slack, axis=1)
        candidates = order[holds[order]]
        if not len(candidates):
            continue
        ring = rings[i]
        sample = ring[np.linspace(0, len(ring) - 1, min(len(ring), _SAMPLE)).astype(int)]
        for j in candidates:  # smallest first
            if np.count_nonzero(inside(sample, rings[j])) * 2 >= len(sample):
                parent[i] = j
                break
    return parent


def depth_of(parent: np.ndarray) -> np.ndarray:
    """Nesting depth of each ring (0 for outermost)."""
    depth = np.zeros(len(parent), dtype=int)
    for i in range(len(parent)):
        j = parent[i]
        while j >= 0:
            depth[i] += 1
            j = parent[j]
    return depth


def _interior_point(ring: FlatRing, material_left: bool) -> np.ndarray:
    """A point just inside a ring's material, next to the middle of its longest chord."""
    pts = ring.points
    edge = np.roll(pts, -1, axis=0) - pts
    k = int(np.argmax(np.hypot(edge[:, 0], edge[:, 1])))
    side = np.array([-edge[k, 1], edge[k, 0]]) * (1e-6 if material_left else -1e-6)
    return pts[k] + 0.5 * edge[k] + side


class _Nearest:
    """Nearest-point lookup: brute force for small sets (importing scipy.spatial costs ~0.25 s,
    more than a whole small drawing), a k-d tree for large ones."""

    BRUTE_FORCE = 4096

    def __init__(self, points: np.ndarray) -> None:
        self.points = points
        self.tree = None
        if len(points) > self.BRUTE_FORCE:
            from scipy.spatial import cKDTree

            self.tree = cKDTree(points)

    def query(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.tree is not None:
            return self.tree.query(queries)
        dist, index = np.empty(len(queries)), np.empty(len(queries), dtype=np.int64)
        step = max(1, (1 << 20) // max(len(self.points), 1))  # at most ~1M distances at a time
        for lo in range(0, len(queries), step):
            block = queries[lo : lo + step]
            d2 = ((block[:, None, :] - self.points[None, :, :]) ** 2).sum(axis=2)
            index[lo : lo + step] = np.argmin(d2, axis=1)
            dist[lo : lo + step] = np.sqrt(d2[np.arange(len(block)), index[lo : lo + step]])
        return dist, index


def _exact(comp, tree, points: np.ndarray) -> list[np.ndarray] | None:
    """The component's rings in the input's exact coordinates when each of its vertices is an
    input vertex (Clipper only rounded it to its grid), else None."""
    rings = []
    for poly in comp.to_polygons():
        dist, index = tree.query(np.asarray(poly, dtype=float))
        if np.any(dist > 4 * _MARGIN):
            return None
        rings.append(points[index])
    return rings


def build_regions(rings: Sequence[FlatRing], groups: Sequence[Hashable]) -> tuple[np.ndarray, list[Region]]:
    """Nest, move outward and union the rings of each group.

    Returns ``is_hole`` (per input ring) and the regions (connected obstacles) of all groups.
    """
    import manifold3d

    is_hole = np.zeros(len(rings), dtype=bool)
    regions: list[Region] = []
    for group in dict.fromkeys(groups):
        idx = [i for i, g in enumerate(groups) if g == group]
        parent_local = nesting([rings[i].points for i in idx])
        depth = depth_of(parent_local)
        parent = {idx[k]: (idx[p] if p >= 0 else -1) for k, p in enumerate(parent_local)}
        for k, i in enumerate(idx):
            is_hole[i] = bool(depth[k] % 2)
        moved: dict[int, np.ndarray] = {}
        for i in idx:
            ccw = rings[i].area > 0
            ring = conservative_ring(rings[i], material_left=ccw != is_hole[i])
            if (signed_area(ring) > 0) == bool(is_hole[i]):
                ring = ring[::-1]
            moved[i] = ring
        allpts = np.concatenate(list(moved.values()))
        center = 0.5 * (allpts.min(axis=0) + allpts.max(axis=0))
        scale = max(float(np.abs(allpts - center).max()) / _GRID, 1e-300)
        parts = []
        for i in idx:
            if is_hole[i]:
                continue
            holes = [moved[h] for h in idx if is_hole[h] and parent[h] == i]
            parts.append(
                manifold3d.CrossSection(
                    [(r - center) / scale for r in [moved[i]] + holes], manifold3d.FillRule.Positive
                )
            )
        union = manifold3d.CrossSection.batch_boolean(parts, manifold3d.OpType.Add)
        tree = _Nearest((allpts - center) / scale)
        found: list[tuple[np.ndarray, tuple[np.ndarray, ...]]] = []
        for comp in union.decompose():
            polys = _exact(comp, tree, allpts)
            if polys is None:  # new vertices where rings cross: grow by a few grid steps
                grown = comp.offset(_MARGIN, manifold3d.JoinType.Miter, miter_limit=4.0)
                polys = [np.asarray(p, dtype=float) * scale + center for p in grown.to_polygons()]
            outer = [p for p in polys if signed_area(p) > 0]
            if len(outer) == 1:
                found.append((outer[0], tuple(p for p in polys if signed_area(p) < 0)))
        # an outline belongs to the smallest obstacle whose outer ring holds a point of its material
        members: list[list[int]] = [[] for _ in found]
        areas = np.array([signed_area(outer) for outer, _ in found])
        for i in idx:
            if is_hole[i] or not found:
                continue
            probe = _interior_point(rings[i], rings[i].area > 0)[None]
            holding = [k for k, (outer, _) in enumerate(found) if inside(probe, outer)[0]]
            if holding:
                members[min(holding, key=lambda k: areas[k])].append(i)
        regions += [Region(outer, holes, tuple(m), group) for (outer, holes), m in zip(found, members)]
    return is_hole, regions
