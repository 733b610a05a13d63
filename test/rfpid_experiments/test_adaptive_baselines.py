"""The adaptive laws acting in closed loop (headless, the plant of rfpid_sim): L1 and INDI learn a known
constant disturbance (an unknown payload) and INDI keeps the torque a failed rotor no longer gives,
each against the value derived by hand from the scenario."""

from __future__ import annotations

import math

import numpy as np
import pytest
from repo_paths import CONFIG_DIR

from rfpid_common.rotor_mixing import mixing_matrix
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_trajectory.reference import ReferenceSample, Route
from rfpid_trajectory.takeoff import TakeoffRoute

G = 9.81


class Hover(Route):
    """At rest 1 m above the origin for ``duration_s``."""

    def __init__(self, duration_s: float):
        self.duration_s = duration_s

    def _evaluate(self, t_s: float) -> ReferenceSample:
        z = np.zeros(3)
        return ReferenceSample(np.array([0.0, 0.0, 1.0]), z, z.copy(), 0.0, 0.0)


def _hover(controller: str, scenario: str, seconds: float, overrides=None) -> ClosedLoop:
    setup = load_run_setup(CONFIG_DIR, "figure8", controller, seed=0, duration_s=seconds, scenario=scenario,
                           overrides=overrides)
    loop = ClosedLoop(setup)
    loop.route = TakeoffRoute(Hover(seconds), 2.0)
    result = loop.run()
    assert result.status == "ok", result.status
    return loop


def test_l1_learns_the_unknown_payload_at_its_fixed_point():
    """True mass 1.3 m at hover: the thrust is 1.3 m g, which the model reads as 1.3 g of upward
    acceleration, so d_z = g (1 - 1.3) = -2.943 m/s^2; the piecewise-constant law settles at
    e^{-a_s T} d (test_l1_adaptation.py derives it): a_s = 5 /s, T = 0.02 s gives -2.663 m/s^2."""
    loop = _hover("pid_ff_l1", "heavy", 12.0, {"position_loop.l1.predictor_pole_per_s": 5.0,
                                               "position_loop.l1.cutoff_radps": 10.0})
    sigma, u = loop.position_loop.telemetry()[:3], loop.position_loop.telemetry()[3:]
    expected = math.exp(-5.0 * 0.02) * G * (1.0 - 1.3)
    assert u[2] == pytest.approx(expected, rel=0.01) and sigma[2] == pytest.approx(expected, rel=0.01)
    assert max(abs(u[0]), abs(u[1])) < 0.02


def test_indi_reads_the_unknown_payload_from_the_accelerometer():
    """The same payload seen by INDI's outer loop: the accelerometer reads g, the rotors make 1.3 m g,
    so d_hat_z = g - 1.3 g = -2.943 m/s^2 (the filter's DC gain is 1)."""
    loop = _hover("indi", "heavy", 12.0)
    d = loop.position_loop.telemetry()
    assert d[2] == pytest.approx(G * (1.0 - 1.3), rel=0.01)
    assert max(abs(d[0]), abs(d[1])) < 0.02


def test_indi_keeps_the_torque_the_failed_rotor_no_longer_gives():
    """Rotor 1 at 80 % from t = 8 s: at rest again the true torque is 0, so the torque the nominal model
    computes from the measured speeds, which INDI commands (nu = 0, Omega_dot_f = 0), is 0.2 of rotor
    1's column of eq. (3) times its speed squared: (k, -k, -c_m) * 0.2 w_1^2."""
    loop = _hover("indi", "motor_fault", 16.0)
    af = loop.setup.airframe
    w1 = loop.plant.rotor_speeds_radps[0]
    column = mixing_matrix(af.arm_length_m, af.thrust_coefficient, af.torque_coefficient)[1:4, 0]
    expected = 0.2 * column * w1 ** 2
    torque = loop.attitude_loop.law.torque[0]
    np.testing.assert_allclose(torque[:2], expected[:2], rtol=0.02)
    assert torque[2] == pytest.approx(expected[2], rel=0.05)
    euler = loop.plant.estimate().euler_rad
    assert max(abs(euler[0]), abs(euler[1])) < 0.01
