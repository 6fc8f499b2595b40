"""Throughput of ``splinesynth batch`` on generated 40-design folders (a light workload, about
0.2 s per design, and a heavy one, about 0.5 s): one worker against two (end to end, and after
the pool's start-up), the per-design overhead of the batch machinery, and the pool start-up itself
(spawn against forkserver).

Definitions (all wall clock, best of ``--repeat`` runs, the machine shared):
- start-up S(j): a batch of one design with j workers (spawn, imports, numba cache load,
  writers' warm-up, one design, the report): the fixed cost that two workers cannot halve.
- steady speedup: (T(1) - S(1)) / (T(2) - S(2)) for a 40-design folder.
- per-design overhead: on tiny designs (two outer loops), (T_batch(120) - T_batch(20)) / 100 with
  one worker, minus the same slope of a plain in-process loop (``load_problem`` + ``synthesize`` +
  ``write`` of the same formats): what the batch adds per design (hashing, task and outcome
  pickling, the worker's private copy of the inputs, writing the returned bytes, progress, the
  summary), with the synthesis and the writers themselves excluded. Tiny designs keep the noise of
  a shared machine small against the quantity measured.
The designs run one anneal each (``restarts = 1``): every design is then single-threaded and the
two workers are the only parallelism; one row shows the default (4 restarts in threads).
Results go to benchmarks/results.json (section "batch") and, if README.md has the markers, into it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import multiprocessing
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

FORMATS = "dxf,json"
SETTINGS = (
    "[curve]\ncontrol_points = 7\n[cost]\nK1 = 200.0\nK3 = 5.0\ntolerance = 0.5\n"
    'samples = {samples}\ninside = "constant"\n[anneal]\neps_max = 1.0\nalpha = 0.95\n'
    "outer_max = 300\n"
)
WORKLOADS = {"light": 301, "heavy": 601}  # samples per curve: about 0.2 s and 0.5 s per design
TINY = "[anneal]\nouter_max = 2\nrestarts = 1\n"


def make_designs(
    root: Path,
    count: int,
    restarts: int | None = 1,
    seed: int = 7,
    settings: str | None = None,
    samples: int = WORKLOADS["light"],
) -> Path:
    """``count`` drawings in 4 subfolders: 3-5 random convex obstacles across a 30-unit chord."""
    import ezdxf

    ezdxf.options.write_fixed_meta_data_for_testing = True
    rng = np.random.default_rng(seed)
    for i in range(count):
        folder = root / f"group{i % 4}"
        folder.mkdir(parents=True, exist_ok=True)
        doc = ezdxf.new("R2000")
        msp = doc.modelspace()
        for k in range(int(rng.integers(3, 6))):
            cx, cy = 5 + 20 * (k + rng.uniform(0.2, 0.8)) / 5, rng.uniform(-3, 3)
            r, n, turn = rng.uniform(1.0, 2.5), int(rng.integers(3, 8)), rng.uniform(0, np.pi)
            ring = [
                (cx + r * np.cos(turn + 2 * np.pi * j / n), cy + r * np.sin(turn + 2 * np.pi * j / n)) for j in range(n)
            ]
            msp.add_lwpolyline(ring, close=True, dxfattribs={"layer": "OBSTACLES"})
        msp.add_lwpolyline([(0, 0), (30, 0)], dxfattribs={"layer": "PATH"})
        doc.saveas(folder / f"part{i:03d}.dxf")
    extra = f"restarts = {restarts}\n" if restarts is not None else ""
    (root / "splinesynth.toml").write_text(settings or SETTINGS.format(samples=samples) + extra, encoding="utf-8")
    return root


def cpu_seconds() -> float:
    """User + system time of this process and of its finished children (the pool's workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def batch_seconds(designs: Path, jobs: int, out: Path, cpu: list | None = None) -> float:
    """Wall seconds of one batch; its CPU seconds appended to ``cpu`` when given."""
    from splinesynth.cli.main import main

    start, start_cpu = time.perf_counter(), cpu_seconds()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        status = main(["batch", str(designs), "-o", str(out), "--jobs", str(jobs), "--formats", FORMATS])
    assert status == 0
    if cpu is not None:
        cpu.append(cpu_seconds() - start_cpu)
    return time.perf_counter() - start


def loop_seconds(designs: Path, out: Path, cpu: list | None = None) -> float:
    """The same designs in a plain warm loop in this process: the synthesis and the writers."""
    import splinesynth as ss
    from splinesynth.batch.discovery import discover

    start, start_cpu = time.perf_counter(), cpu_seconds()
    for design in discover(designs):
        result = ss.synthesize(ss.load_problem(design.source, config=design.config))
        for fmt in FORMATS.split(","):
            ss.write(result, out / f"{design.output_base}.{fmt}")
    if cpu is not None:
        cpu.append(cpu_seconds() - start_cpu)
    return time.perf_counter() - start


def pool_startup(method: str) -> float:
    """Seconds until two warm workers (spawn or forkserver with splinesynth preloaded) answer."""
    from concurrent.futures import ProcessPoolExecutor

    from splinesynth.batch.task import warm_up

    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["splinesynth.batch.task", "splinesynth.pipeline.curve"])
    start = time.perf_counter()
    with ProcessPoolExecutor(2, mp_context=ctx, initializer=warm_up, initargs=(tuple(FORMATS.split(",")),)) as pool:
        list(pool.map(abs, range(2)))
    return time.perf_counter() - start


def best(repeat: int, func, *args) -> float:
    return min(func(*args) for _ in range(repeat))


def overhead(repeat: int, tmp: Path) -> dict:
    """Per-design cost of the batch machinery: slopes over tiny designs, batch minus plain loop."""
    tiny = {n: make_designs(tmp / f"tiny{n}", n, settings=TINY) for n in (20, 120)}
    wall, cpu = {}, {k: [] for k in ("r20", "r120", "b20", "b120")}
    for n, designs in tiny.items():
        wall[f"r{n}"] = best(repeat, loop_seconds, designs, tmp / "out" / f"l{n}", cpu[f"r{n}"])
        wall[f"b{n}"] = best(repeat, batch_seconds, designs, 1, tmp / "out" / f"b{n}", cpu[f"b{n}"])
    low = {k: min(v) for k, v in cpu.items()}
    slope = lambda t, k: (t[f"{k}120"] - t[f"{k}20"]) / 100  # noqa: E731
    return {
        "tiny_loop_per_design_ms": 1e3 * slope(wall, "r"),
        "tiny_batch_per_design_ms": 1e3 * slope(wall, "b"),
        "overhead_per_design_ms": 1e3 * (slope(wall, "b") - slope(wall, "r")),
        "cpu_overhead_per_design_ms": 1e3 * (slope(low, "b") - slope(low, "r")),
    }


def scaling(repeat: int, tmp: Path, startup: tuple[float, float]) -> dict:
    """One worker against two on each 40-design workload."""
    out = {}
    for name, samples in WORKLOADS.items():
        designs = make_designs(tmp / name, 40, samples=samples)
        t1, t2 = (best(repeat, batch_seconds, designs, j, tmp / "out" / f"{name}{j}") for j in (1, 2))
        out[name] = {
            "loop_per_design_ms": 1e3 * best(1, loop_seconds, designs, tmp / "out" / f"l{name}") / 40,
            "batch_1_s": t1,
            "batch_2_s": t2,
            "speedup_end_to_end": t1 / t2,
            "speedup_steady": (t1 - startup[0]) / (t2 - startup[1]),
        }
    threaded = make_designs(tmp / "threaded", 40, restarts=None)
    out["threaded"] = {f"batch_{j}_s": best(1, batch_seconds, threaded, j, tmp / "out" / f"t{j}") for j in (1, 2)}
    return out


def table(data: dict) -> str:
    verdict = lambda ok: "met" if ok else "MISSED"  # noqa: E731
    rows = [f"Batch throughput ({FORMATS}); {data['machine']}", "", "| measure | value | target |", "|---|---|---|"]
    for name in WORKLOADS:
        w = data[name]
        rows += [
            f"| {name}: 40 designs, plain loop per design | {w['loop_per_design_ms']:.0f} ms | |",
            f"| {name}: batch with 1 worker / 2 workers | {w['batch_1_s']:.2f} s / {w['batch_2_s']:.2f} s | |",
            f"| {name}: speedup end to end | {w['speedup_end_to_end']:.2f}x "
            f"| >= 1.8x: {verdict(w['speedup_end_to_end'] >= 1.8)} |",
            f"| {name}: speedup after the start-up | {w['speedup_steady']:.2f}x | |",
        ]
    t = data["threaded"]
    rows += [
        f"| start-up (a batch of 1 design): 1 worker / 2 workers | {data['startup_1_s']:.2f} s / "
        f"{data['startup_2_s']:.2f} s | |",
        f"| tiny designs, per design: plain loop / batch of 1 worker | {data['tiny_loop_per_design_ms']:.1f} ms / "
        f"{data['tiny_batch_per_design_ms']:.1f} ms | |",
        f"| batch overhead per design (synthesis and writers excluded) | {data['overhead_per_design_ms']:.1f} ms "
        f"| <= 50 ms: {verdict(data['overhead_per_design_ms'] <= 50)} |",
        f"| the same in CPU time (client + workers) | {data['cpu_overhead_per_design_ms']:.1f} ms | |",
        f"| light, default 4 restarts in threads: 1 worker / 2 workers | {t['batch_1_s']:.2f} s / "
        f"{t['batch_2_s']:.2f} s ({t['batch_1_s'] / t['batch_2_s']:.2f}x) | |",
        f"| pool start-up, 2 warm workers: spawn / forkserver (modules preloaded) | "
        f"{data['pool_startup_spawn_s']:.2f} s / {data['pool_startup_forkserver_s']:.2f} s | |",
    ]
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="batch-bench-") as tmp:
        tmp = Path(tmp)
        one = make_designs(tmp / "d1", 1)
        loop_seconds(one, tmp / "out" / "warm")  # numba cache and writers warm in this process
        startup = tuple(best(args.repeat, batch_seconds, one, j, tmp / "out" / f"s{j}") for j in (1, 2))
        data = {
            "machine": report.machine(),
            "formats": FORMATS,
            "startup_1_s": startup[0],
            "startup_2_s": startup[1],
            **overhead(args.repeat, tmp),
            **scaling(args.repeat, tmp, startup),
            "pool_startup_spawn_s": best(args.repeat, pool_startup, "spawn"),
            "pool_startup_forkserver_s": best(args.repeat, pool_startup, "forkserver"),
        }
    md = table(data)
    print(md)
    report.save("batch", data)
    report.update_readme("batch", md)


if __name__ == "__main__":
    main()
