"""What a run reports: one record of plain values per result (``summary_record``; the CLI's
``--json`` prints it) and the terminal summary written from that record, so the two always
say the same (a Result or a SurfaceResult comes in; this module imports neither). Lengths carry the problem's units ("unitless" drawings say so once), curvature is
in 1/unit, and rounding noise (-0.0, -6.57e-15 beside terms of order 1) is printed as 0."""

from __future__ import annotations

import math
from typing import Any

from splinesynth.model.units import unit_suffix

NOISE = 1e-12  # a value below this share of the quantities it is computed from is rounding noise


def tidy(value: float, scale: float = 0.0) -> float:
    """``value`` with rounding noise removed: -0.0, and anything within NOISE * ``scale`` of 0
    (``scale``: the size of the quantities it was summed or subtracted from), become 0.0."""
    value = float(value)
    if value == 0.0 or (math.isfinite(value) and abs(value) <= NOISE * abs(scale)):
        return 0.0
    return value


def number(value: float, scale: float = 0.0, digits: int = 6) -> str:
    """``value`` for the terminal: ``digits`` significant digits, rounding noise as 0."""
    return f"{tidy(value, scale):.{digits}g}"


def finite_or_none(value: Any) -> Any:
    """A record with every non-finite float (an infinite clearance, NaN) made None, for strict JSON."""
    if isinstance(value, dict):
        return {key: finite_or_none(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _tolerance(problem: Any) -> dict[str, Any]:
    """The tolerance band and, when it was derived (``"2.5%"`` of the chord) or converted
    (``"0.1in"``), how it was given."""
    tolerance = problem.cost.tolerance
    return {"tolerance": float(tolerance), "tolerance_given": getattr(tolerance, "given", None)}


def _search(result: Any) -> dict[str, Any]:
    return {
        "evaluations": int(result.evaluations),
        "outer_loops": len(result.trace),
        "anneal_from": getattr(result, "trace_route", "") or None,  # the trace's start, when not the route's
        "stop_reason": result.trace.stop_reason,
        "seconds": float(result.seconds),
        "seed": int(result.seed),
        "restarts": len(result.restarts),
    }


def curve_record(result: Any) -> dict[str, Any]:
    """Everything the summary of a curve says, as JSON-ready values in the problem's units."""
    problem, curve = result.problem, result.curve
    chord = problem.chord
    cost_scale = max([chord * problem.cost.K3, *(abs(v) for v in result.cost.values())])
    return {
        "kind": "curve",
        "units": problem.units or "unitless",
        "order": curve.order,
        "control_points": curve.n_control,
        "control_points_asked": problem.initial_curve.n_control,
        "control_points_why": _why_more(result),
        "length": float(curve.length()),
        "chord": chord,
        "cost": {key: tidy(value, cost_scale) for key, value in result.cost.items()},
        "clearance": tidy(result.clearance, chord),
        "clearance_parameter": float(result.clearance_parameter),
        "clearance_obstacle": int(result.clearance_obstacle),
        **_tolerance(problem),
        "feasible": result.feasible,
        "tube": _tube(problem, result),
        "max_curvature": tidy(result.max_curvature, 1.0 / chord),
        "max_curvature_parameter": float(result.max_curvature_parameter),
        "corners": [{"u": float(c.u), "angle_deg": float(c.angle_deg)} for c in getattr(result, "corners", ())],
        "knots": [float(k) for k in curve.knots] if problem.variable_knots else None,
        "search": _search(result),
        "stopped": result.stopped,
        "cost_scale": problem.cost.scale,
        "curvature_bound": _bound(problem, result),
        "route": getattr(result, "route", ""),
        "infeasibility": getattr(result, "infeasibility", ""),
        **_through(problem, result),
        "alternatives": [
            {
                "route": a.route,
                "total": tidy(a.cost["total"], cost_scale),
                "clearance": tidy(a.clearance, chord),
                "feasible": bool(a.feasible),
            }
            for a in getattr(result, "alternatives", ())
        ],
    }


def _why_more(result: Any) -> str:
    """Why the curve has more control points than asked for: "" (it has not), "infeasible" (no
    curve of the count asked for kept the tolerance: the escalation's rounds of more control
    points ran), else "shorter class" (a valid curve of that count was found, and a route class
    shorter than it needed more to keep t)."""
    if result.curve.n_control == result.problem.initial_curve.n_control:
        return ""
    log = getattr(result, "search_log", ())
    failed = any(line.startswith("escalation: ") and "control points" in line for line in log)
    return "infeasible" if failed else "shorter class"


def _tube(problem: Any, result: Any) -> dict[str, Any] | None:
    """The tube of ``[cost] tube_diameter`` D, or None: its wall keeps the certified clearance
    minus D/2 (wall_clearance) of the wanted ``[cost] tolerance`` (wall_tolerance = t - D/2).
    The mesh's entries stay empty until :func:`with_tube_mesh` fills them (a run that writes it)."""
    diameter = getattr(problem.cost, "tube_diameter", None)
    if diameter is None:
        return None
    radius = float(diameter) / 2
    return {
        "diameter": float(diameter),
        "wall_clearance": tidy(result.clearance - radius, problem.chord),
        "wall_tolerance": tidy(float(problem.cost.tolerance) - radius, problem.chord),
        "feasible": result.feasible,
        "meshes": [],
        "triangles": None,
        "mesh_excess": None,
        "common_volume": None,
        "clear": None,
    }


def volume_suffix(units: str | None) -> str:
    """What follows a volume: `` mm³``, or nothing for a unitless drawing."""
    unit = unit_suffix(units)
    return unit and f"{unit}³"


def with_tube_mesh(
    record: dict[str, Any], meshes: list[str], triangles: int, common_volume: float, excess: float
) -> dict[str, Any]:
    """A curve record whose ``tube`` tells of the mesh written to ``meshes`` (.stl/.obj): its
    triangles, how far it reaches beyond D/2 at most (``excess``: it holds the round tube), and
    the volume it shares with the obstacles (manifold3d, in units cubed; clear when 0)."""
    tube = dict(record["tube"])
    volume = tidy(common_volume)
    tube.update(
        meshes=list(meshes),
        triangles=int(triangles),
        mesh_excess=float(excess),
        common_volume=volume,
        clear=volume == 0.0,
    )
    return {**record, "tube": tube}


def _tube_mesh_text(tube: dict[str, Any], units: str) -> str:
    """``tube mesh t.stl (8640 triangles): common volume with the obstacles 0 mm³ (manifold3d: clear)``."""
    unit = unit_suffix(units)
    text = (
        f"tube mesh {', '.join(tube['meshes'])} ({tube['triangles']} triangles): common volume with the obstacles "
        f"{number(tube['common_volume'])}{volume_suffix(units)} "
    )
    if tube["clear"]:
        return text + "(manifold3d: clear)"
    text += "(manifold3d): NOT CLEAR, the mesh enters the obstacles"
    if 0.0 <= tube["wall_clearance"] < tube["mesh_excess"]:  # the round tube is clear, its polygon mesh is not
        text += (
            f"; its section reaches {number(tube['mesh_excess'])}{unit} beyond D/2, more than the wall clearance: "
            "raise [cost] tolerance above that"
        )
    return text


def _through(problem: Any, result: Any) -> dict[str, Any]:
    """The waypoints (``[curve] through``): each one's point, the certified distance of the
    continuous curve from it and the parameter u there, whether that is within the tolerance."""
    hits = getattr(result, "through", ())
    if not hits:
        return {"through": None, "through_tolerance": None}
    r = float(problem.through_tolerance)
    scale = problem.chord
    return {
        "through": [
            {
                "point": [float(x) for x in h.point],
                "distance": tidy(h.distance, scale),
                "u": float(h.parameter),
                "within": bool(h.distance <= r),
            }
            for h in hits
        ],
        "through_tolerance": r,
    }


def _through_text(record: dict[str, Any], unit: str) -> str:
    """``through    waypoint 1 (5, -3) 0.0047 mm at u = 1.5; ... (tolerance 0.01 mm: all passed)``."""
    hits = record["through"]
    each = "; ".join(
        f"waypoint {j} ({', '.join(number(x) for x in h['point'])}) {number(h['distance'])}{unit} at u = "
        f"{number(h['u'])}{'' if h['within'] else ' MISSED'}"
        for j, h in enumerate(hits, start=1)
    )
    passed = sum(h["within"] for h in hits)
    verdict = "all passed" if passed == len(hits) else f"{len(hits) - passed} of {len(hits)} MISSED: INFEASIBLE"
    return f"through   {each} (certified, tolerance {number(record['through_tolerance'])}{unit}: {verdict})"


def _bound(problem: Any, result: Any) -> dict[str, Any] | None:
    """The curvature bound and whether the curve reaches it (within 0.1 %), or None."""
    bound = problem.cost.curvature_max
    if problem.cost.curvature != "bound" or bound is None:
        return None
    return {"curvature_max": float(bound), "binds": bool(result.max_curvature >= 0.999 * bound)}


def surface_record(result: Any) -> dict[str, Any]:
    """Everything the summary of a surface patch says, as JSON-ready values in the problem's units."""
    problem, surface = result.problem, result.surface
    chord = problem.chord
    cost_scale = max([chord * chord, *(abs(v) for v in result.cost.values())])
    return {
        "kind": "surface",
        "units": problem.units or "unitless",
        "order": [surface.order_u, surface.order_v],
        "control_points": [surface.n_control_u, surface.n_control_v],
        "chord": chord,
        "cost": {key: tidy(value, cost_scale) for key, value in result.cost.items()},
        "clearance": tidy(result.clearance, chord),
        "clearance_point": [float(x) for x in result.clearance_point],
        "clearance_obstacle": int(result.clearance_obstacle),
        **_tolerance(problem),
        "feasible": result.feasible,
        "search": _search(result),
        "stopped": result.stopped,
    }


def _lengths(units: str) -> tuple[str, str]:
    """The suffixes of a length and of a curvature (" mm", " 1/mm"); none for a unitless drawing."""
    unit = unit_suffix(units)
    return unit, unit and f" 1/{units}"


def _tolerance_text(record: dict[str, Any], unit: str) -> str:
    """``tolerance 0.25 mm`` and how it was given when it was not a plain length."""
    given = record["tolerance_given"]
    text = f"tolerance {number(record['tolerance'])}{unit}"
    if given and given.endswith("of the chord"):
        return text + f" = {given} {number(record['chord'])}{unit}, so it moves with the ends: set [cost] tolerance"
    return text + (f" = {given}" if given else "")


def _search_text(search: dict[str, Any]) -> str:
    source = f" of the anneal from the {search['anneal_from']}" if search["anneal_from"] else ""
    return (
        f"search    {search['evaluations']} evaluations, {search['outer_loops']} outer loops{source} "
        f"({search['stop_reason']}), {search['seconds'] * 1e3:.1f} ms, seed {search['seed']}"
    )


def _entry_text(record: dict[str, Any], unit: str) -> str:
    """``: it enters obstacle 2 by 0.77 mm at u = 0`` for a curve with a negative clearance (the
    certified penetration depth, obstacles counted from 1), else ""."""
    depth = -record["clearance"]
    if record["kind"] != "curve" or not depth > 0.0:
        return ""
    return (
        f": it enters obstacle {record['clearance_obstacle'] + 1} by {number(depth)}{unit} "
        f"at u = {number(record['clearance_parameter'])}"
    )


def _corners_text(corners: list[dict[str, Any]]) -> str:
    """``corners   u = 0.5 turns 90 deg; u = 1.5 0 deg (G1: the tangents agree)``: the C0 joints."""
    each = "; ".join(
        f"u = {number(c['u'])} " + (f"turns {number(c['angle_deg'], digits=4)} deg" if c["angle_deg"] else "0 deg (G1)")
        for c in corners
    )
    return f"corners   {each} (knots of multiplicity >= the degree: the curve is only C0 there)"


def _curvature_head(corners: list[dict[str, Any]]) -> str:
    """``curvature max``, or ``curvature unbounded at the corner u = 0.5; elsewhere max`` when a
    corner turns (the maximum over the spans alone would hide it)."""
    turning = [c for c in corners if c["angle_deg"]]
    if not turning:
        return "curvature max"
    at = ", ".join(number(c["u"]) for c in turning)
    return f"curvature unbounded at the corner{'s' if len(turning) > 1 else ''} u = {at}; elsewhere max"


def render(record: dict[str, Any]) -> str:
    """The terminal summary of a record from :func:`curve_record` or :func:`surface_record`."""
    unit, per_unit = _lengths(record["units"])
    what = record["kind"]
    status = "feasible" if record["feasible"] else "INFEASIBLE"
    lines = ["units     none: the drawing is unitless, lengths are in drawing units"] if not unit else []
    if what == "curve":
        lines.append(f"length    {number(record['length'])}{unit} (chord {number(record['chord'])}{unit})")
        if record.get("control_points_why"):
            asked = record["control_points_asked"]
            why = (
                f"a route class shorter than the best curve of {asked} needed them to keep the tolerance"
                if record["control_points_why"] == "shorter class"
                else f"no curve of {asked} was found that keeps the tolerance"
            )
            lines.append(
                f"control   {record['control_points']} points, not {asked}: the escalation added them, as {why}"
            )
    else:
        (ou, ov), (nu, nv) = record["order"], record["control_points"]
        lines.append(f"surface   order {ou}x{ov}, {nu}x{nv} control points")
    terms = "  ".join(f"{key}={number(value)}" for key, value in record["cost"].items())
    note = ""
    if what == "curve":
        note = (
            "  (terms over the chord, [cost] scale = chord; length: the excess over the chord)"
            if record.get("cost_scale") == "chord"
            else "  (length: the excess over the chord)"
        )
    lines.append(f"cost      {terms}{note}")
    if record.get("knots") is not None:
        lines.append(f"knots     {' '.join(number(k) for k in record['knots'])} (variable)")
    lines.append(
        f"clearance {number(record['clearance'])}{unit} (certified, continuous {what}{_entry_text(record, unit)}; "
        f"{_tolerance_text(record, unit)}: {status})"
    )
    if record.get("tube"):
        tube = record["tube"]
        lines.append(
            f"tube      diameter {number(tube['diameter'])}{unit}, wall clearance {number(tube['wall_clearance'])}"
            f"{unit} (certified clearance - D/2; tolerance {number(tube['wall_tolerance'])}{unit}: "
            f"{'feasible' if tube['feasible'] else 'INFEASIBLE'})"
        )
        if tube.get("common_volume") is not None:
            lines.append(_tube_mesh_text(tube, record["units"]))
    if record.get("through"):
        lines.append(_through_text(record, unit))
    if what == "curve":
        bound = record.get("curvature_bound")
        if record.get("corners"):
            lines.append(_corners_text(record["corners"]))
        lines.append(
            f"{_curvature_head(record['corners'])} {number(record['max_curvature'])}{per_unit} at u = "
            f"{number(record['max_curvature_parameter'])}"
            + (
                f"; the bound {number(bound['curvature_max'])}{per_unit} "
                f"{'binds there' if bound['binds'] else 'does not bind'}"
                if bound
                else ""
            )
        )
        alternatives = record.get("alternatives") or []
        if record.get("route"):
            others = ", ".join(
                f"{a['route']}: {number(a['total'])}{'' if a['feasible'] else ' (infeasible)'}" for a in alternatives
            )
            lines.append(f"route     {record['route']}" + (f"; best of each class: {others}" if others else ""))
        if record.get("infeasibility"):
            lines.append(f"why       {record['infeasibility']}")
    lines.append(_search_text(record["search"]))
    if record["stopped"]:
        lines.append(f"stopped   {record['stopped']} (the best {what} so far)")
    return "\n".join(lines)
