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
  # Compensation bounds, order (kp, ki, kd). Gains used = clip(k0 + k1, 0, gain_max).
  k1_min: [-1.0, -0.5, -0.5]
  k1_max: [1.0, 0.5, 0.5]
  gain_max: [5.0, 2.0, 2.0]
  k1_leak_per_s: 0.5            # k1 decays toward 0 (the fuzzy gains) with this rate [1/s]
  # Divergence: reset the identifier and fall back to k1 = 0 when the one-tick position
  # prediction error exceeds divergence_error_m for divergence_ticks consecutive ticks.
  divergence_error_m: 0.5
  divergence_ticks: 10
  seed: 0                       # seed of the initial centres
