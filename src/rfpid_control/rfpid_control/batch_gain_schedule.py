"""FPID and RFPID gain schedules for N vehicles at once (:class:`rfpid_control.gain_schedule.ChannelSchedule`).

One schedule serves one loop (position or velocity) of every vehicle of a batch, three axes each:
the rows of its fuzzy scheduler (§III, eq. 17–18) and RBF compensators (§IV, eq. 19–27) are the
(vehicle, axis) channels, vehicle-major (row = 3·vehicle + axis). ``fpid`` returns the fuzzy gains
k0, ``rfpid`` k0 + k1 from the RBF step (or k0 alone with adaptation off), exactly as
ChannelSchedule does per axis; a batch holds one mode (the engine groups flights by it).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from rfpid_common.seed_streams import CONTROLLER_INIT, stream_seed
from rfpid_control.batch_fuzzy import BatchFuzzyGainScheduler
from rfpid_control.batch_rbf import BatchRbfGainCompensator
from rfpid_control.fuzzy_scheduler import RuleBase
from rfpid_control.gain_schedule import LOOPS, GainScheduleConfig

AXES = 3


class BatchGainSchedule:
    """The gains of one scheduled loop for N vehicles: ``schedule(e, e_rate, e_integral, y_out)``
    with (N, 3) arrays returns (kp, ki, kd), each (N, 3)."""

    def __init__(self, loop: str, mode: str, rule_base: RuleBase, configs: Sequence[GainScheduleConfig],
                 init_seeds: Sequence[int], dt_s: float):
        if mode not in ("fpid", "rfpid"):
            raise ValueError(f"a batch gain schedule is fpid or rfpid (got {mode!r}; pid keeps the configured gains)")
        adaptation = {c.adaptation_enabled for c in configs}
        if len(adaptation) != 1:
            raise ValueError("a batch gain schedule needs one adaptation_enabled for all its vehicles")
        self.dt_s = float(dt_s)
        self.fuzzy = BatchFuzzyGainScheduler(rule_base, [c.fuzzy[loop] for c in configs for _ in range(AXES)])
        self.rbf = None
        if mode == "rfpid" and adaptation.pop():
            # ChannelSchedule.apply_config: the gains used are capped at rbf.gain_max raised to what the
            # fuzzy scheduler can give by itself.
            output_max = self.fuzzy.output_max
            rbf_configs, seeds = [], []
            for v, (config, init_seed) in enumerate(zip(configs, init_seeds)):
                rbf = config.rbf[loop]
                for axis in range(AXES):
                    top = output_max[AXES * v + axis]
                    rbf_configs.append(replace(rbf, gain_max=tuple(max(a, float(b))
                                                                   for a, b in zip(rbf.gain_max, top))))
                    seeds.append(stream_seed((rbf.seed, int(init_seed)), CONTROLLER_INIT, LOOPS.index(loop), axis))
            self.rbf = BatchRbfGainCompensator(rbf_configs, seeds)

    def take(self, index: np.ndarray) -> None:
        """Keep only the vehicles ``index`` (their three rows each)."""
        rows = (AXES * np.asarray(index)[:, None] + np.arange(AXES)).ravel()
        self.fuzzy = self.fuzzy.take(rows)
        if self.rbf is not None:
            self.rbf = self.rbf.take(rows)

    def __call__(self, e: np.ndarray, e_rate: np.ndarray, e_integral: np.ndarray, y_out: np.ndarray):
        n = len(e)
        k0 = self.fuzzy.infer(e.reshape(-1), e_rate.reshape(-1))
        gains = k0 if self.rbf is None else self.rbf.step(e.reshape(-1), e_integral.reshape(-1), e_rate.reshape(-1),
                                                          y_out.reshape(-1), k0, self.dt_s)[0]
        gains = gains.reshape(n, AXES, 3)
        return gains[:, :, 0], gains[:, :, 1], gains[:, :, 2]
