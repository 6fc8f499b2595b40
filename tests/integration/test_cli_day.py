"""A CAD engineer's day on the command line (issue 17): the summary in drawing units and as JSON,
the compile notice and progress, routes given by --start / --end and tolerances with units,
outputs refused before any work, and the viewer without a display."""

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import trimesh
from scipy.interpolate import BSpline

import splinesynth
import splinesynth.cli.progress as progress
import splinesynth.cli.view as view
from splinesynth.cli.main import EXIT_NO_VIEWER, build_parser, main
from tests.conftest import write_source_dxf

ROOT = Path(__file__).resolve().parents[2]
FIG05 = ROOT / "data" / "paper" / "fig05.dxf"  # mm; its sidecar sets tolerance = 1.0
COVER = ROOT / "data" / "designs" / "solids" / "cover.stl"  # unitless; its sidecar gives start and end
QUICK = ["--set", "anneal.restarts=1", "--set", "anneal.routes=0", "--set", "anneal.outer_max=12"]


def dense_length(knots, control_points, degree, samples=200_001) -> float:
    """The length of the written spline as the polyline through dense samples (scipy's BSpline)."""
    u = np.linspace(knots[0], knots[-1], samples)
    points = BSpline(np.asarray(knots), np.asarray(control_points), degree)(u)
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def run(capsys, *argv):
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# a. the summary ------------------------------------------------------------------------------


@pytest.mark.slow
def test_summary_gives_the_length_in_drawing_units_and_the_derived_tolerance(tmp_path, capsys):
    out = tmp_path / "c.dxf"
    status, printed, _ = run(capsys, "synth", str(FIG05), "-o", str(out), "--no-rrd", "--set", "cost.tolerance=2.5%")
    assert status == 0
    spline = ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')[0]
    points = np.asarray(spline.control_points)[:, :2]
    length = dense_length(spline.knots, points, spline.dxf.degree)
    chord = float(np.linalg.norm(points[-1] - points[0]))
    line = next(x for x in printed.splitlines() if x.startswith("length "))
    value, unit = line.split()[1:3]
    assert unit == "mm" and float(value) == pytest.approx(length, rel=1e-5) and f"(chord {chord:.6g} mm)" in line
    clearance = next(x for x in printed.splitlines() if x.startswith("clearance "))
    assert f"tolerance {0.025 * chord:.6g} mm = 2.5% of the chord {chord:.6g} mm" in clearance
    assert clearance.split()[2] == "mm"
    assert " 1/mm at u = " in printed and "units     none" not in printed


@pytest.mark.slow
def test_json_is_one_object_on_stdout_with_what_the_summary_says(tmp_path, capsys):
    out = tmp_path / "c.json"
    status, stdout, stderr = run(capsys, "synth", str(FIG05), "-o", str(out), "--no-rrd", "--json", *QUICK)
    record = json.loads(stdout)  # the whole of stdout: exactly one JSON object
    assert stdout.count("\n") == 1 and isinstance(record, dict)
    assert status == record["exit_status"] == 0 and record["outputs"] == [str(out)] and record["run_log"] is None
    curve = splinesynth.read_curve(out)
    assert record["length"] == pytest.approx(dense_length(curve.knots, curve.control_points, curve.degree), rel=1e-6)
    assert record["units"] == "mm" and record["tolerance"] == 1.0 and record["tolerance_given"] is None
    assert record["clearance"] == json.loads(out.read_text())["splinesynth"]["clearance"]["distance"]
    assert set(record["cost"]) == set(splinesynth.COST_TERMS) and record["search"]["restarts"] == 1
    assert "length    " in stderr and f"wrote {out}" in stderr  # people's lines: stderr
    for key in ("max_curvature", "feasible", "chord", "compile_seconds", "input", "convex_pieces"):
        assert key in record


def test_json_reports_an_error_as_one_object(tmp_path, capsys):
    status, stdout, stderr = run(capsys, "synth", "missing.dxf", "-o", str(tmp_path / "x.dxf"), "--no-rrd", "--json")
    assert status == 2 and json.loads(stdout) == {
        "input": "missing.dxf",
        "error": stderr.strip().removeprefix("splinesynth: error: "),
        "exit_status": 2,
    }


@pytest.mark.subprocess
def test_a_reader_that_closes_stdout_early_gets_no_traceback(tmp_path):
    """`synth ... --json | broken-reader`: the write to the closed pipe ends the command quietly."""
    command = [sys.executable, "-m", "splinesynth", "synth", str(FIG05), "-o", str(tmp_path / "x.dxf"), "--no-rrd"]
    reader = subprocess.Popen([*command, "--json", *QUICK], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert reader.stdout is not None
    reader.stdout.close()  # the reader goes away before a byte is read
    _, stderr = reader.communicate(timeout=300)
    assert reader.returncode == 141, stderr
    assert b"Traceback" not in stderr and b"Broken pipe" not in stderr
    assert (tmp_path / "x.dxf").is_file()  # the files were written before the summary


@pytest.mark.slow
def test_a_unitless_mesh_says_so_once_and_prints_no_unit(tmp_path, capsys):
    status, printed, _ = run(capsys, "synth", str(COVER), "-o", str(tmp_path / "c.json"), "--no-rrd", *QUICK)
    summary = "\n".join(line for line in printed.splitlines() if not line.startswith("wrote "))  # not tmp_path
    summary = summary.replace(str(COVER), "COVER")  # nor the input's path (a clone in /tmp/ci11 holds "1/")
    assert status in (0, 3)
    assert summary.count("unitless") == 1 and "units     none: the drawing is unitless" in summary
    assert " mm" not in summary and "1/" not in summary


# b. progress -----------------------------------------------------------------------------------


@pytest.mark.subprocess
def test_an_empty_numba_cache_is_detected_as_a_compile(tmp_path):
    code = "from splinesynth.cli.progress import cold_kernels; print(len(cold_kernels('curve2d')))"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert int(done.stdout) > 10


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["curve2d", "curve3d", "surface"])
def test_after_the_warm_up_no_kernel_of_its_kind_counts_as_cold(kind):
    """No false notices: every kernel the check looks at is one a synthesis of that kind compiles."""
    progress.warm_up(kind, notice=io.StringIO())
    assert progress.cold_kernels(kind) == []
    assert progress.warm_up(kind, notice=io.StringIO()).compiled is False


def test_a_cold_cache_prints_the_notice_and_times_the_compile_before_the_search(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(progress, "cold_kernels", lambda kind: ["splinesynth.pipeline.kernels.anneal.anneal"])
    monkeypatch.setattr(splinesynth, "synthesize", lambda problem, seed=None: calls.append(problem) or _stop())
    status, _, err = run(capsys, "synth", str(FIG05), "-o", str(tmp_path / "c.dxf"), "--no-rrd")
    assert status == 2 and progress.COMPILE_NOTICE in err  # the notice comes before the first synthesis
    assert len(calls) == 1 and len(calls[0].obstacles) == 1 and calls[0].source is None  # the warm-up problem


def _stop():
    raise splinesynth.InputError("stopped by the test")


@pytest.mark.slow
def test_compile_time_is_reported_apart_from_the_search(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress, "cold_kernels", lambda kind: ["x"])
    status, stdout, _ = run(capsys, "synth", str(FIG05), "-o", str(tmp_path / "c.dxf"), "--no-rrd", "--json", *QUICK)
    record = json.loads(stdout)
    assert status == 0 and record["compile_seconds"] > 0 and record["load_seconds"] is None
    monkeypatch.undo()
    status, printed, _ = run(capsys, "synth", str(FIG05), "-o", str(tmp_path / "d.dxf"), "--no-rrd", *QUICK)
    assert "compile   " not in printed and "load      " in printed  # a warm cache: only loaded


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_synthesis_progress_on_a_terminal_and_silence_elsewhere(monkeypatch):
    from splinesynth.pipeline import progress as search_progress

    monkeypatch.setattr(progress, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(progress, "PROGRESS_REFRESH", 0.01)
    terminal, pipe = FakeTerminal(), io.StringIO()
    with progress.synthesis_progress(terminal):
        search_progress.planned(3)
        for _ in range(3):
            search_progress.anneal_done()
        time.sleep(0.1)
        search_progress.planned(2)  # an escalation round: the total grows
        for _ in range(2):
            search_progress.anneal_done()
        time.sleep(0.1)
    assert "synthesis" in terminal.getvalue() and "3/3" in terminal.getvalue() and "5/5" in terminal.getvalue()
    with progress.synthesis_progress(pipe):
        search_progress.planned(1)
        search_progress.anneal_done()
    assert pipe.getvalue() == ""


def test_a_synthesis_reports_every_anneal_it_plans():
    """The search's own counts (pipeline.progress), on a run with route classes and refinement."""
    from splinesynth.pipeline import progress as search_progress
    from splinesynth.pipeline.curve_search import DRAWN_SHARE

    seen: list[tuple[int, int]] = []
    problem = splinesynth.load_problem(FIG05)
    with search_progress.observe(lambda done, planned: seen.append((done, planned))):
        splinesynth.synthesize(problem, seed=3)
    done, planned = seen[-1]
    assert done == planned and done >= max(1, problem.anneal.restarts // DRAWN_SHARE)  # the drawn path's, at least
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_a_coacd_decomposition_is_announced_and_a_cached_one_is_not(tmp_path, capsys, monkeypatch):
    mesh = trimesh.creation.box((2, 2, 2)).union(
        trimesh.creation.box((2, 2, 2), trimesh.transformations.translation_matrix((1.5, 1.5, 0)))
    )
    stl = tmp_path / "part.stl"
    mesh.export(stl)
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path / "cache"))
    status, _, err = run(capsys, "inspect", str(stl))
    assert status == 0 and f"decomposing {stl}: body 0 ({len(mesh.faces):,} triangles) with CoACD ..." in err
    status, _, err = run(capsys, "inspect", str(stl))
    assert status == 0 and "decomposing" not in err


# c. routes as users give them --------------------------------------------------------------------


def test_help_documents_start_end_and_set_curve_start():
    text = build_parser()._subparsers._group_actions[0].choices["synth"].format_help()
    for words in ("--start X,Y[,Z]", "--end X,Y[,Z]", "--set 'curve.start=[0, 5]'", "cost.tolerance=2.5mm", "--json"):
        assert words in text


@pytest.mark.slow
def test_start_and_end_flags_fix_the_written_curves_ends(tmp_path, capsys):
    out = tmp_path / "c.dxf"
    status, _, _ = run(
        capsys, "synth", str(FIG05), "-o", str(out), "--no-rrd", *QUICK, "--start=-1,14", "--end", "24,9"
    )
    points = np.asarray(ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')[0].control_points)
    assert status in (0, 3) and np.array_equal(points[0, :2], [-1.0, 14.0]) and np.array_equal(points[-1, :2], [24, 9])
    drawn = splinesynth.load_problem(FIG05).initial_curve.control_points
    lone = splinesynth.load_problem(FIG05, assignments=["curve.start=[-1.0, 14.0]"]).initial_curve.control_points
    assert np.array_equal(lone[0], [-1.0, 14.0]) and np.array_equal(lone[-1], drawn[-1])


@pytest.mark.slow
def test_start_and_end_flags_work_for_a_mesh(tmp_path, capsys):
    out = tmp_path / "c.json"
    status, _, _ = run(capsys, "synth", str(COVER), "-o", str(out), "--no-rrd", *QUICK, "--start=-0.6,0.3,0.4")
    curve = splinesynth.read_curve(out)
    assert status in (0, 3) and np.array_equal(curve.control_points[0], [-0.6, 0.3, 0.4])
    assert np.array_equal(curve.control_points[-1], [1.5, 0.3, 0.3])  # the sidecar's end kept


def test_tolerance_with_units_from_set_and_from_toml(tmp_path):
    inches = splinesynth.load_problem(FIG05, assignments=["cost.tolerance=0.1in"])
    assert inches.cost.tolerance == pytest.approx(2.54, rel=1e-15) and inches.units == "mm"
    config = tmp_path / "c.toml"
    config.write_text('[cost]\ntolerance = "2.5mm"\n')
    in_inches = splinesynth.load_problem(FIG05, config=config, import_options={"units": "in"})
    assert in_inches.cost.tolerance == pytest.approx(2.5 / 25.4, rel=1e-15)


def test_a_unitless_drawing_with_a_unit_bearing_tolerance_is_a_clear_error(tmp_path, capsys):
    drawing = write_source_dxf(tmp_path / "plain.dxf", insunits=0)
    argv = ["synth", str(drawing), "-o", str(tmp_path / "c.dxf"), "--no-rrd", "--set", "cost.tolerance=2.5mm"]
    status, _, err = run(capsys, *argv)
    assert status == 2 and err.count("\n") == 1 and "unitless" in err and "--units" in err


@pytest.mark.parametrize("spelling", ["inch", "inches", "in", "Millimetre", "millimeter", "metre"])
def test_unit_spellings_reach_the_reader_as_canonical_names(spelling, capsys):
    parsed = build_parser().parse_args(["synth", str(FIG05), "-o", "x.dxf", "--units", spelling])
    assert parsed.units in ("in", "mm", "m")
    status, printed, _ = run(capsys, "inspect", str(FIG05), "--units", spelling)
    assert status == 0 and parsed.units in printed


def test_an_unknown_unit_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["inspect", str(FIG05), "--units", "furlong"])
    assert exit_info.value.code == 2 and "unknown unit 'furlong'" in capsys.readouterr().err


# d. refuse early -------------------------------------------------------------------------------


def _never(*args, **kwargs):
    raise AssertionError("the synthesis (or the reading) started before the outputs were checked")


@pytest.mark.parametrize(
    "case,message",
    [
        ("input", "refusing to overwrite the input drawing"),
        ("sidecar", "refusing to overwrite the config file"),
        ("unknown", "unknown output format '.xyz'"),
        ("folder", "is a folder, not a file"),
        ("under_a_file", "cannot create its folder"),
        ("twice", "named twice as an output"),
        ("run_log", "is a folder, not a file"),
        ("log_suffix", "a run log must end in .rrd"),
    ],
)
def test_outputs_are_refused_before_any_work(tmp_path, capsys, monkeypatch, case, message):
    drawing = tmp_path / "in.dxf"
    drawing.write_bytes(FIG05.read_bytes())
    config = tmp_path / "settings.json"  # a TOML sidecar named .json: -o onto it must be refused
    config.write_text("[anneal]\nrestarts = 1\n")
    (tmp_path / "dir.dxf").mkdir()
    (tmp_path / "dir.rrd").mkdir()
    good = str(tmp_path / "ok.dxf")
    argv = {
        "input": ["-o", str(drawing), "--no-rrd"],
        "sidecar": ["-o", str(config), "--config", str(config), "--no-rrd"],
        "unknown": ["-o", str(tmp_path / "x.xyz"), "--no-rrd"],
        "folder": ["-o", str(tmp_path / "dir.dxf"), "--no-rrd"],
        "under_a_file": ["-o", str(drawing / "sub" / "x.dxf"), "--no-rrd"],
        "twice": ["-o", good, "-o", str(tmp_path / "." / "ok.dxf"), "--no-rrd"],
        "run_log": ["-o", good, "--rrd", str(tmp_path / "dir.rrd")],
        "log_suffix": ["-o", good, "--rrd", str(tmp_path / "run.log")],
    }[case]
    monkeypatch.setattr(splinesynth, "synthesize", _never)
    monkeypatch.setattr(splinesynth, "load_problem", _never)
    before = drawing.read_bytes()
    status, _, err = run(capsys, "synth", str(drawing), *argv)
    assert status == 2 and message in err and err.count("\n") == 1
    assert drawing.read_bytes() == before and not (tmp_path / "ok.dxf").exists()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_folder_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    monkeypatch.setattr(splinesynth, "synthesize", _never)
    status, _, err = run(capsys, "synth", str(FIG05), "-o", str(locked / "c.dxf"), "--no-rrd")
    assert status == 2 and "is not writable" in err


# e. the viewer without a display ------------------------------------------------------------------


@pytest.fixture
def no_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(view.sys, "platform", "linux")
    monkeypatch.setattr(view.subprocess, "run", _never)


def test_view_without_a_display_is_one_line_and_status_2(tmp_path, capsys, no_display):
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"not read before the display check")
    status, out, err = run(capsys, "view", str(rrd))
    assert status == 2 and out == ""
    assert (
        err
        == f"splinesynth: no display: use splinesynth view --web {rrd} to serve the viewer on http://127.0.0.1:9090\n"
    )


def test_view_web_serves_rerun_bound_to_loopback(tmp_path, capsys, monkeypatch):
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"x")
    seen = []
    monkeypatch.setattr(
        view.subprocess, "run", lambda argv, check: seen.append(argv) or subprocess.CompletedProcess(argv, 0)
    )
    status, out, _ = run(capsys, "view", str(rrd), "--web", "--web-port", "9123", "--port", "9877")
    assert status == 0 and seen == [
        [
            *view.rerun_command(),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            "9123",
            "--port",
            "9877",
            str(rrd),
        ]
    ]
    assert "http://127.0.0.1:9123/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9877%2Fproxy" in out


def test_a_failed_screenshot_is_one_line_not_a_backtrace(tmp_path, capsys, monkeypatch):
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"x")
    panic = "thread 'main' panicked at crates/viewer: no suitable adapter found\n" + "   0: frame\n" * 24
    failed = subprocess.CompletedProcess([], 102, "", panic)
    monkeypatch.setattr(view.subprocess, "run", lambda argv, check, capture_output, text: failed)
    status, _, err = run(capsys, "view", str(rrd), "--screenshot", str(tmp_path / "shot.png"))
    assert status == 102 and err.count("\n") == 1 and "no suitable adapter found" in err and "frame" not in err


def test_a_malformed_point_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["synth", str(FIG05), "-o", "x.dxf", "--start", "1"])
    assert exit_info.value.code == 2 and "expected X,Y or X,Y,Z" in capsys.readouterr().err


@pytest.mark.subprocess
def test_the_rerun_cli_serves_the_web_viewer_on_loopback(tmp_path, exporter_result):
    """The argv of --web against the real rerun: it hosts the web viewer on 127.0.0.1, and is stopped at once."""
    from splinesynth.io.runlog.curve import write_rrd

    rrd = write_rrd(exporter_result, tmp_path / "run.rrd")
    argv = view.web_viewer_args(rrd, web_port=0, port=0)
    process = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True).start()  # never blocks the test
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any("Hosting a web-viewer" in x for x in lines):
            time.sleep(0.1)
        assert any("Hosting a web-viewer at http://127.0.0.1:" in x for x in lines), "".join(lines)[-2000:]
    finally:
        os.killpg(process.pid, signal.SIGTERM)  # the server and anything it started
        process.wait(timeout=10)


class FakeRunLogWriter:
    """Stands in for the run-log process (its own tests are test_runlog.py): writes a placeholder."""

    def __init__(self, *paths):
        self.paths = [Path(p) for p in paths]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def prepare(self, problem):
        self.problem = problem

    def send(self, result):
        self.result = result

    def write(self, result=None):
        for path in self.paths:
            path.write_bytes(b"placeholder")
        return self.paths


@pytest.mark.slow
def test_synth_view_without_a_display_exits_non_zero_after_writing(tmp_path, capsys, no_display, monkeypatch):
    from splinesynth.io.runlog import process

    monkeypatch.setattr(process, "RunLogWriter", FakeRunLogWriter)
    out, rrd = tmp_path / "c.dxf", tmp_path / "c.rrd"
    status, printed, err = run(capsys, "synth", str(FIG05), "-o", str(out), "--rrd", str(rrd), "--view", *QUICK)
    assert status == EXIT_NO_VIEWER and out.is_file() and rrd.is_file()
    assert "no display: use splinesynth view --web" in err
