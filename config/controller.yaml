# Cascade PID gains (paper eq. 10-16), read by the position-loop and attitude-loop nodes and by
# `rfpid run`. Errors are desired - actual, so every gain is non-negative. World ENU, body FLU.
# The gains were tuned by hand on the figure-8 (the paper: "selected as the optimal control
# coefficient after multiple attempts"); the inner loops are about 3x faster than the outer ones.
position_loop:
  ros__parameters:
    # Position PID (eq. 10, 13 are P only; I and D exist so FPID/RFPID can schedule them).
    position_kp: [3.0, 3.0, 3.0]        # [1/s]
    position_ki: [0.0, 0.0, 0.0]        # [1/s^2]
    position_kd: [0.0, 0.0, 0.0]        # [-]
    position_integral_limit_mps: 1.0
    # Velocity-setpoint bounds above the fastest planned cruise (urban: 5 m/s; its take-off climb peaks
    # at 5.6 m/s), so a vehicle that falls behind has room to catch up: at a bound equal to the cruise
    # speed it never can (docs/architecture.md, "Limits that leave the controller room").
    max_speed_xy_mps: 8.0
    max_speed_z_mps: 6.0
    # Velocity PID (eq. 12 horizontal, eq. 14 vertical).
    velocity_kp: [8.0, 8.0, 8.0]        # [1/s]
    velocity_ki: [1.0, 1.0, 2.0]        # [1/s^2]
    velocity_kd: [0.05, 0.05, 0.05]     # [-]
    velocity_integral_limit_mps2: 3.0
    max_accel_xy_mps2: 8.0
    max_accel_z_mps2: 8.0
    max_tilt_rad: 0.6
    thrust_min_fraction: 0.05
    thrust_max_fraction: 0.9
    # Not in the paper: feed the reference's velocity / acceleration forward. Off, as in the paper.
    velocity_feedforward: false
    acceleration_feedforward: false
    yaw_mode: hold                      # hold | track

    # --- Control law (rfpid_control/se3_control.py); not in the paper ---
    # cascade: the PID cascade above (eq. 10-14). se3: the geometric tracking law of Lee, Leok and
    # McClamroch (2010) with the limits above (accelerations, tilt, thrust); needs controller: pid.
    law: cascade                        # cascade | se3 (fixed for a run; variant se3 sets se3)
    se3:                                # gains of law se3: Lee's k_x, k_v divided by the mass
      kx_per_s2: [24.0, 24.0, 24.0]     # [1/s^2], = position_kp * velocity_kp of the cascade
      kv_per_s: [8.0, 8.0, 8.0]         # [1/s], = velocity_kp

    # --- PID / FPID / RFPID (rfpid_control/gain_schedule.py) ---
    controller: pid                     # pid | fpid | rfpid; `rfpid run --controller` overrides
    scheduled_loops: [position]         # the paper schedules the position loop; may add velocity
    adaptation_enabled: true            # RFPID: false freezes the RBF compensation at k1 = 0

    # Mamdani fuzzy scheduler, paper §III (rules and membership functions: fuzzy_rules.yaml).
    # Eq. (18): an actual error of +-e_range_m maps to the edge of the [-5, 5] universe; the
    # outputs are the fuzzy universes times the *_scale factors (kp0 in [0, 7] 1/s, ki0 in
    # [0, 1] 1/s^2, kd0 in [0, 0.1]).
    fuzzy:
      e_range_m: 2.0
      ec_range_mps: 2.0
      kp_scale: 1.0
      ki_scale: 1.0
      kd_scale: 1.0
      rules_file: fuzzy_rules.yaml      # relative to this folder
    # The same scheduler for the velocity loop, used only if scheduled_loops has velocity:
    # errors in m/s, gains around the fixed velocity_kp above.
    velocity_fuzzy:
      e_range_m: 2.0                    # velocity error [m/s] at the universe edge
      ec_range_mps: 10.0                # its rate [m/s^2]
      kp_scale: 2.0
      ki_scale: 2.0
      kd_scale: 1.0
      rules_file: fuzzy_rules.yaml

    # RBF neural-network online PID gain compensator (paper §IV, eq. 19-27), one instance per axis
    # of the position loop. Keys are `rbf.<name>` (RbfConfig.from_params reads this mapping; a node
    # declares them as `rbf.<name>` parameters). Every double is written with a decimal point.
    # Derivation, units and the reasons for each bound: rfpid_control/rbf_compensator.py.
    rbf:
      hidden_nodes: 8               # Gaussian hidden nodes (paper: "5-8-3", eight hidden nodes)
      learning_rate: 0.3            # mu of eq. (22)-(24); >= 0 (0 freezes the identifier)
      momentum: 0.05                # alpha of eq. (22)-(24); in [0, 1)
      # Normalised step: mu is reduced each tick so that mu*|dy_m/dtheta|^2 <= this (< 2, the
      # divergence bound of a gradient step on a linear-in-parameters error).
      max_effective_step: 0.5
      eta_p: 20.0                   # kp1 learning rate of eq. (27) [1/(m^2 s)]
      eta_i: 5.0                    # ki1 learning rate [1/(m^2 s^2)]
      eta_d: 5.0                    # kd1 learning rate [1/m^2]
      # Input normalisation: each input is divided by its scale, then clipped to +-input_clip.
      error_scale_m: 1.0            # e
      command_scale_mps: 2.0        # each PID term kp*e, ki*int(e), kd*de/dt (a velocity setpoint)
      position_scale_m: 20.0        # y_out
      input_clip: 3.0
      centre_spread: 0.7            # initial centres: seeded Latin hypercube over +-centre_spread
      initial_width: 0.7            # initial b_j (normalised units)
      min_width: 0.2                # b_j never falls below this
      # Jacobian xi = d(axis velocity over one tick)/d(velocity command), dimensionless.
      jacobian_max: 1.0
      jacobian_min: 0.0
      jacobian_sign_prior: true     # clip xi to [jacobian_min, jacobian_max]: position rises with u
      # Ablation (variant rfpid_const_jacobian): xi = constant_jacobian, the identifier bypassed.
      jacobian_source: identifier   # identifier | constant
      constant_jacobian: 0.1
      # Compensation bounds, order (kp, ki, kd). Gains used = clip(k0 + k1, 0, gain_max).
      k1_min: [-1.0, -0.2, -0.02]
      k1_max: [1.0, 0.2, 0.02]
      # The fuzzy output universes; the schedule raises each to the fuzzy scheduler's own maximum
      # (universe top x *_scale) when that is higher, so RFPID is never clipped where FPID is not.
      gain_max: [7.0, 1.0, 0.1]
      k1_leak_per_s: 0.5            # k1 decays toward 0 (the fuzzy gains) with this rate [1/s] (sigma-modification)
      # Leakage of the variants rfpid_sigma / rfpid_emod (0: the paper's update laws): sigma-modification
      # of the weights, e-modification (a leak rate proportional to the error) of k1 and of the weights.
      k1_emod_per_m_s: 0.0          # [1/(m s)]
      weight_leak_per_s: 0.0        # [1/s]
      weight_emod_per_m: 0.0        # [1/m]
      # Divergence: reset the identifier and fall back to k1 = 0 when the one-tick position
      # prediction error exceeds divergence_error_m for divergence_ticks consecutive ticks.
      divergence_error_m: 0.5
      divergence_ticks: 10
      seed: 0                       # seed of the initial centres

attitude_loop:
  ros__parameters:
    angle_kp: [10.0, 10.0, 3.0]         # eq. (15) K_Theta, roll/pitch/yaw [1/s]
    max_rate_radps: [3.5, 3.5, 2.0]
    rate_kp: [30.0, 30.0, 8.0]          # eq. (16) body-rate PID [1/s]
    rate_ki: [5.0, 5.0, 2.0]
    rate_kd: [0.3, 0.3, 0.0]
    rate_integral_limit_radps2: 20.0
    max_angular_accel_radps2: 200.0     # also bounds law se3's angular acceleration
    # --- Control law (rfpid_control/se3_control.py); not in the paper ---
    law: cascade                        # cascade (eq. 15-16) | se3 (Lee et al. 2010, eq. 16; fixed for a run)
    se3:                                # gains of law se3: Lee's k_R, k_Omega divided by the inertia
      kr_per_s2: [300.0, 300.0, 24.0]   # [1/s^2], = angle_kp * rate_kp of the cascade
      kw_per_s: [30.0, 30.0, 8.0]       # [1/s], = rate_kp
