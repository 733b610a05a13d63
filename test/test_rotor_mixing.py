"""Eq. (3) mixing and its inverse."""

import numpy as np
import pytest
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


# ------------------------------------------------------------ saturation priority
# Eq. (3) in FLU written out from docs/architecture.md ("Frames and units"), and its
# inverse by hand: the four rows are orthogonal with squared norm 4 (after scaling by
# c_T, k, c_M), so ϖ_i² = ¼ (f/c_T + sx_i τ_x/k + sy_i τ_y/k + sz_i τ_z/c_M).
K_ARM = np.sqrt(2.0) / 2.0 * P.arm_length_m * P.thrust_coefficient
SX, SY, SZ = (1, -1, -1, 1), (-1, -1, 1, 1), (-1, 1, -1, 1)
TOP_SQ = P.rotor_speed_max_radps ** 2


def hand_wrench(speeds):
    s = [w * w for w in speeds]
    return (P.thrust_coefficient * sum(s), K_ARM * sum(a * b for a, b in zip(SX, s)),
            K_ARM * sum(a * b for a, b in zip(SY, s)), P.torque_coefficient * sum(a * b for a, b in zip(SZ, s)))


def hand_squares(f, tx, ty, tz):
    return [0.25 * (f / P.thrust_coefficient + SX[i] * tx / K_ARM + SY[i] * ty / K_ARM
                    + SZ[i] * tz / P.torque_coefficient) for i in range(4)]


def feasible(sq):
    return all(0.0 <= s <= TOP_SQ for s in sq)


def test_hand_inverse_agrees_with_hand_wrench():
    sq = hand_squares(14.0, 0.05, -0.03, 0.01)
    assert np.allclose(hand_wrench(np.sqrt(sq)), (14.0, 0.05, -0.03, 0.01), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("request_", [
    (1.4 * 9.81, 0.05, -0.03, 0.30),      # yaw drives rotors 1 and 3 below 0
    (1.4 * 9.81, -0.04, 0.06, -0.30),     # the same with opposite signs
    (40.0, 0.08, 0.05, 0.25),             # near full thrust: yaw drives rotors 2 and 4 above ϖ_max²
])
def test_yaw_torque_gives_way_first_roll_pitch_and_thrust_kept(request_):
    f, tx, ty, tz = request_
    assert not feasible(hand_squares(f, tx, ty, tz))          # the full request cannot be met
    assert feasible(hand_squares(f, tx, ty, 0.0))              # without yaw it can
    speeds = MIXER.rotor_speeds(f, tx, ty, tz)
    assert MIXER.saturated
    f_out, tx_out, ty_out, tz_out = hand_wrench(speeds)
    assert f_out == pytest.approx(f, rel=1e-9)
    assert tx_out == pytest.approx(tx, rel=1e-9)
    assert ty_out == pytest.approx(ty, rel=1e-9)
    assert abs(tz_out) < abs(tz) and tz_out * np.sign(tz) > -1e-12  # yaw reduced, never reversed


def test_feasible_request_is_met_exactly_and_not_marked_saturated():
    speeds = MIXER.rotor_speeds(14.0, 0.05, -0.03, 0.05)
    assert not MIXER.saturated
    assert np.allclose(hand_wrench(speeds), (14.0, 0.05, -0.03, 0.05), rtol=1e-9, atol=1e-12)


@given(st.floats(0.0, 45.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_whenever_dropping_yaw_makes_it_feasible_roll_pitch_thrust_are_exact(f, tx, ty, tz):
    speeds = MIXER.rotor_speeds(f, tx, ty, tz)
    full, no_yaw = hand_squares(f, tx, ty, tz), hand_squares(f, tx, ty, 0.0)
    out = hand_wrench(speeds)
    if feasible(full):
        expected = (f, tx, ty, tz)
    elif feasible(no_yaw):
        expected = (f, tx, ty, 0.0)
    else:
        return
    assert np.allclose(out, expected, rtol=1e-7, atol=1e-9)
