"""The seeded air-drag schedule (rfpid_sim.air_drag): draw i of the generator holds on [i·T, (i+1)·T).

Expectations come from an independent model written out here: numpy's ``default_rng(seed)``
drawn with ``uniform(lo, hi)`` one value per interval, and the interval index taken in exact
rational arithmetic (``fractions.Fraction``) on the given doubles.
"""

import math
from fractions import Fraction

import numpy as np
import pytest

from rfpid_sim.air_drag import DragSchedule

LO, HI = 0.07, 0.075


def hand_draws(seed: int, n: int) -> list[float]:
    rng = np.random.default_rng(seed)
    return [float(rng.uniform(LO, HI)) for _ in range(n)]


def hand_index(t_s: float, interval_s: float) -> int:
    """floor(t / T) in exact arithmetic; times at or before 0 take the first draw."""
    if t_s <= 0.0:
        return 0
    return math.floor(Fraction(t_s) / Fraction(interval_s))


def test_time_zero_takes_the_first_draw():
    draws = hand_draws(11, 3)
    assert len(set(draws)) == 3                         # three different values: the index shows
    schedule = DragSchedule((LO, HI), 1.0, seed=11)
    assert schedule.coefficient(0.0) == draws[0]
    assert schedule.coefficient(0.999) == draws[0]
    assert schedule.coefficient(1.0) == draws[1]        # the redraw happens at t = T, not after


def test_times_before_zero_take_the_first_draw():
    draws = hand_draws(4, 3)
    fresh = DragSchedule((LO, HI), 1.0, seed=4)
    assert fresh.coefficient(-0.5) == draws[0]          # before anything was drawn
    used = DragSchedule((LO, HI), 1.0, seed=4)
    assert used.coefficient(2.5) == draws[2]
    assert used.coefficient(-1.5) == draws[0]           # not counted from the end of the draws
    assert used.coefficient(-1e-12) == draws[0]


def test_short_interval_redraws_within_the_first_second():
    """T = 0.25 s: draws 0..3 hold on [0, 1) s, one per quarter second."""
    draws = hand_draws(8, 6)
    schedule = DragSchedule((LO, HI), 0.25, seed=8)
    for t, i in [(0.1, 0), (0.25, 1), (0.5, 2), (0.74, 2), (0.75, 3), (1.0, 4), (1.3, 5)]:
        assert schedule.coefficient(t) == draws[i], (t, i)


@pytest.mark.parametrize("interval_s", [0.1, 0.3, 1.0, 0.07])
def test_interval_index_is_the_exact_floor_of_t_over_t(interval_s):
    """On the boundary grid t = k·dt of a 1 kHz plant (and the awkward t = 1.0 with T = 0.1, where
    the double 0.1 is a little above 1/10 so 1.0 still lies in draw 9), the schedule picks
    draw floor(t/T) of exact arithmetic, never the rounded quotient."""
    n_steps = 1500
    times = [k * 0.001 for k in range(n_steps)] + [1.0, 0.3, 0.6, 0.7]
    draws = hand_draws(21, hand_index(max(times), interval_s) + 1)
    schedule = DragSchedule((LO, HI), interval_s, seed=21)
    for t in times:
        assert schedule.coefficient(t) == draws[hand_index(t, interval_s)], t
    if interval_s == 0.1:
        assert hand_index(1.0, 0.1) == 9 and 1.0 / 0.1 == 10.0   # the case a rounded quotient gets wrong


def test_constant_range_gives_the_bound_exactly():
    schedule = DragSchedule((0.07, 0.07), 1.0, seed=3)
    assert [schedule.coefficient(t) for t in (0.0, 1.5, 7.0)] == [0.07, 0.07, 0.07]
