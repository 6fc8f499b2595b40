"""Route quality (issue 14): does the shipped default find the best route, every time?

For each scene of ``route_scenes`` (a slalom, a wall with gaps, clutter of 32 pieces, a cup, a grid
of blocks) and the paper's fig09 and fig12, 20 seeds of each method; a run is valid when its
certified clearance keeps the tolerance. The best-known cost of a scene is the lowest cost of any
valid run of any method (the cost of the final curve at the problem's samples, the same function
for every method); a run is within 1% (5%) when it is valid and its cost is <= 1.01 (1.05) x that.

    .venv/bin/python benchmarks/route_quality.py [--seeds 20] [--scenes slalom cup] [--methods ...]

Methods: ``default`` (the shipped settings), ``no routes`` (the same with ``[anneal] routes = 0``:
restarts from the chord or drawn path only, as before route classes existed), and on request
(``--methods``) ``64 restarts`` (no routes, 64 restarts: more of the same search). The peers
(dual_annealing, CMA-ES) are not in this table: see ``peers.py``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import report  # noqa: E402
import route_scenes  # noqa: E402

import splinesynth as ss  # noqa: E402

METHODS: dict[str, dict[str, dict]] = {
    "default": {},
    "no routes": {"anneal": {"routes": 0}},
    "64 restarts": {"anneal": {"routes": 0, "restarts": 64}},
}


def run_method(scene: str, overrides: dict, seeds: list[int]) -> list[dict]:
    """One row per seed: cost, valid, seconds (wall time of ``synthesize``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        problem = route_scenes.problem(scene, **overrides)
        rows = []
        for seed in seeds:
            start = time.perf_counter()
            result = ss.synthesize(problem, seed=seed)
            rows.append(
                dict(
                    cost=result.cost["total"],
                    valid=bool(result.feasible),
                    seconds=time.perf_counter() - start,
                    clearance=result.clearance,
                )
            )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--scenes", nargs="*", default=[*route_scenes.SCENES, *route_scenes.PAPER])
    parser.add_argument("--methods", nargs="*", default=["default", "no routes"])
    parser.add_argument("--no-publish", action="store_true", help="print only, leave the README alone")
    args = parser.parse_args()
    seeds = list(range(1, args.seeds + 1))
    ss.synthesize(route_scenes.problem("cup"), seed=1)  # load the compiled kernels once
    lines = [
        f"{report.machine()}; {args.seeds} seeds per scene and method.",
        "",
        "| scene | method | valid | within 1% | within 5% | median cost | best-known cost | median ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    data: dict[str, dict] = {}
    for scene in args.scenes:
        runs = {m: run_method(scene, METHODS[m], seeds) for m in args.methods}
        valid_costs = [r["cost"] for rows in runs.values() for r in rows if r["valid"]]
        best = min(valid_costs) if valid_costs else float("nan")
        data[scene] = {"best_known": best, "methods": {}}
        for method, rows in runs.items():
            within = [sum(r["valid"] and r["cost"] <= f * best for r in rows) for f in (1.01, 1.05)]
            valid = sum(r["valid"] for r in rows)
            median_cost = statistics.median(r["cost"] for r in rows)
            ms = 1e3 * statistics.median(r["seconds"] for r in rows)
            data[scene]["methods"][method] = dict(
                valid=valid, within_1=within[0], within_5=within[1], median_cost=median_cost, median_ms=ms
            )
            lines.append(
                f"| {scene} | {method} | {valid}/{len(rows)} | {within[0]}/{len(rows)} | "
                f"{within[1]}/{len(rows)} | {median_cost:.4g} | {best:.4g} | {ms:.0f} |"
            )
            print(lines[-1], flush=True)
    if not args.no_publish:
        report.publish("routes", lines, data)
    else:
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
