"""An independent oracle for the flight metrics: recomputed sample by sample with ``math``.

Written from the definitions (docs/architecture.md, "Departures from the paper", Table 3
metric), not from ``rfpid_experiments.flight_metrics``: plain loops, no numpy, so a test that
compares ``compute_metrics`` (or what ``rfpid run`` / ``rfpid analyze`` print) with this has
one side that does not come from the code under test.
"""

from __future__ import annotations

import math


def hand_metrics(samples, limits, boxes=None) -> dict:
    """RMSE (3-D, per axis), max error, polyline lengths and their ratio, RMS of rotor command −
    hover, time at saturation and (``boxes``: (low, high) corner pairs) the closest approach."""
    flown = [list(map(float, p)) for p in samples.position_m]
    ref = [list(map(float, p)) for p in samples.reference_m]
    n = len(flown)
    sq_axis = [0.0, 0.0, 0.0]
    sq_dist, max_dist = [], 0.0
    for p, r in zip(flown, ref):
        e = [r[i] - p[i] for i in range(3)]
        for i in range(3):
            sq_axis[i] += e[i] * e[i]
        sq_dist.append(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        max_dist = max(max_dist, math.sqrt(sq_dist[-1]))
    ref_len = math.fsum(math.dist(a, b) for a, b in zip(ref[:-1], ref[1:]))
    flown_len = math.fsum(math.dist(a, b) for a, b in zip(flown[:-1], flown[1:]))
    hover = limits.hover_rotor_speed_radps
    rotors = [list(map(float, w)) for w in samples.rotor_command_radps]
    effort = math.sqrt(math.fsum((w - hover) ** 2 for row in rotors for w in row) / (4 * n))
    eps = 1e-9
    saturated = sum(
        1 for row, f in zip(rotors, map(float, samples.thrust_setpoint_n))
        if any(w <= eps or w >= limits.rotor_speed_max_radps - eps for w in row)
        or f <= limits.thrust_min_n + eps or f >= limits.thrust_max_n - eps)
    periods = sorted(float(b) - float(a) for a, b in zip(samples.t_s[:-1], samples.t_s[1:]))
    out = {
        "reference_length_m": ref_len,
        "flown_length_m": flown_len,
        "length_ratio": flown_len / ref_len,
        "rmse_m": math.sqrt(math.fsum(sq_dist) / n),
        "rmse_xyz_m": [math.sqrt(s / n) for s in sq_axis],
        "max_error_m": max_dist,
        "control_effort_rms_radps": effort,
        "saturation_time_s": saturated * periods[len(periods) // 2],  # uniform ticks: any period is the median
    }
    if boxes:
        def gap(p, lo, hi):
            return math.sqrt(sum(max(float(lo[i]) - p[i], 0.0, p[i] - float(hi[i])) ** 2 for i in range(3)))
        out["min_obstacle_distance_m"] = min(gap(p, lo, hi) for p in flown for lo, hi in boxes)
    return out
