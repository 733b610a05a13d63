"""PID, FPID and RFPID under one interface: where the scheduled PID gains come from.

- ``pid``: fixed gains from the config (the paper's baseline).
- ``fpid``: (kp0, ki0, kd0) from the Mamdani fuzzy scheduler on (e, ec), §III, Fig. 3.
- ``rfpid``: the fuzzy gains plus the RBF compensation (kp1, ki1, kd1), gains used
  k0 + k1, §IV, Fig. 7.

Which loops are scheduled is configuration (``scheduled_loops``): the paper
schedules the position loop (e = position error, ec = its rate, y_out =
position); the velocity loop can be scheduled too (e = velocity error, ec =
−v̇, y_out = velocity), with its own scaling factors (``velocity_fuzzy.*``)
and compensator (``velocity_rbf.*``). One fuzzy scheduler serves all axes of
a loop; each axis has its own RBF network.

Every call leaves its internals in :attr:`ChannelSchedule.last` so nodes can
publish, and recorders keep, the gains in use, the fuzzy outputs and rule
activations, and the RBF Jacobian and identification error.

:class:`ChannelSchedule` schedules one loop of one vehicle, axis by axis (the nodes, the headless
loop); :class:`BatchGainSchedule` one loop of N vehicles at once (the batch engine). Both only
compose the fuzzy scheduler's and the RBF compensator's kernels (k0, then k0 + k1 inside the RBF
step); the one piece of configuration they derive, each network's seed and its gain cap, is
written once (:func:`rbf_seed`, :func:`capped_rbf_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params, renamed_section
from rfpid_common.seed_streams import CONTROLLER_INIT, stream_seed
from rfpid_control.fuzzy_scheduler import SPECS as FUZZY_SPECS
from rfpid_control.fuzzy_scheduler import (
    BatchFuzzyGainScheduler,
    FuzzyGainScheduler,
    FuzzySchedulerConfig,
    RuleBase,
    load_rule_base,
)
from rfpid_control.rbf_compensator import SPECS as RBF_SPECS
from rfpid_control.rbf_compensator import BatchRbfGainCompensator, RbfConfig, RbfGainCompensator

AXES = 3
CONTROLLERS = ("pid", "fpid", "rfpid")
LOOPS = ("position", "velocity")
SECTIONS = {"position": ("fuzzy", "rbf"), "velocity": ("velocity_fuzzy", "velocity_rbf")}

HEAD_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("controller", "pid", "gain source of the scheduled loops: pid (fixed), fpid (fuzzy), rfpid (fuzzy + RBF)",
              choices=CONTROLLERS),
    ParamSpec("scheduled_loops", ("position",), "loops whose PID gains FPID/RFPID schedule: position and/or velocity"),
    ParamSpec("adaptation_enabled", True, "RFPID: let the RBF network learn and compensate (false freezes k1 at 0)"),
)
SPECS: tuple[ParamSpec, ...] = HEAD_SPECS + FUZZY_SPECS + RBF_SPECS \
  + renamed_section(FUZZY_SPECS, "fuzzy", "velocity_fuzzy") + renamed_section(RBF_SPECS, "rbf", "velocity_rbf")


@dataclass(frozen=True)
class GainScheduleConfig:
    controller: str
    scheduled_loops: tuple[str, ...]
    adaptation_enabled: bool
    fuzzy: dict[str, FuzzySchedulerConfig]   # per loop
    rbf: dict[str, RbfConfig]                # per loop

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "GainScheduleConfig":
        head = parse_params(HEAD_SPECS, values, allow_unknown=True)
        loops = tuple(head["scheduled_loops"])
        for loop in loops:
            if loop not in LOOPS:
                raise ConfigError("scheduled_loops", f"unknown loop {loop!r} (expected position and/or velocity)")
        if len(set(loops)) != len(loops):
            raise ConfigError("scheduled_loops", f"lists a loop twice ({list(loops)})")
        fuzzy = {loop: FuzzySchedulerConfig.from_params(values, SECTIONS[loop][0]) for loop in LOOPS}
        rbf = {loop: RbfConfig.from_params(values, SECTIONS[loop][1]) for loop in LOOPS}
        return cls(head["controller"], loops, head["adaptation_enabled"], fuzzy, rbf)


def rbf_seed(rbf: RbfConfig, init_seed: int, loop: str, axis: int) -> int:
    """The seed of one axis's network: the controller-initialisation stream of the config's seed
    and the run's init seed (rfpid_common.seed_streams), spawn key (loop index, axis)."""
    return stream_seed((rbf.seed, int(init_seed)), CONTROLLER_INIT, LOOPS.index(loop), axis)


def capped_rbf_config(rbf: RbfConfig, output_max) -> RbfConfig:
    """``rbf`` with the cap of the gains used, ``gain_max``, raised to what the fuzzy scheduler can
    give by itself (``output_max``: its (kp, ki, kd) maxima). With output scales above 1 (eq. 18) a
    cap below them would clip RFPID's gains where FPID's are not, a handicap of the comparison
    rather than a property of the RBF."""
    return replace(rbf, gain_max=tuple(max(a, float(b)) for a, b in zip(rbf.gain_max, output_max)))


@dataclass
class ChannelInternals:
    """What one axis of a scheduled loop did at its last tick."""

    gains: tuple[float, float, float] = (0.0, 0.0, 0.0)          # used: k0 (+ k1)
    k0: tuple[float, float, float] = (0.0, 0.0, 0.0)             # fuzzy output
    k1: tuple[float, float, float] = (0.0, 0.0, 0.0)             # RBF compensation
    rule_activations: np.ndarray | None = None
    rbf_jacobian: float = 0.0
    identification_error: float = 0.0
    rbf_resets: int = 0


class ChannelSchedule:
    """The gain schedule of one loop (three axes): a ``GainSchedule`` callable for PositionLoop.

    ``pids`` are the loop's own PidAxis objects: in PID mode their gains are the ones used."""

    def __init__(self, loop: str, pids, rule_base: RuleBase, config: GainScheduleConfig, mode: str,
                 dt_s: float, seed: int):
        self.loop = loop
        self.pids = pids
        self.rule_base = rule_base
        self.dt_s = float(dt_s)
        rbf_config = config.rbf[loop]
        # Each axis's network gets its own centres (rbf_seed).
        self.rbf = [RbfGainCompensator(rbf_config, seed=rbf_seed(rbf_config, seed, loop, axis)) for axis in range(AXES)]
        self.apply_config(config, mode)
        self.last = [ChannelInternals(gains=self._pid_gains(axis)) for axis in range(3)]

    def apply_config(self, config: GainScheduleConfig, mode: str | None = None) -> None:
        """Take what may change while flying: the mode (``mode`` overrides the config's), adaptation,
        the fuzzy ranges and scales of eq. (18), the RBF rates and bounds. The rule base and the
        networks' structure are fixed for a run."""
        self.mode = mode or config.controller
        self.adaptation_enabled = config.adaptation_enabled
        self.fuzzy = FuzzyGainScheduler(self.rule_base, config.fuzzy[self.loop])
        # The gains used are capped at rbf.gain_max raised to what the fuzzy scheduler can give.
        rbf = capped_rbf_config(config.rbf[self.loop], self.fuzzy.output_max)
        for net in self.rbf:
            net.config = rbf

    def _pid_gains(self, axis: int) -> tuple[float, float, float]:
        pid = self.pids[axis]
        return (pid.kp, pid.ki, pid.kd)

    def reset_rbf(self) -> None:
        for net in self.rbf:
            net.reset()

    def __call__(self, axis: int, e: float, e_rate: float, e_integral: float,
                 y_out: float) -> tuple[float, float, float]:
        if self.mode == "pid":
            gains = self._pid_gains(axis)
            self.last[axis] = ChannelInternals(gains=gains)
            return gains
        k0 = self.fuzzy.infer(e, e_rate)
        info = ChannelInternals(gains=k0, k0=k0, rule_activations=self.fuzzy.rule_activations,
                                rbf_resets=self.rbf[axis].resets)
        if self.mode == "rfpid" and self.adaptation_enabled:
            step = self.rbf[axis].step(e, e_integral, e_rate, y_out, k0, self.dt_s)
            info.gains, info.k1 = step.gains, step.k1
            info.rbf_jacobian, info.identification_error, info.rbf_resets = (
                step.rbf_jacobian, step.identification_error, step.resets)
        self.last[axis] = info
        return info.gains


class BatchGainSchedule:
    """The gains of one scheduled loop for N vehicles: ``schedule(e, e_rate, e_integral, y_out)``
    with (N, 3) arrays returns (kp, ki, kd), each (N, 3).

    The rows of its fuzzy scheduler (§III, eq. 17-18) and RBF compensators (§IV, eq. 19-27) are the
    (vehicle, axis) channels, vehicle-major (row = 3·vehicle + axis). ``fpid`` returns the fuzzy gains
    k0, ``rfpid`` k0 + k1 from the RBF step (or k0 alone with adaptation off), exactly as
    ChannelSchedule does per axis; a batch holds one mode (the engine groups flights by it)."""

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
            output_max = self.fuzzy.output_max
            rbf_configs, seeds = [], []
            for v, (config, init_seed) in enumerate(zip(configs, init_seeds)):
                rbf = config.rbf[loop]
                for axis in range(AXES):
                    rbf_configs.append(capped_rbf_config(rbf, output_max[AXES * v + axis]))
                    seeds.append(rbf_seed(rbf, init_seed, loop, axis))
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


def load_rule_bases(config: GainScheduleConfig, config_dir: str | Path) -> dict[str, RuleBase]:
    """The fuzzy rule base of each scheduled loop (ConfigError naming the file if one is bad)."""
    return {loop: load_rule_base(config.fuzzy[loop].rules_path(config_dir)) for loop in config.scheduled_loops}


def build_schedules(config: GainScheduleConfig, rule_bases: Mapping[str, RuleBase], position_loop, seed: int,
                    controller: str | None = None) -> dict[str, ChannelSchedule]:
    """Attach a ChannelSchedule to each loop of ``position_loop`` (a PositionLoop) that the
    config schedules, and return them by loop name. ``controller`` overrides the config's mode."""
    mode = controller or config.controller
    if mode not in CONTROLLERS:
        raise ConfigError("controller", f"must be one of {', '.join(CONTROLLERS)} (got {mode!r})")
    schedules = {}
    pids = {"position": position_loop.position_pid, "velocity": position_loop.velocity_pid}
    for loop in config.scheduled_loops:
        schedules[loop] = ChannelSchedule(loop, pids[loop], rule_bases[loop], config, mode, position_loop.dt_s,
                                          seed=seed)
    position_loop.gain_schedule = schedules.get("position")
    position_loop.velocity_gain_schedule = schedules.get("velocity")
    return schedules
