"""Case 1: the 8-shaped route of eq. (28) at a fixed height.

    x(s) = A sin(20π/7 · s),  y(s) = A sin(10π/7 · s),  s = t_route / time_scale_s

Taken literally (s = t), x has a 0.7 s period, far too fast for the paper's 20 s
flights (docs/architecture.md, "Departures from the paper", Time scale of eq. (28)–(29)).
The paper's Fig. 9(b) reports the y sign changes at
t = 2.5, 7, 12, 15.5 s; a least-squares fit of their spacing (4.4 s = 0.7·T)
gives T = 6.29 s, so the default time scale is 2π s (x period 4.4 s, y 8.8 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ParamSpec, parse_section

from .reference import ReferenceSample, Route

OMEGA_X = 20.0 * math.pi / 7.0  # eq. (28), per unit of s
OMEGA_Y = 10.0 * math.pi / 7.0

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("figure8.time_scale_s", 2.0 * math.pi,
              "Seconds of flight per unit of the time variable of eq. (28)", lo=0.0, lo_open=True),
    ParamSpec("figure8.amplitude_m", 1.0, "Amplitude A of x and y in eq. (28) [m]", lo=0.0, lo_open=True),
    ParamSpec("figure8.altitude_m", 1.0, "Fixed flight height above the ground, ENU z [m]",
              lo=0.0, lo_open=True),
    ParamSpec("figure8.duration_s", 20.0, "Route time after the take-off climb [s]", lo=0.0, lo_open=True),
)


@dataclass(frozen=True)
class Figure8Config:
    time_scale_s: float
    amplitude_m: float
    altitude_m: float
    duration_s: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "Figure8Config":
        """From a ``ros__parameters`` mapping (keys outside ``figure8.`` are ignored)."""
        return cls(**parse_section(SPECS, values, "figure8"))


class Figure8Route(Route):
    """Eq. (28) in ENU: x, y as written, z = altitude_m, yaw 0; analytic v and a."""

    def __init__(self, config: Figure8Config):
        self.config = config
        self.duration_s = config.duration_s
        self._wx = OMEGA_X / config.time_scale_s  # rad/s
        self._wy = OMEGA_Y / config.time_scale_s
        self._a = config.amplitude_m
        self._z = config.altitude_m

    def _evaluate(self, t_s: float) -> ReferenceSample:
        A, wx, wy = self._a, self._wx, self._wy
        sx, cx = math.sin(wx * t_s), math.cos(wx * t_s)
        sy, cy = math.sin(wy * t_s), math.cos(wy * t_s)
        return ReferenceSample(
            np.array((A * sx, A * sy, self._z)),
            np.array((A * wx * cx, A * wy * cy, 0.0)),
            np.array((-A * wx * wx * sx, -A * wy * wy * sy, 0.0)),
            0.0, 0.0)
