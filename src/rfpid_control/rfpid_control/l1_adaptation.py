"""L1 adaptive estimate of the unmodelled acceleration: the ``law: l1`` augmentation of a position law.

Z. Wu, S. Cheng, P. Zhao, A. Gahlawat, K. A. Ackerman, A. Lakshmanan, C. Yang, J. Yu,
N. Hovakimyan, "L1Quad: L1 adaptive augmentation of geometric control for agile quadrotors with
performance guarantees", arXiv:2302.07208, 2023 (§III, the translational channel); the
piecewise-constant adaptation law of N. Hovakimyan and C. Cao, "L1 Adaptive Control Theory", SIAM
2010, §3.3. Per position tick k (period T_s, world ENU, per axis):

    state predictor   v̂(k) = v̂(k−1) + T_s (a(k−1) + σ̂(k−1) + A_s ṽ(k−1)),   A_s = −a_s I
                      a(k−1) = f(k−1)/m · R(k−1) e_3 − g e_z   (the commanded thrust along the body z axis)
    prediction error  ṽ(k) = v̂(k) − v(k)
    adaptation        σ̂(k) = −Φ⁻¹ e^{A_s T_s} ṽ(k),   Φ = A_s⁻¹ (e^{A_s T_s} − I)
                           = −a_s e^{−a_s T_s} / (1 − e^{−a_s T_s}) · ṽ(k)
    low-pass filter   u(k) = e^{−ω_c T_s} u(k−1) + (1 − e^{−ω_c T_s}) σ̂(k)   (C(s) = ω_c/(s + ω_c), held over T_s)

and the baseline law flies with its reference acceleration a_ref − u (:mod:`rfpid_control.acceleration_augmentation`),
so the filtered estimate of the unmodelled acceleration (drag, wind, mass and thrust errors) is
cancelled within the bandwidth ω_c while the baseline keeps its own stability margins. For a
constant d the estimate settles at e^{−a_s T_s} d (the law's fixed point, ṽ = −Φ d; 0.905 d at
a_s = 5 s⁻¹ and 50 Hz): the baseline's feedback holds the rest. The predictor is propagated by
forward Euler, as L1Quad's implementation does (same fixed point as the exact propagation).
Parameters keep the papers' meanings: ``l1.predictor_pole_per_s`` is −A_s (L1Quad's As_v = −5),
``l1.cutoff_radps`` is ω_c of the thrust channel's filter (ctoffq1Thrust).

One departure: L1Quad compensates only the component of σ̂ along the thrust axis (matched to its
thrust input); here the baseline's input is the 3-D acceleration command, to which the whole σ̂ is
matched, so all three components are cancelled (``l1.lateral: true``); ``l1.lateral: false``
cancels only the part along the body z axis, as L1Quad does. While the vehicle rests on the ground
(where the ground, not the thrust, carries the weight) the predictor is held at the measured
velocity and the estimate at zero.

The estimate is one kernel over rows, :func:`l1_adaptation_rows`; :class:`BatchL1Adaptation` holds
N rows, a one-vehicle law uses one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.state_estimate import body_z_axis_row

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("l1.predictor_pole_per_s", 5.0,
              "law l1: a_s = -A_s, the state predictor's pole (Wu et al. 2023: As_v = -5) [1/s]",
              lo=0.0, lo_open=True, hi=1000.0),
    ParamSpec("l1.cutoff_radps", 10.0,
              "law l1: cutoff w_c of the low-pass filter C(s) of the compensation (Wu et al. 2023: ctoffq1Thrust) "
              "[rad/s]", lo=0.0, lo_open=True, hi=1.0e4),
    ParamSpec("l1.lateral", True,
              "law l1: cancel all three components of the estimate (true), or only the one along the body z "
              "axis, as L1Quad (false)"),
    ParamSpec("l1.base_law", "cascade", "law l1: the position law it augments (its reference acceleration)",
              choices=("cascade", "se3")),
)


@dataclass(frozen=True)
class L1Config:
    predictor_pole_per_s: float
    cutoff_radps: float
    lateral: bool
    base_law: str

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "L1Config":
        return cls(**parse_section(SPECS, values, "l1"))


# Columns of the per-row parameters (``params``, (N, 6)).
MASS, GRAVITY, ADAPTATION_GAIN, PREDICTOR_POLE, FILTER_DECAY, LATERAL = range(6)
N_PARAMS = 6
# Columns of the per-row state (``state``, (N, 17)): v̂ (3), ṽ (3), σ̂ (3), u (3), the last
# setpoint's quaternion (4) and thrust (1); ``started`` (N,) int64.
V_HAT, V_ERR, SIGMA, U_AD, Q_LAST, F_LAST = 0, 3, 6, 9, 12, 16
N_STATE = 17


def param_row(config: L1Config, airframe: QuadrotorParams, period_s: float) -> list[float]:
    """One row of ``params``: the nominal mass and gravity, a_s e^{−a_s T}/(1 − e^{−a_s T}), a_s,
    e^{−ω_c T} and the lateral flag (the exponentials of the period, computed once)."""
    a, t = config.predictor_pole_per_s, float(period_s)
    decay = math.exp(-a * t)
    return [airframe.mass_kg, airframe.gravity_mps2, a * decay / (1.0 - decay), a,
            math.exp(-config.cutoff_radps * t), float(config.lateral)]


@njit(cache=True)
def l1_adaptation_rows(v, q, on_ground, dt_s, params, state, started, offset) -> None:
    """Kernel over rows (module docstring): advance the predictor by one period with the inputs kept
    in ``state``, adapt σ̂, filter it; ``offset`` (N, 3) [m/s²] gets the acceleration to subtract
    from the reference (all of u, or its part along the body z axis of ``q``); ``v`` (N, 3) the
    measured world velocity, ``q`` (N, 4) the measured attitude (kept as the next period's input
    with the thrust the caller then stores in ``state[:, F_LAST]``)."""
    for i in range(v.shape[0]):
        w, x, y, z = state[i, Q_LAST], state[i, Q_LAST + 1], state[i, Q_LAST + 2], state[i, Q_LAST + 3]
        for j in range(4):       # this period's attitude: the predictor's input of the next
            state[i, Q_LAST + j] = q[i, j]
        if started[i] == 0 or on_ground[i]:
            started[i] = 1
            for j in range(3):
                state[i, V_HAT + j] = v[i, j]
                state[i, V_ERR + j] = 0.0
                state[i, SIGMA + j] = 0.0
                state[i, U_AD + j] = 0.0
                offset[i, j] = 0.0
            continue
        b0, b1, b2 = body_z_axis_row(w, x, y, z)
        f_m = state[i, F_LAST] / params[i, MASS]
        a0, a1, a2 = f_m * b0, f_m * b1, f_m * b2 - params[i, GRAVITY]
        pole, gain, decay = params[i, PREDICTOR_POLE], params[i, ADAPTATION_GAIN], params[i, FILTER_DECAY]
        for j in range(3):
            a_j = a0 if j == 0 else a1 if j == 1 else a2
            v_hat = state[i, V_HAT + j] + dt_s * (a_j + state[i, SIGMA + j] - pole * state[i, V_ERR + j])
            err = v_hat - v[i, j]
            sigma = -gain * err
            state[i, V_HAT + j], state[i, V_ERR + j], state[i, SIGMA + j] = v_hat, err, sigma
            state[i, U_AD + j] = decay * state[i, U_AD + j] + (1.0 - decay) * sigma
        u0, u1, u2 = state[i, U_AD], state[i, U_AD + 1], state[i, U_AD + 2]
        if params[i, LATERAL] != 0.0:
            offset[i, 0], offset[i, 1], offset[i, 2] = u0, u1, u2
        else:   # along the measured body z axis only (L1Quad's matched channel)
            b0, b1, b2 = body_z_axis_row(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
            along = u0 * b0 + u1 * b1 + u2 * b2
            offset[i, 0], offset[i, 1], offset[i, 2] = along * b0, along * b1, along * b2


class BatchL1Adaptation:
    """The L1 estimate of N rows (one vehicle each): parameters, state, and the two kernels."""

    def __init__(self, configs: Sequence[L1Config], airframes: Sequence[QuadrotorParams], period_s: float):
        self.period_s = float(period_s)
        self.params = np.array([param_row(c, a, period_s) for c, a in zip(configs, airframes)], dtype=float)
        self.state = np.zeros((len(configs), N_STATE))
        self.started = np.zeros(len(configs), dtype=np.int64)

    def configure(self, i: int, config: L1Config, airframe: QuadrotorParams) -> None:
        self.params[i] = param_row(config, airframe, self.period_s)

    def take(self, index: np.ndarray) -> None:
        self.params, self.state, self.started = self.params[index], self.state[index], self.started[index]

    def reset(self) -> None:
        self.started[:] = 0

    def offset(self, v: np.ndarray, q: np.ndarray, on_ground: np.ndarray) -> np.ndarray:
        """(N, 3) acceleration [m/s²] to subtract from the reference acceleration this tick."""
        out = np.empty((len(self.params), 3))
        l1_adaptation_rows(np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64),
                           np.ascontiguousarray(on_ground, dtype=np.bool_), self.period_s, self.params, self.state,
                           self.started, out)
        return out

    def offset_of(self, est, measured=None) -> np.ndarray:
        """:meth:`offset` of a BatchStateEstimate (L1 reads nothing but the odometry)."""
        return self.offset(est.velocity_world_mps, est.quaternion_wxyz, est.on_ground)

    def flown(self, thrust_n) -> None:
        """The thrust [N] the base law commanded this tick (the predictor's next input)."""
        self.state[:, F_LAST] = thrust_n

    def telemetry(self, row: int = 0) -> list[float]:
        """σ̂ (3) and the filtered u (3) of ``row`` [m/s², world ENU]."""
        return self.state[row, SIGMA:U_AD + 3].tolist()


class L1Adaptation:
    """One vehicle's L1 estimate (one row of :class:`BatchL1Adaptation`), the estimate of an
    :class:`~rfpid_control.acceleration_augmentation.AugmentedPositionLaw`."""

    def __init__(self, config: L1Config, airframe: QuadrotorParams, period_s: float):
        self.airframe = airframe
        self.rows = BatchL1Adaptation([config], [airframe], period_s)
        self._v = np.zeros((1, 3))
        self._q = np.zeros((1, 4))
        self._on_ground = np.zeros(1, dtype=np.bool_)

    def configure_from(self, context) -> None:
        self.rows.configure(0, L1Config.from_params(context.values), self.airframe)

    def reset(self) -> None:
        self.rows.reset()

    def offset(self, est, measured=None) -> np.ndarray:
        """(1, 3) the acceleration [m/s², world ENU] to subtract from the reference (odometry ``est``)."""
        self._v[0], self._q[0] = est.velocity_world_mps, est.quaternion_wxyz
        self._on_ground[0] = est.on_ground
        return self.rows.offset(self._v, self._q, self._on_ground)

    def flown(self, thrust_n: float) -> None:
        self.rows.flown(thrust_n)

    def telemetry(self) -> list[float]:
        return self.rows.telemetry()
