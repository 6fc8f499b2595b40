"""What each addition beyond the paper buys, on the paper cases: the clearance guarantee (share
of runs whose continuous curve keeps the tolerance, certified), the local polish, restarts and
variable knots (median final cost). Prints markdown, writes results.json and the README block."""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

import splinesynth as ss  # noqa: E402
from splinesynth.geometry.clearance import certified_clearance  # noqa: E402
from splinesynth.geometry.obstacles import pack_obstacles  # noqa: E402

PAPER = report.ROOT / "data" / "paper"
CASES = ["fig05", "fig06", "fig08", "fig09", "fig11", "fig12", "fig14"]
SEEDS = [453675415, 12345678, 87654321, 462383, 9725, 29, 19483, 675391, 583, 1]


def runs(case: str, **sections) -> list[ss.Result]:
    problem = ss.load_problem(PAPER / f"{case}.dxf", **sections)
    return [ss.synthesize(problem, seed=s) for s in SEEDS]


def certified_share(results: list[ss.Result]) -> float:
    ok = 0
    for r in results:
        packed = pack_obstacles(r.problem.obstacles, r.problem.cost.tolerance)
        ok += certified_clearance(r.curve, packed).distance >= r.problem.cost.tolerance
    return ok / len(results)


def median_cost(results: list[ss.Result]) -> float:
    return statistics.median(r.cost["total"] for r in results)


def main() -> int:
    single = {"restarts": 1, "polish": False, "guarantee": False, "routes": 0}
    lines = [
        "| case | sampled only: certified >= t | guaranteed: certified >= t | single run | + polish | "
        "4 restarts + polish | + variable knots | guaranteed (default) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    data = {}
    for case in CASES:
        raw = runs(case, anneal=single)
        polished = runs(case, anneal={**single, "polish": True})
        restarted = runs(case, anneal={"guarantee": False})
        knots = runs(case, anneal={"guarantee": False}, curve={"variable_knots": True})
        default = runs(case)
        row = dict(
            sampled_share=certified_share(raw),
            guaranteed_share=certified_share(default),
            single=median_cost(raw),
            polish=median_cost(polished),
            restarts=median_cost(restarted),
            variable_knots=median_cost(knots),
            guaranteed=median_cost(default),
            guaranteed_ms=statistics.median(r.seconds for r in default) * 1e3,
        )
        data[case] = row
        lines.append(
            f"| {case} | {100 * row['sampled_share']:.0f}% | {100 * row['guaranteed_share']:.0f}% | "
            f"{row['single']:.3f} | {row['polish']:.3f} | {row['restarts']:.3f} | "
            f"{row['variable_knots']:.3f} | {row['guaranteed']:.3f} ({row['guaranteed_ms']:.0f} ms) |"
        )
    markdown = (
        f"Machine: {report.machine()}; {len(SEEDS)} seeds per case, median final cost "
        f"(the cost of the N samples; the guaranteed curve pays for keeping t between them).\n\n" + "\n".join(lines)
    )
    print(markdown)
    report.save("improvements", data)
    report.update_readme("improvements", markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
