"""The vehicle the controllers do not know: payload, inertia and motor mismatch, a rotor fault.

Every controller keeps the nominal airframe of ``config/uav.yaml`` (the ``/**`` section) as its
model; these plant-only parameters (``mismatch.*``, ``fault.*``) make the simulated vehicle
differ from it:

- ``mismatch.mass_factor``: true mass = factor × nominal (a payload);
- ``mismatch.inertia_factor``: true J = factor × nominal J;
- ``mismatch.motor_time_constant_factor``: true T_m = factor × nominal T_m;
- ``fault.rotor`` i (1–4, eq. (3) numbering; 0: none) delivers ``fault.thrust_fraction`` of its
  thrust c_T ϖ_i² — and of its reaction torque c_M ϖ_i², both being the same propeller's lift
  and drag — from sim time ``fault.start_s`` on (a damaged propeller or a weak motor).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any, Mapping

from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams

HEALTHY = (1.0, 1.0, 1.0, 1.0)

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("mismatch.mass_factor", 1.0, "true mass / nominal mass (payload) [-]", lo=0.1, hi=10.0),
    ParamSpec("mismatch.inertia_factor", 1.0, "true inertia / nominal inertia [-]", lo=0.1, hi=10.0),
    ParamSpec("mismatch.motor_time_constant_factor", 1.0, "true motor time constant / nominal [-]", lo=0.1, hi=10.0),
    ParamSpec("fault.rotor", 0, "rotor (1-4, eq. 3 numbering) that loses thrust; 0: no fault", lo=0, hi=4),
    ParamSpec("fault.thrust_fraction", 1.0, "fraction of its thrust and torque the faulty rotor delivers [-]",
              lo=0.0, hi=1.0),
    ParamSpec("fault.start_s", 0.0, "sim time from which the rotor is faulty [s]", lo=0.0, hi=1.0e6),
)


@dataclass(frozen=True)
class ModelMismatch:
    """The true vehicle's departures from the nominal airframe (see the module docstring)."""

    mass_factor: float = 1.0
    inertia_factor: float = 1.0
    motor_time_constant_factor: float = 1.0
    fault_rotor: int = 0
    fault_thrust_fraction: float = 1.0
    fault_start_s: float = 0.0

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "ModelMismatch":
        m = parse_section(SPECS[:3], values, "mismatch")
        f = parse_section(SPECS[3:], values, "fault")
        return cls(m["mass_factor"], m["inertia_factor"], m["motor_time_constant_factor"],
                   f["rotor"], f["thrust_fraction"], f["start_s"])

    def true_airframe(self, nominal: QuadrotorParams) -> QuadrotorParams:
        """The airframe the plant integrates."""
        return replace(nominal, mass_kg=nominal.mass_kg * self.mass_factor,
                       inertia_kgm2=tuple(j * self.inertia_factor for j in nominal.inertia_kgm2),
                       motor_time_constant_s=nominal.motor_time_constant_s * self.motor_time_constant_factor)

    def rotor_effectiveness(self, t_s: float) -> tuple[float, float, float, float]:
        """Fraction of its nominal thrust and torque each rotor delivers at sim time ``t_s``."""
        if self.fault_rotor == 0 or t_s < self.fault_start_s:
            return HEALTHY
        return self._faulty

    @cached_property
    def _faulty(self) -> tuple[float, float, float, float]:
        # Built once: the plant asks at every physics step.
        return tuple(self.fault_thrust_fraction if i + 1 == self.fault_rotor else 1.0 for i in range(4))
