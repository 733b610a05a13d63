"""The three rates of a closed-loop run and how they nest (lockstep ticks).

physics (RK4 step) ≥ attitude loop (the lockstep tick) ≥ position loop; each
must be a whole multiple of the next so every loop runs on a tick boundary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params

#: The longest flight [s of sim time]: one hour, 900 000 ticks at 250 Hz (the paper's flights last
#: 20 s). A longer ``--duration`` (or route, or plant ``duration_s``) is refused as a mistake rather
#: than flown for days.
MAX_FLIGHT_DURATION_S = 3600.0

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("physics_rate_hz", 1000.0, "plant RK4 integration rate [Hz]", lo=1.0, hi=1.0e5),
    ParamSpec("attitude_rate_hz", 250.0, "attitude and body-rate loop rate = lockstep tick rate [Hz]",
              lo=1.0, hi=1.0e5),
    ParamSpec("position_rate_hz", 50.0, "position and velocity loop rate (fuzzy/RBF run here) [Hz]", lo=0.1, hi=1.0e5),
)


def _ratio(fast: float, slow: float, key: str) -> int:
    n = round(fast / slow)
    if n < 1 or abs(n * slow - fast) > 1e-9 * fast:
        raise ConfigError(key, f"{slow:g} Hz must divide {fast:g} Hz a whole number of times")
    return int(n)


@dataclass(frozen=True)
class SimTiming:
    physics_rate_hz: float
    attitude_rate_hz: float
    position_rate_hz: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "SimTiming":
        p = parse_params(SPECS, values, allow_unknown=True)
        timing = cls(**p)
        timing.physics_steps_per_tick  # noqa: B018 - validates the nesting
        timing.ticks_per_position_update  # noqa: B018
        return timing

    @property
    def tick_s(self) -> float:
        """Length of one lockstep tick (one attitude-loop period) [s]."""
        return 1.0 / self.attitude_rate_hz

    @property
    def physics_steps_per_tick(self) -> int:
        return _ratio(self.physics_rate_hz, self.attitude_rate_hz, "attitude_rate_hz")

    @property
    def ticks_per_position_update(self) -> int:
        return _ratio(self.attitude_rate_hz, self.position_rate_hz, "position_rate_hz")
