"""Is a ring simple? A ring that crosses (or overlaps) itself encloses a different area under the
nonzero fill rule than its shoelace formula gives; a simple ring encloses exactly that area."""

from __future__ import annotations

import numpy as np

from splinesynth.geometry.polygon import signed_area

_GRID = 1000.0  # coordinates scaled to about +-1000 for Clipper's integer grid (as in regions.py)
_RTOL = 1e-7  # relative area difference that counts as a crossing (far above the grid's rounding)


def crosses_itself(points: np.ndarray) -> bool:
    """True when the closed ring (k, 2) crosses or overlaps itself (touching at a vertex is fine)."""
    import manifold3d

    pts = np.asarray(points, dtype=float)[:, :2]
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    scale = float(np.abs(pts - center).max(initial=0.0))
    if not scale > 0:
        return False
    q = (pts - center) * (_GRID / scale)
    shoelace = abs(signed_area(q))
    filled = manifold3d.CrossSection([q], manifold3d.FillRule.NonZero).area()
    return abs(filled - shoelace) > _RTOL * max(filled, shoelace, _GRID**2 * 1e-6)
