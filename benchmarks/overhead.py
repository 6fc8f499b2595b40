"""What the run log and the PNG preview cost on big drawings, against the synthesis they record.

Two generated drawings of the 1,000-piece sheet class (ezdxf, millimetres, a PATH through a
corridor): ``plates``, two perforated plates (120 round and square holes, about 1,090 convex
pieces in 4 obstacles), and ``parts``, a sheet of about 1,000 separate cut-outs (one piece each).
For each, in this process with everything imported and the kernels compiled: ``synthesize`` (after a
warm-up run), ``write_rrd`` and ``write_preview`` drawn whole (as ``batch`` and the API do) and drawn
ahead (``prepare`` from the problem, then only the result painted: what remains after the result),
and what the command waits for after the result when the writer process writes the .rrd or the
.rrd and the .png (as ``synth`` does: handed the problem first, the result at the end); each as a
share of the synthesis (target: at most ``--limit`` %). Then end to end in fresh processes,
``splinesynth synth`` with ``--no-rrd``, with the run log (the default) and with the run log and a
PNG. With ``--batch``, also ``splinesynth batch`` of data/designs, of a folder of six drawings of
the 1,000-piece class and (when ../shared/corpus is there) of the corpus's realistic drawings with a
route drawn on each (REAL), with the default formats against ``--formats dxf,json,rrd`` (the
previews' share) and ``--formats dxf,json``, in wall and CPU seconds.
Wall-clock times on a shared machine: the load average is printed.

    .venv/bin/python benchmarks/overhead.py [--repeat 3] [--synth-repeat 1] [--cli-repeat 1] [--batch]
        [--batch-repeat 1] [--designs-repeat N] [--real-repeat N] [--no-save]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

import splinesynth as ss
from splinesynth.io.preview import prepare, write_preview
from splinesynth.io.runlog.curve import write_rrd

ROOT = Path(__file__).resolve().parents[1]
# the drawn path is the initial control polygon; routes = 0: anneal from it (the route-class search of a
# plate with 120 holes takes minutes, and what is measured here is the output, not the search)
SETTINGS = '[cost]\ntolerance = {t}\nsamples = 201\n[anneal]\neps_max = "0.5%"\nseed = 12345678\nroutes = 0\n'


def perforated_plates(path: Path) -> None:
    """Two 400 x 60 plates, each with 2 rows of 30 holes (round and rectangular, alternating), and
    two round parts in the 20-wide corridor between them that the route weaves around."""
    import ezdxf

    doc = ezdxf.new(setup=False)
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    for y0 in (0.0, 80.0):
        msp.add_lwpolyline([(0, y0), (400, y0), (400, y0 + 60), (0, y0 + 60)], close=True)
        for i in range(30):
            for j in range(2):
                x, y = 5 + i * 13, y0 + 22 + j * 13
                if (i + j) % 2:
                    msp.add_circle((x, y), 3.0)
                else:
                    msp.add_lwpolyline([(x - 3, y - 2), (x + 3, y - 2), (x + 3, y + 2), (x - 3, y + 2)], close=True)
    for x, y in ((150, 66), (270, 74)):
        msp.add_circle((x, y), 3.0)
    weave = [(-10, 70), (100, 72), (150, 72), (210, 70), (270, 68), (330, 68), (410, 70)]
    msp.add_lwpolyline(weave, dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    path.with_suffix(".toml").write_text(SETTINGS.format(t=1.5))


def sheet_of_parts(path: Path) -> None:
    """A 40 x 25 grid of separate cut-outs (circles and rectangles of random size, 10 apart) with
    an empty row for the route and three small circles in it, off the centre line."""
    import ezdxf

    doc = ezdxf.new(setup=False)
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    rng = np.random.default_rng(1)
    for i in range(40):
        for j in range(26):
            if j == 13:
                continue
            x, y = 10 + i * 10, 10 + j * 10
            if (i + j) % 3 == 0:
                msp.add_circle((x, y), 2.5 + rng.random())
            else:
                w, h = 3 + 2 * rng.random(), 3 + 2 * rng.random()
                corners = [
                    (x - w / 2, y - h / 2),
                    (x + w / 2, y - h / 2),
                    (x + w / 2, y + h / 2),
                    (x - w / 2, y + h / 2),
                ]
                msp.add_lwpolyline(corners, close=True)
    for k, x in enumerate((100, 200, 300)):
        msp.add_circle((x, 137 if k % 2 else 143), 2.5)
    weave = [
        (0, 140),
        (60, 138),
        (100, 137.5),
        (150, 139),
        (200, 142),
        (250, 139.5),
        (300, 137.5),
        (360, 138.5),
        (415, 140),
    ]
    msp.add_lwpolyline(weave, dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    path.with_suffix(".toml").write_text(SETTINGS.format(t=1.0))


DRAWINGS = {"plates": perforated_plates, "parts": sheet_of_parts}


def median_seconds(func: Callable[[], object], repeat: int, setup: Callable[[], object] | None = None) -> float:
    """Median wall time of ``func`` (``setup`` runs before each call, untimed)."""
    times = []
    for _ in range(repeat):
        if setup is not None:
            setup()
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def handover_seconds(result, paths: list[Path], repeat: int, settle: float = 4.0) -> float:
    """What the command waits for when the writer process writes ``paths``: from handing it the
    result to its DONE (handed the problem at once; its imports and the preview's static layer done
    during ``settle`` seconds, as during a run)."""
    from splinesynth.io.runlog.process import RunLogWriter

    times = []
    for _ in range(repeat):
        with RunLogWriter(*paths) as writer:
            writer.prepare(result.problem)
            time.sleep(settle)
            start = time.perf_counter()
            writer.write(result)
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def run_seconds(args: list[str], repeat: int) -> float:
    """Median wall time of a command in a fresh process (exit status 0 or 3, infeasible, allowed)."""

    def once() -> None:
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode not in (0, 3):
            raise RuntimeError(f"{' '.join(args)}: exit {done.returncode}\n{done.stderr[-2000:]}")

    return median_seconds(once, repeat)


def measure_drawing(name: str, folder: Path, repeat: int, synth_repeat: int, cli_repeat: int) -> dict:
    """In-process and end-to-end times of one generated drawing."""
    dxf = folder / f"{name}.dxf"
    DRAWINGS[name](dxf)
    problem = ss.load_problem(dxf)
    result = ss.synthesize(problem)  # compiles or loads the kernels
    rrd, png = folder / f"{name}.rrd", folder / f"{name}.png"
    write_rrd(result, rrd)  # imports rerun
    write_preview(result, png)  # imports the preview (Pillow) and loads its font
    row = {
        "pieces": sum(len(o.pieces) for o in problem.obstacles),
        "obstacles": len(problem.obstacles),
        "feasible": bool(result.feasible),
        "synthesize_s": median_seconds(lambda: ss.synthesize(problem), synth_repeat),
        "write_rrd_s": median_seconds(lambda: write_rrd(result, rrd), repeat),
        "preview_s": median_seconds(lambda: write_preview(result, png), repeat),
        "preview_ahead_s": median_seconds(lambda: write_preview(result, png), repeat, lambda: prepare(result.problem)),
        "rrd_kib": rrd.stat().st_size / 1024,
        "writer_rrd_s": handover_seconds(result, [rrd], repeat),
        "writer_rrd_png_s": handover_seconds(result, [rrd, png], repeat),
    }
    if cli_repeat:
        base = [sys.executable, "-m", "splinesynth", "synth", str(dxf), "-o", str(folder / f"{name}_out.dxf")]
        row["cli_plain_s"] = run_seconds([*base, "--no-rrd"], cli_repeat)
        row["cli_rrd_s"] = run_seconds(base, cli_repeat)
        row["cli_rrd_png_s"] = run_seconds([*base, "-o", str(folder / f"{name}_out.png")], cli_repeat)
    return row


def big_designs(folder: Path) -> Path:
    """A design folder of the 1,000-piece class: the plates and the sheet of parts, three of each
    (seeds 12345678, +1, +2)."""
    folder.mkdir()
    for i in range(3):
        for name, make in DRAWINGS.items():
            path = folder / f"{name}_{i}.dxf"
            make(path)
            settings = path.with_suffix(".toml")
            settings.write_text(settings.read_text().replace("seed = 12345678", f"seed = {12345678 + i}"))
    return folder


CORPUS = ROOT.parent / "shared" / "corpus" / "dxf"
# realistic drawings of the corpus, each with a drawn route and its settings: the first two as
# tests/integration/test_dxf_route.py routes them, the others between points outside the part
REAL = {
    "trimesh_1002_tray_bottom.dxf": (
        [(12.0, 11.0), (13, 26), (30, 26), (31.5, 24.0)],
        "[curve]\norder = 4\ncontrol_points = 7\n[cost]\ntolerance = 0.25\n[anneal]\nseed = 12345678\n",
    ),
    "ezdxf_forms.dxf": (
        [(-260, -647), (-150, -647), (-95, -647), (-65, -620), (-40, -585), (50, -585), (150, -575), (250, -572)]
        + [(350, -572), (450, -572), (550, -572), (650, -572), (800, -572)],
        '[cost]\ntolerance = 2.0\n[anneal]\nseed = 12345678\neps_max = "0.5%"\n',
    ),
    "trimesh_LM2_plate.dxf": (
        [(-215, -60), (-215, 215), (215, 215), (215, 60)],
        "[cost]\ntolerance = 3.0\n[anneal]\nseed = 1\n",
    ),
    "trimesh_wrench.dxf": ([(2.85, 4.35), (6.3, 4.35), (6.3, 5.45)], "[cost]\ntolerance = 0.03\n[anneal]\nseed = 1\n"),
    "openscad_polygon-many-holes.dxf": (
        [(20, 15), (13, 60), (20, 118)],
        "[cost]\ntolerance = 0.5\n[anneal]\nseed = 1\n",
    ),
}


def real_designs(folder: Path) -> Path | None:
    """A design folder of the corpus's realistic drawings (REAL: read in place, written here with
    their PATH and settings added), or None when the corpus is not next to the repository."""
    import ezdxf

    if not all((CORPUS / name).is_file() for name in REAL):
        return None
    folder.mkdir()
    for name, (path, settings) in REAL.items():
        doc = ezdxf.readfile(CORPUS / name)
        doc.modelspace().add_lwpolyline(path, dxfattribs={"layer": "PATH"})
        doc.saveas(folder / name)
        (folder / name).with_suffix(".toml").write_text(settings)
    return folder


def batch_seconds(folder: Path, designs: Path, repeat: int = 1) -> dict:
    """``splinesynth batch DESIGNS`` with the default formats, without the previews, and with
    dxf,json (the three in turn, ``repeat`` rounds, medians): wall seconds, and the CPU seconds of
    the command and its workers (``<label>_cpu``: steadier than the wall time on a shared machine);
    and the medians of each round's ratios (``<label>_over``, ``previews_over``: default against
    no previews), which the machine's drift between rounds does not move as it moves the times."""
    runs: dict[str, list[float]] = {}
    for _ in range(repeat):
        for label, extra in (
            ("default", []),
            ("no_png", ["--formats", "dxf,json,rrd"]),
            ("dxf_json", ["--formats", "dxf,json"]),
        ):
            target = folder / f"batch_{designs.name}_{label}"
            shutil.rmtree(target, ignore_errors=True)
            command = [sys.executable, "-m", "splinesynth", "batch", str(designs), "-o", str(target), *extra]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            subprocess.run(command, capture_output=True, text=True)  # data/designs/broken fails on purpose
            runs.setdefault(label, []).append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
            runs.setdefault(f"{label}_cpu", []).append(cpu)
    out = {key: statistics.median(values) for key, values in runs.items()}
    paired = (  # (name, measured, base): each round against the same round's base, so the drift cancels
        ("default", "default", "dxf_json"),
        ("no_png", "no_png", "dxf_json"),
        ("default_cpu", "default_cpu", "dxf_json_cpu"),
        ("previews", "default", "no_png"),
    )
    for name, measured, base in paired:
        out[f"{name}_over"] = statistics.median(a / b - 1 for a, b in zip(runs[measured], runs[base]))
    out["rounds"] = repeat
    return out


def batch_lines(title: str, batch: dict, limit: float) -> list[str]:
    """The table of one folder's three batches: medians of the times, and of each round's ratios."""
    over = 100 * batch["default_over"]
    return [
        "",
        f"| {title} ({batch['rounds']} rounds) | seconds | CPU seconds (command and workers) |",
        "|---|---:|---:|",
        f"| default formats (dxf, json, png, rrd) | {batch['default']:.1f} ({over:+.1f} % over dxf,json"
        f"{'' if over <= limit else ', over ' + format(limit, 'g')}) "
        f"| {batch['default_cpu']:.1f} ({100 * batch['default_cpu_over']:+.1f} %) |",
        f"| `--formats dxf,json,rrd` (no previews) | {batch['no_png']:.1f} "
        f"(the previews: {100 * batch['previews_over']:+.1f} %) | {batch['no_png_cpu']:.1f} |",
        f"| `--formats dxf,json` | {batch['dxf_json']:.1f} | {batch['dxf_json_cpu']:.1f} |",
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="write_rrd and preview repetitions (median)")
    parser.add_argument("--synth-repeat", type=int, default=1, help="synthesis repetitions after a warm-up (median)")
    parser.add_argument("--cli-repeat", type=int, default=1, help="end-to-end repetitions (0: skip)")
    parser.add_argument("--batch", action="store_true", help="also time batches of data/designs and of big drawings")
    parser.add_argument("--batch-repeat", type=int, default=1, help="rounds of the three batches (median)")
    parser.add_argument(
        "--designs-repeat", type=int, default=None, help="rounds for data/designs (default: --batch-repeat)"
    )
    parser.add_argument(
        "--real-repeat", type=int, default=None, help="rounds for the corpus drawings (default: --batch-repeat)"
    )
    parser.add_argument("--limit", type=float, default=10.0, help="allowed cost of log and preview, percent")
    parser.add_argument("--no-save", action="store_true", help="print the tables only (no results.json, no README)")
    args = parser.parse_args(argv)

    load = os.getloadavg()[0]
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in DRAWINGS:
            rows[name] = measure_drawing(name, Path(tmp), args.repeat, args.synth_repeat, args.cli_repeat)
        batch = {}
        if args.batch:
            designs_repeat = args.designs_repeat or args.batch_repeat  # its batches take ~3 s: more rounds
            batch["designs"] = batch_seconds(Path(tmp), ROOT / "data/designs", designs_repeat)
            batch["big"] = batch_seconds(Path(tmp), big_designs(Path(tmp) / "big"), args.batch_repeat)
            real = real_designs(Path(tmp) / "real")
            if real is not None:
                batch["real"] = batch_seconds(Path(tmp), real, args.real_repeat or args.batch_repeat)

    def share(seconds: float, of: float) -> str:
        percent = 100.0 * seconds / of
        return (
            f"{seconds:.3f} s ({percent:.1f} %{'' if percent <= args.limit else ', over ' + format(args.limit, 'g')})"
        )

    lines = [
        f"Run log and preview against the synthesis on 1,000-piece drawings (load average {load:.1f} at the start;",
        f"in process, rerun and the preview imported, kernels compiled: synthesis median of {args.synth_repeat} after a",
        f"warm-up run, write_rrd and preview median of {args.repeat}; percentages of the synthesis; writer process:",
        "what the command waits for after the result when the run-log process writes the files, its imports done):",
        "",
        "| drawing | pieces (obstacles) | synthesize | write_rrd | PNG preview, drawn whole | PNG preview, drawn "
        "ahead | writer process: .rrd | writer process: .rrd + .png | .rrd |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name}{'' if r['feasible'] else ' (infeasible)'} | {r['pieces']} ({r['obstacles']}) "
            f"| {r['synthesize_s']:.3f} s | {share(r['write_rrd_s'], r['synthesize_s'])} "
            f"| {share(r['preview_s'], r['synthesize_s'])} | {share(r['preview_ahead_s'], r['synthesize_s'])} "
            f"| {share(r['writer_rrd_s'], r['synthesize_s'])} "
            f"| {share(r['writer_rrd_png_s'], r['synthesize_s'])} | {r['rrd_kib']:.0f} KiB |"
        )
    if args.cli_repeat:
        lines += [
            "",
            f"End to end, `splinesynth synth` in a fresh process (median of {args.cli_repeat}; the run log is written",
            "by a second process started with the command):",
            "",
            "| drawing | `--no-rrd` | default (+ .rrd) | + .rrd + .png |",
            "|---|---:|---:|---:|",
        ]
        for name, r in rows.items():
            plain = r["cli_plain_s"]
            lines.append(
                f"| {name} | {plain:.2f} s | {r['cli_rrd_s']:.2f} s ({100 * (r['cli_rrd_s'] / plain - 1):+.0f} %) "
                f"| {r['cli_rrd_png_s']:.2f} s ({100 * (r['cli_rrd_png_s'] / plain - 1):+.0f} %) |"
            )
    if batch:
        lines += batch_lines("`splinesynth batch data/designs` (15 small designs)", batch["designs"], args.limit)
        lines += batch_lines("a batch of 6 drawings of the 1,000-piece class", batch["big"], args.limit)
        if "real" in batch:
            title = f"a batch of the corpus's {len(REAL)} realistic drawings, a route drawn on each"
            lines += batch_lines(title, batch["real"], args.limit)
    if args.no_save:
        print(f"Machine: {report.machine()}\n\n" + "\n".join(lines))
        return 0
    report.publish("overhead", lines, {"load_average": load, "drawings": rows, "batch": batch})
    report.update_readme("overhead", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
