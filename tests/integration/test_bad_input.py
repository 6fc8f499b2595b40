"""Every bad input through the real CLI: exit status 2, one error line naming the file and the
problem, no traceback, no output file. Each test here backs a row of the README's table
"Bad input and what you see"."""

import os
import re
import subprocess
import sys
from pathlib import Path

import ezdxf
import numpy as np
import pytest

from splinesynth.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
FIG05 = ROOT / "data" / "paper" / "fig05.dxf"
BOX = [(4, -1), (8, -1), (8, 1.5), (4, 1.5)]
QUICK = ["--no-rrd", "--set", "anneal.restarts=1", "--set", "anneal.outer_max=5"]


def drawing(path: Path, obstacles=(BOX,), route=((0, 0), (12, 0)), closed=True) -> Path:
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    for outline in obstacles:
        msp.add_lwpolyline(outline, close=closed, dxfattribs={"layer": "OBST"})
    if route is not None:
        msp.add_lwpolyline(route, dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def refused(capsys, tmp_path, source: Path, *problem: str, extra=(), named: str | None = None) -> str:
    """Run synth on ``source``: status 2, one error line holding the file name (``named``, default
    the source's) and ``problem``, no traceback, nothing written."""
    out = tmp_path / "out" / "curve.dxf"
    assert main(["synth", str(source), "-o", str(out), *QUICK, *extra]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("splinesynth: error:")]
    assert len(errors) == 1, err
    assert "Traceback" not in err
    for word in (named or source.name, *problem):
        assert word in errors[0], errors[0]
    assert not out.parent.exists() or not any(out.parent.iterdir())
    return errors[0]


# --- files that are not drawings --------------------------------------------------------------------


@pytest.mark.parametrize(
    "name,data",
    [
        ("random.dxf", bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8))),
        ("empty.dxf", b""),
        ("picture.dxf", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(200)),
    ],
)
def test_not_a_dxf_file(tmp_path, capsys, name, data):
    (tmp_path / name).write_bytes(data)
    refused(capsys, tmp_path, tmp_path / name, "not a readable DXF file")


def test_truncated_dxf(tmp_path, capsys):
    whole = drawing(tmp_path / "whole.dxf").read_bytes()
    (tmp_path / "cut.dxf").write_bytes(whole[: len(whole) // 2])
    refused(capsys, tmp_path, tmp_path / "cut.dxf", "no path found")


def test_missing_file(tmp_path, capsys):
    refused(capsys, tmp_path, tmp_path / "missing.dxf", "file not found")


# --- drawings without what a problem needs ------------------------------------------------------------


def test_no_obstacles(tmp_path, capsys):
    refused(capsys, tmp_path, drawing(tmp_path / "bare.dxf", obstacles=()), "no obstacles found")


def test_a_keep_in_layer_for_a_mesh_is_refused_not_ignored(tmp_path, capsys):
    # it was silently ignored: the curve was free to leave the space the user meant
    stl = ROOT / "data" / "designs" / "solids" / "cover.stl"
    extra = ("--keep-in-layer", "HOUSING", "--start=0,0,5", "--end=10,0,5")
    refused(capsys, tmp_path, stl, "keep-in layer (HOUSING) needs a DXF drawing", extra=extra)
    assert main(["inspect", str(stl), "--keep-in-layer", "HOUSING"]) == 2  # inspect too
    assert "keep-in layer (HOUSING) needs a DXF drawing" in capsys.readouterr().err


def test_no_path(tmp_path, capsys):
    refused(capsys, tmp_path, drawing(tmp_path / "nopath.dxf", route=None), "no path found")


@pytest.mark.slow
def test_path_end_inside_an_obstacle_warns_and_ends_infeasible(tmp_path, capsys):
    """Not refused: the run writes the best curve, marked infeasible, exit 3 (issue 8, item 2); the
    warning before the run says why it cannot succeed."""
    out = tmp_path / "c.dxf"
    source = drawing(tmp_path / "inside.dxf", route=[(0, 0), (6, 0)])
    assert main(["synth", str(source), "-o", str(out), *QUICK]) == 3
    err = capsys.readouterr().err
    assert "splinesynth: warning: " in err and "inside.dxf: the path's end (6, 0) lies inside LWPOLYLINE" in err
    assert "move the path's end out of it" in err and "infeasible" in err and "Traceback" not in err
    assert len(ezdxf.readfile(out).modelspace().query('TEXT[layer=="SYNTH_INFEASIBLE"]')) == 1


def test_contour_that_does_not_close(tmp_path, capsys):
    refused(capsys, tmp_path, drawing(tmp_path / "open.dxf", closed=False), "no obstacles found")
    # (the warning line before it says which entity was skipped and why: tested in test_dxf_import)


@pytest.mark.parametrize(
    "outline, crossing",
    [
        ([(4, -1), (8, 1.5), (8, -1), (4, 1.5)], "(6, 0.25)"),  # a symmetric bow tie (shoelace area 0)
        ([(4, -1), (9, 2), (9, -1), (4, 1.5)], "(6.27273, "),  # a lopsided one
        ([(4, -1), (8, -1), (8, 1.5), (3, 1.5), (3, 3), (5, 3), (5, -2)], "(5, "),  # a loop through itself
    ],
)
def test_self_crossing_contour_warns_and_is_read_as_the_union_of_its_faces(tmp_path, capsys, outline, crossing):
    """Not refused (issue 15, item 3): a warning names the entity and the crossing point, and the
    obstacle is every face the outline encloses (each lobe of a bow tie); the run goes around it
    (feasible, exit 0), which shapely confirms against the faces of the drawn ring."""
    import shapely

    out = tmp_path / "c.dxf"
    code = main(["synth", str(drawing(tmp_path / "cross.dxf", obstacles=[outline])), "-o", str(out), *QUICK])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err
    assert "cross.dxf: LWPOLYLINE #" in err and f"crosses itself at {crossing}" in err
    assert "read as the union of the faces it encloses" in err
    faces = shapely.polygonize(shapely.get_parts(shapely.node(shapely.LinearRing(outline))))
    material = shapely.union_all(shapely.get_parts(faces))
    (spline,) = ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')
    tool = spline.construction_tool()
    curve = shapely.points(np.array([(v.x, v.y) for v in tool.points(np.linspace(0, tool.max_t, 2001))]))
    assert shapely.distance(material, curve).min() >= 0.025 * 12 * (1 - 1e-6)  # the default tolerance


def test_zero_area_contour(tmp_path, capsys):
    refused(
        capsys, tmp_path, drawing(tmp_path / "flat.dxf", obstacles=[[(4, 0), (6, 0), (8, 0)]]), "no obstacles found"
    )


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 1e300])
def test_absurd_obstacle_coordinates(tmp_path, capsys, value):
    """A damaged number in an obstacle refuses the drawing: leaving the part out would let a curve
    be certified through it. --accept-damaged leaves it out, with a warning."""
    outline = [(4, -1), (value, -1), (8, 1.5), (4, 1.5)]
    path = drawing(tmp_path / "absurd.dxf", obstacles=[outline, [(4, 3), (8, 3), (8, 5), (4, 5)]])
    err = refused(capsys, tmp_path, path, ": coordinates beyond +-1e+12 or not finite (a damaged number)")
    assert "on layer OBST: " in err and "--accept-damaged leaves the entity out" in err
    code = main(["synth", str(path), "-o", str(tmp_path / "out.dxf"), *QUICK, "--accept-damaged"])
    assert code == 0 and "coordinates beyond +-1e+12 or not finite" in capsys.readouterr().err


@pytest.mark.parametrize("value", [float("nan"), 1e300])
def test_absurd_path_coordinates(tmp_path, capsys, value):
    path = drawing(tmp_path / "absurd.dxf", route=[(0, 0), (value, 1), (12, 0)])
    refused(capsys, tmp_path, path, ": coordinates beyond +-1e+12 or not finite")
    code = main(["synth", str(path), "-o", str(tmp_path / "out.dxf"), *QUICK, "--accept-damaged"])
    assert code == 2 and "no path found" in capsys.readouterr().err


def million_vertex_drawing(path: Path, n: int = 10**6) -> Path:
    """One star-shaped obstacle of n vertices (written as text: ezdxf would take seconds)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1.5 + 0.3 * (np.arange(n) % 2)
    drawing(path, obstacles=[[(0, 0), (1, 1), (0, 1)]], route=[(0, -5), (12, -5)])
    text = path.read_text()
    start = text.index("AcDbPolyline")
    first, end = text.index(" 10\n", start), None
    end = text.index("  0\n", first)
    body = "".join(f" 10\n{a:.6f}\n 20\n{b:.6f}\n" for a, b in zip(6 + r * np.cos(t), 3 + r * np.sin(t)))
    path.write_text(text[:start] + text[start:first].replace(" 90\n3\n", f" 90\n{n}\n") + body + text[end:])
    return path


@pytest.mark.slow
def test_obstacle_of_a_million_vertices_is_refused_by_the_vertex_limit(tmp_path, capsys):
    refused(
        capsys,
        tmp_path,
        million_vertex_drawing(tmp_path / "million.dxf"),
        "vertices (1e+06) exceed the limit [limits] vertices = 20000",
        "--max-vertices",
    )


# --- the limits ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "option,value,words",
    [
        ("--max-file-size", "1000", ("file's bytes", "[limits] file_size = 1000", "--max-file-size")),
        ("--max-entities", "1", ("entities", "[limits] entities = 1", "--max-entities")),
        ("--max-vertices", "5", ("vertices", "[limits] vertices = 5", "--max-vertices")),
        ("--max-pieces", "1", ("convex pieces", "[limits] pieces = 1", "--max-pieces")),
    ],
)
def test_limits_name_themselves_and_how_to_raise_them(tmp_path, capsys, option, value, words):
    source = drawing(tmp_path / "two.dxf", obstacles=[BOX, [(9, 3), (10, 3), (10, 4)]])
    refused(capsys, tmp_path, source, *words, extra=[option, value])


def test_limits_from_the_sidecar(tmp_path, capsys):
    source = drawing(tmp_path / "part.dxf")
    source.with_suffix(".toml").write_text("[limits]\nvertices = 3\n")
    refused(capsys, tmp_path, source, "[limits] vertices = 3")


def test_time_limit_stops_with_the_best_curve_so_far(tmp_path, capsys):
    out = tmp_path / "c.dxf"
    status = main(
        ["synth", str(FIG05), "-o", str(out), "--no-rrd", "--time-limit", "1e-6", "--set", "anneal.restarts=4"]
    )
    captured = capsys.readouterr()
    assert status in (0, 3) and out.is_file()
    assert re.search(r"time limit 1e-06 s reached: 1 of \d+ anneals run", captured.out)
    assert "the best result so far is written" in captured.err


# --- settings ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "toml,words",
    [
        ("[cost]\nK9 = 1\n", ("unknown key 'K9' in [cost]", "valid keys: K1, K2, K3, K4, K5, tolerance")),
        ("[costs]\nK1 = 1\n", ("unknown section [costs]", "valid sections: curve, cost, anneal, limits")),
        ('[cost]\nK1 = "high"\n', ("[cost] K1 must be a number, got 'high'",)),
        ("[anneal]\nrestarts = 2.5\n", ("[anneal] restarts must be an integer",)),
        ("[cost]\nK2 = -3\n", ("[cost] K2 must be >= 0, got -3",)),
        ("[limits]\ntime = -1\n", ("[limits] time must be > 0",)),
        ("[cost\nK1 = 1\n", ("not valid TOML",)),
    ],
)
def test_bad_settings(tmp_path, capsys, toml, words):
    source = drawing(tmp_path / "part.dxf")
    source.with_suffix(".toml").write_text(toml)
    refused(capsys, tmp_path, source, *words, named="part.toml")


@pytest.mark.parametrize(
    "knots,words",
    [
        ("[0, 1, 0.5, 2]", ("[curve] knots", "n+k+1 = 4 + 4 = 8 values, got 4")),
        ("[0, 0, 0, 0, 1, 0.5, 1, 1]", ("[curve] knots",)),
        ('"zigzag"', ("[curve] knots", "unknown knot spec 'zigzag'")),
    ],
)
def test_invalid_knots(tmp_path, capsys, knots, words):
    source = drawing(tmp_path / "part.dxf")
    source.with_suffix(".toml").write_text(f"[curve]\nknots = {knots}\n")
    refused(capsys, tmp_path, source, *words)


def test_order_larger_than_the_control_point_count(tmp_path, capsys):
    source = drawing(tmp_path / "part.dxf")
    source.with_suffix(".toml").write_text("[curve]\norder = 6\ncontrol_points = 4\n")
    refused(capsys, tmp_path, source, "order 6 is larger than the control-point count 4")


def test_bad_set_option(tmp_path, capsys):
    refused(
        capsys,
        tmp_path,
        drawing(tmp_path / "part.dxf"),
        "[cost] K1 must be >= 0",
        extra=["--set", "cost.K1=-1"],
        named="--set",
    )


# --- as a user runs it ---------------------------------------------------------------------------------


@pytest.mark.subprocess
def test_subprocess_status_message_and_debug_traceback(tmp_path):
    bad = tmp_path / "noise.dxf"
    bad.write_bytes(os.urandom(2000))
    cmd = [sys.executable, "-m", "splinesynth"]
    plain = subprocess.run(
        [*cmd, "synth", str(bad), "-o", str(tmp_path / "c.dxf"), "--no-rrd"], capture_output=True, text=True, cwd=ROOT
    )
    assert plain.returncode == 2 and plain.stdout == ""
    assert plain.stderr.count("\n") == 1 and "noise.dxf: not a readable DXF file" in plain.stderr
    debug = subprocess.run(
        [*cmd, "--debug", "synth", str(bad), "-o", str(tmp_path / "c.dxf"), "--no-rrd"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert debug.returncode != 0 and "Traceback" in debug.stderr and "InputError" in debug.stderr
    assert not list(tmp_path.glob("c.*")) and not list(tmp_path.glob("*.part"))
