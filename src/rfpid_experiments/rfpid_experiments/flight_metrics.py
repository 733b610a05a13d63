"""Metrics of one flight, from its logged samples (no rclpy).

The paper's Table 3 measure is the flown path length against the reference
path length; beside it, the measures a control engineer trusts (docs/architecture.md,
"Departures from the paper", Table 3 metric): position RMSE per axis and 3-D, maximum error, attitude
tracking error ranges (Figs. 10, 13: the extremes, and the 1st-99th percentiles beside them),
control effort and time at saturation. The window is the whole flight, take-off and the smooth stop
at the end of the route included (the reference comes to rest with a quintic, never a step);
``rmse_after_takeoff_m`` is the 3-D RMSE from ``tracking_from_s`` on (the end of the take-off climb
plus :data:`SETTLE_AFTER_TAKEOFF_S`), the tracking phase alone.
Both lengths are polylines over the same samples, so their ratio compares like
with like.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rfpid_trajectory.obstacles import distance_to_boxes_m

EULER_NAMES = ("roll", "pitch", "yaw")
# The metric keys of ``rfpid run --json`` (and of each vehicle of a launch), in order.
METRIC_KEYS = ("reference_length_m", "flown_length_m", "length_ratio", "rmse_m", "rmse_after_takeoff_m", "rmse_xyz_m",
               "max_error_m",
               "attitude_error_range_rad", "attitude_error_p01_p99_rad", "control_effort_rms_radps",
               "saturation_time_s", "min_obstacle_distance_m")


@dataclass(frozen=True)
class FlightSamples:
    """Arrays sampled once per control tick; N samples."""

    t_s: np.ndarray                 # (N,)
    position_m: np.ndarray          # (N, 3) flown, map ENU
    reference_m: np.ndarray         # (N, 3) reference position at the same instants
    euler_rad: np.ndarray           # (N, 3) roll, pitch, yaw
    euler_setpoint_rad: np.ndarray  # (N, 3) attitude setpoint of the position loop
    rotor_command_radps: np.ndarray  # (N, 4)
    thrust_setpoint_n: np.ndarray   # (N,) collective thrust command of the position loop


@dataclass(frozen=True)
class ActuatorLimits:
    """Where a command counts as saturated: a rotor at 0 or its top speed, thrust at a bound."""

    rotor_speed_max_radps: float
    thrust_min_n: float
    thrust_max_n: float
    hover_rotor_speed_radps: float

    def saturated(self, s: FlightSamples) -> np.ndarray:
        eps = 1e-9
        rotors = ((s.rotor_command_radps <= eps).any(axis=1)
                  | (s.rotor_command_radps >= self.rotor_speed_max_radps - eps).any(axis=1))
        thrust = (s.thrust_setpoint_n <= self.thrust_min_n + eps) | (s.thrust_setpoint_n >= self.thrust_max_n - eps)
        return rotors | thrust


def path_length_m(points: np.ndarray) -> float:
    """Length of the polyline through ``points`` (N, 3) [m]."""
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


#: The tracking phase starts this long after the end of the take-off climb [s] (the climb's transient).
SETTLE_AFTER_TAKEOFF_S = 2.0


def compute_metrics(s: FlightSamples, limits: ActuatorLimits, obstacle_boxes=None,
                    tracking_from_s: float | None = None) -> dict:
    """The metric set of ``rfpid run --json`` (lengths, errors, attitude, effort).

    Time at saturation counts the ticks at which ``limits.saturated`` holds; on
    the ground before take-off the rotors sit at 0 and the thrust at its floor, so
    it includes the spin-up. ``obstacle_boxes`` ((min_m, max_m) corner pairs, urban case):
    adds the closest approach of the flown path to any obstacle (0 inside one), since the
    reference keeps its clearance but a lagging vehicle cuts corners. ``tracking_from_s``: where
    ``rmse_after_takeoff_m`` starts (None, or no sample from there on: the metric is None).

    ``length_ratio`` is None (JSON ``null``) when the reference has no (finite) length: a flight too
    short for the reference to move (one sample, ``--duration`` below a tick) or a reference at rest. A
    non-finite sample gives non-finite metrics; :func:`rfpid_experiments.flight_outcome.judge_flight`
    fails such a flight instead of reporting them."""
    err = s.reference_m - s.position_m
    dist = np.linalg.norm(err, axis=1)
    ref_len = path_length_m(s.reference_m)
    flown_len = path_length_m(s.position_m)
    dt = float(np.median(np.diff(s.t_s))) if len(s.t_s) > 1 else 0.0
    attitude_err = attitude_error_rad(s)
    return {
        "reference_length_m": ref_len,
        "flown_length_m": flown_len,
        "length_ratio": flown_len / ref_len if 0.0 < ref_len < math.inf else None,
        "rmse_m": float(np.sqrt(np.mean(dist ** 2))),
        "rmse_after_takeoff_m": (float(np.sqrt(np.mean(dist[s.t_s >= tracking_from_s] ** 2)))
                                 if tracking_from_s is not None and np.any(s.t_s >= tracking_from_s) else None),
        "rmse_xyz_m": [float(v) for v in np.sqrt(np.mean(err ** 2, axis=0))],
        "max_error_m": float(np.max(dist)),
        "attitude_error_range_rad": error_ranges(attitude_err),
        "attitude_error_p01_p99_rad": error_ranges(attitude_err, percentiles=(1.0, 99.0)),
        "control_effort_rms_radps": float(np.sqrt(np.mean((s.rotor_command_radps
                                                           - limits.hover_rotor_speed_radps) ** 2))),
        "saturation_time_s": float(np.count_nonzero(limits.saturated(s)) * dt),
        "min_obstacle_distance_m": (
            float(distance_to_boxes_m(s.position_m, [b[0] for b in obstacle_boxes],
                                      [b[1] for b in obstacle_boxes]).min())
            if obstacle_boxes else None),
    }


def attitude_error_rad(s: FlightSamples) -> np.ndarray:
    """(N, 3) roll, pitch, yaw tracking error: setpoint − actual, wrapped to [−π, π)."""
    return wrap(s.euler_setpoint_rad - s.euler_rad)


def error_ranges(err: np.ndarray, percentiles: tuple[float, float] = (0.0, 100.0)) -> dict[str, list[float]] | None:
    """[low, high] percentiles (default: min, max) of each column of an (N, 3) roll/pitch/yaw error;
    None for no samples. The 1st-99th percentile range is robust: one transient sample (a step of
    the reference) does not set it."""
    if len(err) == 0:
        return None
    lo, hi = np.percentile(err, percentiles, axis=0)
    return {n: [float(lo[i]), float(hi[i])] for i, n in enumerate(EULER_NAMES)}
