"""Physics oracle: our plant (eq. 1-5) flown side by side with rotorpy's ``Multirotor`` model.

rotorpy (requirements-dev.txt) is an independent quadrotor simulator from the University of
Pennsylvania; its state derivative ``Multirotor._s_dot_fn`` (what its ``statedot`` and ``step``
evaluate) is the oracle here, not its integrator: its ``step`` hands the derivative to scipy's
adaptive ``solve_ivp`` and offers no fixed-step scheme, so this file integrates that derivative
with the same classical RK4 as :meth:`QuadrotorPlant.rk4_step`: step 1/physics_rate_hz, the rotor
command held over the step (zero-order hold), the quaternion renormalised after each step. What
differs between the two runs is then only the model, and its frame and rotor conventions: they
agree to rounding (about 4e-13 m over 5 s).

The same flights are also run through rotorpy's own ``Multirotor.step`` (scipy DOP853,
rtol = atol = 1e-12, i.e. the exact solution of its model to ~1e-12), which does not depend on
the RK4 written here; there the difference is our RK4's truncation error at 1 kHz (about 3e-8 m
over 5 s), still inside the same tolerances.

The mapping of our parameters onto rotorpy's (``rotorpy_params``):

- mass, diagonal inertia, thrust coefficient k_eta = c_T, torque coefficient k_m = c_M, motor
  time constant tau_m = T_m, rotor speed bounds [0, ϖ_max] (the commands never reach them);
- rotorpy works in a z-up world and a body frame x forward, y left, z up, i.e. our ENU / FLU;
  its quaternion is (x, y, z, w), ours (w, x, y, z);
- rotor positions and rotorpy's ``rotor_directions`` (the sign of each rotor's reaction torque
  about body z) are read off our eq. (3) matrix: r_i × (0, 0, c_T ϖ²) = c_T ϖ² (y_i, −x_i, 0), so
  x_i = −M[τ_y, i] / c_T, y_i = M[τ_x, i] / c_T, direction_i = M[τ_z, i] / c_M (= −spin_i: rotors
  1, 3 spin CCW and react clockwise). ``test_rotor_layout_matches_eq3_rotor_by_rotor`` checks the
  wrench of each rotor alone;
- rotorpy's parasitic drag −‖v_a,b‖ diag(c_Dx, c_Dy, c_Dz) v_a,b (v_a,b the air-relative velocity
  in the body frame) with c_Dx = c_Dy = c_Dz = k is R(q)ᵀ of our −k ‖v_a‖ v_a, so our drag
  schedule is pinned to [k, k]; its rotor drag, induced inflow, translational lift and flapping
  terms (k_d, k_z, k_h, k_flap) are zero, and so are our rotor gyroscopic term (J_r) and angular
  damping (k_ω), which rotorpy does not model;
- both start airborne with the same state, high enough that our ground contact never acts
  (rotorpy's is off).
"""

import math

import numpy as np
import pytest
import yaml
from repo_paths import CONFIG_DIR

# Imported unconditionally (no importorskip): rotorpy is a declared test dependency, and a
# missing oracle must fail the run rather than skip it.
from rotorpy.vehicles.multirotor import Multirotor

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import ROTOR_SPIN, RotorMixer, mixing_matrix
from rfpid_common.state_estimate import euler_to_quaternion
from rfpid_sim.quadrotor_plant import QuadrotorPlant
from rfpid_sim.wind import WindConfig

UAV_YAML = CONFIG_DIR / "uav.yaml"
RATE_HZ = 1000.0
DURATION_S = 5.0
HOLD_STEPS = 10            # a new random command every 10 ms
DRAG_K = 0.0725            # inside Table 2's 0.07-0.075, held constant
SEED = 20240611

# Same initial state for both: airborne, moving, tilted and turning, so that drag, the
# attitude kinematics and the ω × Jω term act from the first step.
START_POSITION_M = (1.5, -2.0, 150.0)
START_VELOCITY_MPS = (2.0, -1.0, 0.5)
START_EULER_RAD = (0.2, -0.15, 0.8)
START_RATES_RADPS = (0.3, -0.4, 0.25)

# Agreement required over the whole flight, at every physics step.
TOL_POSITION_M = 1e-6
TOL_ATTITUDE_RAD = 1e-6
TOL_VELOCITY_MPS = 1e-6
TOL_RATES_RADPS = 1e-6
TOL_ROTOR_RADPS = 1e-6     # ~560 rad/s; vs rotorpy's own step, RK4 of the 20 ms motor lag is 8e-7 off


def oracle_params() -> QuadrotorParams:
    """The shipped airframe (config/uav.yaml) with the terms rotorpy lacks switched off."""
    values = dict(yaml.safe_load(UAV_YAML.read_text())["/**"]["ros__parameters"])
    values.update(drag_coefficient_range=[DRAG_K, DRAG_K], rotor_inertia_kgm2=0.0,
                  damping_torque_coefficients=[0.0, 0.0, 0.0])
    return QuadrotorParams.from_params(values)


def rotor_layout(p: QuadrotorParams):
    """Rotor positions (FLU, m) and rotorpy's reaction-torque directions, from our eq. (3) matrix."""
    m = mixing_matrix(p.arm_length_m, p.thrust_coefficient, p.torque_coefficient)
    positions = {f"r{i + 1}": np.array([-m[2, i] / p.thrust_coefficient, m[1, i] / p.thrust_coefficient, 0.0])
                 for i in range(4)}
    directions = np.array([m[3, i] / p.torque_coefficient for i in range(4)])
    return positions, directions


def rotorpy_params(p: QuadrotorParams) -> dict:
    positions, directions = rotor_layout(p)
    jx, jy, jz = p.inertia_kgm2
    return {
        "mass": p.mass_kg, "Ixx": jx, "Iyy": jy, "Izz": jz, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4, "rotor_pos": positions, "rotor_directions": directions,
        "c_Dx": DRAG_K, "c_Dy": DRAG_K, "c_Dz": DRAG_K,
        "k_eta": p.thrust_coefficient, "k_m": p.torque_coefficient,
        "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": p.motor_time_constant_s, "motor_noise_std": 0.0,
        "rotor_speed_min": 0.0, "rotor_speed_max": p.rotor_speed_max_radps,
    }


def make_rotorpy(p: QuadrotorParams) -> Multirotor:
    vehicle = Multirotor(rotorpy_params(p), control_abstraction="cmd_motor_speeds", aero=True, enable_ground=False)
    assert vehicle.g == p.gravity_mps2      # rotorpy's gravity is fixed at 9.81
    return vehicle


def wxyz_to_xyzw(q):
    return np.array([q[1], q[2], q[3], q[0]])


def attitude_error_rad(q_ours_wxyz, q_rotorpy_xyzw) -> float:
    """Rotation angle of q_ours⁻¹ ⊗ q_rotorpy."""
    w1, x1, y1, z1 = q_ours_wxyz
    x2, y2, z2, w2 = q_rotorpy_xyzw
    # conj(q1) ⊗ q2
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    y = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
    z = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def rotorpy_rk4_step(vehicle: Multirotor, s: np.ndarray, cmd: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of rotorpy's own state derivative, command held, quaternion renormalised."""
    cmd = np.clip(cmd, vehicle.rotor_speed_min, vehicle.rotor_speed_max)   # as Multirotor.step does

    def f(x):
        return vehicle._s_dot_fn(0.0, x, cmd)

    k1 = f(s)
    k2 = f(s + 0.5 * h * k1)
    k3 = f(s + 0.5 * h * k2)
    k4 = f(s + h * k3)
    s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    s[6:10] /= np.linalg.norm(s[6:10])
    return s


def rotorpy_own_step(vehicle: Multirotor, s: np.ndarray, cmd: np.ndarray, h: float) -> np.ndarray:
    """One step of rotorpy's ``Multirotor.step`` (its solve_ivp, command held, quaternion renormalised)."""
    state = vehicle.step(Multirotor._unpack_state(s), {"cmd_motor_speeds": cmd}, h)
    return Multirotor._pack_state(state)


INTEGRATORS = {"rk4": rotorpy_rk4_step, "rotorpy_step": rotorpy_own_step}
# Seconds flown with each: rotorpy's own step runs a DOP853 solve_ivp per physics step (5 ms each);
# 1.5 s of it (about 3 m of travel, 150 command changes) shows that its integrator agrees with
# the RK4 of its derivative, which flies the whole DURATION_S.
FLOWN_S = {"rk4": DURATION_S, "rotorpy_step": 1.5}
TIGHT_SOLVE_IVP = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}


def fly_both(wind_mps=None, integrator: str = "rk4") -> dict:
    """Fly our plant and rotorpy's model on the same seeded random rotor commands near hover for
    ``FLOWN_S[integrator]``; return the largest differences over every physics step (and the
    lowest altitude)."""
    p = oracle_params()
    kwargs = {} if wind_mps is None else {"wind": WindConfig(steady_mps=tuple(wind_mps))}
    plant = QuadrotorPlant(p, RATE_HZ, seed=0, initial_position_m=START_POSITION_M, **kwargs)
    assert plant.params == p            # no model mismatch: the plant integrates this airframe
    hover = p.hover_rotor_speed_radps
    q0 = np.array(euler_to_quaternion(*START_EULER_RAD))
    plant.set_state(velocity_mps=START_VELOCITY_MPS, quaternion_wxyz=q0, angular_velocity_radps=START_RATES_RADPS,
                    rotor_speed_radps=[hover] * 4)
    assert not plant.on_ground
    assert plant.drag.coefficient(0.0) == DRAG_K and plant.drag.coefficient(DURATION_S) == DRAG_K

    vehicle = make_rotorpy(p)
    vehicle.integrator_kwargs = TIGHT_SOLVE_IVP          # used by rotorpy's own step only
    step = INTEGRATORS[integrator]
    s = Multirotor._pack_state({
        "x": np.array(START_POSITION_M), "v": np.array(START_VELOCITY_MPS), "q": wxyz_to_xyzw(q0),
        "w": np.array(START_RATES_RADPS), "wind": np.zeros(3) if wind_mps is None else np.array(wind_mps, float),
        "rotor_speeds": np.full(4, hover)})

    rng = np.random.default_rng(SEED)
    steps = int(round(FLOWN_S[integrator] * RATE_HZ))
    h = plant.dt_s
    worst = dict(position=0.0, attitude=0.0, velocity=0.0, rates=0.0, rotors=0.0, min_altitude=math.inf)
    cmd = None
    for k in range(steps):
        if k % HOLD_STEPS == 0:
            cmd = hover * rng.uniform(0.95, 1.05, size=4)
        plant.advance(cmd)
        s = step(vehicle, s, cmd, h)
        ours = plant.state()
        assert not ours.on_ground
        worst["position"] = max(worst["position"], float(np.max(np.abs(ours.position_m - s[0:3]))))
        worst["velocity"] = max(worst["velocity"], float(np.max(np.abs(ours.velocity_mps - s[3:6]))))
        worst["attitude"] = max(worst["attitude"], attitude_error_rad(ours.quaternion_wxyz, s[6:10]))
        worst["rates"] = max(worst["rates"], float(np.max(np.abs(ours.angular_velocity_radps - s[10:13]))))
        worst["rotors"] = max(worst["rotors"], float(np.max(np.abs(ours.rotor_speed_radps - s[16:20]))))
        worst["min_altitude"] = min(worst["min_altitude"], float(ours.position_m[2]))
    assert plant.t_s == FLOWN_S[integrator]
    if wind_mps is not None:
        assert np.array_equal(s[13:16], np.asarray(wind_mps, float))    # rotorpy's wind state stayed put
    # How far the flight went, so that agreement is not that of two vehicles sitting still.
    worst["travel"] = float(np.linalg.norm(s[0:3] - np.array(START_POSITION_M)))
    worst["max_rate"] = float(np.max(np.abs(s[10:13])))
    return worst


def assert_agree(worst: dict) -> None:
    print("max |ours - rotorpy|:", {k: f"{v:.3g}" for k, v in worst.items()})
    assert worst["min_altitude"] > 1.0        # airborne throughout: our ground contact never acted
    assert worst["travel"] > 1.0 and worst["max_rate"] > 0.1
    assert worst["position"] <= TOL_POSITION_M
    assert worst["attitude"] <= TOL_ATTITUDE_RAD
    assert worst["velocity"] <= TOL_VELOCITY_MPS
    assert worst["rates"] <= TOL_RATES_RADPS
    assert worst["rotors"] <= TOL_ROTOR_RADPS


# ------------------------------------------------------------------ conventions
def test_rotor_layout_matches_eq3_rotor_by_rotor():
    """Each rotor alone: rotorpy's body wrench from the derived geometry equals our eq. (3) wrench,
    and the geometry is the X of eq. (3): rotor 1 front-left, 2 front-right, 3 rear-right,
    4 rear-left at the arm length, reaction torque opposite to the spin (1, 3 CCW)."""
    p = oracle_params()
    positions, directions = rotor_layout(p)
    a = p.arm_length_m * math.sqrt(0.5)
    expected = [(a, a), (a, -a), (-a, -a), (-a, a)]
    for i, (x, y) in enumerate(expected):
        assert np.allclose(positions[f"r{i + 1}"], [x, y, 0.0], rtol=1e-12, atol=0.0)
    assert np.array_equal(directions, -np.array(ROTOR_SPIN))

    vehicle = make_rotorpy(p)
    mixer = RotorMixer(p.arm_length_m, p.thrust_coefficient, p.torque_coefficient, p.rotor_speed_max_radps)
    for i in range(4):
        speeds = np.zeros(4)
        speeds[i] = 600.0
        force_b, moment_b = vehicle.compute_body_wrench(np.zeros(3), speeds, np.zeros(3))
        f, tx, ty, tz = mixer.wrench(speeds)
        assert np.allclose(force_b, [0.0, 0.0, f], rtol=1e-13, atol=1e-15)
        assert np.allclose(moment_b, [tx, ty, tz], rtol=1e-12, atol=1e-15)
        assert abs(tx) > 0 and abs(ty) > 0 and abs(tz) > 0


def test_rotorpy_statedot_is_the_derivative_we_integrate():
    """The private ``_s_dot_fn`` integrated here is what rotorpy's public ``statedot`` reports."""
    p = oracle_params()
    vehicle = make_rotorpy(p)
    state = {"x": np.array([0.0, 0.0, 10.0]), "v": np.array([1.0, -2.0, 0.3]),
             "q": np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9]),
             "w": np.array([0.5, -0.1, 0.2]), "wind": np.array([2.0, 1.0, 0.0]),
             "rotor_speeds": np.array([550.0, 560.0, 570.0, 580.0])}
    cmd = np.array([600.0, 500.0, 550.0, 575.0])
    sd = vehicle.statedot(state, {"cmd_motor_speeds": cmd}, 1e-3)
    full = vehicle._s_dot_fn(0.0, Multirotor._pack_state(state), cmd)
    assert np.array_equal(sd["vdot"], full[3:6]) and np.array_equal(sd["wdot"], full[10:13])


# ------------------------------------------------------------------ trajectories
WIND_MPS = (3.0, -2.0, 0.6)    # steady, along no axis; drag acts on v - v_wind in both models


@pytest.mark.slow
@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
def test_plant_matches_rotorpy_multirotor_in_still_air(integrator):
    assert_agree(fly_both(integrator=integrator))


@pytest.mark.slow
@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
def test_plant_matches_rotorpy_multirotor_in_steady_wind(integrator):
    """Drag on the air-relative velocity: rotorpy carries the wind in its state."""
    assert_agree(fly_both(wind_mps=WIND_MPS, integrator=integrator))
