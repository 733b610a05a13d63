# Tuned by `rfpid tune --controller fpid_ff --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller fpid_ff --budget 60 --config-dir config
  variant: fpid_ff
  base: tuned/pid_ff.yaml
  routes: [train_circle, train_lissajous, train_steps]
  seeds: [1000, 1001]
  objective: mean over routes x seeds of rmse_m + 0.001 * control_effort_rms_radps
    + 1 * saturation_time_s / sim_duration_s; a failed flight costs 10
  budget_trials: 60
  optimiser: optuna 5.0.0 TPESampler(seed=0, multivariate=True); trial 0 = the starting
    values
  space:
    position_loop.fuzzy.e_range_m: [0.2, 5.0, log]
    position_loop.fuzzy.ec_range_mps: [0.2, 5.0, log]
    position_loop.fuzzy.kp_scale: [0.2, 3.0, log]
    position_loop.fuzzy.ki_scale: [0.0, 2.0]
    position_loop.fuzzy.kd_scale: [0.0, 3.0]
  best: {position_loop.fuzzy.e_range_m: 1.5993783676618296, position_loop.fuzzy.ec_range_mps: 0.8179950311152081,
    position_loop.fuzzy.kp_scale: 2.2378781034469917, position_loop.fuzzy.ki_scale: 1.9273255210020586,
    position_loop.fuzzy.kd_scale: 1.150324556477333}
  best_objective: 0.034138859759846645
  start_objective: 0.04400583343340613
  wall_s: 492.9
  code_version: rfpid 0.1.0 (a12abe9)
  created_utc: '2026-12-15T09:35:23Z'
parameters:
  position_loop:
    position_kp: [5.056528472148316, 5.056528472148316, 5.5825980000608]
    velocity_kp: [8.109349384832717, 8.109349384832717, 7.200969622590471]
    velocity_ki: [0.6228241868946884, 0.6228241868946884, 1.4098293832780746]
    velocity_kd: [0.05122042190155683, 0.05122042190155683, 6.70369712706168e-05]
    fuzzy.e_range_m: 1.5993783676618296
    fuzzy.ec_range_mps: 0.8179950311152081
    fuzzy.kp_scale: 2.2378781034469917
    fuzzy.ki_scale: 1.9273255210020586
    fuzzy.kd_scale: 1.150324556477333
