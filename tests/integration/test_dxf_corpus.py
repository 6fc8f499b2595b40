"""Every real drawing of the shared corpus either imports or fails with an InputError naming the
file; what imports is cross-checked against an independent reading: ezdxf's own path conversion
(``ezdxf.path.make_path`` after ``ezdxf.disassemble.recursive_decompose``, arcs as 16 or more
Bézier pieces per turn), noded and polygonized by shapely and read by the region rule written
out in ``tests/unit/test_arrangement.py`` (``reference_material``). Our (conservative)
obstacles must contain every sampled point of the reference material, exceed it by at most the
chord tolerance times its perimeter, and have as many parts and holes."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely

from splinesynth.errors import InputError
from splinesynth.io.dxf.read import read_drawing
from tests.unit.test_arrangement import corpus_items, perimeter, reference_material

pytestmark = pytest.mark.corpus

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"
FILES = sorted(CORPUS.glob("*.dxf")) if CORPUS.is_dir() else []
UNREADABLE = {"trimesh_cycloidal_nonstd.dxf"}  # SPLINE without AcDbSpline: readfile and recover fail
RECOVERED = {"ezdxf_AC1003_ancient.dxf", "ezdxf_recover01_damaged.dxf"}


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


def test_obstacles_contain_the_reference_material(corpus_file):
    if corpus_file.name in UNREADABLE:
        pytest.skip("unreadable by design")
    drawing, _ = read(corpus_file)
    items = corpus_items(corpus_file, segments=16)
    gap, chord = drawing.gap_tolerance, drawing.chord_tolerance  # the corpus has no --units: drawing units
    ref = reference_material(items, step=chord / 10, reach=1e-7, gap=gap) if items else shapely.Polygon()
    if ref.is_empty:
        assert drawing.obstacles == ()
        return
    ours = shapely.union_all([shapely.Polygon(o.outline, o.holes) for o in drawing.obstacles] + [shapely.Polygon()])
    lo, hi = np.array(ref.bounds[:2]), np.array(ref.bounds[2:])
    size = max(float(np.max(hi - lo)), 1.0)
    grown = ours.buffer(1e-9 * size)
    # ends that miss each other by less than the gap may meet anywhere within it: the reference moves
    # an end onto the nearest point of the other curve, the reader snaps the two ends together
    core = ref.buffer(-gap - 1e-4 * chord)
    assert core.difference(grown).area == 0.0
    grid = np.stack(np.meshgrid(*(np.linspace(a, b, 120) for a, b in zip(lo, hi))), axis=-1).reshape(-1, 2)
    samples = np.concatenate([grid, shapely.get_coordinates(core.boundary)])
    inside = shapely.points(samples)[shapely.contains_xy(core, samples[:, 0], samples[:, 1])]
    assert shapely.covers(grown, inside).all(), "a point of the reference material lies outside the obstacles"
    assert ours.area - ref.area <= chord * perimeter(ref) + 1e-9 * size**2
    parts = [g for g in shapely.get_parts(ref) if g.area > 0]
    assert len(drawing.obstacles) == len(parts)
    # the same holes: each of ours lies in one of the reference's, and together they fill each of
    # those but for the chord band (holes shrink; two holes that touch are one ring in shapely)
    ours_holes = [shapely.Polygon(h) for o in drawing.obstacles for h in o.holes]
    ref_holes = [shapely.Polygon(h) for g in parts for h in g.interiors]
    for hole in ours_holes:  # (an end snapped within the gap may move a hole's edge by that much)
        assert max(hole.intersection(r).area for r in ref_holes) >= hole.area - gap * hole.length - 1e-9 * size**2
    for hole in ref_holes:
        filled = sum(hole.intersection(h).area for h in ours_holes)
        assert filled >= hole.area - (chord + gap) * hole.length - 1e-9 * size**2
    assert len(ours_holes) >= len(ref_holes)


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
