"""The odometry the controllers see (rfpid_sim.odometry_sensor): Gaussian noise, latency, land detector.

Quaternion algebra for the expectations is written out here with numpy (Hamilton product,
exponential and logarithm of a rotation), not taken from the module.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.parameter_spec import ConfigError
from rfpid_common.seed_streams import SENSOR_NOISE, stream_seed
from rfpid_common.state_estimate import StateEstimate
from rfpid_sim.disturbances import Disturbances
from rfpid_sim.odometry_sensor import OdometrySensor, SensorConfig, perturb_quaternion

TICK = 0.004


def qmul(a, b):
    aw, av = a[0], np.asarray(a[1:], float)
    bw, bv = b[0], np.asarray(b[1:], float)
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def qconj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]], float)


def qexp(rotvec):
    rotvec = np.asarray(rotvec, float)
    angle = np.linalg.norm(rotvec)
    if angle == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * rotvec / angle])


def qlog(q):
    """Rotation vector of a unit quaternion (the short way round)."""
    q = np.asarray(q, float)
    if q[0] < 0.0:
        q = -q
    s = np.linalg.norm(q[1:])
    if s == 0.0:
        return np.zeros(3)
    return 2.0 * math.atan2(s, q[0]) * q[1:] / s


def unit(q):
    q = np.asarray(q, float)
    return q / np.linalg.norm(q)


Q_TILTED = tuple(unit([0.9, 0.2, -0.3, 0.25]))


def sample(k: int, z: float = 10.0) -> StateEstimate:
    """A distinct, noise-free odometry sample for tick k."""
    return StateEstimate(k * TICK, (0.1 * k, -0.2 * k, z + 0.01 * k),
                         tuple(unit([1.0, 0.01 * k, -0.02 * k, 0.005 * k])),
                         (1.0 + k, 2.0 - k, 0.5 * k), (0.3 * k, -0.1 * k, 0.05 * k))


NOISY = SensorConfig(position_noise_m=0.02, velocity_noise_mps=0.05, attitude_noise_rad=0.0087, rate_noise_radps=0.02)


# ------------------------------------------------------------------ ideal, latency
def test_ideal_sensor_hands_out_the_true_state():
    sensor = OdometrySensor(SensorConfig(), seed=3)
    assert SensorConfig().is_ideal
    for k in range(5):
        est = sample(k)
        for on_ground in (False, True):
            out = sensor.measure(est, on_ground)
            assert out == est and out is est


@pytest.mark.parametrize("n", [1, 2, 5])
def test_latency_delays_the_sample_by_n_ticks_with_the_current_stamp(n):
    sensor = OdometrySensor(SensorConfig(latency_ticks=n), seed=3)
    assert not sensor.config.is_ideal
    for k in range(20):
        out = sensor.measure(sample(k), False)
        src = sample(max(k - n, 0))
        assert out.t_s == k * TICK                                  # tick k's stamp
        assert out.position_m == src.position_m                     # tick k − n's numbers (the first before n)
        assert out.quaternion_wxyz == src.quaternion_wxyz
        assert out.velocity_body_mps == src.velocity_body_mps
        assert out.angular_velocity_radps == src.angular_velocity_radps


def test_latency_delays_the_noisy_measurement_taken_at_its_own_tick():
    """With noise and a latency of 2, tick k hands out what a latency-free sensor of the same seed
    handed out at tick k − 2: the noise is drawn when the sample is measured."""
    late = OdometrySensor(SensorConfig(**{**NOISY.__dict__, "latency_ticks": 2}), seed=9)
    now = OdometrySensor(NOISY, seed=9)
    prompt = [now.measure(sample(k), False) for k in range(30)]
    for k in range(30):
        out = late.measure(sample(k), False)
        src = prompt[max(k - 2, 0)]
        assert out.t_s == k * TICK
        assert (out.position_m, out.quaternion_wxyz, out.velocity_body_mps, out.angular_velocity_radps) == \
            (src.position_m, src.quaternion_wxyz, src.velocity_body_mps, src.angular_velocity_radps)


# ------------------------------------------------------------------ noise statistics
N_TICKS = 20_000


@pytest.fixture(scope="module")
def noise():
    """Per tick: position, body-velocity, attitude-rotation-vector and rate errors (12 numbers)."""
    sensor = OdometrySensor(NOISY, seed=21)
    truth = StateEstimate(0.0, (1.0, -2.0, 10.0), Q_TILTED, (0.5, -0.4, 0.3), (0.1, 0.2, -0.3))
    qt_inv = qconj(truth.quaternion_wxyz)
    rows, norms = [], []
    for k in range(N_TICKS):
        out = sensor.measure(truth, False)
        norms.append(math.sqrt(sum(c * c for c in out.quaternion_wxyz)))
        rows.append(np.concatenate([np.subtract(out.position_m, truth.position_m),
                                    np.subtract(out.velocity_body_mps, truth.velocity_body_mps),
                                    qlog(qmul(qt_inv, out.quaternion_wxyz)),
                                    np.subtract(out.angular_velocity_radps, truth.angular_velocity_radps)]))
    return np.array(rows), np.array(norms)


SIGMAS = [0.02] * 3 + [0.05] * 3 + [0.0087] * 3 + [0.02] * 3


def test_noise_has_the_stated_standard_deviation_and_zero_mean(noise):
    """Over 20 000 ticks the sample std has a relative standard error of 1/√(2N) = 0.5 %: ±3 % is
    6 of them; the mean's standard error is σ/√N = 0.007 σ: |mean| < 0.035 σ is 5 of them."""
    errors, _ = noise
    std = errors.std(axis=0)
    mean = errors.mean(axis=0)
    for i, sigma in enumerate(SIGMAS):
        assert std[i] == pytest.approx(sigma, rel=0.03), (i, std[i], sigma)
        assert abs(mean[i]) < 0.035 * sigma, (i, mean[i], sigma)


def test_noise_components_are_independent(noise):
    """Twelve separate draws per tick: |ρ| between any two error components below 5/√N = 0.035."""
    errors, _ = noise
    c = np.corrcoef(errors.T)
    off = c[~np.eye(12, dtype=bool)]
    assert np.abs(off).max() < 0.035, np.abs(off).max()


def test_attitude_error_angle_is_that_of_a_3d_gaussian(noise):
    """angle(q_in⁻¹ ⊗ q_out) = |δθ|, δθ ~ N(0, σ² I₃): RMS √3 σ (relative standard error of the
    RMS ≈ ½√(2·3/9/N) = 0.3 %; ±2 %), and q_out is unit."""
    errors, norms = noise
    angle = np.linalg.norm(errors[:, 6:9], axis=1)
    rms = math.sqrt(float(np.mean(angle ** 2)))
    assert rms == pytest.approx(math.sqrt(3.0) * 0.0087, rel=0.02)
    assert np.abs(norms - 1.0).max() < 1e-12


def test_attitude_noise_is_a_body_frame_rotation():
    """perturb_quaternion(q, δθ) = q ⊗ exp(½ δθ) (body frame, right-multiplied), not exp ⊗ q."""
    dtheta = (0.05, -0.02, 0.03)
    got = np.array(perturb_quaternion(Q_TILTED, dtheta))
    body = qmul(Q_TILTED, qexp(dtheta))
    world = qmul(qexp(dtheta), Q_TILTED)
    assert np.allclose(got, body, atol=1e-14)
    assert np.linalg.norm(body - world) > 1e-2                       # the two readings differ here
    assert perturb_quaternion(Q_TILTED, (0.0, 0.0, 0.0)) == Q_TILTED


# ------------------------------------------------------------------ land detector
def test_on_the_ground_the_output_is_the_input():
    sensor = OdometrySensor(NOISY, seed=4)
    grounded = StateEstimate(0.5, (1.0, 2.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for _ in range(50):
        out = sensor.measure(grounded, True)
        assert out == grounded and out.on_ground


def test_airborne_never_reads_z_at_or_below_zero():
    """z = 1e-4 m with σ_p = 0.02 m: half the raw readings would be negative (P(z ≤ 0) ≈ 0.5)."""
    sensor = OdometrySensor(SensorConfig(position_noise_m=0.02), seed=5)
    est = StateEstimate(0.0, (0.0, 0.0, 1e-4), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    zs = [sensor.measure(est, False).position_m[2] for _ in range(5000)]
    assert min(zs) > 0.0
    assert sum(z < 1e-4 for z in zs) > 2000                          # the noise does push it down


# ------------------------------------------------------------------ the stream
def test_same_seed_same_output_different_seed_different():
    a, b, c = (OdometrySensor(NOISY, seed=s) for s in (8, 8, 9))
    for k in range(100):
        oa, ob, oc = (s.measure(sample(k), False) for s in (a, b, c))
        assert oa == ob and oa.position_m != oc.position_m


@pytest.mark.parametrize("latency", [0, 2])
def test_grounded_ticks_do_not_shift_the_stream(latency):
    """Draws happen every tick, grounded or not: a sensor grounded for the first 40 ticks gives,
    from then on, exactly the noise of one that was airborne all along."""
    cfg = SensorConfig(**{**NOISY.__dict__, "latency_ticks": latency})
    always, late = OdometrySensor(cfg, seed=13), OdometrySensor(cfg, seed=13)
    for k in range(200):
        oa = always.measure(sample(k), False)
        ol = late.measure(sample(k), k < 40)
        if k >= 40 + latency:
            assert ol == oa, k
        elif k == 10:
            assert ol.position_m == sample(max(k - latency, 0)).position_m   # grounded: the truth
    # Across the 1024-tick refill of the noise block too.
    for k in range(200, 2100):
        assert late.measure(sample(k), False) == always.measure(sample(k), False)


def test_disturbances_build_the_sensor_on_its_own_stream():
    d = Disturbances(sensor=NOISY)
    a, b = d.sensor_model(17), OdometrySensor(NOISY, stream_seed(17, SENSOR_NOISE))
    for k in range(20):
        assert a.measure(sample(k), False) == b.measure(sample(k), False)


# ------------------------------------------------------------------ parameters
@pytest.mark.parametrize("values, key", [
    ({"latency_ticks": 2.0}, "sensor.latency_ticks"),
    ({"latency_ticks": -1}, "sensor.latency_ticks"),
    ({"position_noise_m": -0.01}, "sensor.position_noise_m"),
    ({"velocity_noise_mps": 1}, "sensor.velocity_noise_mps"),
    ({"attitude_noise_rad": 2.0}, "sensor.attitude_noise_rad"),
    ({"rate_noise": 0.02}, "sensor.rate_noise"),
])
def test_sensor_config_refusals_name_the_key(values, key):
    with pytest.raises(ConfigError) as err:
        SensorConfig.from_params({"sensor": values})
    assert err.value.key == key and "\n" not in str(err.value)


def test_sensor_config_reads_the_noisy_values():
    cfg = SensorConfig.from_params({"sensor": {"position_noise_m": 0.02, "velocity_noise_mps": 0.05,
                                               "attitude_noise_rad": 0.0087, "rate_noise_radps": 0.02,
                                               "latency_ticks": 2}})
    assert cfg == SensorConfig(0.02, 0.05, 0.0087, 0.02, 2)


# ------------------------------------------------------------------ any input
finite = st.floats(-1e6, 1e6)
vec3 = st.tuples(finite, finite, finite)
quat = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: math.sqrt(sum(c * c for c in q)) > 0.1)


@settings(max_examples=200, deadline=None)
@given(p=vec3, v=vec3, w=vec3, q=quat, sp=st.floats(0.0, 10.0), sv=st.floats(0.0, 10.0), sa=st.floats(0.0, 1.0),
       sr=st.floats(0.0, 10.0), latency=st.integers(0, 4), seed=st.integers(0, 2**31 - 1),
       grounded=st.lists(st.booleans(), min_size=1, max_size=8))
def test_any_finite_input_gives_finite_output_and_unit_quaternions(p, v, w, q, sp, sv, sa, sr, latency, seed, grounded):
    cfg = SensorConfig.from_params({"sensor": {"position_noise_m": sp, "velocity_noise_mps": sv,
                                               "attitude_noise_rad": sa, "rate_noise_radps": sr,
                                               "latency_ticks": latency}})
    sensor = OdometrySensor(cfg, seed)
    qn = tuple(unit(q))
    for k, on_ground in enumerate(grounded):
        z = 0.0 if on_ground else p[2]
        est = StateEstimate(k * TICK, (p[0], p[1], z), qn, v, w)
        out = sensor.measure(est, on_ground)
        assert out.t_s == est.t_s
        assert out.is_finite
        assert abs(math.sqrt(sum(c * c for c in out.quaternion_wxyz)) - 1.0) < 1e-12
        if not cfg.is_ideal and k >= latency and not grounded[k - latency]:
            assert out.position_m[2] > 0.0                           # airborne when measured: z > 0


# ------------------------------------------------------------------ the kernel against the oracle
# oracles.odometry_sensor_reference is the pre-kernel OdometrySensor. The kernel keeps its operation
# order, and its sin, cos and sqrt are the C library's as CPython's math's are: bitwise equality.
def reference(cfg, seed):
    from oracles.odometry_sensor_reference import ReferenceOdometrySensor
    return ReferenceOdometrySensor(cfg, seed)


ORACLE_SENSORS = [
    SensorConfig(),                                   # ideal
    SensorConfig(0.02, 0.05, 0.0087, 0.02, 2),        # the noisy scenario
    SensorConfig(0.01, 0.0, 0.0, 0.03, 0),            # noise, no latency, no attitude noise (δθ = 0)
    SensorConfig(latency_ticks=3),                    # latency only
    SensorConfig(0.05, 0.1, 0.02, 0.05, 1),
    SensorConfig(0.0, 0.0, 0.05, 0.0, 5),
    SensorConfig(3.0, 0.0, 0.0, 0.0, 0),              # large position noise: the z clamp often
]


def random_truths(rng, n):
    """n true states, some on the ground (z = 0), some just above it (the clamp), some high."""
    p = rng.normal(0.0, 3.0, (n, 3))
    p[:, 2] = np.abs(p[:, 2]) * rng.choice([0.0, 1.0, 1e-7], n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return p, q, rng.normal(0.0, 2.0, (n, 3)), rng.normal(0.0, 1.0, (n, 3)), rng.random(n) < 0.3


def as_estimate(t, p, q, v, w):
    return StateEstimate(t, tuple(p.tolist()), tuple(q.tolist()), tuple(v.tolist()), tuple(w.tolist()))


def fields(est):
    return est.position_m, est.quaternion_wxyz, est.velocity_body_mps, est.angular_velocity_radps


@pytest.mark.parametrize("sensor_module", ["compiled", "plain"])
def test_odometry_sensor_is_the_reference_bit_for_bit(sensor_module):
    """Every config, grounded and airborne ticks, across the scalar's 1024-tick noise-block refill:
    the same numbers to the last bit. ``plain``: the kernel as plain Python (NUMBA_DISABLE_JIT)."""
    if sensor_module == "plain":
        from plain_python import load_without_jit
        module, ticks = load_without_jit("rfpid_sim.odometry_sensor"), 150
    else:
        from rfpid_sim import odometry_sensor as module
        ticks = 1100
    n = len(ORACLE_SENSORS)
    sensors = [module.OdometrySensor(c, 70 + i) for i, c in enumerate(ORACLE_SENSORS)]
    oracles = [reference(c, 70 + i) for i, c in enumerate(ORACLE_SENSORS)]
    rng = np.random.default_rng(6)
    for k in range(ticks):
        p, q, v, w, ground = random_truths(rng, n)
        for i, (s, o) in enumerate(zip(sensors, oracles)):
            est = as_estimate(k * TICK, p[i], q[i], v[i], w[i])
            got, expected = s.measure(est, bool(ground[i])), o.measure(est, bool(ground[i]))
            assert got.t_s == expected.t_s and fields(got) == fields(expected), (k, ORACLE_SENSORS[i])


def test_batch_sensor_rows_are_the_reference_bit_for_bit():
    """N = 7 rows (a reordered subset kept on the way, latency rings included): row i is reference
    sensor i at every tick, bitwise; the outputs are new arrays each tick."""
    from rfpid_sim.odometry_sensor import BatchOdometrySensor
    n = len(ORACLE_SENSORS)
    seeds = list(range(80, 80 + n))
    batch = BatchOdometrySensor(ORACLE_SENSORS, seeds)
    oracles = [reference(c, s) for c, s in zip(ORACLE_SENSORS, seeds)]
    rng = np.random.default_rng(7)
    previous = None
    for k in range(400):
        if k == 170:
            keep = [4, 1, 6, 5, 0, 3]
            batch.take(keep)
            oracles = [oracles[i] for i in keep]
        if k == 300:
            keep = [2, 0]
            batch.take(np.array(keep))
            oracles = [oracles[i] for i in keep]
        p, q, v, w, ground = random_truths(rng, len(oracles))
        got = batch.measure(k * TICK, p, q, v, w, ground)
        for i, o in enumerate(oracles):
            expected = o.measure(as_estimate(k * TICK, p[i], q[i], v[i], w[i]), bool(ground[i]))
            assert tuple(tuple(g[i].tolist()) for g in got) == fields(expected), (k, i)
        if previous is not None and len(previous[0]) == len(got[0]):
            assert not np.shares_memory(previous[0], got[0])
        previous = got


@settings(max_examples=100, deadline=None)
@given(sp=st.floats(0.0, 10.0), sv=st.floats(0.0, 10.0), sa=st.floats(0.0, 1.0), sr=st.floats(0.0, 10.0),
       latency=st.integers(0, 6), seed=st.integers(0, 2**32 - 1), grounded=st.lists(st.booleans(), max_size=20),
       z=st.sampled_from([0.0, 1e-9, 1e-6, 0.5, 100.0]), p=vec3, v=vec3, w=vec3, q=quat)
def test_any_sensor_is_the_reference_bit_for_bit(sp, sv, sa, sr, latency, seed, grounded, z, p, v, w, q):
    from rfpid_sim.odometry_sensor import BatchOdometrySensor
    cfg = SensorConfig(sp, sv, sa, sr, latency)
    sensor, oracle = OdometrySensor(cfg, seed), reference(cfg, seed)
    batch = BatchOdometrySensor([SensorConfig(), cfg], [0, seed])
    qn = tuple(unit(q))
    for k, on_ground in enumerate(grounded):
        est = StateEstimate(k * TICK, (p[0], p[1], 0.0 if on_ground else z), qn, v, w)
        expected = oracle.measure(est, on_ground)
        assert fields(sensor.measure(est, on_ground)) == fields(expected)
        rows = batch.measure(k * TICK, np.array([est.position_m] * 2), np.array([qn] * 2), np.array([v] * 2),
                             np.array([w] * 2), np.array([False, on_ground]))
        assert tuple(tuple(r[1].tolist()) for r in rows) == fields(expected)
        assert tuple(tuple(r[0].tolist()) for r in rows) == fields(est)      # the ideal row: the truth


@settings(max_examples=300, deadline=None)
@given(q=quat, dtheta=st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_perturb_quaternion_is_the_references_bit_for_bit(q, dtheta):
    from oracles.odometry_sensor_reference import perturb_quaternion as ref_perturb

    from rfpid_sim.odometry_sensor import perturb_quaternion_rows
    assert perturb_quaternion(q, dtheta) == ref_perturb(q, dtheta)
    rows = perturb_quaternion_rows(np.array([q, q]).T, np.array([dtheta, (0.0, 0.0, 0.0)]).T)
    assert tuple(rows[:, 0].tolist()) == ref_perturb(q, dtheta) and tuple(rows[:, 1].tolist()) == q


def test_batch_sensor_take_refuses_repeats_and_keeps_ideal_rows():
    from rfpid_sim.odometry_sensor import BatchOdometrySensor
    batch = BatchOdometrySensor([SensorConfig(), NOISY], [1, 2])
    with pytest.raises(ValueError):
        batch.take([1, 1])
    batch.take([0])
    p = np.array([[1.0, 2.0, 3.0]])
    got = batch.measure(0.0, p, np.array([[1.0, 0.0, 0.0, 0.0]]), np.zeros((1, 3)), np.zeros((1, 3)), [False])
    assert np.array_equal(got[0], p) and batch.n == 1
