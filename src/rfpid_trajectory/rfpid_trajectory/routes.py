"""One entry point for every route: ``make_route``.

``TEST_CASES`` are the three routes of the paper's §V, on which the controllers
are compared; ``TRAINING_CASES`` (``training``) are the routes they are tuned
on, never a test route; ``USER_CASES`` fly a route the user describes in a file
(``waypoints``). ``CASES`` is all of them, test routes first: what a flight
accepts. Anything that defaults to "all cases" for a comparison uses
``TEST_CASES``.

``SPECS`` is the parameter table of the trajectory node (``config/routes.yaml``,
section ``trajectory``): the take-off climb, each route's section and the route
validation's margin (``route_validation``, which every flight runs on the route
before it flies).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params

from . import figure8, route_validation, saddle, stop, takeoff, training, urban, waypoints
from .figure8 import Figure8Config, Figure8Route
from .reference import Route
from .saddle import SaddleConfig, SaddleRoute
from .stop import with_stop
from .takeoff import TakeoffRoute
from .urban import UrbanConfig, UrbanRoute

TEST_CASES: tuple[str, ...] = ("figure8", "saddle", "urban")
TRAINING_CASES: tuple[str, ...] = ("train_steps", "train_circle", "train_lissajous", "train_corners")
USER_CASES: tuple[str, ...] = ("waypoints",)
CASES: tuple[str, ...] = TEST_CASES + TRAINING_CASES + USER_CASES
SPECS: tuple[ParamSpec, ...] = (takeoff.SPECS + stop.SPECS + figure8.SPECS + saddle.SPECS + urban.SPECS
                                + training.SPECS + waypoints.SPECS + route_validation.SPECS)


def make_route(case: str, params: Mapping[str, Any] | None, config_dir: str | Path) -> Route:
    """The route of ``case`` (one of ``CASES``) from a ``ros__parameters`` mapping.

    Every key of ``params`` must be in ``SPECS`` (a typo is refused, not
    defaulted); ``config_dir`` resolves ``urban.obstacles_file``, ``waypoints.file`` and
    ``waypoints.obstacles_file``. The route is not validated here: callers that fly it run
    ``route_validation.validate_route`` with the vehicle's limits.
    """
    if case not in CASES:
        raise ConfigError("case", f"must be one of {', '.join(CASES)} (got {case!r})")
    values = parse_params(SPECS, params)
    takeoff_s, stop_s = values["takeoff_s"], values["stop_s"]
    if case == "figure8":
        return TakeoffRoute(with_stop(Figure8Route(Figure8Config.from_params(values)), stop_s), takeoff_s)
    if case == "saddle":
        return TakeoffRoute(with_stop(SaddleRoute(SaddleConfig.from_params(values)), stop_s), takeoff_s)
    if case in TRAINING_CASES:
        return TakeoffRoute(with_stop(training.make_training_route(case, values), stop_s), takeoff_s)
    if case == "waypoints":
        return waypoints.make_waypoint_route(values, config_dir, takeoff_s)
    return UrbanRoute.plan(UrbanConfig.from_params(values), config_dir, takeoff_s)
