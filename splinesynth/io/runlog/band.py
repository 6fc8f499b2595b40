"""The outer edge of a planar obstacle's tolerance band, as line strips for ``world/obstacles/band``.

Plain numpy geometry (no rerun): each convex piece grown by the tolerance (edges shifted out,
rounded corners), with the parts inside another piece's band cut away, so the strips trace the
band of the union of the pieces.
"""

from __future__ import annotations

import numpy as np


def closed_ring(ring: np.ndarray) -> np.ndarray:
    return np.vstack([ring, ring[:1]])


def _convex_distance(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Distance from points (M, 2) to a counter-clockwise convex ring (p, 2); 0 inside."""
    edges = np.roll(ring, -1, axis=0) - ring
    rel = points[:, None, :] - ring[None, :, :]
    t = np.clip(np.einsum("mpd,pd->mp", rel, edges) / np.einsum("pd,pd->p", edges, edges), 0.0, 1.0)
    dist = np.linalg.norm(rel - t[..., None] * edges[None], axis=2).min(axis=1)
    inside = np.all(edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0] >= 0, axis=1)
    return np.where(inside, 0.0, dist)


def _offset_ring(piece: np.ndarray, tolerance: float, arc_step: float = np.pi / 16) -> np.ndarray:
    """Points along the boundary of a convex piece grown by ``tolerance`` (edges shifted out,
    rounded corners), in order."""
    edges = np.roll(piece, -1, axis=0) - piece
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    spacing = max(tolerance / 2, float(np.linalg.norm(edges, axis=1).sum()) / 256)
    out = []
    for j, vertex in enumerate(piece):
        a0 = np.arctan2(normals[j - 1, 1], normals[j - 1, 0])
        sweep = (np.arctan2(normals[j, 1], normals[j, 0]) - a0) % (2 * np.pi)
        angles = a0 + np.linspace(0.0, sweep, int(np.ceil(sweep / arc_step)) + 1)
        out.append(vertex + tolerance * np.column_stack([np.cos(angles), np.sin(angles)]))
        start, end = vertex + tolerance * normals[j], piece[(j + 1) % len(piece)] + tolerance * normals[j]
        count = int(np.ceil(np.linalg.norm(end - start) / spacing))
        out.append(start + np.linspace(0.0, 1.0, count + 1)[1:-1, None] * (end - start))
    return np.concatenate(out)


def band_strips(pieces, tolerance: float) -> list[np.ndarray]:
    """The outer edge of the tolerance band of one obstacle (the union of its convex pieces): the
    parts of each grown piece that are not closer than ``tolerance`` to another piece."""
    pieces = [np.asarray(p, dtype=float)[:, :2] for p in pieces]
    strips = []
    for piece in pieces:
        ring = _offset_ring(piece, tolerance)
        dist = np.min([_convex_distance(ring, p) for p in pieces], axis=0)
        keep = dist >= tolerance * (1 - 1e-6)
        if keep.all():
            strips.append(closed_ring(ring))
            continue
        if not keep.any():
            continue
        shift = int(np.argmin(keep))  # start on a dropped point so runs do not wrap
        ring, dist, keep = (np.roll(a, -shift, axis=0) for a in (ring, dist, keep))
        edges = np.flatnonzero(np.diff(keep.astype(np.int8), append=np.int8(keep[0])))
        for s, e in zip(edges[0::2] + 1, edges[1::2] + 1):
            run = [
                _crossing(ring, dist, s - 1, s, tolerance),
                ring[s:e],
                _crossing(ring, dist, e - 1, e % len(ring), tolerance),
            ]
            strips.append(np.vstack(run))
    return strips


def _crossing(ring: np.ndarray, dist: np.ndarray, i: int, j: int, tolerance: float) -> np.ndarray:
    """Where the distance crosses ``tolerance`` between samples i and j (linear interpolation)."""
    di, dj = dist[i] - tolerance, dist[j] - tolerance
    f = 0.5 if di == dj else float(np.clip(di / (di - dj), 0.0, 1.0))
    return (ring[i] + f * (ring[j] - ring[i]))[None]
