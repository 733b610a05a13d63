"""The L1 augmentation (rfpid_control.l1_adaptation, acceleration_augmentation) against the matrix-form
reference (oracles.indi_reference.L1Reference), by hand, and over rows against one vehicle, bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.indi_reference import L1Reference

from rfpid_common.parameter_spec import ConfigError
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate, euler_to_quaternion
from rfpid_control import builtin_controllers
from rfpid_control.controller_plugins import LawContext
from rfpid_control.l1_adaptation import L1Adaptation, L1Config
from rfpid_control.position_loop import BatchReference, PositionLoopConfig

AF = QuadrotorParams.from_params({})
T = 0.02


def _est(v=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0), z=1.0):
    q = euler_to_quaternion(*euler)
    from rfpid_common.state_estimate import rotate_to_body
    return StateEstimate(0.0, (0.0, 0.0, z), q, rotate_to_body(q, v), (0.0, 0.0, 0.0))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), lateral=st.booleans(), a_s=st.floats(0.5, 50.0), cutoff=st.floats(0.5, 50.0))
def test_the_estimate_is_the_piecewise_constant_law_of_the_matrix_formulas(seed, lateral, a_s, cutoff):
    rng = np.random.default_rng(seed)
    law = L1Adaptation(L1Config(a_s, cutoff, lateral, "cascade"), AF, T)
    ref = L1Reference(a_s, cutoff, T, AF.mass_kg, AF.gravity_mps2, lateral)
    for k in range(30):
        est = _est(tuple(rng.normal(size=3)), tuple(rng.normal(size=3) * 0.3), z=0.0 if k == 5 else 1.0)
        got = law.offset(est)[0]
        want = ref.step(est.velocity_world_mps, est.quaternion_wxyz, est.on_ground)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        thrust = float(rng.uniform(5.0, 25.0))
        law.flown(thrust)
        ref.flown(thrust)


def test_the_adaptation_gain_is_a_s_exp_over_one_less_exp_by_hand():
    """a_s = 5 /s, T = 0.02 s: a e^{-aT}/(1 - e^{-aT}) = 5 x 0.904837/0.095163 = 47.5417 /s;
    a prediction error of +0.01 m/s after one period at hover thrust gives sigma = -0.475417."""
    law = L1Adaptation(L1Config(5.0, 10.0, True, "cascade"), AF, T)
    law.offset(_est())                                 # starts: v_hat = v = 0
    law.flown(AF.mass_kg * AF.gravity_mps2)            # hover thrust: the predicted acceleration is 0
    law.offset(_est(v=(0.0, 0.0, -0.01)))              # the vehicle sank by 0.01 m/s: v_err = +0.01
    gain = 5.0 * math.exp(-0.1) / (1.0 - math.exp(-0.1))
    assert gain == pytest.approx(47.54166, rel=1e-6)
    sigma_z, u_z = law.telemetry()[2], law.telemetry()[5]
    assert sigma_z == pytest.approx(-gain * 0.01, rel=1e-12)
    assert u_z == pytest.approx((1.0 - math.exp(-10.0 * T)) * sigma_z, rel=1e-12)


def test_a_constant_unmodelled_acceleration_is_learnt_and_cancelled():
    """A plant v' = f/m R e_3 - g + d with d = (0.5, -0.3, -2.0) m/s^2 and a law that flies hover thrust
    less the estimate: the filtered estimate converges to e^{-a_s T} d, so the vehicle's acceleration
    falls to (1 - e^{-a_s T}) d (the baseline's feedback takes the rest). By hand: in steady state the
    predictor error is constant, v_err = v_err + T (sigma - d - a_s v_err), so sigma - d = a_s v_err =
    -a_s sigma / K with K = a_s e^{-a_s T}/(1 - e^{-a_s T}), i.e. sigma = e^{-a_s T} d (the textbook law
    with an exactly propagated predictor has the same fixed point: v_err = -Phi d)."""
    d = np.array([0.5, -0.3, -2.0])
    thrust_vector = None
    law = L1Adaptation(L1Config(5.0, 10.0, True, "cascade"), AF, T)
    v = np.zeros(3)
    for _ in range(400):
        tilt = thrust_vector / np.linalg.norm(thrust_vector) if _ else np.array([0.0, 0.0, 1.0])
        # the vehicle's attitude points its body z along the thrust it flies (yaw 0, Z-Y-X angles)
        u = law.offset(_est(v=tuple(v), euler=(-math.asin(tilt[1]), math.atan2(tilt[0], tilt[2]), 0.0)))[0]
        thrust_vector = AF.mass_kg * (-u + [0.0, 0.0, AF.gravity_mps2])   # a_ref - d_hat, hovering
        law.flown(float(np.linalg.norm(thrust_vector)))
        v = v + T * (thrust_vector / AF.mass_kg - [0.0, 0.0, AF.gravity_mps2] + d)
    np.testing.assert_allclose(law.telemetry()[3:], math.exp(-5.0 * T) * d, rtol=1e-6)


def _context(values, config):
    return LawContext("l1", "position", values, config, AF, T)


def test_on_a_cascade_without_acceleration_feedforward_the_law_is_refused_naming_the_key():
    config = PositionLoopConfig.from_params({})
    with pytest.raises(ConfigError) as err:
        builtin_controllers.L1.position.build(_context({"l1.base_law": "cascade"}, config))
    assert err.value.key == "acceleration_feedforward"


@pytest.mark.parametrize("base", ["cascade", "se3"])
def test_rows_equal_one_vehicle_each_bit_for_bit(base):
    config = PositionLoopConfig.from_params({"acceleration_feedforward": True, "velocity_feedforward": True})
    rng = np.random.default_rng(3)
    n = 4
    values = [{"l1.base_law": base, "l1.predictor_pole_per_s": 2.0 + i, "l1.cutoff_radps": 5.0 * (i + 1)}
              for i in range(n)]
    rows = builtin_controllers.L1.position.batch([_context(v, config) for v in values])
    ones = [builtin_controllers.L1.position.build(_context(v, config)) for v in values]
    for k in range(40):
        p, v = rng.normal(size=(n, 3)) + [0, 0, 2], rng.normal(size=(n, 3))
        q = np.array([euler_to_quaternion(*e) for e in rng.normal(size=(n, 3)) * 0.2])
        from rfpid_common.state_estimate import rotate_to_body_array
        est = BatchStateEstimate(p, q, rotate_to_body_array(q, v), rng.normal(size=(n, 3)))
        ref = BatchReference(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                             rng.normal(size=n))
        sp = rows.update(est, ref)
        for i, one in enumerate(ones):
            e = StateEstimate(0.0, tuple(p[i]), tuple(q[i]), tuple(est.velocity_body_mps[i]),
                              tuple(est.angular_velocity_radps[i]))
            r = dataclasses.make_dataclass("R", ["position_m", "velocity_mps", "acceleration_mps2", "yaw_rad"])(
                ref.position_m[i], ref.velocity_mps[i], ref.acceleration_mps2[i], float(ref.yaw_rad[i]))
            s = one.update(e, r)
            assert list(s.quaternion_wxyz) == sp.quaternion_wxyz[i].tolist()
            assert s.thrust_n == sp.thrust_n[i]
            assert one.telemetry() == rows.estimate.telemetry(i)
