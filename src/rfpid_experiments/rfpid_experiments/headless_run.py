"""A closed-loop flight without DDS: plant, route and cascade in one process.

This is the reference schedule of a lockstep tick k (t_k = k · tick_s); the
node graph reproduces it message by message:

1. the plant's state at t_k is measured (the scenario's sensor model: noise, latency);
2. every ``ticks_per_position_update`` ticks the position loop reads the
   reference at t_k and the state, and updates the attitude setpoint (a
   non-finite reference ends the flight failed, with its reason: the route was
   validated before the flight, but a caller may swap in a route of its own);
3. the attitude loop turns the state and the latest setpoint into rotor
   speed commands;
4. the plant holds that command for one tick (``physics_steps_per_tick`` RK4
   steps) and reaches t_{k+1};
5. the flight envelope is checked; a violation ends the run with its reason.

The flight's set-up (:class:`~rfpid_experiments.flight_setup.RunSetup`) comes from
:mod:`rfpid_experiments.flight_setup`. The controllers see the plant only through its odometry
(:class:`~rfpid_common.state_estimate.StateEstimate`), exactly as the nodes do; the metrics
score the true state. The scenario (``config/scenarios/``, :mod:`rfpid_experiments.scenarios`)
lays its plant disturbances over the files, after the variant's layers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from rfpid_control.controller_plugins import LawContext, Measured, PluginError, build_law, law_of
from rfpid_control.gain_schedule import build_schedules
from rfpid_experiments import scenarios
from rfpid_experiments.flight_metrics import METRIC_KEYS, FlightSamples
from rfpid_experiments.flight_outcome import judge_flight
from rfpid_experiments.flight_setup import RunSetup, actuator_limits, load_run_setup, obstacle_boxes, tracking_from_s
from rfpid_trajectory.route_validation import non_finite_field


@dataclass
class RunResult:
    setup: RunSetup
    status: str                 # "ok", or why the flight failed
    samples: FlightSamples
    metrics: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The JSON object of ``rfpid run --json``; metrics are null when the flight failed."""
        s = self.setup
        out = {"case": s.case, "controller": s.controller,
               "scenario": s.scenario.name if s.scenario else scenarios.NOMINAL,
               "seed": s.seed, "init_seed": s.init_seed,
               "sim_duration_s": float(self.samples.t_s[-1]) if len(self.samples.t_s) else 0.0,
               "status": self.status}
        for k in METRIC_KEYS:
            out[k] = self.metrics.get(k) if self.status == "ok" else None
        return out


class ClosedLoop:
    """Plant + route + the two loops' laws for one :class:`RunSetup`; ``run()`` flies it. A law
    that breaks (:class:`~rfpid_control.controller_plugins.PluginError`, when built or in flight)
    fails the flight with its line."""

    def __init__(self, setup: RunSetup):
        self.setup = setup
        t = setup.timing
        self.plant = setup.disturbances.plant(setup.airframe, t.physics_rate_hz, setup.seed)
        self.sensor = setup.disturbances.sensor_model(setup.seed)
        self.route = setup.route
        self.broken: str | None = None
        self.schedules: dict = {}
        try:
            self.position_loop, self.attitude_loop = build_laws(setup)
        except PluginError as err:
            self.broken = str(err)
            return
        if "fpid" in law_of("position", setup.position.law).gain_sources:
            self.schedules = build_schedules(setup.schedule, setup.rule_bases, self.position_loop.law,
                                             setup.init_seed, controller=setup.mode)

    def run(self, on_tick: Callable[[int, int], None] | None = None) -> RunResult:
        s = self.setup
        logs: tuple[list, ...] = ([], [], [], [], [], [], [])
        if self.broken is not None:
            status = self.broken
        else:
            try:
                status = self._fly(logs, on_tick)
            except PluginError as err:   # the law broke in flight: the ticks logged so far are kept
                status = str(err)
        log_t, log_p, log_ref, log_eul, log_sp, log_cmd, log_thrust = logs
        samples = FlightSamples(   # shaped also when no tick was flown (a law that could not be built)
            t_s=np.array(log_t, dtype=float), position_m=np.array(log_p, dtype=float).reshape(-1, 3),
            reference_m=np.array(log_ref, dtype=float).reshape(-1, 3),
            euler_rad=np.array(log_eul, dtype=float).reshape(-1, 3),
            euler_setpoint_rad=np.array(log_sp, dtype=float).reshape(-1, 3),
            rotor_command_radps=np.array(log_cmd, dtype=float).reshape(-1, 4),
            thrust_setpoint_n=np.array(log_thrust, dtype=float))
        # The plant's status, then lost track and non-finite metrics, judged on the samples as the
        # launcher and `rfpid analyze` judge them (rfpid_experiments.flight_outcome).
        outcome = judge_flight(status, samples, s.tracking, actuator_limits(s), obstacle_boxes(s.route),
                               tracking_from_s(s.route))
        return RunResult(setup=s, status=outcome.status, samples=samples,
                         metrics=outcome.metrics if outcome.status == "ok" else {})

    def _fly(self, logs: tuple[list, ...], on_tick) -> str:
        """The tick loop (module docstring), logging into ``logs``; returns the flight's status."""
        s, plant = self.setup, self.plant
        tick_s = s.timing.tick_s
        every = s.timing.ticks_per_position_update
        n_ticks = int(round(s.duration_s / tick_s))
        log_t, log_p, log_ref, log_eul, log_sp, log_cmd, log_thrust = logs
        reads = set(self.position_loop.reads) | set(self.attitude_loop.reads)
        sp, measured, cmd = None, (), [0.0] * 4   # measured: update's third argument, for laws that read more
        for k in range(n_ticks + 1):
            t_k = k * tick_s
            truth = plant.estimate()
            est = self.sensor.measure(truth, plant.on_ground)
            if reads:   # what the plant node publishes on imu and rotor_speeds at this tick
                measured = (Measured(plant.specific_force_body() if "imu" in reads else None,
                                     tuple(plant.rotor_speeds_radps) if "rotor_speeds" in reads else None),)
            ref = self.route.sample(t_k)
            bad = non_finite_field(ref)
            if bad is not None:  # a route gone bad in flight (e.g. a user's Route): failed, never a NaN setpoint
                return f"reference: non-finite {bad} at t={t_k:.3f} s"
            if k % every == 0:
                sp = self.position_loop.update(est, ref, *measured)
            cmd = self.attitude_loop.update(est, sp, *measured)
            log_t.append(t_k)
            log_p.append(truth.position_m)
            log_ref.append(ref.position_m)
            log_eul.append(truth.euler_rad)
            log_sp.append(sp.euler_rad)
            log_cmd.append(cmd)
            log_thrust.append(sp.thrust_n)
            if k == n_ticks:
                break
            plant.advance(cmd, tick_s)
            reason = s.envelope.violation(plant)
            if reason is not None:
                return reason
            if on_tick is not None:
                on_tick(k + 1, n_ticks)
        return "ok"


def build_laws(setup: RunSetup) -> tuple:
    """(position law, attitude law) that ``setup``'s ``law`` parameters name, each a
    :class:`~rfpid_control.controller_plugins.CheckedLaw` (PluginError when one cannot be built)."""
    t = setup.timing
    position = LawContext(setup.position.law, "position", setup.position_values, setup.position, setup.airframe,
                          1.0 / t.position_rate_hz, setup.init_seed)
    attitude = LawContext(setup.attitude.law, "attitude", setup.attitude_values, setup.attitude, setup.airframe,
                          t.tick_s, setup.init_seed)
    return build_law("position", position, setup.mode), build_law("attitude", attitude)


def run_flight(config_dir: Path, case: str, controller: str, seed: int = 0,
               duration_s: float | None = None, *, init_seed: int | None = None,
               overrides: Mapping[str, Any] | None = None, scenario: str = scenarios.NOMINAL) -> RunResult:
    """Load, validate and fly one headless run."""
    return ClosedLoop(load_run_setup(config_dir, case, controller, seed, duration_s, init_seed=init_seed,
                                     overrides=overrides, scenario=scenario)).run()


__all__ = ["ClosedLoop", "RunResult", "build_laws", "run_flight"]
