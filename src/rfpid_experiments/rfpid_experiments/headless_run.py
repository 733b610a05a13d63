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

The controllers see the plant only through its odometry
(:class:`~rfpid_common.state_estimate.StateEstimate`), exactly as the nodes do; the metrics
score the true state. The scenario (``config/scenarios/``, :mod:`rfpid_experiments.scenarios`)
lays its plant disturbances over the files, after the variant's layers.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from rfpid_common.config_files import ConfigFileError, ParameterSet, default_config_dir
from rfpid_common.parameter_spec import ConfigError, check_seed, parse_params, reject_unknown, select
from rfpid_common.quadrotor_params import QuadrotorParams, check_true_vehicle
from rfpid_common.sim_timing import MAX_FLIGHT_DURATION_S, SimTiming
from rfpid_control import attitude_loop, controller_plugins, gain_schedule, position_loop
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.controller_plugins import LawContext, Measured, PluginError, build_law, law_of
from rfpid_control.fuzzy_scheduler import RuleBase
from rfpid_control.gain_schedule import CONTROLLERS, GainScheduleConfig, build_schedules, load_rule_bases
from rfpid_control.position_loop import PositionLoopConfig
from rfpid_experiments import scenarios, variants
from rfpid_experiments.flight_metrics import METRIC_KEYS, ActuatorLimits, FlightSamples
from rfpid_experiments.flight_outcome import judge_flight
from rfpid_experiments.scenarios import Scenario
from rfpid_experiments.variants import TunedFile
from rfpid_common import quadrotor_params, sim_timing
from rfpid_sim import disturbances, flight_envelope, tracking_envelope
from rfpid_sim.disturbances import Disturbances
from rfpid_sim.flight_envelope import FlightEnvelope
from rfpid_sim.tracking_envelope import TrackingEnvelope
from rfpid_trajectory import routes
from rfpid_trajectory.planner import PlanningError
from rfpid_trajectory.route_validation import non_finite_field, validate_route, vehicle_limits
from rfpid_trajectory.routes import CASES
from rfpid_trajectory.urban import UrbanConfig

# Parameters every node receives through the `/**` sections.
SHARED_SPECS = (quadrotor_params.SPECS, sim_timing.SPECS)
NODE_SPECS = {
    "plant": (flight_envelope.SPECS, tracking_envelope.SPECS, disturbances.SPECS),
    "position_loop": (position_loop.SPECS, gain_schedule.SPECS, controller_plugins.loop_specs("position")),
    "attitude_loop": (attitude_loop.SPECS, controller_plugins.loop_specs("attitude")),
    "trajectory": (routes.SPECS,),
}


# Planned and validated routes of this process, by what they are made of: a compare or a tuning run
# flies one route with many seeds and gains, and planning (urban: 0.7 s) and validating (0.2 s, a
# sample per tick) it again for each flight cost more than a short flight does. Routes are pure
# functions of time, so flights may share one.
ROUTE_CACHE_SIZE = 32
_ROUTE_FILES = ("urban.obstacles_file", "waypoints.file", "waypoints.obstacles_file")
_planned: OrderedDict[tuple, Any] = OrderedDict()
_validated: OrderedDict[tuple, None] = OrderedDict()


def _remember(cache: OrderedDict, key: tuple, value: Any) -> None:
    cache[key] = value
    while len(cache) > ROUTE_CACHE_SIZE:
        cache.popitem(last=False)


def _planned_route(case: str, values: Mapping[str, Any], config_dir: Path) -> tuple[tuple, Any]:
    """(key, route) of ``routes.make_route``, planned once per key: the case, the route's parameters
    and the size and modification time of each file they name (an edited file is planned anew)."""
    stamps = []
    for name in _ROUTE_FILES:
        if values.get(name):
            path = Path(values[name]) if Path(values[name]).is_absolute() else config_dir / values[name]
            try:
                stat = path.stat()
                stamps.append((str(path), stat.st_mtime_ns, stat.st_size))
            except OSError:   # make_route says what is wrong with it
                stamps.append((str(path), None, None))
    key = (case, repr(sorted(values.items())), str(config_dir), tuple(stamps))
    if key not in _planned:
        _remember(_planned, key, routes.make_route(case, values, config_dir))
    return key, _planned[key]


def _validate_once(route_key: tuple, route: Any, limits: Any, *, name: str, tick_s: float) -> None:
    """``validate_route`` of a route from :func:`_planned_route`, once per route, limits and tick
    (a refusal is raised again each time: only passes are remembered)."""
    key = (route_key, limits, name, tick_s)
    if key not in _validated:
        validate_route(route, limits, name=name, tick_s=tick_s)
        _remember(_validated, key, None)


@dataclass(frozen=True)
class RunSetup:
    """Everything a flight needs, validated."""

    case: str
    controller: str             # the variant flown (config/variants.yaml)
    mode: str                   # its controller: pid, fpid or rfpid
    seed: int                   # disturbance (air drag, turbulence) and sensor-noise streams
    init_seed: int              # controller-initialisation stream (RBF centres)
    duration_s: float
    airframe: QuadrotorParams   # the nominal airframe, the controllers' model
    disturbances: Disturbances  # what the scenario changes in the plant
    timing: SimTiming
    envelope: FlightEnvelope
    position: PositionLoopConfig
    schedule: GainScheduleConfig
    rule_bases: dict[str, RuleBase]
    attitude: AttitudeLoopConfig
    position_values: dict       # the position loop's parameters (its law's own under "<law>.")
    attitude_values: dict       # the attitude loop's parameters
    route: Any  # rfpid_trajectory Route
    config_dir: Path
    layers: tuple = ()          # what the variant, its tuned file, the scenario and the caller lay over the files
    tuned: TunedFile | None = None
    scenario: Scenario | None = None
    tracking: TrackingEnvelope = TrackingEnvelope()  # lost track: checked on the samples after the flight
    replaced: tuple[str, ...] = ()  # values a user set in the files that the variant or its tuned file replace


def load_run_setup(config_dir: Path, case: str, controller: str, seed: int = 0,
                   duration_s: float | None = None, *, init_seed: int | None = None,
                   overrides: Mapping[str, Any] | None = None, use_tuned: bool = True,
                   scenario: str = scenarios.NOMINAL) -> RunSetup:
    """Read and validate ``config_dir`` for one flight of variant ``controller`` in ``scenario``.
    ``seed`` drives the disturbance and sensor noise, ``init_seed`` (default ``seed``) the
    controller's initialisation; ``overrides`` ({"node.parameter": value}) go on top of
    everything; ``use_tuned=False`` leaves out the variant's tuned file. Raises ConfigFileError
    (one line), also for a route refused before the flight (``rfpid_trajectory.route_validation``:
    non-finite, outside the flight volume, too close to an obstacle, beyond the position loop's
    limits)."""
    if case not in CASES:
        raise ConfigFileError(f"case: unknown case {case!r} (expected one of {', '.join(CASES)})")
    if duration_s is not None and not (math.isfinite(duration_s) and 0.0 < duration_s <= MAX_FLIGHT_DURATION_S):
        raise ConfigFileError(f"duration: must be a positive number of seconds, at most {MAX_FLIGHT_DURATION_S:g} "
                              f"(one hour of sim time; got {duration_s!r})")
    for key, value in (("seed", seed), ("init_seed", init_seed)):
        if value is not None:
            try:
                check_seed(key, value)
            except ConfigError as err:
                raise ConfigFileError(str(err)) from None
    chosen = variants.variant(config_dir, controller)
    layers = variants.parameter_layers(config_dir, chosen, use_tuned)
    variant_layers = range(len(layers))   # the variant's overrides and its tuned file
    flown = scenarios.load(config_dir, scenario)
    if flown.layer() is not None:
        layers.append(flown.layer())
    if overrides:
        layers.append(("overrides", variants.dotted_overrides(overrides)))
    # The configuration files alone first: a value they refuse is refused also where a variant,
    # a tuned file or a scenario lays another over it (each file is valid as a file).
    params = ParameterSet(config_dir, overrides=layers)
    _node_configs(params.files_only())
    configs = _node_configs(params)
    airframe, disturbed, timing, schedule, position = (configs[k] for k in (
        "airframe", "disturbances", "timing", "schedule", "position"))

    def plan(values):
        try:
            return _planned_route(case, select(values, routes.SPECS), Path(config_dir))
        except PlanningError as err:  # no route through the obstacles: the obstacles file is to blame
            obstacles = Path(UrbanConfig.from_params(select(values, routes.SPECS)).obstacles_file)
            raise ConfigFileError(f"{obstacles if obstacles.is_absolute() else Path(config_dir) / obstacles}: "
                                  f"no urban route: {err}") from None

    route_key, route = params.build("trajectory", plan)

    def check_route_length(_):
        if duration_s is None and route.duration_s > MAX_FLIGHT_DURATION_S:  # the flight would last as long
            key = f"{case}.duration_s" if any(s.name == f"{case}.duration_s" for s in routes.SPECS) else "case"
            raise ConfigError(key, f"the {case} route lasts {route.duration_s:g} s, longer than a flight may "
                                   f"({MAX_FLIGHT_DURATION_S:g} s of sim time)")

    params.build("trajectory", check_route_length)
    params.build("position_loop", lambda _: law_of("position", position.law, chosen.controller))
    try:  # before anything flies: the whole route against the volume, the obstacles, the vehicle's limits
        _validate_once(route_key, route, vehicle_limits(params.node("plant"), params.node("position_loop"),
                                                        params.node("trajectory")),
                       name=case, tick_s=timing.tick_s)
    except ConfigError as err:
        raise ConfigFileError(str(err)) from None
    try:
        rule_bases = load_rule_bases(schedule, config_dir)
    except ConfigError as err:
        raise ConfigFileError(str(err)) from None
    return RunSetup(
        case=case, controller=controller, mode=chosen.controller, seed=int(seed),
        init_seed=int(seed if init_seed is None else init_seed),
        duration_s=float(duration_s) if duration_s is not None else float(route.duration_s),
        airframe=airframe, timing=timing, disturbances=disturbed, envelope=configs["envelope"],
        position=position, schedule=schedule, rule_bases=rule_bases, attitude=configs["attitude"],
        position_values=node_values(params, "position_loop"), attitude_values=node_values(params, "attitude_loop"),
        route=route, config_dir=Path(config_dir), layers=tuple(layers),
        tuned=variants.load_tuned(config_dir, chosen.tuned) if use_tuned else None, scenario=flown,
        tracking=configs["tracking"], replaced=_user_values_replaced(params, variant_layers),
    )


def _node_configs(params: ParameterSet) -> dict[str, Any]:
    """Every config the nodes build from ``params``, each value checked in the layer that sets it
    (ConfigFileError naming that file or layer), unknown keys and sections refused."""
    params.check_sections(tuple(NODE_SPECS))
    for node, specs in NODE_SPECS.items():
        params.check_values(node, [spec for group in (*SHARED_SPECS, *specs) for spec in group])
        params.build(node, lambda values, specs=specs: reject_unknown(values, *SHARED_SPECS, *specs))
    airframe = params.build("plant", QuadrotorParams.from_params)
    disturbed = params.build("plant", Disturbances.from_params)
    params.build("plant", lambda _: check_true_vehicle(airframe, disturbed.mismatch))
    return {"airframe": airframe, "disturbances": disturbed, "timing": params.build("plant", SimTiming.from_params),
            "envelope": params.build("plant", FlightEnvelope.from_params),
            "tracking": params.build("plant", TrackingEnvelope.from_params),
            "schedule": params.build("position_loop", GainScheduleConfig.from_params),
            "position": params.build("position_loop", PositionLoopConfig.from_params),
            "attitude": params.build("attitude_loop", AttitudeLoopConfig.from_params),
            "attitude_law": params.build("attitude_loop", lambda v: law_of("attitude", v.get("law", "cascade")))}


def _user_values_replaced(params: ParameterSet, layers: range) -> tuple[str, ...]:
    """``node.key (file: value -> layer: value)`` for each value a user set in a configuration file
    that the variant's overrides or tuned file replace: the edit does not fly, and ``rfpid run`` /
    ``launch`` / ``compare`` say so once. A user's value is one that differs from the shipped
    configuration (the installed ``config/``, when the flight reads another folder; else the
    parameter's default)."""
    shipped = _shipped_values(params.config_dir)
    out = []
    for node, groups in NODE_SPECS.items():
        specs = {s.name: s for g in (*SHARED_SPECS, *groups) for s in g}
        for key, value, file, used, layer in params.replaced(node, layers):
            spec = specs.get(key)
            if spec is None:
                continue
            reference = shipped[node].get(key, spec.default) if shipped is not None else spec.default
            if spec.check(value) != spec.check(reference):
                out.append(f"{node}.{key} ({Path(file).name}: {value!r} -> {_short(layer)}: {used!r})")
    return tuple(out)


def _shipped_values(config_dir: Path) -> dict[str, dict[str, Any]] | None:
    """Each node's values in the installed configuration files, or None when ``config_dir`` is that
    folder (or there is none)."""
    shipped = default_config_dir()
    try:
        if not shipped.is_dir() or shipped.resolve() == Path(config_dir).resolve():
            return None
        return _read_shipped(str(shipped.resolve()))
    except (OSError, ConfigFileError):
        return None


@lru_cache(maxsize=4)
def _read_shipped(folder: str) -> dict[str, dict[str, Any]]:
    files = ParameterSet(Path(folder))
    return {node: files.node(node) for node in NODE_SPECS}


def _short(source) -> str:
    """A layer as a note names it: ``tuned/pid.yaml``, ``variants.yaml (variant pid_ff)``."""
    path, _, rest = str(source).partition(" (")
    name = f"tuned/{Path(path).name}" if Path(path).parent.name == "tuned" else Path(path).name
    return name + (f" ({rest}" if rest else "")


def replaced_note(entries) -> str | None:
    """The one line that tells a user which of their values the variants' layers replace (None: none)."""
    entries = list(dict.fromkeys(entries))
    if not entries:
        return None
    return (f"note: the controller variant replaces {len(entries)} value{'s' if len(entries) > 1 else ''} set in "
            f"the configuration files: {'; '.join(entries)}")


def node_values(params: ParameterSet, node: str) -> dict[str, Any]:
    """Every parameter of node ``node`` by name, defaults filled in (what the node's
    ``SpecParameters`` hold; for a loop, a law's :class:`~rfpid_control.controller_plugins.LawContext`
    values)."""
    groups = (*SHARED_SPECS, *NODE_SPECS[node])
    return parse_params([s for g in groups for s in g], select(params.node(node), *groups))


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
        outcome = judge_flight(status, samples, s.tracking, actuator_limits(s), obstacle_boxes(s.route))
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
                measured = (Measured(plant.specific_force_body(cmd) if "imu" in reads else None,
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


def obstacle_boxes(route) -> list | None:
    """(min, max) corners of the route's obstacles (urban), else None."""
    obstacle_map = getattr(route, "obstacle_map", None)
    return [(b.min_m, b.max_m) for b in obstacle_map.boxes] if obstacle_map is not None else None


def actuator_limits(s: RunSetup) -> ActuatorLimits:
    f_max = s.airframe.max_thrust_n
    return ActuatorLimits(s.airframe.rotor_speed_max_radps, s.position.thrust_min_fraction * f_max,
                          s.position.thrust_max_fraction * f_max, s.airframe.hover_rotor_speed_radps)


def run_flight(config_dir: Path, case: str, controller: str, seed: int = 0,
               duration_s: float | None = None, *, init_seed: int | None = None,
               overrides: Mapping[str, Any] | None = None, scenario: str = scenarios.NOMINAL) -> RunResult:
    """Load, validate and fly one headless run."""
    return ClosedLoop(load_run_setup(config_dir, case, controller, seed, duration_s, init_seed=init_seed,
                                     overrides=overrides, scenario=scenario)).run()


__all__ = ["CASES", "CONTROLLERS", "ClosedLoop", "ConfigError", "RunResult", "RunSetup", "build_laws", "load_run_setup",
           "node_values", "run_flight"]
