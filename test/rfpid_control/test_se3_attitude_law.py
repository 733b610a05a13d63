"""The SE(3) attitude law's kernels (rfpid_control.se3_attitude_law) against the pre-kernel scalar law
(oracles.se3_reference), bit for bit, through Se3AttitudeLaw (one row) and BatchSe3AttitudeLaw (N rows),
on random attitudes, rates that reach the angular-acceleration bound, and thrusts that saturate the rotors.
The law's behaviour is tested by hand in test_se3_control.py."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.se3_reference import ReferenceSe3AttitudeLaw
from oracles.se3_reference import attitude_error as reference_attitude_error
from oracles.se3_reference import quaternion_to_matrix as reference_quaternion_to_matrix

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import mixing_matrix
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint
from rfpid_control.se3_attitude_law import (
    BatchSe3AttitudeLaw,
    Se3AttitudeGains,
    Se3AttitudeLaw,
    attitude_error,
    quaternion_to_matrix,
)

AF = QuadrotorParams.from_params({})
DT = 0.004
MATRIX = mixing_matrix(AF.arm_length_m, AF.thrust_coefficient, AF.torque_coefficient)
quaternion_to_matrix((1.0, 0.0, 0.0, 0.0))     # kernels loaded before hypothesis times a test


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rate_scale=st.sampled_from([0.01, 1.0, 30.0]))
def test_kernels_equal_the_oracle_bit_for_bit_per_row_and_for_one_vehicle(seed, rate_scale):
    rng = np.random.default_rng(seed)
    n, steps = 8, 4
    configs = [AttitudeLoopConfig.from_params({"max_angular_accel_radps2": float(rng.choice([20.0, 200.0, 1e4]))})
               for _ in range(n)]
    gains = [Se3AttitudeGains(tuple(rng.uniform(0.0, 500.0, 3).tolist()), tuple(rng.uniform(0.0, 40.0, 3).tolist()))
             for _ in range(n)]
    batch = BatchSe3AttitudeLaw(configs, gains, [AF] * n, DT)
    scalar = [Se3AttitudeLaw(c, g, AF, DT) for c, g in zip(configs, gains)]
    oracle = [ReferenceSe3AttitudeLaw(c, g, AF, MATRIX) for c, g in zip(configs, gains)]
    saturated = 0
    for _ in range(steps):
        q, q_sp = _unit(rng, n), _unit(rng, n)
        q_sp[0] = 0.0                      # the zero quaternion reads as level
        w = rng.normal(0.0, 1.0, (n, 3)) * rate_scale
        thrust = rng.uniform(0.0, 1.3 * AF.max_thrust_n, n)
        est = BatchStateEstimate(np.zeros((n, 3)), q, np.zeros((n, 3)), w)
        sp = BatchAttitudeSetpoint(q_sp, thrust, np.zeros((n, 3)))
        got = batch.update(est, sp)
        torque = batch.torque(est, sp)
        for i in range(n):
            row = StateEstimate(0.0, (0.0, 0.0, 0.0), tuple(q[i].tolist()), (0.0, 0.0, 0.0), tuple(w[i].tolist()))
            sp_i = AttitudeSetpoint(tuple(q_sp[i].tolist()), float(thrust[i]))
            want_t = oracle[i].torque(row, sp_i.quaternion_wxyz)
            want = oracle[i].update(row, sp_i.quaternion_wxyz, sp_i.thrust_n)
            assert tuple(torque[i].tolist()) == want_t == scalar[i].torque(row, sp_i)
            assert got[i].tolist() == want == scalar[i].update(row, sp_i)
            assert scalar[i].saturated is oracle[i].mixer.saturated
            assert bool(batch.mixer.saturated[i]) == oracle[i].mixer.saturated
            saturated += oracle[i].mixer.saturated
    assert saturated > 0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4), st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4))
def test_matrix_and_error_equal_the_oracle(q_d, q):
    r_d, r = reference_quaternion_to_matrix(q_d), reference_quaternion_to_matrix(q)
    assert quaternion_to_matrix(q_d) == r_d and quaternion_to_matrix(q) == r
    assert attitude_error(r_d, r) == reference_attitude_error(r_d, r)
