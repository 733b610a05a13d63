"""The wall-clock periods of a real-time loop in fixed memory: a histogram, its percentiles, its maximum.

A real-time plant steps 250 times a second; kept as a list, an hour of its periods is 900 000
floats (~30 MB of Python objects) and every 1 Hz status would sort them again. The histogram has
``BIN_S`` = 10 µs bins up to ``TOP_S`` = 1 s (a longer period counts in the last bin; the maximum
is kept exactly), so its memory and the cost of a status are the same after a second and after
an hour, and a percentile is exact to one bin.
"""

from __future__ import annotations

import math

import numpy as np

BIN_S = 1e-5
TOP_S = 1.0


class PeriodHistogram:
    """Loop periods [s]: ``add`` one, then ``count``, ``max_s`` and ``percentile_s(q)``."""

    def __init__(self):
        self.counts = np.zeros(int(round(TOP_S / BIN_S)) + 1, dtype=np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, period_s: float) -> None:
        """One period [s] (finite, ≥ 0)."""
        self.counts[min(int(period_s / BIN_S), len(self.counts) - 1)] += 1
        self.count += 1
        if period_s > self.max_s:
            self.max_s = period_s

    def percentile_s(self, q: float) -> float:
        """The q-th percentile [s] (0 ≤ q ≤ 100) as the middle of its bin, no more than the maximum
        (the nearest-rank definition: the smallest period with at least q % of them at or below
        it); NaN with no period yet."""
        if self.count == 0:
            return math.nan
        rank = max(1, math.ceil(q / 100.0 * self.count))
        i = int(np.searchsorted(np.cumsum(self.counts), rank))
        return min((i + 0.5) * BIN_S, self.max_s)
