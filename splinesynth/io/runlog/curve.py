"""A run as a rerun recording (``.rrd``) for playback of the anneal in the rerun viewer.

This module and its helpers ``io/runlog/{surface,band,common,native,catalog}`` write it through
rerun's native bindings (:mod:`.native`), not its Python package: ``import rerun`` costs ~0.45 s
of CPU and is needed only to make the catalog's entries once (:mod:`.catalog`). Everything per outer loop is
sent in columns (one ``send_columns`` per entity), never a ``log`` call per step. Entities of a
curve run:

- static: ``world/obstacles/{outlines,pieces,band}`` (planar obstacles: one entity per kind,
  every obstacle's strips in one arrow array, each strip labelled with its obstacle; logged once,
  so a sheet of 1,000 pieces is three entities), ``world/obstacles/solids`` (solid obstacles: one Mesh3D),
  ``world/initial/{control_polygon,control_points,curve}``
- timelines ``step`` (outer loop) and ``evaluations``: ``world/current/{curve,control_polygon,
  control_points}``, ``world/best/curve``, ``world/result/{curve,control_polygon}`` (last step),
  ``cost/<term>`` for every COST_TERMS entry and ``cost/best_total``,
  ``schedule/{temperature,step_size,acceptance}``, and the text log ``log``
- recording properties ``run``, ``weights``, ``anneal``, ``outcome``

Here: the entry point :func:`write_rrd`, the recording id and the curve-run entities. Surface
runs (their entities listed there) and solid obstacles are in :mod:`.surface`, the tolerance
band's geometry (all obstacles in one vectorized pass) in :mod:`.band`, and what both kinds of
run send (the blueprint, recording properties, cost/schedule series, text log, and the arrow
helpers everything is sent with) in :mod:`.common`: split so that each module stays a readable size.

A small design's log is mostly fixed costs, kept low: the file is encoded in memory and written
once (rerun's file sink thread costs more than the log), the blueprint is replayed, constants are
made by rerun once and kept (the catalog), arrays go to arrow directly (``test_runlog_same_content.py`` checks
it all). The entry points (``write_rrd``, ``recording_id_for``, ``phase_messages``,
``band_strips``, ``CURVE_SAMPLES``, ``SURFACE_GRID``) are all importable from here. The 3D view is the default blueprint's for 3D curves and surfaces.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.io.atomic import atomic_path
from splinesynth.io.runlog import catalog
from splinesynth.io.runlog.band import Strips, band_strips, obstacle_strips
from splinesynth.io.runlog.common import (
    COLORS,
    SCHEDULE,
    column,
    component,
    cost_terms,
    described,
    descriptor,
    fixed,
    phase_messages,
    positions,
    replayed,
    send_properties,
    send_series,
    send_text,
    strip_batch,
    time_columns,
)
from splinesynth.io.runlog.surface import SURFACE_GRID, send_solids, send_surface
from splinesynth.model.result import COST_TERMS, is_surface_result

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

__all__ = [
    "APP_ID",
    "CURVE_SAMPLES",
    "SURFACE_GRID",
    "band_strips",
    "phase_messages",
    "recording_id_for",
    "rrd_bytes",
    "write_rrd",
]

APP_ID = "splinesynth"
CURVE_SAMPLES = 200


def recording_id_for(result: Result | SurfaceResult) -> str:
    """A recording id that is the same for the same design, seed and settings, and differs between
    designs: a UUID-shaped digest of the input file (path and SHA-256, or the geometry when the
    problem was built in memory), the seed and the resolved settings."""
    problem = result.problem
    digest = hashlib.sha256()
    digest.update(
        json.dumps(
            {
                "source": problem.source,
                "source_hash": problem.source_hash,
                "seed": int(result.seed),
                "settings": _settings(problem),
            },
            sort_keys=True,
            default=str,
        ).encode()
    )
    if problem.source_hash is None:
        initial = result.initial_surface if is_surface_result(result) else result.initial_curve
        digest.update(np.ascontiguousarray(initial.control_points).tobytes())
        for obstacle in problem.obstacles:
            digest.update(np.ascontiguousarray(obstacle.outline).tobytes())
    h = digest.hexdigest()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}"


def warm_up_imports() -> None:
    """Import now what the first :func:`write_rrd` of a process would import (rerun's bindings,
    pyarrow, the summary the text log quotes and the quadrature of its length, the meshes'
    normals) and load the catalog with the blueprints of curve and surface runs (made by rerun if
    no process kept them yet), so that the first write costs what any later one does (the writer
    process calls this while the search runs)."""
    import numpy.polynomial.legendre  # noqa: F401

    import splinesynth.io.runlog.native  # noqa: F401
    import splinesynth.io.tessellation  # noqa: F401
    import splinesynth.model.summary  # noqa: F401
    from splinesynth.model.result import SURFACE_COST_TERMS

    for world, terms in (("curve2d", COST_TERMS), ("curve3d", COST_TERMS), ("surface", SURFACE_COST_TERMS)):
        _blueprint_of(world, terms, [(0.0, 1.0)] * 5)
    catalog.save()


def write_rrd(result: Result | SurfaceResult, path: str | Path, *, recording_id: str | None = None) -> Path:
    """Write the run log of ``result`` (:func:`rrd_bytes`) to ``path`` atomically. No viewer is started."""
    path = Path(path)
    try:
        data = rrd_bytes(result, recording_id=recording_id)
    except ExportError as exc:
        raise ExportError(f"{path}: {exc}") from None
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def rrd_bytes(result: Result | SurfaceResult, *, recording_id: str | None = None) -> bytes:
    """The run log of ``result`` (its trace, obstacles and outcome) as the bytes of an ``.rrd`` file.

    The file carries a default blueprint (the curve in a 2D view, or 3D when ``curve.dim == 3``,
    beside time-series panels and the text log) and its footer. It is encoded in memory.
    """
    from splinesynth.io.runlog.native import Recording

    columns = None if is_surface_result(result) else _columns(result)
    plan = _blueprint(result)
    with Recording(APP_ID, recording_id or recording_id_for(result)) as rec:  # the whole file in memory
        try:
            rec.send_blueprint(plan, make_active=False, make_default=True)  # what save(default_blueprint=...) sends
            rec.send_recording_name(_design_name(result))
            send_properties(rec, result)
            if is_surface_result(result):
                send_surface(rec, result)
            else:
                assert columns is not None  # made above for every curve result
                _send_static(rec, result, columns["initial"])
                _send_trace(rec, result, columns)
        finally:
            rec.disconnect()  # ends the stream: its footer (the manifest of every chunk) is written
        data = rec.read()
    catalog.save()  # what this write made by rerun, for the next processes
    if data is None:
        raise ExportError("cannot write the run log (rerun returned no data)")
    return data


def _settings(problem) -> dict:
    """The problem's resolved settings (``settings()``, else its cost and anneal dataclasses)."""
    if hasattr(problem, "settings"):
        return problem.settings()
    return {
        name: dataclasses.asdict(value)
        for name in ("cost", "anneal")
        if dataclasses.is_dataclass(value := getattr(problem, name, None)) and not isinstance(value, type)
    }


def _design_name(result: Result | SurfaceResult) -> str:
    source = result.problem.source
    return f"{Path(source).stem if source else 'design'} seed {result.seed}"


def _curves(curve, basis: np.ndarray, points: np.ndarray, knots: np.ndarray | None, u: np.ndarray) -> np.ndarray:
    """(L, S, dim) float32 curves of the per-step control points; per-step knots when the knots
    were design variables, else one basis (S, n+1) for all steps."""
    if knots is None or np.all(knots == curve.knots):  # a batched matmul: ten times einsum's speed here
        return np.matmul(basis, points).astype(np.float32)
    return np.stack([curve.with_knots(k).basis_matrix(u) @ p for k, p in zip(knots, points)]).astype(np.float32)


def _columns(result: Result) -> dict[str, np.ndarray]:
    """The per-step geometry as float32 arrays: curves (L, S, dim) and control points (L, n+1, dim);
    the result's and (when it has the same knots) the initial curve's samples from the same basis."""
    curve, trace, initial = result.curve, result.trace, result.initial_curve
    u = curve.sample_parameters(CURVE_SAMPLES)
    basis = curve.basis_matrix(u)
    same_knots = initial.order == curve.order and np.array_equal(initial.knots, curve.knots)
    return {
        "current": _curves(curve, basis, trace.control_points, trace.knots, u),
        "best": _curves(curve, basis, trace.best_control_points, trace.best_knots, u),
        "control": np.asarray(trace.control_points, dtype=np.float32),
        "result": (basis @ curve.control_points).astype(np.float32),  # what curve.evaluate(u) computes
        "initial": basis @ initial.control_points
        if same_knots
        else initial.evaluate(initial.sample_parameters(CURVE_SAMPLES)),
    }


def _archetypes(dim: int) -> tuple[str, str]:
    return ("LineStrips3D", "Points3D") if dim == 3 else ("LineStrips2D", "Points2D")


def _strips(strips: np.ndarray, dim: int) -> Any:
    """Line strips (K, M, d) as one arrow array of K strips of M points (float32)."""
    return strip_batch(Strips(strips.reshape(-1, strips.shape[-1]), np.full(len(strips), strips.shape[1])), dim)


def _send_static(rec, result: Result, initial_curve: np.ndarray) -> None:
    """Obstacles (outlines with holes, convex pieces, tolerance band: one entity each, holding every
    obstacle's strips in one batch, each strip labelled with its obstacle) and the initial curve."""
    dim = result.curve.dim
    lines, points = _archetypes(dim)
    if dim == 2:  # rerun's 2D views put y down (image convention); a drawing's y is up
        rec.log("world", fixed("Transform3D", partial=False, scale=(1.0, -1.0, 1.0)), static=True)
    send_solids(rec, result.problem.obstacles)
    for name, batches in _obstacle_logs(result).items():
        rec.log(f"world/obstacles/{name}", batches, static=True)
    initial = result.initial_curve
    thin = fixed(lines, colors=COLORS["initial"], ui_radius=1.0)
    strips = descriptor(lines, "strips")
    rec.log("world/initial/control_polygon", [(strips, _strips(initial.control_points[None], dim)), *thin], static=True)
    rec.log(
        "world/initial/control_points",
        [
            described(descriptor(points, "positions"), positions(initial.control_points, dim)),
            *fixed(points, colors=COLORS["initial"], ui_radius=3.0),
        ],
        static=True,
    )
    rec.log("world/initial/curve", [(strips, _strips(np.asarray(initial_curve)[None], dim)), *thin], static=True)


# by problem_digest: (problem, its obstacles' logs) made ahead, used once
_STRIPS: dict[str, tuple[Any, dict[str, Any]]] = {}


def problem_digest(problem: Any) -> str:
    """A digest of what the static obstacle strips are made of (every obstacle's rings, pieces and
    source, and the tolerance): the same for a problem and its copy sent to another process."""
    h = hashlib.blake2b(digest_size=16)
    h.update(repr(float(problem.cost.tolerance)).encode())
    for o in problem.obstacles:
        h.update(o.source.encode())
        for ring in (o.outline, *o.holes, *o.pieces):
            h.update(np.ascontiguousarray(ring, dtype=float).tobytes())
    return h.hexdigest()


def prepare_static(problem: Any) -> None:
    """Make the obstacles' logs of ``problem`` now, for the next :func:`write_rrd` of its result (the
    run-log writer calls it while the search runs: the tolerance band is half of a big drawing's log)."""
    if getattr(problem, "initial_curve", None) is not None and problem.dim == 2:
        _STRIPS.clear()
        _STRIPS[problem_digest(problem)] = (problem, _logs_of(obstacle_strips(problem), problem.dim))


def _obstacle_logs(result: Result) -> dict[str, Any]:
    """The planar obstacles' line strips (outlines and holes, convex pieces, tolerance-band edges)
    as the archetypes to log, each strip labelled ``index: source`` (made ahead when they were)."""
    if _STRIPS:
        (digest, (problem, logs)) = _STRIPS.popitem()
        same = problem is result.problem or digest == problem_digest(result.problem)  # the very problem, or a copy
        if same and result.curve.dim == problem.dim:
            return logs
    return _logs_of(obstacle_strips(result.problem), result.curve.dim)


def _logs_of(strips: dict[str, tuple[Strips, list[str]]], dim: int) -> dict[str, list]:
    """One log call (its component batches) per kind of strip that has any: outlines, pieces, band."""
    import pyarrow as pa

    lines = _archetypes(dim)[0]
    logs = {}
    for name, (packed, labels) in strips.items():
        key, radius = {"outlines": ("obstacle", 2.0), "pieces": ("piece", 0.5), "band": ("band", 1.0)}[name]
        if len(packed.lengths):
            logs[name] = [
                described(descriptor(lines, "strips"), strip_batch(packed, dim)),
                *fixed(lines, colors=COLORS[key], ui_radius=radius, show_labels=False),
                described(descriptor(lines, "labels"), pa.array(labels, component(lines, "labels")[1])),
            ]
    return logs


def _send_trace(rec, result: Result, columns: dict[str, np.ndarray]) -> None:
    """Everything on the ``step`` and ``evaluations`` timelines, one send_columns per entity."""
    trace = result.trace
    count = len(trace)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)
    if count == 0:
        send_text(rec, result, np.zeros(1, dtype=np.int64))
        return
    steps = np.arange(count, dtype=np.int64)
    times = time_columns(steps, evaluations)
    send_series(rec, result, times)
    dim = result.curve.dim
    lines, points = _archetypes(dim)
    strips = descriptor(lines, "strips")
    for name, key, radius in (
        ("current/curve", "current", 2.0),
        ("best/curve", "best", 1.5),
        ("current/control_polygon", "control", 1.0),
    ):
        color = COLORS["best" if key == "best" else "current"]
        rec.log(f"world/{name}", fixed(lines, colors=color, ui_radius=radius), static=True)
        rec.send_columns(f"world/{name}", indexes=times, columns=[column(strips, _strips(columns[key], dim))])
    control = columns["control"]
    rec.log(
        "world/current/control_points",
        fixed(points, colors=COLORS["current"], ui_radius=3.0),
        static=True,
    )
    rec.send_columns(
        "world/current/control_points",
        indexes=times,
        columns=[
            column(
                descriptor(points, "positions"),
                positions(control.reshape(-1, dim), dim),
                np.full(count, control.shape[1]),
            )
        ],
    )
    last = time_columns(steps[-1:], evaluations)
    final = result.curve.control_points.astype(np.float32)
    for name, samples, radius in (("curve", columns["result"], 2.5), ("control_polygon", final, 0.75)):
        rec.send_columns(
            f"world/result/{name}",
            indexes=last,
            columns=[
                column(strips, _strips(samples[None], dim), [1]),
                *fixed_columns(lines, colors=COLORS["result"], ui_radius=radius),
            ],
        )
    send_text(rec, result, evaluations)


@functools.cache
def fixed_columns(archetype: str, **fields: Any) -> list:
    """Constant ``fields`` of ``rr.<archetype>`` as one-row columns (the result's colour and radius)."""
    return [column(d, array, [len(array)]) for d, array in fixed(archetype, **fields)]


def _blueprint(result: Result | SurfaceResult) -> Any:
    """The default blueprint of ``result`` (:func:`_layout`)."""
    world = "surface" if is_surface_result(result) else "curve3d" if result.curve.dim == 3 else "curve2d"
    return _blueprint_of(world, cost_terms(result), axis_ranges(result))


def _blueprint_of(world: str, terms: tuple[str, ...], axes: list[tuple[float, float] | None]) -> Any:
    """The blueprint of a run of ``world`` (its cost ``terms``, y ranges ``axes``) as log calls, made
    by rerun once for each kind of run and replayed with these ranges (:func:`.common.replayed`)."""
    return replayed((world, terms, tuple(a is None for a in axes)), lambda: _layout(world, terms, axes), axes)


def axis_ranges(result: Result | SurfaceResult) -> list[tuple[float, float] | None]:
    """The y ranges of the five series panels (total, terms, temperature, step size, acceptance)."""
    trace = result.trace
    return [
        _axis(trace.cost[:, 0], trace.best_cost),
        _axis(trace.cost[:, 1:]),
        *(_axis(getattr(trace, SCHEDULE[name])) for name in ("temperature", "step_size", "acceptance")),
    ]


def _axis(*series: np.ndarray) -> tuple[float, float] | None:
    """A y range spanning the data (5% margin), so each plot opens fitted to the whole run."""
    values = np.concatenate([np.ravel(v) for v in series]).astype(float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    lo, hi = float(values.min()), float(values.max())
    pad = 0.05 * (hi - lo) if hi > lo else max(0.05 * abs(hi), 1e-9)
    return (lo - pad, hi + pad)


def _layout(world: str, terms: tuple[str, ...], axes: list[tuple[float, float] | None]) -> tuple[Any, list[str]]:
    """The blueprint: the curve (2D, or 3D for a space curve or a surface) and the text log beside
    the time series (``axes``: their y ranges, as :func:`axis_ranges`); and the series views' ids."""
    import rerun.blueprint as rrb

    view: rrb.Spatial3DView | rrb.Spatial2DView
    if world == "surface":
        view = rrb.Spatial3DView(origin="/world", name="surface")
    elif world == "curve3d":
        view = rrb.Spatial3DView(origin="/world", name="curve")
    else:  # origin "/" so the y-flip of /world applies
        view = rrb.Spatial2DView(origin="/", contents="/world/**", name="curve")
    y = [rrb.ScalarAxis(range=a) if a is not None else None for a in axes]
    series = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="/cost", contents=["/cost/total", "/cost/best_total"], name="total cost", axis_y=y[0]
        ),
        rrb.TimeSeriesView(origin="/cost", contents=[f"/cost/{t}" for t in terms[1:]], name="cost terms", axis_y=y[1]),
        rrb.TimeSeriesView(origin="/schedule/temperature", name="temperature", axis_y=y[2]),
        rrb.TimeSeriesView(origin="/schedule/step_size", name="step size", axis_y=y[3]),
        rrb.TimeSeriesView(origin="/schedule/acceptance", name="acceptance ratio", axis_y=y[4]),
    )
    left = rrb.Vertical(view, rrb.TextLogView(origin="/log", name="phases"), row_shares=[4, 1])
    # open on the final state; pressing play runs the anneal from step 0 at 15 outer loops a second
    time = rrb.TimePanel(timeline="step", play_state="following", fps=15.0, loop_mode="off", state="collapsed")
    plan = rrb.Blueprint(rrb.Horizontal(left, series, column_shares=[3, 2]), time, collapse_panels=True)
    return plan, [str(v.id) for v in series.contents]
