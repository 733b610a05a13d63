# Tuned by `rfpid tune --controller rfpid_const_jacobian --budget 60 --config-dir config` on the training routes train_circle, train_lissajous, train_steps (never a test route).
# Written by rfpid_experiments/tuning.py; `rfpid compare` uses it for this variant.
provenance:
  command: rfpid tune --controller rfpid_const_jacobian --budget 60 --config-dir config
  variant: rfpid_const_jacobian
  base: tuned/fpid.yaml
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
  best: {position_loop.rbf.eta_p: 20.863282955593323, position_loop.rbf.eta_i: 0.11058376849330245,
    position_loop.rbf.eta_d: 4.661880857854919, position_loop.rbf.k1_max.x: 2.7959946426615714,
    position_loop.rbf.k1_min.x: -2.8569753483964777, position_loop.rbf.constant_jacobian: 0.04253444287867664}
  best_objective: 0.27475511888304216
  start_objective: 0.37358103906626855
  wall_s: 530.4
  code_version: rfpid 0.1.0 (a12abe9)
  created_utc: '2026-12-15T09:21:26Z'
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
    rbf.eta_p: 20.863282955593323
    rbf.eta_i: 0.11058376849330245
    rbf.eta_d: 4.661880857854919
    rbf.k1_max: [2.7959946426615714, 0.2, 0.02]
    rbf.k1_min: [-2.8569753483964777, -0.2, -0.02]
    rbf.constant_jacobian: 0.04253444287867664
