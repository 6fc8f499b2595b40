"""Our versions of the paper's experiments: the files are reproducible, fig05/fig06 have the two
minima the paper describes, and the annealer finds the global one from both starts (Table 1)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

import splinesynth as ss
from splinesynth.pipeline.curve import cost_function

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "data" / "paper"
CASE_A_SEEDS = [453675415, 12345678, 87654321, 462383, 9725]
CASE_B_SEEDS = [12345678, 29, 19483, 675391, 583]
BOX_TOP = 16.0


def test_generator_reproduces_the_committed_files(tmp_path):
    spec = importlib.util.spec_from_file_location("make_paper_cases", ROOT / "data" / "make_paper_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(p.name for p in PAPER.iterdir() if p.suffix in (".dxf", ".toml", ".stl"))
    for name in names:
        assert (tmp_path / name).read_bytes() == (PAPER / name).read_bytes(), name


def free_point_cost(problem):
    cost = cost_function(problem)
    P0 = problem.initial_curve.control_points

    def of_free_points(x):
        P = P0.copy()
        P[1:-1] = x.reshape(-1, 2)
        return cost(P)

    return of_free_points


def test_fig05_has_two_minima_over_is_global():
    """Local searches (Nelder-Mead, independent of our annealer) from over and under the box."""
    problem = ss.load_problem(PAPER / "fig05.dxf")
    cost = free_point_cost(problem)
    over = minimize(
        cost, [7, 19, 15, 19], method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 4000}
    )
    under = minimize(cost, [6, 3, 15, 3], method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 4000})
    assert over.x[1] > BOX_TOP and under.x[1] < 8.0
    assert over.fun < 1.0 < 5.0 < under.fun


@pytest.mark.parametrize("case,seeds", [("fig05", CASE_A_SEEDS), ("fig06", CASE_B_SEEDS)])
def test_table1_every_run_ends_over_the_obstacle(case, seeds):
    problem = ss.load_problem(
        PAPER / f"{case}.dxf", anneal={"restarts": 1, "polish": False, "guarantee": False, "routes": 0}
    )  # as the paper
    costs = []
    for seed in seeds:
        result = ss.synthesize(problem, seed=seed)
        points = result.curve.evaluate(result.curve.sample_parameters(200))
        above = points[(points[:, 0] > 8) & (points[:, 0] < 16)]
        assert np.all(above[:, 1] > BOX_TOP), (case, seed)
        assert result.cost["obstacle"] == 0.0
        costs.append(result.cost["total"])
    assert max(costs) <= 1.12 * min(costs)  # the paper's own Table 1 spreads 2.64-2.95, 11.7%


def test_fig14_keeps_the_repeated_knot():
    result = ss.synthesize(ss.load_problem(PAPER / "fig14.dxf"))
    assert result.curve.knots.tolist() == [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2]
    assert np.allclose(result.curve.evaluate(1.0), result.curve.control_points[3])


@pytest.mark.slow
def test_fig09_and_fig11_reach_nearly_identical_solutions():
    """The paper: from the chord and from a perturbed start, nearly identical curves (with the
    default restarts)."""
    a = ss.synthesize(ss.load_problem(PAPER / "fig09.dxf"))
    b = ss.synthesize(ss.load_problem(PAPER / "fig11.dxf"))
    assert abs(a.cost["total"] - b.cost["total"]) <= 0.03 * a.cost["total"]
    u = a.curve.sample_parameters(200)
    # within 5 % of the chord (34): measured 1.36 with the route search (the default seed)
    assert np.abs(a.curve.evaluate(u) - b.curve.evaluate(u)).max() < 0.05 * a.problem.chord
