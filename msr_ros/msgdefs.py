"""``ros2msg`` schema text of a message type, joined the way rosbag2 does it.

The text of ``pkg/msg/Type`` is its ``.msg`` file as installed, then for every nested type,
depth first and without repeats: a line of 80 ``=``, ``MSG: pkg/Type`` and that type's text
(rosbag2_cpp ``local_message_definition_source.cpp``).
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import cache
from pathlib import Path

from msr_common import cdr

PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
SEPARATOR = "=" * 80

STAMPED_FIRST = frozenset(
    {
        "rosgraph_msgs/msg/Clock",
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/WrenchStamped",
        "msr_interfaces/msg/ThrusterCommand",
        "msr_interfaces/msg/NavSolution",
        "msr_interfaces/msg/FaultTruth",
        "msr_interfaces/msg/FdiStatus",
        "msr_interfaces/msg/ValveState",
        "msr_interfaces/msg/FdirCommand",
    }
)
"""Types whose CDR payload starts with a builtin_interfaces/Time (a Header, or Clock's clock)."""


def import_type(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def log_time_ns(type_name: str, data: bytes, clock_ns: int) -> int:
    """Log time of a serialized message: its leading stamp, or ``clock_ns`` (the latest /clock) if it has none."""
    if type_name not in STAMPED_FIRST:
        return clock_ns
    return cdr.stamp_ns(data, type_name)


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


@cache
def msg_text(pkg: str, name: str) -> str:
    """Installed ``.msg`` text of ``pkg/msg/name``."""
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise FileNotFoundError(f"no {pkg}/msg/{name}.msg under {[str(d) for d in _share_dirs()]}")


def _nested(pkg: str, text: str) -> list[tuple[str, str]]:
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_token = line.split()[0]  # constants are always of primitive types
        base = re.sub(r"\[.*\]$", "", type_token)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        if "/" in base:
            parts = base.split("/")
            out.append((parts[0], parts[-1]))
        else:
            out.append((pkg, base))
    return out


def schema_text(type_name: str) -> str:
    """Full ``ros2msg`` schema of ``pkg/msg/Type`` with its nested definitions."""
    pkg, _, name = type_name.split("/")
    text = msg_text(pkg, name)
    parts = [text]
    seen: set[tuple[str, str]] = set()

    def walk(p: str, t: str) -> None:
        for dep in _nested(p, t):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = msg_text(*dep)
            parts.append(f"\n{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{dep_text}")
            walk(dep[0], dep_text)

    walk(pkg, text)
    return "".join(parts)


@cache
def type_hash(type_name: str) -> str:
    """``RIHS01_...`` type description hash of ``pkg/msg/Type``, from its installed ``.json``."""
    pkg, _, name = type_name.split("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.json"
        if path.is_file():
            for entry in json.loads(path.read_text())["type_hashes"]:
                if entry["type_name"] == type_name:
                    return str(entry["hash_string"])
    raise FileNotFoundError(f"no type hash for {type_name} under {[str(d) for d in _share_dirs()]}")
