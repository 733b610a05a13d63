"""The plant side over N rows (rfpid_sim.wind, odometry_sensor, quadrotor_plant row classes) against the scalar classes.

The oracle is the scalar code itself, built the way a flight builds it:
``Disturbances(...).plant(airframe, 1000.0, seed)`` (QuadrotorPlant with its DragSchedule,
WindField, ModelMismatch) and ``Disturbances(...).sensor_model(seed)`` (OdometrySensor). Each
batch row must equal its scalar twin at every tick to ``RTOL = ATOL = 1e-12`` (on this machine
they agree bitwise except where numpy's arctan2 differs from libm's by an ulp, in the resting
branch of the ground contact); booleans and violation strings exactly. Where only ``+ - * /
sqrt`` are computed the comparison is bitwise, since a change of operation order moves only the
last bits: the Dryden turbulence always, the state of vehicles in the air without gusts, and the
gusts where numpy's cos is libm's.
"""

import dataclasses
import math

import numpy as np
import pytest
from repo_paths import REPO

from rfpid_common.rotor_mixing import RotorMixer
from rfpid_common.seed_streams import DISTURBANCE, SENSOR_NOISE, stream_seed
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_sim import odometry_sensor, wind
from rfpid_sim.disturbances import Disturbances
from rfpid_sim.flight_envelope import FlightEnvelope
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.odometry_sensor import NOISE_BLOCK as SENSOR_NOISE_BLOCK
from rfpid_sim.odometry_sensor import BatchOdometrySensor, SensorConfig
from rfpid_sim.quadrotor_plant import DRYDEN_STREAM_KEY, BatchQuadrotorPlant, QuadrotorPlant
from rfpid_sim.wind import NOISE_BLOCK as WIND_NOISE_BLOCK
from rfpid_sim.wind import BatchWindField, WindConfig, WindField

RTOL = ATOL = 1e-12
DT = 0.001
TICK_STEPS = 4


def numpy_agrees_with_libm(f_numpy, f_math) -> bool:
    """Whether numpy's ufunc gives libm's result on this machine (then the batch is bitwise the
    scalar where it uses it; numpy's SIMD versions may differ by an ulp)."""
    x = np.random.default_rng(0).uniform(-7.0, 7.0, 20000)
    return bool(np.array_equal(f_numpy(x), [f_math(v) for v in x]))


def close(actual, expected, what):
    """np.testing.assert_allclose, which this test calls 10⁵ times: values plainly within the
    tolerance (isclose's own test, |a - e| <= atol + rtol |e|) pass without its report machinery."""
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    if a.shape == e.shape and bool(np.all(np.abs(a - e) <= ATOL + RTOL * np.abs(e))):
        return
    np.testing.assert_allclose(a, e, rtol=RTOL, atol=ATOL, err_msg=what)


@pytest.fixture(scope="module")
def airframe():
    return load_run_setup(REPO / "config", "figure8", "pid").airframe


# ------------------------------------------------------------------ the noise streams
def test_standard_normal_is_the_same_stream_whatever_the_chunk_size():
    """What lets the batch classes draw small chunks where the scalar draws big blocks."""
    for seed in (0, 12345, stream_seed(7, DISTURBANCE, DRYDEN_STREAM_KEY)):
        scalar = np.random.default_rng(seed)
        expected = np.concatenate([scalar.standard_normal(5), scalar.standard_normal(WIND_NOISE_BLOCK * 5)])
        chunked = wind.compact_generator(seed)
        got = [chunked.standard_normal(5)]
        while sum(len(g) for g in got) < expected.size:
            got.append(chunked.standard_normal(5 * wind.NOISE_CHUNK_STEPS))
        assert np.array_equal(np.concatenate(got)[:expected.size], expected)
        # The sensor's blocks of 12 likewise.
        expected = np.random.default_rng(seed).standard_normal(SENSOR_NOISE_BLOCK * 12)
        chunked = wind.compact_generator(seed)
        got = np.concatenate([chunked.standard_normal(12 * odometry_sensor.NOISE_CHUNK_TICKS)
                              for _ in range(SENSOR_NOISE_BLOCK // odometry_sensor.NOISE_CHUNK_TICKS)])
        assert np.array_equal(got, expected)


# ------------------------------------------------------------------ wind
WINDS = [
    WindConfig(),                                                                     # calm
    WindConfig(steady_mps=(3.0, -1.0, 0.2)),                                          # steady only
    WindConfig(steady_mps=(5.0, 0.0, 0.0), dryden_wind_at_6m_mps=15.4),               # windy scenario
    WindConfig(steady_mps=(0.0, 0.0, 0.0), dryden_wind_at_6m_mps=7.7, dryden_airspeed_mps=3.0),
    WindConfig(gust_start_s=(0.3, 0.5, 0.9, 1.0, 0.6), gust_length_s=(0.6, 0.5, 0.2, 0.4, 0.8),  # up to 3 at once
               gust_amplitude_mps=(4.0, 2.5, 0.0, 3.0, 1.7), gust_azimuth_rad=(0.0, 2.0, 1.0, -2.5, 0.4)),
    WindConfig(steady_mps=(-2.0, 4.0, 0.0), dryden_wind_at_6m_mps=23.2, dryden_airspeed_mps=8.0,
               gust_start_s=(0.2,), gust_length_s=(1.5,), gust_amplitude_mps=(5.0,), gust_azimuth_rad=(0.7,)),
]


def test_batch_wind_equals_each_wind_field_through_altitude_bins_and_gusts():
    n = len(WINDS)
    seeds = [stream_seed(s, DISTURBANCE, DRYDEN_STREAM_KEY) for s in range(20, 20 + n)]
    start = np.array([0.0, 1.0, 0.2, 3.3, 0.0, -0.4])
    scalars = [WindField(c, DT, s, altitude_m=float(a)) for c, s, a in zip(WINDS, seeds, start)]
    batch = BatchWindField(WINDS, DT, seeds, start)
    rng = np.random.default_rng(1)
    alt = start.copy()
    rebins = 0
    exact = numpy_agrees_with_libm(np.cos, math.cos)
    for k in range(2400):
        t = k * DT
        if k == 1300:   # keep a reordered subset, as the engine drops finished flights
            keep = [5, 2, 0, 3]
            batch.take(np.array(keep))
            scalars, alt = [scalars[i] for i in keep], alt[keep]
        expected = np.array([w.velocity_mps(t) for w in scalars])
        close(batch.velocity_mps(t), expected, f"wind at step {k}")
        if exact:   # the gusts too (their sum in the scalar's order)
            assert np.array_equal(batch.velocity_mps(t), expected), f"wind at step {k}"
        # Random walk through the 0.5 m bins, sometimes a jump over several, below ground too.
        alt = alt + rng.normal(0.0, 0.03, alt.size) + np.where(rng.random(alt.size) < 0.01,
                                                               rng.normal(0, 2.0, alt.size), 0.0)
        alt = np.clip(alt, -1.0, 9.0)
        before = batch._bin.copy()
        batch.advance(alt)
        rebins += int(np.count_nonzero(batch._bin != before))
        for w, a in zip(scalars, alt):
            w.advance(float(a))
        # The turbulence is + − × only (and the scalar's own numpy calls on a change of bin): bitwise.
        assert np.array_equal(batch.turbulence_mps, [w.turbulence_mps for w in scalars]), f"turbulence at step {k}"
    assert rebins > 100   # the state map on a change of bin was exercised


def test_batch_wind_of_calm_and_steady_vehicles_has_no_turbulence_state():
    batch = BatchWindField([WindConfig(), WindConfig(steady_mps=(1.0, 2.0, 3.0))], DT, [1, 2], [0.0, 0.0])
    batch.advance(np.array([1.0, 2.0]))
    assert np.array_equal(batch.velocity_mps(0.5), [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    with pytest.raises(ValueError):
        batch.take(np.array([0, 0]))


# ------------------------------------------------------------------ sensor
SENSORS = [
    SensorConfig(),                                                                   # ideal
    SensorConfig(0.02, 0.05, 0.0087, 0.02, 2),                                        # the noisy scenario
    SensorConfig(0.01, 0.0, 0.0, 0.03, 0),                                            # noise, no latency,
                                                                                      # no attitude noise
    SensorConfig(latency_ticks=3),                                                    # latency only
    SensorConfig(0.05, 0.1, 0.02, 0.05, 1),
    SensorConfig(0.0, 0.0, 0.05, 0.0, 5),
]


def random_truth(rng, n):
    p = rng.normal(0.0, 3.0, (n, 3))
    p[:, 2] = np.abs(p[:, 2]) * rng.choice([0.0, 1.0, 1e-7], n)     # on the ground, airborne, just above
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return p, q, rng.normal(0.0, 2.0, (n, 3)), rng.normal(0.0, 1.0, (n, 3)), rng.random(n) < 0.3


def test_batch_sensor_equals_each_odometry_sensor():
    from rfpid_common.state_estimate import StateEstimate

    n = len(SENSORS)
    flight_seeds = list(range(40, 40 + n))
    scalars = [Disturbances(sensor=c).sensor_model(s) for c, s in zip(SENSORS, flight_seeds)]
    batch = BatchOdometrySensor.for_flights(SENSORS, flight_seeds)
    rng = np.random.default_rng(2)
    for k in range(300):
        t = k * DT * TICK_STEPS
        if k == 170:
            keep = [4, 1, 5, 0, 3]
            batch.take(np.array(keep))
            scalars = [scalars[i] for i in keep]
        p, q, v, w, ground = random_truth(rng, len(scalars))
        got = batch.measure(t, p, q, v, w, ground)
        for i, s in enumerate(scalars):
            est = s.measure(StateEstimate(t, tuple(p[i]), tuple(q[i]), tuple(v[i]), tuple(w[i])), bool(ground[i]))
            for g, e, what in zip(got, (est.position_m, est.quaternion_wxyz, est.velocity_body_mps,
                                        est.angular_velocity_radps), ("position", "quaternion", "velocity", "rates")):
                close(g[i], e, f"{what} of vehicle {i} at tick {k}")


def test_batch_sensor_seeds_are_the_scalars_stream():
    """A batch built on the flight seeds (not the derived ones) must differ: guards for_flights."""
    cfg = [SensorConfig(0.1, 0.0, 0.0, 0.0, 0)]
    wrong = BatchOdometrySensor(cfg, [40])
    right = BatchOdometrySensor(cfg, [stream_seed(40, SENSOR_NOISE)])
    args = (0.0, np.full((1, 3), 5.0), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 3)), np.zeros((1, 3)),
            np.array([False]))
    scalar = Disturbances(sensor=cfg[0]).sensor_model(40)
    from rfpid_common.state_estimate import StateEstimate
    expected = scalar.measure(StateEstimate(0.0, (5.0, 5.0, 5.0), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3), False)
    assert np.array_equal(right.measure(*args)[0][0], expected.position_m)
    assert not np.array_equal(wrong.measure(*args)[0][0], expected.position_m)


# ------------------------------------------------------------------ the plant in flight
class Flight:
    """One vehicle of the flight test: its disturbances, envelope, and how its command is made
    (a small altitude + attitude PD on the scalar's true state, noise on top, and a few
    open-loop moves that reach the ground-contact branches)."""

    def __init__(self, name, dist, seed, envelope, z_ref, airframe=None, bias_tx=0.0, drop=None):
        self.name, self.dist, self.seed, self.envelope = name, dist, seed, envelope
        self.z_ref, self.airframe, self.bias_tx, self.drop = z_ref, airframe, bias_tx, drop
        self.trigger_t = None


def ramp(up_rate, top, hold_until, down_rate, floor=-1.0):
    def z_ref(t):
        if t < 0.2:
            return -1.0
        z = min(top, up_rate * (t - 0.2))
        if t > hold_until:
            z = top - down_rate * (t - hold_until)
        return max(z, floor)
    return z_ref


def command(f: Flight, plant: QuadrotorPlant, mixer: RotorMixer, nominal, t, rng):
    x = plant.x
    z, vz = x[2], x[5]
    weight = nominal.mass_kg * nominal.gravity_mps2
    if f.drop is not None:     # (cut at, full throttle below z, for s): reaches the contact-with-lift branch
        cut_t, below_z, full_s = f.drop
        if f.trigger_t is None and t >= cut_t and z < below_z and vz < 0.0:
            f.trigger_t = t
        if f.trigger_t is not None and t < f.trigger_t + full_s:
            return np.full(4, 1100.0) + rng.normal(0.0, 4.0, 4)       # above ϖ_max: clipped
        if f.trigger_t is None and t >= cut_t:
            return rng.normal(0.0, 4.0, 4)                             # motors cut (negative: clipped)
    thrust = weight * min(max(1.0 + 0.5 * (f.z_ref(t) - z) - 0.6 * vz, 0.0), 2.0)
    sign = 1.0 if x[6] >= 0.0 else -1.0
    tx = -0.5 * 2.0 * sign * x[7] - 0.1 * x[10] + f.bias_tx
    ty = -0.5 * 2.0 * sign * x[8] - 0.1 * x[11]
    tz = -0.02 * x[12]
    return np.array(mixer.rotor_speeds(thrust, tx, ty, tz)) + rng.normal(0.0, 4.0, 4)


def flights(airframe):
    default = FlightEnvelope.from_params({})
    other = dataclasses.replace(airframe, arm_length_m=0.25, drag_redraw_interval_s=0.0004,
                                drag_coefficient_range=(0.05, 0.09))
    quarter = dataclasses.replace(airframe, drag_redraw_interval_s=0.25)
    return [
        Flight("calm hop, soft landing, rest", Disturbances(), 3, default, ramp(1.0, 1.5, 1.8, 0.5)),
        Flight("steady wind, drop, lift on touchdown, crash", Disturbances(wind=WINDS[1], sensor=SENSORS[3]), 5,
               default, ramp(1.0, 2.0, 9.0, 0.0), drop=(2.4, 0.12, 0.15)),
        Flight("Dryden through the bins", Disturbances(wind=WINDS[2], sensor=SENSORS[2]), 7, default,
               ramp(3.0, 6.0, 2.6, 1.5)),
        Flight("gusts + light Dryden, noisy late odometry", Disturbances(wind=dataclasses.replace(
            WINDS[3], gust_start_s=(0.8, 1.2, 3.0), gust_length_s=(1.0, 0.6, 1.0), gust_amplitude_mps=(4.0, 3.0, 2.0),
            gust_azimuth_rad=(0.0, 1.5, -2.0)), sensor=SENSORS[1]), 11, default, ramp(1.5, 2.5, 3.0, 0.8)),
        # The fault starts exactly at a physics step between two ticks (1502 · 0.001 == 1.502).
        Flight("payload, inertia, slow motors, rotor 2 fault mid-run",
               Disturbances(mismatch=ModelMismatch(1.3, 1.2, 1.5, 2, 0.8, 1.502)), 13, default,
               ramp(1.0, 2.0, 3.0, 1.0)),
        Flight("other airframe, drag redrawn every 0.4 ms, leaves the volume",
               Disturbances(wind=WINDS[5], sensor=SENSORS[5]), 17,
               dataclasses.replace(default, volume_max_m=(100.0, 100.0, 3.0)), ramp(2.0, 8.0, 9.0, 0.0),
               airframe=other),
        # Rotor 4 faulty from t = 0.1 s, while still on the ground: the resting test's lift uses √e ϖ.
        Flight("tilting under a torque bias, rotor 4 weak from the start: lost attitude",
               Disturbances(mismatch=ModelMismatch(fault_rotor=4, fault_thrust_fraction=0.9, fault_start_s=0.1),
                            sensor=SENSORS[4]), 19,
               dataclasses.replace(default, max_tilt_rad=0.04), ramp(1.0, 2.0, 9.0, 0.0), airframe=quarter,
               bias_tx=0.03),
    ]


@pytest.mark.slow
def test_batch_plant_flies_like_each_scalar_plant(airframe):
    from rfpid_common.state_estimate import StateEstimate  # noqa: F401  (the scalar's type)

    fl = flights(airframe)
    frames = [f.airframe or airframe for f in fl]
    scalars = [f.dist.plant(a, 1000.0, f.seed) for f, a in zip(fl, frames)]
    sensors = [f.dist.sensor_model(f.seed) for f in fl]
    mixers = [RotorMixer(a.arm_length_m, a.thrust_coefficient, a.torque_coefficient, a.rotor_speed_max_radps)
              for a in frames]
    batch = BatchQuadrotorPlant(frames, 1000.0, [f.seed for f in fl], [f.dist.wind for f in fl],
                                [f.dist.mismatch for f in fl])
    bsens = BatchOdometrySensor.for_flights([f.dist.sensor for f in fl], [f.seed for f in fl])
    envelopes = [f.envelope for f in fl]
    rng = np.random.default_rng(4)
    seen = {"rest after flight": set(), "touchdown": set(), "contact with lift": set(), "touchdown under lift": set(),
            "fault": set(),
            "bins": set(), "gust": set(), "drag redraws": 0}
    reasons = set()
    ticks = 1500
    for k in range(ticks):
        t = k * TICK_STEPS * DT
        if k == 900:   # drop the first vehicle and reorder the rest, mid-flight
            keep = [3, 5, 2, 0, 6, 4]
            batch.take(np.array(keep))
            bsens.take(np.array(keep))
            fl, scalars, sensors, mixers, frames, envelopes = ([seq[i] for i in keep] for seq in
                                                               (fl, scalars, sensors, mixers, frames, envelopes))
        # The odometry handed out at this tick.
        got = bsens.measure(t, *batch.estimate_arrays(), batch.on_ground)
        truth = batch.estimate_arrays()
        for i, (p, s) in enumerate(zip(scalars, sensors)):
            e = p.estimate()
            for g, w, what in zip(truth, (e.position_m, e.quaternion_wxyz, e.velocity_body_mps,
                                          e.angular_velocity_radps),
                                  ("position", "quaternion", "body velocity", "rates")):
                close(g[i], w, f"true {what} of {fl[i].name} at tick {k}")
            m = s.measure(e, p.on_ground)
            for g, w, what in zip(got, (m.position_m, m.quaternion_wxyz, m.velocity_body_mps, m.angular_velocity_radps),
                                  ("position", "quaternion", "body velocity", "rates")):
                close(g[i], w, f"measured {what} of {fl[i].name} at tick {k}")
        cmd = np.array([command(f, p, mx, a, t, rng) for f, p, mx, a in zip(fl, scalars, mixers, frames)])
        bins_before = batch.wind._bin.copy() if batch.wind is not None and batch.wind._bin.size else None
        drag_before = batch.drag_k.copy()
        batch.advance(cmd, TICK_STEPS)
        for i, p in enumerate(scalars):
            for _ in range(TICK_STEPS):   # = p.advance(cmd[i], 0.004), one physics step at a time to see the branches
                was_ground, td_before = p.on_ground, p.touchdown_speed_mps
                p.advance(cmd[i], DT)
                if p.x[2] == 0.0 and not p.on_ground:   # the contact branch, thrust lifting
                    seen["contact with lift"].add(fl[i].name)
                    if p.touchdown_speed_mps != td_before:
                        seen["touchdown under lift"].add(fl[i].name)
                if p.touchdown_speed_mps > 0.0 and not was_ground and p.on_ground:
                    seen["touchdown"].add(fl[i].name)
                if p.on_ground and p.airborne_once:
                    seen["rest after flight"].add(fl[i].name)
            if p.rotor_effectiveness != (1.0, 1.0, 1.0, 1.0):
                seen["fault"].add(fl[i].name)
            if p.wind is not None and p.wind.gusts and any(p.wind.gust_mps(p.t_s)):
                seen["gust"].add(fl[i].name)
        seen["drag redraws"] += int(np.count_nonzero(batch.drag_k != drag_before))
        if bins_before is not None:
            seen["bins"] |= {fl[int(batch.wind._turb_idx[j])].name
                             for j in np.flatnonzero(batch.wind._bin != bins_before)}
        assert batch.step_count == scalars[0].step_count and batch.t_s == scalars[0].t_s
        for i, p in enumerate(scalars):
            what = f"{fl[i].name} at tick {k + 1}"
            close(batch.x[i], p.x, f"state of {what}")
            assert batch.on_ground[i] == p.on_ground, what
            assert batch.airborne_once[i] == p.airborne_once, what
            close(batch.touchdown_speed_mps[i], p.touchdown_speed_mps, f"touchdown speed of {what}")
            close(batch.wind_mps[i], p.wind_mps, f"wind of {what}")
            if p.wind is not None and p.wind.turbulent:   # bitwise: it depends on the state only through the bins
                assert np.array_equal(batch.wind.turbulence_mps[i], p.wind.turbulence_mps), what
            assert tuple(batch.rotor_effectiveness[i]) == p.rotor_effectiveness, what
            # after a step, drag_k is the coefficient of the new time (what the accelerometer reads then)
            close(batch.drag_k[i], p.drag.coefficient(p.step_count * p.dt_s), f"drag coefficient of {what}")
        expected = [(i, r) for i, r in ((i, e.violation(p)) for i, (e, p) in enumerate(zip(envelopes, scalars))) if r]
        assert batch.violations(envelopes) == expected, f"tick {k + 1}"
        reasons |= {r.split(":")[0] for _, r in expected}
    # The flight reached every branch it is meant to test.
    assert seen["rest after flight"] >= {"calm hop, soft landing, rest"}
    assert len(seen["touchdown"]) >= 2
    assert len(seen["contact with lift"]) >= 2    # at take-off (the thrust passing the weight)
    assert "steady wind, drop, lift on touchdown, crash" in seen["touchdown under lift"]
    assert seen["fault"] == {"payload, inertia, slow motors, rotor 2 fault mid-run",
                             "tilting under a torque bias, rotor 4 weak from the start: lost attitude"}
    assert len(seen["bins"]) >= 2 and seen["gust"] and seen["drag redraws"] > 100
    assert reasons == {"crashed", "left the flight volume", "lost attitude"}


def test_in_the_air_the_batch_is_the_scalar_to_the_last_bit(airframe):
    """Away from the ground and the gusts nothing but + − × / sqrt is computed (the turbulence's
    bin maps are the scalar's own numpy calls): the state must be bitwise equal, which is what
    guards the operation order of eq. (1)'s terms and of the RK4 stages (a reordering moves the
    last bits, far below any tolerance)."""
    other = dataclasses.replace(airframe, arm_length_m=0.2, thrust_coefficient=1.2e-5, drag_redraw_interval_s=0.003)
    frames = [airframe, other, airframe, other]
    winds = [WindConfig(), WINDS[1], WINDS[2], WINDS[3]]
    mismatches = [ModelMismatch(), ModelMismatch(1.2, 0.9, 1.4), ModelMismatch(fault_rotor=3, fault_thrust_fraction=0.7,
                                                                             fault_start_s=0.05), ModelMismatch()]
    seeds = [31, 32, 33, 34]
    n = len(frames)
    rng = np.random.default_rng(9)
    start = np.zeros((n, 17))
    start[:, 0:3] = rng.normal(0.0, 2.0, (n, 3)) + [0.0, 0.0, 20.0]
    start[:, 3:6] = rng.normal(0.0, 2.0, (n, 3))
    q = rng.normal(size=(n, 4)) * [1.0, 0.2, 0.2, 1.0]
    start[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    start[:, 10:13] = rng.normal(0.0, 1.0, (n, 3))
    start[:, 13:17] = rng.uniform(450.0, 650.0, (n, 4))
    scalars = []
    for i in range(n):
        p = Disturbances(wind=winds[i], mismatch=mismatches[i]).plant(frames[i], 1000.0, seeds[i])
        p.x = [float(v) for v in start[i]]
        p.on_ground = False
        scalars.append(p)
    batch = BatchQuadrotorPlant(frames, 1000.0, seeds, winds, mismatches)
    batch.x[:] = start
    batch.on_ground[:] = False
    for k in range(150):
        cmd = rng.uniform(400.0, 700.0, (n, 4))
        batch.advance(cmd, TICK_STEPS)
        for i, p in enumerate(scalars):
            p.advance(cmd[i], TICK_STEPS * DT)
            assert np.array_equal(batch.x[i], p.x), f"vehicle {i} at tick {k + 1}"
    assert min(p.x[2] for p in scalars) > 0.0 and not batch.on_ground.any()


def test_violations_give_the_scalar_reasons_for_every_kind(airframe):
    envelope = FlightEnvelope.from_params({})
    cases = {  # row: (state changes, airborne_once, touchdown speed)
        0: ({}, False, 0.0),                                          # sane, on the ground
        1: ({3: math.nan}, True, 0.0),                                # non-finite
        2: ({2: 5.0, 3: 1.5e3}, True, 0.0),                           # too fast
        3: ({2: 5.0, 12: 2.0e4}, True, 0.0),                          # spinning
        4: ({2: 5.0, 6: 0.0, 7: 1.0}, True, 0.0),                     # upside down
        5: ({}, True, 3.5),                                           # hard landing
        6: ({}, False, 3.5),                                          # "touchdown" before take-off: no crash
        7: ({0: -25.0, 2: 3.0}, True, 0.0),                           # outside in x
        8: ({1: 120.0, 2: 3.0}, True, 0.0),                           # outside in y
        9: ({2: 41.0}, True, 0.0),                                    # outside in z
        10: ({2: 3.0, 3: math.inf}, True, 0.0),
    }
    n = len(cases)
    batch = BatchQuadrotorPlant([airframe] * n, 1000.0, range(n), [WindConfig()] * n, [ModelMismatch()] * n)
    batch.advance(np.zeros((n, 4)), 3)
    expected = []
    for row, (changes, airborne, td) in cases.items():
        scalar = QuadrotorPlant(airframe, 1000.0, seed=row)
        scalar.advance([0.0] * 4, 0.003)
        x = scalar.x
        for c, v in changes.items():
            x[c] = v
            batch.x[row, c] = v
        scalar.x = x
        scalar.airborne_once, batch.airborne_once[row] = airborne, airborne
        scalar.touchdown_speed_mps, batch.touchdown_speed_mps[row] = td, td
        reason = envelope.violation(scalar)
        if reason is not None:
            expected.append((row, reason))
    got = batch.violations([envelope] * n)
    assert got == expected
    assert [r for r, _ in got] == [1, 2, 3, 4, 5, 7, 8, 9, 10]


def test_a_diverging_vehicle_diverges_as_the_scalar_and_leaves_the_others_alone(airframe):
    """A NaN command (a controller gone bad): the scalar's NaN semantics (a NaN height takes the
    contact branch, Python's max/min keep the NaN) hold row by row, and the envelope reports it.
    With turbulence the scalar WindField raises on a NaN altitude (int(nan)); the batch keeps that
    vehicle's bin instead, so one bad flight does not stop the others."""
    n = 3
    envelope = FlightEnvelope.from_params({})
    winds = [WindConfig(), WindConfig(), WINDS[2]]
    scalars = [Disturbances(wind=w).plant(airframe, 1000.0, s) for w, s in zip(winds[:2], (1, 2))]
    batch = BatchQuadrotorPlant([airframe] * n, 1000.0, [1, 2, 3], winds, [ModelMismatch()] * n)
    hover = airframe.hover_rotor_speed_radps
    for k in range(60):
        cmd = np.full((n, 4), 1.2 * hover)
        if k >= 40:
            cmd[0, 1] = math.nan
            cmd[2, 2] = math.nan
        batch.advance(cmd, TICK_STEPS)
        for i, p in enumerate(scalars):
            p.advance(cmd[i], TICK_STEPS * DT)
            close(batch.x[i], p.x, f"vehicle {i} at tick {k + 1}")
            assert batch.on_ground[i] == p.on_ground and batch.airborne_once[i] == p.airborne_once
        expected = [(i, r) for i, r in ((i, envelope.violation(p)) for i, p in enumerate(scalars)) if r]
        got = batch.violations([envelope] * n)
        assert got[:len(expected)] == expected
    assert not np.isfinite(batch.x[0]).all() and np.isfinite(batch.x[1]).all()
    assert [r for r, _ in got] == [0, 2] and got[1][1].startswith("diverged: non-finite state")


def test_batch_plant_take_keeps_rows_and_refuses_repeats(airframe):
    n = 3
    batch = BatchQuadrotorPlant([airframe] * n, 1000.0, [1, 2, 3], [WINDS[2]] * n, [ModelMismatch()] * n)
    batch.advance(np.full((n, 4), 600.0) + np.arange(n)[:, None], 20)
    x = batch.x.copy()
    batch.take(np.array([2, 0]))
    assert np.array_equal(batch.x, x[[2, 0]]) and batch.n == 2
    batch.advance(np.full((2, 4), 600.0), 4)
    with pytest.raises(ValueError):
        batch.take(np.array([1, 1]))
