"""gain_schedule: PID / FPID / RFPID behind one GainSchedule callable (§III, §IV, Fig. 3, Fig. 7).

Every expectation is written out here, by hand, from the shipped files of the untuned
configuration (config/controller.yaml, config/fuzzy_rules.yaml) and the module docstrings:

- the fuzzy gains at an input that fires exactly one rule with strength 1 are the centroids
  of that rule's consequent sets times the *_scale factors (eq. 17); a symmetric triangle's
  centroid is its peak. With the shipped sets (fuzzy_rules.yaml), e universe [−5, 5] and
  e_range_m = 2 (eq. 18: fuzzy e = 2.5·e):
    e = 0,   ec = 0: rule (Z, Z)  → kp0 ms (peak 2.333333), ki0 ms (peak 0.333333), kd0 m (peak 0.05)
    e = 0.6, ec = 0: rule (PS, Z) → kp0 m (peak 3.5), ki0 bb, kd0 m (peak 0.05)
    e = 1.2, ec = 0: rule (PM, Z) → kp0 mb (peak 4.666667), ki0 b (peak 0.833333), kd0 m (peak 0.05)
  bb = [0.916667, 0.958333, 1, 1]: a rising side (area 0.0208333, centroid 0.944444) and a
  flat top (area 0.0416667, centroid 0.979167) → centroid 0.967593.
  The centroid is taken on a 481-point grid: within 1e-4 of each output range.
- the RBF seeds are numpy SeedSequence children of (rbf.seed, run seed), spawn key
  (CONTROLLER_INIT = 2, loop index, axis) (rfpid_common/seed_streams.py docstring).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles.gain_schedule_reference import ReferenceChannelSchedule

from rfpid_common.config_files import load_parameter_file
from rfpid_common.parameter_spec import ConfigError
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_control.gain_schedule import (
    BatchGainSchedule,
    ChannelSchedule,
    GainScheduleConfig,
    build_schedules,
    load_rule_bases,
)
from rfpid_control.pid_axis import PidAxis
from rfpid_control.position_loop import PositionLoop, PositionLoopConfig
from rfpid_control.rbf_compensator import RbfGainCompensator

DT = 0.02
ZZ = (2.333333, 0.333333, 0.05)     # rule (Z, Z), see the module docstring
PS_Z = (3.5, 0.967593, 0.05)        # rule (PS, Z)
PM_Z = (4.666667, 0.833333, 0.05)   # rule (PM, Z)
TOL = (7e-4, 1e-4, 1e-5)            # 1e-4 of each output range (7, 1, 0.1)
ZZ_RULE = 10                         # (Z, Z) is the 11th rule of fuzzy_rules.yaml
PS_Z_RULE = 13


def close(got, want, scale=(1.0, 1.0, 1.0)):
    return all(abs(g - w * s) <= t * max(s, 1.0) for g, w, s, t in zip(got, want, scale, TOL, strict=True))


def values(config_dir, **over):
    """controller.yaml's position_loop parameters (nested as in the file) with dotted overrides."""
    v = dict(load_parameter_file(config_dir / "controller.yaml")["position_loop"])
    v.update(over)
    return v


def gain_config(config_dir, **over) -> GainScheduleConfig:
    return GainScheduleConfig.from_params(values(config_dir, **over))


def pids():
    return [PidAxis(1.5, 0.25, 0.125), PidAxis(2.5, 0.5, 0.25), PidAxis(3.5, 0.75, 0.375)]


def channel(config_dir, mode, loop="position", seed=0, axis_pids=None, **over) -> ChannelSchedule:
    cfg = gain_config(config_dir, **over)
    rule_bases = load_rule_bases(cfg, config_dir) if loop in cfg.scheduled_loops else \
        load_rule_bases(gain_config(config_dir, scheduled_loops=[loop], **over), config_dir)
    return ChannelSchedule(loop, axis_pids or pids(), rule_bases[loop], cfg, mode, DT, seed=seed)


def hand_seed(rbf_seed: int, run_seed: int, loop_index: int, axis: int) -> int:
    child = np.random.SeedSequence([rbf_seed, run_seed], spawn_key=(2, loop_index, axis))
    return int(child.generate_state(1, dtype=np.uint64)[0]) >> 1


# ----------------------------------------------------------------------- GainScheduleConfig
def test_config_reads_the_head_keys_and_ignores_the_other_keys_of_the_node(untuned_config_dir):
    # values() holds every position_loop parameter (position_kp, fuzzy.*, rbf.*, ...): not refused.
    cfg = gain_config(untuned_config_dir, controller="rfpid", scheduled_loops=["velocity", "position"],
                      adaptation_enabled=False)
    assert cfg.controller == "rfpid"
    assert cfg.scheduled_loops == ("velocity", "position")
    assert cfg.adaptation_enabled is False
    shipped = gain_config(untuned_config_dir)
    assert (shipped.controller, shipped.scheduled_loops, shipped.adaptation_enabled) == ("pid", ("position",), True)


def test_config_defaults_without_values():
    cfg = GainScheduleConfig.from_params(None)
    assert (cfg.controller, cfg.scheduled_loops, cfg.adaptation_enabled) == ("pid", ("position",), True)
    assert set(cfg.fuzzy) == set(cfg.rbf) == {"position", "velocity"}


def test_each_loop_reads_its_own_fuzzy_and_rbf_sections(untuned_config_dir):
    cfg = gain_config(untuned_config_dir, **{
        "fuzzy": {"e_range_m": 3.0, "kp_scale": 1.5, "rules_file": "fuzzy_rules.yaml"},
        "velocity_fuzzy": {"e_range_m": 7.0, "kp_scale": 2.5, "rules_file": "fuzzy_rules.yaml"},
        "rbf.eta_p": 11.0, "rbf.seed": 4, "velocity_rbf.eta_p": 13.0, "velocity_rbf.seed": 9})
    assert (cfg.fuzzy["position"].e_range_m, cfg.fuzzy["position"].kp_scale) == (3.0, 1.5)
    assert (cfg.fuzzy["velocity"].e_range_m, cfg.fuzzy["velocity"].kp_scale) == (7.0, 2.5)
    assert (cfg.rbf["position"].eta_p, cfg.rbf["position"].seed) == (11.0, 4)
    assert (cfg.rbf["velocity"].eta_p, cfg.rbf["velocity"].seed) == (13.0, 9)
    # controller.yaml's own velocity_fuzzy section: ec_range_mps 10, kp_scale 2 (position: 2, 1).
    shipped = gain_config(untuned_config_dir)
    assert (shipped.fuzzy["position"].ec_range_mps, shipped.fuzzy["velocity"].ec_range_mps) == (2.0, 10.0)
    assert shipped.rbf["position"].k1_max == (1.0, 0.2, 0.02)


def test_unknown_scheduled_loop_is_refused_naming_the_key():
    with pytest.raises(ConfigError) as err:
        GainScheduleConfig.from_params({"scheduled_loops": ["position", "altitude"]})
    assert err.value.key == "scheduled_loops"
    assert err.value.reason == "unknown loop 'altitude' (expected position and/or velocity)"


def test_a_loop_listed_twice_is_refused_naming_the_key():
    with pytest.raises(ConfigError) as err:
        GainScheduleConfig.from_params({"scheduled_loops": ["position", "position"]})
    assert err.value.key == "scheduled_loops"
    assert err.value.reason == "lists a loop twice (['position', 'position'])"


def test_load_rule_bases_reads_one_rule_base_per_scheduled_loop(untuned_config_dir):
    one = load_rule_bases(gain_config(untuned_config_dir), untuned_config_dir)
    assert set(one) == {"position"} and len(one["position"].rules) == 21
    both = load_rule_bases(gain_config(untuned_config_dir, scheduled_loops=["position", "velocity"]),
                           untuned_config_dir)
    assert set(both) == {"position", "velocity"}
    assert [len(rb.rules) for rb in both.values()] == [21, 21]


# ------------------------------------------------------------------------ ChannelSchedule
def test_a_new_schedule_reports_the_pid_gains_and_takes_the_given_mode(untuned_config_dir):
    sched = channel(untuned_config_dir, "rfpid")                # controller.yaml says pid
    assert sched.mode == "rfpid"
    assert sched.dt_s == DT and sched.loop == "position"
    assert sched.adaptation_enabled is True
    assert len(sched.rbf) == 3 and len(sched.last) == 3
    assert [info.gains for info in sched.last] == [(1.5, 0.25, 0.125), (2.5, 0.5, 0.25), (3.5, 0.75, 0.375)]
    assert [info.k0 for info in sched.last] == [(0.0, 0.0, 0.0)] * 3
    # Without a mode the config's controller is used.
    assert channel(untuned_config_dir, None).mode == "pid"


@pytest.mark.parametrize("loop, loop_index", [("position", 0), ("velocity", 1)])
def test_each_axis_network_is_seeded_from_the_config_seed_and_run_seed(untuned_config_dir, loop, loop_index):
    section = "rbf" if loop == "position" else "velocity_rbf"
    sched = channel(untuned_config_dir, "rfpid", loop=loop, seed=11, **{f"{section}.seed": 5})
    rbf_cfg = gain_config(untuned_config_dir, **{f"{section}.seed": 5}).rbf[loop]
    for axis, net in enumerate(sched.rbf):
        expected = RbfGainCompensator(rbf_cfg, seed=hand_seed(5, 11, loop_index, axis)).centres
        assert np.array_equal(net.centres, expected), axis
    # Three different networks.
    c = [net.centres for net in sched.rbf]
    assert not np.array_equal(c[0], c[1]) and not np.array_equal(c[1], c[2])


def test_pid_mode_returns_the_pids_current_gains_and_records_them(untuned_config_dir):
    axis_pids = pids()
    sched = channel(untuned_config_dir, "pid", axis_pids=axis_pids)
    assert sched(1, 0.6, 0.0, 0.0, 3.0) == (2.5, 0.5, 0.25)
    assert sched.last[1].gains == (2.5, 0.5, 0.25)
    assert sched.last[1].rule_activations is None
    axis_pids[1].kp = 4.0                                       # changed while flying
    assert sched(1, 0.6, 0.0, 0.0, 3.0) == (4.0, 0.5, 0.25)
    assert sched.last[1].gains == (4.0, 0.5, 0.25)


def test_fpid_mode_returns_the_fuzzy_gains_and_records_the_rule_activations(untuned_config_dir):
    sched = channel(untuned_config_dir, "fpid")
    gains = sched(0, 0.0, 0.0, 0.0, 0.0)
    assert close(gains, ZZ)
    info = sched.last[0]
    assert info.gains == gains and info.k0 == gains
    assert info.k1 == (0.0, 0.0, 0.0)
    assert info.rule_activations[ZZ_RULE] == 1.0 and info.rule_activations.sum() == 1.0
    assert close(sched(2, 1.2, 0.0, 0.0, 0.0), PM_Z)
    assert sched.last[2].rule_activations.sum() == 1.0
    # FPID does not touch the RBF networks, even with adaptation enabled.
    assert sched.last[2].rbf_jacobian == 0.0 and sched.last[2].identification_error == 0.0


def test_fpid_uses_the_loop_s_fuzzy_ranges_and_scales(untuned_config_dir):
    """e_range_m 4: e = 1.2 m is fuzzy 1.5 (PS peak) instead of 3.0 (PM peak); scales 2, 3, 0.5."""
    over = {"fuzzy.e_range_m": 4.0, "fuzzy.kp_scale": 2.0, "fuzzy.ki_scale": 3.0, "fuzzy.kd_scale": 0.5}
    sched = channel(untuned_config_dir, "fpid", **over)
    assert close(sched(0, 1.2, 0.0, 0.0, 0.0), PS_Z, scale=(2.0, 3.0, 0.5))
    assert sched.last[0].rule_activations[PS_Z_RULE] == 1.0


def test_rfpid_gains_are_fuzzy_plus_the_rbf_compensation_of_eq_27(untuned_config_dir):
    """With the constant Jacobian ξ = 0.1 (the ablation: no identifier), first tick, e = 0.6,
    ∫e = 0, ė = 0, dt = 0.02: k0 = (3.5, 0.967593, 0.05) (rule (PS, Z));
    x = (kp·e/su, ki·∫e/su, kd·ė/su) = (3.5·0.6/2, 0, 0) = (1.05, 0, 0);
    common = dt·e·ξ·su = 0.02·0.6·0.1·2 = 0.0024; Δkp1 = η_p·common·x_p = 20·0.0024·1.05 = 0.0504,
    Δki1 = Δkd1 = 0; k1 = Δk1 (k1 starts at 0); gains = k0 + k1."""
    sched = channel(untuned_config_dir, "rfpid", **{"rbf.jacobian_source": "constant"})
    gains = sched(0, 0.6, 0.0, 0.0, 1.0)
    info = sched.last[0]
    assert info.k1 == pytest.approx((0.0504, 0.0, 0.0), rel=2e-4, abs=1e-15)
    assert close(info.k0, PS_Z)
    assert close(gains, (3.5 + 0.0504, 0.967593, 0.05))
    assert info.gains == gains
    assert info.rbf_jacobian == 0.1
    assert info.identification_error == 0.0 and info.rbf_resets == 0
    assert info.rule_activations[PS_Z_RULE] == 1.0


def test_rfpid_with_adaptation_disabled_flies_the_fuzzy_gains(untuned_config_dir):
    sched = channel(untuned_config_dir, "rfpid", adaptation_enabled=False, **{"rbf.jacobian_source": "constant"})
    assert sched.adaptation_enabled is False
    assert close(sched(0, 0.6, 0.0, 0.0, 1.0), PS_Z)
    assert sched.last[0].k1 == (0.0, 0.0, 0.0) and sched.last[0].rbf_jacobian == 0.0


def test_rfpid_gain_cap_is_raised_to_what_the_fuzzy_scheduler_can_give(untuned_config_dir):
    """Scales 2, 3, 0.5: the fuzzy maxima are 7·2 = 14, 1·3 = 3, 0.1·0.5 = 0.05; controller.yaml's
    rbf.gain_max is (7, 1, 0.1): the cap is the larger of each, (14, 3, 0.1). At e = 0.6 (PS, Z)
    kp0 = 2·3.5 = 7, x_p = 7·0.6/2 = 2.1, Δkp1 = 20·0.0024·2.1 = 0.1008: kp = 7.1008, above the
    configured 7 (which would clip it, and stop k1 integrating)."""
    over = {"fuzzy.kp_scale": 2.0, "fuzzy.ki_scale": 3.0, "fuzzy.kd_scale": 0.5, "rbf.jacobian_source": "constant"}
    sched = channel(untuned_config_dir, "rfpid", **over)
    for net in sched.rbf:
        assert net.config.gain_max == pytest.approx((14.0, 3.0, 0.1), rel=1e-12)
    kp, _, _ = sched(0, 0.6, 0.0, 0.0, 1.0)
    assert kp == pytest.approx(7.0 + 0.1008, abs=7e-4 * 2)
    assert kp > 7.05


def test_rbf_resets_are_recorded_in_rfpid_and_fpid(untuned_config_dir):
    """A non-finite input resets the axis's network (rbf_compensator docstring): the count is
    recorded on that tick, and FPID keeps reporting the network's count."""
    sched = channel(untuned_config_dir, "rfpid")
    gains = sched(1, 0.6, 0.0, 0.0, math.inf)
    assert sched.last[1].rbf_resets == 1
    assert close(gains, PS_Z)                                   # the fallback: k1 = 0
    cfg = gain_config(untuned_config_dir)
    sched.apply_config(cfg, mode="fpid")
    sched(1, 0.0, 0.0, 0.0, 0.0)
    assert sched.last[1].rbf_resets == 1
    sched(0, 0.0, 0.0, 0.0, 0.0)
    assert sched.last[0].rbf_resets == 0


# ------------------------------------------------------------------------ build_schedules
def position_loop(config_dir) -> PositionLoop:
    return PositionLoop(PositionLoopConfig.from_params(values(config_dir)), QuadrotorParams.from_params({}), DT)


def test_build_schedules_attaches_one_schedule_per_scheduled_loop(untuned_config_dir):
    cfg = gain_config(untuned_config_dir, scheduled_loops=["position", "velocity"])
    loop = position_loop(untuned_config_dir)
    schedules = build_schedules(cfg, load_rule_bases(cfg, untuned_config_dir), loop, seed=3, controller="fpid")
    assert set(schedules) == {"position", "velocity"}
    assert all(isinstance(s, ChannelSchedule) for s in schedules.values())
    assert loop.gain_schedule is schedules["position"]
    assert loop.velocity_gain_schedule is schedules["velocity"]
    assert [s.mode for s in schedules.values()] == ["fpid", "fpid"]
    assert [s.dt_s for s in schedules.values()] == [DT, DT]
    # Each schedule drives its own loop's PIDs: PID mode reports their gains
    # (controller.yaml: position kp 3, velocity kp 8, ki 1 / 1 / 2, kd 0.05).
    for s in schedules.values():
        s.apply_config(cfg, mode="pid")
    assert schedules["position"](2, 0.0, 0.0, 0.0, 0.0) == (3.0, 0.0, 0.0)
    assert schedules["velocity"](2, 0.0, 0.0, 0.0, 0.0) == (8.0, 2.0, 0.05)
    # The run seed goes unchanged to every loop; the loop index separates their streams.
    for name, index in (("position", 0), ("velocity", 1)):
        want = RbfGainCompensator(cfg.rbf[name], seed=hand_seed(0, 3, index, 0)).centres
        assert np.array_equal(schedules[name].rbf[0].centres, want)


def test_build_schedules_without_a_controller_takes_the_config_s(untuned_config_dir):
    cfg = gain_config(untuned_config_dir, controller="rfpid")
    loop = position_loop(untuned_config_dir)
    schedules = build_schedules(cfg, load_rule_bases(cfg, untuned_config_dir), loop, seed=0)
    assert set(schedules) == {"position"} and schedules["position"].mode == "rfpid"
    assert loop.gain_schedule is schedules["position"] and loop.velocity_gain_schedule is None


def test_build_schedules_refuses_an_unknown_controller_naming_the_key(untuned_config_dir):
    cfg = gain_config(untuned_config_dir)
    with pytest.raises(ConfigError) as err:
        build_schedules(cfg, load_rule_bases(cfg, untuned_config_dir), position_loop(untuned_config_dir), seed=0,
                        controller="lqr")
    assert err.value.key == "controller"
    assert err.value.reason == "must be one of pid, fpid, rfpid (got 'lqr')"


# ----------------------------------------------------------------------- against the reference
# ChannelSchedule and BatchGainSchedule only compose the fuzzy and RBF kernels: both must give the
# reference's gains (test/support/oracles/gain_schedule_reference.py) to 0.0.

def reference(config_dir, mode, loop="position", seed=0, **over) -> ReferenceChannelSchedule:
    cfg = gain_config(config_dir, scheduled_loops=[loop], **over)
    rule_base = load_rule_bases(cfg, config_dir)[loop]
    return ReferenceChannelSchedule(loop, [(p.kp, p.ki, p.kd) for p in pids()], rule_base, cfg, mode, DT, seed)


def schedule_inputs(rng, n: int, rows: int):
    """n ticks of (e, ė, ∫e, y_out) per row: smooth signals, now and then a jump of y_out or a NaN
    y_out (a reset of the RBF network; the fuzzy scheduler sees finite errors)."""
    z, y = np.zeros((rows, 3)), np.zeros(rows)
    for _ in range(n):
        z = 0.9 * z + rng.normal(0.0, 0.4, (rows, 3))
        y = y + DT * np.tanh(z[:, 0]) + np.where(rng.random(rows) < 0.02, 3.0, 0.0)
        yield z[:, 0].copy(), z[:, 1].copy(), z[:, 2].copy(), np.where(rng.random(rows) < 0.01, math.nan, y)


OVERRIDES = {
    "shipped": {},
    "scaled, small cap": {"fuzzy.kp_scale": 2.0, "fuzzy.ki_scale": 0.5, "rbf.gain_max": [1.0, 0.2, 0.05],
                          "rbf.jacobian_min": 0.2, "rbf.divergence_ticks": 2},
    "no adaptation": {"adaptation_enabled": False},
    "constant jacobian": {"rbf.jacobian_source": "constant", "rbf.eta_p": 80.0},
}


@pytest.mark.parametrize("mode", ["pid", "fpid", "rfpid"])
@pytest.mark.parametrize("case", list(OVERRIDES))
@pytest.mark.parametrize("loop", ["position", "velocity"])
def test_channel_schedule_equals_the_reference(untuned_config_dir, mode, case, loop):
    over = OVERRIDES[case]
    sched = channel(untuned_config_dir, mode, loop=loop, seed=5, **over)
    ref = reference(untuned_config_dir, mode, loop=loop, seed=5, **over)
    rng = np.random.default_rng(sorted(OVERRIDES).index(case) + 10 * len(mode) + 100 * len(loop))
    for k, (e, ed, ei, y) in enumerate(schedule_inputs(rng, 200, 3)):
        for axis in range(3):
            want = ref(axis, e[axis], ed[axis], ei[axis], y[axis])
            assert sched(axis, e[axis], ed[axis], ei[axis], y[axis]) == want, (k, axis)
    if mode == "rfpid" and sched.adaptation_enabled:
        assert [n.resets for n in sched.rbf] == [n.resets for n in ref.rbf]
        assert any(n.resets for n in sched.rbf)
        for net, want in zip(sched.rbf, ref.rbf):
            assert np.array_equal(net.weights, want.weights) and np.array_equal(net.centres, want.centres)


@pytest.mark.parametrize("mode, case", [("fpid", "shipped"), ("rfpid", "shipped"), ("rfpid", "scaled, small cap"),
                                        ("rfpid", "no adaptation"), ("rfpid", "constant jacobian")])
def test_batch_schedule_equals_one_channel_schedule_per_vehicle(untuned_config_dir, mode, case):
    """Four vehicles of different run seeds and rbf/fuzzy values in one BatchGainSchedule against one
    ChannelSchedule each: gains to 0.0, tick after tick, and after take() of vehicles (3, 1)."""
    over = OVERRIDES[case]
    configs = [gain_config(untuned_config_dir, **{**over, "rbf.eta_p": 10.0 + 7.0 * v,
                                                  "fuzzy.e_range_m": 1.5 + 0.5 * v}) for v in range(4)]
    seeds = [3, 17, 3, 400]
    rule_base = load_rule_bases(configs[0], untuned_config_dir)["position"]
    batch = BatchGainSchedule("position", mode, rule_base, configs, seeds, DT)
    scalars = [ChannelSchedule("position", pids(), rule_base, c, mode, DT, seed=s) for c, s in zip(configs, seeds)]
    rng = np.random.default_rng(7)
    vehicles = np.arange(4)
    for k, (e, ed, ei, y) in enumerate(schedule_inputs(rng, 300, 12)):
        if k == 150:
            vehicles = np.array([3, 1])
            batch.take(vehicles)
        e, ed, ei, y = (v.reshape(4, 3)[vehicles] for v in (e, ed, ei, y))
        kp, ki, kd = batch(e, ed, ei, y)
        for row, v in enumerate(vehicles.tolist()):
            for axis in range(3):
                want = scalars[v](axis, e[row, axis], ed[row, axis], ei[row, axis], y[row, axis])
                assert (kp[row, axis], ki[row, axis], kd[row, axis]) == want, (k, v, axis)
    if batch.rbf is not None:
        assert batch.rbf.resets.tolist() == [n.resets for v in vehicles.tolist() for n in scalars[v].rbf]
        assert batch.rbf.resets.any()


def test_a_batch_schedule_is_fpid_or_rfpid_with_one_adaptation(untuned_config_dir):
    cfg = gain_config(untuned_config_dir)
    rule_base = load_rule_bases(cfg, untuned_config_dir)["position"]
    with pytest.raises(ValueError, match="fpid or rfpid"):
        BatchGainSchedule("position", "pid", rule_base, [cfg], [0], DT)
    with pytest.raises(ValueError, match="adaptation_enabled"):
        BatchGainSchedule("position", "rfpid", rule_base, [cfg, gain_config(untuned_config_dir,
                                                                             adaptation_enabled=False)], [0, 1], DT)
