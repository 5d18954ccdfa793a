"""Property-based tests (hypothesis) of the kernels and the neighbour search."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_neighbours import check_against_brute_force  # noqa: E402 (tests/ is on sys.path)

from wsph import kernels

NAMES = kernels.names()


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(NAMES), dim=st.integers(1, 3), h=st.floats(1e-3, 1e3),
       q=st.lists(st.floats(0.0, 4.0), min_size=1, max_size=20))
def test_kernel_scaling_sign_and_support(name, dim, h, q):
    q = np.asarray(q)
    k = kernels.get(name)
    w = kernels.evaluate(name, q * h, h, dim).astype(np.float64)
    dw = kernels.evaluate(name, q * h, h, dim, derivative=True).astype(np.float64)
    w1 = kernels.evaluate(name, q, 1.0, dim).astype(np.float64)
    dw1 = kernels.evaluate(name, q, 1.0, dim, derivative=True).astype(np.float64)
    assert np.all(w >= 0.0) and np.all(dw <= 0.0)
    assert np.all(w[q > k.support * (1 + 1e-6)] == 0.0)
    np.testing.assert_allclose(w * h**dim, w1, rtol=1e-4, atol=1e-6 * w1.max(initial=1.0))  # W = f(r/h)/h^d
    np.testing.assert_allclose(dw * h ** (dim + 1), dw1, rtol=1e-4, atol=1e-5 * np.abs(dw1).max(initial=1.0))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_slope_is_negative_near_the_origin(name, dim):
    # float32 cancellation between the terms of a piecewise polynomial once gave dW/dr > 0 at
    # q ~ 1e-7 (quintic spline, found by the property test above); check small q densely
    q = np.concatenate([np.geomspace(1e-8, 1e-1, 400), np.linspace(0.1, 0.999, 400)])
    dw = kernels.evaluate(name, q, 1.0, dim, derivative=True).astype(np.float64)
    assert np.all(dw < 0.0), q[dw >= 0.0][:5]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_slope_over_r_is_bounded_at_the_origin(name, dim):
    # the laminar viscosity uses F_ab / r_ab with no regulariser: it needs dW/dr ~ r as r -> 0, i.e.
    # dW/dr / r tends to a finite negative limit (W''(0)) for every kernel
    q = np.geomspace(1e-6, 1e-2, 200)
    ratio = kernels.evaluate(name, q, 1.0, dim, derivative=True).astype(np.float64) / q
    assert np.all(np.isfinite(ratio)) and np.all(ratio < 0.0)
    assert np.max(np.abs(ratio / ratio[0] - 1.0)) < 0.05  # flat: a slope ~ r^0 would grow as 1/q


@st.composite
def point_sets(draw):
    dim = draw(st.integers(1, 3))
    n = draw(st.integers(1, 60))
    radius = draw(st.sampled_from([0.1, 0.125, 0.2, 0.25]))
    # coordinates on a grid of radius/4 steps hit cell faces and the box faces exactly; duplicates are likely
    steps = draw(st.lists(st.lists(st.integers(0, int(round(4 / radius)) - 1), min_size=dim, max_size=dim),
                          min_size=n, max_size=n))
    jitter = draw(st.sampled_from([0.0, 1e-4]))
    pts = np.array(steps, dtype=np.float64) * radius / 4 + jitter
    periodic = draw(st.lists(st.booleans(), min_size=dim, max_size=dim))
    return pts, radius, dim, periodic


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(point_sets())
def test_neighbour_search_matches_brute_force(case):
    pts, radius, dim, periodic = case
    check_against_brute_force(pts, radius, dim, [0.0] * dim, [1.0] * dim, periodic)
