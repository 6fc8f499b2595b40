"""Settings: the TOML sidecar, --set overrides, and the messages for bad values."""

import re

import numpy as np
import pytest

from splinesynth import InputError, load_problem, make_problem
from splinesynth.model.settings import parse_assignments, read_settings

PAPER = __import__("pathlib").Path(__file__).resolve().parents[2] / "data" / "paper"


def write_toml(tmp_path, text):
    path = tmp_path / "part.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text,message",
    [
        ("[cost]\nK9 = 1\n", "unknown key 'K9' in [cost]; valid keys: K1, K2, K3, K4, K5, tolerance, samples, inside"),
        ("[costs]\nK1 = 1\n", "unknown section [costs]; valid sections: curve, cost, anneal"),
        ("[cost]\nK1 = -3\n", "[cost] K1 must be >= 0"),
        ("[cost]\nK1 = 'big'\n", "[cost] K1 must be a number"),
        ("[curve]\norder = 2.5\n", "[curve] order must be an integer"),
        ("[cost]\ninside = 'maybe'\n", "[cost] inside must be one of constant, depth"),
        ("[anneal]\nalpha = 1.5\n", "[anneal] alpha must be in (0, 1)"),
        ("[anneal]\nschedule = 'fast'\n", "[anneal] schedule must be one of hybrid, geometric"),
        ("[anneal]\neps_max = 'lots'\n", "[anneal] eps_max must be a length or a percentage"),
        ("[cost]\ntolerance = 'nan%'\n", "[cost] tolerance must be finite"),
        ("[cost\nK1 = 1\n", "not valid TOML"),
    ],
)
def test_sidecar_errors_name_the_file_and_the_problem(tmp_path, text, message):
    path = write_toml(tmp_path, text)
    with pytest.raises(InputError, match=re.escape(message)) as info:
        read_settings(path)
    assert str(path) in str(info.value)


def test_order_larger_than_control_points(tmp_path):
    config = write_toml(tmp_path, "[curve]\norder = 6\ncontrol_points = 4\n")
    with pytest.raises(InputError, match="order 6 is larger than the control-point count 4"):
        load_problem(PAPER / "fig05.dxf", config=config)


def test_invalid_knots_in_the_sidecar(tmp_path):
    config = write_toml(tmp_path, "[curve]\norder = 4\ncontrol_points = 7\nknots = [0, 0, 0, 0, 1, 2, 3, 4, 4, 4]\n")
    with pytest.raises(InputError, match=re.escape("n+k+1")):
        load_problem(PAPER / "fig05.dxf", config=config)


def test_sidecar_is_found_and_overrides_apply():
    problem = load_problem(PAPER / "fig14.dxf", assignments=["cost.K1=123", "anneal.schedule=geometric"])
    assert problem.initial_curve.knots.tolist() == [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2]
    assert problem.cost.K1 == 123.0 and problem.anneal.schedule == "geometric"
    assert problem.cost.K3 == 5.0  # from the sidecar
    assert problem.config.endswith("fig14.toml") and len(problem.source_hash) == 64


def test_percentages_are_of_the_chord():
    problem = make_problem([], [[0, 0], [30, 40]], {"cost": {"tolerance": "2%"}, "anneal": {"eps_max": "10%"}})
    assert problem.cost.tolerance == pytest.approx(1.0)
    assert problem.anneal.eps_max == pytest.approx(5.0)


def test_chord_start_and_resampled_polygon():
    chord = make_problem([], [[0, 0], [9, 0]], {"curve": {"order": 4, "control_points": 4}})
    assert np.allclose(chord.initial_curve.control_points, [[0, 0], [3, 0], [6, 0], [9, 0]])
    bent = make_problem([], [[0, 0], [4, 0], [4, 4]], {"curve": {"order": 3, "control_points": 5}})
    assert np.allclose(bent.initial_curve.control_points, [[0, 0], [2, 0], [4, 0], [4, 2], [4, 4]])


@pytest.mark.parametrize(
    "item,message",
    [
        ("K1=3", "expected section.key=value"),
        ("cost.K1", "expected section.key=value"),
        ("anneal.seed=0", "must be >= 1"),
    ],
)
def test_bad_assignments(item, message):
    with pytest.raises(InputError, match=message):
        parse_assignments([item])


def test_path_checks():
    with pytest.raises(InputError, match="coincide"):
        make_problem([], [[1, 1], [1, 1]])
    with pytest.raises(InputError, match="NaN"):
        make_problem([], [[0, 0], [np.nan, 1]])


def test_a_drawn_path_with_fewer_vertices_than_the_order_keeps_its_bends():
    """A PATH drawn with one bend (3 vertices) under order 4: its longest edge is split, so every
    drawn vertex stays a control point (it was refused: order 4 > 3 control points)."""
    path = np.array([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]])  # edges 5 and ~8.06: the second is split
    problem = make_problem([], path)
    control = problem.initial_curve.control_points
    assert problem.initial_curve.order == 4 and control.shape == (4, 2)
    np.testing.assert_array_equal(control, [[0, 0], [3, 4], [6.5, 2], [10, 0]])
    five = make_problem([], path, {"curve": {"order": 6}}).initial_curve.control_points
    assert len(five) == 6 and all(any(np.array_equal(v, c) for c in five) for v in path)


def test_a_drawn_path_with_enough_vertices_is_the_control_polygon_as_drawn():
    path = np.array([[0.0, 0.0], [2.0, 3.0], [5.0, 3.0], [8.0, 0.0]])
    np.testing.assert_array_equal(make_problem([], path).initial_curve.control_points, path)
