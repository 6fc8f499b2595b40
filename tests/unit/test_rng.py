"""Park-Miller minimal standard generator: the published check value, and the range."""

import pytest

from splinesynth.pipeline.kernels.rng import MODULUS, make_state, next_int, uniform


def test_ten_thousandth_value_from_seed_one():
    state = make_state(1)
    for _ in range(10_000):
        value = next_int(state)
    assert value == 1043618065


def test_matches_plain_python_and_stays_in_range():
    state, x = make_state(453675415), 453675415
    for _ in range(1000):
        x = (16807 * x) % (2**31 - 1)
        u = uniform(state)
        assert u == x / MODULUS and 0.0 < u < 1.0


@pytest.mark.parametrize("seed", [0, -5, 2**31 - 1])
def test_bad_seeds(seed):
    with pytest.raises(ValueError):
        make_state(seed)
