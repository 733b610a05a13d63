"""The INDI measurement filter (rfpid_control.second_order_filter) against the analytic step response of
H(s) = w_n^2 / (s^2 + 2 zeta w_n s + w_n^2): the zero-order-hold discretisation is exact for a step, so
the filtered signal and its derivative equal the closed forms at every sample, at any rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_control.second_order_filter import discretise, filter_rows


def step_response(wn: float, zeta: float, t: float) -> tuple[float, float]:
    """y(t) and y'(t) of the unit step from rest (underdamped, zeta < 1; textbook closed form)."""
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    decay = math.exp(-zeta * wn * t)
    y = 1.0 - decay * (math.cos(wd * t) + zeta / math.sqrt(1.0 - zeta * zeta) * math.sin(wd * t))
    dy = decay * wn / math.sqrt(1.0 - zeta * zeta) * math.sin(wd * t)
    return y, dy


@settings(max_examples=20, deadline=None)
@given(wn=st.floats(5.0, 200.0), zeta=st.floats(0.1, 0.95), period=st.sampled_from([0.001, 0.004, 0.02]))
def test_a_step_from_rest_follows_the_analytic_response_at_every_sample(wn, zeta, period):
    coeffs = discretise(wn, zeta, period).reshape(1, 6)
    state = np.zeros((1, 1, 2))
    u = np.ones((1, 1))
    for k in range(1, 200):
        filter_rows(state, u, coeffs)
        y, dy = step_response(wn, zeta, k * period)
        assert state[0, 0, 0] == pytest.approx(y, abs=1e-9)
        assert state[0, 0, 1] == pytest.approx(dy, abs=1e-9 * wn)


def test_smeur_defaults_at_the_position_rate_stay_stable_where_forward_euler_would_not():
    """50 rad/s at 50 Hz: w_n T = 1; the exact discretisation's poles are exp(s T) inside the unit circle."""
    c = discretise(50.0, 0.55, 0.02)
    poles = np.linalg.eigvals(np.array([[c[0], c[1]], [c[2], c[3]]]))
    s = complex(-0.55 * 50.0, 50.0 * math.sqrt(1 - 0.55 ** 2))
    expected = sorted([np.exp(s * 0.02), np.exp(s.conjugate() * 0.02)], key=lambda z: z.imag)
    assert sorted(poles, key=lambda z: z.imag) == pytest.approx(expected, abs=1e-12)
    assert max(abs(p) for p in poles) < 1.0


def test_rows_and_channels_are_independent():
    coeffs = np.stack([discretise(50.0, 0.55, 0.004), discretise(20.0, 0.7, 0.004)])
    state = np.zeros((2, 3, 2))
    u = np.array([[1.0, -2.0, 0.5], [3.0, 0.0, -1.0]])
    for _ in range(5):
        filter_rows(state, u, coeffs)
    for i in range(2):
        for c in range(3):
            alone = np.zeros((1, 1, 2))
            for _ in range(5):
                filter_rows(alone, u[i:i + 1, c:c + 1], coeffs[i:i + 1])
            assert alone[0, 0].tolist() == state[i, c].tolist()
