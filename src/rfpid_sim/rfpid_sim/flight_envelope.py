"""When a flight has failed: the checks that stop a run with a reason.

A diverged or crashed flight must stop and say why, never report numbers
that look like a result. Checked after every control tick, headless and in
the plant node alike (:meth:`FlightEnvelope.violation`, one vehicle) and in the batch engine
(:meth:`rfpid_sim.quadrotor_plant.BatchQuadrotorPlant.violations`, N vehicles): both call the kernel
:func:`violation_rows`, which finds the first broken rule of each row; Python only words it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

import numpy as np
from numba import njit

from rfpid_common.message_checks import MAX_BODY_RATE_RADPS, MAX_SPEED_MPS
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params

# Rule codes of violation_rows, in the order the rules are checked (the first broken one is reported).
SANE, NON_FINITE, TOO_FAST, LOST_ATTITUDE, CRASHED, OUTSIDE_X, OUTSIDE_Y, OUTSIDE_Z = range(8)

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

    @cached_property
    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(volume_min (1, 3), volume_max (1, 3), cos(max tilt) (1,), hard landing speed (1,)): the
        kernel's rows of this envelope."""
        return (np.array([self.volume_min_m], dtype=float), np.array([self.volume_max_m], dtype=float),
                np.array([math.cos(self.max_tilt_rad)]), np.array([self.hard_landing_speed_mps], dtype=float))

    def violation(self, plant) -> str | None:
        """None while the flight is sane, else a one-line reason (becomes the run's ``status``);
        ``plant``: a :class:`~rfpid_sim.quadrotor_plant.QuadrotorPlant` (its one-row arrays
        ``envelope_rows`` and its ``t_s``)."""
        lo, hi, cos_tilt, hard = self.rows
        x, airborne_once, touchdown_speed = plant.envelope_rows
        code, value = violation_rows(x, lo, hi, cos_tilt, hard, airborne_once, touchdown_speed)
        return None if code[0] == SANE else self.reason(int(code[0]), value[0], plant.t_s)

    def reason(self, code: int, value: np.ndarray, t_s: float) -> str:
        """The words of rule ``code`` broken with ``value`` (violation_rows's) at sim time ``t_s``."""
        if code == NON_FINITE:
            return f"diverged: non-finite state at t={t_s:.3f} s"
        if code == TOO_FAST:
            # Odometry beyond these bounds is refused by every node (rfpid_common.message_checks).
            return f"diverged: speed {value[0]:.3g} m/s, body rate {value[1]:.3g} rad/s at t={t_s:.3f} s"
        if code == LOST_ATTITUDE:
            return f"lost attitude: tilt {math.degrees(math.acos(max(-1.0, value[0]))):.0f} deg at t={t_s:.3f} s"
        if code == CRASHED:
            return f"crashed: hit the ground at {value[0]:.2f} m/s at t={t_s:.3f} s"
        axis = code - OUTSIDE_X
        return (f"left the flight volume: {'xyz'[axis]}={value[0]:.2f} m outside "
                f"[{self.volume_min_m[axis]:g}, {self.volume_max_m[axis]:g}] at t={t_s:.3f} s")


@njit(cache=True)
def violation_rows(x, lo, hi, cos_tilt, hard_landing, airborne_once, touchdown_speed):
    """(code (N,), value (N, 2)): the first rule each row of the plant state ``x`` (N×17) breaks —
    a non-finite state; speed above MAX_SPEED_MPS or body rate above MAX_BODY_RATE_RADPS (value:
    both); tilt beyond the envelope's (value: cos of the tilt); a touchdown faster than the hard
    landing speed after take-off (value: that speed); a position outside the volume (value: the
    coordinate) — or SANE. Envelopes per row: ``lo``/``hi`` N×3, ``cos_tilt``/``hard_landing`` N."""
    n = x.shape[0]
    code = np.zeros(n, dtype=np.int64)
    value = np.zeros((n, 2))
    for i in range(n):
        xi = x[i]
        finite = True
        for j in range(xi.shape[0]):
            if not math.isfinite(xi[j]):
                finite = False
        if not finite:
            code[i] = NON_FINITE
            continue
        speed = math.sqrt(xi[3] * xi[3] + xi[4] * xi[4] + xi[5] * xi[5])
        rate = math.sqrt(xi[10] * xi[10] + xi[11] * xi[11] + xi[12] * xi[12])
        if speed > MAX_SPEED_MPS or rate > MAX_BODY_RATE_RADPS:
            code[i], value[i, 0], value[i, 1] = TOO_FAST, speed, rate
            continue
        tilt = 1.0 - 2.0 * (xi[7] * xi[7] + xi[8] * xi[8])
        if tilt < cos_tilt[i]:
            code[i], value[i, 0] = LOST_ATTITUDE, tilt
            continue
        if airborne_once[i] and touchdown_speed[i] > hard_landing[i]:
            code[i], value[i, 0] = CRASHED, touchdown_speed[i]
            continue
        for j in range(3):
            if not lo[i, j] <= xi[j] <= hi[i, j]:
                code[i], value[i, 0] = OUTSIDE_X + j, xi[j]
                break
    return code, value
