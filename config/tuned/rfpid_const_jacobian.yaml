# Tuned by `rfpid tune --controller rfpid_const_jacobian --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_const_jacobian --budget 40 --force --config-dir
    config
  variant: rfpid_const_jacobian
  base: tuned/fpid.yaml
  routes: [train_circle, train_corners, train_lissajous, train_steps]
  seeds: [1000, 1001]
  objective: mean over routes x seeds of rmse_m + 0.001 * control_effort_rms_radps
    + 1 * saturation_time_s / sim_duration_s; a failed flight costs 10; plus 10 x
    the fraction of train_corners x seeds flights that fail with the limits raised
    (max_speed_xy_mps 16, max_speed_z_mps 12, max_accel_xy_mps2 15, max_accel_z_mps2
    15, max_tilt_rad 0.9)
  budget_trials: 40
  optimiser: optuna 5.0.0 TPESampler(seed=0, multivariate=True); trial 0 = the starting
    values
  space:
    position_loop.rbf.eta_p: [0.5, 200.0, log]
    position_loop.rbf.eta_i: [0.1, 50.0, log]
    position_loop.rbf.eta_d: [0.1, 50.0, log]
    position_loop.rbf.k1_max.x: [0.05, 3.0, log]
    position_loop.rbf.k1_min.x: [-3.0, 0.0]
    position_loop.rbf.constant_jacobian: [0.01, 1.0, log]
  best: {position_loop.rbf.eta_p: 41.56488078395487, position_loop.rbf.eta_i: 13.433908392890972,
    position_loop.rbf.eta_d: 41.826163625818985, position_loop.rbf.k1_max.x: 0.27696252291050333,
    position_loop.rbf.k1_min.x: -2.335179131126388, position_loop.rbf.constant_jacobian: 0.09333111620080427}
  best_objective: 0.43236311568903196
  start_objective: 10.440162655232134
  wall_s: 64.5
  code_version: rfpid 0.1.0 (d082185-dirty)
  created_utc: '2026-12-25T00:29:45Z'
parameters:
  position_loop:
    position_kp: [4.7359070641672645, 4.7359070641672645, 2.7051025728597797]
    velocity_kp: [4.115043536276117, 4.115043536276117, 7.188382972830731]
    velocity_ki: [2.347315035692041, 2.347315035692041, 1.7825756090916056]
    velocity_kd: [0.13408707326705002, 0.13408707326705002, 0.015240871964802408]
    fuzzy.e_range_m: 2.321085727191588
    fuzzy.ec_range_mps: 1.9012972549904035
    fuzzy.kp_scale: 2.7558941713333103
    fuzzy.ki_scale: 1.4387322572881454
    fuzzy.kd_scale: 2.2327347395529435
    rbf.eta_p: 41.56488078395487
    rbf.eta_i: 13.433908392890972
    rbf.eta_d: 41.826163625818985
    rbf.k1_max: [0.27696252291050333, 0.2, 0.02]
    rbf.k1_min: [-2.335179131126388, -0.2, -0.02]
    rbf.constant_jacobian: 0.09333111620080427
