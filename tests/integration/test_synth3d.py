"""Spatial curves and surface patches synthesized around solid obstacles: the constraints hold
exactly (fixed ends, corners, sliding edge points on their lines), the certified clearance is
checked against trimesh on a dense sampling, and runs are reproducible."""

import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh

import splinesynth as ss
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.model.surface_problem import make_surface_problem
from splinesynth.pipeline.surface import surface_moves

ROOT = Path(__file__).resolve().parents[2]


def box_obstacle(lower, upper, name="box"):
    box = trimesh.creation.box(bounds=[lower, upper])
    return Obstacle.from_mesh(box.vertices, box.faces, [box.vertices], source=name)


def dense_clearance(points, obstacles):
    """min over obstacles of our signed distance (trimesh's is positive inside)."""
    return min(
        float(np.min(-trimesh.proximity.signed_distance(trimesh.Trimesh(o.outline, o.faces), points)))
        for o in obstacles
    )


def test_degrees_of_freedom_count_six_per_free_point_in_space():
    """The inner-loop length counts two signs per axis per free point (PAPER section 5)."""
    from splinesynth.pipeline.curve import moves
    from splinesynth.pipeline.kernels.anneal import degrees_of_freedom

    problem = ss.make_problem(
        [box_obstacle([-1, -1, -1], [1, 1, 1])], [[-3, 0, 0], [3, 0, 0]], {"curve": {"control_points": 7}}
    )
    m = moves(problem)
    assert degrees_of_freedom(m, 3) == 6 * 5
    s = surface_moves(fig15_problem())
    assert degrees_of_freedom(s, 3) == 6 * 4 + 2 * 8  # interior free, edges sliding


@pytest.mark.slow
def test_boundary_curves_from_a_fixed_control_net():
    """A control net with edges = "fixed": its boundary rows and columns are the boundary curves
    and stay exactly; only the interior moves."""
    net = np.zeros((4, 5, 3))
    net[..., 0], net[..., 1] = np.meshgrid(np.linspace(0, 10, 4), np.linspace(0, 10, 5), indexing="ij")
    net[0, :, 2] = [0.0, 0.8, 1.2, 0.8, 0.0]  # a curved boundary
    problem = make_surface_problem(
        [box_obstacle([3, 3, -3], [7, 7, 1])],
        {
            "surface": {"control_net": net.tolist(), "order_u": 4, "order_v": 3, "edges": "fixed"},
            "cost": {"tolerance": 0.5},
            "anneal": {"restarts": 1},
        },
    )
    result = ss.synthesize(problem)
    out = result.surface.control_points
    for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        np.testing.assert_array_equal(out[edge], net[edge])
    assert np.abs(out[1:-1, 1:-1] - net[1:-1, 1:-1]).max() > 0.5
    assert result.feasible


def test_spatial_curve_clears_two_blocks():
    obstacles = [box_obstacle([-1, -1, -1], [1, 1, 1], "a"), box_obstacle([2.5, -2, -0.5], [3.5, 0.6, 2], "b")]
    ends = [[-3.0, 0.1, 0.2], [6.0, -0.3, 0.4]]
    problem = ss.make_problem(obstacles, ends, {"curve": {"control_points": 7}, "cost": {"tolerance": 0.3}})
    assert problem.dim == 3
    result = ss.synthesize(problem)
    P = result.curve.control_points
    np.testing.assert_array_equal(P[[0, -1]], ends)
    assert result.feasible and result.clearance >= 0.3
    points = result.curve.evaluate(np.linspace(*result.curve.domain, 4001))
    dense = dense_clearance(points, obstacles)
    assert result.clearance <= dense + 1e-9  # certified: a lower bound of every sample
    assert dense - result.clearance < 1e-3  # and close to the true minimum
    assert ss.synthesize(problem).curve == result.curve  # same seed, same curve


def fig15_problem():
    block = trimesh.load(ROOT / "data" / "paper" / "fig15.stl")
    settings = tomllib.loads((ROOT / "data" / "paper" / "fig15.toml").read_text())
    return make_surface_problem(
        [Obstacle.from_mesh(block.vertices, block.faces, [block.vertices], source="block")], settings
    )


@pytest.mark.slow
def test_fig15_patch_clears_the_block_with_sliding_edges():
    problem = fig15_problem()
    moves = surface_moves(problem)
    assert moves.free.sum() == 12 and (moves.anchor >= 0).sum() == 8  # 4 interior + 8 sliding
    result = ss.synthesize(problem)
    net, start = result.surface.control_points, problem.initial_surface.control_points
    corners = np.array([net[0, 0], net[-1, 0], net[-1, -1], net[0, -1]])
    np.testing.assert_array_equal(corners, problem.corners)
    for edge in (net[0, :], net[-1, :], net[:, 0], net[:, -1]):  # edge points on their corner line
        a, b = edge[0], edge[-1]
        off_line = np.cross(edge[1:-1] - a, b - a) / np.linalg.norm(b - a)
        assert np.abs(off_line).max() < 1e-12
        along = (edge[1:-1] - a) @ (b - a) / np.linalg.norm(b - a)
        assert np.all(along > 0) and np.all(along < np.linalg.norm(b - a))  # between the corners
    assert np.abs(net[1:-1, 1:-1] - start[1:-1, 1:-1]).max() > 1.0  # the interior rose over the block
    assert result.feasible and result.clearance >= problem.cost.tolerance
    grid = result.surface.evaluate(np.linspace(0, 1, 201), np.linspace(0, 1, 201)).reshape(-1, 3)
    dense = dense_clearance(grid, problem.obstacles)
    assert result.clearance <= dense + 1e-9
    assert dense - result.clearance < 1e-2
    assert result.cost["obstacle"] == 0.0 and result.cost["area"] > 0.0


def test_sliding_points_stay_between_their_corners():
    """Pushed far along their line either way, sliding points stop short of both corners."""
    from splinesynth.pipeline.kernels.anneal import propose
    from splinesynth.pipeline.kernels.rng import make_state

    problem = fig15_problem()
    m = surface_moves(problem)
    P = np.ascontiguousarray(problem.initial_surface.control_points.reshape(-1, 3))
    out = np.empty_like(P)
    sliding = np.flatnonzero(m.anchor >= 0)
    for seed in (7, 8, 9, 10):
        propose(P, m, 1e3, make_state(seed), out)
        along = np.einsum("ij,ij->i", out[sliding] - out[m.anchor[sliding]], m.axes[sliding])
        assert np.all(along >= m.reach[sliding, 0]) and np.all(along <= m.reach[sliding, 1])
        assert np.all(m.reach[sliding, 1] < 10.0)  # each edge is 10 long


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("corners", [[0, 0, 0], [1, 0, 0], [1, 1, 0]], "4 corners"),
        ("edges", "loose", "sliding, fixed"),
        ("order_u", 1, ">= 2"),
        ("control_net", [[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]], "same number"),
    ],
)
def test_bad_surface_settings_are_one_line_errors(key, value, message):
    settings = {"surface": {"corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], key: value}}
    with pytest.raises(ss.InputError, match=message):
        make_surface_problem([box_obstacle([0.3, 0.3, -1], [0.6, 0.6, 0.2])], settings)


def test_surface_needs_solid_obstacles():
    square = ss.Obstacle.from_polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    with pytest.raises(ss.InputError, match="solid obstacles"):
        make_surface_problem([square], {"surface": {"corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]}})


def test_path_and_obstacles_must_share_their_dimension():
    square = ss.Obstacle.from_polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    with pytest.raises(ss.InputError, match="a 3D path needs solid obstacles"):
        ss.make_problem([square], [[-1, 0.5, 0], [2, 0.5, 1]])
    with pytest.raises(ss.InputError, match="solids need a 3D path"):
        ss.make_problem([box_obstacle([0, 0, 0], [1, 1, 1])], [[-1, 0.5], [2, 0.5]])


def test_surface_settings_that_contradict_each_other_are_refused():
    block = [box_obstacle([3, 3, -3], [7, 7, 1])]
    corners = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]]
    net = np.zeros((4, 4, 3))
    net[..., 0], net[..., 1] = np.meshgrid(np.linspace(0, 10, 4), np.linspace(0, 10, 4), indexing="ij")
    with pytest.raises(ss.InputError, match="not both"):
        make_surface_problem(block, {"surface": {"corners": corners, "control_net": net.tolist()}})
    curved = net.copy()
    curved[0, 1:3, 2] = 2.0
    with pytest.raises(ss.InputError, match='edge u = 0 is not on the segment.*edges = "fixed"'):
        make_surface_problem(block, {"surface": {"control_net": curved.tolist()}})
    make_surface_problem(block, {"surface": {"control_net": curved.tolist(), "edges": "fixed"}})
    with pytest.raises(ss.InputError, match="diagonals"):
        make_surface_problem(block, {"surface": {"corners": [[0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0]]}})
    bound = make_surface_problem(block, {"surface": {"corners": corners}, "cost": {"curvature_max": 0.1, "K5": 1.0}})
    assert bound.cost.curvature == "bound"


def test_mixed_start_and_end_and_an_obstacle_free_3d_curve(tmp_path):
    config = tmp_path / "route.toml"
    config.write_text("[curve]\nstart = [0.0, 0.0]\nend = [1.0, 2.0, 3.0]\n")
    with pytest.raises(ss.InputError, match="both be 2D or both 3D"):
        ss.load_problem(ROOT / "data" / "paper" / "fig15.stl", config=config)
    result = ss.synthesize(ss.make_problem([], [[0, 0, 0], [10, 0, 5]], {"anneal": {"restarts": 1}}))
    assert result.clearance == float("inf") and result.feasible


def test_curve_settings_in_a_surface_problem_are_named_as_ignored():
    with pytest.warns(UserWarning, match=r"ignores \[curve\] order, \[cost\] samples"):
        ss.load_problem(ROOT / "data" / "paper" / "fig15.stl", assignments=["curve.order=3", "cost.samples=50"])
