# Tuned by `rfpid tune --controller rfpid_emod_ff --budget 40 --force --config-dir config` on the training routes train_circle, train_corners, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_emod_ff --budget 40 --force --config-dir
    config
  variant: rfpid_emod_ff
  base: tuned/rfpid_ff.yaml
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
  best: {position_loop.rbf.k1_emod_per_m_s: 1.983687679121248, position_loop.rbf.weight_emod_per_m: 0.020061979790041342}
  best_objective: 0.17997485438254132
  start_objective: 0.18192868532075165
  wall_s: 76.0
  code_version: rfpid 0.1.0 (d082185-dirty)
  created_utc: '2026-12-25T00:35:52Z'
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
    rbf.eta_p: 145.09754414311953
    rbf.eta_i: 41.66986363957709
    rbf.eta_d: 2.178519993870351
    rbf.k1_max: [0.3282125411245674, 0.2, 0.02]
    rbf.k1_min: [-2.102042416248044, -0.2, -0.02]
    rbf.learning_rate: 0.012963879384040604
    rbf.k1_emod_per_m_s: 1.983687679121248
    rbf.weight_emod_per_m: 0.020061979790041342
