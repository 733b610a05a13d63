# Tuned by `rfpid tune --controller se3_l1 --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller se3_l1 --budget 40 --force --config-dir config
  variant: se3_l1
  base: tuned/se3.yaml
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
    position_loop.l1.predictor_pole_per_s: [0.5, 50.0, log]
    position_loop.l1.cutoff_radps: [0.5, 50.0, log]
  best: {position_loop.l1.predictor_pole_per_s: 10.196494469965327, position_loop.l1.cutoff_radps: 7.7744433985969446}
  best_objective: 0.17697827484415385
  start_objective: 0.17727669224733789
  wall_s: 78.2
  code_version: rfpid 0.1.0 (e62fc2e-dirty)
  created_utc: '2026-12-25T00:25:14Z'
parameters:
  position_loop:
    se3.kx_per_s2: [27.2023794905358, 27.2023794905358, 29.85618268373033]
    se3.kv_per_s: [12.974306688096238, 12.974306688096238, 8.520957855424069]
    l1.predictor_pole_per_s: 10.196494469965327
    l1.cutoff_radps: 7.7744433985969446
