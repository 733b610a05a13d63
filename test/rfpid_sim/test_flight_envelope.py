"""Each flight-failure status is triggered by a scenario built for it, and a sane flight next to
it is not (rfpid_sim.flight_envelope; defaults: volume [-20, 100] x [-20, 100] x [0, 40] m, tilt
90 deg, hard landing 2 m/s)."""

import math

import pytest

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import euler_to_quaternion
from rfpid_sim.flight_envelope import FlightEnvelope
from rfpid_sim.quadrotor_plant import QuadrotorPlant

ENVELOPE = FlightEnvelope.from_params({})
PARAMS = QuadrotorParams.from_params({"drag_coefficient_range": [0.0, 0.0]})
HOVER = PARAMS.hover_rotor_speed_radps


def airborne(z_m: float, **state) -> QuadrotorPlant:
    """A plant in the air at height ``z_m`` with its rotors at hover (weight carried)."""
    plant = QuadrotorPlant(PARAMS, 1000.0, seed=0, initial_position_m=(0.0, 0.0, z_m))
    plant.set_state(rotor_speed_radps=[HOVER] * 4, **state)
    plant.on_ground = False
    return plant


def first_violation(plant: QuadrotorPlant, steps: int) -> str | None:
    for _ in range(steps):
        plant.advance([HOVER] * 4)
        reason = ENVELOPE.violation(plant)
        if reason is not None:
            return reason
    return None


def test_a_sane_hover_violates_nothing():
    assert first_violation(airborne(5.0), 200) is None


@pytest.mark.parametrize("sink_mps, crash", [(3.0, True), (1.0, False)])
def test_hard_landing_is_a_crash_and_a_soft_one_is_not(sink_mps, crash):
    """Sinking at 3 m/s (hover thrust cancels gravity, no drag: the speed holds) from 1 cm: the
    vehicle is airborne for the first steps, then meets the ground at 3.00 m/s > 2 m/s. At 1 m/s
    it lands softly and rests."""
    plant = airborne(0.01, velocity_mps=(0.0, 0.0, -sink_mps))
    reason = first_violation(plant, 50)
    if crash:
        assert reason is not None and reason.startswith("crashed: hit the ground at 3.00 m/s"), reason
    else:
        assert reason is None
        assert plant.touchdown_speed_mps == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("axis, position, text", [
    (0, (100.5, 0.0, 5.0), "x=100.50 m outside [-20, 100]"),
    (1, (0.0, -20.5, 5.0), "y=-20.50 m outside [-20, 100]"),
    (2, (0.0, 0.0, 40.5), "z=40.50 m outside [0, 40]"),
])
def test_leaving_the_flight_volume_names_the_axis(axis, position, text):
    plant = airborne(5.0)
    plant.set_state(position_m=position)
    reason = ENVELOPE.violation(plant)
    assert reason is not None and reason.startswith(f"left the flight volume: {text}"), reason
    inside = list(position)
    inside[axis] = 99.5 if axis == 0 else (-19.5 if axis == 1 else 39.5)
    plant.set_state(position_m=inside)
    assert ENVELOPE.violation(plant) is None


@pytest.mark.parametrize("tilt_deg, lost", [(100.0, True), (80.0, False)])
def test_tilt_past_ninety_degrees_loses_the_attitude(tilt_deg, lost):
    """Tilt = angle between body z and world z: a roll of 100 deg is lost, 80 deg is not."""
    plant = airborne(5.0, quaternion_wxyz=euler_to_quaternion(math.radians(tilt_deg), 0.0, 0.3))
    reason = ENVELOPE.violation(plant)
    if lost:
        assert reason is not None and reason.startswith("lost attitude: tilt 100 deg"), reason
    else:
        assert reason is None


@pytest.mark.parametrize("part", ["position_m", "velocity_mps", "angular_velocity_radps"])
def test_a_non_finite_state_is_a_divergence(part):
    plant = airborne(5.0, **{part: (0.0, float("nan"), 5.0)})
    reason = ENVELOPE.violation(plant)
    assert reason is not None and reason.startswith("diverged: non-finite state"), reason


def test_volume_corners_must_be_ordered():
    from rfpid_common.parameter_spec import ConfigError

    with pytest.raises(ConfigError, match="volume_max_m"):
        FlightEnvelope.from_params({"envelope.volume_min_m": [0.0, 0.0, 0.0], "envelope.volume_max_m": [1.0, 0.0, 1.0]})


# ------------------------------------------------------------ each check's boundary

def test_a_pure_pitch_past_ninety_degrees_is_lost_too():
    """Tilt uses both the roll and the pitch part of q: pitch 100°, no roll, no yaw."""
    plant = airborne(5.0, quaternion_wxyz=euler_to_quaternion(0.0, math.radians(100.0), 0.0))
    reason = ENVELOPE.violation(plant)
    assert reason is not None and reason.startswith("lost attitude: tilt 100 deg"), reason
    plant.set_state(quaternion_wxyz=euler_to_quaternion(0.0, math.radians(80.0), 0.0))
    assert ENVELOPE.violation(plant) is None


def test_the_tilt_limit_is_inclusive_so_a_limit_of_180_degrees_never_loses_the_attitude():
    """max_tilt_rad = π (the largest allowed): cos π = −1 exactly, and upside down (roll 180°,
    q = (0, 1, 0, 0)) has cos tilt = 1 − 2·1 = −1 exactly: at the limit, not beyond it."""
    envelope = FlightEnvelope.from_params({"envelope.max_tilt_rad": math.pi})
    assert math.cos(math.pi) == -1.0
    plant = airborne(5.0, quaternion_wxyz=(0.0, 1.0, 0.0, 0.0))
    assert envelope.violation(plant) is None
    assert ENVELOPE.violation(plant).startswith("lost attitude: tilt 180 deg")


def test_an_upside_down_quaternion_slightly_off_unit_norm_is_reported_not_a_crash_of_the_check():
    """set_state takes the quaternion as given; |q| = 1 + 1e-9 upside down gives cos tilt just below −1,
    which the message clamps to 180 deg."""
    plant = airborne(5.0, quaternion_wxyz=(0.0, 1.0 + 1e-9, 0.0, 0.0))
    assert 1.0 - 2.0 * (1.0 + 1e-9) ** 2 < -1.0
    reason = ENVELOPE.violation(plant)
    assert reason is not None and reason.startswith("lost attitude: tilt 180 deg"), reason


def test_a_touchdown_exactly_at_the_hard_landing_speed_is_not_a_crash():
    """Land at about 1 m/s, then judge that touchdown with the limit set to exactly its speed
    (allowed) and to the next double below it (a crash)."""
    plant = airborne(0.01, velocity_mps=(0.0, 0.0, -1.0))
    for _ in range(50):
        plant.advance([HOVER] * 4)
    assert plant.airborne_once and plant.on_ground
    v = plant.touchdown_speed_mps
    assert v == pytest.approx(1.0, abs=1e-6)
    at_limit = FlightEnvelope.from_params({"envelope.hard_landing_speed_mps": v})
    assert at_limit.violation(plant) is None
    below = FlightEnvelope.from_params({"envelope.hard_landing_speed_mps": math.nextafter(v, 0.0)})
    reason = below.violation(plant)
    assert reason is not None and reason.startswith("crashed: hit the ground at 1.00 m/s"), reason


@pytest.mark.parametrize("corner", [(-20.0, -20.0, 0.0), (100.0, 100.0, 40.0), (-20.0, 100.0, 40.0)])
def test_the_corners_of_the_flight_volume_are_inside(corner):
    plant = airborne(5.0)
    plant.set_state(position_m=corner)
    assert ENVELOPE.violation(plant) is None


def test_envelope_reads_its_keys_from_a_whole_parameter_set():
    """The plant node and the headless run hand over every parameter at once: unknown keys are ignored."""
    envelope = FlightEnvelope.from_params({"envelope.hard_landing_speed_mps": 1.5, "mass_kg": 1.4,
                                           "physics_rate_hz": 1000.0})
    assert envelope == FlightEnvelope((-20.0, -20.0, 0.0), (100.0, 100.0, 40.0), math.pi / 2, 1.5)


def test_unordered_corners_name_the_key_and_say_why():
    from rfpid_common.parameter_spec import ConfigError

    with pytest.raises(ConfigError) as err:
        FlightEnvelope.from_params({"envelope.volume_min_m": [0.0, 5.0, 0.0], "envelope.volume_max_m": [1.0, 5.0, 1.0]})
    assert err.value.key == "envelope.volume_max_m"
    assert err.value.reason.startswith("must exceed volume_min_m on every axis (got ")


def test_violation_rows_finds_each_rule_at_and_just_past_its_bound_and_the_first_of_two():
    """The kernel over rows, row by row (hand-made states; the defaults: volume [-20, 100]² × [0, 40] m,
    90° tilt, 2 m/s hard landing; MAX_SPEED_MPS, MAX_BODY_RATE_RADPS from message_checks)."""
    import numpy as np

    from rfpid_common.message_checks import MAX_BODY_RATE_RADPS, MAX_SPEED_MPS
    from rfpid_sim.flight_envelope import (
        CRASHED,
        LOST_ATTITUDE,
        NON_FINITE,
        OUTSIDE_X,
        OUTSIDE_Y,
        OUTSIDE_Z,
        SANE,
        TOO_FAST,
        violation_rows,
    )

    level = [5.0, 5.0, 5.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    s45 = math.sin(math.radians(45.0))

    def row(**at):
        x = list(level)
        for k, v in at.items():
            x[int(k[1:])] = v
        return x

    rows = [
        (row(), False, 0.0, SANE, 0.0),
        (row(x3=MAX_SPEED_MPS), False, 0.0, SANE, 0.0),                          # at the speed bound
        (row(x3=MAX_SPEED_MPS * (1 + 1e-12)), False, 0.0, TOO_FAST, MAX_SPEED_MPS * (1 + 1e-12)),
        (row(x4=MAX_SPEED_MPS * (1 + 1e-12)), False, 0.0, TOO_FAST, MAX_SPEED_MPS * (1 + 1e-12)),   # along y
        (row(x5=-MAX_SPEED_MPS * (1 + 1e-12)), False, 0.0, TOO_FAST, MAX_SPEED_MPS * (1 + 1e-12)),  # along z
        (row(x3=0.6 * MAX_SPEED_MPS, x4=0.8 * MAX_SPEED_MPS * (1 + 1e-9)), False, 0.0, TOO_FAST, None),  # |v| of two
        (row(x12=MAX_BODY_RATE_RADPS * (1 + 1e-12)), False, 0.0, TOO_FAST, 0.0),
        (row(x10=MAX_BODY_RATE_RADPS), False, 0.0, SANE, 0.0),                      # at the rate bound
        (row(x11=-MAX_BODY_RATE_RADPS * (1 + 1e-12)), False, 0.0, TOO_FAST, 0.0),
        (row(x6=s45, x7=s45), False, 0.0, SANE, 0.0),                               # 90° tilt: cos = 0, allowed
        (row(x6=s45 * 0.999, x7=math.sqrt(1 - (s45 * 0.999) ** 2)), False, 0.0, LOST_ATTITUDE, None),
        (row(), True, 2.0, SANE, 0.0),                                              # at the hard-landing speed
        (row(), True, 2.0 + 1e-9, CRASHED, 2.0 + 1e-9),
        (row(), False, 9.0, SANE, 0.0),                                             # before take-off: no crash
        (row(x0=-20.0), False, 0.0, SANE, 0.0),
        (row(x0=-20.0 - 1e-9), False, 0.0, OUTSIDE_X, -20.0 - 1e-9),
        (row(x1=100.0 + 1e-9), False, 0.0, OUTSIDE_Y, 100.0 + 1e-9),
        (row(x2=-1e-12), False, 0.0, OUTSIDE_Z, -1e-12),
        (row(x2=math.nan, x3=1e9), False, 0.0, NON_FINITE, 0.0),                    # two rules: the first
        (row(x3=1e9, x0=1e9), True, 5.0, TOO_FAST, 1e9),                            # three rules: the first
    ]
    n = len(rows)
    x = np.array([r[0] for r in rows])
    lo, hi = np.tile([-20.0, -20.0, 0.0], (n, 1)), np.tile([100.0, 100.0, 40.0], (n, 1))
    code, value = violation_rows(x, lo, hi, np.full(n, math.cos(math.pi / 2)), np.full(n, 2.0),
                                 np.array([r[1] for r in rows]), np.array([r[2] for r in rows]))
    assert code.tolist() == [r[3] for r in rows]
    for i, r in enumerate(rows):
        if r[4] is not None and r[3] in (TOO_FAST, CRASHED, OUTSIDE_X, OUTSIDE_Y, OUTSIDE_Z):
            assert value[i, 0] == r[4] or r[3] == TOO_FAST and value[i, 1] > MAX_BODY_RATE_RADPS, i
    tilted = [i for i, r in enumerate(rows) if r[3] == LOST_ATTITUDE][0]
    assert value[tilted, 0] == 1.0 - 2.0 * (x[tilted, 7] ** 2 + x[tilted, 8] ** 2) < 0.0
    spinning = next(i for i, r in enumerate(rows) if r[0][12] > 0.0)
    assert value[spinning, 1] == MAX_BODY_RATE_RADPS * (1 + 1e-12) and value[spinning, 0] == 0.0   # rate, no speed
    envelope = FlightEnvelope.from_params({})
    assert envelope.reason(TOO_FAST, np.array([123.0, 4.5e3]), 1.5) == \
        "diverged: speed 123 m/s, body rate 4.5e+03 rad/s at t=1.500 s"
    assert envelope.reason(LOST_ATTITUDE, np.array([0.0, 0.0]), 2.0) == "lost attitude: tilt 90 deg at t=2.000 s"
    assert envelope.reason(OUTSIDE_Y, np.array([-20.5, 0.0]), 0.25) == \
        "left the flight volume: y=-20.50 m outside [-20, 100] at t=0.250 s"
