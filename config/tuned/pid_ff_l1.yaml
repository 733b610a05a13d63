# Tuned by `rfpid tune --controller pid_ff_l1 --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller pid_ff_l1 --budget 40 --force --config-dir config
  variant: pid_ff_l1
  base: tuned/pid_ff.yaml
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
  best: {position_loop.l1.predictor_pole_per_s: 12.458455623130464, position_loop.l1.cutoff_radps: 6.347462412869281}
  best_objective: 0.17102634039647255
  start_objective: 0.17166121327662165
  wall_s: 82.5
  code_version: rfpid 0.1.0 (df0c7d3-dirty)
  created_utc: '2026-12-25T00:23:53Z'
parameters:
  position_loop:
    position_kp: [1.997226354094819, 1.997226354094819, 3.1670048887055695]
    velocity_kp: [10.266430612465639, 10.266430612465639, 13.074003188910226]
    velocity_ki: [0.5075838683507979, 0.5075838683507979, 0.07528766726443162]
    velocity_kd: [0.07541083288405188, 0.07541083288405188, 0.0016394388365197174]
    l1.predictor_pole_per_s: 12.458455623130464
    l1.cutoff_radps: 6.347462412869281
