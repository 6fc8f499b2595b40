"""Input formats keyed by file extension (a registry, beside the writers'), and ``load_problem``:
a drawing or a mesh plus its settings, made into a curve or surface problem.

A scene reader is ``function(path, options, limits) -> Scene``: the obstacles, the path drawn in
the file (or None), its units and the name of the path layer (None for meshes, which have none).
Modules are imported only when their format is read.
"""

from __future__ import annotations

import hashlib
import importlib
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import InputError
from splinesynth.model.problem import make_problem
from splinesynth.model.settings import (
    LimitsSettings,
    merge_settings,
    parse_assignments,
    read_settings,
    resolve_units,
    validate_settings,
)

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.problem import Problem
    from splinesynth.model.surface_problem import SurfaceProblem


@dataclass(frozen=True)
class Scene:
    """What a reader found in a file: the obstacles, the path drawn (None if none), the units
    (None if unknown), the path layer (None for a mesh), notes the user should read, and what the
    file has instead of a path / of obstacles (appended to the refusal when either is missing);
    the waypoints drawn (``through``, in drawing order, None if none) and where they come from."""

    obstacles: tuple[Obstacle, ...]
    path: np.ndarray | None = None
    units: str | None = None
    path_layer: str | None = None
    notes: tuple[str, ...] = field(default=())
    path_hint: str = ""
    obstacle_hint: str = ""
    through: np.ndarray | None = None
    through_source: str = ""
    chord_tolerance: float | None = None  # the default flattening tolerance used (None: given, or none)


# extension -> "module:function"
READERS: dict[str, str] = {
    ".dxf": "splinesynth.io.dxf.read:read_scene",
    ".stl": "splinesynth.io.mesh:read_scene",
    ".obj": "splinesynth.io.mesh:read_scene",
    ".ply": "splinesynth.io.mesh:read_scene",
    ".off": "splinesynth.io.mesh:read_scene",
}
MESH_SUFFIXES = tuple(ext for ext, target in READERS.items() if target.startswith("splinesynth.io.mesh:"))


def reader_for(path: str | Path) -> Callable[..., Scene]:
    """The scene reader registered for a path's extension; a file with another extension is read
    as DXF (a drawing saved without its extension), whose reader then says if it is not one."""
    module, func = READERS.get(Path(path).suffix.lower(), READERS[".dxf"]).split(":")
    return getattr(importlib.import_module(module), func)


def read_scene(
    path: str | Path, options: Mapping[str, Any] | None = None, limits: LimitsSettings | None = None
) -> Scene:
    """The scene of a file, read by the reader its extension names."""
    return reader_for(path)(Path(path), dict(options or {}), limits or LimitsSettings())


def file_hash(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def route_polyline(
    drawn: np.ndarray | None, curve: Mapping[str, Any], where: str, path_layer: str | None = None
) -> np.ndarray | None:
    """The route's polyline: ``[curve] path``, else the straight line of ``[curve] start`` and
    ``end`` when both are given, else the PATH drawn in the file; a lone ``start`` or ``end``
    (``--start`` / ``--end``) replaces that end of the route and keeps the rest."""
    if "path" not in curve and "start" in curve and "end" in curve:
        if len(curve["start"]) != len(curve["end"]):
            raise InputError(f"{where}: [curve] start and end must both be 2D or both 3D points")
        return np.array([curve["start"], curve["end"]], dtype=float)
    route = np.array(curve["path"], dtype=float) if "path" in curve else drawn
    for key, index in (("start", 0), ("end", -1)):
        if key not in curve:
            continue
        if route is None:
            other = "end" if key == "start" else "start"
            raise InputError(
                f"{where}: [curve] {key} (--{key}) alone needs a route to take the {other} from: give --{other} too"
                + ("" if path_layer is None else f", or draw the path on layer {path_layer}")
            )
        if len(curve[key]) != route.shape[1]:
            raise InputError(f"{where}: [curve] {key} is a {len(curve[key])}D point on a {route.shape[1]}D route")
        route = np.array(route, dtype=float)
        route[index] = curve[key]
    return route


CHORD_SHARE_OF_T = 0.02  # the default chord tolerance is at most this x the tolerance t (else read again)


def load_problem(
    path: str | Path,
    config: str | Path | None = None,
    assignments: Sequence[str] = (),
    import_options: Mapping[str, Any] | None = None,
    **overrides: Mapping[str, Any],
) -> Problem | SurfaceProblem:
    """:func:`_load_problem`, read once more with a finer chord tolerance when the drawing's default
    (1e-4 of its diagonal) is more than CHORD_SHARE_OF_T x the tolerance t: curved outlines are
    flattened outward by up to the chord tolerance, and a circle of radius 1000 flattened by 0.28
    made ends 1.75 from it (t = 1.6) "lie 1.51 from obstacle 1": infeasible, where the chord keeps
    1.70. The first read's warnings are said only when it is kept (also when it fails). ``inspect``
    knows no t and shows the default reading."""
    kept = True
    try:
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            problem, chord = _load_problem(path, config, assignments, import_options, **overrides)
        t = float(getattr(problem.cost, "tolerance", 0.0))
        if chord is not None and t > 0 and chord > CHORD_SHARE_OF_T * t:
            kept = False
            finer = {**(import_options or {}), "chord_tolerance": CHORD_SHARE_OF_T * t}
            return load_problem(path, config, assignments, finer, **overrides)
        return problem
    finally:
        for w in said if kept else ():
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _load_problem(
    path: str | Path,
    config: str | Path | None = None,
    assignments: Sequence[str] = (),
    import_options: Mapping[str, Any] | None = None,
    **overrides: Mapping[str, Any],
) -> tuple[Problem | SurfaceProblem, float | None]:
    """(the problem, the default chord tolerance the drawing was read with, None if given). Read a drawing (DXF) or a mesh (STL, OBJ, PLY, OFF: solid obstacles) and its settings: the
    sidecar (``config``, else ``path`` with ``.toml`` beside it, if present), then ``overrides``
    by section (``cost={"K1": 100}``), then ``assignments`` (``"cost.K1=100"``). With a
    ``[surface]`` section the problem is a surface patch (a SurfaceProblem); else a curve whose
    path comes from ``[curve] path`` / ``start`` + ``end``, or the drawing's PATH (see
    ``route_polyline``). Lengths given with a unit (``tolerance = "2.5mm"``) are converted into
    the drawing's units."""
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
    if "keep_in" in settings.get("import", {}):  # a --keep-in-layer given wins
        options.setdefault("keep_in_layer", settings["import"]["keep_in"])
    curve = settings.get("curve", {})
    if options.get("keep_in_layer"):  # the keep-in is the region around the start, its frame round both ends
        for key, index in (("start", 0), ("end", -1)):
            if key in curve or "path" in curve:
                options[f"route_{key}"] = curve[key] if key in curve else curve["path"][index]
    scene = read_scene(path, options, limits)
    for note in scene.notes:
        warnings.warn(note, UserWarning, stacklevel=2)
    obstacles, drawn_path, units, path_layer = scene.obstacles, scene.path, scene.units, scene.path_layer
    common: dict[str, Any] = dict(  # provenance, the same for a curve and a surface problem
        source=str(path),
        source_hash=file_hash(path),
        config=str(sidecar) if layers[0:1] and sidecar.is_file() else None,
        units=units,
        where=str(path),
    )
    settings = resolve_units(settings, units or "unitless", str(path))  # "2.5mm" -> drawing units
    if "surface" not in settings:
        drawn_path = route_polyline(drawn_path, settings.get("curve", {}), str(path), path_layer)
    if scene.through is not None:  # the drawing's waypoints, in route order, unless [curve] through is set
        from splinesynth.io.dxf.waypoints import with_drawn

        given = settings
        settings = with_drawn(settings, scene.through, scene.through_source, drawn_path, str(path))
        if settings is not given:  # the drawn ones are used: messages name them as drawn
            common["through_label"] = f"the {scene.through_source} (in route order)"
    if drawn_path is None and "surface" not in settings:
        raise InputError(
            f"{path}: no path found ("
            + (
                "give [curve] start and end, or path, in the sidecar TOML)"
                if path_layer is None
                else f"an open polyline or LINE on layer {path_layer}, or [curve] start/end in the sidecar)"
            )
            + scene.path_hint
        )
    if not obstacles:
        what = "solid bodies" if path_layer is None else f"closed contours on layers other than {path_layer}"
        raise InputError(f"{path}: no obstacles found ({what})" + scene.obstacle_hint)
    if "surface" in settings:
        from splinesynth.model.surface_problem import make_surface_problem

        ignored = [f"[curve] {k}" for k in settings.get("curve", {})] + (
            ["[cost] samples (the patch uses [surface] samples_u, samples_v)"]
            if "samples" in settings.get("cost", {})
            else []
        )
        if ignored:
            warnings.warn(f"{path}: a surface problem ignores {', '.join(ignored)}", UserWarning, stacklevel=2)
        return make_surface_problem(obstacles, settings, **common), None
    assert drawn_path is not None  # a curve problem without a path was refused above
    return make_problem(obstacles, drawn_path, settings, **common), scene.chord_tolerance
