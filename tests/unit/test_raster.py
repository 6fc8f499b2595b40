"""The previews' canvas (aggdraw): filled shapes cover the area shapely gives (holes open, overlaps
once), a stroke covers length x width, translucent layers blend once, dashes cover their share,
and text boxes are where they are aligned."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from splinesynth.io.raster import Canvas, blend

BLACK = (0, 0, 0)


def coverage(canvas: Canvas) -> np.ndarray:
    """Each pixel's ink, 0 (white) to 1 (black)."""
    return 1.0 - canvas.pixels()[:, :, 0].astype(float) / 255.0


def star(centre: tuple[float, float], r: float, points: int = 7) -> np.ndarray:
    angles = np.arange(2 * points) * np.pi / points
    radii = np.where(np.arange(2 * points) % 2 == 0, r, 0.45 * r)
    return np.column_stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])


@pytest.mark.parametrize("alpha", [1.0, 0.4])
def test_filled_shapes_cover_their_union_once(alpha):
    outer = star((60.0, 50.0), 40.0)
    hole = star((60.0, 50.0), 12.0)[::-1]
    other = np.array([(70.0, 20.0), (150.0, 25.0), (140.0, 90.0), (80.0, 80.0)])  # overlaps the star
    canvas = Canvas(200, 120)
    canvas.fill([(outer, [hole]), (other, [])], BLACK, alpha)
    union = shapely.union_all([shapely.Polygon(outer, [hole]), shapely.Polygon(other)])
    ink = coverage(canvas)
    assert ink.sum() / alpha == pytest.approx(union.area, rel=0.01)
    assert ink.max() == pytest.approx(alpha, abs=1 / 255)  # the overlap is not darker
    assert ink[50, 60] == 0.0  # inside the hole


def test_a_stroke_covers_length_times_width():
    canvas = Canvas(300, 60)
    canvas.strokes([np.array([(20.0, 30.0), (280.0, 30.0)])], BLACK, 4.0)
    assert coverage(canvas).sum() == pytest.approx(260 * 4, rel=0.02)
    dashed = Canvas(300, 60)
    dashed.strokes([np.array([(20.0, 30.0), (280.0, 30.0)])], BLACK, 4.0, dash=(6.0, 4.0))
    dashes = 26  # 6 on, 4 off along 260 (butt ends: each dash exactly 6 long)
    assert 0.98 * 6 * dashes * 4 <= coverage(dashed).sum() <= 1.02 * 6.5 * dashes * 4


def test_a_translucent_polyline_is_blended_once_at_its_joints():
    line = np.column_stack([np.linspace(10, 190, 400), 30 + 10 * np.sin(np.linspace(0, 6, 400))])
    canvas = Canvas(200, 60)
    canvas.strokes([line], (0, 0, 255), 3.0, alpha=0.5)
    red = canvas.pixels()[:, :, 0]
    assert red.min() >= blend((0, 0, 255), 0.5)[0] - 1  # nowhere darker than one blend


def test_text_boxes_are_aligned_where_asked():
    canvas = Canvas(300, 100)
    left = canvas.text(150, 50, "x [mm]", 16.0, BLACK, "right", "center")
    assert left[2] == pytest.approx(150, abs=0.5) and (left[1] + left[3]) / 2 == pytest.approx(50, abs=0.5)
    up = canvas.text(20, 90, "y [mm]", 16.0, BLACK, "left", "bottom", rotation=90)
    assert up[3] - up[1] > up[2] - up[0]  # upright text is taller than wide
    ink = coverage(canvas)
    rows, columns = np.nonzero(ink > 0.5)
    inside = ((columns >= left[0]) & (columns <= left[2]) & (rows >= left[1]) & (rows <= left[3])) | (
        (columns >= up[0]) & (columns <= up[2]) & (rows >= up[1]) & (rows <= up[3])
    )
    assert len(rows) > 100 and inside.all()


def test_translucent_neighbours_are_not_darker_along_their_shared_edge():
    """A mesh's faces are filled one by one: two triangles of a rectangle blend once along the
    diagonal they share (aggdraw grows every fill by a quarter pixel; the canvas gives it faces
    shrunk as much), and together they cover the rectangle's area."""
    first, second = (
        np.array([(10.0, 10.0), (90.0, 10.0), (90.0, 50.0)]),
        np.array([(10.0, 10.0), (90.0, 50.0), (10.0, 50.0)]),
    )
    canvas = Canvas(100, 60)
    canvas.polygons([first, second], np.array([(0, 0, 255), (0, 0, 255)]), 0.5, None, 0.0)
    red = canvas.pixels()[:, :, 0]
    assert red.min() >= blend((0, 0, 255), 0.5)[0] - 1
    assert coverage(canvas).sum() / 0.5 == pytest.approx(80 * 40, rel=0.01)
    opaque = Canvas(100, 60)  # opaque ones keep aggdraw's growth: no light seam between them either
    opaque.polygons([first, second], np.array([(0, 0, 255), (0, 0, 255)]), 1.0, None, 0.0)
    assert opaque.pixels()[12:48, 12:88, 0].max() <= 10


def test_shapes_reaching_far_off_the_picture_are_drawn_where_they_show():
    """AGG draws nothing of a shape beyond ~8.4e6 pixels (24.8 fixed point): a keep-in frame far
    outside a zoomed view, or a line to a far point, is clipped first and shows as it should."""
    frame = Canvas(200, 100)
    far = 1e9
    window = np.array([(50.0, 25.0), (150.0, 25.0), (150.0, 75.0), (50.0, 75.0)])
    frame.fill([(np.array([(-far, -far), (far, -far), (far, far), (-far, far)]), [window])], BLACK)
    assert coverage(frame).sum() == pytest.approx(200 * 100 - 100 * 50, rel=1e-3)
    assert coverage(frame)[50, 100] == 0.0 and coverage(frame)[10, 10] == 1.0
    line = Canvas(200, 100)
    line.strokes([np.array([(0.0, 0.0), (1e10, 1e10)])], BLACK, 2.0)  # the diagonal of the picture's left square
    assert coverage(line).sum() == pytest.approx(2 * 100 * np.sqrt(2), rel=0.01)
    ring = Canvas(200, 100)
    ring.strokes([np.array([(-far, -far), (far, -far), (far, 50.0), (-far, 50.0)])], BLACK, 2.0, closed=True)
    assert coverage(ring).sum() == pytest.approx(2 * 200, rel=0.01)  # its one side across the picture
