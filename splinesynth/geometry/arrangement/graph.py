"""Two graph primitives of the importer, in numpy: the pairs of points within a distance (exactly
the pairs scipy's ``cKDTree.query_pairs`` finds) and the connected components of an undirected
graph (numbered as ``scipy.sparse.csgraph.connected_components`` numbers them).

Every DXF read runs both; importing scipy.spatial and scipy.sparse.csgraph for them cost 0.1-0.3 s
of a short run, more than the work itself.
"""

from __future__ import annotations

import itertools

import numpy as np

_CELL_SLACK = 1e-6  # cells a little wider than the radius: rounding never puts a close pair two cells apart


def ramp(counts: np.ndarray) -> np.ndarray:
    """0, 1, ..., c-1 for every count c, concatenated."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    return np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)


def close_pairs(points: np.ndarray, radius: float) -> np.ndarray:
    """(k, 2) int64 pairs i < j, sorted, of the finite points (n, d), d <= 3, at most ``radius`` apart.

    The test is cKDTree's, so the pairs are the same to the last bit: the squared differences summed
    in coordinate order, ``<= radius * radius`` (for a radius whose square is a normal float).
    Candidates come from a uniform grid of cells at least ``radius`` wide (a point meets the points
    of its own and the neighbouring cells)."""
    points = np.asarray(points, dtype=float)
    n, dim = points.shape
    if not 1 <= dim <= 3:
        raise ValueError(f"close_pairs: points of 1 to 3 coordinates, got {dim}")
    if not np.isfinite(points).all():
        raise ValueError("close_pairs: the points must be finite")
    if n < 2 or not radius >= 0:
        return np.zeros((0, 2), dtype=np.int64)
    lo = points.min(axis=0)
    span = float(np.max(points.max(axis=0) - lo))
    bits = 62 // dim - 2  # cells per axis at most 2**bits: a cell's key fits an int64
    cell = max(radius * (1.0 + _CELL_SLACK) + span * 1e-12, span / 2.0**bits)
    if not np.isfinite(cell):  # an infinite radius: every pair
        i, j = np.triu_indices(n, 1)
        return np.column_stack([i, j]).astype(np.int64)
    cell = cell if cell > 0 else 1.0  # all points equal
    index = np.floor((points - lo) / cell).astype(np.int64) + 1  # 1 ...: a neighbour's index stays >= 0
    size = int(index.max()) + 2
    weight = size ** np.arange(dim - 1, -1, -1, dtype=np.int64)
    key = index @ weight
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    same_i, same_j = _same_cell_pairs(sorted_key, order)
    first, second = [same_i], [same_j]
    for offset in _forward_offsets(dim):  # each pair of neighbouring cells once
        target = sorted_key + int(np.dot(offset, weight))  # sorted: the searches run fast
        begin = np.searchsorted(sorted_key, target, side="left")
        count = np.searchsorted(sorted_key, target, side="right") - begin
        first.append(np.repeat(order, count))
        second.append(order[np.repeat(begin, count) + ramp(count)])
    i, j = np.concatenate(first), np.concatenate(second)
    squared = np.zeros(len(i))
    for axis in range(dim):
        diff = points[i, axis] - points[j, axis]
        squared = squared + diff * diff
    close = squared <= radius * radius
    i, j = np.minimum(i[close], j[close]), np.maximum(i[close], j[close])
    by_pair = np.lexsort((j, i))
    return np.column_stack([i[by_pair], j[by_pair]]).astype(np.int64)


def _same_cell_pairs(sorted_key: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of points in one cell (keys sorted, ``order`` their points), each pair once."""
    start = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    size = np.diff(np.r_[start, len(sorted_key)])
    end = np.repeat(start + size, size)
    count = end - np.arange(len(sorted_key)) - 1
    a = np.repeat(np.arange(len(sorted_key)), count)
    return order[a], order[a + 1 + ramp(count)]


def _forward_offsets(dim: int) -> list[tuple[int, ...]]:
    """Half of the cell offsets in {-1, 0, 1}**dim other than zero: those whose first nonzero entry
    is +1 (the other half are their negatives)."""
    return [o for o in itertools.product((-1, 0, 1), repeat=dim) if any(o) and next(v for v in o if v) > 0]


def component_labels(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n,) int64 label of each vertex 0 ... n-1 of the undirected graph with edges i[k] -- j[k]:
    the components numbered 0, 1, ... in the order of their smallest vertex, as scipy's
    ``connected_components`` numbers them (directed=False, or connection="weak").

    Union by hooking: each round every root with an edge to a smaller root points at the smallest
    such root, and then every vertex at its root (pointer jumping), until no edge joins two roots;
    the root of a component is its smallest vertex."""
    parent = np.arange(n, dtype=np.int64)
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    while len(i):
        ri, rj = parent[i], parent[j]
        apart = ri != rj
        if not apart.any():
            break
        i, j, ri, rj = i[apart], j[apart], ri[apart], rj[apart]
        np.minimum.at(parent, np.maximum(ri, rj), np.minimum(ri, rj))
        while True:
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    return np.unique(parent, return_inverse=True)[1].reshape(n).astype(np.int64)
