"""Metric formulas and the paired comparison, checked against numbers worked out by hand.

Each flight here is a handful of samples whose metrics are written out below as literals or
plain arithmetic (never by calling ``compute_metrics`` or its helpers), so a wrong formula —
RMSE without its square root, a length that is not a polyline, effort not relative to hover,
saturation counting rotors instead of ticks, attitude error not wrapped, a box distance that
is not Euclidean, a normal quantile instead of Student's t — fails here even when it agrees
with itself everywhere else (docs/architecture.md, "Departures from the paper", Table 3 metric).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfpid_experiments.analysis_report import summarise
from rfpid_experiments.comparison import paired_rmse_difference
from rfpid_experiments.flight_metrics import ActuatorLimits, FlightSamples, compute_metrics, error_ranges

HOVER = 500.0
LIMITS = ActuatorLimits(rotor_speed_max_radps=1000.0, thrust_min_n=1.0, thrust_max_n=20.0,
                        hover_rotor_speed_radps=HOVER)

# ------------------------------------------------------------------ a four-sample flight

# Reference: three straight legs of 3, 4 and 3 m (length 10 m).
REFERENCE = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [3.0, 4.0, 1.0], [0.0, 4.0, 1.0]])
# Error = reference − flown: |e| = 0.5, 0, 0.5, 0 (a 3-4-5 triangle scaled by 0.1, twice).
ERROR = np.array([[0.3, 0.4, 0.0], [0.0, 0.0, 0.0], [0.0, -0.3, 0.4], [0.0, 0.0, 0.0]])
FLOWN = REFERENCE - ERROR   # (-0.3, -0.4, 1), (3, 0, 1), (3, 4.3, 0.6), (0, 4, 1)
# Rotor commands: hover ± 30 / 40 rad/s on two rotors of two samples, hover elsewhere.
ROTORS = HOVER + np.array([[30.0, -40.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                           [0.0, 0.0, 30.0, -40.0], [0.0, 0.0, 0.0, 0.0]])
# Attitude: roll and pitch errors plain, yaw errors across ±π (they must wrap).
EULER_SETPOINT = np.array([[0.1, 0.0, 3.1], [-0.2, 0.3, -3.0], [0.05, -0.1, 0.0], [0.0, 0.2, 0.01]])
EULER = np.array([[0.0, 0.0, -3.1], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def flight(**override) -> FlightSamples:
    fields = dict(t_s=np.array([0.0, 0.1, 0.2, 0.3]), position_m=FLOWN, reference_m=REFERENCE,
                  euler_rad=EULER, euler_setpoint_rad=EULER_SETPOINT, rotor_command_radps=ROTORS,
                  thrust_setpoint_n=np.full(4, 10.0))
    fields.update(override)
    return FlightSamples(**fields)


def test_rmse_is_the_root_of_the_mean_squared_error():
    m = compute_metrics(flight(), LIMITS)
    # 3-D: squared distances 0.25, 0, 0.25, 0 → mean 0.125 → RMSE √0.125 = 0.3536 m
    # (the mean square, 0.125, and the mean distance, 0.25, are both different numbers).
    assert m["rmse_m"] == pytest.approx(math.sqrt((0.25 + 0.0 + 0.25 + 0.0) / 4), abs=1e-12)
    assert m["rmse_m"] == pytest.approx(0.35355339059327373, abs=1e-12)
    # Per axis: x 0.3, 0, 0, 0 → √(0.09/4) = 0.15; y 0.4, 0, −0.3, 0 → √(0.25/4) = 0.25;
    # z 0, 0, 0.4, 0 → √(0.16/4) = 0.2 (mean squares would be 0.0225, 0.0625, 0.04).
    assert m["rmse_xyz_m"] == pytest.approx([0.15, 0.25, 0.2], abs=1e-12)
    assert m["max_error_m"] == pytest.approx(0.5, abs=1e-12)


def test_lengths_are_polylines_through_the_samples():
    m = compute_metrics(flight(), LIMITS)
    assert m["reference_length_m"] == pytest.approx(3.0 + 4.0 + 3.0, abs=1e-12)   # not the 4 m end to end
    # Flown legs: (−0.3, −0.4, 1) → (3, 0, 1) → (3, 4.3, 0.6) → (0, 4, 1).
    flown = math.sqrt(3.3 ** 2 + 0.4 ** 2) + math.sqrt(4.3 ** 2 + 0.4 ** 2) + math.sqrt(3.0 ** 2 + 0.3 ** 2 + 0.4 ** 2)
    assert flown == pytest.approx(3.32415 + 4.31856 + 3.04138, abs=2e-5)   # √11.05 + √18.65 + √9.25
    assert m["flown_length_m"] == pytest.approx(flown, abs=1e-12)
    assert m["length_ratio"] == pytest.approx(flown / 10.0, abs=1e-12)


def test_control_effort_is_the_rms_of_the_rotor_command_minus_hover():
    m = compute_metrics(flight(), LIMITS)
    # 16 entries, squares 900 + 1600 + 900 + 1600 = 5000 → √(5000/16) = √312.5 = 17.678 rad/s
    # (not the mean deviation −1.25, not the mean square 312.5, not ~500 without the hover offset).
    assert m["control_effort_rms_radps"] == pytest.approx(math.sqrt(5000.0 / 16.0), abs=1e-12)
    assert m["control_effort_rms_radps"] == pytest.approx(17.67766952966369, abs=1e-12)


def test_attitude_error_is_setpoint_minus_actual_wrapped_to_pi():
    ranges = compute_metrics(flight(), LIMITS)["attitude_error_range_rad"]
    assert ranges["roll"] == pytest.approx([-0.2, 0.1], abs=1e-12)    # setpoint − actual, not the reverse
    assert ranges["pitch"] == pytest.approx([-0.1, 0.3], abs=1e-12)
    # Yaw: 3.1 − (−3.1) = 6.2 wraps to 6.2 − 2π = −0.0832; −3.0 − 3.0 = −6.0 wraps to 2π − 6.0 = 0.2832.
    assert ranges["yaw"] == pytest.approx([6.2 - 2.0 * math.pi, 2.0 * math.pi - 6.0], abs=1e-12)


def test_nothing_saturated_and_no_obstacles():
    m = compute_metrics(flight(), LIMITS)
    assert m["saturation_time_s"] == 0.0
    assert m["min_obstacle_distance_m"] is None


def test_saturation_time_counts_ticks_with_a_rotor_at_a_limit_or_the_thrust_at_a_bound():
    """ActuatorLimits.saturated: a rotor at 0 or at its top speed, or the thrust at either bound.
    Each kind alone saturates one tick; the time is saturated ticks × the median tick period."""
    rotors = np.array([
        [0.0, 0.0, 500.0, 500.0],      # 0: two rotors stopped (one tick, not two)
        [500.0, 1000.0, 500.0, 500.0],  # 1: a rotor at top speed
        [500.0, 500.0, 500.0, 500.0],  # 2: thrust at its floor
        [500.0, 500.0, 500.0, 500.0],  # 3: thrust at its ceiling
        [1.0, 999.0, 500.0, 500.0],    # 4: close to both rotor limits, not at them
        [500.0, 500.0, 500.0, 500.0],  # 5: nothing
    ])
    thrust = np.array([10.0, 10.0, 1.0, 20.0, 19.9, 1.1])
    # Tick periods 0.02 s except one 0.03 s gap: the median period is 0.02 s (the mean would be 0.022).
    t = np.array([0.0, 0.02, 0.04, 0.06, 0.08, 0.11])
    n = len(t)
    s = flight(t_s=t, position_m=np.zeros((n, 3)), reference_m=np.zeros((n, 3)), euler_rad=np.zeros((n, 3)),
               euler_setpoint_rad=np.zeros((n, 3)), rotor_command_radps=rotors, thrust_setpoint_n=thrust)
    assert compute_metrics(s, LIMITS)["saturation_time_s"] == pytest.approx(4 * 0.02, abs=1e-12)


def test_min_obstacle_distance_is_euclidean_to_the_nearest_box():
    # Box A: 1 m beyond (3, 0, 1) in x only. Box B: its corner (−0.5, −0.7, 0.4) is
    # (0.2, 0.3, 0.6) from (−0.3, −0.4, 1): √(0.04 + 0.09 + 0.36) = 0.7 m, the closest approach
    # (per-axis maximum 0.6 and sum 1.1 would be the Chebyshev and L1 distances).
    box_a = (np.array([4.0, -1.0, 0.0]), np.array([5.0, 1.0, 2.0]))
    box_b = (np.array([-2.0, -2.0, 0.0]), np.array([-0.5, -0.7, 0.4]))
    assert compute_metrics(flight(), LIMITS, [box_a, box_b])["min_obstacle_distance_m"] == pytest.approx(0.7, abs=1e-12)
    assert compute_metrics(flight(), LIMITS, [box_a])["min_obstacle_distance_m"] == pytest.approx(1.0, abs=1e-12)
    # Inside a box: 0. (3, 4.3, 0.6) lies inside this one.
    box_c = (np.array([2.5, 4.0, 0.0]), np.array([3.5, 5.0, 1.0]))
    assert compute_metrics(flight(), LIMITS, [box_a, box_c])["min_obstacle_distance_m"] == 0.0


def test_saturation_tolerance_is_1e_9_inclusive_at_every_limit():
    """ActuatorLimits.saturated, tick by tick: within 1e-9 of a limit (the bound itself included)
    counts, 2e-9 away does not, for a rotor at 0, a rotor at its top speed and both thrust bounds."""
    hover = [500.0, 500.0, 500.0]
    rotors = np.array([
        [1e-9] + hover,             # 0: a rotor exactly 1e-9 above 0: saturated
        [2e-9] + hover,             # 1: 2e-9 above 0: not
        [1000.0 - 1e-9] + hover,    # 2: exactly 1e-9 below the top speed: saturated
        [1000.0 - 2e-9] + hover,    # 3: 2e-9 below: not
        [500.0] + hover,            # 4: thrust exactly 1e-9 above its floor: saturated
        [500.0] + hover,            # 5: thrust 2e-9 above its floor: not
        [500.0] + hover,            # 6: thrust exactly 1e-9 below its ceiling: saturated
        [500.0] + hover,            # 7: thrust 2e-9 below its ceiling: not
    ])
    thrust = np.array([10.0, 10.0, 10.0, 10.0, 1.0 + 1e-9, 1.0 + 2e-9, 20.0 - 1e-9, 20.0 - 2e-9])
    n = len(thrust)
    s = flight(t_s=0.01 * np.arange(n), position_m=np.zeros((n, 3)), reference_m=np.zeros((n, 3)),
               euler_rad=np.zeros((n, 3)), euler_setpoint_rad=np.zeros((n, 3)), rotor_command_radps=rotors,
               thrust_setpoint_n=thrust)
    assert LIMITS.saturated(s).tolist() == [True, False, True, False, True, False, True, False]
    assert compute_metrics(s, LIMITS)["saturation_time_s"] == pytest.approx(4 * 0.01, abs=1e-12)


def test_two_sample_flight():
    """Two samples: each length is the one segment, the tick period the one difference of t."""
    # Reference (0, 0, 1) → (0.3, 0.4, 1): 0.5 m (shorter than 1 m, still a length). Flown
    # (0, 0, 1) → (0, 0, 1.2): 0.2 m. Ratio 0.2 / 0.5 = 0.4. The second tick has the thrust at its
    # ceiling: 1 saturated tick × 0.05 s.
    s = flight(t_s=np.array([1.0, 1.05]), reference_m=np.array([[0.0, 0.0, 1.0], [0.3, 0.4, 1.0]]),
               position_m=np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.2]]), euler_rad=np.zeros((2, 3)),
               euler_setpoint_rad=np.zeros((2, 3)), rotor_command_radps=np.full((2, 4), HOVER),
               thrust_setpoint_n=np.array([10.0, 20.0]))
    m = compute_metrics(s, LIMITS)
    assert m["reference_length_m"] == pytest.approx(0.5, abs=1e-12)
    assert m["flown_length_m"] == pytest.approx(0.2, abs=1e-12)
    assert m["length_ratio"] == pytest.approx(0.4, abs=1e-12)
    assert m["saturation_time_s"] == pytest.approx(0.05, abs=1e-12)
    # Error (0, 0, 0), (0.3, 0.4, −0.2): |e|² = 0, 0.29 → RMSE √0.145, max √0.29.
    assert m["rmse_m"] == pytest.approx(math.sqrt(0.29 / 2), abs=1e-12)
    assert m["max_error_m"] == pytest.approx(math.sqrt(0.29), abs=1e-12)


def test_one_sample_flight():
    """One sample: no segment (lengths 0, ratio undefined: None, JSON null), no tick period (saturation time 0
    even though the one tick is saturated), every range the one error."""
    s = flight(t_s=np.array([2.0]), reference_m=np.array([[1.0, 2.0, 3.5]]), position_m=np.array([[1.0, 2.0, 3.0]]),
               euler_rad=np.array([[0.1, 0.0, 0.0]]), euler_setpoint_rad=np.array([[0.3, -0.1, 0.05]]),
               rotor_command_radps=np.array([[0.0, HOVER, HOVER, HOVER]]), thrust_setpoint_n=np.array([10.0]))
    m = compute_metrics(s, LIMITS)
    assert m["reference_length_m"] == 0.0 and m["flown_length_m"] == 0.0
    assert m["length_ratio"] is None
    assert m["saturation_time_s"] == 0.0
    assert m["rmse_m"] == pytest.approx(0.5, abs=1e-12) and m["max_error_m"] == pytest.approx(0.5, abs=1e-12)
    expected = {"roll": [0.2, 0.2], "pitch": [-0.1, -0.1], "yaw": [0.05, 0.05]}
    for key in ("attitude_error_range_rad", "attitude_error_p01_p99_rad"):
        assert m[key].keys() == expected.keys()
        for name, rng in expected.items():
            assert m[key][name] == pytest.approx(rng, abs=1e-12), (key, name)


def test_hover_reference_has_no_length_ratio():
    """A reference at rest (length 0) makes the ratio undefined: None (JSON null), neither a division
    error nor a NaN."""
    ref = np.tile([0.0, 0.0, 1.0], (3, 1))
    flown = np.array([[0.0, 0.0, 1.0], [0.0, 0.3, 1.0], [0.0, 0.3, 1.4]])  # 0.3 + 0.4 = 0.7 m
    s = flight(t_s=np.array([0.0, 0.1, 0.2]), reference_m=ref, position_m=flown, euler_rad=np.zeros((3, 3)),
               euler_setpoint_rad=np.zeros((3, 3)), rotor_command_radps=np.full((3, 4), HOVER),
               thrust_setpoint_n=np.full(3, 10.0))
    m = compute_metrics(s, LIMITS)
    assert m["reference_length_m"] == 0.0
    assert m["flown_length_m"] == pytest.approx(0.7, abs=1e-12)
    assert m["length_ratio"] is None


def test_attitude_error_percentile_range_ignores_one_transient():
    """attitude_error_p01_p99_rad: the 1st and 99th percentiles of each error column. With 101
    samples numpy's (linear) percentile p sits at sorted index p/100 × 100, so p1 is the
    second-smallest and p99 the second-largest error, by construction below."""
    n = 101
    # Roll errors sorted: −0.3 (one transient), −0.049, −0.048, …, 0.049, then 0.4 (another).
    roll_sorted = np.concatenate([[-0.3], 0.001 * np.arange(-49, 50), [0.4]])
    # Pitch errors: 0.02 on 99 samples, −0.5 and 0.7 once each.
    pitch_sorted = np.concatenate([[-0.5], np.full(99, 0.02), [0.7]])
    order = np.random.default_rng(3).permutation(n)  # shuffled in time
    setpoint = np.zeros((n, 3))
    setpoint[:, 0] = roll_sorted[order]
    setpoint[:, 1] = pitch_sorted[order]
    setpoint[:, 2] = -0.01  # yaw error constant
    s = flight(t_s=0.01 * np.arange(n), position_m=np.zeros((n, 3)), reference_m=np.zeros((n, 3)),
               euler_rad=np.zeros((n, 3)), euler_setpoint_rad=setpoint, rotor_command_radps=np.full((n, 4), HOVER),
               thrust_setpoint_n=np.full(n, 10.0))
    m = compute_metrics(s, LIMITS)
    assert m["attitude_error_range_rad"]["roll"] == pytest.approx([-0.3, 0.4], abs=1e-12)
    assert m["attitude_error_range_rad"]["pitch"] == pytest.approx([-0.5, 0.7], abs=1e-12)
    p = m["attitude_error_p01_p99_rad"]
    assert p["roll"] == pytest.approx([-0.049, 0.049], abs=1e-12)   # not −0.048 (p2), not 0.4 (p100)
    assert p["pitch"] == pytest.approx([0.02, 0.02], abs=1e-12)
    assert p["yaw"] == pytest.approx([-0.01, -0.01], abs=1e-12)


def test_error_ranges_min_max_percentiles_and_empty():
    # Columns 0..4, 4..0 (×−1) and 10, 10, 10, 10, 30.
    err = np.array([[0.0, -4.0, 10.0], [1.0, -3.0, 10.0], [2.0, -2.0, 10.0], [3.0, -1.0, 10.0], [4.0, 0.0, 30.0]])
    assert error_ranges(err) == {"roll": [0.0, 4.0], "pitch": [-4.0, 0.0], "yaw": [10.0, 30.0]}  # default: min, max
    # Linear percentile of 5 samples: p sits at sorted index 4p/100. p1 → index 0.04, p99 → 3.96:
    # roll 0 + 0.04·1 and 3 + 0.96·1; pitch −4 + 0.04, −1 + 0.96; yaw 10 and 10 + 0.96·20 = 29.2.
    r = error_ranges(err, percentiles=(1.0, 99.0))
    assert list(r) == ["roll", "pitch", "yaw"]
    assert r["roll"] == pytest.approx([0.04, 3.96], abs=1e-12)
    assert r["pitch"] == pytest.approx([-3.96, -0.04], abs=1e-12)
    assert r["yaw"] == pytest.approx([10.0, 29.2], abs=1e-12)
    # One sample: low = high = that sample. No samples (an empty phase of a flight): None.
    assert error_ranges(err[:1]) == {"roll": [0.0, 0.0], "pitch": [-4.0, -4.0], "yaw": [10.0, 10.0]}
    assert error_ranges(np.zeros((0, 3))) is None
    assert error_ranges(np.zeros((0, 3)), percentiles=(1.0, 99.0)) is None


# ------------------------------------------------------------------ statistics: Student t by table

# Two-sided 95 % points of Student's t from a printed table.
T_TABLE_975 = {1: 12.706, 2: 4.303, 4: 2.776, 9: 2.262, 30: 2.042}


def test_summarise_is_mean_and_t_half_width():
    # x = −0.01, −0.03, −0.02, 0.01, −0.05: mean −0.02; deviations 0.01, −0.01, 0, 0.03, −0.03,
    # Σ = 0.002, s = √(0.002/4) = 0.022361, s/√5 = 0.01, half-width 2.776 · 0.01 = 0.02776.
    mean, half = summarise([-0.01, -0.03, -0.02, 0.01, -0.05])
    assert mean == pytest.approx(-0.02, abs=1e-12)
    assert half == pytest.approx(2.776 * 0.01, rel=2e-4)


# ------------------------------------------------------------------ the paired verdict

def row(case, controller, seed, rmse, status="ok"):
    return {"case": case, "controller": controller, "seed": seed, "status": status, "rmse_m": rmse}


def grid():
    """figure8: RFPID clearly better than PID, clearly worse than FPID; saddle: RFPID ahead of
    PID, and behind FPID, by 2 standard errors: inside the t interval (n = 5) though outside a
    normal one."""
    rows = []
    for seed, (pid, rfpid, fpid) in enumerate([(0.40, 0.39, 0.38), (0.40, 0.38, 0.36), (0.40, 0.37, 0.34),
                                               (0.40, 0.38, 0.36), (0.40, 0.38, 0.36)]):
        rows += [row("figure8", "pid", seed, pid), row("figure8", "rfpid", seed, rfpid),
                 row("figure8", "fpid", seed, fpid)]
    for seed, (pid, rfpid, fpid) in enumerate([(0.50, 0.49, 0.48), (0.50, 0.47, 0.44), (0.50, 0.48, 0.46),
                                               (0.50, 0.51, 0.52), (0.50, 0.45, 0.40)]):
        rows += [row("saddle", "pid", seed, pid), row("saddle", "rfpid", seed, rfpid),
                 row("saddle", "fpid", seed, fpid)]
    # A failed flight is not paired: had it counted, RFPID would look far better on the saddle.
    rows += [row("saddle", "pid", 5, 9.0), row("saddle", "rfpid", 5, 0.1, status="crashed: tilt")]
    return rows


def test_paired_difference_by_hand():
    # figure8 RFPID − PID: −0.01, −0.02, −0.03, −0.02, −0.02: mean −0.02; deviations 0.01, 0, −0.01,
    # 0, 0: s = √(0.0002/4) = 0.0070711, s/√5 = 0.0031623, half-width 2.776 · 0.0031623 = 0.0087784.
    d = paired_rmse_difference(grid(), "figure8", "rfpid", "pid")
    assert d.n == 5 and d.wins == 5
    assert d.mean == pytest.approx(-0.02, abs=1e-12)
    assert d.half_width == pytest.approx(2.776 * math.sqrt(0.0002 / 4) / math.sqrt(5), rel=2e-4)
    assert d.relative == pytest.approx(-0.02 / 0.40, abs=1e-12)
    # saddle, seeds 0-4 only (seed 5 failed for RFPID): −0.01, −0.03, −0.02, +0.01, −0.05.
    d = paired_rmse_difference(grid(), "saddle", "rfpid", "pid")
    assert d.n == 5 and d.wins == 4
    assert d.mean == pytest.approx(-0.02, abs=1e-12)
    assert d.half_width == pytest.approx(2.776 * 0.01, rel=2e-4)
    # A tie is not a win: RFPID − PID = 0, −0.1, +0.1 → 1 win of 3; s = √(0.02/2) = 0.1,
    # half-width t(0.975, 2) · 0.1/√3 = 4.303 · 0.057735 = 0.24843.
    tie = [row("urban", c, seed, v) for seed, (p, r) in enumerate([(1.0, 1.0), (1.0, 0.9), (1.0, 1.1)])
           for c, v in (("pid", p), ("rfpid", r))]
    d = paired_rmse_difference(tie, "urban", "rfpid", "pid")
    assert d.n == 3 and d.wins == 1
    assert d.mean == pytest.approx(0.0, abs=1e-12)
    assert d.half_width == pytest.approx(4.303 * 0.1 / math.sqrt(3), rel=2e-4)


# The verdicts (Wilcoxon signed-rank, Holm) are checked by hand in test_statistics.py.
