"""PNG preview: opened with Pillow (size, metadata, the colours of every layer present), the
tolerance band compared with shapely's buffer, the other route classes drawn faded, a preview
drawn ahead (static layer first) pixel for pixel the one drawn whole, the ticks against
matplotlib's MaxNLocator, equal scale, the legend off the curve, and no plotting library
imported to draw."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from PIL import Image

import splinesynth as ss
from splinesynth.io.preview import (
    ALTERNATIVE_ALPHA,
    ALTERNATIVE_COLORS,
    BAND_ALPHA,
    COLORS,
    band_rings,
    nearest_on_rings,
)
from splinesynth.io.preview_frame import pt

# an L-shaped obstacle with a square hole, split by hand into convex pieces (no decomposer needed)
L_OUTLINE = np.array([(0, 0), (6, 0), (6, 2), (2, 2), (2, 5), (0, 5)], dtype=float)
L_HOLE = np.array([(0.5, 0.5), (0.5, 1.5), (1.5, 1.5), (1.5, 0.5)], dtype=float)  # clockwise
L_PIECES = (
    np.array([(1.5, 0), (6, 0), (6, 2), (1.5, 2)], dtype=float),
    np.array([(0, 2), (2, 2), (2, 5), (0, 5)], dtype=float),
    np.array([(0, 1.5), (1.5, 1.5), (1.5, 2), (0, 2)], dtype=float),
    np.array([(0, 0), (1.5, 0), (1.5, 0.5), (0, 0.5)], dtype=float),
    np.array([(0, 0.5), (0.5, 0.5), (0.5, 1.5), (0, 1.5)], dtype=float),
)
L_OBSTACLE = ss.Obstacle(L_OUTLINE, (L_HOLE,), L_PIECES, source="L with hole")


def rgb(color: str) -> np.ndarray:
    return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], dtype=float)


def pixels_near(image: np.ndarray, color: np.ndarray, tol: float = 12.0) -> int:
    return int((np.abs(image[:, :, :3].astype(float) - color).max(axis=2) <= tol).sum())


@pytest.mark.slow
def test_png_shows_every_layer(exporter_result, tmp_path):
    out = Path(ss.write(exporter_result, tmp_path / "preview" / "c.png"))
    with Image.open(out) as img:
        assert img.format == "PNG" and img.size == (1350, 825)
        assert "clearance 0.6183" in img.text["Title"] and img.text["Software"].startswith("splinesynth")
        image = np.asarray(img.convert("RGB"))
    white = np.array([255.0, 255.0, 255.0])
    assert pixels_near(image, rgb(COLORS["curve"])) > 2000
    assert pixels_near(image, rgb(COLORS["obstacle"])) > 20000
    assert pixels_near(image, BAND_ALPHA * rgb(COLORS["band"]) + (1 - BAND_ALPHA) * white, 4) > 10000
    assert pixels_near(image, rgb(COLORS["control"])) > 300
    assert pixels_near(image, rgb(COLORS["clearance"])) > 100


def test_band_is_the_set_within_t_of_the_obstacle():
    t = 0.4
    rings = band_rings([L_OBSTACLE], t)
    union = shapely.union_all([shapely.Polygon(r) for r in rings])
    polygon = shapely.Polygon(L_OUTLINE, [L_HOLE])
    reference = polygon.buffer(t, quad_segs=512)
    assert union.symmetric_difference(reference).area <= 1e-3 * (reference.area - polygon.area)
    vertices = shapely.points(np.concatenate(rings))
    assert shapely.distance(polygon, vertices).max() <= t * (1 + 1e-12)
    assert union.interiors and not union.interiors[0].is_empty  # the hole is wider than 2t: a hole remains
    assert band_rings([L_OBSTACLE], 0.0) == []


def test_nearest_point_on_the_obstacle_matches_shapely():
    polygon = shapely.Polygon(L_OUTLINE, [L_HOLE])
    for point in [(3.0, 3.5), (1.0, 0.8), (7.0, -1.0), (1.2, 4.0)]:
        ours = nearest_on_rings(np.array(point), [L_OUTLINE, L_HOLE])
        theirs = shapely.shortest_line(polygon.boundary, shapely.Point(point)).coords[0]
        assert np.allclose(ours, theirs, atol=1e-12)


@pytest.mark.slow
def test_nonconvex_obstacle_and_infeasible_result(plain_result, tmp_path):
    problem = dataclasses.replace(plain_result.problem, obstacles=(L_OBSTACLE,))
    result = dataclasses.replace(
        plain_result, problem=problem, clearance=-0.5, clearance_parameter=1.0, clearance_obstacle=0
    )
    out = Path(ss.write(result, tmp_path / "c.png"))
    with Image.open(out) as img:
        assert "INFEASIBLE" in img.text["Title"]


@pytest.mark.slow
def test_no_obstacles_no_clearance_mark(plain_result, tmp_path):
    problem = dataclasses.replace(plain_result.problem, obstacles=())
    result = dataclasses.replace(
        plain_result, problem=problem, clearance=float("inf"), clearance_parameter=float("nan"), clearance_obstacle=-1
    )
    out = Path(ss.write(result, tmp_path / "c.png"))
    with Image.open(out) as img:
        image = np.asarray(img.convert("RGB"))
    assert pixels_near(image, rgb(COLORS["clearance"])) == 0
    assert pixels_near(image, rgb(COLORS["curve"])) > 2000


def test_space_curve_is_refused_without_leaving_a_file(plain_result, tmp_path):
    curve = ss.BSplineCurve(np.random.default_rng(1).uniform(0, 1, (5, 3)), 4)
    with pytest.raises(ss.ExportError, match="planar"):
        ss.write(dataclasses.replace(plain_result, curve=curve), tmp_path / "c.png")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.subprocess
def test_drawing_a_preview_imports_no_plotting_library(plain_result, tmp_path):
    """aggdraw draws the preview: neither matplotlib nor rerun is imported, even to write one."""
    code = (
        "import sys, pickle, splinesynth as ss\n"
        f"result = pickle.load(open({str(tmp_path / 'r.pickle')!r}, 'rb'))\n"
        f"ss.write(result, {str(tmp_path / 'c.png')!r})\n"
        "print(sorted(m for m in ('matplotlib', 'rerun', 'trimesh') if m in sys.modules))"
    )
    import pickle

    (tmp_path / "r.pickle").write_bytes(pickle.dumps(plain_result))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]" and (tmp_path / "c.png").stat().st_size > 10_000


def test_ticks_are_matplotlibs_and_the_scale_is_equal():
    """The plot box's ticks are the ones matplotlib's MaxNLocator (9 bins, steps 1, 2, 2.5, 5)
    puts inside the same limits, for the axis that sets the step; a unit is as many pixels on
    x as on y."""
    from matplotlib.ticker import MaxNLocator

    from splinesynth.io.preview_frame import PlotBox

    rng = np.random.default_rng(3)
    for _ in range(50):
        lo = rng.uniform(-1e3, 1e3, 2) * 10.0 ** rng.integers(-3, 3)
        hi = lo + rng.uniform(0.1, 10.0, 2) * 10.0 ** rng.integers(-2, 3)
        frame = PlotBox.around(lo, hi)
        xs, ys = frame.ticks()
        lx0, lx1, ly0, ly1 = frame.limits
        pixels = frame.to_pixels(np.array([[lx0, ly0], [lx0 + 1.0, ly0 + 1.0]]))
        assert abs(pixels[1, 0] - pixels[0, 0]) == pytest.approx(abs(pixels[1, 1] - pixels[0, 1]), rel=1e-9)
        assert lo[0] >= lx0 and hi[0] <= lx1 and lo[1] >= ly0 and hi[1] <= ly1
        steps = []
        for a, b in ((lx0, lx1), (ly0, ly1)):
            theirs = MaxNLocator(nbins=9, steps=[1, 2, 2.5, 5, 10]).tick_values(a, b)
            theirs = theirs[(theirs >= a - 1e-9 * (b - a)) & (theirs <= b + 1e-9 * (b - a))]
            steps.append(theirs[1] - theirs[0])
        step = max(steps)  # one step on both axes: the coarser one
        np.testing.assert_allclose(np.diff(xs), step, rtol=1e-9)
        np.testing.assert_allclose(np.diff(ys), step, rtol=1e-9)
        assert xs[0] - step < lx0 <= xs[0] and xs[-1] <= lx1 < xs[-1] + step


# the cup of tests/integration/test_route_search.py: one route class above it, one below
CUP = [(8, -5), (14, -5), (14, 5), (8, 5), (8, 4), (11, 4), (11, -4), (8, -4)]


@pytest.fixture(scope="module")
def cup_result() -> ss.Result:
    obstacles = [ss.Obstacle.from_polygon(np.asarray(CUP, dtype=float), source="cup")]
    settings = {"curve": {"control_points": 7}, "cost": {"tolerance": 0.5}}
    result = ss.synthesize(ss.make_problem(obstacles, [(0, 0), (24, 0)], settings), seed=4)
    assert len(result.alternatives) >= 2
    return result


def png_pixels(result: ss.Result, path: Path) -> np.ndarray:
    with Image.open(ss.write(result, path)) as img:
        return np.asarray(img.convert("RGB")).astype(int)


def drawn_sketch(result: ss.Result):
    """The preview's sketch of ``result``, drawn (its frame and legends known)."""
    from splinesynth.io.preview import PlanarSketch

    sketch = PlanarSketch(result.problem, result.curve.order, result.curve.n_control)
    sketch.add_result(result)
    sketch.draw()
    return sketch


def curve_pixels(result: ss.Result, curve: ss.BSplineCurve) -> np.ndarray:
    """(n, 2) row and column of the curve's samples in the preview of ``result``."""
    xy = drawn_sketch(result).frame.to_pixels(curve.evaluate(curve.sample_parameters(400)))
    return np.column_stack([xy[:, 1], xy[:, 0]]).astype(int)


@pytest.mark.slow
def test_alternatives_are_drawn_faded_with_route_and_cost(cup_result, tmp_path):
    mine_points = cup_result.curve.control_points.tolist()
    other = next(a for a in cup_result.alternatives if a.curve.control_points.tolist() != mine_points)
    bare = dataclasses.replace(cup_result, alternatives=())
    with_others, without = png_pixels(cup_result, tmp_path / "with.png"), png_pixels(bare, tmp_path / "bare.png")
    mine, theirs = curve_pixels(cup_result, cup_result.curve), curve_pixels(cup_result, other.curve)
    apart = np.min(np.linalg.norm(theirs[:, None] - mine[None], axis=2), axis=1) > 12  # off the result's curve
    assert apart.sum() > 100
    faded = ALTERNATIVE_ALPHA * rgb(ALTERNATIVE_COLORS[0]) + (1 - ALTERNATIVE_ALPHA) * 255.0  # over white paper
    rows, columns = theirs[apart].T
    assert pixels_near(with_others[rows, columns][None], faded, 10) > 0.5 * apart.sum(), "drawn faded where it runs"
    rows, columns = curve_pixels(bare, other.curve)[apart].T  # the same places in the preview without it
    assert pixels_near(without[rows, columns][None], faded, 10) == 0
    rows, columns = mine.T  # the result itself is drawn on top, at full strength
    assert pixels_near(with_others[rows, columns][None], rgb(COLORS["curve"]), 12) > 0.9 * len(mine)
    main, small = drawn_sketch(cup_result).legends
    assert f"{other.route}: cost {other.cost['total']:.4g}" in small.entries[0].label and small.title
    x0, y0, x1, y1 = (int(v) for v in small.box)
    assert (with_others[y0:y1, x0:x1].max(axis=2) < 80).sum() > 50, "its text is drawn"
    assert len(drawn_sketch(bare).legends) == 1


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["cup", "cup without alternatives", "sheet"])
def test_a_preview_drawn_ahead_is_the_same_picture(scene, cup_result, tmp_path):
    """The static layer drawn from the problem before the result, then the result painted over it,
    gives the picture of a preview drawn whole: over the kept pixels when the result stays inside
    the static limits and away from the legend (the sheet), drawn again when not (the cup's routes
    leave the limits of the obstacles and the drawn path)."""
    from splinesynth.io.preview import PlanarSketch, prepare
    from tests.integration.test_output_overhead import sheet_obstacles, sheet_result

    result = {
        "cup": cup_result,
        "cup without alternatives": dataclasses.replace(cup_result, alternatives=()),
        "sheet": sheet_result(sheet_obstacles(6, 10)) if scene == "sheet" else None,
    }[scene]
    assert result is not None
    sketch = PlanarSketch(result.problem, result.curve.order, result.curve.n_control)
    sketch.draw_static()
    sketch.add_result(result)
    assert sketch.keeps_background() == (scene == "sheet")
    whole = png_pixels(result, tmp_path / "whole.png")
    prepare(result.problem)
    ahead = png_pixels(result, tmp_path / "ahead.png")
    assert np.array_equal(whole, ahead)


@pytest.mark.slow
def test_the_text_cache_does_not_change_the_picture(cup_result, tmp_path):
    """Text boxes are measured once per process and kept: a preview drawn with the cache empty is the
    one drawn from it, after other previews filled it (other units, limits, legends)."""
    from splinesynth.io import raster
    from tests.integration.test_output_overhead import sheet_obstacles, sheet_result

    cup_mm = dataclasses.replace(cup_result, problem=dataclasses.replace(cup_result.problem, units="mm"))
    sheet = sheet_result(sheet_obstacles(6, 10))
    for first, second in ((cup_mm, sheet), (sheet, cup_mm)):
        raster._text_box.cache_clear()
        fresh = png_pixels(second, tmp_path / "fresh.png")
        png_pixels(first, tmp_path / "first.png")
        assert raster._text_box.cache_info().currsize > 10
        assert np.array_equal(png_pixels(second, tmp_path / "again.png"), fresh)


@pytest.mark.slow
def test_the_legend_keeps_off_the_curve(cup_result):
    """The legend goes where it hides least: none of the result's curve lies under it, on the cup
    (a route above or below, open corners on both sides)."""
    for result in (cup_result, dataclasses.replace(cup_result, alternatives=())):
        sketch = drawn_sketch(result)
        points = sketch.frame.to_pixels(result.curve.evaluate(result.curve.sample_parameters(2000)))
        for legend in sketch.legends:
            x0, y0, x1, y1 = legend.box
            inside = (points[:, 0] > x0) & (points[:, 0] < x1) & (points[:, 1] > y0) & (points[:, 1] < y1)
            assert not inside.any()
            bx0, by0, bx1, by1 = sketch.frame.box
            assert bx0 <= x0 and x1 <= bx1 and by0 <= y0 and y1 <= by1


@pytest.mark.slow
def test_the_clearance_value_stays_in_the_plot_and_off_the_curve(cup_result):
    """The minimum clearance's value sits at one of the four diagonals of its mark, inside the
    plot box, and none of the result's curve lies under it: marks at both ends and in the middle
    of the cup's route (the middle's up-right place is on the curve's far side of the cup)."""
    lo, hi = cup_result.curve.domain
    for u in (lo, 0.5 * (lo + hi), hi):
        result = dataclasses.replace(cup_result, clearance_parameter=u)
        sketch = drawn_sketch(result)
        x0, y0, x1, y1 = sketch.clearance_box
        bx0, by0, bx1, by1 = sketch.frame.box
        assert bx0 <= x0 < x1 <= bx1 and by0 <= y0 < y1 <= by1, u
        points = sketch.frame.to_pixels(result.curve.evaluate(result.curve.sample_parameters(2000)))
        inside = (points[:, 0] > x0) & (points[:, 0] < x1) & (points[:, 1] > y0) & (points[:, 1] < y1)
        assert not inside.any(), u
        mark, away = sketch.frame.to_pixels(sketch.gap)[0], pt(18)  # the text's nearest corner: a diagonal
        assert min(abs(x0 - (mark[0] + away)), abs(x1 - (mark[0] - away))) < 1e-9, u
        assert min(abs(y1 - (mark[1] - away)), abs(y0 - (mark[1] + away))) < 1e-9, u


def test_what_a_box_hides_counts_only_its_part_inside_the_picture():
    """The inked samples under a box that starts left of or above the picture are those of its
    part inside it (not counted from the far end of the picture); no boxes, no weights."""
    from splinesynth.io.preview_frame import Hiding
    from splinesynth.io.raster import Canvas

    canvas = Canvas(200, 120)
    canvas.fill([(np.array([(-5.0, -5.0), (205.0, -5.0), (205.0, 125.0), (-5.0, 125.0)]), [])], (0, 0, 0))
    hiding = Hiding([], canvas)
    inside, over_the_corner, beyond = hiding.of([(0, 0, 40, 40), (-30, -30, 40, 40), (-60, -60, -20, -20)])
    assert inside == over_the_corner > 0 and beyond == 0
    assert hiding.of([]).shape == (0,)


def test_nearest_points_of_triangles_match_trimesh():
    """The 3D preview's foot of the minimum clearance: the nearest point of each triangle, against
    trimesh's closest_point; a zero-area triangle gives a point of its own, never a nearer one."""
    trimesh_triangles = pytest.importorskip("trimesh.triangles")
    from splinesynth.io.preview import closest_on_triangles

    rng = np.random.default_rng(7)
    triangles = rng.normal(size=(2000, 3, 3))
    flat = triangles[:30].copy()
    flat[:, 1] = flat[:, 0]  # two corners in one
    for point in rng.normal(scale=2.0, size=(20, 3)):
        theirs = trimesh_triangles.closest_point(triangles, np.repeat(point[None], len(triangles), axis=0))
        np.testing.assert_allclose(closest_on_triangles(point, triangles), theirs, atol=1e-12)
        feet = closest_on_triangles(point, flat)
        ac = flat[:, 2] - flat[:, 0]
        along = np.einsum("ij,ij->i", feet - flat[:, 0], ac) / np.einsum("ij,ij->i", ac, ac)
        np.testing.assert_allclose(feet, flat[:, 0] + along[:, None] * ac, atol=1e-12)  # on the segment
        assert np.all((along >= -1e-12) & (along <= 1 + 1e-12))
