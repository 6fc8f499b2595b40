"""The obstacles of a drawing from the planar arrangement of everything drawn on the obstacle
layers (``geometry.arrangement``): each converted shape becomes one drawn item (fills of HATCH,
SOLID, TRACE, 3DFACE and wide polylines are material, everything else is linework that encloses
regions), the material regions become obstacles named after their entities, and the geometry
that bounds nothing is reported with its length and a location.

**Keep-in.** The shapes of a keep-in layer are read as linework in a group of their own, inside a
frame well outside everything drawn: the frame is material, the keep-in outline a hole in it and
the keep-in's cut-outs islands again (even-odd), so the obstacle "keep-in LAYER" is the frame
with the keep-in outline as its hole, pushed inward where the outline is curved, and the
distance kernel, the certified clearance and the guarantee cover the keep-in boundary as they
cover any obstacle.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.arrangement import Drawn, Material, MaterialRegion, material_regions
from splinesynth.geometry.arrangement.faces import ring_area
from splinesynth.geometry.arrangement.segments import Line
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.dxf.entities import Found, Shape, Skip
from splinesynth.io.dxf.tally import Tally
from splinesynth.model.settings import LimitsSettings, check

SKIPPED_SHARE = 0.03  # more of the drawn length left out than this is said prominently
KEEP_IN = "keep-in"  # the group tag of the keep-in layer's items


@dataclass(frozen=True)
class ContourInfo:
    """One ring of the material read (an outline or a hole of an obstacle): its layer, the DXF
    types and labels of the entities that draw it, whether it is a hole, its vertex count and area."""

    layer: str
    kinds: tuple[str, ...]
    sources: tuple[str, ...]
    hole: bool
    vertices: int
    area: float


@dataclass
class MaterialRead:
    """What the arrangement gave: obstacles (output units), one ContourInfo per ring, the unused
    geometry as polylines (output units, for the inspect picture), the share of the drawn length
    left out, how many regions there were, and a line about the keep-in region."""

    obstacles: list[Obstacle] = field(default_factory=list)
    contours: list[ContourInfo] = field(default_factory=list)
    unused: list[np.ndarray] = field(default_factory=list)
    unused_share: float = 0.0
    regions: int = 0
    keep_in: str = ""


def drawn_items(
    shapes: list[tuple[Shape, Found]], separate_layers: bool, group=None, fills: bool = True
) -> list[Drawn]:
    """One drawn item per shape; fills stay fills when ``fills`` (a keep-in is read as linework)."""
    return [
        Drawn(
            shape.segments,
            "fill" if shape.fill and fills else "curve",
            f"{found.label} on layer {found.layer}",
            group if group is not None else (found.layer if separate_layers else ""),
            (id(found), shape.part),
        )
        for shape, found in shapes
    ]


def _frame(points: np.ndarray) -> list[Line]:
    """A rectangle around the points, a drawing's size away from them on every side."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    grow = float(np.max(hi - lo)) + 1.0
    lo, hi = lo - grow, hi + grow
    corners = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]], dtype=float)
    return [Line(corners[i], corners[(i + 1) % 4]) for i in range(4)]


def read_material(
    shapes: list[tuple[Shape, Found]],
    keep_in: list[tuple[Shape, Found]],
    *,
    keep_in_layer: str | None,
    extent: np.ndarray,
    gap: float,
    chord: float,
    scale: float,
    separate_layers: bool,
    tally: Tally,
    limits: LimitsSettings,
    start: np.ndarray | None = None,
) -> MaterialRead:
    """Obstacles from the shapes of the obstacle layers (and the keep-in layer's, around
    ``extent`` (k, 2): all drawn points); outcomes, skips and warnings go to ``tally``. ``start``
    (drawing units), the route's start: a keep-in drawn with wall thickness (its start inside
    the inner outline, which even-odd reads as a cut-out) is the region around it."""
    items = drawn_items(shapes, separate_layers)
    founds = [found for _, found in shapes]
    keep_group = (KEEP_IN, keep_in_layer)
    if keep_in_layer is not None:
        items += drawn_items(keep_in, separate_layers, group=keep_group, fills=False)
        founds += [found for _, found in keep_in]
        frame = _frame(extent)
        items.append(Drawn(frame, "curve", "keep-in frame", keep_group))
    out = MaterialRead()
    if not items:
        return out
    void_at: dict[Hashable, np.ndarray] | None = None
    if keep_in_layer is not None and start is not None:
        void_at = {keep_group: np.asarray(start, dtype=float)[:2]}
    material = material_regions(items, gap, chord, void_at)
    for message in material.warnings:
        tally.say(message + (f" (drawing units {1 / scale:.6g} x output)" if scale != 1.0 else ""))
    kept = [r for r in material.regions if r.group != keep_group]
    out.regions = len(kept)
    check(
        limits,
        "vertices",
        sum(len(r.outline) + sum(len(h) for h in r.holes) for r in material.regions),
        str(tally.path),
        "the obstacle contours' vertices",
    )
    closed = [shape.closed for shape, _ in shapes + (keep_in if keep_in_layer is not None else [])]
    used = _outcomes(material, founds, items, closed, keep_group, tally, gap, scale)
    frame_length = 0.0
    if keep_in_layer is not None:
        frame_length = sum(float(np.hypot(*(s.b - s.a))) for s in frame)
        out.obstacles += _keep_in(material, keep_group, keep_in_layer, founds, scale, tally)
        n_cut = sum(1 for r in material.regions if r.group == keep_group) - 1
        out.keep_in = f"layer {keep_in_layer}: the curve stays inside its outline; {n_cut} cut-outs are obstacles"
        if keep_group in material.voided:
            out.keep_in = (
                f"layer {keep_in_layer}: drawn with wall thickness: the curve stays inside the inner outline "
                f"around the route's start; {n_cut} cut-outs are obstacles"
            )
            tally.say(
                f"keep-in layer {keep_in_layer} draws a wall (the route starts inside an inner outline, which "
                f"even-odd reads as a cut-out): the curve stays inside that inner outline"
            )
    out.obstacles += _obstacles(kept, founds, scale, tally)
    out.contours = _contours(kept, founds, items, scale)
    left_out = [d.item for d in material.dangling if d.item < len(founds) and id(founds[d.item]) not in used]
    out.unused, out.unused_share = _unused(material, items, left_out, chord, scale, frame_length, tally)
    return out


def _outcomes(
    material: Material, founds: list[Found], items: list[Drawn], closed: list[bool], keep_group, tally, gap, scale
):
    """Per entity: outline, hole or fill for what bounds material; what bounds nothing is
    skipped with its length and a location (a closed shape then has no area: a zero-width face or
    polyline), or noted when the entity is used elsewhere (a spur). Returns the ids of the
    entities used."""
    used: set[int] = set()
    for region in material.regions:
        holes = set(region.hole_items)
        for k in region.items + region.hole_items:
            if k >= len(founds):
                continue  # the keep-in frame
            if region.group == keep_group:
                what = "keep-in"
            else:
                what = "hole" if k in holes else "fill" if items[k].kind == "fill" else "outline"
            tally.outcome(founds[k], what)
            used.add(id(founds[k]))
    loose: dict[int, list] = {}
    for d in material.dangling:
        if d.item < len(founds):
            entry = loose.setdefault(id(founds[d.item]), [founds[d.item], 0.0, d.location, True])
            entry[1] += d.length
            entry[3] = entry[3] and closed[d.item]
    reason = f"bounds nothing: its ends meet no other geometry within the gap tolerance {gap * scale:.3g}"
    spurs: dict[str, list] = {}
    for found, length, at, flat in loose.values():
        detail = f", {length * scale:.4g} long, at ({at[0] * scale:.6g}, {at[1] * scale:.6g})"
        if id(found) in used:
            spurs.setdefault(found.layer, []).append((found.label, length, detail))
        else:
            tally.skip(found, Skip("encloses no area (a closed shape of zero width)" if flat else reason), detail)
    for layer, parts in sorted(spurs.items()):
        label, _, detail = max(parts, key=lambda p: p[1])
        if len(parts) == 1:
            tally.say(
                f"layer {layer}: {label} bounds material but runs on where it bounds nothing (a spur{detail}); "
                f"that part is left out"
            )
        else:
            tally.say(
                f"layer {layer}: {len(parts)} entities bound material but run on where they bound nothing (spurs, "
                f"{sum(p[1] for p in parts) * scale:.4g} long in all; the longest: {label}{detail}); those parts "
                f"are left out"
            )
    seen = used | {id(entry[0]) for entry in loose.values()}
    for k, found in enumerate(founds):
        if id(found) in seen:
            continue
        seen.add(id(found))
        size = np.concatenate([s.hull() for s in items[k].segments])
        if not np.ptp(size, axis=0).any():
            tally.skip(found, Skip("zero size"))
        elif any(w.startswith(items[k].source + ": no size") for w in material.warnings):
            tally.skip(found, Skip("no size (zero-length or degenerate pieces)"))
        else:
            tally.outcome(found, "inside a hole")
    return used


def _label(region: MaterialRegion, founds: list[Found]) -> tuple[list[str], str]:
    """(entity labels, layer) of a region's outline items (all its items if none), in order."""
    holes = set(region.hole_items)
    members = [founds[k] for k in region.items if k < len(founds) and k not in holes] or [
        founds[k] for k in region.items if k < len(founds)
    ]
    labels = list(dict.fromkeys(f.label for f in members)) or ["contour"]
    layer = "+".join(sorted({f.layer for f in members})) or str(region.group)
    return labels, layer


def _obstacles(regions: list[MaterialRegion], founds: list[Found], scale: float, tally: Tally) -> list[Obstacle]:
    """Obstacles (scaled to the output units, split into convex pieces) named after their entities."""
    obstacles = []
    for region in regions:
        labels, layer = _label(region, founds)
        source = f"{tally.path}: {labels[0]}" + (f" + {len(labels) - 1} more" if len(labels) > 1 else "")
        try:
            obstacles.append(
                Obstacle.from_polygon(
                    region.outline * scale, [h * scale for h in region.holes], source=source, layer=layer
                )
            )
        except InputError as exc:
            tally.skipped.append(f"{source}: dropped after the union ({exc})")
    return obstacles


def _keep_in(material: Material, group, layer: str, founds: list[Found], scale: float, tally: Tally) -> list[Obstacle]:
    """The frame with the keep-in outline as its hole, and the keep-in's cut-outs."""
    mine = [r for r in material.regions if r.group == group]
    frame = max(mine, key=lambda r: ring_area(r.outline))
    if not frame.holes:
        raise InputError(
            f"{tally.path}: the keep-in layer {layer} encloses no region (no closed outline on it, "
            f"or its lines do not meet within the gap tolerance)"
        )
    obstacles = [
        Obstacle.from_polygon(
            frame.outline * scale,
            [h * scale for h in frame.holes],
            source=f"{tally.path}: keep-in {layer}",
            layer=layer,
        )
    ]
    for region in mine:
        if region is frame:
            continue
        labels, _ = _label(region, founds)
        obstacles.append(
            Obstacle.from_polygon(
                region.outline * scale,
                [h * scale for h in region.holes],
                source=f"{tally.path}: keep-in {layer}: cut-out {labels[0]}",
                layer=layer,
            )
        )
    return obstacles


def _contours(
    regions: list[MaterialRegion], founds: list[Found], items: list[Drawn], scale: float
) -> list[ContourInfo]:
    """One ContourInfo per ring; a hole names the hole items that lie within its box."""
    out = []
    for region in regions:
        holes = set(region.hole_items)
        outer = [founds[k] for k in region.items if k not in holes and k < len(founds)] or [
            founds[k] for k in region.items if k < len(founds)
        ]
        out.append(_info(outer, str(region.group), False, region.outline, scale))
        boxes = {k: np.concatenate([s.hull() for s in items[k].segments]) for k in region.hole_items if k < len(founds)}
        for ring in region.holes:
            lo, hi = ring.min(axis=0), ring.max(axis=0)
            pad = 1e-6 * float(np.max(hi - lo))
            near = [
                founds[k]
                for k, box in boxes.items()
                if np.all(box.min(axis=0) <= hi + pad) and np.all(box.max(axis=0) >= lo - pad)
            ]
            out.append(_info(near or [founds[k] for k in boxes], str(region.group), True, ring, scale))
    return out


def _info(members: list[Found], group: str, hole: bool, ring: np.ndarray, scale: float) -> ContourInfo:
    members = list(dict.fromkeys(members))
    layer = "+".join(sorted({f.layer for f in members})) or group
    return ContourInfo(
        layer,
        tuple(f.dxftype for f in members),
        tuple(f.label for f in members),
        hole,
        len(ring),
        abs(ring_area(ring)) * scale**2,
    )


def _unused(material: Material, items: list[Drawn], left_out: list[int], chord, scale, frame: float, tally: Tally):
    """(polylines of the entities left out, the share of the drawn length that bounds nothing);
    a share above SKIPPED_SHARE is the first warning of the read: how much, on which layers, where."""
    total = sum(material.drawn_length.values()) - frame
    lines = []
    for k in dict.fromkeys(left_out):
        for seg in items[k].segments:
            try:
                lines.append(seg.flatten(chord)[0] * scale)
            except ValueError:
                continue
    left = sum(d.length for d in material.dangling)
    share = left / total if total > 0 else 0.0
    if share > SKIPPED_SHARE:
        by_layer: dict[str, float] = {}
        for d in material.dangling:
            layer = items[d.item].source.rpartition(" on layer ")[2]
            by_layer[layer] = by_layer.get(layer, 0.0) + d.length
        worst = max(material.dangling, key=lambda d: d.length)
        layers = ", ".join(f"{name} ({length * scale:.4g})" for name, length in sorted(by_layer.items()))
        tally.headline.append(
            f"{tally.path}: NOT USED: {100 * share:.0f}% of the drawn length ({left * scale:.4g} of "
            f"{total * scale:.4g}) bounds no region and is not an obstacle, on layers {layers}; e.g. "
            f"{worst.source} at ({worst.location[0] * scale:.6g}, {worst.location[1] * scale:.6g}). "
            f"Lines whose ends miss other geometry by more than the gap tolerance, and shapes without "
            f"area, bound nothing: check --gap-tolerance, or look at `splinesynth inspect --png`",
        )
    return lines, share
