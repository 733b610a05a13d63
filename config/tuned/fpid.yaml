# Tuned by `rfpid tune --controller fpid --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller fpid --budget 60 --config-dir config
  variant: fpid
  base: tuned/pid.yaml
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
  best: {position_loop.fuzzy.e_range_m: 2.3138963588361543, position_loop.fuzzy.ec_range_mps: 3.0369940203693275,
    position_loop.fuzzy.kp_scale: 2.987902176403841, position_loop.fuzzy.ki_scale: 0.22450761553483622,
    position_loop.fuzzy.kd_scale: 0.3901650581499196}
  best_objective: 0.2971485579149095
  start_objective: 0.6533982365575587
  wall_s: 297.8
  code_version: rfpid 0.1.0 (958c495-dirty)
  created_utc: '2026-12-15T09:00:54Z'
parameters:
  position_loop:
    position_kp: [6.07147778510363, 6.07147778510363, 5.097751581991865]
    velocity_kp: [3.791600417042741, 3.791600417042741, 9.572265632168493]
    velocity_ki: [2.4939495409568, 2.4939495409568, 3.0380927107086086]
    velocity_kd: [0.10827994677913645, 0.10827994677913645, 0.1626259479843655]
    fuzzy.e_range_m: 2.3138963588361543
    fuzzy.ec_range_mps: 3.0369940203693275
    fuzzy.kp_scale: 2.987902176403841
    fuzzy.ki_scale: 0.22450761553483622
    fuzzy.kd_scale: 0.3901650581499196
