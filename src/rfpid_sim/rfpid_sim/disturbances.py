"""Everything that makes the flown vehicle differ from what its controllers expect (no rclpy).

One bundle of the plant-only parameters a scenario sets (``config/scenarios/*.yaml``): wind
(:mod:`rfpid_sim.wind`), model mismatch and rotor faults (:mod:`rfpid_sim.model_mismatch`), and
the odometry's noise and latency (:mod:`rfpid_sim.odometry_sensor`). The plant node and the
headless loop both build their plant and sensor here, from the same parameters and seed, so a
graph flight and a headless flight meet the same disturbance to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.seed_streams import SENSOR_NOISE, stream_seed
from rfpid_sim import model_mismatch, odometry_sensor, wind
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.odometry_sensor import OdometrySensor, SensorConfig
from rfpid_sim.quadrotor_plant import QuadrotorPlant
from rfpid_sim.wind import WindConfig

SPECS = wind.SPECS + model_mismatch.SPECS + odometry_sensor.SPECS


@dataclass(frozen=True)
class Disturbances:
    wind: WindConfig = WindConfig()
    mismatch: ModelMismatch = ModelMismatch()
    sensor: SensorConfig = SensorConfig()

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "Disturbances":
        return cls(WindConfig.from_params(values), ModelMismatch.from_params(values), SensorConfig.from_params(values))

    def plant(self, airframe: QuadrotorParams, physics_rate_hz: float, seed: int,
              initial_position_m=(0.0, 0.0, 0.0)) -> QuadrotorPlant:
        """The plant of a flight with disturbance seed ``seed`` (drag and turbulence streams)."""
        return QuadrotorPlant(airframe, physics_rate_hz, seed=seed, initial_position_m=initial_position_m,
                              wind=self.wind, mismatch=self.mismatch)

    def sensor_model(self, seed: int) -> OdometrySensor:
        """The odometry sensor of a flight with seed ``seed`` (its own stream, SENSOR_NOISE)."""
        return OdometrySensor(self.sensor, stream_seed(seed, SENSOR_NOISE))
