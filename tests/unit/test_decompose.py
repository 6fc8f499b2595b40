"""Convex decomposition checked with shapely: every piece convex and counter-clockwise, no two
pieces overlap, their union is the polygon, and there are at most reflex vertices + 1 of them."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from splinesynth.geometry.decompose import convex_pieces

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"


def ring_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def reflex_vertices(outer: np.ndarray, holes) -> int:
    """Vertices with an interior angle above 180 degrees, walking with the material on the left."""
    count = 0
    for ring, ccw in [(outer, True)] + [(h, False) for h in holes]:
        if (ring_area(ring) > 0) != ccw:
            ring = ring[::-1]
        for i in range(len(ring)):
            p, q, r = ring[i - 1], ring[i], ring[(i + 1) % len(ring)]
            if (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0]) < 0:
                count += 1
    return count


def check_decomposition(outer: np.ndarray, holes=()) -> list[np.ndarray]:
    pieces = convex_pieces(outer, holes)
    polygon = shapely.Polygon(outer, holes)
    assert polygon.is_valid
    scale = float(np.abs(outer).max())
    shapes = [shapely.Polygon(p) for p in pieces]
    for piece, shape in zip(pieces, shapes):
        assert piece.ndim == 2 and piece.shape[1] == 2 and len(piece) >= 3
        assert ring_area(piece) > 0, "pieces run counter-clockwise"
        assert shape.is_valid
        assert shape.convex_hull.area - shape.area <= 1e-12 * polygon.area, "piece not convex"
        assert polygon.buffer(1e-9 * scale).covers(shape), "piece outside the polygon"
    tree = shapely.STRtree(shapes)
    for i, j in zip(*tree.query(shapes, predicate="intersects")):
        if i < j:
            assert shapes[i].intersection(shapes[j]).area < 1e-12 * polygon.area, "pieces overlap"
    union = shapely.union_all(shapes, grid_size=1e-14 * scale)
    assert union.area == pytest.approx(polygon.area, rel=1e-9)
    assert sum(s.area for s in shapes) == pytest.approx(polygon.area, rel=1e-9)
    assert len(pieces) <= reflex_vertices(outer, holes) + 1
    return pieces


def test_convex_polygon_is_its_own_piece():
    hexagon = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]])
    pieces = convex_pieces(hexagon)
    assert len(pieces) == 1
    np.testing.assert_array_equal(pieces[0], hexagon)


def test_clockwise_convex_input_comes_back_counter_clockwise():
    square = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    pieces = convex_pieces(square)
    assert len(pieces) == 1 and ring_area(pieces[0]) == pytest.approx(1.0)


def test_l_shape_needs_two_pieces():
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    assert len(check_decomposition(ell)) == 2


def test_square_frame():
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], dtype=float)
    hole = np.array([[1, 1], [1, 3], [3, 3], [3, 1]], dtype=float)
    pieces = check_decomposition(outer, [hole])
    assert len(pieces) <= 5


def test_comb():
    teeth = 12
    top = [[x, y] for i in range(teeth) for x, y in ((2 * i, 3), (2 * i + 1, 3), (2 * i + 1, 1), (2 * i + 2, 1))]
    outer = np.array([[0, 0], [2 * teeth, 0], [2 * teeth, 3]] + top[::-1][1:], dtype=float)
    assert shapely.Polygon(outer).is_valid
    check_decomposition(outer)


def test_plate_with_many_holes():
    outer = np.array([[0, 0], [100, 0], [100, 60], [0, 60]], dtype=float)
    holes = []
    for cx in range(10, 100, 20):
        for cy in range(10, 60, 20):
            a = np.linspace(0, 2 * np.pi, 13)[:-1]
            holes.append(np.column_stack([cx + 4 * np.cos(a), cy + 4 * np.sin(a)])[::-1])
    check_decomposition(outer, holes)


@st.composite
def star_polygons(draw):
    n = draw(st.integers(4, 60))
    angles = np.sort(
        np.array(draw(st.lists(st.floats(0, 2 * np.pi, exclude_max=True), min_size=n, max_size=n, unique=True)))
    )
    assume(np.min(np.diff(np.concatenate([angles, [angles[0] + 2 * np.pi]]))) > 1e-3)
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n)))
    scale = draw(st.sampled_from([1e-3, 1.0, 250.0, 1e5]))
    outer = scale * np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    holes = []
    if draw(st.booleans()):
        m = draw(st.integers(3, 9))
        a = np.linspace(0, 2 * np.pi, m + 1)[:-1] + draw(st.floats(0, 1))
        r = draw(st.floats(0.05, 0.25)) * scale
        holes.append(np.column_stack([r * np.cos(a), r * np.sin(a)])[::-1])
    polygon = shapely.Polygon(outer, holes)
    assume(polygon.is_valid and polygon.area > 1e-3 * scale**2)
    return outer, holes


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(star_polygons())
def test_random_polygons(case):
    outer, holes = case
    check_decomposition(outer, holes)


def gear_outline() -> tuple[np.ndarray, list[np.ndarray]]:
    """The gear's closed LINE/ARC loops, flattened by ezdxf and assembled by shapely."""
    ezdxf = pytest.importorskip("ezdxf")
    from ezdxf import path as ezpath

    if not (CORPUS / "cadquery_gear.dxf").is_file():
        pytest.skip("corpus not found next to the repository")
    doc = ezdxf.readfile(CORPUS / "cadquery_gear.dxf")
    lines = [
        shapely.set_precision(shapely.LineString([(v.x, v.y) for v in ezpath.make_path(e).flattening(0.01)]), 1e-3)
        for e in doc.modelspace()
    ]
    faces = list(shapely.polygonize(shapely.get_parts(shapely.union_all(lines))).geoms)
    gear = max(faces, key=lambda f: f.area)
    outer = np.array(gear.exterior.coords)[:-1]
    holes = [np.array(h.coords)[:-1] for h in gear.interiors]
    return outer, holes


def test_gear_outline(capsys):
    outer, holes = gear_outline()
    pieces = check_decomposition(outer, holes)
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        convex_pieces(outer, holes)
        runs.append(time.perf_counter() - start)
    with capsys.disabled():
        print(
            f"\ngear: {len(outer)} + {sum(map(len, holes))} vertices, {reflex_vertices(outer, holes)} reflex, "
            f"{len(pieces)} convex pieces, best of 5: {1e3 * min(runs):.1f} ms"
        )


def test_square_hole_whose_diagonal_cuts_line_up():
    """A random run's find: the bisector cuts from a square hole's opposite corners run along one
    line, and the third cut's ray met the first cut's end exactly; a slightly turned cut resolves it."""
    outer = np.array(
        [
            [-2355.718022471526, 29907.366861671435],
            [-41614.68365471424, 90929.74268256818],
            [-98999.24966004454, 14112.000805986721],
            [32194.24506243066, -53092.13180099397],
        ]
    )
    hole = np.array(
        [
            [3808.8667919957497, -3239.218078615888],
            [-3239.2180786158874, -3808.86679199575],
            [-3808.86679199575, 3239.2180786158874],
            [3239.218078615888, 3808.8667919957497],
        ]
    )
    assert len(check_decomposition(outer, [hole])) <= 5
