"""The order a batch hands its designs out (``batch.run.longest_first``): the longest first, by
an earlier run's wall times, meshes before drawings without one, the discovery order otherwise."""

from __future__ import annotations

from pathlib import Path

from splinesynth.batch.discovery import Design
from splinesynth.batch.run import longest_first, plan


def designs(*paths: str) -> list[tuple[int, Design]]:
    return [(i, Design(p, Path(p), None, p.rsplit(".", 1)[0])) for i, p in enumerate(paths)]


def order(todo: list[tuple[int, Design]]) -> list[str]:
    return [design.path for _, design in todo]


def test_a_first_run_hands_out_the_meshes_first_and_keeps_the_drawings_in_order():
    todo = designs("a/one.dxf", "b/two.dxf", "c/part.STL", "d/three.dxf", "e/body.obj")
    assert order(longest_first(todo, {})) == ["c/part.STL", "e/body.obj", "a/one.dxf", "b/two.dxf", "d/three.dxf"]


def test_an_earlier_run_orders_the_designs_by_the_time_they_took():
    todo = designs("a.dxf", "b.dxf", "c.stl", "d.dxf", "new.dxf", "new.stl")
    earlier = {
        "a.dxf": {"wall_seconds": 0.1},
        "b.dxf": {"wall_seconds": 2.5},
        "c.stl": {"wall_seconds": 0.4},
        "d.dxf": {"wall_seconds": None},  # a failed row without a time counts as unknown
    }
    assert order(longest_first(todo, earlier)) == ["new.stl", "b.dxf", "c.stl", "a.dxf", "d.dxf", "new.dxf"]


def test_the_plan_reads_the_earlier_times_without_resume(tmp_path):
    root, out = tmp_path / "designs", tmp_path / "out"
    root.mkdir()
    out.mkdir()
    for name in ("quick.dxf", "slow.dxf"):
        (root / name).write_text("0\nEOF\n")
    (out / "summary.json").write_text(
        '{"designs": [{"path": "quick.dxf", "wall_seconds": 0.2}, {"path": "slow.dxf", "wall_seconds": 3.0}]}'
    )
    todo = [(i, Design(n, root / n, None, n[:-4])) for i, n in enumerate(["quick.dxf", "slow.dxf"])]
    rows, planned = plan([d for _, d in todo], root, out, ("dxf",), {}, resume=False)
    assert rows == {} and order(planned) == ["slow.dxf", "quick.dxf"]
    assert [index for index, _ in planned] == [1, 0]  # each keeps its discovery index (the row's place)
