"""Reference gain schedule: what rfpid_control.gain_schedule.ChannelSchedule computed before the
kernels, trimmed to the arithmetic (test oracle, never imported by src/).

Per axis of one loop: ``pid`` returns the PID's own gains; ``fpid`` the fuzzy gains k0 (§III,
eq. 17-18); ``rfpid`` k0 + k1 from the axis's RBF compensator (§IV, eq. 19-27), or k0 alone with
adaptation off. Each network is seeded from the controller-initialisation stream of (rbf.seed,
run seed), spawn key (loop index, axis), and its cap of the gains used is rbf.gain_max raised to
the fuzzy scheduler's output maxima. The RBF step is the reference of
:mod:`oracles.rbf_compensator_reference`; the fuzzy inference is the scheduler's class (its own
oracle is checked in test_fuzzy_scheduler.py).
"""

from __future__ import annotations

from dataclasses import replace

from oracles.rbf_compensator_reference import ReferenceRbfGainCompensator
from rfpid_common.seed_streams import CONTROLLER_INIT, stream_seed
from rfpid_control.fuzzy_scheduler import FuzzyGainScheduler

LOOPS = ("position", "velocity")


class ReferenceChannelSchedule:
    def __init__(self, loop: str, pid_gains, rule_base, config, mode: str, dt_s: float, seed: int):
        self.loop, self.mode, self.dt_s = loop, mode, float(dt_s)
        self.pid_gains = [tuple(g) for g in pid_gains]
        self.adaptation_enabled = config.adaptation_enabled
        self.fuzzy = FuzzyGainScheduler(rule_base, config.fuzzy[loop])
        rbf = config.rbf[loop]
        capped = replace(rbf, gain_max=tuple(max(a, b) for a, b in zip(rbf.gain_max, self.fuzzy.output_max)))
        self.rbf = [ReferenceRbfGainCompensator(capped, seed=stream_seed((rbf.seed, seed), CONTROLLER_INIT,
                                                                          LOOPS.index(loop), axis))
                    for axis in range(3)]

    def __call__(self, axis: int, e: float, e_rate: float, e_integral: float, y_out: float):
        if self.mode == "pid":
            return self.pid_gains[axis]
        k0 = self.fuzzy.infer(e, e_rate)
        if self.mode == "rfpid" and self.adaptation_enabled:
            return self.rbf[axis].step(e, e_integral, e_rate, y_out, k0, self.dt_s).gains
        return k0
