"""Certified clearance of the continuous curve against an independent dense reference.

The reference evaluates the curve with scipy.interpolate.BSpline at 10^5 parameters and measures
signed distances with shapely (per convex piece; an obstacle's distance is the min over its
pieces), then refines the lowest local minima with scipy.optimize.minimize_scalar. Nothing of it
goes through our evaluation or distance code."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar
from scipy.special import comb

from splinesynth import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import (
    Clearance,
    bezier_segments,
    certified_clearance,
    insert_knot,
    sampled_clearance,
    scene_size,
)
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles

DENSE = 100_001
ROUNDING = 1e-12  # times the scene size: the two implementations' rounding differences


# --------------------------------------------------------------------------- the reference


class Reference:
    """Independent signed distance of a curve to obstacles: scipy evaluation, shapely distances."""

    def __init__(self, curve: BSplineCurve, obstacles: list[Obstacle]) -> None:
        self.spline = BSpline(np.array(curve.knots), np.array(curve.control_points), curve.degree)
        self.domain = curve.domain
        self.pieces = [[shapely.Polygon(p) for p in o.pieces] for o in obstacles]
        for polygons in self.pieces:
            for polygon in polygons:
                shapely.prepare(polygon)

    def per_obstacle(self, u: np.ndarray) -> np.ndarray:
        """(len(u), O) signed distance of the curve points to each obstacle."""
        points = shapely.points(self.spline(np.atleast_1d(u)))
        out = np.empty((points.size, len(self.pieces)))
        for i, polygons in enumerate(self.pieces):
            best = np.full(points.size, np.inf)
            for polygon in polygons:
                d = shapely.distance(polygon.exterior, points)
                best = np.minimum(best, np.where(shapely.contains(polygon, points), -d, d))
            out[:, i] = best
        return out

    def at(self, u: float) -> float:
        return float(self.per_obstacle(np.array([u])).min())

    def dense(self, samples: int = DENSE) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and the min signed distance over obstacles at each."""
        u = np.linspace(*self.domain, samples)
        return u, self.per_obstacle(u).min(axis=1)

    def refined(self, u: np.ndarray, d: np.ndarray, n_minima: int = 8) -> float:
        """Min of the dense values and of bounded Brent searches around the lowest local minima."""
        interior = np.flatnonzero((d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:])) + 1
        candidates = np.r_[interior, 0, d.size - 1]
        best = float(d.min())
        for i in candidates[np.argsort(d[candidates])][:n_minima]:
            best = min(best, self.local_min(u[max(i - 1, 0)], u[min(i + 1, u.size - 1)]))
        return best

    def local_min(self, a: float, b: float) -> float:
        """Bounded Brent on [a, b] in a variable centred there (scipy's bounded method stops at
        about sqrt(eps) times |x|, so searching an offset from the centre resolves far finer),
        then once more around the point found."""
        lo, hi = self.domain
        width = 0.5 * (b - a)
        centre = 0.5 * (a + b)
        best = math.inf
        for _ in range(2):
            res = minimize_scalar(
                lambda s: self.at(min(max(centre + s, lo), hi)),
                bounds=(-width, width),
                method="bounded",
                options={"xatol": 1e-15 * (hi - lo)},
            )
            best = min(best, float(res.fun))
            centre, width = centre + float(res.x), max(1e-3 * width, 1e-12 * (hi - lo))
        return best

    def sampling_error(self, samples: int = DENSE) -> float:
        """Bound on how far the dense minimum can sit above the true one: the distance is
        1-Lipschitz in the point, so it is at most the max speed times half the sample spacing."""
        u = np.linspace(*self.domain, 20 * samples // 10)
        speed = np.linalg.norm(self.spline.derivative()(u), axis=1).max()
        return 1.01 * speed * 0.5 * (self.domain[1] - self.domain[0]) / (samples - 1)


def check_certified(
    curve: BSplineCurve, obstacles: list[Obstacle], accuracy: float | None = None, tolerance: float = 0.1
) -> tuple[Clearance, float]:
    """Run certified_clearance and check it against the reference; returns (clearance, reference)."""
    packed = pack_obstacles(obstacles, tolerance)
    got = certified_clearance(curve, packed, accuracy)
    scale = scene_size(curve, packed)
    acc = accuracy if accuracy is not None else 1e-9 * scale
    ref = Reference(curve, obstacles)
    u, d = ref.dense()
    dense_min = float(d.min())
    refined = ref.refined(u, d)
    at_parameter = ref.at(got.parameter)
    slack = ROUNDING * scale
    # never above the true minimum: below every independently measured value
    assert got.distance <= dense_min + slack
    assert got.distance <= refined + slack
    assert got.distance <= at_parameter + slack
    # and within the accuracy of it: the reported point is measured independently
    assert got.upper_bound - got.distance <= acc
    assert abs(at_parameter - got.upper_bound) <= slack
    assert at_parameter - got.distance <= acc + slack
    assert dense_min - got.distance <= ref.sampling_error() + acc
    assert refined - got.distance <= acc + 1e-9 * scale
    # the obstacle reported is the one nearest at that parameter
    per = ref.per_obstacle(np.array([got.parameter]))[0]
    assert per[got.obstacle] <= per.min() + slack
    return got, refined


# --------------------------------------------------------------------------- random scenes


def random_convex(rng: np.random.Generator, n: int, center: np.ndarray, radius: float) -> np.ndarray:
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    while np.any(np.diff(np.r_[angles, angles[0] + 2 * np.pi]) < 0.05):
        angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    rx, ry = rng.uniform(0.4, 1.0, 2) * radius
    return center + np.column_stack([rx * np.cos(angles), ry * np.sin(angles)])


def random_star(rng: np.random.Generator, n: int, center: np.ndarray, radius: float) -> np.ndarray:
    """A nonconvex star-shaped polygon (several convex pieces after decomposition)."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.3)
    r = radius * np.where(np.arange(n) % 2 == 0, 1.0, rng.uniform(0.35, 0.6))
    return center + np.column_stack([r * np.cos(angles), r * np.sin(angles)])


def random_knots(rng: np.random.Generator, n_control: int, order: int, kind: str) -> np.ndarray | str:
    n_inner = n_control - order
    if kind == "uniform" or n_inner == 0:
        return "clamped"
    inner = np.sort(rng.uniform(0.5, 9.5, n_inner))
    if kind == "repeated":
        m = min(order - 1, n_inner)
        inner[:m] = inner[0]
        inner = np.sort(inner)
    return np.r_[np.zeros(order), inner, np.full(order, 10.0)]


def random_scene(seed: int, order: int, kind: str) -> tuple[BSplineCurve, list[Obstacle]]:
    rng = np.random.default_rng(seed)
    n_control = order + int(rng.integers(1, 6))
    x = np.linspace(-6, 6, n_control)
    points = np.column_stack([x + rng.normal(0, 0.8, n_control), rng.normal(0, 2.5, n_control)])
    curve = BSplineCurve(points, order, random_knots(rng, n_control, order, kind))
    obstacles = []
    for _ in range(int(rng.integers(1, 4))):
        center = rng.uniform([-5, -3], [5, 3])
        if rng.random() < 0.4:
            outline = random_star(rng, 2 * int(rng.integers(3, 6)), center, rng.uniform(1, 2.5))
        else:
            outline = random_convex(rng, int(rng.integers(3, 9)), center, rng.uniform(0.5, 2.5))
        obstacles.append(Obstacle.from_polygon(outline))
    return curve, obstacles


SCENES = [
    (seed, order, kind)
    for seed, (order, kind) in enumerate(
        [
            (2, "uniform"),
            (3, "nonuniform"),
            (4, "uniform"),
            (4, "repeated"),
            (5, "nonuniform"),
            (6, "repeated"),
            (3, "repeated"),
            (2, "nonuniform"),
            (6, "uniform"),
            (5, "repeated"),
            (4, "nonuniform"),
            (3, "uniform"),
        ]
    )
]


@pytest.mark.slow
@pytest.mark.parametrize("seed,order,kind", SCENES)
def test_random_scenes(seed, order, kind):
    curve, obstacles = random_scene(seed, order, kind)
    check_certified(curve, obstacles)


def test_random_scenes_cover_the_cases():
    """The scenes above hold crossing and clear curves, and multi-piece obstacles."""
    signs, multi = set(), False
    for seed, order, kind in SCENES:
        curve, obstacles = random_scene(seed, order, kind)
        c = certified_clearance(curve, pack_obstacles(obstacles, 0.1))
        signs.add(c.distance < 0)
        multi |= any(len(o.pieces) > 1 for o in obstacles)
    assert signs == {True, False} and multi


def clear_scenes(count: int) -> list[tuple[BSplineCurve, list[Obstacle]]]:
    """The first ``count`` random scenes (from seed 100 on) whose curve keeps off every obstacle."""
    found, seed = [], 100
    while len(found) < count:
        curve, obstacles = random_scene(seed, 4, "nonuniform")
        if certified_clearance(curve, pack_obstacles(obstacles, 0.1)).distance > 0.05:
            found.append((curve, obstacles))
        seed += 1
    return found


@pytest.mark.parametrize("scene", clear_scenes(4))
def test_touching(scene):
    """Translate the nearest obstacle by the clearance vector: the curve now touches it (at an
    edge, tangentially, or at a vertex) and still stays outside it, since the moved obstacle lies
    within the old clearance of the old one; the certified clearance is 0 to the accuracy."""
    curve, obstacles = scene
    first = certified_clearance(curve, pack_obstacles(obstacles, 0.1))
    point = curve.evaluate(first.parameter)
    near = obstacles[first.obstacle]
    ring = shapely.Polygon(near.outline).exterior
    nearest = np.array(ring.interpolate(ring.project(shapely.Point(point))).coords[0])
    moved = Obstacle.from_polygon(near.outline + (point - nearest))
    others = [o for i, o in enumerate(obstacles) if i != first.obstacle]
    got, ref = check_certified(curve, [moved] + others)
    scale = scene_size(curve, pack_obstacles([moved] + others, 0.1))
    assert abs(ref) <= 1e-9 * scale and abs(got.distance) <= 2e-9 * scale
    assert got.obstacle == 0


# --------------------------------------------------------------------------- built cases

FIG09_OBSTACLES = (
    [(2.0, -1.0), (4.0, -1.0), (4.0, 1.5), (2.0, 1.5)],
    [(5.0, 0.5), (7.5, -0.5), (6.5, 2.2)],
    [(8.5, -1.2), (10.0, -0.8), (10.3, 0.6), (9.2, 1.4), (8.3, 0.4)],
)
FIG09_POINTS = [(0.0, 0.0), (1.1, 2.4), (3.9, 2.61), (6.1, 3.05), (8.3, 2.37), (10.8, 2.05), (12.0, 0.0)]


def corner_spike(curve: BSplineCurve, u_mid: float, depth: float) -> np.ndarray:
    """A thin triangle below the curve whose tip sits ``depth`` under P(u_mid) (negative depth:
    the tip pokes through the curve), along the curve's normal there."""
    point = curve.evaluate(u_mid)
    tangent = curve.derivative(u_mid, 1)
    tangent = tangent / np.linalg.norm(tangent)
    normal = np.array([-tangent[1], tangent[0]])
    tip = point - depth * normal
    base = tip - 2.0 * normal
    return np.array([base - 0.08 * tangent, base + 0.08 * tangent, tip])


@pytest.mark.slow
@pytest.mark.parametrize("depth", [0.03, -0.05])
def test_corner_cut_between_the_31_samples(depth):
    """The paper's 31 samples all keep the tolerance, but the curve cuts a spike's corner
    between two of them (or crosses it); only the certified clearance sees it."""
    tolerance = 0.12
    curve = BSplineCurve(FIG09_POINTS, 4)
    u31 = curve.sample_parameters(31)
    u_mid = 0.5 * (u31[12] + u31[13])
    obstacles = [Obstacle.from_polygon(o) for o in FIG09_OBSTACLES]
    obstacles.append(Obstacle.from_polygon(corner_spike(curve, u_mid, depth)))
    packed = pack_obstacles(obstacles, tolerance)
    sampled = sampled_clearance(curve, packed, samples=31)
    assert sampled.distance >= tolerance
    got, ref = check_certified(curve, obstacles, tolerance=tolerance)
    assert got.obstacle == 3
    if depth > 0:  # the tip is ``depth`` from P(u_mid)
        assert got.distance <= depth
    else:  # the tip pokes through the curve
        assert got.distance < 0
    assert abs(got.parameter - u_mid) < 0.5 * (u31[13] - u31[12])


def test_curve_crossing_an_obstacle():
    """A cubic straight through a square: the depth is the square's half-width at its centre."""
    square = Obstacle.from_polygon([(2, -1), (4, -1), (4, 1), (2, 1)])
    curve = BSplineCurve([(0, 0.3), (2, -0.2), (4, 0.1), (6, -0.3)], 4)
    got, ref = check_certified(curve, [square])
    assert got.distance < -0.6 and got.obstacle == 0


def test_fig09_like_case():
    """Seven control points over three obstacles, the synthesis' typical result."""
    curve = BSplineCurve(FIG09_POINTS, 4)
    got, ref = check_certified(curve, [Obstacle.from_polygon(o) for o in FIG09_OBSTACLES])
    assert got.distance > 0


@pytest.mark.slow
@pytest.mark.parametrize("order", [2, 7, 10])
def test_high_and_low_orders_with_c0_spans(order):
    """Orders 2 (a polyline: every knot is C0) and up to 10 with a knot of multiplicity order-1."""
    rng = np.random.default_rng(order)
    n_control = 2 * order if order > 2 else 9
    points = np.column_stack([np.linspace(-6, 6, n_control), rng.normal(0, 2.0, n_control)])
    inner = np.sort(rng.uniform(1, 9, n_control - order))
    inner[: order - 1] = inner[0]
    knots = np.r_[np.zeros(order), np.sort(inner), np.full(order, 10.0)]
    curve = BSplineCurve(points, order, knots)
    obstacles = [Obstacle.from_polygon(random_convex(rng, 6, c, 1.5)) for c in ([-2, 0], [2.5, 0.5])]
    check_certified(curve, obstacles)


def test_accuracy_argument():
    curve = BSplineCurve(FIG09_POINTS, 4)
    obstacles = [Obstacle.from_polygon(o) for o in FIG09_OBSTACLES]
    packed = pack_obstacles(obstacles, 0.1)
    coarse = certified_clearance(curve, packed, accuracy=1e-3)
    fine = certified_clearance(curve, packed, accuracy=1e-13)
    assert coarse.upper_bound - coarse.distance <= 1e-3
    assert fine.upper_bound - fine.distance <= 1e-13
    assert coarse.distance <= fine.distance + 1e-13 <= coarse.upper_bound + 2e-13
    check_certified(curve, obstacles, accuracy=1e-6)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError):
            certified_clearance(curve, packed, accuracy=bad)


def test_no_obstacles_and_planar_only():
    curve = BSplineCurve(FIG09_POINTS, 4)
    none = certified_clearance(curve, pack_obstacles([], 0.1))
    assert none.distance == math.inf and none.obstacle == -1
    space = BSplineCurve(np.c_[np.array(FIG09_POINTS), np.ones(7)], 4)
    with pytest.raises(InputError, match="planar"):
        certified_clearance(space, pack_obstacles([Obstacle.from_polygon(FIG09_OBSTACLES[0])], 0.1))


# --------------------------------------------------------------------------- Bezier extraction


def bernstein(control: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A Bezier segment by its Bernstein form (not de Casteljau, not knot insertion)."""
    d = control.shape[0] - 1
    basis = np.stack([comb(d, r) * t**r * (1 - t) ** (d - r) for r in range(d + 1)], axis=1)
    return basis @ control


@pytest.mark.parametrize("order", range(2, 11))
@pytest.mark.parametrize("kind", ["uniform", "nonuniform", "repeated"])
@pytest.mark.parametrize("dim", [2, 3])
def test_bezier_segments_match_scipy(order, kind, dim):
    rng = np.random.default_rng(10 * order + dim)
    n_control = order + 4
    points = rng.normal(scale=5.0, size=(n_control, dim))
    curve = BSplineCurve(points, order, random_knots(rng, n_control, order, kind))
    segments, lo, hi = bezier_segments(curve)
    knots = np.asarray(curve.knots)
    assert np.array_equal(np.r_[lo, hi[-1]], np.unique(knots))
    assert segments.shape == (np.unique(knots).size - 1, order, dim)
    spline = BSpline(knots, points, order - 1)
    t = np.linspace(0, 1, 17)
    for seg, a, b in zip(segments, lo, hi):
        assert np.abs(bernstein(seg, t) - spline(a + t * (b - a))).max() <= 1e-12 * np.abs(points).max()
    assert np.allclose(segments[1:, 0], segments[:-1, -1], atol=1e-12 * np.abs(points).max())


@pytest.mark.slow
def test_knot_insertion_keeps_the_curve():
    rng = np.random.default_rng(5)
    points = rng.normal(size=(8, 2))
    curve = BSplineCurve(points, 4, [0, 0, 0, 0, 1, 2.5, 3, 3, 5, 5, 5, 5])
    before = BSpline(np.asarray(curve.knots), points, 3)
    knots, control = np.asarray(curve.knots, dtype=float), points.copy()
    for u in (0.5, 2.5, 3.0, 4.99, 0.5):
        knots, control = insert_knot(knots, control, 3, u)
        after = BSpline(knots, control, 3)
        s = np.linspace(0, 5, 401)
        assert np.abs(after(s) - before(s)).max() <= 1e-13
    assert knots.size == 12 + 5 and control.shape == (13, 2)
