"""Every real drawing of the shared corpus either imports or fails with an InputError naming the
file; what imports is cross-checked against an independent reading: ezdxf's own path conversion
(``ezdxf.path.make_path`` after ``ezdxf.disassemble.recursive_decompose``), flattened by ezdxf,
assembled, nested and unioned with shapely. Obstacle count and total area must agree within the
flattening tolerances, and the reference must lie inside our (conservative) obstacles."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely

from splinesynth.errors import InputError
from splinesynth.io.dxf.read import read_drawing

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"
FILES = sorted(CORPUS.glob("*.dxf")) if CORPUS.is_dir() else []
UNREADABLE = {"trimesh_cycloidal_nonstd.dxf"}  # SPLINE without AcDbSpline: readfile and recover fail
RECOVERED = {"ezdxf_AC1003_ancient.dxf", "ezdxf_recover01_damaged.dxf"}

# what the reference leaves out: drawing annotation, infinite lines, 3D bodies and meshes
IGNORED = {
    "TEXT",
    "MTEXT",
    "ATTRIB",
    "ATTDEF",
    "DIMENSION",
    "ARC_DIMENSION",
    "LARGE_RADIAL_DIMENSION",
    "LEADER",
    "MLEADER",
    "MULTILEADER",
    "POINT",
    "RAY",
    "XLINE",
    "MESH",
    "3DSOLID",
    "REGION",
    "BODY",
    "EXTRUDEDSURFACE",
    "LOFTEDSURFACE",
    "REVOLVEDSURFACE",
    "SWEPTSURFACE",
    "PLANESURFACE",
    "VIEWPORT",
}
REF_FLATTEN = 1e-3  # of the chord tolerance: the reference polygons' own flattening distance


def load(path: Path):
    import ezdxf
    from ezdxf import recover

    try:
        return ezdxf.readfile(path)
    except ezdxf.DXFStructureError:
        return recover.readfile(path)[0]


def reference_curves(path: Path, flatten: float):
    """(closed rings, open polylines) as (n, 2) arrays, from ezdxf's path conversion."""
    from ezdxf import disassemble
    from ezdxf import path as ezpath

    msp = load(path).modelspace()
    closed, open_ = [], []
    drawn = [e for e in msp if e.dxftype() not in IGNORED]  # before DIMENSIONs explode into lines
    for entity in disassemble.recursive_decompose(drawn):
        kind = entity.dxftype()
        if kind in IGNORED or (kind == "POLYLINE" and (entity.is_poly_face_mesh or entity.is_polygon_mesh)):
            continue
        try:
            paths = list(ezpath.from_hatch(entity)) if kind == "HATCH" else [ezpath.make_path(entity, segments=16)]
        except (TypeError, ValueError):
            continue
        for p in paths:
            pts = np.array([(v.x, v.y, v.z) for v in p.flattening(flatten)])
            if len(pts) < 2 or np.ptp(pts[:, 2]) > 1e-9 * (1 + np.abs(pts).max()):
                continue  # off the XY plane
            xy = pts[:, :2]
            ends_meet = np.all(xy[0] == xy[-1])
            is_closed = (
                kind in ("CIRCLE", "SOLID", "TRACE", "3DFACE", "HATCH")
                or (kind == "LWPOLYLINE" and entity.closed)
                or (kind == "POLYLINE" and entity.is_closed)
                or (kind == "SPLINE" and entity.closed)
                or (kind == "ELLIPSE" and abs(entity.dxf.end_param - entity.dxf.start_param) % (2 * np.pi) < 1e-9)
            )
            (closed if is_closed or (ends_meet and len(xy) > 3) else open_).append(xy)
    return closed, open_


def rings_from_linework(lines: list[np.ndarray], gap: float) -> list[np.ndarray]:
    """Closed loops of open polylines whose ends meet within ``gap``: ends clustered by brute
    force, dangling runs pruned, branching components dropped, the rest polygonized by shapely."""
    lines = [ln for ln in lines if np.ptp(ln, axis=0).any()]
    if not lines:
        return []
    ends = np.array([[ln[0], ln[-1]] for ln in lines]).reshape(-1, 2)
    label = np.arange(len(ends))
    close = np.linalg.norm(ends[:, None] - ends[None], axis=2) <= gap
    for i, j in zip(*np.nonzero(np.triu(close, 1))):  # union-find by relabelling
        a, b = label[i], label[j]
        if a != b:
            label[label == b] = a
    node = label.reshape(-1, 2)
    keep, seen = [], {}
    for k, ln in enumerate(lines):
        key = tuple(sorted(node[k]))
        if key[0] != key[1] and any(
            np.allclose(np.sort(ln, axis=0), m, atol=gap) for m in seen.get(key, []) if m.shape == ln.shape
        ):
            continue  # the same run drawn twice
        seen.setdefault(key, []).append(np.sort(ln, axis=0))
        keep.append(k)
    alive = set(keep)
    changed = True
    while changed:
        degree = {}
        for k in alive:
            for n in node[k]:
                degree[n] = degree.get(n, 0) + 1
        dangling = {k for k in alive if any(degree[n] == 1 for n in node[k])}
        changed = bool(dangling)
        alive -= dangling
    centers = {n: ends[label == n].mean(axis=0) for n in set(label)}
    rings = []
    # components of the remaining runs; a node of degree other than 2 means a branch
    todo = set(alive)
    while todo:
        comp, stack = set(), [todo.pop()]
        while stack:
            k = stack.pop()
            comp.add(k)
            for j in list(todo):
                if set(node[j]) & set(node[k]):
                    todo.discard(j)
                    stack.append(j)
        degree = {}
        for k in comp:
            for n in node[k]:
                degree[n] = degree.get(n, 0) + 1
        if any(d != 2 for d in degree.values()):
            continue
        snapped = []
        for k in comp:
            ln = lines[k].copy()
            ln[0], ln[-1] = centers[node[k, 0]], centers[node[k, 1]]
            snapped.append(shapely.LineString(ln))
        for face in shapely.get_parts(shapely.polygonize(snapped)):
            rings.append(np.asarray(face.exterior.coords)[:-1])
    return rings


def reference_region(path: Path, gap: float, chord: float) -> shapely.Geometry:
    """The obstacles as shapely geometry: even-odd nesting (parent = smallest ring holding a
    ring's representative point), then the union of every outline minus its child holes."""
    closed, open_ = reference_curves(path, REF_FLATTEN * chord)
    polys = [shapely.make_valid(shapely.Polygon(r)) for r in closed + rings_from_linework(open_, gap) if len(r) >= 3]
    polys = [p for p in polys if p.area > 0]
    order = np.argsort([p.area for p in polys])
    parent = [-1] * len(polys)
    for i, p in enumerate(polys):
        point = p.representative_point()
        for j in order:
            if polys[j].area > p.area and polys[j].contains(point):
                parent[i] = int(j)
                break
    depth = []
    for i in range(len(polys)):
        d, j = 0, parent[i]
        while j >= 0:
            d, j = d + 1, parent[j]
        depth.append(d)
    parts = []
    for i, p in enumerate(polys):
        if depth[i] % 2 == 0:
            holes = [polys[h] for h in range(len(polys)) if parent[h] == i]
            parts.append(p.difference(shapely.union_all(holes)) if holes else p)
    return shapely.union_all(parts) if parts else shapely.Polygon()


def read(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drawing = read_drawing(path)
    return drawing, [str(w.message) for w in caught]


@pytest.fixture(params=FILES, ids=[f.name for f in FILES])
def corpus_file(request) -> Path:
    return request.param


def test_corpus_is_present():
    if not CORPUS.is_dir():
        pytest.skip(f"no corpus at {CORPUS} (shared/corpus next to the repository)")
    assert len(FILES) >= 20


def test_every_file_imports_or_fails_with_input_error(corpus_file):
    if corpus_file.name in UNREADABLE:
        with pytest.raises(InputError) as err:
            read_drawing(corpus_file)
        message = str(err.value)
        assert message.startswith(str(corpus_file)) and "\n" not in message
        assert "not a readable DXF file" in message
        return
    drawing, said = read(corpus_file)
    assert drawing.source == str(corpus_file)
    if corpus_file.name in RECOVERED:
        assert any("ezdxf.recover" in w and "fixes" in w for w in said)
    for obstacle in drawing.obstacles:
        assert obstacle.pieces and obstacle.area > 0
        assert obstacle.source.startswith(str(corpus_file))


def test_obstacles_match_the_independent_reading(corpus_file):
    if corpus_file.name in UNREADABLE:
        pytest.skip("unreadable by design")
    drawing, _ = read(corpus_file)
    ref = reference_region(corpus_file, drawing.gap_tolerance, drawing.chord_tolerance)
    ours = (
        shapely.union_all([shapely.Polygon(o.outline, o.holes) for o in drawing.obstacles])
        if drawing.obstacles
        else shapely.Polygon()
    )
    ref_parts = [g for g in shapely.get_parts(ref) if g.area > 0]
    # shapes that touch at a point are separate in the reference; ours may join them by a sliver
    merged = [g for g in shapely.get_parts(ref.buffer(2 * drawing.chord_tolerance)) if g.area > 0]
    assert len(merged) <= len(drawing.obstacles) <= len(ref_parts)
    band = ref.length * drawing.chord_tolerance  # what pushing curves out by <= chord can add
    slack = 1e-9 * max(ref.area, 1.0)
    assert ours.area >= ref.area - ref.length * REF_FLATTEN * drawing.chord_tolerance - slack
    assert ours.area <= ref.area + band + slack
    # conservative: the reference (vertices on the true curves) lies inside our obstacles
    assert ref.difference(ours).area <= ref.length * REF_FLATTEN * drawing.chord_tolerance + slack
    holes = sum(len(o.holes) for o in drawing.obstacles)
    ref_holes = sum(1 for g in ref_parts for h in g.interiors if shapely.Polygon(h).area > 1e-9 * ref.area)
    if len(merged) == len(ref_parts):
        assert holes == ref_holes
    else:  # holes that touch an outline split the reference; ours keeps a sliver and the hole
        assert holes >= ref_holes


def test_piece_counts_and_import_time(corpus_file, capsys):
    """Not a wall-time assertion: the numbers are printed for the report."""
    import time

    if corpus_file.name in UNREADABLE:
        pytest.skip("unreadable by design")
    start = time.perf_counter()
    drawing, _ = read(corpus_file)
    seconds = time.perf_counter() - start
    with capsys.disabled():
        print(
            f"\n{corpus_file.name}: {len(drawing.obstacles)} obstacles, "
            f"{sum(len(o.holes) for o in drawing.obstacles)} holes, "
            f"{sum(len(o.pieces) for o in drawing.obstacles)} pieces, {len(drawing.skipped)} skipped, "
            f"{1e3 * seconds:.0f} ms"
        )


def test_damaged_copies_import_or_fail_with_input_error(corpus_file, tmp_path):
    """Truncated, byte-flipped and line-dropped copies (in tmp_path): nothing but InputError."""
    import random

    rng = random.Random(corpus_file.name)
    data = corpus_file.read_bytes()
    lines = data.split(b"\n")
    flipped = bytearray(data)
    for _ in range(20):
        flipped[rng.randrange(len(flipped))] = rng.randrange(32, 127)
    cut = rng.randrange(len(lines))
    copies = [
        data[: len(data) // 3],
        data[: 2 * len(data) // 3],
        bytes(flipped),
        b"\n".join(lines[:cut] + lines[cut + 3 :]),
    ]
    for k, content in enumerate(copies):
        damaged = tmp_path / f"damaged{k}.dxf"
        damaged.write_bytes(content)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                read_drawing(damaged)
        except InputError as exc:
            assert str(exc).startswith(str(damaged)) and "\n" not in str(exc)
