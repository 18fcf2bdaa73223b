"""The environment every process of the project runs with: DDS stays on loopback."""

from __future__ import annotations

import os

LOCALHOST_ENV = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
}


def ros_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a child process: loopback-only discovery on ``domain_id``."""
    env = dict(os.environ if base is None else base)
    env.update(LOCALHOST_ENV)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def require_localhost() -> None:
    """Refuse to start a node whose DDS discovery could leave this machine."""
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if os.environ.get("ROS_STATIC_PEERS"):
        raise SystemExit("ROS_STATIC_PEERS is set: this project keeps DDS on loopback only")
