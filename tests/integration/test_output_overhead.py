"""The run log and the preview of a drawing of many pieces stay compact: the static obstacles are one
batch of line strips per kind in the .rrd (read back with rerun's reader), the band of many
obstacles at once is each obstacle's band (shapely's buffer as the reference), and the preview draws
every obstacle and the band where shapely puts them. Times are measured in ``benchmarks/overhead.py``,
not here."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import shapely
from rerun.chunk import RrdReader

import splinesynth as ss
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.runlog.band import band_strips, closed_rings, obstacle_band_strips
from splinesynth.io.runlog.curve import write_rrd
from splinesynth.model.problem import make_problem
from splinesynth.model.result import Result
from tests.integration.test_outputs_3d import make_trace

TOLERANCE = 0.3


def sheet_obstacles(rows: int = 12, columns: int = 25) -> tuple[Obstacle, ...]:
    """A grid of small squares and triangles above a plate with a row of square holes (the plate
    split into convex pieces by the decomposer): a sheet of a few hundred pieces."""
    shapes = []
    for i in range(columns):
        for j in range(rows):
            x, y = 2.0 * i, 3.0 + 2.0 * j
            ring = [(x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1)] if (i + j) % 2 else [(x, y), (x + 1, y), (x, y + 1)]
            shapes.append(Obstacle(np.array(ring, dtype=float), (), (np.array(ring, dtype=float),), f"part {i},{j}"))
    holes = [[(x, -2.0), (x, -1.0), (x + 1.0, -1.0), (x + 1.0, -2.0)] for x in np.arange(1.0, 2.0 * columns - 2, 3.0)]
    plate = Obstacle.from_polygon([(0, -3), (2.0 * columns, -3), (2.0 * columns, 0), (0, 0)], holes, source="plate")
    return (*shapes, plate)


def sheet_result(obstacles) -> Result:
    """A hand-made result whose curve runs along the corridor between the plate and the parts."""
    problem = make_problem(obstacles, np.array([[-1.0, 1.5], [51.0, 1.5]]), {"cost": {"tolerance": TOLERANCE}})
    start = problem.initial_curve.control_points
    final = start + np.array([0.0, 0.1])
    cost = {"total": 1.0, "obstacle": 0.0, "length": 1.0, "parametric": 0.0, "curvature": 0.0}
    curve = problem.initial_curve.with_control_points(final)
    return Result(curve, cost, 1.0, 0.5, 0, 100, 0.1, 1, make_trace(start, final), problem)


@pytest.fixture(scope="module")
def sheet() -> Result:
    return sheet_result(sheet_obstacles())


def static_strips(rrd: Path, entity: str) -> tuple[int, list, list]:
    """(chunks, strips, labels) of a static line-strip entity."""
    chunks = RrdReader(rrd).stream().filter(content=entity, is_static=True).to_chunks()
    batch = chunks[0].to_record_batch()
    return (
        len(chunks),
        batch.column("LineStrips2D:strips").to_pylist()[0],
        batch.column("LineStrips2D:labels").to_pylist()[0],
    )


def test_static_obstacles_are_one_batch_of_strips_per_kind(sheet, tmp_path):
    obstacles = sheet.problem.obstacles
    rrd = write_rrd(sheet, tmp_path / "sheet.rrd")
    pieces = [p for o in obstacles for p in o.pieces]
    assert len(pieces) > 300
    chunks, strips, labels = static_strips(rrd, "/world/obstacles/pieces")
    assert chunks == 1 and len(strips) == len(pieces) == len(labels)
    for got, want in zip(strips[::37], closed_rings(pieces).as_list()[::37]):
        np.testing.assert_array_equal(np.asarray(got), want.astype(np.float32))
    chunks, strips, labels = static_strips(rrd, "/world/obstacles/outlines")
    rings = [r for o in obstacles for r in (o.outline, *o.holes)]
    assert chunks == 1 and len(strips) == len(rings) and labels[-1] == f"{len(obstacles) - 1}: plate"
    chunks, strips, labels = static_strips(rrd, "/world/obstacles/band")
    band, owners = obstacle_band_strips(obstacles, TOLERANCE)
    assert chunks == 1 and len(strips) == len(band.lengths) == len(labels)
    assert labels == [f"{k}: {obstacles[k].source}" for k in owners.tolist()]


def test_band_of_many_obstacles_is_each_obstacles_band(sheet):
    """Obstacles do not cut each other's band; each band is shapely's buffer edge of its obstacle."""
    shapely = pytest.importorskip("shapely")
    obstacles = sheet.problem.obstacles
    packed, owners = obstacle_band_strips(obstacles, TOLERANCE)
    strips = packed.as_list()
    for k in (0, 1, 137, len(obstacles) - 1):
        mine = [s for s, o in zip(strips, owners.tolist()) if o == k]
        alone = band_strips(obstacles[k], TOLERANCE)
        assert len(mine) == len(alone) and all(np.array_equal(a, b) for a, b in zip(mine, alone))
        polygon = shapely.Polygon(obstacles[k].outline, obstacles[k].holes)
        np.testing.assert_allclose(shapely.distance(polygon, shapely.points(np.vstack(mine))), TOLERANCE, rtol=1e-9)
        edge = polygon.buffer(TOLERANCE, quad_segs=64).boundary
        probe = shapely.line_interpolate_point(edge, np.linspace(0.0, 1.0, 2000), normalized=True)
        assert shapely.distance(shapely.MultiLineString([s.tolist() for s in mine]), probe).max() < 0.01 * TOLERANCE


def test_preview_draws_every_obstacle_of_the_sheet(sheet, tmp_path):
    """Each of the sheet's ~1,000 obstacles is filled where shapely puts a point inside it, and
    the band's colour lies where shapely says a point is within t of an obstacle and outside all."""
    from PIL import Image

    from splinesynth.io.preview import BAND_ALPHA, COLORS, PlanarSketch
    from splinesynth.io.raster import blend, rgb

    sketch = PlanarSketch(sheet.problem, sheet.curve.order, sheet.curve.n_control)
    sketch.add_result(sheet)
    sketch.draw()  # where its legends land

    def visible(pixels: np.ndarray) -> np.ndarray:
        """The pixels no legend covers."""
        keep = np.ones(len(pixels), dtype=bool)
        for x0, y0, x1, y1 in (legend.box for legend in sketch.legends):
            keep &= ~(
                (pixels[:, 0] > x0 - 2) & (pixels[:, 0] < x1 + 2) & (pixels[:, 1] > y0 - 2) & (pixels[:, 1] < y1 + 2)
            )
        return keep

    out = Path(ss.write(sheet, tmp_path / "sheet.png"))
    with Image.open(out) as img:
        image = np.asarray(img.convert("RGB")).astype(int)
    obstacles = sheet.problem.obstacles
    polygons = [shapely.Polygon(o.outline, o.holes) for o in obstacles]
    inner = [p.buffer(-0.08) for p in polygons]  # a pixel is ~0.04 units here: well inside
    probes = np.array([shapely.get_coordinates(p.point_on_surface())[0] for p in inner if not p.is_empty])
    assert len(probes) >= 0.9 * len(obstacles)
    pixels = sketch.frame.to_pixels(probes)
    columns, rows = np.round(pixels[visible(pixels)] - 0.5).astype(int).T
    grey = np.array(rgb(COLORS["obstacle"]))
    assert len(rows) > 0.7 * len(probes)
    assert (np.abs(image[rows, columns] - grey).max(axis=1) <= 2).mean() > 0.97  # the rest: on a grid line
    union = shapely.union_all(polygons)
    band = shapely.difference(union.buffer(0.8 * TOLERANCE), union.buffer(0.2 * TOLERANCE))
    rng = np.random.default_rng(1)
    lo, hi = np.array(union.bounds[:2]), np.array(union.bounds[2:])
    points = rng.uniform(lo, hi, (4000, 2))
    points = points[shapely.contains_xy(band, points[:, 0], points[:, 1])][:300]
    pixels = sketch.frame.to_pixels(points)
    columns, rows = np.round(pixels[visible(pixels)] - 0.5).astype(int).T
    orange = np.array(blend(rgb(COLORS["band"]), BAND_ALPHA))
    near = np.abs(image[rows, columns] - orange).max(axis=1) <= 2
    assert len(rows) > 100 and near.mean() > 0.9  # the rest: under the grid or the curve


@pytest.mark.subprocess
def test_the_writers_write_the_log_and_the_preview_at_once(sheet, tmp_path):
    """The run-log writer takes the PNG too, in a second process (both written at the same time,
    each import overlapping the run)."""
    from PIL import Image

    from splinesynth.io.preview import title
    from splinesynth.io.runlog.process import RunLogWriter
    from tests.integration.test_runlog import read_scalars

    with RunLogWriter(tmp_path / "sheet.rrd", tmp_path / "sheet.png") as writer:
        assert [w.paths for w in writer.workers] == [[tmp_path / "sheet.rrd"], [tmp_path / "sheet.png"]]
        assert len({w.process.pid for w in writer.workers}) == 2
        writer.write(sheet)
    _, total = read_scalars(tmp_path / "sheet.rrd", "/cost/total")
    np.testing.assert_array_equal(total, sheet.trace.term("total"))
    with Image.open(tmp_path / "sheet.png") as image:
        assert image.size == (1350, 825) and image.text["Title"] == title(sheet)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sheet.png", "sheet.rrd"]


@pytest.mark.subprocess
def test_the_writer_process_draws_the_preview_ahead_from_the_problem(sheet, tmp_path):
    """Handed the problem first, the writer draws the static layer before the result arrives; the
    PNG is the picture drawn whole in this process."""
    from PIL import Image

    from splinesynth.io.runlog.process import RunLogWriter

    with RunLogWriter(tmp_path / "ahead.png") as writer:
        writer.prepare(sheet.problem)
        writer.write(sheet)
    ss.write(sheet, tmp_path / "whole.png")
    with Image.open(tmp_path / "ahead.png") as ahead, Image.open(tmp_path / "whole.png") as whole:
        assert np.array_equal(np.asarray(ahead), np.asarray(whole))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ahead.png", "whole.png"]


@pytest.mark.subprocess
def test_a_preview_the_writer_cannot_draw_is_one_line_and_no_file(sheet, tmp_path):
    from splinesynth.io.runlog.process import RunLogWriter

    space_curve = ss.BSplineCurve(np.random.default_rng(1).uniform(0, 1, (5, 3)), 4)
    broken = dataclasses.replace(sheet, curve=space_curve)
    with RunLogWriter(tmp_path / "c.png") as writer:
        writer.prepare(sheet.problem)
        with pytest.raises(ss.ExportError) as caught:
            writer.write(broken)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{tmp_path / 'c.png'}: the curve has 3 coordinates")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.subprocess
def test_synth_draws_its_preview_in_the_writer_process(tmp_path):
    """``synth -o c.png`` leaves the preview out of the command's own process (the writer process
    draws it); the PNG is complete when the command returns."""
    import subprocess
    import sys

    drawing = Path(__file__).resolve().parents[2] / "data" / "paper" / "fig09.dxf"
    code = (
        "import sys; from splinesynth.cli.main import main; "
        f"status = main(['synth', {str(drawing)!r}, '-o', {str(tmp_path / 'c.png')!r}, '--no-rrd']); "
        "print('splinesynth.io.preview' in sys.modules, status)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "False 0"
    assert f"wrote {tmp_path / 'c.png'}" in done.stdout
    from PIL import Image

    with Image.open(tmp_path / "c.png") as image:
        image.load()
        assert image.size == (1350, 825) and "fig09.dxf" in image.text["Title"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.png"]
