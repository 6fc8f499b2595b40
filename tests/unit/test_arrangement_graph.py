"""The importer's numpy graph primitives against the scipy functions they replace (imported here
only): ``close_pairs`` must give exactly cKDTree.query_pairs's pairs, ``component_labels`` exactly
connected_components's labels, on random and on degenerate inputs."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from splinesynth.geometry.arrangement.graph import close_pairs, component_labels, ramp


def kdtree_pairs(points: np.ndarray, radius: float) -> np.ndarray:
    """scipy's pairs, sorted as close_pairs sorts them."""
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray").reshape(-1, 2)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def scipy_labels(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def same_pairs(points: np.ndarray, radius: float) -> None:
    got, want = close_pairs(points, radius), kdtree_pairs(points, radius)
    assert got.dtype == np.int64 and got.shape == want.shape
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", range(12))
def test_close_pairs_random(seed):
    rng = np.random.default_rng(seed)
    dim = 1 + seed % 3
    n = int(rng.integers(2, 600))
    points = rng.normal(size=(n, dim)) * rng.choice([1e-6, 1.0, 1e4]) + rng.choice([0.0, 1e7])
    spread = float(np.ptp(points, axis=0).max())
    for share in (0.0, 1e-3, 0.02, 0.1, 0.5, 2.0):
        same_pairs(points, share * spread)


@pytest.mark.parametrize("seed", range(6))
def test_close_pairs_at_exactly_the_radius(seed):
    """Radii equal to a pair's own distance (its square root, rounded either way): the pairs on
    the boundary fall on the same side as in cKDTree."""
    rng = np.random.default_rng(100 + seed)
    points = rng.uniform(-50, 50, size=(300, 2 + seed % 2))
    a, b = rng.integers(0, len(points), size=(2, 40))
    for i, j in zip(a, b):
        d = math.sqrt(float(np.sum((points[i] - points[j]) ** 2)))
        for r in (d, math.nextafter(d, 0.0), math.nextafter(d, math.inf)):
            same_pairs(points, r)


@pytest.mark.parametrize(
    "points, radius",
    [
        (np.zeros((7, 2)), 0.0),  # all equal: every pair, even at radius 0
        (np.zeros((7, 2)), 1.0),
        (np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]), 0.0),  # duplicates only
        (np.array([[x, y] for x in range(12) for y in range(12)], dtype=float), 1.0),  # grid: at the radius exactly
        (np.array([[x, y] for x in range(12) for y in range(12)], dtype=float), math.sqrt(2.0)),
        (np.array([[x, y, z] for x in range(5) for y in range(5) for z in range(5)], dtype=float), 1.0),
        (np.column_stack([np.arange(50.0), np.zeros(50)]), 3.0),  # collinear, evenly spaced
        (np.column_stack([np.arange(50.0) * 0.1, np.zeros(50)]), 0.1),  # spacing rounded around the radius
        (np.array([[0.0, 0.0], [1e-300, 0.0], [1e100, 1e100]]), 1e-300),  # tiny and huge at once
        (np.array([[5.0, 5.0], [5.0, 6.0]]), math.inf),  # every pair
        (np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0]]), 1e-9),
        (np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0]]), 1e9),
    ],
)
def test_close_pairs_degenerate(points, radius):
    same_pairs(points, radius)


def test_close_pairs_too_few_points():
    assert close_pairs(np.zeros((0, 2)), 1.0).shape == (0, 2)
    assert close_pairs(np.zeros((1, 3)), 1.0).shape == (0, 2)


def test_close_pairs_refuses_four_coordinates_and_non_finite_points():
    with pytest.raises(ValueError, match="1 to 3"):
        close_pairs(np.zeros((3, 4)), 1.0)
    with pytest.raises(ValueError, match="finite"):  # as cKDTree refuses them
        close_pairs(np.array([[0.0, np.nan], [1.0, 1.0]]), 1.0)


@pytest.mark.parametrize("seed", range(12))
def test_component_labels_random(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    m = int(rng.integers(0, 2 * n))
    i, j = rng.integers(0, n, size=(2, m))  # self loops and repeated edges included
    np.testing.assert_array_equal(component_labels(n, i, j), scipy_labels(n, i, j))


@pytest.mark.parametrize("seed", range(4))
def test_component_labels_of_a_permutation(seed):
    """Cycles of a permutation (how faces.cycles_of uses it): scipy's weak components."""
    rng = np.random.default_rng(seed)
    nxt = rng.permutation(2000)
    graph = coo_matrix((np.ones(len(nxt)), (np.arange(len(nxt)), nxt)), shape=(len(nxt),) * 2)
    want = connected_components(graph, directed=True, connection="weak")[1]
    np.testing.assert_array_equal(component_labels(len(nxt), np.arange(len(nxt)), nxt), want)


def test_component_labels_of_a_long_path_in_shuffled_order():
    order = np.random.default_rng(7).permutation(5000)
    i, j = order[:-1], order[1:]
    np.testing.assert_array_equal(component_labels(5000, i, j), np.zeros(5000, dtype=np.int64))
    np.testing.assert_array_equal(component_labels(5000, i, j), scipy_labels(5000, i, j))


def test_component_labels_without_edges():
    empty = np.zeros(0, dtype=np.int64)
    np.testing.assert_array_equal(component_labels(4, empty, empty), np.arange(4))
    assert component_labels(0, empty, empty).shape == (0,)


def test_ramp():
    np.testing.assert_array_equal(ramp(np.array([3, 0, 2, 1])), [0, 1, 2, 0, 1, 0])


def test_reading_a_drawing_imports_neither_scipy_nor_numba():
    """``import splinesynth`` and reading a 2D drawing stay light: scipy.spatial, scipy.sparse
    and numba cost a short run a second to import and are not needed to read it."""
    from pathlib import Path

    case = Path(__file__).resolve().parents[2] / "data" / "paper" / "fig05.dxf"
    code = (
        "import sys, splinesynth as ss\n"
        "light = 'numba' not in sys.modules\n"
        f"ss.load_problem({str(case)!r})\n"
        "print(light, sorted(m for m in ('numba', 'scipy.spatial', 'scipy.sparse') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "[]"]
