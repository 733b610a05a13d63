# Tuned by `rfpid tune --controller fpid_ff --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller fpid_ff --budget 40 --force --config-dir config
  variant: fpid_ff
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
    position_loop.fuzzy.e_range_m: [0.2, 5.0, log]
    position_loop.fuzzy.ec_range_mps: [0.2, 5.0, log]
    position_loop.fuzzy.kp_scale: [0.2, 3.0, log]
    position_loop.fuzzy.ki_scale: [0.0, 2.0]
    position_loop.fuzzy.kd_scale: [0.0, 3.0]
  best: {position_loop.fuzzy.e_range_m: 0.5027871534261705, position_loop.fuzzy.ec_range_mps: 0.42008770785325755,
    position_loop.fuzzy.kp_scale: 0.7756210207261025, position_loop.fuzzy.ki_scale: 0.13800269153036926,
    position_loop.fuzzy.kd_scale: 2.551282508057257}
  best_objective: 0.18047911667417882
  start_objective: 0.19180880234365638
  wall_s: 103.0
  code_version: rfpid 0.1.0 (df0c7d3-dirty)
  created_utc: '2026-12-25T00:22:29Z'
parameters:
  position_loop:
    position_kp: [1.997226354094819, 1.997226354094819, 3.1670048887055695]
    velocity_kp: [10.266430612465639, 10.266430612465639, 13.074003188910226]
    velocity_ki: [0.5075838683507979, 0.5075838683507979, 0.07528766726443162]
    velocity_kd: [0.07541083288405188, 0.07541083288405188, 0.0016394388365197174]
    fuzzy.e_range_m: 0.5027871534261705
    fuzzy.ec_range_mps: 0.42008770785325755
    fuzzy.kp_scale: 0.7756210207261025
    fuzzy.ki_scale: 0.13800269153036926
    fuzzy.kd_scale: 2.551282508057257
