"""A run as a rerun recording (``.rrd``) for playback of the anneal in the rerun viewer.

This module and its helpers ``io/runlog/{surface,band,common}`` are the only code that imports
rerun, and only inside functions (``import rerun`` costs 0.3-0.9 s). Everything per outer loop is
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

Here: the entry point :func:`write_rrd`, the recording id and blueprint, and the curve-run
entities. Surface runs (their entities listed there) and solid obstacles are in
:mod:`.surface`, the tolerance band's geometry (all obstacles in one vectorized pass) in :mod:`.band`,
and the recording properties, cost/schedule series and text log that both kinds of run send in
:mod:`.common`: split so that each module stays a readable size. The entry points (``write_rrd``,
``recording_id_for``, ``phase_messages``, ``band_strips``, ``CURVE_SAMPLES``, ``SURFACE_GRID``) are
all importable from here. The 3D view is the default blueprint's for 3D curves and surfaces.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.io.atomic import atomic_path
from splinesynth.io.runlog.band import Strips, band_strips, closed_rings, obstacle_band_strips
from splinesynth.io.runlog.common import (
    COLORS,
    SCHEDULE,
    cost_terms,
    phase_messages,
    send_properties,
    send_series,
    send_text,
)
from splinesynth.io.runlog.surface import SURFACE_GRID, send_solids, send_surface
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

__all__ = ["APP_ID", "CURVE_SAMPLES", "SURFACE_GRID", "band_strips", "phase_messages", "recording_id_for", "write_rrd"]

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
    """Import now what the first :func:`write_rrd` of a process would import (rerun, its blueprint
    module, the summary the text log quotes, the meshes' normals), so that it costs what any later one does."""
    import rerun  # noqa: F401
    import rerun.blueprint  # noqa: F401

    import splinesynth.io.tessellation  # noqa: F401
    import splinesynth.model.summary  # noqa: F401


def write_rrd(result: Result | SurfaceResult, path: str | Path, *, recording_id: str | None = None) -> Path:
    """Write the run log of ``result`` (its trace, obstacles and outcome) to ``path`` atomically.

    The file carries a default blueprint (the curve in a 2D view, or 3D when ``curve.dim == 3``,
    beside time-series panels and the text log) and its footer. No viewer is started.
    """
    import rerun as rr

    path = Path(path)
    columns = None if is_surface_result(result) else _columns(result)
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id or recording_id_for(result), send_properties=True)
    with atomic_path(path) as tmp:
        rec.save(tmp, default_blueprint=_blueprint(result))
        with rec:
            rec.send_recording_name(_design_name(result))
            send_properties(rec, result)
            if is_surface_result(result):
                send_surface(rec, result)
            else:
                assert columns is not None  # made above for every curve result
                _send_static(rec, result, columns["initial"])
                _send_trace(rec, result, columns)
        rec.disconnect()
    return path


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


def _curves(curve, u: np.ndarray, points: np.ndarray, knots: np.ndarray | None) -> np.ndarray:
    """(L, S, dim) float32 curves of the per-step control points; per-step knots when the knots
    were design variables, else one basis for all steps."""
    if knots is None or np.all(knots == curve.knots):  # a batched matmul: ten times einsum's speed here
        return np.matmul(curve.basis_matrix(u), points).astype(np.float32)
    return np.stack([curve.with_knots(k).basis_matrix(u) @ p for k, p in zip(knots, points)]).astype(np.float32)


def _columns(result: Result) -> dict[str, np.ndarray]:
    """The per-step geometry as float32 arrays: curves (L, S, dim) and control points (L, n+1, dim)."""
    curve, trace = result.curve, result.trace
    u = curve.sample_parameters(CURVE_SAMPLES)
    return {
        "current": _curves(curve, u, trace.control_points, trace.knots),
        "best": _curves(curve, u, trace.best_control_points, trace.best_knots),
        "control": np.asarray(trace.control_points, dtype=np.float32),
        "result": curve.evaluate(u).astype(np.float32),
        "initial": result.initial_curve.evaluate(result.initial_curve.sample_parameters(CURVE_SAMPLES)),
    }


def _archetypes(dim: int):
    import rerun as rr

    return (rr.LineStrips3D, rr.Points3D) if dim == 3 else (rr.LineStrips2D, rr.Points2D)


def _lift(points: np.ndarray, dim: int) -> np.ndarray:
    """Planar outlines drawn in a 3D problem sit on z = 0."""
    points = np.asarray(points, dtype=float)
    if points.shape[1] < dim:
        points = np.column_stack([points, np.zeros((len(points), dim - points.shape[1]))])
    return points


def _send_static(rec, result: Result, initial_curve: np.ndarray) -> None:
    """Obstacles (outlines with holes, convex pieces, tolerance band: one entity each, holding every
    obstacle's strips in one batch, each strip labelled with its obstacle) and the initial curve."""
    import rerun as rr

    dim = result.curve.dim
    lines, points = _archetypes(dim)
    if dim == 2:  # rerun's 2D views put y down (image convention); a drawing's y is up
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    send_solids(rec, result.problem.obstacles)
    for name, archetype in _obstacle_logs(result).items():
        rec.log(f"world/obstacles/{name}", archetype, static=True)
    initial = result.initial_curve
    rec.log(
        "world/initial/control_polygon",
        lines([initial.control_points], colors=COLORS["initial"], radii=rr.Radius.ui_points(1.0)),
        static=True,
    )
    rec.log(
        "world/initial/control_points",
        points(initial.control_points, colors=COLORS["initial"], radii=rr.Radius.ui_points(3.0)),
        static=True,
    )
    rec.log(
        "world/initial/curve",
        lines([initial_curve], colors=COLORS["initial"], radii=rr.Radius.ui_points(1.0)),
        static=True,
    )


def strip_batch(strips: Strips, dim: int):
    """Line strips (points (M, 2) or (M, dim) and lengths) as one arrow list array of float32
    points in ``dim`` coordinates (planar ones on z = 0), built in one go: rerun converts a Python
    list of strips one strip at a time (0.2 s for a few thousand)."""
    import pyarrow as pa
    import rerun as rr
    from rerun.encodings import Vec2DBatch, Vec3DBatch

    batch, vectors = (
        (rr.components.LineStrip3DBatch, Vec3DBatch) if dim == 3 else (rr.components.LineStrip2DBatch, Vec2DBatch)
    )
    offsets = np.concatenate([[0], np.cumsum(strips.lengths)]).astype(np.int32)
    inner = vectors(_lift(strips.points, dim).astype(np.float32)).as_arrow_array()
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=batch._ARROW_DATATYPE)


_STRIPS: dict[
    str, tuple[Any, dict[str, Any]]
] = {}  # by problem_digest: (problem, its obstacles' logs) made ahead, used once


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
        _STRIPS[problem_digest(problem)] = (problem, _logs_of(_strips_of(problem), problem.dim))


def _obstacle_logs(result: Result) -> dict[str, Any]:
    """The planar obstacles' line strips (outlines and holes, convex pieces, tolerance-band edges)
    as the archetypes to log, each strip labelled ``index: source`` (made ahead when they were)."""
    if _STRIPS:
        (digest, (problem, logs)) = _STRIPS.popitem()
        same = problem is result.problem or digest == problem_digest(result.problem)  # the very problem, or a copy
        if same and result.curve.dim == problem.dim:
            return logs
    return _logs_of(_strips_of(result.problem), result.curve.dim)


def _logs_of(strips: dict[str, tuple[Strips, list[str]]], dim: int) -> dict[str, Any]:
    """One archetype per kind of strip that has any: outlines, pieces, band."""
    import rerun as rr

    lines, _ = _archetypes(dim)
    logs = {}
    for name, (packed, labels) in strips.items():
        key, radius = {"outlines": ("obstacle", 2.0), "pieces": ("piece", 0.5), "band": ("band", 1.0)}[name]
        if len(packed.lengths):
            logs[name] = lines(
                strip_batch(packed, dim),
                colors=COLORS[key],
                radii=rr.Radius.ui_points(radius),
                labels=labels,
                show_labels=False,
            )
    return logs


def _strips_of(problem: Any) -> dict[str, tuple[Strips, list[str]]]:
    planar = [(i, o) for i, o in enumerate(problem.obstacles) if o.dim == 2]
    names = [f"{i}: {o.source}" if o.source else str(i) for i, o in planar]
    rings = [(name, r) for name, (_, o) in zip(names, planar) for r in (o.outline, *o.holes)]
    pieces = [(name, p) for name, (_, o) in zip(names, planar) for p in o.pieces if np.ndim(p) == 2 and len(p) >= 3]
    out = {
        key: (closed_rings([r for _, r in items]), [name for name, _ in items])
        for key, items in (("outlines", rings), ("pieces", pieces))
    }
    band, owners = obstacle_band_strips([o for _, o in planar], float(problem.cost.tolerance))
    out["band"] = (band, [names[k] for k in owners.tolist()])
    return out


def _send_trace(rec, result: Result, columns: dict[str, np.ndarray]) -> None:
    """Everything on the ``step`` and ``evaluations`` timelines, one send_columns per entity."""
    import rerun as rr

    trace = result.trace
    count = len(trace)
    if count == 0:
        send_text(rec, result, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        return
    steps = np.arange(count, dtype=np.int64)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)

    def indexes(rows: np.ndarray = steps) -> list:
        return [rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])]

    send_series(rec, result, indexes)
    lines, points = _archetypes(result.curve.dim)
    ones = np.ones(count, dtype=np.int64)
    n_control = columns["control"].shape[1]
    for name, key, radius in (
        ("current/curve", "current", 2.0),
        ("best/curve", "best", 1.5),
        ("current/control_polygon", "control", 1.0),
    ):
        color = COLORS["best" if key == "best" else "current"]
        rec.log(f"world/{name}", lines.from_fields(colors=color, radii=rr.Radius.ui_points(radius)), static=True)
        rec.send_columns(f"world/{name}", indexes=indexes(), columns=lines.columns(strips=columns[key]).partition(ones))
    rec.log(
        "world/current/control_points",
        points.from_fields(colors=COLORS["current"], radii=rr.Radius.ui_points(3.0)),
        static=True,
    )
    rec.send_columns(
        "world/current/control_points",
        indexes=indexes(),
        columns=points.columns(positions=columns["control"].reshape(-1, columns["control"].shape[2])).partition(
            np.full(count, n_control)
        ),
    )
    last = steps[-1:]
    final = result.curve.control_points.astype(np.float32)
    rec.send_columns(
        "world/result/curve",
        indexes=indexes(last),
        columns=lines.columns(
            strips=columns["result"][None], colors=[COLORS["result"]], radii=[rr.Radius.ui_points(2.5)]
        ).partition([1]),
    )
    rec.send_columns(
        "world/result/control_polygon",
        indexes=indexes(last),
        columns=lines.columns(
            strips=final[None], colors=[COLORS["result"]], radii=[rr.Radius.ui_points(0.75)]
        ).partition([1]),
    )
    send_text(rec, result, steps, evaluations)


def _axis(*series: np.ndarray):
    """A y axis spanning the data (5% margin), so each plot opens fitted to the whole run."""
    import rerun.blueprint as rrb

    values = np.concatenate([np.ravel(v) for v in series]).astype(float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    lo, hi = float(values.min()), float(values.max())
    pad = 0.05 * (hi - lo) if hi > lo else max(0.05 * abs(hi), 1e-9)
    return rrb.ScalarAxis(range=(lo - pad, hi + pad))


def _blueprint(result: Result | SurfaceResult):
    """The curve (2D, or 3D when ``curve.dim == 3``) and the text log beside the time series."""
    import rerun.blueprint as rrb

    trace = result.trace
    world: rrb.Spatial3DView | rrb.Spatial2DView
    if hasattr(result, "surface"):
        world = rrb.Spatial3DView(origin="/world", name="surface")
    elif result.curve.dim == 3:
        world = rrb.Spatial3DView(origin="/world", name="curve")
    else:  # origin "/" so the y-flip of /world applies
        world = rrb.Spatial2DView(origin="/", contents="/world/**", name="curve")
    series = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="/cost",
            contents=["/cost/total", "/cost/best_total"],
            name="total cost",
            axis_y=_axis(trace.cost[:, 0], trace.best_cost),
        ),
        rrb.TimeSeriesView(
            origin="/cost",
            contents=[f"/cost/{t}" for t in cost_terms(result)[1:]],
            name="cost terms",
            axis_y=_axis(trace.cost[:, 1:]),
        ),
        *(
            rrb.TimeSeriesView(origin=f"/schedule/{name}", name=title, axis_y=_axis(getattr(trace, SCHEDULE[name])))
            for name, title in (
                ("temperature", "temperature"),
                ("step_size", "step size"),
                ("acceptance", "acceptance ratio"),
            )
        ),
    )
    left = rrb.Vertical(world, rrb.TextLogView(origin="/log", name="phases"), row_shares=[4, 1])
    # open on the final state; pressing play runs the anneal from step 0 at 15 outer loops a second
    time = rrb.TimePanel(timeline="step", play_state="following", fps=15.0, loop_mode="off", state="collapsed")
    return rrb.Blueprint(rrb.Horizontal(left, series, column_shares=[3, 2]), time, collapse_panels=True)
