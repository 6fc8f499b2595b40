"""What the run log costs a fig09 run. The target is on what a user waits for: the wall time of
``splinesynth synth`` in a fresh process, with the log against ``--no-rrd`` (the CLI writes the
log from a second process started with the command, so its imports overlap the run).
Also shown, in process with everything imported: synthesis alone and ``write_rrd`` alone, and
the hand-over to the writer process. Prints a markdown table (target met or MISSED).

    .venv/bin/python benchmarks/runlog_overhead.py [--case data/paper/fig09.dxf] [--repeat 7]
"""

from __future__ import annotations

import argparse
import dataclasses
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
from splinesynth.io.runlog.curve import write_rrd

ROOT = Path(__file__).resolve().parents[1]
IMPORT_RERUN = "import time; t = time.perf_counter(); import rerun; print(time.perf_counter() - t)"
# what a process that has splinesynth loaded pays before its first run log: rerun's bindings, pyarrow, the catalog
IMPORT_WRITER = (
    "import time, splinesynth; t = time.perf_counter(); from splinesynth.io.runlog.curve import warm_up_imports; "
    "warm_up_imports(); print(time.perf_counter() - t)"
)


def median_seconds(func: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def import_seconds(repeat: int, code: str = IMPORT_RERUN) -> float:
    """The seconds ``code`` prints in fresh interpreters (median): ``import rerun`` by default."""
    runs = [
        float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout)
        for _ in range(repeat)
    ]
    return statistics.median(runs)


def long_trace(result: ss.Result, rows: int) -> ss.Result:
    """The same run with its trace repeated to ``rows`` outer loops (to show how logging scales)."""
    trace = result.trace
    index = np.arange(rows) % len(trace)
    arrays = {
        f.name: getattr(trace, f.name)[index]
        for f in dataclasses.fields(trace)
        if isinstance(getattr(trace, f.name), np.ndarray)
    }
    return dataclasses.replace(result, trace=dataclasses.replace(trace, **arrays))


CLI_REPEAT = 7


def cli_seconds(case: Path, out: Path, extra: list[str], repeat: int) -> float | None:
    """End-to-end ``splinesynth synth`` in a fresh process, or None when the CLI lacks ``--no-rrd``."""
    base = [sys.executable, "-m", "splinesynth", "synth", str(case), "-o", str(out)]
    probe = subprocess.run([*base[:4], "--help"], capture_output=True, text=True)
    if probe.returncode != 0 or "--no-rrd" not in probe.stdout:
        return None
    return median_seconds(lambda: subprocess.run([*base, *extra], check=True, capture_output=True), repeat)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", type=Path, default=ROOT / "data/paper/fig09.dxf")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--limit", type=float, default=10.0, help="allowed overhead in percent")
    args = parser.parse_args(argv)

    problem = ss.load_problem(args.case)
    result = ss.synthesize(problem)  # compiles (or loads) the kernels
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "run.rrd"
        write_rrd(result, rrd)  # its imports; the catalog made (and kept) or loaded
        synth = median_seconds(lambda: ss.synthesize(problem), args.repeat)
        log = median_seconds(lambda: write_rrd(result, rrd), args.repeat)
        size = rrd.stat().st_size
        longer = long_trace(result, problem.anneal.outer_max)
        log_long = median_seconds(lambda: write_rrd(longer, rrd), args.repeat)
        cli_plain = cli_seconds(args.case, Path(tmp) / "a.dxf", ["--no-rrd"], CLI_REPEAT)
        cli_logged = cli_seconds(args.case, Path(tmp) / "b.dxf", [], CLI_REPEAT) if cli_plain is not None else None
    imported = import_seconds(3)
    writer = import_seconds(3, IMPORT_WRITER)
    in_process = 100.0 * log / synth
    overhead = 100.0 * (cli_logged - cli_plain) / cli_plain if cli_logged else in_process

    steps, evaluations = len(result.trace), result.evaluations
    lines = [
        f"Run-log overhead on {args.case.name} ({steps} outer loops, {evaluations} evaluations):",
        "",
        "| measure | seconds | note |",
        "|---|---:|---|",
        f"| synthesize | {synth:.4f} | median of {args.repeat}, kernels compiled |",
        f"| write_rrd, {steps} steps | {log:.4f} | its imports done; file {size / 1024:.0f} KiB |",
        f"| write_rrd, {problem.anneal.outer_max} steps | {log_long:.4f} | the trace repeated to outer_max |",
        f"| the writer's imports | {writer:.3f} | rerun's bindings, pyarrow, the catalog: once per process, not in the overhead |",
        f"| import rerun | {imported:.3f} | not imported to write once the catalog is kept (`make setup`) |",
    ]
    if cli_plain is not None and cli_logged is not None:
        lines += [
            f"| `splinesynth synth --no-rrd` | {cli_plain:.3f} | fresh process, median of {CLI_REPEAT} |",
            f"| `splinesynth synth` (+ .rrd) | {cli_logged:.3f} | fresh process, median of {CLI_REPEAT} |",
        ]
    verdict = "target met" if overhead <= args.limit else f"target ({args.limit:g}%) MISSED"
    lines.append(
        f"| in process: write_rrd / synthesize | {in_process:.1f}% | what the log would add without the writer process |"
    )
    lines.append(f"| **logging overhead, end to end** | **{overhead:+.1f}%** | the user's wall time, {verdict} |")
    markdown = "\n".join(lines)
    print(markdown)
    report.save(
        "runlog",
        dict(
            synthesize_s=synth,
            write_rrd_s=log,
            write_rrd_long_s=log_long,
            import_rerun_s=imported,
            writer_imports_s=writer,
            overhead_percent=overhead,
            cli_plain_s=cli_plain,
            cli_logged_s=cli_logged,
        ),
    )
    report.update_readme("runlog", markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
