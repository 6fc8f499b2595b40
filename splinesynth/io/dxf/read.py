"""Read a drawing: obstacles (every closed contour off the path layer, holes by nesting, overlaps
unioned, flattened conservatively, split into convex pieces) and the path (an open polyline or
LINE on the path layer). The entity converters live in ``dxf_entities``; the geometry steps in
``geometry.chains`` (joining runs), ``geometry.flatten`` and ``geometry.regions``.

3D drawings: MESH entities and polyface POLYLINEs on the obstacle layers are solid obstacles
(``dxf_solids``) when the drawing has no planar contour; then the path is 3D, (m, 3), a flat one
at its own z. A drawing that has both keeps its planar contours (it reads exactly as before) and
skips the solids with a warning that counts the contours. Around planar contours a path that is
not flat in z is skipped ("not in the XY plane") and a flat one read as (m, 2)."""

from __future__ import annotations

import contextlib
import fnmatch
import inspect
import logging
import warnings
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.chains import join_runs
from splinesynth.geometry.crossing import crosses_itself
from splinesynth.geometry.flatten import FlatRing, flatten_ring
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.geometry.regions import build_regions
from splinesynth.io.dxf.entities import Found, Skip, convert, is_flat, one_line, path_vertices, walk
from splinesynth.io.dxf.solids import is_solid, mesh_arrays, mesh_obstacles, not_planar
from splinesynth.io.readers import Scene
from splinesynth.model.settings import LimitsSettings, check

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
LARGEST = 1e12  # coordinates beyond this (or NaN) mark a damaged entity


class DrawingWarning(UserWarning):
    """Something in a drawing was repaired, skipped or guessed; the message says what."""


@dataclass(frozen=True)
class ContourInfo:
    """One closed contour found in the drawing (before the union): its layer, the DXF types and
    labels of the entities that form it, whether it is a hole, its flattened vertex count and area."""

    layer: str
    kinds: tuple[str, ...]
    sources: tuple[str, ...]
    hole: bool
    vertices: int
    area: float


@dataclass(frozen=True)
class Drawing:
    """What a drawing holds for us: obstacles (planar, or all solid), the path polyline (m, 2), or
    (m, 3) around solids, or None, units. Lengths are
    in ``units`` (``scale`` times the drawing's own ``drawing_units``); the tolerances used are
    recorded; ``skipped`` and ``warnings`` say what was left out and why; ``entities`` counts
    (layer, DXF type, outcome) for the inspect report."""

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


def load_document(path: str | Path):
    """(ezdxf document, notes): ``ezdxf.readfile`` (text or binary DXF), falling back to
    ``ezdxf.recover`` for damaged files (the notes say how much it repaired). InputError naming
    the file when neither can read it."""
    import ezdxf
    from ezdxf import recover

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    with _ezdxf_log_quiet():
        try:
            return ezdxf.readfile(path), []
        except OSError as exc:  # ezdxf says "not a DXF file" with an IOError too
            reason = (
                f"cannot read the file ({exc.strerror})" if exc.errno else f"not a readable DXF file ({one_line(exc)})"
            )
            raise InputError(f"{path}: {reason}") from None
        except Exception as exc:  # noqa: BLE001 -- the parser fails on damage in many ways (even StopIteration)
            first = one_line(exc)
        try:
            doc, auditor = recover.readfile(path)
        except Exception as exc:  # noqa: BLE001 -- and so does the recover loader on garbage
            raise InputError(f"{path}: not a readable DXF file ({first}; recovery failed: {one_line(exc)})") from None
    note = (
        f"{path}: damaged DXF ({first}); read with ezdxf.recover: "
        f"{len(auditor.fixes)} fixes, {len(auditor.errors)} unrecoverable errors"
    )
    return doc, [note]


@contextlib.contextmanager
def _ezdxf_log_quiet():
    """ezdxf logs every repaired value; the note about the recovery says it once."""
    logger = logging.getLogger("ezdxf")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def open_document(path: str | Path):
    """ezdxf document of a DXF file (repaired by ezdxf.recover when damaged); InputError naming the
    file when it cannot be read."""
    return load_document(path)[0]


def _units(doc, path: Path, units: str | None) -> tuple[str, str, float, list[str]]:
    """(drawing units, output units, scale drawing -> output, notes)."""
    from ezdxf.units import conversion_factor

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
    return own, units, float(conversion_factor(code, UNIT_CODES[units])), []


def _layer_matcher(patterns: Sequence[str], path_layer: str):
    pats = [p.casefold() for p in patterns]
    path_key = path_layer.casefold()

    def is_obstacle(layer: str) -> bool:
        key = layer.casefold()
        return key != path_key and any(fnmatch.fnmatchcase(key, p) for p in pats)

    return is_obstacle


@dataclass
class _Run:
    segments: tuple
    found: Found


class _Reader:
    """State of one read: what was found, skipped and said."""

    def __init__(self, path: Path):
        self.path = path
        self.state: dict[int, tuple[Found, set[str]]] = {}
        self.skipped: list[str] = []
        self.notes: Counter = Counter()

    def outcome(self, found: Found, what: str) -> None:
        """Record what became of an entity; later stages refine "shape" into roles or reasons."""
        entry = self.state.setdefault(id(found), (found, set()))
        entry[1].discard("shape")
        entry[1].add(what)

    def counts(self) -> tuple[tuple[str, str, str, int], ...]:
        tally = Counter((f.layer, f.dxftype, "+".join(sorted(what))) for f, what in self.state.values())
        return tuple(sorted((layer, kind, what, n) for (layer, kind, what), n in tally.items()))

    def skip(self, found: Found, reason: Skip) -> None:
        self.outcome(found, "annotation" if not reason.warn else "skipped")
        if reason.warn:
            self.skipped.append(f"{found.label} on layer {found.layer}: {reason.reason}")
            self.notes[(found.layer, found.dxftype, reason.reason)] += 1

    def expanded(self, found: Found, note: str | None) -> None:
        self.outcome(found, "expanded")
        if note:
            self.notes[(found.layer, found.dxftype, note)] += 1

    def warnings(self) -> list[str]:
        out = []
        for (layer, kind, reason), count in sorted(self.notes.items()):
            what = f"{count} {kind}" if count > 1 else kind
            verb = "" if kind == "INSERT" and reason.startswith("XCLIP") else " skipped"
            out.append(f"{self.path}: layer {layer}: {what}{verb}: {reason}")
        return out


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
) -> Drawing:
    """Read obstacles and the path of a DXF drawing.

    Parameters
    ----------
    path_layer : the layer holding the path (case-insensitive).
    obstacle_layers : glob patterns (case-insensitive) of the layers whose contours are obstacles.
    gap_tolerance : ends of LINE/ARC/open-polyline runs closer than this are joined (output units;
        default 1e-5 of the drawing's diagonal).
    chord_tolerance : largest distance of a flattened curve from the true one (output units;
        default 1e-4 of the diagonal); the polygon always contains the true shape.
    units : convert to these units (``mm``, ``in``, ... ) from the drawing's $INSUNITS.
    separate_layers : nest holes and union overlaps per layer instead of over all obstacle layers.
    limits : file size, entity, vertex and piece limits (InputError beyond them; default LimitsSettings()).
    threshold : CoACD's concavity threshold for nonconvex solid obstacles (MESH, polyface).
    """
    path = Path(path)
    limits = LimitsSettings() if limits is None else limits
    if path.is_file():
        check(limits, "file_size", path.stat().st_size, str(path), "the file's bytes")
    if chord_tolerance is not None and not chord_tolerance > 0:
        raise InputError(f"{path}: chord tolerance must be > 0, got {chord_tolerance}")
    if gap_tolerance is not None and not gap_tolerance >= 0:
        raise InputError(f"{path}: gap tolerance must be >= 0, got {gap_tolerance}")
    doc, notes = load_document(path)
    drawing_units, out_units, scale, unit_notes = _units(doc, path, units)
    reader = _Reader(path)
    try:
        msp = doc.modelspace()
    except Exception as exc:  # noqa: BLE001 -- a recovered file may have lost its layouts
        raise InputError(f"{path}: no modelspace in the drawing ({one_line(exc)})") from None
    closed, runs, loose, paths, solids = _collect(
        msp, reader, path_layer, _layer_matcher(obstacle_layers, path_layer), limits
    )
    hull = [s.hull() for r in closed + runs + loose for s in r.segments]  # the obstacles' extent
    diag = float(np.linalg.norm(np.ptp(np.concatenate(hull), axis=0))) if hull else 0.0
    gap = GAP_FRACTION * diag if gap_tolerance is None else float(gap_tolerance) / scale
    chord = CHORD_FRACTION * diag if chord_tolerance is None else float(chord_tolerance) / scale
    contours = [([*r.segments], [r.found]) for r in closed] + _join(runs, gap, reader, "runs")
    for run in loose:
        contours += _join([_Run((s,), run.found) for s in run.segments], gap, reader, "hatch boundary")
    rings, infos = _flatten(contours, chord, reader, limits)
    groups = [m[0].layer for m in infos] if separate_layers else [""] * len(rings)
    is_hole, regions = build_regions(rings, groups) if rings else ([], [])
    for members, hole in zip(infos, is_hole):
        for f in members:
            reader.outcome(f, "hole" if hole else "outline")
    obstacles = _obstacles(regions, infos, scale, path, reader)
    solid_notes: list[str] = []
    if solids and obstacles:
        for _, _, found in solids:
            reader.skip(
                found,
                Skip(
                    f"{not_planar(found)} (the drawing's obstacles are its {len(rings)} planar "
                    f"contours: solids are read only from drawings without any)"
                ),
            )
    elif solids:
        obstacles = mesh_obstacles(
            solids,
            str(path),
            scale=scale,
            threshold=threshold,
            limits=limits,
            skip=reader.skip,
            used=lambda f: reader.outcome(f, "solid"),
            notes=solid_notes,
        )
    check(limits, "pieces", sum(len(o.pieces) for o in obstacles), str(path), "the obstacles' convex pieces")
    path_pts, path_source = _path(paths, path, path_layer, reader, solid=bool(obstacles) and obstacles[0].dim == 3)
    contour_info = tuple(
        ContourInfo(
            members[0].layer,
            tuple(f.dxftype for f in members),
            tuple(f.label for f in members),
            bool(hole),
            len(ring.points),
            abs(ring.area) * scale**2,
        )
        for ring, members, hole in zip(rings, infos, is_hole)
    )
    said = notes + unit_notes + reader.warnings() + solid_notes
    for message in said:
        warnings.warn(message, DrawingWarning, stacklevel=2)
    return Drawing(
        obstacles=tuple(obstacles),
        path=None if path_pts is None else path_pts * scale,
        units=out_units,
        path_layer=path_layer,
        source=str(path),
        dxfversion=doc.dxfversion,
        skipped=tuple(reader.skipped),
        warnings=tuple(said),
        drawing_units=drawing_units,
        scale=scale,
        gap_tolerance=gap * scale,
        chord_tolerance=chord * scale,
        contours=contour_info,
        entities=reader.counts(),
        path_source=path_source,
        obstacle_layers=tuple(obstacle_layers),
    )


def _collect(msp, reader: _Reader, path_layer: str, is_obstacle, limits: LimitsSettings):
    """Walk the modelspace: (closed contours, open runs, loose hatch edges, path candidates (WCS
    (m, 3)), solid meshes (vertices, triangles, entity))."""
    import ezdxf

    closed: list[_Run] = []
    runs: list[_Run] = []
    loose: list[_Run] = []
    paths: list[tuple[np.ndarray, Found]] = []
    solids: list[tuple[np.ndarray, np.ndarray, Found]] = []
    meshed = 0  # solid mesh vertices on obstacle layers
    drawn = 0  # polyline vertices on obstacle layers: the vertex limit before the (slower) conversion
    for count, found in enumerate(walk(msp, reader.skip, reader.expanded), 1):
        check(limits, "entities", count, str(reader.path), "the entities (block references expanded)")
        if found.layer.casefold() == path_layer.casefold():
            try:
                vertices = path_vertices(found)
                if not np.all(np.abs(vertices) < LARGEST):
                    raise Skip(f"coordinates beyond +-{LARGEST:g} or not finite")
                paths.append((vertices, found))
            except Skip as reason:
                reader.skip(found, reason)
            continue
        if not is_obstacle(found.layer):
            reader.outcome(found, "other layer")
            continue
        if is_solid(found.entity):
            try:
                V, F = mesh_arrays(found)
            except Skip as reason:
                reader.skip(found, reason)
                continue
            meshed += len(V)
            check(limits, "vertices", meshed, str(reader.path), "the obstacle meshes' vertices")
            solids.append((V, F, found))
            continue
        if found.dxftype in ("LWPOLYLINE", "POLYLINE"):
            drawn += len(found.entity)
            check(limits, "vertices", drawn, str(reader.path), "the obstacle polylines' vertices")
        try:
            shapes = convert(found)
        except Skip as reason:
            reader.skip(found, reason)
            continue
        except (ValueError, ArithmeticError, IndexError, TypeError, AttributeError, ezdxf.DXFError) as exc:
            reader.skip(found, Skip(f"unreadable ({one_line(exc)})"))
            continue
        extent = np.concatenate([seg.hull() for shape in shapes for seg in shape.segments])
        if not np.all(np.abs(extent) < LARGEST):
            reader.skip(found, Skip(f"coordinates beyond +-{LARGEST:g} or not finite"))
            continue
        for shape in shapes:
            (loose if shape.loose else closed if shape.closed else runs).append(_Run(shape.segments, found))
        reader.outcome(found, "shape")
    return closed, runs, loose, paths, solids


def _flatten(
    contours, chord: float, reader: _Reader, limits: LimitsSettings
) -> tuple[list[FlatRing], list[list[Found]]]:
    """Flattened rings of the contours, and the entities that form each; zero-area ones skipped,
    self-crossing ones refused (which side is material is then a guess), InputError beyond the
    vertex limit (checked before the crossing test and the decomposition, which grow faster)."""
    rings, infos = [], []
    vertices = 0
    for segs, members in contours:
        try:
            ring = flatten_ring(segs, chord)
            vertices += len(ring.points)
            check(limits, "vertices", vertices, str(reader.path), "the obstacle contours' vertices")
            if len(ring.points) >= 3 and crosses_itself(ring.points):
                label = ", ".join(f"{f.label} on layer {f.layer}" for f in members[:3])
                raise InputError(
                    f"{reader.path}: {label}: the contour crosses itself; redraw it as "
                    f"contours that do not cross (a self-crossing outline is refused: which "
                    f"side is material would be a guess)"
                )
            if len(ring.points) < 3 or ring.area == 0.0:
                raise ValueError("zero area")
        except InputError:
            raise
        except ValueError as exc:
            for f in members:
                reader.skip(f, Skip(f"contour has no area ({one_line(exc)})"))
            continue
        rings.append(ring)
        infos.append(members)
    return rings, infos


def _obstacles(regions, infos: list[list[Found]], scale: float, path: Path, reader: _Reader) -> list[Obstacle]:
    """Obstacles (scaled to the output units, split into convex pieces) named after their entities."""
    obstacles = []
    for region in regions:
        members = [f for i in region.members for f in infos[i]]
        labels = list(dict.fromkeys(f.label for f in members)) or ["contour"]
        source = f"{path}: {labels[0]}" + (f" + {len(labels) - 1} more" if len(labels) > 1 else "")
        layer = "+".join(sorted({f.layer for f in members})) or str(region.group)
        try:
            obstacles.append(
                Obstacle.from_polygon(
                    region.outline * scale, [h * scale for h in region.holes], source=source, layer=layer
                )
            )
        except InputError as exc:
            reader.skipped.append(f"{source}: dropped after the union ({exc})")
    return obstacles


def _join(runs: list[_Run], gap: float, reader: _Reader, what: str) -> list[tuple[list, list[Found]]]:
    """Closed contours from open runs; the runs that stay open are reported."""
    if not runs:
        return []
    chains = join_runs([r.segments for r in runs], gap)
    for members in chains.open:
        for i in members:
            reader.skip(runs[i].found, Skip(f"open {what}: ends do not meet within the gap tolerance {gap:.3g}"))
    for members, fork in chains.branched:
        reason = f"{what} branch (three or more ends meet near ({fork[0]:.6g}, {fork[1]:.6g})): not one contour"
        for i in members:
            reader.skip(runs[i].found, Skip(reason))
    for i in chains.duplicates:
        reader.skip(runs[i].found, Skip("repeats another entity exactly"))
    return [(segs, list(dict.fromkeys(runs[i].found for i in members))) for segs, members in chains.closed]


def _path(
    paths: list[tuple[np.ndarray, Found]], path: Path, path_layer: str, reader: _Reader, *, solid: bool
) -> tuple[np.ndarray | None, str]:
    """The one path of the drawing (or None): (m, 3) around solids, else (m, 2), a path that is not
    flat in z skipped; InputError when the path layer holds several."""
    if not solid:
        for pts, found in paths:
            if not is_flat(pts):
                reader.skip(
                    found,
                    Skip(
                        f"not in the XY plane (vertices at z from {pts[:, 2].min():.6g} to "
                        f"{pts[:, 2].max():.6g}; a 3D path needs solid obstacles)"
                    ),
                )
        paths = [(pts[:, :2], found) for pts, found in paths if is_flat(pts)]
    for _, found in paths:
        reader.outcome(found, "path")
    if len(paths) > 1:
        raise InputError(
            f"{path}: {len(paths)} paths on layer {path_layer} "
            f"({', '.join(f.label for _, f in paths[:4])}), expected one"
        )
    if not paths:
        return None, ""
    pts, found = paths[0]
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    pts = pts[keep]
    if len(pts) < 2:
        raise InputError(f"{path}: the path ({found.label}) has fewer than 2 distinct vertices")
    return pts, f"{found.label} on layer {found.layer}"


def read_scene(path: Path, options: dict, limits: LimitsSettings) -> Scene:
    """The reader registry's entry (io/readers.py): obstacles, path, units and path layer of a
    drawing (its warnings are issued as it is read)."""
    from splinesynth.io.readers import Scene

    drawing = read_drawing(path, **options, limits=limits)
    return Scene(drawing.obstacles, drawing.path, drawing.units, drawing.path_layer)
