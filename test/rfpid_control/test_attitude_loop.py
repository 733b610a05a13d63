"""AttitudeLoop, eq. (15)–(16): angle P → body-rate setpoint → body-rate PID → torque.

The loop returns rotor speeds; the torque it asked for is read back with eq. (3) written
out by hand from docs/architecture.md ("Frames and units", FLU):

    f = c_T Σϖ², τ_x = (√2/2) r c_T (ϖ1² − ϖ2² − ϖ3² + ϖ4²),
    τ_y = (√2/2) r c_T (−ϖ1² − ϖ2² + ϖ3² + ϖ4²), τ_z = c_M (−ϖ1² + ϖ2² − ϖ3² + ϖ4²)

Every test keeps the request well inside the rotor bounds (no mixer saturation), and
the integral gains at zero unless the test is about the integrator, so the torque is
J ⊙ (kp·e_ω + kd·ė_ω) with e_ω = clip(K_Θ ⊙ e_Θ, ±max_rate) − ω, ė_ω = −Δω/dt.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.attitude_loop_reference import ReferenceAttitudeLoop
from oracles.attitude_loop_reference import wrap_angle as reference_wrap

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import mixing_matrix
from rfpid_common.state_estimate import (
    BatchStateEstimate,
    StateEstimate,
    euler_to_quaternion,
    euler_to_quaternion_array,
)
from rfpid_control.attitude_loop import AttitudeLoop, AttitudeLoopConfig, BatchAttitudeLoop, wrap_angle
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint

AF = QuadrotorParams.from_params({})
J = (2.11e-2, 2.19e-2, 3.66e-2)            # config/uav.yaml, Table 2
DT = 0.004                                 # 250 Hz
HOVER_N = AF.mass_kg * AF.gravity_mps2


def hand_wrench(speeds):
    """Eq. (3) in FLU, written out from the design document (not the mixer's matrix)."""
    s1, s2, s3, s4 = (w * w for w in speeds)
    k = math.sqrt(2.0) / 2.0 * AF.arm_length_m * AF.thrust_coefficient
    return (AF.thrust_coefficient * (s1 + s2 + s3 + s4), k * (s1 - s2 - s3 + s4),
            k * (-s1 - s2 + s3 + s4), AF.torque_coefficient * (-s1 + s2 - s3 + s4))


def make_loop(**over) -> AttitudeLoop:
    values = {"angle_kp": [4.0, 5.0, 2.0], "max_rate_radps": [50.0, 50.0, 50.0],
              "rate_kp": [10.0, 10.0, 1.0], "rate_ki": [0.0, 0.0, 0.0], "rate_kd": [0.0, 0.0, 0.0],
              "max_angular_accel_radps2": 1.0e4}
    values.update(over)
    return AttitudeLoop(AttitudeLoopConfig.from_params(values), AF, DT)


def state(euler=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), z=1.0) -> StateEstimate:
    return StateEstimate(0.0, (0.0, 0.0, z), euler_to_quaternion(*euler), (0.0, 0.0, 0.0), tuple(rates))


def setpoint(roll=0.0, pitch=0.0, yaw=0.0, thrust=HOVER_N) -> AttitudeSetpoint:
    return AttitudeSetpoint(euler_to_quaternion(roll, pitch, yaw), thrust)


def torque(loop, est, sp):
    speeds = loop.update(est, sp)
    assert not loop.saturated
    return hand_wrench(speeds)


def test_angle_p_gives_rate_setpoint_and_rate_p_gives_torque():
    loop = make_loop()
    f, tx, ty, tz = torque(loop, state(), setpoint(0.1, -0.05, 0.2))
    # ω_sp = (4·0.1, 5·(−0.05), 2·0.2) = (0.4, −0.25, 0.4); α = (10, 10, 1) ⊙ ω_sp.
    assert tx == pytest.approx(J[0] * 4.0, rel=1e-9)
    assert ty == pytest.approx(J[1] * -2.5, rel=1e-9)
    assert tz == pytest.approx(J[2] * 0.4, rel=1e-9)
    assert f == pytest.approx(HOVER_N, rel=1e-12)


def test_rate_error_subtracts_the_measured_body_rate():
    loop = make_loop()
    # Level, no angle error: ω_sp = 0, so α = kp·(0 − ω).
    _, tx, ty, tz = torque(loop, state(rates=(0.3, -0.2, 0.5)), setpoint())
    assert (tx, ty, tz) == pytest.approx((J[0] * -3.0, J[1] * 2.0, J[2] * -0.5), rel=1e-9)


def test_rising_body_rate_with_kd_reduces_the_torque_by_kd_dw_over_dt_times_j():
    """Derivative on measurement: ė_ω = −Δω/dt. A rate that rises by Δω in one tick
    lowers α by kd·Δω/dt (a flipped sign would raise it by as much)."""
    kd = (0.3, 0.2, 0.1)
    loop = make_loop(rate_kd=list(kd))
    torque(loop, state(), setpoint())                       # first tick: no previous rate
    dw = (0.02, -0.01, 0.004)
    _, tx, ty, tz = torque(loop, state(rates=dw), setpoint())
    kp = (10.0, 10.0, 1.0)
    for i, got in enumerate((tx, ty, tz)):
        p_only = J[i] * kp[i] * -dw[i]
        assert got == pytest.approx(p_only - J[i] * kd[i] * dw[i] / DT, rel=1e-9)
    # Roll: P part −0.2·J, D part −0.3·0.02/0.004 = −1.5 → −1.7·J_x.
    assert tx == pytest.approx(-1.7 * J[0], rel=1e-9)


def test_first_tick_has_no_derivative_term():
    loop = make_loop(rate_kd=[0.3, 0.3, 0.3])
    _, tx, _, _ = torque(loop, state(rates=(0.5, 0.0, 0.0)), setpoint())
    assert tx == pytest.approx(J[0] * 10.0 * -0.5, rel=1e-9)


def test_attitude_setpoint_step_gives_no_derivative_kick():
    loop = make_loop(rate_kd=[5.0, 5.0, 5.0])
    torque(loop, state(), setpoint())
    _, tx, _, _ = torque(loop, state(), setpoint(roll=0.1))   # ω unchanged: D part 0
    assert tx == pytest.approx(J[0] * 10.0 * 4.0 * 0.1, rel=1e-9)


@pytest.mark.parametrize("yaw_sp, yaw, error", [
    (3.1, -3.1, -(2.0 * math.pi - 6.2)),   # shortest way from −3.1 to +3.1 is −0.0832 rad
    (-3.1, 3.1, 2.0 * math.pi - 6.2),      # and the other way round +0.0832 rad
    (0.3, -0.2, 0.5),                      # no wrap needed
])
def test_yaw_error_is_wrapped_across_pi(yaw_sp, yaw, error):
    loop = make_loop()
    _, tx, ty, tz = torque(loop, state(euler=(0.0, 0.0, yaw)), setpoint(yaw=yaw_sp))
    # ω_sp,z = 2·error; α_z = 1·ω_sp,z. Unwrapped, 2·(±6.2) would be ±12.4 rad/s.
    assert tz == pytest.approx(J[2] * 1.0 * 2.0 * error, rel=1e-9)
    assert abs(tx) < 1e-9 and abs(ty) < 1e-9


def test_rate_setpoint_bounded_by_max_rate_per_axis():
    loop = make_loop(angle_kp=[10.0, 10.0, 10.0], max_rate_radps=[1.0, 2.0, 0.5],
                     rate_kp=[5.0, 5.0, 1.0])
    # Errors 0.5 rad → K_Θ·e = 5 rad/s on each axis, beyond every bound.
    _, tx, ty, tz = torque(loop, state(), setpoint(0.5, -0.5, 0.5))
    assert tx == pytest.approx(J[0] * 5.0 * 1.0, rel=1e-9)
    assert ty == pytest.approx(J[1] * 5.0 * -2.0, rel=1e-9)
    assert tz == pytest.approx(J[2] * 1.0 * 0.5, rel=1e-9)
    # Inside the bound it is proportional again.
    _, tx, _, _ = torque(loop, state(), setpoint(roll=0.05))
    assert tx == pytest.approx(J[0] * 5.0 * 0.5, rel=1e-9)


def test_angular_acceleration_bounded():
    loop = make_loop(max_angular_accel_radps2=2.0)
    _, tx, ty, _ = torque(loop, state(), setpoint(0.1, -0.1))   # α would be ±4, ±5
    assert tx == pytest.approx(J[0] * 2.0, rel=1e-9)
    assert ty == pytest.approx(J[1] * -2.0, rel=1e-9)


def test_rate_integrator_runs_in_the_air_and_is_frozen_on_the_ground():
    def roll_torques(z):
        loop = make_loop(rate_kp=[0.0, 0.0, 0.0], rate_ki=[2.0, 0.0, 0.0])
        return [torque(loop, state(rates=(-0.5, 0.0, 0.0), z=z), setpoint())[1] for _ in range(3)]
    # In the air: ∫e = 0.5·DT·k after k ticks, α = 2·∫e.
    assert roll_torques(1.0) == pytest.approx([J[0] * 2.0 * 0.5 * DT * k for k in (1, 2, 3)], rel=1e-9)
    assert roll_torques(0.0) == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_thrust_passes_to_the_mixer_unchanged():
    loop = make_loop()
    f, tx, ty, tz = torque(loop, state(), setpoint(thrust=20.0))
    assert f == pytest.approx(20.0, rel=1e-12)
    assert max(abs(tx), abs(ty), abs(tz)) < 1e-9


def test_reset_clears_the_rate_integrals_and_the_previous_rate():
    """After reset the first tick is a first tick again: ∫e = 0 and no derivative from the
    rate seen before. Roll: kp 10, ki 2, kd 0.3; rates 0.2 before, 0.5 after the reset, level:
    e_ω = −0.5, ∫e = −0.5·DT, α = −5 + 2·(−0.5·DT) (no D: the previous rate is forgotten)."""
    loop = make_loop(rate_ki=[2.0, 2.0, 2.0], rate_kd=[0.3, 0.3, 0.3])
    for _ in range(3):
        torque(loop, state(rates=(0.2, 0.0, 0.0)), setpoint())
    assert loop.rate_pid[0].integral != 0.0
    loop.reset()
    assert [pid.integral for pid in loop.rate_pid] == [0.0, 0.0, 0.0]
    _, tx, _, _ = torque(loop, state(rates=(0.5, 0.0, 0.0)), setpoint())
    assert tx == pytest.approx(J[0] * (-5.0 - 2.0 * 0.5 * DT), rel=1e-9)


# ----------------------------------------------------------------------------- the kernel against the oracle
# attitude_loop_rows (through AttitudeLoop, one row, and BatchAttitudeLoop, N rows) against the pre-kernel
# scalar code (oracles.attitude_loop_reference), bit for bit, on random states that reach the rate clip, the
# angular-acceleration clip and the anti-windup, yaw errors across ±π, the ground, and rotor saturation.


_WARM = make_loop().update(state(), setpoint())      # kernels loaded before hypothesis times a test
MATRIX = mixing_matrix(AF.arm_length_m, AF.thrust_coefficient, AF.torque_coefficient)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_angle_equals_the_oracle(a):
    assert wrap_angle(a) == reference_wrap(a)


def _random_config(rng):
    return AttitudeLoopConfig.from_params({
        "angle_kp": list(rng.uniform(0.0, 20.0, 3)), "max_rate_radps": list(rng.choice([0.5, 3.5, 50.0], 3)),
        "rate_kp": list(rng.uniform(0.0, 40.0, 3)), "rate_ki": list(rng.choice([0.0, 5.0, 50.0], 3)),
        "rate_kd": list(rng.choice([0.0, 0.3, 2.0], 3)),
        "rate_integral_limit_radps2": float(rng.choice([0.5, 20.0])),
        "max_angular_accel_radps2": float(rng.choice([20.0, 200.0, 5000.0]))})


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rate_scale=st.sampled_from([0.01, 1.0, 20.0]))
def test_kernel_equals_the_oracle_bit_for_bit_per_row_and_for_one_vehicle(seed, rate_scale):
    rng = np.random.default_rng(seed)
    n, steps = 8, 8
    configs = [_random_config(rng) for _ in range(n)]
    batch = BatchAttitudeLoop(configs, [AF] * n, DT)
    scalar = [AttitudeLoop(c, AF, DT) for c in configs]
    oracle = [ReferenceAttitudeLoop(c, AF, MATRIX, DT) for c in configs]
    saturated = 0
    for step in range(steps):
        p = rng.uniform(-1.0, 1.0, (n, 3))
        p[rng.random(n) < 0.3, 2] = 0.0
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        est = BatchStateEstimate(p, q, np.zeros((n, 3)), rng.normal(0.0, 1.0, (n, 3)) * rate_scale)
        euler_sp = np.stack((rng.normal(0, 0.5, n), rng.normal(0, 0.5, n), rng.uniform(-4.0, 4.0, n)), axis=1)
        q_sp = euler_to_quaternion_array(euler_sp[:, 0].copy(), euler_sp[:, 1].copy(), euler_sp[:, 2].copy())
        thrust = rng.uniform(0.0, 1.3 * AF.max_thrust_n, n)
        sp = BatchAttitudeSetpoint(q_sp, thrust, euler_sp)
        got = batch.update(est, sp)
        for i in range(n):
            row = StateEstimate(0.0, tuple(p[i].tolist()), tuple(q[i].tolist()), (0.0, 0.0, 0.0),
                                tuple(est.angular_velocity_radps[i].tolist()))
            want = oracle[i].update(row, tuple(euler_sp[i].tolist()), float(thrust[i]))
            assert got[i].tolist() == want
            assert bool(batch.mixer.saturated[i]) == oracle[i].mixer.saturated
            sp_i = AttitudeSetpoint(tuple(q_sp[i].tolist()), float(thrust[i]))
            sp_i.__dict__["euler_rad"] = tuple(euler_sp[i].tolist())     # the same setpoint angles as the rows
            assert scalar[i].update(row, sp_i) == want
            assert scalar[i].saturated is oracle[i].mixer.saturated
            assert [pid.integral for pid in scalar[i].rate_pid] == [pid.integral for pid in oracle[i].rate_pid]
            saturated += oracle[i].mixer.saturated
        if step == 4:
            batch.reset()
            for loop in scalar:
                loop.reset()
            for loop in oracle:
                for pid in loop.rate_pid:
                    pid.integral = 0.0
                loop._last_rate = None
    assert saturated > 0       # the mixer's yaw-dropping branch was taken
