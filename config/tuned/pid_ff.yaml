# Tuned by `rfpid tune --controller pid_ff --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller pid_ff --budget 40 --force --config-dir config
  variant: pid_ff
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
  best: {position_loop.position_kp.xy: 1.997226354094819, position_loop.position_kp.z: 3.1670048887055695,
    position_loop.velocity_kp.xy: 10.266430612465639, position_loop.velocity_kp.z: 13.074003188910226,
    position_loop.velocity_ki.xy: 0.5075838683507979, position_loop.velocity_ki.z: 0.07528766726443162,
    position_loop.velocity_kd.xy: 0.07541083288405188, position_loop.velocity_kd.z: 0.0016394388365197174}
  best_objective: 0.17767298156623265
  start_objective: 0.18475619219496675
  wall_s: 119.6
  code_version: rfpid 0.1.0 (0043714-dirty)
  created_utc: '2026-12-25T00:13:44Z'
parameters:
  position_loop:
    position_kp: [1.997226354094819, 1.997226354094819, 3.1670048887055695]
    velocity_kp: [10.266430612465639, 10.266430612465639, 13.074003188910226]
    velocity_ki: [0.5075838683507979, 0.5075838683507979, 0.07528766726443162]
    velocity_kd: [0.07541083288405188, 0.07541083288405188, 0.0016394388365197174]
