"""STEP-like JSON: the curve or surface as the attributes of ISO 10303-42
``B_SPLINE_CURVE_WITH_KNOTS`` / ``B_SPLINE_SURFACE_WITH_KNOTS`` (one object per geometric item,
named by its ``entity``) plus a ``splinesynth`` block saying how it was made.

Floats are written by ``json`` with ``repr`` precision, so they read back bit for bit. The knot
checks here are shared with the Part 21 writer (:mod:`splinesynth.io.step`): a STEP reader given
bad multiplicities imports nothing and says nothing, so nothing leaves unchecked.
"""

from __future__ import annotations

import dataclasses
import json
import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import ExportError, InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.surface import BSplineSurface
from splinesynth.model.result import Alternative, is_surface_result

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

FORMAT = "splinesynth/step-json"
FORMAT_VERSION = 1
SCHEMA_FILE = "step_json.schema.json"
CURVE_ENTITY = "B_SPLINE_CURVE_WITH_KNOTS"
CURVE_NAME = "synth_curve"
SURFACE_ENTITY = "B_SPLINE_SURFACE_WITH_KNOTS"
SURFACE_NAME = "synth_surface"


def knot_problem(degree: int, n_control: int, multiplicities: Any, knots: Any) -> str | None:
    """What makes a STEP knot description invalid, or None when it is valid (ISO 10303-42
    ``constraints_param_b_spline``): multiplicities positive, at most degree + 1 at the ends and
    degree inside, summing to degree + control points + 1; knots finite and strictly increasing."""
    mult = np.asarray(multiplicities)
    values = np.asarray(knots, dtype=float)
    if mult.ndim != 1 or values.ndim != 1 or mult.size != values.size or mult.size < 2:
        return f"need as many knot multiplicities as knots (at least 2), got {mult.size} and {values.size}"
    if not np.issubdtype(mult.dtype, np.integer) or np.any(mult < 1):
        return f"knot multiplicities must be positive integers, got {mult.tolist()}"
    if mult[0] > degree + 1 or mult[-1] > degree + 1 or np.any(mult[1:-1] > degree):
        return (
            f"knot multiplicities must be at most degree+1 = {degree + 1} at the ends and degree"
            f" = {degree} inside, got {mult.tolist()}"
        )
    if int(mult.sum()) != degree + n_control + 1:
        return (
            f"knot multiplicities sum to {int(mult.sum())}, expected degree + control points + 1"
            f" = {degree} + {n_control} + 1 = {degree + n_control + 1}"
        )
    if not np.all(np.isfinite(values)) or np.any(np.diff(values) <= 0):
        return f"knots must be finite and strictly increasing, got {values.tolist()}"
    return None


def _evenly_spaced(values: np.ndarray) -> bool:
    steps = np.diff(values)
    return bool(np.all(np.abs(steps - steps[0]) <= 1e-12 * abs(steps[0])))


def knot_spec(degree: int, multiplicities: np.ndarray, knots: np.ndarray) -> str:
    """ISO 10303-42 ``knot_type`` of a clamped knot vector: QUASI_UNIFORM_KNOTS (evenly spaced,
    simple interior knots), PIECEWISE_BEZIER_KNOTS (evenly spaced, interior multiplicity = degree),
    else UNSPECIFIED."""
    ends_full = multiplicities[0] == degree + 1 and multiplicities[-1] == degree + 1
    if not ends_full or not _evenly_spaced(knots):
        return "UNSPECIFIED"
    interior = multiplicities[1:-1]
    if np.all(interior == 1):
        return "QUASI_UNIFORM_KNOTS"
    if np.all(interior == degree):
        return "PIECEWISE_BEZIER_KNOTS"
    return "UNSPECIFIED"


def curve_entity(curve: BSplineCurve, name: str = CURVE_NAME) -> dict[str, Any]:
    """The attributes of ``B_SPLINE_CURVE_WITH_KNOTS`` in ISO order, checked (ExportError).

    ``self_intersect`` is a STEP LOGICAL; it is UNKNOWN (None) because nothing here checks it.
    """
    points = np.asarray(curve.control_points, dtype=float)
    values, counts = curve.knot_multiplicities()
    problem = knot_problem(curve.degree, len(points), counts, values)
    if problem is None and not np.all(np.isfinite(points)):
        problem = "control points hold NaN or infinite values"
    if problem is not None:
        raise ExportError(f"curve {name!r}: {problem}")
    return {
        "entity": CURVE_ENTITY,
        "name": name,
        "degree": curve.degree,
        "control_points_list": points.tolist(),
        "curve_form": "UNSPECIFIED",
        "closed_curve": bool(np.array_equal(points[0], points[-1])),
        "self_intersect": None,
        "knot_multiplicities": counts.tolist(),
        "knots": values.tolist(),
        "knot_spec": knot_spec(curve.degree, counts, values),
    }


def _number(value: float) -> float | None:
    """A float for JSON: None stands for nan/inf (no obstacle, no clearance), which JSON lacks."""
    value = float(value)
    return value if math.isfinite(value) else None


def run_block(result: Result) -> dict[str, Any]:
    """How the curve was made: problem (source file and hash, weights, tolerance, samples,
    schedule), seed, cost terms, clearance, effort, version and feasibility."""
    from splinesynth._version import __version__

    problem = result.problem
    settings = problem.settings()
    cost = settings["cost"]
    schedule = {k: v for k, v in settings["anneal"].items() if k != "seed"}
    return {
        "version": __version__,
        "units": problem.units,
        "problem": {
            "source": problem.source,
            "source_hash": problem.source_hash,
            "config": problem.config,
            "obstacles": len(problem.obstacles),
            "weights": {k: float(cost[k]) for k in ("K1", "K2", "K3", "K4", "K5")},
            "tolerance": float(cost["tolerance"]),
            "samples": int(cost["samples"]),
            "inside": cost["inside"],
            "curve": settings["curve"],
            "schedule": schedule,
        },
        "seed": int(result.seed),
        "cost": {k: float(v) for k, v in result.cost.items()},
        "clearance": {
            "distance": _number(result.clearance),
            "parameter": _number(result.clearance_parameter),
            "obstacle": int(result.clearance_obstacle) if result.clearance_obstacle >= 0 else None,
        },
        "max_curvature": {
            "value": _number(result.max_curvature),
            "parameter": _number(result.max_curvature_parameter),
        },
        "feasible": result.feasible,
        "infeasibility": result.infeasibility or None,
        "route": result.route or None,
        "alternatives": [_alternative(alt) for alt in result.alternatives],
        "corners": [{"u": float(c.u), "angle_deg": float(c.angle_deg)} for c in result.corners],
        "through": [
            {
                "point": [float(x) for x in hit.point],
                "distance": float(hit.distance),
                "u": float(hit.parameter),
                "within": bool(hit.distance <= float(problem.through_tolerance)),
            }
            for hit in result.through
        ]
        or None,
        "through_tolerance": float(problem.through_tolerance) if result.through else None,
        "evaluations": int(result.evaluations),
        "seconds": float(result.seconds),
        "outer_loops": len(result.trace),
        "stop_reason": result.trace.stop_reason,
    }


def _alternative(alt: Alternative) -> dict[str, Any]:
    """One route class's best curve (``Result.alternatives``) as the ISO entity plus its numbers."""
    return {
        "curve": curve_entity(alt.curve),
        "cost": {k: float(v) for k, v in alt.cost.items()},
        "clearance": _number(alt.clearance),
        "feasible": bool(alt.feasible),
        "route": alt.route,
        "signature": None if alt.signature is None else [int(x) for x in alt.signature],
    }


def surface_entity(surface: BSplineSurface, name: str = SURFACE_NAME) -> dict[str, Any]:
    """The attributes of ``B_SPLINE_SURFACE_WITH_KNOTS`` in ISO order, checked (ExportError).

    control_points_list : nu lists of nv points (the outer list runs along u). u_closed / v_closed
    say whether the first and last row / column of the net coincide (for clamped knots: whether
    the boundary curves at the two ends coincide); ``self_intersect`` is UNKNOWN (None).
    """
    points = np.asarray(surface.control_points, dtype=float)
    (u_values, u_counts), (v_values, v_counts) = surface.knot_multiplicities()
    problem = knot_problem(surface.degree_u, points.shape[0], u_counts, u_values) or knot_problem(
        surface.degree_v, points.shape[1], v_counts, v_values
    )
    if problem is None and not np.all(np.isfinite(points)):
        problem = "control points hold NaN or infinite values"
    if problem is not None:
        raise ExportError(f"surface {name!r}: {problem}")
    u_spec = knot_spec(surface.degree_u, u_counts, u_values)
    v_spec = knot_spec(surface.degree_v, v_counts, v_values)
    return {
        "entity": SURFACE_ENTITY,
        "name": name,
        "u_degree": surface.degree_u,
        "v_degree": surface.degree_v,
        "control_points_list": points.tolist(),
        "surface_form": "UNSPECIFIED",
        "u_closed": bool(np.array_equal(points[0], points[-1])),
        "v_closed": bool(np.array_equal(points[:, 0], points[:, -1])),
        "self_intersect": None,
        "u_multiplicities": u_counts.tolist(),
        "v_multiplicities": v_counts.tolist(),
        "u_knots": u_values.tolist(),
        "v_knots": v_values.tolist(),
        "knot_spec": u_spec if u_spec == v_spec else "UNSPECIFIED",
    }


def _plain(value: Any) -> Any:
    """A settings value as JSON data: tuples and arrays as lists, numpy scalars as Python ones,
    nan/inf as None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return _number(value)
    return value


def _settings(problem: Any) -> dict[str, Any]:
    """The problem's resolved settings by section: ``problem.settings()`` when it has one, else
    every dataclass attribute among surface / cost / anneal."""
    if callable(getattr(problem, "settings", None)):
        return _plain(problem.settings())
    sections = {name: getattr(problem, name, None) for name in ("surface", "cost", "anneal")}
    return {
        name: _plain(dataclasses.asdict(value))
        for name, value in sections.items()
        if dataclasses.is_dataclass(value) and not isinstance(value, type)
    }


def surface_run_block(result: SurfaceResult) -> dict[str, Any]:
    """How the surface was made: problem (source file and hash, settings, tolerance), seed, cost
    terms, certified clearance and where it occurs, effort, version and feasibility."""
    from splinesynth._version import __version__

    problem = result.problem
    u, v = result.clearance_point
    return {
        "version": __version__,
        "units": problem.units,
        "problem": {
            "source": problem.source,
            "source_hash": problem.source_hash,
            "config": problem.config,
            "obstacles": len(problem.obstacles),
            "tolerance": float(problem.cost.tolerance),
            "settings": _settings(problem),
        },
        "seed": int(result.seed),
        "cost": {k: float(v) for k, v in result.cost.items()},
        "clearance": {
            "distance": _number(result.clearance),
            "u": _number(u),
            "v": _number(v),
            "obstacle": int(result.clearance_obstacle) if result.clearance_obstacle >= 0 else None,
        },
        "feasible": result.feasible,
        "evaluations": int(result.evaluations),
        "seconds": float(result.seconds),
        "outer_loops": len(result.trace),
        "stop_reason": result.trace.stop_reason,
    }


def document(result: Result | SurfaceResult) -> dict[str, Any]:
    """The whole STEP-like JSON document of a result (curve or surface)."""
    if is_surface_result(result):
        items, run = [surface_entity(result.surface)], surface_run_block(result)
    else:
        items, run = [curve_entity(result.curve)], run_block(result)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "schema": "ISO 10303-42",
        "items": items,
        "splinesynth": run,
    }


def write_step_json(result: Result | SurfaceResult, path: Path) -> None:
    """Write the result's curve or surface and its run record as STEP-like JSON (UTF-8, exact
    floats)."""
    doc = document(result)
    try:
        text = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError) as exc:
        raise ExportError(f"cannot encode the result as JSON ({exc})") from None
    Path(path).write_text(text + "\n", encoding="utf-8")


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The JSON Schema shipped beside this module."""
    return json.loads(resources.files(__package__).joinpath(SCHEMA_FILE).read_text(encoding="utf-8"))


def read_document(path: str | Path) -> dict[str, Any]:
    """Load and schema-check a STEP-like JSON file; InputError saying where it is wrong."""
    import jsonschema

    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable JSON file ({exc})") from None
    validator = jsonschema.Draft202012Validator(schema())
    error = jsonschema.exceptions.best_match(validator.iter_errors(doc))
    if error is not None:
        raise InputError(f"{path}: {error.json_path}: {error.message}")
    return doc


def curve_from_entity(item: dict[str, Any], where: str = "curve") -> BSplineCurve:
    """A BSplineCurve from the attributes of a ``B_SPLINE_CURVE_WITH_KNOTS`` item."""
    degree = item["degree"]
    points = item["control_points_list"]
    if len({len(p) for p in points}) != 1:
        raise InputError(f"{where}: control points mix 2 and 3 coordinates")
    knots = _expanded_knots(degree, len(points), item["knot_multiplicities"], item["knots"], where)
    try:
        return BSplineCurve(np.asarray(points, dtype=float), degree + 1, knots)
    except InputError as exc:  # valid STEP, but not a curve we model (e.g. unclamped knots)
        raise InputError(f"{where}: {exc}") from None


def _expanded_knots(
    degree: int, n_control: int, multiplicities: list[int], values: list[float], where: str
) -> np.ndarray:
    """The full knot vector of STEP's (knots, multiplicities), checked first (InputError)."""
    problem = knot_problem(degree, n_control, multiplicities, values)
    if problem is not None:
        raise InputError(f"{where}: {problem}")
    return np.repeat(np.asarray(values, dtype=float), multiplicities)


def read_curve(path: str | Path) -> BSplineCurve:
    """The curve of a STEP-like JSON file, identical to the one written (floats exact).
    The file must hold exactly one ``B_SPLINE_CURVE_WITH_KNOTS`` item."""
    item = _only_item(path, CURVE_ENTITY)
    return curve_from_entity(item, f"{path}: curve {item['name']!r}")


def _only_item(path: str | Path, entity: str) -> dict[str, Any]:
    """The one item of this entity type in a STEP-like JSON file (validated), or InputError."""
    items = [item for item in read_document(path)["items"] if item["entity"] == entity]
    if len(items) != 1:
        raise InputError(f"{path}: expected one {entity} item, found {len(items)}")
    return items[0]


def surface_from_entity(item: dict[str, Any], where: str = "surface") -> BSplineSurface:
    """A BSplineSurface from the attributes of a ``B_SPLINE_SURFACE_WITH_KNOTS`` item."""
    rows = item["control_points_list"]
    if len({len(row) for row in rows}) != 1:
        raise InputError(f"{where}: control_points_list rows differ in length (the net must be rectangular)")
    points = np.asarray(rows, dtype=float)
    knots_u, knots_v = (
        _expanded_knots(
            item[f"{d}_degree"],
            points.shape[axis],
            item[f"{d}_multiplicities"],
            item[f"{d}_knots"],
            f"{where}: {d} direction",
        )
        for axis, d in enumerate("uv")
    )
    try:
        return BSplineSurface(points, item["u_degree"] + 1, item["v_degree"] + 1, knots_u, knots_v)
    except InputError as exc:  # valid STEP, but not a surface we model (e.g. unclamped knots)
        raise InputError(f"{where}: {exc}") from None


def read_surface(path: str | Path) -> BSplineSurface:
    """The surface of a STEP-like JSON file, identical to the one written (floats exact).
    The file must hold exactly one ``B_SPLINE_SURFACE_WITH_KNOTS`` item."""
    item = _only_item(path, SURFACE_ENTITY)
    return surface_from_entity(item, f"{path}: surface {item['name']!r}")
