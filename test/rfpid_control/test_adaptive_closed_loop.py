"""The adaptive part does what §III-IV say, unit by unit and in closed loop.

- The identifier's update with momentum, eq. (22)-(24) as corrected in
  rfpid_control/rbf_compensator.py, on a hand-computed two-update example.
- In a flight, FPID's gains are the fuzzy inference of the errors the position loop sees
  (scikit-fuzzy as the oracle), RFPID's k1 becomes non-zero and moves the gains off the fuzzy
  ones, and RFPID flies a different path from FPID; with adaptation off it is FPID bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fuzzy_oracle import skfuzzy_simulation

from rfpid_control.fuzzy_scheduler import load_rule_base
from rfpid_control.rbf_compensator import RbfConfig, RbfGainCompensator
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

DT = 0.02


def gaussian(x, c, b):
    return math.exp(-float(np.sum((np.asarray(x) - np.asarray(c)) ** 2)) / (2.0 * b * b))


def test_identifier_update_with_momentum_by_hand():
    """One hidden node (m = 1); every scale 1, clip and bounds wide so none of them acts.

    Tick 0 only stores x(0) (no prediction yet). Tick 1 learns (x(0), y(1)): w = 0, so
    y_m = 0, ∂y_m/∂w = h, ∂y_m/∂b = ∂y_m/∂c = 0, and θ moves by μ·err·g with no momentum
    (θ(t-1) - θ(t-2) = 0). Tick 2 learns (x(1), y(2)) with all of eq. (22)-(24) and the
    momentum α·(θ(1) - θ(0)), where only w has moved."""
    cfg = RbfConfig(hidden_nodes=1, learning_rate=0.4, momentum=0.3, max_effective_step=1.9,
                    error_scale_m=1.0, command_scale_mps=1.0, position_scale_m=1.0, input_clip=1e6,
                    centre_spread=0.5, initial_width=0.9, min_width=1e-3, divergence_error_m=1e6,
                    eta_p=0.0, eta_i=0.0, eta_d=0.0)   # k1 stays 0: the identifier alone
    net = RbfGainCompensator(cfg, seed=4)
    c0, b0 = net.centres[0].copy(), float(net.widths[0])
    k0 = (2.0, 0.5, 0.05)
    # (e, ∫e, ė, y_out) at ticks 0, 1, 2
    ticks = [(0.40, 0.10, -0.20, 1.00), (0.35, 0.11, -0.25, 1.03), (0.30, 0.12, -0.20, 1.07)]

    def x_of(e, ie, de, y):  # eq. (26) with the gains applied (k0: k1 = 0)
        return np.array((k0[0] * e, k0[1] * ie, k0[2] * de, e, y))

    x = [x_of(*t) for t in ticks]
    y = [t[3] for t in ticks]
    # tick 1: w0 = 0
    h1 = gaussian(x[0], c0, b0)
    err1 = (y[1] - y[0]) / DT - 0.0
    mu1 = min(cfg.learning_rate, cfg.max_effective_step / (h1 * h1))
    w1 = mu1 * err1 * h1
    # tick 2: the full gradient at θ(1) = (w1, b0, c0), plus momentum on w
    d = x[1] - c0
    d2 = float(d @ d)
    h2 = gaussian(x[1], c0, b0)
    err2 = (y[2] - y[1]) / DT - w1 * h2
    g_w, g_b, g_c = h2, w1 * h2 * d2 / b0 ** 3, w1 * h2 * d / b0 ** 2      # eq. (22), (23), (24)
    norm2 = g_w ** 2 + g_b ** 2 + float(g_c @ g_c)
    mu2 = min(cfg.learning_rate, cfg.max_effective_step / norm2)
    w2 = w1 + mu2 * err2 * g_w + cfg.momentum * (w1 - 0.0)
    b2 = b0 + mu2 * err2 * g_b
    c2 = c0 + mu2 * err2 * g_c

    steps = [net.step(*t, k0, DT) for t in ticks]
    assert all(s.k1 == (0.0, 0.0, 0.0) for s in steps) and w1 != 0.0
    assert steps[1].identification_error == pytest.approx(DT * err1, rel=1e-12)
    assert steps[2].identification_error == pytest.approx(DT * err2, rel=1e-12)
    assert net.weights[0] == pytest.approx(w2, rel=1e-12)
    assert net.widths[0] == pytest.approx(b2, rel=1e-12)
    assert np.allclose(net.centres[0], c2, rtol=1e-12, atol=1e-15)
    # The momentum term is what separates this trajectory from the one without it: exactly
    # α·(w1 - w0) on the weight, nothing on b and c (they had not moved at tick 1).
    plain = RbfGainCompensator(RbfConfig(**{**cfg.__dict__, "momentum": 0.0}), seed=4)
    for t in ticks:
        plain.step(*t, k0, DT)
    assert net.weights[0] - plain.weights[0] == pytest.approx(cfg.momentum * w1, rel=1e-9)
    assert net.widths[0] == pytest.approx(plain.widths[0], rel=1e-12)


class ScheduleTap:
    """Wraps the position loop's gain schedule: records what it is asked and what it answers."""

    def __init__(self, schedule):
        self.schedule = schedule
        self.calls: list[tuple] = []   # (axis, e, e_rate, gains, k0, k1)

    def __call__(self, axis, e, e_rate, e_integral, y_out):
        gains = self.schedule(axis, e, e_rate, e_integral, y_out)
        info = self.schedule.last[axis]
        self.calls.append((axis, e, e_rate, tuple(gains), tuple(info.k0), tuple(info.k1)))
        return gains


def tapped_flight(config_dir, case: str, controller: str, seed: int, duration_s: float):
    loop = ClosedLoop(load_run_setup(config_dir, case, controller, seed=seed, duration_s=duration_s))
    tap = ScheduleTap(loop.position_loop.gain_schedule)
    loop.position_loop.gain_schedule = tap
    result = loop.run()
    assert result.status == "ok"
    return result, tap


def test_fpid_gains_are_the_fuzzy_inference_of_the_errors_the_loop_sees(untuned_config_dir):
    config_dir = untuned_config_dir
    """Oracle: scikit-fuzzy on the same rule base, inputs scaled by eq. (18) (controller.yaml's
    κ = 5 / 2 m and 5 / 2 m/s onto the [-5, 5] universes); and e is reference − position of the same tick."""
    result, tap = tapped_flight(config_dir, "urban", "fpid", seed=0, duration_s=6.0)
    oracle = skfuzzy_simulation(load_rule_base(config_dir / "fuzzy_rules.yaml"))
    samples = result.samples
    every = 5
    x_calls = [c for c in tap.calls if c[0] == 0]
    assert len(x_calls) == len(samples.t_s[::every])
    for n in range(0, len(x_calls), 12):
        _, e, e_rate, gains, k0, k1 = x_calls[n]
        k = n * every
        assert e == pytest.approx(samples.reference_m[k, 0] - samples.position_m[k, 0], abs=1e-12)
        oracle.input["e"] = float(np.clip(e * 2.5, -5.0, 5.0))
        oracle.input["ec"] = float(np.clip(e_rate * 2.5, -5.0, 5.0))
        oracle.compute()
        expected = (oracle.output["kp0"], oracle.output["ki0"], oracle.output["kd0"])
        assert np.allclose(gains, expected, atol=[7e-3, 1e-3, 1e-4]), (k, gains, expected)
        assert k1 == (0.0, 0.0, 0.0)


def test_rfpid_compensation_is_non_zero_and_moves_the_gains_off_the_fuzzy_ones(untuned_config_dir):
    config_dir = untuned_config_dir
    _, tap = tapped_flight(config_dir, "urban", "rfpid", seed=0, duration_s=8.0)
    calls = np.array([(*c[3], *c[4], *c[5]) for c in tap.calls])   # gains, k0, k1 per axis-tick
    gains, k0, k1 = calls[:, 0:3], calls[:, 3:6], calls[:, 6:9]
    assert np.abs(k1[:, 0]).max() > 0.05          # kp1 grows under the take-off and corner errors
    moved = np.abs(k1[:, 0]) > 1e-6
    assert moved.mean() > 0.3
    assert np.abs(gains[moved, 0] - k0[moved, 0]).min() > 0.0
    # the gains used are k0 + k1, clipped to [0, gain_max] (config/controller.yaml: 7, 1, 0.1)
    assert np.allclose(gains, np.clip(k0 + k1, 0.0, [7.0, 1.0, 0.1]), atol=1e-12)


def test_rfpid_flies_a_different_route_than_fpid_and_without_adaptation_the_same(untuned_config_dir):
    config_dir = untuned_config_dir
    def flight(controller, adaptation=True):
        setup = load_run_setup(config_dir, "urban", controller, seed=0, duration_s=8.0)
        loop = ClosedLoop(setup)
        loop.schedules["position"].adaptation_enabled = adaptation
        result = loop.run()
        assert result.status == "ok"
        return result.samples.position_m

    fpid, rfpid, frozen = flight("fpid"), flight("rfpid"), flight("rfpid", adaptation=False)
    assert np.abs(rfpid - fpid).max() > 0.01
    assert np.array_equal(frozen, fpid)
