"""The settings of a run: the dataclasses that are the one home of the defaults (``[curve]``,
``[cost]``, ``[anneal]``, ``[limits]``, ``[surface]``, ``[import]``), and the TOML sidecar's and ``--set``'s
validation and merging. ``problem.py`` turns validated settings into a Problem."""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from splinesynth.errors import InputError
from splinesynth.model.setting_values import knot_spec, point_list
from splinesynth.model.surface_settings import SurfaceSettings, check_surface_value
from splinesynth.model.units import convert_length, known_units, looks_like_length, split_length


@dataclass(frozen=True)
class LimitsSettings:
    """``[limits]``: file_size (bytes of a drawing), entities (DXF entities read, block references
    expanded), vertices (of all flattened obstacle contours), pieces (convex pieces of all
    obstacles), time (seconds per run; checked between restarts and guard rounds)."""

    file_size: int = 64 * 2**20
    entities: int = 100_000
    vertices: int = 20_000
    pieces: int = 10_000
    time: float = 600.0


# the command-line option of each limit, named in its error
LIMIT_OPTIONS = {
    "file_size": "--max-file-size",
    "entities": "--max-entities",
    "vertices": "--max-vertices",
    "pieces": "--max-pieces",
    "time": "--time-limit",
}


def check(limits: LimitsSettings, name: str, count: float, where: str, what: str) -> None:
    """InputError when ``count`` exceeds the limit ``name``; the message says how to raise it."""
    limit = getattr(limits, name)
    if count > limit:
        raise InputError(
            f"{where}: {what} ({count:g}) exceed the limit [limits] {name} = {limit:g}; "
            f"raise it with {LIMIT_OPTIONS[name]} N or --set limits.{name}=N"
        )


INSIDE_MODES = ("constant", "depth")
SCALES = ("chord", "paper")  # [cost] scale: lengths over the chord (unit-free), or the paper's raw terms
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
    mesh) and override the drawing's PATH where it has one. ``through``: waypoints the curve must
    pass, in order from start to end, within ``through_tolerance`` (a length, a length with a unit,
    or ``"p%"`` of the chord; default 0.1 %: on the point at any drawing scale, while the search,
    which measures the curve by its N samples, still sees the band)."""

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
    through: tuple[tuple[float, ...], ...] = ()
    through_tolerance: float | str = "0.1%"


@dataclass(frozen=True)
class CostSettings:
    """``[cost]``: weights K1..K5 (PAPER section 3), the tolerance band t (a length in drawing
    units, a length with a unit such as ``"2.5mm"`` or ``"0.1in"``, or ``"p%"`` of the chord), the
    sample count N, how a sample inside an obstacle is charged, and whether K5 minimizes curvature
    or only curvature above ``curvature_max`` (``"bound"``; ``min_bend_radius`` r is the same bound
    as curvature_max = 1/r). ``scale``: ``"chord"`` measures every length over the chord, so the
    same drawing in mm or inch gives the same curve; ``"paper"`` takes the paper's raw terms.
    ``tube_diameter`` D (a length, or with a unit like ``"6mm"``): the curve is the centreline of a
    tube, so the clearance kept is t = D/2 + tolerance (``resolve_clearance``)."""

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
    min_bend_radius: float | None = None
    scale: str = "chord"
    tube_diameter: float | str | None = None


@dataclass(frozen=True)
class AnnealSettings:
    """``[anneal]``: seed, cooling factor alpha, step limit eps_max (a length or ``"p%"`` of the
    chord), eps_floor (smallest step as a share of eps_max), outer_max loops, schedule
    (``"hybrid"`` or ``"geometric"``), melting acceptance target, and the stop rule (cost unchanged
    to stop_rtol for stop_loops outer loops); polish (a local search after the anneal that never
    raises the cost), restarts (independent anneals from derived seeds, the best kept) and
    guarantee (guard samples until the continuous curve keeps the tolerance, or infeasible);
    routes: how many route classes between the ends (pipeline/routes.py) get their own refinement
    (a simplex, an anneal where it falls short) and come back as alternatives (0: anneal from the
    drawn path or the chord only)."""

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
    routes: int = 3


@dataclass(frozen=True)
class ImportSettings:
    """``[import]``: how a drawing is read. keep_in: the layer whose outline the curve must stay
    inside (``--keep-in-layer``, which wins over it)."""

    keep_in: str | None = None


SECTIONS: dict[str, type] = {
    "curve": CurveSettings,
    "cost": CostSettings,
    "anneal": AnnealSettings,
    "limits": LimitsSettings,
    "surface": SurfaceSettings,
    "import": ImportSettings,
}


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
        if isinstance(v, ResolvedLength):
            return v
        if isinstance(v, str) and looks_like_length(v):  # "2.5mm": converted once the drawing's units are known
            given = split_length(v)
            if given is None:
                raise InputError(f"{name}: unknown unit in {v!r}; known: {known_units()}")
            number(given[0], positive=positive)
            return v.strip()
        if isinstance(v, str):
            text = v.strip()
            if not text.endswith("%"):
                raise InputError(f"{name} must be a length or a percentage like '5%' (or '2.5mm': a unit), got {v!r}")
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
            return knot_spec(value, name)
        if key == "variable_knots":
            return boolean(value)
        if key == "knot_spacing":
            v = number(value, positive=True)
            if v >= 0.5:
                raise InputError(f"{name} must be in (0, 0.5), got {v}")
            return v
        if key in ("start_tangent", "end_tangent"):
            if (
                not isinstance(value, (list, tuple))
                or len(value) not in (2, 3)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
            ):
                raise InputError(f"{name} must be a direction [dx, dy] or [dx, dy, dz], got {value!r}")
            vector = np.array(value, dtype=float)
            if not np.all(np.isfinite(vector)) or not np.any(vector):
                raise InputError(f"{name} must be a finite, nonzero direction, got {value!r}")
            return tuple(float(x) for x in value)
        if key in ("start", "end"):
            return point_list([value], name)[0]
        if key == "path":
            points = point_list(value, name)
            if len(points) < 2:
                raise InputError(f"{name} needs at least 2 points, got {len(points)}")
            return tuple(points)
        if key == "through":  # [[x, y], ...]; one point alone [x, y] is taken as a list of one
            one = isinstance(value, (list, tuple)) and bool(value) and not isinstance(value[0], (list, tuple))
            return tuple(point_list([value] if one else value, name))
        if key == "through_tolerance":
            return length_or_percent(value, positive=True)
    if section == "surface":
        return check_surface_value(key, value, name)
    if section == "cost":
        if key in ("K1", "K2", "K3", "K4", "K5"):
            return number(value)
        if key == "tolerance":
            return length_or_percent(value, positive=False)
        if key == "tube_diameter":
            if isinstance(value, str) and value.strip().endswith("%"):
                raise InputError(f"{name} must be a length (a number, or with a unit like '6mm'), got {value!r}")
            return length_or_percent(value, positive=True)
        if key == "samples":
            return integer(value, 3)
        if key == "inside":
            return choice(value, INSIDE_MODES)
        if key == "curvature":
            return choice(value, CURVATURE_MODES)
        if key in ("curvature_max", "min_bend_radius"):
            return number(value, positive=True)
        if key == "scale":
            return choice(value, SCALES)
    if section == "limits":
        return number(value, positive=True) if key == "time" else integer(value, 1)
    if section == "import" and key == "keep_in":
        if not isinstance(value, str) or not value.strip():
            raise InputError(f"{name} must be a layer name, got {value!r}")
        return value.strip()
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
        if key == "routes":
            return integer(value, 0)
        if key in ("polish", "guarantee"):
            return boolean(value)
        if key == "schedule":
            return choice(value, SCHEDULES)
        if key == "stop_rtol":
            return number(value)
    raise AssertionError(f"unchecked setting {section}.{key}")  # pragma: no cover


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


class ResolvedLength(float):
    """A length setting resolved to a number that remembers how it was given (``"2.5% of the
    chord"``, ``"0.1in"``), so a summary can say so; in every other respect a float."""

    given: str

    def __new__(cls, value: float, given: str) -> ResolvedLength:
        self = super().__new__(cls, value)
        self.given = given
        return self

    def __reduce__(self) -> tuple[type, tuple[float, str]]:
        return ResolvedLength, (float(self), self.given)

    __repr__ = float.__repr__


UNIT_LENGTHS = (  # the length settings that may carry a unit
    ("cost", "tolerance"),
    ("cost", "tube_diameter"),
    ("anneal", "eps_max"),
    ("curve", "through_tolerance"),
)


def resolve_units(settings: Mapping[str, Mapping[str, Any]], units: str, where: str) -> dict[str, dict[str, Any]]:
    """The settings with each length given with a unit (``[cost] tolerance = "2.5mm"``) converted
    into ``units``, the drawing's (an InputError for a unitless drawing: the scale is unknown)."""
    out = {section: dict(values) for section, values in settings.items()}
    for section, key in UNIT_LENGTHS:
        value = out.get(section, {}).get(key)
        given = split_length(value) if isinstance(value, str) else None
        if isinstance(value, str) and given is not None:
            converted = convert_length(*given, units, f"{where}: [{section}] {key} = {value!r}")
            out[section][key] = ResolvedLength(converted, value)
    return out


def resolve_length(value: float | str, chord: float) -> float:
    """A length setting: a number, or a percentage of the chord (remembered in a ResolvedLength)."""
    if isinstance(value, str):
        if split_length(value) is not None:
            raise InputError(f"a length with a unit ({value!r}) needs the drawing's units: resolve_units first")
        return ResolvedLength(float(value.rstrip("%")) / 100.0 * chord, f"{value} of the chord")
    return value if isinstance(value, ResolvedLength) else float(value)


def resolve_clearance(cost: CostSettings, chord: float) -> CostSettings:
    """``[cost]`` with its lengths resolved: without a tube, tolerance is the clearance t kept from
    the obstacles; with ``tube_diameter`` D the curve is a tube's centreline, so t = D/2 + tolerance
    (the tube's wall keeps the tolerance), and tolerance becomes that t, remembering how it was made."""
    clearance = resolve_length(cost.tolerance, chord)
    if cost.tube_diameter is None:
        return dataclasses.replace(cost, tolerance=clearance)
    diameter = resolve_length(cost.tube_diameter, chord)
    how = f" ({clearance.given})" if isinstance(clearance, ResolvedLength) else ""
    given = f"tube_diameter/2 + [cost] tolerance = {diameter / 2:.6g} + {clearance:.6g}{how}"
    return dataclasses.replace(
        cost, tolerance=ResolvedLength(diameter / 2 + clearance, given), tube_diameter=float(diameter)
    )


def curvature_bound(cost: CostSettings, given: Mapping[str, Any], where: str) -> CostSettings:
    """The ``[cost]`` curvature settings made consistent: ``min_bend_radius`` r becomes
    curvature_max = 1/r (both given: they must agree), and a bound given is a bound (curvature =
    "bound" unless the user set curvature explicitly); "bound" without a bound is refused."""
    if cost.min_bend_radius is not None:
        bound = 1.0 / cost.min_bend_radius
        if cost.curvature_max is not None and not np.isclose(cost.curvature_max, bound, rtol=1e-12):
            raise InputError(
                f"{where}: [cost] min_bend_radius {cost.min_bend_radius:g} and curvature_max "
                f"{cost.curvature_max:g} disagree (min_bend_radius = 1 / curvature_max); give one"
            )
        cost = dataclasses.replace(cost, curvature_max=bound)
    if cost.curvature == "bound" and cost.curvature_max is None:
        raise InputError(f"{where}: [cost] curvature = 'bound' needs curvature_max (or min_bend_radius)")
    if cost.curvature_max is not None and cost.curvature == "minimize" and "curvature" not in given:
        cost = dataclasses.replace(cost, curvature="bound")
    return cost
