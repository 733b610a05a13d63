"""Case 2: the saddle-shaped route of eq. (29).

    x(s) = A sin(5π/2 · s),  y(s) = A sin(5π/4 · s),  z(s) = A_z sin(5π/7 · s),
    s = t_route / time_scale_s

Time scale: as for eq. (28) (see ``figure8``), the literal s = t is far too fast
(x period 0.8 s). The paper's Fig. 12(b) reports the y sign changes at
t = 2, 6.8, 11.5, 15.8 s; a least-squares fit of their spacing (4.61 s = 0.8·T)
gives T = 5.76 s, the default. (The same fit on Fig. 9(b) gives the figure-8's 2π.)

Sign of z: the paper writes its dynamics with z down, but a route is a shape
and Fig. 12(c) plots it as height, so eq. (29)'s z is read as a height offset:
ENU z = altitude_m + A_z sin(5π/7 · s) (the vehicle first climbs as it leaves
the centre). The z-down reading would be altitude_m − A_z sin(5π/7 · s), the
same saddle mirrored about altitude_m; length and difficulty are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section

from .reference import ReferenceSample, Route

OMEGA_X = 5.0 * math.pi / 2.0  # eq. (29), per unit of s
OMEGA_Y = 5.0 * math.pi / 4.0
OMEGA_Z = 5.0 * math.pi / 7.0

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("saddle.time_scale_s", 5.76,
              "Seconds of flight per unit of the time variable of eq. (29)", lo=0.0, lo_open=True),
    ParamSpec("saddle.amplitude_m", 1.0, "Amplitude of x and y in eq. (29) [m]", lo=0.0, lo_open=True),
    ParamSpec("saddle.z_amplitude_m", 0.72, "Amplitude of z in eq. (29) [m]", lo=0.0),
    ParamSpec("saddle.altitude_m", 1.5,
              "Height of the saddle's centre above the ground, ENU z [m]; must exceed z_amplitude_m",
              lo=0.0, lo_open=True),
    ParamSpec("saddle.duration_s", 20.0, "Route time after the take-off climb [s]", lo=0.0, lo_open=True),
)


@dataclass(frozen=True)
class SaddleConfig:
    time_scale_s: float
    amplitude_m: float
    z_amplitude_m: float
    altitude_m: float
    duration_s: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "SaddleConfig":
        """From a ``ros__parameters`` mapping (keys outside ``saddle.`` are ignored)."""
        p = parse_section(SPECS, values, "saddle")
        if p["altitude_m"] <= p["z_amplitude_m"]:
            raise ConfigError("saddle.altitude_m",
                              f"must exceed saddle.z_amplitude_m ({p['z_amplitude_m']}) "
                              f"so that the route stays above the ground (got {p['altitude_m']})")
        return cls(**p)


class SaddleRoute(Route):
    """Eq. (29) in ENU (z as a height offset above ``altitude_m``), yaw 0; analytic v and a."""

    def __init__(self, config: SaddleConfig):
        self.config = config
        self.duration_s = config.duration_s
        T = config.time_scale_s
        self._w = (OMEGA_X / T, OMEGA_Y / T, OMEGA_Z / T)  # rad/s
        self._amp = (config.amplitude_m, config.amplitude_m, config.z_amplitude_m)
        self._z0 = config.altitude_m

    def _evaluate(self, t_s: float) -> ReferenceSample:
        (wx, wy, wz), (ax, ay, az) = self._w, self._amp
        sx, cx = math.sin(wx * t_s), math.cos(wx * t_s)
        sy, cy = math.sin(wy * t_s), math.cos(wy * t_s)
        sz, cz = math.sin(wz * t_s), math.cos(wz * t_s)
        return ReferenceSample(
            np.array((ax * sx, ay * sy, self._z0 + az * sz)),
            np.array((ax * wx * cx, ay * wy * cy, az * wz * cz)),
            np.array((-ax * wx * wx * sx, -ay * wy * wy * sy, -az * wz * wz * sz)),
            0.0, 0.0)
