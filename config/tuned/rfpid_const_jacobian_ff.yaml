# Tuned by `rfpid tune --controller rfpid_const_jacobian_ff --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_const_jacobian_ff --budget 60 --config-dir config
  variant: rfpid_const_jacobian_ff
  base: tuned/fpid_ff.yaml
  routes: [train_circle, train_lissajous, train_steps]
  seeds: [1000, 1001]
  objective: mean over routes x seeds of rmse_m + 0.001 * control_effort_rms_radps
    + 1 * saturation_time_s / sim_duration_s; a failed flight costs 10
  budget_trials: 60
  optimiser: optuna 5.0.0 TPESampler(seed=0, multivariate=True); trial 0 = the starting
    values
  space:
    position_loop.rbf.eta_p: [0.5, 200.0, log]
    position_loop.rbf.eta_i: [0.1, 50.0, log]
    position_loop.rbf.eta_d: [0.1, 50.0, log]
    position_loop.rbf.k1_max.x: [0.05, 3.0, log]
    position_loop.rbf.k1_min.x: [-3.0, 0.0]
    position_loop.rbf.constant_jacobian: [0.01, 1.0, log]
  best: {position_loop.rbf.eta_p: 179.0854163679372, position_loop.rbf.eta_i: 25.94855216040607,
    position_loop.rbf.eta_d: 0.8294998379804676, position_loop.rbf.k1_max.x: 1.1445713942896842,
    position_loop.rbf.k1_min.x: -2.4644424761316555, position_loop.rbf.constant_jacobian: 0.8720296122032586}
  best_objective: 0.03383275488433194
  start_objective: 0.03413283407404558
  wall_s: 584.8
  code_version: rfpid 0.1.0 (a12abe9)
  created_utc: '2026-12-15T09:57:47Z'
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
    rbf.eta_p: 179.0854163679372
    rbf.eta_i: 25.94855216040607
    rbf.eta_d: 0.8294998379804676
    rbf.k1_max: [1.1445713942896842, 0.2, 0.02]
    rbf.k1_min: [-2.4644424761316555, -0.2, -0.02]
    rbf.constant_jacobian: 0.8720296122032586
