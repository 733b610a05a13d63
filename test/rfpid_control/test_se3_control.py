"""The SE(3) geometric law (Lee, Leok, McClamroch 2010) as a second law of both loops.

Expectations are worked out here by hand from the module docstrings of
rfpid_control.se3_control, se3_position_law and se3_attitude_law, in ENU/FLU with errors desired − actual:

    a = k_x ⊙ (p_ref − p) + k_v ⊙ (v_ref − v) + a_ref,  F_d = m (a + g e_z)      Lee eq. (12)
    f = F_d · R e_3 (eq. 15),  b3d = F_d/‖F_d‖,  b2d ∝ b3d × (cos ψ, sin ψ, 0),  R_d = [b2d × b3d, b2d, b3d]
    e_R = ½ (R_dᵀR − RᵀR_d)^∨,  M = J ⊙ clip(−k_R ⊙ e_R − k_Ω ⊙ Ω) + Ω × JΩ     eq. (10), (16)

Rotations are built here from elementary matrices Rx, Ry, Rz and read back from quaternions
with the matrix written out below (body FLU → world ENU), never with the module's own
conversions; torques are read back from rotor speeds with the mixer's forward wrench (eq. 3).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.config_files import ParameterSet
from rfpid_common.parameter_spec import ConfigError, parse_params
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import RotorMixer
from rfpid_common.state_estimate import StateEstimate
from rfpid_control.attitude_loop import AttitudeLoop, AttitudeLoopConfig
from rfpid_control.controller_plugins import LawContext, build_law
from rfpid_control.position_loop import AttitudeSetpoint, PositionLoop, PositionLoopConfig
from rfpid_control.se3_attitude_law import Se3AttitudeGains, Se3AttitudeLaw, attitude_error, quaternion_to_matrix
from rfpid_control.se3_position_law import Se3PositionGains, Se3PositionLaw, matrix_to_quaternion
from rfpid_sim.quadrotor_plant import QuadrotorPlant


def build_position_law(config, airframe, dt_s, values=None, *, controller="pid"):
    """The position law ``config.law`` names, through the plug-in registry as the nodes build it."""
    return build_law("position", LawContext(config.law, "position", values or {}, config, airframe, dt_s), controller)


def build_attitude_law(config, airframe, dt_s, values=None):
    return build_law("attitude", LawContext(config.law, "attitude", values or {}, config, airframe, dt_s))

AF = QuadrotorParams.from_params({})
M, G = 1.4, 9.81                               # config/uav.yaml, Table 2 (F450 mass)
J = np.array([2.11e-2, 2.19e-2, 3.66e-2])
W_MAX = 1006.6
F_MAX = 4.0 * 1.105e-5 * W_MAX ** 2            # four rotors at the speed limit
MIXER = RotorMixer(AF.arm_length_m, AF.thrust_coefficient, AF.torque_coefficient, W_MAX)
# Wide-open limits: only the test that is about a limit sets it.
OPEN = {"law": "se3", "max_accel_xy_mps2": 100.0, "max_accel_z_mps2": 100.0, "max_tilt_rad": 1.4,
        "thrust_min_fraction": 0.0, "thrust_max_fraction": 1.0}
UNIT_GAINS = {"se3.kx_per_s2": [1.0, 1.0, 1.0], "se3.kv_per_s": [1.0, 1.0, 1.0]}  # a = e_x + e_v + a_ref


# ----------------------------------------------------------------------------- hand-made rotations
def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def q_axis(axis: int, a: float):
    q = [math.cos(a / 2.0), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(a / 2.0)
    return tuple(q)


def qmul(p, q):
    """Hamilton product p ⊗ q, (w, x, y, z): R(p ⊗ q) = R(p) R(q)."""
    return (p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
            p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
            p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
            p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0])


def rotation(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def zyx_yaw(r: np.ndarray) -> float:
    return math.atan2(r[1, 0], r[0, 0])


# ----------------------------------------------------------------------------- fixtures
@dataclass
class Ref:
    position_m: tuple = (0.0, 0.0, 5.0)
    velocity_mps: tuple = (0.0, 0.0, 0.0)
    acceleration_mps2: tuple = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    yaw_rate_radps: float = 0.0


def state(position=(0.0, 0.0, 5.0), q=(1.0, 0.0, 0.0, 0.0), velocity_world=(0.0, 0.0, 0.0),
          rates=(0.0, 0.0, 0.0)) -> StateEstimate:
    body = rotation(q).T @ np.asarray(velocity_world, dtype=float)
    return StateEstimate(0.0, tuple(position), tuple(q), tuple(float(c) for c in body), tuple(rates))


def position_law(gains=None, **limits) -> Se3PositionLaw:
    config = PositionLoopConfig.from_params({**OPEN, **limits})
    return Se3PositionLaw(config, Se3PositionGains.from_params(gains or {}), AF, 0.02)


def attitude_law(gains=None, **limits) -> Se3AttitudeLaw:
    config = AttitudeLoopConfig.from_params({"law": "se3", "max_angular_accel_radps2": 1.0e4, **limits})
    return Se3AttitudeLaw(config, Se3AttitudeGains.from_params(gains or {}), AF, 0.004)


# ----------------------------------------------------------------------------- position law
def test_hover_at_the_reference_gives_the_weight_and_a_level_attitude():
    sp = position_law().update(state(), Ref())
    assert sp.thrust_n == pytest.approx(M * G, rel=1e-12)
    assert np.allclose(rotation(sp.quaternion_wxyz), np.eye(3), atol=1e-12)


def test_a_pure_x_position_error_pitches_nose_down_by_atan_of_kx_e_over_g():
    # e_x = 0.5 m, k_x/m = 24 1/s^2: a = (12, 0, 0), F_d = m (12, 0, g).
    theta = math.atan2(12.0, G)
    law = position_law()
    sp = law.update(state(), Ref(position_m=(0.5, 0.0, 5.0)))
    # +a_x needs the thrust tilted to +x: a positive rotation about body y (FLU), R_d = Ry(θ).
    assert np.allclose(rotation(sp.quaternion_wxyz), ry(theta), atol=1e-12)
    # Level now: f = F_d · e_3 = m g (eq. 15 projects onto the current body axis).
    assert sp.thrust_n == pytest.approx(M * G, rel=1e-12)
    # Once tilted as asked, the whole of ‖F_d‖ acts.
    tilted = law.update(state(q=q_axis(1, theta)), Ref(position_m=(0.5, 0.0, 5.0)))
    assert tilted.thrust_n == pytest.approx(M * math.hypot(12.0, G), rel=1e-12)


def test_per_axis_gains_and_the_velocity_error_enter_as_kx_ex_plus_kv_ev():
    gains = {"se3.kx_per_s2": [1.0, 2.0, 3.0], "se3.kv_per_s": [4.0, 5.0, 6.0]}
    e_x = np.array([0.1, -0.2, 0.3])
    v = np.array([0.05, 0.1, -0.1])
    a = np.array([1.0, 2.0, 3.0]) * e_x + np.array([4.0, 5.0, 6.0]) * (0.0 - v)
    f_d = M * (a + np.array([0.0, 0.0, G]))
    sp = position_law(gains).update(state(velocity_world=v), Ref(position_m=tuple(e_x + [0.0, 0.0, 5.0])))
    assert np.allclose(rotation(sp.quaternion_wxyz)[:, 2], f_d / np.linalg.norm(f_d), atol=1e-12)
    assert sp.thrust_n == pytest.approx(f_d[2], rel=1e-12)


def test_reference_velocity_and_acceleration_are_fed_forward():
    # No position error; v_ref = (1, 0, 0) at rest and a_ref = (0, 2, 0): a = (k_v·1, 2, 0) = (8, 2, 0).
    sp = position_law().update(state(), Ref(velocity_mps=(1.0, 0.0, 0.0), acceleration_mps2=(0.0, 2.0, 0.0)))
    f_d = M * np.array([8.0, 2.0, G])
    assert np.allclose(rotation(sp.quaternion_wxyz)[:, 2], f_d / np.linalg.norm(f_d), atol=1e-12)


def test_the_yaw_setpoint_is_the_heading_of_r_d():
    psi = 0.7
    law = position_law(yaw_mode="track")
    level = law.update(state(), Ref(yaw_rad=psi))
    assert np.allclose(rotation(level.quaternion_wxyz), rz(psi), atol=1e-12)
    # Tilting along the heading: R_d = Rz(ψ) Ry(θ), so its Z-Y-X yaw is ψ exactly.
    theta = math.atan2(12.0, G)
    along = law.update(state(), Ref(position_m=(0.5 * math.cos(psi), 0.5 * math.sin(psi), 5.0), yaw_rad=psi))
    r_d = rotation(along.quaternion_wxyz)
    assert np.allclose(r_d, rz(psi) @ ry(theta), atol=1e-12)
    assert zyx_yaw(r_d) == pytest.approx(psi, abs=1e-12)
    # Any tilt: Lee's b2d is orthogonal to b1d = (cos ψ, sin ψ, 0) (eq. 13), b1 lies in the
    # plane of b1d and b3d with a positive component along b1d.
    skew = law.update(state(), Ref(position_m=(0.3, -0.4, 5.2), yaw_rad=psi))
    r_d = rotation(skew.quaternion_wxyz)
    b1d = np.array([math.cos(psi), math.sin(psi), 0.0])
    assert r_d[:, 1] @ b1d == pytest.approx(0.0, abs=1e-12)
    assert r_d[:, 0] @ b1d > 0.0
    assert np.linalg.det(np.column_stack([r_d[:, 0], b1d, r_d[:, 2]])) == pytest.approx(0.0, abs=1e-12)


def test_yaw_hold_keeps_the_first_heading():
    law = position_law(yaw_mode="hold")
    first = law.update(state(q=q_axis(2, 0.4)), Ref(yaw_rad=1.0))
    assert np.allclose(rotation(first.quaternion_wxyz), rz(0.4), atol=1e-12)
    later = law.update(state(q=q_axis(2, 0.9)), Ref(yaw_rad=1.2))
    assert np.allclose(rotation(later.quaternion_wxyz), rz(0.4), atol=1e-12)


@pytest.mark.parametrize("a_z", [0.0, 2.0])
def test_the_tilt_of_f_d_is_bounded_keeping_its_direction_and_the_vertical_part(a_z):
    tilt = 0.3
    a_h = np.array([6.0, -8.0])                   # unbounded: tilt atan(10 / (g + a_z)) ≈ 0.8 rad
    law = position_law(UNIT_GAINS, max_tilt_rad=tilt)
    sp = law.update(state(), Ref(position_m=(a_h[0], a_h[1], 5.0 + a_z)))
    b3 = rotation(sp.quaternion_wxyz)[:, 2]
    assert math.acos(b3[2]) == pytest.approx(tilt, rel=1e-12)
    assert math.atan2(b3[1], b3[0]) == pytest.approx(math.atan2(-8.0, 6.0), rel=1e-12)
    assert sp.thrust_n == pytest.approx(M * (G + a_z), rel=1e-12)      # level: vertical part of F_d kept


def test_a_tilt_below_the_bound_is_left_alone():
    sp = position_law(UNIT_GAINS, max_tilt_rad=0.3).update(state(), Ref(position_m=(0.2 * G, 0.0, 5.0)))
    assert math.acos(rotation(sp.quaternion_wxyz)[2, 2]) == pytest.approx(math.atan(0.2), rel=1e-12)


def test_the_cascades_acceleration_bounds_apply():
    law = position_law(UNIT_GAINS, max_accel_xy_mps2=2.0, max_accel_z_mps2=3.0)
    sp = law.update(state(), Ref(position_m=(6.0, -8.0, 15.0)))          # a = (6, −8, 10)
    b3 = rotation(sp.quaternion_wxyz)[:, 2]
    # |a_h| scaled to 2 along (6, −8); a_z clipped to 3.
    expected = np.array([1.2, -1.6, G + 3.0]) / math.hypot(2.0, G + 3.0)
    assert np.allclose(b3, expected, atol=1e-12)
    assert sp.thrust_n == pytest.approx(M * (G + 3.0), rel=1e-12)


@pytest.mark.parametrize("a_z, fraction", [(50.0, 0.9), (-9.81, 0.05), (-30.0, 0.05)])
def test_thrust_clipped_into_its_fractions_of_the_maximum_thrust(a_z, fraction):
    law = position_law(UNIT_GAINS, thrust_min_fraction=0.05, thrust_max_fraction=0.9)
    sp = law.update(state(), Ref(position_m=(0.0, 0.0, 5.0 + a_z)))
    assert sp.thrust_n == pytest.approx(fraction * F_MAX, rel=1e-12)
    # Still a level attitude when the commanded vertical force is zero or downward.
    assert np.allclose(rotation(sp.quaternion_wxyz), np.eye(3), atol=1e-12)


def test_a_downward_command_keeps_f_d_in_the_upper_hemisphere():
    # a_z = −30 with a horizontal demand: the vertical specific force is kept at 5 % of g and the
    # tilt bound measured against it, so b3d points up and stays within max_tilt_rad.
    sp = position_law(UNIT_GAINS, max_tilt_rad=0.5).update(state(), Ref(position_m=(5.0, 0.0, -25.0)))
    b3 = rotation(sp.quaternion_wxyz)[:, 2]
    assert b3[2] > 0.0
    assert math.acos(b3[2]) == pytest.approx(0.5, rel=1e-12)


def test_apply_config_takes_new_gains_and_limits():
    law = position_law()
    law.apply_config(PositionLoopConfig.from_params({**OPEN, "thrust_max_fraction": 0.5}),
                     Se3PositionGains.from_params({"se3.kx_per_s2": [0.0, 0.0, 100.0]}))
    assert law.update(state(), Ref(position_m=(0.0, 0.0, 6.0))).thrust_n == pytest.approx(0.5 * F_MAX, rel=1e-12)
    law.reset()                                   # no integrators: nothing changes
    assert law.update(state(), Ref()).thrust_n == pytest.approx(M * G, rel=1e-12)


# ----------------------------------------------------------------------------- attitude law
@pytest.mark.parametrize("axis, r", [(0, rx), (1, ry), (2, rz)])
def test_e_r_of_a_rotation_about_one_axis_is_its_sine(axis, r):
    a = 0.3
    expected = [0.0, 0.0, 0.0]
    expected[axis] = math.sin(a)                  # R = R_axis(a), R_d = I: ½ (R − Rᵀ)^∨ = sin a · e_axis
    assert np.allclose(attitude_error(np.eye(3), r(a)), expected, atol=1e-15)


def test_e_r_is_the_error_in_the_body_frame_and_matches_its_definition():
    r_d = rz(0.4) @ ry(-0.2)
    assert np.allclose(attitude_error(r_d, r_d @ rx(0.25)), (math.sin(0.25), 0.0, 0.0), atol=1e-15)
    r = rz(-1.0) @ rx(0.7) @ ry(0.3)
    s = r_d.T @ r - r.T @ r_d
    assert np.allclose(attitude_error(r_d, r), 0.5 * np.array([s[2, 1], s[0, 2], s[1, 0]]), atol=1e-15)


@pytest.mark.parametrize("yaw_d", [0.0, 0.4])
def test_torque_is_j_times_minus_kr_er_minus_kw_omega_plus_the_gyroscopic_term(yaw_d):
    a = 0.05
    omega = np.array([0.3, -0.2, 0.1])
    q_d = q_axis(2, yaw_d)
    q = qmul(q_d, q_axis(0, a))                   # R = R_d Rx(a): e_R = (sin a, 0, 0)
    kr, kw = np.array([300.0, 300.0, 24.0]), np.array([30.0, 30.0, 8.0])
    e_r = np.array([math.sin(a), 0.0, 0.0])
    expected = J * (-kr * e_r - kw * omega) + np.cross(omega, J * omega)
    law = attitude_law()
    speeds = law.update(state(q=q, rates=omega), AttitudeSetpoint(q_d, M * G))
    assert not law.saturated
    wrench = MIXER.wrench(speeds)
    assert wrench[0] == pytest.approx(M * G, rel=1e-9)
    assert np.allclose(wrench[1:], expected, rtol=1e-9, atol=1e-12)


def test_the_angular_acceleration_is_bounded_per_axis():
    omega = np.array([0.0, 0.0, 0.5])
    law = attitude_law(max_angular_accel_radps2=5.0)
    speeds = law.update(state(q=q_axis(0, 0.5), rates=omega), AttitudeSetpoint((1.0, 0.0, 0.0, 0.0), M * G))
    # Roll: −300 sin 0.5 ≈ −144 rad/s² clipped to −5; yaw: −8 · 0.5 = −4 within the bound; Ω × JΩ = 0.
    assert np.allclose(MIXER.wrench(speeds)[1:], J * np.array([-5.0, 0.0, -4.0]), rtol=1e-9, atol=1e-12)


def test_with_zero_gains_only_the_gyroscopic_term_remains():
    omega = np.array([2.0, -1.0, 0.5])
    law = attitude_law({"se3.kr_per_s2": [0.0, 0.0, 0.0], "se3.kw_per_s": [0.0, 0.0, 0.0]})
    speeds = law.update(state(q=q_axis(1, 0.3), rates=omega), AttitudeSetpoint((1.0, 0.0, 0.0, 0.0), M * G))
    jx, jy, jz = J
    wx, wy, wz = omega
    by_hand = (wy * jz * wz - wz * jy * wy, wz * jx * wx - wx * jz * wz, wx * jy * wy - wy * jx * wx)
    assert np.allclose(MIXER.wrench(speeds)[1:], by_hand, rtol=1e-9, atol=1e-12)


def test_quaternion_and_matrix_conversions_agree_with_the_hand_matrix_in_every_branch():
    # Near the identity and near a half turn about x, y, z: the four branches of Shepperd's method.
    for q in [qmul(q_axis(2, 0.3), q_axis(0, 0.2)), q_axis(0, 3.0), q_axis(1, 3.0), q_axis(2, 3.0),
              qmul(q_axis(0, 3.1), q_axis(1, 0.2)), (0.0, 0.0, 0.0, 1.0)]:
        assert np.allclose(quaternion_to_matrix(q), rotation(q), atol=1e-15)
        back = matrix_to_quaternion(rotation(q))
        assert back[0] >= 0.0
        assert np.allclose(back, q, atol=1e-12) or np.allclose(back, [-c for c in q], atol=1e-12)
    assert quaternion_to_matrix((0.0, 0.0, 0.0, 0.0)) == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert np.allclose(quaternion_to_matrix((2.0, 0.0, 0.0, 0.0)), np.eye(3), atol=1e-15)  # normalised


# ----------------------------------------------------------------------------- any finite input
finite = st.floats(min_value=-1.0e4, max_value=1.0e4, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)
quat = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 4).filter(lambda q: sum(c * c for c in q) > 1e-6)


@settings(max_examples=300, deadline=None)
@given(p=vec3, q=quat, v=vec3, w=vec3, p_ref=vec3, v_ref=vec3, a_ref=vec3, yaw=finite,
       yaw_mode=st.sampled_from(["hold", "track"]), tilt=st.floats(0.01, 1.5))
def test_any_finite_input_gives_bounded_rotor_commands_and_a_unit_quaternion(p, q, v, w, p_ref, v_ref, a_ref,
                                                                            yaw, yaw_mode, tilt):
    n = math.sqrt(sum(c * c for c in q))
    est = StateEstimate(0.0, p, tuple(c / n for c in q), v, w)
    pos = build_position_law(PositionLoopConfig.from_params({"law": "se3", "yaw_mode": yaw_mode, "max_tilt_rad": tilt}),
                             AF, 0.02)
    att = build_attitude_law(AttitudeLoopConfig.from_params({"law": "se3"}), AF, 0.004)
    sp = pos.update(est, Ref(p_ref, v_ref, a_ref, yaw))
    assert all(math.isfinite(c) for c in sp.quaternion_wxyz) and math.isfinite(sp.thrust_n)
    assert sum(c * c for c in sp.quaternion_wxyz) == pytest.approx(1.0, abs=1e-12)
    assert 0.05 * F_MAX * (1 - 1e-12) <= sp.thrust_n <= 0.9 * F_MAX * (1 + 1e-12)
    assert math.acos(min(1.0, rotation(sp.quaternion_wxyz)[2, 2])) <= tilt + 1e-9
    cmd = att.update(est, sp)
    assert len(cmd) == 4 and all(math.isfinite(c) and 0.0 <= c <= W_MAX for c in cmd)


# ----------------------------------------------------------------------------- closed loop
def reference(t: float, yaw: float) -> Ref:
    """Quintic climb 0 → 1 m in 2 s, hover to 4 s, then a circle of radius 1 m (period 8 s)
    through the hover point, entered with a 2 s cosine ramp of its angular rate."""
    h, t_up = 1.0, 2.0
    if t < t_up:
        s = t / t_up
        return Ref((0.0, 0.0, h * (10 * s**3 - 15 * s**4 + 6 * s**5)),
                   (0.0, 0.0, h / t_up * (30 * s**2 - 60 * s**3 + 30 * s**4)),
                   (0.0, 0.0, h / t_up**2 * (60 * s - 180 * s**2 + 120 * s**3)), yaw)
    if t < 4.0:
        return Ref((0.0, 0.0, h), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw)
    r, w0, t_r, s = 1.0, 2.0 * math.pi / 8.0, 2.0, t - 4.0
    if s < t_r:
        phi = w0 / 2 * (s - t_r / math.pi * math.sin(math.pi * s / t_r))
        dphi = w0 / 2 * (1 - math.cos(math.pi * s / t_r))
        ddphi = w0 * math.pi / (2 * t_r) * math.sin(math.pi * s / t_r)
    else:
        phi, dphi, ddphi = w0 * t_r / 2 + w0 * (s - t_r), w0, 0.0
    c, sn = math.cos(phi), math.sin(phi)
    return Ref((r * c - r, r * sn, h), (-r * dphi * sn, r * dphi * c, 0.0),
               (-r * ddphi * sn - r * dphi**2 * c, r * ddphi * c - r * dphi**2 * sn, 0.0), yaw)


def test_closed_loop_take_off_hover_and_circle_with_both_se3_laws():
    """Measured (seed 0, drag on, default gains and limits, yaw setpoint 0.2 rad from the ground):
    position error ≤ 5.6 mm in the climb and hover, 0.008 mm at the end of the hover, ≤ 5.0 mm on
    the ramp and circle (rms 1.2 mm after the ramp), yaw error ≤ 2.3 mrad on the circle, tilt
    ≤ 0.069 rad; the bounds below leave about 3x margin (1 mm on the settled hover)."""
    yaw = 0.2                                      # within the yaw torque the rotors have at hover
    pos = build_position_law(PositionLoopConfig.from_params({"law": "se3", "yaw_mode": "track"}), AF, 0.02)
    att = build_attitude_law(AttitudeLoopConfig.from_params({"law": "se3"}), AF, 0.004)
    assert isinstance(pos.law, Se3PositionLaw) and isinstance(att.law, Se3AttitudeLaw)
    plant = QuadrotorPlant(AF, 1000.0, seed=0)
    log = []
    sp = None
    for k in range(int(round(14.0 / 0.004)) + 1):
        t = k * 0.004
        est = plant.estimate()
        ref = reference(t, yaw)
        if k % 5 == 0:                             # 50 Hz position, 250 Hz attitude
            sp = pos.update(est, ref)
        cmd = att.update(est, sp)
        r = rotation(est.quaternion_wxyz)
        log.append((t, math.dist(est.position_m, ref.position_m), abs(zyx_yaw(r) - yaw), math.acos(min(1.0, r[2, 2]))))
        plant.advance(cmd, 0.004)
    assert plant.airborne_once and not plant.on_ground

    def worst(lo, hi, i=1):
        return max(row[i] for row in log if lo <= row[0] < hi)

    assert worst(0.0, 4.0) < 0.015                # climb and hover
    assert worst(3.5, 4.0) < 0.001                # settled at the hover point
    assert worst(4.0, 14.0) < 0.015               # ramp onto the circle and 2.5 laps
    circle = [row[1] for row in log if row[0] >= 6.0]
    assert math.sqrt(sum(e * e for e in circle) / len(circle)) < 0.004
    assert worst(6.0, 14.0, 2) < 0.01             # heading held on the circle
    assert worst(0.0, 14.0, 3) < 0.2              # far from the tilt bound (0.6 rad)


# ----------------------------------------------------------------------------- configuration
def test_the_law_is_chosen_from_config_through_the_plug_in_registry():
    assert isinstance(build_position_law(PositionLoopConfig.from_params({}), AF, 0.02).law, PositionLoop)
    assert isinstance(build_attitude_law(AttitudeLoopConfig.from_params({}), AF, 0.004).law, AttitudeLoop)
    values = {"law": "se3", "se3.kx_per_s2": [1.0, 2.0, 3.0], "max_tilt_rad": 0.5}
    law = build_position_law(PositionLoopConfig.from_params(values), AF, 0.02, values)
    assert isinstance(law.law, Se3PositionLaw)
    assert law.gains == Se3PositionGains((1.0, 2.0, 3.0), (8.0, 8.0, 8.0))
    values = {"law": "se3", "se3.kr_per_s2": [1.0, 1.0, 1.0], "se3.kw_per_s": [2.0, 2.0, 2.0]}
    att = build_attitude_law(AttitudeLoopConfig.from_params(values), AF, 0.004, values)
    assert isinstance(att.law, Se3AttitudeLaw) and att.gains == Se3AttitudeGains((1.0, 1.0, 1.0), (2.0, 2.0, 2.0))


def test_se3_defaults_match_the_cascade_stiffness():
    pos, att = PositionLoopConfig.from_params({}), AttitudeLoopConfig.from_params({})
    g, a = Se3PositionGains.from_params({}), Se3AttitudeGains.from_params({})
    assert g.kx_per_s2 == tuple(p * v for p, v in zip(pos.position_kp, pos.velocity_kp))
    assert g.kv_per_s == pos.velocity_kp
    assert a.kr_per_s2 == tuple(p * r for p, r in zip(att.angle_kp, att.rate_kp))
    assert a.kw_per_s == att.rate_kp


@pytest.mark.parametrize("values, key", [
    ({"se3.kx_per_s2": [1.0, -1.0, 1.0]}, "se3.kx_per_s2[1]"),
    ({"se3.kv_per_s": [1.0, 1.0]}, "se3.kv_per_s"),
    ({"se3.kx": [1.0, 1.0, 1.0]}, "se3.kx"),                 # a typo in the section
    ({"se3.kr_per_s2": [1.0, 1.0, 1.0]}, "se3.kr_per_s2"),   # an attitude gain given to the position loop
])
def test_bad_law_parameters_are_refused_naming_the_key(values, key):
    with pytest.raises(ConfigError) as err:
        PositionLoopConfig.from_params(values)
        Se3PositionGains.from_params(values)
    assert err.value.key == key


def test_law_se3_with_a_scheduled_controller_is_refused_by_the_factory():
    config = PositionLoopConfig.from_params({"law": "se3"})
    for controller in ("fpid", "rfpid"):
        with pytest.raises(ConfigError) as err:
            build_position_law(config, AF, 0.02, controller=controller)
        assert str(err.value) == f"law: se3 has no scheduled gains; set controller: pid (got controller: {controller})"
    assert isinstance(build_position_law(config, AF, 0.02, controller="pid").law, Se3PositionLaw)
    # The cascade takes every controller.
    assert isinstance(build_position_law(PositionLoopConfig.from_params({}), AF, 0.02, controller="rfpid").law,
                      PositionLoop)


def test_law_se3_with_a_scheduled_controller_is_refused_by_the_nodes_validation():
    from rfpid_control.position_loop_node import _validate

    with pytest.raises(ConfigError, match=r"^law: se3 has no scheduled gains; set controller: pid"):
        _validate({"law": "se3", "controller": "fpid"})
    _validate({"law": "se3", "controller": "pid"})
    _validate({"law": "cascade", "controller": "fpid"})


def test_the_yaml_sections_are_valid_and_match_the_cascade_stiffness(config_dir):
    """controller.yaml's law and se3 sections: every key one the node declares, the law cascade
    by default, and the SE(3) gains the products of the cascade's own gains in the same file."""
    from rfpid_control import attitude_loop_node, position_loop_node

    doc = yaml.safe_load((config_dir / "controller.yaml").read_text())
    pos, att = doc["position_loop"]["ros__parameters"], doc["attitude_loop"]["ros__parameters"]
    for module, values in ((position_loop_node, pos), (attitude_loop_node, att)):
        parse_params(module.SPECS, values)                 # every key is one the node declares
        assert values["law"] == "cascade"
    assert pos["se3"]["kx_per_s2"] == [kp * kv for kp, kv in zip(pos["position_kp"], pos["velocity_kp"])]
    assert pos["se3"]["kv_per_s"] == pos["velocity_kp"]
    assert att["se3"]["kr_per_s2"] == [ka * kr for ka, kr in zip(att["angle_kp"], att["rate_kp"])]
    assert att["se3"]["kw_per_s"] == att["rate_kp"]
    shipped = ParameterSet(config_dir)
    assert shipped.build("position_loop", PositionLoopConfig.from_params).law == "cascade"
    assert shipped.build("attitude_loop", AttitudeLoopConfig.from_params).law == "cascade"


# ----------------------------------------------------------------------------- the nodes
@pytest.mark.graph
def test_position_loop_node_with_law_se3_and_fpid_exits_2_with_one_line(tmp_path):
    from ros_graph import nodes

    with nodes(tmp_path, ("position_loop", {"law": "se3", "controller": "fpid"})) as (group, probe):
        exit_ = group.wait_any(timeout_s=30.0)
    assert exit_ is not None and exit_.returncode == 2
    assert any("error: position_loop: law: se3 has no scheduled gains; set controller: pid" in line
               for line in exit_.tail), exit_.tail


@pytest.mark.graph
def test_se3_nodes_answer_as_the_core_laws_do_and_refuse_a_scheduled_controller(tmp_path, config_dir):
    from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from ros_graph import nodes
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    from rfpid_common.ros_interface import fill_odometry, fill_reference, odometry_estimate, reference_point, stamp_ns
    from rfpid_common.ros_node_support import RELIABLE

    est = state(position=(0.1, -0.2, 1.0), q=qmul(q_axis(2, 0.1), q_axis(0, 0.02)), velocity_world=(0.3, 0.0, -0.1),
                rates=(0.1, -0.05, 0.02))
    sample = Ref(position_m=(0.5, 0.2, 1.5), velocity_mps=(0.2, 0.1, 0.0), acceleration_mps2=(0.1, 0.0, 0.2))
    with nodes(tmp_path, ("position_loop", {"config_dir": str(config_dir), "law": "se3"}),
               ("attitude_loop", {"law": "se3"})) as (group, probe):
        got: dict = {}

        def keep(name, value):
            return lambda m: got.setdefault(name, {}).__setitem__(stamp_ns(m.header.stamp), value(m))

        subs = [probe.node.create_subscription(QuaternionStamped, "/attitude_setpoint",
                                               keep("att", lambda m: m.quaternion), RELIABLE),
                probe.node.create_subscription(Vector3Stamped, "/thrust_setpoint",
                                               keep("thrust", lambda m: m.vector.z), RELIABLE),
                probe.node.create_subscription(JointState, "/rotor_command",
                                               keep("cmd", lambda m: list(m.velocity)), RELIABLE)]
        pub_odom = probe.node.create_publisher(Odometry, "/odom", RELIABLE)
        pub_ref = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference", RELIABLE)
        probe.spin_until_matched((pub_odom, pub_ref), subs, 60.0, "both loops matched")
        # Both loops read odometry: wait for both readers (a first match is only one of them).
        probe.spin_until(lambda: pub_odom.get_subscription_count() >= 2, 60.0, "odometry matched by both loops")
        odom, ref = Odometry(), MultiDOFJointTrajectory()
        fill_odometry(odom, 0, est)
        fill_reference(ref, 0, sample, MultiDOFJointTrajectoryPoint, Transform, Twist)
        pub_ref.publish(ref)
        sent = [0.0]

        def answered() -> bool:
            # Re-send tick 0 as the plant does (every 0.5 s until answered): the attitude loop's reader
            # of the setpoints may match the position loop's writers after the first answer went out,
            # and a node answers a re-sent tick again.
            if time.monotonic() - sent[0] >= 0.5:
                pub_odom.publish(odom)
                sent[0] = time.monotonic()
            return 0 in got.get("cmd", {})
        probe.spin_until(answered, 20.0, "rotor command of tick 0")

        # The same numbers through the core laws, configured from the same files.
        params = ParameterSet(config_dir, overrides=[("test", {"position_loop": {"law": "se3"},
                                                               "attitude_loop": {"law": "se3"}})])
        pos = build_position_law(params.build("position_loop", PositionLoopConfig.from_params), AF, 0.02,
                                 params.node("position_loop"))
        att = build_attitude_law(params.build("attitude_loop", AttitudeLoopConfig.from_params), AF, 0.004,
                                 params.node("attitude_loop"))
        est_msg = odometry_estimate(odom, 0.0)
        sp = pos.update(est_msg, reference_point(ref))
        q = got["att"][0]
        assert (q.w, q.x, q.y, q.z) == sp.quaternion_wxyz and got["thrust"][0] == sp.thrust_n
        assert got["cmd"][0] == att.update(est_msg, sp)

        client = probe.node.create_client(SetParameters, "/position_loop/set_parameters")
        assert client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg()
            for name, value in (("controller", "fpid"), ("law", "cascade"), ("se3.kx_per_s2", [10.0, 10.0, 10.0]))]))
        probe.spin_until(future.done, 10.0, "SetParameters")
        results = future.result().results
        assert not results[0].successful
        assert results[0].reason.startswith("law: se3 has no scheduled gains; set controller: pid"), results[0].reason
        assert not results[1].successful and "law" in results[1].reason
        assert results[2].successful
        assert group.exited() == []
