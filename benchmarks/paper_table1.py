"""The paper's Table 1 and its hybrid-vs-geometric ablation on our fig05/fig06, plus the timing
targets of the core issue: warm wall time per synthesis, cost-kernel throughput, and the on-disk
JIT cache (a second process compiles nothing). Prints markdown, writes results.json and README."""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402
from scaling import rate  # noqa: E402

import splinesynth as ss  # noqa: E402

PAPER = report.ROOT / "data" / "paper"
CASE_A = [453675415, 12345678, 87654321, 462383, 9725]
CASE_B = [12345678, 29, 19483, 675391, 583]
BOX_TOP = 16.0
SINGLE_RUN = {"restarts": 1, "polish": False, "guarantee": False, "routes": 0}  # the paper's single anneal, as it was


def over_the_obstacle(result: ss.Result) -> bool:
    points = result.curve.evaluate(result.curve.sample_parameters(200))
    return bool(np.all(points[(points[:, 0] > 8) & (points[:, 0] < 16), 1] > BOX_TOP))


def table1() -> tuple[list[dict], str]:
    rows = []
    for case, name, seeds in (("A", "fig05", CASE_A), ("B", "fig06", CASE_B)):
        problem = ss.load_problem(PAPER / f"{name}.dxf", anneal=SINGLE_RUN)
        ss.synthesize(problem, seed=1)  # load the compiled kernels before timing
        for seed in seeds:
            r = ss.synthesize(problem, seed=seed)
            rows.append(
                dict(
                    case=case,
                    seed=seed,
                    points=r.curve.control_points[1:-1].round(2).tolist(),
                    cost=r.cost["total"],
                    evaluations=r.evaluations,
                    ms=r.seconds * 1e3,
                    over=over_the_obstacle(r),
                )
            )
    lines = [
        "| case | seed | interior control points | final cost | evaluations | ms | over the obstacle |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        pts = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in row["points"])
        lines.append(
            f"| {row['case']} | {row['seed']} | {pts} | {row['cost']:.3f} | {row['evaluations']} | "
            f"{row['ms']:.1f} | {'yes' if row['over'] else 'no'} |"
        )
    costs = [r["cost"] for r in rows]
    lines.append(
        f"\n{sum(r['over'] for r in rows)}/10 runs end over the obstacle; final cost "
        f"{min(costs):.3f}-{max(costs):.3f} (spread {100 * (max(costs) / min(costs) - 1):.1f}%)."
    )
    return rows, "\n".join(lines)


def evaluations_to_within(result: ss.Result, share: float = 0.01) -> int:
    """Evaluations until the best cost first came within ``share`` of the run's final cost."""
    t = result.trace
    return int(t.evaluations[int(np.argmax(t.best_cost <= (1 + share) * result.cost["total"]))])


def ablation(seeds: list[int]) -> tuple[dict, str]:
    out, lines = (
        {},
        [
            "| case | schedule | median evaluations to within 1% of the final cost | median evaluations "
            "(whole run) | median final cost | over the obstacle | median ms |",
            "|---|---|---|---|---|---|---|",
        ],
    )
    for name in ("fig05", "fig06"):
        base = ss.load_problem(PAPER / f"{name}.dxf", anneal=SINGLE_RUN)
        for schedule in ("hybrid", "geometric"):
            problem = replace(base, anneal=replace(base.anneal, schedule=schedule))
            results = [ss.synthesize(problem, seed=s) for s in seeds]
            stats = dict(
                to_1pct=statistics.median(evaluations_to_within(r) for r in results),
                evaluations=statistics.median(r.evaluations for r in results),
                cost=statistics.median(r.cost["total"] for r in results),
                over=sum(over_the_obstacle(r) for r in results),
                ms=statistics.median(r.seconds for r in results) * 1e3,
            )
            out[f"{name}/{schedule}"] = stats
            lines.append(
                f"| {name} | {schedule} | {stats['to_1pct']:.0f} | {stats['evaluations']:.0f} | "
                f"{stats['cost']:.3f} | {stats['over']}/{len(seeds)} | {stats['ms']:.1f} |"
            )
        geo, hyb = out[f"{name}/geometric"], out[f"{name}/hybrid"]
        out[f"{name}/ratio"] = geo["to_1pct"] / hyb["to_1pct"]
        lines.append(
            f"| {name} | geometric / hybrid | {geo['to_1pct'] / hyb['to_1pct']:.2f}x | "
            f"{geo['evaluations'] / hyb['evaluations']:.2f}x | | | |"
        )
    return out, "\n".join(lines)


def warm_wall(name: str, seeds: list[int]) -> float:
    problem = ss.load_problem(PAPER / f"{name}.dxf")
    ss.synthesize(problem, seed=1)  # JIT warm-up (or cache load)
    walls = []
    for seed in seeds:
        start = time.perf_counter()
        ss.synthesize(problem, seed=seed)
        walls.append(time.perf_counter() - start)
    return statistics.median(walls)


def kernel_rate(name: str = "fig05") -> float:
    """Cost evaluations per second on one core (best of three timings)."""
    problem = ss.load_problem(PAPER / f"{name}.dxf")
    return max(rate(problem) for _ in range(3))


def process_wall(tmp: Path) -> tuple[float, float, bool]:
    """Wall time of two `splinesynth synth fig05` processes; whether the second saved nothing new."""
    cmd = [sys.executable, "-m", "splinesynth", "synth", str(PAPER / "fig05.dxf"), "-o", str(tmp / "f.dxf"), "--no-rrd"]
    env = dict(__import__("os").environ, NUMBA_DEBUG_CACHE="1")
    walls, logs = [], []
    for _ in range(2):
        start = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
        walls.append(time.perf_counter() - start)
        logs.append(done.stdout + done.stderr)
    return walls[0], walls[1], "data saved to" not in logs[1]


def main() -> int:
    import tempfile

    rows, t1 = table1()
    abl, abl_md = ablation(CASE_A + CASE_B)
    fig05 = warm_wall("fig05", list(range(1, 41)))
    fig09 = warm_wall("fig09", list(range(1, 21)))
    evals_per_s = kernel_rate()
    with tempfile.TemporaryDirectory() as tmp:
        first, second, cached = process_wall(Path(tmp))
    timing = [
        "| measure | target | measured |",
        "|---|---|---|",
        f"| fig05 median wall per synthesis (warm) | <= 20 ms | {fig05 * 1e3:.1f} ms |",
        f"| fig09 median wall per synthesis (warm) | <= 100 ms | {fig09 * 1e3:.1f} ms |",
        f"| cost kernel, N = 31, one obstacle | >= 1e6 evaluations/s | {evals_per_s:.3g} evaluations/s |",
        f"| `splinesynth synth fig05` process, 1st / 2nd run | 2nd does not recompile | "
        f"{first:.2f} s / {second:.2f} s, {'no recompilation' if cached else 'RECOMPILED'} |",
    ]
    md = "\n\n".join(
        [
            f"Machine: {report.machine()}",
            "**Table 1** (paper: 10/10 over the obstacle, cost 2.64-2.95)",
            t1,
            "**Hybrid vs geometric schedule** (the paper's ablation: same cost, ~4-5x the time), seeds of both cases",
            abl_md,
            "**Timing targets**",
            "\n".join(timing),
        ]
    )
    print(md)
    report.save(
        "paper",
        dict(
            machine=report.machine(),
            table1=rows,
            ablation=abl,
            fig05_ms=fig05 * 1e3,
            fig09_ms=fig09 * 1e3,
            kernel_rate=evals_per_s,
            process_first_s=first,
            process_second_s=second,
            cached=cached,
        ),
    )
    report.update_readme("paper", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
