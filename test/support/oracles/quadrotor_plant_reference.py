"""Readable reference of the quadrotor plant (eq. 1–5, RK4, ground contact): the per-equation Python
that ``rfpid_sim.quadrotor_plant``'s kernels replaced, kept as their test oracle (never imported by
src/). Plain floats, one vehicle; the lift that decides "resting" comes from ``RotorMixer.wrench``
(a BLAS product), where the kernel sums left to right.
"""

from __future__ import annotations

import math

from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import ROTOR_SPIN, RotorMixer
from rfpid_common.seed_streams import DISTURBANCE, stream_seed
from rfpid_common.state_estimate import euler_to_quaternion, quaternion_to_euler
from rfpid_sim.air_drag import DragSchedule
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.wind import WindConfig, WindField

# Sub-streams of the disturbance seed (the drag schedule keeps the stream's root).
DRYDEN_STREAM_KEY = 1

STATE_SIZE = 17



class ReferencePlant:
    """The eq. (1)–(5) quadrotor with RK4 at ``physics_rate_hz``.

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
        self.mixer = RotorMixer(params.arm_length_m, params.thrust_coefficient,
                                params.torque_coefficient, params.rotor_speed_max_radps)
        self.drag = DragSchedule(params.drag_coefficient_range, params.drag_redraw_interval_s,
                                 stream_seed(seed, DISTURBANCE))
        wind = wind or WindConfig()
        self.wind = None if wind.is_calm else WindField(wind, self.dt_s,
                                                        stream_seed(seed, DISTURBANCE, DRYDEN_STREAM_KEY),
                                                        altitude_m=float(initial_position_m[2]))
        # Wind at the vehicle over the current physics step.
        self.wind_mps = (0.0, 0.0, 0.0) if self.wind is None else self.wind.velocity_mps(0.0)
        self.rotor_effectiveness = self.mismatch.rotor_effectiveness(0.0)
        self._mix_rows = tuple(tuple(float(x) for x in row) for row in self.mixer.matrix)
        self.step_count = 0
        self.x = [0.0] * STATE_SIZE
        self.x[0:3] = [float(c) for c in initial_position_m]
        self.x[6] = 1.0
        self.on_ground = self.x[2] <= 0.0
        self.touchdown_speed_mps = 0.0   # vertical speed at the last touchdown
        self.airborne_once = False       # has it left the ground since the start?

    @property
    def t_s(self) -> float:
        return self.step_count * self.dt_s

    # ------------------------------------------------------------------ dynamics
    def derivative(self, x: list[float], cmd: list[float], drag_k: float) -> list[float]:
        """ẋ for state ``x`` under clipped rotor command ``cmd`` and drag coefficient."""
        P = self.params
        m = P.mass_kg
        jx, jy, jz = P.inertia_kgm2
        dx_, dy_, dz_ = P.damping_torque_coefficients
        vx, vy, vz = x[3], x[4], x[5]
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        wx, wy, wz = x[10], x[11], x[12]
        r1, r2, r3, r4 = x[13], x[14], x[15], x[16]
        e1, e2, e3, e4 = self.rotor_effectiveness
        s1, s2, s3, s4 = e1 * r1 * r1, e2 * r2 * r2, e3 * r3 * r3, e4 * r4 * r4
        row_f, row_x, row_y, row_z = self._mix_rows
        f = row_f[0] * s1 + row_f[1] * s2 + row_f[2] * s3 + row_f[3] * s4
        tx = row_x[0] * s1 + row_x[1] * s2 + row_x[2] * s3 + row_x[3] * s4
        ty = row_y[0] * s1 + row_y[1] * s2 + row_y[2] * s3 + row_y[3] * s4
        tz = row_z[0] * s1 + row_z[1] * s2 + row_z[2] * s3 + row_z[3] * s4
        # Thrust along body z: third column of R(q).
        bx = 2.0 * (qx * qz + qw * qy)
        by = 2.0 * (qy * qz - qw * qx)
        bz = 1.0 - 2.0 * (qx * qx + qy * qy)
        wx_, wy_, wz_ = self.wind_mps
        rx, ry, rz = vx - wx_, vy - wy_, vz - wz_
        drag = drag_k * math.sqrt(rx * rx + ry * ry + rz * rz) / m
        ax = f * bx / m - drag * rx
        ay = f * by / m - drag * ry
        az = f * bz / m - P.gravity_mps2 - drag * rz
        # Attitude kinematics.
        dqw = -0.5 * (qx * wx + qy * wy + qz * wz)
        dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
        dqy = 0.5 * (qw * wy + qz * wx - qx * wz)
        dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
        # Euler's equation with gyroscopic and damping torques.
        h_r = P.rotor_inertia_kgm2 * (ROTOR_SPIN[0] * r1 + ROTOR_SPIN[1] * r2 + ROTOR_SPIN[2] * r3 + ROTOR_SPIN[3] * r4)
        mx = tx + (-wy * h_r) - (wy * jz * wz - wz * jy * wy) - dx_ * abs(wx) * wx
        my = ty + (wx * h_r) - (wz * jx * wx - wx * jz * wz) - dy_ * abs(wy) * wy
        mz = tz - (wx * jy * wy - wy * jx * wx) - dz_ * abs(wz) * wz
        tm = P.motor_time_constant_s
        return [vx, vy, vz, ax, ay, az, dqw, dqx, dqy, dqz, mx / jx, my / jy, mz / jz,
                (cmd[0] - r1) / tm, (cmd[1] - r2) / tm, (cmd[2] - r3) / tm, (cmd[3] - r4) / tm]

    def rk4_step(self, cmd: list[float], drag_k: float) -> None:
        """One classical RK4 step of length ``dt_s`` (no ground handling)."""
        x, h = self.x, self.dt_s
        f = self.derivative
        k1 = f(x, cmd, drag_k)
        k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)], cmd, drag_k)
        k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)], cmd, drag_k)
        k4 = f([a + h * b for a, b in zip(x, k3)], cmd, drag_k)
        h6 = h / 6.0
        x = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        x[6], x[7], x[8], x[9] = x[6] / n, x[7] / n, x[8] / n, x[9] / n
        self.x = x

    def advance(self, rotor_cmd_radps, duration_s: float | None = None) -> None:
        """Hold ``rotor_cmd_radps`` (4 speeds, rad/s) for ``duration_s`` (default one step)."""
        top = self.params.rotor_speed_max_radps
        cmd = [min(max(float(c), 0.0), top) for c in rotor_cmd_radps]
        steps = 1 if duration_s is None else max(1, int(round(duration_s / self.dt_s)))
        wind, mismatch = self.wind, self.mismatch
        for _ in range(steps):
            t_s = self.t_s
            drag_k = self.drag.coefficient(t_s)
            if mismatch.fault_rotor:
                self.rotor_effectiveness = mismatch.rotor_effectiveness(t_s)
            if wind is not None:
                self.wind_mps = wind.velocity_mps(t_s)
            xy_before = self.x[0], self.x[1]
            self.rk4_step(cmd, drag_k)
            if wind is not None:
                wind.advance(self.x[2])
            self.step_count += 1
            self._ground_contact(xy_before)
        # The state of the new time, for observers (IMU, wind topic) until the next step.
        if wind is not None:
            self.wind_mps = wind.velocity_mps(self.t_s)
        if mismatch.fault_rotor:
            self.rotor_effectiveness = mismatch.rotor_effectiveness(self.t_s)

    def _ground_contact(self, xy_before: tuple[float, float]) -> None:
        x = self.x
        if x[2] > 0.0:
            if not self.on_ground or x[5] > 0.0:
                self.on_ground = False
                self.airborne_once = True
            return
        if not self.on_ground and x[5] < 0.0:
            self.touchdown_speed_mps = -x[5]
        x[2] = 0.0
        wrench = self.mixer.wrench([math.sqrt(e) * r for e, r in zip(self.rotor_effectiveness, x[13:17])])
        qx, qy = x[7], x[8]
        lift = wrench[0] * (1.0 - 2.0 * (qx * qx + qy * qy))
        if lift <= self.params.mass_kg * self.params.gravity_mps2:
            # Resting: level, yaw kept, no motion (friction: wind or a faulty rotor does not slide it).
            x[0], x[1] = xy_before
            _, _, yaw = quaternion_to_euler(*x[6:10])
            x[3:6] = [0.0, 0.0, 0.0]
            x[6:10] = list(euler_to_quaternion(0.0, 0.0, yaw))
            x[10:13] = [0.0, 0.0, 0.0]
            self.on_ground = True
        else:
            x[5] = max(x[5], 0.0)
            self.on_ground = False

    def set_state(self, position_m=None, velocity_mps=None, quaternion_wxyz=None,
                  angular_velocity_radps=None, rotor_speed_radps=None) -> None:
        """Overwrite parts of the state (tests and scenario set-up)."""
        for sl, value in ((slice(0, 3), position_m), (slice(3, 6), velocity_mps), (slice(6, 10), quaternion_wxyz),
                          (slice(10, 13), angular_velocity_radps), (slice(13, 17), rotor_speed_radps)):
            if value is not None:
                self.x[sl] = [float(c) for c in value]
        self.on_ground = self.x[2] <= 0.0 and self.on_ground
