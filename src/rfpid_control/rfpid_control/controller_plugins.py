"""Controller plug-ins, interface version 1: how a control law joins the project.

A plug-in is a :class:`ControllerPlugin` that an installed distribution names in the entry-point
group ``rfpid.controllers`` (``pyproject.toml``: ``[project.entry-points."rfpid.controllers"]
NAME = "module:OBJECT"``). It gives a *position law* (state estimate + reference sample →
attitude setpoint and collective thrust, at ``position_rate_hz``), an *attitude law* (state
estimate + attitude setpoint → four rotor speed commands, at ``attitude_rate_hz``), or both.
The position-loop and attitude-loop nodes, the headless loop and the batch engine choose the law
of each loop by its ``law`` parameter, which names a plug-in; the project's own laws
(``cascade``, paper eq. 10–16 with FPID/RFPID scheduling; ``se3``, Lee et al. 2010) are
registered in the same group (:mod:`rfpid_control.builtin_controllers`), so there is no second
path for ours. docs/writing_a_controller.md walks through writing one.

Stable in version 1 (a plug-in states ``api_version=1``; a later version keeps accepting it):

- :class:`LawContext`, what a law is built from: its loop's parameters (the loop's own limits
  in ``config``, the plug-in's parameters in ``values`` under ``NAME.``), the nominal airframe,
  the loop period and the initialisation seed;
- the law object ``build(context)`` returns: ``update(est, ref) -> AttitudeSetpoint`` (position)
  or ``update(est, sp) -> four rotor speeds [rad/s]`` (attitude); ``reset()`` (clears its
  integrators or estimates; the nodes' ``~/reset_integrators`` service); optionally
  ``telemetry() -> sequence of floats`` in the order of :attr:`ControlLaw.telemetry` and
  ``apply_params(context)`` (without it the plug-in's parameters are fixed for a run);
- :class:`ControlLaw`: ``specs`` (its parameters as ``ParamSpec``, each named ``NAME.…``: YAML
  files, ``--ros-args -p``, SetParameters and their one-line refusals treat them as ours),
  ``telemetry`` (names of recorded values), ``gain_sources`` (which ``controller`` values it can
  fly: only the cascade takes the fuzzy and RBF schedules), ``batch`` (a builder of the law over
  N rows for the batch engine; without one, the flights of the law are flown one by one),
  ``reads`` (what it reads besides the odometry, of :data:`READS`: the plant's ``imu`` and
  ``rotor_speeds`` of the same tick, given to ``update`` as a third argument, :class:`Measured`;
  the loop nodes wait for them as for the odometry; the batch engine gives the ``batch`` form a
  ``Measured`` of the rows' arrays, (N, 3) and (N, 4)), ``batch_key`` (optional: a value of a
  context that must be equal for two flights to share one ``batch`` object, e.g. a law's choice
  among base laws), ``fixed`` (optional: those of its parameters a node refuses to change at run
  time although the law has ``apply_params``);
- :attr:`ControllerPlugin.tuning_space`: ``rfpid tune --controller NAME``'s search space when
  ``config/variants.yaml`` has no variant of that name.

A plug-in that cannot be imported, declares a bad spec, or whose law raises, returns the wrong
shape or a non-finite value raises :class:`PluginError`: one line naming the plug-in and what it
did; a flight it breaks fails with that line as its status.
"""

from __future__ import annotations

import math
import re
import reprlib
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import metadata
from typing import Any, Callable, Mapping, Sequence

from rfpid_common.message_checks import all_finite
from rfpid_common.parameter_spec import ConfigError, ParamSpec
from rfpid_control.position_loop import AttitudeSetpoint

API_VERSION = 1
ENTRY_POINT_GROUP = "rfpid.controllers"
LOOPS = ("position", "attitude")
GAIN_SOURCES = ("pid", "fpid", "rfpid")
#: What a law may read besides the odometry: the plant's ``imu`` (its specific force) and
#: ``rotor_speeds`` (the measured rotor speeds), of the same tick (an INDI law needs both).
READS = ("imu", "rotor_speeds")
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


class PluginError(Exception):
    """A plug-in that does not keep the interface: one line, naming it and what it did."""


@dataclass(frozen=True)
class LawContext:
    """What a law is built from (interface version 1).

    ``values``: every parameter of the loop's node by name (the plug-in's own under ``NAME.``);
    ``config``: the loop's limits (:class:`~rfpid_control.position_loop.PositionLoopConfig` or
    :class:`~rfpid_control.attitude_loop.AttitudeLoopConfig`), which every law flies within so
    that laws are compared inside one actuator envelope; ``airframe``: the nominal
    :class:`~rfpid_common.quadrotor_params.QuadrotorParams` (the controllers' model; the plant may
    differ from it); ``dt_s``: the loop period [s]; ``seed``: the initialisation seed.
    """

    name: str
    loop: str
    values: Mapping[str, Any]
    config: Any
    airframe: Any
    dt_s: float
    seed: int = 0

    def param(self, key: str) -> Any:
        """The plug-in's own parameter ``key`` (``values[f"{name}.{key}"]``)."""
        return self.values[f"{self.name}.{key}"]


@dataclass(frozen=True)
class Measured:
    """What a law that reads more than the odometry gets as ``update``'s third argument: of the
    same tick, the IMU's specific force [m/s², body FLU] (``imu`` in its ``reads``) and the
    measured rotor speeds [rad/s, eq. (3) numbering] (``rotor_speeds``); None where not read. A
    law's ``batch`` form gets them as (N, 3) and (N, 4) arrays, one row per vehicle."""

    specific_force_body_mps2: tuple[float, float, float] | None = None
    rotor_speeds_radps: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class ControlLaw:
    """One loop's law of a plug-in (interface version 1)."""

    build: Callable[[LawContext], Any]
    specs: tuple[ParamSpec, ...] = ()
    telemetry: tuple[str, ...] = ()
    gain_sources: tuple[str, ...] = ("pid",)
    batch: Callable[[Sequence[LawContext]], Any] | None = None
    description: str = ""
    reads: tuple[str, ...] = ()      # of READS: then update(est, arg, measured: Measured)
    batch_key: Callable[[LawContext], Any] | None = None   # flights share one ``batch`` object only if equal
    fixed: tuple[str, ...] = ()      # of its specs: fixed for a run even though it has apply_params


@dataclass(frozen=True)
class ControllerPlugin:
    """A controller plug-in (interface version 1): a position law, an attitude law, or both."""

    name: str
    api_version: int
    position: ControlLaw | None = None
    attitude: ControlLaw | None = None
    tuning_space: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""

    def law(self, loop: str) -> ControlLaw | None:
        return self.position if loop == "position" else self.attitude


@dataclass(frozen=True)
class Installed:
    """One entry of the ``rfpid.controllers`` group: the plug-in, or why it cannot be used."""

    name: str
    origin: str          # the distribution that registers it
    version: str
    plugin: ControllerPlugin | None
    error: str | None


def check_plugin(name: str, plugin: Any) -> ControllerPlugin:
    """``plugin`` if it keeps interface version 1 under entry-point name ``name``; else PluginError."""
    where = f"plug-in {name}"
    if not isinstance(plugin, ControllerPlugin):
        raise PluginError(f"{where}: the entry point gives a {type(plugin).__name__}, not a ControllerPlugin")
    if plugin.api_version != API_VERSION:
        raise PluginError(f"{where}: api_version {plugin.api_version!r}; this RFPID speaks {API_VERSION}")
    if plugin.name != name or not _NAME.match(name):
        raise PluginError(f"{where}: its name {plugin.name!r} must equal the entry-point name and be lower-case "
                          "letters, digits and _")
    if plugin.position is None and plugin.attitude is None:
        raise PluginError(f"{where}: gives neither a position law nor an attitude law")
    for loop in LOOPS:
        law = plugin.law(loop)
        if law is None:
            continue
        if not isinstance(law, ControlLaw) or not callable(law.build):
            raise PluginError(f"{where}: its {loop} law must be a ControlLaw with a callable build")
        for spec in law.specs:
            if not isinstance(spec, ParamSpec) or not spec.name.startswith(name + "."):
                raise PluginError(f"{where}: {loop} parameter {getattr(spec, 'name', spec)!r} must be a ParamSpec "
                                  f"named {name}.<parameter>")
            try:
                spec.check(spec.default)
            except (ConfigError, TypeError) as err:
                raise PluginError(f"{where}: {loop} parameter {spec.name}: its default is refused by its own "
                                  f"spec: {err}") from None
        if len({s.name for s in law.specs}) != len(law.specs):
            raise PluginError(f"{where}: {loop} parameters declared twice")
        if not all(isinstance(t, str) and t for t in law.telemetry) or len(set(law.telemetry)) != len(law.telemetry):
            raise PluginError(f"{where}: {loop} telemetry names must be distinct non-empty strings")
        if not law.gain_sources or set(law.gain_sources) - set(GAIN_SOURCES):
            raise PluginError(f"{where}: {loop} gain_sources must be some of {', '.join(GAIN_SOURCES)}")
        if not isinstance(law.reads, tuple) or set(law.reads) - set(READS):
            raise PluginError(f"{where}: {loop} reads must be a tuple of some of {', '.join(READS)}")
        if not isinstance(law.fixed, tuple) or set(law.fixed) - {s.name for s in law.specs}:
            raise PluginError(f"{where}: {loop} fixed must be a tuple of its own parameters' names")
    if not isinstance(plugin.tuning_space, Mapping):
        raise PluginError(f"{where}: tuning_space must be a mapping of node.parameter to bounds")
    return plugin


@lru_cache(maxsize=1)
def installed() -> dict[str, Installed]:
    """Every entry of ``rfpid.controllers`` in this environment, by name, each loaded and checked
    once per process (a broken one is listed with its error, never raised here)."""
    found: dict[str, Installed] = {}
    for ep in sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        dist = getattr(ep, "dist", None)
        origin = dist.metadata["Name"] if dist is not None else "?"
        version = dist.version if dist is not None else "?"
        if ep.name in found:
            first = found[ep.name]
            found[ep.name] = Installed(ep.name, f"{first.origin}, {origin}", version, None,
                                       f"plug-in {ep.name}: registered twice (by {first.origin} and {origin})")
            continue
        try:
            plugin, error = check_plugin(ep.name, ep.load()), None
        except PluginError as err:
            plugin, error = None, str(err)
        except Exception as err:  # noqa: BLE001 - any failure to import is the plug-in's, reported in one line
            plugin, error = None, f"plug-in {ep.name}: cannot be loaded ({ep.value}): {type(err).__name__}: {err}"
        found[ep.name] = Installed(ep.name, origin, version, plugin, error)
    return found


def plugin(name: str) -> ControllerPlugin:
    """The installed plug-in ``name``; PluginError when it is absent or broken."""
    entry = installed().get(name)
    if entry is None:
        raise PluginError(f"plug-in {name}: not installed (installed: {', '.join(installed()) or 'none'})")
    if entry.plugin is None:
        raise PluginError(entry.error)
    return entry.plugin


def law_of(loop: str, name: str, controller: str = "pid") -> ControlLaw:
    """The ``loop`` law of plug-in ``name`` as the ``law`` parameter chooses it; ConfigError on
    ``law`` (one line) when no working plug-in gives it or it cannot fly gain source ``controller``."""
    try:
        found = plugin(name)
    except PluginError as err:
        raise ConfigError("law", str(err)) from None
    law = found.law(loop)
    if law is None:
        others = [n for n, e in installed().items() if e.plugin is not None and e.plugin.law(loop) is not None]
        raise ConfigError("law", f"plug-in {name} has no {loop} law ({loop} laws installed: {', '.join(others)})")
    if controller not in law.gain_sources:
        raise ConfigError("law", f"{name} has no scheduled gains; set controller: pid (got controller: {controller})")
    return law


def loop_specs(loop: str) -> tuple[ParamSpec, ...]:
    """The parameters of every working plug-in's ``loop`` law (a node declares them all, as it
    declares every law's, so one parameters file serves whichever law flies)."""
    return tuple(s for e in installed().values() if e.plugin is not None and e.plugin.law(loop) is not None
                 for s in e.plugin.law(loop).specs)


def plugin_version(name: str) -> str:
    """``origin==version`` of plug-in ``name`` (what a Dask worker must have the same of)."""
    entry = installed().get(name)
    return f"{entry.origin}=={entry.version}" if entry is not None else "absent"


def build_law(loop: str, context: LawContext, controller: str = "pid") -> "CheckedLaw":
    """The ``loop`` law of plug-in ``context.name`` (the loop's ``law`` parameter) built for
    ``context``, behind :class:`CheckedLaw`; ConfigError on ``law`` when it is not there or cannot
    fly ``controller``, PluginError when building it fails."""
    name = context.name
    law = law_of(loop, name, controller)
    try:
        built = law.build(context)
    except (ConfigError, PluginError):
        raise
    except Exception as err:  # noqa: BLE001 - a plug-in's failure, reported in one line
        raise PluginError(f"plug-in {name}: building its {loop} law raised {type(err).__name__}: {err}") from None
    for method in ("update", "reset"):
        if not callable(getattr(built, method, None)):
            raise PluginError(f"plug-in {name}: its {loop} law object has no {method}() method")
    return CheckedLaw(name, loop, built, law.telemetry, law.reads)


def build_batch_law(loop: str, contexts: Sequence[LawContext]) -> Any:
    """The ``loop`` law of plug-in ``contexts[0].name`` over ``len(contexts)`` rows (its
    ``batch``), or None when the plug-in flies only one vehicle per law object."""
    law = law_of(loop, contexts[0].name)
    if law.batch is None:
        return None
    try:
        return law.batch(list(contexts))
    except (ConfigError, PluginError):
        raise
    except Exception as err:  # noqa: BLE001 - a plug-in's failure, reported in one line
        raise PluginError(f"plug-in {contexts[0].name}: building its {loop} law raised {type(err).__name__}: "
                          f"{err}") from None   # the words of build_law: every engine fails the flight alike


def law_failure(name: str, loop: str, what: str) -> str:
    """The line of a law that broke: ``plug-in NAME: LOOP law: WHAT`` (every engine says the same)."""
    return f"plug-in {name}: {loop} law: {what}"


def bad_output(loop: str, values: Sequence[float] | None, shown: Any, t_s: float) -> str | None:
    """What is wrong with one vehicle's output ``values`` of a ``loop`` law at ``t_s`` (position: the
    setpoint's quaternion w, x, y, z and thrust; attitude: four rotor speeds; None: not numbers of
    that shape, ``shown`` is what came), or None when it is four (five) finite numbers."""
    at = f" at t={t_s:.3f} s"
    if loop == "position":
        if values is None or len(values) != 5:
            return (f"update returned {shown}, not an AttitudeSetpoint (quaternion_wxyz: 4 numbers, thrust_n: a "
                    f"number){at}")
        return None if all_finite(values) else f"update returned a non-finite setpoint {list(values)}{at}"
    if values is None or len(values) != 4:
        return f"update returned {shown}, not four rotor speeds{at}"
    return None if all_finite(values) else f"update returned non-finite rotor speeds {list(values)}{at}"


def _floats(items) -> list[float] | None:
    try:
        return [float(c) for c in items]
    except (TypeError, ValueError):
        return None


class CheckedLaw:
    """A built law whose every output is checked: ``update`` gives an AttitudeSetpoint of four
    finite quaternion components and a finite thrust (position) or four finite rotor speeds
    (attitude), else PluginError (:func:`bad_output`). Other attributes are the law's own (``law``)."""

    def __init__(self, name: str, loop: str, law: Any, telemetry_names: tuple[str, ...], reads: tuple[str, ...] = ()):
        self.name, self.loop, self.law, self.telemetry_names, self.reads = name, loop, law, telemetry_names, reads

    _OWN = frozenset({"name", "loop", "law", "telemetry_names", "reads"})

    def __getattr__(self, attr: str) -> Any:
        return getattr(self.law, attr)

    def __setattr__(self, attr: str, value: Any) -> None:   # the law's own attributes are set on the law
        if attr in CheckedLaw._OWN or hasattr(CheckedLaw, attr):
            object.__setattr__(self, attr, value)
        else:
            setattr(self.law, attr, value)

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as err:  # noqa: BLE001 - the law's failure, reported in one line
            raise PluginError(law_failure(self.name, self.loop, f"{what} raised {type(err).__name__}: {err}")) from None

    def update(self, est, arg, measured: Measured | None = None):
        """The law's output for odometry ``est`` and ``arg`` (the reference, or the attitude
        setpoint), checked; ``measured`` goes to a law that reads more (its ``reads``)."""
        try:
            out = self.law.update(est, arg, measured) if self.reads else self.law.update(est, arg)
        except Exception as err:  # noqa: BLE001 - the law's failure, reported in one line
            raise PluginError(law_failure(self.name, self.loop, f"update raised {type(err).__name__}: {err}")) from None
        isfinite = math.isfinite
        if self.loop == "position":   # the common case first: the loop's own type, finite (~0.5 us)
            if type(out) is AttitudeSetpoint and len(q := out.quaternion_wxyz) == 4 and isfinite(q[0]) \
                    and isfinite(q[1]) and isfinite(q[2]) and isfinite(q[3]) and isfinite(out.thrust_n):
                return out
        elif type(out) is list and len(out) == 4 and isfinite(out[0]) and isfinite(out[1]) and isfinite(out[2]) \
                and isfinite(out[3]):
            return out
        return self._checked(out, est.t_s)

    def _checked(self, out, t_s: float):
        """``out`` as the loop's type, or PluginError saying what is wrong with it."""
        if self.loop == "position":
            q = getattr(out, "quaternion_wxyz", None)
            values = _floats((*q, getattr(out, "thrust_n", None))) if q is not None else None
        else:
            values = _floats(out) if not isinstance(out, (str, bytes)) else None
        problem = bad_output(self.loop, values, reprlib.repr(out), t_s)
        if problem is not None:
            raise PluginError(law_failure(self.name, self.loop, problem))
        if self.loop == "attitude":
            return values
        return AttitudeSetpoint(tuple(values[:4]), values[4])

    def reset(self) -> None:
        self._call("reset", self.law.reset)

    def telemetry(self) -> list[float]:
        """The values named by the law's ``telemetry`` names, now (empty when it names none)."""
        if not self.telemetry_names:
            return []
        out = self._call("telemetry", self.law.telemetry)
        values = _floats(out)
        if values is None or len(values) != len(self.telemetry_names):
            raise PluginError(law_failure(self.name, self.loop, f"telemetry returned {out!r}, not "
                                          f"{len(self.telemetry_names)} numbers ({', '.join(self.telemetry_names)})"))
        return values

    def apply_params(self, context: LawContext) -> bool:
        """Give the law its changed parameters; False when it keeps them fixed for the run."""
        apply = getattr(self.law, "apply_params", None)
        if apply is None:
            return False
        self._call("apply_params", apply, context)
        return True
