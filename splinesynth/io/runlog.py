"""A run as a rerun recording (``.rrd``) for playback of the anneal in the rerun viewer.

This is the only module that imports rerun, and only inside :func:`write_rrd` (``import rerun``
costs 0.3-0.9 s). Everything per outer loop is sent in columns (one ``send_columns`` per entity),
never a ``log`` call per step. Entities:

- static: ``world/obstacles/{outlines,pieces,band}`` (planar obstacles: a strip per ring,
  labelled with its obstacle), ``world/obstacles/solids`` (solid obstacles: one Mesh3D),
  ``world/initial/{control_polygon,control_points,curve}``
- timelines ``step`` (outer loop) and ``evaluations``: ``world/current/{curve,control_polygon,
  control_points}``, ``world/best/curve``, ``world/result/{curve,control_polygon}`` (last step),
  ``cost/<term>`` for every COST_TERMS entry and ``cost/best_total``,
  ``schedule/{temperature,step_size,acceptance}``, and the text log ``log``
- recording properties ``run``, ``weights``, ``anneal``, ``outcome``

A surface result (SurfaceResult) has ``world/initial/{surface,control_net}`` (static),
``world/current/{surface,control_net,control_points}`` and ``world/best/control_net`` per outer
loop, ``world/result/{surface,control_net}`` on the last step, and ``cost/<term>`` for the
SURFACE_COST_TERMS. The per-step surface is a Mesh3D on a SURFACE_GRID x SURFACE_GRID grid whose
triangles are logged once (static) and whose vertex positions and normals go in columns; the
result surface uses the tessellation files' grid (io/tessellation.py). The 3D view is the
default blueprint's for 3D curves and surfaces.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..result import COST_TERMS, SURFACE_COST_TERMS
from .atomic import atomic_path
from .viewer import view

if TYPE_CHECKING:
    from ..result import Result, SurfaceResult

__all__ = ["APP_ID", "CURVE_SAMPLES", "recording_id_for", "view", "write_rrd"]

APP_ID = "splinesynth"
CURVE_SAMPLES = 200
SCHEDULE = {"temperature": "temperature", "step_size": "step", "acceptance": "acceptance"}
COLORS = {
    "obstacle": (200, 60, 50), "piece": (150, 150, 150), "band": (240, 160, 60),
    "initial": (130, 130, 130), "current": (60, 120, 220), "best": (40, 170, 80),
    "result": (245, 245, 245),
}


def recording_id_for(result: "Result") -> str:
    """A recording id that is the same for the same design, seed and settings, and differs between
    designs: a UUID-shaped digest of the input file (path and SHA-256, or the geometry when the
    problem was built in memory), the seed and the resolved settings."""
    problem = result.problem
    digest = hashlib.sha256()
    digest.update(json.dumps({"source": problem.source, "source_hash": problem.source_hash,
                              "seed": int(result.seed), "settings": _settings(problem)},
                             sort_keys=True, default=str).encode())
    if problem.source_hash is None:
        initial = problem.initial_surface if hasattr(result, "surface") else problem.initial_curve
        digest.update(np.ascontiguousarray(initial.control_points).tobytes())
        for obstacle in problem.obstacles:
            digest.update(np.ascontiguousarray(obstacle.outline).tobytes())
    h = digest.hexdigest()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}"


def write_rrd(result: "Result", path: str | Path, *, recording_id: str | None = None) -> Path:
    """Write the run log of ``result`` (its trace, obstacles and outcome) to ``path`` atomically.

    The file carries a default blueprint (the curve in a 2D view, or 3D when ``curve.dim == 3``,
    beside time-series panels and the text log) and its footer. No viewer is started.
    """
    import rerun as rr

    path = Path(path)
    surface = hasattr(result, "surface")
    columns = None if surface else _columns(result)
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id or recording_id_for(result),
                             send_properties=True)
    with atomic_path(path) as tmp:
        rec.save(tmp, default_blueprint=_blueprint(result))
        with rec:
            rec.send_recording_name(_design_name(result))
            _send_properties(rec, result)
            if surface:
                _send_surface(rec, result)
            else:
                _send_static(rec, result, columns["initial"])
                _send_trace(rec, result, columns)
        rec.disconnect()
    return path


def _settings(problem) -> dict:
    """The problem's resolved settings (``settings()``, else its cost and anneal dataclasses)."""
    if hasattr(problem, "settings"):
        return problem.settings()
    return {name: dataclasses.asdict(value) for name in ("cost", "anneal")
            if dataclasses.is_dataclass(value := getattr(problem, name, None))}


def _design_name(result: "Result") -> str:
    source = result.problem.source
    return f"{Path(source).stem if source else 'design'} seed {result.seed}"


def _curves(curve, u: np.ndarray, points: np.ndarray, knots: np.ndarray | None) -> np.ndarray:
    """(L, S, dim) float32 curves of the per-step control points; per-step knots when the knots
    were design variables, else one basis for all steps."""
    if knots is None or np.all(knots == curve.knots):
        return np.einsum("sn,lnd->lsd", curve.basis_matrix(u), points).astype(np.float32)
    return np.stack([curve.with_knots(k).basis_matrix(u) @ p for k, p in zip(knots, points)]).astype(np.float32)


def _columns(result: "Result") -> dict[str, np.ndarray]:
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


def _closed(ring: np.ndarray) -> np.ndarray:
    return np.vstack([ring, ring[:1]])


def _send_static(rec, result: "Result", initial_curve: np.ndarray) -> None:
    """Obstacles (outlines with holes, convex pieces, tolerance band; one entity each, a strip per
    ring labelled with its obstacle) and the initial curve."""
    import rerun as rr

    dim = result.curve.dim
    lines, points = _archetypes(dim)
    if dim == 2:  # rerun's 2D views put y down (image convention); a drawing's y is up
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    tolerance = float(result.problem.cost.tolerance)
    groups: dict[str, tuple[list, list]] = {"outlines": ([], []), "pieces": ([], []), "band": ([], [])}
    _send_solids(rec, result.problem.obstacles)
    for i, obstacle in enumerate(result.problem.obstacles):
        if obstacle.dim == 3:
            continue
        label = f"{i}: {obstacle.source}" if obstacle.source else str(i)
        rings = {"outlines": [_closed(r) for r in (obstacle.outline, *obstacle.holes)],
                 "pieces": [_closed(p) for p in obstacle.pieces if np.ndim(p) == 2 and len(p) >= 3],
                 "band": band_strips(obstacle.pieces or (obstacle.outline,), tolerance)
                 if tolerance > 0 and np.shape(obstacle.outline)[1] == 2 else []}
        for name, strips in rings.items():
            groups[name][0].extend(_lift(r, dim) for r in strips)
            groups[name][1].extend([label] * len(strips))
    for name, key, radius in (("outlines", "obstacle", 2.0), ("pieces", "piece", 0.5), ("band", "band", 1.0)):
        strips, labels = groups[name]
        if strips:
            rec.log(f"world/obstacles/{name}", lines(strips, colors=COLORS[key], radii=rr.Radius.ui_points(radius),
                                                     labels=labels, show_labels=False), static=True)
    initial = result.initial_curve
    rec.log("world/initial/control_polygon", lines([initial.control_points], colors=COLORS["initial"],
                                                  radii=rr.Radius.ui_points(1.0)), static=True)
    rec.log("world/initial/control_points", points(initial.control_points, colors=COLORS["initial"],
                                                  radii=rr.Radius.ui_points(3.0)), static=True)
    rec.log("world/initial/curve", lines([initial_curve], colors=COLORS["initial"],
                                         radii=rr.Radius.ui_points(1.0)), static=True)


def _send_solids(rec, obstacles) -> None:
    """Solid obstacles as one static Mesh3D ``world/obstacles/solids`` (every mesh, its vertices
    and triangles in obstacle order), with per-vertex normals for shading."""
    import rerun as rr

    from .tessellation import vertex_normals

    solids = [o for o in obstacles if o.dim == 3 and o.faces is not None]
    if not solids:
        return
    offsets = np.cumsum([0] + [len(o.outline) for o in solids])
    vertices = np.concatenate([o.outline for o in solids])
    triangles = np.concatenate([o.faces + k for o, k in zip(solids, offsets)])
    rec.log("world/obstacles/solids", rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles,
                                                vertex_normals=vertex_normals(vertices, triangles),
                                                albedo_factor=(*COLORS["obstacle"], 140)), static=True)


def _send_series(rec, result: "Result | SurfaceResult", indexes) -> None:
    """Cost terms (COST_TERMS or SURFACE_COST_TERMS), best total and schedule, one column each."""
    trace = result.trace
    for j, name in enumerate(_terms(result)):
        _send_scalars(rec, f"cost/{name}", name, trace.cost[:, j], indexes())
    _send_scalars(rec, "cost/best_total", "best total", trace.best_cost, indexes())
    for name, attribute in SCHEDULE.items():
        _send_scalars(rec, f"schedule/{name}", name.replace("_", " "), getattr(trace, attribute), indexes())


def _terms(result: "Result | SurfaceResult") -> tuple[str, ...]:
    return SURFACE_COST_TERMS if hasattr(result, "surface") else COST_TERMS


def _send_trace(rec, result: "Result", columns: dict[str, np.ndarray]) -> None:
    """Everything on the ``step`` and ``evaluations`` timelines, one send_columns per entity."""
    import rerun as rr

    trace = result.trace
    count = len(trace)
    if count == 0:
        _send_text(rec, result, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        return
    steps = np.arange(count, dtype=np.int64)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)

    def indexes(rows: np.ndarray = steps) -> list:
        return [rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])]

    _send_series(rec, result, indexes)
    lines, points = _archetypes(result.curve.dim)
    ones = np.ones(count, dtype=np.int64)
    n_control = columns["control"].shape[1]
    for name, key, radius in (("current/curve", "current", 2.0), ("best/curve", "best", 1.5),
                              ("current/control_polygon", "control", 1.0)):
        color = COLORS["best" if key == "best" else "current"]
        rec.log(f"world/{name}", lines.from_fields(colors=color, radii=rr.Radius.ui_points(radius)), static=True)
        rec.send_columns(f"world/{name}", indexes=indexes(),
                         columns=lines.columns(strips=columns[key]).partition(ones))
    rec.log("world/current/control_points", points.from_fields(colors=COLORS["current"],
                                                              radii=rr.Radius.ui_points(3.0)), static=True)
    rec.send_columns("world/current/control_points", indexes=indexes(),
                     columns=points.columns(positions=columns["control"].reshape(-1, columns["control"].shape[2]))
                     .partition(np.full(count, n_control)))
    last = steps[-1:]
    final = result.curve.control_points.astype(np.float32)
    rec.send_columns("world/result/curve", indexes=indexes(last),
                     columns=lines.columns(strips=columns["result"][None], colors=[COLORS["result"]],
                                           radii=[rr.Radius.ui_points(2.5)]).partition([1]))
    rec.send_columns("world/result/control_polygon", indexes=indexes(last),
                     columns=lines.columns(strips=final[None], colors=[COLORS["result"]],
                                           radii=[rr.Radius.ui_points(0.75)]).partition([1]))
    _send_text(rec, result, steps, evaluations)


SURFACE_GRID = 33  # samples per direction of the per-step surface meshes (the result: io/tessellation's grid)


def _surface_mesh(rr, surface, size: tuple[int, int] | None, color: tuple[int, ...]):
    """One surface as a Mesh3D with vertex normals (the tessellation grid unless ``size``)."""
    from .tessellation import grid_size, meshes_along

    vertices, normals, triangles = meshes_along(surface, surface.control_points[None], size or grid_size(surface))
    return rr.Mesh3D(vertex_positions=vertices[0], vertex_normals=normals[0], triangle_indices=triangles,
                     albedo_factor=color)


def _send_surface(rec, result: "SurfaceResult") -> None:
    """A surface run: solid obstacles and the initial surface and net (static); per outer loop
    the current surface (Mesh3D: triangles static, vertex positions and normals in columns), the
    current and best control nets (a strip per row and per column) and control points; the
    result surface and net on the last step; cost terms, schedule and the text log."""
    import rerun as rr

    from .tessellation import control_net_lines, meshes_along

    trace, surface = result.trace, result.surface
    nu, nv = surface.n_control_u, surface.n_control_v
    _send_solids(rec, result.problem.obstacles)
    initial = result.initial_surface
    rec.log("world/initial/surface", _surface_mesh(rr, initial, (SURFACE_GRID, SURFACE_GRID),
                                                   (*COLORS["initial"], 110)), static=True)
    rec.log("world/initial/control_net", rr.LineStrips3D(control_net_lines(initial.control_points),
                                                         colors=COLORS["initial"], radii=rr.Radius.ui_points(1.0)),
            static=True)
    count = len(trace)
    steps = np.arange(count, dtype=np.int64)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)
    if count == 0:
        _send_text(rec, result, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        return

    def indexes(rows: np.ndarray = steps) -> list:
        return [rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])]

    _send_series(rec, result, indexes)
    vertices, normals, triangles = meshes_along(surface, trace.control_points, (SURFACE_GRID, SURFACE_GRID))
    rec.log("world/current/surface", rr.Mesh3D.from_fields(triangle_indices=triangles,
                                                           albedo_factor=(*COLORS["current"], 255)), static=True)
    rec.send_columns("world/current/surface", indexes=indexes(),
                     columns=rr.Mesh3D.columns(vertex_positions=vertices.reshape(-1, 3),
                                               vertex_normals=normals.reshape(-1, 3))
                     .partition(np.full(count, vertices.shape[1])))
    for name, points in (("current", trace.control_points), ("best", trace.best_control_points)):
        nets = np.asarray(points, dtype=np.float32).reshape(count, nu, nv, 3)
        rec.log(f"world/{name}/control_net", rr.LineStrips3D.from_fields(
            colors=COLORS[name], radii=rr.Radius.ui_points(1.0)), static=True)
        rec.send_columns(f"world/{name}/control_net", indexes=indexes(),
                         columns=rr.LineStrips3D.columns(strips=[s for net in nets for s in control_net_lines(net)])
                         .partition(np.full(count, nu + nv)))
    rec.log("world/current/control_points", rr.Points3D.from_fields(colors=COLORS["current"],
                                                                   radii=rr.Radius.ui_points(3.0)), static=True)
    rec.send_columns("world/current/control_points", indexes=indexes(),
                     columns=rr.Points3D.columns(positions=np.asarray(trace.control_points, dtype=np.float32)
                                                 .reshape(-1, 3)).partition(np.full(count, nu * nv)))
    rec.set_time("step", sequence=int(steps[-1]))
    rec.set_time("evaluations", sequence=int(evaluations[-1]))
    rec.log("world/result/surface", _surface_mesh(rr, surface, None, (*COLORS["result"], 255)))
    rec.log("world/result/control_net", rr.LineStrips3D(control_net_lines(surface.control_points),
                                                        colors=COLORS["result"], radii=rr.Radius.ui_points(0.75)))
    _send_text(rec, result, steps, evaluations)


def _send_scalars(rec, entity: str, label: str, values: np.ndarray, indexes: list) -> None:
    import rerun as rr
    rec.log(entity, rr.SeriesLines(names=label), static=True)
    rec.send_columns(entity, indexes=indexes, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def phase_messages(result: "Result") -> list[tuple[int, str, str]]:
    """The text log as ``(step, level, text)``: the melting result, which cost term leads each
    phase of the search (runs of at least 3 outer loops), when the obstacle term reaches 0, why the
    loop stopped and the final summary."""
    trace = result.trace
    last = max(len(trace) - 1, 0)
    out = [(0, "INFO", f"melting: T0 = {trace.melt_temperature:.6g} after {trace.melt_rounds} rounds, "
                       f"acceptance {trace.melt_acceptance:.1%}")]
    if len(trace):
        terms = np.asarray(trace.cost[:, 1:], dtype=float)
        leader = np.argmax(terms, axis=1)
        start, shown = 0, -1
        for i in range(1, len(leader) + 1):
            if i == len(leader) or leader[i] != leader[start]:
                if i - start >= 3 and leader[start] != shown:
                    name = _terms(result)[1 + leader[start]]
                    total = float(trace.cost[start, 0])
                    share = terms[start, leader[start]] / total if total > 0 else 1.0
                    out.append((start, "INFO", f"phase: {name} leads the cost ({share:.0%} of the total) "
                                               f"for outer loops {start}-{i - 1}"))
                    shown = leader[start]
                start = i
        clear = np.flatnonzero(terms[:, 0] == 0)
        if clear.size and clear[0] > 0:
            out.append((int(clear[0]), "INFO", f"obstacle term reached 0 at outer loop {int(clear[0])}"))
    out.append((last, "INFO", f"stopped after {len(trace)} outer loops: {trace.stop_reason}"))
    level = "INFO" if result.feasible else "WARN"
    out.extend((last, level, line) for line in result.summary().splitlines())
    return sorted(out, key=lambda m: m[0])


def _send_text(rec, result: "Result", steps: np.ndarray, evaluations: np.ndarray) -> None:
    import rerun as rr
    messages = phase_messages(result)
    rows = np.array([m[0] for m in messages], dtype=np.int64)
    rec.send_columns("log", indexes=[rr.TimeColumn("step", sequence=rows),
                                     rr.TimeColumn("evaluations", sequence=evaluations[rows])],
                     columns=rr.TextLog.columns(text=[m[2] for m in messages], level=[m[1] for m in messages]))


def _send_properties(rec, result: "Result") -> None:
    """Recording properties: input, seed, version; weights; schedule; outcome."""
    import rerun as rr
    from .. import __version__

    problem, trace = result.problem, result.trace
    run: dict[str, Any] = {
        "source": problem.source, "source_hash": getattr(problem, "source_hash", None),
        "config": problem.config, "units": problem.units, "seed": int(result.seed),
        "splinesynth_version": __version__, "rerun_version": rr.__version__,
    }
    if hasattr(result, "surface"):
        s = result.surface
        run.update(dim=3, order=[s.order_u, s.order_v], control_points=[s.n_control_u, s.n_control_v],
                   knots_u=s.knots_u.tolist(), knots_v=s.knots_v.tolist())
    else:
        curve = result.curve
        run.update(dim=curve.dim, order=curve.order, control_points=curve.n_control, knots=curve.knots.tolist())
    cost = problem.cost
    weights = {k: v for k, v in vars(cost).items() if k.startswith("K") or k in ("samples", "inside")}
    weights["tolerance"] = float(cost.tolerance)
    schedule = getattr(problem, "anneal", None)
    anneal = {k: (float(v) if isinstance(v, float) else v) for k, v in vars(schedule).items()} if schedule else {}
    outcome = {"cost_" + k: float(result.cost[k]) for k in _terms(result)}
    outcome.update(clearance=float(result.clearance), feasible=result.feasible,
                   evaluations=int(result.evaluations), seconds=float(result.seconds),
                   outer_loops=len(trace), stop_reason=trace.stop_reason,
                   melt_temperature=float(trace.melt_temperature),
                   melt_acceptance=float(trace.melt_acceptance), melt_rounds=int(trace.melt_rounds))
    for name, values in (("run", run), ("weights", weights), ("anneal", anneal), ("outcome", outcome)):
        if values:
            rec.send_property(name, rr.AnyValues(**{k: v for k, v in values.items() if v is not None}))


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


def _blueprint(result: "Result"):
    """The curve (2D, or 3D when ``curve.dim == 3``) and the text log beside the time series."""
    import rerun.blueprint as rrb

    trace = result.trace
    if hasattr(result, "surface"):
        world = rrb.Spatial3DView(origin="/world", name="surface")
    elif result.curve.dim == 3:
        world = rrb.Spatial3DView(origin="/world", name="curve")
    else:  # origin "/" so the y-flip of /world applies
        world = rrb.Spatial2DView(origin="/", contents="/world/**", name="curve")
    series = rrb.Vertical(
        rrb.TimeSeriesView(origin="/cost", contents=["/cost/total", "/cost/best_total"], name="total cost",
                           axis_y=_axis(trace.cost[:, 0], trace.best_cost)),
        rrb.TimeSeriesView(origin="/cost", contents=[f"/cost/{t}" for t in _terms(result)[1:]], name="cost terms",
                           axis_y=_axis(trace.cost[:, 1:])),
        *(rrb.TimeSeriesView(origin=f"/schedule/{name}", name=title, axis_y=_axis(getattr(trace, SCHEDULE[name])))
          for name, title in (("temperature", "temperature"), ("step_size", "step size"),
                              ("acceptance", "acceptance ratio"))),
    )
    left = rrb.Vertical(world, rrb.TextLogView(origin="/log", name="phases"), row_shares=[4, 1])
    # open on the final state; pressing play runs the anneal from step 0 at 15 outer loops a second
    time = rrb.TimePanel(timeline="step", play_state="following", fps=15.0, loop_mode="off", state="collapsed")
    return rrb.Blueprint(rrb.Horizontal(left, series, column_shares=[3, 2]), time, collapse_panels=True)


def _convex_distance(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Distance from points (M, 2) to a counter-clockwise convex ring (p, 2); 0 inside."""
    edges = np.roll(ring, -1, axis=0) - ring
    rel = points[:, None, :] - ring[None, :, :]
    t = np.clip(np.einsum("mpd,pd->mp", rel, edges) / np.einsum("pd,pd->p", edges, edges), 0.0, 1.0)
    dist = np.linalg.norm(rel - t[..., None] * edges[None], axis=2).min(axis=1)
    inside = np.all(edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0] >= 0, axis=1)
    return np.where(inside, 0.0, dist)


def _offset_ring(piece: np.ndarray, tolerance: float, arc_step: float = np.pi / 16) -> np.ndarray:
    """Points along the boundary of a convex piece grown by ``tolerance`` (edges shifted out,
    rounded corners), in order."""
    edges = np.roll(piece, -1, axis=0) - piece
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    spacing = max(tolerance / 2, float(np.linalg.norm(edges, axis=1).sum()) / 256)
    out = []
    for j, vertex in enumerate(piece):
        a0 = np.arctan2(normals[j - 1, 1], normals[j - 1, 0])
        sweep = (np.arctan2(normals[j, 1], normals[j, 0]) - a0) % (2 * np.pi)
        angles = a0 + np.linspace(0.0, sweep, int(np.ceil(sweep / arc_step)) + 1)
        out.append(vertex + tolerance * np.column_stack([np.cos(angles), np.sin(angles)]))
        start, end = vertex + tolerance * normals[j], piece[(j + 1) % len(piece)] + tolerance * normals[j]
        count = int(np.ceil(np.linalg.norm(end - start) / spacing))
        out.append(start + np.linspace(0.0, 1.0, count + 1)[1:-1, None] * (end - start))
    return np.concatenate(out)


def band_strips(pieces, tolerance: float) -> list[np.ndarray]:
    """The outer edge of the tolerance band of one obstacle (the union of its convex pieces): the
    parts of each grown piece that are not closer than ``tolerance`` to another piece."""
    pieces = [np.asarray(p, dtype=float)[:, :2] for p in pieces]
    strips = []
    for piece in pieces:
        ring = _offset_ring(piece, tolerance)
        dist = np.min([_convex_distance(ring, p) for p in pieces], axis=0)
        keep = dist >= tolerance * (1 - 1e-6)
        if keep.all():
            strips.append(_closed(ring))
            continue
        if not keep.any():
            continue
        shift = int(np.argmin(keep))  # start on a dropped point so runs do not wrap
        ring, dist, keep = (np.roll(a, -shift, axis=0) for a in (ring, dist, keep))
        edges = np.flatnonzero(np.diff(keep.astype(np.int8), append=np.int8(keep[0])))
        for s, e in zip(edges[0::2] + 1, edges[1::2] + 1):
            run = [_crossing(ring, dist, s - 1, s, tolerance), ring[s:e],
                   _crossing(ring, dist, e - 1, e % len(ring), tolerance)]
            strips.append(np.vstack(run))
    return strips


def _crossing(ring: np.ndarray, dist: np.ndarray, i: int, j: int, tolerance: float) -> np.ndarray:
    """Where the distance crosses ``tolerance`` between samples i and j (linear interpolation)."""
    di, dj = dist[i] - tolerance, dist[j] - tolerance
    f = 0.5 if di == dj else float(np.clip(di / (di - dj), 0.0, 1.0))
    return (ring[i] + f * (ring[j] - ring[i]))[None]
