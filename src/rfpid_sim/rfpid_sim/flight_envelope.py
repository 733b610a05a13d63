"""When a flight has failed: the checks that stop a run with a reason.

A diverged or crashed flight must stop and say why, never report numbers
that look like a result. Checked after every control tick, headless and in
the plant node alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from rfpid_common.message_checks import MAX_BODY_RATE_RADPS, MAX_SPEED_MPS
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params
from rfpid_sim.quadrotor_plant import QuadrotorPlant

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("envelope.volume_min_m", (-20.0, -20.0, 0.0),
              "lower corner of the allowed flight volume in map (ENU) [m]", length=3, lo=-1.0e6, hi=1.0e6),
    ParamSpec("envelope.volume_max_m", (100.0, 100.0, 40.0),
              "upper corner of the allowed flight volume in map (ENU) [m]", length=3, lo=-1.0e6, hi=1.0e6),
    ParamSpec("envelope.max_tilt_rad", 1.5707963267948966, "tilt (angle between body z and world z) beyond which the "
              "vehicle is lost [rad]", lo=0.0, lo_open=True, hi=math.pi),
    ParamSpec("envelope.hard_landing_speed_mps", 2.0, "a touchdown faster than this, after take-off, is a crash [m/s]",
              lo=0.0, lo_open=True, hi=1.0e3),
)


@dataclass(frozen=True)
class FlightEnvelope:
    volume_min_m: tuple[float, float, float]
    volume_max_m: tuple[float, float, float]
    max_tilt_rad: float
    hard_landing_speed_mps: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "FlightEnvelope":
        p = parse_params(SPECS, values, allow_unknown=True)
        lo, hi = p["envelope.volume_min_m"], p["envelope.volume_max_m"]
        if any(a >= b for a, b in zip(lo, hi)):
            raise ConfigError("envelope.volume_max_m", f"must exceed volume_min_m on every axis (got {lo} .. {hi})")
        return cls(*(p[s.name] for s in SPECS))

    def violation(self, plant: QuadrotorPlant) -> str | None:
        """None while the flight is sane, else a one-line reason (becomes the run's ``status``)."""
        x = plant.x
        if not all(math.isfinite(c) for c in x):
            return f"diverged: non-finite state at t={plant.t_s:.3f} s"
        speed, rate = (math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5]),
                       math.sqrt(x[10] * x[10] + x[11] * x[11] + x[12] * x[12]))
        if speed > MAX_SPEED_MPS or rate > MAX_BODY_RATE_RADPS:
            # Odometry beyond these bounds is refused by every node (rfpid_common.message_checks).
            return f"diverged: speed {speed:.3g} m/s, body rate {rate:.3g} rad/s at t={plant.t_s:.3f} s"
        qx, qy = x[7], x[8]
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
        if cos_tilt < math.cos(self.max_tilt_rad):
            return f"lost attitude: tilt {math.degrees(math.acos(max(-1.0, cos_tilt))):.0f} deg at t={plant.t_s:.3f} s"
        if plant.airborne_once and plant.touchdown_speed_mps > self.hard_landing_speed_mps:
            return f"crashed: hit the ground at {plant.touchdown_speed_mps:.2f} m/s at t={plant.t_s:.3f} s"
        for axis, c, lo, hi in zip("xyz", x[0:3], self.volume_min_m, self.volume_max_m):
            if not lo <= c <= hi:
                return f"left the flight volume: {axis}={c:.2f} m outside [{lo:g}, {hi:g}] at t={plant.t_s:.3f} s"
        return None
