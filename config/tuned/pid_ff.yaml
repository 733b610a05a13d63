# Tuned by `rfpid tune --controller pid_ff --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller pid_ff --budget 60 --config-dir config
  variant: pid_ff
  base: null
  routes: [train_circle, train_lissajous, train_steps]
  seeds: [1000, 1001]
  objective: mean over routes x seeds of rmse_m + 0.001 * control_effort_rms_radps
    + 1 * saturation_time_s / sim_duration_s; a failed flight costs 10
  budget_trials: 60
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
  best: {position_loop.position_kp.xy: 5.056528472148316, position_loop.position_kp.z: 5.5825980000608,
    position_loop.velocity_kp.xy: 8.109349384832717, position_loop.velocity_kp.z: 7.200969622590471,
    position_loop.velocity_ki.xy: 0.6228241868946884, position_loop.velocity_ki.z: 1.4098293832780746,
    position_loop.velocity_kd.xy: 0.05122042190155683, position_loop.velocity_kd.z: 6.70369712706168e-05}
  best_objective: 0.03456309409969314
  start_objective: 0.04039361978573827
  wall_s: 341.8
  code_version: rfpid 0.1.0 (a12abe9)
  created_utc: '2026-12-15T09:27:10Z'
parameters:
  position_loop:
    position_kp: [5.056528472148316, 5.056528472148316, 5.5825980000608]
    velocity_kp: [8.109349384832717, 8.109349384832717, 7.200969622590471]
    velocity_ki: [0.6228241868946884, 0.6228241868946884, 1.4098293832780746]
    velocity_kd: [0.05122042190155683, 0.05122042190155683, 6.70369712706168e-05]
