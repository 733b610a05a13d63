"""When a flight has lost its route: the tracking part of the flight envelope (numpy, no rclpy).

:mod:`rfpid_sim.flight_envelope` stops a flight that is physically lost (non-finite state,
tilt, a hard ground hit, leaving the flight volume). It cannot see a vehicle that stays sane
and inside the volume while flying nowhere near its route: the plant never sees the
reference. This check needs both, so it is applied after the flight to its samples (time,
true position, reference position) wherever both are known — the headless loop, the
launcher's monitor of a graph flight, ``rfpid analyze`` of a recording — by one function,
so all three give the same status (:mod:`rfpid_experiments.flight_outcome`).

A flight has lost track when its 3-D tracking error |p − p_ref| stays above
``envelope.max_tracking_error_m`` for ``envelope.lost_track_after_s`` without a break: from
the first sample of a run of samples above the bound to a sample of the same run at least
that much later. The failure happens at that later sample (an online check would stop the
flight there); ``0.0`` s fails at the first sample above the bound, a bound of ``0.0`` m turns
the check off. The parameters sit with the plant's envelope (``plant.envelope.*`` in
``config/uav.yaml``); the plant node declares them so that its parameter files validate, and
does not use them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ParamSpec, parse_params

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("envelope.max_tracking_error_m", 10.0,
              "a flight whose 3-D tracking error |p - p_ref| stays above this for lost_track_after_s has lost "
              "track and fails (0: no tracking check; checked on the flight's samples, not by the plant) [m]",
              lo=0.0, hi=1.0e4),
    ParamSpec("envelope.lost_track_after_s", 1.0,
              "how long the tracking error must stay above max_tracking_error_m before the flight has lost "
              "track (0: at the first sample above it) [s]", lo=0.0, hi=3600.0),
)

# Sample times are k * tick_s: a run of exactly lost_track_after_s may come out a rounding short.
_TIME_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class TrackingEnvelope:
    max_tracking_error_m: float = 10.0  # 0: off
    lost_track_after_s: float = 1.0

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "TrackingEnvelope":
        p = parse_params(SPECS, values, allow_unknown=True)
        return cls(p["envelope.max_tracking_error_m"], p["envelope.lost_track_after_s"])

    @property
    def enabled(self) -> bool:
        return self.max_tracking_error_m > 0.0

    def violation(self, t_s: np.ndarray, position_m: np.ndarray, reference_m: np.ndarray) -> str | None:
        """None while the flight tracks its route, else a one-line reason (``lost track: …``).

        ``t_s`` (N,) ascending sample times, ``position_m`` and ``reference_m`` (N, 3) at those
        times. A sample whose error is not finite is not above the bound (it breaks a run): a
        non-finite sample makes the metrics fail instead (:mod:`rfpid_experiments.flight_outcome`)."""
        if not self.enabled or len(t_s) == 0:
            return None
        t = np.asarray(t_s, dtype=float)
        err = np.linalg.norm(np.asarray(reference_m, dtype=float) - np.asarray(position_m, dtype=float), axis=1)
        with np.errstate(invalid="ignore"):
            above = err > self.max_tracking_error_m
        if not above.any():
            return None
        edges = np.diff(np.concatenate(([0], above.astype(np.int8), [0])))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # run = [start, end)
        for start, end in zip(starts, ends):
            # The first sample of the run at least lost_track_after_s after its start.
            j = int(np.searchsorted(t[start:end], t[start] + self.lost_track_after_s - _TIME_TOLERANCE_S)) + start
            if j < end:
                return self._reason(float(t[start]), float(t[j]), float(err[j]))
        return None

    def _reason(self, t_start: float, t_lost: float, error_m: float) -> str:
        bound = f"{self.max_tracking_error_m:g} m"
        if self.lost_track_after_s == 0.0:
            return f"lost track: tracking error {error_m:.2f} m above {bound} at t={t_start:.3f} s"
        return (f"lost track: tracking error above {bound} for {self.lost_track_after_s:g} s from t={t_start:.3f} s "
                f"({error_m:.2f} m at t={t_lost:.3f} s)")
