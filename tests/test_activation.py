"""Bell-shaped activation functions, tested against the spec (README, "The iCAT method").

With ``s = (x - xmin) / (xmax - xmin)`` clamped to [0, 1]: increasing ``(1 - cos(pi s)) / 2``,
decreasing ``(1 + cos(pi s)) / 2``; ``xmax <= xmin`` is an error.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.activation import decreasing_bell, increasing_bell
from tests.profiles import examples

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
width = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)


def spec_increasing(x: float, xmin: float, xmax: float) -> float:
    """Scalar transcription of the spec, written independently of the module."""
    s = min(1.0, max(0.0, (x - xmin) / (xmax - xmin)))
    return (1.0 - math.cos(math.pi * s)) / 2.0


@given(x=finite, xmin=finite, w=width)
def test_values_in_unit_interval_and_match_spec(x, xmin, w):
    xmax = xmin + w
    inc = float(increasing_bell(x, xmin, xmax))
    dec = float(decreasing_bell(x, xmin, xmax))
    assert 0.0 <= inc <= 1.0
    assert 0.0 <= dec <= 1.0
    assert inc == pytest.approx(spec_increasing(x, xmin, xmax), abs=1e-12)


@given(x=finite, xmin=finite, w=width)
def test_increasing_plus_decreasing_is_one(x, xmin, w):
    xmax = xmin + w
    assert float(increasing_bell(x, xmin, xmax) + decreasing_bell(x, xmin, xmax)) == pytest.approx(
        1.0, abs=1e-15
    )


@pytest.mark.parametrize("xmin,xmax", [(0.0, 1.0), (-2.0, 3.0), (0.1, 0.1001), (-40.0, -39.5)])
def test_endpoints_are_exact_at_and_beyond_bounds(xmin, xmax):
    w = xmax - xmin
    below = [xmin, xmin - 1e-12 * max(1.0, abs(xmin)), xmin - w, xmin - 1e6]
    above = [xmax, xmax + 1e-12 * max(1.0, abs(xmax)), xmax + w, xmax + 1e6]
    for x in below:
        assert increasing_bell(x, xmin, xmax) == 0.0
        assert decreasing_bell(x, xmin, xmax) == 1.0
    for x in above:
        assert increasing_bell(x, xmin, xmax) == 1.0
        assert decreasing_bell(x, xmin, xmax) == 0.0


@pytest.mark.parametrize("xmin,xmax", [(0.0, 1.0), (-2.0, 3.0), (5.0, 5.25), (-40.0, -39.5)])
def test_midpoint_is_one_half(xmin, xmax):
    mid = 0.5 * (xmin + xmax)
    assert float(increasing_bell(mid, xmin, xmax)) == pytest.approx(0.5, abs=1e-12)
    assert float(decreasing_bell(mid, xmin, xmax)) == pytest.approx(0.5, abs=1e-12)


@given(xmin=finite, w=width)
def test_monotone_on_a_dense_sweep(xmin, w):
    xmax = xmin + w
    x = np.linspace(xmin - w, xmax + w, 3001)
    inc = increasing_bell(x, xmin, xmax)
    dec = decreasing_bell(x, xmin, xmax)
    assert np.all(np.diff(inc) >= 0.0)
    assert np.all(np.diff(dec) <= 0.0)
    # Strictly monotone inside the buffer (it is a smooth step, not a plateau).
    inside = (x > xmin) & (x < xmax)
    assert np.all(np.diff(inc[inside]) > 0.0)


def test_bell_is_smooth_at_the_ends():
    """Zero slope at both ends: y(xmin + h) = (pi h / w)^2 / 4 + O(h^4), so no kink."""
    xmin, xmax = 1.0, 3.0
    w = xmax - xmin
    for h in [1e-2, 1e-3, 1e-4]:
        expected = (math.pi * h / w) ** 2 / 4.0
        assert float(increasing_bell(xmin + h, xmin, xmax)) == pytest.approx(expected, rel=1e-3)
        assert float(1.0 - increasing_bell(xmax - h, xmin, xmax)) == pytest.approx(expected, rel=1e-3)


def test_vectorised_over_x():
    x = np.linspace(-1.0, 2.0, 31).reshape(31)
    out = increasing_bell(x, 0.0, 1.0)
    assert out.shape == x.shape
    np.testing.assert_allclose(out, [spec_increasing(v, 0.0, 1.0) for v in x], atol=1e-14)
    x2 = x.reshape(1, 31).repeat(3, axis=0)
    assert decreasing_bell(x2, 0.0, 1.0).shape == (3, 31)


def test_vectorised_over_bounds_elementwise():
    rng = np.random.default_rng(7)
    xmin = rng.uniform(-2.0, 2.0, 20)
    xmax = xmin + rng.uniform(0.1, 3.0, 20)
    x = rng.uniform(-5.0, 5.0, 20)
    inc = increasing_bell(x, xmin, xmax)
    dec = decreasing_bell(x, xmin, xmax)
    assert inc.shape == dec.shape == (20,)
    for i in range(20):
        assert inc[i] == pytest.approx(spec_increasing(x[i], xmin[i], xmax[i]), abs=1e-14)
        assert dec[i] == pytest.approx(1.0 - spec_increasing(x[i], xmin[i], xmax[i]), abs=1e-14)


def test_vectorised_broadcast_scalar_x_array_bounds():
    xmin = np.array([0.0, 1.0, 2.0])
    xmax = xmin + 2.0
    out = increasing_bell(1.0, xmin, xmax)
    np.testing.assert_allclose(out, [0.5, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("bell", [increasing_bell, decreasing_bell])
@pytest.mark.parametrize("xmin,xmax", [(1.0, 1.0), (2.0, 1.0), (0.0, -1e-9)])
def test_empty_or_reversed_interval_raises(bell, xmin, xmax):
    with pytest.raises(ValueError):
        bell(0.5, xmin, xmax)


@pytest.mark.parametrize("bell", [increasing_bell, decreasing_bell])
def test_reversed_interval_in_an_array_of_bounds_raises(bell):
    with pytest.raises(ValueError):
        bell(np.zeros(3), np.array([0.0, 1.0, 2.0]), np.array([1.0, 2.0, 2.0]))


@settings(max_examples=examples(50))
@given(xmin=finite, w=width, t=st.floats(min_value=0.0, max_value=1.0))
def test_spec_inequality_conventions(xmin, w, t):
    """x <= x_M: A = Increasing(x_M - delta, x_M) is 0 well inside, 1 at the threshold and beyond."""
    x_M, delta = xmin + w, w
    x = x_M - delta * (1.0 + t)
    assert increasing_bell(x, x_M - delta, x_M) == 0.0
    assert increasing_bell(x_M + t * delta, x_M - delta, x_M) == 1.0
    # x >= x_m: A = Decreasing(x_m, x_m + delta), 1 at/below x_m, 0 beyond x_m + delta.
    x_m = xmin
    assert decreasing_bell(x_m - t * delta, x_m, x_m + delta) == 1.0
    assert decreasing_bell(x_m + delta * (1.0 + t), x_m, x_m + delta) == 0.0
