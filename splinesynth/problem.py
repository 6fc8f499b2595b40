"""A synthesis problem: obstacles + the initial spline + cost weights + schedule. This module is
the one home of defaults and of the TOML sidecar's validation (``[curve]``, ``[cost]``, ``[anneal]``)."""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .errors import InputError
from .geometry.bspline import BSplineCurve, make_knots
from .geometry.obstacles import Obstacle
from .limits import LimitsSettings
from .surface_settings import SurfaceSettings, check_surface_value

if TYPE_CHECKING:
    from .surface_problem import SurfaceProblem

INSIDE_MODES = ("constant", "depth")
CURVATURE_MODES = ("minimize", "bound")
SCHEDULES = ("hybrid", "geometric")


@dataclass(frozen=True)
class CurveSettings:
    """``[curve]``: order k, number of control points (None: the path's vertex count), knots
    (``"clamped"`` uniform, ``"bezier"``, or explicit values), and optional end tangent
    directions (G1 ends: the second and the last-but-one control point stay on those rays);
    variable_knots makes the interior knot values design variables (runs of equal knots move
    together), kept at least knot_spacing x the domain apart. ``start`` and ``end`` (the fixed
    ends) or ``path`` (the initial control polygon) give the path where the input has none (a
    mesh) and override the drawing's PATH where it has one."""

    order: int = 4
    control_points: int | None = None
    knots: str | tuple[float, ...] = "clamped"
    start_tangent: tuple[float, ...] | None = None
    end_tangent: tuple[float, ...] | None = None
    variable_knots: bool = False
    knot_spacing: float = 0.02
    start: tuple[float, ...] | None = None
    end: tuple[float, ...] | None = None
    path: tuple[tuple[float, ...], ...] | None = None


@dataclass(frozen=True)
class CostSettings:
    """``[cost]``: weights K1..K5 (PAPER section 3), the tolerance band t (a length, or ``"p%"`` of
    the chord), the sample count N, how a sample inside an obstacle is charged, and whether K5
    minimizes curvature or only charges curvature above ``curvature_max`` (``"bound"``)."""

    K1: float = 75.0
    K2: float = 30.0
    K3: float = 1.0
    K4: float = 1.0
    K5: float = 0.0
    tolerance: float | str = "2.5%"
    samples: int = 31
    inside: str = "depth"
    curvature: str = "minimize"
    curvature_max: float | None = None


@dataclass(frozen=True)
class AnnealSettings:
    """``[anneal]``: seed, cooling factor alpha, step limit eps_max (a length or ``"p%"`` of the
    chord), eps_floor (smallest step as a share of eps_max), outer_max loops, schedule
    (``"hybrid"`` or ``"geometric"``), melting acceptance target, and the stop rule (cost unchanged
    to stop_rtol for stop_loops outer loops); polish (a local search after the anneal that never
    raises the cost), restarts (independent anneals from derived seeds, the best kept) and
    guarantee (guard samples until the continuous curve keeps the tolerance, or infeasible)."""

    seed: int = 12345678
    alpha: float = 0.9
    eps_max: float | str = "5%"
    eps_floor: float = 1e-3
    outer_max: int = 100
    schedule: str = "hybrid"
    acceptance: float = 0.8
    stop_loops: int = 3
    stop_rtol: float = 1e-6
    polish: bool = True
    restarts: int = 4
    guarantee: bool = True


SECTIONS: dict[str, type] = {"curve": CurveSettings, "cost": CostSettings, "anneal": AnnealSettings,
                             "limits": LimitsSettings, "surface": SurfaceSettings}
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")  # read as solids (io/stl.py); anything else as DXF


@dataclass(frozen=True)
class Problem:
    """Everything a run needs. ``cost.tolerance`` and ``anneal.eps_max`` are resolved to lengths;
    start_tangent / end_tangent are unit vectors (the curve's direction at its ends) or None."""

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

    @property
    def chord(self) -> float:
        points = self.initial_curve.control_points
        return float(np.linalg.norm(points[-1] - points[0]))

    @property
    def dim(self) -> int:
        return self.initial_curve.dim

    def settings(self) -> dict[str, dict[str, Any]]:
        """The resolved settings as plain dicts, for reports and the STEP-like JSON."""
        curve = {"order": self.initial_curve.order, "control_points": self.initial_curve.n_control,
                 "knots": self.initial_curve.knots.tolist()}
        return {"curve": curve, "cost": dataclasses.asdict(self.cost),
                "anneal": dataclasses.asdict(self.anneal)}


def _field_types(cls: type) -> dict[str, str]:
    return {f.name: str(f.type) for f in dataclasses.fields(cls)}


def _check_value(section: str, key: str, value: Any, where: str) -> Any:
    """Type and range checks of one setting; returns the value normalized."""
    name = f"{where}: [{section}] {key}"

    def number(v: Any, *, positive: bool = False, allow_zero: bool = True) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{name} must be a number, got {v!r}")
        v = float(v)
        if not np.isfinite(v):
            raise InputError(f"{name} must be finite, got {v}")
        if v < 0 or (not allow_zero and v == 0) or (positive and v <= 0):
            raise InputError(f"{name} must be {'> 0' if positive or not allow_zero else '>= 0'}, got {v}")
        return v

    def integer(v: Any, lo: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"{name} must be an integer, got {v!r}")
        if v < lo:
            raise InputError(f"{name} must be >= {lo}, got {v}")
        return int(v)

    def boolean(v: Any) -> bool:
        if not isinstance(v, bool):
            raise InputError(f"{name} must be true or false, got {v!r}")
        return v

    def choice(v: Any, options: tuple[str, ...]) -> str:
        if v not in options:
            raise InputError(f"{name} must be one of {', '.join(options)}, got {v!r}")
        return v

    def below_one(v: Any, *, inclusive: bool = False) -> float:
        """A number in (0, 1), or (0, 1] when inclusive."""
        v = number(v, positive=True)
        if v > 1 or (v == 1 and not inclusive):
            raise InputError(f"{name} must be in (0, 1{']' if inclusive else ')'}, got {v}")
        return v

    def length_or_percent(v: Any, *, positive: bool) -> float | str:
        if isinstance(v, str):
            text = v.strip()
            if not text.endswith("%"):
                raise InputError(f"{name} must be a length or a percentage like '5%', got {v!r}")
            try:
                pct = float(text[:-1])
            except ValueError:
                raise InputError(f"{name} must be a length or a percentage like '5%', got {v!r}") from None
            number(pct, positive=positive)
            return text
        return number(v, positive=positive)

    if section == "curve":
        if key == "order":
            return integer(value, 2)
        if key == "control_points":
            return integer(value, 2)
        if key == "knots":
            if isinstance(value, str):
                return value
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
                raise InputError(f"{name} must be 'clamped', 'bezier' or a list of numbers, got {value!r}")
            return tuple(float(x) for x in value)
        if key == "variable_knots":
            return boolean(value)
        if key == "knot_spacing":
            v = number(value, positive=True)
            if v >= 0.5:
                raise InputError(f"{name} must be in (0, 0.5), got {v}")
            return v
        if key in ("start_tangent", "end_tangent"):
            if (not isinstance(value, (list, tuple)) or len(value) not in (2, 3) or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
                raise InputError(f"{name} must be a direction [dx, dy] or [dx, dy, dz], got {value!r}")
            vector = np.array(value, dtype=float)
            if not np.all(np.isfinite(vector)) or not np.any(vector):
                raise InputError(f"{name} must be a finite, nonzero direction, got {value!r}")
            return tuple(float(x) for x in value)
        if key in ("start", "end"):
            point = _point_list([value], name)[0]
            return point
        if key == "path":
            points = _point_list(value, name)
            if len(points) < 2:
                raise InputError(f"{name} needs at least 2 points, got {len(points)}")
            return tuple(points)
    if section == "surface":
        return check_surface_value(key, value, name)
    if section == "cost":
        if key in ("K1", "K2", "K3", "K4", "K5"):
            return number(value)
        if key == "tolerance":
            return length_or_percent(value, positive=False)
        if key == "samples":
            return integer(value, 3)
        if key == "inside":
            return choice(value, INSIDE_MODES)
        if key == "curvature":
            return choice(value, CURVATURE_MODES)
        if key == "curvature_max":
            return number(value, positive=True)
    if section == "limits":
        return number(value, positive=True) if key == "time" else integer(value, 1)
    if section == "anneal":
        if key in ("seed",):
            value = integer(value, 1)
            if value >= 2**31 - 1:
                raise InputError(f"{name} must be below 2^31 - 1, got {value}")
            return value
        if key in ("alpha", "acceptance"):
            return below_one(value)
        if key == "eps_max":
            return length_or_percent(value, positive=True)
        if key == "eps_floor":
            return below_one(value, inclusive=True)
        if key in ("outer_max", "stop_loops", "restarts"):
            return integer(value, 1)
        if key in ("polish", "guarantee"):
            return boolean(value)
        if key == "schedule":
            return choice(value, SCHEDULES)
        if key == "stop_rtol":
            return number(value)
    raise AssertionError(f"unchecked setting {section}.{key}")  # pragma: no cover


def _point_list(value: Any, name: str) -> list[tuple[float, ...]]:
    """A list of points of 2 or 3 finite coordinates (all alike), or InputError."""
    if not isinstance(value, (list, tuple)) or not all(isinstance(p, (list, tuple)) for p in value):
        raise InputError(f"{name} must be a point [x, y(, z)] (path: a list of them), got {value!r}")
    points = []
    for p in value:
        if len(p) not in (2, 3) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p):
            raise InputError(f"{name} must hold points of 2 or 3 numbers, got {p!r}")
        if not all(np.isfinite(p)):
            raise InputError(f"{name} holds NaN or infinite coordinates")
        points.append(tuple(float(x) for x in p))
    if len({len(p) for p in points}) > 1:
        raise InputError(f"{name} mixes 2D and 3D points")
    return points


def validate_settings(raw: Mapping[str, Any], where: str) -> dict[str, dict[str, Any]]:
    """Check sections and keys of a settings mapping (a parsed TOML file or overrides)."""
    out: dict[str, dict[str, Any]] = {}
    for section, values in raw.items():
        if section not in SECTIONS:
            raise InputError(f"{where}: unknown section [{section}]; valid sections: {', '.join(SECTIONS)}")
        if not isinstance(values, Mapping):
            raise InputError(f"{where}: [{section}] must be a table of settings, got {values!r}")
        valid = _field_types(SECTIONS[section])
        for key, value in values.items():
            if key not in valid:
                raise InputError(f"{where}: unknown key '{key}' in [{section}]; valid keys: {', '.join(valid)}")
            out.setdefault(section, {})[key] = _check_value(section, key, value, where)
    return out


def read_settings(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse and validate a TOML sidecar."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: config file not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return validate_settings(raw, str(path))


def parse_assignments(assignments: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["cost.K1=100", "anneal.schedule=geometric"]`` -> nested settings (values parsed as TOML)."""
    out: dict[str, dict[str, Any]] = {}
    for item in assignments:
        key, sep, text = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise InputError(f"--set {item!r}: expected section.key=value, e.g. cost.K1=100")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()  # a bare word such as geometric
        out.setdefault(section, {})[name] = value
    return validate_settings(out, "--set")


def merge_settings(*layers: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Later layers override earlier ones, key by key."""
    out: dict[str, dict[str, Any]] = {}
    for layer in layers:
        for section, values in layer.items():
            out.setdefault(section, {}).update(values)
    return out


def _resolve_length(value: float | str, chord: float) -> float:
    if isinstance(value, str):
        return float(value.rstrip("%")) / 100.0 * chord
    return float(value)


def _resample_polyline(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points spread evenly by arc length along a polyline, ends kept."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(targets, s, points[:, d]) for d in range(points.shape[1])])


def make_problem(obstacles: Sequence[Obstacle], path: np.ndarray | Sequence,
                 settings: Mapping[str, Mapping[str, Any]] | None = None, *,
                 source: str | None = None, source_hash: str | None = None,
                 config: str | None = None, units: str = "unitless", where: str = "problem") -> Problem:
    """Build a Problem from obstacles and a path polyline (its ends are fixed; with more than two
    vertices and no control-point count it is the initial control polygon)."""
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
    if count is None:
        count = len(path) if len(path) > 2 else (curve_s.order if curve_s.knots == "bezier" else max(curve_s.order, 4))
    if curve_s.order > count:
        raise InputError(f"{where}: [curve] order {curve_s.order} is larger than the control-point count {count}")
    control = path if len(path) == count else _resample_polyline(path, count)
    try:
        knots = make_knots(list(curve_s.knots) if isinstance(curve_s.knots, tuple) else curve_s.knots,
                           count, curve_s.order)
        BSplineCurve(np.asarray(control, dtype=float), curve_s.order, knots)  # validates the knots
    except InputError as exc:
        raise InputError(f"{where}: [curve] knots: {exc}") from None
    tangents = [_unit(getattr(curve_s, key), path.shape[1], f"{where}: [curve] {key}")
                for key in ("start_tangent", "end_tangent")]
    if tangents[0] is not None and tangents[1] is not None and count < 4:
        raise InputError(f"{where}: both end tangents need at least 4 control points, got {count}")
    if any(t is not None for t in tangents) and count < 3:
        raise InputError(f"{where}: an end tangent needs at least 3 control points, got {count}")
    _check_ends(obstacles, path, where)
    control = _onto_tangents(np.array(control, dtype=float), *tangents)
    curve = BSplineCurve(control, curve_s.order, knots)
    if cost_s.curvature == "bound" and cost_s.curvature_max is None:
        raise InputError(f"{where}: [cost] curvature = 'bound' needs curvature_max")
    if cost_s.curvature_max is not None and cost_s.curvature == "minimize" and "curvature" not in settings.get("cost", {}):
        cost_s = dataclasses.replace(cost_s, curvature="bound")
    cost_s = dataclasses.replace(cost_s, tolerance=_resolve_length(cost_s.tolerance, chord))
    anneal_s = dataclasses.replace(anneal_s, eps_max=_resolve_length(anneal_s.eps_max, chord))
    return Problem(tuple(obstacles), curve, cost_s, anneal_s, source, source_hash, config, units,
                   tangents[0], tangents[1], curve_s.variable_knots, curve_s.knot_spacing,
                   LimitsSettings(**settings.get("limits", {})))


def _check_ends(obstacles: Sequence[Obstacle], path: np.ndarray, where: str) -> None:
    """Warn, before the run, of a path end strictly inside an obstacle: no curve through it can keep
    the tolerance. The run still goes on (issue 8: an infeasible problem writes the best curve found,
    marked infeasible, exit status 3), so the user gets the best curve and the reason up front."""
    for name, end in (("start", path[0]), ("end", path[-1])):
        for obstacle in obstacles:
            if obstacle.dim != end.shape[0] and obstacle.dim == 3:
                continue
            for piece in obstacle.pieces:
                if _strictly_inside(end, piece):
                    label = obstacle.source.removeprefix(f"{where}: ") or obstacle.layer or "an obstacle"
                    point = ", ".join(f"{x:.6g}" for x in end)
                    warnings.warn(f"{where}: the path's {name} ({point}) lies inside {label}: "
                                  f"no curve can keep the tolerance (the result will be infeasible); move the "
                                  f"path's {name} out of it", UserWarning, stacklevel=3)
                    return


def _strictly_inside(point: np.ndarray, piece: np.ndarray) -> bool:
    """Is the point strictly inside the convex piece (a ccw polygon, or a polytope's vertices)?"""
    if piece.shape[1] == 2:
        edge = np.roll(piece, -1, axis=0) - piece
        rel = point[:2] - piece
        return bool(np.all(edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0] > 0))
    from .geometry.obstacles import hull_triangles
    _, planes = hull_triangles(piece)
    return bool(np.all(planes[:, :3] @ point - planes[:, 3] < 0))


def _unit(direction: tuple[float, ...] | None, dim: int, name: str) -> np.ndarray | None:
    if direction is None:
        return None
    if len(direction) != dim:
        raise InputError(f"{name} has {len(direction)} coordinates, the path has {dim}")
    vector = np.array(direction, dtype=float)
    return vector / np.linalg.norm(vector)


def _onto_tangents(control: np.ndarray, start: np.ndarray | None, end: np.ndarray | None) -> np.ndarray:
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


def file_hash(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_problem(path: str | Path, config: str | Path | None = None,
                 assignments: Sequence[str] = (), import_options: Mapping[str, Any] | None = None,
                 **overrides: Mapping[str, Any]) -> "Problem | SurfaceProblem":
    """Read a drawing (DXF) or a mesh (STL, OBJ, PLY, OFF: solid obstacles) and its settings: the
    sidecar (``config``, else ``path`` with ``.toml`` beside it, if present), then ``overrides``
    by section (``cost={"K1": 100}``), then ``assignments`` (``"cost.K1=100"``). With a
    ``[surface]`` section the problem is a surface patch (a SurfaceProblem); else a curve whose
    path comes from ``[curve] path`` / ``start`` + ``end``, or the drawing's PATH."""
    path = Path(path)
    sidecar = Path(config) if config is not None else path.with_suffix(".toml")
    layers = []
    if config is not None or sidecar.is_file():
        layers.append(read_settings(sidecar))
    layers.append(validate_settings(overrides, "overrides"))
    layers.append(parse_assignments(assignments))
    settings = merge_settings(*layers)
    limits = LimitsSettings(**settings.get("limits", {}))  # known before the drawing is read
    options = dict(import_options or {})
    if path.suffix.lower() in MESH_SUFFIXES:
        from .io.stl import read_solids
        solids = read_solids(path, limits=limits, **{k: options[k] for k in ("threshold",) if k in options})
        for note in solids.notes:
            warnings.warn(note, UserWarning, stacklevel=2)
        obstacles, drawn_path, path_layer = solids.obstacles, None, None
        units = options.get("units") or solids.units  # a mesh has no units of its own: --units names them
    else:
        from .io.dxf import read_drawing
        drawing = read_drawing(path, **options, limits=limits)
        obstacles, drawn_path, units, path_layer = drawing.obstacles, drawing.path, drawing.units, drawing.path_layer
    common = dict(source=str(path), source_hash=file_hash(path),
                  config=str(sidecar) if layers[0:1] and sidecar.is_file() else None, units=units, where=str(path))
    curve = settings.get("curve", {})
    if "path" in curve:
        drawn_path = np.array(curve["path"], dtype=float)
    elif "start" in curve or "end" in curve:
        if "start" not in curve or "end" not in curve:
            raise InputError(f"{path}: [curve] needs both start and end (or a path)")
        drawn_path = np.array([curve["start"], curve["end"]], dtype=float)
    if drawn_path is None and "surface" not in settings:
        raise InputError(f"{path}: no path found ("
                         + ("give [curve] start and end, or path, in the sidecar TOML)" if path_layer is None else
                            f"an open polyline or LINE on layer {path_layer}, or [curve] start/end in the sidecar)"))
    if not obstacles:
        what = "solid bodies" if path_layer is None else f"closed contours on layers other than {path_layer}"
        raise InputError(f"{path}: no obstacles found ({what})")
    if "surface" in settings:
        from .surface_problem import make_surface_problem
        return make_surface_problem(obstacles, settings, **common)
    if obstacles[0].dim == 3 and drawn_path.shape[1] != 3:
        raise InputError(f"{path}: the path around solid obstacles needs 3D points [x, y, z]")
    return make_problem(obstacles, drawn_path, settings, **common)
