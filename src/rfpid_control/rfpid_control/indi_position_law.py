"""INDI of the linear acceleration, the ``law: indi`` position loop's measured-acceleration correction.

E. Tal, S. Karaman, "Accurate tracking of aggressive quadrotor trajectories using incremental
nonlinear dynamic inversion and differential flatness", IEEE Trans. Control Systems Technology
29(3), 2021, §IV.B: the commanded specific thrust is the filtered one the vehicle makes now plus
the difference between the wanted and the filtered measured acceleration,

    τ_d = τ_f + (a_cmd − a_f)                                             their eq. (28)

With the accelerometer's specific force s = R⁻¹(a − g_vec) (the plant's ``imu``) and the thrust
the measured rotor speeds make, τ = c_T Σϖ²/m · R e_3, this is τ_d = a_cmd − g_vec − d̂ with

    d̂ = filtered R (s − c_T Σϖ²/m e_3)                                     [m/s², world ENU]

the acceleration no model term explains (drag, wind, a mass or thrust error). So the law flies its
base position law (``indi.base_law``: SE(3)'s PD on position and velocity with the reference's
acceleration fed forward, Tal and Karaman's outer loop) with the reference acceleration
a_ref − d̂ (:mod:`rfpid_control.acceleration_augmentation`), and the base law's bounds and
thrust-direction construction turn τ_d into the attitude and thrust setpoint. The world-frame
signal passes the second-order filter of :mod:`rfpid_control.second_order_filter` (``indi.*``,
the same defaults as the attitude loop's, Smeur et al. 2016) at the position-loop rate; the
specific force and the modelled thrust are filtered together, so they stay synchronised. c_T and
m are the nominal airframe's. While the vehicle rests on the ground the ground's reaction is in s
and no thrust model explains it: there the filter is held at zero, so the correction starts from
nothing at lift-off.

One kernel over rows, :func:`indi_acceleration_rows`; :class:`BatchIndiAcceleration` holds N rows
(the batch engine gives it the rows' ``imu`` and ``rotor_speeds``), :class:`IndiAcceleration` one.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import rotate_row
from rfpid_control.indi_attitude_law import FILTER_SPECS, IndiFilter
from rfpid_control.second_order_filter import filter_rows

SPECS: tuple[ParamSpec, ...] = FILTER_SPECS + (
    ParamSpec("indi.base_law", "se3", "law indi: the position law whose reference acceleration it corrects "
              "(se3: Tal and Karaman's PD + feed-forward)", choices=("se3", "cascade")),
)


def position_config(values) -> tuple[IndiFilter, str]:
    """The position loop's ``indi.*`` parameters: its filter and its base law."""
    p = parse_section(SPECS, values, "indi")
    return IndiFilter(p["filter_cutoff_radps"], p["filter_damping"]), p["base_law"]


@njit(cache=True)
def indi_acceleration_rows(q, specific_force, rotor_speeds, on_ground, thrust_per_mass, coeffs, state, d_out) -> None:
    """Kernel over rows (module docstring): ``q`` (N, 4) the measured attitude, ``specific_force``
    (N, 3) [m/s², body FLU], ``rotor_speeds`` (N, 4) [rad/s], ``thrust_per_mass`` (N,) c_T/m
    [N s²/kg]; the world-frame unexplained acceleration passes the filter ``state`` (N, 3, 2) (held at
    zero on the ground) and ``d_out`` (N, 3) gets its filtered value d̂ [m/s²]."""
    n = q.shape[0]
    raw = np.empty((n, 3))
    for i in range(n):
        thrust = 0.0
        for k in range(4):
            thrust += rotor_speeds[i, k] * rotor_speeds[i, k]
        thrust *= thrust_per_mass[i]
        raw[i, 0], raw[i, 1], raw[i, 2] = rotate_row(q[i, 0], q[i, 1], q[i, 2], q[i, 3], specific_force[i, 0],
                                                     specific_force[i, 1], specific_force[i, 2] - thrust)
    filter_rows(state, raw, coeffs)
    for i in range(n):
        for j in range(3):
            if on_ground[i]:
                state[i, j, 0], state[i, j, 1] = 0.0, 0.0
            d_out[i, j] = state[i, j, 0]


class BatchIndiAcceleration:
    """The measured-acceleration correction d̂ of N rows (:func:`indi_acceleration_rows`)."""

    def __init__(self, indis, airframes, period_s: float):
        self.period_s = float(period_s)
        self.thrust_per_mass = np.array([a.thrust_coefficient / a.mass_kg for a in airframes], dtype=float)
        self.coeffs = np.zeros((len(indis), 6))
        for i, indi in enumerate(indis):
            self.configure(i, indi)
        self.state = np.zeros((len(indis), 3, 2))
        self.d = np.zeros((len(indis), 3))

    def configure(self, i: int, indi: IndiFilter) -> None:
        self.coeffs[i] = indi.coefficients(self.period_s)

    def take(self, index: np.ndarray) -> None:
        self.thrust_per_mass, self.coeffs = self.thrust_per_mass[index], self.coeffs[index]
        self.state, self.d = self.state[index], self.d[index]

    def reset(self) -> None:
        self.state[:] = 0.0

    def offset(self, q, specific_force, rotor_speeds, on_ground) -> np.ndarray:
        """(N, 3) d̂ [m/s², world ENU] of the measured attitudes (N, 4), the ``imu`` specific forces (N, 3)
        and the rotor speeds (N, 4)."""
        rows = (np.ascontiguousarray(a, dtype=np.float64) for a in (q, specific_force, rotor_speeds))
        indi_acceleration_rows(*rows, np.ascontiguousarray(on_ground, dtype=np.bool_), self.thrust_per_mass,
                               self.coeffs, self.state, self.d)
        return self.d

    def offset_of(self, est, measured) -> np.ndarray:
        """:meth:`offset` of a BatchStateEstimate and the rows' Measured arrays."""
        return self.offset(est.quaternion_wxyz, measured.specific_force_body_mps2, measured.rotor_speeds_radps,
                           est.on_ground)


class IndiAcceleration:
    """The measured-acceleration correction d̂ of one vehicle (a one-row :class:`BatchIndiAcceleration`)."""

    def __init__(self, indi: IndiFilter, airframe: QuadrotorParams, period_s: float):
        self.rows = BatchIndiAcceleration([indi], [airframe], period_s)
        self._q = np.zeros((1, 4))
        self._sf = np.zeros((1, 3))
        self._rotors = np.zeros((1, 4))
        self._on_ground = np.zeros(1, dtype=np.bool_)

    # the row's filter state and coefficients (views)
    state = property(lambda self: self.rows.state)
    coeffs = property(lambda self: self.rows.coeffs)

    def configure_from(self, context) -> None:
        self.rows.configure(0, position_config(context.values)[0])

    def reset(self) -> None:
        self.rows.reset()

    def offset(self, est, measured) -> np.ndarray:
        """(1, 3) d̂ [m/s², world ENU] of odometry ``est`` and the ``imu`` and ``rotor_speeds`` reads."""
        self._q[0] = est.quaternion_wxyz
        self._sf[0] = measured.specific_force_body_mps2
        self._rotors[0] = measured.rotor_speeds_radps
        self._on_ground[0] = est.on_ground
        return self.rows.offset(self._q, self._sf, self._rotors, self._on_ground)

    def telemetry(self) -> list[float]:
        return self.rows.d[0].tolist()
