# Tuned by `rfpid tune --controller pid --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller pid --budget 60 --config-dir config
  variant: pid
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
  best: {position_loop.position_kp.xy: 6.07147778510363, position_loop.position_kp.z: 5.097751581991865,
    position_loop.velocity_kp.xy: 3.791600417042741, position_loop.velocity_kp.z: 9.572265632168493,
    position_loop.velocity_ki.xy: 2.4939495409568, position_loop.velocity_ki.z: 3.0380927107086086,
    position_loop.velocity_kd.xy: 0.10827994677913645, position_loop.velocity_kd.z: 0.1626259479843655}
  best_objective: 0.4084010585902822
  start_objective: 0.8155984221389838
  wall_s: 259.5
  code_version: rfpid 0.1.0 (958c495-dirty)
  created_utc: '2026-12-15T08:55:54Z'
parameters:
  position_loop:
    position_kp: [6.07147778510363, 6.07147778510363, 5.097751581991865]
    velocity_kp: [3.791600417042741, 3.791600417042741, 9.572265632168493]
    velocity_ki: [2.4939495409568, 2.4939495409568, 3.0380927107086086]
    velocity_kd: [0.10827994677913645, 0.10827994677913645, 0.1626259479843655]
