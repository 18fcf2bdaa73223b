"""Scenario mapping <-> flat ROS parameters.

ROS parameters are scalars or flat arrays, so a nested scenario becomes dotted names
(``nav.lidar_noise_m``), a list of 3-vectors becomes one flat double array, and a section
set to null (``fault: null``) becomes ``fault.enabled: false``. :func:`unflatten` inverts
:func:`flatten` exactly, so a node rebuilds and re-validates the scenario it was given.
"""

from __future__ import annotations

from typing import Any

MATRIX_FIELDS = {"thrusters.positions_body_m": 3, "thrusters.directions_body": 3}
"""Fields that are lists of fixed-length rows, with their row length."""

OPTIONAL_SECTIONS = ("fault",)
RUN_PREFIX = "run."
"""Parameters of the run itself (graph nodes, speed), not of the scenario."""


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted-name parameters of a scenario mapping (``scenario_to_mapping`` output)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if name in OPTIONAL_SECTIONS and value is None:
            out[f"{name}.enabled"] = False
        elif value is None:
            continue  # an unset optional leaf: the schema's default (None) restores it
        elif isinstance(value, dict):
            if name in OPTIONAL_SECTIONS:
                out[f"{name}.enabled"] = True
            out.update(flatten(value, prefix=f"{name}."))
        elif name in MATRIX_FIELDS:
            out[name] = [float(c) for row in value for c in row]
        elif isinstance(value, list):
            out[name] = [float(c) for c in value]
        else:
            out[name] = value
    return out


def unflatten(params: dict[str, Any]) -> dict[str, Any]:
    """Nested scenario mapping from dotted-name parameters; ``run.*`` names are left out."""
    out: dict[str, Any] = {}
    for name, value in sorted(params.items()):
        if name.startswith(RUN_PREFIX):
            continue
        if name in MATRIX_FIELDS:
            n = MATRIX_FIELDS[name]
            value = [list(value[i : i + n]) for i in range(0, len(value), n)]
        elif isinstance(value, tuple | list) and not isinstance(value, str):
            value = list(value)
        node = out
        parts = name.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    for section in OPTIONAL_SECTIONS:
        sub = out.get(section)
        if isinstance(sub, dict) and "enabled" in sub:
            enabled = sub.pop("enabled")
            if not enabled:
                out[section] = None
    return out
