"""Closed contours from open runs (LINEs, ARCs, open polylines and splines, hatch edges) whose
ends meet within a gap tolerance. Real drawings miss by ~1e-10 and sometimes by more; ends closer
than the tolerance are joined by a straight bridge (the drawn geometry itself is never moved)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from splinesynth.geometry.segments import Line, Segment


@dataclass(frozen=True)
class Chains:
    """The outcome of joining: closed contours (pieces in order, and which input runs made each),
    runs left open (dangling, grouped by connected component), components that branch (three or
    more runs meeting at one point; with one such point) and runs that repeat another exactly."""

    closed: list[tuple[list[Segment], list[int]]] = field(default_factory=list)
    open: list[list[int]] = field(default_factory=list)
    branched: list[tuple[list[int], np.ndarray]] = field(default_factory=list)
    duplicates: list[int] = field(default_factory=list)


def _clusters(points: np.ndarray, gap: float) -> np.ndarray:
    """Label per point: points within ``gap`` of each other (transitively) share a label."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(gap, output_type="ndarray") if gap > 0 else np.zeros((0, 2), int)
    if gap <= 0:
        _, first = np.unique(points, axis=0, return_inverse=True)
        return first.ravel()
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _signature(run: Sequence[Segment]) -> np.ndarray:
    """Vertices of a run in a direction-independent order, to spot repeated runs."""
    pts = np.array([s.start for s in run] + [run[-1].end] + [s.midpoint() for s in run])
    return pts[np.lexsort(pts.T[::-1])]


def _bridge(segs: list[Segment], target: np.ndarray) -> None:
    end = segs[-1].end if segs else None
    if end is not None and np.any(end != target):
        segs.append(Line(end, target))


def join_runs(runs: Sequence[Sequence[Segment]], gap: float) -> Chains:
    """Join open runs into closed contours.

    Parameters
    ----------
    runs : sequence of runs, each a sequence of pieces where each piece starts at the previous end.
    gap : ends closer than this meet.
    """
    out = Chains()
    if not runs:
        return out
    ends = np.array([[r[0].start, r[-1].end] for r in runs], dtype=float).reshape(-1, 2)
    label = _clusters(ends, gap)
    node = label.reshape(-1, 2)
    seen: dict[tuple[int, int], list[int]] = {}
    alive: list[int] = []
    for i, run in enumerate(runs):
        a, b = int(node[i, 0]), int(node[i, 1])
        key = (min(a, b), max(a, b))
        sig = _signature(run)
        if any(
            len(sig) == len(s2) and np.allclose(sig, s2, atol=gap, rtol=0)
            for s2 in (_signature(runs[j]) for j in seen.get(key, []))
        ):
            out.duplicates.append(i)
            continue
        seen.setdefault(key, []).append(i)
        if a == b:
            segs = list(runs[i])
            _bridge(segs, segs[0].start)
            out.closed.append((segs, [i]))
        else:
            alive.append(i)
    incident: dict[int, list[int]] = {}
    for i in alive:
        for n in node[i]:
            incident.setdefault(int(n), []).append(i)
    # prune dangling runs: a run with a free end cannot be part of a closed contour
    removed: set[int] = set()
    leaves = [n for n, e in incident.items() if len(e) == 1]
    while leaves:
        n = leaves.pop()
        live = [i for i in incident[n] if i not in removed]
        if len(live) != 1:
            continue
        i = live[0]
        removed.add(i)
        other = int(node[i, 1] if node[i, 0] == n else node[i, 0])
        if sum(1 for j in incident[other] if j not in removed) == 1:
            leaves.append(other)
    visited: set[int] = set()
    for start in alive:
        if start in visited:
            continue
        component, stack = [], [start]
        while stack:
            i = stack.pop()
            if i in visited:
                continue
            visited.add(i)
            component.append(i)
            for n in node[i]:
                stack.extend(j for j in incident[int(n)] if j not in visited)
        closing = [i for i in component if i not in removed]
        dangling = [i for i in component if i in removed]
        if dangling:
            out.open.append(dangling)
        if not closing:
            continue
        fork = [
            (i, k)
            for i in closing
            for k in (0, 1)
            if sum(1 for j in incident[int(node[i, k])] if j not in removed) != 2
        ]
        if fork:
            out.branched.append((closing, ends[2 * fork[0][0] + fork[0][1]]))
            continue
        out.closed.extend(_cycles(runs, node, closing, incident, removed))
    return out


def _cycles(runs, node, members: list[int], incident, removed) -> list[tuple[list[Segment], list[int]]]:
    """Trace the cycles of a component in which every end meets exactly one other end."""
    todo, cycles = set(members), []
    while todo:
        first = min(todo)
        segs: list[Segment] = []
        order: list[int] = []
        i, at = first, int(node[first, 0])
        while True:
            todo.discard(i)
            order.append(i)
            forward = int(node[i, 0]) == at
            run = list(runs[i]) if forward else [s.reversed() for s in reversed(runs[i])]
            _bridge(segs, run[0].start)
            segs.extend(run)
            at = int(node[i, 1] if forward else node[i, 0])
            if at == int(node[first, 0]):
                break  # back where the cycle started
            nxt = [j for j in incident[at] if j not in removed and j != i]
            if not nxt or nxt[0] not in todo:
                break
            i = nxt[0]
        _bridge(segs, segs[0].start)
        cycles.append((segs, order))
    return cycles
