# Tuned by `rfpid tune --controller rfpid_const_jacobian_ff --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_const_jacobian_ff --budget 40 --force --config-dir
    config
  variant: rfpid_const_jacobian_ff
  base: tuned/fpid_ff.yaml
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
  best: {position_loop.rbf.eta_p: 188.33825008130006, position_loop.rbf.eta_i: 25.28942236628657,
    position_loop.rbf.eta_d: 0.22029682648708362, position_loop.rbf.k1_max.x: 0.09941811917705792,
    position_loop.rbf.k1_min.x: -1.9534542967704556, position_loop.rbf.constant_jacobian: 0.8978708803385277}
  best_objective: 0.1798629894310238
  start_objective: 0.18897271297536727
  wall_s: 68.9
  code_version: rfpid 0.1.0 (d082185-dirty)
  created_utc: '2026-12-25T00:30:56Z'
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
    rbf.eta_p: 188.33825008130006
    rbf.eta_i: 25.28942236628657
    rbf.eta_d: 0.22029682648708362
    rbf.k1_max: [0.09941811917705792, 0.2, 0.02]
    rbf.k1_min: [-1.9534542967704556, -0.2, -0.02]
    rbf.constant_jacobian: 0.8978708803385277
