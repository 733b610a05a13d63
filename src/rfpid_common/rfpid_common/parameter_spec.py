"""Declared, validated parameters shared by every RFPID package (no rclpy).

Each core config is described once by a tuple of :class:`ParamSpec`. The same
table validates a YAML file read headless (``rfpid run``) and declares the ROS 2
parameters of a node, with descriptions and ranges, so both paths accept and
refuse exactly the same values.

Typing follows ROS 2: the type of a parameter is the type of its default, and
an integer is refused where a double is expected (ROS rejects ``3`` for a
double parameter at start-up; write ``3.0``). Booleans are never numbers.

Keys are dotted names (``figure8.time_scale_s``); nested YAML mappings are
flattened with dots, as ``ros__parameters`` files are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping


class ConfigError(ValueError):
    """A parameter was refused. ``str(err)`` is one line naming the key."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


#: The largest seed: seeds are int parameters of the nodes (``ParamSpec("seed", 0, lo=0, hi=SEED_MAX)``),
#: and every entry point (``rfpid run``, ``launch``, ``compare``, the Python API) checks the seeds
#: it will fly against [0, SEED_MAX] before anything starts.
SEED_MAX = 2**31 - 1


def check_seed(key: str, value: object) -> int:
    """``value`` if it is an integer in [0, SEED_MAX], else a ConfigError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= SEED_MAX:
        raise ConfigError(key, f"must be an integer in [0, 2^31) (got {value!r})")
    return value


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (fixes the type), description, bounds.

    ``lo``/``hi`` bound a number, or every element of a list of numbers;
    ``lo_open``/``hi_open`` make the bound strict. ``length`` fixes the length
    of a list. ``choices`` restricts a string.
    """

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    length: int | None = None
    choices: tuple[str, ...] | None = None

    @property
    def kind(self) -> str:
        """One of ``bool``, ``int``, ``double``, ``string``, ``double_array``, ``string_array``."""
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, (tuple, list)):
            if all(isinstance(x, str) for x in d) and len(d) > 0:
                return "string_array"
            return "double_array"
        raise TypeError(f"{self.name}: unsupported default {d!r}")

    def range_text(self) -> str:
        """Human-readable range, e.g. ``(0, 10]``; empty when unbounded."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.lo is None and self.hi is None:
            return ""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return (f"{'(' if self.lo_open or self.lo is None else '['}{lo}, "
                f"{hi}{')' if self.hi_open or self.hi is None else ']'}")

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to the spec's Python type, or raise ConfigError."""
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(self.name, f"must be true or false (got {value!r})")
            return value
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(self.name, f"must be an integer (got {value!r})")
            self._check_bounds(float(value), value)
            return int(value)
        if kind == "double":
            return self._check_number(value, self.name)
        if kind == "string":
            if not isinstance(value, str):
                raise ConfigError(self.name, f"must be a string (got {value!r})")
            if self.choices and value not in self.choices:
                raise ConfigError(self.name, f"must be {self.range_text()} (got {value!r})")
            return value
        if not isinstance(value, (list, tuple)):
            raise ConfigError(self.name, f"must be a list (got {value!r})")
        if self.length is not None and len(value) != self.length:
            raise ConfigError(self.name, f"must have {self.length} elements (got {len(value)})")
        if kind == "string_array":
            if not all(isinstance(x, str) for x in value):
                raise ConfigError(self.name, f"must be a list of strings (got {value!r})")
            return tuple(value)
        return tuple(self._check_number(x, f"{self.name}[{i}]") for i, x in enumerate(value))

    def _check_number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(where, f"must be a number (got {value!r})")
        if isinstance(value, int):
            raise ConfigError(where, f"must be a floating-point number, write {value}.0 "
                                     f"(ROS 2 refuses an integer for a double)")
        if not math.isfinite(value):
            raise ConfigError(where, f"must be finite (got {value!r})")
        self._check_bounds(float(value), value, where)
        return float(value)

    def _check_bounds(self, x: float, shown: Any, where: str | None = None) -> None:
        where = where or self.name
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            raise ConfigError(where, f"must be in {self.range_text()} (got {shown!r})")
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            raise ConfigError(where, f"must be in {self.range_text()} (got {shown!r})")


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings into dotted keys, as ROS 2 parameter files are read."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ConfigError(f"{prefix}{key!r}", "parameter names must be strings")
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def parse_params(specs: Iterable[ParamSpec], values: Mapping[str, Any] | None,
                 *, allow_unknown: bool = False) -> dict[str, Any]:
    """Validate ``values`` (nested or dotted) against ``specs``; fill defaults.

    Unknown keys are refused (a typo must not silently fall back to a default)
    unless ``allow_unknown``. Returns a dict keyed by spec name.
    """
    specs = tuple(specs)
    flat = flatten(values or {})
    known = {s.name for s in specs}
    if not allow_unknown:
        for key in flat:
            if key not in known:
                raise ConfigError(key, "unknown parameter")
    return {s.name: s.check(flat[s.name]) if s.name in flat else s.check(s.default) for s in specs}


def reject_unknown(values: Mapping[str, Any] | None, *spec_groups: Iterable[ParamSpec]) -> None:
    """Refuse any key of ``values`` that none of ``spec_groups`` declares.

    A node's parameter section holds several configs (e.g. plant and flight
    envelope); each parses its own keys and this catches typos across all.
    """
    known = {s.name for group in spec_groups for s in group}
    for key in flatten(values or {}):
        if key not in known:
            raise ConfigError(key, "unknown parameter")


def select(values: Mapping[str, Any] | None, *spec_groups: Iterable[ParamSpec]) -> dict[str, Any]:
    """The entries of ``values`` (flattened) that ``spec_groups`` declare; the rest dropped."""
    known = {s.name for group in spec_groups for s in group}
    return {k: v for k, v in flatten(values or {}).items() if k in known}


def parse_section(specs: Iterable[ParamSpec], values: Mapping[str, Any] | None, prefix: str) -> dict[str, Any]:
    """``parse_params`` over the keys under ``prefix.`` only; other keys are left to their owners.
    Returns the values by field name (``prefix.`` removed), ready for a config dataclass.

    Inside the section a typo is still refused (errors name the full key), so a
    config that owns a section (``fuzzy.*``, ``rbf.*``, ``urban.*``) can be
    parsed from a whole node's parameters.
    """
    flat = {k: v for k, v in flatten(values or {}).items() if k.startswith(prefix + ".")}
    return {k[len(prefix) + 1:]: v for k, v in parse_params(specs, flat).items()}


def renamed_section(specs: Iterable[ParamSpec], old: str, new: str) -> tuple[ParamSpec, ...]:
    """The specs of section ``old.`` declared again under ``new.`` (a second instance of a config)."""
    from dataclasses import replace
    return tuple(replace(s, name=new + s.name[len(old):]) for s in specs if s.name.startswith(old + "."))
