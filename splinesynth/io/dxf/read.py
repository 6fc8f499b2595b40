"""Read a drawing: obstacles (the material everything drawn off the path layer shows, by the
planar arrangement of ``io.dxf.material``: regions enclosed by linework, T-junctions included,
fills as material, holes by nesting, flattened conservatively, split into convex pieces), an
optional keep-in region, the path (``io.dxf.path``) and the waypoints drawn as POINTs on
PATH_THROUGH (``io.dxf.waypoints``). Opening the file and the damaged-file
rule live in ``io.dxf.document``, the entity converters in ``io.dxf.entities``.

3D drawings: MESH entities and polyface POLYLINEs on the obstacle layers are solid obstacles
(``dxf_solids``) when the drawing has no planar region; then the path is 3D, (m, 3), a flat one
at its own z. A drawing that has both keeps its planar regions (it reads exactly as before) and
skips the solids with a warning that counts the regions. Around planar regions a path that is
not flat in z is skipped ("not in the XY plane") and a flat one read as (m, 2)."""

from __future__ import annotations

import fnmatch
import inspect
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.dxf.collect import Collected
from splinesynth.io.dxf.document import load_document
from splinesynth.io.dxf.entities import Found, Skip, one_line
from splinesynth.io.dxf.material import ContourInfo, read_material
from splinesynth.io.dxf.path import is_flat, one_path, path_hint
from splinesynth.io.dxf.solids import mesh_obstacles, not_planar
from splinesynth.io.dxf.tally import Tally
from splinesynth.io.dxf.waypoints import drawn_waypoints
from splinesynth.io.readers import Scene
from splinesynth.model.settings import LimitsSettings, check

__all__ = ["ContourInfo", "Drawing", "DrawingWarning", "load_document", "read_drawing", "read_scene"]

INSUNITS = {
    0: "unitless",
    1: "in",
    2: "ft",
    3: "mi",
    4: "mm",
    5: "cm",
    6: "m",
    7: "km",
    8: "uin",
    9: "mil",
    10: "yd",
    11: "A",
    12: "nm",
    13: "um",
    14: "dm",
}
UNIT_CODES = {name: code for code, name in INSUNITS.items()} | {"inch": 1, "feet": 2, "foot": 2, "micron": 13}
GAP_FRACTION = 1e-5  # default gap tolerance: this share of the drawing's diagonal
CHORD_FRACTION = 1e-4  # default chordal tolerance, likewise


class DrawingWarning(UserWarning):
    """Something in a drawing was repaired, skipped or guessed; the message says what."""


@dataclass(frozen=True)
class Drawing:
    """What a drawing holds for us: obstacles (planar, or all solid), the path polyline (m, 2), or
    (m, 3) around solids, or None, units. Lengths are in ``units`` (``scale`` times the drawing's
    own ``drawing_units``); the tolerances used are recorded; ``skipped`` and ``warnings`` say
    what was left out and why (``skips``: the same as (label, layer, type, reason, detail));
    ``entities`` counts (layer, DXF type, outcome) for the inspect report, ``layers`` the
    entities per layer; ``unused`` is the geometry that bounds nothing (polylines) and
    ``unused_share`` its share of the drawn length; ``keep_in`` describes the keep-in region;
    ``path_hint`` and ``obstacle_hint`` say what the drawing has, for a refusal without them;
    ``through`` the waypoints drawn (POINTs on PATH_THROUGH, in drawing order, like ``path`` in
    dimension and units; None: none) and ``through_source`` where they come from, for messages."""

    obstacles: tuple[Obstacle, ...]
    path: np.ndarray | None
    units: str = "unitless"
    path_layer: str = "PATH"
    source: str = ""
    dxfversion: str = ""
    skipped: tuple[str, ...] = field(default=())
    warnings: tuple[str, ...] = field(default=())
    drawing_units: str = "unitless"
    scale: float = 1.0
    gap_tolerance: float = 0.0
    chord_tolerance: float = 0.0
    contours: tuple[ContourInfo, ...] = field(default=())
    entities: tuple[tuple[str, str, str, int], ...] = field(default=())
    path_source: str = ""
    obstacle_layers: tuple[str, ...] = ("*",)
    skips: tuple[tuple[str, str, str, str, str], ...] = field(default=())
    layers: tuple[tuple[str, int], ...] = field(default=())
    unused: tuple[np.ndarray, ...] = field(default=())
    unused_share: float = 0.0
    keep_in_layer: str | None = None
    keep_in: str = ""
    path_hint: str = ""
    obstacle_hint: str = ""
    through: np.ndarray | None = None
    through_source: str = ""


def _units(doc, path: Path, units: str | None) -> tuple[str, str, float, list[str]]:
    """(drawing units, output units, scale drawing -> output, notes)."""
    from ezdxf.units import InsertUnits, conversion_factor

    try:
        code = int(doc.header.get("$INSUNITS", 0))
    except (TypeError, ValueError):
        code = 0
    own = INSUNITS.get(code, "unitless")
    if units is None or units == own:
        return own, own, 1.0, []
    if units not in UNIT_CODES:
        raise InputError(f"{path}: unknown unit {units!r}; known: {', '.join(INSUNITS.values())}")
    if own == "unitless" or units == "unitless":
        return own, units, 1.0, [f"{path}: drawing units are {own}; coordinates taken as {units} unconverted"]
    return own, units, float(conversion_factor(InsertUnits(code), InsertUnits(UNIT_CODES[units]))), []


def _layer_matcher(patterns: Sequence[str], path_layer: str, keep_in_layer: str | None):
    pats = [p.casefold() for p in patterns]
    taken = {path_layer.casefold()} | ({keep_in_layer.casefold()} if keep_in_layer else set())

    def is_obstacle(layer: str) -> bool:
        key = layer.casefold()
        return key not in taken and any(fnmatch.fnmatchcase(key, p) for p in pats)

    return is_obstacle


SMALL_BESIDE_GAP = 4.0  # a shape less than this x the gap tolerance across is collapsed by the snapping


def _small_beside_the_gap(shapes, gap: float, scale: float, tally: Tally) -> None:
    """Warn of closed shapes less than SMALL_BESIDE_GAP x a given gap tolerance across: vertices
    closer than the gap become one, so such a part is merged, moved or lost without another word."""
    small = []
    for shape, found in shapes:
        if shape.closed:
            size = float(np.ptp(np.concatenate([s.hull() for s in shape.segments]), axis=0).max())
            if size < SMALL_BESIDE_GAP * gap:
                small.append((found, size))
    if small:
        found, size = min(small, key=lambda f: f[1])
        more = f" and {len(small) - 1} more" if len(small) > 1 else ""
        tally.say(
            f"{found.label} on layer {found.layer}{more}: {size * scale:.4g} across, less than "
            f"{SMALL_BESIDE_GAP:g} x the gap tolerance {gap * scale:.4g}: the snapping merges its vertices, so it "
            f"may be read moved, merged or not at all; lower --gap-tolerance"
        )


def read_drawing(path: str | Path, *args, **options) -> Drawing:
    """Read obstacles and the path of a DXF drawing (arguments: ``_read_drawing``). The reader's
    boundary: any failure that is not already an InputError (a damaged file can trip ezdxf or the
    geometry in ways no list foresees) becomes one naming the file and the exception type; the
    original stays chained for ``--debug``."""
    inspect.signature(_read_drawing).bind(path, *args, **options)  # a wrong call stays a TypeError
    try:
        return _read_drawing(path, *args, **options)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 -- MemoryError and RecursionError included
        raise InputError(f"{path}: cannot read the drawing ({one_line(exc)})") from exc


def _read_drawing(
    path: str | Path,
    path_layer: str = "PATH",
    *,
    obstacle_layers: Sequence[str] = ("*",),
    gap_tolerance: float | None = None,
    chord_tolerance: float | None = None,
    units: str | None = None,
    separate_layers: bool = False,
    limits: LimitsSettings | None = None,
    threshold: float = 0.05,
    keep_in_layer: str | None = None,
    accept_damaged: bool = False,
    route_start: Sequence[float] | None = None,
    route_end: Sequence[float] | None = None,
) -> Drawing:
    """Read obstacles and the path of a DXF drawing.

    Parameters
    ----------
    path_layer : the layer holding the path (case-insensitive).
    obstacle_layers : glob patterns (case-insensitive) of the layers whose geometry is obstacles.
    gap_tolerance : ends closer than this to a vertex or an edge of other geometry meet it: they
        are snapped onto it (output units; default 1e-5 of the drawing's diagonal).
    chord_tolerance : largest distance of a flattened curve from the true one (output units;
        default 1e-4 of the diagonal); the polygon always contains the true shape.
    units : convert to these units (``mm``, ``in``, ... ) from the drawing's $INSUNITS.
    separate_layers : read the regions of each layer on its own instead of over all obstacle layers.
    limits : file size, entity, vertex and piece limits (InputError beyond them; default LimitsSettings()).
    threshold : CoACD's concavity threshold for nonconvex solid obstacles (MESH, polyface).
    keep_in_layer : the curve must stay inside the outline drawn on this layer (case-insensitive);
        drawn with wall thickness (two nested outlines), inside the one around the route's start.
    route_start, route_end : the route's ends (output units) when they are not the drawn path's
        (``--start``, ``--end``): the keep-in's frame lies well outside them too.
    accept_damaged : read a file whose recovery lost numbers, and leave out unreadable entities and
        ones with coordinates that are not finite or beyond +-1e12, instead of refusing it.
    """
    path = Path(path)
    limits = LimitsSettings() if limits is None else limits
    if path.is_file():
        check(limits, "file_size", path.stat().st_size, str(path), "the file's bytes")
    if chord_tolerance is not None and not chord_tolerance > 0:
        raise InputError(f"{path}: chord tolerance must be > 0, got {chord_tolerance}")
    if gap_tolerance is not None and not gap_tolerance >= 0:
        raise InputError(f"{path}: gap tolerance must be >= 0, got {gap_tolerance}")
    if keep_in_layer is not None and keep_in_layer.casefold() == path_layer.casefold():
        raise InputError(f"{path}: the keep-in layer and the path layer are both {keep_in_layer}")
    doc, notes = load_document(path, accept_damaged)
    drawing_units, out_units, scale, unit_notes = _units(doc, path, units)
    tally = Tally(path)
    try:
        msp = doc.modelspace()
    except Exception as exc:  # noqa: BLE001 -- a recovered file may have lost its layouts
        raise InputError(f"{path}: no modelspace in the drawing ({one_line(exc)})") from None
    found = Collected(
        path_layer, keep_in_layer, _layer_matcher(obstacle_layers, path_layer, keep_in_layer), accept_damaged
    )
    found.walk(msp, tally, limits)
    layer_notes, obstacle_hint = _layer_check(found, obstacle_layers, path, path_layer, keep_in_layer)
    hull = [s.hull() for shape, _ in found.shapes + found.keep_in for s in shape.segments]  # the obstacles' extent
    diag = float(np.linalg.norm(np.ptp(np.concatenate(hull), axis=0))) if hull else 0.0
    gap = GAP_FRACTION * diag if gap_tolerance is None else float(gap_tolerance) / scale
    chord = CHORD_FRACTION * diag if chord_tolerance is None else float(chord_tolerance) / scale
    if gap_tolerance is not None:
        _small_beside_the_gap(found.shapes + found.keep_in, gap, scale, tally)
    given = [np.asarray(p, dtype=float)[None, :2] / scale for p in (route_start, route_end) if p is not None]
    path_pts = [pts[:, :2] for pts, _ in found.paths] + given
    start = None if route_start is None else np.asarray(route_start, dtype=float)[:2] / scale
    drawn_route = None
    if found.keep_in_name is not None:  # planar (a keep-in is an obstacle): the route's start is known now
        drawn_route = _path(found.paths, path, path_layer, tally, gap, solid=False)
        if start is None and drawn_route[0] is not None:
            start = drawn_route[0][0]
    read = read_material(
        found.shapes,
        found.keep_in,
        keep_in_layer=found.keep_in_name,
        extent=np.concatenate(hull + path_pts) if hull else np.zeros((1, 2)),
        gap=gap,
        chord=chord if chord > 0 else 1e-9,
        scale=scale,
        separate_layers=separate_layers,
        tally=tally,
        limits=limits,
        start=start,
    )
    obstacles = read.obstacles
    solid_notes: list[str] = []
    if found.solids and obstacles:
        for _, _, entity in found.solids:
            tally.skip(
                entity,
                Skip(
                    f"{not_planar(entity)} (the drawing's obstacles are its {read.regions} planar "
                    f"regions: solids are read only from drawings without any)"
                ),
            )
    elif found.solids:
        obstacles = mesh_obstacles(
            found.solids,
            str(path),
            scale=scale,
            threshold=threshold,
            limits=limits,
            skip=tally.skip,
            used=lambda f: tally.outcome(f, "solid"),
            notes=solid_notes,
        )
    check(limits, "pieces", sum(len(o.pieces) for o in obstacles), str(path), "the obstacles' convex pieces")
    solid = bool(obstacles) and obstacles[0].dim == 3
    route, path_source = drawn_route or _path(found.paths, path, path_layer, tally, gap, solid=solid)
    through, through_source = drawn_waypoints(found.waypoints, solid=solid, scale=scale)
    said = tally.headline + notes + unit_notes + layer_notes + tally.warnings() + solid_notes
    for message in said:
        warnings.warn(message, DrawingWarning, stacklevel=2)
    return Drawing(
        obstacles=tuple(obstacles),
        path=None if route is None else route * scale,
        units=out_units,
        path_layer=path_layer,
        source=str(path),
        dxfversion=doc.dxfversion,
        skipped=tuple(tally.skipped),
        warnings=tuple(said),
        drawing_units=drawing_units,
        scale=scale,
        gap_tolerance=gap * scale,
        chord_tolerance=chord * scale,
        contours=tuple(read.contours),
        entities=tally.counts(),
        path_source=path_source,
        obstacle_layers=tuple(obstacle_layers),
        skips=tuple(tally.skips),
        layers=tuple(sorted(found.layers.items())),
        unused=tuple(read.unused),
        unused_share=read.unused_share,
        keep_in_layer=found.keep_in_name,
        keep_in=read.keep_in,
        path_hint=path_hint(dict(found.layers), _unused_open_curves(found, tally), path_layer),
        obstacle_hint=obstacle_hint,
        through=through,
        through_source=through_source,
    )


def _unused_open_curves(found: Collected, tally: Tally) -> dict[str, list[str]]:
    """Per layer, the labels of the open curves off the path layer that are no part of a region:
    what the user may have meant as the path."""
    used = {"outline", "hole", "fill", "keep-in", "inside a hole"}
    out: dict[str, list[str]] = {}
    for entity in found.open_elsewhere:
        if not used & tally.state.get(id(entity), (entity, set()))[1]:
            out.setdefault(entity.layer, []).append(entity.label)
    return out


def _layer_check(found: Collected, patterns: Sequence[str], path: Path, path_layer: str, keep_in: str | None):
    """(warnings for --obstacle-layers patterns that match no layer, the hint for a drawing
    without obstacles: its layers and the option to read them)."""
    others = sorted(
        name for name in found.layers if name.casefold() not in {path_layer.casefold(), (keep_in or "").casefold()}
    )
    layers = ", ".join(f"{name} ({found.layers[name]})" for name in others) or "none"
    notes = []
    if tuple(patterns) != ("*",):
        for pattern in patterns:
            if not any(fnmatch.fnmatchcase(name.casefold(), pattern.casefold()) for name in others):
                notes.append(
                    f"{path}: --obstacle-layers pattern {pattern!r} matches no layer; the drawing's layers "
                    f"(entities): {layers}"
                )
    hint = f"; the drawing's layers other than {path_layer} (entities): {layers}"
    if tuple(patterns) != ("*",) and others:
        hint += f"; to read them all: --obstacle-layers '{','.join(others)}'"
    return notes, hint


def _path(
    paths: list[tuple[np.ndarray, Found]], path: Path, path_layer: str, tally: Tally, gap: float, *, solid: bool
) -> tuple[np.ndarray | None, str]:
    """The one path of the drawing (or None): (m, 3) around solids, else (m, 2), a path that is not
    flat in z skipped; its pieces joined into one chain; InputError when they do not form one."""
    if not solid:
        for pts, found in paths:
            if not is_flat(pts):
                tally.skip(
                    found,
                    Skip(
                        f"not in the XY plane (vertices at z from {pts[:, 2].min():.6g} to "
                        f"{pts[:, 2].max():.6g}; a 3D path needs solid obstacles)"
                    ),
                )
        paths = [(pts[:, :2], found) for pts, found in paths if is_flat(pts)]
    for _, found in paths:
        tally.outcome(found, "path")
    if not paths:
        return None, ""
    extent = np.concatenate([pts for pts, _ in paths])
    join = max(gap, GAP_FRACTION * float(np.linalg.norm(np.ptp(extent, axis=0))))
    pts = one_path(paths, join, path, path_layer)
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    pts = pts[keep]
    labels = list(dict.fromkeys(f.label for _, f in paths))
    if len(pts) < 2:
        raise InputError(f"{path}: the path ({labels[0]}) has fewer than 2 distinct vertices")
    name = labels[0] + (f" + {len(labels) - 1} more" if len(labels) > 1 else "")
    return pts, f"{name} on layer {paths[0][1].layer}"


def read_scene(path: Path, options: dict, limits: LimitsSettings) -> Scene:
    """The reader registry's entry (io/readers.py): obstacles, path, units and path layer of a
    drawing (its warnings are issued as it is read), and what it has instead when either is missing."""
    drawing = read_drawing(path, **options, limits=limits)
    return Scene(
        drawing.obstacles,
        drawing.path,
        drawing.units,
        drawing.path_layer,
        path_hint=drawing.path_hint,
        obstacle_hint=drawing.obstacle_hint,
        through=drawing.through,
        through_source=drawing.through_source,
        chord_tolerance=None if options.get("chord_tolerance") is not None else drawing.chord_tolerance,
    )
