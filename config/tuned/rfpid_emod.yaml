# Tuned by `rfpid tune --controller rfpid_emod --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_emod --budget 40 --force --config-dir config
  variant: rfpid_emod
  base: tuned/rfpid.yaml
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
    position_loop.rbf.k1_emod_per_m_s: [0.01, 50.0, log]
    position_loop.rbf.weight_emod_per_m: [0.01, 50.0, log]
  best: {position_loop.rbf.k1_emod_per_m_s: 0.01, position_loop.rbf.weight_emod_per_m: 0.01}
  best_objective: 0.43463925229336664
  start_objective: 0.43463925229336664
  wall_s: 73.5
  code_version: rfpid 0.1.0 (d082185-dirty)
  created_utc: '2026-12-25T00:33:22Z'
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
    rbf.eta_p: 100.7835555260125
    rbf.eta_i: 16.366340012311028
    rbf.eta_d: 1.5488879904001853
    rbf.k1_max: [0.06358467511057575, 0.2, 0.02]
    rbf.k1_min: [-2.067224347447415, -0.2, -0.02]
    rbf.learning_rate: 0.8637957010667278
    rbf.k1_emod_per_m_s: 0.01
    rbf.weight_emod_per_m: 0.01
