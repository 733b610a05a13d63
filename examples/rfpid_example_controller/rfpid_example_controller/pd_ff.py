"""``pd_ff``: a PD + feed-forward position law with gravity and drag compensation, as an RFPID plug-in.

Not the paper's law: a baseline a control engineer writes first (e.g. Mellinger and Kumar 2011,
eq. 6, without the integral term). World ENU, body FLU, errors desired − actual::

    a   = k_p ⊙ (p_ref − p) + k_d ⊙ (v_ref − v) + a_ref + (c_d / m) ‖v‖ v      (PD + feed-forward +
                                                                             drag compensation)
    a_z clipped to ±max_accel_z; (a_x, a_y) scaled to at most max_accel_xy and (g + a_z)·tan(max_tilt)
    F   = m (a + g e_z),   f = clip(‖F‖, thrust_min_fraction·f_max, thrust_max_fraction·f_max)
    ψ_d = the heading at the first update (yaw_mode hold) or the reference yaw (track)
    θ_d = atan2(F'_x, F_z),  φ_d = atan2(−F'_y, √(F'_x² + F_z²)),  F' = R_z(−ψ_d) F   (Z-Y-X angles
                                                                             whose body z is along F)

c_d is the middle of the airframe's ``drag_coefficient_range`` when ``pd_ff.drag_compensation`` is
on (the plant draws its coefficient from that range). The limits are the position loop's own
(``max_accel_xy_mps2``, ``max_accel_z_mps2``, ``max_tilt_rad``, the thrust fractions), so this law
flies inside the envelope every other law flies in.

The law is written once, over rows (:func:`pd_ff_rows`, N ≥ 1 vehicles): :class:`PdFfLaw` is its
one-vehicle user (the nodes and ``rfpid run``), :class:`PdFfRows` its N-vehicle user (the batch
engine of ``rfpid compare`` and ``rfpid tune``).
"""

from __future__ import annotations

import math

import numpy as np

from rfpid_common.parameter_spec import ParamSpec
from rfpid_common.state_estimate import euler_to_quaternion_array, quaternion_to_euler_array
from rfpid_control.controller_plugins import API_VERSION, ControlLaw, ControllerPlugin
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint

SPECS = (
    ParamSpec("pd_ff.kp_per_s2", (9.0, 9.0, 16.0), "position gain k_p per axis x, y, z [1/s^2]", lo=0.0, hi=1000.0,
              length=3),
    ParamSpec("pd_ff.kd_per_s", (6.0, 6.0, 8.0), "velocity gain k_d per axis x, y, z [1/s]", lo=0.0, hi=100.0,
              length=3),
    ParamSpec("pd_ff.drag_compensation", True, "add (c_d/m)|v|v, c_d the middle of the airframe's drag range"),
)
TELEMETRY = ("a_cmd.x", "a_cmd.y", "a_cmd.z")

# Columns of a row's parameters.
KP, KD = slice(0, 3), slice(3, 6)
DRAG, MASS, G, F_MIN, F_MAX, TILT, A_XY, A_Z, TRACK = range(6, 15)
COLUMNS = 15


def parameter_row(context) -> np.ndarray:
    """One row of parameters from a :class:`~rfpid_control.controller_plugins.LawContext`."""
    c, air = context.config, context.airframe
    lo, hi = air.drag_coefficient_range
    row = np.zeros(COLUMNS)
    row[KP], row[KD] = context.param("kp_per_s2"), context.param("kd_per_s")
    row[DRAG] = 0.5 * (lo + hi) if context.param("drag_compensation") else 0.0
    row[MASS], row[G] = air.mass_kg, air.gravity_mps2
    row[F_MIN], row[F_MAX] = c.thrust_min_fraction * air.max_thrust_n, c.thrust_max_fraction * air.max_thrust_n
    row[TILT], row[A_XY], row[A_Z] = c.max_tilt_rad, c.max_accel_xy_mps2, c.max_accel_z_mps2
    row[TRACK] = float(c.yaw_mode == "track")
    return row


def pd_ff_rows(params, p, v, p_ref, v_ref, a_ref, yaw_d):
    """The law for N rows: ``params`` (N, COLUMNS), states and references (N, 3), heading ψ_d (N,)
    [rad]; returns (roll, pitch, yaw) setpoints (N, 3) [rad], thrust (N,) [N] and the bounded
    commanded acceleration a (N, 3) [m/s²] (the telemetry)."""
    speed = np.linalg.norm(v, axis=1, keepdims=True)
    a = (params[:, KP] * (p_ref - p) + params[:, KD] * (v_ref - v) + a_ref
         + (params[:, DRAG] / params[:, MASS])[:, None] * speed * v)
    g = params[:, G]
    a[:, 2] = np.clip(a[:, 2], -params[:, A_Z], params[:, A_Z])
    horizontal = np.hypot(a[:, 0], a[:, 1])
    top = np.minimum(params[:, A_XY], (g + a[:, 2]) * np.tan(params[:, TILT]))
    scale = np.where(horizontal > top, top / np.where(horizontal > 0.0, horizontal, 1.0), 1.0)
    a[:, 0:2] *= scale[:, None]
    force = params[:, MASS, None] * (a + np.stack([np.zeros_like(g), np.zeros_like(g), g], axis=1))
    thrust = np.clip(np.linalg.norm(force, axis=1), params[:, F_MIN], params[:, F_MAX])
    c, s = np.cos(yaw_d), np.sin(yaw_d)
    fx = c * force[:, 0] + s * force[:, 1]      # F' = R_z(-ψ_d) F
    fy = -s * force[:, 0] + c * force[:, 1]
    pitch = np.arctan2(fx, force[:, 2])
    roll = np.arctan2(-fy, np.hypot(fx, force[:, 2]))
    return np.stack([roll, pitch, yaw_d], axis=1), thrust, a


class PdFfRows:
    """The law for N vehicles (the batch engine): ``update(BatchStateEstimate, BatchReference)``."""

    def __init__(self, contexts):
        self.params = np.array([parameter_row(c) for c in contexts]).reshape(len(contexts), COLUMNS)
        self.held_yaw = np.full(len(contexts), math.nan)     # hold: the heading at the first update
        self.a_cmd = np.zeros((len(contexts), 3))

    def heading(self, yaw, ref_yaw):
        first = np.isnan(self.held_yaw)
        self.held_yaw[first] = yaw[first]
        return np.where(self.params[:, TRACK] > 0.0, ref_yaw, self.held_yaw)

    def update(self, est, ref) -> BatchAttitudeSetpoint:
        euler, thrust, self.a_cmd = pd_ff_rows(self.params, est.position_m, est.velocity_world_mps, ref.position_m,
                                               ref.velocity_mps, ref.acceleration_mps2,
                                               self.heading(est.euler_rad[:, 2], ref.yaw_rad))
        q = euler_to_quaternion_array(euler[:, 0].copy(), euler[:, 1].copy(), euler[:, 2].copy())
        return BatchAttitudeSetpoint(q, thrust, quaternion_to_euler_array(q))

    def reset(self) -> None:
        """No integrator, no estimate: nothing to clear (the held heading is kept)."""

    def take(self, index) -> None:
        self.params, self.held_yaw, self.a_cmd = self.params[index], self.held_yaw[index], self.a_cmd[index]


class PdFfLaw:
    """The law for one vehicle (the nodes, ``rfpid run``): :class:`PdFfRows` with one row."""

    def __init__(self, context):
        self.rows = PdFfRows([context])

    def update(self, est, ref) -> AttitudeSetpoint:
        row = lambda x: np.array([x], dtype=float)   # noqa: E731 - one row of an input
        euler, thrust, self.rows.a_cmd = pd_ff_rows(
            self.rows.params, row(est.position_m), row(est.velocity_world_mps), row(ref.position_m),
            row(ref.velocity_mps), row(ref.acceleration_mps2),
            self.rows.heading(row(est.euler_rad[2]), row(ref.yaw_rad)))
        q = euler_to_quaternion_array(euler[:, 0].copy(), euler[:, 1].copy(), euler[:, 2].copy())[0]
        return AttitudeSetpoint(tuple(float(c) for c in q), float(thrust[0]))

    def reset(self) -> None:
        self.rows.reset()

    def telemetry(self) -> list[float]:
        return self.rows.a_cmd[0].tolist()

    def apply_params(self, context) -> None:
        """Gains and limits changed while flying (the held heading is kept)."""
        self.rows.params[0] = parameter_row(context)


PLUGIN = ControllerPlugin(
    name="pd_ff", api_version=API_VERSION,
    description="PD + feed-forward position law with gravity and drag compensation (example plug-in)",
    position=ControlLaw(build=PdFfLaw, batch=PdFfRows, specs=SPECS, telemetry=TELEMETRY,
                        description="a = kp e + kd de + a_ref + drag; attitude from the force direction"),
    # rfpid tune --controller pd_ff searches this when config/variants.yaml has no pd_ff variant.
    tuning_space={"position_loop.pd_ff.kp_per_s2": {"xy": [1.0, 60.0, "log"], "z": [1.0, 60.0, "log"]},
                  "position_loop.pd_ff.kd_per_s": {"xy": [0.5, 20.0, "log"], "z": [0.5, 20.0, "log"]}},
)
