"""Cost evaluations per second against the number of convex obstacle pieces (scattered over the
domain) and against the sample count N, with the spatial grid and, for contrast, with one cell
(every sample tests every piece's box: the bounding-box cull alone)."""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

import splinesynth as ss  # noqa: E402
from splinesynth.geometry.obstacles import Obstacle  # noqa: E402
from splinesynth.pipeline.curve import kernel_inputs  # noqa: E402
from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost  # noqa: E402
from splinesynth.pipeline.kernels.types import CostInputs  # noqa: E402
from splinesynth.pipeline.search import KernelInputs  # noqa: E402

DOMAIN = 100.0


def scattered_squares(count: int, seed: int = 1) -> list[Obstacle]:
    """``count`` small rotated squares at random places in a DOMAIN x DOMAIN square."""
    rng = np.random.default_rng(seed)
    size = 0.6 * DOMAIN / np.sqrt(max(count, 1)) / 2
    out = []
    for center, angle in zip(rng.uniform(0, DOMAIN, (count, 2)), rng.uniform(0, np.pi / 2, count)):
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * size * 0.5
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        out.append(Obstacle.from_polygon(center + corners @ rot.T))
    return out


@njit(cache=True)
def cost_loop(P, n, basis, cost):
    """n cost evaluations in compiled code (P nudged each time), for the evaluations/s figures."""
    scratch = make_scratch(basis.first.size, P.shape[1])
    acc = 0.0
    for _ in range(n):
        P[1, 1] += 1e-9
        acc += state_cost(P, basis, cost, scratch)
    return acc


def rate(problem: ss.Problem, single_cell: bool = False, seconds: float = 0.4) -> float:
    k = kernel_inputs(problem)
    scene = k.cost.scene
    if single_cell:  # one cell holding every piece: the box cull alone
        n_pieces = k.packed.boxes.shape[0]
        grid = np.array([-1e300, -1e300, 0.0, 0.0, 1.0, 1.0])
        scene = scene[:5] + (grid, np.array([0, n_pieces], dtype=np.int64), np.arange(n_pieces, dtype=np.int64))
    k = replace(k, cost=CostInputs(scene, k.cost.params))
    return evaluation_rate(problem.initial_curve.control_points.copy(), k, seconds)


def evaluation_rate(P, k: KernelInputs, seconds: float = 0.4) -> float:
    """Cost evaluations per second of the state P with kernel inputs k (its basis and cost)."""
    cost_loop(P, 10, k.basis, k.cost)
    n = 1000
    while True:
        start = time.perf_counter()
        cost_loop(P, n, k.basis, k.cost)
        elapsed = time.perf_counter() - start
        if elapsed > seconds:
            return n / elapsed
        n *= 4


def problem_with(obstacles: list[Obstacle], samples: int = 31) -> ss.Problem:
    path = [[0.0, DOMAIN / 2], [DOMAIN * 0.3, DOMAIN * 0.8], [DOMAIN * 0.7, DOMAIN * 0.2], [DOMAIN, DOMAIN / 2]]
    return ss.make_problem(
        obstacles, path, {"curve": {"order": 4, "control_points": 7}, "cost": {"samples": samples, "tolerance": 1.0}}
    )


def main() -> int:
    by_pieces = {}
    lines = [
        "| convex pieces | evaluations/s, grid | evaluations/s, box cull only | per evaluation vs 10 pieces (grid) |",
        "|---|---|---|---|",
    ]
    for count in (1, 10, 100, 1000):
        problem = problem_with(scattered_squares(count))
        with_grid, cull_only = rate(problem), rate(problem, single_cell=True)
        by_pieces[count] = dict(grid=with_grid, cull_only=cull_only)
    for count, r in by_pieces.items():
        lines.append(f"| {count} | {r['grid']:.3g} | {r['cull_only']:.3g} | {by_pieces[10]['grid'] / r['grid']:.2f}x |")
    lines += ["", "| samples N (10 pieces) | evaluations/s | samples/s |", "|---|---|---|"]
    by_samples = {}
    for samples in (31, 100, 300, 1000):
        r = rate(problem_with(scattered_squares(10), samples))
        by_samples[samples] = r
        lines.append(f"| {samples} | {r:.3g} | {r * samples:.3g} |")
    ratio = by_pieces[10]["grid"] / by_pieces[1000]["grid"]
    lines.append(f"\n1000 scattered pieces cost {ratio:.2f}x per evaluation what 10 cost (target <= 3x).")
    report.publish("scaling", lines, dict(pieces=by_pieces, samples=by_samples, ratio_1000_vs_10=ratio))
    return 0


if __name__ == "__main__":
    sys.exit(main())
