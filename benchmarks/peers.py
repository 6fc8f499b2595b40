"""Side by side with the alternatives a user would pick instead, on the same cost function.

On data/paper/fig05, fig09 and fig12, every method minimizes our compiled cost kernel (wrapped as a
Python callable of the control points for the peers) over the free control points:

* **ours**: ``splinesynth.synthesize`` as it ships: 4 anneals in threads, the polish, then the
  clearance guarantee (guard samples added and the polish re-run until the continuous curve keeps
  the tolerance; this changes the objective, so the next two rows leave it out);
* **ours, search only**: the same without the guarantee (``anneal={"guarantee": False}``): it
  minimizes exactly the function the peers minimize;
* **ours, single anneal**: the compiled anneal once (``anneal_once``, the seed ``synthesize`` gives
  its first anneal; without the escalation ``synthesize`` would add), the paper's loop alone;
* **numpy port**: ``benchmarks/numpy_anneal.py``, the paper's loop in Python around the compiled
  cost: the same algorithm as the single anneal, so the gap between the two is Python's overhead;
* **dual_annealing**: ``scipy.optimize.dual_annealing`` from the initial control points, bounds =
  the bounding box of the obstacles and the initial control polygon grown on every side by 25% of
  its extent, ``maxfun`` = the budget (the table says whether the best-known curve's control
  points lie inside that box);
* **CMA-ES**: ``cma`` ask/tell from the initial control points, sigma0 = 10% of the chord, unbounded
  (it needs no box; in a trial cma's bound handling doubled its time per evaluation),
  ``maxfevals`` = the budget; when a run stops early it restarts from the same point with
  twice the population (IPOP) until the budget is spent.

Budget: the median evaluation count of our shipped default ("ours") over the seeds, the same for
both peers. The single anneal and the numpy port stop by the paper's own rule.

Definitions (over all runs of a case):

* clearance: the minimum signed distance of the continuous final curve to the obstacles, by
  ``splinesynth.geometry.clearance.certified_clearance``, the same for every method; a curve is
  valid when its clearance >= the tolerance t;
* best-known cost: the lowest final cost of any valid curve of any method and seed (of any curve
  if none is valid). Not of every curve: the kernel charges the tolerance band at N = 31 samples
  only, and a curve minimized without the guarantee sags into the band between them, which makes
  it cheaper than any valid curve on the same route; the lowest cost of any curve is shown too;
* in basin: final cost <= 1.05 x the best-known cost;
* success: in basin AND valid;
* to 1%: evaluations and wall time until the best cost so far first is <= 1.01 x the best-known
  cost. Peers: logged by the wrapper at every improvement of the best so far (between improvements
  the best does not change, so this is the per-call record). Single anneal: the first outer loop of
  its trace that is within 1% (evaluations exact at loop granularity; time = run time x that share
  of the run's evaluations). The 4-restart runs: the answer exists only at the end, so the whole
  run counts, and only if its final cost is within 1%. Medians count a run that never got there
  as infinite; aRT (average running time, as in COCO) = time spent by all runs (up to the target,
  or whole) / runs that got there. Ratios are to "ours", the shipped default.

    .venv/bin/python benchmarks/peers.py [--seeds 20] [--cases fig05 fig09 fig12]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cma  # noqa: E402
import numpy_anneal  # noqa: E402
import report  # noqa: E402
from scipy.optimize import dual_annealing  # noqa: E402

import splinesynth as ss  # noqa: E402
from splinesynth.geometry.clearance import certified_clearance  # noqa: E402
from splinesynth.pipeline.curve import cost_function, kernel_inputs  # noqa: E402

PAPER = report.ROOT / "data" / "paper"
CASES = ("fig05", "fig09", "fig12")
SEARCH_ONLY = {"guarantee": False}
SINGLE_RUN = {"restarts": 1, "polish": False, "guarantee": False, "routes": 0}
BASIN = 0.05  # in the best-known basin: within 5% of the best-known cost
WITHIN = 0.01  # "to 1%": within 1% of the best-known cost
BOX_MARGIN = 0.25  # the search box: the scene's bounding box grown on every side by this share
SIGMA0 = 0.10  # CMA-ES initial step, a share of the chord
METHODS = ("ours", "ours, search only", "ours, single anneal", "numpy port", "dual_annealing", "CMA-ES")


@dataclass
class Run:
    """One run of one method: the final state and the record of the best cost so far.

    history : (evaluations, seconds, best so far) at every improvement (peers), at every outer
    loop (single anneal), or once at the end (default run)."""

    cost: float
    points: np.ndarray
    evaluations: int
    seconds: float
    history: list[tuple[float, float, float]]
    clearance: float = math.nan
    knots: np.ndarray | None = None  # ours: the result's knots (escalation may have added control points)

    def to_target(self, target: float) -> tuple[float, float]:
        """(evaluations, seconds) when the best so far first was <= target; (inf, inf) if never."""
        for evaluations, seconds, best in self.history:
            if best <= target:
                return evaluations, seconds
        return math.inf, math.inf


class Recorder:
    """The compiled cost as the peers see it: counts every call, keeps the best point, and logs
    (evaluations, seconds since ``start``, best so far) whenever the best so far improves."""

    def __init__(self, cost: Callable[[np.ndarray], float], initial_points: np.ndarray) -> None:
        self.cost = cost
        self.points = np.array(initial_points, dtype=float)
        self.start()

    def start(self) -> None:
        self.t0 = time.perf_counter()
        self.evaluations = 0
        self.best = math.inf
        self.best_points = self.points.copy()
        self.history: list[tuple[float, float, float]] = []

    def __call__(self, points: np.ndarray) -> float:
        """The cost of control points (n+1, dim)."""
        c = self.cost(points)
        self.evaluations += 1
        if c < self.best:
            self.best = c
            self.best_points = np.array(points, dtype=float)
            self.history.append((self.evaluations, time.perf_counter() - self.t0, c))
        return c

    def of_free(self, x: np.ndarray) -> float:
        """The cost of the free (interior) control points, flattened: what scipy and cma minimize."""
        self.points[1:-1] = np.reshape(x, (-1, self.points.shape[1]))
        return self(self.points)

    def run(self, seconds: float) -> Run:
        return Run(self.best, self.best_points, self.evaluations, seconds, self.history)


def search_bounds(problem: ss.Problem) -> tuple[np.ndarray, np.ndarray]:
    """Per free coordinate (lower, upper): the bounding box of every obstacle vertex and the initial
    control polygon, grown on every side by BOX_MARGIN times its extent."""
    P0 = problem.initial_curve.control_points
    points = np.concatenate([P0] + [np.asarray(o.outline, dtype=float)[:, : P0.shape[1]] for o in problem.obstacles])
    low, high = points.min(0), points.max(0)
    margin = BOX_MARGIN * (high - low)
    n_free = P0.shape[0] - 2
    return np.tile(low - margin, n_free), np.tile(high + margin, n_free)


def run_ours(problem: ss.Problem, seed: int) -> Run:
    """Our synthesis: its answer exists only when all its work (restarts, polish, ...) is done."""
    r = ss.synthesize(problem, seed=seed)
    history = [(float(r.evaluations), r.seconds, r.cost["total"])]
    return Run(r.cost["total"], r.curve.control_points.copy(), r.evaluations, r.seconds, history, knots=r.curve.knots)


def run_single(problem: ss.Problem, seed: int) -> Run:
    """The paper's loop alone: the compiled anneal once from the initial curve, with the seed that
    ``synthesize`` gives its first anneal (``synthesize`` itself would go on to the escalation when
    the unguaranteed curve falls short of t: 4 anneals on fig09). The trace: the best so far after
    every outer loop, the time pro rata of the evaluations."""
    from splinesynth.pipeline.curve import kernel_inputs
    from splinesynth.pipeline.frame import Frame
    from splinesynth.pipeline.search import anneal_once

    if not Frame.of(problem).identity:
        raise SystemExit(f"{problem.source}: the single anneal is run in drawing coordinates ([cost] scale = paper)")
    k = kernel_inputs(problem)
    start = time.perf_counter()
    r = anneal_once(problem, k, seed)
    seconds = time.perf_counter() - start
    history = [
        (float(e), seconds * e / r.evaluations, float(b)) for e, b in zip(r.trace.evaluations, r.trace.best_cost)
    ]
    return Run(r.total, r.control_points.copy(), r.evaluations, seconds, history, knots=r.knots)


def run_numpy_port(problem: ss.Problem, seed: int, recorder: Recorder) -> Run:
    recorder.start()
    numpy_anneal.anneal_problem(problem, seed, recorder)
    return recorder.run(time.perf_counter() - recorder.t0)


def run_dual_annealing(problem: ss.Problem, seed: int, recorder: Recorder, budget: int) -> Run:
    lower, upper = search_bounds(problem)
    x0 = np.clip(problem.initial_curve.control_points[1:-1].ravel(), lower, upper)
    recorder.start()
    dual_annealing(recorder.of_free, list(zip(lower, upper)), maxfun=budget, x0=x0, rng=np.random.default_rng(seed))
    return recorder.run(time.perf_counter() - recorder.t0)


def run_cma(problem: ss.Problem, seed: int, recorder: Recorder, budget: int) -> Run:
    """CMA-ES with IPOP restarts (population doubled at each restart) until the budget is spent."""
    x0 = problem.initial_curve.control_points[1:-1].ravel()
    recorder.start()
    popsize, restart = None, 0
    while budget - recorder.evaluations > 0:
        options = {"seed": seed * 100 + restart, "maxfevals": budget - recorder.evaluations, "verbose": -9}
        if popsize is not None:
            options["popsize"] = popsize
        es = cma.CMAEvolutionStrategy(x0, SIGMA0 * problem.chord, options)
        while not es.stop():
            X = es.ask()
            es.tell(X, [recorder.of_free(x) for x in X])
        popsize, restart = 2 * es.popsize, restart + 1
    return recorder.run(time.perf_counter() - recorder.t0)


@dataclass
class Case:
    """All runs of one drawing: runs[method][i] is the run with seeds[i]."""

    name: str
    problem: ss.Problem
    seeds: list[int]
    budget: int = 0
    runs: dict[str, list[Run]] = field(default_factory=dict)

    def best(self, valid_only: bool = True) -> tuple[str, int, Run]:
        """(method, seed, run) of the lowest final cost over all methods and seeds, among the valid
        curves (clearance >= t) if ``valid_only`` and there are any."""
        every = [(m, self.seeds[i], r) for m, runs in self.runs.items() for i, r in enumerate(runs)]
        valid = [item for item in every if item[2].clearance >= self.problem.cost.tolerance]
        return min(valid if valid_only and valid else every, key=lambda item: item[2].cost)

    def inside_box(self, run: Run) -> bool:
        """Whether a run's free control points lie inside dual_annealing's search box."""
        lower, upper = search_bounds(self.problem)
        x = run.points[1:-1].ravel()
        return bool(np.all((lower <= x) & (x <= upper)))


def run_case(name: str, seeds: list[int], log: Callable[[str], None]) -> Case:
    default = ss.load_problem(PAPER / f"{name}.dxf")
    search = ss.load_problem(PAPER / f"{name}.dxf", anneal=SEARCH_ONLY)
    single = ss.load_problem(PAPER / f"{name}.dxf", anneal=SINGLE_RUN)
    for problem in (default, search, single):
        ss.synthesize(problem, seed=1)  # compile or load the kernels
    case = Case(name, default, seeds)
    case.runs["ours"] = [run_ours(default, s) for s in seeds]
    case.budget = int(statistics.median(r.evaluations for r in case.runs["ours"]))
    case.runs["ours, search only"] = [run_ours(search, s) for s in seeds]
    case.runs["ours, single anneal"] = [run_single(single, s) for s in seeds]
    recorder = Recorder(cost_function(default), default.initial_curve.control_points)
    recorder(default.initial_curve.control_points)  # warm the wrapper
    peers = {
        "numpy port": lambda s: run_numpy_port(single, s, recorder),
        "dual_annealing": lambda s: run_dual_annealing(default, s, recorder, case.budget),
        "CMA-ES": lambda s: run_cma(default, s, recorder, case.budget),
    }
    for method, run in peers.items():
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cma's notes on flat fitness, scipy's on maxfun
            case.runs[method] = [run(s) for s in seeds]
        log(f"{name}: {method} {time.perf_counter() - start:.1f} s for {len(seeds)} seeds")
    packed = kernel_inputs(default).packed
    for runs in case.runs.values():
        for r in runs:
            curve = default.initial_curve
            curve = (
                curve.with_control_points(r.points)
                if r.knots is None
                else ss.BSplineCurve(r.points, curve.order, r.knots)
            )
            r.clearance = certified_clearance(curve, packed).distance
    return case


def median(values) -> float:
    """Median where inf (never reached) counts as the largest value."""
    return float(statistics.median(values))


def method_stats(runs: list[Run], best: float, tolerance: float) -> dict:
    """Success counts, cost spread and the times to within 1% of the best-known cost.

    ``*_to_1pct`` are medians with never = inf; ``*_to_1pct_floor`` the same medians with a run that
    never got there counted at its whole run (a lower bound of the median). aRT = all time spent
    (up to the target, or the whole run) / runs that got there; inf when none did, and then
    ``spent_*`` (all the time spent) bounds it from below."""
    target = (1 + WITHIN) * best
    to = [r.to_target(target) for r in runs]
    floor = [(t[0], t[1]) if math.isfinite(t[0]) else (r.evaluations, r.seconds) for t, r in zip(to, runs)]
    reached = sum(math.isfinite(t[0]) for t in to)
    spent_e, spent_s = sum(f[0] for f in floor), sum(f[1] for f in floor)
    basin = [r.cost <= (1 + BASIN) * best for r in runs]
    return dict(
        runs=len(runs),
        success=sum(b and r.clearance >= tolerance for b, r in zip(basin, runs)),
        basin=sum(basin),
        clear_t=sum(r.clearance >= tolerance for r in runs),
        clear_0=sum(r.clearance >= 0 for r in runs),
        median_clearance=median(r.clearance for r in runs),
        median_cost=median(r.cost for r in runs),
        worst_cost=max(r.cost for r in runs),
        evaluations=median(r.evaluations for r in runs),
        seconds=median(r.seconds for r in runs),
        reached=reached,
        evaluations_to_1pct=median(t[0] for t in to),
        seconds_to_1pct=median(t[1] for t in to),
        seconds_to_1pct_floor=median(f[1] for f in floor),
        art_evaluations=spent_e / reached if reached else math.inf,
        art_seconds=spent_s / reached if reached else math.inf,
        spent_seconds=spent_s,
    )


def speedups(peer: dict, ours: dict) -> dict:
    """How many times longer than ours the peer took to within 1%: by the medians and by aRT.

    Each is (value, exact): exact False means a lower bound (the peer never got there in most
    runs / in any run, so its own floor stands in); value None means ours never got there."""
    out = {}
    for key, floor in (("median", "seconds_to_1pct_floor"), ("aRT", "spent_seconds")):
        mine = ours["seconds_to_1pct" if key == "median" else "art_seconds"]
        theirs = peer["seconds_to_1pct" if key == "median" else "art_seconds"]
        if not math.isfinite(mine):
            out[key] = (None, True)
        elif math.isfinite(theirs):
            out[key] = (theirs / mine, True)
        else:
            out[key] = (peer[floor] / mine, False)
    return out


def speedup_text(value: tuple[float | None, bool]) -> str:
    x, exact = value
    if x is None:
        return "n/a"
    return f"{x:.1f}x" if exact else f"> {x:.1f}x"


def finite(data):
    """``data`` with every inf or nan float replaced by None (JSON has no infinity)."""
    if isinstance(data, dict):
        return {k: finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def ms(x: float) -> str:
    return f"{x * 1e3:.1f}" if math.isfinite(x) else "never"


def case_table(case: Case, stats: dict) -> str:
    ours = stats["ours"]
    method, seed, best = case.best()
    any_method, any_seed, lowest = case.best(valid_only=False)
    lines = [
        f"**{case.name}**: best-known cost {best.cost:.4f} ({method}, seed {seed}, clearance "
        f"{best.clearance:.3f}; its control points {'inside' if case.inside_box(best) else 'OUTSIDE'} "
        f"dual_annealing's box); lowest cost of any curve {lowest.cost:.4f} ({any_method}, seed "
        f"{any_seed}, clearance {lowest.clearance:.3f}); tolerance t = {case.problem.cost.tolerance:g}; "
        f"budget {case.budget} evaluations (the median of ours)",
        "",
        "| method | success | in basin | valid (clearance >= t), clearance >= 0 | median clearance | median cost | "
        "worst cost | evaluations | ms per run | within 1% | evaluations to 1% | ms to 1% | "
        "aRT ms to 1% | time to 1% / ours: median, aRT |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method in METHODS:
        s = stats[method]
        n = s["runs"]
        up = speedups(s, ours)
        evals = f"{s['evaluations_to_1pct']:.0f}" if math.isfinite(s["evaluations_to_1pct"]) else "never"
        lines.append(
            f"| {method} | {s['success']}/{n} | {s['basin']}/{n} | {s['clear_t']}/{n}, {s['clear_0']}/{n} | "
            f"{s['median_clearance']:.3f} | {s['median_cost']:.4f} | {s['worst_cost']:.4f} | "
            f"{s['evaluations']:.0f} | {s['seconds'] * 1e3:.1f} | {s['reached']}/{n} | {evals} | "
            f"{ms(s['seconds_to_1pct'])} | {ms(s['art_seconds'])} | "
            f"{speedup_text(up['median'])}, {speedup_text(up['aRT'])} |"
        )
    return "\n".join(lines)


def port_check(case: Case) -> dict:
    """The numpy port against the compiled single anneal on the same seeds."""
    pairs = list(zip(case.runs["numpy port"], case.runs["ours, single anneal"]))
    same = sum(p.evaluations == o.evaluations for p, o in pairs)
    rel = max(abs(p.cost - o.cost) / abs(o.cost) for p, o in pairs)
    slower = median(p.seconds / o.seconds for p, o in pairs)
    return dict(same_evaluations=same, runs=len(pairs), max_relative_cost_difference=rel, slowdown=slower)


def targets_table(summary: dict) -> str:
    """Ours >= 20x faster to within 1% than dual_annealing (by aRT), success no lower; the speed-up
    over dual_annealing of the search alone (the same objective) is shown beside it."""
    lines = [
        "| case | dual_annealing time to 1% / ours: median, aRT (target >= 20x) | the same / ours, "
        "search only | success ours, dual_annealing (target: ours no lower) | in basin ours, "
        "dual_annealing | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        ours, search, da = (s["stats"][m] for m in ("ours", "ours, search only", "dual_annealing"))
        up, up_search = speedups(da, ours), speedups(da, search)
        x, _ = up["aRT"]
        misses = []
        if x is None:
            misses.append("ours never within 1%")
        elif x < 20:
            misses.append(f"speed {x:.1f}x, {100 * (1 - x / 20):.0f}% short of 20x")
        if ours["success"] < da["success"]:
            misses.append(f"success {ours['success']} < {da['success']}")
        verdict = "met" if not misses else "MISSED: " + "; ".join(misses)
        n = ours["runs"]
        lines.append(
            f"| {name} | {speedup_text(up['median'])}, {speedup_text(up['aRT'])} | "
            f"{speedup_text(up_search['median'])}, {speedup_text(up_search['aRT'])} | "
            f"{ours['success']}/{n}, {da['success']}/{n} | {ours['basin']}/{n}, {da['basin']}/{n} | "
            f"{verdict} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds per case (1..N; default 20)")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    parser.add_argument("--print-only", action="store_true", help="leave results.json and README.md alone")
    args = parser.parse_args(argv)
    seeds = list(range(1, args.seeds + 1))

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    start = time.perf_counter()
    summary, tables = {}, []
    for name in args.cases:
        case = run_case(name, seeds, log)
        method, seed, best = case.best()
        stats = {m: method_stats(case.runs[m], best.cost, case.problem.cost.tolerance) for m in METHODS}
        check = port_check(case)
        lowest = case.best(valid_only=False)
        summary[name] = dict(
            best_known=best.cost,
            best_method=method,
            best_seed=seed,
            best_points=best.points.tolist(),
            best_inside_box=case.inside_box(best),
            lowest_cost=lowest[2].cost,
            lowest_method=lowest[0],
            lowest_seed=lowest[1],
            tolerance=case.problem.cost.tolerance,
            budget=case.budget,
            stats=stats,
            port=check,
        )
        tables.append(case_table(case, stats))
        tables.append(
            f"numpy port vs the compiled single anneal: the same evaluation count on "
            f"{check['same_evaluations']}/{check['runs']} seeds, final costs within "
            f"{check['max_relative_cost_difference']:.1e} (relative), {check['slowdown']:.1f}x "
            f"the wall time (Python's loop overhead)."
        )
    seconds = time.perf_counter() - start
    md = "\n\n".join(
        [
            f"Machine: {report.machine()}; {len(seeds)} seeds per case (1..{len(seeds)}); {seconds:.0f} s in all.",
            *tables,
            "**Targets**",
            targets_table(summary),
        ]
    )
    print(md)
    if not args.print_only:
        report.save("peers", finite(dict(machine=report.machine(), seeds=seeds, seconds=seconds, cases=summary)))
        report.update_readme("peers", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
