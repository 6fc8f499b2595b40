"""What a user waits for: ``splinesynth synth data/paper/fig05.dxf -o OUT.dxf --no-rrd`` as a fresh
process, wall time and peak memory, the first time (numba compiles every kernel) and after (the
kernels load from numba's on-disk cache).

Each run gets NUMBA_CACHE_DIR pointing at one temporary directory that starts empty, so the first
run compiles whatever caches already sit beside splinesynth's modules, and the later runs load what
it wrote there. Peak memory is the process's maximum resident set size and CPU time its user +
system time, both from ``os.wait4`` (CPU time is what a loaded machine changes least). Where the
cached run's time goes is measured in one more fresh process with the same cache, step by step:
the interpreter's start (``python -c pass``), ``import splinesynth``, reading the problem, the first
synthesis (it imports numba, which loads the cached kernels at their first call), a second synthesis
(the search alone); what the command spends beyond those is the CLI itself (its imports, its
warm-up synthesis, writing the DXF, the interpreter's exit).

    .venv/bin/python benchmarks/whole_process.py [--warm 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

CASE = report.ROOT / "data" / "paper" / "fig05.dxf"
TARGET_WARM_S = 2.0
STEPS = """
import time
t0 = time.perf_counter()
import splinesynth as ss
t1 = time.perf_counter()
problem = ss.load_problem({case!r})
t2 = time.perf_counter()
ss.synthesize(problem)
t3 = time.perf_counter()
ss.synthesize(problem)
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""
STEP_NAMES = (
    "import splinesynth",
    "ss.load_problem (reads the DXF and sidecar)",
    "first synthesis (imports numba, loads the kernels)",
    "second synthesis (search only)",
)


@dataclass(frozen=True)
class ProcessRun:
    """One finished process: wall seconds, CPU (user + system) seconds, peak resident set in MiB,
    its output."""

    seconds: float
    cpu_seconds: float
    peak_mib: float
    stdout: str


def run_process(cmd: list[str], env: dict[str, str], cwd: Path) -> ProcessRun:
    """Run cmd to completion; its own rusage (os.wait4) gives the peak memory of that process alone."""
    with tempfile.TemporaryFile("w+") as out:
        start = time.perf_counter()
        child = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=out, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(child.pid, 0)
        seconds = time.perf_counter() - start
        child.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read()
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {child.returncode}:\n{text}")
    return ProcessRun(seconds, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, text)  # KiB on Linux


def cache_files(folder: Path) -> int:
    """numba cache files (index .nbi and data .nbc) under folder."""
    return sum(1 for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warm", type=int, default=5, help="cached runs to take the median of")
    parser.add_argument("--print-only", action="store_true", help="leave results.json and README.md alone")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        cache = tmp / "numba-cache"
        cache.mkdir()
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
        cmd = [sys.executable, "-m", "splinesynth", "synth", str(CASE), "-o", str(tmp / "out.dxf"), "--no-rrd"]
        bare = min(run_process([sys.executable, "-c", "pass"], env, tmp).seconds for _ in range(3))
        first = run_process(cmd, env, tmp)
        written_first = cache_files(cache)
        warm = [run_process(cmd, env, tmp) for _ in range(args.warm)]
        written_warm = cache_files(cache) - written_first
        steps = [
            float(x) for x in run_process([sys.executable, "-c", STEPS.format(case=str(CASE))], env, tmp).stdout.split()
        ]
    second = warm[0]
    warm_s = statistics.median(r.seconds for r in warm)
    warm_cpu = statistics.median(r.cpu_seconds for r in warm)
    warm_mib = max(r.peak_mib for r in warm)

    def row(label: str, wall: float, cpu: float, mib: float, files: str) -> str:
        return f"| {label} | {wall:.2f} | {cpu:.2f} | {mib:.0f} | {files} |"

    verdict = "met" if warm_s <= TARGET_WARM_S else f"MISSED by {warm_s - TARGET_WARM_S:.2f} s"
    cli_rest = warm_s - bare - sum(steps)
    md = "\n".join(
        [
            f"Machine: {report.machine()}",
            "",
            f"`splinesynth synth {CASE.relative_to(report.ROOT)} -o out.dxf --no-rrd`, a fresh process each time:",
            "",
            "| run | wall s | CPU s | peak RSS MiB | numba cache files written |",
            "|---|---|---|---|---|",
            row(
                "first (empty numba cache: compiles)",
                first.seconds,
                first.cpu_seconds,
                first.peak_mib,
                str(written_first),
            ),
            row("second (cached)", second.seconds, second.cpu_seconds, second.peak_mib, str(written_warm)),
            row(f"cached, median of {args.warm} (peak RSS: max)", warm_s, warm_cpu, warm_mib, "-"),
            "",
            "Where a cached run's wall time goes (one more fresh process, same cache):",
            "",
            "| step | s |",
            "|---|---|",
            f"| interpreter start (`python -c pass`) | {bare:.3f} |",
            *(f"| {name} | {x:.3f} |" for name, x in zip(STEP_NAMES, steps)),
            f"| the CLI's own work (its imports, warm-up, writing the DXF, exit): cached median minus the above "
            f"| {cli_rest:.3f} |",
            "",
            f"Target: warm whole process <= {TARGET_WARM_S:g} s: {warm_s:.2f} s, {verdict}; "
            f"compiling costs {first.seconds - warm_s:.1f} s once.",
        ]
    )
    print(md)
    if not args.print_only:
        report.save(
            "process",
            dict(
                machine=report.machine(),
                target_warm_s=TARGET_WARM_S,
                first_s=first.seconds,
                first_cpu_s=first.cpu_seconds,
                first_peak_mib=first.peak_mib,
                second_s=second.seconds,
                second_cpu_s=second.cpu_seconds,
                second_peak_mib=second.peak_mib,
                warm_s=warm_s,
                warm_cpu_s=warm_cpu,
                warm_peak_mib=warm_mib,
                cache_files_first=written_first,
                cache_files_warm=written_warm,
                interpreter_s=bare,
                steps_s=dict(zip(STEP_NAMES, steps)),
                cli_rest_s=cli_rest,
            ),
        )
        report.update_readme("process", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
