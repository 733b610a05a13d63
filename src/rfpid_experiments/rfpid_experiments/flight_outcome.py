"""A flight's status and metrics, from the plant's status and the flight's samples (no rclpy).

One function judges every flight, wherever it was flown, so that a headless flight
(:class:`~rfpid_experiments.headless_run.ClosedLoop`), the same flight through the node graph
(the launcher, from ``plant/status`` and its monitor's samples) and ``rfpid analyze`` of its
recording end with the same status:

1. **the plant's failure** (non-finite state, tilt, hard landing, leaving the flight volume:
   :mod:`rfpid_sim.flight_envelope`) ends the flight; its samples stop at the last sane tick;
2. **lost track** (:mod:`rfpid_sim.tracking_envelope`): the tracking error |p − p_ref| of the
   samples stayed above ``envelope.max_tracking_error_m`` for ``envelope.lost_track_after_s``.
   The earliest failure wins: the samples of a flight the plant stopped end before the plant's
   failure, so a lost track found in them came first and is the reason; otherwise the plant's;
3. **metrics not computable**: a flight that is still ``ok`` (or ``unknown``: a recording
   without a status) but whose metrics come out non-finite (a NaN or infinite sample, e.g. a
   reference injected on the topic) fails with the metrics named: a summary never carries a
   NaN or an infinity. An undefined ratio is not a failure: ``length_ratio`` of a flight
   whose reference did not move (too short to have a length) is None (JSON ``null``).

A flight that is not ``ok`` (or ``unknown``) has every metric None: a crashed, lost or
unfinished flight (a recovered recording whose plant was still running) has no RMSE to
report, in a summary, ``rfpid analyze``'s output or a comparison alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from rfpid_experiments.flight_metrics import METRIC_KEYS, ActuatorLimits, FlightSamples, compute_metrics
from rfpid_experiments.statistics import NOT_COMPUTABLE, USABLE_STATUSES, finite_or_none
from rfpid_sim.tracking_envelope import TrackingEnvelope

# The sample series, in the order a non-finite value is named, and how the reason names them.
_SAMPLE_FIELDS = {"position_m": "position", "reference_m": "reference", "euler_rad": "attitude",
                  "euler_setpoint_rad": "attitude setpoint", "rotor_command_radps": "rotor command",
                  "thrust_setpoint_n": "thrust setpoint"}


@dataclass(frozen=True)
class FlightOutcome:
    status: str                                  # "ok" / "unknown", or why the flight failed
    metrics: dict = field(default_factory=dict)  # of the samples, non-finite as None; every one None
                                                 # for a failed flight; {} without samples


def _finite_throughout(value: Any) -> bool:
    """Is every number in ``value`` (a number, None, or nested lists / dicts of them) finite?"""
    if value is None:
        return True
    if isinstance(value, dict):
        return all(_finite_throughout(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite_throughout(v) for v in value)
    return math.isfinite(value)


def non_finite_keys(metrics: dict, keys: Sequence[str] = METRIC_KEYS) -> list[str]:
    """The metric keys (in ``keys`` order) whose value holds a NaN or an infinity."""
    return [k for k in keys if k in metrics and not _finite_throughout(metrics[k])]


def first_non_finite_sample(samples: FlightSamples) -> str | None:
    """``"<field> at t=… s"`` of the first sample holding a non-finite value, else None."""
    n = len(samples.t_s)
    bad = {name: (~np.isfinite(np.asarray(getattr(samples, name), dtype=float))).reshape(n, -1).any(axis=1)
           for name in _SAMPLE_FIELDS}
    first = {name: int(np.argmax(rows)) for name, rows in bad.items() if rows.any()}
    if not first:
        return None
    name = min(first, key=lambda n: (first[n], list(_SAMPLE_FIELDS).index(n)))
    return f"{_SAMPLE_FIELDS[name]} at t={float(samples.t_s[first[name]]):.3f} s"


def judge_flight(plant_status: str, samples: FlightSamples | None, tracking: TrackingEnvelope,
                 limits: ActuatorLimits, obstacle_boxes=None, tracking_from_s: float | None = None) -> FlightOutcome:
    """The status and metrics of one flight (see the module docstring).

    ``plant_status``: ``"ok"``, ``"unknown"`` or the plant's failure reason; ``samples``: the
    flight's samples (up to its end, or to the last tick before the plant's failure), None when
    there are none."""
    if samples is None or len(samples.t_s) == 0:
        status = plant_status if plant_status not in USABLE_STATUSES else f"{NOT_COMPUTABLE}: no samples"
        return FlightOutcome(status, {})
    lost = tracking.violation(samples.t_s, samples.position_m, samples.reference_m)
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite sample: reported below, not warned about
        metrics = compute_metrics(samples, limits, obstacle_boxes, tracking_from_s)
    status = lost or plant_status
    if status in USABLE_STATUSES:
        bad = non_finite_keys(metrics)
        if bad:
            where = first_non_finite_sample(samples)
            status = f"{NOT_COMPUTABLE}: non-finite {', '.join(bad)}" + (f" (first non-finite sample: {where})"
                                                                          if where else "")
    if status not in USABLE_STATUSES:
        return FlightOutcome(status, dict.fromkeys(metrics))
    return FlightOutcome(status, finite_or_none(metrics))


__all__ = ["FlightOutcome", "NOT_COMPUTABLE", "USABLE_STATUSES", "finite_or_none",
           "first_non_finite_sample", "judge_flight", "non_finite_keys"]
