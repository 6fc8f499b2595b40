"""Whose anneal a curve result's trace is: the winner's own, or, when the winning route class's
simplex kept the tolerance without an anneal, the run's best anneal from another start; the
summary, its JSON record and the run log's text say which."""

import numpy as np

import splinesynth as ss
from splinesynth.io.runlog.common import phase_messages

SQUARE = np.array([(3, -2), (7, -2), (7, 2), (3, 2)], dtype=float)


def square_result(routes: int) -> ss.Result:
    settings = {"curve": {"control_points": 6}, "cost": {"tolerance": 0.5}, "anneal": {"routes": routes}}
    problem = ss.make_problem([ss.Obstacle.from_polygon(SQUARE)], [(0, 0), (10, 0.3)], settings)
    return ss.synthesize(problem, seed=3)


def test_a_route_class_that_won_without_an_anneal_names_the_anneal_shown():
    result = square_result(routes=3)
    assert result.route.startswith("route class") and result.trace_route == "drawn path"
    assert len(result.trace) > 0
    assert result.summary_record()["search"]["anneal_from"] == "drawn path"
    assert "outer loops of the anneal from the drawn path (" in result.summary()
    said = [(step, level) for step, level, text in phase_messages(result) if text.startswith("this anneal ran from")]
    assert said == [(0, "INFO")]


def test_the_winners_own_anneal_names_no_other_start():
    result = square_result(routes=0)  # the drawn path alone: its anneal is the result's
    assert result.route == "drawn path" and result.trace_route == ""
    assert result.summary_record()["search"]["anneal_from"] is None
    assert "anneal from" not in result.summary()
    assert not any(text.startswith("this anneal ran from") for _, _, text in phase_messages(result))
