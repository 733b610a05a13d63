"""Eq. (3) mixing and its inverse."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.rotor_mixing_reference import ReferenceRotorMixer

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import BatchRotorMixer, RotorMixer

P = QuadrotorParams.from_params({})
MIXER = RotorMixer(P.arm_length_m, P.thrust_coefficient, P.torque_coefficient, P.rotor_speed_max_radps)
MIXER.rotor_speeds(0.0, 0.0, 0.0, 0.0)   # the kernel loaded before hypothesis times a test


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


# ------------------------------------------------------------ the saturation flag and its bounds

def test_a_new_mixer_is_not_saturated():
    mixer = RotorMixer(P.arm_length_m, P.thrust_coefficient, P.torque_coefficient, P.rotor_speed_max_radps)
    assert mixer.saturated is False


def test_a_feasible_request_leaves_the_flag_false_not_just_falsy():
    mixer = RotorMixer(P.arm_length_m, P.thrust_coefficient, P.torque_coefficient, P.rotor_speed_max_radps)
    mixer.rotor_speeds(100.0, 0.0, 0.0, 0.0)              # saturates
    assert mixer.saturated is True
    mixer.rotor_speeds(14.0, 0.05, -0.03, 0.05)
    assert mixer.saturated is False


def test_far_too_much_thrust_puts_every_rotor_at_its_limit():
    """4 c_T ϖ_max² = 44.8 N is the most the rotors give; ask for 100 N. (A mixer made here, not the
    module's MIXER: its bounds are set when it is made.)"""
    mixer = RotorMixer(P.arm_length_m, P.thrust_coefficient, P.torque_coefficient, P.rotor_speed_max_radps)
    speeds = mixer.rotor_speeds(100.0, 0.0, 0.0, 0.0)
    assert mixer.saturated is True
    assert speeds == [P.rotor_speed_max_radps] * 4


def test_zero_request_stops_every_rotor_without_saturating():
    speeds = MIXER.rotor_speeds(0.0, 0.0, 0.0, 0.0)
    assert speeds == [0.0, 0.0, 0.0, 0.0]
    assert MIXER.saturated is False


def test_very_slow_rotors_round_trip_with_yaw():
    """Squared speeds below 1 (rad/s)² are inside [0, ϖ_max²]: met exactly, yaw included."""
    speeds = [0.6, 0.7, 0.8, 0.9]
    request = hand_wrench(speeds)
    assert request[3] != 0.0
    back = MIXER.rotor_speeds(*request)
    assert MIXER.saturated is False
    assert np.allclose(back, speeds, rtol=1e-9)


def test_a_rotor_exactly_at_its_limit_is_not_saturation():
    """A mixer with dyadic coefficients (c_T = c_M = k = 1/4, ϖ_max = 4 rad/s) whose inverse is exact:
    [f, τx, τy, τz] = [12, 0, 0, 4] needs ϖ² = (8, 16, 8, 16), rotors 2 and 4 exactly at ϖ_max² = 16.
    That is feasible, so it is met as asked, yaw included."""
    arm = 1.414213562373095                               # √2/2 · arm · c_T = 1/4 exactly in doubles
    mixer = RotorMixer(arm, 0.25, 0.25, 4.0)
    quarter = 0.25 * np.array([[1, 1, 1, 1], [1, -1, -1, 1], [-1, -1, 1, 1], [-1, 1, -1, 1]])
    assert np.array_equal(mixer.matrix, quarter)          # precondition: the exact matrix
    speeds = mixer.rotor_speeds(12.0, 0.0, 0.0, 4.0)
    assert mixer.saturated is False
    assert speeds == [math.sqrt(8.0), 4.0, math.sqrt(8.0), 4.0]


def test_wrench_is_computed_in_double_precision_from_float32_speeds():
    """Speeds may come as float32 (e.g. a numpy array from a message): they are widened before squaring."""
    speeds32 = np.array([557.3123, 601.7771, 523.9917, 577.4449], dtype=np.float32)
    widened = [float(w) for w in speeds32]
    got = MIXER.wrench(speeds32)
    assert got.dtype == np.float64
    assert np.allclose(got, hand_wrench(widened), rtol=1e-14, atol=0.0)


# ----------------------------------------------------------------------------- the kernel against the oracle
# rotor_speeds_rows (through RotorMixer.rotor_speeds, one row, and BatchRotorMixer, N rows) against the
# pre-kernel scalar inverse (oracles.rotor_mixing_reference), bit for bit, feasible or saturated.


REFERENCE = ReferenceRotorMixer(MIXER.matrix, P.rotor_speed_max_radps)
_WRENCH = st.tuples(st.floats(-5.0, 60.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-1.0, 1.0))


@settings(max_examples=300, deadline=None)
@given(_WRENCH)
def test_one_row_equals_the_oracle_bit_for_bit(wrench):
    want = REFERENCE.rotor_speeds(*wrench)
    assert MIXER.rotor_speeds(*wrench) == want
    assert MIXER.saturated is REFERENCE.saturated


@settings(max_examples=40, deadline=None)
@given(st.lists(_WRENCH, min_size=1, max_size=12))
def test_rows_equal_the_oracle_bit_for_bit(wrenches):
    batch = BatchRotorMixer([P] * len(wrenches))
    w = np.array(wrenches, dtype=float)
    got = batch.rotor_speeds(w[:, 0], w[:, 1:])
    for i, wrench in enumerate(wrenches):
        assert got[i].tolist() == REFERENCE.rotor_speeds(*wrench)
        assert bool(batch.saturated[i]) == REFERENCE.saturated


def test_batch_mixer_take_keeps_the_chosen_rows_and_its_flags_select_them():
    """take() keeps the vehicles asked for, in that order, with their own bounds; ``saturated`` is a
    boolean mask over the rows. 30 N without torque needs ϖ² = 30 / (4 c_T) on every rotor
    (ϖ ≈ 824 rad/s): within the default ϖ_max = 1006.6 rad/s, beyond an airframe limited to 700."""
    slow = dataclasses.replace(P, rotor_speed_max_radps=700.0)
    batch = BatchRotorMixer([P, slow, P])
    batch.take(np.array([1, 2]))
    out = batch.rotor_speeds(np.array([30.0, 30.0]), np.zeros((2, 3)))
    assert out[0].tolist() == [700.0] * 4
    assert out[1] == pytest.approx([math.sqrt(30.0 / (4.0 * P.thrust_coefficient))] * 4, rel=1e-12)
    assert out[batch.saturated].tolist() == [[700.0] * 4]      # the flags index the rows
    assert out[~batch.saturated] == pytest.approx(out[1:])
