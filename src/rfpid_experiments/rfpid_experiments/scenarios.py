"""Scenarios as data: ``config/scenarios/<name>.yaml``, each a named set of plant disturbances.

A scenario file has exactly two keys::

    description: Steady 5 m/s wind from the west plus moderate Dryden turbulence.
    overrides:
      plant:
        wind: {steady_mps: [5.0, 0.0, 0.0], dryden_wind_at_6m_mps: 15.4}

``overrides`` may set only the plant's disturbance parameters (``wind.*``, ``mismatch.*``,
``fault.*``, ``sensor.*``: :mod:`rfpid_sim.disturbances`), so a scenario changes the vehicle and
its air, never a controller: every controller flies a scenario with the parameters it was tuned
with on the training routes (docs/architecture.md, "Experiments"). ``nominal`` (no overrides:
the paper's drag only) is the default of every command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import ConfigError, flatten, parse_params
from rfpid_sim import disturbances

SCENARIO_DIR = "scenarios"
NOMINAL = "nominal"
# The order reports use; other scenarios follow alphabetically.
REPORT_ORDER = ("nominal", "windy", "gusty", "heavy", "motor_fault", "noisy")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    path: Path | None
    plant: dict[str, Any] = field(default_factory=dict)     # flattened plant parameters

    def layer(self) -> tuple[str, dict[str, dict[str, Any]]] | None:
        """The parameter layer a flight of this scenario adds (None: nothing to add)."""
        return (f"{self.path} (scenario {self.name})", {"plant": dict(self.plant)}) if self.plant else None

    def metadata(self) -> dict[str, Any]:
        """What recordings and reports carry of it."""
        return {"name": self.name, "description": self.description, "plant": dict(self.plant)}


def scenario_path(config_dir: Path, name: str) -> Path:
    return Path(config_dir) / SCENARIO_DIR / f"{name}.yaml"


def available(config_dir: Path) -> list[str]:
    """Names of the scenarios in ``config_dir/scenarios``, in report order."""
    names = [p.stem for p in sorted((Path(config_dir) / SCENARIO_DIR).glob("*.yaml"))]
    return sorted(names, key=lambda n: (REPORT_ORDER.index(n) if n in REPORT_ORDER else len(REPORT_ORDER), n))


def load(config_dir: Path, name: str) -> Scenario:
    """Read and check scenario ``name``; ConfigFileError (one line) names the file and the key."""
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ConfigFileError(f"scenario: not a scenario name: {name!r}")
    path = scenario_path(config_dir, name)
    if not path.exists():
        known = available(config_dir)
        raise ConfigFileError(f"scenario: unknown scenario {name!r} (files of {path.parent}: "
                              f"{', '.join(known) if known else 'none'})")
    data = read_yaml(path)
    if not isinstance(data, dict) or set(data) - {"description", "overrides"} or "description" not in data:
        raise ConfigFileError(f"{path}: expected the keys description and overrides")
    if not isinstance(data["description"], str) or not data["description"].strip():
        raise ConfigFileError(f"{path}: description: must be a sentence saying what the scenario is")
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, dict) or set(overrides) - {"plant"}:
        raise ConfigFileError(f"{path}: overrides: a scenario sets plant parameters only (got "
                              f"{', '.join(map(str, overrides)) if isinstance(overrides, dict) else repr(overrides)})")
    plant = overrides.get("plant") or {}
    if not isinstance(plant, dict):
        raise ConfigFileError(f"{path}: overrides.plant: expected a mapping of parameters")
    try:
        flat = flatten(plant)
        parse_params(disturbances.SPECS, flat)
        disturbances.Disturbances.from_params(flat)
    except ConfigError as err:
        hint = (" (a scenario sets wind.*, mismatch.*, fault.* and sensor.* only)" if err.reason == "unknown parameter"
                else "")
        raise ConfigFileError(f"{path}: plant.{err}{hint}") from None
    return Scenario(name, data["description"].strip(), path, flat)


def parse_list(text: str, config_dir: Path) -> list[str]:
    """``"nominal,windy"`` → checked names; ``"all"`` → every scenario of the folder."""
    names = available(config_dir) if text.strip() == "all" else [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigFileError("scenarios: expected a comma-separated list of scenario names")
    for n in names:
        load(config_dir, n)
    return list(dict.fromkeys(names))
