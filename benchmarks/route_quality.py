"""Route quality (issue 14): does the shipped default find the best route, every time?

For each scene of ``route_scenes`` (a slalom, a wall with gaps, clutter of 32 pieces, a cup, a grid
of blocks) and the paper's fig09 and fig12, 20 seeds of each method; a run is valid when its
certified clearance keeps the tolerance. The best-known cost of a scene is the lowest cost of any
valid run of any method (the cost of the final curve at the problem's samples, the same function
for every method); a run is within 1% (5%) when it is valid and its cost is <= 1.01 (1.05) x that.

    .venv/bin/python benchmarks/route_quality.py [--seeds 20] [--scenes slalom cup] [--methods ...]
        [--old-commit 73d1328 | --no-old] [--no-publish]

Methods: ``default`` (the shipped settings), ``no routes`` (the same with ``[anneal] routes = 0``:
restarts from the chord or drawn path only, as before route classes existed), and on request
(``--methods``) ``64 restarts`` (no routes, 64 restarts: more of the same search). The peers
(dual_annealing, CMA-ES) are not in this table: see ``peers.py``.

``old default (73d1328)``: the shipped default of the commit before the issue's work, run in the
same run by a worker process on that commit's code (``old_default.py``, ``route_scenes_old.py``),
taking turns with today's methods in blocks of BLOCK seeds so that a drift in the machine's load
falls on all of them: the same geometry, ends, tolerance and control points; its curves ranked by
today's cost and today's certified clearance (it annealed in raw units: on the synthetic scenes
another objective).
Its valid runs count for the best-known cost like any method's. The second table holds the
issue's time target: the default's median wall time per synthesis <= 2x the old default's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import old_default  # noqa: E402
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


BLOCK = 5  # seeds per turn: each method runs this many, then the next (the old default too)
TIME_TARGET = 2.0  # issue 14: the default's wall time per synthesis <= this x the old default's


def summary(rows: list[dict], best: float) -> dict:
    """Valid and within 1% / 5% counts, median cost and median wall ms of one method's runs."""
    within = [sum(r["valid"] and r["cost"] <= f * best for r in rows) for f in (1.01, 1.05)]
    return dict(
        valid=sum(r["valid"] for r in rows),
        within_1=within[0],
        within_5=within[1],
        median_cost=statistics.median(r["cost"] for r in rows),
        median_ms=1e3 * statistics.median(r["seconds"] for r in rows),
    )


def time_row(scene: str, methods: dict, old_name: str, error: str | None) -> tuple[str, dict]:
    """The time target's row of one scene: default / old default by median wall ms, met or MISSED."""
    new_ms = methods["default"]["median_ms"]
    if error is not None:
        return f"| {scene} | {new_ms:.0f} | could not run: {error} | n/a | n/a |", {}
    old_ms = methods[old_name]["median_ms"]
    ratio = new_ms / old_ms
    verdict = "met" if ratio <= TIME_TARGET else "MISSED"
    return f"| {scene} | {new_ms:.0f} | {old_ms:.0f} | {ratio:.2f}x | {verdict} |", dict(
        time_ratio=ratio, time_target_met=ratio <= TIME_TARGET
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--scenes", nargs="*", default=[*route_scenes.SCENES, *route_scenes.PAPER])
    parser.add_argument("--methods", nargs="*", default=["default", "no routes"])
    parser.add_argument("--old-commit", default=old_default.DEFAULT_COMMIT, help="the commit whose default is timed")
    parser.add_argument("--no-old", action="store_true", help="skip the old default (and the time target)")
    parser.add_argument("--no-publish", action="store_true", help="print only, leave the README alone")
    args = parser.parse_args()
    seeds = list(range(1, args.seeds + 1))
    try:
        old = None if args.no_old else old_default.OldDefault(args.old_commit)
    except ValueError as bad:
        parser.error(f"--old-commit: {bad}")
    ss.synthesize(route_scenes.problem("cup"), seed=1)  # load the compiled kernels once
    old_name = f"old default ({args.old_commit})"
    lines = [
        f"{report.machine()}; {args.seeds} seeds per scene and method.",
        "",
        "| scene | method | valid | within 1% | within 5% | median cost | best-known cost | median ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    times = [
        f"| scene | default median ms | {old_name} median ms | default / old default | target <= {TIME_TARGET:g}x |",
        "|---|---|---|---|---|",
    ]
    data: dict[str, dict] = {}
    try:
        for scene in args.scenes:
            runs: dict[str, list[dict]] = {m: [] for m in args.methods}
            facts: dict = {}
            old_rows: list[dict] = []
            for block in (seeds[i : i + BLOCK] for i in range(0, len(seeds), BLOCK)):  # interleaved: the
                for m in args.methods:  # machine's load drifts, and each method sees the same drift
                    runs[m] += run_method(scene, METHODS[m], block)
                if old is not None and "error" not in facts:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        rows, facts = old.run(scene, route_scenes.problem(scene), block)
                    old_rows += rows
            if old_rows and "error" not in facts:
                runs[old_name] = old_rows
            valid_costs = [r["cost"] for rows in runs.values() for r in rows if r["valid"]]
            best = min(valid_costs) if valid_costs else float("nan")
            best_by = next((m for m, rows in runs.items() for r in rows if r["valid"] and r["cost"] == best), "")
            data[scene] = {"best_known": best, "best_known_by": best_by, "methods": {}}
            for method, rows in runs.items():
                s = data[scene]["methods"][method] = summary(rows, best)
                n = len(rows)
                lines.append(
                    f"| {scene} | {method} | {s['valid']}/{n} | {s['within_1']}/{n} | {s['within_5']}/{n} | "
                    f"{s['median_cost']:.4g} | {best:.4g} | {s['median_ms']:.0f} |"
                )
                print(lines[-1], flush=True)
            if old is None:
                continue
            error = facts.get("error")
            if error is not None:
                lines.append(f"| {scene} | {old_name} | could not run: {error} | | | | | |")
                print(lines[-1], flush=True)
            else:
                old_rows = runs[old_name]
                data[scene]["methods"][old_name].update(
                    own_valid=sum(r["old_valid"] for r in old_rows),
                    own_median_cost=statistics.median(r["old_cost"] for r in old_rows),
                    warmup_seconds=facts["warmup_seconds"],
                )
            if "default" in runs:
                row, verdict = time_row(scene, data[scene]["methods"], old_name, error)
                times.append(row)
                data[scene].update(verdict)
    finally:
        if old is not None:
            old.close()
    if old is not None and "default" in args.methods:
        lines += [
            "",
            f"Time target (issue 14): the default's median wall ms per synthesis over that of the old default "
            f"(commit {old.tree.name[:7]}, the shipped default before route classes, timed in the same run in a "
            f"worker process on that commit's code, after one warm-up synthesis per scene and block of {BLOCK} seeds, "
            "the methods taking turns block by block; its curves costed and "
            "certified by today's code above). Wall times on a shared machine: noisy.",
            "",
            *times,
        ]
    if not args.no_publish:
        report.publish("routes", lines, data)
    else:
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
