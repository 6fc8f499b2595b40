"""What curve and surface run logs share: the palette, the recording properties, the cost and
schedule series and the phase text log on the ``step`` and ``evaluations`` timelines.

It sits apart from :mod:`.runlog` so that :mod:`.runlog_surface` can use it without importing the
entry module (which imports the surface module). rerun is imported only inside the functions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.model.result import COST_TERMS, SURFACE_COST_TERMS

if TYPE_CHECKING:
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


def send_series(rec, result: Result | SurfaceResult, indexes) -> None:
    """Cost terms (COST_TERMS or SURFACE_COST_TERMS), best total and schedule, one column each."""
    trace = result.trace
    for j, name in enumerate(cost_terms(result)):
        _send_scalars(rec, f"cost/{name}", name, trace.cost[:, j], indexes())
    _send_scalars(rec, "cost/best_total", "best total", trace.best_cost, indexes())
    for name, attribute in SCHEDULE.items():
        _send_scalars(rec, f"schedule/{name}", name.replace("_", " "), getattr(trace, attribute), indexes())


def cost_terms(result: Result | SurfaceResult) -> tuple[str, ...]:
    return SURFACE_COST_TERMS if hasattr(result, "surface") else COST_TERMS


def _send_scalars(rec, entity: str, label: str, values: np.ndarray, indexes: list) -> None:
    import rerun as rr

    rec.log(entity, rr.SeriesLines(names=label), static=True)
    rec.send_columns(entity, indexes=indexes, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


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


def send_text(rec, result: Result | SurfaceResult, steps: np.ndarray, evaluations: np.ndarray) -> None:
    import rerun as rr

    messages = phase_messages(result)
    rows = np.array([m[0] for m in messages], dtype=np.int64)
    rec.send_columns(
        "log",
        indexes=[rr.TimeColumn("step", sequence=rows), rr.TimeColumn("evaluations", sequence=evaluations[rows])],
        columns=rr.TextLog.columns(text=[m[2] for m in messages], level=[m[1] for m in messages]),
    )


def send_properties(rec, result: Result | SurfaceResult) -> None:
    """Recording properties: input, seed, version; weights; schedule; outcome."""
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
    for name, values in (("run", run), ("weights", weights), ("anneal", anneal), ("outcome", outcome)):
        if values:
            rec.send_property(name, rr.AnyValues(**{k: v for k, v in values.items() if v is not None}))
