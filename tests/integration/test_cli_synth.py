"""`splinesynth synth` as a user runs it: outputs, summary, exit statuses, the on-disk JIT cache."""

import os
import subprocess
import sys
from pathlib import Path

import ezdxf
import numpy as np
import pytest

import splinesynth as ss
from splinesynth.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
FIG05 = ROOT / "data" / "paper" / "fig05.dxf"


def test_synth_writes_the_spline_exactly_as_computed(tmp_path, capsys):
    out = tmp_path / "sub" / "curve.dxf"
    assert main(["synth", str(FIG05), "-o", str(out), "--seed", "29", "--no-rrd"]) == 0
    printed = capsys.readouterr().out
    for word in (
        "total=",
        "obstacle=",
        "length=",
        "parametric=",
        "curvature=",
        "clearance",
        "certified",
        "curvature max",
        "evaluations",
        "ms",
    ):
        assert word in printed
    expected = ss.synthesize(ss.load_problem(FIG05), seed=29)
    doc = ezdxf.readfile(out)
    splines = doc.modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')
    assert len(splines) == 1
    spline = splines[0]
    assert spline.dxf.degree == 3
    assert np.array_equal(np.asarray(spline.control_points)[:, :2], expected.curve.control_points)
    assert np.array_equal(np.asarray(spline.knots), expected.curve.knots)
    assert len(doc.modelspace().query('LWPOLYLINE[layer=="OBSTACLES"]')) == 1  # input kept
    xdata = dict(zip(*[iter(v for _, v in spline.get_xdata("SPLINESYNTH"))] * 2))
    assert xdata["clearance"] == expected.clearance >= expected.problem.cost.tolerance
    assert xdata["feasible"] == 1 and xdata["max_curvature"] == expected.max_curvature > 0
    assert not doc.modelspace().query('*[layer=="SYNTH_INFEASIBLE"]')
    assert not list(tmp_path.rglob("*.part"))


def test_set_and_config_options_reach_the_run(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("[curve]\norder = 3\ncontrol_points = 6\n[anneal]\nouter_max = 20\n")
    out = tmp_path / "c.dxf"
    assert main(["synth", str(FIG05), "-o", str(out), "--config", str(config), "--set", "cost.K5=0.5", "--no-rrd"]) == 0
    assert "6 control points, order 3" in capsys.readouterr().out
    spline = ezdxf.readfile(out).modelspace().query("SPLINE")[0]
    assert spline.dxf.degree == 2 and len(spline.control_points) == 6


@pytest.mark.parametrize(
    "args,message",
    [
        (["missing.dxf"], "missing.dxf: file not found"),
        ([str(FIG05), "--set", "cost.K1=-1"], "--set: [cost] K1 must be >= 0"),
        ([str(FIG05), "--set", "curve.order=9"], "order 9 is larger than the control-point count 4"),
    ],
)
def test_bad_input_is_one_line_and_status_2(tmp_path, capsys, args, message):
    out = tmp_path / "x.dxf"
    assert main(["synth", *args, "-o", str(out), "--no-rrd"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err and "Traceback" not in err
    assert not out.exists()


def test_unknown_output_format_is_refused_before_the_run(tmp_path, capsys):
    assert main(["synth", str(FIG05), "-o", str(tmp_path / "x.xyz"), "--no-rrd"]) == 2
    assert "unknown output format '.xyz'" in capsys.readouterr().err


def test_output_equal_to_input_is_refused(tmp_path, capsys):
    copy = tmp_path / "in.dxf"
    copy.write_bytes(FIG05.read_bytes())
    before = copy.read_bytes()
    assert main(["synth", str(copy), "-o", str(copy), "--no-rrd"]) == 2
    assert copy.read_bytes() == before


@pytest.mark.slow
@pytest.mark.subprocess
def test_second_process_loads_the_compiled_kernels_from_disk(tmp_path):
    """numba cache=True: the second `splinesynth synth` process saves nothing new to the cache."""
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1")
    cmd = [sys.executable, "-m", "splinesynth", "synth", str(FIG05), "-o", str(tmp_path / "a.dxf"), "--no-rrd"]
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=ROOT)
    second = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=ROOT)
    log = second.stdout + second.stderr
    assert "data loaded from" in log
    assert "data saved to" not in log


def test_infeasible_run_is_written_marked_and_exits_3(tmp_path, capsys):
    """A tolerance no curve can keep (the path starts 6 from the box, inside a band of 7)."""
    out = tmp_path / "c.dxf"
    status = main(
        ["synth", str(FIG05), "-o", str(out), "-o", str(tmp_path / "c.json"), "--no-rrd", "--set", "cost.tolerance=7.0"]
    )
    assert status == 3
    assert "infeasible" in capsys.readouterr().err
    doc = ezdxf.readfile(out)
    assert len(doc.modelspace().query('TEXT[layer=="SYNTH_INFEASIBLE"]')) == 1
    assert __import__("json").loads((tmp_path / "c.json").read_text())["splinesynth"]["feasible"] is False


def test_units_option_computes_in_inches_and_writes_in_the_drawing_units(tmp_path):
    """fig05 is in mm; --units in converts obstacles, path and tolerances, and the DXF output
    goes back into the drawing's mm (the other outputs stay in inches, the problem's units)."""
    out, js = tmp_path / "c.dxf", tmp_path / "c.json"
    assert (
        main(
            [
                "synth",
                str(FIG05),
                "-o",
                str(out),
                "-o",
                str(js),
                "--no-rrd",
                "--units",
                "in",
                "--set",
                "cost.tolerance=0.04",
            ]
        )
        == 0
    )
    record = __import__("json").loads(js.read_text())
    assert record["splinesynth"]["units"] == "in"
    inches = np.array(record["items"][0]["control_points_list"])
    spline = ezdxf.readfile(out).modelspace().query("SPLINE")[0]
    assert np.allclose(np.asarray(spline.control_points)[:, :2], inches * 25.4, rtol=1e-12)
    assert np.allclose(inches[0], np.array([2.0, 13.0]) / 25.4)
