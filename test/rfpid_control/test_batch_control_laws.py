"""The row classes of the control laws (N vehicles) compute, row by row, what the one-vehicle classes
compute (issue #14; since issue #23 both run the same kernels, so the rows are equal bit for bit), on
random states and references that reach the branches a flight rarely does: tilt and thrust clipping,
rate and integral saturation, rotor saturation (yaw dropped), yaw wrap-around, a vehicle on the
ground, feed-forward and yaw modes that differ from row to row, Shepperd's four branches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from repo_paths import CONFIG_DIR

from rfpid_common.rotor_mixing import BatchRotorMixer, RotorMixer
from rfpid_common.state_estimate import (
    BatchStateEstimate,
    StateEstimate,
    euler_to_quaternion_array,
    quaternion_to_euler_array,
)
from rfpid_control.attitude_loop import AttitudeLoop, BatchAttitudeLoop
from rfpid_control.pid_axis import BatchPid, PidAxis
from rfpid_control.position_loop import (
    AttitudeSetpoint,
    BatchAttitudeSetpoint,
    BatchPositionLoop,
    BatchReference,
    PositionLoop,
)
from rfpid_control.se3_attitude_law import BatchSe3AttitudeLaw, Se3AttitudeGains, Se3AttitudeLaw
from rfpid_control.se3_position_law import (
    BatchSe3PositionLaw,
    Se3PositionGains,
    Se3PositionLaw,
    matrix_to_quaternion,
    matrix_to_quaternion_array,
)
from rfpid_experiments.flight_setup import load_run_setup

CONFIG = CONFIG_DIR
N = 40
STEPS = 25
TOL = 1e-12


@pytest.fixture(scope="module")
def setup():
    return load_run_setup(CONFIG, "figure8", "pid")


def _random_states(rng, n):
    position = rng.uniform(-3.0, 3.0, (n, 3))
    position[: n // 5, 2] = 0.0      # some on the ground
    q = rng.normal(size=(n, 4))
    q[n // 2:, 1:3] *= 0.1           # half nearly level, half anything
    q /= np.linalg.norm(q, axis=1)[:, None]
    return BatchStateEstimate(position, q, rng.normal(0.0, 2.0, (n, 3)), rng.normal(0.0, 3.0, (n, 3)))


def _row(est: BatchStateEstimate, i: int) -> StateEstimate:
    return StateEstimate(0.0, tuple(est.position_m[i]), tuple(est.quaternion_wxyz[i]), tuple(est.velocity_body_mps[i]),
                         tuple(est.angular_velocity_radps[i]))


def _random_reference(rng, n):
    return BatchReference(rng.uniform(-4.0, 4.0, (n, 3)), rng.normal(0.0, 2.0, (n, 3)), rng.normal(0.0, 4.0, (n, 3)),
                          rng.uniform(-math.pi, math.pi, n))


class _Ref:
    def __init__(self, ref: BatchReference, i: int):
        self.position_m, self.velocity_mps = ref.position_m[i], ref.velocity_mps[i]
        self.acceleration_mps2, self.yaw_rad = ref.acceleration_mps2[i], float(ref.yaw_rad[i])


def _position_configs(base, rng, n):
    configs = []
    for i in range(n):
        configs.append(dataclasses.replace(
            base, position_kp=tuple(rng.uniform(0.5, 5.0, 3)), position_ki=tuple(rng.choice([0.0, 0.7], 3)),
            velocity_ki=tuple(rng.choice([0.0, 1.5, 4.0], 3)),
            velocity_integral_limit_mps2=float(rng.choice([0.2, 3.0])),
            max_tilt_rad=float(rng.choice([0.1, 0.6])), velocity_feedforward=bool(i % 2),
            acceleration_feedforward=bool(i % 3 == 0), yaw_mode=("track", "hold")[i % 2]))
    return configs


def test_batch_pid_equals_pid_axis_through_saturation_and_gain_changes():
    rng = np.random.default_rng(1)
    shape = (N, 3)
    kp, ki, kd = rng.uniform(0, 5, shape), rng.choice([0.0, 0.5, 3.0], shape), rng.uniform(0, 0.5, shape)
    lim, ilim = rng.uniform(0.5, 3.0, shape), rng.uniform(0.0, 2.0, shape)
    batch = BatchPid(kp, ki, kd, lim, ilim)
    scalar = [[PidAxis(kp[i, j], ki[i, j], kd[i, j], lim[i, j], ilim[i, j]) for j in range(3)] for i in range(N)]
    for step in range(60):
        e, rate = rng.normal(0, 2, shape), rng.normal(0, 2, shape)
        integrate = rng.random((N, 1)) > 0.2
        scheduled = step % 3 == 0
        gains = (rng.uniform(0, 5, shape), rng.choice([0.0, 2.0], shape), rng.uniform(0, 1, shape)) if scheduled else ()
        out = batch.update(e, rate, 0.02, integrate, *gains)
        for i in range(N):
            for j in range(3):
                g = tuple(float(x[i, j]) for x in gains)
                want = scalar[i][j].update(float(e[i, j]), float(rate[i, j]), 0.02, bool(integrate[i, 0]), *g)
                assert out[i, j] == want
                assert batch.integral[i, j] == scalar[i][j].integral


def test_batch_position_loop_equals_position_loop_per_row(setup):
    rng = np.random.default_rng(2)
    configs = _position_configs(setup.position, rng, N)
    batch = BatchPositionLoop(configs, [setup.airframe] * N, 0.02)
    scalar = [PositionLoop(c, setup.airframe, 0.02) for c in configs]
    clipped = 0
    for _ in range(STEPS):
        est, ref = _random_states(rng, N), _random_reference(rng, N)
        sp = batch.update(est, ref)
        for i, loop in enumerate(scalar):
            want = loop.update(_row(est, i), _Ref(ref, i))
            assert np.allclose(sp.quaternion_wxyz[i], want.quaternion_wxyz, rtol=0, atol=TOL)
            assert sp.thrust_n[i] == pytest.approx(want.thrust_n, rel=TOL)
            assert np.allclose(sp.euler_rad[i], want.euler_rad, rtol=0, atol=TOL)
            clipped += abs(math.hypot(want.euler_rad[0], want.euler_rad[1]) - configs[i].max_tilt_rad) < 1e-9
    assert clipped > N   # the tilt bound was reached on many rows


def test_batch_se3_laws_equal_the_scalar_laws_per_row(setup):
    rng = np.random.default_rng(3)
    configs = _position_configs(setup.position, rng, N)
    gains = [Se3PositionGains(tuple(rng.uniform(2, 100, 3)), tuple(rng.uniform(1, 30, 3))) for _ in range(N)]
    batch = BatchSe3PositionLaw(configs, gains, [setup.airframe] * N, 0.02)
    scalar = [Se3PositionLaw(c, g, setup.airframe, 0.02) for c, g in zip(configs, gains)]
    att_gains = [Se3AttitudeGains(tuple(rng.uniform(10, 500, 3)), tuple(rng.uniform(1, 40, 3))) for _ in range(N)]
    att = BatchSe3AttitudeLaw([setup.attitude] * N, att_gains, [setup.airframe] * N, 0.004)
    att_scalar = [Se3AttitudeLaw(setup.attitude, g, setup.airframe, 0.004) for g in att_gains]
    for _ in range(STEPS):
        est, ref = _random_states(rng, N), _random_reference(rng, N)
        sp = batch.update(est, ref)
        cmd = att.update(est, sp)
        for i in range(N):
            want = scalar[i].update(_row(est, i), _Ref(ref, i))
            assert np.allclose(sp.quaternion_wxyz[i], want.quaternion_wxyz, rtol=0, atol=TOL)
            assert sp.thrust_n[i] == pytest.approx(want.thrust_n, rel=TOL)
            want_cmd = att_scalar[i].update(_row(est, i), want)
            assert np.allclose(cmd[i], want_cmd, rtol=TOL, atol=TOL)


def test_matrix_to_quaternion_takes_the_scalar_branch_on_every_row():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(400, 4))
    q[:100, 0] = 0.0                   # tr <= 0: the x, y and z branches
    q[100:200, 0] = 1e-3
    q /= np.linalg.norm(q, axis=1)[:, None]
    from rfpid_control.se3_attitude_law import quaternion_to_matrix
    mats = np.array([quaternion_to_matrix(row) for row in q])
    got = matrix_to_quaternion_array(mats)
    for i in range(len(q)):
        assert np.allclose(got[i], matrix_to_quaternion(tuple(map(tuple, mats[i]))), rtol=0, atol=1e-15)


def test_batch_attitude_loop_equals_attitude_loop_per_row(setup):
    rng = np.random.default_rng(5)
    configs = [dataclasses.replace(setup.attitude, rate_ki=tuple(rng.choice([0.0, 5.0, 50.0], 3)),
                                   max_angular_accel_radps2=float(rng.choice([20.0, 200.0]))) for _ in range(N)]
    batch = BatchAttitudeLoop(configs, [setup.airframe] * N, 0.004)
    scalar = [AttitudeLoop(c, setup.airframe, 0.004) for c in configs]
    saturated = 0
    for _ in range(STEPS):
        est = _random_states(rng, N)
        euler = np.stack((rng.normal(0, 0.3, N), rng.normal(0, 0.3, N), rng.uniform(-math.pi, math.pi, N)), axis=1)
        q = euler_to_quaternion_array(euler[:, 0], euler[:, 1], euler[:, 2])
        thrust = rng.uniform(0.5, 30.0, N)
        sp = BatchAttitudeSetpoint(q, thrust, quaternion_to_euler_array(q))
        cmd = batch.update(est, sp)
        for i in range(N):
            want = scalar[i].update(_row(est, i), AttitudeSetpoint(tuple(q[i]), float(thrust[i])))
            assert np.allclose(cmd[i], want, rtol=TOL, atol=TOL)
            saturated += scalar[i].saturated
    assert saturated > 0   # the yaw-dropping branch of the mixer was taken


def test_batch_rotor_mixer_equals_rotor_mixer_at_the_bounds(setup):
    af = setup.airframe
    mixer = RotorMixer(af.arm_length_m, af.thrust_coefficient, af.torque_coefficient, af.rotor_speed_max_radps)
    batch = BatchRotorMixer([af] * 6)
    f_max = af.max_thrust_n
    thrust = np.array([0.0, 0.5 * f_max, f_max, 1.2 * f_max, 0.3 * f_max, 0.3 * f_max])
    torque = np.array([[0, 0, 0], [0.1, -0.1, 0.02], [0, 0, 0], [0, 0, 0], [0, 0, 5.0], [-5.0, 0, 0]], dtype=float)
    got = batch.rotor_speeds(thrust, torque)
    for i in range(6):
        assert list(got[i]) == mixer.rotor_speeds(thrust[i], *torque[i])
