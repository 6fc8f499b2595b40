"""A plain reference for the run log and a canonical reading of .rrd files, to show that the fast
writer (``io/runlog``) records what the plain one did.

:func:`reference_rrd` is the writer as it was before it was made fast: rerun's archetypes and
their conversions, one ``log`` or ``send_columns`` call per item, the blueprint built by rerun for
every file, a file sink. It shares with the writer only what was not changed: the recording id,
the property values, the phase messages, the obstacles' strips and the palette.

:func:`canonical` reads a file with rerun's own reader into what a viewer sees: every entity's
static components (the last value) and temporal ones (values per time point of every timeline
but ``log_time``), each component's arrow type and rerun metadata, and the blueprint with its
container and view ids replaced by their place in the layout. Chunking, row ids, log times and
random ids do not show; any value, type, index, entity or layout change does.
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any

import numpy as np
from rerun.chunk import RrdReader

from splinesynth.io.runlog.band import obstacle_strips
from splinesynth.io.runlog.common import COLORS, SCHEDULE, cost_terms, phase_messages, recording_properties
from splinesynth.io.runlog.curve import APP_ID, CURVE_SAMPLES, _design_name, recording_id_for
from splinesynth.io.runlog.surface import SURFACE_GRID

# --- the plain writer ----------------------------------------------------------------------------


def reference_rrd(result: Any, path: Path) -> Path:
    import rerun as rr

    rec = rr.RecordingStream(APP_ID, recording_id=recording_id_for(result), send_properties=True)
    rec.save(path, default_blueprint=_blueprint(result))
    with rec:
        rec.send_recording_name(_design_name(result))
        for name, values in recording_properties(result).items():
            if values:
                rec.send_property(name, rr.AnyValues(**{k: v for k, v in values.items() if v is not None}))
        if hasattr(result, "surface"):
            _surface(rec, result)
        else:
            _curve(rec, result)
    rec.disconnect()
    return path


def _solids(rec, obstacles) -> None:
    import rerun as rr

    from splinesynth.io.tessellation import vertex_normals

    solids = [o for o in obstacles if o.dim == 3 and o.faces is not None]
    if solids:
        offsets = np.cumsum([0] + [len(o.outline) for o in solids])
        vertices = np.concatenate([o.outline for o in solids])
        triangles = np.concatenate([o.faces + k for o, k in zip(solids, offsets)])
        mesh = rr.Mesh3D(
            vertex_positions=vertices,
            triangle_indices=triangles,
            vertex_normals=vertex_normals(vertices, triangles),
            albedo_factor=(*COLORS["obstacle"], 140),
        )
        rec.log("world/obstacles/solids", mesh, static=True)


def _series(rec, result, indexes) -> None:
    import rerun as rr

    trace = result.trace
    series = [(f"cost/{n}", n, trace.cost[:, j]) for j, n in enumerate(cost_terms(result))]
    series.append(("cost/best_total", "best total", trace.best_cost))
    series += [(f"schedule/{n}", n.replace("_", " "), getattr(trace, a)) for n, a in SCHEDULE.items()]
    for entity, label, values in series:
        rec.log(entity, rr.SeriesLines(names=label), static=True)
        rec.send_columns(entity, indexes=indexes(), columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _text(rec, result, evaluations: np.ndarray) -> None:
    import rerun as rr

    messages = phase_messages(result)
    rows = np.array([m[0] for m in messages], dtype=np.int64)
    rec.send_columns(
        "log",
        indexes=[rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])],
        columns=rr.TextLog.columns(text=[m[2] for m in messages], level=[m[1] for m in messages]),
    )


def _curve(rec, result) -> None:
    import rerun as rr

    curve, trace, initial = result.curve, result.trace, result.initial_curve
    dim = curve.dim
    lines, points = (rr.LineStrips3D, rr.Points3D) if dim == 3 else (rr.LineStrips2D, rr.Points2D)
    u = curve.sample_parameters(CURVE_SAMPLES)
    if dim == 2:
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    _solids(rec, result.problem.obstacles)
    kinds = {"outlines": ("obstacle", 2.0), "pieces": ("piece", 0.5), "band": ("band", 1.0)}
    for name, (packed, labels) in obstacle_strips(result.problem).items():
        if len(packed.lengths):
            strips = [np.column_stack([s, np.zeros((len(s), dim - s.shape[1]))]) for s in packed.as_list()]
            key, radius = kinds[name]
            style = {"colors": COLORS[key], "radii": rr.Radius.ui_points(radius)}
            logged = lines(strips, **style, labels=labels, show_labels=False)
            rec.log(f"world/obstacles/{name}", logged, static=True)
    thin = {"colors": COLORS["initial"], "radii": rr.Radius.ui_points(1.0)}
    rec.log("world/initial/control_polygon", lines([initial.control_points], **thin), static=True)
    dots = points(initial.control_points, colors=COLORS["initial"], radii=rr.Radius.ui_points(3.0))
    rec.log("world/initial/control_points", dots, static=True)
    samples = initial.evaluate(initial.sample_parameters(CURVE_SAMPLES))
    rec.log("world/initial/curve", lines([samples], **thin), static=True)
    count = len(trace)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)
    if count == 0:
        _text(rec, result, np.zeros(1, dtype=np.int64))
        return
    steps = np.arange(count, dtype=np.int64)

    def indexes(rows: np.ndarray = steps) -> list:
        return [rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])]

    def along(control: np.ndarray, knots: np.ndarray | None) -> np.ndarray:
        if knots is None or np.all(knots == curve.knots):
            return np.matmul(curve.basis_matrix(u), control).astype(np.float32)
        return np.stack([curve.with_knots(k).basis_matrix(u) @ p for k, p in zip(knots, control)]).astype(np.float32)

    _series(rec, result, indexes)
    ones = np.ones(count, dtype=np.int64)
    for name, strips, color, radius in (
        ("current/curve", along(trace.control_points, trace.knots), COLORS["current"], 2.0),
        ("best/curve", along(trace.best_control_points, trace.best_knots), COLORS["best"], 1.5),
        ("current/control_polygon", np.asarray(trace.control_points, dtype=np.float32), COLORS["current"], 1.0),
    ):
        rec.log(f"world/{name}", lines.from_fields(colors=color, radii=rr.Radius.ui_points(radius)), static=True)
        rec.send_columns(f"world/{name}", indexes=indexes(), columns=lines.columns(strips=strips).partition(ones))
    style = points.from_fields(colors=COLORS["current"], radii=rr.Radius.ui_points(3.0))
    rec.log("world/current/control_points", style, static=True)
    control = np.asarray(trace.control_points, dtype=np.float32)
    columns = points.columns(positions=control.reshape(-1, dim)).partition(np.full(count, control.shape[1]))
    rec.send_columns("world/current/control_points", indexes=indexes(), columns=columns)
    for name, strip, radius in (
        ("curve", curve.evaluate(u).astype(np.float32), 2.5),
        ("control_polygon", curve.control_points.astype(np.float32), 0.75),
    ):
        final = lines.columns(strips=strip[None], colors=[COLORS["result"]], radii=[rr.Radius.ui_points(radius)])
        rec.send_columns(f"world/result/{name}", indexes=indexes(steps[-1:]), columns=final.partition([1]))
    _text(rec, result, evaluations)


def _surface(rec, result) -> None:
    import rerun as rr

    from splinesynth.io.tessellation import control_net_lines, grid_size, meshes_along

    def mesh(surface, size, color):
        vertices, normals, triangles = meshes_along(surface, surface.control_points[None], size or grid_size(surface))
        return rr.Mesh3D(
            vertex_positions=vertices[0], vertex_normals=normals[0], triangle_indices=triangles, albedo_factor=color
        )

    def net(points, color, radius):
        return rr.LineStrips3D(control_net_lines(points), colors=color, radii=rr.Radius.ui_points(radius))

    trace, surface, initial = result.trace, result.surface, result.initial_surface
    nu, nv = surface.n_control_u, surface.n_control_v
    _solids(rec, result.problem.obstacles)
    grid = (SURFACE_GRID, SURFACE_GRID)
    rec.log("world/initial/surface", mesh(initial, grid, (*COLORS["initial"], 110)), static=True)
    rec.log("world/initial/control_net", net(initial.control_points, COLORS["initial"], 1.0), static=True)
    count = len(trace)
    steps = np.arange(count, dtype=np.int64)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)
    if count == 0:
        _text(rec, result, np.zeros(1, dtype=np.int64))
        return

    def indexes() -> list:
        return [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("evaluations", sequence=evaluations)]

    _series(rec, result, indexes)
    vertices, normals, triangles = meshes_along(surface, trace.control_points, grid)
    style = rr.Mesh3D.from_fields(triangle_indices=triangles, albedo_factor=(*COLORS["current"], 255))
    rec.log("world/current/surface", style, static=True)
    columns = rr.Mesh3D.columns(vertex_positions=vertices.reshape(-1, 3), vertex_normals=normals.reshape(-1, 3))
    rec.send_columns(
        "world/current/surface", indexes=indexes(), columns=columns.partition(np.full(count, vertices.shape[1]))
    )
    for name, points in (("current", trace.control_points), ("best", trace.best_control_points)):
        nets = np.asarray(points, dtype=np.float32).reshape(count, nu, nv, 3)
        style = rr.LineStrips3D.from_fields(colors=COLORS[name], radii=rr.Radius.ui_points(1.0))
        rec.log(f"world/{name}/control_net", style, static=True)
        strips = rr.LineStrips3D.columns(strips=[s for n in nets for s in control_net_lines(n)])
        rec.send_columns(
            f"world/{name}/control_net", indexes=indexes(), columns=strips.partition(np.full(count, nu + nv))
        )
    style = rr.Points3D.from_fields(colors=COLORS["current"], radii=rr.Radius.ui_points(3.0))
    rec.log("world/current/control_points", style, static=True)
    control = np.asarray(trace.control_points, dtype=np.float32).reshape(-1, 3)
    columns = rr.Points3D.columns(positions=control).partition(np.full(count, nu * nv))
    rec.send_columns("world/current/control_points", indexes=indexes(), columns=columns)
    rec.set_time("step", sequence=int(steps[-1]))
    rec.set_time("evaluations", sequence=int(evaluations[-1]))
    rec.log("world/result/surface", mesh(surface, None, (*COLORS["result"], 255)))
    rec.log("world/result/control_net", net(surface.control_points, COLORS["result"], 0.75))
    _text(rec, result, evaluations)


def _axis(*series: np.ndarray):
    import rerun.blueprint as rrb

    values = np.concatenate([np.ravel(v) for v in series]).astype(float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    lo, hi = float(values.min()), float(values.max())
    pad = 0.05 * (hi - lo) if hi > lo else max(0.05 * abs(hi), 1e-9)
    return rrb.ScalarAxis(range=(lo - pad, hi + pad))


def _blueprint(result):
    import rerun.blueprint as rrb

    trace = result.trace
    if hasattr(result, "surface"):
        world = rrb.Spatial3DView(origin="/world", name="surface")
    elif result.curve.dim == 3:
        world = rrb.Spatial3DView(origin="/world", name="curve")
    else:
        world = rrb.Spatial2DView(origin="/", contents="/world/**", name="curve")
    terms = [f"/cost/{t}" for t in cost_terms(result)[1:]]
    series = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="/cost",
            contents=["/cost/total", "/cost/best_total"],
            name="total cost",
            axis_y=_axis(trace.cost[:, 0], trace.best_cost),
        ),
        rrb.TimeSeriesView(origin="/cost", contents=terms, name="cost terms", axis_y=_axis(trace.cost[:, 1:])),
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
    time = rrb.TimePanel(timeline="step", play_state="following", fps=15.0, loop_mode="off", state="collapsed")
    return rrb.Blueprint(rrb.Horizontal(left, series, column_shares=[3, 2]), time, collapse_panels=True)


# --- the canonical reading -----------------------------------------------------------------------

UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
VOLATILE = {"RecordingInfo:start_time"}  # the wall time of the write: only its presence is compared


def canonical(path: Path) -> dict[str, Any]:
    """What a viewer sees of the file (see the module's docstring)."""
    reader = RrdReader(path)
    return {
        "recordings": [(e.application_id, e.recording_id) for e in reader.recordings()],
        "blueprints": [e.application_id for e in reader.blueprints()],
        "recording": _store(reader.stream()),
        "blueprint": [_by_place(_store(reader.stream(store=b))) for b in reader.blueprints()],
    }


def _store(stream) -> dict[str, dict]:
    """Static components (last row id wins), temporal ones (values per time point, in row-id
    order) and the type and metadata of every column, each keyed by entity and component."""
    static: dict = {}
    temporal: dict = {}
    fields: dict = {}
    for chunk in stream.to_chunks():
        batch = chunk.to_record_batch()
        kinds = {f.name: dict(f.metadata or {}).get(b"rerun:kind") for f in batch.schema}
        index = sorted(n for n, k in kinds.items() if k == b"index" and n not in ("log_time", "log_tick"))
        rows = batch.column("rerun.controls.RowId").to_pylist()
        times = {n: batch.column(n).cast("int64").to_pylist() for n in index}
        for field in batch.schema:
            if kinds[field.name] not in (b"index", b"data") or field.name in ("log_time", "log_tick"):
                continue
            meta = {k: v for k, v in (field.metadata or {}).items() if k != b"rerun:is_sorted"}
            fields[(chunk.entity_path, chunk.is_static, field.name)] = (str(field.type), sorted(meta.items()))
            if kinds[field.name] == b"index":
                continue
            column = batch.column(field.name)
            if field.name in VOLATILE:
                values = [None if null else "<set>" for null in column.is_null().to_pylist()]
            else:
                values = [_comparable(v) for v in column.to_pylist()]
            for i, value in enumerate(values):
                if value is None:
                    continue
                if chunk.is_static:
                    key = (chunk.entity_path, field.name)
                    if key not in static or static[key][0] < rows[i]:
                        static[key] = (rows[i], value)
                else:
                    at = tuple((n, times[n][i]) for n in index)
                    temporal.setdefault((chunk.entity_path, field.name, at), []).append((rows[i], value))
    return {
        "static": {k: v for k, (_, v) in sorted(static.items())},
        "temporal": {k: [v for _, v in sorted(vs, key=lambda x: x[0])] for k, vs in sorted(temporal.items())},
        "fields": dict(sorted(fields.items(), key=repr)),
    }


def _comparable(value: Any) -> Any:
    """NaN as a string, so that equal values compare equal (NaN != NaN)."""
    if isinstance(value, float):
        return "NaN" if value != value else value
    if isinstance(value, list):
        return [_comparable(v) for v in value]
    return value


def _by_place(store: dict[str, dict]) -> Any:
    """The blueprint store with each container and view id replaced by its place in the layout
    (the viewport's root first, then each container's contents in order; "#unreached" for an id
    the layout does not lead to)."""
    temporal = store["temporal"]
    roots = [v[-1][0] for (_, n, _), v in temporal.items() if n == "ViewportBlueprint:root_container"]
    order = [str(uuid.UUID(bytes=bytes(roots[-1])))] if roots else []
    contents = {
        UUID.search(e).group(): v[-1] for (e, n, _), v in temporal.items() if n == "ContainerBlueprint:contents"
    }
    for known in order:  # grows while it is walked
        order.extend(UUID.search(item).group() for item in contents.get(known, []))
    names = {u: f"#{k}" for k, u in enumerate(order)}
    as_bytes = {tuple(uuid.UUID(u).bytes): name for u, name in names.items()}

    def renamed(value: Any) -> Any:
        if isinstance(value, str):
            return UUID.sub(lambda m: names.get(m.group(), "#unreached"), value)
        if isinstance(value, list) and len(value) == 16 and tuple(value) in as_bytes:
            return as_bytes[tuple(value)]
        if isinstance(value, (list, tuple)):
            return type(value)(renamed(v) for v in value)
        if isinstance(value, dict):
            return sorted(((renamed(k), renamed(v)) for k, v in value.items()), key=repr)
        return value

    return renamed(store)
