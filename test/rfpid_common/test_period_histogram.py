"""PeriodHistogram: percentiles within one 10 us bin of the exact nearest-rank ones, fixed memory."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.period_histogram import BIN_S, PeriodHistogram


def nearest_rank(values, q):
    ordered = sorted(values)
    return ordered[max(1, math.ceil(q / 100 * len(ordered))) - 1]


@settings(max_examples=200, deadline=None)
@given(values=st.lists(st.floats(0.0, 2.0, allow_nan=False), min_size=1, max_size=300),
       q=st.sampled_from([0.0, 1.0, 50.0, 99.0, 100.0]))
def test_percentiles_are_the_nearest_rank_ones_to_one_bin(values, q):
    h = PeriodHistogram()
    for v in values:
        h.add(v)
    expected = nearest_rank(values, q)
    got = h.percentile_s(q)
    assert h.count == len(values) and h.max_s == max(values)
    if expected < 1.0:   # below the last bin: the middle of the value's own bin, never above the maximum
        assert abs(got - expected) <= BIN_S / 2 + 1e-15 or got == h.max_s
    else:                # the last bin holds every period of 1 s and more
        assert got <= h.max_s


def test_by_hand_and_in_fixed_memory():
    h = PeriodHistogram()
    assert math.isnan(h.percentile_s(50))
    for v in (0.004, 0.004, 0.004, 0.012):   # three 4 ms ticks and one late one
        h.add(v)
    assert h.percentile_s(50) == pytest.approx(0.004005, abs=1e-12)   # bin [4.00, 4.01) ms
    assert h.percentile_s(100) == 0.012 and h.max_s == 0.012
    before = h.counts.nbytes
    for v in np.random.default_rng(0).uniform(0.0, 0.01, 100_000):
        h.add(float(v))
    assert h.counts.nbytes == before and h.count == 100_004
