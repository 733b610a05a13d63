"""PositionLoop, eq. (10)–(14): position PID → velocity PID → attitude and thrust setpoint.

With unit P gains and no I/D, v_sp = e_p and a_sp = v_sp − v, so the commanded
acceleration is chosen by hand through the reference. The expectations come from the
design document ("Paper equations in the code", (12) and (14); position_loop docstring):

    θ_d = (a_x cosψ + a_y sinψ)/g,  φ_d = (a_x sinψ − a_y cosψ)/g,  tilt clipped to max_tilt_rad
    f = m (g + a_z) / (cos φ cos θ),  clipped to [thrust_min_fraction, thrust_max_fraction]·f_max

The attitude is read back with a rotation matrix written out here from the quaternion
(body FLU → world ENU), not with the loop's own conversions.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.position_loop_reference import ReferencePositionLoop

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate, euler_to_quaternion
from rfpid_control.position_loop import BatchPositionLoop, BatchReference, PositionLoop, PositionLoopConfig

AF = QuadrotorParams.from_params({})
M, G = 1.4, 9.81
F_MAX = 4.0 * 1.105e-5 * 1006.6 ** 2          # four rotors at the speed limit, Table 2
DT = 0.02


@dataclass
class Ref:
    position_m: tuple = (0.0, 0.0, 5.0)
    velocity_mps: tuple = (0.0, 0.0, 0.0)
    acceleration_mps2: tuple = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


def make_loop(**over) -> PositionLoop:
    values = {"position_kp": [1.0, 1.0, 1.0], "position_ki": [0.0, 0.0, 0.0], "position_kd": [0.0, 0.0, 0.0],
              "velocity_kp": [1.0, 1.0, 1.0], "velocity_ki": [0.0, 0.0, 0.0], "velocity_kd": [0.0, 0.0, 0.0],
              "max_speed_xy_mps": 100.0, "max_speed_z_mps": 100.0,
              "max_accel_xy_mps2": 100.0, "max_accel_z_mps2": 100.0, "max_tilt_rad": 1.4,
              "thrust_min_fraction": 0.0, "thrust_max_fraction": 1.0}
    values.update(over)
    return PositionLoop(PositionLoopConfig.from_params(values), AF, DT)


def state(position=(0.0, 0.0, 5.0), yaw=0.0, velocity_world=(0.0, 0.0, 0.0)) -> StateEstimate:
    """Level at heading ``yaw``; the body velocity is the world velocity rotated by −yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy, vz = velocity_world
    body = (c * vx + s * vy, -s * vx + c * vy, vz)
    return StateEstimate(0.0, tuple(position), euler_to_quaternion(0.0, 0.0, yaw), body, (0.0, 0.0, 0.0))


def rotation(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def roll_pitch_yaw(q):
    """Z-Y-X angles from the rotation matrix: R = Rz(ψ) Ry(θ) Rx(φ)."""
    r = rotation(q)
    return math.atan2(r[2, 1], r[2, 2]), -math.asin(r[2, 0]), math.atan2(r[1, 0], r[0, 0])


def command(a, hover_z=5.0):
    """A reference whose position error gives a_sp = a with unit gains and v = 0."""
    return Ref(position_m=(a[0], a[1], hover_z + a[2]))


def test_level_hover_thrust_is_weight():
    sp = make_loop().update(state(), Ref())
    assert sp.thrust_n == pytest.approx(M * G, rel=1e-12)
    assert np.allclose(rotation(sp.quaternion_wxyz), np.eye(3), atol=1e-12)


def test_pitch_and_roll_from_acceleration_at_yaw_zero():
    sp = make_loop().update(state(), command((2.0, -1.0, 0.0)))
    roll, pitch, yaw = roll_pitch_yaw(sp.quaternion_wxyz)
    # ENU/FLU: +a_x needs nose down = +pitch about y (left); +a_y needs −roll.
    assert pitch == pytest.approx(2.0 / G, rel=1e-9)
    assert roll == pytest.approx(1.0 / G, rel=1e-9)
    assert yaw == pytest.approx(0.0, abs=1e-12)


def test_thrust_is_divided_by_cos_roll_cos_pitch_so_its_vertical_part_is_m_g_plus_az():
    yaw = 0.4
    a = (4.0, -3.0, 1.0)
    loop = make_loop()
    sp = loop.update(state(yaw=yaw), Ref(position_m=(a[0], a[1], 5.0 + a[2])))
    roll, pitch, yaw_sp = roll_pitch_yaw(sp.quaternion_wxyz)
    assert yaw_sp == pytest.approx(yaw, abs=1e-12)                 # hold: the initial heading
    c, s = math.cos(yaw), math.sin(yaw)
    assert pitch == pytest.approx((a[0] * c + a[1] * s) / G, rel=1e-9)
    assert roll == pytest.approx((a[0] * s - a[1] * c) / G, rel=1e-9)
    thrust_world = rotation(sp.quaternion_wxyz) @ np.array([0.0, 0.0, sp.thrust_n])
    assert thrust_world[2] == pytest.approx(M * (G + a[2]), rel=1e-12)
    # The uncompensated thrust m(g + a_z) would fall short by the factor cos φ cos θ (≈ 0.875 here).
    assert sp.thrust_n == pytest.approx(M * (G + a[2]) / (math.cos(roll) * math.cos(pitch)), rel=1e-12)
    assert sp.thrust_n > 1.1 * M * (G + a[2])


def test_tilt_clipped_to_max_tilt_keeping_its_direction():
    loop = make_loop(max_tilt_rad=0.3)
    a = (0.6 * G, -0.8 * G, 0.0)          # unclipped: pitch 0.6, roll 0.8 rad, tilt 1.0 rad
    sp = loop.update(state(), command(a))
    roll, pitch, _ = roll_pitch_yaw(sp.quaternion_wxyz)
    assert pitch == pytest.approx(0.18, rel=1e-9)
    assert roll == pytest.approx(0.24, rel=1e-9)
    assert math.hypot(roll, pitch) == pytest.approx(0.3, rel=1e-9)
    # The thrust compensates the clipped tilt.
    assert sp.thrust_n == pytest.approx(M * G / (math.cos(0.24) * math.cos(0.18)), rel=1e-9)


def test_tilt_below_the_bound_is_not_clipped():
    sp = make_loop(max_tilt_rad=0.3).update(state(), command((0.2 * G, 0.0, 0.0)))
    assert roll_pitch_yaw(sp.quaternion_wxyz)[1] == pytest.approx(0.2, rel=1e-9)


@pytest.mark.parametrize("a_z, fraction", [(50.0, 0.9), (-9.81, 0.05), (-30.0, 0.05)])
def test_thrust_clipped_into_its_fractions_of_the_maximum_thrust(a_z, fraction):
    loop = make_loop(thrust_min_fraction=0.05, thrust_max_fraction=0.9)
    sp = loop.update(state(), command((0.0, 0.0, a_z)))
    assert sp.thrust_n == pytest.approx(fraction * F_MAX, rel=1e-12)


def test_thrust_inside_the_fractions_is_not_clipped():
    loop = make_loop(thrust_min_fraction=0.05, thrust_max_fraction=0.9)
    assert loop.update(state(), command((0.0, 0.0, 2.0))).thrust_n == pytest.approx(M * (G + 2.0), rel=1e-12)


def test_yaw_hold_keeps_the_first_heading_and_track_follows_the_reference():
    hold = make_loop(yaw_mode="hold")
    assert roll_pitch_yaw(hold.update(state(yaw=0.4), Ref(yaw_rad=1.0)).quaternion_wxyz)[2] == pytest.approx(0.4)
    assert roll_pitch_yaw(hold.update(state(yaw=0.7), Ref(yaw_rad=1.2)).quaternion_wxyz)[2] == pytest.approx(0.4)
    track = make_loop(yaw_mode="track")
    assert roll_pitch_yaw(track.update(state(yaw=0.4), Ref(yaw_rad=1.0)).quaternion_wxyz)[2] == pytest.approx(1.0)
    assert roll_pitch_yaw(track.update(state(yaw=0.7), Ref(yaw_rad=-1.2)).quaternion_wxyz)[2] == pytest.approx(-1.2)


def test_tilt_is_computed_in_the_heading_of_the_yaw_setpoint():
    """Tracking yaw π/2 (nose along +y): an acceleration along world +y is a pure pitch."""
    sp = make_loop(yaw_mode="track").update(state(), Ref(position_m=(0.0, 1.0, 5.0), yaw_rad=math.pi / 2))
    body_z = rotation(sp.quaternion_wxyz)[:, 2]
    assert body_z[0] == pytest.approx(0.0, abs=1e-12) and body_z[1] > 0.0
    roll, pitch, _ = roll_pitch_yaw(sp.quaternion_wxyz)
    assert pitch == pytest.approx(1.0 / G, rel=1e-9) and roll == pytest.approx(0.0, abs=1e-12)


def _accel_x_from_pitch(sp):
    return G * roll_pitch_yaw(sp.quaternion_wxyz)[1]


def _accel_z_from_thrust(sp):
    roll, pitch, _ = roll_pitch_yaw(sp.quaternion_wxyz)
    return sp.thrust_n * math.cos(roll) * math.cos(pitch) / M - G


def test_velocity_feedforward_adds_kv_times_v_ref_to_the_acceleration():
    ref = Ref(position_m=(0.5, 0.0, 5.3), velocity_mps=(0.4, 0.0, -0.2))
    off = make_loop(velocity_kp=[2.0, 2.0, 2.0]).update(state(), ref)
    on = make_loop(velocity_kp=[2.0, 2.0, 2.0], velocity_feedforward=True).update(state(), ref)
    # off: a = 2·(0.5) = 1.0 (x), 2·0.3 = 0.6 (z). on: v_sp += v_ref, so a += 2·v_ref.
    assert _accel_x_from_pitch(off) == pytest.approx(1.0, rel=1e-9)
    assert _accel_x_from_pitch(on) == pytest.approx(1.0 + 2.0 * 0.4, rel=1e-9)
    assert _accel_z_from_thrust(off) == pytest.approx(0.6, rel=1e-9)
    assert _accel_z_from_thrust(on) == pytest.approx(0.6 + 2.0 * -0.2, rel=1e-9)


def test_acceleration_feedforward_adds_a_ref_to_the_acceleration():
    ref = Ref(position_m=(0.5, 0.0, 5.3), acceleration_mps2=(0.7, 0.0, 1.5))
    loop_kw = {"velocity_kp": [2.0, 2.0, 2.0]}
    off = make_loop(**loop_kw).update(state(), ref)
    on = make_loop(**loop_kw, acceleration_feedforward=True).update(state(), ref)
    assert _accel_x_from_pitch(off) == pytest.approx(1.0, rel=1e-9)
    assert _accel_x_from_pitch(on) == pytest.approx(1.0 + 0.7, rel=1e-9)
    assert _accel_z_from_thrust(off) == pytest.approx(0.6, rel=1e-9)
    assert _accel_z_from_thrust(on) == pytest.approx(0.6 + 1.5, rel=1e-9)


def test_velocity_pid_derivative_is_on_the_measured_velocity():
    """ė_v = −Δv/dt: a position-reference step gives no kick, a velocity change gives −kd·Δv/dt."""
    loop = make_loop(velocity_kd=[0.5, 0.5, 0.5])
    loop.update(state(), Ref())
    step = loop.update(state(), Ref(position_m=(1.0, 0.0, 5.0)))       # reference step, v unchanged
    assert _accel_x_from_pitch(step) == pytest.approx(1.0, rel=1e-9)
    moved = loop.update(state(velocity_world=(0.1, 0.0, 0.0)), Ref(position_m=(1.0, 0.0, 5.0)))
    # a_x = (1.0 − 0.1) + 0.5·(−0.1/0.02) = 0.9 − 2.5
    assert _accel_x_from_pitch(moved) == pytest.approx(0.9 - 2.5, rel=1e-9)


def test_measured_velocity_is_rotated_to_the_world():
    """Odometry carries the body velocity; the loop must compare the world velocity."""
    sp = make_loop().update(state(yaw=1.0, velocity_world=(0.5, 0.0, 0.0)), Ref())
    # hold yaw 1.0: a = (−0.5, 0, 0) → θ = −0.5 cos1/g, φ = −0.5 sin1/g
    roll, pitch, _ = roll_pitch_yaw(sp.quaternion_wxyz)
    assert pitch == pytest.approx(-0.5 * math.cos(1.0) / G, rel=1e-9)
    assert roll == pytest.approx(-0.5 * math.sin(1.0) / G, rel=1e-9)


def test_speed_and_acceleration_setpoints_bounded():
    loop = make_loop(max_speed_xy_mps=2.0, max_accel_xy_mps2=1.5, velocity_kp=[1.0, 1.0, 1.0])
    sp = loop.update(state(), Ref(position_m=(10.0, 0.0, 5.0)))     # v_sp = 10 → 2, a = 2 → 1.5
    assert _accel_x_from_pitch(sp) == pytest.approx(1.5, rel=1e-9)
    loop = make_loop(max_speed_xy_mps=2.0, velocity_kp=[0.5, 0.5, 0.5])
    sp = loop.update(state(), Ref(position_m=(10.0, 0.0, 5.0)))     # v_sp → 2, a = 0.5·2
    assert _accel_x_from_pitch(sp) == pytest.approx(1.0, rel=1e-9)


# ------------------------------------------------------------------ mutation tests
# Each expectation below is worked out by hand from the cascade of the module docstring,
# with the unit gains of make_loop unless a test sets others (v = 0 unless given).

def test_one_pid_per_axis_in_each_loop():
    loop = make_loop()
    assert len(loop.position_pid) == 3 and len(loop.velocity_pid) == 3


def test_vertical_speed_bound_is_max_speed_z_and_horizontal_is_max_speed_xy():
    loop = make_loop(max_speed_xy_mps=2.0, max_speed_z_mps=0.5)
    # e_p = (10, 0, 10): v_sp = (clip 10 → 2, 0, clip 10 → 0.5), a_sp = v_sp (v = 0).
    sp = loop.update(state(), Ref(position_m=(10.0, 0.0, 15.0)))
    assert _accel_x_from_pitch(sp) == pytest.approx(2.0, rel=1e-9)
    assert _accel_z_from_thrust(sp) == pytest.approx(0.5, rel=1e-9)
    # The other way round: a tight horizontal bound does not bound z.
    sp = make_loop(max_speed_xy_mps=0.5, max_speed_z_mps=2.0).update(state(), Ref(position_m=(10.0, 0.0, 15.0)))
    assert _accel_x_from_pitch(sp) == pytest.approx(0.5, rel=1e-9)
    assert _accel_z_from_thrust(sp) == pytest.approx(2.0, rel=1e-9)


def test_vertical_acceleration_bound_is_max_accel_z_and_horizontal_is_max_accel_xy():
    loop = make_loop(max_accel_xy_mps2=100.0, max_accel_z_mps2=1.0)
    # e_p = (3, 0, 3): v_sp = (3, 0, 3), a_sp = (3, 0, clip 3 → 1).
    sp = loop.update(state(), Ref(position_m=(3.0, 0.0, 8.0)))
    assert _accel_x_from_pitch(sp) == pytest.approx(3.0, rel=1e-9)
    assert _accel_z_from_thrust(sp) == pytest.approx(1.0, rel=1e-9)
    sp = make_loop(max_accel_xy_mps2=1.0, max_accel_z_mps2=100.0).update(state(), Ref(position_m=(3.0, 0.0, 8.0)))
    assert _accel_x_from_pitch(sp) == pytest.approx(1.0, rel=1e-9)
    assert _accel_z_from_thrust(sp) == pytest.approx(3.0, rel=1e-9)


def test_position_integrator_runs_in_the_air_and_is_frozen_on_the_ground():
    # position PID x: kp 0, ki 2; velocity PID P only (kp 1), v = 0, so a_x = v_sp,x = 2·∫e_x.
    def accel_x(z):
        loop = make_loop(position_kp=[0.0, 1.0, 1.0], position_ki=[2.0, 0.0, 0.0])
        ref = Ref(position_m=(1.0, 0.0, z))
        return [_accel_x_from_pitch(loop.update(state(position=(0.0, 0.0, z)), ref)) for _ in range(3)]
    # In the air ∫e_x = 1·DT·k after k ticks: a_x = 2·0.02·k.
    assert accel_x(5.0) == pytest.approx([0.04, 0.08, 0.12], rel=1e-9)
    # On the ground (z = 0): frozen at 0.
    assert accel_x(0.0) == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_velocity_integrator_runs_in_the_air_and_is_frozen_on_the_ground():
    # velocity PID x: kp 0, ki 3; e_v,x = v_sp,x = e_p,x = 0.5, so ∫e_v = 0.5·DT·k and a_x = 3·∫e_v.
    def accel_x(z):
        loop = make_loop(velocity_kp=[0.0, 1.0, 1.0], velocity_ki=[3.0, 0.0, 0.0])
        ref = Ref(position_m=(0.5, 0.0, z))
        return [_accel_x_from_pitch(loop.update(state(position=(0.0, 0.0, z)), ref)) for _ in range(3)]
    assert accel_x(5.0) == pytest.approx([0.03, 0.06, 0.09], rel=1e-9)
    assert accel_x(0.0) == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_position_pid_derivative_is_v_ref_minus_v():
    """ė_p = v_ref − v: kd_p 0.5, v_ref,x = 1.0, v_x = 0.2, e_p = 0: v_sp,x = 0.5·0.8 = 0.4,
    a_x = v_sp,x − v_x = 0.2 (first tick: no velocity derivative either way)."""
    loop = make_loop(position_kp=[0.0, 1.0, 1.0], position_kd=[0.5, 0.0, 0.0])
    sp = loop.update(state(velocity_world=(0.2, 0.0, 0.0)), Ref(velocity_mps=(1.0, 0.0, 0.0)))
    assert _accel_x_from_pitch(sp) == pytest.approx(0.2, rel=1e-9)


def test_velocity_pid_derivative_is_the_change_of_velocity_from_the_last_tick():
    """Two ticks at v_x = 0.1 then 0.3 (e_p,x = 1, so v_sp,x = 1; kd_v 0.5):
    tick 1 a_x = 0.9 (no previous velocity), tick 2 ė_v = −(0.3 − 0.1)/0.02 = −10,
    a_x = (1 − 0.3) + 0.5·(−10) = −4.3."""
    loop = make_loop(velocity_kd=[0.5, 0.5, 0.5])
    ref = Ref(position_m=(1.0, 0.0, 5.0))
    assert _accel_x_from_pitch(loop.update(state(velocity_world=(0.1, 0.0, 0.0)), ref)) == pytest.approx(0.9, rel=1e-9)
    assert _accel_x_from_pitch(loop.update(state(velocity_world=(0.3, 0.0, 0.0)), ref)) == pytest.approx(-4.3, rel=1e-9)


def test_tilt_clip_scales_roll_and_pitch_by_max_tilt_over_tilt():
    """Unclipped pitch 0.3, roll 0.4 (tilt 0.5, not 1, so ·tilt and /tilt differ), bound 0.3:
    both scaled by 0.3/0.5 = 0.6 → pitch 0.18, roll 0.24."""
    sp = make_loop(max_tilt_rad=0.3).update(state(), command((0.3 * G, -0.4 * G, 0.0)))
    roll, pitch, _ = roll_pitch_yaw(sp.quaternion_wxyz)
    assert pitch == pytest.approx(0.18, rel=1e-9)
    assert roll == pytest.approx(0.24, rel=1e-9)


class _Recorder:
    """A gain schedule returning fixed gains and recording its arguments."""

    def __init__(self, gains):
        self.gains, self.calls = gains, []

    def __call__(self, axis, e, e_rate, e_integral, y_out):
        self.calls.append((axis, e, e_rate, e_integral, y_out))
        return self.gains


def test_position_gain_schedule_gets_axis_error_rate_integral_and_position():
    loop = make_loop()
    rec = _Recorder((1.0, 0.0, 0.0))
    loop.gain_schedule = rec
    # p = (0.5, −1, 4), v = (0.2, 0, −0.1), p_ref = (1, 2, 5), v_ref = (0.6, 0.3, 0.4).
    est = state(position=(0.5, -1.0, 4.0), velocity_world=(0.2, 0.0, -0.1))
    loop.update(est, Ref(position_m=(1.0, 2.0, 5.0), velocity_mps=(0.6, 0.3, 0.4)))
    expected = [(0, 0.5, 0.4, 0.0, 0.5), (1, 3.0, 0.3, 0.0, -1.0), (2, 1.0, 0.5, 0.0, 4.0)]
    for got, want in zip(rec.calls, expected, strict=True):
        assert got == pytest.approx(want, abs=1e-12)
    assert loop.gains_in_use == [(1.0, 0.0, 0.0)] * 3


def test_velocity_gain_schedule_supplies_the_velocity_pid_gains():
    """Scheduled velocity gains (kp, ki, kd) = (2, 4, 0.25); e_p,x = 1 so v_sp,x = 1.
    Tick 1 (v = 0): e_v = 1, ė_v = 0, ∫e_v = 0.02: a_x = 2 + 4·0.02 = 2.08.
    Tick 2 (v_x = 0.1): e_v = 0.9, ė_v = −0.1/0.02 = −5, ∫e_v = 0.02 + 0.018 = 0.038:
    a_x = 1.8 + 4·0.038 − 0.25·5 = 0.702."""
    loop = make_loop()
    rec = _Recorder((2.0, 4.0, 0.25))
    loop.velocity_gain_schedule = rec
    ref = Ref(position_m=(1.0, 0.0, 5.0))
    assert _accel_x_from_pitch(loop.update(state(), ref)) == pytest.approx(2.08, rel=1e-9)
    assert _accel_x_from_pitch(loop.update(state(velocity_world=(0.1, 0.0, 0.0)),
                                           ref)) == pytest.approx(0.702, rel=1e-9)
    # The schedule saw (axis, e_v, ė_v, ∫e_v before the tick, v) for x on both ticks.
    assert rec.calls[0] == pytest.approx((0, 1.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert rec.calls[3] == pytest.approx((0, 0.9, -5.0, 0.02, 0.1), abs=1e-12)


def test_velocity_gain_schedule_integrator_is_frozen_on_the_ground():
    loop = make_loop(position_kp=[1.0, 1.0, 1.0])
    loop.velocity_gain_schedule = _Recorder((0.0, 4.0, 0.0))       # I only
    ref = Ref(position_m=(1.0, 0.0, 0.0))
    for _ in range(3):
        sp = loop.update(state(position=(0.0, 0.0, 0.0)), ref)
        assert _accel_x_from_pitch(sp) == pytest.approx(0.0, abs=1e-12)
    assert loop.velocity_pid[0].integral == 0.0


def test_reset_clears_integrals_and_the_previous_velocity():
    loop = make_loop(position_ki=[1.0, 1.0, 1.0], velocity_ki=[1.0, 1.0, 1.0], velocity_kd=[0.5, 0.5, 0.5])
    ref = Ref(position_m=(1.0, 0.0, 5.0))
    for _ in range(3):
        loop.update(state(velocity_world=(0.1, 0.0, 0.0)), ref)
    assert loop.position_pid[0].integral != 0.0 and loop.velocity_pid[0].integral != 0.0
    loop.reset()
    assert all(pid.integral == 0.0 for pid in loop.position_pid + loop.velocity_pid)
    # First tick after the reset, at v_x = 0.3: no derivative from the old 0.1.
    # ∫e_p = 0.02 → v_sp = 1 + 0.02 = 1.02; e_v = 0.72, ∫e_v = 0.0144 → a_x = 0.72 + 0.0144 = 0.7344.
    sp = loop.update(state(velocity_world=(0.3, 0.0, 0.0)), ref)
    assert _accel_x_from_pitch(sp) == pytest.approx(0.7344, rel=1e-9)


# ----------------------------------------------------------------------------- the kernels against the oracle
# The position loop's kernels (through PositionLoop, one row, and BatchPositionLoop, N rows) against the
# pre-kernel scalar code (oracles.position_loop_reference), bit for bit: same operations in the same order
# (Python's min/max/hypot as rfpid_common.float_semantics writes them). Random states reach the clips (speed,
# acceleration, tilt, thrust), the anti-windup, the ground, both yaw modes and both feed-forwards.


_WARM = make_loop().update(state(), Ref())       # kernels loaded before hypothesis times a test


def _random_config(rng, i):
    values = {"position_kp": list(rng.uniform(0.0, 5.0, 3)), "position_ki": list(rng.choice([0.0, 0.7, 3.0], 3)),
              "position_kd": list(rng.choice([0.0, 0.2], 3)),
              "position_integral_limit_mps": float(rng.choice([0.1, 1.0])),
              "max_speed_xy_mps": float(rng.choice([0.5, 5.0])), "max_speed_z_mps": float(rng.choice([0.3, 3.0])),
              "velocity_kp": list(rng.uniform(0.5, 10.0, 3)), "velocity_ki": list(rng.choice([0.0, 1.5, 8.0], 3)),
              "velocity_kd": list(rng.choice([0.0, 0.05, 0.5], 3)),
              "velocity_integral_limit_mps2": float(rng.choice([0.2, 3.0])),
              "max_accel_xy_mps2": float(rng.choice([1.0, 8.0])), "max_accel_z_mps2": float(rng.choice([1.0, 8.0])),
              "max_tilt_rad": float(rng.choice([0.1, 0.6, 1.2])),
              "thrust_min_fraction": float(rng.choice([0.0, 0.05, 0.2])),
              "thrust_max_fraction": float(rng.choice([0.6, 0.9, 1.0])),
              "velocity_feedforward": bool(i % 2), "acceleration_feedforward": bool((i // 2) % 2),
              "yaw_mode": ("hold", "track")[(i // 4) % 2]}
    return PositionLoopConfig.from_params(values)


def _random_rows(rng, n, scale):
    p = rng.uniform(-3.0, 3.0, (n, 3)) * scale
    p[rng.random(n) < 0.25, 2] = 0.0                          # some rows on the ground
    q = rng.normal(size=(n, 4))
    q[rng.random(n) < 0.5, 1:3] *= 0.1
    q /= np.linalg.norm(q, axis=1)[:, None]
    est = BatchStateEstimate(p, q, rng.normal(0.0, 2.0, (n, 3)) * scale, rng.normal(0.0, 3.0, (n, 3)))
    ref = BatchReference(rng.uniform(-4.0, 4.0, (n, 3)) * scale, rng.normal(0.0, 2.0, (n, 3)) * scale,
                         rng.normal(0.0, 4.0, (n, 3)) * scale, rng.uniform(-4.0, 4.0, n))
    return est, ref


def _row_state(est, i):
    return StateEstimate(0.0, tuple(est.position_m[i].tolist()), tuple(est.quaternion_wxyz[i].tolist()),
                         tuple(est.velocity_body_mps[i].tolist()), tuple(est.angular_velocity_radps[i].tolist()))


@dataclass
class _RowRef:
    position_m: tuple
    velocity_mps: tuple
    acceleration_mps2: tuple
    yaw_rad: float


def _row_ref(ref, i):
    return _RowRef(tuple(ref.position_m[i].tolist()), tuple(ref.velocity_mps[i].tolist()),
                   tuple(ref.acceleration_mps2[i].tolist()), float(ref.yaw_rad[i]))


def _schedule(scale):
    """A gain schedule that depends on every argument (per axis, for the scalar loops)."""
    def per_axis(axis, e, e_rate, e_integral, y_out):
        return (scale * (1.0 + abs(e)), 0.5 * scale * abs(e_rate) + 0.1 * axis, 0.01 * abs(e_integral + y_out))
    return per_axis


def _batch_schedule(scale):
    """The same schedule over (N, 3) arrays (for the row class)."""
    def batch(e, e_rate, e_integral, y_out):
        axis = np.arange(3)[None, :] * np.ones_like(e)
        return scale * (1.0 + np.abs(e)), 0.5 * scale * np.abs(e_rate) + 0.1 * axis, 0.01 * np.abs(e_integral + y_out)
    return batch


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.01, 1.0, 10.0]),
       scheduled=st.sampled_from(["none", "position", "both"]))
def test_kernels_equal_the_oracle_bit_for_bit_per_row_and_for_one_vehicle(seed, scale, scheduled):
    rng = np.random.default_rng(seed)
    n, steps = 8, 6
    configs = [_random_config(rng, i) for i in range(n)]
    batch = BatchPositionLoop(configs, [AF] * n, DT)
    scalar = [PositionLoop(c, AF, DT) for c in configs]
    oracle = [ReferencePositionLoop(c, AF, DT) for c in configs]
    if scheduled != "none":
        batch.gain_schedule = _batch_schedule(1.0)
        for loop in scalar + oracle:
            loop.gain_schedule = _schedule(1.0)
    if scheduled == "both":
        batch.velocity_gain_schedule = _batch_schedule(2.0)
        for loop in scalar + oracle:
            loop.velocity_gain_schedule = _schedule(2.0)
    for step in range(steps):
        est, ref = _random_rows(rng, n, scale)
        sp = batch.update(est, ref)
        for i in range(n):
            want_q, want_f = oracle[i].update(_row_state(est, i), _row_ref(ref, i))
            got = scalar[i].update(_row_state(est, i), _row_ref(ref, i))
            assert got.quaternion_wxyz == want_q and got.thrust_n == want_f
            assert tuple(sp.quaternion_wxyz[i].tolist()) == want_q and sp.thrust_n[i] == want_f
            assert scalar[i].gains_in_use == [tuple(float(k) for k in g) for g in oracle[i].gains_in_use]
            for mine, theirs in zip(scalar[i].position_pid + scalar[i].velocity_pid,
                                    oracle[i].position_pid + oracle[i].velocity_pid):
                assert mine.integral == theirs.integral
        if step == 3:            # a reset mid-flight clears the integrals and the previous velocity
            batch.reset()
            for loop in scalar:
                loop.reset()
            for loop in oracle:
                for pid in loop.position_pid + loop.velocity_pid:
                    pid.integral = 0.0
                loop._last_velocity = None


def test_the_row_class_keeps_the_rows_it_takes():
    rng = np.random.default_rng(7)
    n = 6
    configs = [_random_config(rng, i) for i in range(n)]
    batch = BatchPositionLoop(configs, [AF] * n, DT)
    oracle = [ReferencePositionLoop(c, AF, DT) for c in configs]
    keep = np.array([4, 1, 2])
    for step in range(4):
        if step == 2:
            batch.take(keep)
            oracle = [oracle[i] for i in keep]
        est, ref = _random_rows(rng, len(oracle), 1.0)
        sp = batch.update(est, ref)
        for i, o in enumerate(oracle):
            want_q, want_f = o.update(_row_state(est, i), _row_ref(ref, i))
            assert tuple(sp.quaternion_wxyz[i].tolist()) == want_q and sp.thrust_n[i] == want_f
