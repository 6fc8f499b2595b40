"""The search over route classes (issue 14): valid routes where a single class's anneals fail,
proven infeasibility with the widest passage, escalation, alternatives, unit invariance and the
curvature bound. References: shapely distances to the obstacles, the scene's known geometry."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import shapely

import splinesynth as ss
import splinesynth.pipeline.curve_search as curve_search
import splinesynth.pipeline.escalation as escalation
from splinesynth.pipeline.curve import kernel_inputs
from splinesynth.pipeline.escalation import MAX_CONTROL_POINTS, more_control_points, pushed_fit
from splinesynth.pipeline.route_starts import find_routes
from splinesynth.pipeline.routes import fit_control_polygon

pytestmark = pytest.mark.slow

# a plate whose hole holds the start, and a slot of width 1.38 from the hole out of the plate
PLATE = [
    (-10, -10),
    (10, -10),
    (10, -0.69),
    (3, -0.69),
    (3, -3),
    (-3, -3),
    (-3, 3),
    (3, 3),
    (3, 0.69),
    (10, 0.69),
    (10, 10),
    (-10, 10),
]
CUP = [(8, -5), (14, -5), (14, 5), (8, 5), (8, 4), (11, 4), (11, -4), (8, -4)]


def problem(outlines, path, **settings) -> ss.Problem:
    obstacles = [
        ss.Obstacle.from_polygon(np.asarray(o, dtype=float), source=f"part {i + 1}") for i, o in enumerate(outlines)
    ]
    return ss.make_problem(obstacles, path, settings)


def dense_clearance(result: ss.Result | ss.BSplineCurve, outlines) -> float:
    """The curve's (a result's) distance to the drawn material at 4001 points (shapely), negative inside."""
    curve = result if isinstance(result, ss.BSplineCurve) else result.curve
    material = shapely.union_all([shapely.Polygon(o) for o in outlines])
    a, b = curve.domain
    points = shapely.points(curve.evaluate(np.linspace(a, b, 4001)))
    d = shapely.distance(points, material.boundary)
    return float(np.min(np.where(shapely.contains(material, points), -d, d)))


def test_the_cup_is_routed_around_and_keeps_the_tolerance():
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    for seed in (1, 2, 3):
        result = ss.synthesize(p, seed=seed)
        assert result.feasible and result.infeasibility == ""
        assert dense_clearance(result, [CUP]) >= 0.5 - 1e-9


def test_alternatives_are_distinct_route_classes_each_certified():
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    result = ss.synthesize(p, seed=4)
    alternatives = result.alternatives
    assert 2 <= len(alternatives) <= p.anneal.routes
    assert len({a.signature for a in alternatives}) == len(alternatives)
    assert alternatives[0].curve.control_points.tolist() == result.curve.control_points.tolist()
    for alt in alternatives:
        fake = ss.Result(alt.curve, alt.cost, alt.clearance, 0.0, 0, 0, 0.0, 1, result.trace, p)
        assert dense_clearance(fake, [CUP]) >= alt.clearance - 1e-9  # certified: a lower bound
        assert alt.feasible == (alt.clearance >= 0.5)
    over, under = (a.curve.evaluate(0.5)[1] for a in alternatives[:2])
    assert over * under < 0  # one above the cup, one below


def test_no_route_is_a_proof_with_the_widest_passage():
    p = problem([PLATE], [(0, 0), (16, 0)], curve={"control_points": 6}, cost={"tolerance": 1.0})
    result = ss.synthesize(p, seed=1)
    assert not result.feasible
    assert "infeasible: no route keeps 1 from the obstacles; the widest passage allows 0.69" in result.infeasibility
    assert "inside obstacle 1 (part 1)" in result.infeasibility
    assert "escalation" not in result.infeasibility  # a fact, not a search that gave up
    wide = ss.synthesize(
        problem([PLATE], [(0, 0), (16, 0)], curve={"control_points": 6}, cost={"tolerance": 0.5}), seed=1
    )
    assert wide.feasible and dense_clearance(wide, [PLATE]) >= 0.5 - 1e-9


def test_an_end_too_close_is_a_proof_naming_it():
    p = problem([CUP], [(0, 0), (7.6, 4.5)], curve={"control_points": 6}, cost={"tolerance": 0.5})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ss.synthesize(p, seed=1)
    assert not result.feasible
    assert "the end (7.6, 4.5) lies 0.4 from obstacle 1 (part 1)" in result.infeasibility


def test_more_control_points_for_escalation():
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7})
    more = more_control_points(p, 1.5)
    assert more is not None and more.initial_curve.n_control == 10
    assert np.array_equal(more.initial_curve.control_points[[0, -1]], p.initial_curve.control_points[[0, -1]])
    assert more_control_points(p, 100.0).initial_curve.n_control == MAX_CONTROL_POINTS
    bezier = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 4, "knots": "bezier"})
    assert more_control_points(bezier, 2.0) is None  # knots named (or listed): the count is theirs
    default = problem([CUP], [(0, 0), (24, 0)])  # a chord: a cubic of 4 control points, uniform knots
    assert default.initial_curve.n_control == default.initial_curve.order == 4
    assert more_control_points(default, 1.5).initial_curve.n_control == 6  # escalates, as a Bézier once did not


def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def test_a_passage_open_at_t_but_not_at_the_search_margin_is_taken():
    """A wall across the chord with a gap 2.2 t wide off the chord (closed at the 1.25 t the
    routes are laid at): the classes are found at t, so the curve goes through the gap (~22.5)
    instead of round the wall's end (> 28, which alone was found before)."""
    walls = [rect(9.5, -9, 10.5, 4.0), rect(9.5, 6.2, 10.5, 100)]
    result = ss.synthesize(problem(walls, [(0, 0), (20, 0)], cost={"tolerance": 1.0}), seed=1)
    assert result.feasible and dense_clearance(result, walls) >= 1.0 - 1e-9
    assert result.curve.length() < 23.0


def test_a_route_longer_than_two_and_a_half_chords_is_found():
    """The route classes were searched up to 2.5 x the chord only, and none found meant only the
    straight start: "infeasible" round a wall whose way round is 2.9 chords. Reference: the exact
    shortest route round the wall's end grown by t (tangents and arcs of radius t)."""
    t, wall = 0.5, rect(-5, -0.5, 3, 0.5)
    result = ss.synthesize(problem([wall], [(0, -1.5), (0, 1.5)], cost={"tolerance": t}), seed=1)
    assert result.feasible and dense_clearance(result, [wall]) >= t - 1e-9
    corner, start = np.array([3.0, -0.5]), np.array([0.0, -1.5])
    d = np.linalg.norm(start - corner)
    away = np.arctan2(*(start - corner)[::-1])
    touch = away + np.arccos(t / d)  # the tangent's point on the circle round the corner, below it
    quarter = np.sqrt(d * d - t * t) + t * ((0.0 - touch) % (2 * np.pi))  # tangent, then arc to the end
    reference = 2 * quarter + 1.0  # and the wall's end, 1 long
    assert reference == pytest.approx(8.6526, abs=1e-3)
    assert reference <= result.curve.length() < 1.06 * reference


def test_escalation_gives_a_chords_cubic_more_control_points():
    """Four alternating walls between two points given as ends only: the start is a cubic of 4
    control points, which cannot weave them; escalation (1.5x, 2x, 3x) now applies to it too."""
    walls = []
    for i, x in enumerate([2, 4, 6, 8]):
        walls.append(rect(x - 0.15, -50, x + 0.15, 1.0) if i % 2 == 0 else rect(x - 0.15, -1.0, x + 0.15, 50))
    p = problem(walls, [(0, 0), (10, 0)], cost={"tolerance": 0.3})
    assert p.initial_curve.n_control == 4
    result = ss.synthesize(p, seed=1)
    assert result.feasible and dense_clearance(result, walls) >= 0.3 - 1e-9
    assert result.curve.n_control > 4
    # and the summary says so: the header named the 4 asked for
    from splinesynth.model.summary import curve_record, render

    record = curve_record(result)
    assert (record["control_points"], record["control_points_asked"]) == (result.curve.n_control, 4)
    assert f"control   {result.curve.n_control} points, not 4: the escalation added them" in render(record)
    assert record["control_points_why"] == "infeasible"  # no curve of 4 kept t (whatever came after)


def test_a_shorter_class_gets_more_control_points_when_the_count_is_no_ones_choice():
    """Four alternating walls 12 high, ends given only: a chord's cubic of 4 goes round them all
    (22.68, valid), the weave between them (its route ~17) needs more. Shapely measures the curve."""
    from splinesynth.model.summary import curve_record, render

    walls = [rect(3.0 * i - 0.2, -6.0, 3.0 * i + 0.2, 1.0) if i % 2 else rect(3.0 * i - 0.2, -1.0, 3.0 * i + 0.2, 6.0)
             for i in range(1, 5)]  # fmt: skip
    result = ss.synthesize(problem(walls, [(0, 0), (15, 0)], cost={"tolerance": 0.3}), seed=1)
    assert result.feasible and dense_clearance(result, walls) >= 0.3 - 1e-9
    assert result.curve.length() < 20.0 and result.curve.n_control > 4, result.search_log
    assert "control   " in render(record := curve_record(result)) and record["control_points_why"] == "shorter class"
    assert "a route class shorter than the best curve of 4 needed them" in render(record)
    # a count the user set is kept: the way round
    kept = ss.synthesize(
        problem(walls, [(0, 0), (15, 0)], cost={"tolerance": 0.3}, curve={"control_points": 4}), seed=1
    )
    assert kept.feasible and kept.curve.n_control == 4 and kept.curve.length() > 22.0


def test_once_escalated_the_winners_class_gets_more_points_to_follow_its_route():
    """Four walls 50 long, 3.5 past the chord, from a chord's cubic: the escalation's first valid
    curve (6 control points) was 40.14 long, 1.185 x the shortest polyline keeping t (33.87, a
    shapely visibility graph); more points for its own class follow the route closer."""
    walls = [rect(x - 0.15, -50, x + 0.15, 3.5) if i % 2 == 0 else rect(x - 0.15, -3.5, x + 0.15, 50)
             for i, x in enumerate([2, 4, 6, 8])]  # fmt: skip
    result = ss.synthesize(problem(walls, [(0, 0), (10, 0)], cost={"tolerance": 0.3}), seed=12345678)
    assert result.feasible and dense_clearance(result, walls) >= 0.3 - 1e-9
    assert result.curve.length() < 39.0 and result.curve.n_control > 6, result.search_log


def alternating_walls(count: int, width: float = 0.4) -> list[list[tuple[float, float]]]:
    """Thin walls at x = 3, 6, ..., from below up to y = 1 and from above down to y = -1 in turn:
    the one route weaves, with one turn more than a cubic of 5 control points can make (4 walls)."""
    walls = []
    for i in range(count):
        x, (lo, hi) = 3.0 * (i + 1), ((-50.0, 1.0) if i % 2 == 0 else (-1.0, 50.0))
        walls.append([(x - width / 2, lo), (x + width / 2, lo), (x + width / 2, hi), (x - width / 2, hi)])
    return walls


WALL_SETTINGS = {"curve": {"control_points": 5}, "cost": {"tolerance": 0.3}, "anneal": {"restarts": 2, "routes": 1}}
# an 8-point cubic that weaves 6 walls 0.4 wide keeping 0.306 (scipy's L-BFGS-B on length plus a penalty
# at 4000 samples, rounded): so 1.5 x 5 control points suffice there, and escalation must stop at 8
SIX_WALLS_AT_8 = [
    (0, 0),
    (4.07, 3.52),
    (5.5, -5.06),
    (9.05, 4.41),
    (11.95, -4.41),
    (15.5, 5.06),
    (16.93, -3.52),
    (21, 0),
]


def walls_problem(count: int, width: float = 0.4) -> ss.Problem:
    return problem(alternating_walls(count, width), [(0, 0), (3.0 * (count + 1), 0)], **WALL_SETTINGS)


@pytest.mark.parametrize("seed", range(1, 9))
def test_escalation_reaches_more_control_points_and_says_so(seed):
    walls = alternating_walls(4)
    result = ss.synthesize(walls_problem(4), seed=seed)
    assert result.feasible, result.search_log
    # 1.5 or 2 x 5, refitted to the route (not to the 5-point polygon), with samples closer than
    # the 0.4-wide walls' band (31 samples along the weave step over them)
    assert result.curve.n_control in (8, 10)
    assert result.problem.cost.samples == 31
    rounds = [re.match(r"escalation: 8 control points, (\d+) samples", line) for line in result.search_log]
    assert any(m and int(m.group(1)) > 31 for m in rounds), result.search_log
    assert dense_clearance(result, walls) >= 0.3 - 1e-9


def test_six_walls_take_8_control_points_as_an_8_point_curve_exists():
    walls = alternating_walls(6)
    assert dense_clearance(ss.BSplineCurve(SIX_WALLS_AT_8, 4), walls) >= 0.3  # the reference keeps t (shapely)
    for seed in (1, 2, 3):
        result = ss.synthesize(walls_problem(6), seed=seed)
        assert result.feasible and result.curve.n_control == 8, result.search_log
        assert dense_clearance(result, walls) >= 0.3 - 1e-9


@pytest.mark.parametrize(
    ("count", "width", "control_points"), [(4, 0.2, 8), (6, 0.2, 8), (8, 0.4, 10), (7, 0.4, 15), (9, 0.4, 15)]
)
def test_escalation_weaves_more_and_thinner_walls(count, width, control_points):
    """8 walls need 2 x 5: a plain least-squares refit crossed them and the result was "infeasible";
    7 and 9 need 3 x 5 (10 control points cannot make their turns: they were "infeasible")."""
    walls = alternating_walls(count, width)
    for seed in (1, 2):
        result = ss.synthesize(walls_problem(count, width), seed=seed)
        assert result.feasible and result.curve.n_control == control_points, result.search_log
        assert dense_clearance(result, walls) >= 0.3 - 1e-9


def test_the_pushed_refit_clears_walls_the_plain_fit_crosses():
    p = walls_problem(6)
    routes = find_routes(p, kernel_inputs(p).packed)
    route = routes.starts[1].path  # the weave (the only class)
    more = more_control_points(p, 1.5)
    assert route is not None and more is not None
    curve = more.initial_curve
    plain = curve.with_control_points(fit_control_polygon(route, 8, 4, np.asarray(curve.knots)))
    pushed = curve.with_control_points(pushed_fit(route, curve, kernel_inputs(more).packed, 0.3))
    walls = alternating_walls(6)
    assert dense_clearance(plain, walls) < 0  # it cuts the turns: through the walls
    assert dense_clearance(pushed, walls) > 0


def test_the_rescue_guarantees_a_near_miss_on_dense_samples(monkeypatch):
    """Refits pushed only to t / 4 leave 8 walls' escalation a candidate a hair short of t (the
    guarantee at the problem's samples ends at 0.9989 t): the rescue's dense guarantee keeps t."""
    monkeypatch.setattr(escalation, "PUSH_CLEARANCE", 0.25)
    monkeypatch.setattr(curve_search, "CLASS_SIMPLEX_EVALUATIONS", 2000)  # the near miss measured at 2000 ...
    monkeypatch.setattr(curve_search, "MORE_CONTROL_POINTS", (1.5, 2.0))  # ... and without the 3 x round
    walls = alternating_walls(8)
    result = ss.synthesize(walls_problem(8), seed=1)
    assert result.feasible, result.search_log
    assert any(line.startswith("rescue:") and line.endswith(": keeps the tolerance") for line in result.search_log)
    assert dense_clearance(result, walls) >= 0.3 - 1e-9


@pytest.mark.parametrize("factor", [25.4, 1000.0])
def test_the_same_curve_in_any_unit(factor):
    """A drawing scaled by s gives the curve scaled by s (scale = "chord", the default)."""
    offset = np.array([3.0, -7.0])
    base = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    scaled = problem(
        [np.asarray(CUP) * factor + offset],
        [offset, np.array([24.0, 0.0]) * factor + offset],
        curve={"control_points": 7},
        cost={"tolerance": 0.5 * factor},
    )
    a, b = ss.synthesize(base, seed=3), ss.synthesize(scaled, seed=3)
    np.testing.assert_allclose(
        (b.curve.control_points - offset) / factor, a.curve.control_points, rtol=0, atol=1e-4 * base.chord
    )
    assert b.clearance / factor == pytest.approx(a.clearance, rel=1e-6)


def test_paper_scale_keeps_the_raw_terms():
    p = problem(
        [CUP],
        [(0, 0), (24, 0)],
        curve={"control_points": 7},
        cost={"tolerance": 0.5, "scale": "paper"},
        anneal={"routes": 0},
    )
    result = ss.synthesize(p, seed=2)
    length = np.sum(np.linalg.norm(np.diff(result.curve.evaluate(result.curve.sample_parameters(31)), axis=0), axis=1))
    assert result.cost["length"] == pytest.approx(length - 24.0, rel=1e-9)  # K3 (L - chord), in drawing units


def test_a_curvature_bound_holds_at_k5_zero_and_min_bend_radius_is_its_alias():
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5, "min_bend_radius": 5})
    assert p.cost.curvature == "bound" and p.cost.curvature_max == pytest.approx(0.2) and p.cost.K5 == 0
    result = ss.synthesize(p, seed=1)
    assert result.feasible and result.max_curvature <= 0.2 * 1.01
    with pytest.raises(ss.InputError, match="disagree"):
        problem([CUP], [(0, 0), (24, 0)], cost={"min_bend_radius": 5, "curvature_max": 0.5})


def test_alternatives_go_to_their_own_dxf_layers(tmp_path):
    import ezdxf

    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    result = ss.synthesize(p, seed=4)
    ss.write(result, tmp_path / "routes.dxf")
    doc = ezdxf.readfile(tmp_path / "routes.dxf")
    others = [a for a in result.alternatives[1:] if a.feasible]
    assert others, "the cup has a second valid route class"
    for i, alt in enumerate(others):
        (spline,) = doc.modelspace().query(f'SPLINE[layer=="SYNTH_ROUTE_{i + 2}"]')
        np.testing.assert_allclose(np.array(spline.control_points)[:, :2], alt.curve.control_points, atol=1e-12)
    assert len(doc.modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')) == 1


def test_a_class_whose_simplex_keeps_t_skips_its_anneals_and_says_so():
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    result = ss.synthesize(p, seed=1)
    assert result.feasible and result.route.startswith("route class")
    line = result.search_log[0]
    planned = max(1, p.anneal.restarts // curve_search.DRAWN_SHARE) + min(p.anneal.routes, 2)  # the cup: 2 classes
    skipped = int(re.search(r"\((\d+) not needed", line).group(1))
    run = planned - skipped
    assert f"{run} anneal{'' if run == 1 else 's'} ({skipped} not needed" in line and skipped >= 1
    assert len(result.restarts) == planned - skipped  # the anneals run are the ones asked for
    assert result.stopped == ""  # no "time limit reached: 2 of 4 anneals run"
    # the trace shown is the drawn path's best anneal, at the result's control points
    assert len(result.trace) > 0 and result.trace.control_points.shape[1:] == result.curve.control_points.shape
    assert result.anneal_cost == min(total for _, total in result.restarts)


def test_the_finish_bisects_back_to_a_valid_curve_when_its_simplex_cuts_in(monkeypatch):
    """A finish whose simplex lands inside the band comes back valid (shapely) and no dearer than
    the candidate it started from: the share of its step the certified clearance allows."""
    p = problem([CUP], [(0, 0), (24, 0)], curve={"control_points": 7}, cost={"tolerance": 0.5})
    seen = []
    finish = curve_search.finish_candidate

    def spy(c, *rest):
        done = finish(c, *rest)
        seen.append((c, done))
        return done

    monkeypatch.setattr("splinesynth.pipeline.curve.finish_candidate", spy)
    monkeypatch.setattr(curve_search, "GUARD_MARGIN", -0.05)  # aim 5 % inside t: the simplex falls short
    result = ss.synthesize(p, seed=2)
    assert len(seen) == curve_search.FINISH_CANDIDATES
    for before, after in seen:
        assert after.feasible and after.total <= before.total
    assert any(after.total < before.total for before, after in seen)  # the bisection kept some of the step
    assert result.feasible and dense_clearance(result, [CUP]) >= 0.5 - 1e-9


def test_settle_leaves_a_candidate_inside_an_obstacle_once_one_keeps_t():
    from types import SimpleNamespace

    called = []

    def fake(name, total, distance, feasible, pending=True):
        c = SimpleNamespace(total=total, feasible=feasible, clearance=SimpleNamespace(distance=distance))
        c.pending = (
            (lambda: called.append(name) or SimpleNamespace(**{**vars(c), "pending": None})) if pending else None
        )
        return c

    valid = fake("valid", 2.0, 1.0, True, pending=False)
    inside = fake("inside", 1.0, -0.1, False)  # cheaper than the valid one, but inside an obstacle
    short = fake("short", 1.5, 0.4, False)  # cheaper, outside, short of t: worth its guarantee
    curve_search._settle([valid, inside, short], float("inf"))
    assert called == ["short"]
    called.clear()
    curve_search._settle([inside, short], float("inf"))  # none keeps t yet: both are tried
    assert called == ["inside", "short"]
