"""ROS 2 message definitions as MCAP schemas (``ros2msg`` encoding), the way ``ros2 bag record`` writes them.

The schema of a topic is the text of its ``.msg`` file followed by every message type it depends
on, each dependency introduced by a line of 80 ``=`` and a ``MSG: <package>/<Type>`` line
(the concatenated format of rosbag2's ``LocalMessageDefinitionSource``, which Foxglove, ``rosbags``
and ``mcap-ros2-support`` parse). Definitions are read from the ament index (``share/<pkg>/msg``)
of the sourced environment: the venv's ROS wheels and the colcon install (``causeway_msgs``).
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

SEPARATOR = "=" * 80

# Field types that are not messages (rosidl primitive types).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_ARRAY_SUFFIX = re.compile(r"\[[^\]]*\]$")
_STRING_BOUND = re.compile(r"^(w?string)<=\d+$")


class MessageDefinitionNotFound(LookupError):
    """No ``.msg`` file for a type in any ament prefix of the environment."""


def normalise_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type). Raises ValueError on anything else."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a ROS 2 message type name: {type_name!r} (want pkg/msg/Type)")


def _ament_prefixes() -> list[Path]:
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return prefixes


@lru_cache(maxsize=None)
def msg_file(package: str, type_name: str) -> Path:
    """Path of ``share/<package>/msg/<type_name>.msg`` in the first ament prefix that has it."""
    for prefix in _ament_prefixes():
        candidate = prefix / "share" / package / "msg" / f"{type_name}.msg"
        if candidate.is_file():
            return candidate
    raise MessageDefinitionNotFound(
        f"no definition for {package}/msg/{type_name} under AMENT_PREFIX_PATH "
        f"({os.environ.get('AMENT_PREFIX_PATH', '<unset>')}); source scripts/env.sh"
    )


def field_dependencies(text: str, package: str) -> list[tuple[str, str]]:
    """Message types referenced by the fields of one ``.msg`` text, in order of appearance."""
    deps: list[tuple[str, str]] = []
    for raw_line in text.splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        if "=" in line.split(None, 1)[-1] and field_type in PRIMITIVE_TYPES:
            continue  # constant
        field_type = _ARRAY_SUFFIX.sub("", field_type)
        if _STRING_BOUND.match(field_type) or field_type in PRIMITIVE_TYPES:
            continue
        if field_type == "Header":  # ROS 1 shorthand, still accepted by rosidl
            dep = ("std_msgs", "Header")
        elif "/" in field_type:
            dep = normalise_type(field_type)
        else:
            dep = (package, field_type)
        if dep not in deps:
            deps.append(dep)
    return deps


@lru_cache(maxsize=None)
def ros2msg_schema(type_name: str) -> str:
    """Concatenated ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``) with its dependencies."""
    package, name = normalise_type(type_name)
    top = msg_file(package, name).read_text()
    ordered: list[tuple[str, str]] = []

    def visit(pkg: str, typ: str, text: str) -> None:
        for dep in field_dependencies(text, pkg):
            if dep in ordered or dep == (package, name):
                continue
            ordered.append(dep)
            visit(dep[0], dep[1], msg_file(*dep).read_text())

    visit(package, name, top)
    parts = [top.rstrip("\n")]
    for pkg, typ in ordered:
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{typ}\n{msg_file(pkg, typ).read_text().rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
