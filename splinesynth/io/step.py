"""ISO 10303-21 (STEP Part 21) writer, AP214 (``AUTOMOTIVE_DESIGN``): the curve as
``B_SPLINE_CURVE_WITH_KNOTS`` (or the surface as ``B_SPLINE_SURFACE_WITH_KNOTS``) over
``CARTESIAN_POINT``\\ s, inside the product structure a CAD
system needs before it imports anything (PRODUCT -> PRODUCT_DEFINITION_FORMATION ->
PRODUCT_DEFINITION -> PRODUCT_DEFINITION_SHAPE -> SHAPE_DEFINITION_REPRESENTATION -> a shape
representation with a length-unit and uncertainty context). Readers import nothing, silently,
when a link is missing, so every instance is written here on purpose.

Layers, bottom up: :class:`Part21` numbers instances and encodes parameters (floats in ``repr``
digits, so they read back exactly); ``add_*`` functions write one group of entities each; a
:class:`ShapeKind` names the representation and item set for a kind of geometry (curves:
GEOMETRICALLY_BOUNDED_WIREFRAME_SHAPE_REPRESENTATION + GEOMETRIC_CURVE_SET; surfaces:
SHAPE_REPRESENTATION + GEOMETRIC_SET; everything else is shared).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.surface import BSplineSurface
from splinesynth.io.step_json import CURVE_NAME, SURFACE_NAME, curve_entity, is_surface_result, surface_entity

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

SCHEMA = "AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }"
# SI prefixes of length units (None: the metre itself) and conversion-based units in millimetres
SI_LENGTH = {"mm": "MILLI", "cm": "CENTI", "dm": "DECI", "m": None, "km": "KILO", "um": "MICRO", "nm": "NANO"}
CONVERTED_LENGTH = {
    "in": ("INCH", 25.4),
    "ft": ("FOOT", 304.8),
    "yd": ("YARD", 914.4),
    "mi": ("MILE", 1609344.0),
    "mil": ("MIL", 0.0254),
    "uin": ("MICROINCH", 2.54e-5),
    "A": ("ANGSTROM", 1e-7),
}
SI_FACTOR_MM = {None: 1e3, "MILLI": 1.0, "CENTI": 10.0, "DECI": 100.0, "KILO": 1e6, "MICRO": 1e-3, "NANO": 1e-6}
UNCERTAINTY_MM = 1e-7  # OpenCASCADE's Precision::Confusion


@dataclass(frozen=True)
class Ref:
    """A reference to an instance (``#12``)."""

    id: int

    def __str__(self) -> str:
        return f"#{self.id}"


@dataclass(frozen=True)
class Enum:
    """An enumeration or LOGICAL value (``.UNSPECIFIED.``, ``.T.``, ``.U.``)."""

    name: str


@dataclass(frozen=True)
class Typed:
    """A typed parameter (``LENGTH_MEASURE(1.E-07)``)."""

    type: str
    value: Any


UNSET, DERIVED = object(), object()  # ``$`` and ``*``


def logical(value: bool | None) -> Enum:
    """STEP LOGICAL of True / False / None (unknown)."""
    return Enum("U" if value is None else ("T" if value else "F"))


def real(value: float) -> str:
    """A Part 21 REAL with the shortest digits that read back to the same double."""
    if not math.isfinite(value):
        raise ExportError(f"cannot write {value} to STEP: only finite numbers are allowed")
    mantissa, _, exponent = repr(float(value)).partition("e")
    if "." not in mantissa:
        mantissa += "."
    return f"{mantissa}E{exponent}" if exponent else mantissa


def string(text: str) -> str:
    """A Part 21 string: quotes and backslashes doubled, anything outside printable ASCII as
    ``\\X2\\hhhh\\X0\\`` (or ``\\X4\\`` beyond the BMP)."""
    out = []
    for char in text:
        code = ord(char)
        if 0x20 <= code < 0x7F:
            out.append({"'": "''", "\\": "\\\\"}.get(char, char))
        elif code <= 0xFFFF:
            out.append(f"\\X2\\{code:04X}\\X0\\")
        else:
            out.append(f"\\X4\\{code:08X}\\X0\\")
    return "'" + "".join(out) + "'"


def encode(value: Any) -> str:
    """One parameter in Part 21 syntax."""
    if value is UNSET:
        return "$"
    if value is DERIVED:
        return "*"
    if isinstance(value, Ref):
        return str(value)
    if isinstance(value, Enum):
        return f".{value.name}."
    if isinstance(value, Typed):
        return f"{value.type}({encode(value.value)})"
    if isinstance(value, str):
        return string(value)
    if isinstance(value, bool):
        return encode(logical(value))
    if isinstance(value, (list, tuple)):
        return "(" + ",".join(encode(v) for v in value) + ")"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return real(float(value))
    raise ExportError(f"cannot write {value!r} to STEP")


class Part21:
    """The DATA section under construction: ``add`` numbers an instance and returns its Ref."""

    def __init__(self) -> None:
        self._lines: list[str] = []

    def add(self, entity: str, *params: Any) -> Ref:
        ref = Ref(len(self._lines) + 1)
        self._lines.append(f"{ref} = {entity}({','.join(encode(p) for p in params)});")
        return ref

    def add_complex(self, *parts: tuple[str, Sequence[Any]]) -> Ref:
        """A complex instance ``( A(..) B(..) )``; parts go in alphabetical order, as Part 21 wants."""
        ref = Ref(len(self._lines) + 1)
        body = " ".join(f"{name}({','.join(encode(p) for p in params)})" for name, params in sorted(parts))
        self._lines.append(f"{ref} = ( {body} );")
        return ref

    def __len__(self) -> int:
        return len(self._lines)

    def text(self, description: str, name: str, timestamp: str) -> str:
        """The whole exchange structure: header, data, end."""
        header = [
            f"FILE_DESCRIPTION(({string(description)}),'2;1');",
            f"FILE_NAME({string(name)},{string(timestamp)},(''),(''),"
            f"{string('splinesynth')},{string('splinesynth')},'');",
            f"FILE_SCHEMA(({string(SCHEMA)}));",
        ]
        return "\n".join(
            ["ISO-10303-21;", "HEADER;", *header, "ENDSEC;", "DATA;", *self._lines, "ENDSEC;", "END-ISO-10303-21;", ""]
        )


@dataclass(frozen=True)
class ShapeKind:
    """The shape representation and the geometric set its items go in, for one kind of geometry."""

    representation: str
    item_set: str


CURVES = ShapeKind("GEOMETRICALLY_BOUNDED_WIREFRAME_SHAPE_REPRESENTATION", "GEOMETRIC_CURVE_SET")
SURFACES = ShapeKind("SHAPE_REPRESENTATION", "GEOMETRIC_SET")


def length_unit(units: str) -> tuple[str | None, float, str | None]:
    """(SI prefix or None, millimetres per unit, conversion-based name or None) for a unit name;
    a drawing without units is written in millimetres."""
    if units in CONVERTED_LENGTH:
        name, mm = CONVERTED_LENGTH[units]
        return "MILLI", mm, name
    prefix = SI_LENGTH.get(units, "MILLI")
    return prefix, SI_FACTOR_MM[prefix], None


def add_context(p21: Part21, units: str) -> Ref:
    """GEOMETRIC_REPRESENTATION_CONTEXT(3) with the length, plane-angle and solid-angle units and
    a distance uncertainty (UNCERTAINTY_MM expressed in the length unit)."""
    prefix, mm_per_unit, converted = length_unit(units)
    si = p21.add_complex(
        ("LENGTH_UNIT", ()), ("NAMED_UNIT", (DERIVED,)), ("SI_UNIT", (Enum(prefix) if prefix else UNSET, Enum("METRE")))
    )
    length = si
    if converted is not None:
        measure = p21.add("LENGTH_MEASURE_WITH_UNIT", Typed("LENGTH_MEASURE", mm_per_unit), si)
        exponents = p21.add("DIMENSIONAL_EXPONENTS", 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        length = p21.add_complex(
            ("CONVERSION_BASED_UNIT", (converted, measure)), ("LENGTH_UNIT", ()), ("NAMED_UNIT", (exponents,))
        )
    angle = p21.add_complex(("NAMED_UNIT", (DERIVED,)), ("PLANE_ANGLE_UNIT", ()), ("SI_UNIT", (UNSET, Enum("RADIAN"))))
    solid = p21.add_complex(
        ("NAMED_UNIT", (DERIVED,)), ("SI_UNIT", (UNSET, Enum("STERADIAN"))), ("SOLID_ANGLE_UNIT", ())
    )
    uncertainty = p21.add(
        "UNCERTAINTY_MEASURE_WITH_UNIT",
        Typed("LENGTH_MEASURE", UNCERTAINTY_MM / mm_per_unit),
        length,
        "distance_accuracy_value",
        "confusion accuracy",
    )
    return p21.add_complex(
        ("GEOMETRIC_REPRESENTATION_CONTEXT", (3,)),
        ("GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT", ((uncertainty,),)),
        ("GLOBAL_UNIT_ASSIGNED_CONTEXT", ((length, angle, solid),)),
        ("REPRESENTATION_CONTEXT", ("3D", "splinesynth model space")),
    )


def _xyz(point: Sequence[float]) -> tuple[float, ...]:
    """A point in the 3D model space (planar curves lie in z = 0)."""
    return tuple(float(c) for c in point) + (0.0,) * (3 - len(point))


def add_placement(p21: Part21) -> Ref:
    """The identity AXIS2_PLACEMENT_3D: the representation's origin, which assemblies map."""
    return p21.add(
        "AXIS2_PLACEMENT_3D",
        "",
        p21.add("CARTESIAN_POINT", "", (0.0, 0.0, 0.0)),
        p21.add("DIRECTION", "", (0.0, 0.0, 1.0)),
        p21.add("DIRECTION", "", (1.0, 0.0, 0.0)),
    )


def add_curve(p21: Part21, curve: BSplineCurve, name: str = CURVE_NAME) -> Ref:
    """CARTESIAN_POINTs + B_SPLINE_CURVE_WITH_KNOTS, attributes checked by :func:`curve_entity`."""
    item = curve_entity(curve, name)
    points = [p21.add("CARTESIAN_POINT", "", _xyz(p)) for p in item["control_points_list"]]
    return p21.add(
        "B_SPLINE_CURVE_WITH_KNOTS",
        item["name"],
        item["degree"],
        points,
        Enum(item["curve_form"]),
        logical(item["closed_curve"]),
        logical(item["self_intersect"]),
        item["knot_multiplicities"],
        item["knots"],
        Enum(item["knot_spec"]),
    )


def add_surface(p21: Part21, surface: BSplineSurface, name: str = SURFACE_NAME) -> Ref:
    """CARTESIAN_POINTs (row by row along u) + B_SPLINE_SURFACE_WITH_KNOTS, attributes checked by
    :func:`surface_entity`."""
    item = surface_entity(surface, name)
    rows = [[p21.add("CARTESIAN_POINT", "", _xyz(p)) for p in row] for row in item["control_points_list"]]
    return p21.add(
        "B_SPLINE_SURFACE_WITH_KNOTS",
        item["name"],
        item["u_degree"],
        item["v_degree"],
        rows,
        Enum(item["surface_form"]),
        logical(item["u_closed"]),
        logical(item["v_closed"]),
        logical(item["self_intersect"]),
        item["u_multiplicities"],
        item["v_multiplicities"],
        item["u_knots"],
        item["v_knots"],
        Enum(item["knot_spec"]),
    )


def add_shape(p21: Part21, kind: ShapeKind, items: Sequence[Ref], context: Ref, name: str) -> Ref:
    """The shape representation holding the items (in one geometric set) and the placement."""
    item_set = p21.add(kind.item_set, "", list(items))
    return p21.add(kind.representation, name, [item_set, add_placement(p21)], context)


def add_product(p21: Part21, name: str, description: str, representation: Ref) -> Ref:
    """The AP214 product structure from APPLICATION_CONTEXT down to the
    SHAPE_DEFINITION_REPRESENTATION that links the product to its shape."""
    app = p21.add("APPLICATION_CONTEXT", "core data for automotive mechanical design processes")
    p21.add("APPLICATION_PROTOCOL_DEFINITION", "international standard", "automotive_design", 2000, app)
    product = p21.add("PRODUCT", name, name, description, [p21.add("PRODUCT_CONTEXT", "", app, "mechanical")])
    p21.add("PRODUCT_RELATED_PRODUCT_CATEGORY", "part", UNSET, [product])
    formation = p21.add("PRODUCT_DEFINITION_FORMATION", "", "", product)
    definition = p21.add(
        "PRODUCT_DEFINITION",
        "design",
        "",
        formation,
        p21.add("PRODUCT_DEFINITION_CONTEXT", "part definition", app, "design"),
    )
    shape = p21.add("PRODUCT_DEFINITION_SHAPE", "", "", definition)
    return p21.add("SHAPE_DEFINITION_REPRESENTATION", shape, representation)


def item_step(
    kind: ShapeKind,
    add_item: Callable[[Part21], Ref],
    *,
    name: str,
    units: str,
    description: str,
    timestamp: str | None,
) -> str:
    """A complete Part 21 file holding the one item ``add_item`` writes, as one product."""
    p21 = Part21()
    context = add_context(p21, units)
    shape = add_shape(p21, kind, [add_item(p21)], context, name)
    add_product(p21, name, description, shape)
    stamp = timestamp or datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S")
    return p21.text(description, name, stamp)


def curve_step(
    curve: BSplineCurve,
    *,
    name: str = CURVE_NAME,
    units: str = "mm",
    description: str = "B-spline curve",
    timestamp: str | None = None,
) -> str:
    """A complete Part 21 file holding one curve as one product."""
    return item_step(
        CURVES,
        lambda p21: add_curve(p21, curve, name),
        name=name,
        units=units,
        description=description,
        timestamp=timestamp,
    )


def surface_step(
    surface: BSplineSurface,
    *,
    name: str = SURFACE_NAME,
    units: str = "mm",
    description: str = "B-spline surface",
    timestamp: str | None = None,
) -> str:
    """A complete Part 21 file holding one surface (in a GEOMETRIC_SET) as one product."""
    return item_step(
        SURFACES,
        lambda p21: add_surface(p21, surface, name),
        name=name,
        units=units,
        description=description,
        timestamp=timestamp,
    )


def write_step(result: Result | SurfaceResult, path: Path) -> tuple[str, ...]:
    """Write the result's curve or surface as an AP214 STEP file whose length unit is the
    problem's (millimetres, inches, ...). STEP has no unitless length: a problem without units (an
    STL, a DXF without $INSUNITS) is written in millimetres, and the file's description and
    product say so, as the note returned does."""
    from splinesynth._version import __version__

    problem = result.problem
    source = Path(problem.source).stem if problem.source else "splinesynth"
    what = "surface" if is_surface_result(result) else "curve"
    known = problem.units in SI_LENGTH or problem.units in CONVERTED_LENGTH
    units = problem.units if known else "mm"
    description = (
        f"B-spline {what} synthesized by splinesynth {__version__} (seed {result.seed}, "
        f"clearance {result.clearance:.6g} {units})"
        + ("" if known else f"; the input has no units ({problem.units}): its lengths are written as millimetres")
    )
    if is_surface_result(result):
        text = surface_step(result.surface, name=f"{source}_{SURFACE_NAME}", units=units, description=description)
    else:
        text = curve_step(result.curve, name=f"{source}_{CURVE_NAME}", units=units, description=description)
    Path(path).write_text(text, encoding="ascii")
    return () if known else (f"drawing units '{problem.units}': STEP written in millimetres",)
