"""INDI (rfpid_control.indi_attitude_law, indi_position_law) against the readable references written
from the papers' equations (oracles.indi_reference), and by hand on the cases that show the increment."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.indi_reference import indi_torque, indi_unexplained_acceleration

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import RotorMixer, mixing_matrix
from rfpid_common.state_estimate import StateEstimate, euler_to_quaternion
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.controller_plugins import Measured
from rfpid_control.indi_attitude_law import IndiAttitudeLaw, IndiFilter
from rfpid_control.indi_position_law import IndiAcceleration
from rfpid_control.position_loop import AttitudeSetpoint

AF = QuadrotorParams.from_params({})
CONFIG = AttitudeLoopConfig.from_params({})
FILTER = IndiFilter(50.0, 0.55)
DT = 0.004
MATRIX = mixing_matrix(AF.arm_length_m, AF.thrust_coefficient, AF.torque_coefficient)
HOVER = math.sqrt(AF.mass_kg * AF.gravity_mps2 / (4 * AF.thrust_coefficient))


def _estimate(euler=(0.0, 0.0, 0.0), rate=(0.0, 0.0, 0.0), z=1.0, velocity_body=(0.0, 0.0, 0.0)):
    return StateEstimate(0.0, (0.0, 0.0, z), euler_to_quaternion(*euler), velocity_body, rate)


def _setpoint(euler, thrust):
    return AttitudeSetpoint(euler_to_quaternion(*euler), thrust)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), on_ground=st.booleans())
def test_the_torque_is_the_increment_of_smeur_eq_12_on_primed_filters(seed, on_ground):
    rng = np.random.default_rng(seed)
    law = IndiAttitudeLaw(CONFIG, FILTER, AF, DT)
    law.update(_estimate(), _setpoint((0.0, 0.0, 0.0), 10.0), Measured(None, (HOVER,) * 4))   # starts the filters
    law.rate_filter[:] = rng.normal(size=(1, 3, 2)) * [1.0, 20.0]
    law.rotor_filter[:] = HOVER + rng.normal(size=(1, 4, 2)) * [30.0, 500.0]
    rate_state, rotor_state = law.rate_filter[0].copy(), law.rotor_filter[0].copy()
    euler = tuple(rng.normal(size=3) * 0.3)
    rate = tuple(rng.normal(size=3) * 2.0)
    sp_euler = tuple(rng.normal(size=3) * 0.5)
    rotors = tuple(HOVER + rng.normal(size=4) * 50.0)
    est = _estimate(euler, rate, z=0.0 if on_ground else 1.0)
    out = law.update(est, _setpoint(sp_euler, 12.0), Measured(None, rotors))
    c = law.coeffs[0]
    step = lambda s, u: np.array([c[0] * s[0] + c[1] * s[1] + c[4] * u, c[2] * s[0] + c[3] * s[1] + c[5] * u])  # noqa: E731
    rate_f = np.array([step(rate_state[j], est.angular_velocity_radps[j]) for j in range(3)])
    rotor_f = np.array([step(rotor_state[k], rotors[k]) for k in range(4)])
    expected = indi_torque(_setpoint(sp_euler, 12.0).euler_rad, est.euler_rad, rate, rate_f[:, 1], rotor_f[:, 0],
                           CONFIG.angle_kp, CONFIG.max_rate_radps, CONFIG.rate_kp, CONFIG.max_angular_accel_radps2,
                           AF.inertia_kgm2, MATRIX, on_ground)
    np.testing.assert_allclose(law.torque[0], expected, rtol=1e-12, atol=1e-12)
    mixer = RotorMixer(AF.arm_length_m, AF.thrust_coefficient, AF.torque_coefficient, AF.rotor_speed_max_radps)
    np.testing.assert_allclose(out, mixer.rotor_speeds(12.0, *expected), rtol=1e-12)


def test_in_steady_state_the_command_is_the_torque_the_rotors_make_now():
    """Filters settled on constant rates (Omega_dot_f = 0), no attitude error: nu = 0, so tau = tau_f =
    M_tau w^2 of the measured speeds, whatever it is: the torque a fault or drag needs is kept, not fought."""
    law = IndiAttitudeLaw(CONFIG, FILTER, AF, DT)
    rotors = (HOVER * 1.05, HOVER * 0.97, HOVER, HOVER * 1.01)
    for _ in range(2000):
        law.update(_estimate(), _setpoint((0.0, 0.0, 0.0), 12.0), Measured(None, rotors))
    k = math.sqrt(2.0) / 2.0 * AF.arm_length_m * AF.thrust_coefficient
    w2 = np.square(rotors)
    by_hand = (k * (w2[0] - w2[1] - w2[2] + w2[3]), k * (-w2[0] - w2[1] + w2[2] + w2[3]),
               -AF.torque_coefficient * (w2[0] - w2[1] + w2[2] - w2[3]))
    np.testing.assert_allclose(law.torque[0], by_hand, rtol=1e-9)


def test_on_the_ground_the_increment_is_off_so_nothing_winds_up():
    """At rest on the ground a roll error gives tau = J nu every tick, the same each time (an
    increment on Omega_dot = 0 would add J nu per tick)."""
    law = IndiAttitudeLaw(CONFIG, FILTER, AF, DT)
    torques = []
    for _ in range(50):
        law.update(_estimate(z=0.0), _setpoint((0.05, 0.0, 0.0), 5.0), Measured(None, (100.0,) * 4))
        torques.append(law.torque[0].copy())
    nu = min(CONFIG.rate_kp[0] * min(CONFIG.angle_kp[0] * 0.05, CONFIG.max_rate_radps[0]),
             CONFIG.max_angular_accel_radps2)
    assert torques[0][0] == pytest.approx(AF.inertia_kgm2[0] * nu, rel=1e-12)
    assert all(t.tolist() == torques[0].tolist() for t in torques)


def test_reset_starts_the_filters_at_the_next_measurement():
    law = IndiAttitudeLaw(CONFIG, FILTER, AF, DT)
    law.update(_estimate(rate=(1.0, 0.0, 0.0)), _setpoint((0, 0, 0), 10.0), Measured(None, (400.0,) * 4))
    law.reset()
    law.update(_estimate(rate=(0.2, 0.0, 0.0)), _setpoint((0, 0, 0), 10.0), Measured(None, (300.0,) * 4))
    c = law.coeffs[0]
    # started at (0.2, 0) then one filter step on the input 0.2: stays at the input (DC gain 1 at rest)
    assert law.rate_filter[0, 0, 0] == pytest.approx((c[0] + c[4]) * 0.2, rel=1e-15)
    assert law.rate_filter[0, 0, 0] == pytest.approx(0.2, rel=1e-9)
    assert law.rotor_filter[0, 0, 0] == pytest.approx(300.0, rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_unexplained_acceleration_is_tal_karaman_eq_28_rewritten(seed):
    """One sample from a zero filter state: d_hat = Gamma_0 x (R s - c_T sum w^2/m R e_3)."""
    rng = np.random.default_rng(seed)
    est = _estimate(tuple(rng.normal(size=3) * 0.4))
    sf = tuple(rng.normal(size=3) * 3.0 + [0.0, 0.0, 9.81])
    rotors = tuple(HOVER + rng.normal(size=4) * 40.0)
    estimate = IndiAcceleration(FILTER, AF, 0.02)
    d = estimate.offset(est, Measured(sf, rotors))[0]
    raw = indi_unexplained_acceleration(est.quaternion_wxyz, sf, rotors, AF.thrust_coefficient, AF.mass_kg)
    np.testing.assert_allclose(d, estimate.coeffs[0, 4] * raw, rtol=1e-12, atol=1e-12)


def test_a_heavier_vehicle_at_hover_reads_g_times_one_less_the_mass_ratio():
    """Hovering with true mass 1.3 m: the accelerometer reads g up, the rotors make m_true g; the nominal
    model explains m_true g / m = 1.3 g, so d_hat_z settles at g (1 - 1.3) = -2.943 m/s^2."""
    estimate = IndiAcceleration(FILTER, AF, 0.02)
    w = math.sqrt(1.3 * AF.mass_kg * AF.gravity_mps2 / (4 * AF.thrust_coefficient))
    for _ in range(200):
        d = estimate.offset(_estimate(), Measured((0.0, 0.0, AF.gravity_mps2), (w,) * 4))[0]
    assert d.tolist() == pytest.approx([0.0, 0.0, AF.gravity_mps2 * (1 - 1.3)], abs=1e-9)


def test_on_the_ground_the_unexplained_acceleration_is_held_at_zero():
    """The ground's reaction is in the accelerometer and no model explains it: held at 0 until lift-off."""
    estimate = IndiAcceleration(FILTER, AF, 0.02)
    for _ in range(20):
        d = estimate.offset(_estimate(z=0.0), Measured((0.0, 0.0, AF.gravity_mps2), (100.0,) * 4))[0]
        assert d.tolist() == [0.0, 0.0, 0.0]
    assert estimate.state.tolist() == np.zeros((1, 3, 2)).tolist()
