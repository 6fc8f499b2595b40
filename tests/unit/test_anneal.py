"""The compiled Metropolis loop against a readable pure-Python port of PAPER section 5, plus the
properties a user relies on: determinism, scale invariance, the geometric ablation."""

import math
from dataclasses import replace

import numpy as np
import pytest

from splinesynth import make_problem, synthesize
from splinesynth.geometry.obstacles import Obstacle
from tests.unit.test_cost import reference_cost


class ParkMiller:
    def __init__(self, seed):
        self.x = seed

    def uniform(self):
        self.x = (16807 * self.x) % 2147483647
        return self.x / 2147483647


def reference_anneal(problem, seed):
    """Melting, then outer loops with the hybrid rule; returns the per-loop (T, eps, cost) rows."""
    a = problem.anneal
    rng = ParkMiller(seed)
    P0 = problem.initial_curve.control_points.copy()
    free = np.zeros(len(P0), bool)
    free[1:-1] = True
    n_dof = 2 * P0.shape[1] * free.sum()

    def cost(P):
        return reference_cost(P, problem)[0]

    def move(P, eps):
        Q = P.copy()
        for i in range(len(P)):
            for c in range(P.shape[1]):
                if free[i]:
                    Q[i, c] = P[i, c] + eps * (2.0 * rng.uniform() - 1.0)
        return Q

    def accept(delta, T):
        return delta < 0 or rng.uniform() < math.exp(-delta / T)

    C0 = cost(P0)
    n_melt = max(50, 4 * n_dof)
    ups = [d for d in (cost(move(P0, a.eps_max)) - C0 for _ in range(n_melt)) if d > 0]
    T = np.mean(ups) / -math.log(a.acceptance)
    for _ in range(40):
        P, C, accepted = P0.copy(), C0, 0
        for _ in range(n_melt):
            Q = move(P, a.eps_max)
            CQ = cost(Q)
            if accept(CQ - C, T):
                P, C, accepted = Q, CQ, accepted + 1
        ratio = accepted / n_melt
        if ratio < a.acceptance:
            T *= 1.5
        elif ratio > 0.95:
            T /= 1.5
        else:
            break
    T0 = T
    Tf = T0 * a.alpha**a.outer_max
    P, C, rows = P0.copy(), C0, []
    for _ in range(a.outer_max):
        rho = min(1.0, max(0.0, math.log(T / Tf) / math.log(T0 / Tf)))
        eps = a.eps_max * max(rho, a.eps_floor)
        for _ in range(int(n_dof * (2 + 8 * (1 - rho)) + 0.5)):
            Q = move(P, eps)
            CQ = cost(Q)
            if accept(CQ - C, T):
                if a.schedule == "hybrid":
                    T = T * CQ / C
                P, C = Q, CQ
        rows.append((T, eps, C))
        if T <= Tf:
            break
        T *= a.alpha
    return T0, np.array(rows), P


@pytest.fixture(scope="module")
def box_problem():
    box = Obstacle.from_polygon([[8, 8], [16, 8], [16, 16], [8, 16]])
    return make_problem(
        [box],
        [[2, 13], [22, 19]],
        {
            "curve": {"order": 4, "knots": "bezier", "control_points": 4},
            "cost": {"tolerance": 1.0, "inside": "constant", "scale": "paper"},
            "anneal": {
                "eps_max": 1.0,
                "outer_max": 4,
                "stop_rtol": 0.0,
                "polish": False,
                "restarts": 1,
                "guarantee": False,
                "routes": 0,
            },
        },
    )


@pytest.mark.parametrize("schedule", ["hybrid", "geometric"])
def test_kernel_follows_the_readable_reference(box_problem, schedule):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, schedule=schedule))
    result = synthesize(problem, seed=87654321)
    T0, rows, P = reference_anneal(problem, 87654321)
    trace = result.trace
    assert len(trace) == len(rows)
    assert trace.melt_temperature == pytest.approx(T0, rel=1e-9)
    assert np.allclose(trace.temperature, rows[:, 0], rtol=1e-9)
    assert np.allclose(trace.step, rows[:, 1], rtol=1e-12)
    assert np.allclose(trace.term("total"), rows[:, 2], rtol=1e-9)
    assert np.allclose(trace.control_points[-1], P, rtol=1e-12)
    assert np.array_equal(result.curve.control_points, trace.best_control_points[-1])


def test_same_seed_is_bit_identical_and_seeds_differ(box_problem):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=60))
    a, b = synthesize(problem, seed=29), synthesize(problem, seed=29)
    c = synthesize(problem, seed=30)
    assert np.array_equal(a.curve.control_points, b.curve.control_points)
    assert a.evaluations == b.evaluations
    assert not np.array_equal(a.curve.control_points, c.curve.control_points)


def test_scaling_all_weights_keeps_the_solution(box_problem):
    """PAPER section 3: K1..K5 times one factor must not change the solution (a power of two
    keeps every floating-point decision identical)."""
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=60))
    c = problem.cost
    scaled = replace(problem, cost=replace(c, K1=4 * c.K1, K2=4 * c.K2, K3=4 * c.K3, K4=4 * c.K4, K5=4 * c.K5))
    a, b = synthesize(problem, seed=9725), synthesize(scaled, seed=9725)
    assert np.array_equal(a.curve.control_points, b.curve.control_points)
    assert b.cost["total"] == 4 * a.cost["total"]


def test_geometric_schedule_keeps_T_fixed_inside_the_loop(box_problem):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=30, schedule="geometric"))
    trace = synthesize(problem, seed=583).trace
    expected = trace.melt_temperature * problem.anneal.alpha ** np.arange(len(trace))
    assert np.allclose(trace.temperature, expected, rtol=1e-12)


def test_trace_is_consistent(box_problem):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=80, stop_rtol=1e-6, polish=True))
    result = synthesize(problem, seed=12345678)
    t = result.trace
    assert len(t) <= 80 and t.stop_reason in ("unchanged", "outer_max", "final_temperature")
    assert np.all(np.diff(t.evaluations) > 0) and t.evaluations[-1] < result.evaluations
    assert np.all(np.diff(t.best_cost) <= 0)
    assert result.anneal_cost == t.best_cost[-1]
    assert result.cost["total"] <= result.anneal_cost  # the polish never makes it worse
    assert np.allclose(t.cost[:, 0], t.cost[:, 1:].sum(axis=1))
    unpolished = synthesize(replace(problem, anneal=replace(problem.anneal, polish=False)), seed=12345678)
    assert np.array_equal(unpolished.trace.best_control_points[-1], unpolished.curve.control_points)
    assert unpolished.cost["total"] == result.anneal_cost
    assert unpolished.evaluations == unpolished.trace.evaluations[-1]
    assert np.all((t.acceptance >= 0) & (t.acceptance <= 1))
    # fixed ends never move
    assert np.all(t.control_points[:, 0] == problem.initial_curve.control_points[0])
    assert np.all(t.control_points[:, -1] == problem.initial_curve.control_points[-1])


def test_polish_never_raises_the_cost_and_helps(box_problem):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=100, stop_rtol=1e-6, polish=True))
    for seed in (1, 2, 3):
        polished = synthesize(problem, seed=seed)
        raw = synthesize(replace(problem, anneal=replace(problem.anneal, polish=False)), seed=seed)
        assert polished.cost["total"] <= raw.cost["total"]
        assert polished.anneal_cost == raw.cost["total"]
        assert polished.evaluations > raw.evaluations


def test_restarts_are_deterministic_and_keep_the_best(box_problem):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=60, restarts=3, polish=False))
    a, b = synthesize(problem, seed=5), synthesize(problem, seed=5)
    assert np.array_equal(a.curve.control_points, b.curve.control_points)
    assert len(a.restarts) == 3 and a.restarts[0][0] == 5
    assert a.cost["total"] == min(cost for _, cost in a.restarts)
    single = synthesize(replace(problem, anneal=replace(problem.anneal, restarts=1)), seed=5)
    assert single.cost["total"] == a.restarts[0][1]
    assert a.evaluations > single.evaluations


def test_thread_count_does_not_change_the_result(box_problem, monkeypatch):
    problem = replace(box_problem, anneal=replace(box_problem.anneal, outer_max=40, restarts=3))
    threaded = synthesize(problem, seed=11)
    monkeypatch.setenv("SPLINESYNTH_THREADS", "1")
    serial = synthesize(problem, seed=11)
    assert np.array_equal(threaded.curve.control_points, serial.curve.control_points)
    assert threaded.restarts == serial.restarts
