"""Physical parameters of the X quadrotor (paper Table 2), validated.

Values live in ``config/uav.yaml``; this module declares them once (name,
default, unit, range) so a headless run and the plant node accept the same.

Departure from the paper: Table 2 gives a mass of 15 kg, but at 15 kg the
four rotors (≈11.2 N each at the 1006.6 rad/s limit) cannot hover; every other
parameter is the RflySim F450 model, whose mass is 1.4 kg, so 1.4 kg is the
default (docs/architecture.md, "Departures from the paper", Mass).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params

#: The least thrust-to-weight ratio accepted: a vehicle whose full thrust is not 1.2 times its
#: weight hovers at more than 83 % of it, with too little left to climb, turn and hold its
#: attitude (the rotors must differ around hover to make torques); Table 2's 15 kg gives 0.30.
#: The F450 of config/uav.yaml has 3.26, 2.51 with the `heavy` scenario's payload.
MIN_THRUST_TO_WEIGHT = 1.2

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("mass_kg", 1.4, "vehicle mass m [kg] (Table 2 says 15 kg, which cannot hover: F450 mass used)",
              lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("arm_length_m", 0.225, "fuselage radius r: motor to centre distance [m]", lo=0.0, lo_open=True, hi=5.0),
    ParamSpec("thrust_coefficient", 1.105e-5, "rotor thrust coefficient c_T, U_i = c_T w_i^2 [N/(rad/s)^2]",
              lo=0.0, lo_open=True, hi=1.0),
    ParamSpec("torque_coefficient", 1.779e-7, "rotor reaction-torque coefficient c_M, M_i = c_M w_i^2 [N m/(rad/s)^2] "
              "(> 0: eq. (3) must be invertible)", lo=0.0, lo_open=True, hi=1.0),
    ParamSpec("inertia_kgm2", (2.11e-2, 2.19e-2, 3.66e-2), "principal moments of inertia Jxx, Jyy, Jzz [kg m^2]",
              lo=0.0, lo_open=True, hi=100.0, length=3),
    ParamSpec("motor_time_constant_s", 0.02, "first-order motor lag time constant T_m [s]",
              lo=0.0, lo_open=True, hi=10.0),
    ParamSpec("rotor_inertia_kgm2", 1.287e-4,
              "moment of inertia of motor and propeller J_r [kg m^2] (gyroscopic torque)", lo=0.0, hi=1.0),
    ParamSpec("rotor_speed_max_radps", 1006.6, "rotor speed upper bound [rad/s] (C_R*1 + w_b = 1148 - 141.4)",
              lo=0.0, lo_open=True, hi=1.0e5),
    ParamSpec("drag_coefficient_range", (0.07, 0.075), "quadratic air-drag coefficient k_d is drawn uniformly from "
              "[lo, hi] [N/(m/s)^2]", lo=0.0, hi=100.0, length=2),
    ParamSpec("drag_redraw_interval_s", 1.0, "the drag coefficient is redrawn every this many seconds of sim time [s]",
              lo=0.0, lo_open=True, hi=1.0e6),
    ParamSpec("damping_torque_coefficients", (3.5e-3, 3.9e-3, 3.4e-3),
              "air damping torque coefficients about body x, y, z [N m/(rad/s)^2]", lo=0.0, hi=100.0, length=3),
    ParamSpec("gravity_mps2", 9.81, "gravitational acceleration g [m/s^2]", lo=0.0, hi=100.0),
)

DEFAULTS = {s.name: s.default for s in SPECS}   # config/uav.yaml's values, the F450 model
_DEFAULT_ROTOR_SPEED_MAX = DEFAULTS["rotor_speed_max_radps"]


@dataclass(frozen=True)
class QuadrotorParams:
    """Table 2 parameters in SI units (see ``SPECS`` for each meaning)."""

    mass_kg: float
    arm_length_m: float
    thrust_coefficient: float
    torque_coefficient: float
    inertia_kgm2: tuple[float, float, float]
    motor_time_constant_s: float
    rotor_inertia_kgm2: float
    rotor_speed_max_radps: float
    drag_coefficient_range: tuple[float, float]
    drag_redraw_interval_s: float
    damping_torque_coefficients: tuple[float, float, float]
    gravity_mps2: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "QuadrotorParams":
        p = parse_params(SPECS, values, allow_unknown=True)
        lo, hi = p["drag_coefficient_range"]
        if lo > hi:
            raise ConfigError("drag_coefficient_range", f"lower bound {lo} exceeds upper bound {hi}")
        airframe = cls(**p)
        # The key an error names (and so the file it blames): the mass, unless the rotor limit was
        # lowered below Table 2's.
        key = "rotor_speed_max_radps" if p["rotor_speed_max_radps"] < _DEFAULT_ROTOR_SPEED_MAX else "mass_kg"
        check_hover_margin(airframe, key, "the vehicle")
        return airframe

    @property
    def hover_rotor_speed_radps(self) -> float:
        """Rotor speed at which four rotors balance the weight: sqrt(m g / (4 c_T))."""
        return math.sqrt(self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coefficient))

    @property
    def max_thrust_n(self) -> float:
        """Total thrust with every rotor at its speed limit [N]."""
        return 4.0 * self.thrust_coefficient * self.rotor_speed_max_radps ** 2


def check_hover_margin(airframe: QuadrotorParams, key: str, what: str,
                       rotor_fractions: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)) -> None:
    """Refuse (ConfigError naming ``key``) a vehicle whose full thrust — every rotor at
    ``rotor_speed_max_radps``, rotor i delivering ``rotor_fractions[i]`` of it (a faulty rotor) —
    is less than MIN_THRUST_TO_WEIGHT times its weight m g."""
    available_n = airframe.thrust_coefficient * airframe.rotor_speed_max_radps ** 2 * sum(rotor_fractions)
    weight_n = airframe.mass_kg * airframe.gravity_mps2
    if available_n < MIN_THRUST_TO_WEIGHT * weight_n:
        raise ConfigError(key,
                          f"{what} cannot hover with margin: its rotors at {airframe.rotor_speed_max_radps:g} rad/s "
                          f"give {available_n:.2f} N, {available_n / weight_n:.2f} times its weight of "
                          f"{airframe.mass_kg:g} kg x {airframe.gravity_mps2:g} m/s^2 = {weight_n:.2f} N "
                          f"(thrust-to-weight must be at least {MIN_THRUST_TO_WEIGHT:g})")


def check_true_vehicle(nominal: QuadrotorParams, mismatch: Any) -> None:
    """The vehicle the plant flies — the nominal airframe with a scenario's payload
    (``mismatch.mass_factor``) and faulty rotor (``fault.*``, once faulty), ``mismatch`` a
    :class:`rfpid_sim.model_mismatch.ModelMismatch` (not imported: it imports this module) — must
    hover with the margin of :func:`check_hover_margin` too; ConfigError naming the key to blame."""
    key = "fault.thrust_fraction" if mismatch.mass_factor == 1.0 and mismatch.fault_rotor else "mismatch.mass_factor"
    check_hover_margin(mismatch.true_airframe(nominal), key,
                       "the true vehicle (the scenario's payload and rotor fault)",
                       mismatch.rotor_effectiveness(math.inf))
