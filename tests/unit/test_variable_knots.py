"""Interior knots as design variables: the compiled basis against scipy, the moves' invariants,
and a synthesis that reports the knots it found."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from splinesynth import make_problem, synthesize
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.pipeline.kernels.knots import basis_into, knot_groups, propose_knots
from splinesynth.pipeline.kernels.rng import make_state
from splinesynth.pipeline.kernels.types import Basis, KnotMoves


@pytest.mark.parametrize("order,n_control", [(2, 5), (3, 6), (4, 7), (5, 9), (7, 12)])
def test_compiled_basis_against_scipy(order, n_control):
    rng = np.random.default_rng(order)
    inner = np.sort(rng.uniform(0.1, 2.9, n_control - order))
    knots = np.concatenate([np.zeros(order), inner, np.full(order, 3.0)])
    u = np.concatenate([np.linspace(0, 3, 57), inner])
    first = np.empty(u.size, dtype=np.int64)
    basis = np.empty((3, u.size, order))
    basis_into(knots, order - 1, n_control, u, 2, Basis(first, basis))
    P = rng.normal(size=(n_control, 2))
    spline = BSpline(knots, P, order - 1)
    for m in range(3):
        ours = np.einsum("ir,ird->id", basis[m], P[first[:, None] + np.arange(order)])
        assert np.abs(ours - spline(u, nu=m)).max() <= 1e-11 * max(1.0, np.abs(spline(u, nu=m)).max())


def test_knot_moves_keep_the_vector_valid():
    knots = np.array([0, 0, 0, 0, 1, 1, 1, 2, 3, 3, 3, 3], dtype=float)
    groups, lengths = knot_groups(knots, 4)
    assert groups.tolist() == [4, 7] and lengths.tolist() == [3, 1]
    state, out, current = make_state(77), np.empty_like(knots), knots.copy()
    moves = KnotMoves(groups, lengths, np.zeros(0), 0.8, 0.05)
    for _ in range(2000):
        propose_knots(current, moves, 4, 0.8, state, out)
        current = out.copy()
        assert np.all(current[:4] == 0) and np.all(current[-4:] == 3)
        assert current[4] == current[5] == current[6]  # the triple knot moves as one
        values = np.unique(current)
        assert np.all(np.diff(values) >= 0.05 - 1e-12)


def test_synthesis_with_variable_knots_reports_them():
    obstacles = [
        Obstacle.from_polygon([[3, -1], [5, -1], [5, 2], [3, 2]]),
        Obstacle.from_polygon([[7, -2], [9, -2], [9, 0.5], [7, 0.5]]),
    ]
    settings = {
        "curve": {"order": 4, "control_points": 7, "variable_knots": True, "knot_spacing": 0.05},
        "cost": {"tolerance": 0.4},
        "anneal": {"restarts": 2, "routes": 0},  # hot anneals from the chord: the knots move
    }
    problem = make_problem(obstacles, [[0, 0], [12, 0]], settings)
    a, b = synthesize(problem, seed=3), synthesize(problem, seed=3)
    assert np.array_equal(a.curve.knots, b.curve.knots)
    assert not np.array_equal(a.curve.knots, problem.initial_curve.knots)
    inner = np.unique(a.curve.knots)
    assert inner[0] == 0 and inner[-1] == 4 and np.all(np.diff(inner) >= 0.05 * 4 - 1e-12)
    assert a.trace.knots.shape == (len(a.trace), 11)
    assert a.feasible
    fixed = synthesize(
        make_problem(
            obstacles, [[0, 0], [12, 0]], {**settings, "curve": {**settings["curve"], "variable_knots": False}}
        ),
        seed=3,
    )
    assert np.array_equal(fixed.curve.knots, problem.initial_curve.knots)
