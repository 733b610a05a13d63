"""Incremental nonlinear dynamic inversion (INDI) of the angular acceleration, the ``law: indi`` attitude loop.

E. J. J. Smeur, Q. P. Chu, G. C. H. E. de Croon, "Adaptive incremental nonlinear dynamic inversion
for attitude control of micro air vehicles", J. Guidance, Control, and Dynamics 39(3), 2016.

Instead of a model of the whole rotational dynamics, INDI inverts only the control effectiveness
around the present state: the angular acceleration the vehicle has now, Ω̇, already contains every
torque acting on it (drag, a weak rotor, the gyroscopic term), so the torque increment that turns
Ω̇ into the wanted ν is J (ν − Ω̇) (their eq. 9–12). With the measured rotor speeds ϖ (the
plant's ``rotor_speeds``) and the body rates both passed through the same second-order filter
(:mod:`rfpid_control.second_order_filter`, their §III.A), per axis::

    ω_sp = clip(K_Θ ⊙ (Θ_d − Θ), ±max_rate)            the cascade's eq. (15), :func:`rate_setpoint_row`
    ν    = clip(rate_kp ⊙ (ω_sp − Ω), ±max_angular_accel)   virtual control (their eq. 14, a rate P)
    τ_f  = M_τ ϖ_f²                                     the torque the filtered rotor speeds make, eq. (3)
    τ    = τ_f + J ⊙ (ν − Ω̇_f)                          the increment (their eq. 12)
    ϖ    = inverse of eq. (3) for (f, τ)                :func:`rfpid_common.rotor_mixing.rotor_speeds_row`

The gains are the cascade's (``angle_kp``, ``max_rate_radps``, ``rate_kp``,
``max_angular_accel_radps2``), so the three attitude laws fly at one stiffness; the effectiveness
(M_τ, J) is the nominal airframe's, as a real vehicle knows only its model. Departures: the thrust
f is the position law's, not incremented (the position law in ``law: indi`` already closes the
loop on the measured acceleration, :mod:`rfpid_control.indi_position_law`); and while the vehicle
rests on the ground (the ground holds the attitude, so Ω̇ = 0 whatever the rotors do) the
increment would integrate like an unbounded integrator, so there τ = J ⊙ ν (the filters keep
running). The filters start at the first measurement at rest (y = u, ẏ = 0).

The law is one kernel over rows, :func:`indi_attitude_rows`; :class:`BatchIndiAttitudeLaw` runs N
vehicles (the batch engine gives it the rows' measured rotor speeds), :class:`IndiAttitudeLaw` is its
one-vehicle user.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_max, py_min
from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import BatchRotorMixer, mixing_matrix, rotor_speeds_row
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate
from rfpid_control.attitude_loop import INERTIA, AttitudeLoopConfig, rate_setpoint_row
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint
from rfpid_control.second_order_filter import discretise, filter_rows

FILTER_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("indi.filter_cutoff_radps", 50.0,
              "law indi: natural frequency w_n of the second-order filter of the measurements "
              "(Smeur et al. 2016 eq. 13: 50) [rad/s]", lo=0.0, lo_open=True, hi=1.0e4),
    ParamSpec("indi.filter_damping", 0.55, "law indi: damping ratio zeta of that filter (Smeur et al. 2016: 0.55)",
              lo=0.0, lo_open=True, hi=10.0),
)


@dataclass(frozen=True)
class IndiFilter:
    """The ``indi.*`` filter of a loop: natural frequency [rad/s] and damping ratio."""

    filter_cutoff_radps: float
    filter_damping: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "IndiFilter":
        return cls(**parse_section(FILTER_SPECS, values, "indi"))

    def coefficients(self, period_s: float) -> np.ndarray:
        return discretise(self.filter_cutoff_radps, self.filter_damping, period_s)


# Columns of the per-row parameters (``params``, (N, 13)): the cascade attitude loop's nine
# (ANGLE_KP, MAX_RATE, INERTIA, so rate_setpoint_row reads them), then rate_kp per axis and the
# angular-acceleration bound.
RATE_KP, ACCEL_LIMIT = 9, 12
N_PARAMS = 13


def law_row(config: AttitudeLoopConfig, airframe: QuadrotorParams) -> list[float]:
    """One row of ``params`` (the cascade's gains and limits, the nominal inertia)."""
    return [float(x) for x in (*config.angle_kp, *config.max_rate_radps, *airframe.inertia_kgm2,
                               *config.rate_kp, config.max_angular_accel_radps2)]


@njit(cache=True)
def indi_attitude_rows(euler_sp, thrust_n, euler, w, rotor_speeds, on_ground, started, params, coeffs,
                       rate_filter, rotor_filter, matrix, inverse, max_sq, torque_out, out, saturated) -> None:
    """Kernel over rows, Smeur et al. 2016 eq. (9)-(14) as the module docstring writes them: filters
    ``rate_filter`` (N, 3, 2) and ``rotor_filter`` (N, 4, 2) advanced by one sample (started at the
    first, ``started`` (N,) int64), the torque τ (``torque_out`` (N, 3) [N·m]) and the rotor speeds
    ``out`` (N, 4) [rad/s] (``saturated`` (N,)); ``matrix``/``inverse`` (N, 4, 4) eq. (3) and its
    inverse, ``max_sq`` (N,) ϖ_max²."""
    for i in range(w.shape[0]):
        if started[i] == 0:
            started[i] = 1
            for c in range(3):
                rate_filter[i, c, 0], rate_filter[i, c, 1] = w[i, c], 0.0
            for c in range(4):
                rotor_filter[i, c, 0], rotor_filter[i, c, 1] = rotor_speeds[i, c], 0.0
    filter_rows(rate_filter, w, coeffs)
    filter_rows(rotor_filter, rotor_speeds, coeffs)
    for i in range(w.shape[0]):
        for j in range(3):
            lim = params[i, ACCEL_LIMIT]
            nu = py_min(py_max(params[i, RATE_KP + j] * (rate_setpoint_row(euler_sp, euler, params, i, j) - w[i, j]),
                               -lim), lim)
            inertia = params[i, INERTIA + j]
            if on_ground[i]:
                torque_out[i, j] = inertia * nu
            else:
                tau_f = 0.0
                for k in range(4):
                    tau_f += matrix[i, j + 1, k] * (rotor_filter[i, k, 0] * rotor_filter[i, k, 0])
                torque_out[i, j] = tau_f + inertia * (nu - rate_filter[i, j, 1])
        saturated[i] = rotor_speeds_row(inverse[i], max_sq[i], thrust_n[i], torque_out[i, 0], torque_out[i, 1],
                                        torque_out[i, 2], out[i])


class BatchIndiAttitudeLaw:
    """The INDI attitude law over N rows (one vehicle each, its configuration, filter and nominal airframe)."""

    def __init__(self, configs: Sequence[AttitudeLoopConfig], indis: Sequence[IndiFilter],
                 airframes: Sequence[QuadrotorParams], dt_s: float):
        n = len(configs)
        self.dt_s = float(dt_s)
        self.matrix = np.ascontiguousarray(np.array(
            [mixing_matrix(a.arm_length_m, a.thrust_coefficient, a.torque_coefficient) for a in airframes],
            dtype=float).reshape(n, 4, 4))
        self.mixer = BatchRotorMixer(airframes)
        self.params = np.zeros((n, N_PARAMS))
        self.coeffs = np.zeros((n, 6))
        for i, (config, indi, airframe) in enumerate(zip(configs, indis, airframes)):
            self.configure(i, config, airframe, indi)
        self.started = np.zeros(n, dtype=np.int64)
        self.rate_filter = np.zeros((n, 3, 2))
        self.rotor_filter = np.zeros((n, 4, 2))
        self.torque = np.zeros((n, 3))

    def configure(self, i: int, config: AttitudeLoopConfig, airframe: QuadrotorParams,
                  indi: IndiFilter | None = None) -> None:
        """Row ``i`` takes the cascade's gains and limits of ``config`` and, if given, a new filter."""
        self.params[i] = law_row(config, airframe)
        if indi is not None:
            self.coeffs[i] = indi.coefficients(self.dt_s)

    def take(self, index: np.ndarray) -> None:
        self.matrix, self.params, self.coeffs = self.matrix[index], self.params[index], self.coeffs[index]
        self.started, self.torque = self.started[index], self.torque[index]
        self.rate_filter, self.rotor_filter = self.rate_filter[index], self.rotor_filter[index]
        self.mixer.take(index)

    def reset(self) -> None:
        """The filters start again at the next measurement."""
        self.started[:] = 0

    def step(self, euler_sp, thrust_n, euler, w, rotor_speeds, on_ground) -> np.ndarray:
        """(N, 4) rotor speeds [rad/s] for setpoint angles (N, 3) and thrust (N,), the vehicle's angles and
        body rates (N, 3), the measured rotor speeds (N, 4) and ``on_ground`` (N,)."""
        out = np.empty((len(self.params), 4))
        rows = (np.ascontiguousarray(a, dtype=np.float64) for a in (euler_sp, thrust_n, euler, w, rotor_speeds))
        indi_attitude_rows(*rows, np.ascontiguousarray(on_ground, dtype=np.bool_), self.started, self.params,
                           self.coeffs, self.rate_filter, self.rotor_filter, self.matrix, self.mixer.inverse,
                           self.mixer.max_sq, self.torque, out, self.mixer.saturated)
        return out

    def update(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint, measured) -> np.ndarray:
        """(N, 4) rotor speed commands; ``measured.rotor_speeds_radps`` (N, 4)."""
        return self.step(sp.euler_rad, sp.thrust_n, est.euler_rad, est.angular_velocity_radps,
                         measured.rotor_speeds_radps, est.on_ground)


class IndiAttitudeLaw:
    """INDI attitude law at ``attitude_rate_hz`` for one vehicle (a one-row :class:`BatchIndiAttitudeLaw`);
    the attitude-law interface with ``reads = ("rotor_speeds",)``: ``update(est, sp, measured)``."""

    def __init__(self, config: AttitudeLoopConfig, indi: IndiFilter, airframe: QuadrotorParams, dt_s: float):
        self.airframe, self.dt_s = airframe, float(dt_s)
        self.rows = BatchIndiAttitudeLaw([config], [indi], [airframe], dt_s)
        self._inputs = np.zeros((3, 1, 3))      # setpoint angles, angles, body rates
        self._rotors = np.zeros((1, 4))
        self._thrust = np.zeros(1)
        self._on_ground = np.zeros(1, dtype=np.bool_)

    # the row's filter states, coefficients and last torque [N m] (views)
    rate_filter = property(lambda self: self.rows.rate_filter)
    rotor_filter = property(lambda self: self.rows.rotor_filter)
    coeffs = property(lambda self: self.rows.coeffs)
    torque = property(lambda self: self.rows.torque)

    def apply_config(self, config: AttitudeLoopConfig, indi: IndiFilter | None = None) -> None:
        """Take the cascade's gains and limits of ``config`` and, if given, a new filter (filter state kept)."""
        self.rows.configure(0, config, self.airframe, indi)

    def apply_params(self, context) -> None:
        """The controller-plug-in form of :meth:`apply_config`."""
        self.apply_config(context.config, IndiFilter.from_params(context.values))

    def reset(self) -> None:
        self.rows.reset()

    def update(self, est: StateEstimate, sp: AttitudeSetpoint, measured) -> list[float]:
        """Rotor speed commands [rad/s] for odometry ``est``, setpoint ``sp`` and ``measured.rotor_speeds_radps``."""
        x = self._inputs
        x[0, 0], x[1, 0], x[2, 0] = sp.euler_rad, est.euler_rad, est.angular_velocity_radps
        self._rotors[0] = measured.rotor_speeds_radps
        self._thrust[0] = sp.thrust_n
        self._on_ground[0] = est.on_ground
        return self.rows.step(x[0], self._thrust, x[1], x[2], self._rotors, self._on_ground)[0].tolist()

    def telemetry(self) -> list[float]:
        """The filtered angular acceleration Ω̇_f [rad/s², body FLU] (what the increment is taken from)."""
        return self.rows.rate_filter[0, :, 1].tolist()

    @property
    def saturated(self) -> bool:
        return bool(self.rows.mixer.saturated[0])
