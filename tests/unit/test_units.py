"""Units as users spell them, lengths with a unit in the settings (checked against ezdxf's own
conversion table), the route a lone --start / --end gives, and the summary's number format."""

import pickle

import numpy as np
import pytest
from ezdxf.units import conversion_factor

from splinesynth import InputError
from splinesynth.io.dxf.read import INSUNITS, UNIT_CODES
from splinesynth.io.readers import route_polyline
from splinesynth.model.settings import ResolvedLength, parse_assignments, resolve_length, resolve_units
from splinesynth.model.summary import finite_or_none, number, tidy
from splinesynth.model.units import METRES, UNITLESS, canonical_unit, convert_length, split_length


@pytest.mark.parametrize(
    "spelling,name",
    [
        ("inch", "in"),
        ("Inches", "in"),
        ("in", "in"),
        ("millimetre", "mm"),
        ("millimeter", "mm"),
        ("MM", "mm"),
        ("metre", "m"),
        ("meters", "m"),
        ("feet", "ft"),
        ("µm", "um"),
        ("micron", "um"),
        ("centimetre", "cm"),
        ("yard", "yd"),
    ],
)
def test_usual_spellings_are_the_canonical_names(spelling, name):
    assert canonical_unit(spelling) == name


def test_the_canonical_names_are_those_of_insunits_and_the_dxf_writer_knows_them():
    assert set(METRES) | {UNITLESS} == set(INSUNITS.values())
    assert all(name in UNIT_CODES for name in METRES)
    assert canonical_unit("furlong") is None


EZDXF_UNITS = sorted(set(METRES) - {"mil", "uin"})  # ezdxf has no factor for these two


@pytest.mark.parametrize("source", EZDXF_UNITS)
@pytest.mark.parametrize("target", ["mm", "in", "m", "ft", "um", "yd"])
def test_conversion_matches_ezdxf(source, target):
    """ezdxf's table is rounded (25.400000000101603 mm per inch, a mile 4e-9 long): ours are exact."""
    expected = conversion_factor(UNIT_CODES[source], UNIT_CODES[target])
    assert convert_length(1.0, source, target, "x") == pytest.approx(expected, rel=1e-8)


def test_thousandths_and_millionths_of_an_inch():
    assert convert_length(1000.0, "mil", "in", "x") == pytest.approx(1.0, rel=1e-15)
    assert convert_length(1e6, "uin", "in", "x") == pytest.approx(1.0, rel=1e-15)
    assert convert_length(0.1, "in", "mm", "x") == pytest.approx(2.54, rel=1e-15)


def test_split_length_reads_a_number_and_a_unit_and_nothing_else():
    assert split_length("2.5mm") == (2.5, "mm")
    assert split_length(" 0.1 in ") == (0.1, "in")
    assert split_length("1e-3 m") == (1e-3, "m")
    assert split_length(".5inch") == (0.5, "in")
    for text in ("2.5%", "2.5", "mm", "2.5 furlongs", "2.5 mm mm"):
        assert split_length(text) is None


def test_tolerance_with_a_unit_is_converted_to_the_drawing_units():
    settings = parse_assignments(["cost.tolerance=0.1in", "anneal.eps_max=2 cm"])
    assert settings == {"cost": {"tolerance": "0.1in"}, "anneal": {"eps_max": "2 cm"}}
    resolved = resolve_units(settings, "mm", "part.dxf")
    assert resolved["cost"]["tolerance"] == pytest.approx(2.54, rel=1e-15)
    assert resolved["cost"]["tolerance"].given == "0.1in"
    assert resolved["anneal"]["eps_max"] == pytest.approx(20.0, rel=1e-15)
    assert resolve_units(parse_assignments(["cost.tolerance=0.25"]), "mm", "x") == {"cost": {"tolerance": 0.25}}


def test_a_unitless_drawing_refuses_a_tolerance_with_a_unit():
    with pytest.raises(InputError, match=r"part.dxf: \[cost\] tolerance = '2.5mm'.*unitless.*--units"):
        resolve_units(parse_assignments(["cost.tolerance=2.5mm"]), "unitless", "part.dxf")


@pytest.mark.parametrize(
    "value,message",
    [("3furlongs", "unknown unit in '3furlongs'"), ("-1mm", "must be >= 0"), ("mm", "must be a length")],
)
def test_bad_lengths_are_one_line_errors(value, message):
    with pytest.raises(InputError, match=message):
        parse_assignments([f"cost.tolerance={value}"])


def test_a_percentage_is_remembered_and_the_value_is_unchanged():
    tolerance = resolve_length("2.5%", 10.0)
    assert tolerance == 2.5 / 100.0 * 10.0 and tolerance.given == "2.5% of the chord"
    assert type(resolve_length(0.3, 10.0)) is float
    copy = pickle.loads(pickle.dumps(tolerance))
    assert copy == tolerance and copy.given == tolerance.given and repr(copy) == "0.25"
    assert isinstance(tolerance + 1, float) and not isinstance(tolerance + 1, ResolvedLength)


DRAWN = np.array([[0.0, 0.0], [5.0, 3.0], [10.0, 0.0]])


def test_route_from_the_drawing_the_settings_and_the_flags():
    assert np.array_equal(route_polyline(DRAWN, {}, "x"), DRAWN)
    both = route_polyline(DRAWN, {"start": (1.0, 1.0), "end": (9.0, 1.0)}, "x")
    assert np.array_equal(both, [[1.0, 1.0], [9.0, 1.0]])  # both ends: the straight line (as before)
    start = route_polyline(DRAWN, {"start": (-2.0, 1.0)}, "x")
    assert np.array_equal(start, [[-2.0, 1.0], [5.0, 3.0], [10.0, 0.0]])  # one end: the rest kept
    end = route_polyline(None, {"path": ((0.0, 0.0), (4.0, 4.0)), "end": (6.0, 0.0)}, "x")
    assert np.array_equal(end, [[0.0, 0.0], [6.0, 0.0]])
    assert np.array_equal(DRAWN, [[0.0, 0.0], [5.0, 3.0], [10.0, 0.0]])  # not modified in place


def test_a_lone_end_without_a_route_and_a_mixed_dimension_are_refused():
    with pytest.raises(InputError, match="part.stl: .*start .*alone needs a route.*give --end too"):
        route_polyline(None, {"start": (0.0, 0.0, 0.0)}, "part.stl")
    with pytest.raises(InputError, match="3D point on a 2D route"):
        route_polyline(DRAWN, {"end": (1.0, 2.0, 3.0)}, "x")


def test_rounding_noise_prints_as_zero():
    assert number(-0.0) == "0" and tidy(-0.0) == 0.0 and str(tidy(-0.0)) == "0.0"
    assert number(-6.57e-15, scale=23.7) == "0"
    assert number(-6.57e-15) == "-6.57e-15"  # without a scale nothing says it is noise
    assert number(2.00397, scale=23.7) == "2.00397" and number(1e-9, scale=1.0) == "1e-09"
    assert finite_or_none({"a": [float("inf"), 1.0], "b": float("nan")}) == {"a": [None, 1.0], "b": None}
