# Mamdani rule base of the fuzzy gain scheduler (FPID), paper §III, eq. (17)-(18).
# Read by rfpid_control.fuzzy_scheduler.load_rule_base(); every key is checked
# (unknown set, point outside its universe, unordered points, missing or
# duplicate rule -> ConfigError naming this file and the key).
#
# Inputs are on the fuzzy universe: e = position error, ec = its rate, both
# mapped from metres and m/s by the scaling factors of eq. (18)
# (e_range_m, ec_range_mps; values outside saturate at the universe edge).
# Outputs are the position-loop PID gains kp0 [1/s], ki0 [1/s^2], kd0 [-]
# (times kp_scale, ki_scale, kd_scale; 1.0 by default). The position PID turns
# a position error (m) into a velocity setpoint (m/s).
#
# A set is a triangle [a, b, c] or a trapezoid [a, b, c, d], a <= b <= c <= d,
# inside its universe. The sets of each variable are listed in order.
# The paper's Table 1 is an image we do not have; the table below is ours,
# designed from the heuristics of §III.B (see each rule's comment).

universes:
  e:   [-5.0, 5.0]
  ec:  [-5.0, 5.0]
  kp0: [0.0, 7.0]
  ki0: [0.0, 1.0]
  kd0: [0.0, 0.1]

sets:
  # e: seven sets. Triangles 1.5 apart; the end sets are shoulders flat from
  # |e| = 4.5 to the edge, so a saturated input is fully "big".
  e:
    NB: [-5.0, -5.0, -4.5, -3.0]
    NM: [-4.5, -3.0, -1.5]
    NS: [-3.0, -1.5, 0.0]
    Z:  [-1.5, 0.0, 1.5]
    PS: [0.0, 1.5, 3.0]
    PM: [1.5, 3.0, 4.5]
    PB: [3.0, 4.5, 5.0, 5.0]
  # ec: three sets, shoulders flat from |ec| = 2.5 to the edge.
  ec:
    N: [-5.0, -5.0, -2.5, 0.0]
    Z: [-2.5, 0.0, 2.5]
    P: [0.0, 2.5, 5.0, 5.0]
  # Outputs: seven sets, peaks evenly spaced h = range/6 apart. The end sets
  # ss, bb are shoulders half as wide as a triangle's side (flat for h/4,
  # zero at h/2), so a fully fired end rule defuzzifies to 0.194 h = 3.24 %
  # of the range from the end (a full-width half triangle would stop at 5.6 %).
  kp0:                                   # h = 7/6
    ss: [0.0, 0.0, 0.291667, 0.583333]
    s:  [0.0, 1.166667, 2.333333]
    ms: [1.166667, 2.333333, 3.5]
    m:  [2.333333, 3.5, 4.666667]
    mb: [3.5, 4.666667, 5.833333]
    b:  [4.666667, 5.833333, 7.0]
    bb: [6.416667, 6.708333, 7.0, 7.0]
  ki0:                                   # h = 1/6
    ss: [0.0, 0.0, 0.041667, 0.083333]
    s:  [0.0, 0.166667, 0.333333]
    ms: [0.166667, 0.333333, 0.5]
    m:  [0.333333, 0.5, 0.666667]
    mb: [0.5, 0.666667, 0.833333]
    b:  [0.666667, 0.833333, 1.0]
    bb: [0.916667, 0.958333, 1.0, 1.0]
  kd0:                                   # h = 1/60
    ss: [0.0, 0.0, 0.0041667, 0.0083333]
    s:  [0.0, 0.0166667, 0.0333333]
    ms: [0.0166667, 0.0333333, 0.05]
    m:  [0.0333333, 0.05, 0.0666667]
    mb: [0.05, 0.0666667, 0.0833333]
    b:  [0.0666667, 0.0833333, 0.1]
    bb: [0.0916667, 0.0958333, 0.1, 0.1]

# 21 rules, one per (e, ec) pair; the order here is the order of
# FuzzyGainScheduler.rule_activations. The table is symmetric under
# (e, ec) -> (-e, -ec): the mirrored situation gets the same gains.
# "Growing" = e and ec of the same sign (error getting larger), "shrinking" =
# opposite signs (error closing). kp0 never goes below s: kp0 = 0 would open
# the position loop. kd0 is m wherever ec is Z (§III.B: kd0 unchanged).
rules:
  # --- e negative big: mirror of PB
  - {e: NB, ec: N, kp0: bb, ki0: ss, kd0: ss}  # big and growing: push hardest; no I (windup), no D (kick)
  - {e: NB, ec: Z, kp0: b,  ki0: m,  kd0: m}   # big steady error: kp, ki up; ki only m at big |e| (windup)
  - {e: NB, ec: P, kp0: m,  ki0: ss, kd0: bb}  # big but closing fast: ease kp, no I, full D to brake
  # --- e negative medium: mirror of PM
  - {e: NM, ec: N, kp0: b,  ki0: s,  kd0: s}   # growing: kp large, ki and kd small
  - {e: NM, ec: Z, kp0: mb, ki0: b,  kd0: m}   # steady error: kp and ki large, kd unchanged
  - {e: NM, ec: P, kp0: ms, ki0: s,  kd0: b}   # closing: micro-adjust, less kp and ki, more D
  # --- e negative small: mirror of PS
  - {e: NS, ec: N, kp0: m,  ki0: ms, kd0: m}   # small error starting to grow: medium, unchanged
  - {e: NS, ec: Z, kp0: m,  ki0: bb, kd0: m}   # small steady offset: full integral to remove it
  - {e: NS, ec: P, kp0: s,  ki0: s,  kd0: mb}  # about to reach zero: soft kp and ki, a bit more D
  # --- e zero: same gains for either sign of ec
  - {e: Z,  ec: N, kp0: ms, ki0: s,  kd0: m}   # on target but drifting: moderate kp, little I
  - {e: Z,  ec: Z, kp0: ms, ki0: ms, kd0: m}   # on target and still: moderate gains, low noise
  - {e: Z,  ec: P, kp0: ms, ki0: s,  kd0: m}   # on target but drifting: moderate kp, little I
  # --- e positive small
  - {e: PS, ec: N, kp0: s,  ki0: s,  kd0: mb}  # about to reach zero: soft kp and ki, a bit more D
  - {e: PS, ec: Z, kp0: m,  ki0: bb, kd0: m}   # small steady offset: full integral to remove it
  - {e: PS, ec: P, kp0: m,  ki0: ms, kd0: m}   # small error starting to grow: medium, unchanged
  # --- e positive medium
  - {e: PM, ec: N, kp0: ms, ki0: s,  kd0: b}   # closing: micro-adjust, less kp and ki, more D
  - {e: PM, ec: Z, kp0: mb, ki0: b,  kd0: m}   # steady error: kp and ki large, kd unchanged
  - {e: PM, ec: P, kp0: b,  ki0: s,  kd0: s}   # growing: kp large, ki and kd small
  # --- e positive big
  - {e: PB, ec: N, kp0: m,  ki0: ss, kd0: bb}  # big but closing fast: ease kp, no I, full D to brake
  - {e: PB, ec: Z, kp0: b,  ki0: m,  kd0: m}   # big steady error: kp, ki up; ki only m at big |e| (windup)
  - {e: PB, ec: P, kp0: bb, ki0: ss, kd0: ss}  # big and growing: push hardest; no I (windup), no D (kick)
