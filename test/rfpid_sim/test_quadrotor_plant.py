"""Plant core (eq. 1-5): hover, free fall and ground, torque response, RK4 order."""

import dataclasses
import math

import numpy as np
import pytest

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import euler_to_quaternion, quaternion_to_euler
from rfpid_sim.quadrotor_plant import QuadrotorPlant

G = 9.81


def no_drag_params(**over) -> QuadrotorParams:
    values = {"drag_coefficient_range": [0.0, 0.0]}
    values.update(over)
    return QuadrotorParams.from_params(values)


def test_hover_speed_balances_weight_and_holds_still():
    p = QuadrotorParams.from_params({})
    expected = math.sqrt(1.4 * G / (4 * 1.105e-5))
    assert expected == pytest.approx(557.4, abs=0.5)
    assert p.hover_rotor_speed_radps == pytest.approx(expected, rel=0.005)
    plant = QuadrotorPlant(p, 1000.0, seed=3, initial_position_m=(0.0, 0.0, 5.0))
    w = p.hover_rotor_speed_radps
    plant.set_state(rotor_speed_radps=[w] * 4)
    plant.on_ground = False
    plant.advance([w] * 4, 2.0)
    s = plant.state()
    assert np.allclose(s.position_m, [0.0, 0.0, 5.0], atol=1e-9)
    assert np.allclose(s.velocity_mps, 0.0, atol=1e-9)
    assert np.allclose(s.euler_rad, 0.0, atol=1e-12)


def test_rotors_stopped_falls_with_g_then_rests_on_ground():
    plant = QuadrotorPlant(no_drag_params(), 1000.0, initial_position_m=(0.0, 0.0, 2.0))
    plant.on_ground = False
    plant.advance([0.0] * 4, 0.3)
    s = plant.state()
    assert s.position_m[2] == pytest.approx(2.0 - 0.5 * G * 0.3 ** 2, abs=1e-9)
    assert s.velocity_mps[2] == pytest.approx(-G * 0.3, abs=1e-9)
    plant.advance([0.0] * 4, 1.0)
    s = plant.state()
    assert s.on_ground and s.position_m[2] == 0.0
    assert np.allclose(s.velocity_mps, 0.0)
    assert plant.touchdown_speed_mps == pytest.approx(math.sqrt(2 * G * 2.0), rel=0.01)
    plant.advance([0.0] * 4, 1.0)  # stays at rest
    assert plant.state().position_m[2] == 0.0 and plant.state().on_ground


def test_starts_at_rest_on_the_ground_rotors_stopped():
    plant = QuadrotorPlant(QuadrotorParams.from_params({}), 1000.0)
    plant.advance([0.0] * 4, 1.0)
    s = plant.state()
    assert s.on_ground and np.allclose(s.position_m, 0.0) and np.allclose(s.rotor_speed_radps, 0.0)


def test_accelerometer_reads_g_up_in_hover_and_at_rest_and_zero_in_free_fall():
    p = no_drag_params()
    w = p.hover_rotor_speed_radps
    hover = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 5.0))
    hover.set_state(rotor_speed_radps=[w] * 4)
    hover.on_ground = False
    assert np.allclose(hover.specific_force_body(), [0.0, 0.0, G], atol=1e-9)
    falling = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 5.0))
    falling.on_ground = False
    assert np.allclose(falling.specific_force_body(), 0.0, atol=1e-12)
    resting = QuadrotorPlant(p, 1000.0)
    assert resting.on_ground and np.allclose(resting.specific_force_body(), [0.0, 0.0, G])
    assert resting.rotor_speeds_radps == [0.0] * 4


def test_air_drag_opposes_velocity_quadratically():
    p = QuadrotorParams.from_params({"drag_coefficient_range": [0.07, 0.07]})
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 10.0))
    w = p.hover_rotor_speed_radps
    xdot = plant.derivative([0, 0, 10, 3.0, -4.0, 0, 1, 0, 0, 0, 0, 0, 0, w, w, w, w], [w] * 4, 0.07)
    # |v| = 5 m/s: drag = 0.07 * 25 N opposite to v.
    assert xdot[3] == pytest.approx(-0.07 * 5.0 * 3.0 / 1.4)
    assert xdot[4] == pytest.approx(-0.07 * 5.0 * -4.0 / 1.4)


def test_pure_roll_torque_gives_wx_dot_equal_tau_over_jxx():
    p = no_drag_params(rotor_inertia_kgm2=0.0)
    plant = QuadrotorPlant(p, 1000.0)
    w = p.hover_rotor_speed_radps
    d = 30.0
    rotors = [w + d, w - d, w - d, w + d]       # rotors 1, 4 (left) faster: +roll in FLU
    wrench = plant.mixer.wrench(rotors)
    assert abs(wrench[2]) < 1e-12 and abs(wrench[3]) < 1e-12
    tau_x = wrench[1]
    assert tau_x > 0
    xdot = plant.derivative([0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0] + rotors, rotors, 0.0)
    assert xdot[10] == pytest.approx(tau_x / 2.11e-2, rel=1e-12)
    assert xdot[11] == pytest.approx(0.0, abs=1e-12) and xdot[12] == pytest.approx(0.0, abs=1e-12)


def test_yaw_torque_sign_matches_spin_directions():
    """Rotors 1 and 3 spin counter-clockwise seen from above (Assume 5): speeding them up
    pushes the body clockwise, i.e. negative yaw torque about FLU +z."""
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0)
    w = p.hover_rotor_speed_radps
    fast_13 = plant.mixer.wrench([w + 20, w - 20, w + 20, w - 20])
    assert fast_13[3] < 0 and abs(fast_13[1]) < 1e-9 and abs(fast_13[2]) < 1e-9
    # And the body yaw rate responds with that sign.
    xdot = plant.derivative([0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, w + 20, w - 20, w + 20, w - 20],
                            [w + 20, w - 20, w + 20, w - 20], 0.0)
    assert xdot[12] < 0


def test_pitch_torque_sign_front_rotors_faster_pitches_nose_up():
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0)
    w = p.hover_rotor_speed_radps
    wrench = plant.mixer.wrench([w + 20, w + 20, w - 20, w - 20])  # rotors 1, 2 are in front
    # Nose up in FLU is negative rotation about +y (y points left).
    assert wrench[2] < 0


def test_rk4_fourth_order_convergence_on_smooth_manoeuvre():
    p = no_drag_params(drag_coefficient_range=[0.07, 0.07])  # smooth, constant drag
    w = p.hover_rotor_speed_radps
    cmd = [w + 40, w - 25, w + 10, w - 35]

    def final_state(rate):
        plant = QuadrotorPlant(p, rate, initial_position_m=(0.0, 0.0, 50.0))
        plant.on_ground = False
        plant.set_state(rotor_speed_radps=[w] * 4, velocity_mps=[1.0, 0.5, 0.0],
                        angular_velocity_radps=[0.3, -0.2, 0.1])
        plant.advance(cmd, 0.5)
        return np.array(plant.x)

    ref = final_state(6400.0)
    errs = [np.linalg.norm(final_state(r) - ref) for r in (100.0, 200.0, 400.0)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < o < 4.4 for o in orders), (errs, orders)


def test_euler_quaternion_round_trip():
    for angles in [(0.1, -0.2, 0.3), (-1.0, 0.5, 3.0), (0.0, 0.0, -3.1)]:
        assert np.allclose(quaternion_to_euler(*euler_to_quaternion(*angles)), angles)


def test_same_seed_same_drag_sequence_different_seed_different():
    from rfpid_sim.air_drag import DragSchedule
    a = DragSchedule((0.07, 0.075), 1.0, seed=5)
    b = DragSchedule((0.07, 0.075), 1.0, seed=5)
    c = DragSchedule((0.07, 0.075), 1.0, seed=6)
    ts = np.arange(0.0, 20.0, 0.37)
    seq_a = [a.coefficient(t) for t in ts]
    assert seq_a == [b.coefficient(t) for t in ts[::-1]][::-1]
    assert seq_a != [c.coefficient(t) for t in ts]
    assert all(0.07 <= k <= 0.075 for k in seq_a)
    assert len(set(seq_a)) > 10  # redrawn during the flight


# ------------------------------------------- rotational dynamics away from hover
# Expectations below are computed with numpy from the equations of the module
# docstring and docs/architecture.md ("Departures from the paper: Rigid-body
# equations"), not with the plant's code:
#     J ω̇ = τ − ω × (J ω) − ω × (J_r Ω_r e_z) − k_ω ⊙ |ω| ⊙ ω,   Ω_r = ϖ1 − ϖ2 + ϖ3 − ϖ4
#     q̇ = ½ q ⊗ (0, ω)   (ω in the body frame)

def bare_params(**over) -> QuadrotorParams:
    """No drag, no damping torque, no rotor inertia unless asked for."""
    values = {"drag_coefficient_range": [0.0, 0.0], "damping_torque_coefficients": [0.0, 0.0, 0.0],
              "rotor_inertia_kgm2": 0.0}
    values.update(over)
    return QuadrotorParams.from_params(values)


def airborne_state(q=(1.0, 0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), rotors=(0.0, 0.0, 0.0, 0.0)):
    return [0.0, 0.0, 50.0, 0.0, 0.0, 0.0, *q, *w, *rotors]


def hand_torque(p: QuadrotorParams, rotors):
    """Eq. (3) in FLU from the design document."""
    s1, s2, s3, s4 = (r * r for r in rotors)
    k = math.sqrt(2.0) / 2.0 * p.arm_length_m * p.thrust_coefficient
    return np.array([k * (s1 - s2 - s3 + s4), k * (-s1 - s2 + s3 + s4), p.torque_coefficient * (-s1 + s2 - s3 + s4)])


def qmul(a, b):
    aw, av = a[0], np.asarray(a[1:])
    bw, bv = b[0], np.asarray(b[1:])
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def axis_angle_quaternion(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])


def rodrigues(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize("w", [(1.5, -2.0, 0.0), (0.8, 1.1, -0.6)])
def test_euler_coupling_omega_cross_j_omega(w):
    j = np.array([0.01, 0.02, 0.04])
    plant = QuadrotorPlant(bare_params(inertia_kgm2=list(j)), 1000.0)
    xdot = plant.derivative(airborne_state(w=w), [0.0] * 4, 0.0)
    w = np.array(w)
    expected = -np.cross(w, j * w) / j
    assert np.allclose(xdot[10:13], expected, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(expected) > 0.5


def test_euler_coupling_hand_value():
    # ω = (1.5, −2, 0), J = diag(0.01, 0.02, 0.04): Jω = (0.015, −0.04, 0),
    # ω × Jω = (0, 0, 1.5·(−0.04) − (−2)·0.015) = (0, 0, −0.03), so ω̇_z = 0.03 / 0.04.
    plant = QuadrotorPlant(bare_params(inertia_kgm2=[0.01, 0.02, 0.04]), 1000.0)
    xdot = plant.derivative(airborne_state(w=(1.5, -2.0, 0.0)), [0.0] * 4, 0.0)
    assert xdot[10:13] == pytest.approx([0.0, 0.0, 0.75], abs=1e-12)


def test_rotor_gyroscopic_torque_alone():
    """Symmetric J (no ω × Jω) and ϖ = (a, b, a, b) (no roll or pitch torque, only
    τ_z = 2 c_M (b² − a²)): about x and y only the rotors' angular momentum
    h = J_r (ϖ1 − ϖ2 + ϖ3 − ϖ4) e_z acts, J ω̇ = τ − ω × h."""
    jr, j = 1.287e-4, 0.02
    p = bare_params(inertia_kgm2=[j, j, j], rotor_inertia_kgm2=jr)
    rotors = (600.0, 400.0, 600.0, 400.0)
    tau = hand_torque(p, rotors)
    assert np.allclose(tau[:2], 0.0, atol=1e-15)
    assert tau[2] == pytest.approx(2 * p.torque_coefficient * (400.0 ** 2 - 600.0 ** 2))
    plant = QuadrotorPlant(p, 1000.0)
    w = np.array([0.8, -0.5, 0.3])
    xdot = plant.derivative(airborne_state(w=w, rotors=rotors), list(rotors), 0.0)
    h = jr * (600.0 - 400.0 + 600.0 - 400.0)            # 1.287e-4 · 400 along +z
    expected = (tau - np.cross(w, [0.0, 0.0, h])) / j
    # By hand: −ω × h e_z = (−ω_y h, ω_x h, 0) = (0.5, 0.8, 0)·h.
    assert np.allclose(expected[:2], np.array([0.5, 0.8]) * h / j)
    assert np.allclose(xdot[10:13], expected, rtol=1e-12, atol=1e-15)
    assert abs(xdot[10]) > 1.0                           # not a negligible term here


def test_full_rotational_equation_at_nonzero_rates_with_every_torque():
    p = no_drag_params()                                  # Table 2: J, J_r, c_M, damping
    plant = QuadrotorPlant(p, 1000.0)
    rotors = np.array([580.0, 540.0, 600.0, 520.0])
    w = np.array([0.9, -1.3, 0.7])
    q = axis_angle_quaternion([0.3, -1.0, 0.4], 0.6)
    xdot = plant.derivative(airborne_state(q=q, w=w, rotors=rotors), list(rotors), 0.0)
    j = np.array(p.inertia_kgm2)
    h = np.array([0.0, 0.0, p.rotor_inertia_kgm2 * (rotors[0] - rotors[1] + rotors[2] - rotors[3])])
    k_w = np.array(p.damping_torque_coefficients)
    expected = (hand_torque(p, rotors) - np.cross(w, j * w) - np.cross(w, h) - k_w * np.abs(w) * w) / j
    assert np.allclose(xdot[10:13], expected, rtol=1e-12, atol=1e-14)


def test_quaternion_kinematics_constant_body_rate_closed_form():
    """With zero torque and symmetric J, ω stays constant; then q(T) = q0 ⊗ exp(ωT/2),
    exp(0, v) = (cos|v|, v̂ sin|v|). q0 and ω are not parallel, so the product order matters."""
    p = bare_params(inertia_kgm2=[0.02, 0.02, 0.02])
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 50.0))
    plant.on_ground = False
    q0 = axis_angle_quaternion([1.0, 2.0, -1.0], 0.9)
    w = np.array([0.7, -0.4, 1.1])
    plant.set_state(quaternion_wxyz=q0, angular_velocity_radps=w)
    T = 0.5
    plant.advance([0.0] * 4, T)
    half = w * T / 2
    exp_half = np.concatenate([[math.cos(np.linalg.norm(half))],
                               half / np.linalg.norm(half) * math.sin(np.linalg.norm(half))])
    expected = qmul(q0, exp_half)
    got = np.array(plant.x[6:10])
    assert np.allclose(plant.x[10:13], w, atol=1e-14)
    assert np.allclose(got, expected, atol=1e-10)
    # The other order (rates taken in the world frame) is far away.
    assert np.linalg.norm(qmul(exp_half, q0) - expected) > 0.05


def test_thrust_rotates_into_the_world_at_a_tilted_attitude():
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0)
    w = 650.0
    f = 4.0 * p.thrust_coefficient * w * w
    # Roll +30° about body x (FLU): body z tips towards world −y.
    q = axis_angle_quaternion([1.0, 0.0, 0.0], math.radians(30.0))
    xdot = plant.derivative(airborne_state(q=q, rotors=[w] * 4), [w] * 4, 0.0)
    assert xdot[3:6] == pytest.approx([0.0, -f / 1.4 * 0.5, f / 1.4 * math.sqrt(3) / 2 - G], abs=1e-12)
    # Pitch +20° about body y (left): body z tips towards world +x.
    q = axis_angle_quaternion([0.0, 1.0, 0.0], math.radians(20.0))
    xdot = plant.derivative(airborne_state(q=q, rotors=[w] * 4), [w] * 4, 0.0)
    s, c = math.sin(math.radians(20.0)), math.cos(math.radians(20.0))
    assert xdot[3:6] == pytest.approx([f / 1.4 * s, 0.0, f / 1.4 * c - G], abs=1e-12)
    # A general attitude: a = (f/m) R e_z − g e_z, R from Rodrigues' formula.
    axis, angle = [0.4, -0.7, 0.5], 1.1
    xdot = plant.derivative(airborne_state(q=axis_angle_quaternion(axis, angle), rotors=[w] * 4), [w] * 4, 0.0)
    expected = f / 1.4 * rodrigues(axis, angle)[:, 2] - np.array([0.0, 0.0, G])
    assert np.allclose(xdot[3:6], expected, atol=1e-12)


def test_lift_off_from_the_ground_when_thrust_exceeds_weight():
    p = no_drag_params()
    w = 1.2 * p.hover_rotor_speed_radps
    plant = QuadrotorPlant(p, 1000.0)
    assert plant.on_ground and not plant.airborne_once
    plant.set_state(rotor_speed_radps=[w] * 4)
    plant.advance([w] * 4, 0.5)
    a = 4.0 * p.thrust_coefficient * w * w / 1.4 - G        # = 0.44 g
    s = plant.state()
    assert not s.on_ground and plant.airborne_once
    assert s.position_m[2] == pytest.approx(0.5 * a * 0.5 ** 2, rel=1e-9)
    assert s.velocity_mps[2] == pytest.approx(a * 0.5, rel=1e-9)


def test_touchdown_rests_level_with_yaw_kept():
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 0.05))
    plant.on_ground = False
    plant.set_state(quaternion_wxyz=euler_to_quaternion(0.2, -0.1, 1.0), velocity_mps=[1.0, 0.0, -1.0])
    plant.advance([0.0] * 4, 0.2)
    s = plant.state()
    assert s.on_ground and s.position_m[2] == 0.0
    assert np.allclose(s.velocity_mps, 0.0) and np.allclose(s.angular_velocity_radps, 0.0)
    assert s.euler_rad == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)
    # Touch-down speed: v_z² = 1 + 2 g · 0.05, read at the first step below ground (1 ms steps).
    assert plant.touchdown_speed_mps == pytest.approx(math.sqrt(1.0 + 2 * G * 0.05), abs=G * 1e-3)


# ------------------------------------------------------------ construction, defaults, flags
# (expectations by hand from the module docstring; see also test_air_drag.py)

def test_default_physics_rate_is_1_khz_and_any_positive_finite_rate_is_accepted():
    p = QuadrotorParams.from_params({})
    plant = QuadrotorPlant(p)
    assert plant.dt_s == 0.001 and plant.t_s == 0.0 and plant.step_count == 0
    assert QuadrotorPlant(p, 0.5).dt_s == 2.0            # below 1 Hz is still a rate
    assert QuadrotorPlant(p, 4000.0).dt_s == 0.00025


@pytest.mark.parametrize("rate", [0.0, -100.0, math.inf, -math.inf, math.nan])
def test_a_rate_that_is_not_positive_and_finite_is_refused(rate):
    with pytest.raises(ValueError, match=r"physics_rate_hz must be positive and finite \(got "):
        QuadrotorPlant(QuadrotorParams.from_params({}), rate)


def test_default_seed_is_0_and_drag_is_drawn_from_its_disturbance_stream():
    """docs/architecture.md "Experiments" / rfpid_common.seed_streams: the plant's drag generator is
    default_rng of stream 0 (DISTURBANCE) of SeedSequence(seed), reduced to 63 bits. Written out."""
    from rfpid_common.seed_streams import DISTURBANCE, stream_seed

    def hand_first_draws(seed, n):
        child = np.random.SeedSequence(seed, spawn_key=(0,))
        rng = np.random.default_rng(int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)))
        return [float(rng.uniform(0.07, 0.075)) for _ in range(n)]

    assert DISTURBANCE == 0 and stream_seed(5, DISTURBANCE) == int(
        np.random.SeedSequence(5, spawn_key=(0,)).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    p = QuadrotorParams.from_params({})                   # Table 2 range [0.07, 0.075], redraw every 1 s
    expected = hand_first_draws(0, 3)
    for plant in (QuadrotorPlant(p), QuadrotorPlant(p, 1000.0, seed=0)):
        assert [plant.drag.coefficient(t) for t in (0.0, 1.0, 2.5)] == expected
    seven = QuadrotorPlant(p, 1000.0, seed=7)
    assert [seven.drag.coefficient(t) for t in (0.0, 1.0, 2.5)] == hand_first_draws(7, 3) != expected


def test_initial_flags_follow_the_initial_height():
    p = no_drag_params()
    ground = QuadrotorPlant(p)
    assert ground.on_ground is True and ground.airborne_once is False and ground.touchdown_speed_mps == 0.0
    assert ground.x == [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 7
    for z in (5.0, 0.5, 1e-6):
        up = QuadrotorPlant(p, initial_position_m=(1.0, -2.0, z))
        assert up.on_ground is False, z
        assert up.airborne_once is False and up.touchdown_speed_mps == 0.0
        assert up.x[0:3] == [1.0, -2.0, z]
    assert QuadrotorPlant(p, initial_position_m=(0.0, 0.0, -0.1)).on_ground is True


def test_advance_defaults_to_one_step_and_never_takes_fewer_than_one():
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 10.0))
    plant.advance([0.0] * 4)
    assert plant.step_count == 1 and plant.t_s == 0.001
    plant.advance([0.0] * 4, 0.0002)                     # shorter than a step: still one step
    assert plant.step_count == 2
    plant.advance([0.0] * 4, 0.001)                      # exactly one step
    assert plant.step_count == 3
    plant.advance([0.0] * 4, 0.0026)                     # rounded to whole steps
    assert plant.step_count == 6
    # Free fall from rest for 6 ms (RK4 is exact on a constant acceleration).
    assert plant.x[2] == pytest.approx(10.0 - 0.5 * G * 0.006 ** 2, abs=1e-12)


# ------------------------------------------------------------ derivative, term by term

def test_air_drag_also_acts_on_the_vertical_velocity():
    """−k_d ‖v‖ v / m on every axis: v = (1, 2, −2), ‖v‖ = 3, k_d = 0.07, rotors stopped, level."""
    p = QuadrotorParams.from_params({"drag_coefficient_range": [0.07, 0.07]})
    plant = QuadrotorPlant(p, 1000.0)
    xdot = plant.derivative([0, 0, 10, 1.0, 2.0, -2.0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.0] * 4, 0.07)
    k = 0.07 * 3.0 / 1.4
    assert xdot[3:6] == pytest.approx([-k * 1.0, -k * 2.0, -G + k * 2.0], rel=1e-12, abs=1e-15)
    # Falling at 4 m/s: drag 0.07 · 16 N up, the fall is slowed.
    xdot = plant.derivative([0, 0, 10, 0, 0, -4.0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.0] * 4, 0.07)
    assert xdot[5] == pytest.approx(-G + 0.07 * 16.0 / 1.4, rel=1e-12)


def test_each_rotor_lags_towards_its_own_command():
    """ϖ̇_i = (ϖ_cmd,i − ϖ_i) / T_m, T_m = 0.02 s, each rotor with its own command."""
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0)
    rotors = [100.0, 200.0, 300.0, 400.0]
    cmd = [500.0, 450.0, 350.0, 0.0]
    xdot = plant.derivative(airborne_state(rotors=rotors), cmd, 0.0)
    assert xdot[13:17] == pytest.approx([20000.0, 12500.0, 2500.0, -20000.0], rel=1e-12)


def test_each_step_renormalises_the_attitude_quaternion():
    """set_state takes any quaternion; with ω = 0 q does not move, and the step divides it by its
    norm: (1, 2, −2, 4) has norm 5."""
    plant = QuadrotorPlant(bare_params(), 1000.0, initial_position_m=(0.0, 0.0, 50.0))
    plant.set_state(quaternion_wxyz=(1.0, 2.0, -2.0, 4.0))
    plant.advance([0.0] * 4)
    assert plant.x[6:10] == pytest.approx([0.2, 0.4, -0.4, 0.8], abs=1e-15)


# ------------------------------------------------------------ ground contact, each branch

def test_contact_at_exactly_z_0_holds_a_vehicle_that_cannot_lift():
    """Without gravity (g = 0 is a valid parameter) a grounded vehicle sliding at 1 m/s stays at
    z = 0 exactly through the step. z = 0 is contact, and thrust 0 does not exceed the weight
    m·g = 0, so the vehicle is stopped, where the step began (the ground holds a resting vehicle:
    neither a wind's drag nor a push slides it)."""
    p = no_drag_params(gravity_mps2=0.0)
    plant = QuadrotorPlant(p, 1000.0)
    assert plant.on_ground
    plant.set_state(velocity_mps=[1.0, 0.0, 0.0])
    plant.advance([0.0] * 4)
    assert plant.x[2] == 0.0 and plant.on_ground is True
    assert plant.x[3:6] == [0.0, 0.0, 0.0]
    assert plant.x[0] == 0.0     # resting: friction holds it where the step began
    plant.advance([0.0] * 4, 0.01)
    assert plant.x[0] == 0.0 and plant.touchdown_speed_mps == 0.0


def test_resting_on_the_ground_stops_the_body_rates():
    """A grounded vehicle given body rates (rotors stopped, so no lift) rests again after one step:
    ω = 0, level, and the state keeps its 17 numbers."""
    plant = QuadrotorPlant(no_drag_params(), 1000.0)
    plant.set_state(angular_velocity_radps=[0.3, -0.2, 0.1])
    plant.advance([0.0] * 4)
    assert plant.on_ground is True and len(plant.x) == 17
    assert plant.x[10:13] == [0.0, 0.0, 0.0]
    assert plant.state().euler_rad[:2] == pytest.approx([0.0, 0.0], abs=1e-15)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_lift_off_is_flagged_at_the_first_step_above_the_ground(sign):
    """Rotors at 1.2 × hover from rest on the ground: a = 0.44 g up, after one 1 ms step
    z = a h²/2 > 0 and the vehicle is airborne. q and −q are the same attitude."""
    p = no_drag_params()
    w = 1.2 * p.hover_rotor_speed_radps
    plant = QuadrotorPlant(p, 1000.0)
    plant.set_state(quaternion_wxyz=(sign, 0.0, 0.0, 0.0), rotor_speed_radps=[w] * 4)
    assert plant.on_ground is True
    plant.advance([w] * 4)
    a = 4.0 * p.thrust_coefficient * w * w / 1.4 - G
    assert plant.x[2] == pytest.approx(0.5 * a * 0.001 ** 2, rel=1e-9)
    assert plant.x[5] == pytest.approx(a * 0.001, rel=1e-9)
    assert plant.on_ground is False and plant.airborne_once is True
    assert plant.state().on_ground is False


def tilted_sinking_plant(axis, tilt_deg, thrust_over_weight, z0=1e-4, sink_mps=0.5):
    """Just above the ground, tilted by ``tilt_deg`` about body ``axis``, sinking, rotors held at
    a total thrust of ``thrust_over_weight`` × m g; ω = 0 and equal rotors: no torque, the tilt holds."""
    p = no_drag_params()
    w = math.sqrt(thrust_over_weight * 1.4 * G / (4.0 * p.thrust_coefficient))
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, z0))
    q = axis_angle_quaternion(axis, math.radians(tilt_deg))
    plant.set_state(quaternion_wxyz=q, velocity_mps=[0.0, 0.0, -sink_mps], rotor_speed_radps=[w] * 4)
    return plant, w, q


@pytest.mark.parametrize("axis", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
def test_tilted_touchdown_rests_when_the_vertical_thrust_cannot_carry_the_weight(axis):
    """Thrust 1.15 m g tilted by 40°: its vertical part 1.15 cos 40° = 0.881 m g < m g, so at the
    first step below the ground the vehicle rests, level, even though the thrust exceeds the weight."""
    plant, w, _ = tilted_sinking_plant(axis, 40.0, 1.15)
    assert 1.15 * math.cos(math.radians(40.0)) < 1.0 < 1.15
    plant.advance([w] * 4)                                # 1e-4 m − 0.5 m/s · 1 ms < 0: contact
    assert plant.on_ground is True and plant.x[2] == 0.0
    assert plant.x[3:6] == [0.0, 0.0, 0.0] and plant.x[10:13] == [0.0, 0.0, 0.0]
    # Level, with the yaw of the tilted attitude kept: ψ = atan2(R21, R11) (0 for a pure roll or pitch).
    r = rodrigues(axis, math.radians(40.0))
    assert plant.state().euler_rad == pytest.approx([0.0, 0.0, math.atan2(r[1, 0], r[0, 0])], abs=1e-12)
    # Touch-down speed: 0.5 m/s plus the step's acceleration 9.81 (1.15 cos 40° − 1) for 1 ms.
    a = G * (1.15 * math.cos(math.radians(40.0)) - 1.0)
    assert plant.touchdown_speed_mps == pytest.approx(0.5 - a * 0.001, rel=1e-6)


@pytest.mark.parametrize("axis", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
def test_tilted_touchdown_with_enough_vertical_thrust_is_held_on_the_ground_plane_only(axis):
    """Thrust 1.4 m g tilted by 40°: vertical part 1.4 cos 40° = 1.072 m g > m g. The contact puts it
    on z = 0 and cancels the sink (v_z = 0), keeps the tilt and the horizontal motion, and leaves it
    in the air (not resting)."""
    plant, w, q = tilted_sinking_plant(axis, 40.0, 1.4)
    assert 1.4 * math.cos(math.radians(40.0)) > 1.0
    plant.advance([w] * 4)
    assert plant.x[2] == 0.0 and plant.x[5] == 0.0
    assert plant.on_ground is False and plant.state().on_ground is False
    assert np.allclose(plant.x[6:10], q, atol=1e-15)
    # Horizontal: a_h = (f/m) · (horizontal part of body z) for one step, from rest.
    f_over_m = 1.4 * G
    bz_world = rodrigues(axis, math.radians(40.0))[:, 2]
    assert plant.x[3:5] == pytest.approx(list(f_over_m * bz_world[:2] * 0.001), rel=1e-9)
    a = G * (1.4 * math.cos(math.radians(40.0)) - 1.0)
    assert plant.touchdown_speed_mps == pytest.approx(0.5 - a * 0.001, rel=1e-6)


def test_touchdown_speed_is_never_negative_when_the_vehicle_meets_the_ground_already_rising():
    """From 1 nm above the ground sinking at 1 cm/s under a 15 m/s² net upward acceleration: after one
    1 ms step z = 1e-9 − 1e-5 + 7.5e-6 < 0 but v_z = −0.01 + 0.015 = +0.005 m/s. It reaches z = 0
    rising, so no touch-down speed is recorded, and the upward speed is kept."""
    p = no_drag_params()
    w = math.sqrt(1.4 * (G + 15.0) / (4.0 * p.thrust_coefficient))
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 1e-9))
    plant.set_state(velocity_mps=[0.0, 0.0, -0.01], rotor_speed_radps=[w] * 4)
    plant.advance([w] * 4)
    assert plant.x[2] == 0.0
    assert plant.x[5] == pytest.approx(0.005, abs=1e-12)
    assert plant.touchdown_speed_mps == 0.0
    assert plant.on_ground is False


# ------------------------------------------------------------ views and set_state

def test_state_and_estimate_report_exactly_the_state_that_was_set():
    p = no_drag_params()
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 50.0))
    plant.advance([0.0] * 4, 0.003)
    q = axis_angle_quaternion([0.2, -0.5, 0.8], 0.7)
    plant.set_state(position_m=[1.0, 2.0, 3.0], velocity_mps=[4.0, 5.0, 6.0], quaternion_wxyz=q,
                    angular_velocity_radps=[0.7, 0.8, 0.9], rotor_speed_radps=[10.0, 20.0, 30.0, 40.0])
    s = plant.state()
    assert s.t_s == 0.003
    assert s.position_m.tolist() == [1.0, 2.0, 3.0]
    assert s.velocity_mps.tolist() == [4.0, 5.0, 6.0]
    assert s.quaternion_wxyz.tolist() == [float(c) for c in q]
    assert s.angular_velocity_radps.tolist() == [0.7, 0.8, 0.9]
    assert s.rotor_speed_radps.tolist() == [10.0, 20.0, 30.0, 40.0]
    assert s.on_ground is False
    # Z-Y-X Euler angles by hand from R = Rodrigues(axis, angle): φ = atan2(R32, R33),
    # θ = −asin(R31), ψ = atan2(R21, R11).
    r = rodrigues([0.2, -0.5, 0.8], 0.7)
    assert s.euler_rad == pytest.approx([math.atan2(r[2, 1], r[2, 2]), -math.asin(r[2, 0]),
                                         math.atan2(r[1, 0], r[0, 0])], abs=1e-12)
    e = plant.estimate()
    assert e.t_s == 0.003
    assert e.position_m == (1.0, 2.0, 3.0)
    assert e.quaternion_wxyz == tuple(float(c) for c in q)
    assert e.angular_velocity_radps == (0.7, 0.8, 0.9)
    assert e.velocity_body_mps == pytest.approx(list(r.T @ [4.0, 5.0, 6.0]), abs=1e-12)
    assert plant.rotor_speeds_radps == [10.0, 20.0, 30.0, 40.0]


def test_set_state_overwrites_only_the_parts_given():
    plant = QuadrotorPlant(bare_params(), 1000.0, initial_position_m=(0.0, 0.0, 50.0))
    plant.set_state(velocity_mps=[4.0, 5.0, 6.0])
    plant.set_state(rotor_speed_radps=[10.0, 20.0, 30.0, 40.0])
    plant.set_state(angular_velocity_radps=[0.7, 0.8, 0.9])
    plant.set_state(position_m=[1.0, 2.0, 3.0])
    plant.set_state(quaternion_wxyz=[0.0, 1.0, 0.0, 0.0])
    assert plant.x == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0, 1.0, 0.0, 0.0, 0.7, 0.8, 0.9, 10.0, 20.0, 30.0, 40.0]


def test_set_state_can_lift_a_grounded_vehicle_but_never_grounds_a_flying_one():
    p = no_drag_params()
    grounded = QuadrotorPlant(p, 1000.0)
    grounded.set_state(rotor_speed_radps=[100.0] * 4)
    assert grounded.on_ground is True                      # nothing moved
    grounded.set_state(position_m=[5.0, 5.0, 0.0])
    assert grounded.on_ground is True                      # moved along the ground: still on it
    grounded.set_state(position_m=[0.0, 0.0, 0.5])
    assert grounded.on_ground is False                     # put in the air
    flying = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 5.0))
    flying.set_state(position_m=[0.0, 0.0, 0.0])
    assert flying.on_ground is False                       # the next step's contact decides


def test_accelerometer_reads_thrust_over_mass_along_body_z_at_any_attitude():
    """In the air R(q)ᵀ (v̇ + g e_z) = R(q)ᵀ (f/m R(q) e_z − k_d ‖v‖ v / m) = (0, 0, f/m) − R(q)ᵀ k_d ‖v‖ v / m."""
    axis, angle = [0.4, -0.7, 0.5], 1.1
    r = rodrigues(axis, angle)
    q = axis_angle_quaternion(axis, angle)
    w = 650.0
    p = no_drag_params()
    f_over_m = 4.0 * p.thrust_coefficient * w * w / 1.4
    plant = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 20.0))
    plant.set_state(quaternion_wxyz=q, rotor_speed_radps=[w] * 4)
    assert plant.specific_force_body() == pytest.approx([0.0, 0.0, f_over_m], abs=1e-12)
    dragged = QuadrotorPlant(QuadrotorParams.from_params({"drag_coefficient_range": [0.07, 0.07]}), 1000.0,
                             initial_position_m=(0.0, 0.0, 20.0))
    v = np.array([3.0, -4.0, 1.0])
    dragged.set_state(quaternion_wxyz=q, velocity_mps=v, rotor_speed_radps=[w] * 4)
    expected = np.array([0.0, 0.0, f_over_m]) - r.T @ (0.07 * np.linalg.norm(v) * v / 1.4)
    assert dragged.specific_force_body() == pytest.approx(list(expected), abs=1e-12)


# ------------------------------------------------------------------ the kernels against the readable oracle
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from oracles.quadrotor_plant_reference import ReferencePlant  # noqa: E402

from rfpid_sim.flight_envelope import FlightEnvelope  # noqa: E402
from rfpid_sim.model_mismatch import ModelMismatch  # noqa: E402
from rfpid_sim.quadrotor_plant import BatchQuadrotorPlant  # noqa: E402
from rfpid_sim.wind import WindConfig  # noqa: E402

FINITE = st.floats(-1.0, 1.0, allow_nan=False)


def random_state(rng: np.random.Generator, w_hover: float, grounded: bool) -> list[float]:
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    if grounded:     # at or just below the ground, nearly level, slow rotors: the resting branch and its edge
        q = np.array([1.0, *rng.normal(0.0, 0.02, 3)])
        q /= np.linalg.norm(q)
    z = -abs(rng.normal(0.0, 1e-3)) if grounded else rng.uniform(0.1, 30.0)
    rotors = rng.uniform(0.0, 1.3 * w_hover, 4) if grounded else rng.uniform(0.3, 1.8, 4) * w_hover
    return [*rng.uniform(-5, 5, 2), z, *rng.normal(0.0, 3.0, 3), *q, *rng.normal(0.0, 4.0, 3), *rotors]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), drag=st.floats(0.0, 0.5), wind=st.tuples(FINITE, FINITE, FINITE))
def test_the_derivative_kernel_is_the_oracles_bit_for_bit(seed, drag, wind):
    """derivative_row (through QuadrotorPlant.derivative) against the readable eq. (1)–(5) on random
    states, commands, drag and wind, with a faulty rotor's effectiveness: 0.0 difference, since both
    compute the same + − × ÷ √ in the same order."""
    rng = np.random.default_rng(seed)
    p = QuadrotorParams.from_params({})
    mismatch = ModelMismatch(mass_factor=1.2, inertia_factor=0.9, fault_rotor=2, fault_thrust_fraction=0.6)
    plant, oracle = QuadrotorPlant(p, 1000.0, mismatch=mismatch), ReferencePlant(p, 1000.0, mismatch=mismatch)
    eff = mismatch.rotor_effectiveness(1.0)
    plant.rotor_effectiveness = oracle.rotor_effectiveness = eff
    plant.wind_mps = oracle.wind_mps = tuple(20.0 * c for c in wind)
    x = random_state(rng, p.hover_rotor_speed_radps, grounded=False)
    cmd = list(rng.uniform(0.0, p.rotor_speed_max_radps, 4))
    assert plant.derivative(x, cmd, drag) == oracle.derivative(x, cmd, drag)


@pytest.mark.parametrize("grounded", [False, True])
@pytest.mark.parametrize("case", ["calm", "windy", "fault", "short drag interval"])
def test_the_plant_kernels_fly_as_the_oracle_bit_for_bit(case, grounded):
    """QuadrotorPlant.advance (rk4_rows, ground_contact_rows, advance_rows) against the readable plant
    from 40 random states each, 25 ticks of random commands (some beyond [0, ϖ_max], some zero), in
    the air and at the ground (resting, lifting off, touching down): the state, on_ground,
    airborne_once and the touchdown speed agree exactly."""
    wind = WindConfig(steady_mps=(4.0, -2.0, 0.0), dryden_wind_at_6m_mps=15.4, dryden_airspeed_mps=5.0) \
        if case == "windy" else None
    mismatch = ModelMismatch(fault_rotor=3, fault_thrust_fraction=0.5, fault_start_s=0.05) if case == "fault" \
        else None
    over = {"drag_redraw_interval_s": 0.0105} if case == "short drag interval" else {}
    p = QuadrotorParams.from_params(over)
    w = p.hover_rotor_speed_radps
    rng = np.random.default_rng(hash((case, grounded)) % 2**32)
    for trial in range(40):
        plant = QuadrotorPlant(p, 1000.0, seed=trial, wind=wind, mismatch=mismatch)
        oracle = ReferencePlant(p, 1000.0, seed=trial, wind=wind, mismatch=mismatch)
        x = random_state(rng, w, grounded)
        for who in (plant, oracle):
            who.set_state(x[0:3], x[3:6], x[6:10], x[10:13], x[13:17])
            who.on_ground = grounded and trial % 2 == 0
        for k in range(25):
            cmd = list(rng.uniform(-0.2, 1.4, 4) * w) if k % 7 else [0.0] * 4
            plant.advance(cmd, 0.004)
            oracle.advance(cmd, 0.004)
            assert plant.x == oracle.x, (case, trial, k)
            assert (plant.on_ground, plant.airborne_once, plant.touchdown_speed_mps) == \
                (oracle.on_ground, oracle.airborne_once, oracle.touchdown_speed_mps)
            assert tuple(plant.wind_mps) == tuple(oracle.wind_mps)


def test_a_batch_row_is_the_one_vehicle_plant_bit_for_bit():
    """BatchQuadrotorPlant with 5 rows (different seeds, one with a fault, one windy) against five
    QuadrotorPlants: the same kernels, so every row equals its plant exactly, through take-off, the
    air and a landing."""
    p = QuadrotorParams.from_params({})
    w = p.hover_rotor_speed_radps
    winds = [WindConfig()] * 4 + [WindConfig(steady_mps=(3.0, 0.0, 0.0))]
    faults = [ModelMismatch()] * 3 + [ModelMismatch(fault_rotor=1, fault_thrust_fraction=0.7, fault_start_s=0.5)] \
        + [ModelMismatch()]
    batch = BatchQuadrotorPlant([p] * 5, 1000.0, range(5), winds, faults)
    single = [QuadrotorPlant(p, 1000.0, seed=i, wind=winds[i], mismatch=faults[i]) for i in range(5)]
    rng = np.random.default_rng(7)
    for k in range(400):
        cmd = rng.uniform(0.95, 1.15, (5, 4)) * w if k < 300 else np.full((5, 4), 0.8 * w)
        batch.advance(cmd, 4)
        for i, plant in enumerate(single):
            plant.advance(cmd[i], 0.004)
            assert batch.x[i].tolist() == plant.x
            assert bool(batch.on_ground[i]) == plant.on_ground


# ------------------------------------------------------------------ the batch plant's own bookkeeping
def calm_batch(n: int = 1, params: QuadrotorParams | None = None, **kw) -> BatchQuadrotorPlant:
    p = params or QuadrotorParams.from_params({})
    return BatchQuadrotorPlant([p] * n, kw.pop("rate", 1000.0), range(n), kw.pop("winds", [WindConfig()] * n),
                               kw.pop("mismatches", [ModelMismatch()] * n))


@pytest.mark.parametrize("rate", [0.0, -100.0, math.inf, -math.inf, math.nan])
def test_the_batch_plant_refuses_a_rate_that_is_not_positive_and_finite(rate):
    with pytest.raises(ValueError, match=r"physics_rate_hz must be positive and finite \(got "):
        calm_batch(rate=rate)


def test_the_batch_plant_accepts_any_positive_finite_rate_and_refuses_lists_of_other_lengths():
    assert calm_batch(rate=0.5).dt_s == 2.0
    p = QuadrotorParams.from_params({})
    with pytest.raises(ValueError, match=r"^BatchQuadrotorPlant: 2 airframes, 1 seeds, 2 winds, 2 mismatches$"):
        BatchQuadrotorPlant([p, p], 1000.0, [0], [WindConfig()] * 2, [ModelMismatch()] * 2)
    with pytest.raises(ValueError, match=r"^violations: 1 envelopes for 2 vehicles$"):
        calm_batch(2).violations([FlightEnvelope.from_params({})])


AIRBORNE = [0.0, 0.0, 10.0, 8.0, -3.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # p, v, q, ω (rotors added)


def fly_against_the_oracle(batch: BatchQuadrotorPlant, oracles: list, holds: int, steps: int, cmd: np.ndarray,
                           start=AIRBORNE):
    """Put every row and its ReferencePlant in the air at ``start`` with rotors at ``cmd`` and fly
    ``holds`` holds of ``steps`` physics steps each; each row must equal its oracle to the last bit
    after every hold."""
    for i, oracle in enumerate(oracles):
        x = [*start, *cmd[i]]
        batch.x[i] = x
        batch.on_ground[i] = False
        oracle.set_state(x[0:3], x[3:6], x[6:10], x[10:13], x[13:17])
        oracle.on_ground = False
    for k in range(holds):
        batch.advance(cmd, steps)
        for i, oracle in enumerate(oracles):
            oracle.advance(list(cmd[i]), steps * oracle.dt_s)
            assert batch.x[i].tolist() == oracle.x, (i, k)
            assert batch.touchdown_speed_mps[i] == oracle.touchdown_speed_mps
            assert bool(batch.on_ground[i]) == oracle.on_ground
        assert batch.step_count == (k + 1) * steps


def test_holds_across_drag_redraws_fly_each_step_with_its_own_draw():
    """Calm vehicles held 4 steps at a time, their drag (k_d in [0.05, 0.5]) redrawn every 10.5 ms,
    so a hold sometimes ends on a new draw (steps 8-11: the draw changes at its last step), and
    past the 8 draws made at a time: each is the readable plant to the last bit. The second
    vehicle's drag is redrawn every 4 ms, on its own clock; the third's every 0.1 ms, 10 draws
    per physics step (more than the 8 drawn at a time)."""
    p = QuadrotorParams.from_params({"drag_redraw_interval_s": 0.0105, "drag_coefficient_range": [0.05, 0.5]})
    frames = [p] + [dataclasses.replace(p, drag_redraw_interval_s=t) for t in (0.004, 1e-4)]
    batch = BatchQuadrotorPlant(frames, 1000.0, [0, 1, 2], [WindConfig()] * 3, [ModelMismatch()] * 3)
    oracles = [ReferencePlant(a, 1000.0, seed=i) for i, a in enumerate(frames)]
    w = p.hover_rotor_speed_radps
    fly_against_the_oracle(batch, oracles, 60, 4, np.full((3, 4), w))


def test_a_fault_starting_at_the_last_step_of_a_hold_acts_from_that_step():
    """Rotor 2 loses half its thrust at 7 ms, the last step of the hold of steps 4-7."""
    p = QuadrotorParams.from_params({})
    fault = ModelMismatch(fault_rotor=2, fault_thrust_fraction=0.5, fault_start_s=0.007)
    batch = calm_batch(1, p, mismatches=[fault])
    w = p.hover_rotor_speed_radps
    fly_against_the_oracle(batch, [ReferencePlant(p, 1000.0, seed=0, mismatch=fault)], 5, 4, np.full((1, 4), w))


def test_a_touchdown_within_a_hold_keeps_its_speed():
    """A calm vehicle 5 cm up, sinking at 1 m/s with its rotors stopped, lands within its first hold."""
    p = QuadrotorParams.from_params({})
    batch = calm_batch(1, p)
    start = [0.0, 0.0, 0.05, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    fly_against_the_oracle(batch, [ReferencePlant(p, 1000.0, seed=0)], 3, 100, np.zeros((1, 4)), start)
    assert batch.on_ground[0] and batch.touchdown_speed_mps[0] > 1.0


def test_a_batch_advance_defaults_to_one_step_and_never_takes_fewer_than_one():
    batch = calm_batch(1)
    batch.advance(np.zeros((1, 4)))
    assert batch.step_count == 1
    batch.advance(np.zeros((1, 4)), 1)
    assert batch.step_count == 2
    batch.advance(np.zeros((1, 4)), 0)
    assert batch.step_count == 3


def test_take_keeps_the_true_airframes_and_a_fault_still_to_come():
    """After take() the kept vehicle has its own true airframe (mass × 1.3) and its rotor-2 fault,
    due at 20 ms, still starts then."""
    p = QuadrotorParams.from_params({})
    faulty = ModelMismatch(mass_factor=1.3, fault_rotor=2, fault_thrust_fraction=0.5, fault_start_s=0.02)
    batch = calm_batch(2, p, mismatches=[ModelMismatch(), faulty])
    batch.take(np.array([1]))
    assert batch.n == 1 and [a.mass_kg for a in batch.airframes] == [pytest.approx(1.4 * 1.3, rel=1e-15)]
    batch.advance(np.zeros((1, 4)), 10)
    assert batch.rotor_effectiveness.tolist() == [[1.0, 1.0, 1.0, 1.0]]
    batch.advance(np.zeros((1, 4)), 10)
    assert batch.rotor_effectiveness.tolist() == [[1.0, 0.5, 1.0, 1.0]]


def test_the_batch_wind_before_the_first_step_is_the_wind_at_t_0():
    """A gust from 0.5 s to 1.5 s (4 m/s peak at 1 s) does not blow yet at t = 0."""
    gust = WindConfig(gust_start_s=(0.5,), gust_length_s=(1.0,), gust_amplitude_mps=(4.0,), gust_azimuth_rad=(0.0,))
    assert calm_batch(1, winds=[gust]).wind_mps.tolist() == [[0.0, 0.0, 0.0]]


def test_the_batch_plants_ground_flags_select_the_grounded_vehicles():
    """on_ground is a boolean mask over the rows: vehicle 1 lifts off at full throttle, 0 stays."""
    batch = calm_batch(2)
    top = QuadrotorParams.from_params({}).rotor_speed_max_radps
    batch.advance(np.array([[0.0] * 4, [top] * 4]), 200)
    assert batch.x[batch.on_ground, 2].tolist() == [0.0]
    assert batch.x[~batch.on_ground, 2][0] > 0.0
    assert batch.x[batch.airborne_once, 2].tolist() == batch.x[~batch.on_ground, 2].tolist()
