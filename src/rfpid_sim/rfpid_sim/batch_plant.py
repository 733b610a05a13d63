"""N quadrotor plants at once: :class:`rfpid_sim.quadrotor_plant.QuadrotorPlant` vectorised (no rclpy).

Vehicle i of a :class:`BatchQuadrotorPlant` is the plant ``Disturbances(winds[i], mismatches[i],
…).plant(airframes[i], physics_rate_hz, seeds[i])`` builds: the X quadrotor of paper eq. (1)–(5)
in ENU/FLU (eq. (3)'s mixer from :mod:`rfpid_sim.rotor_mixing`), integrated with classical RK4 at
the physics rate, state (17 per vehicle, the scalar's layout)::

    p (3) | v (3) | q = (w, x, y, z) (4) | ω (3) | ϖ (4)

    ṗ = v
    m v̇ = R(q) [0, 0, f]ᵀ − m g e_z − k_d ‖v_a‖ v_a,   v_a = v − v_wind         (eq. (1), §V drag)
    q̇ = ½ q ⊗ (0, ω)
    J ω̇ = τ + G_a − ω × (J ω) − k_ω ⊙ |ω| ⊙ ω,   G_a = −ω × (J_r Ω_r e_z)     (eq. (1))
    ϖ̇_i = (clip(ϖ_cmd,i, 0, ϖ_max) − ϖ_i) / T_m                              (motor lag)

with f, τ of eq. (3) from each rotor's share scaled by its effectiveness (a faulty rotor,
:mod:`rfpid_sim.model_mismatch`), k_d from each vehicle's :class:`~rfpid_sim.air_drag.DragSchedule`
stream (§V's "unstable air resistance"), v_wind from :class:`~rfpid_sim.batch_wind.BatchWindField`
held over each step, and the scalar's ground contact (a projection onto z = 0 after each step;
resting level with the yaw kept while the thrust cannot lift the vehicle; the vertical speed at
each touchdown kept). Each vehicle's parameters are its airframe after
``mismatch.true_airframe`` (mass, inertia, motor lag), as arrays.

Arithmetic: every formula is the scalar module's in its operation order (RK4 stages
``x + (0.5 h) k``, ``x + (h/6) (((k1 + 2 k2) + 2 k3) + k4)``, the quaternion renormalised), so
the state is bitwise the scalar's wherever numpy's and Python's math functions agree: ``+ - * /
sqrt`` always do; the resting branch's ``atan2`` (numpy's SIMD arctan2 may differ from libm's by
an ulp) and the lift that decides it (the scalar takes it from ``RotorMixer.wrench``, a BLAS
matrix-vector product; here a left-to-right sum, and within 1e-9 of the weight the scalar's own
call decides) are the exceptions.

The drag draws: draw j of a vehicle's schedule is the j-th ``uniform(lo, hi)`` of
``default_rng(stream_seed(seed, DISTURBANCE))``; a ``uniform`` takes one 64-bit output, so the
draws are made ``DRAG_BLOCK`` at a time by a generator made for the purpose and moved on with
``PCG64.advance`` (no generator is kept per vehicle).

Internally the state is component-major, ``(17, N)``; ``x`` is its ``(N, 17)`` view.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rfpid_common.batch_state_estimate import rotate_to_body_array
from rfpid_common.message_checks import MAX_BODY_RATE_RADPS, MAX_SPEED_MPS
from rfpid_common.seed_streams import DISTURBANCE, stream_seed
from rfpid_sim.batch_wind import BatchWindField, _check_index
from rfpid_sim.flight_envelope import FlightEnvelope
from rfpid_sim.model_mismatch import ModelMismatch
from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.quadrotor_plant import DRYDEN_STREAM_KEY, STATE_SIZE
from rfpid_sim.rotor_mixing import ROTOR_SPIN, RotorMixer
from rfpid_sim.wind import WindConfig

# Drag coefficients drawn ahead per vehicle (one per redraw interval).
DRAG_BLOCK = 8
# Within this relative distance of the weight the lift of a grounded vehicle is recomputed with the
# scalar's own RotorMixer.wrench (the BLAS product) to decide "resting" exactly as the scalar does.
_LIFT_AMBIGUITY = 1e-9

_SPIN = np.array(ROTOR_SPIN, dtype=float).reshape(4, 1)
# euler_to_quaternion(0.0, 0.0, yaw)'s roll and pitch factors.
_CR, _SR = math.cos(0.0 / 2), math.sin(0.0 / 2)
_CP, _SP = math.cos(0.0 / 2), math.sin(0.0 / 2)


class _PlantRow:
    """The few attributes FlightEnvelope.violation reads, for one vehicle."""

    __slots__ = ("airborne_once", "t_s", "touchdown_speed_mps", "x")

    def __init__(self, x, t_s, airborne_once, touchdown_speed_mps):
        self.x, self.t_s = x, t_s
        self.airborne_once, self.touchdown_speed_mps = airborne_once, touchdown_speed_mps


class BatchQuadrotorPlant:
    """N eq. (1)–(5) quadrotors with RK4 at ``physics_rate_hz`` (row i = ``QuadrotorPlant(airframes[i],
    physics_rate_hz, seeds[i], wind=winds[i], mismatch=mismatches[i])``), all starting at rest on
    the ground at the origin, rotors stopped (§V). ``advance(cmd, steps)`` holds each vehicle's
    rotor command for ``steps`` physics steps; every vehicle shares the clock (``step_count``)."""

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

        def col(values):
            return np.array(values, dtype=float).reshape(n)

        self._mass = col([p.mass_kg for p in true])
        self._jx, self._jy, self._jz = (col([p.inertia_kgm2[k] for p in true]) for k in range(3))
        self._dx, self._dy, self._dz = (col([p.damping_torque_coefficients[k] for p in true]) for k in range(3))
        self._gravity = col([p.gravity_mps2 for p in true])
        self._weight = col([p.mass_kg * p.gravity_mps2 for p in true])
        self._rotor_inertia = col([p.rotor_inertia_kgm2 for p in true])
        self._tm = col([p.motor_time_constant_s for p in true])
        self._top = col([p.rotor_speed_max_radps for p in true])
        # Eq. (3) per vehicle, from one RotorMixer per distinct geometry.
        mixers: dict[tuple, int] = {}
        self._mixers: list[RotorMixer] = []
        mixer_of = []
        for p in true:
            key = (p.arm_length_m, p.thrust_coefficient, p.torque_coefficient, p.rotor_speed_max_radps)
            if key not in mixers:
                mixers[key] = len(self._mixers)
                self._mixers.append(RotorMixer(*key))
            mixer_of.append(mixers[key])
        self._mixer_of = np.array(mixer_of, dtype=np.intp).reshape(n)
        matrices = np.array([np.array([[float(v) for v in row] for row in m.matrix])
                             for m in self._mixers]).reshape(-1, 4, 4)
        # (column j, row k, N): _mix[j][k] is M[k, j] of each vehicle's eq. (3) matrix
        self._mix = np.ascontiguousarray(matrices[self._mixer_of].transpose(2, 1, 0))
        # Rotor fault (effectiveness per rotor, from fault.start_s on).
        self._eff = np.ones((4, n))
        self._faulty = np.ones((4, n))
        self._fault_start = np.full(n, math.inf)
        for i, mm in enumerate(mismatches):
            if mm.fault_rotor:
                self._faulty[:, i] = mm.rotor_effectiveness(math.inf)
                self._fault_start[i] = mm.fault_start_s
        self._fault_applied = ~np.isfinite(self._fault_start)
        self._any_fault = False
        self._update_faults(0.0)
        # Drag schedule: per redraw interval one clock of draws; per vehicle a block of draws.
        self._drag_seed = [stream_seed(s, DISTURBANCE) for s in seeds]
        self._drag_lo = col([p.drag_coefficient_range[0] for p in true])
        self._drag_hi = col([p.drag_coefficient_range[1] for p in true])
        self._drag_interval = col([p.drag_redraw_interval_s for p in true])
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
        self._wind_rows = np.zeros((3, n)) if self.wind is None else self.wind.velocity_rows(0.0)
        # State, at rest on the ground at the origin.
        self.step_count = 0
        self._x = np.zeros((STATE_SIZE, n))
        self._x[6] = 1.0
        self.on_ground = np.ones(n, dtype=bool)
        self.touchdown_speed_mps = np.zeros(n)
        self.airborne_once = np.zeros(n, dtype=bool)
        self._env_ids: list[int] | None = None
        self._env: tuple | None = None
        self._work: dict | None = None

    # ------------------------------------------------------------------ views
    @property
    def t_s(self) -> float:
        return self.step_count * self.dt_s

    @property
    def x(self) -> np.ndarray:
        """(N, 17) the state in QuadrotorPlant.x's layout (a view of the internal (17, N) array)."""
        return self._x.T

    @property
    def rotor_effectiveness(self) -> np.ndarray:
        """(N, 4) each rotor's fraction of thrust and torque in force."""
        return self._eff.T.copy()

    @property
    def wind_mps(self) -> np.ndarray:
        """(N, 3) the wind at each vehicle at the current time (QuadrotorPlant.wind_mps)."""
        return np.array(self._wind_rows.T, dtype=float)

    def estimate_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position (N,3), quaternion_wxyz (N,4), velocity_body (N,3), angular_velocity (N,3)) of the
        current state: QuadrotorPlant.estimate() per vehicle (body velocity = R(q)ᵀ v by
        ``state_estimate.rotate_to_body``'s arithmetic). New arrays."""
        x = self._x
        quaternion = x[6:10].T.copy()
        return x[0:3].T.copy(), quaternion, rotate_to_body_array(quaternion, x[3:6].T), x[10:13].T.copy()

    # ------------------------------------------------------------------ events
    def _update_faults(self, t_s: float) -> None:
        """ModelMismatch.rotor_effectiveness(t_s) per vehicle (a fault, once started, stays)."""
        pending = ~self._fault_applied
        if pending.any():
            start = pending & ~(t_s < self._fault_start)
            if start.any():
                self._eff[:, start] = self._faulty[:, start]
                self._fault_applied |= start
        self._any_fault = bool((self._fault_applied & np.isfinite(self._fault_start)).any())
        rest = self._fault_start[~self._fault_applied]
        self._next_fault_s = float(rest.min()) if rest.size else math.inf

    def _drag_fill(self, members: np.ndarray, first: int) -> None:
        """Draws first … first + DRAG_BLOCK − 1 of each member's drag stream into the table."""
        for i in members.tolist():
            rng = np.random.default_rng(self._drag_seed[i])
            rng.bit_generator.advance(first)
            self._drag_table[:, i] = rng.uniform(float(self._drag_lo[i]), float(self._drag_hi[i]), DRAG_BLOCK)

    def _update_drag(self, t_s: float) -> None:
        """DragSchedule.coefficient(t_s) per vehicle: draw ⌊t/T⌋ (0 at t ≤ 0) of each stream."""
        for interval, clock in self._drag_clocks.items():
            index = int(t_s // interval) if t_s > 0.0 else 0
            if index == clock[0]:
                continue
            members = np.flatnonzero(self._drag_interval == interval)
            if not clock[1] <= index < clock[1] + DRAG_BLOCK:
                self._drag_fill(members, index)
                clock[1] = index
            clock[0] = index
            self.drag_k[members] = self._drag_table[index - clock[1], members]

    # ------------------------------------------------------------------ dynamics
    def _scratch(self) -> dict:
        """Work arrays of the RK4 step (reused every step; rebuilt when N changes)."""
        n = self.n
        if self._work is None or self._work["n"] != n:
            self._work = {"n": n, "k": np.empty((2, STATE_SIZE, n)), "stage": np.empty((STATE_SIZE, n)),
                          "s4": np.empty((4, n)), "t4": np.empty((4, n)), "w4": np.empty((4, n)),
                          "b3": np.empty((3, n)), "r3": np.empty((3, n)), "t3": np.empty((3, n)),
                          "t": np.empty((4, n))}
        return self._work

    def _derivative(self, x: np.ndarray, cmd: np.ndarray, wind: np.ndarray | None, out: np.ndarray) -> np.ndarray:
        """ẋ (17, N) into ``out``: QuadrotorPlant.derivative per vehicle, in its operation order
        (written with ``out=`` into work arrays; each line says which scalar expression it is)."""
        mul, add, sub, div = np.multiply, np.add, np.subtract, np.divide
        work = self._work
        t0, t1, t2, h_r = work["t"]
        m = self._mass
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        wx, wy, wz = x[10], x[11], x[12]
        r = x[13:17]
        # s_i = e_i * r_i * r_i
        s = work["s4"]
        if self._any_fault:
            mul(self._eff, r, out=s)
            s *= r
        else:
            mul(r, r, out=s)
        # [f, τx, τy, τz] = row[0] * s1 + row[1] * s2 + row[2] * s3 + row[3] * s4, per mixer row
        wrench, t4, mix = work["w4"], work["t4"], self._mix
        mul(mix[0], s[0], out=wrench)
        for j in (1, 2, 3):
            mul(mix[j], s[j], out=t4)
            wrench += t4
        f, tx, ty, tz = wrench
        # bx = 2 (qx qz + qw qy), by = 2 (qy qz − qw qx), bz = 1 − 2 (qx² + qy²)
        b = work["b3"]
        bx, by, bz = b
        mul(qx, qz, out=bx), mul(qw, qy, out=t0), add(bx, t0, out=bx), mul(bx, 2.0, out=bx)
        mul(qy, qz, out=by), mul(qw, qx, out=t0), sub(by, t0, out=by), mul(by, 2.0, out=by)
        mul(qx, qx, out=bz), mul(qy, qy, out=t0), add(bz, t0, out=bz), mul(bz, 2.0, out=bz), sub(1.0, bz, out=bz)
        # v_a = v − v_wind
        if wind is None:
            ra = x[3:6]
        else:
            ra = work["r3"]
            sub(x[3:6], wind, out=ra)
        # drag = k_d sqrt(rx² + ry² + rz²) / m
        t3 = work["t3"]
        mul(ra, ra, out=t3)
        drag = t1
        add(t3[0], t3[1], out=drag), add(drag, t3[2], out=drag), np.sqrt(drag, out=drag)
        mul(self.drag_k, drag, out=drag), div(drag, m, out=drag)
        # a = f b / m (− g on z) − drag v_a
        out[0:3] = x[3:6]
        acc = out[3:6]
        mul(f, b, out=acc), div(acc, m, out=acc), sub(acc[2], self._gravity, out=acc[2])
        mul(drag, ra, out=t3), sub(acc, t3, out=acc)
        # dqw = −0.5 (qx wx + qy wy + qz wz); dqx = 0.5 (qw wx + qy wz − qz wy); …
        o = out[6]
        mul(qx, wx, out=o), mul(qy, wy, out=t0), add(o, t0, out=o), mul(qz, wz, out=t0), add(o, t0, out=o)
        mul(o, -0.5, out=o)
        for o, (a1, c1), (a2, c2), (a3, c3) in ((out[7], (qw, wx), (qy, wz), (qz, wy)),
                                                (out[8], (qw, wy), (qz, wx), (qx, wz)),
                                                (out[9], (qw, wz), (qx, wy), (qy, wx))):
            mul(a1, c1, out=o), mul(a2, c2, out=t0), add(o, t0, out=o), mul(a3, c3, out=t0), sub(o, t0, out=o)
            mul(o, 0.5, out=o)
        # h_r = J_r (s1 r1 + s2 r2 + s3 r3 + s4 r4), spins s_i = ±1
        mul(_SPIN, r, out=t4)
        (add(t4[0], t4[1], out=h_r), add(h_r, t4[2], out=h_r), add(h_r, t4[3], out=h_r),
         mul(self._rotor_inertia, h_r, out=h_r))
        jx, jy, jz = self._jx, self._jy, self._jz
        # mx = tx + (−wy h_r) − (wy jz wz − wz jy wy) − dx |wx| wx   [tx + (−a) is tx − a, exactly]
        o = out[10]
        mul(wy, h_r, out=o), sub(tx, o, out=o)
        (mul(wy, jz, out=t0), mul(t0, wz, out=t0), mul(wz, jy, out=t2), mul(t2, wy, out=t2), sub(t0, t2, out=t0),
         sub(o, t0, out=o))
        np.abs(wx, out=t0), mul(self._dx, t0, out=t0), mul(t0, wx, out=t0), sub(o, t0, out=o), div(o, jx, out=o)
        # my = ty + (wx h_r) − (wz jx wx − wx jz wz) − dy |wy| wy
        o = out[11]
        mul(wx, h_r, out=o), add(ty, o, out=o)
        (mul(wz, jx, out=t0), mul(t0, wx, out=t0), mul(wx, jz, out=t2), mul(t2, wz, out=t2), sub(t0, t2, out=t0),
         sub(o, t0, out=o))
        np.abs(wy, out=t0), mul(self._dy, t0, out=t0), mul(t0, wy, out=t0), sub(o, t0, out=o), div(o, jy, out=o)
        # mz = tz − (wx jy wy − wy jx wx) − dz |wz| wz
        o = out[12]
        (mul(wx, jy, out=t0), mul(t0, wy, out=t0), mul(wy, jx, out=t2), mul(t2, wx, out=t2), sub(t0, t2, out=t0),
         sub(tz, t0, out=o))
        np.abs(wz, out=t0), mul(self._dz, t0, out=t0), mul(t0, wz, out=t0), sub(o, t0, out=o), div(o, jz, out=o)
        # ϖ̇ = (cmd − ϖ) / T_m
        m4 = out[13:17]
        sub(cmd, r, out=m4), div(m4, self._tm, out=m4)
        return out

    def _rk4_step(self, cmd: np.ndarray, wind: np.ndarray | None) -> None:
        """QuadrotorPlant.rk4_step for every vehicle (no ground handling): stages x + (0.5 h) k,
        then x + (h/6) (((k1 + 2 k2) + 2 k3) + k4) and the quaternion renormalised, in place."""
        work = self._scratch()
        x, h = self._x, self.dt_s
        hh = 0.5 * h
        acc, k = work["k"]          # acc: k1, then k1 + 2 k2, then … ; k: k2, k3, k4 in turn
        stage = work["stage"]
        self._derivative(x, cmd, wind, acc)
        np.multiply(acc, hh, out=stage), np.add(x, stage, out=stage)
        self._derivative(stage, cmd, wind, k)                       # k2
        np.multiply(k, hh, out=stage), np.add(x, stage, out=stage)
        k *= 2.0
        acc += k                                                    # k1 + 2 k2
        self._derivative(stage, cmd, wind, k)                       # k3
        np.multiply(k, h, out=stage), np.add(x, stage, out=stage)
        k *= 2.0
        acc += k                                                    # (k1 + 2 k2) + 2 k3
        self._derivative(stage, cmd, wind, k)                       # k4
        acc += k
        acc *= h / 6.0
        x += acc
        q, t = x[6:10], work["t"]
        np.multiply(q, q, out=t)
        norm = t[0]
        norm += t[1]
        norm += t[2]
        norm += t[3]
        np.sqrt(norm, out=norm)
        q /= norm

    def advance(self, rotor_cmd_radps, steps: int = 1) -> None:
        """Hold ``rotor_cmd_radps`` (N, 4) [rad/s] for ``steps`` physics steps:
        ``QuadrotorPlant.advance(cmd_i, steps * dt_s)`` for every vehicle i."""
        cmd = np.array(rotor_cmd_radps, dtype=float).reshape(self.n, 4).T
        cmd = np.where(0.0 > cmd, 0.0, cmd)                 # max(c, 0.0)
        cmd = np.where(self._top < cmd, self._top, cmd)     # min(·, ϖ_max)
        wind = self.wind
        for _ in range(max(1, int(steps))):
            t_s = self.t_s
            self._update_drag(t_s)
            if t_s >= self._next_fault_s:
                self._update_faults(t_s)
            rows = None
            if wind is not None:
                rows = self._wind_rows = wind.velocity_rows(t_s)
            xy_before = self._x[0:2].copy()
            self._rk4_step(cmd, rows)
            if wind is not None:
                wind.advance(self._x[2])
            self.step_count += 1
            self._ground_contact(xy_before)
        if wind is not None:
            self._wind_rows = wind.velocity_rows(self.t_s)
        if self.t_s >= self._next_fault_s:
            self._update_faults(self.t_s)

    def _ground_contact(self, xy_before: np.ndarray) -> None:
        """QuadrotorPlant._ground_contact per vehicle (the contact branch on the vehicles at or
        below the ground only)."""
        x = self._x
        z = x[2]
        air = z > 0.0
        up = air & (~self.on_ground | (x[5] > 0.0))
        self.on_ground &= ~up
        self.airborne_once |= up
        if air.all():
            return
        idx = np.flatnonzero(~air)
        vz = x[5, idx]
        grounded = self.on_ground[idx]
        down = ~grounded & (vz < 0.0)
        if down.any():
            self.touchdown_speed_mps[idx[down]] = -vz[down]
        x[2, idx] = 0.0
        e, r = self._eff[:, idx], x[13:17, idx]
        w = np.sqrt(e) * r
        ww = w * w
        row_f = self._mix[:, 0, idx]     # (4, contacts): M[0, j]
        thrust = ((row_f[0] * ww[0] + row_f[1] * ww[1]) + row_f[2] * ww[2]) + row_f[3] * ww[3]
        qx, qy = x[7, idx], x[8, idx]
        lift = thrust * (1.0 - 2.0 * (qx * qx + qy * qy))
        weight = self._weight[idx]
        rest = lift <= weight
        close = np.flatnonzero(np.abs(lift - weight) <= _LIFT_AMBIGUITY * weight)
        for c in close.tolist():
            i = int(idx[c])
            wrench = self._mixers[self._mixer_of[i]].wrench(
                [math.sqrt(ei) * ri for ei, ri in zip(self._eff[:, i].tolist(), x[13:17, i].tolist())])
            q7, q8 = float(x[7, i]), float(x[8, i])
            rest[c] = wrench[0] * (1.0 - 2.0 * (q7 * q7 + q8 * q8)) <= float(self._weight[i])
        if rest.any():
            ri = idx[rest]
            x[0:2, ri] = xy_before[:, ri]
            qw, qx, qy, qz = x[6, ri], x[7, ri], x[8, ri], x[9, ri]
            yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
            x[3:6, ri] = 0.0
            x[6, ri] = _CR * _CP * cy + _SR * _SP * sy
            x[7, ri] = _SR * _CP * cy - _CR * _SP * sy
            x[8, ri] = _CR * _SP * cy + _SR * _CP * sy
            x[9, ri] = _CR * _CP * sy - _SR * _SP * cy
            x[10:13, ri] = 0.0
            self.on_ground[ri] = True
        if not rest.all():
            li = idx[~rest]
            v = x[5, li]
            x[5, li] = np.where(0.0 > v, 0.0, v)     # max(v, 0.0)
            self.on_ground[li] = False

    # ------------------------------------------------------------------ failure checks
    def _envelope_arrays(self, envelopes: Sequence[FlightEnvelope]) -> tuple:
        ids = list(map(id, envelopes))
        if ids != self._env_ids:
            if len(ids) != self.n:
                raise ValueError(f"violations: {len(ids)} envelopes for {self.n} vehicles")
            lo = np.array([e.volume_min_m for e in envelopes], dtype=float).reshape(self.n, 3).T.copy()
            hi = np.array([e.volume_max_m for e in envelopes], dtype=float).reshape(self.n, 3).T.copy()
            cos_tilt = np.array([math.cos(e.max_tilt_rad) for e in envelopes], dtype=float)
            hard = np.array([e.hard_landing_speed_mps for e in envelopes], dtype=float)
            # The envelopes themselves are kept, so no id of the cache can be reused meanwhile.
            self._env_ids, self._env = ids, (lo, hi, cos_tilt, hard, list(envelopes))
        return self._env

    def violations(self, envelopes: Sequence[FlightEnvelope]) -> list[tuple[int, str]]:
        """(row, reason) for every vehicle whose ``FlightEnvelope.violation`` (``envelopes[row]``)
        gives a reason now, rows ascending; the reason is the scalar's own string."""
        lo, hi, cos_tilt, hard, _ = self._envelope_arrays(envelopes)
        x = self._x
        speed = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
        rate = np.sqrt(x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
        flag = (speed > MAX_SPEED_MPS) | (rate > MAX_BODY_RATE_RADPS)
        flag |= (1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])) < cos_tilt
        flag |= self.airborne_once & (self.touchdown_speed_mps > hard)
        flag |= ~((lo <= x[0:3]) & (x[0:3] <= hi)).all(axis=0)
        flag |= ~np.isfinite(x).all(axis=0)
        out = []
        t_s = self.t_s
        for i in np.flatnonzero(flag).tolist():
            view = _PlantRow(x[:, i].tolist(), t_s, bool(self.airborne_once[i]), float(self.touchdown_speed_mps[i]))
            reason = envelopes[i].violation(view)
            if reason is not None:
                out.append((i, reason))
        return out

    # ------------------------------------------------------------------ batch bookkeeping
    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = _check_index(index, self.n)
        for name in ("_mass", "_jx", "_jy", "_jz", "_dx", "_dy", "_dz", "_gravity", "_weight", "_rotor_inertia",
                     "_tm", "_top", "_mixer_of", "_fault_start", "_fault_applied", "_drag_lo", "_drag_hi",
                     "_drag_interval", "drag_k", "on_ground", "touchdown_speed_mps", "airborne_once"):
            setattr(self, name, getattr(self, name)[index].copy())
        for name in ("_eff", "_faulty", "_drag_table", "_x", "_wind_rows"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, index]))
        self._mix = np.ascontiguousarray(self._mix[:, :, index])
        self.airframes = [self.airframes[i] for i in index.tolist()]
        self._drag_seed = [self._drag_seed[i] for i in index.tolist()]
        present = set(self._drag_interval.tolist())
        self._drag_clocks = {k: v for k, v in self._drag_clocks.items() if k in present}
        if self.wind is not None:
            self.wind.take(index)
        self.n = index.size
        self._update_faults(self.t_s)
        self._env_ids, self._env = None, None
