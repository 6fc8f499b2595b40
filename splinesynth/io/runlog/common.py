"""What curve and surface run logs share: the palette, the component batches they are sent as, the
recording properties, the cost and schedule series and the phase text log on the ``step`` and
``evaluations`` timelines.

The logs are small, so rerun's per-call conversions would cost more than the data: a design's
arrays go straight to arrow (:class:`Arrow`, one ``send_columns`` per entity, the timelines shared),
and what is the same for every run (colours, radii, series names) is converted once per process
(:func:`fixed`). It sits apart from :mod:`.curve` so that :mod:`.surface` can use it without
importing the entry module. rerun is imported only inside the functions.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from splinesynth.model.result import COST_TERMS, SURFACE_COST_TERMS

if TYPE_CHECKING:
    import pyarrow as pa

    from splinesynth.io.runlog.band import Strips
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


class Arrow:
    """A ready arrow array as a rerun component batch (``ComponentBatchLike``): sent as it is."""

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


def described(descriptor: Any, array: pa.Array) -> Any:
    """One component of a ``log`` call: ``array`` under rerun's ``descriptor``."""
    import rerun as rr

    return rr.DescribedComponentBatch(Arrow(array), descriptor)


def column(descriptor: Any, array: pa.Array, lengths: Any = None) -> Any:
    """One component of a ``send_columns`` call: ``array`` cut into rows of ``lengths`` (default 1)."""
    import rerun as rr

    return rr.ComponentColumn(descriptor, Arrow(array), lengths=lengths)


@functools.cache
def fixed(archetype: str, partial: bool = True, ui_radius: float | None = None, **fields: Any) -> list:
    """The component batches of ``rr.<archetype>`` made of constant ``fields`` (``from_fields``
    when ``partial``, else the constructor; ``ui_radius``: radii in UI points), converted once per
    process and then logged as they are."""
    import rerun as rr

    if ui_radius is not None:
        fields["radii"] = rr.Radius.ui_points(ui_radius)
    kind = getattr(rr, archetype)
    return list((kind.from_fields(**fields) if partial else kind(**fields)).as_component_batches())


def strip_batch(strips: Strips, dim: int) -> pa.Array:
    """Line strips (points (M, 2) or (M, dim) and lengths) as one arrow list array of float32
    points in ``dim`` coordinates (planar ones on z = 0), built in one go: rerun converts a Python
    list of strips one strip at a time (0.2 s for a few thousand)."""
    import pyarrow as pa
    import rerun as rr

    kind = (rr.components.LineStrip3DBatch if dim == 3 else rr.components.LineStrip2DBatch)._ARROW_DATATYPE
    points = np.asarray(strips.points)
    if points.shape[1] < dim:
        points = lift(points, dim)
    values = pa.array(np.ascontiguousarray(points, dtype=np.float32).ravel())
    offsets = np.zeros(len(strips.lengths) + 1, dtype=np.int32)
    np.cumsum(strips.lengths, out=offsets[1:])
    return pa.ListArray.from_arrays(
        pa.array(offsets), pa.FixedSizeListArray.from_arrays(values, type=kind.value_type), type=kind
    )


def lift(points: np.ndarray, dim: int) -> np.ndarray:
    """Planar outlines drawn in a 3D problem sit on z = 0."""
    points = np.asarray(points, dtype=float)
    if points.shape[1] < dim:
        points = np.column_stack([points, np.zeros((len(points), dim - points.shape[1]))])
    return points


def time_columns(steps: np.ndarray, evaluations: np.ndarray) -> list:
    """The ``step`` and ``evaluations`` index of rows at outer loops ``steps`` (shared by every entity)."""
    import rerun as rr

    return [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("evaluations", sequence=evaluations[steps])]


def send_series(rec, result: Result | SurfaceResult, times: list) -> None:
    """Cost terms (COST_TERMS or SURFACE_COST_TERMS), best total and schedule, one column each."""
    trace = result.trace
    for j, name in enumerate(cost_terms(result)):
        _send_scalars(rec, f"cost/{name}", name, trace.cost[:, j], times)
    _send_scalars(rec, "cost/best_total", "best total", trace.best_cost, times)
    for name, attribute in SCHEDULE.items():
        _send_scalars(rec, f"schedule/{name}", name.replace("_", " "), getattr(trace, attribute), times)


def cost_terms(result: Result | SurfaceResult) -> tuple[str, ...]:
    return SURFACE_COST_TERMS if hasattr(result, "surface") else COST_TERMS


def _send_scalars(rec, entity: str, label: str, values: np.ndarray, times: list) -> None:
    import pyarrow as pa
    import rerun as rr

    rec.log(entity, fixed("SeriesLines", partial=False, names=label), static=True)
    values = np.asarray(values, dtype=np.float64).ravel()
    rec.send_columns(entity, indexes=times, columns=[column(rr.Scalars.descriptor_scalars(), pa.array(values))])


def phase_messages(result: Result | SurfaceResult) -> list[tuple[int, str, str]]:
    """The text log as ``(step, level, text)``: the melting result, which cost term leads each
    phase of the search (runs of at least 3 outer loops), when the obstacle term reaches 0, why the
    loop stopped and the final summary."""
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
    level = "INFO" if result.feasible else "WARN"
    out.extend((last, level, line) for line in result.summary().splitlines())
    return sorted(out, key=lambda m: m[0])


def send_text(rec, result: Result | SurfaceResult, evaluations: np.ndarray) -> None:
    """The phase messages as one TextLog column, each on the outer loop it tells of."""
    import pyarrow as pa
    import rerun as rr

    messages = phase_messages(result)
    rows = np.array([m[0] for m in messages], dtype=np.int64)
    rec.send_columns(
        "log",
        indexes=time_columns(rows, evaluations),
        columns=[
            column(rr.TextLog.descriptor_text(), pa.array([m[2] for m in messages], pa.string())),
            column(rr.TextLog.descriptor_level(), pa.array([m[1] for m in messages], pa.string())),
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
    import rerun as rr

    from splinesynth._version import __version__

    problem, trace = result.problem, result.trace
    run: dict[str, Any] = {
        "source": problem.source,
        "source_hash": getattr(problem, "source_hash", None),
        "config": problem.config,
        "units": problem.units,
        "seed": int(result.seed),
        "splinesynth_version": __version__,
        "rerun_version": rr.__version__,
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


def property_batches(values: dict[str, Any]) -> list:
    """``rr.AnyValues(**values)`` without its per-value type registry and parsing attempts: each
    value as the arrow array AnyValues would infer for it on first use (a list or tuple as one
    array, anything else as one scalar), None and empty values left out."""
    import rerun as rr

    out = []
    for name, value in values.items():
        if value is None or (isinstance(value, (list, tuple, str)) and len(value) == 0):
            continue
        out.append(described(rr.ComponentDescriptor(name), _any_array(value)))
    return out


def _any_array(value: Any) -> pa.Array:
    """The arrow array AnyValues infers for ``value`` (``pa.array`` of a list, else of its ``pa.scalar``),
    with the type given for the Python scalars it would infer it for (twice as fast)."""
    import pyarrow as pa

    if isinstance(value, (list, tuple)):
        return pa.array(value)
    for kind, arrow in ((bool, pa.bool_()), (int, pa.int64()), (float, pa.float64()), (str, pa.string())):
        if isinstance(value, kind):  # bool before int: a bool is an int
            return pa.array([value], arrow)
    return pa.array([pa.scalar(value)])


# --- blueprints: rerun's own, made once per process for each kind of run, replayed for the next ----------------


class _Layout(NamedTuple):
    """A blueprint as rerun logs it: its calls (entity path, component batches, static), the ids of
    its containers and views, the series views' ids (in the order of their y ranges), and the
    values of the batches that name an id, by (call, batch) index."""

    calls: list[tuple[str, list, bool]]
    ids: list[str]
    series: list[str]
    naming: dict[tuple[int, int], Any]


_LAYOUTS: dict[tuple, _Layout] = {}  # by the key given to replayed()
_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def replayed(key: tuple, make: Callable[[], tuple[Any, list[str]]], axes: list[tuple[float, float] | None]) -> Any:
    """A blueprint made by rerun once per process for each ``key`` (``make()``: the rerun
    blueprint and the ids of its series views, in ``axes`` order) and then replayed as the log
    calls rerun made of it, with the y ranges ``axes`` of this run and new container and view ids,
    as rerun gives every blueprint it makes (0.3 ms instead of 5: rerun builds and converts every
    view and container each time)."""
    import uuid

    import pyarrow as pa

    if key not in _LAYOUTS:
        _LAYOUTS[key] = _layout_of(*make())
    made = _LAYOUTS[key]
    ids = {old: str(uuid.uuid4()) for old in made.ids}
    ranges = {f"view/{view}/ScalarAxis": axis for view, axis in zip(made.series, axes) if axis is not None}
    calls = []
    for i, (path, batches, static) in enumerate(made.calls):
        fresh = []
        for j, b in enumerate(batches):
            if path in ranges and b.component_descriptor().component == "ScalarAxis:range":
                b = described(b.component_descriptor(), pa.array([ranges[path]], b.as_arrow_array().type))
            elif (i, j) in made.naming:
                renamed = _renamed(made.naming[i, j], ids)
                b = described(b.component_descriptor(), pa.array(renamed, b.as_arrow_array().type))
            fresh.append(b)
        calls.append((_renamed(path, ids), fresh, static))
    return _replay_class()(calls)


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
        for j, b in enumerate(batches):
            kind = b.as_arrow_array().type
            if pa.types.is_string(kind) or pa.types.is_fixed_size_list(kind) and kind.list_size == 16:
                values = b.as_arrow_array().to_pylist()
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
    """Stands in for the blueprint stream: keeps what rerun's blueprint logs to it, as component batches."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, list, bool]] = []

    def log(self, path: str, entity: Any, *extra: Any, static: bool = False) -> None:
        batches = [
            b for e in (entity, *extra) for b in (e.as_component_batches() if hasattr(e, "as_component_batches") else e)
        ]
        self.calls.append((path, batches, static))


@functools.cache
def _replay_class() -> type:
    """A rerun Blueprint that logs calls kept by :class:`_Calls` (made here: rerun is imported lazily)."""
    import rerun.blueprint as rrb

    class Replayed(rrb.Blueprint):
        def __init__(self, calls: list[tuple[str, list, bool]]) -> None:  # noqa: D107 -- no parts: only calls
            self.calls = calls

        def _log_to_stream(self, stream: Any) -> None:
            for path, batches, static in self.calls:
                stream.log(path, batches, static=static)

    return Replayed
