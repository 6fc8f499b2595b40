"""The material a drawing shows, from the faces of its arrangement.

**Region rule.** Each connected component of the arrangement (dangling edges removed) encloses one
region, the union of its bounded faces: edges inside a component (the lines of a T-junction, a
circle overlapping a slot) never make holes. Components nest even-odd by containment: a component
inside an odd number of others is a hole (a circle drawn inside a plate), inside an even number an
island again. A hole whose lines divide it into faces (a bar drawn across a window, a pin resting
on a bore's wall, a wheel's spokes, a bore's centre lines), none of them filled, does not say which
faces are parts: it is read as material, with a warning, so that no curve is certified through a
part. **Fill rule.** A fill (one closed boundary path of a HATCH, SOLID or filled
polyline) is material wherever an odd number of the paths of its entity surround a face, so its
islands are holes in it; fills are unioned with everything else, never a hole in an outline on
the same boundary. A face is material when either rule says so. Fill boundaries are drawn lines
too and take part in the region rule: an island nested apart in its fill is a hole by both rules,
while paths of one fill that cross or touch each other enclose the union of their faces.

**Conservative.** The material faces are traced into boundary cycles (outlines counter-clockwise,
holes clockwise, material on the left). A region whose boundary edges are all exact (straight
pieces that no snap moved) is returned as traced, vertex for vertex. Elsewhere each boundary edge
may lie up to its bound (sagitta + slack, from the noding) inside the drawn material, so the region
becomes the union (manifold3d) of the traced rings, the same rings pushed outward by their bounds
(``flatten.conservative_ring``: chords moved out and mitred) and, for every pushed boundary edge,
the sagitta rectangle of the original chord it is a piece of. The true curve of a chord lies in its
rectangle, also past the points where other edges split the chord, where mitred offsets alone can
fall short (a short sub-chord at a concave crossing turns its offset inside out). The union is
grown by a few grid steps against rounding, and every vertex that rounding only nudged gets its
exact coordinates back, so straight edges beside curves keep their vertices too.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from splinesynth.geometry.arrangement.faces import (
    Faces,
    boundary_cycles,
    build_faces,
    face_parity,
    faces_holding,
    interior_point,
    ring_area,
    split_pinches,
)
from splinesynth.geometry.arrangement.flatten import FlatRing, conservative_ring
from splinesynth.geometry.arrangement.graph import component_labels
from splinesynth.geometry.arrangement.nodes import Noded, flatten_items, node
from splinesynth.geometry.arrangement.segments import Segment
from splinesynth.geometry.polygon import points_inside as inside

FLOOR = 1e-9  # the snapping distance is at least this share of the drawing's diagonal ...
NOISE = 1e-10  # ... and pushes below this share of it are rounding, not geometry
_GRID = 1000.0  # the union scales coordinates to about +-1000 (Clipper's 1e-8 grid) ...
_MARGIN = 5e-8  # ... and grows what it had to round by a few grid steps


@dataclass(frozen=True)
class Drawn:
    """One item of drawn geometry: its exact pieces (in any order and direction), ``kind`` "curve"
    (lines, arcs, polylines, splines, open or closed) or "fill" (one closed boundary path of a
    filled entity), the ``source`` named in messages, the ``group`` it is read in, and for fills
    the ``entity`` whose paths fill together even-odd (islands are holes; default: the source)."""

    segments: Sequence[Segment]
    kind: str = "curve"
    source: str = ""
    group: Hashable = ""
    entity: Hashable = None


@dataclass(frozen=True)
class MaterialRegion:
    """One connected piece of material: outline (m, 2) counter-clockwise, holes (h, 2) clockwise;
    ``items`` (indices into the input) with edges on its faces, their ``sources`` (labels), and
    the ``hole_items`` that draw its holes."""

    outline: np.ndarray
    holes: tuple[np.ndarray, ...]
    items: tuple[int, ...]
    sources: tuple[str, ...]
    hole_items: tuple[int, ...]
    group: Hashable


@dataclass(frozen=True)
class Dangling:
    """Drawn geometry that bounds nothing: the item, its dangling length, a point (2,) on it."""

    item: int
    source: str
    length: float
    location: np.ndarray
    group: Hashable


@dataclass(frozen=True)
class Material:
    """What the drawing shows: the regions, the dangling geometry left out, warnings (one line
    each: self-crossings with entity and point, fill boundaries that do not close, pieces without
    size), and the drawn (flattened) length per group, to tell what share was left out."""

    regions: tuple[MaterialRegion, ...]
    dangling: tuple[Dangling, ...] = ()
    warnings: tuple[str, ...] = ()
    drawn_length: dict = field(default_factory=dict)
    voided: tuple = ()  # the groups whose void was taken around their point (``void_at``)


def material_regions(
    items: Sequence[Drawn | tuple], gap: float, chord: float, void_at: Mapping[Hashable, np.ndarray] | None = None
) -> Material:
    """The material of drawn geometry: the region rule and the fill rule over the noded arrangement
    of each group, conservative for curved pieces (the result contains the true material).

    Parameters
    ----------
    items : ``Drawn`` or tuples (segments, kind, source, group[, entity]); groups are read
        independently.
    gap : vertices closer than this are one, and ends within it of an edge join the edge (>= 0;
        at least 1e-9 of the drawing's diagonal is always used).
    chord : largest distance of a chord from its curve (> 0).
    void_at : per group, a point that must lie in void (a keep-in's start): when the rules make
        it material and it is not in the group's outermost component, that component's region is
        the group's one void and every other bounded face is material (``_void_around``).
    """
    drawn = [it if isinstance(it, Drawn) else Drawn(*it) for it in items]
    for it in drawn:
        if it.kind not in ("curve", "fill"):
            raise ValueError(f"{it.source}: kind must be 'curve' or 'fill', got {it.kind!r}")
    if not chord > 0 or not gap >= 0:
        raise ValueError(f"need chord > 0 and gap >= 0, got chord={chord}, gap={gap}")
    groups = {g: [k for k, it in enumerate(drawn) if it.group == g] for g in dict.fromkeys(it.group for it in drawn)}
    flat = {g: flatten_items([drawn[k].segments for k in index], chord) for g, index in groups.items()}
    vertices = [points for points, _, _ in flat.values() if len(points)]
    diag = float(np.linalg.norm(np.ptp(np.concatenate(vertices), axis=0))) if vertices else 0.0
    regions: list[MaterialRegion] = []
    dangling: list[Dangling] = []
    warnings: list[str] = []
    length: dict = {}
    voided = []
    for group, index in groups.items():
        point = None if void_at is None else void_at.get(group)
        found, loose, said, length[group], flipped = _group(
            drawn, index, flat[group], group, max(gap, FLOOR * diag), NOISE * diag, point
        )
        regions += found
        dangling += loose
        warnings += said
        voided += [group] if flipped else []
    return Material(tuple(regions), tuple(dangling), tuple(warnings), length, tuple(voided))


def _group(drawn: list[Drawn], index: list[int], flat, group: Hashable, tol: float, noise: float, point=None):
    """(regions, dangling, warnings, drawn length, voided around ``point``) of the items ``index``
    of one group, whose flattened chords are ``flat`` (points, rows, items that failed)."""
    points, rows, failed = flat
    said = [f"{drawn[index[k]].source}: no size (zero-length or degenerate pieces); not read" for k in failed]
    if not len(rows.u):
        return [], [], said, 0.0, False
    rows.item = np.asarray(index)[rows.item]  # rows name input items from here on
    noded = node(points, rows, tol)
    said += _crossing_warnings(drawn, noded.crossings)
    faces = build_faces(noded.points, noded.edges)
    lengths = np.hypot(*(noded.points[noded.edges[:, 1]] - noded.points[noded.edges[:, 0]]).T)
    loose = _dangling(drawn, noded, faces, lengths, tol, group)
    fills, opened = _fills(drawn, noded)
    said += [
        f"{s}: fill boundary does not close within the gap tolerance {tol:.3g}; read as drawn lines" for s in opened
    ]
    material, divided = _classify(noded, faces, fills, tol)
    flipped = point is not None and _void_around(faces, material, divided, np.asarray(point, dtype=float))
    said += _divided_warnings(drawn, noded, faces, divided)
    regions = _conservative(_pieces(noded, faces, material, noise))
    named = [
        MaterialRegion(
            outline,
            tuple(holes),
            tuple(sorted(its)),
            tuple(drawn[k].source for k in sorted(its)),
            tuple(sorted(hole_its)),
            group,
        )
        for outline, holes, its, hole_its in regions
    ]
    return named, loose, said, float(lengths[noded.origin_edge].sum()), flipped


def _crossing_warnings(drawn: list[Drawn], crossings) -> list[str]:
    """One warning per item whose own edges cross: the first crossing point and how many more."""
    by_item: dict[int, list[np.ndarray]] = {}
    for k, at in crossings:
        by_item.setdefault(k, []).append(at)
    out = []
    for item, pts in sorted(by_item.items()):
        more = f" (and {len(pts) - 1} more places)" if len(pts) > 1 else ""
        out.append(
            f"{drawn[item].source}: crosses itself at ({pts[0][0]:.6g}, {pts[0][1]:.6g}){more}; "
            f"read as the union of the faces it encloses"
        )
    return out


SAID_DIVIDED = 3  # divided holes described one by one; more are counted in the last warning


def _divided_warnings(drawn: list[Drawn], noded: Noded, faces: Faces, divided: dict[int, int]) -> list[str]:
    """A warning per divided hole (``_divided_holes``; the first SAID_DIVIDED, then how many more):
    its entities, where it is, how many faces."""
    if not len(divided):
        return []
    component_of_edge = np.full(len(noded.edges), -1)
    component_of_edge[faces.kept] = faces.component[faces.cycle[0::2]]
    out = []
    for c, n_faces in list(divided.items())[:SAID_DIVIDED]:
        edges = np.flatnonzero(component_of_edge == c)
        rows = component_of_edge[noded.origin_edge] == c
        names = [drawn[k].source for k in sorted({int(k) for k in noded.origin_item[rows]})]
        xy = faces.points[noded.edges[edges].ravel()]
        grid = 10.0 ** np.floor(np.log10(max(float(np.ptp(xy, axis=0).max()), 1e-300) * 1e-4))
        at = np.round(0.5 * (xy.min(axis=0) + xy.max(axis=0)) / grid) * grid + 0.0  # the box's middle, no -0
        more = f" and {len(names) - 2} more" if len(names) > 2 else ""
        out.append(
            f"{', '.join(names[:2])}{more}: the hole around ({at[0]:.6g}, {at[1]:.6g}) is divided into {n_faces} "
            f"faces by lines inside it, and which of them are parts is not drawn: all of it read as material. "
            f"Draw a part inside a hole clear of its edge, hatch it, or give it its own layer (--separate-layers); "
            f"leave construction lines out (--obstacle-layers)"
        )
    if len(divided) > SAID_DIVIDED:
        out[-1] += f" ({len(divided) - SAID_DIVIDED} more holes are divided and read so too)"
    return out


def _dangling(drawn, noded: Noded, faces: Faces, lengths, tol: float, group) -> list[Dangling]:
    """Per item, the drawn length on edges that bound no face, and the middle of its longest."""
    loose = np.zeros(len(noded.edges), dtype=bool)
    loose[faces.dangling] = True
    pick = np.flatnonzero(loose[noded.origin_edge])
    if not len(pick):
        return []
    item, edge = noded.origin_item[pick], noded.origin_edge[pick]
    order = np.lexsort((-lengths[edge], item))  # per item, its longest dangling edge first
    item, edge = item[order], edge[order]
    first = np.flatnonzero(np.diff(item, prepend=-1))
    total = np.add.reduceat(lengths[edge], first)
    out = []
    for k, start, length in zip(item[first], first, total):
        if length > tol:
            ends = noded.edges[edge[start]]
            where = 0.5 * (noded.points[ends[0]] + noded.points[ends[1]])
            out.append(Dangling(int(k), drawn[k].source, float(length), where, group))
    return out


def _fills(drawn, noded: Noded) -> tuple[dict[int, int], list[str]]:
    """Fill entity (an id per ``entity``, else per source) of each closed fill item, and the
    sources of fill paths that do not close (a vertex where an odd number of its edges meet)."""
    closed: dict[int, int] = {}
    ids: dict[Hashable, int] = {}
    opened: list[str] = []
    for k in sorted({int(k) for k in noded.origin_item if drawn[k].kind == "fill"}):
        edges, count = np.unique(noded.origin_edge[noded.origin_item == k], return_counts=True)
        degree = np.bincount(noded.edges[edges[count % 2 == 1]].ravel(), minlength=len(noded.points))
        if np.any(degree % 2):
            opened.append(drawn[k].source)
        else:
            key = drawn[k].source if drawn[k].entity is None else drawn[k].entity
            closed[k] = ids.setdefault(key, len(ids))
    return closed, list(dict.fromkeys(opened))


def _classify(noded: Noded, faces: Faces, fills: dict[int, int], thin: float) -> tuple[np.ndarray, dict[int, int]]:
    """(material flag per face ((C + 1,), the last one the unbounded face), the divided holes and
    their faces' count):
    the region rule (a bounded face of a component at even depth, or of a divided hole), or some
    fill entity's paths surrounding it an odd number of times."""
    bounded = ~faces.outer
    filled: np.ndarray = np.zeros(faces.unbounded + 1, dtype=bool)
    entity = np.array([fills.get(int(k), -1) for k in noded.origin_item])
    position = np.full(len(noded.edges), -1)
    position[faces.kept] = np.arange(len(faces.kept))
    on = (entity >= 0) & (position[noded.origin_edge] >= 0)
    if on.any():
        toggle = np.zeros((len(faces.kept), max(fills.values()) + 1), dtype=bool)
        np.logical_xor.at(toggle, (position[noded.origin_edge[on]], entity[on]), True)
        filled = np.asarray(face_parity(faces, toggle).any(axis=1))
    divided = _divided_holes(faces, filled, thin)
    material = np.zeros(faces.unbounded + 1, dtype=bool)
    is_material = faces.depth % 2 == 0
    is_material[list(divided)] = True
    material[:-1] = bounded & is_material[faces.component]
    return material | filled, divided


def _divided_holes(faces: Faces, filled: np.ndarray, thin: float) -> dict[int, int]:
    """The components at odd depth (holes) whose lines divide them into two or more faces wider
    than ``thin`` (the gap tolerance: thinner ones are slivers the snapping left), none of them
    filled (component -> that count). Which of those faces are parts is not drawn: a bar
    across a window, a pin resting on a bore's wall, a wheel's spokes all look like this, and so do
    the centre lines of a bore. Reading them all as material is the only reading that never
    certifies a curve through a part (and a hole's inside is reached only by a path that starts
    there)."""
    bounded = np.flatnonzero(~faces.outer)
    if not len(bounded):
        return {}
    lengths = np.hypot(*(faces.points[faces.dest] - faces.points[faces.origin]).T)
    perimeter = np.bincount(faces.cycle, lengths, minlength=faces.unbounded)
    # wider than thin: a strip w x L has 2 A / P ~ w
    wide = bounded[2.0 * faces.area[bounded] > thin * perimeter[bounded]]
    n_comp = len(faces.depth)
    count = np.bincount(faces.component[wide], minlength=n_comp)
    any_filled = np.zeros(n_comp, dtype=bool)
    np.logical_or.at(any_filled, faces.component[bounded], filled[bounded])
    divided = np.flatnonzero((faces.depth % 2 == 1) & (count > 1) & ~any_filled)
    return {int(c): int(count[c]) for c in divided}


def _void_around(faces: Faces, material: np.ndarray, divided: dict[int, int], point: np.ndarray) -> bool:
    """Make the region of the component whose bounded face holds ``point`` the one void (in place:
    ``material``, and ``divided`` loses that component), when the rules read it as material and
    it is not an outermost component. A keep-in drawn with wall thickness is two nested outlines,
    and even-odd reads the inside of the inner one as a cut-out; with the path's start there, the
    inner outline is the keep-in and the wall between the two is material (so is every other
    face, none of which a curve from the point can reach). True when it did."""
    holders = faces_holding(faces, point)
    if not len(holders):
        return False
    face = int(holders[np.argmin(faces.area[holders])])
    component = int(faces.component[face])
    if not material[face] or faces.depth[component] == 0:
        return False
    material[:-1] = ~faces.outer & (faces.component != component)
    divided.pop(component, None)
    return True


@dataclass
class _Piece:
    """One region before the union: its traced rings (outline first, counter-clockwise, then holes,
    clockwise; exact vertices), the same rings pushed away from the material, the sagitta
    rectangles (k, 4, 2) of the original chords of its pushed boundary edges, and its items."""

    rings: list[np.ndarray]
    pushed: list[np.ndarray]
    rects: np.ndarray
    items: set
    hole_items: set

    @property
    def hot(self) -> bool:
        return len(self.rects) > 0


def _pieces(noded: Noded, faces: Faces, material: np.ndarray, noise: float) -> list[_Piece]:
    """The regions of the material faces, each with its rings, pushed rings and rectangles."""
    hb, size, cycle_area, region = boundary_cycles(faces, material)
    if not len(hb):
        return []
    edge = faces.kept[hb // 2]
    push = np.where(hb % 2 == 0, noded.push_right[edge], noded.push_left[edge])  # right: away from material
    push = np.where(push > noise, push, 0.0)
    cuts = np.cumsum(size)[:-1]
    start = np.r_[0, cuts]
    cycle_region = region[faces.face[hb[start]]]
    vertex = faces.origin[hb]
    key, count = np.unique(np.repeat(np.arange(len(size)), size) * len(noded.points) + vertex, return_counts=True)
    pinched = set((key[count > 1] // len(noded.points)).tolist())  # cycles that pass a vertex twice
    rings, pushes, ring_region, areas = [], [], [], []
    for c, (ring, p) in enumerate(zip(np.split(noded.points[vertex], cuts), np.split(push, cuts))):
        parts = split_pinches(ring, p) if c in pinched else [(ring, p)]
        for part, part_push in parts:
            rings.append(part)
            pushes.append(part_push)
            ring_region.append(int(cycle_region[c]))
            areas.append(ring_area(part) if c in pinched else cycle_area[c])
    area = np.array(areas)
    items, hole_items = _members(noded, faces, material, region, hb, np.repeat(cycle_area, size) < 0)
    rects = _rectangles(noded, region[faces.face[hb]], edge, push > 0)
    by_region: dict[int, list[int]] = {}
    for c, reg in enumerate(ring_region):
        by_region.setdefault(reg, []).append(c)
    out = []
    for reg, members in by_region.items():
        for n, (outer, holes) in enumerate(_outlines([rings[c] for c in members], area[members])):
            own = [members[outer]] + [members[h] for h in holes]
            pushed = [
                conservative_ring(FlatRing(rings[c], np.zeros(len(rings[c])), pushes[c]), material_left=True)
                if pushes[c].any()
                else rings[c]
                for c in own
            ]
            pushed = pushed[:1] + [h for h in pushed[1:] if ring_area(h) < 0]  # a hole pushed inside out closed up
            mine = rects.get(reg, np.zeros((0, 4, 2))) if n == 0 else np.zeros((0, 4, 2))
            out.append(_Piece([rings[c] for c in own], pushed, mine, items.get(reg, set()), hole_items.get(reg, set())))
    return out


def _rectangles(noded: Noded, region_of_half: np.ndarray, edge: np.ndarray, hot: np.ndarray) -> dict[int, np.ndarray]:
    """Per region, the rectangles (k, 4, 2) over the original chords of its pushed boundary edges,
    widened by their slack: the true curve of a chord lies in its rectangle, also beyond the points
    where the chord was split, which the pushed rings alone do not promise."""
    reg_of_edge = np.full(len(noded.edges), -1)
    reg_of_edge[edge[hot]] = region_of_half[hot]
    row = np.flatnonzero(reg_of_edge[noded.origin_edge] >= 0)
    if not len(row):
        return {}
    chord, reg = noded.origin_chord[row], reg_of_edge[noded.origin_edge[row]]
    key, first = np.unique(reg.astype(np.int64) * len(noded.chords.a) + chord, return_index=True)
    slack = np.zeros(len(key))
    np.maximum.at(
        slack, np.searchsorted(key, reg.astype(np.int64) * len(noded.chords.a) + chord), noded.origin_slack[row]
    )
    chord, reg = chord[first], reg[first]
    a, b = noded.chords.a[chord], noded.chords.b[chord]
    d = b - a
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]  # to the left
    up = normal * (noded.chords.left[chord] + slack)[:, None]
    down = normal * (noded.chords.right[chord] + slack)[:, None]
    quads = np.stack([a - down, b - down, b + up, a + up], axis=1)  # counter-clockwise
    return {int(r): quads[reg == r] for r in np.unique(reg)}


def _outlines(rings: list[np.ndarray], area: np.ndarray) -> list[tuple[int, list[int]]]:
    """(outline, holes) as indices into ``rings``: the counter-clockwise ring is the outline, the
    clockwise ones its holes; several outlines (rare) share the holes by position."""
    outer = [k for k, a in enumerate(area) if a > 0]
    holes = [k for k, a in enumerate(area) if a < 0]
    if len(outer) == 1:
        return [(outer[0], holes)]
    out = []
    for k in sorted(outer, key=lambda k: area[k]):  # smallest first
        mine = [h for h in holes if inside(interior_point([rings[h]]), [rings[k]])[0]]
        holes = [h for h in holes if h not in mine]
        out.append((k, mine))
    return out


def _members(noded: Noded, faces: Faces, material, region, hb, on_hole) -> tuple[dict, dict]:
    """Per region: the items with an edge on its faces, and the items with an edge on its holes."""
    position = np.full(len(noded.edges), -1)
    position[faces.kept] = np.arange(len(faces.kept))
    at = position[noded.origin_edge]
    kept = at >= 0
    items: dict[int, set[int]] = {}
    for side in (0, 1):
        f = faces.face[2 * at[kept] + side]
        ok = material[f]
        for reg, item in set(zip(region[f[ok]].tolist(), noded.origin_item[kept][ok].tolist())):
            items.setdefault(reg, set()).add(item)
    hole_region = np.full(len(noded.edges), -1)
    hole_region[faces.kept[hb[on_hole] // 2]] = region[faces.face[hb[on_hole]]]
    reg = hole_region[noded.origin_edge]
    hole_items: dict[int, set[int]] = {}
    for r, item in set(zip(reg[reg >= 0].tolist(), noded.origin_item[reg >= 0].tolist())):
        hole_items.setdefault(r, set()).add(item)
    return items, hole_items


def _conservative(pieces: list[_Piece]) -> list[tuple]:
    """(outline, holes, items, hole items) per region. Regions without pushed edges pass through
    with their exact rings; the others, and every region whose box meets theirs, are unioned per
    cluster of meeting boxes with their pushed rings and rectangles."""
    hot = np.array([p.hot for p in pieces], dtype=bool)
    if not hot.any():
        return [(p.rings[0], p.rings[1:], p.items, p.hole_items) for p in pieces]
    extent = [np.concatenate([*p.pushed, p.rects.reshape(-1, 2)]) for p in pieces]
    lo = np.array([e.min(axis=0) for e in extent])
    hi = np.array([e.max(axis=0) for e in extent])
    h = np.flatnonzero(hot)
    meet = np.all(lo[:, None, :] <= hi[None, h, :], axis=2) & np.all(hi[:, None, :] >= lo[None, h, :], axis=2)
    i, j = np.nonzero(meet)  # piece i meets hot piece h[j]
    n = len(pieces)
    cluster = component_labels(n, i, h[j])
    joined = np.zeros(n, dtype=bool)
    joined[i] = True
    out = [(p.rings[0], p.rings[1:], p.items, p.hole_items) for k, p in enumerate(pieces) if not joined[k]]
    for c in np.unique(cluster[joined]):
        out += _union([pieces[k] for k in np.flatnonzero(joined & (cluster == c))])
    return out


def _union(pieces: list[_Piece]) -> list[tuple]:
    """The union of the pieces' exact rings, pushed rings and rectangles (manifold3d CrossSection,
    positive fill), grown by a few grid steps so that rounding never shrinks it; vertices within
    rounding of a known vertex get its exact coordinates back. Items follow the pieces into the
    part that holds a point inside them."""
    import manifold3d
    from scipy.spatial import cKDTree

    known = np.concatenate([r for p in pieces for r in [*p.rings, *p.pushed, p.rects.reshape(-1, 2)]])
    center = 0.5 * (known.min(axis=0) + known.max(axis=0))
    scale = max(float(np.abs(known - center).max()) / _GRID, 1e-300)
    sections = []
    for p in pieces:
        sections.append(manifold3d.CrossSection([(r - center) / scale for r in p.rings], manifold3d.FillRule.Positive))
        sections.append(manifold3d.CrossSection([(r - center) / scale for r in p.pushed], manifold3d.FillRule.Positive))
        if len(p.rects):
            sections.append(
                manifold3d.CrossSection([(q - center) / scale for q in p.rects], manifold3d.FillRule.Positive)
            )
    union = manifold3d.CrossSection.batch_boolean(sections, manifold3d.OpType.Add)
    grown = union.offset(_MARGIN, manifold3d.JoinType.Miter, miter_limit=4.0)
    tree = cKDTree((known - center) / scale)
    found: list[tuple] = []
    for comp in grown.decompose():
        polys = []
        for poly in comp.to_polygons():
            q = np.asarray(poly, dtype=float)
            dist, index = tree.query(q)
            exact = dist <= 6 * _MARGIN
            q = np.where(exact[:, None], known[index], q * scale + center)
            if exact.any():  # begin where the traced ring begins, as far as it survived
                q = np.roll(q, -int(np.argmin(np.where(exact, index, len(known)))), axis=0)
            q = q[np.any(q != np.roll(q, 1, axis=0), axis=1)]
            polys += [part for part, _ in split_pinches(q, np.zeros(len(q))) if len(part) >= 3]
        area = np.array([ring_area(q) for q in polys])
        for outer, holes in _outlines(polys, area):
            found.append((polys[outer], [polys[k] for k in holes], set(), set()))
    if not found:
        return []
    lo = np.array([f[0].min(axis=0) for f in found]).reshape(-1, 2)
    hi = np.array([f[0].max(axis=0) for f in found]).reshape(-1, 2)
    for p in pieces:
        probe = interior_point(p.rings)
        near = np.flatnonzero(np.all((lo <= probe) & (probe <= hi), axis=1))
        home = [found[k] for k in near if inside(probe, [found[k][0], *found[k][1]])[0]] or found[:1]
        home[0][2].update(p.items)
        home[0][3].update(p.hole_items)
    return found
