# Tuned by `rfpid tune --controller pid --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller pid --budget 40 --force --config-dir config
  variant: pid
  base: null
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
    position_loop.position_kp.xy: [0.5, 10.0, log]
    position_loop.position_kp.z: [0.5, 10.0, log]
    position_loop.velocity_kp.xy: [1.0, 20.0, log]
    position_loop.velocity_kp.z: [1.0, 20.0, log]
    position_loop.velocity_ki.xy: [0.0, 5.0]
    position_loop.velocity_ki.z: [0.0, 5.0]
    position_loop.velocity_kd.xy: [0.0, 0.5]
    position_loop.velocity_kd.z: [0.0, 0.5]
  best: {position_loop.position_kp.xy: 4.7359070641672645, position_loop.position_kp.z: 2.7051025728597797,
    position_loop.velocity_kp.xy: 4.115043536276117, position_loop.velocity_kp.z: 7.188382972830731,
    position_loop.velocity_ki.xy: 2.347315035692041, position_loop.velocity_ki.z: 1.7825756090916056,
    position_loop.velocity_kd.xy: 0.13408707326705002, position_loop.velocity_kd.z: 0.015240871964802408}
  best_objective: 0.7220452497236373
  start_objective: 0.9394182704659862
  wall_s: 83.3
  code_version: rfpid 0.1.0 (0043714-dirty)
  created_utc: '2026-12-25T00:11:40Z'
parameters:
  position_loop:
    position_kp: [4.7359070641672645, 4.7359070641672645, 2.7051025728597797]
    velocity_kp: [4.115043536276117, 4.115043536276117, 7.188382972830731]
    velocity_ki: [2.347315035692041, 2.347315035692041, 1.7825756090916056]
    velocity_kd: [0.13408707326705002, 0.13408707326705002, 0.015240871964802408]
