"""The vehicle the controllers do not know (rfpid_sim.model_mismatch) as the plant flies it.

Expected values are worked out by hand from the rigid-body equations and from the rotor layout of
the rotor_mixing docstring (rotor 1 front-left at 45° on an arm r, counter-clockwise seen from
above, so its thrust F at (r/√2, r/√2, 0) in FLU gives the torque (r/√2 F, −r/√2 F, 0) and its
reaction torque is −c_M ϖ² about +z), never with the plant's mixer.
"""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.parameter_spec import ConfigError
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.quadrotor_plant import QuadrotorPlant

G = 9.81
M = 1.4
C_T, C_M, R = 1.105e-5, 1.779e-7, 0.225
J = (2.11e-2, 2.19e-2, 3.66e-2)
T_M = 0.02


def no_drag() -> QuadrotorParams:
    return QuadrotorParams.from_params({"drag_coefficient_range": [0.0, 0.0]})


def airborne(plant: QuadrotorPlant, rotor_radps: float) -> None:
    plant.set_state(position_m=[0.0, 0.0, 50.0], rotor_speed_radps=[rotor_radps] * 4)
    plant.on_ground = False


def level_at_rest(x):
    """The plant's state with attitude level and no rates (position, velocity and rotors kept)."""
    return list(x[0:6]) + [1.0, 0.0, 0.0, 0.0] + [0.0, 0.0, 0.0] + list(x[13:17])


# ------------------------------------------------------------------ the rotor fault
W = 600.0                              # every rotor [rad/s]: c_T ϖ² = 3.978 N per rotor
FRACTION = 0.8
START = 0.5


def fault_plant() -> QuadrotorPlant:
    plant = QuadrotorPlant(no_drag(), 1000.0, seed=1,
                           mismatch=ModelMismatch(fault_rotor=1, fault_thrust_fraction=FRACTION, fault_start_s=START))
    airborne(plant, W)
    return plant


def hand_fault_response():
    """(vertical acceleration, (α_x, α_y, α_z)) with rotor 1 at 0.8: the balanced healthy torques
    less 0.2 of rotor 1's share."""
    missing = (1.0 - FRACTION) * C_T * W ** 2                     # 0.7956 N
    arm = R / math.sqrt(2.0)                                      # 0.1591 m to each body axis
    tau = (-arm * missing, +arm * missing, +(1.0 - FRACTION) * C_M * W ** 2)
    az = (3.0 + FRACTION) * C_T * W ** 2 / M - G                  # 0.9875 m/s²
    return az, tuple(t / j for t, j in zip(tau, J))


def test_healthy_before_the_fault_starts():
    plant = fault_plant()
    az_healthy = 4.0 * C_T * W ** 2 / M - G                       # 1.5557 m/s²
    assert az_healthy == pytest.approx(1.5557, abs=1e-4)
    xdot = plant.derivative(plant.x, [W] * 4, 0.0)
    assert xdot[5] == pytest.approx(az_healthy, rel=1e-12)
    assert xdot[10:13] == [0.0, 0.0, 0.0]
    plant.advance([W] * 4, START)                                 # 500 steps, all before t = 0.5 s
    s = plant.state()
    assert s.t_s == pytest.approx(START)
    assert s.velocity_mps[2] == pytest.approx(az_healthy * START, rel=1e-9)   # constant acceleration: RK4 exact
    assert list(s.angular_velocity_radps) == [0.0, 0.0, 0.0]      # no torque at all
    assert list(s.rotor_speed_radps) == [W] * 4                   # the motors hold


def test_rotor_1_delivers_the_stated_fraction_from_the_start_time():
    plant = fault_plant()
    az, alpha = hand_fault_response()
    assert alpha[0] == pytest.approx(-5.999, abs=1e-3) and alpha[1] == pytest.approx(5.780, abs=1e-3)
    assert alpha[2] == pytest.approx(0.350, abs=1e-3)
    plant.advance([W] * 4, START)
    v0 = plant.state().velocity_mps[2]
    plant.advance([W] * 4)                                        # the first step from t = 0.5 s
    # The equations at this step: level and at rest in rotation, the wrench is the faulty one.
    xdot = plant.derivative(level_at_rest(plant.x), [W] * 4, 0.0)
    assert xdot[5] == pytest.approx(az, rel=1e-12)
    assert xdot[10:13] == pytest.approx(list(alpha), rel=1e-12)
    # And what the step integrated: ω = α·dt and Δv_z = a_z·dt, up to the O(dt²) coupling
    # (ω×Jω, damping, tilt of the thrust) of a 1 ms step, below 1e-4 relative here.
    s = plant.state()
    assert [w / 0.001 for w in s.angular_velocity_radps] == pytest.approx(list(alpha), rel=1e-4)
    assert (s.velocity_mps[2] - v0) / 0.001 == pytest.approx(az, rel=1e-4)
    # J·ω̇ is rotor 1's missing 0.2 c_T ϖ² times its arm terms (and 0.2 c_M ϖ² about z).
    assert [a * j for a, j in zip(xdot[10:13], J)] == pytest.approx(
        [-0.2 * C_T * W ** 2 * R / math.sqrt(2.0), 0.2 * C_T * W ** 2 * R / math.sqrt(2.0), 0.2 * C_M * W ** 2],
        rel=1e-12)


@pytest.mark.parametrize("rotor, signs", [(1, (-1, 1, 1)), (2, (1, 1, -1)), (3, (1, -1, 1)), (4, (-1, -1, -1))])
def test_each_rotor_fault_tips_toward_that_rotor(rotor, signs):
    """Rotor positions (front-left, front-right, rear-right, rear-left) and spins (CCW, CW, CCW,
    CW): losing thrust on a rotor rolls and pitches the vehicle down toward it and yaws it the way
    that rotor's reaction torque no longer holds — signs of (τ_x, τ_y, τ_z) by hand."""
    plant = QuadrotorPlant(no_drag(), 1000.0, mismatch=ModelMismatch(fault_rotor=rotor, fault_thrust_fraction=0.5))
    airborne(plant, W)
    plant.advance([W] * 4)
    xdot = plant.derivative(level_at_rest(plant.x), [W] * 4, 0.0)
    missing = 0.5 * C_T * W ** 2
    arm = R / math.sqrt(2.0)
    expected = (signs[0] * arm * missing / J[0], signs[1] * arm * missing / J[1], signs[2] * 0.5 * C_M * W ** 2 / J[2])
    assert xdot[10:13] == pytest.approx(list(expected), rel=1e-12)


def test_a_fault_that_takes_the_margin_keeps_the_vehicle_on_the_ground():
    """4 c_T ϖ² = 14 N lifts 1.4 kg (13.73 N); with one rotor at 0.8 it is 13.3 N and cannot."""
    w = math.sqrt(14.0 / (4.0 * C_T))
    healthy = QuadrotorPlant(no_drag(), 1000.0)
    faulty = QuadrotorPlant(no_drag(), 1000.0, mismatch=ModelMismatch(fault_rotor=1, fault_thrust_fraction=0.8))
    for plant in (healthy, faulty):
        plant.set_state(rotor_speed_radps=[w] * 4)
        plant.advance([w] * 4, 0.5)
    assert healthy.state().position_m[2] > 0.0 and not healthy.on_ground
    s = faulty.state()
    assert faulty.on_ground and s.position_m[2] == 0.0 and list(s.velocity_mps) == [0.0, 0.0, 0.0]
    # Horizontally it rests too, up to what one RK4 step of the fault's tilt moves it before the
    # contact projection (velocity and attitude reset, position kept): ~1e-9 m after 0.5 s.
    assert abs(s.position_m[0]) < 1e-6 and abs(s.position_m[1]) < 1e-6


# ------------------------------------------------------------------ mass, inertia, motor lag
def test_heavy_vehicle_sinks_on_the_nominal_hover_command():
    p = no_drag()
    hover = math.sqrt(M * G / (4.0 * C_T))                        # the controllers' hover speed, 557.4 rad/s
    plant = QuadrotorPlant(p, 1000.0, mismatch=ModelMismatch(mass_factor=1.3))
    airborne(plant, hover)
    plant.advance([hover] * 4, 1.0)
    a = M * G / (1.3 * M) - G                                     # g (1/1.3 − 1) = −2.2638 m/s²
    assert a == pytest.approx(-2.2638, abs=1e-4)
    s = plant.state()
    assert s.velocity_mps[2] == pytest.approx(a * 1.0, rel=1e-9)
    assert s.position_m[2] == pytest.approx(50.0 + 0.5 * a, rel=1e-9)
    # The plant integrates 1.82 kg; the nominal params (the controllers' model) still say 1.4 kg.
    assert plant.params.mass_kg == pytest.approx(1.82)
    assert plant.nominal_params is p and p.mass_kg == 1.4
    assert p.inertia_kgm2 == J and p.motor_time_constant_s == T_M


def test_inertia_factor_scales_the_angular_response():
    factor = 2.0
    d = 30.0
    rotors = [W + d, W - d, W - d, W + d]                          # left rotors faster: +roll
    plant = QuadrotorPlant(no_drag(), 1000.0, mismatch=ModelMismatch(inertia_factor=factor))
    plant.set_state(position_m=[0.0, 0.0, 50.0], rotor_speed_radps=rotors)
    plant.on_ground = False
    tau_x = 4.0 * (R / math.sqrt(2.0)) * C_T * ((W + d) ** 2 - (W - d) ** 2) / 2.0   # k(s1 − s2 − s3 + s4)
    xdot = plant.derivative(plant.x, rotors, 0.0)
    assert xdot[10] == pytest.approx(tau_x / (factor * J[0]), rel=1e-12)
    assert xdot[11] == pytest.approx(0.0, abs=1e-12) and xdot[12] == pytest.approx(0.0, abs=1e-12)
    assert plant.params.inertia_kgm2 == pytest.approx([factor * j for j in J])
    assert plant.nominal_params.inertia_kgm2 == J


def test_motor_time_constant_factor_slows_the_step_response():
    """ϖ(t) = ϖ_cmd (1 − e^(−t/T)): 63.2 % at t = 1.5 T_m = 30 ms (RK4 on this linear lag with
    h/T = 1/30 is exact to ~1e-10), and only 48.7 % at the nominal T_m = 20 ms."""
    plant = QuadrotorPlant(no_drag(), 1000.0, mismatch=ModelMismatch(motor_time_constant_factor=1.5))
    cmd = 500.0
    plant.advance([cmd] * 4, 0.020)
    assert plant.rotor_speeds_radps == pytest.approx([cmd * (1.0 - math.exp(-0.02 / 0.03))] * 4, rel=1e-8)
    plant.advance([cmd] * 4, 0.010)
    assert plant.rotor_speeds_radps == pytest.approx([cmd * (1.0 - math.exp(-1.0))] * 4, rel=1e-8)
    assert plant.rotor_speeds_radps[0] / cmd == pytest.approx(0.632, abs=1e-3)
    assert plant.params.motor_time_constant_s == pytest.approx(0.03)
    assert plant.nominal_params.motor_time_constant_s == T_M


# ------------------------------------------------------------------ parameters
@pytest.mark.parametrize("values, key", [
    ({"fault": {"rotor": 5}}, "fault.rotor"),
    ({"fault": {"rotor": -1}}, "fault.rotor"),
    ({"fault": {"rotor": 1.0}}, "fault.rotor"),
    ({"fault": {"thrust_fraction": 1.2}}, "fault.thrust_fraction"),
    ({"fault": {"thrust_fraction": -0.1}}, "fault.thrust_fraction"),
    ({"fault": {"start_s": 8}}, "fault.start_s"),
    ({"mismatch": {"mass_factor": 0.0}}, "mismatch.mass_factor"),
    ({"mismatch": {"mass_factor": 1}}, "mismatch.mass_factor"),
    ({"mismatch": {"inertia_factor": 0.0}}, "mismatch.inertia_factor"),
    ({"mismatch": {"motor_time_constant_factor": 0.0}}, "mismatch.motor_time_constant_factor"),
])
def test_refusals_name_the_key(values, key):
    with pytest.raises(ConfigError) as err:
        ModelMismatch.from_params(values)
    assert err.value.key == key
    assert str(err.value).startswith(key + ":") and "\n" not in str(err.value)


def test_from_params_reads_every_field():
    m = ModelMismatch.from_params({"mismatch": {"mass_factor": 1.3, "inertia_factor": 1.2,
                                                "motor_time_constant_factor": 1.5},
                                   "fault": {"rotor": 3, "thrust_fraction": 0.7, "start_s": 8.0}})
    assert m == ModelMismatch(1.3, 1.2, 1.5, 3, 0.7, 8.0)
    assert ModelMismatch.from_params({}) == ModelMismatch()


@settings(max_examples=200, deadline=None)
@given(mass=st.floats(0.1, 10.0), inertia=st.floats(0.1, 10.0), tm=st.floats(0.1, 10.0), rotor=st.integers(0, 4),
       fraction=st.floats(0.0, 1.0), start=st.floats(0.0, 1e6), t=st.floats(0.0, 2e6))
def test_any_accepted_mismatch_scales_the_airframe_and_faults_one_rotor(mass, inertia, tm, rotor, fraction, start, t):
    m = ModelMismatch.from_params({"mismatch": {"mass_factor": mass, "inertia_factor": inertia,
                                                "motor_time_constant_factor": tm},
                                   "fault": {"rotor": rotor, "thrust_fraction": fraction, "start_s": start}})
    nominal = QuadrotorParams.from_params({})
    true = m.true_airframe(nominal)
    assert true.mass_kg == M * mass and true.motor_time_constant_s == T_M * tm
    assert true.inertia_kgm2 == tuple(j * inertia for j in J)
    assert true.thrust_coefficient == nominal.thrust_coefficient and true.arm_length_m == nominal.arm_length_m
    assert nominal.mass_kg == M
    eff = m.rotor_effectiveness(t)
    expected = [fraction if (i + 1 == rotor and t >= start) else 1.0 for i in range(4)]
    assert list(eff) == expected
