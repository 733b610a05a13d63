"""Full ``ros2msg`` message definitions and RIHS01 type hashes of installed ROS 2 types (no rclpy).

This is what rosbag2 (Jazzy) stores in an MCAP schema record, rebuilt the way
``rosbag2_cpp::LocalMessageDefinitionSource::get_full_text`` builds it
(``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``;
format described in rosbag2 ``docs/message_definition_encoding.md``):

* the root type's ``.msg`` file, verbatim (comments and trailing newline kept);
* then, depth first, for every dependency not emitted yet: ``"\\n"``, a line of
  80 ``=``, a line ``MSG: <dep>`` and that dependency's ``.msg`` text, followed
  by its own not-yet-emitted dependencies. A type's dependencies are taken in
  sorted order (rosbag2 keeps them in a ``std::set``).

Dependencies are found with rosbag2's regular expression (the first word of a
line that is not a primitive type), and are named as written in the ``.msg``
file, so the delimiter line reads ``MSG: std_msgs/Header`` (no ``/msg/``);
a bare name such as ``Pose`` gets the enclosing package (``geometry_msgs/Pose``).
rosbag2 falls back to ``.idl`` definitions when a ``.msg`` file is missing; every
type of common_interfaces has its ``.msg``, so that fallback is not implemented
here and a missing file raises :class:`DefinitionNotFoundError`.

Files are looked up as ament does: in ``<prefix>/share/<pkg>/<ns>/<Type>.msg``
for each prefix of ``AMENT_PREFIX_PATH`` that registers the package in
``share/ament_index/resource_index/packages/``. The PyPI ROS wheels install
their share dirs under the virtual environment (``sys.prefix``) and do not set
``AMENT_PREFIX_PATH``, so ``sys.prefix`` is searched last.

The type hash (REP 2011, ``RIHS01_<sha256>``) is the one rosidl generated into
``<share>/<pkg>/<ns>/<Type>.json`` (``type_hashes``); it is the same string the
middleware reports as ``topic_type_hash`` for a publisher of that type.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

DELIMITER = "=" * 80 + "\n"

# rosbag2: MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES (local_message_definition_source.cpp).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVE_TYPES = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8",
     "int16", "uint16", "int32", "uint32", "int64", "uint64", "string"}
)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")
_MAX_DEPTH = 50


class DefinitionNotFoundError(LookupError):
    """No installed definition file for a type; the message names the type and the search."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` → ``('nav_msgs', 'msg', 'Odometry')``."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise ValueError(f"not a ROS 2 type name (pkg/msg/Type): {type_name!r}")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def full_type_name(type_name: str) -> str:
    """The ``pkg/msg/Type`` form (schema name and topic type in rosbag2)."""
    return "/".join(split_type_name(type_name))


def message_class(type_name: str):
    """The Python message class of a type name (ImportError/AttributeError if not installed)."""
    package, namespace, name = split_type_name(type_name)
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def ament_prefixes() -> list[Path]:
    """Install prefixes searched for share dirs: ``AMENT_PREFIX_PATH`` then ``sys.prefix``."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return prefixes


def package_share_directory(package: str) -> Path:
    """Share directory of an installed ROS package (the first prefix that registers it)."""
    for prefix in ament_prefixes():
        if (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            return prefix / "share" / package
    raise DefinitionNotFoundError(
        f"package {package!r} not found in the ament index of {[str(p) for p in ament_prefixes()]}"
    )


def _definition_file(type_name: str, suffix: str) -> Path:
    package, namespace, name = split_type_name(type_name)
    path = package_share_directory(package) / namespace / f"{name}{suffix}"
    if not path.is_file():
        raise DefinitionNotFoundError(f"no {suffix} file for {type_name!r}: {path} does not exist")
    return path


@lru_cache(maxsize=None)
def msg_file_text(type_name: str) -> str:
    """The installed ``.msg`` file of one type, verbatim."""
    return _definition_file(type_name, ".msg").read_text(encoding="utf-8")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of one ``.msg`` text, as rosbag2 finds them, sorted."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


@lru_cache(maxsize=None)
def definition_text(type_name: str) -> str:
    """Full ``ros2msg`` definition of ``type_name`` with its dependencies, as rosbag2 writes it."""
    root = full_type_name(type_name)
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"dependencies of {root!r} nest deeper than {_MAX_DEPTH}")
        text = msg_file_text(name)
        out = text
        for dep in msg_dependencies(text, split_type_name(name)[0]):
            # rosbag2 identifies a definition by its name string and format, so
            # 'pkg/T' and 'pkg/msg/T' would count as different; .msg files only use 'pkg/T'.
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(root, _MAX_DEPTH)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """``RIHS01_…`` hash of the installed type, or ``''`` when rosidl generated none.

    rosbag2 writes an empty ``topic_type_hash`` for a type whose hash it does not know.
    """
    full = full_type_name(type_name)
    try:
        path = _definition_file(full, ".json")
    except DefinitionNotFoundError:
        return ""
    document = json.loads(path.read_text(encoding="utf-8"))
    for entry in document.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    return ""
