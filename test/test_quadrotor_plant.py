"""Plant core (eq. 1-5): hover, free fall and ground, torque response, RK4 order."""

import math

import numpy as np
import pytest

from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.quadrotor_plant import QuadrotorPlant, euler_to_quaternion, quaternion_to_euler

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
    assert np.allclose(hover.specific_force_body([w] * 4), [0.0, 0.0, G], atol=1e-9)
    falling = QuadrotorPlant(p, 1000.0, initial_position_m=(0.0, 0.0, 5.0))
    falling.on_ground = False
    assert np.allclose(falling.specific_force_body([0.0] * 4), 0.0, atol=1e-12)
    resting = QuadrotorPlant(p, 1000.0)
    assert resting.on_ground and np.allclose(resting.specific_force_body([0.0] * 4), [0.0, 0.0, G])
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
