"""The options several commands share: the import options (``--path-layer``, ``--units``, ...) of
``synth``, ``inspect`` and ``batch``, and the limit options (``--max-*``, ``--time-limit``)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from splinesynth.io.dxf.read import INSUNITS
from splinesynth.model.settings import LIMIT_OPTIONS, LimitsSettings, parse_assignments, validate_settings
from splinesynth.model.units import UNITLESS, canonical_unit, known_units

LIMIT_KINDS = {
    "file_size": (int, "BYTES"),
    "entities": (int, "N"),
    "vertices": (int, "N"),
    "pieces": (int, "N"),
    "time": (float, "S"),
}


def _layer_patterns(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def unit_name(text: str) -> str:
    """``--units``: a unit as users spell it (``inch``, ``inches``, ``millimetre``, ``mm``, ``metre``)
    normalized to its canonical name (``in``, ``mm``, ``m``: the names of DXF's $INSUNITS)."""
    unit = canonical_unit(text)
    if unit is None or unit == UNITLESS or unit not in INSUNITS.values():
        raise argparse.ArgumentTypeError(f"unknown unit {text!r}; known: {known_units()}")
    return unit


def point(text: str) -> tuple[float, ...]:
    """``--start`` / ``--end``: ``X,Y`` or ``X,Y,Z`` (finite numbers; spaces allowed)."""
    parts = [p.strip() for p in text.replace(";", ",").split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z, got {text!r}") from None
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,Z of finite numbers, got {text!r}")
    return values


def add_route_options(parser: argparse.ArgumentParser) -> None:
    """``--start`` / ``--end``: the route's fixed ends, for drawings and meshes alike."""
    group = parser.add_argument_group(
        "route",
        "the curve's fixed ends in drawing units, over the drawn PATH and [curve] start / end: both\n"
        "together give the straight line between them as the initial curve; one alone moves that end\n"
        "of the PATH (or [curve] path) and keeps the rest. Write --start=-5,3 when X is negative.",
    )
    for end in ("start", "end"):
        group.add_argument(
            f"--{end}", type=point, metavar="X,Y[,Z]", help=f"the {end} point (same as --set 'curve.{end}=[X, Y]')"
        )
    group.add_argument(
        "--tolerance",
        metavar="LENGTH",
        help="the clearance the curve keeps from every obstacle: a length in drawing units, with a unit "
        "(2.5mm, 0.1in) or a share of the chord (2.5%%); same as --set cost.tolerance=LENGTH",
    )
    group.add_argument(
        "--tube-diameter",
        metavar="LENGTH",
        help="the curve is a tube's centreline: it keeps D/2 + the tolerance (same as --set cost.tube_diameter=LENGTH)",
    )


def route_assignments(args: argparse.Namespace) -> list[str]:
    """--start / --end / --tolerance / --tube-diameter as settings (``curve.start=[x, y]``,
    ``cost.tolerance=2.5mm``; they override --set and the sidecar)."""
    out = []
    for end in ("start", "end"):
        value = getattr(args, end, None)
        if value is not None:
            out.append(f"curve.{end}=[{', '.join(repr(v) for v in value)}]")
    for flag, key in (("tolerance", "tolerance"), ("tube_diameter", "tube_diameter")):
        value = getattr(args, flag, None)
        if value is not None:
            out.append(f"cost.{key}={value}")
    return out


def add_import_options(parser: argparse.ArgumentParser) -> None:
    """The options that steer the DXF import (for ``synth``, ``inspect`` and ``batch``)."""
    group = parser.add_argument_group("DXF import")
    group.add_argument("--path-layer", metavar="NAME", help="layer holding the path polyline (default PATH)")
    group.add_argument(
        "--obstacle-layers",
        metavar="GLOBS",
        action="append",
        type=_layer_patterns,
        help="layers whose contours are obstacles: comma-separated glob patterns, "
        "case-insensitive, repeatable (default: every layer but the path layer)",
    )
    group.add_argument(
        "--units",
        type=unit_name,
        metavar="UNIT",
        help="convert the drawing to these units (from its $INSUNITS; a unitless drawing or a mesh is taken "
        f"as being in them): {', '.join(sorted(set(INSUNITS.values()) - {UNITLESS}))}, also spelled e.g. inch, "
        "inches, millimetre, millimeter, metre, micron",
    )
    group.add_argument(
        "--gap-tolerance",
        type=float,
        metavar="LENGTH",
        help="join LINE/ARC/open-polyline ends closer than this (default 1e-5 of the drawing size)",
    )
    group.add_argument(
        "--chord-tolerance",
        type=float,
        metavar="LENGTH",
        help="largest distance of a flattened curve from the true one; the polygon always "
        "contains the curve (default 1e-4 of the drawing size)",
    )
    group.add_argument(
        "--separate-layers",
        action="store_true",
        help="find holes and union overlaps per layer, not over all obstacle layers",
    )
    group.add_argument(
        "--keep-in-layer",
        metavar="NAME",
        help="the curve must stay inside the outline drawn on this layer (a housing, a panel); its "
        "cut-outs are obstacles (same as [import] keep_in)",
    )
    group.add_argument(
        "--accept-damaged",
        action="store_true",
        help="read a damaged DXF even when the repair lost numbers (coordinates may be wrong), leaving out "
        "unreadable entities and ones with coordinates that are not finite or beyond +-1e12 (otherwise these "
        "refuse the drawing)",
    )
    mesh = parser.add_argument_group("mesh import (STL, OBJ, PLY, OFF)")
    mesh.add_argument(
        "--coacd-threshold",
        type=float,
        metavar="X",
        help="CoACD concavity threshold for nonconvex bodies (default 0.05; smaller: more pieces)",
    )


def import_options(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments for the readers from parsed options (only the ones given)."""
    out: dict[str, Any] = {}
    if getattr(args, "path_layer", None):
        out["path_layer"] = args.path_layer
    if getattr(args, "obstacle_layers", None):
        out["obstacle_layers"] = tuple(p for group in args.obstacle_layers for p in group)
    for name in ("units", "gap_tolerance", "chord_tolerance"):
        if getattr(args, name, None) is not None:
            out[name] = getattr(args, name)
    if getattr(args, "separate_layers", False):
        out["separate_layers"] = True
    if getattr(args, "keep_in_layer", None):
        out["keep_in_layer"] = args.keep_in_layer
    if getattr(args, "accept_damaged", False):
        out["accept_damaged"] = True
    if getattr(args, "coacd_threshold", None) is not None:
        out["threshold"] = args.coacd_threshold
    return out


def add_limit_options(parser: argparse.ArgumentParser, what: str) -> None:
    """The --max-* / --time-limit options of a command (``what``: what happens beyond a limit)."""
    group = parser.add_argument_group(f"limits (also [limits] in the settings): {what}")
    for key, option in LIMIT_OPTIONS.items():
        kind, metavar = LIMIT_KINDS[key]
        group.add_argument(
            option,
            dest=f"limit_{key}",
            type=kind,
            metavar=metavar,
            help=f"[limits] {key} (default {getattr(LimitsSettings, key)})",
        )


def limit_assignments(args: argparse.Namespace) -> list[str]:
    """The --max-* / --time-limit options given, as ``limits.KEY=VALUE`` settings, each checked
    first under its option's name (so an error says --max-pieces, not --set)."""
    given = {
        key: getattr(args, f"limit_{key}") for key in LIMIT_OPTIONS if getattr(args, f"limit_{key}", None) is not None
    }
    for key, value in given.items():
        validate_settings({"limits": {key: value}}, LIMIT_OPTIONS[key])
    return [f"limits.{key}={value!r}" for key, value in given.items()]


def limits_from(args: argparse.Namespace) -> LimitsSettings:
    """The limits a command's options ask for (the defaults for the others), validated."""
    return LimitsSettings(**parse_assignments(limit_assignments(args)).get("limits", {}))
