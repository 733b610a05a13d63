"""rfpid_common.float_semantics: Python's min, max and math.hypot, bit for bit, compiled and as plain Python."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from plain_python import load_without_jit

from rfpid_common import float_semantics
from rfpid_common.float_semantics import py_hypot, py_max, py_min

PLAIN = load_without_jit("rfpid_common.float_semantics")
ANY = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
py_hypot(3.0, 4.0), py_min(0.0, 1.0), py_max(0.0, 1.0)      # loaded before hypothesis times a test


def same(a: float, b: float) -> bool:
    """Equal as bits (NaN equals NaN, −0.0 differs from 0.0)."""
    return np.float64(a).tobytes() == np.float64(b).tobytes()


@settings(max_examples=500, deadline=None)
@given(ANY, ANY)
def test_min_and_max_are_the_builtins_also_for_signed_zeros_and_nan(a, b):
    for module in (float_semantics, PLAIN):
        assert same(module.py_min(a, b), min(a, b))
        assert same(module.py_max(a, b), max(a, b))


def test_signed_zeros_keep_the_first_argument():
    assert same(py_max(-0.0, 0.0), -0.0) and same(py_min(0.0, -0.0), 0.0)
    assert math.isnan(py_min(math.nan, 1.0)) and py_min(1.0, math.nan) == 1.0


@settings(max_examples=2000, deadline=None)
@given(ANY, ANY)
def test_hypot_is_cpythons_bit_for_bit(a, b):
    assert same(py_hypot(a, b), math.hypot(a, b))


def test_hypot_on_random_pairs_across_the_exponent_range_and_as_plain_python():
    rng = np.random.default_rng(0)
    a = rng.normal(size=200_000) * 10.0 ** rng.integers(-310, 308, 200_000)
    b = rng.normal(size=200_000) * 10.0 ** rng.integers(-310, 308, 200_000)
    b[:50_000] = a[:50_000] * rng.uniform(0.0, 1e-3, 50_000)
    for x, y in zip(a.tolist(), b.tolist()):
        assert same(py_hypot(x, y), math.hypot(x, y))
    for x, y in zip(a[:2000].tolist(), b[:2000].tolist()):
        assert same(PLAIN.py_hypot(x, y), math.hypot(x, y))
