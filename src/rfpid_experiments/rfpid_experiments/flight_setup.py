"""The set-up of one flight: every configuration file read and checked, the variant's, tuned file's
and scenario's layers laid over them, the route planned and validated (no rclpy).

:func:`load_run_setup` gives the :class:`RunSetup` that every engine flies: the headless loop
(:mod:`rfpid_experiments.headless_run`), the batch engine, the launcher and the launch file, which
start the node graph from it without importing any loop. Routes are planned and validated once
per process for what they are made of (a compare flies one route with many seeds).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from rfpid_common import quadrotor_params, sim_timing
from rfpid_common.config_files import ConfigFileError, ParameterSet, default_config_dir, installed_config_dir
from rfpid_common.parameter_spec import ConfigError, check_seed, parse_params, reject_unknown, select
from rfpid_common.quadrotor_params import QuadrotorParams, check_true_vehicle
from rfpid_common.sim_timing import MAX_FLIGHT_DURATION_S, SimTiming
from rfpid_control import attitude_loop, controller_plugins, gain_schedule, position_loop
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.controller_plugins import law_of
from rfpid_control.fuzzy_scheduler import RuleBase
from rfpid_control.gain_schedule import GainScheduleConfig, load_rule_bases
from rfpid_control.position_loop import PositionLoopConfig
from rfpid_experiments import scenarios, variants
from rfpid_experiments.flight_metrics import SETTLE_AFTER_TAKEOFF_S, ActuatorLimits
from rfpid_experiments.scenarios import Scenario
from rfpid_experiments.variants import TunedFile
from rfpid_sim import disturbances, flight_envelope, tracking_envelope
from rfpid_sim.disturbances import Disturbances
from rfpid_sim.flight_envelope import FlightEnvelope
from rfpid_sim.tracking_envelope import TrackingEnvelope
from rfpid_trajectory import routes
from rfpid_trajectory.planner import PlanningError
from rfpid_trajectory.route_validation import validate_route, vehicle_limits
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
    configuration (:func:`_shipped_values`); with nothing to compare with, nothing is named."""
    shipped = _shipped_values(params.config_dir)
    if shipped is None:
        return ()
    out = []
    for node, groups in NODE_SPECS.items():
        specs = {s.name: s for g in (*SHARED_SPECS, *groups) for s in g}
        for key, value, file, used, layer in params.replaced(node, layers):
            spec = specs.get(key)
            if spec is None:
                continue
            if spec.check(value) != spec.check(shipped[node].get(key, spec.default)):
                out.append(f"{node}.{key} ({Path(file).name}: {value!r} -> {_short(layer)}: {used!r})")
    return tuple(out)


def _shipped_values(config_dir: Path) -> dict[str, dict[str, Any]] | None:
    """Each node's values in the configuration as installed (the venv's ``share/rfpid_bringup/config``,
    copied by setup also for an editable install), when the flight reads another folder; None when
    it reads that copy itself (nothing to compare with) or there is none."""
    installed = installed_config_dir()
    candidates = [installed] if installed.is_dir() else []
    candidates.append(default_config_dir())
    here = Path(config_dir).resolve()
    for shipped in candidates:
        try:
            if shipped.is_dir() and shipped.resolve() != here:
                return _read_shipped(str(shipped.resolve()))
        except (OSError, ConfigFileError):
            return None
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


def obstacle_boxes(route) -> list | None:
    """(min, max) corners of the route's obstacles (urban), else None."""
    obstacle_map = getattr(route, "obstacle_map", None)
    return [(b.min_m, b.max_m) for b in obstacle_map.boxes] if obstacle_map is not None else None


def tracking_from_s(route) -> float:
    """Where a flight's tracking phase starts [s]: the end of the route's take-off climb (0 for a route
    without one) plus :data:`~rfpid_experiments.flight_metrics.SETTLE_AFTER_TAKEOFF_S`."""
    return float(getattr(route, "takeoff_s", 0.0)) + SETTLE_AFTER_TAKEOFF_S


def actuator_limits(s: RunSetup) -> ActuatorLimits:
    f_max = s.airframe.max_thrust_n
    return ActuatorLimits(s.airframe.rotor_speed_max_radps, s.position.thrust_min_fraction * f_max,
                          s.position.thrust_max_fraction * f_max, s.airframe.hover_rotor_speed_radps)



__all__ = ["NODE_SPECS", "SHARED_SPECS", "RunSetup", "actuator_limits", "load_run_setup", "node_values",
           "obstacle_boxes", "replaced_note"]
