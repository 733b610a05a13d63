"""A second control law: the geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010).

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
49th IEEE Conference on Decision and Control, 2010. Not in the RFPID paper: it is the
``law: se3`` alternative to the cascade of eq. (10)–(16) (``law: cascade``, the default) in
both the position loop and the attitude loop, behind the same interfaces, so either loop can
fly either law.

Lee writes the world frame z down with gravity +g e3; here, as everywhere in this project,
the world is ENU (z up, gravity −g e_z), the body FLU, and errors are desired − actual, so
every gain is non-negative. The gains are Lee's divided by the mass (k_x/m, k_v/m) and by
the inertia per axis (k_R/J, k_Ω/J, as RotorPy's ``SE3Control`` scales its attitude gains),
so they are accelerations per unit error and compare directly with the cascade's products:
position k_x = position_kp·velocity_kp = 3·8, k_v = velocity_kp = 8; attitude k_R =
angle_kp·rate_kp = 10·30 (yaw 3·8), k_Ω = rate_kp = 30 (yaw 8).

The laws live in modules of their own, each written once as kernels over rows:
:mod:`rfpid_control.se3_position_law` and :mod:`rfpid_control.se3_attitude_law`; the plug-in
``se3`` of :mod:`rfpid_control.builtin_controllers` registers them, and each loop's ``law``
parameter chooses it (:mod:`rfpid_control.controller_plugins`).

Position law (:class:`~rfpid_control.se3_position_law.Se3PositionLaw`, at ``position_rate_hz``)::

    e_x = p_ref − p,  e_v = v_ref − v                                     Lee eq. (6)–(7), signs flipped
    a   = k_x ⊙ e_x + k_v ⊙ e_v + a_ref,  F_d = m (a + g e_z)             eq. (12), ENU
    f   = F_d · R e_3                                                     eq. (15)
    b3d = F_d / ‖F_d‖,  b1d = (cos ψ_d, sin ψ_d, 0)
    b2d = b3d × b1d / ‖b3d × b1d‖,  R_d = [b2d × b3d, b2d, b3d]           eq. (12)–(13)

Attitude law (:class:`~rfpid_control.se3_attitude_law.Se3AttitudeLaw`, at ``attitude_rate_hz``)::

    e_R = ½ (R_dᵀR − RᵀR_d)^∨,  e_Ω = Ω                                  eq. (10)–(11) with Ω_d = 0
    α   = clip(−k_R ⊙ e_R − k_Ω ⊙ e_Ω, ±max_angular_accel_radps2)
    M   = J ⊙ α + Ω × JΩ                                                 eq. (16) with Ω_d = Ω̇_d = 0
    ϖ   = RotorMixer.rotor_speeds(f, M)                                  paper eq. (3), as the cascade

Departures from Lee et al., each for one reason:

- The reference velocity and acceleration are always fed forward (that is the law), but
  the reference's angular velocity and acceleration are not: the attitude setpoint topic
  carries only R_d and f (``AttitudeSetpoint``), so Ω_d = Ω̇_d = 0 and the last term of
  eq. (16) vanishes; R_d changes at 50 Hz in steps anyway, and while it turns the attitude
  law follows it by feedback alone.
- The commanded acceleration is bounded with the cascade's limits, because both laws must
  fly inside the same actuator envelope to be compared: a_z is clipped to
  ±``max_accel_z_mps2`` and the vertical specific force g + a_z kept ≥
  ``MIN_VERTICAL_FRACTION``·g (so F_d stays in the upper hemisphere and b3d is defined);
  the horizontal part is scaled along its own direction (the vertical part, i.e. altitude,
  has priority) to at most ``max_accel_xy_mps2`` and to at most (g + a_z)·tan(``max_tilt_rad``),
  so the tilt of F_d never exceeds ``max_tilt_rad``; the thrust f is clipped into
  [``thrust_min_fraction``, ``thrust_max_fraction``]·f_max exactly as the cascade clips it.
  Lee's law has no saturation.
- The angular acceleration of the feedback part is clipped per axis to
  ``max_angular_accel_radps2``, as the cascade bounds its rate-PID output (same envelope);
  the cascade's body-rate bound ``max_rate_radps`` has no counterpart (there is no rate
  setpoint).
- Heading: b1d comes from the yaw setpoint (``yaw_mode`` hold: the heading at the first
  update; track: the reference yaw). Lee's construction makes b2d ⊥ b1d, so ψ_d is exactly
  the yaw of a Z-X-Y (yaw, roll, pitch) decomposition of R_d; the Z-Y-X yaw the rest of the
  project reports equals ψ_d when level or tilting along or across the heading, and differs
  from it at second order in the tilt otherwise (kept: it is Lee's R_d).

No integrators: ``Se3PositionLaw.reset`` and ``Se3AttitudeLaw.reset`` clear nothing.
FPID/RFPID schedule PID gains, which this law does not have: ``law: se3`` requires
``controller: pid`` (its gain sources).
"""

from __future__ import annotations

from rfpid_control.se3_attitude_law import ATTITUDE_SPECS, Se3AttitudeGains, Se3AttitudeLaw
from rfpid_control.se3_position_law import POSITION_SPECS, Se3PositionGains, Se3PositionLaw

# The se3 law of both loops: its parameters, gains and laws.
__all__ = ["ATTITUDE_SPECS", "POSITION_SPECS", "Se3AttitudeGains", "Se3AttitudeLaw", "Se3PositionGains",
           "Se3PositionLaw"]
