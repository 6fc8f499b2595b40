"""Mutated corpus drawings and random settings TOML: the readers raise only InputError.

The corpus (``shared/corpus/dxf`` beside the repository) is read, never copied; the tests skip when
it is absent. Mutations: byte flips, truncation, deleted or swapped group-code pairs, a duplicated
section. ``derandomize=True`` makes every run try the same inputs (CI is reproducible)."""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from splinesynth.errors import InputError
from splinesynth.io.dxf.read import read_drawing
from splinesynth.model.problem import make_problem
from splinesynth.model.settings import read_settings
from tests.fuzz.conftest import EXAMPLES, TALLY

pytestmark = pytest.mark.slow

CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "corpus" / "dxf"
FILES = sorted(CORPUS.glob("*.dxf")) if CORPUS.is_dir() else []
SMALL = [p for p in FILES if p.stat().st_size < 200_000]  # the large ones make an example slow
FUZZ = settings(
    max_examples=EXAMPLES, deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck)
)
WORK = Path(tempfile.mkdtemp(prefix="splinesynth-fuzz-"))


def only_input_errors(call, *args) -> None:
    """Run ``call``; InputError or success pass, anything else is counted as an escape and raised."""
    TALLY["tried"] += 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            call(*args)
        except InputError:
            pass
        except Exception:
            TALLY["escaped"] += 1
            raise


def pairs(data: bytes) -> list[bytes]:
    """The file as group-code/value line pairs (text DXF)."""
    lines = data.split(b"\n")
    return [b"\n".join(lines[i : i + 2]) for i in range(0, len(lines), 2)]


@st.composite
def mutated(draw) -> bytes:
    data = draw(st.sampled_from(SMALL)).read_bytes()  # read, never copied into the repository
    kind = draw(st.sampled_from(["flip", "truncate", "delete", "swap", "duplicate"]))
    if kind == "flip":
        buf = bytearray(data)
        for _ in range(draw(st.integers(1, 16))):
            buf[draw(st.integers(0, len(buf) - 1))] ^= 1 << draw(st.integers(0, 7))
        return bytes(buf)
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data)))]
    if data.startswith(b"AutoCAD Binary DXF"):
        return data[: draw(st.integers(0, len(data)))]
    items = pairs(data)
    i = draw(st.integers(0, len(items) - 1))
    if kind == "delete":
        del items[i : i + draw(st.integers(1, 4))]
    elif kind == "swap":
        j = draw(st.integers(0, len(items) - 1))
        items[i], items[j] = items[j], items[i]
    else:  # duplicate a whole section (from a SECTION pair to its ENDSEC)
        starts = [k for k, p in enumerate(items) if p.strip().endswith(b"SECTION")]
        if starts:
            a = draw(st.sampled_from(starts))
            b = next((k for k in range(a, len(items)) if items[k].strip().endswith(b"ENDSEC")), len(items) - 1)
            items[b + 1 : b + 1] = items[a : b + 1]
    return b"\n".join(items)


@pytest.mark.skipif(not SMALL, reason="no shared corpus beside the repository")
@FUZZ
@given(mutated())
def test_mutated_corpus_drawings_raise_only_input_errors(data):
    path = WORK / "fuzz.dxf"
    path.write_bytes(data)
    only_input_errors(read_drawing, path)


# --- settings -----------------------------------------------------------------------------------------

KEYS = {
    "curve": ["order", "control_points", "knots", "start_tangent", "end_tangent", "variable_knots", "knot_spacing"],
    "cost": ["K1", "K2", "K3", "K4", "K5", "tolerance", "samples", "inside", "curvature", "curvature_max"],
    "anneal": [
        "seed",
        "alpha",
        "eps_max",
        "eps_floor",
        "outer_max",
        "schedule",
        "acceptance",
        "stop_loops",
        "stop_rtol",
        "polish",
        "restarts",
        "guarantee",
    ],
    "limits": ["file_size", "entities", "vertices", "pieces", "time"],
}
NAMES = st.sampled_from([k for keys in KEYS.values() for k in keys] + ["x", "K0", "order "])


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


SCALARS = st.one_of(
    st.booleans(),
    st.integers(-3, 40),
    st.integers(),
    st.floats(),
    st.floats(-2, 2),
    st.sampled_from(["clamped", "bezier", "5%", "-1%", "x%", "depth", "bound", "hybrid", "%"]),
    st.text(max_size=8),
)
VALUES = st.one_of(SCALARS, st.lists(st.one_of(st.integers(-2, 12), st.floats(-1, 3), st.booleans()), max_size=14))


@st.composite
def settings_toml(draw) -> str:
    if draw(st.integers(0, 9)) == 0:  # now and then plain noise
        return draw(st.text(max_size=60))
    lines = []
    for section in draw(st.lists(st.sampled_from([*KEYS, "curves", "x"]), max_size=3, unique=True)):
        lines.append(f"[{section}]")
        names = KEYS.get(section, [])
        for key in draw(
            st.lists(st.one_of(st.sampled_from(names), NAMES) if names else NAMES, max_size=5, unique=True)
        ):
            lines.append(f"{key} = {toml_value(draw(VALUES))}")
    return "\n".join(lines) + "\n"


SQUARE = None


@FUZZ
@given(settings_toml())
def test_random_settings_raise_only_input_errors(text):
    from splinesynth.geometry.obstacles import Obstacle

    global SQUARE
    if SQUARE is None:
        SQUARE = (Obstacle.from_polygon([(4, -1), (8, -1), (8, 1.5), (4, 1.5)]),)
    path = WORK / "fuzz.toml"
    path.write_bytes(text.encode("utf-8", errors="replace"))  # lone surrogates become '?'

    def read_and_build(p):
        make_problem(SQUARE, [(0, 3), (12, 3)], read_settings(p), where=str(p))

    only_input_errors(read_and_build, path)


def test_the_reader_boundary_turns_any_failure_into_an_input_error(monkeypatch):
    """A failure no converter foresaw (here: deep in the geometry) still leaves read_drawing as an
    InputError naming the file and the exception type, the original chained for --debug."""
    import splinesynth.io.dxf.material as material

    monkeypatch.setattr(material, "material_regions", lambda *a: 1 / 0)
    source = Path(__file__).resolve().parents[2] / "data" / "paper" / "fig12.dxf"
    with pytest.raises(InputError, match=r"fig12.dxf: cannot read the drawing \(ZeroDivisionError") as info:
        read_drawing(source)
    assert isinstance(info.value.__cause__, ZeroDivisionError)
