"""Conservative flattening: a ring of chords flattened from exact pieces (lines, arcs, Bézier
curves) is pushed away from the material, so that the polygon contains the true region, a
flattened obstacle is never smaller than the drawn one and a reported clearance is never
optimistic (``regions`` pushes the boundary rings of the material this way).

Each chord carries the largest distance of its piece of curve on either side (the sagitta bound,
``segments``). Knowing which side the material is on, every chord is moved outward by its bound
and neighbouring moved chords are joined at their intersection (a bevel where that would reach
too far); straight edges keep their vertices. Holes shrink the same way: there the material is
outside the ring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.polygon import signed_area


@dataclass(frozen=True)
class FlatRing:
    """A flattened closed contour: chord vertices (k, 2) on the true curve (the closing chord runs
    from the last vertex back to the first), and per chord the largest distance of the true curve
    from it on its left (k,) and right (k,) side."""

    points: np.ndarray
    left: np.ndarray
    right: np.ndarray

    @property
    def area(self) -> float:
        """Signed area of the chord polygon (> 0 counter-clockwise)."""
        return signed_area(self.points)

    def reversed(self) -> FlatRing:
        """The same ring run the other way (chord i becomes chord k-2-i; sides swap)."""
        pts = self.points[::-1]
        order = np.roll(np.arange(len(self.points))[::-1], -1)
        return FlatRing(pts.copy(), self.right[order].copy(), self.left[order].copy())


def conservative_ring(ring: FlatRing, material_left: bool) -> np.ndarray:
    """The flattened ring with every chord moved away from the material by its bound: (m, 2)
    vertices in the ring's direction. The returned polygon contains the true contour's material
    side (or, for a hole, lies inside the true hole)."""
    if not material_left:
        return conservative_ring(ring.reversed(), True)[::-1].copy()
    pts, push = ring.points, ring.right
    if not np.any(push > 0):
        return pts.copy()
    edge = np.roll(pts, -1, axis=0) - pts
    unit = edge / np.linalg.norm(edge, axis=1)[:, None]
    normal = np.column_stack([unit[:, 1], -unit[:, 0]])  # right side: away from the material
    out: list[np.ndarray] = []
    for j in range(len(pts)):
        i = j - 1  # chord i ends at vertex j, chord j starts
        d_in, d_out = push[i], push[j]
        v = pts[j]
        if d_in == 0.0 and d_out == 0.0:
            out.append(v)
            continue
        sin = unit[i, 0] * unit[j, 1] - unit[i, 1] * unit[j, 0]  # > 0: material side convex
        cos = float(unit[i] @ unit[j])
        reach = max(d_in, d_out)
        if abs(sin) > 1e-9:
            x = (d_out - cos * d_in) / sin
            miter = v + normal[i] * d_in + unit[i] * x
            if sin < 0 or np.linalg.norm(miter - v) <= 4.0 * reach:
                if sin > 0 or abs(sin) > 0.1:
                    out.append(miter)
                    continue
        if sin >= 0:  # convex: bevel between the two moved chords
            out.append(v + normal[i] * d_in)
            out.append(v + normal[j] * d_out)
        else:  # reflex and nearly straight: along the bisector
            bis = normal[i] + normal[j]
            half_cos = max(np.linalg.norm(bis) / 2.0, 1e-3)
            out.append(v + bis / np.linalg.norm(bis) * reach / half_cos)
    return np.array(out)
