"""The run log (.rrd) read back with rerun's own reader, in strict mode."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from splinesynth.cli.view import view, viewer_args
from splinesynth.errors import InputError
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.runlog.curve import CURVE_SAMPLES, band_strips, phase_messages, recording_id_for, write_rrd
from splinesynth.model.problem import make_problem
from splinesynth.model.result import COST_TERMS, Result, Trace

# --- read-back helper (the one place that knows the reader's API) ---------------------------------


def entity_paths(path: Path) -> set[str]:
    """Every entity path that holds data in the recording."""
    return {chunk.entity_path for chunk in RrdReader(path).stream().to_chunks()}


def read_column(path: Path, entity: str, component: str, timeline: str = "step") -> tuple[np.ndarray, list]:
    """One component of a temporal entity over a timeline: (times, values) sorted by time, all
    chunks of the entity concatenated."""
    times, values = [], []
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=False).to_chunks():
        batch = chunk.to_record_batch()
        times.extend(batch.column(timeline).to_pylist())
        values.extend(batch.column(component).to_pylist())
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def read_scalars(path: Path, entity: str, timeline: str = "step") -> tuple[np.ndarray, np.ndarray]:
    times, values = read_column(path, entity, "Scalars:scalars", timeline)
    return times, np.array([v[0] for v in values])


def read_strips(path: Path, entity: str, archetype: str = "LineStrips2D") -> tuple[np.ndarray, list[np.ndarray]]:
    """Per time: the first strip of a line-strip entity as a float32 (m, dim) array."""
    times, values = read_column(path, entity, f"{archetype}:strips")
    return times, [np.asarray(v[0], dtype=np.float32) for v in values]


# --- a realistic hand-built run ------------------------------------------------------------------


def _obstacles() -> tuple[Obstacle, ...]:
    square = np.array([[3.0, 1.0], [5.0, 1.0], [5.0, 3.0], [3.0, 3.0]])
    ell = np.array([[6.0, -2.0], [9.0, -2.0], [9.0, -1.0], [7.0, -1.0], [7.0, 1.5], [6.0, 1.5]])
    ell_pieces = (
        np.array([[6.0, -2.0], [9.0, -2.0], [9.0, -1.0], [6.0, -1.0]]),
        np.array([[6.0, -1.0], [7.0, -1.0], [7.0, 1.5], [6.0, 1.5]]),
    )
    return (
        Obstacle(square, (), (square,), "LWPOLYLINE #A1", "OBST"),
        Obstacle(ell, (), ell_pieces, "LWPOLYLINE #B2", "OBST"),
    )


def make_result(steps: int = 40, dim: int = 2, seed: int = 12345678, source: str | None = None) -> Result:
    """A Result whose trace looks like an anneal: cooling temperature, shrinking steps, costs that
    fall, control points that wander and settle."""
    rng = np.random.default_rng(seed)
    path = np.column_stack([np.linspace(0.0, 12.0, 7), np.zeros(7)] + ([np.zeros(7)] if dim == 3 else []))
    problem = make_problem(
        _obstacles() if dim == 2 else (),
        path,
        {"cost": {"K1": 200.0, "K2": 30.0, "K3": 5.0}, "anneal": {"seed": seed}},
        source=source,
        source_hash=None if source is None else f"hash-of-{source}",
    )
    start = problem.initial_curve.control_points
    walk = np.cumsum(rng.normal(0.0, 0.3, (steps, *start.shape)) * np.geomspace(1, 0.01, steps)[:, None, None], axis=0)
    walk[:, [0, -1]] = 0.0
    control = start[None] + walk
    cost = np.abs(rng.normal(1.0, 0.2, (steps, 5))) * np.geomspace(50, 1, steps)[:, None]
    cost[:, 4] = 0.0
    cost[steps // 2 :, 1] = 0.0
    cost[:, 0] = cost[:, 1:].sum(axis=1)
    best_index = np.array([int(np.argmin(cost[: i + 1, 0])) for i in range(steps)])
    trace = Trace(
        temperature=10.0 * 0.9 ** np.arange(steps),
        step=np.geomspace(0.6, 0.006, steps),
        acceptance=np.linspace(0.8, 0.05, steps),
        evaluations=np.cumsum(rng.integers(50, 150, steps)),
        cost=cost,
        best_cost=cost[best_index, 0],
        control_points=control,
        best_control_points=control[best_index],
        melt_temperature=11.1,
        melt_acceptance=0.81,
        melt_rounds=3,
        stop_reason="unchanged",
    )
    curve = problem.initial_curve.with_control_points(control[best_index[-1]])
    final = {name: float(cost[best_index[-1], j]) for j, name in enumerate(COST_TERMS)}
    return Result(curve, final, 0.4, 1.5, 0, int(trace.evaluations[-1]), 0.25, seed, trace, problem)


@pytest.fixture(autouse=True)
def strict_mode():
    """Bad data raises instead of warning, for every test here."""
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


@pytest.fixture(scope="module")
def result() -> Result:
    return make_result(source="designs/bracket.dxf")


@pytest.fixture()
def rrd(result: Result, tmp_path: Path) -> Path:
    return write_rrd(result, tmp_path / "bracket.rrd")


# --- the tests -----------------------------------------------------------------------------------


def test_entity_paths_exist(rrd: Path, result: Result) -> None:
    paths = entity_paths(rrd)
    expected = {f"/cost/{name}" for name in COST_TERMS} | {
        "/cost/best_total",
        "/schedule/temperature",
        "/schedule/step_size",
        "/schedule/acceptance",
        "/log",
        "/world/current/curve",
        "/world/current/control_polygon",
        "/world/current/control_points",
        "/world/best/curve",
        "/world/result/curve",
        "/world/result/control_polygon",
        "/world/initial/curve",
        "/world/initial/control_polygon",
        "/__properties/run",
        "/__properties/weights",
    }
    expected |= {"/world/obstacles/outlines", "/world/obstacles/pieces", "/world/obstacles/band"}
    assert expected <= paths


def test_obstacles_are_static_strips_labelled_by_obstacle(rrd: Path, result: Result) -> None:
    (chunk,) = RrdReader(rrd).stream().filter(content="/world/obstacles/pieces", is_static=True).to_chunks()
    batch = chunk.to_record_batch()
    strips = batch.column("LineStrips2D:strips").to_pylist()[0]
    labels = batch.column("LineStrips2D:labels").to_pylist()[0]
    pieces = [p for o in result.problem.obstacles for p in o.pieces]
    assert len(strips) == len(pieces) == len(labels)
    np.testing.assert_array_equal(np.asarray(strips[-1], dtype=np.float32)[:-1], pieces[-1].astype(np.float32))
    assert labels[-1] == f"1: {result.problem.obstacles[1].source}"


def test_file_has_footer_and_blueprint(rrd: Path, result: Result) -> None:
    reader = RrdReader(rrd)
    assert "/cost/total" in reader.store().summary()  # store() reads the footer's manifest
    assert len(reader.blueprints()) == 1
    (recording,) = reader.recordings()
    assert recording.application_id == "splinesynth"
    assert recording.recording_id == recording_id_for(result)


def test_one_logged_step_per_outer_loop(rrd: Path, result: Result) -> None:
    for entity, component in (
        ("/cost/total", "Scalars:scalars"),
        ("/world/current/curve", "LineStrips2D:strips"),
        ("/world/best/curve", "LineStrips2D:strips"),
    ):
        steps, _ = read_column(rrd, entity, component)
        assert np.array_equal(steps, np.arange(len(result.trace)))
    evaluations, _ = read_scalars(rrd, "/cost/total", timeline="evaluations")
    assert np.array_equal(evaluations, result.trace.evaluations)


def test_each_scalar_series_equals_the_trace(rrd: Path, result: Result) -> None:
    trace = result.trace
    expected = {f"/cost/{name}": trace.term(name) for name in COST_TERMS}
    expected.update(
        {
            "/cost/best_total": trace.best_cost,
            "/schedule/temperature": trace.temperature,
            "/schedule/step_size": trace.step,
            "/schedule/acceptance": trace.acceptance,
        }
    )
    for entity, values in expected.items():
        _, logged = read_scalars(rrd, entity)
        np.testing.assert_array_equal(logged, values, err_msg=entity)


def test_last_logged_curve_equals_the_result_curve(rrd: Path, result: Result) -> None:
    u = result.curve.sample_parameters(CURVE_SAMPLES)
    want = result.curve.evaluate(u).astype(np.float32)
    steps, curves = read_strips(rrd, "/world/result/curve")
    assert steps.tolist() == [len(result.trace) - 1]
    np.testing.assert_array_equal(curves[0], want)
    _, best = read_strips(rrd, "/world/best/curve")
    np.testing.assert_allclose(best[-1], want, rtol=1e-6, atol=1e-6)
    _, polygon = read_strips(rrd, "/world/result/control_polygon")
    np.testing.assert_array_equal(polygon[0], result.curve.control_points.astype(np.float32))


def test_current_curve_follows_the_trace(rrd: Path, result: Result) -> None:
    u = result.curve.sample_parameters(CURVE_SAMPLES)
    _, curves = read_strips(rrd, "/world/current/curve")
    _, polygons = read_strips(rrd, "/world/current/control_polygon")
    for i in (0, len(result.trace) // 2, len(result.trace) - 1):
        points = result.trace.control_points[i]
        np.testing.assert_allclose(
            curves[i], result.curve.with_control_points(points).evaluate(u), rtol=1e-6, atol=1e-5
        )
        np.testing.assert_array_equal(polygons[i], points.astype(np.float32))


def test_text_log_tells_the_phases(rrd: Path, result: Result) -> None:
    steps, texts = read_column(rrd, "/log", "TextLog:text")
    texts = [t[0] for t in texts]
    assert texts[0].startswith("melting: T0 = 11.1")
    assert any("obstacle term reached 0 at outer loop 20" in t for t in texts)
    assert any(t == "stopped after 40 outer loops: unchanged" for t in texts)
    assert texts[-1].startswith("search")
    assert steps[-1] == len(result.trace) - 1
    assert [m[2] for m in phase_messages(result)] == texts


def test_recording_properties(rrd: Path, result: Result) -> None:
    (run,) = RrdReader(rrd).stream().filter(content="/__properties/run").to_chunks()
    batch = run.to_record_batch()
    assert batch.column("source").to_pylist() == [["designs/bracket.dxf"]]
    assert batch.column("seed").to_pylist() == [[result.seed]]
    (weights,) = RrdReader(rrd).stream().filter(content="/__properties/weights").to_chunks()
    assert weights.to_record_batch().column("K1").to_pylist() == [[200.0]]


def test_batch_of_designs_gets_distinct_recording_ids(tmp_path: Path) -> None:
    designs = [make_result(steps=5, source=f"batch/part{i}.dxf") for i in range(3)]
    designs.append(make_result(steps=5, seed=29, source="batch/part0.dxf"))
    ids = [RrdReader(write_rrd(r, tmp_path / f"{i}.rrd")).recordings()[0].recording_id for i, r in enumerate(designs)]
    assert len(set(ids)) == len(ids)
    again = write_rrd(make_result(steps=5, source="batch/part0.dxf"), tmp_path / "again.rrd")
    assert RrdReader(again).recordings()[0].recording_id == ids[0]  # deterministic per design
    chosen = write_rrd(designs[0], tmp_path / "chosen.rrd", recording_id="my-run")
    assert RrdReader(chosen).recordings()[0].recording_id == "my-run"


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts this process's threads in /proc (Linux)")
def test_a_written_log_leaves_no_thread_behind(result: Result, tmp_path: Path) -> None:
    """Each log's recording and its blueprint's (a batcher and a sender thread each, ~2 MiB) end
    with the write: a batch's client writes one for every design (it had kept four threads a design)."""
    write_rrd(result, tmp_path / "first.rrd")
    before = _threads()
    for i in range(5):
        write_rrd(result, tmp_path / f"{i}.rrd")
    deadline = time.monotonic() + 5.0
    while _threads() > before and time.monotonic() < deadline:  # a thread may take a moment to exit
        time.sleep(0.05)
    assert _threads() <= before


def test_three_dimensional_problem(tmp_path: Path) -> None:
    result = make_result(steps=6, dim=3)
    path = write_rrd(result, tmp_path / "space.rrd")
    _, curves = read_strips(path, "/world/result/curve", archetype="LineStrips3D")
    assert curves[0].shape == (CURVE_SAMPLES, 3)


def test_empty_trace_still_writes_a_log(tmp_path: Path) -> None:
    full = make_result(steps=3)
    trace = full.trace
    empty = type(trace)(
        **{
            **trace.__dict__,
            **{
                k: getattr(trace, k)[:0]
                for k in (
                    "temperature",
                    "step",
                    "acceptance",
                    "evaluations",
                    "cost",
                    "best_cost",
                    "control_points",
                    "best_control_points",
                )
            },
        }
    )
    path = write_rrd(type(full)(**{**full.__dict__, "trace": empty}), tmp_path / "empty.rrd")
    _, texts = read_column(path, "/log", "TextLog:text")
    assert texts[0][0].startswith("melting")


def test_tolerance_band_is_the_offset_of_the_obstacle() -> None:
    shapely = pytest.importorskip("shapely")
    tolerance = 0.25
    for obstacle in _obstacles():
        polygon = shapely.Polygon(obstacle.outline)
        strips = band_strips(obstacle, tolerance)
        points = np.vstack(strips)
        dist = shapely.distance(polygon, shapely.points(points))
        assert np.all(np.abs(dist - tolerance) <= 1e-3 * tolerance)
        edge = polygon.buffer(tolerance, quad_segs=64).exterior
        probe = shapely.line_interpolate_point(edge, np.linspace(0.0, 1.0, 200), normalized=True)
        lines = shapely.MultiLineString([s.tolist() for s in strips])
        assert shapely.distance(lines, probe).max() < 0.02 * tolerance


def test_band_of_a_plate_with_holes_is_shapelys_buffer_edge() -> None:
    """Holes wider than 2t keep a shrunken band edge inside (sharp where the hole has corners),
    narrower ones close; a notch narrower than 2t is bridged. Every strip point is at distance t
    from the plate, and shapely's buffer edge is covered by the strips."""
    shapely = pytest.importorskip("shapely")
    from splinesynth.io.runlog.band import obstacle_band_strips

    t = 0.5
    outline = np.array([[0, 0], [14, 0], [14, 4], [6.4, 4], [6.4, 2.5], [5.9, 2.5], [5.9, 4], [0, 4]], float)
    clockwise = np.linspace(0, -2 * np.pi, 40, endpoint=False)
    holes = (
        np.array([[1, 1], [1, 3], [4, 3], [4, 1]], float),  # 3 x 2: wider than 2t, a sharp-cornered edge inside
        np.array([[8, 1.5], [8, 2.2], [8.7, 2.2], [8.7, 1.5]], float),  # 0.7 wide: closes
        [12.0, 2.0] + 0.8 * np.column_stack([np.cos(clockwise), np.sin(clockwise)]),  # round: a smaller circle
    )
    plate = Obstacle(outline, holes, (), "plate", "OBST")
    lone = Obstacle(np.array([[16.0, 0], [17, 0], [17, 1], [16, 1]]), (), (), "square", "OBST")
    packed, owners = obstacle_band_strips([plate, lone], t)
    strips = packed.as_list()
    assert len(strips) == len(owners) and set(owners.tolist()) == {0, 1}
    for k, obstacle in enumerate([plate, lone]):
        polygon = shapely.Polygon(obstacle.outline, obstacle.holes)
        mine = [s for s, o in zip(strips, owners) if o == k]
        dist = shapely.distance(polygon, shapely.points(np.vstack(mine)))
        np.testing.assert_allclose(dist, t, rtol=1e-9)
        edge = polygon.buffer(t, quad_segs=64).boundary
        probe = shapely.line_interpolate_point(edge, np.linspace(0.0, 1.0, 4000), normalized=True)
        assert shapely.distance(shapely.MultiLineString([s.tolist() for s in mine]), probe).max() < 0.01 * t
    assert band_strips(plate, t)[0].tolist() == strips[0].tolist()


def test_write_is_atomic_and_leaves_no_partial_file(result: Result, tmp_path: Path) -> None:
    path = write_rrd(result, tmp_path / "out" / "run.rrd")
    assert [p.name for p in path.parent.iterdir()] == ["run.rrd"]


def test_viewer_binds_to_localhost(tmp_path: Path) -> None:
    args = viewer_args(tmp_path / "run.rrd")
    assert args[-1] == str(tmp_path / "run.rrd")
    assert args[args.index("--bind") + 1] == "127.0.0.1"
    shot = viewer_args("run.rrd", screenshot="shot.png")
    assert "--headless" in shot and shot[shot.index("--screenshot-to") + 1] == "shot.png"
    with pytest.raises(InputError, match="run log not found"):
        view(tmp_path / "missing.rrd")


def test_a_real_synthesis_logs_its_whole_trace(tmp_path: Path) -> None:
    import splinesynth as ss

    path = np.column_stack([np.linspace(0.0, 12.0, 7), np.zeros(7)])
    problem = make_problem(
        _obstacles(),
        path,
        {"cost": {"K1": 200.0, "K2": 30.0, "K3": 5.0, "tolerance": 0.25}, "anneal": {"eps_max": 1.0, "outer_max": 60}},
    )
    result = ss.synthesize(problem, seed=9725)
    rrd = write_rrd(result, tmp_path / "real.rrd")
    steps, total = read_scalars(rrd, "/cost/total")
    assert len(result.trace) > 0 and np.array_equal(steps, np.arange(len(result.trace)))
    np.testing.assert_array_equal(total, result.trace.term("total"))
    _, best = read_strips(rrd, "/world/best/curve")
    _, final = read_strips(rrd, "/world/result/curve")
    want = result.curve.evaluate(result.curve.sample_parameters(CURVE_SAMPLES)).astype(np.float32)
    np.testing.assert_array_equal(final[0], want)
    # the trace's best is the anneal's; the result adds the polish (and picks among restarts)
    annealed = result.curve.with_control_points(result.trace.best_control_points[-1])
    want_best = annealed.evaluate(annealed.sample_parameters(CURVE_SAMPLES)).astype(np.float32)
    np.testing.assert_allclose(best[-1], want_best, rtol=1e-6, atol=1e-5)


# --- the CLI: synth writes a log beside its output, view opens one (never spawned here) ---------

FIG09 = Path(__file__).resolve().parents[2] / "data/paper/fig09.dxf"


@pytest.fixture()
def spawned(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    """Commands the viewer launcher would run; nothing is started."""
    import subprocess

    calls: list[list[str]] = []

    def run(args, **kwargs):
        calls.append(list(args))
        return subprocess.CompletedProcess(args, 0)

    monkeypatch.setattr(subprocess, "run", run)
    monkeypatch.setenv("DISPLAY", ":0")  # the viewer's window needs a display; nothing is started here
    return calls


@pytest.mark.slow
@pytest.mark.skipif(not FIG09.is_file(), reason="paper case fig09 not generated")
def test_synth_writes_a_run_log_beside_the_output(tmp_path: Path, spawned: list) -> None:
    from splinesynth.cli.main import main

    assert main(["synth", str(FIG09), "-o", str(tmp_path / "fig09.dxf")]) == 0
    _, total = read_scalars(tmp_path / "fig09.rrd", "/cost/total")
    assert total.size > 0
    assert (
        main(["synth", str(FIG09), "-o", str(tmp_path / "b.dxf"), "--rrd", str(tmp_path / "logs/b.rrd"), "--view"]) == 0
    )
    assert (tmp_path / "logs/b.rrd").is_file() and not (tmp_path / "b.rrd").exists()
    assert spawned and spawned[-1][-1] == str(tmp_path / "logs/b.rrd") and "127.0.0.1" in spawned[-1]
    assert main(["synth", str(FIG09), "-o", str(tmp_path / "c.dxf"), "--no-rrd"]) == 0
    assert not (tmp_path / "c.rrd").exists()


def test_view_subcommand_opens_the_file_on_localhost(rrd: Path, spawned: list) -> None:
    from splinesynth.cli.main import main

    assert main(["view", str(rrd)]) == 0
    (command,) = spawned
    assert command[-1] == str(rrd) and command[command.index("--bind") + 1] == "127.0.0.1"
    assert main(["view", str(rrd.with_name("missing.rrd"))]) == 2


def test_static_strips_made_ahead_are_the_ones_written(result: Result, tmp_path: Path) -> None:
    """The writer process prepares the obstacle strips from the problem while the search runs; the
    result arrives as a copy (pickled): the file gets the same strips, and a changed tolerance does
    not pick up the prepared ones."""
    import dataclasses
    import pickle

    from splinesynth.io.runlog import curve as runlog_curve

    def band(path: Path) -> list:
        (chunk,) = RrdReader(path).stream().filter(content="/world/obstacles/band", is_static=True).to_chunks()
        return chunk.to_record_batch().column("LineStrips2D:strips").to_pylist()[0]

    whole = band(write_rrd(result, tmp_path / "whole.rrd"))
    runlog_curve.prepare_static(pickle.loads(pickle.dumps(result.problem)))
    assert len(runlog_curve._STRIPS) == 1
    assert band(write_rrd(pickle.loads(pickle.dumps(result)), tmp_path / "ahead.rrd")) == whole
    assert not runlog_curve._STRIPS  # used once
    wider = dataclasses.replace(result.problem.cost, tolerance=2 * float(result.problem.cost.tolerance))
    other = dataclasses.replace(result.problem, cost=wider)
    assert runlog_curve.problem_digest(other) != runlog_curve.problem_digest(result.problem)
