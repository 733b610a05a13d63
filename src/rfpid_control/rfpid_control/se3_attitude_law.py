"""The SE(3) geometric attitude law of Lee, Leok and McClamroch (2010), the ``law: se3`` attitude loop.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
49th IEEE Conference on Decision and Control, 2010. The frames, gains and departures from Lee
are described in :mod:`rfpid_control.se3_control` (which also chooses the law from the config).

Attitude law (:class:`Se3AttitudeLaw`, at ``attitude_rate_hz``)::

    e_R = ½ (R_dᵀR − RᵀR_d)^∨,  e_Ω = Ω                                  eq. (10)–(11) with Ω_d = 0
    α   = clip(−k_R ⊙ e_R − k_Ω ⊙ e_Ω, ±max_angular_accel_radps2)
    M   = J ⊙ α + Ω × JΩ                                                 eq. (16) with Ω_d = Ω̇_d = 0
    ϖ   = RotorMixer.rotor_speeds(f, M)                                  paper eq. (3), as the cascade

No integrators. The law is written once, as kernels over rows (numba; one row per vehicle):
:func:`se3_attitude_rows` (torque and the mixer's inverse), :func:`se3_torque_rows` (the torque
alone), :func:`quaternion_to_matrix_rows` and :func:`attitude_error_rows`.
:class:`BatchSe3AttitudeLaw` runs N vehicles; :class:`Se3AttitudeLaw` is its one-vehicle user.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_max, py_min
from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import BatchRotorMixer, rotor_speeds_row
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint

ATTITUDE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("se3.kr_per_s2", (300.0, 300.0, 24.0),
              "law se3: attitude gain k_R/J about x, y, z (Lee et al. 2010 eq. 16) [1/s^2]",
              lo=0.0, hi=1.0e4, length=3),
    ParamSpec("se3.kw_per_s", (30.0, 30.0, 8.0),
              "law se3: angular-velocity gain k_Omega/J about x, y, z (Lee et al. 2010 eq. 16) [1/s]",
              lo=0.0, hi=1000.0, length=3),
)


@dataclass(frozen=True)
class Se3AttitudeGains:
    kr_per_s2: tuple[float, float, float]
    kw_per_s: tuple[float, float, float]

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "Se3AttitudeGains":
        """The ``se3.*`` keys of an attitude-loop parameter set."""
        return cls(**parse_section(ATTITUDE_SPECS, values, "se3"))


# Columns of the per-row parameters (``params``, (N, 10)): k_R, k_Ω, J per axis, the angular-acceleration bound.
KR, KW, INERTIA, LIMIT = 0, 3, 6, 9


# ----------------------------------------------------------------------------- the kernels
@njit(cache=True)
def quaternion_to_matrix_row(q, r) -> None:
    """r (3, 3) = rotation matrix (body → world) of quaternion q (4,) = (w, x, y, z), normalised on the
    way (the zero quaternion gives the identity, as ``quaternion_to_euler`` reads it as level)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2 if n2 > 0.0 else 0.0
    r[0, 0], r[0, 1], r[0, 2] = 1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)


@njit(cache=True)
def attitude_error_row(r_d, r):
    """e_R = ½ (R_dᵀR − RᵀR_d)^∨ (Lee eq. 10): with A = R_dᵀR, ½ (A₃₂ − A₂₃, A₁₃ − A₃₁, A₂₁ − A₁₂)."""
    a21 = r_d[0, 2] * r[0, 1] + r_d[1, 2] * r[1, 1] + r_d[2, 2] * r[2, 1]
    a12 = r_d[0, 1] * r[0, 2] + r_d[1, 1] * r[1, 2] + r_d[2, 1] * r[2, 2]
    a02 = r_d[0, 0] * r[0, 2] + r_d[1, 0] * r[1, 2] + r_d[2, 0] * r[2, 2]
    a20 = r_d[0, 2] * r[0, 0] + r_d[1, 2] * r[1, 0] + r_d[2, 2] * r[2, 0]
    a10 = r_d[0, 1] * r[0, 0] + r_d[1, 1] * r[1, 0] + r_d[2, 1] * r[2, 0]
    a01 = r_d[0, 0] * r[0, 1] + r_d[1, 0] * r[1, 1] + r_d[2, 0] * r[2, 1]
    return 0.5 * (a21 - a12), 0.5 * (a02 - a20), 0.5 * (a10 - a01)


@njit(cache=True)
def quaternion_to_matrix_rows(q, r) -> None:
    """Kernel over rows: r (N, 3, 3) of quaternions q (N, 4) (:func:`quaternion_to_matrix_row`)."""
    for i in range(q.shape[0]):
        quaternion_to_matrix_row(q[i], r[i])


@njit(cache=True)
def attitude_error_rows(r_d, r, e) -> None:
    """Kernel over rows: e (N, 3) = e_R of r_d, r (N, 3, 3) (:func:`attitude_error_row`)."""
    for i in range(r.shape[0]):
        e[i, 0], e[i, 1], e[i, 2] = attitude_error_row(r_d[i], r[i])


@njit(cache=True)
def _torque_row(q_sp, q, w, params, r_d, r):
    """M = J ⊙ clip(−k_R ⊙ e_R − k_Ω ⊙ Ω, ±limit) + Ω × JΩ of one row (``r_d``, ``r`` (3, 3) scratch)."""
    quaternion_to_matrix_row(q_sp, r_d)
    quaternion_to_matrix_row(q, r)
    e0, e1, e2 = attitude_error_row(r_d, r)
    w0, w1, w2 = w[0], w[1], w[2]
    j0, j1, j2 = params[INERTIA], params[INERTIA + 1], params[INERTIA + 2]
    jw0, jw1, jw2 = j0 * w0, j1 * w1, j2 * w2
    g0, g1, g2 = w1 * jw2 - w2 * jw1, w2 * jw0 - w0 * jw2, w0 * jw1 - w1 * jw0
    lim = params[LIMIT]
    t0 = j0 * py_min(py_max(-params[KR] * e0 - params[KW] * w0, -lim), lim) + g0
    t1 = j1 * py_min(py_max(-params[KR + 1] * e1 - params[KW + 1] * w1, -lim), lim) + g1
    t2 = j2 * py_min(py_max(-params[KR + 2] * e2 - params[KW + 2] * w2, -lim), lim) + g2
    return t0, t1, t2


@njit(cache=True)
def se3_torque_rows(q_sp, q, w, params, torque) -> None:
    """Kernel over rows, Lee eq. (10), (16) with Ω_d = 0: torque (N, 3) [N·m, body FLU] for setpoint and
    vehicle quaternions (N, 4) and body rates w (N, 3)."""
    r_d, r = np.empty((3, 3)), np.empty((3, 3))
    for i in range(q.shape[0]):
        torque[i, 0], torque[i, 1], torque[i, 2] = _torque_row(q_sp[i], q[i], w[i], params[i], r_d, r)


@njit(cache=True)
def se3_attitude_rows(q_sp, thrust_n, q, w, params, inverse, max_sq, out, saturated) -> None:
    """Kernel over rows: the torque of :func:`se3_torque_rows` and the rotor speeds ``out`` (N, 4)
    [rad/s] of :func:`rfpid_common.rotor_mixing.rotor_speeds_row` for (thrust, torque)."""
    r_d, r = np.empty((3, 3)), np.empty((3, 3))
    for i in range(q.shape[0]):
        t0, t1, t2 = _torque_row(q_sp[i], q[i], w[i], params[i], r_d, r)
        saturated[i] = rotor_speeds_row(inverse[i], max_sq[i], thrust_n[i], t0, t1, t2, out[i])


def quaternion_to_matrix_array(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices (body → world) of quaternions (N, 4) (:func:`quaternion_to_matrix_rows`)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    r = np.empty((q.shape[0], 3, 3))
    quaternion_to_matrix_rows(q, r)
    return r


def attitude_error_array(r_d: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(N, 3) e_R = ½ (R_dᵀR − RᵀR_d)^∨ (Lee eq. 10; :func:`attitude_error_rows`)."""
    e = np.empty((len(r), 3))
    attitude_error_rows(np.ascontiguousarray(r_d, dtype=np.float64), np.ascontiguousarray(r, dtype=np.float64), e)
    return e


Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def quaternion_to_matrix(q) -> Matrix:
    """Rotation matrix (rows) of quaternion q = (w, x, y, z), body → world, normalised on the way
    (one row of the kernel; the zero quaternion gives the identity)."""
    r = quaternion_to_matrix_array(np.asarray(q, dtype=np.float64).reshape(1, 4))[0].tolist()
    return (tuple(r[0]), tuple(r[1]), tuple(r[2]))  # type: ignore[return-value]


def attitude_error(r_d: Matrix, r: Matrix) -> tuple[float, float, float]:
    """e_R = ½ (R_dᵀR − RᵀR_d)^∨ (Lee eq. 10) of two rotation matrices (one row of the kernel)."""
    e = attitude_error_array(np.asarray(r_d, dtype=np.float64).reshape(1, 3, 3),
                             np.asarray(r, dtype=np.float64).reshape(1, 3, 3))[0]
    return (float(e[0]), float(e[1]), float(e[2]))


# ----------------------------------------------------------------------------- the laws
class BatchSe3AttitudeLaw:
    """Lee et al. 2010 eq. (10)–(11), (16) for N vehicles, one configuration, gains and airframe per row."""

    def __init__(self, configs: Sequence[AttitudeLoopConfig], gains: Sequence[Se3AttitudeGains],
                 airframes: Sequence[QuadrotorParams], dt_s: float):
        self.dt_s = float(dt_s)
        self.params = np.zeros((len(configs), 10))
        for i, (config, k, airframe) in enumerate(zip(configs, gains, airframes)):
            self.configure(i, config, airframe, k)
        self.mixer = BatchRotorMixer(airframes)

    def configure(self, i: int, config: AttitudeLoopConfig, airframe: QuadrotorParams,
                  gains: Se3AttitudeGains | None = None) -> None:
        """Row ``i`` takes the bound of ``config`` (only ``max_angular_accel_radps2`` applies), the
        airframe's inertia and, if given, new gains."""
        row = self.params[i]
        if gains is not None:
            row[KR:KR + 3], row[KW:KW + 3] = gains.kr_per_s2, gains.kw_per_s
        row[INERTIA:INERTIA + 3] = [float(j) for j in airframe.inertia_kgm2]
        row[LIMIT] = config.max_angular_accel_radps2

    def take(self, index: np.ndarray) -> None:
        self.params = self.params[index]
        self.mixer.take(index)

    def torque(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 3) M = J ⊙ clip(−k_R ⊙ e_R − k_Ω ⊙ Ω) + Ω × JΩ [N·m, body FLU]."""
        torque = np.empty((len(self.params), 3))
        se3_torque_rows(_rows(sp.quaternion_wxyz), _rows(est.quaternion_wxyz), _rows(est.angular_velocity_radps),
                        self.params, torque)
        return torque

    def update(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 4) rotor speed commands [rad/s]."""
        return self.step(sp.quaternion_wxyz, sp.thrust_n, est.quaternion_wxyz, est.angular_velocity_radps)

    def step(self, q_sp, thrust_n, q, w) -> np.ndarray:
        """The tick on arrays: setpoint quaternion (N, 4), thrust (N,) [N], the vehicle's quaternion (N, 4)
        and body rates (N, 3); returns (N, 4) rotor speeds [rad/s]."""
        out = np.empty((len(self.params), 4))
        mixer = self.mixer
        se3_attitude_rows(_rows(q_sp), _rows(thrust_n), _rows(q), _rows(w), self.params, mixer.inverse, mixer.max_sq,
                          out, mixer.saturated)
        return out


def _rows(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class Se3AttitudeLaw:
    """Lee eq. (10)–(11), (16) at ``attitude_rate_hz`` for one vehicle (a one-row
    :class:`BatchSe3AttitudeLaw`): same interface as :class:`rfpid_control.attitude_loop.AttitudeLoop`
    (rotor speeds from odometry and setpoint)."""

    def __init__(self, config: AttitudeLoopConfig, gains: Se3AttitudeGains, airframe: QuadrotorParams,
                 dt_s: float):
        self.dt_s = float(dt_s)
        self.airframe = airframe
        self.inertia = tuple(float(j) for j in airframe.inertia_kgm2)
        self.rows = BatchSe3AttitudeLaw([config], [gains], [airframe], dt_s)
        self.config, self.gains = config, gains
        self._q = np.zeros((2, 1, 4))       # setpoint, vehicle
        self._w = np.zeros((1, 3))
        self._thrust = np.zeros(1)

    def apply_config(self, config: AttitudeLoopConfig, gains: Se3AttitudeGains | None = None) -> None:
        """Take the limits of ``config`` (only ``max_angular_accel_radps2`` applies) and, if given,
        new gains."""
        self.config = config
        if gains is not None:
            self.gains = gains
        self.rows.configure(0, config, self.airframe, gains)

    def apply_params(self, context) -> None:
        """The controller-plug-in form of :meth:`apply_config`: the bound and ``se3.*`` gains."""
        self.apply_config(context.config, Se3AttitudeGains.from_params(context.values))

    def reset(self) -> None:
        """No integrators: nothing to clear."""

    def _fill(self, est: StateEstimate, sp: AttitudeSetpoint) -> None:
        self._q[0, 0], self._q[1, 0] = sp.quaternion_wxyz, est.quaternion_wxyz
        self._w[0] = est.angular_velocity_radps

    def torque(self, est: StateEstimate, sp: AttitudeSetpoint) -> tuple[float, float, float]:
        """M = J ⊙ clip(−k_R ⊙ e_R − k_Ω ⊙ Ω) + Ω × JΩ [N·m, body FLU] (eq. 16, Ω_d = 0)."""
        self._fill(est, sp)
        torque = np.empty((1, 3))
        se3_torque_rows(self._q[0], self._q[1], self._w, self.rows.params, torque)
        return (float(torque[0, 0]), float(torque[0, 1]), float(torque[0, 2]))

    def update(self, est: StateEstimate, sp: AttitudeSetpoint) -> list[float]:
        """Rotor speed commands [rad/s] for odometry ``est`` and attitude setpoint ``sp``."""
        self._fill(est, sp)
        self._thrust[0] = sp.thrust_n
        out = self.rows.step(self._q[0], self._thrust, self._q[1], self._w)
        return out[0].tolist()

    @property
    def saturated(self) -> bool:
        """Whether the last command hit a rotor's speed bound (the mixer's saturation priority acted)."""
        return bool(self.rows.mixer.saturated[0])
