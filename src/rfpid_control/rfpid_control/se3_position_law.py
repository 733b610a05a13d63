"""The SE(3) geometric position law of Lee, Leok and McClamroch (2010), the ``law: se3`` position loop.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
49th IEEE Conference on Decision and Control, 2010. The frames, gains and departures from Lee
are described in :mod:`rfpid_control.se3_control` (which also chooses the law from the config).

Position law (:class:`Se3PositionLaw`, at ``position_rate_hz``)::

    e_x = p_ref − p,  e_v = v_ref − v                                     Lee eq. (6)–(7), signs flipped
    a   = k_x ⊙ e_x + k_v ⊙ e_v + a_ref,  F_d = m (a + g e_z)             eq. (12), ENU
    f   = F_d · R e_3                                                     eq. (15)
    b3d = F_d / ‖F_d‖,  b1d = (cos ψ_d, sin ψ_d, 0)
    b2d = b3d × b1d / ‖b3d × b1d‖,  R_d = [b2d × b3d, b2d, b3d]           eq. (12)–(13)

with a bounded as the cascade bounds it (a_z to ±``max_accel_z_mps2`` and g + a_z ≥
``MIN_VERTICAL_FRACTION``·g; the horizontal part scaled to at most ``max_accel_xy_mps2`` and
(g + a_z)·tan(``max_tilt_rad``)) and f clipped into [``thrust_min_fraction``,
``thrust_max_fraction``]·f_max. No integrators.

The law is written once, as kernels over rows (numba; one row per vehicle):
:func:`se3_position_rows` (the whole tick), :func:`se3_acceleration_rows` (the bounded
commanded acceleration alone) and :func:`matrix_to_quaternion_rows` (Shepperd's method).
:class:`BatchSe3PositionLaw` runs N vehicles; :class:`Se3PositionLaw` is its one-vehicle user.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_hypot, py_max, py_min
from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import (
    BatchStateEstimate,
    StateEstimate,
    body_z_axis_row,
    quaternion_to_euler_array,
)
from rfpid_control.position_loop import (
    GRAVITY,
    LAW_COLUMNS,
    MASS,
    MAX_ACCEL_XY,
    MAX_ACCEL_Z,
    MAX_THRUST,
    MAX_TILT,
    THRUST_MAX_FRACTION,
    THRUST_MIN_FRACTION,
    AttitudeSetpoint,
    BatchAttitudeSetpoint,
    BatchReference,
    PositionLoopConfig,
    law_parameters,
    yaw_setpoint_row,
)

POSITION_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("se3.kx_per_s2", (24.0, 24.0, 24.0),
              "law se3: position gain k_x/m per axis x, y, z (Lee et al. 2010 eq. 12) [1/s^2]",
              lo=0.0, hi=1000.0, length=3),
    ParamSpec("se3.kv_per_s", (8.0, 8.0, 8.0),
              "law se3: velocity gain k_v/m per axis x, y, z (Lee et al. 2010 eq. 12) [1/s]",
              lo=0.0, hi=100.0, length=3),
)

# The vertical specific force g + a_z is kept at least this fraction of g (see the module docstring).
MIN_VERTICAL_FRACTION = 0.05


@dataclass(frozen=True)
class Se3PositionGains:
    kx_per_s2: tuple[float, float, float]
    kv_per_s: tuple[float, float, float]

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "Se3PositionGains":
        """The ``se3.*`` keys of a position-loop parameter set (other keys ignored, a typo under
        ``se3.`` refused)."""
        return cls(**parse_section(POSITION_SPECS, values, "se3"))


# ----------------------------------------------------------------------------- the kernels
@njit(cache=True)
def matrix_to_quaternion_row(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method: the largest
    of w, x, y, z is taken from the diagonal, so no division by a small number)."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q0, q1, q2, q3 = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(py_max(1.0 + r00 - r11 - r22, 0.0))
        q0, q1, q2, q3 = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * math.sqrt(py_max(1.0 + r11 - r00 - r22, 0.0))
        q0, q1, q2, q3 = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(py_max(1.0 + r22 - r00 - r11, 0.0))
        q0, q1, q2, q3 = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    n = math.sqrt(0.0 + q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    sign = -1.0 if q0 < 0.0 else 1.0
    return sign * q0 / n, sign * q1 / n, sign * q2 / n, sign * q3 / n


@njit(cache=True)
def matrix_to_quaternion_rows(r, q) -> None:
    """Kernel over rows: q (N, 4) of rotation matrices r (N, 3, 3) (:func:`matrix_to_quaternion_row`)."""
    for i in range(r.shape[0]):
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = matrix_to_quaternion_row(
            r[i, 0, 0], r[i, 0, 1], r[i, 0, 2], r[i, 1, 0], r[i, 1, 1], r[i, 1, 2], r[i, 2, 0], r[i, 2, 1], r[i, 2, 2])


@njit(cache=True)
def _acceleration_row(i, p, v, p_ref, v_ref, a_ref, gains, params):
    """a = k_x ⊙ e_x + k_v ⊙ e_v + a_ref of row i, bounded (module docstring) [m/s²]."""
    g = params[i, GRAVITY]
    a0 = gains[i, 0] * (p_ref[i, 0] - p[i, 0]) + gains[i, 3] * (v_ref[i, 0] - v[i, 0]) + a_ref[i, 0]
    a1 = gains[i, 1] * (p_ref[i, 1] - p[i, 1]) + gains[i, 4] * (v_ref[i, 1] - v[i, 1]) + a_ref[i, 1]
    a2 = gains[i, 2] * (p_ref[i, 2] - p[i, 2]) + gains[i, 5] * (v_ref[i, 2] - v[i, 2]) + a_ref[i, 2]
    max_az = params[i, MAX_ACCEL_Z]
    az = py_min(py_max(a2, -max_az), max_az)
    az = py_max(az, (MIN_VERTICAL_FRACTION - 1.0) * g)
    h = py_hypot(a0, a1)
    h_max = py_min(params[i, MAX_ACCEL_XY], (g + az) * math.tan(params[i, MAX_TILT]))
    scale = h_max / h if h > h_max else 1.0
    return a0 * scale, a1 * scale, az


@njit(cache=True)
def se3_acceleration_rows(p, v, p_ref, v_ref, a_ref, gains, params, a) -> None:
    """Kernel over rows: the bounded commanded acceleration a (N, 3) [m/s²]; ``gains`` (N, 6) =
    (k_x, k_v) per axis, ``params`` the position laws' columns (:func:`rfpid_control.position_loop.law_parameters`)."""
    for i in range(p.shape[0]):
        a[i, 0], a[i, 1], a[i, 2] = _acceleration_row(i, p, v, p_ref, v_ref, a_ref, gains, params)


@njit(cache=True)
def _unit(u0, u1, u2):
    n = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    return u0 / n, u1 / n, u2 / n


@njit(cache=True)
def _cross(u0, u1, u2, v0, v1, v2):
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


@njit(cache=True)
def se3_position_rows(p, v, q, euler, p_ref, v_ref, a_ref, ref_yaw, gains, params, held, q_out, thrust_out) -> None:
    """Kernel over rows, Lee eq. (12)–(15): F_d = m (a + g e_z) of the bounded acceleration, the
    thrust f = F_d · R e_3 clipped into its fractions of f_max (``thrust_out`` (N,) [N]), and R_d from
    b3d = F_d/‖F_d‖ and the yaw setpoint (held or tracked, ``held`` as in the cascade) as a
    quaternion (``q_out`` (N, 4))."""
    for i in range(p.shape[0]):
        m, g = params[i, MASS], params[i, GRAVITY]
        a0, a1, a2 = _acceleration_row(i, p, v, p_ref, v_ref, a_ref, gains, params)
        f0, f1, f2 = m * a0, m * a1, m * (g + a2)
        b30, b31, b32 = body_z_axis_row(q[i, 0], q[i, 1], q[i, 2], q[i, 3])                  # R e_3
        thrust = f0 * b30 + f1 * b31 + f2 * b32                                              # eq. (15)
        f_max = params[i, MAX_THRUST]
        thrust_out[i] = py_min(py_max(thrust, params[i, THRUST_MIN_FRACTION] * f_max),
                               params[i, THRUST_MAX_FRACTION] * f_max)
        yaw_sp = yaw_setpoint_row(params[i], euler[i, 2], ref_yaw[i], held[i])
        d30, d31, d32 = _unit(f0, f1, f2)
        c0, c1, c2 = _cross(d30, d31, d32, math.cos(yaw_sp), math.sin(yaw_sp), 0.0)
        d20, d21, d22 = _unit(c0, c1, c2)                              # ‖·‖ ≥ cos(max_tilt) > 0
        d10, d11, d12 = _cross(d20, d21, d22, d30, d31, d32)
        q_out[i, 0], q_out[i, 1], q_out[i, 2], q_out[i, 3] = matrix_to_quaternion_row(
            d10, d20, d30, d11, d21, d31, d12, d22, d32)               # R_d = [b1d, b2d, b3d] as columns


def matrix_to_quaternion_array(r: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions, w ≥ 0, of rotation matrices (N, 3, 3) (:func:`matrix_to_quaternion_rows`)."""
    r = np.ascontiguousarray(r, dtype=np.float64)
    q = np.empty((r.shape[0], 4))
    matrix_to_quaternion_rows(r, q)
    return q


Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def matrix_to_quaternion(r: Matrix) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (one row of the kernel)."""
    q = matrix_to_quaternion_array(np.asarray(r, dtype=np.float64).reshape(1, 3, 3))[0]
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


# ----------------------------------------------------------------------------- the laws
def _gain_row(gains: Se3PositionGains) -> list[float]:
    return [float(k) for k in (*gains.kx_per_s2, *gains.kv_per_s)]


def _rows(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class BatchSe3PositionLaw:
    """Lee et al. 2010 eq. (12)–(15) for N vehicles, one configuration, gains and airframe per row."""

    def __init__(self, configs: Sequence[PositionLoopConfig], gains: Sequence[Se3PositionGains],
                 airframes: Sequence[QuadrotorParams], dt_s: float):
        n = len(configs)
        self.dt_s = float(dt_s)
        self.params = np.zeros((n, LAW_COLUMNS))
        self.gains = np.zeros((n, 6))            # k_x (x, y, z), k_v (x, y, z) per row
        self.held_yaw = np.zeros((n, 2))
        for i, (config, k, airframe) in enumerate(zip(configs, gains, airframes)):
            self.configure(i, config, airframe, k)

    def configure(self, i: int, config: PositionLoopConfig, airframe: QuadrotorParams,
                  gains: Se3PositionGains | None = None) -> None:
        """Row ``i`` takes the limits of ``config``, the airframe and, if given, new gains."""
        self.params[i] = law_parameters(config, airframe)
        if gains is not None:
            self.gains[i] = _gain_row(gains)

    def take(self, index: np.ndarray) -> None:
        self.params, self.gains, self.held_yaw = self.params[index], self.gains[index], self.held_yaw[index]

    def commanded_acceleration(self, est: BatchStateEstimate, ref: BatchReference) -> np.ndarray:
        """a = k_x ⊙ e_x + k_v ⊙ e_v + a_ref, bounded as the module docstring says [m/s²], (N, 3)."""
        a = np.empty((len(self.params), 3))
        se3_acceleration_rows(_rows(est.position_m), _rows(est.velocity_world_mps), _rows(ref.position_m),
                              _rows(ref.velocity_mps), _rows(ref.acceleration_mps2), self.gains, self.params, a)
        return a

    def update(self, est: BatchStateEstimate, ref: BatchReference) -> BatchAttitudeSetpoint:
        """One position tick (eq. 12–15 per row)."""
        q, thrust = self.step(est.position_m, est.velocity_world_mps, est.quaternion_wxyz, est.euler_rad,
                              ref.position_m, ref.velocity_mps, ref.acceleration_mps2, ref.yaw_rad)
        return BatchAttitudeSetpoint(q, thrust, quaternion_to_euler_array(q))

    def step(self, p, v, q, euler, p_ref, v_ref, a_ref, ref_yaw):
        """The tick on arrays ((N, 3), the vehicle's quaternion (N, 4), ``ref_yaw`` (N,)); returns the
        setpoint quaternion (N, 4) and thrust (N,) [N]."""
        n = len(self.params)
        q_out, thrust = np.empty((n, 4)), np.empty(n)
        se3_position_rows(_rows(p), _rows(v), _rows(q), _rows(euler), _rows(p_ref), _rows(v_ref), _rows(a_ref),
                          _rows(ref_yaw), self.gains, self.params, self.held_yaw, q_out, thrust)
        return q_out, thrust


class Se3PositionLaw:
    """Lee eq. (12)–(15) at ``position_rate_hz`` for one vehicle (a one-row :class:`BatchSe3PositionLaw`):
    same interface as :class:`rfpid_control.position_loop.PositionLoop` (``update``, ``reset``,
    ``apply_config``)."""

    def __init__(self, config: PositionLoopConfig, gains: Se3PositionGains, airframe: QuadrotorParams,
                 dt_s: float):
        self.airframe = airframe
        self.dt_s = float(dt_s)
        self.rows = BatchSe3PositionLaw([config], [gains], [airframe], dt_s)
        self.config, self.gains = config, gains
        self._inputs = np.zeros((6, 1, 3))     # p, v, euler, p_ref, v_ref, a_ref
        self._q = np.zeros((1, 4))
        self._ref_yaw = np.zeros(1)

    def apply_config(self, config: PositionLoopConfig, gains: Se3PositionGains | None = None) -> None:
        """Take the limits of ``config`` and, if given, new gains (at start-up or while flying)."""
        self.config = config
        if gains is not None:
            self.gains = gains
        self.rows.configure(0, config, self.airframe, gains)

    def apply_params(self, context) -> None:
        """The controller-plug-in form of :meth:`apply_config`: limits and ``se3.*`` gains."""
        self.apply_config(context.config, Se3PositionGains.from_params(context.values))

    def reset(self) -> None:
        """No integrators: nothing to clear (the held heading is kept, as PositionLoop keeps it)."""

    def _fill(self, est: StateEstimate, ref) -> np.ndarray:
        x = self._inputs
        x[0, 0], x[1, 0] = est.position_m, est.velocity_world_mps
        x[3, 0], x[4, 0], x[5, 0] = ref.position_m, ref.velocity_mps, ref.acceleration_mps2
        return x

    def commanded_acceleration(self, est: StateEstimate, ref) -> tuple[float, float, float]:
        """a = k_x ⊙ e_x + k_v ⊙ e_v + a_ref, bounded as the module docstring says [m/s²]."""
        x = self._fill(est, ref)
        a = np.empty((1, 3))
        se3_acceleration_rows(x[0], x[1], x[3], x[4], x[5], self.rows.gains, self.rows.params, a)
        return (float(a[0, 0]), float(a[0, 1]), float(a[0, 2]))

    def update(self, est: StateEstimate, ref) -> AttitudeSetpoint:
        """One position tick on odometry ``est`` and a ReferenceSample-like ``ref``
        (``position_m``, ``velocity_mps``, ``acceleration_mps2``, ``yaw_rad``)."""
        x = self._fill(est, ref)
        x[2, 0] = est.euler_rad
        self._ref_yaw[0] = ref.yaw_rad
        self._q[0] = est.quaternion_wxyz
        q, thrust = self.rows.step(x[0], x[1], self._q, x[2], x[3], x[4], x[5], self._ref_yaw)
        return AttitudeSetpoint((float(q[0, 0]), float(q[0, 1]), float(q[0, 2]), float(q[0, 3])), float(thrust[0]))
