"""What curve and surface run logs share: the palette, the component batches they are sent as, the
recording properties, the cost and schedule series and the phase text log on the ``step`` and
``evaluations`` timelines.

The logs are small, so per-call conversions would cost more than the data: a design's arrays go
straight to arrow (one ``send_columns`` per entity, the timelines shared), sent through rerun's
native bindings (:mod:`.native`); what rerun's Python package would make (descriptors and arrow
types, the batches of constant fields, the blueprints) comes from :mod:`.catalog`, made by rerun
once and kept. It sits apart from :mod:`.curve` so that :mod:`.surface` can use it without
importing the entry module. pyarrow and the bindings are imported only inside the functions.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from splinesynth.io.runlog import catalog
from splinesynth.model.result import COST_TERMS, SURFACE_COST_TERMS

if TYPE_CHECKING:
    import pyarrow as pa

    from splinesynth.io.runlog.band import Strips
    from splinesynth.io.runlog.native import Batch, Call, Descriptor
    from splinesynth.model.result import Result, SurfaceResult

SCHEDULE = {"temperature": "temperature", "step_size": "step", "acceptance": "acceptance"}
COLORS = {
    "obstacle": (200, 60, 50),
    "piece": (150, 150, 150),
    "band": (240, 160, 60),
    "initial": (130, 130, 130),
    "current": (60, 120, 220),
    "best": (40, 170, 80),
    "result": (245, 245, 245),
}


def described(descriptor: Descriptor, array: pa.Array) -> Batch:
    """One component of a ``log`` call: ``array`` under ``descriptor``."""
    return descriptor, array


def column(descriptor: Descriptor, array: pa.Array, lengths: Any = None) -> Batch:
    """One component of a ``send_columns`` call: ``array`` cut into rows of ``lengths`` (default 1)."""
    from splinesynth.io.runlog.native import column as cut

    return cut(descriptor, array, lengths)


@functools.cache
def component(archetype: str, field: str) -> tuple[Descriptor, pa.DataType]:
    """The descriptor of ``rr.<archetype>``'s ``field`` and its component's arrow type (from the catalog)."""
    return catalog.entry(("component", archetype, field), lambda: _component_made(archetype, field))


def _component_made(archetype: str, field: str) -> tuple[Descriptor, pa.DataType]:
    import rerun as rr

    d = getattr(getattr(rr, archetype), f"descriptor_{field}")()
    assert d.component_type is not None  # every archetype field names its component type
    batch = getattr(rr.components, d.component_type.rsplit(".", 1)[1] + "Batch")
    return (d.component, d.archetype, d.component_type), batch._ARROW_DATATYPE


def descriptor(archetype: str, field: str) -> Descriptor:
    return component(archetype, field)[0]


@functools.cache
def fixed(archetype: str, partial: bool = True, ui_radius: float | None = None, **fields: Any) -> list[Batch]:
    """The component batches of ``rr.<archetype>`` made of constant ``fields`` (``from_fields``
    when ``partial``, else the constructor; ``ui_radius``: radii in UI points), made by rerun once
    (the catalog) and then logged as they are."""
    key = ("fixed", archetype, partial, ui_radius, tuple(sorted(fields.items())))
    return catalog.entry(key, lambda: _fixed_made(archetype, partial, ui_radius, fields))


def _fixed_made(archetype: str, partial: bool, ui_radius: float | None, fields: dict[str, Any]) -> list[Batch]:
    import rerun as rr

    if ui_radius is not None:
        fields = {**fields, "radii": rr.Radius.ui_points(ui_radius)}
    kind = getattr(rr, archetype)
    made = kind.from_fields(**fields) if partial else kind(**fields)
    return [_plain(b) for b in made.as_component_batches()]


def _plain(batch: Any) -> Batch:
    """A rerun component batch as a :data:`Batch`."""
    d = batch.component_descriptor()
    return (d.component, d.archetype, d.component_type), batch.as_arrow_array()


def strip_batch(strips: Strips, dim: int) -> pa.Array:
    """Line strips (points (M, 2) or (M, dim) and lengths) as one arrow list array of float32
    points in ``dim`` coordinates (planar ones on z = 0), built in one go: rerun converts a Python
    list of strips one strip at a time (0.2 s for a few thousand)."""
    import pyarrow as pa

    from splinesynth.io.runlog.native import fixed_size_lists

    kind = component("LineStrips3D" if dim == 3 else "LineStrips2D", "strips")[1]
    points = np.asarray(strips.points)
    if points.shape[1] < dim:
        points = lift(points, dim)
    offsets = np.zeros(len(strips.lengths) + 1, dtype=np.int32)
    np.cumsum(strips.lengths, out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets), fixed_size_lists(points, kind.value_type), type=kind)


def positions(points: np.ndarray, dim: int) -> pa.Array:
    """Points (M, dim) as the positions component of Points2D/3D (float32, as rerun converts them)."""
    from splinesynth.io.runlog.native import fixed_size_lists

    return fixed_size_lists(points, component("Points3D" if dim == 3 else "Points2D", "positions")[1])


def lift(points: np.ndarray, dim: int) -> np.ndarray:
    """Planar outlines drawn in a 3D problem sit on z = 0."""
    points = np.asarray(points, dtype=float)
    if points.shape[1] < dim:
        points = np.column_stack([points, np.zeros((len(points), dim - points.shape[1]))])
    return points


def time_columns(steps: np.ndarray, evaluations: np.ndarray) -> dict[str, pa.Array]:
    """The ``step`` and ``evaluations`` index of rows at outer loops ``steps`` (shared by every entity)."""
    import pyarrow as pa

    return {"step": pa.array(steps, pa.int64()), "evaluations": pa.array(evaluations[steps], pa.int64())}


def send_series(rec, result: Result | SurfaceResult, times: dict[str, pa.Array]) -> None:
    """Cost terms (COST_TERMS or SURFACE_COST_TERMS), best total and schedule, one column each."""
    trace = result.trace
    for j, name in enumerate(cost_terms(result)):
        _send_scalars(rec, f"cost/{name}", name, trace.cost[:, j], times)
    _send_scalars(rec, "cost/best_total", "best total", trace.best_cost, times)
    for name, attribute in SCHEDULE.items():
        _send_scalars(rec, f"schedule/{name}", name.replace("_", " "), getattr(trace, attribute), times)


def cost_terms(result: Result | SurfaceResult) -> tuple[str, ...]:
    return SURFACE_COST_TERMS if hasattr(result, "surface") else COST_TERMS


def _send_scalars(rec, entity: str, label: str, values: np.ndarray, times: dict[str, pa.Array]) -> None:
    import pyarrow as pa

    rec.log(entity, fixed("SeriesLines", partial=False, names=label), static=True)
    values = np.asarray(values, dtype=np.float64).ravel()
    rec.send_columns(entity, indexes=times, columns=[column(descriptor("Scalars", "scalars"), pa.array(values))])


def phase_messages(result: Result | SurfaceResult) -> list[tuple[int, str, str]]:
    """The text log as ``(step, level, text)``: the melting result, which cost term leads each
    phase of the search (runs of at least 3 outer loops), when the obstacle term reaches 0, why the
    loop stopped, whose anneal this is when it is not the result's start's, and the final summary."""
    trace = result.trace
    last = max(len(trace) - 1, 0)
    out = [
        (
            0,
            "INFO",
            f"melting: T0 = {trace.melt_temperature:.6g} after {trace.melt_rounds} rounds, "
            f"acceptance {trace.melt_acceptance:.1%}",
        )
    ]
    if len(trace):
        terms = np.asarray(trace.cost[:, 1:], dtype=float)
        leader = np.argmax(terms, axis=1)
        start, shown = 0, -1
        for i in range(1, len(leader) + 1):
            if i == len(leader) or leader[i] != leader[start]:
                if i - start >= 3 and leader[start] != shown:
                    name = cost_terms(result)[1 + leader[start]]
                    total = float(trace.cost[start, 0])
                    share = terms[start, leader[start]] / total if total > 0 else 1.0
                    out.append(
                        (
                            start,
                            "INFO",
                            f"phase: {name} leads the cost ({share:.0%} of the total) for outer loops {start}-{i - 1}",
                        )
                    )
                    shown = leader[start]
                start = i
        clear = np.flatnonzero(terms[:, 0] == 0)
        if clear.size and clear[0] > 0:
            out.append((int(clear[0]), "INFO", f"obstacle term reached 0 at outer loop {int(clear[0])}"))
    out.append((last, "INFO", f"stopped after {len(trace)} outer loops: {trace.stop_reason}"))
    shown_from = getattr(result, "trace_route", "")
    if shown_from:
        out.append(
            (
                0,
                "INFO",
                f"this anneal ran from the {shown_from}, not the result's start: the result, from the "
                f"{getattr(result, 'route', '')}, was refined from its route by the simplex alone, without an "
                "anneal of its own, so its curve is world/result and not the anneal's best",
            )
        )
    level = "INFO" if result.feasible else "WARN"
    out.extend((last, level, line) for line in result.summary().splitlines())
    return sorted(out, key=lambda m: m[0])


def send_text(rec, result: Result | SurfaceResult, evaluations: np.ndarray) -> None:
    """The phase messages as one TextLog column, each on the outer loop it tells of."""
    import pyarrow as pa

    messages = phase_messages(result)
    rows = np.array([m[0] for m in messages], dtype=np.int64)
    rec.send_columns(
        "log",
        indexes=time_columns(rows, evaluations),
        columns=[
            column(descriptor("TextLog", "text"), pa.array([m[2] for m in messages], pa.string())),
            column(descriptor("TextLog", "level"), pa.array([m[1] for m in messages], pa.string())),
        ],
    )


def send_properties(rec, result: Result | SurfaceResult) -> None:
    """Recording properties: input, seed, version; weights; schedule; outcome."""
    for name, values in recording_properties(result).items():
        if values:
            rec.send_property(name, property_batches(values))


def recording_properties(result: Result | SurfaceResult) -> dict[str, dict[str, Any]]:
    """The values of the recording properties ``run``, ``weights``, ``anneal`` and ``outcome``
    (None where a value is unknown: it is left out)."""
    from splinesynth._version import __version__
    from splinesynth.io.runlog.native import rerun_version

    problem, trace = result.problem, result.trace
    run: dict[str, Any] = {
        "source": problem.source,
        "source_hash": getattr(problem, "source_hash", None),
        "config": problem.config,
        "units": problem.units,
        "seed": int(result.seed),
        "splinesynth_version": __version__,
        "rerun_version": rerun_version(),
    }
    if hasattr(result, "surface"):
        s = result.surface
        run.update(
            dim=3,
            order=[s.order_u, s.order_v],
            control_points=[s.n_control_u, s.n_control_v],
            knots_u=s.knots_u.tolist(),
            knots_v=s.knots_v.tolist(),
        )
    else:
        curve = result.curve
        run.update(dim=curve.dim, order=curve.order, control_points=curve.n_control, knots=curve.knots.tolist())
    cost = problem.cost
    weights: dict[str, Any] = {k: v for k, v in vars(cost).items() if k.startswith("K") or k in ("samples", "inside")}
    weights["tolerance"] = float(cost.tolerance)
    schedule = getattr(problem, "anneal", None)
    anneal: dict[str, Any] = (
        {k: (float(v) if isinstance(v, float) else v) for k, v in vars(schedule).items()} if schedule else {}
    )
    outcome: dict[str, Any] = {"cost_" + k: float(result.cost[k]) for k in cost_terms(result)}
    outcome.update(
        clearance=float(result.clearance),
        feasible=result.feasible,
        evaluations=int(result.evaluations),
        seconds=float(result.seconds),
        outer_loops=len(trace),
        stop_reason=trace.stop_reason,
        melt_temperature=float(trace.melt_temperature),
        melt_acceptance=float(trace.melt_acceptance),
        melt_rounds=int(trace.melt_rounds),
    )
    return {"run": run, "weights": weights, "anneal": anneal, "outcome": outcome}


def property_batches(values: dict[str, Any]) -> list[Batch]:
    """``rr.AnyValues(**values)`` without its per-value type registry and parsing attempts: each
    value as the arrow array AnyValues would infer for it on first use (a list or tuple as one
    array, anything else as one scalar), None and empty values left out."""
    out = []
    for name, value in values.items():
        if value is None or (isinstance(value, (list, tuple, str)) and len(value) == 0):
            continue
        out.append(described((name, None, None), _any_array(value)))
    return out


def _any_array(value: Any) -> pa.Array:
    """The arrow array AnyValues infers for ``value`` (``pa.array`` of a list, else of its ``pa.scalar``),
    with the type given for the Python scalars it would infer it for (twice as fast)."""
    import pyarrow as pa

    if isinstance(value, (list, tuple)):
        return pa.array(value)
    for kind in (bool, int, float, str):
        if isinstance(value, kind):  # bool before int: a bool is an int
            return _scalar_array(kind, value, repr(value) if kind is float else "")  # repr: -0.0 == 0.0
    return pa.array([pa.scalar(value)])


@functools.lru_cache(maxsize=1024)
def _scalar_array(kind: type, value: Any, spelling: str) -> pa.Array:
    """A one-value arrow array of ``value`` as a ``kind`` (bool, int, float or str; in the key, as
    1 == 1.0 == True; a float's ``spelling`` too, as -0.0 == 0.0), kept: most settings recur from
    one run log to the next, and arrow arrays do not change."""
    import pyarrow as pa

    arrow = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}[kind]
    return pa.array([value], arrow)


# --- blueprints: rerun's own, made once for each kind of run (the catalog), replayed for every run ---------------


class _Layout(NamedTuple):
    """A blueprint as rerun logs it: its calls (entity path, component batches, static), the ids of
    its containers and views, the series views' ids (in the order of their y ranges), and the
    values of the batches that name an id, by (call, batch) index."""

    calls: list[Call]
    ids: list[str]
    series: list[str]
    naming: dict[tuple[int, int], Any]


_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def replayed(
    key: tuple, make: Callable[[], tuple[Any, list[str]]], axes: list[tuple[float, float] | None]
) -> list[Call]:
    """The log calls of a blueprint made by rerun once for each ``key`` (``make()``: the rerun
    blueprint and the ids of its series views, in ``axes`` order; kept in the catalog), with the
    y ranges ``axes`` of this run and new container and view ids, as rerun gives every blueprint
    it makes (0.3 ms instead of 5: rerun builds and converts every view and container each time)."""
    import uuid

    import pyarrow as pa

    made = _Layout(*catalog.entry(("blueprint", *key), lambda: tuple(_layout_of(*make()))))
    ids = {old: str(uuid.uuid4()) for old in made.ids}
    ranges = {f"view/{view}/ScalarAxis": axis for view, axis in zip(made.series, axes) if axis is not None}
    calls = []
    for i, (path, batches, static) in enumerate(made.calls):
        fresh = []
        for j, (d, array) in enumerate(batches):
            if path in ranges and d[0] == "ScalarAxis:range":
                array = pa.array([ranges[path]], array.type)
            elif (i, j) in made.naming:
                array = pa.array(_renamed(made.naming[i, j], ids), array.type)
            fresh.append((d, array))
        calls.append((_renamed(path, ids), fresh, static))
    return calls


def _layout_of(plan: Any, series: list[str]) -> _Layout:
    """What rerun logs of the blueprint ``plan`` (its series views ``series``), and where in it the ids are."""
    import uuid

    import pyarrow as pa

    stream = _Calls()
    plan._log_to_stream(stream)
    ids = list(dict.fromkeys(m.group() for path, _, _ in stream.calls if (m := _UUID.search(path))))
    other = {old: str(uuid.uuid4()) for old in ids}
    naming = {}
    for i, (_, batches, _) in enumerate(stream.calls):
        for j, (_, array) in enumerate(batches):
            kind = array.type
            if pa.types.is_string(kind) or pa.types.is_fixed_size_list(kind) and kind.list_size == 16:
                values = array.to_pylist()
                if _renamed(values, other) != values:
                    naming[i, j] = values
    return _Layout(stream.calls, ids, series, naming)


def _renamed(value: Any, ids: dict[str, str]) -> Any:
    """``value`` (a string, or nested lists of them or of a uuid's 16 bytes) with the ids renamed."""
    import uuid

    if isinstance(value, str):
        return _UUID.sub(lambda m: ids.get(m.group(), m.group()), value)
    if isinstance(value, list):
        if len(value) == 16 and all(isinstance(v, int) for v in value):  # a uuid's bytes
            old = str(uuid.UUID(bytes=bytes(value)))
            return list(uuid.UUID(ids[old]).bytes) if old in ids else value
        return [_renamed(v, ids) for v in value]
    return value


class _Calls:
    """Stands in for the blueprint stream: keeps what rerun's blueprint logs to it, as :data:`Batch` lists."""

    def __init__(self) -> None:
        self.calls: list[Call] = []

    def log(self, path: str, entity: Any, *extra: Any, static: bool = False) -> None:
        batches = [
            _plain(b)
            for e in (entity, *extra)
            for b in (e.as_component_batches() if hasattr(e, "as_component_batches") else e)
        ]
        self.calls.append((path, batches, static))
