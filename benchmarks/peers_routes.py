"""The peers at equal validity on the route scenes (issue 14): is ours faster to a valid curve within
1% of the best-known cost than scipy's dual_annealing and CMA-ES, when theirs must keep the
tolerance too?

Scenes: ``route_scenes`` (slalom, wall, clutter, cup, grid) and the paper's fig09 and fig12, each
with its own settings (``[cost] scale`` "chord" on the scenes, "paper" on fig09/fig12).

* **ours**: ``splinesynth.synthesize`` at the shipped default (route classes, restarts, polish,
  guarantee), one thread (``SPLINESYNTH_THREADS=1``: the peers run on one core too). Its answer
  exists only at the end, so its time to 1% is the whole run when the final curve is within 1%.
* **dual_annealing** (``scipy.optimize.dual_annealing``, its defaults: local search on) and
  **CMA-ES** (``cma``, sigma0 = 10% of the chord, IPOP restarts with the population doubled until the
  budget is spent) minimize the *peer objective* over the same variables (the free control points,
  in the frame the search runs in: the canonical one for "chord") within the same box
  (``peers.search_bounds``: the bounding box of the obstacles and the initial control polygon grown
  by 25% on every side), from the initial control polygon.
* **peer objective**: the shipped cost kernel with the band term charged also at DENSE_SAMPLES
  samples equally spaced in u (the guarantee's guard-sample mechanism: they count in C_o only), at
  the tolerance raised by BAND_MARGIN (as the guarantee aims past t). Dense enough that a minimum of
  it keeps the tolerance along the continuous curve on these scenes (the dip between samples
  h^2/(8t) stays below the margin).
* **common cost** (the cost every row is ranked by): the shipped cost of the final curve at the
  problem's N samples, in the frame the search runs in, without guard samples (``result.cost
  ["total"]``; ``cost_function`` of the framed problem for the peers). For a valid curve its band
  term is 0, so it is length, parametric (and curvature) terms alone.
* **valid**: the certified clearance of the continuous final curve in drawing coordinates
  (``curve_clearance``, as the pipeline checks ours) >= the tolerance.
* **best-known cost**: the lowest common cost of any valid final curve of any method and seed.
* **within 1%**: valid and common cost <= 1.01 x best-known.
* **time to 1%** (peers): the objective logs every improvement of its best (evaluations, seconds,
  control points); afterwards the first logged point that is valid and within 1% gives the time
  (the best valid-so-far; checking validity after the run keeps the certification out of the
  peers' clock). "never" when no logged point gets there within the budget.
* **budget** (peers): min(BUDGET_FACTOR x ours' median time, BUDGET_CAP) seconds per run (the
  objective stops the run by raising when it is spent). When a peer never gets within 1%, the
  ratio is a lower bound: "> budget / ours".
* **time**: CPU seconds of the one thread that runs (``time.process_time``): the machine the
  benchmarks run on is shared, and its load moves wall times by 2x and more; on an idle machine
  the two are the same here (one thread, nothing else in the process).
* **ratio** (peer / ours): the peer's median time to 1% over ours', "never" counted as infinite;
  and the same with aRT (COCO's average running time: all time spent, up to the target or the
  whole run, over the runs that got there).
* **to ours' median cost**: the time until a valid curve no costlier than the median common cost of
  ours (ours: its median time): speed at equal quality, defined also where ours is rarely within
  1% of the best-known.

    .venv/bin/python benchmarks/peers_routes.py [--seeds 20] [--peer-seeds 5] [--scenes cup wall]
"""

from __future__ import annotations

import argparse
import math
import os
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
import peers  # noqa: E402
import report  # noqa: E402
import route_scenes  # noqa: E402
from scipy.optimize import dual_annealing  # noqa: E402

import splinesynth as ss  # noqa: E402
from splinesynth.geometry.obstacles import pack_obstacles  # noqa: E402
from splinesynth.pipeline.curve import cost_function, curve_basis, curve_clearance, kernel_inputs  # noqa: E402
from splinesynth.pipeline.frame import Frame  # noqa: E402
from splinesynth.pipeline.kernels.curve_cost import curve_cost  # noqa: E402
from splinesynth.pipeline.kernels.params import PARAM_TOL  # noqa: E402
from splinesynth.pipeline.kernels.state_cost import make_scratch  # noqa: E402
from splinesynth.pipeline.kernels.types import CostInputs  # noqa: E402

DENSE_SAMPLES = 600  # the band term's extra samples for the peers
BAND_MARGIN = 3e-3  # ... at the tolerance t (1 + BAND_MARGIN)
WITHIN = 0.01
BUDGET_FACTOR = 25.0  # a peer's time budget: this many times ours' median time ...
BUDGET_CAP = 12.0  # ... but at most this many seconds per run
CLOCK = time.process_time  # CPU seconds of this process: ours and the peers run on one thread, and the
# machine is shared (its load moves wall times by 2x and more); on an idle machine they equal wall time
TARGET_DA = 20.0  # the target: ours >= 20x faster than dual_annealing, ahead of CMA-ES
PEERS = ("dual_annealing", "CMA-ES")
METHODS = ("ours", *PEERS)


class BudgetSpent(Exception):
    """Raised by the objective when a peer's time budget is spent: stops scipy and cma alike."""


@dataclass
class Run:
    """One run's outcome: final control points (drawing coordinates), common cost, certified
    clearance, time (CLOCK), evaluations, and (peers) the log of improvements of the objective."""

    points: np.ndarray
    cost: float
    clearance: float
    seconds: float
    evaluations: int
    log: list[tuple[int, float, np.ndarray]] = field(default_factory=list)
    to_1pct: float = math.inf  # seconds until valid and within 1% of the best-known (inf: never)
    to_ours_median: float = math.inf  # seconds until valid and no costlier than ours' median cost


class SceneCheck:
    """One scene's common cost and validity check, built once: the framed problem, its cost at the N
    samples, the packed obstacles in drawing coordinates for the certified clearance."""

    def __init__(self, problem: ss.Problem) -> None:
        self.problem = problem
        self.frame = Frame.of(problem)
        self.inner = self.frame.problem(problem)
        self.common_cost = cost_function(self.inner)
        self.tolerance = float(problem.cost.tolerance)
        self.packed = pack_obstacles(problem.obstacles, self.tolerance, problem.dim)
        self.ends = problem.initial_curve.control_points

    def outward(self, inner_points: np.ndarray) -> np.ndarray:
        return self.frame.control_points(inner_points, self.ends)

    def clearance(self, points: np.ndarray) -> float:
        """Certified clearance of the curve with control points (drawing coordinates)."""
        return curve_clearance(self.problem.initial_curve.with_control_points(points), self.packed).distance


class PeerObjective:
    """The peer objective over the free control points in the frame (flattened), with the log of
    every improvement and the time budget."""

    def __init__(self, check: SceneCheck) -> None:
        inner = check.inner
        curve = inner.initial_curve
        a, b = curve.domain
        k = kernel_inputs(inner)
        tol = float(inner.cost.tolerance) * (1.0 + BAND_MARGIN)
        params = k.cost.params.copy()
        params[PARAM_TOL] = tol
        scene = pack_obstacles(inner.obstacles, tol, inner.dim).scene  # boxes grown by the raised band too
        self.basis = curve_basis(inner, curve, np.linspace(a, b, DENSE_SAMPLES).tolist())
        self.cost = CostInputs(scene, params)
        self.scratch = make_scratch(self.basis.first.size, inner.dim)
        self.points = np.array(curve.control_points, dtype=float)  # a writable copy
        self.start(math.inf)

    def start(self, budget: float) -> None:
        self.t0 = CLOCK()
        self.deadline = self.t0 + budget
        self.evaluations = 0
        self.best = math.inf
        self.best_points = self.points.copy()
        self.log: list[tuple[int, float, np.ndarray]] = []

    def __call__(self, x: np.ndarray) -> float:
        now = CLOCK()
        if now > self.deadline:
            raise BudgetSpent
        self.points[1:-1] = np.reshape(x, (-1, self.points.shape[1]))
        c = curve_cost(self.points, self.basis, self.cost, self.scratch)
        self.evaluations += 1
        if c < self.best:
            self.best = c
            self.best_points = self.points.copy()
            self.log.append((self.evaluations, now - self.t0, self.best_points))
        return c


def run_dual_annealing(objective: PeerObjective, lower: np.ndarray, upper: np.ndarray, seed: int) -> None:
    x0 = np.clip(objective.points[1:-1].ravel(), lower, upper)
    dual_annealing(objective, list(zip(lower, upper)), maxfun=10**9, x0=x0, rng=np.random.default_rng(seed))


def run_cma(objective: PeerObjective, lower: np.ndarray, upper: np.ndarray, seed: int, sigma0: float) -> None:
    """CMA-ES in the box, IPOP restarts (population doubled) until the budget raises."""
    x0 = np.clip(objective.points[1:-1].ravel(), lower, upper)
    popsize, restart = None, 0
    while True:
        options = {"seed": seed * 100 + restart, "verbose": -9, "bounds": [list(lower), list(upper)]}
        if popsize is not None:
            options["popsize"] = popsize
        es = cma.CMAEvolutionStrategy(x0, sigma0, options)
        while not es.stop():
            X = es.ask()
            es.tell(X, [objective(x) for x in X])
        popsize, restart = 2 * es.popsize, restart + 1


def run_peer(check: SceneCheck, objective: PeerObjective, method: str, seed: int, budget: float) -> Run:
    """One peer run within ``budget`` seconds; its final curve is the objective's best point."""
    lower, upper = peers.search_bounds(check.inner)
    objective.start(budget)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy's and cma's notes
            if method == "dual_annealing":
                run_dual_annealing(objective, lower, upper, seed)
            else:
                run_cma(objective, lower, upper, seed, peers.SIGMA0 * check.inner.chord)
    except BudgetSpent:
        pass
    seconds = CLOCK() - objective.t0
    points = check.outward(objective.best_points)
    run = Run(points, check.common_cost(objective.best_points), check.clearance(points), seconds, objective.evaluations)
    run.log = objective.log
    return run


def run_ours(check: SceneCheck, seed: int) -> Run:
    start = CLOCK()
    r = ss.synthesize(check.problem, seed=seed)
    seconds = CLOCK() - start
    assert isinstance(r, ss.Result)  # a curve problem's result
    return Run(r.curve.control_points.copy(), r.cost["total"], r.clearance, seconds, r.evaluations)


def time_to_target(check: SceneCheck, run: Run, target: float, ours: bool) -> float:
    """Seconds until the run had a valid curve of common cost <= target (inf: never)."""
    if ours:
        return run.seconds if run.clearance >= check.tolerance and run.cost <= target else math.inf
    for _, seconds, inner_points in run.log:
        if (
            check.common_cost(inner_points) <= target
            and check.clearance(check.outward(inner_points)) >= check.tolerance
        ):
            return seconds
    return math.inf


def method_stats(runs: list[Run], tolerance: float, best: float) -> dict:
    """Shares valid and within 1%, median time, median time to 1% (never = inf), aRT."""
    n = len(runs)
    reached = [r.to_1pct for r in runs if math.isfinite(r.to_1pct)]
    spent = sum(r.to_1pct if math.isfinite(r.to_1pct) else r.seconds for r in runs)
    return dict(
        runs=n,
        valid=sum(r.clearance >= tolerance for r in runs),
        within_1=sum(r.clearance >= tolerance and r.cost <= (1 + WITHIN) * best for r in runs),
        reached=len(reached),
        median_cost=statistics.median(r.cost for r in runs),
        median_seconds=statistics.median(r.seconds for r in runs),
        median_to_1pct=float(statistics.median(r.to_1pct for r in runs)),
        median_to_ours_median=float(statistics.median(r.to_ours_median for r in runs)),
        art=spent / len(reached) if reached else math.inf,
        spent=spent,
        evaluations=statistics.median(r.evaluations for r in runs),
    )


def ratio(peer: dict, ours: dict, key: str) -> tuple[float | None, bool]:
    """peer / ours by ``key`` ("median_to_1pct" or "art"): (value, exact). Not exact (a lower
    bound) when the peer never got there: its whole budget stands in. None when ours never did."""
    mine, theirs = ours[key], peer[key]
    if not math.isfinite(mine):
        return None, True
    if math.isfinite(theirs):
        return theirs / mine, True
    floor = peer["median_seconds"] if key == "median_to_1pct" else peer["spent"]
    return floor / mine, False


def ratio_text(value: tuple[float | None, bool]) -> str:
    x, exact = value
    if x is None:
        return "n/a (ours never)"
    return f"{x:.1f}x" if exact else f"> {x:.1f}x"


def ms_text(seconds: float) -> str:
    return f"{1e3 * seconds:.0f}" if math.isfinite(seconds) else "never"


def verdict(stats: dict) -> str:
    """The issue's target on one scene: ours >= 20x faster (aRT to 1%) than dual_annealing, and
    ahead of CMA-ES (ratio > 1); "undecided" when a lower bound is below the target."""
    ours = stats["ours"]
    misses, open_ = [], []
    for method, goal in (("dual_annealing", TARGET_DA), ("CMA-ES", 1.0)):
        x, exact = ratio(stats[method], ours, "art")
        if x is None:
            misses.append(f"{method}: ours never within 1%")
        elif x >= goal:  # exact, or a lower bound already past the goal
            continue
        elif exact:
            misses.append(f"{method}: {x:.1f}x < {goal:g}x")
        else:
            open_.append(f"{method}: > {x:.1f}x only (budget too short to tell)")
    if misses:
        return "MISSED: " + "; ".join(misses + open_)
    return "undecided: " + "; ".join(open_) if open_ else "met"


@dataclass
class Scene:
    name: str
    check: SceneCheck
    runs: dict[str, list[Run]] = field(default_factory=dict)
    budget: float = 0.0


def run_scene(name: str, seeds: int, peer_seeds: int, cap: float, log: Callable[[str], None]) -> Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check = SceneCheck(route_scenes.problem(name))
        scene = Scene(name, check)
        ss.synthesize(check.problem, seed=1)  # compile or load the kernels
        scene.runs["ours"] = [run_ours(check, s) for s in range(1, seeds + 1)]
    ours_seconds = statistics.median(r.seconds for r in scene.runs["ours"])
    scene.budget = min(BUDGET_FACTOR * ours_seconds, cap)
    objective = PeerObjective(check)
    objective(objective.points[1:-1].ravel().copy())  # warm the kernels at the dense basis
    for method in PEERS:
        t = time.perf_counter()
        scene.runs[method] = [run_peer(check, objective, method, s, scene.budget) for s in range(1, peer_seeds + 1)]
        log(f"{name}: {method} {time.perf_counter() - t:.1f} s for {peer_seeds} seeds")
    valid = [r.cost for runs in scene.runs.values() for r in runs if r.clearance >= check.tolerance]
    best = min(valid) if valid else math.nan
    ours_median = statistics.median(r.cost for r in scene.runs["ours"])
    for method, runs in scene.runs.items():
        for r in runs:
            r.to_1pct = time_to_target(check, r, (1 + WITHIN) * best, ours=method == "ours")
            # ours gives its median cost at its median time (a median over its runs of "reached or
            # never" would be never whenever half of them land just above the median)
            r.to_ours_median = r.seconds if method == "ours" else time_to_target(check, r, ours_median, ours=False)
    return scene


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds for ours (1..N)")
    parser.add_argument("--peer-seeds", type=int, default=5, help="seeds per peer (1..N)")
    parser.add_argument("--budget-cap", type=float, default=BUDGET_CAP, help="a peer run's most seconds")
    parser.add_argument("--scenes", nargs="*", default=[*route_scenes.SCENES, *route_scenes.PAPER])
    parser.add_argument("--print-only", action="store_true", help="leave results.json and README.md alone")
    args = parser.parse_args(argv)
    os.environ["SPLINESYNTH_THREADS"] = "1"

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    started = time.perf_counter()
    lines = [
        "| scene | best-known cost | method | valid | within 1% | median ms | median ms to 1% | aRT ms to 1% | "
        "peer / ours: median, aRT | median ms to ours' median cost |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    targets = [
        "| scene | peer budget s | dual_annealing / ours (target >= 20x) | CMA-ES / ours (target > 1x) | verdict |"
    ]
    targets.append("|---|---|---|---|---|")
    data: dict[str, dict] = {}
    for name in args.scenes:
        scene = run_scene(name, args.seeds, args.peer_seeds, args.budget_cap, log)
        tol = scene.check.tolerance
        valid = [r for runs in scene.runs.values() for r in runs if r.clearance >= tol]
        best = min((r.cost for r in valid), default=math.nan)
        best_by = next((m for m, runs in scene.runs.items() for r in runs if r.clearance >= tol and r.cost == best), "")
        stats = {m: method_stats(scene.runs[m], tol, best) for m in METHODS}
        ours = stats["ours"]
        for method in METHODS:
            s, n = stats[method], stats[method]["runs"]
            rel = (
                "1x"
                if method == "ours"
                else f"{ratio_text(ratio(s, ours, 'median_to_1pct'))}, {ratio_text(ratio(s, ours, 'art'))}"
            )
            lines.append(
                f"| {name} | {best:.5g} ({best_by}) | {method} | {s['valid']}/{n} | {s['within_1']}/{n} | "
                f"{ms_text(s['median_seconds'])} | {ms_text(s['median_to_1pct'])} | {ms_text(s['art'])} | {rel} | "
                f"{ms_text(s['median_to_ours_median'])} |"
            )
            print(lines[-1], flush=True)
        targets.append(
            f"| {name} | {scene.budget:.1f} | {ratio_text(ratio(stats['dual_annealing'], ours, 'art'))} | "
            f"{ratio_text(ratio(stats['CMA-ES'], ours, 'art'))} | {verdict(stats)} |"
        )
        data[name] = dict(
            best_known=best,
            best_known_by=best_by,
            tolerance=tol,
            scale=scene.check.problem.cost.scale,
            peer_budget_seconds=scene.budget,
            methods=stats,
        )
    seconds = time.perf_counter() - started
    md = "\n".join(
        [
            f"Machine: {report.machine()}; ours: {args.seeds} seeds (1..{args.seeds}), one thread; each peer: "
            f"{args.peer_seeds} seeds (1..{args.peer_seeds}), budget min({BUDGET_FACTOR:g} x ours' median, "
            f"{args.budget_cap:g} s) per run; times: CPU ms of the one thread; peer objective: the band at {DENSE_SAMPLES} dense "
            f"samples too, at t (1 + {BAND_MARGIN:g}); {seconds:.0f} s in all. Cost: the shipped cost at the N "
            "samples (canonical frame under scale = chord); ms to 1%: until a valid curve within 1% of the "
            "best-known (ours: its whole run). Times in ms, ratios by median and by aRT (ratio > x: the peer "
            "never got there in its budget).",
            "",
            *lines,
            "",
            "ratios by aRT (aRT: all time spent / runs that got within 1%)",
            "",
            *targets,
        ]
    )
    print(md)
    if not args.print_only:
        report.save(
            "peers_routes",
            peers.finite(
                dict(
                    machine=report.machine(),
                    seeds=args.seeds,
                    peer_seeds=args.peer_seeds,
                    dense_samples=DENSE_SAMPLES,
                    band_margin=BAND_MARGIN,
                    budget_factor=BUDGET_FACTOR,
                    budget_cap=args.budget_cap,
                    seconds=seconds,
                    scenes=data,
                )
            ),
        )
        report.update_readme("peers_routes", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
