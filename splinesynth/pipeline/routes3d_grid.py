"""Collision tests of routes3d against the grown solid pieces, bounded for big scenes: the pieces'
grown boxes are binned in a uniform grid; a segment visits only the cells along it (in steps of at
most one cell, each step's box widened by a margin, so no cell it passes is missed), a point only
its own cell; each piece met is tested once, and a segment stops at the first piece that blocks
it. The verdicts are those of testing every piece (:func:`clipped`, vectorized over all pairs):
the same box test, the same Cyrus-Beck clipping (coarse planes, then fine) in the same arithmetic
(dot products summed as numpy's einsum sums three terms, (x0 + x2) + x1), so the routes are
bit-identical to the exhaustive search. A segment costs the cells it crosses and the pieces whose
grown box it meets, not the scene's piece count.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

CELLS_PER_PIECE = 8  # the grid has at most this many cells per piece (a sparse scene gets bigger cells)


class Pieces(NamedTuple):
    """The grown pieces as the kernels take them: boxes lo, hi (P, 3); planes coarse, fine
    (P, F, 4) (n, h: n . x <= h inside); eps; the grid: cell (i, j, k) of size ``cell`` from
    ``origin`` (``top`` = origin + shape x cell) holds items[start[c] : start[c + 1]] (ascending),
    c = (i * shape[1] + j) * shape[2] + k, each piece in every cell its box widened by
    ``margin`` meets."""

    lo: np.ndarray
    hi: np.ndarray
    coarse: np.ndarray
    fine: np.ndarray
    eps: float
    origin: np.ndarray
    top: np.ndarray
    cell: float
    shape: np.ndarray
    start: np.ndarray
    items: np.ndarray
    margin: float


def bin_pieces(lo: np.ndarray, hi: np.ndarray, coarse: np.ndarray, fine: np.ndarray, eps: float) -> Pieces:
    """The bundle with its grid: cells about the size of the median piece box, coarser when that
    would give more than CELLS_PER_PIECE cells per piece."""
    lo, hi = np.ascontiguousarray(lo, dtype=float).reshape(-1, 3), np.ascontiguousarray(hi, dtype=float).reshape(-1, 3)
    coarse, fine = np.ascontiguousarray(coarse, dtype=float), np.ascontiguousarray(fine, dtype=float)
    if not len(lo):
        origin, top, size = np.zeros(3), np.zeros(3), 1.0
    else:
        origin, top, size = lo.min(axis=0), hi.max(axis=0), float(np.median((hi - lo).max(axis=1)))
    extent = np.maximum(top - origin, 0.0)
    budget = CELLS_PER_PIECE * max(len(lo), 1)
    cell = max(size, float(np.prod(extent + size) / budget) ** (1 / 3), 1e-300)
    shape = np.maximum(np.ceil(extent / cell).astype(np.int64), 1)
    while int(np.prod(shape)) > budget:  # rounding up may overshoot the budget
        cell *= 1.1
        shape = np.maximum(np.ceil(extent / cell).astype(np.int64), 1)
    margin = 1e-6 * cell + 1e-12 * float(np.abs(np.vstack([origin, top])).max())
    start, items = _bin(lo, hi, origin, cell, shape, margin)
    return Pieces(lo, hi, coarse, fine, float(eps), origin, origin + shape * cell, cell, shape, start, items, margin)


class Free:
    """Collision tests against grown pieces (boxes lo, hi (P, 3), coarse and fine planes (P, F, 4),
    see :class:`Pieces`): a segment enters a piece when its box meets the piece's and both the
    coarse and the fine planes clip it (deeper than eps). With ``cull`` the kernels below find
    the pieces through the grid; without, every piece is tested (vectorized: the reference)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, coarse: np.ndarray, fine: np.ndarray, eps: float, cull: bool):
        self.lo, self.hi, self.coarse, self.fine, self.eps = lo, hi, coarse, fine, eps
        self.grid = bin_pieces(lo, hi, coarse, fine, eps) if cull else None

    def points(self, x: np.ndarray) -> np.ndarray:
        """(M,) bool: the points (M, 3) lie in no grown piece (deeper than eps)."""
        if self.grid is not None:
            return points_free(self.grid, np.ascontiguousarray(x, dtype=float))
        f = np.einsum("pfk,mk->mpf", self.fine[..., :3], x) - self.fine[None, ..., 3]
        return ~np.any(f.max(axis=2) < -self.eps, axis=1)

    def segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(E,) bool: the segments a -> b (E, 3) enter no grown piece deeper than eps."""
        if self.grid is not None:
            return segments_free(self.grid, *(np.ascontiguousarray(x, dtype=float) for x in (a, b)))
        free = np.ones(len(a), dtype=bool)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        e, p = np.nonzero(np.all((lo[:, None] <= self.hi[None]) & (self.lo[None] <= hi[:, None]), axis=2))
        d = b - a
        for planes in (self.coarse, self.fine):
            hit = clipped(a[e], d[e], planes[p], self.eps)
            e, p = e[hit], p[hit]
        free[e] = False
        return free

    def pull(self, pts: np.ndarray) -> np.ndarray:
        """One pass of string pulling over a dense polyline (m, 3): the points kept, from the
        first, each the last point before the first one the previous kept point cannot see."""
        if self.grid is not None:
            return pts[pull_string(self.grid, np.ascontiguousarray(pts, dtype=float))]
        out, i = [pts[0]], 0
        while i < len(pts) - 1:
            ok = self.segments(np.repeat(pts[i][None], len(pts) - i - 1, axis=0), pts[i + 1 :])
            blocked = np.nonzero(~ok)[0]
            i = max(i + 1 + (blocked[0] - 1 if len(blocked) else len(ok) - 1), i + 1)
            out.append(pts[i])
        return np.array(out)

    def deformable(self, p: np.ndarray, q: np.ndarray, count: int) -> bool:
        """The straight segments between ``count`` points at equal arc-length fractions of the
        polylines p and q (m, 3) are all free."""
        if self.grid is not None:
            return deformation_free(
                self.grid, np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(q, dtype=float), count
            )
        return bool(self.segments(resample(p, count), resample(q, count)).all())


def resample(path: np.ndarray, count: int) -> np.ndarray:
    """``count`` points at equal arc-length fractions of a polyline (m, 3), ends kept."""
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    u = np.linspace(0.0, arc[-1], count)
    return np.column_stack([np.interp(u, arc, path[:, d]) for d in range(path.shape[1])])


def _bin(
    lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, cell: float, shape: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the cells' pieces (each piece in every cell its box widened by the margin meets, each
    cell's list ascending): the pieces' blocks of cells enumerated, then sorted stably by cell."""
    first = np.clip(np.floor((lo - margin - origin) / cell), 0, shape - 1).astype(np.int64)
    last = np.clip(np.floor((hi + margin - origin) / cell), 0, shape - 1).astype(np.int64)
    size = last - first + 1  # (P, 3) cells per axis
    count = size.prod(axis=1)
    piece = np.repeat(np.arange(len(lo)), count)
    k = np.arange(len(piece)) - np.repeat(np.cumsum(count) - count, count)  # the cell's rank in its block
    ny, nz = size[piece, 1], size[piece, 2]
    i, j, m = first[piece, 0] + k // (ny * nz), first[piece, 1] + (k // nz) % ny, first[piece, 2] + k % nz
    cells = (i * shape[1] + j) * shape[2] + m
    order = np.argsort(cells, kind="stable")
    start = np.searchsorted(cells[order], np.arange(int(np.prod(shape)) + 1))
    return start.astype(np.int64), piece[order].astype(np.int64)


def clipped(a: np.ndarray, d: np.ndarray, planes: np.ndarray, eps: float) -> np.ndarray:
    """(M,) bool: Cyrus-Beck -- the segment a + lam d (M, 3), 0 <= lam <= 1, keeps a stretch
    inside every plane n . x <= h - eps of its piece (planes (M, F, 4)); vectorized over pairs of
    a segment and a piece (the exhaustive reference)."""
    n = planes[..., :3]
    f0 = np.einsum("mfk,mk->mf", n, a) - (planes[..., 3] - eps)
    df = np.einsum("mfk,mk->mf", n, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        cut = -f0 / df
    enter = np.maximum(np.where(df < 0, cut, -np.inf).max(axis=1, initial=-np.inf), 0.0)
    leave = np.minimum(np.where(df > 0, cut, np.inf).min(axis=1, initial=np.inf), 1.0)
    return (enter < leave) & ~np.any((df == 0) & (f0 >= 0), axis=1)


@njit(cache=True)
def _cell_range(lo: float, hi: float, origin: float, cell: float, n: int) -> tuple[int, int]:
    """The cells [i0, i1] (clamped to the grid; i0 > i1 when off it) that [lo, hi] meets (clamped
    as floats, so a far coordinate never overflows an integer)."""
    first, last = np.floor((lo - origin) / cell), np.floor((hi - origin) / cell)
    if not (last >= 0 and first < n):
        return 1, 0
    return int(max(first, 0.0)), int(min(last, n - 1.0))


@njit(cache=True)
def _step_cells(a: float, d: float, u0: float, u1: float, margin: float, origin: float, cell: float, n: int):
    """The cells along one axis of the stretch a + lam d, u0 <= lam <= u1, widened by the margin."""
    u, v = a + d * u0, a + d * u1
    return _cell_range(min(u, v) - margin, max(u, v) + margin, origin, cell, n)


@njit(cache=True)
def _within(a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[float, float]:
    """The stretch [first, last] of a + lam d, 0 <= lam <= 1, inside the box [lo, hi] widened by
    the margin (first > last: none); a little too long, never too short."""
    first, last = 0.0, 1.0
    for c in range(3):
        low, high = lo[c] - margin, hi[c] + margin
        if d[c] == 0.0:
            if a[c] < low or a[c] > high:
                return 1.0, 0.0
            continue
        u, v = (low - a[c]) / d[c], (high - a[c]) / d[c]
        first, last = max(first, min(u, v) - 1e-9), min(last, max(u, v) + 1e-9)
    return first, last


@njit(cache=True)
def _dot(n: np.ndarray, x0: float, x1: float, x2: float) -> float:
    """n[:3] . x summed as numpy's einsum sums three products."""
    return (n[0] * x0 + n[2] * x2) + n[1] * x1


@njit(cache=True)
def _clips(planes: np.ndarray, a: np.ndarray, d: np.ndarray, eps: float) -> bool:
    """Cyrus-Beck as :func:`clipped` for one segment a + lam d and one piece's planes (F, 4),
    stopping as soon as the stretch is empty."""
    enter, leave = 0.0, 1.0
    for f in range(planes.shape[0]):
        pl = planes[f]
        f0 = _dot(pl, a[0], a[1], a[2]) - (pl[3] - eps)
        df = _dot(pl, d[0], d[1], d[2])
        if df < 0:
            cut = -f0 / df
            if cut > enter:
                enter = cut
        elif df > 0:
            cut = -f0 / df
            if cut < leave:
                leave = cut
        elif f0 >= 0:
            return False
        if not enter < leave:
            return False
    return True


@njit(cache=True)
def _enters(pc: Pieces, piece: int, a: np.ndarray, d: np.ndarray) -> bool:
    """The segment a + lam d, whose box meets the piece's, enters the grown piece: it crosses the
    piece's box (a superset of the planes' stretch, which lies eps inside it) and the coarse and
    the fine planes both clip it."""
    first, last = _within(a, d, pc.lo[piece], pc.hi[piece], pc.margin)
    if not first <= last:
        return False
    return _clips(pc.coarse[piece], a, d, pc.eps) and _clips(pc.fine[piece], a, d, pc.eps)


@njit(cache=True)
def _blocked(pc: Pieces, a: np.ndarray, b: np.ndarray, d: np.ndarray, stamp: np.ndarray, tag: int) -> bool:
    """The segment a -> b enters a grown piece: the pieces are met cell by cell along it, each
    tested once (stamp[piece] = tag), first by boxes as the exhaustive test; d (3,) is scratch."""
    for c in range(3):
        d[c] = b[c] - a[c]
    first, last = _within(a, d, pc.origin, pc.top, pc.margin)
    if not first <= last:
        return False
    x_lo, y_lo, z_lo = min(a[0], b[0]), min(a[1], b[1]), min(a[2], b[2])
    x_hi, y_hi, z_hi = max(a[0], b[0]), max(a[1], b[1]), max(a[2], b[2])
    lo, hi, nx, ny, nz = pc.lo, pc.hi, pc.shape[0], pc.shape[1], pc.shape[2]
    steps = max(1, int(np.ceil((last - first) * np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / pc.cell)))
    for s in range(steps):
        u0, u1 = first + (last - first) * (s / steps), first + (last - first) * ((s + 1) / steps)
        i0, i1 = _step_cells(a[0], d[0], u0, u1, pc.margin, pc.origin[0], pc.cell, nx)
        j0, j1 = _step_cells(a[1], d[1], u0, u1, pc.margin, pc.origin[1], pc.cell, ny)
        k0, k1 = _step_cells(a[2], d[2], u0, u1, pc.margin, pc.origin[2], pc.cell, nz)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    c = (i * ny + j) * nz + k
                    for m in range(pc.start[c], pc.start[c + 1]):
                        piece = pc.items[m]
                        if stamp[piece] == tag:
                            continue
                        stamp[piece] = tag
                        if (
                            x_lo <= hi[piece, 0]
                            and y_lo <= hi[piece, 1]
                            and z_lo <= hi[piece, 2]
                            and lo[piece, 0] <= x_hi
                            and lo[piece, 1] <= y_hi
                            and lo[piece, 2] <= z_hi
                            and _enters(pc, piece, a, d)
                        ):
                            return True
    return False


@njit(cache=True)
def segments_free(pc: Pieces, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(E,) bool: the segments a -> b (E, 3) enter no grown piece."""
    out = np.ones(a.shape[0], np.bool_)
    stamp = np.full(pc.lo.shape[0], -1, np.int64)
    d = np.empty(3)
    for e in range(a.shape[0]):
        out[e] = not _blocked(pc, a[e], b[e], d, stamp, e)
    return out


@njit(cache=True)
def pull_string(pc: Pieces, pts: np.ndarray) -> np.ndarray:
    """One pass of string pulling over a dense polyline (m, 3): the indices kept, from 0, each
    the last point before the first one the previous kept point cannot see (at least the next);
    only the segments up to that first blocked one are tested."""
    stamp = np.full(pc.lo.shape[0], -1, np.int64)
    d = np.empty(3)
    kept = np.zeros(pts.shape[0], np.int64)
    count, i, tag = 1, 0, 0
    while i < pts.shape[0] - 1:
        j = i + 1
        while j < pts.shape[0]:
            tag += 1
            if _blocked(pc, pts[i], pts[j], d, stamp, tag):
                break
            j += 1
        i = max(j - 1, i + 1)
        kept[count] = i
        count += 1
    return kept[:count]


@njit(cache=True)
def points_free(pc: Pieces, x: np.ndarray) -> np.ndarray:
    """(M,) bool: the points (M, 3) lie in no piece of their cells deeper than eps (not every
    fine plane n . x - h < -eps), as testing every piece finds."""
    nx, ny, nz = pc.shape[0], pc.shape[1], pc.shape[2]
    out = np.ones(x.shape[0], np.bool_)
    for m in range(x.shape[0]):
        x0, x1 = _cell_range(x[m, 0] - pc.margin, x[m, 0] + pc.margin, pc.origin[0], pc.cell, nx)
        y0, y1 = _cell_range(x[m, 1] - pc.margin, x[m, 1] + pc.margin, pc.origin[1], pc.cell, ny)
        z0, z1 = _cell_range(x[m, 2] - pc.margin, x[m, 2] + pc.margin, pc.origin[2], pc.cell, nz)
        for i in range(x0, x1 + 1):
            for j in range(y0, y1 + 1):
                for k in range(z0, z1 + 1):
                    c = (i * ny + j) * nz + k
                    for r in range(pc.start[c], pc.start[c + 1]):
                        planes = pc.fine[pc.items[r]]
                        inside = True
                        for f in range(planes.shape[0]):
                            if not _dot(planes[f], x[m, 0], x[m, 1], x[m, 2]) - planes[f, 3] < -pc.eps:
                                inside = False
                                break
                        if inside:
                            out[m] = False
    return out


@njit(cache=True)
def _resample(path: np.ndarray, count: int) -> np.ndarray:
    """:func:`resample` in numba, in its arithmetic (norms, cumulative sum, numpy's linspace and
    interp), so the points are the same bit for bit."""
    m = path.shape[0]
    arc = np.zeros(m)
    for i in range(1, m):
        dx, dy, dz = path[i, 0] - path[i - 1, 0], path[i, 1] - path[i - 1, 1], path[i, 2] - path[i - 1, 2]
        arc[i] = arc[i - 1] + np.sqrt((dx * dx + dy * dy) + dz * dz)
    out = np.empty((count, 3))
    stop, div = arc[m - 1], count - 1
    step = stop / div
    j = 0
    for k in range(count):
        u = (k * step if step != 0 else (k / div) * stop) + 0.0
        if k == count - 1:
            u = stop
        while j < m - 1 and arc[j + 1] <= u:  # the last j with arc[j] <= u
            j += 1
        for c in range(3):
            if j == m - 1 or arc[j] == u:
                out[k, c] = path[j, c]
            else:
                out[k, c] = (path[j + 1, c] - path[j, c]) / (arc[j + 1] - arc[j]) * (u - arc[j]) + path[j, c]
    return out


@njit(cache=True)
def deformation_free(pc: Pieces, p: np.ndarray, q: np.ndarray, count: int) -> bool:
    """The straight segments between ``count`` points at equal arc-length fractions of the
    polylines p and q (m, 3) all miss the grown pieces (stops at the first that does not)."""
    a, b = _resample(p, count), _resample(q, count)
    stamp = np.full(pc.lo.shape[0], -1, np.int64)
    d = np.empty(3)
    for e in range(count):
        if _blocked(pc, a[e], b[e], d, stamp, e):
            return False
    return True
