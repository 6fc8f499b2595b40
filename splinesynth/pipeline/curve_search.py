"""The search over starts for a curve: anneals from the drawn path and from each route class
(``route_starts.py``), each start's best polished and guaranteed; a route class's fitted polygon
is also refined by the dense simplex (``dense.py``), which wins most of the time; then, while no
candidate keeps the tolerance, escalation: the other route classes, then more control points
(``escalation.py``: the starts refitted, with more samples where thin pieces would slip between
them), and last the rescue (the guarantee on dense samples for the nearest candidates); then, when
the control-point count is no one's choice, more control points for route classes whose routes are
shorter than the best valid curve (``_shorter_classes``). The two
best valid candidates get the dense simplex once more (the finish, in threads) and the best wins;
the best of each route class comes back as an alternative.

Budget (round 1): the drawn path gets ``max(1, restarts // DRAWN_SHARE)`` anneals, each of the first
``[anneal] routes`` classes a simplex, and ANNEALS_PER_CLASS anneals when the simplex's curve does
not keep t; escalation rounds give every start of the round the same. A class's anneals start
cold (melting to CLASS_ACCEPTANCE, steps of at most CLASS_STEP x the chord): melted to the usual
80 % acceptance they wander out of the class they were started in (measured on fig09: 3 of 6
classes kept hot, 6 of 6 cold). Seeds are the one seed's jumped-ahead streams in a fixed order, so
a run is bit-identical whatever the thread count.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, fields, replace
from functools import cached_property

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import Clearance
from splinesynth.geometry.waypoints import missed, waypoint_hits
from splinesynth.model.problem import Problem
from splinesynth.pipeline import progress
from splinesynth.pipeline.dense import DENSE_GUARDS, dense_simplex
from splinesynth.pipeline.escalation import MORE_CONTROL_POINTS, more_control_points, refitted, thin_piece_samples
from splinesynth.pipeline.kernels.types import Basis
from splinesynth.pipeline.route_starts import (
    CANDIDATES,
    Routes,
    Start,
    curve_signature,
    drawn_start,
    find_routes,
    searches_classes,
)
from splinesynth.pipeline.search import (
    GUARD_MARGIN,
    AnnealRun,
    KernelInputs,
    anneal_once,
    anneal_restarts,
    final_terms,
    in_threads,
    may_start,
    polish_state,
    restart_seeds,
)

ANNEALS_PER_CLASS = 1
DRAWN_SHARE = 4  # with route classes the drawn path gets [anneal] restarts // this anneals (at least 1)
CLASS_ACCEPTANCE = 0.3  # a route class's anneals melt only to this acceptance (the drawn path's: [anneal])
CLASS_STEP = 0.02  # ... with steps of at most this share of the chord: hot anneals leave the class
CLASS_SIMPLEX_EVALUATIONS = 1000  # ... for this many evaluations: enough to rank the classes (20/20
# within 1 % on the 7 route scenes, as at 2000, at 10-30 % less time); the finish refines the winner
CLASS_SIMPLEX_MARGIN = 0.01  # the simplex from a class's polygon aims at t (1 + this): it keeps t, mostly
FINISH_EVALUATIONS = 3000  # the finish: the dense simplex from the best valid candidate, this many
FINISH_ROUNDS = 3  # ... evaluations in this many runs (fig09 within 1 %: 20/20; at 2 x 1000, 23.44 > 23.43)
FINISH_GAIN = 1e-4  # ... and no further once a run took less than this share of the cost off
FINISH_CANDIDATES = 2  # the finish refines this many best valid candidates (in threads), the best wins:
# the cheapest before it is not always the cheapest after (fig09: the drawn path at 23.48, class 1 23.39)
FINISH_REACH = 0.02  # ... each within this share of the best's cost before it (a finish took 0.05-0.9 % off
# on the 7 route scenes; a second that won was within 1.25 %, the ones 4-2700 % behind never did)
FINISH_BLEND_STEPS = 8  # bisections back toward the candidate when the finish falls short of t
RESCUE_CANDIDATES = 2  # when no candidate keeps t after escalation: this many nearest get the dense guarantee
SHORTER_CLASS_GAP = 0.1  # with a count not set by the user (or raised by escalation), a route class without a
# valid curve whose route is this share shorter than the best valid curve gets the counts not tried yet, then
SHORTER_CLASS_MORE = (4.0,)  # these x the control points (441 circles at t = 0.12: the drawn path kept t at
# 3 x 4 control points, 1.83 x the shortest route's length; class 6 at 16 keeps t, 1.05 x)
# the curve pipeline's certification and guarantee, handed to the candidates' refinements
GuaranteeFor = Callable[..., tuple[np.ndarray, Clearance, list[float], int]]
ClearanceFor = Callable[[BSplineCurve, KernelInputs], Clearance]


@dataclass(frozen=True)
class Candidate:
    """One start refined: its best anneal polished and guaranteed, or a route class's simplex
    (``best`` None: no anneal was needed). ``problem`` is the problem it was solved for
    (escalation may have added control points); clearance is certified."""

    start: Start
    problem: Problem
    curve: BSplineCurve
    clearance: Clearance
    terms: np.ndarray
    runs: tuple[AnnealRun, ...]
    best: AnnealRun | None
    guards: tuple[float, ...]
    evaluations: int
    signature: tuple[int, ...] | None
    pending: Callable[[], Candidate] | None = field(default=None, compare=False, repr=False)
    skipped: int = 0  # anneals planned for its start but not run: its class's simplex kept t

    @cached_property
    def feasible(self) -> bool:
        """Keeps the tolerance, and passes every waypoint (``[curve] through``) within its tolerance."""
        if not self.clearance.distance >= float(self.problem.cost.tolerance):
            return False
        if self.problem.through is None:
            return True
        return not missed(waypoint_hits(self.curve, self.problem.through), float(self.problem.through_tolerance))

    @property
    def total(self) -> float:
        return float(self.terms[0])


Refine = Callable[[Problem, KernelInputs, Start, list[int], float, Sequence[AnnealRun]], Candidate]
Finish = Callable[[Candidate, KernelInputs, float], Candidate]


def _rank(c: Candidate) -> tuple[bool, float]:
    """Valid first, then the lowest cost; an invalid one by how far it falls short."""
    return (not c.feasible, c.total if c.feasible else -c.clearance.distance)


def _settle(candidates: list[Candidate], deadline: float) -> list[Candidate]:
    """Run the guarantee of the candidates that need one, cheapest first, and only while it can
    still win: the guarantee never makes a curve cheaper than its polished self, so a candidate
    whose polished cost is no lower than the best valid one's is left as it is (infeasible, not
    guaranteed). Saves most guarantees on scenes with several classes. Once one keeps t, a
    candidate inside an obstacle (clearance <= 0) is left too: its guarantee pushes it through the
    obstacle, rarely out (the slalom's drawn path: 1 of 10 seeds kept t, after 10 rounds, 0.23 s;
    never the winner)."""
    best = min((c.total for c in candidates if c.feasible), default=float("inf"))
    out = list(candidates)
    for i in sorted(range(len(out)), key=lambda j: out[j].total):
        c = out[i]
        if c.pending is None or c.total >= best or (best < float("inf") and c.clearance.distance <= 0.0):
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
        return refine(problem, replace(k, control_points=start.control_points), start, seeds, deadline, ())

    return in_threads(one, len(jobs), deadline)


@dataclass(frozen=True)
class SearchOutcome:
    """The winner, every candidate (for the alternatives), the routes found, the anneals asked for
    (less those a class's simplex made unneeded), and one line per round for the log (and for the
    infeasibility message)."""

    best: Candidate
    candidates: tuple[Candidate, ...]
    routes: Routes
    asked: int
    log: tuple[str, ...]


def search_starts(
    problem: Problem,
    build: Callable[[Problem], KernelInputs],
    refine: Refine,
    seed: int,
    deadline: float,
    finish: Finish | None = None,
    rescue: Finish | None = None,
) -> SearchOutcome:
    """Round 1 over the drawn path and the first ``[anneal] routes`` classes; escalation rounds
    while no candidate keeps the tolerance (the other classes, then more control points), each
    only before the deadline; when none keeps it after all of them, the rescue (``_rescued``).
    A proof that no route exists skips escalation and rescue. The drawn path's anneals and its
    polish run in a background thread while the classes are searched and refined (find_routes is
    10-40 ms of Python); when no class is found it gets the rest of the restarts after the round.
    The seeds go out in the same order either way, so the result does not depend on the timing."""
    a = problem.anneal
    k = build(problem)
    stream = iter(
        restart_seeds(
            seed,
            1
            + a.restarts
            + ANNEALS_PER_CLASS * (CANDIDATES + 8 * (len(MORE_CONTROL_POINTS) + len(SHORTER_CLASS_MORE)) + a.routes),
        )
    )

    def jobs(starts: list[Start], per: list[int]) -> list[tuple[Start, list[int]]]:
        return [(s, [next(stream) for _ in range(n)]) for s, n in zip(starts, per)]

    def inputs(p: Problem) -> KernelInputs:
        """k for the problem or a class's cold variant of it (the kernels never read [anneal])."""
        same = all(getattr(p, f.name) is getattr(problem, f.name) for f in fields(Problem) if f.name != "anneal")
        return k if same else build(p)

    # the drawn path's anneals run in the background while the route classes are searched and refined
    drawn = drawn_start(problem)
    kd = replace(k, control_points=drawn.control_points)
    early = [
        next(stream)
        for _ in range(max(1, a.restarts // DRAWN_SHARE) if searches_classes(problem, k.packed) else a.restarts)
    ]
    progress.planned(len(early))
    background = ThreadPoolExecutor(max_workers=1)

    def refined(more: int) -> Candidate:
        """The drawn path's anneals done (and ``more`` when all were run), the best polished, its
        guarantee pending."""
        ran = [run for run in (f.result() for f in annealing) if run is not None]
        seeds = [r.seed for r in ran] + ([next(stream) for _ in range(more)] if len(ran) == len(early) else [])
        return refine(problem, kd, drawn, seeds, deadline, ran)

    try:  # one work item per anneal: on Ctrl-C / SIGTERM the ones not started never start
        annealing = [background.submit(_anneal_before, problem, kd, s, i, deadline) for i, s in enumerate(early)]
        routes = find_routes(problem, k.packed, seed)
        first = [routes.starts[0], *routes.starts[1 : 1 + a.routes]]
        rest = list(routes.starts[1 + a.routes : 1 + CANDIDATES])
        counts = [max(1, a.restarts // DRAWN_SHARE) if len(first) > 1 else a.restarts] + [ANNEALS_PER_CLASS] * (
            len(first) - 1
        )
        progress.planned(sum(counts) - len(early))
        # with its anneals all asked for, the drawn path's polish also runs beside the classes' round
        polishing = background.submit(refined, 0) if counts[0] <= len(early) else None
        classes = _round(problem, k, refine, jobs(first[1:], counts[1:]), deadline)
        candidate = polishing.result() if polishing else None
    except BaseException:
        background.shutdown(wait=False, cancel_futures=True)
        raise
    background.shutdown()
    if candidate is None:  # no route class: the drawn path gets the rest of the restarts
        candidate = refined(counts[0] - len(early))
    candidates = [candidate, *classes]
    if not any(c.feasible for c in candidates):  # else the guarantees still owed run beside the finish
        candidates = _settle(candidates, deadline)
    asked = sum(counts) - sum(c.skipped for c in candidates)
    log = [f"round 1: {len(first)} starts ({', '.join(s.label for s in first)}), {_anneals(counts, candidates)}"]

    def with_more(factor: float, chosen: Sequence[Start]) -> tuple[str, Problem, list[Start]] | None:
        """The round of ``factor`` x the control points for these starts, refitted (None: no more)."""
        more = more_control_points(problem, factor)
        if more is None:
            return None
        starts = [refitted(more, s, k.packed) for s in chosen]
        more = thin_piece_samples(more, k.packed, starts)
        what = f"{more.initial_curve.n_control} control points"
        if more.cost.samples > problem.cost.samples:
            what += f", {more.cost.samples} samples"
        return what, more, starts

    factors_left = list(MORE_CONTROL_POINTS)

    def escalation() -> Iterator[tuple[str, Problem, list[Start]]]:
        """The escalation rounds, each made only when it is reached (the refits cost ~10 ms)."""
        if routes.proof:
            return
        yield "the other route classes", problem, rest
        while factors_left:
            step = with_more(factors_left.pop(0), routes.starts[: 1 + min(CANDIDATES, max(a.routes, 1))])
            if step is not None:
                yield step

    def escalate(heading: str, p: Problem, starts: list[Start]) -> None:
        """One escalation round: ANNEALS_PER_CLASS anneals for each start, the guarantees settled."""
        nonlocal asked, candidates
        per = [ANNEALS_PER_CLASS] * len(starts)
        progress.planned(sum(per))
        more = _round(p, inputs(p), refine, jobs(starts, per), deadline)
        asked += sum(per) - sum(c.skipped for c in more)
        candidates = _settle(candidates + more, deadline)
        log.append(f"{heading}: {len(starts)} starts, {_anneals(per, more)}")

    rounds = escalation()
    while not any(c.feasible for c in candidates) and time.perf_counter() <= deadline:
        step = next(rounds, None)
        if step is None:
            break
        what, p, starts = step
        if starts:  # (no other route classes: on to more control points)
            escalate(f"escalation: {what}", p, starts)
    # a count taken from the path, or one the escalation already raised, is no one's choice: raised
    # again while a route class has a route shorter than the best valid curve (_shorter_classes)
    escalated = any(c.problem.initial_curve.n_control > problem.initial_curve.n_control for c in candidates)
    free_count = escalated or not problem.control_points_given
    for factor in (factors_left + list(SHORTER_CLASS_MORE)) if free_count else []:
        shorter = _shorter_classes(candidates, routes.starts, escalated)
        if not shorter or time.perf_counter() > deadline:
            break
        step = with_more(factor, [s for s in routes.starts if s.label in shorter])
        if step is not None:
            escalate(f"escalation for a shorter class: {step[0]}", step[1], step[2])
    if rescue is not None and a.guarantee and not routes.proof and not any(c.feasible for c in candidates):
        candidates, line = _rescued(candidates, lambda c: rescue(c, inputs(c.problem), deadline), deadline)
        log.extend(line)
    if finish is not None and a.polish and any(c.feasible for c in candidates) and time.perf_counter() <= deadline:
        candidates, finished_line = _finished(candidates, lambda c: finish(c, inputs(c.problem), deadline), deadline)
        log.append(finished_line)
    else:
        candidates = _settle(candidates, deadline)
    best = min(candidates, key=_rank)
    return SearchOutcome(best, tuple(candidates), routes, asked, tuple(log))


def _shorter_classes(candidates: Sequence[Candidate], starts: Sequence[Start], escalated: bool) -> set[str]:
    """The route classes (their routes found at t: each keeps t) whose route is SHORTER_CLASS_GAP
    shorter than the best valid candidate's curve, and that have no valid candidate yet or, once
    the escalation raised the count, none that short: with more control points a curve of that
    class may keep t, or follow its route closer, and win."""
    valid = [c for c in candidates if c.feasible]
    if not valid:
        return set()
    best = min(valid, key=_rank).curve.length()
    kept = {c.start.label for c in valid}
    return {
        s.label
        for s in starts
        if s.path is not None
        and (escalated or s.label not in kept)
        and float(np.linalg.norm(np.diff(s.path, axis=0), axis=1).sum()) < (1 - SHORTER_CLASS_GAP) * best
    }


def _best_valid(candidates: Sequence[Candidate]) -> list[int]:
    """Indices of the FINISH_CANDIDATES best valid candidates, best first, each within FINISH_REACH
    of the best's cost."""
    top = sorted((j for j, c in enumerate(candidates) if c.feasible), key=lambda j: _rank(candidates[j]))
    if not top:
        return []
    reach = candidates[top[0]].total + FINISH_REACH * abs(candidates[top[0]].total)
    return [j for j in top[:FINISH_CANDIDATES] if candidates[j].total <= reach]


def _finished(
    candidates: list[Candidate], finish: Callable[[Candidate], Candidate], deadline: float
) -> tuple[list[Candidate], str]:
    """The guarantees ``_settle`` still owes and the finish of the best valid candidates
    (``_best_valid`` after them), overlapped in two threads: one finishes the best valid candidate
    at once, the other runs the guarantees, then finishes the rest of the best. A guarantee so no
    longer holds a core alone (the cup's drawn path: 12 ms a run, never the winner). The same
    candidates are finished as when settling first, unless guaranteed ones push the first out of
    the best: then it is finished too (only better). Returns (the candidates, the log line)."""
    first = _best_valid(candidates)[0]

    def job(i: int) -> tuple[list[Candidate], dict[int, Candidate]]:
        if i == 0:
            return [], {first: finish(candidates[first])}
        settled = _settle(candidates, deadline)
        rest = [j for j in _best_valid(settled) if j != first]
        return settled, {j: finish(settled[j]) for n, j in enumerate(rest) if may_start(1 + n, deadline)}

    out, done = list(candidates), {}
    for settled, finished in in_threads(job, 2, deadline):
        out = settled or out
        done.update(finished)
    for j, c in done.items():
        out[j] = c
    labels = ", ".join(candidates[j].start.label for j in done)
    return out, f"finished: the simplex on dense samples from the {len(done)} best ({labels})"


def _anneal_before(problem: Problem, k: KernelInputs, seed: int, index: int, deadline: float) -> AnnealRun | None:
    """One of the drawn path's anneals in the background, when it may start (``may_start``, as
    ``in_threads`` runs them)."""
    return anneal_once(problem, k, seed) if may_start(index, deadline) else None


def _anneals(planned: list[int], done: list[Candidate]) -> str:
    """The anneals of a round in words: "5 anneals", or "2 anneals (3 not needed: ...)"."""
    skipped = sum(c.skipped for c in done)
    run = sum(planned) - skipped
    text = f"{run} anneal{'' if run == 1 else 's'}"
    return text + (f" ({skipped} not needed: the classes' simplexes kept the tolerance)" if skipped else "")


def _rescued(
    candidates: list[Candidate], rescue: Callable[[Candidate], Candidate], deadline: float
) -> tuple[list[Candidate], list[str]]:
    """The RESCUE_CANDIDATES nearest candidates short of t but outside the obstacles (0 < clearance
    < t: a curve inside one is pushed through it, not out), nearest first, each given the
    guarantee on dense samples (``rescue_candidate``) until one keeps the tolerance, each only
    before the deadline: (the candidates, the log line, if any was tried). Measured on 8
    alternating walls at 10 control points (refits pushed to t / 4 only): the escalation's
    simplex ended at 0.9955 t and the guarantee at 0.9989 t (12 rounds, each cutting the band
    between the samples somewhere else); with the dense samples it keeps t after 5 rounds."""
    short = [i for i, c in enumerate(candidates) if 0.0 < c.clearance.distance < float(c.problem.cost.tolerance)]
    near = sorted(short, key=lambda i: -candidates[i].clearance.distance)[:RESCUE_CANDIDATES]
    out, tried = list(candidates), []
    for i in near:
        if time.perf_counter() > deadline:
            break
        tried.append(out[i].start.label)
        out[i] = rescue(out[i])
        if out[i].feasible:
            break
    if not tried:
        return out, []
    kept = any(out[i].feasible for i in near)
    return out, [
        f"rescue: the guarantee on {DENSE_GUARDS} more samples from the {len(tried)} nearest ({', '.join(tried)}): "
        + ("keeps the tolerance" if kept else "none keeps the tolerance")
    ]


def rescue_candidate(
    c: Candidate,
    k: KernelInputs,
    deadline: float,
    basis_for: Callable[..., Basis],
    guarantee_for: GuaranteeFor,
    clearance_for: ClearanceFor,
) -> Candidate:
    """An invalid candidate given the guarantee again, its band charged from the first round on
    at DENSE_GUARDS more samples evenly spaced in u (and at its own guards); certified. Only
    when no candidate keeps the tolerance, so no valid result changes."""
    problem = c.problem
    plain = replace(k, basis=basis_for(problem, c.curve))
    a, b = c.curve.domain
    dense = [*np.linspace(a, b, DENSE_GUARDS).tolist(), *c.guards]
    P, clearance, guards, n = guarantee_for(problem, plain, c.curve, c.curve.control_points, deadline, dense)
    done = replace(
        c,
        curve=c.curve.with_control_points(P),
        clearance=clearance,
        terms=final_terms(plain, P),
        guards=tuple(guards),
        evaluations=c.evaluations + n,
    )
    return done if _rank(done) < _rank(c) else c


def finish_candidate(
    c: Candidate, k: KernelInputs, deadline: float, basis_for: Callable[..., Basis], clearance_for: ClearanceFor
) -> Candidate:
    """A valid candidate refined by the dense simplex (``dense.py``: FINISH_EVALUATIONS in
    FINISH_ROUNDS runs) aimed at t (1 + GUARD_MARGIN); certified, and kept only when it is valid
    and cheaper at the problem's samples. When the simplex's curve falls short of t, the way back
    is along the line to the candidate (valid at its end): the largest share of the step that
    stays valid, by FINISH_BLEND_STEPS bisections of the certified clearance. Measured against the
    guarantee there (the 7 route scenes, seeds 1-2): as cheap or cheaper on each, at a tenth of
    the time; the guarantee's polish often ended dearer than the candidate (slalom, cup, grid,
    fig12, clutter: the finish was lost)."""
    problem = c.problem
    tol = float(problem.cost.tolerance)
    P, n = dense_simplex(
        problem,
        k,
        c.curve,
        c.guards,
        basis_for,
        tol * (1.0 + GUARD_MARGIN),
        FINISH_EVALUATIONS,
        FINISH_ROUNDS,
        FINISH_GAIN,
    )
    plain = replace(k, basis=basis_for(problem, c.curve))

    def at(share: float) -> Candidate:
        Q = c.curve.control_points + share * (P - c.curve.control_points) if share < 1.0 else P
        curve = c.curve.with_control_points(Q)
        return replace(c, curve=curve, clearance=clearance_for(curve, plain), terms=final_terms(plain, Q))

    done = at(1.0)
    if not done.feasible and done.total < c.total:
        low, high, done = 0.0, 1.0, c
        for _ in range(FINISH_BLEND_STEPS):
            trial = at(0.5 * (low + high))
            if trial.feasible:
                low, done = 0.5 * (low + high), trial
            else:
                high = 0.5 * (low + high)
    done = replace(done, evaluations=c.evaluations + int(n))
    return done if done.feasible and done.total < c.total else c


def best_per_class(candidates: Sequence[Candidate], count: int, routes: Routes) -> list[Candidate]:
    """The best candidate of each route class, ranked, at most ``count``: each with the class of
    its final curve (its signature, None without a route scene: then a class of its own), found
    in rank order only until ``count`` classes are in (a signature costs ~1 ms)."""
    best: dict[object, Candidate] = {}
    for i, c in enumerate(sorted(candidates, key=_rank)):
        if len(best) == count:
            break
        signature = curve_signature(routes.scene, c.problem, c.curve.control_points, routes.searched_at)
        best.setdefault(signature if signature is not None else ("unknown", i), replace(c, signature=signature))
    return sorted(best.values(), key=_rank)


def _class_simplex(
    problem: Problem, k: KernelInputs, start: Start, basis_for: Callable[..., Basis], clearance_for: ClearanceFor
) -> Candidate | None:
    """The dense simplex from a route class's fitted polygon (CLASS_SIMPLEX_EVALUATIONS, aimed at
    t (1 + CLASS_SIMPLEX_MARGIN)), certified; None without ``[anneal] polish``."""
    if not problem.anneal.polish:
        return None
    fitted = problem.initial_curve.with_control_points(start.control_points)
    aim = float(problem.cost.tolerance) * (1.0 + CLASS_SIMPLEX_MARGIN)
    Q, n = dense_simplex(problem, k, fitted, (), basis_for, aim, CLASS_SIMPLEX_EVALUATIONS)
    curve = fitted.with_control_points(Q)
    return Candidate(
        start, problem, curve, clearance_for(curve, k), final_terms(k, Q), (), None, (), n, start.signature
    )


def refine_start(
    problem: Problem,
    k: KernelInputs,
    start: Start,
    seeds: list[int],
    deadline: float,
    ran: Sequence[AnnealRun],
    basis_for: Callable[[Problem, BSplineCurve], Basis],
    guarantee_for: GuaranteeFor,
    clearance_for: ClearanceFor,
) -> Candidate:
    """A start's anneals (one thread: the round runs starts in parallel) and the best polished; a
    polished curve that does not keep the tolerance comes back with its guarantee pending
    (``_settle`` runs it when the candidate can still win). A route class is first refined by the
    simplex from its fitted polygon; its anneals run only when that curve does not keep t, and the
    better of the two is kept (measured on the 7 route scenes, 10 seeds: the simplex ranked first
    in 200 of 200 classes, and skipping the anneals took 25-40 % off the wall time)."""
    is_class = start.signature is not None and start.label != "drawn path"
    if is_class:  # a route class: anneal cold, stay in it
        cold = replace(
            problem.anneal,
            acceptance=min(problem.anneal.acceptance, CLASS_ACCEPTANCE),
            eps_max=min(float(problem.anneal.eps_max), CLASS_STEP * problem.chord),
        )
        problem = replace(problem, anneal=cold)
    initial = k  # its basis is the initial knots'
    simplex = _class_simplex(problem, k, start, basis_for, clearance_for) if is_class else None
    if simplex is not None and simplex.feasible:
        progress.planned(-len(seeds))
        return replace(simplex, skipped=len(seeds))
    runs = [*ran, *anneal_restarts(problem, k, seeds[len(ran) :], deadline, threads=1)]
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
    if simplex is not None:
        evaluations += simplex.evaluations
        if _rank(simplex) < _rank(polished):
            found, k, P = simplex.curve, initial, simplex.curve.control_points
            polished = replace(simplex, runs=tuple(runs), best=best)
    polished = replace(polished, evaluations=evaluations)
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
