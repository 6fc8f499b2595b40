"""A synthesis problem: obstacles + the initial spline + cost weights + schedule, built from
validated settings (``settings.py``: the defaults and the sidecar's validation). Reading files
into one is ``io.readers.load_problem``'s work."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import BSplineCurve, make_knots
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.geometry.waypoints import fit_through, obstacle_distance, point_text, through_polyline
from splinesynth.model.settings import (
    AnnealSettings,
    CostSettings,
    CurveSettings,
    LimitsSettings,
    curvature_bound,
    resolve_clearance,
    resolve_length,
    validate_settings,
)

if TYPE_CHECKING:
    pass


@dataclass(frozen=True)
class Problem:
    """Everything a run needs. ``cost.tolerance`` and ``anneal.eps_max`` are resolved to lengths;
    start_tangent / end_tangent are unit vectors (the curve's direction at its ends) or None;
    through (w, dim) the waypoints the curve must pass in order (None: none) within
    through_tolerance (a length); knots_given: the knots were named or listed, not the default;
    control_points_given: the count was set, not taken from the path."""

    obstacles: tuple[Obstacle, ...]
    initial_curve: BSplineCurve
    cost: CostSettings = field(default_factory=CostSettings)
    anneal: AnnealSettings = field(default_factory=AnnealSettings)
    source: str | None = None
    source_hash: str | None = None
    config: str | None = None
    units: str = "unitless"
    start_tangent: np.ndarray | None = None
    end_tangent: np.ndarray | None = None
    variable_knots: bool = False
    knot_spacing: float = 0.02
    limits: LimitsSettings = field(default_factory=LimitsSettings)
    through: np.ndarray | None = None
    through_tolerance: float = 0.0
    knots_given: bool = False  # [curve] knots named ("bezier") or listed: escalation keeps their count
    control_points_given: bool = False  # [curve] control_points set: only a failed search adds to them

    @property
    def chord(self) -> float:
        points = self.initial_curve.control_points
        return float(np.linalg.norm(points[-1] - points[0]))

    @property
    def dim(self) -> int:
        return self.initial_curve.dim

    def settings(self) -> dict[str, dict[str, Any]]:
        """The resolved settings as plain dicts, for reports and the STEP-like JSON."""
        curve = {
            "order": self.initial_curve.order,
            "control_points": self.initial_curve.n_control,
            "knots": self.initial_curve.knots.tolist(),
        }
        if self.through is not None:
            curve.update(through=self.through.tolist(), through_tolerance=float(self.through_tolerance))
        return {"curve": curve, "cost": dataclasses.asdict(self.cost), "anneal": dataclasses.asdict(self.anneal)}


def _resample_polyline(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points spread evenly by arc length along a polyline, ends kept."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(targets, s, points[:, d]) for d in range(points.shape[1])])


def _split_longest_edges(points: np.ndarray, count: int) -> np.ndarray:
    """The polyline with midpoints added, each on the then longest edge, until it has ``count``
    vertices: every drawn vertex (a bend the user drew) stays a control point."""
    points = np.asarray(points, dtype=float)
    while len(points) < count:
        i = int(np.argmax(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        points = np.insert(points, i + 1, 0.5 * (points[i] + points[i + 1]), axis=0)
    return points


def make_problem(
    obstacles: Sequence[Obstacle],
    path: np.ndarray | Sequence,
    settings: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    source: str | None = None,
    source_hash: str | None = None,
    config: str | None = None,
    units: str = "unitless",
    where: str = "problem",
    through_label: str = "[curve] through",
) -> Problem:
    """Build a Problem from obstacles and a path polyline (its ends are fixed; with more than two
    vertices and no control-point count it is the initial control polygon, with midpoints added on
    its longest edges when it has fewer vertices than the curve's order needs). ``through_label``
    names the waypoints in messages (the drawing's layer when they were drawn)."""
    settings = validate_settings(settings or {}, where)
    curve_s = CurveSettings(**settings.get("curve", {}))
    cost_s = CostSettings(**settings.get("cost", {}))
    anneal_s = AnnealSettings(**settings.get("anneal", {}))
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[0] < 2 or path.shape[1] not in (2, 3):
        raise InputError(f"{where}: the path needs at least 2 vertices of 2 or 3 coordinates")
    if not np.all(np.isfinite(path)):
        raise InputError(f"{where}: the path holds NaN or infinite coordinates")
    chord = float(np.linalg.norm(path[-1] - path[0]))
    if chord == 0.0:
        raise InputError(f"{where}: the path's first and last vertices coincide")
    count = curve_s.control_points
    drawn = None  # the drawn polygon as the initial control polygon, its longest edges split if too short
    if count is None:
        if len(path) > 2:
            count = max(len(path), curve_s.order)
            drawn = _split_longest_edges(path, count)
        else:
            count = curve_s.order if curve_s.knots == "bezier" else max(curve_s.order, 4)
        if curve_s.through and curve_s.knots == "clamped":
            count += 2 * len(curve_s.through)  # two more degrees of freedom per waypoint to pass it
    if curve_s.order > count:
        raise InputError(f"{where}: [curve] order {curve_s.order} is larger than the control-point count {count}")
    if drawn is not None and len(drawn) == count:
        control = drawn
    else:
        control = path if len(path) == count else _resample_polyline(path, count)
    try:
        knots = make_knots(
            list(curve_s.knots) if isinstance(curve_s.knots, tuple) else curve_s.knots, count, curve_s.order
        )
        BSplineCurve(np.asarray(control, dtype=float), curve_s.order, knots)  # validates the knots
    except InputError as exc:
        raise InputError(f"{where}: [curve] knots: {exc}") from None
    through = _through_points(curve_s.through, path.shape[1], where, through_label)
    if through is not None:  # the initial curve passes the waypoints (as far as count control points can)
        control = fit_through(*through_polyline(path, through), count, curve_s.order, knots)
    tangents = [
        _unit(getattr(curve_s, key), path.shape[1], f"{where}: [curve] {key}")
        for key in ("start_tangent", "end_tangent")
    ]
    if tangents[0] is not None and tangents[1] is not None and count < 4:
        raise InputError(f"{where}: both end tangents need at least 4 control points, got {count}")
    if any(t is not None for t in tangents) and count < 3:
        raise InputError(f"{where}: an end tangent needs at least 3 control points, got {count}")
    dims = {o.dim for o in obstacles}
    if dims and dims != {path.shape[1]}:
        raise InputError(
            f"{where}: a {path.shape[1]}D path with {'solid' if 3 in dims else 'planar'} obstacles: "
            f"{'solids need a 3D path [x, y, z]' if 3 in dims else 'a 3D path needs solid obstacles (a mesh)'}"
        )
    _check_ends(obstacles, path, where)
    control = onto_tangents(np.array(control, dtype=float), *tangents)
    curve = BSplineCurve(control, curve_s.order, knots)
    cost_s = curvature_bound(cost_s, settings.get("cost", {}), where)
    cost_s = resolve_clearance(cost_s, chord)  # t; with [cost] tube_diameter D: D/2 + tolerance
    anneal_s = dataclasses.replace(anneal_s, eps_max=resolve_length(anneal_s.eps_max, chord))
    through_tolerance = resolve_length(curve_s.through_tolerance, chord)
    if through is not None:
        _check_through(obstacles, through, float(cost_s.tolerance), through_tolerance, where, through_label)
    return Problem(
        tuple(obstacles),
        curve,
        cost_s,
        anneal_s,
        source,
        source_hash,
        config,
        units,
        tangents[0],
        tangents[1],
        curve_s.variable_knots,
        curve_s.knot_spacing,
        LimitsSettings(**settings.get("limits", {})),
        through=through,
        through_tolerance=through_tolerance,
        knots_given=curve_s.knots != "clamped",
        control_points_given=curve_s.control_points is not None,
    )


def _through_points(
    points: tuple[tuple[float, ...], ...], dim: int, where: str, label: str = "[curve] through"
) -> np.ndarray | None:
    """The ``[curve] through`` waypoints as a (w, dim) array, None when there are none."""
    if not points:
        return None
    for j, p in enumerate(points, start=1):
        if len(p) != dim:
            raise InputError(f"{where}: {label}: waypoint {j} {point_text(p)} has {len(p)} coordinates, the path {dim}")
    return np.array(points, dtype=float)


def _check_through(
    obstacles: Sequence[Obstacle], through: np.ndarray, t: float, r: float, where: str, label: str = "[curve] through"
) -> None:
    """Refuse a waypoint inside an obstacle, or so near one that no point within ``r`` of it (the
    through tolerance) keeps the clearance ``t``: the curve could never pass it feasibly."""
    for j, w in enumerate(through, start=1):
        distance, index = obstacle_distance(w, obstacles)
        if distance >= t - r and distance > 0.0:
            continue
        o = obstacles[index]
        name = o.source.removeprefix(f"{where}: ") or o.layer or f"obstacle {index + 1}"
        head = f"{where}: {label}: waypoint {j} {point_text(w)}"
        if distance <= 0.0:
            raise InputError(f"{head} lies inside {name}; move it out")
        raise InputError(
            f"{head} lies {distance:.6g} from {name}: no curve within {r:.6g} of it keeps the clearance "
            f"{t:.6g}; move it at least {t - r:.6g} away, or raise [curve] through_tolerance"
        )


def _check_ends(obstacles: Sequence[Obstacle], path: np.ndarray, where: str) -> None:
    """Warn, before the run, of a path end strictly inside an obstacle: no curve through it can keep
    the tolerance. The run still goes on (issue 8: an infeasible problem writes the best curve found,
    marked infeasible, exit status 3), so the user gets the best curve and the reason up front."""
    for name, end in (("start", path[0]), ("end", path[-1])):
        for obstacle in obstacles:
            for piece in obstacle.pieces:
                if _strictly_inside(end, piece):
                    label = obstacle.source.removeprefix(f"{where}: ") or obstacle.layer or "an obstacle"
                    point = ", ".join(f"{x:.6g}" for x in end)
                    warnings.warn(
                        f"{where}: the path's {name} ({point}) lies inside {label}: "
                        f"no curve can keep the tolerance (the result will be infeasible); move the "
                        f"path's {name} out of it",
                        UserWarning,
                        stacklevel=3,
                    )
                    return


def _strictly_inside(point: np.ndarray, piece: np.ndarray) -> bool:
    """Is the point strictly inside the convex piece (a ccw polygon, or a polytope's vertices)?"""
    if piece.shape[1] == 2:
        edge = np.roll(piece, -1, axis=0) - piece
        rel = point[:2] - piece
        return bool(np.all(edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0] > 0))
    from splinesynth.geometry.obstacles import hull_triangles

    _, planes = hull_triangles(piece)
    return bool(np.all(planes[:, :3] @ point - planes[:, 3] < 0))


def _unit(direction: tuple[float, ...] | None, dim: int, name: str) -> np.ndarray | None:
    if direction is None:
        return None
    if len(direction) != dim:
        raise InputError(f"{name} has {len(direction)} coordinates, the path has {dim}")
    vector = np.array(direction, dtype=float)
    return vector / np.linalg.norm(vector)


def onto_tangents(control: np.ndarray, start: np.ndarray | None, end: np.ndarray | None) -> np.ndarray:
    """Move the second (last-but-one) control point onto the start (end) tangent ray, keeping its
    distance along the ray, at least a sixth of the chord, so the initial curve is G1 already."""
    chord = float(np.linalg.norm(control[-1] - control[0]))
    if start is not None:
        along = max(float(np.dot(control[1] - control[0], start)), chord / 6)
        control[1] = control[0] + along * start
    if end is not None:
        along = max(float(np.dot(control[-1] - control[-2], end)), chord / 6)
        control[-2] = control[-1] - along * end
    return control
