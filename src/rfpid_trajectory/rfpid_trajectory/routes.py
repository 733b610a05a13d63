"""One entry point for the three routes of the paper's §V: ``make_route``.

``SPECS`` is the parameter table of the trajectory node (``config/routes.yaml``,
section ``trajectory``): the take-off climb and each route's section.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params

from . import figure8, saddle, takeoff, urban
from .figure8 import Figure8Config, Figure8Route
from .reference import Route
from .saddle import SaddleConfig, SaddleRoute
from .takeoff import TakeoffRoute
from .urban import UrbanConfig, UrbanRoute

CASES: tuple[str, ...] = ("figure8", "saddle", "urban")
SPECS: tuple[ParamSpec, ...] = takeoff.SPECS + figure8.SPECS + saddle.SPECS + urban.SPECS


def make_route(case: str, params: Mapping[str, Any] | None, config_dir: str | Path) -> Route:
    """The route of ``case`` (figure8, saddle or urban) from a ``ros__parameters`` mapping.

    Every key of ``params`` must be in ``SPECS`` (a typo is refused, not
    defaulted); ``config_dir`` resolves ``urban.obstacles_file``.
    """
    if case not in CASES:
        raise ConfigError("case", f"must be one of {', '.join(CASES)} (got {case!r})")
    values = parse_params(SPECS, params)
    takeoff_s = values["takeoff_s"]
    if case == "figure8":
        return TakeoffRoute(Figure8Route(Figure8Config.from_params(values)), takeoff_s)
    if case == "saddle":
        return TakeoffRoute(SaddleRoute(SaddleConfig.from_params(values)), takeoff_s)
    return UrbanRoute.plan(UrbanConfig.from_params(values), config_dir, takeoff_s)
