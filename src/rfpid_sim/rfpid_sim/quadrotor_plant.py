"""Rigid-body X-quadrotor plant, paper eq. (1)–(5), integrated with fixed-step RK4: kernels over rows.

State (world ENU, body FLU, SI units), 17 numbers per vehicle in this order::

    p   (3)  position of the centre of mass in ``map`` [m]
    v   (3)  velocity in ``map`` [m/s]
    q   (4)  attitude quaternion (w, x, y, z), body FLU → world ENU
    ω   (3)  body angular velocity [rad/s]
    ϖ   (4)  rotor speeds [rad/s], rotors numbered as in eq. (3)

Dynamics, eq. (1) written in ENU/FLU (the z-down → z-up conversion is done
once, in :mod:`rfpid_common.rotor_mixing`):

    ṗ = v
    m v̇ = R(q) [0, 0, f]ᵀ − m g e_z − k_d ‖v_a‖ v_a,  v_a = v − v_wind   (air drag, §V, on the
                                                        air-relative velocity; v_wind from
                                                        :mod:`rfpid_sim.wind`, 0 in the paper)
    q̇ = ½ q ⊗ (0, ω)                                  (kinematics; eq. (1) uses Euler
                                                        rates Θ̇ = W ω, a quaternion
                                                        avoids the singularity of W)
    J ω̇ = τ + G_a − ω × (J ω) − k_ω ⊙ |ω| ⊙ ω         (eq. (1); the paper's "J·ω̇" inside
                                                        the cross product is a typo for J·ω)
    G_a = −ω × (J_r Ω_r e_z),  Ω_r = Σ s_i ϖ_i          (rotor gyroscopic torque)
    ϖ̇_i = (clip(ϖ_cmd,i, 0, ϖ_max) − ϖ_i) / T_m       (first-order motor lag)

with f, τ from eq. (3) (the rows of :func:`~rfpid_common.rotor_mixing.mixing_matrix`), each rotor's
share scaled by its effectiveness (1, or a faulty rotor's fraction: :mod:`rfpid_sim.model_mismatch`,
which also gives the true mass, inertia and motor lag the plant integrates while the controllers
keep the nominal airframe).

Ground contact (§V: the vehicle starts at rest on the ground, rotors
stopped): the ground is the plane z = 0. After each RK4 step, a state below
it is put back on it; while the thrust cannot lift the vehicle it rests there,
level with its yaw kept, at zero velocity. The vertical speed at each
touchdown is kept (``touchdown_speed_mps``) so a supervisor can call a hard
landing. Contact is a projection between steps, not a force, so RK4's order
holds in the air.

The equations are written once, as numba kernels over rows (``derivative_row``, ``rk4_rows``,
``ground_contact_rows``, ``advance_rows``: N ≥ 1 vehicles, one row each, rows independent);
:class:`QuadrotorPlant` (one vehicle: the plant node and the headless loop) and
:class:`BatchQuadrotorPlant` (N vehicles: the batch engine) are their two users and differ only in
bookkeeping: how the drag draws, the wind and a rotor fault's start reach the rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import RotorMixer
from rfpid_common.row_index import check_index
from rfpid_common.seed_streams import DISTURBANCE, stream_seed
from rfpid_common.state_estimate import (
    StateEstimate,
    quaternion_to_euler,
    rotate_row,
    rotate_to_body,
    rotate_to_body_array,
)
from rfpid_sim.air_drag import DragSchedule, draw_index
from rfpid_sim.flight_envelope import violation_rows
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.wind import BatchWindField, WindConfig, WindField

# Sub-streams of the disturbance seed (the drag schedule keeps the stream's root).
DRYDEN_STREAM_KEY = 1

STATE_SIZE = 17

# Columns of a vehicle's airframe row (its true airframe, after the model mismatch).
MASS, JX, JY, JZ, DAMP_X, DAMP_Y, DAMP_Z, GRAVITY, ROTOR_INERTIA, MOTOR_TC, SPEED_MAX, WEIGHT = range(12)
AIRFRAME_COLUMNS = 12

# Drag coefficients drawn ahead per vehicle of a batch (one per redraw interval).
DRAG_BLOCK = 8


def airframe_row(p: QuadrotorParams) -> np.ndarray:
    """The kernels' airframe row of ``p`` (columns MASS … WEIGHT)."""
    jx, jy, jz = p.inertia_kgm2
    dx, dy, dz = p.damping_torque_coefficients
    return np.array([p.mass_kg, jx, jy, jz, dx, dy, dz, p.gravity_mps2, p.rotor_inertia_kgm2,
                     p.motor_time_constant_s, p.rotor_speed_max_radps, p.mass_kg * p.gravity_mps2], dtype=float)


def mixer_of(p: QuadrotorParams) -> RotorMixer:
    return RotorMixer(p.arm_length_m, p.thrust_coefficient, p.torque_coefficient, p.rotor_speed_max_radps)


# ------------------------------------------------------------------ kernels
@njit(cache=True, inline="always")
def derivative_row(s, i, cmd, wind, drag_k, eff, mix, air, out):
    """ẋ of state ``s`` (17) into ``out`` (17) under vehicle ``i``'s inputs: eq. (1)–(5) with the
    clipped rotor command ``cmd[i]`` [rad/s], wind ``wind[i]`` [m/s], drag coefficient ``drag_k[i]``
    [N/(m/s)²], rotor effectiveness ``eff[i]``, eq. (3) matrix ``mix[i]`` (4×4) and airframe row
    ``air[i]`` (the rows are read by index, not as views: cheaper per row)."""
    m = air[i, MASS]
    jx, jy, jz = air[i, JX], air[i, JY], air[i, JZ]
    vx, vy, vz = s[3], s[4], s[5]
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    r1, r2, r3, r4 = s[13], s[14], s[15], s[16]
    s1, s2, s3, s4 = eff[i, 0] * r1 * r1, eff[i, 1] * r2 * r2, eff[i, 2] * r3 * r3, eff[i, 3] * r4 * r4
    f = mix[i, 0, 0] * s1 + mix[i, 0, 1] * s2 + mix[i, 0, 2] * s3 + mix[i, 0, 3] * s4
    tx = mix[i, 1, 0] * s1 + mix[i, 1, 1] * s2 + mix[i, 1, 2] * s3 + mix[i, 1, 3] * s4
    ty = mix[i, 2, 0] * s1 + mix[i, 2, 1] * s2 + mix[i, 2, 2] * s3 + mix[i, 2, 3] * s4
    tz = mix[i, 3, 0] * s1 + mix[i, 3, 1] * s2 + mix[i, 3, 2] * s3 + mix[i, 3, 3] * s4
    # Thrust along body z: third column of R(q).
    bx = 2.0 * (qx * qz + qw * qy)
    by = 2.0 * (qy * qz - qw * qx)
    bz = 1.0 - 2.0 * (qx * qx + qy * qy)
    rx, ry, rz = vx - wind[i, 0], vy - wind[i, 1], vz - wind[i, 2]
    drag = drag_k[i] * math.sqrt(rx * rx + ry * ry + rz * rz) / m
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = f * bx / m - drag * rx
    out[4] = f * by / m - drag * ry
    out[5] = f * bz / m - air[i, GRAVITY] - drag * rz
    # Attitude kinematics.
    out[6] = -0.5 * (qx * wx + qy * wy + qz * wz)
    out[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[8] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    # Euler's equation with gyroscopic and damping torques; rotors 1, 3 spin +z, 2, 4 −z (Assume 5).
    h_r = air[i, ROTOR_INERTIA] * (1.0 * r1 + -1.0 * r2 + 1.0 * r3 + -1.0 * r4)
    mx = tx + (-wy * h_r) - (wy * jz * wz - wz * jy * wy) - air[i, DAMP_X] * abs(wx) * wx
    my = ty + (wx * h_r) - (wz * jx * wx - wx * jz * wz) - air[i, DAMP_Y] * abs(wy) * wy
    mz = tz - (wx * jy * wy - wy * jx * wx) - air[i, DAMP_Z] * abs(wz) * wz
    out[10], out[11], out[12] = mx / jx, my / jy, mz / jz
    tm = air[i, MOTOR_TC]
    for j in range(4):
        out[13 + j] = (cmd[i, j] - s[13 + j]) / tm


@njit(cache=True)
def rk4_rows(x, cmd, wind, drag_k, eff, mix, air, h):
    """One classical RK4 step of length ``h`` [s] for every row of ``x`` (N×17), in place (no ground
    handling), the quaternion renormalised; ``cmd`` N×4, ``wind`` N×3, ``drag_k`` N, ``eff`` N×4,
    ``mix`` N×4×4, ``air`` N×AIRFRAME_COLUMNS."""
    k1, k2, k3, k4 = np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    x0, stage = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    h6 = h / 6.0
    for i in range(x.shape[0]):
        for j in range(STATE_SIZE):
            x0[j] = x[i, j]
        derivative_row(x0, i, cmd, wind, drag_k, eff, mix, air, k1)
        for j in range(STATE_SIZE):
            stage[j] = x0[j] + 0.5 * h * k1[j]
        derivative_row(stage, i, cmd, wind, drag_k, eff, mix, air, k2)
        for j in range(STATE_SIZE):
            stage[j] = x0[j] + 0.5 * h * k2[j]
        derivative_row(stage, i, cmd, wind, drag_k, eff, mix, air, k3)
        for j in range(STATE_SIZE):
            stage[j] = x0[j] + h * k3[j]
        derivative_row(stage, i, cmd, wind, drag_k, eff, mix, air, k4)
        for j in range(STATE_SIZE):
            x0[j] = x0[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        n = math.sqrt(x0[6] * x0[6] + x0[7] * x0[7] + x0[8] * x0[8] + x0[9] * x0[9])
        x0[6], x0[7], x0[8], x0[9] = x0[6] / n, x0[7] / n, x0[8] / n, x0[9] / n
        for j in range(STATE_SIZE):
            x[i, j] = x0[j]


@njit(cache=True)
def state_derivative(s, cmd, wind, drag_k, eff, mix, air, out):
    """:func:`derivative_row` of one vehicle's state ``s`` under row 0 of the inputs, callable from Python."""
    derivative_row(s, 0, cmd, wind, drag_k, eff, mix, air, out)


@njit(cache=True)
def specific_force_rows(x, wind, drag_k, eff, mix, air, on_ground, out):
    """Kernel over rows: what an ideal accelerometer reads, ``out`` (N, 3) [m/s², body FLU] =
    R(q)ᵀ (v̇ + g e_z) with v̇ of eq. (1) at each row's state, wind, drag and rotor effectiveness
    (the rotors' present speeds make the thrust; the command only drives the motor lag, which does
    not enter v̇); at rest on the ground v̇ = 0 (the ground carries the weight): it reads +g up."""
    d = np.empty(STATE_SIZE)
    no_cmd = np.zeros((x.shape[0], 4))
    for i in range(x.shape[0]):
        a0 = a1 = a2 = 0.0
        if not on_ground[i]:
            derivative_row(x[i], i, no_cmd, wind, drag_k, eff, mix, air, d)
            a0, a1, a2 = d[3], d[4], d[5]
        out[i, 0], out[i, 1], out[i, 2] = rotate_row(x[i, 6], -x[i, 7], -x[i, 8], -x[i, 9], a0, a1,
                                                     a2 + air[i, GRAVITY])


@njit(cache=True)
def ground_contact_rows(x, xy_before, eff, mix, air, on_ground, touchdown_speed, airborne_once):
    """The ground z = 0 after a step, for every row: a state below it is put back on it; while the
    lift of the rotors' present speeds cannot carry the weight the vehicle rests, level with its yaw
    kept, at zero velocity, at the (x, y) ``xy_before`` (N×2) where the step began (friction);
    otherwise its vertical speed is made non-negative. ``on_ground``, ``touchdown_speed`` (the
    vertical speed at the last touchdown) and ``airborne_once`` are updated in place."""
    for i in range(x.shape[0]):
        if x[i, 2] > 0.0:
            if not on_ground[i] or x[i, 5] > 0.0:
                on_ground[i] = False
                airborne_once[i] = True
            continue
        xi = x[i]
        if not on_ground[i] and xi[5] < 0.0:
            touchdown_speed[i] = -xi[5]
        xi[2] = 0.0
        thrust = 0.0
        for j in range(4):
            w = math.sqrt(eff[i, j]) * xi[13 + j]
            thrust += mix[i, 0, j] * (w * w)
        qx, qy = xi[7], xi[8]
        lift = thrust * (1.0 - 2.0 * (qx * qx + qy * qy))
        if lift <= air[i, WEIGHT]:
            # Resting: level, yaw kept, no motion (friction: wind or a faulty rotor does not slide it).
            xi[0], xi[1] = xy_before[i, 0], xy_before[i, 1]
            qw, qz = xi[6], xi[9]
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            # euler_to_quaternion(0, 0, yaw): cos(0/2) = 1, sin(0/2) = 0 for roll and pitch.
            cr, sr, cp, sp = 1.0, 0.0, 1.0, 0.0
            cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
            xi[3], xi[4], xi[5] = 0.0, 0.0, 0.0
            xi[6] = cr * cp * cy + sr * sp * sy
            xi[7] = sr * cp * cy - cr * sp * sy
            xi[8] = cr * sp * cy + sr * cp * sy
            xi[9] = cr * cp * sy - sr * sp * cy
            xi[10], xi[11], xi[12] = 0.0, 0.0, 0.0
            on_ground[i] = True
        else:
            if 0.0 > xi[5]:
                xi[5] = 0.0
            on_ground[i] = False


@njit(cache=True)
def advance_rows(x, cmd, wind, drag_k, eff, mix, air, h, steps, on_ground, touchdown_speed, airborne_once):
    """``steps`` physics steps of every row under inputs held over them (command, wind, drag,
    effectiveness): per step an RK4 step then the ground contact, as :func:`rk4_rows` and
    :func:`ground_contact_rows`."""
    n = x.shape[0]
    xy_before = np.empty((n, 2))
    for _ in range(steps):
        for i in range(n):
            xy_before[i, 0], xy_before[i, 1] = x[i, 0], x[i, 1]
        rk4_rows(x, cmd, wind, drag_k, eff, mix, air, h)
        ground_contact_rows(x, xy_before, eff, mix, air, on_ground, touchdown_speed, airborne_once)


@njit(cache=True)
def clip_commands(cmd, speed_max, out):
    """clip(ϖ_cmd, 0, ϖ_max) per row into ``out`` (``max`` then ``min``, as Python's builtins)."""
    for i in range(cmd.shape[0]):
        for j in range(4):
            c = cmd[i, j]
            if 0.0 > c:
                c = 0.0
            if speed_max[i] < c:
                c = speed_max[i]
            out[i, j] = c



# ------------------------------------------------------------------ one vehicle
@dataclass(frozen=True)
class PlantState:
    """A snapshot of the plant for controllers, logs and messages."""

    t_s: float
    position_m: np.ndarray          # (3,) ENU map
    velocity_mps: np.ndarray        # (3,) ENU map
    quaternion_wxyz: np.ndarray     # (4,) FLU base_link → ENU map
    angular_velocity_radps: np.ndarray  # (3,) FLU body rates
    rotor_speed_radps: np.ndarray   # (4,)
    euler_rad: np.ndarray           # (3,) roll φ, pitch θ, yaw ψ (Z-Y-X), for reporting
    on_ground: bool


class QuadrotorPlant:
    """The eq. (1)–(5) quadrotor with RK4 at ``physics_rate_hz``: the kernels with one row.

    ``advance(rotor_cmd, duration_s)`` holds the rotor speed command for
    ``duration_s`` (a whole number of physics steps) — the zero-order hold of
    a digital controller. Starts at rest on the ground at the origin with the
    rotors stopped, as in §V, unless an initial state is given.
    """

    def __init__(self, params: QuadrotorParams, physics_rate_hz: float = 1000.0, seed: int = 0,
                 initial_position_m=(0.0, 0.0, 0.0), *, wind: WindConfig | None = None,
                 mismatch: ModelMismatch | None = None):
        if not (physics_rate_hz > 0.0 and math.isfinite(physics_rate_hz)):
            raise ValueError(f"physics_rate_hz must be positive and finite (got {physics_rate_hz!r})")
        self.nominal_params = params
        self.mismatch = mismatch or ModelMismatch()
        self.params = params = self.mismatch.true_airframe(params)
        self.dt_s = 1.0 / physics_rate_hz
        self.mixer = mixer_of(params)
        self.drag = DragSchedule(params.drag_coefficient_range, params.drag_redraw_interval_s,
                                 stream_seed(seed, DISTURBANCE))
        wind = wind or WindConfig()
        self.wind = None if wind.is_calm else WindField(wind, self.dt_s,
                                                        stream_seed(seed, DISTURBANCE, DRYDEN_STREAM_KEY),
                                                        altitude_m=float(initial_position_m[2]))
        # The kernels' one-row arrays.
        self._air = airframe_row(params).reshape(1, AIRFRAME_COLUMNS)
        self._mix = np.array(self.mixer.matrix, dtype=float).reshape(1, 4, 4)
        self._x = np.zeros((1, STATE_SIZE))
        self._x[0, 0:3] = [float(c) for c in initial_position_m]
        self._x[0, 6] = 1.0
        self._cmd = np.zeros((1, 4))
        self._wind = np.zeros((1, 3))
        self._eff = np.ones((1, 4))
        self._drag_k = np.zeros(1)
        self._xy_before = np.zeros((1, 2))
        self._on_ground = np.array([self._x[0, 2] <= 0.0])
        self._touchdown = np.zeros(1)
        self._airborne = np.zeros(1, dtype=np.bool_)
        # Wind at the vehicle over the current physics step.
        self.wind_mps = (0.0, 0.0, 0.0) if self.wind is None else self.wind.velocity_mps(0.0)
        self.rotor_effectiveness = self.mismatch.rotor_effectiveness(0.0)
        self.step_count = 0

    # ------------------------------------------------------------------ the row as attributes
    @property
    def t_s(self) -> float:
        return self.step_count * self.dt_s

    @property
    def x(self) -> list[float]:
        """The 17-number state (a copy; assign a whole state to change it)."""
        return self._x[0].tolist()

    @x.setter
    def x(self, value) -> None:
        self._x[0] = value

    @property
    def envelope_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(state (1, 17), airborne_once (1,), touchdown speed (1,)): the arrays themselves, for
        :func:`rfpid_sim.flight_envelope.violation_rows`."""
        return self._x, self._airborne, self._touchdown

    @property
    def on_ground(self) -> bool:
        return bool(self._on_ground[0])

    @on_ground.setter
    def on_ground(self, value: bool) -> None:
        self._on_ground[0] = bool(value)

    @property
    def touchdown_speed_mps(self) -> float:
        """Vertical speed at the last touchdown [m/s]."""
        return float(self._touchdown[0])

    @touchdown_speed_mps.setter
    def touchdown_speed_mps(self, value: float) -> None:
        self._touchdown[0] = value

    @property
    def airborne_once(self) -> bool:
        """Has it left the ground since the start?"""
        return bool(self._airborne[0])

    @airborne_once.setter
    def airborne_once(self, value: bool) -> None:
        self._airborne[0] = bool(value)

    @property
    def wind_mps(self) -> tuple[float, float, float]:
        return self._wind_mps

    @wind_mps.setter
    def wind_mps(self, value) -> None:
        self._wind_mps = value
        self._wind[0] = value

    @property
    def rotor_effectiveness(self) -> tuple[float, float, float, float]:
        return self._effectiveness

    @rotor_effectiveness.setter
    def rotor_effectiveness(self, value) -> None:
        self._effectiveness = value
        self._eff[0] = value

    # ------------------------------------------------------------------ dynamics
    def derivative(self, x, cmd, drag_k: float) -> list[float]:
        """ẋ for state ``x`` under clipped rotor command ``cmd`` and drag coefficient
        (:func:`derivative_row` with the current wind and rotor effectiveness)."""
        out = np.empty(STATE_SIZE)
        state_derivative(np.array(x, dtype=float), np.array([cmd], dtype=float), self._wind, np.array([drag_k]),
                         self._eff, self._mix, self._air, out)
        return out.tolist()

    def advance(self, rotor_cmd_radps, duration_s: float | None = None) -> None:
        """Hold ``rotor_cmd_radps`` (4 speeds, rad/s) for ``duration_s`` (default one step)."""
        self._cmd[0] = rotor_cmd_radps
        clip_commands(self._cmd, self._air[:, SPEED_MAX], self._cmd)
        steps = 1 if duration_s is None else max(1, int(round(duration_s / self.dt_s)))
        wind, mismatch, dt = self.wind, self.mismatch, self.dt_s
        if wind is None and not mismatch.fault_rotor:
            t0, t_last = self.t_s, (self.step_count + steps - 1) * dt
            if self.drag.index(t0) == self.drag.index(t_last):   # one drag over the whole hold: one kernel call
                self._drag_k[0] = self.drag.coefficient(t0)
                advance_rows(self._x, self._cmd, self._wind, self._drag_k, self._eff, self._mix, self._air, dt,
                             steps, self._on_ground, self._touchdown, self._airborne)
                self.step_count += steps
                return
        for _ in range(steps):
            t_s = self.t_s
            self._drag_k[0] = self.drag.coefficient(t_s)
            if mismatch.fault_rotor:
                self.rotor_effectiveness = mismatch.rotor_effectiveness(t_s)
            if wind is not None:
                self.wind_mps = wind.velocity_mps(t_s)
            self._xy_before[0] = self._x[0, 0:2]
            rk4_rows(self._x, self._cmd, self._wind, self._drag_k, self._eff, self._mix, self._air, dt)
            if wind is not None:
                wind.advance(float(self._x[0, 2]))
            self.step_count += 1
            ground_contact_rows(self._x, self._xy_before, self._eff, self._mix, self._air, self._on_ground,
                                self._touchdown, self._airborne)
        # The state of the new time, for observers (IMU, wind topic) until the next step.
        if wind is not None:
            self.wind_mps = wind.velocity_mps(self.t_s)
        if mismatch.fault_rotor:
            self.rotor_effectiveness = mismatch.rotor_effectiveness(self.t_s)

    # ------------------------------------------------------------------ views
    def state(self) -> PlantState:
        x = self._x[0]
        return PlantState(
            t_s=self.t_s,
            position_m=x[0:3].copy(),
            velocity_mps=x[3:6].copy(),
            quaternion_wxyz=x[6:10].copy(),
            angular_velocity_radps=x[10:13].copy(),
            rotor_speed_radps=x[13:17].copy(),
            euler_rad=np.array(quaternion_to_euler(*x[6:10].tolist())),
            on_ground=self.on_ground,
        )

    def estimate(self) -> StateEstimate:
        """The odometry of the current state (what the plant node publishes)."""
        x = self._x[0].tolist()
        q = (x[6], x[7], x[8], x[9])
        return StateEstimate(self.t_s, (x[0], x[1], x[2]), q, rotate_to_body(q, x[3:6]), (x[10], x[11], x[12]))

    @property
    def rotor_speeds_radps(self) -> list[float]:
        """Measured rotor speeds ϖ_1..ϖ_4 [rad/s], eq. (3) numbering."""
        return self._x[0, 13:17].tolist()

    def specific_force_body(self) -> tuple[float, float, float]:
        """What an ideal accelerometer reads [m/s^2, body FLU] now (:func:`specific_force_rows` of
        this vehicle, with the drag of the current time; the rotor command does not enter v̇)."""
        self._drag_k[0] = self.drag.coefficient(self.t_s)
        out = np.empty((1, 3))
        specific_force_rows(self._x, self._wind, self._drag_k, self._eff, self._mix, self._air, self._on_ground, out)
        return (float(out[0, 0]), float(out[0, 1]), float(out[0, 2]))

    def set_state(self, position_m=None, velocity_mps=None, quaternion_wxyz=None,
                  angular_velocity_radps=None, rotor_speed_radps=None) -> None:
        """Overwrite parts of the state (tests and scenario set-up)."""
        for sl, value in ((slice(0, 3), position_m), (slice(3, 6), velocity_mps), (slice(6, 10), quaternion_wxyz),
                          (slice(10, 13), angular_velocity_radps), (slice(13, 17), rotor_speed_radps)):
            if value is not None:
                self._x[0, sl] = [float(c) for c in value]
        self.on_ground = self._x[0, 2] <= 0.0 and self.on_ground


# ------------------------------------------------------------------ N vehicles
class BatchQuadrotorPlant:
    """N eq. (1)–(5) quadrotors with RK4 at ``physics_rate_hz`` (row i = ``QuadrotorPlant(airframes[i],
    physics_rate_hz, seeds[i], wind=winds[i], mismatch=mismatches[i])``), all starting at rest on
    the ground at the origin, rotors stopped (§V). ``advance(cmd, steps)`` holds each vehicle's
    rotor command for ``steps`` physics steps; every vehicle shares the clock (``step_count``).

    The drag draws: draw j of a vehicle's schedule is the j-th ``uniform(lo, hi)`` of
    ``default_rng(stream_seed(seed, DISTURBANCE))`` (:class:`~rfpid_sim.air_drag.DragSchedule`'s
    stream); a ``uniform`` takes one 64-bit output, so the draws are made ``DRAG_BLOCK`` at a time
    by a generator made for the purpose and moved on with ``PCG64.advance`` (no generator is kept
    per vehicle)."""

    def __init__(self, airframes: Sequence[QuadrotorParams], physics_rate_hz: float, seeds: Sequence[int],
                 winds: Sequence[WindConfig], mismatches: Sequence[ModelMismatch]):
        if not (physics_rate_hz > 0.0 and math.isfinite(physics_rate_hz)):
            raise ValueError(f"physics_rate_hz must be positive and finite (got {physics_rate_hz!r})")
        airframes, seeds, winds, mismatches = list(airframes), [int(s) for s in seeds], list(winds), list(mismatches)
        n = len(airframes)
        if not (len(seeds) == len(winds) == len(mismatches) == n):
            raise ValueError(f"BatchQuadrotorPlant: {n} airframes, {len(seeds)} seeds, {len(winds)} winds, "
                             f"{len(mismatches)} mismatches")
        self.n = n
        self.dt_s = 1.0 / physics_rate_hz
        made: dict[tuple, QuadrotorParams] = {}     # one true airframe per distinct (airframe, mismatch)
        true = []
        for a, mm in zip(airframes, mismatches):
            if (a, mm) not in made:
                made[(a, mm)] = mm.true_airframe(a)
            true.append(made[(a, mm)])
        self.airframes = true
        rows: dict[QuadrotorParams, tuple[np.ndarray, np.ndarray]] = {}
        for p in true:
            if p not in rows:
                rows[p] = airframe_row(p), np.array(mixer_of(p).matrix, dtype=float)
        self._air = np.array([rows[p][0] for p in true], dtype=float).reshape(n, AIRFRAME_COLUMNS)
        self._mix = np.array([rows[p][1] for p in true], dtype=float).reshape(n, 4, 4)
        # Rotor fault (effectiveness per rotor, from fault.start_s on).
        self._eff = np.ones((n, 4))
        self._faulty = np.ones((n, 4))
        self._fault_start = np.full(n, math.inf)
        for i, mm in enumerate(mismatches):
            if mm.fault_rotor:
                self._faulty[i] = mm.rotor_effectiveness(math.inf)
                self._fault_start[i] = mm.fault_start_s
        self._fault_applied = ~np.isfinite(self._fault_start)
        self._update_faults(0.0)
        # Drag schedule: per redraw interval one clock of draws; per vehicle a block of draws.
        self._drag_seed = [stream_seed(s, DISTURBANCE) for s in seeds]
        self._drag_lo = np.array([p.drag_coefficient_range[0] for p in true], dtype=float).reshape(n)
        self._drag_hi = np.array([p.drag_coefficient_range[1] for p in true], dtype=float).reshape(n)
        self._drag_interval = np.array([p.drag_redraw_interval_s for p in true], dtype=float).reshape(n)
        self._drag_table = np.zeros((DRAG_BLOCK, n))
        self.drag_k = np.zeros(n)
        self._drag_clocks: dict[float, list[int]] = {}    # interval -> [index in force, first index in table]
        for interval in sorted(set(self._drag_interval.tolist())):
            self._drag_clocks[interval] = [0, 0]
            members = np.flatnonzero(self._drag_interval == interval)
            self._drag_fill(members, 0)
            self.drag_k[members] = self._drag_table[0, members]
        # Wind.
        calm = all(w.is_calm for w in winds)
        self.wind = None if calm else BatchWindField(
            winds, self.dt_s, [stream_seed(s, DISTURBANCE, DRYDEN_STREAM_KEY) for s in seeds], np.zeros(n))
        self._wind = np.zeros((n, 3))
        if self.wind is not None:
            self._set_wind(0.0)
        # State, at rest on the ground at the origin.
        self.step_count = 0
        self._x = np.zeros((n, STATE_SIZE))
        self._x[:, 6] = 1.0
        self.on_ground = np.ones(n, dtype=bool)
        self.touchdown_speed_mps = np.zeros(n)
        self.airborne_once = np.zeros(n, dtype=bool)
        self._env_ids: list[int] | None = None
        self._env: tuple | None = None

    # ------------------------------------------------------------------ views
    @property
    def t_s(self) -> float:
        return self.step_count * self.dt_s

    @property
    def x(self) -> np.ndarray:
        """(N, 17) the state in QuadrotorPlant.x's layout."""
        return self._x

    @property
    def rotor_effectiveness(self) -> np.ndarray:
        """(N, 4) each rotor's fraction of thrust and torque in force."""
        return self._eff.copy()

    @property
    def wind_mps(self) -> np.ndarray:
        """(N, 3) the wind at each vehicle at the current time (QuadrotorPlant.wind_mps)."""
        return self._wind.copy()

    def estimate_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position (N,3), quaternion_wxyz (N,4), velocity_body (N,3), angular_velocity (N,3)) of the
        current state: QuadrotorPlant.estimate() per vehicle. New arrays."""
        x = self._x
        quaternion = x[:, 6:10].copy()
        velocity_body = rotate_to_body_array(quaternion, np.ascontiguousarray(x[:, 3:6]))
        return x[:, 0:3].copy(), quaternion, velocity_body, x[:, 10:13].copy()

    # ------------------------------------------------------------------ events
    def _set_wind(self, t_s: float) -> None:
        self.wind.velocity_into(t_s, self._wind)

    def _update_faults(self, t_s: float) -> None:
        """ModelMismatch.rotor_effectiveness(t_s) per vehicle (a fault, once started, stays)."""
        pending = ~self._fault_applied
        if pending.any():
            start = pending & ~(t_s < self._fault_start)
            if start.any():
                self._eff[start] = self._faulty[start]
                self._fault_applied |= start
        rest = self._fault_start[~self._fault_applied]
        self._next_fault_s = float(rest.min()) if rest.size else math.inf

    def _drag_fill(self, members: np.ndarray, first: int) -> None:
        """Draws first … first + DRAG_BLOCK − 1 of each member's drag stream into the table."""
        for i in members.tolist():
            rng = np.random.default_rng(self._drag_seed[i])
            rng.bit_generator.advance(first)
            self._drag_table[:, i] = rng.uniform(float(self._drag_lo[i]), float(self._drag_hi[i]), DRAG_BLOCK)

    def _drag_index_changes(self, t_s: float) -> bool:
        return any(draw_index(t_s, interval) != clock[0] for interval, clock in self._drag_clocks.items())

    def _update_drag(self, t_s: float) -> None:
        """DragSchedule.coefficient(t_s) per vehicle: draw ⌊t/T⌋ (0 at t ≤ 0) of each stream."""
        for interval, clock in self._drag_clocks.items():
            index = draw_index(t_s, interval)
            if index == clock[0]:
                continue
            members = np.flatnonzero(self._drag_interval == interval)
            if not clock[1] <= index < clock[1] + DRAG_BLOCK:
                self._drag_fill(members, index)
                clock[1] = index
            clock[0] = index
            self.drag_k[members] = self._drag_table[index - clock[1], members]

    # ------------------------------------------------------------------ dynamics
    def advance(self, rotor_cmd_radps, steps: int = 1) -> None:
        """Hold ``rotor_cmd_radps`` (N, 4) [rad/s] for ``steps`` physics steps:
        ``QuadrotorPlant.advance(cmd_i, steps * dt_s)`` for every vehicle i."""
        cmd = np.empty((self.n, 4))
        clip_commands(np.ascontiguousarray(rotor_cmd_radps, dtype=float).reshape(self.n, 4), self._air[:, SPEED_MAX],
                      cmd)
        steps = max(1, int(steps))
        wind, dt = self.wind, self.dt_s
        t_end = (self.step_count + steps - 1) * dt
        held = False
        if wind is None and t_end < self._next_fault_s:
            self._update_drag(self.t_s)
            held = not self._drag_index_changes(t_end)
        if held:   # every input held over the whole hold: one kernel call
            advance_rows(self._x, cmd, self._wind, self.drag_k, self._eff, self._mix, self._air, dt, steps,
                         self.on_ground, self.touchdown_speed_mps, self.airborne_once)
            self.step_count += steps
            steps = 0
        xy_before = np.empty((self.n, 2))
        for _ in range(steps):
            t_s = self.t_s
            self._update_drag(t_s)
            if t_s >= self._next_fault_s:
                self._update_faults(t_s)
            if wind is not None:
                self._set_wind(t_s)
            xy_before[:] = self._x[:, 0:2]
            rk4_rows(self._x, cmd, self._wind, self.drag_k, self._eff, self._mix, self._air, dt)
            if wind is not None:
                wind.advance(self._x[:, 2].copy())
            self.step_count += 1
            ground_contact_rows(self._x, xy_before, self._eff, self._mix, self._air, self.on_ground,
                                self.touchdown_speed_mps, self.airborne_once)
        # The state of the new time, for observers (IMU) until the next step: drag, wind, faults.
        self._update_drag(self.t_s)
        if wind is not None:
            self._set_wind(self.t_s)
        if self.t_s >= self._next_fault_s:
            self._update_faults(self.t_s)

    def specific_force_arrays(self) -> np.ndarray:
        """(N, 3) what an ideal accelerometer reads [m/s², body FLU] now (QuadrotorPlant.specific_force_body)."""
        out = np.empty((self.n, 3))
        specific_force_rows(self._x, self._wind, self.drag_k, self._eff, self._mix, self._air, self.on_ground, out)
        return out

    # ------------------------------------------------------------------ failure checks
    def _envelope_arrays(self, envelopes: Sequence) -> tuple:
        ids = list(map(id, envelopes))
        if ids != self._env_ids:
            if len(ids) != self.n:
                raise ValueError(f"violations: {len(ids)} envelopes for {self.n} vehicles")
            lo = np.array([e.volume_min_m for e in envelopes], dtype=float).reshape(self.n, 3)
            hi = np.array([e.volume_max_m for e in envelopes], dtype=float).reshape(self.n, 3)
            cos_tilt = np.array([math.cos(e.max_tilt_rad) for e in envelopes], dtype=float).reshape(self.n)
            hard = np.array([e.hard_landing_speed_mps for e in envelopes], dtype=float).reshape(self.n)
            # The envelopes themselves are kept, so no id of the cache can be reused meanwhile.
            self._env_ids, self._env = ids, (lo, hi, cos_tilt, hard, list(envelopes))
        return self._env

    def violations(self, envelopes: Sequence) -> list[tuple[int, str]]:
        """(row, reason) for every vehicle whose ``FlightEnvelope.violation`` (``envelopes[row]``)
        gives a reason now, rows ascending (the same kernel and words)."""
        lo, hi, cos_tilt, hard, _ = self._envelope_arrays(envelopes)
        code, value = violation_rows(self._x, lo, hi, cos_tilt, hard, self.airborne_once, self.touchdown_speed_mps)
        t_s = self.t_s
        return [(i, envelopes[i].reason(int(code[i]), value[i], t_s)) for i in np.flatnonzero(code).tolist()]

    # ------------------------------------------------------------------ batch bookkeeping
    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = check_index(index, self.n)
        for name in ("_air", "_mix", "_eff", "_faulty", "_fault_start", "_fault_applied", "_drag_lo", "_drag_hi",
                     "_drag_interval", "drag_k", "_wind", "_x", "on_ground", "touchdown_speed_mps",
                     "airborne_once"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[index]))
        self._drag_table = np.ascontiguousarray(self._drag_table[:, index])
        self.airframes = [self.airframes[i] for i in index.tolist()]
        self._drag_seed = [self._drag_seed[i] for i in index.tolist()]
        present = set(self._drag_interval.tolist())
        self._drag_clocks = {k: v for k, v in self._drag_clocks.items() if k in present}
        if self.wind is not None:
            self.wind.take(index)
        self.n = index.size
        self._update_faults(self.t_s)
        self._env_ids, self._env = None, None
