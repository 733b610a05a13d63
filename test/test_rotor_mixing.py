"""Eq. (3) mixing and its inverse."""

import numpy as np
from hypothesis import given, strategies as st

from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.rotor_mixing import RotorMixer

P = QuadrotorParams.from_params({})
MIXER = RotorMixer(P.arm_length_m, P.thrust_coefficient, P.torque_coefficient, P.rotor_speed_max_radps)


@given(st.lists(st.floats(min_value=0.0, max_value=1006.6), min_size=4, max_size=4))
def test_mixing_inverse_round_trip(speeds):
    f, tx, ty, tz = MIXER.wrench(speeds)
    back = MIXER.rotor_speeds(f, tx, ty, tz)
    if not MIXER.saturated:
        assert np.allclose(back, speeds, atol=1e-6 * max(1.0, max(speeds)))


@given(st.floats(-1e6, 1e6), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_inverse_always_within_rotor_bounds(f, tx, ty, tz):
    speeds = MIXER.rotor_speeds(f, tx, ty, tz)
    assert all(0.0 <= w <= P.rotor_speed_max_radps for w in speeds)


def test_total_thrust_row_equals_sum_of_rotor_thrusts():
    speeds = [500.0, 520.0, 540.0, 560.0]
    assert MIXER.wrench(speeds)[0] == np.float64(P.thrust_coefficient * sum(w * w for w in speeds))
