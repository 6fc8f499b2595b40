"""The search over starts for a curve: anneals from the drawn path and from each route class
(``route_starts.py``), each start's best polished and guaranteed; then, while no candidate keeps
the tolerance, escalation: the other route classes, then more control points. The best valid
candidate wins; the best of each route class comes back as an alternative.

Budget (round 1): the drawn path gets ``max(1, restarts // 2)`` anneals, each of the first
``[anneal] routes`` classes ANNEALS_PER_CLASS; escalation rounds give every start of the round
ANNEALS_PER_CLASS. A class's anneals start cold (melting to CLASS_ACCEPTANCE, steps of at most
CLASS_STEP x the chord): melted to the usual 80 % acceptance they wander out of the class they
were started in (measured on fig09: 3 of 6 classes kept hot, 6 of 6 cold). Seeds are the one seed's jumped-ahead streams in a fixed order, so a run is
bit-identical whatever the thread count.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve, clamped_uniform_knots
from splinesynth.geometry.clearance import Clearance
from splinesynth.model.problem import Problem, onto_tangents
from splinesynth.pipeline.kernels.types import Basis
from splinesynth.pipeline.route_starts import CANDIDATES, Routes, Start, curve_signature, find_routes
from splinesynth.pipeline.routes import fit_control_polygon
from splinesynth.pipeline.search import (
    AnnealRun,
    KernelInputs,
    anneal_restarts,
    final_terms,
    in_threads,
    polish_state,
    restart_seeds,
)

ANNEALS_PER_CLASS = 2
CLASS_ACCEPTANCE = 0.3  # a route class's anneals melt only to this acceptance (the drawn path's: [anneal])
CLASS_STEP = 0.02  # ... with steps of at most this share of the chord: hot anneals leave the class
INTENSIFY = 2  # cold anneals from the best candidate at the end (in its route class)
MORE_CONTROL_POINTS = (1.5, 2.0)  # escalation: the control-point count times these (uniform knots only)
MAX_CONTROL_POINTS = 40  # ... never beyond this many


@dataclass(frozen=True)
class Candidate:
    """One start refined: its best anneal polished and guaranteed. ``problem`` is the problem it
    was solved for (escalation may have added control points); clearance is certified."""

    start: Start
    problem: Problem
    curve: BSplineCurve
    clearance: Clearance
    terms: np.ndarray
    runs: tuple[AnnealRun, ...]
    best: AnnealRun
    guards: tuple[float, ...]
    evaluations: int
    signature: tuple[int, ...] | None
    pending: Callable[[], Candidate] | None = field(default=None, compare=False, repr=False)

    @property
    def feasible(self) -> bool:
        return bool(self.clearance.distance >= float(self.problem.cost.tolerance))

    @property
    def total(self) -> float:
        return float(self.terms[0])


Refine = Callable[[Problem, KernelInputs, Start, list[int], float], Candidate]


def _rank(c: Candidate) -> tuple[bool, float]:
    """Valid first, then the lowest cost; an invalid one by how far it falls short."""
    return (not c.feasible, c.total if c.feasible else -c.clearance.distance)


def _more_control_points(problem: Problem, factor: float) -> Problem | None:
    """The problem with ``factor`` x the control points (uniform clamped knots only; None when its
    knots are another kind, or the count would not grow or pass MAX_CONTROL_POINTS)."""
    curve = problem.initial_curve
    n, order = curve.n_control, curve.order
    if not np.array_equal(curve.knots, clamped_uniform_knots(n, order)) or n == order:
        return None
    count = min(MAX_CONTROL_POINTS, int(round(n * factor)))
    if count <= n:
        return None
    a, b = curve.domain
    polyline = curve.evaluate(np.linspace(a, b, 400))
    control = onto_tangents(
        fit_control_polygon(polyline, count, order, "clamped"), problem.start_tangent, problem.end_tangent
    )
    return replace(problem, initial_curve=BSplineCurve(control, order, clamped_uniform_knots(count, order)))


def _refit(problem: Problem, start: Start) -> Start:
    """A start of another problem refitted to this problem's control-point count."""
    old = start.control_points
    if len(old) == problem.initial_curve.n_control:
        return start
    curve = problem.initial_curve
    control = fit_control_polygon(old, curve.n_control, curve.order, np.asarray(curve.knots))
    return replace(start, control_points=onto_tangents(control, problem.start_tangent, problem.end_tangent))


def _settle(candidates: list[Candidate], deadline: float) -> list[Candidate]:
    """Run the guarantee of the candidates that need one, cheapest first, and only while it can
    still win: the guarantee never makes a curve cheaper than its polished self, so a candidate
    whose polished cost is no lower than the best valid one's is left as it is (infeasible, not
    guaranteed). Saves most guarantees on scenes with several classes."""
    best = min((c.total for c in candidates if c.feasible), default=float("inf"))
    out = list(candidates)
    for i in sorted(range(len(out)), key=lambda j: out[j].total):
        c = out[i]
        if c.pending is None or c.total >= best:
            continue
        out[i] = c.pending() if (i == 0 or time.perf_counter() <= deadline) else c
        if out[i].feasible:
            best = min(best, out[i].total)
    return out


def _round(
    problem: Problem, k: KernelInputs, refine: Refine, jobs: list[tuple[Start, list[int]]], deadline: float
) -> list[Candidate]:
    """Refine every (start, seeds) job: in threads (the kernels release the GIL), the first job
    always, later ones only before the deadline."""

    def one(index: int) -> Candidate:
        start, seeds = jobs[index]
        return refine(problem, replace(k, control_points=start.control_points), start, seeds, deadline)

    return in_threads(one, len(jobs), deadline)


@dataclass(frozen=True)
class SearchOutcome:
    """The winner, every candidate (for the alternatives), the routes found, the anneals asked for
    and run, and one line per round for the log (and for the infeasibility message)."""

    best: Candidate
    candidates: tuple[Candidate, ...]
    routes: Routes
    asked: int
    log: tuple[str, ...]


def search_starts(
    problem: Problem, build: Callable[[Problem], KernelInputs], refine: Refine, seed: int, deadline: float
) -> SearchOutcome:
    """Round 1 over the drawn path and the first ``[anneal] routes`` classes; escalation rounds
    while no candidate keeps the tolerance (the other classes, then more control points), each
    only before the deadline. A proof that no route exists skips escalation."""
    a = problem.anneal
    k = build(problem)
    routes = find_routes(problem, k.packed, seed)
    first = [routes.starts[0], *routes.starts[1 : 1 + a.routes]]
    rest = list(routes.starts[1 + a.routes : 1 + CANDIDATES])
    counts = [max(1, a.restarts // 2) if len(first) > 1 else a.restarts] + [ANNEALS_PER_CLASS] * (len(first) - 1)
    stream = iter(
        restart_seeds(seed, 1 + sum(counts) + ANNEALS_PER_CLASS * (CANDIDATES + 8 * len(MORE_CONTROL_POINTS)))
    )

    def jobs(starts: list[Start], per: list[int]) -> list[tuple[Start, list[int]]]:
        return [(s, [next(stream) for _ in range(n)]) for s, n in zip(starts, per)]

    asked = sum(counts)
    candidates = _settle(_round(problem, k, refine, jobs(first, counts), deadline), deadline)
    log = [f"round 1: {len(first)} starts ({', '.join(s.label for s in first)}), {asked} anneals"]
    rounds: list[tuple[str, Problem, list[Start]]] = []
    if not routes.proof:
        rounds.append(("the other route classes", problem, rest))
        for factor in MORE_CONTROL_POINTS:
            more = _more_control_points(problem, factor)
            if more is not None:
                starts = [_refit(more, s) for s in routes.starts[: 1 + min(CANDIDATES, max(a.routes, 1))]]
                rounds.append((f"{more.initial_curve.n_control} control points", more, starts))
    for what, p, starts in rounds:
        if any(c.feasible for c in candidates) or not starts or time.perf_counter() > deadline:
            break
        per = [ANNEALS_PER_CLASS] * len(starts)
        asked += sum(per)
        kk = k if p is problem else build(p)
        candidates = _settle(candidates + _round(p, kk, refine, jobs(starts, per), deadline), deadline)
        log.append(f"escalation: {what}: {len(starts)} starts, {sum(per)} anneals")
    best = min(candidates, key=_rank)
    if (
        INTENSIFY and a.routes and best.feasible and time.perf_counter() <= deadline
    ):  # the winner's class, annealed cold again
        again = Start(best.curve.control_points, best.start.label, best.signature or ())
        kk = k if best.problem is problem else build(best.problem)  # the initial knots: their basis is kk's
        again_jobs = jobs([again] * INTENSIFY, [1] * INTENSIFY)
        candidates = _settle(candidates + _round(best.problem, kk, refine, again_jobs, deadline), deadline)
        asked += INTENSIFY
        log.append(f"refined: {INTENSIFY} cold anneals from the best ({best.start.label})")
        best = min(candidates, key=_rank)
    return SearchOutcome(best, tuple(candidates), routes, asked, tuple(log))


def with_signatures(outcome_candidates: list[Candidate], routes: Routes) -> list[Candidate]:
    """The candidates with the route class of their final curve (None without a route scene)."""
    return [
        replace(c, signature=curve_signature(routes.scene, c.problem, c.curve.control_points, routes.searched_at))
        for c in outcome_candidates
    ]


def best_per_class(candidates: list[Candidate], count: int) -> list[Candidate]:
    """The best candidate of each route class (by the final curve's signature; a candidate of
    unknown class is a class of its own), ranked, at most ``count``."""
    best: dict[object, Candidate] = {}
    for i, c in enumerate(sorted(candidates, key=_rank)):
        key = c.signature if c.signature is not None else ("unknown", i)
        best.setdefault(key, c)
    return sorted(best.values(), key=_rank)[:count]


def refine_start(
    problem: Problem,
    k: KernelInputs,
    start: Start,
    seeds: list[int],
    deadline: float,
    basis_for: Callable[[Problem, BSplineCurve], Basis],
    guarantee_for: Callable[..., tuple[np.ndarray, Clearance, list[float], int]],
    clearance_for: Callable[[BSplineCurve, KernelInputs], Clearance],
) -> Candidate:
    """A start's anneals (one thread: the round runs starts in parallel) and the best polished; a
    polished curve that does not keep the tolerance comes back with its guarantee pending
    (``_settle`` runs it when the candidate can still win)."""
    if start.signature is not None and start.label != "drawn path":  # a route class: anneal cold, stay in it
        cold = replace(
            problem.anneal,
            acceptance=min(problem.anneal.acceptance, CLASS_ACCEPTANCE),
            eps_max=min(float(problem.anneal.eps_max), CLASS_STEP * problem.chord),
        )
        problem = replace(problem, anneal=cold)
    runs = anneal_restarts(problem, k, seeds, deadline, threads=1)
    best = min(runs, key=lambda r: r.terms[0])
    trace, P = best.trace, best.control_points
    evaluations = sum(r.evaluations for r in runs)
    found = problem.initial_curve.with_knots(best.knots)
    if k.knot_moves.groups.size:  # the polish and the guarantee work on the knots found
        k = replace(k, basis=basis_for(problem, found))
    if problem.anneal.polish:
        P, _, n = polish_state(problem, k, P, float(trace.step[-1]) if len(trace) else float(problem.anneal.eps_max))
        evaluations += n
    terms = final_terms(k, P)
    curve = found.with_control_points(P)
    polished = Candidate(
        start, problem, curve, clearance_for(curve, k), terms, tuple(runs), best, (), evaluations, start.signature
    )
    if polished.feasible:
        return polished

    def guaranteed() -> Candidate:
        Q, clearance, guards, n = guarantee_for(problem, k, found, P, deadline)
        return replace(
            polished,
            curve=found.with_control_points(Q),
            clearance=clearance,
            terms=final_terms(k, Q),
            guards=tuple(guards),
            evaluations=evaluations + n,
        )

    return replace(polished, pending=guaranteed)
