"""Reading the YAML parameter files of ``config/`` the way ROS 2 nodes read them.

A file maps node names to ``{ros__parameters: {...}}``; the node name ``/**``
applies to every node. A node's parameters are the merge, in file order, of
the ``/**`` sections and its own section of every file. Errors are one line
that names the file and the key (:class:`ConfigFileError`).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence, TypeVar

import yaml

from rfpid_common.parameter_spec import ConfigError, ParamSpec, flatten

T = TypeVar("T")

# The files of a run, in merge order.
PARAMETER_FILES = ("uav.yaml", "timing.yaml", "controller.yaml", "routes.yaml")


class ConfigFileError(Exception):
    """A configuration file is missing, malformed or holds a refused value."""


CONFIG_PACKAGE = "rfpid_bringup"  # the package that installs config/ as share/rfpid_bringup/config


def default_config_dir() -> Path:
    """Where the parameter files are: the first of :func:`config_dir_candidates` that applies."""
    return config_dir_candidates()[0][0]


def config_dir_candidates() -> list[tuple[Path, str]]:
    """(folder, why) of every place the parameter files may come from, first match first:

    1. ``$RFPID_CONFIG_DIR``;
    2. ``share/rfpid_bringup/config`` of the ament index (``AMENT_PREFIX_PATH``, set by a sourced
       ``install/setup.bash`` or a ROS 2 install);
    3. ``config/`` of the source checkout this file lies in, when the packages run from it (an
       editable install, ``scripts/setup_venv.sh --dev``, or colcon's ``--symlink-install``), so that
       edits there take effect at once;
    4. ``share/rfpid_bringup/config`` of this Python's prefix (the copy pip installed into the venv);
    5. when none of these applies, ``config/`` next to this file's package folders (may not exist).
    """
    found: list[tuple[Path, str]] = []
    env = os.environ.get("RFPID_CONFIG_DIR")
    if env:
        found.append((Path(env), "$RFPID_CONFIG_DIR"))
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # ament_index_python comes with rclpy; a core-only install may lack it
        pass
    else:
        try:
            found.append((Path(get_package_share_directory(CONFIG_PACKAGE)) / "config", "the ament index"))
        except (PackageNotFoundError, OSError):  # not indexed, or AMENT_PREFIX_PATH unset
            pass
    checkout = Path(__file__).resolve().parents[3]
    if (checkout / "config").is_dir() and (checkout / "src" / CONFIG_PACKAGE).is_dir():
        found.append((checkout / "config", "the source checkout the packages run from (editable install)"))
    installed = installed_config_dir()
    if installed.is_dir():
        found.append((installed, "the copy installed into this Python's prefix, which the next setup replaces"))
    if not found:
        found.append((checkout / "config", "next to the packages (the last resort)"))
    return found


def installed_config_dir() -> Path:
    """``share/rfpid_bringup/config`` of this Python's prefix: the copy setup installs into the venv."""
    return Path(sys.prefix) / "share" / CONFIG_PACKAGE / "config"


def installed_copy(config_dir: Path) -> bool:
    """Is ``config_dir`` an installed copy (``share/rfpid_bringup/config`` of a virtual environment
    or a colcon install), which the next ``scripts/setup_venv.sh`` or build replaces?"""
    return Path(config_dir).resolve().parts[-3:] == ("share", CONFIG_PACKAGE, "config")


#: libyaml's parser when PyYAML has it (about 10x faster; the constructor and resolver are PyYAML's own).
_FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, parsed by libyaml when available. A document libyaml refuses is
    parsed again by PyYAML, so the error (its wording and position) is PyYAML's in either case."""
    try:
        return yaml.load(text, Loader=_FAST_LOADER)
    except yaml.YAMLError:
        return yaml.safe_load(text)


def read_yaml(path: Path) -> Any:
    """Parsed YAML of ``path``; a missing, unreadable, non-UTF-8, malformed or empty file (nothing
    but comments and blank lines) is a ConfigFileError naming it."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigFileError(f"{path}: file not found") from None
    except UnicodeDecodeError as err:
        raise ConfigFileError(f"{path}: not UTF-8 text (byte 0x{err.object[err.start]:02x} at offset {err.start}; "
                              f"YAML files are UTF-8)") from None
    except OSError as err:
        raise ConfigFileError(f"{path}: cannot read ({err.strerror or err})") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigFileError(f"{path}: malformed YAML{where}: {problem}") from None
    if data is None:
        raise ConfigFileError(f"{path}: empty file (nothing but comments or blank lines)")
    return data


def load_parameter_file(path: Path) -> dict[str, dict[str, Any]]:
    """``{node_name: parameters}`` of one ROS 2 parameter file, structure checked."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigFileError(f"{path}: expected a mapping of node names to ros__parameters")
    nodes: dict[str, dict[str, Any]] = {}
    for node, body in data.items():
        if (not isinstance(body, dict) or set(body) != {"ros__parameters"}
                or not isinstance(body["ros__parameters"], dict)):
            raise ConfigFileError(f"{path}: {node}: expected exactly one key 'ros__parameters' holding a mapping")
        nodes[str(node).lstrip("/") if node != "/**" else "/**"] = body["ros__parameters"]
    return nodes


class ParameterSet:
    """The parameters every node of a run reads, with the source each value came from.

    Layers, later ones winning: the parameter ``files`` of ``config_dir`` in order, then
    ``overrides``, each ``(source, {node name or "/**": {key: value}})`` with ``source`` what an
    error names (a file, or e.g. "variant rfpid_ff") — a controller variant, a tuned file, an
    experiment's own changes.
    """

    def __init__(self, config_dir: Path, files: tuple[str, ...] = PARAMETER_FILES,
                 overrides: Sequence[tuple[Path | str, Mapping[str, Mapping[str, Any]]]] = ()):
        self.config_dir = Path(config_dir)
        self.layers = [(self.config_dir / name, load_parameter_file(self.config_dir / name)) for name in files]
        self._files = len(self.layers)
        self.layers += [(source, dict(sections)) for source, sections in overrides]

    def files_only(self) -> "ParameterSet":
        """The same set without its ``overrides``: the configuration files alone (not read again)."""
        alone = object.__new__(ParameterSet)
        alone.config_dir, alone._files, alone.layers = self.config_dir, self._files, self.layers[:self._files]
        return alone

    def check_sections(self, nodes: Sequence[str]) -> None:
        """Refuse a section of a parameter file that is neither ``/**`` nor one of ``nodes`` (a
        misspelt ``plnt:`` would otherwise be read by no node, its values silently unused)."""
        known = ("/**", *nodes)
        for source, sections in self.layers:
            for section in sections:
                if section not in known:
                    raise ConfigFileError(f"{source}: {section}: unknown node section (expected "
                                          f"{', '.join(known[:-1])} or {known[-1]})")

    def check_values(self, node: str, specs: Iterable[ParamSpec]) -> None:
        """Check every value each layer sets for ``node`` against its spec, naming the layer that
        holds it: a refused value is refused also when a later layer replaces it (a tuned file
        over ``controller.yaml``), so a file is valid as a file, whatever is laid over it."""
        by_name = {spec.name: spec for spec in specs}
        for source, sections in self.layers:
            for section in ("/**", node):
                for key, value in flatten(sections.get(section, {})).items():
                    if key in by_name:
                        try:
                            by_name[key].check(value)
                        except ConfigError as err:
                            raise ConfigFileError(f"{source}: {err}") from None

    def node(self, name: str) -> dict[str, Any]:
        """Flattened parameters of node ``name`` (in each layer ``/**`` first, then its own)."""
        merged: dict[str, Any] = {}
        for _, sections in self.layers:
            for key in ("/**", name):
                merged.update(flatten(sections.get(key, {})))
        return merged

    def replaced(self, node: str, layers: range) -> list[tuple[str, Any, Path, Any, Path | str]]:
        """(key, value in the files, the file, value used, the layer) of each parameter of ``node``
        that a configuration file sets and one of the override ``layers`` (indices of ``overrides``)
        replaces with another value: what a user who edits that file would not see fly."""
        files = self.files_only()
        laid: dict[str, tuple[Any, Path | str]] = {}   # key -> (value, layer) of the last layer setting it
        for i in layers:
            source, sections = self.layers[self._files + i]
            for section in ("/**", node):
                laid.update((key, (value, source)) for key, value in flatten(sections.get(section, {})).items())
        return [(key, value, files.source_of(node, key), *laid[key]) for key, value in files.node(node).items()
                if key in laid and laid[key][0] != value]

    def source_of(self, node: str, key: str) -> Path | str | None:
        """The last layer that sets ``key`` for ``node`` (the one whose value is used)."""
        found = None
        for source, sections in self.layers:
            for section in ("/**", node):
                if key in flatten(sections.get(section, {})):
                    found = source
        return found

    def build(self, node: str, factory: Callable[[Mapping[str, Any]], T]) -> T:
        """``factory(node parameters)``, with a ConfigError re-raised naming the file."""
        try:
            return factory(self.node(node))
        except ConfigError as err:
            source = self.source_of(node, err.key.split("[")[0])
            where = source if source is not None else f"{self.config_dir} (default of node '{node}')"
            raise ConfigFileError(f"{where}: {err}") from None
