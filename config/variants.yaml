# Controller variants: what `rfpid run/launch/compare/tune --controller NAME` flies. Each is one of
# the paper's three controllers (pid: fixed gains; fpid: fuzzy-scheduled gains, §III; rfpid: fuzzy
# + RBF compensation, §IV) plus parameter overrides per node, so that an ablation is an entry
# here, never a code path (rfpid_experiments/variants.py reads this file; keys are checked).
#
#   controller: pid | fpid | rfpid (the gain source; law: se3 in the overrides flies SE(3) instead of the cascade)
#   overrides:  {node: {parameter: value}}  applied on top of controller.yaml & co.
#   tuned:      config/tuned/<tuned>.yaml (written by `rfpid tune`) is applied last; absent file:
#               the variant flies the values of controller.yaml, and reports say "untuned"
#   tune:       the tuning protocol of `rfpid tune --controller NAME`:
#     base:     a variant whose tuned file the search starts from (its values are kept fixed)
#     space:    parameter → [low, high] or [low, high, log]; a vector parameter takes a mapping of
#               element groups (xy / z for axes x, y, z; p / i / d for gain triples kp, ki, kd)
#
# The paper's structure (no feed-forward) is the default; the *_ff variants add velocity and
# acceleration feed-forward of the reference (PX4's cascade), each tuned by the same protocol.

pid:
  controller: pid
  tuned: pid
  tune:
    base: null
    space: &pid_space
      position_loop.position_kp: {xy: [0.5, 10.0, log], z: [0.5, 10.0, log]}
      position_loop.velocity_kp: {xy: [1.0, 20.0, log], z: [1.0, 20.0, log]}
      position_loop.velocity_ki: {xy: [0.0, 5.0], z: [0.0, 5.0]}
      position_loop.velocity_kd: {xy: [0.0, 0.5], z: [0.0, 0.5]}

fpid:
  controller: fpid
  tuned: fpid
  tune:
    base: pid
    space: &fpid_space                 # eq. (18): input ranges and output scaling
      position_loop.fuzzy.e_range_m: [0.2, 5.0, log]
      position_loop.fuzzy.ec_range_mps: [0.2, 5.0, log]
      position_loop.fuzzy.kp_scale: [0.2, 3.0, log]
      position_loop.fuzzy.ki_scale: [0.0, 2.0]
      position_loop.fuzzy.kd_scale: [0.0, 3.0]

rfpid:
  controller: rfpid
  tuned: rfpid
  tune:
    base: fpid
    space: &rfpid_space                # eq. (22)-(27): learning rates, k1 bounds, identifier rate
      position_loop.rbf.eta_p: [0.5, 200.0, log]
      position_loop.rbf.eta_i: [0.1, 50.0, log]
      position_loop.rbf.eta_d: [0.1, 50.0, log]
      position_loop.rbf.k1_max: {p: [0.05, 3.0, log]}
      position_loop.rbf.k1_min: {p: [-3.0, 0.0]}
      position_loop.rbf.learning_rate: [0.01, 1.0, log]

rfpid_const_jacobian:                  # the identifier bypassed: xi is a tuned constant
  controller: rfpid
  tuned: rfpid_const_jacobian
  overrides:
    position_loop: {rbf.jacobian_source: constant}
  tune:
    base: fpid
    space: &const_space
      position_loop.rbf.eta_p: [0.5, 200.0, log]
      position_loop.rbf.eta_i: [0.1, 50.0, log]
      position_loop.rbf.eta_d: [0.1, 50.0, log]
      position_loop.rbf.k1_max: {p: [0.05, 3.0, log]}
      position_loop.rbf.k1_min: {p: [-3.0, 0.0]}
      position_loop.rbf.constant_jacobian: [0.01, 1.0, log]

rfpid_no_adaptation:                   # RFPID's tuned values with the RBF compensation frozen at 0
  controller: rfpid
  tuned: rfpid
  overrides:
    position_loop: {adaptation_enabled: false}

pid_ff:
  controller: pid
  tuned: pid_ff
  overrides: &ff
    position_loop: {velocity_feedforward: true, acceleration_feedforward: true}
  tune: {base: null, space: *pid_space}

fpid_ff:
  controller: fpid
  tuned: fpid_ff
  overrides: *ff
  tune: {base: pid_ff, space: *fpid_space}

rfpid_ff:
  controller: rfpid
  tuned: rfpid_ff
  overrides: *ff
  tune: {base: fpid_ff, space: *rfpid_space}

rfpid_const_jacobian_ff:
  controller: rfpid
  tuned: rfpid_const_jacobian_ff
  overrides:
    position_loop: {velocity_feedforward: true, acceleration_feedforward: true, rbf.jacobian_source: constant}
  tune: {base: fpid_ff, space: *const_space}

rfpid_no_adaptation_ff:
  controller: rfpid
  tuned: rfpid_ff
  overrides:
    position_loop: {velocity_feedforward: true, acceleration_feedforward: true, adaptation_enabled: false}

# SE(3) geometric tracking control (Lee, Leok, McClamroch 2010; rfpid_control/se3_control.py): the
# baseline a control engineer would fly instead of a cascade. Reference velocity and acceleration
# are always fed forward; the attitude gains stay matched to the cascade's (as the cascade's own
# attitude gains are not searched), the position gains are tuned by the same protocol and budget.
se3:
  controller: pid
  tuned: se3
  overrides:
    position_loop: {law: se3}
    attitude_loop: {law: se3}
  tune:
    base: null
    space:
      position_loop.se3.kx_per_s2: {xy: [2.0, 200.0, log], z: [2.0, 200.0, log]}
      position_loop.se3.kv_per_s: {xy: [1.0, 40.0, log], z: [1.0, 40.0, log]}

# The adaptive laws the field flies (docs/architecture.md, "Adaptive baselines"): INDI in both
# loops (Smeur et al. 2016; Tal and Karaman 2021, on SE(3)'s PD + feed-forward), tuned from scratch
# on SE(3)'s position gains; L1 adaptive augmentation (Wu et al. 2023) of the tuned PID + ff and of
# the tuned SE(3), its two parameters tuned on top of them, as FPID is tuned on top of PID.
indi:
  controller: pid
  tuned: indi
  overrides:
    position_loop: {law: indi}
    attitude_loop: {law: indi}
  tune:
    base: null
    space: &se3_space
      position_loop.se3.kx_per_s2: {xy: [2.0, 200.0, log], z: [2.0, 200.0, log]}
      position_loop.se3.kv_per_s: {xy: [1.0, 40.0, log], z: [1.0, 40.0, log]}

pid_ff_l1:
  controller: pid
  tuned: pid_ff_l1
  overrides:
    position_loop: {law: l1, l1.base_law: cascade, velocity_feedforward: true, acceleration_feedforward: true}
  tune:
    base: pid_ff
    space: &l1_space
      position_loop.l1.predictor_pole_per_s: [0.5, 50.0, log]
      position_loop.l1.cutoff_radps: [0.5, 50.0, log]

se3_l1:
  controller: pid
  tuned: se3_l1
  overrides:
    position_loop: {law: l1, l1.base_law: se3}
    attitude_loop: {law: se3}
  tune: {base: se3, space: *l1_space}

# RFPID with leakage (rbf_compensator.py docstring): sigma-modification (a constant leak of the
# weights and of k1) and e-modification (a leak proportional to the error that drives each update,
# k1's own constant leak off), the leak rates tuned on top of RFPID's tuned values.
rfpid_sigma:
  controller: rfpid
  tuned: rfpid_sigma
  tune:
    base: rfpid
    space: &sigma_space
      position_loop.rbf.k1_leak_per_s: [0.01, 10.0, log]
      position_loop.rbf.weight_leak_per_s: [0.01, 10.0, log]

rfpid_emod:
  controller: rfpid
  tuned: rfpid_emod
  overrides:
    position_loop: {rbf.k1_leak_per_s: 0.0}
  tune:
    base: rfpid
    space: &emod_space
      position_loop.rbf.k1_emod_per_m_s: [0.01, 50.0, log]
      position_loop.rbf.weight_emod_per_m: [0.01, 50.0, log]

rfpid_sigma_ff:
  controller: rfpid
  tuned: rfpid_sigma_ff
  overrides: *ff
  tune: {base: rfpid_ff, space: *sigma_space}

rfpid_emod_ff:
  controller: rfpid
  tuned: rfpid_emod_ff
  overrides:
    position_loop: {velocity_feedforward: true, acceleration_feedforward: true, rbf.k1_leak_per_s: 0.0}
  tune: {base: rfpid_ff, space: *emod_space}
