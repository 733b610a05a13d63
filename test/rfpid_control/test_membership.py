"""Trapezoid membership functions (paper §III.A, Fig. 4), checked point by point against values
worked out by hand and against scikit-fuzzy's ``trapmf``/``trimf`` (the independent oracle).

The hand values: on the rising edge μ = (x − a)/(b − a), on the falling edge μ = (d − x)/(d − c),
1 on [b, c], 0 outside [a, d]. The sets below are chosen off the origin (a ≠ 0, c ≠ 0) so that
a sign slip (x + a, b + a, d + c) or a product in place of a quotient gives another number, and
the breakpoints themselves are probed, shoulders (a == b, c == d) included: there μ is 1 at
x == b == a and at x == c == d, as scikit-fuzzy has it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.fuzzy_scheduler_reference import reference_trapezoid, reference_trapezoid_grid
from plain_python import load_without_jit

from rfpid_control.membership import as_trapezoid, trapezoid, trapezoid_grid

# A trapezoid off the origin: rises on [1, 3], flat on [3, 4], falls on [4, 8].
TRAP = (1.0, 3.0, 4.0, 8.0)
# (x, μ by hand) for TRAP.
TRAP_POINTS = [
    (0.0, 0.0), (0.999, 0.0),              # left of a
    (1.0, 0.0),                             # at a: (1 − 1)/2
    (1.5, 0.25), (2.0, 0.5), (2.5, 0.75),   # (x − 1)/2
    (3.0, 1.0), (3.5, 1.0), (4.0, 1.0),     # the flat top, both ends included
    (5.0, 0.75), (6.0, 0.5), (7.0, 0.25),   # (8 − x)/4
    (8.0, 0.0),                             # at d
    (8.5, 0.0), (100.0, 0.0), (-100.0, 0.0),  # right of d, far left
]
# A left shoulder (a == b) and a right shoulder (c == d), as at the universe edges.
LEFT = (-5.0, -5.0, -4.0, -2.0)   # 1 on [−5, −4], falls (−2 − x)/2 on [−4, −2]
LEFT_POINTS = [(-6.0, 0.0), (-5.0, 1.0), (-4.5, 1.0), (-4.0, 1.0), (-3.5, 0.75), (-3.0, 0.5), (-2.0, 0.0), (0.0, 0.0)]
RIGHT = (2.0, 4.0, 5.0, 5.0)      # rises (x − 2)/2 on [2, 4], 1 on [4, 5]
RIGHT_POINTS = [(1.0, 0.0), (2.0, 0.0), (3.0, 0.5), (3.5, 0.75), (4.0, 1.0), (4.5, 1.0), (5.0, 1.0), (5.5, 0.0)]
# A triangle (a, b, c) = (−1, 1, 5) is the trapezoid (−1, 1, 1, 5): rises (x + 1)/2, falls (5 − x)/4.
TRI_POINTS = [(-2.0, 0.0), (-1.0, 0.0), (0.0, 0.5), (1.0, 1.0), (2.0, 0.75), (3.0, 0.5), (5.0, 0.0), (6.0, 0.0)]

CASES = [(TRAP, TRAP_POINTS), (LEFT, LEFT_POINTS), (RIGHT, RIGHT_POINTS), ((-1.0, 1.0, 1.0, 5.0), TRI_POINTS)]


@pytest.mark.parametrize("points, table", CASES)
def test_scalar_trapezoid_by_hand(points, table):
    for x, mu in table:
        assert trapezoid(x, *points) == pytest.approx(mu, abs=1e-15), (points, x)


@pytest.mark.parametrize("points, table", CASES)
def test_grid_trapezoid_by_hand(points, table):
    xs = np.array([x for x, _ in table])
    got = trapezoid_grid(xs, *points)
    assert got.dtype == np.float64 and got.shape == xs.shape
    np.testing.assert_allclose(got, [mu for _, mu in table], rtol=0.0, atol=1e-15)


def test_grid_of_integers_keeps_fractional_memberships():
    """An integer array (or list) is taken as floats: μ(2) = 0.5, not 0 truncated into an int array."""
    got = trapezoid_grid([0, 1, 2, 3, 4, 5, 6, 7, 8, 9], 1, 3, 4, 8)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [0.0, 0.0, 0.5, 1.0, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0], rtol=0.0, atol=1e-15)
    assert trapezoid_grid(np.arange(10), 1, 3, 4, 8)[2] == 0.5


def test_grid_of_a_scalar_and_of_a_2d_array():
    assert float(trapezoid_grid(2.0, *TRAP)) == 0.5
    grid = np.array([[1.5, 3.5], [6.0, 9.0]])
    np.testing.assert_allclose(trapezoid_grid(grid, *TRAP), [[0.25, 1.0], [0.5, 0.0]], rtol=0.0, atol=1e-15)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("points", [TRAP, LEFT, RIGHT, (-1.0, 1.0, 1.0, 5.0), (-3.0, -1.5, -1.5, 0.0)])
def test_scalar_and_grid_agree_with_scikit_fuzzy(points):
    import skfuzzy as fuzz

    a, b, c, d = points
    xs = np.union1d(np.linspace(-7.0, 10.0, 341), points)  # step 0.05 plus every breakpoint
    oracle = fuzz.trimf(xs, [a, b, d]) if b == c else fuzz.trapmf(xs, [a, b, c, d])
    np.testing.assert_allclose(trapezoid_grid(xs, *points), oracle, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose([trapezoid(float(x), *points) for x in xs], oracle, rtol=0.0, atol=1e-12)


def test_as_trapezoid():
    assert as_trapezoid([-1, 1, 5]) == (-1.0, 1.0, 1.0, 5.0)          # triangle: b repeated
    assert as_trapezoid((0.5, 2.0, 3.0)) == (0.5, 2.0, 2.0, 3.0)
    assert as_trapezoid(np.array([1, 3, 4, 8])) == (1.0, 3.0, 4.0, 8.0)  # trapezoid kept
    assert all(type(v) is float for v in as_trapezoid([1, 3, 4, 8]))
    assert all(type(v) is float for v in as_trapezoid([-1, 1, 5]))
    for bad in ([1.0, 2.0], [1.0, 2.0, 3.0, 4.0, 5.0], []):
        with pytest.raises(ValueError, match=rf"3 \(triangle\) or 4 \(trapezoid\) points, got {len(bad)}$"):
            as_trapezoid(bad)


# --- the kernel against the reference (test/support/oracles): the same branches, equal values (==)

_POINT = st.sampled_from([-5.0, -1.5, 0.0, 1.0, 3.0, 5.0]) | st.floats(-10.0, 10.0)


@settings(max_examples=300, deadline=None)
@given(st.lists(_POINT, min_size=4, max_size=4).map(sorted),
       st.lists(_POINT | st.sampled_from([-np.inf, np.inf, -0.0]), min_size=1, max_size=20))
def test_kernel_equals_the_reference_on_random_trapezoids(points, xs):
    """Random trapezoids, shoulders and triangles among them (repeated breakpoints), probed at their
    breakpoints, random points and ±inf: trapezoid and trapezoid_grid equal the reference bit for bit."""
    a, b, c, d = points
    if a == d:
        return  # a set of zero width is refused by the loader
    xs = np.array(xs + points)
    want = [reference_trapezoid(float(x), a, b, c, d) for x in xs]
    assert [trapezoid(float(x), a, b, c, d) for x in xs] == want
    assert trapezoid_grid(xs, a, b, c, d).tolist() == want == reference_trapezoid_grid(xs, a, b, c, d).tolist()


def test_the_kernels_as_plain_python_give_the_same_numbers():
    """NUMBA_DISABLE_JIT=1's code (what mutmut and coverage run) equals the compiled kernels."""
    plain = load_without_jit("rfpid_control.membership")
    xs = np.union1d(np.linspace(-7.0, 10.0, 341), [p for pts, _ in CASES for p in pts])
    for points, _ in CASES:
        assert np.array_equal(plain.trapezoid_grid(xs, *points), trapezoid_grid(xs, *points))
        assert [plain.trapezoid(float(x), *points) for x in xs] == [trapezoid(float(x), *points) for x in xs]
