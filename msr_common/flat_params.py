"""Scenario mapping <-> flat ROS parameters, and what each parameter is, read from the schema.

ROS parameters are scalars or flat arrays, so a nested scenario becomes dotted names
(``nav.lidar_noise_m``), a list of 3-vectors becomes one flat double array, and a section
set to null (``fault: null``) becomes ``fault.enabled: false``. :func:`unflatten` inverts
:func:`flatten` exactly, so a node rebuilds and re-validates the scenario it was given.

Which fields are lists of fixed-length vectors and which sections may be null is not written
here: :func:`flat_fields` walks :class:`~msr_common.scenario.Scenario` and gives, for every
flat parameter, its scalar type, its length, its bounds and its description, from which the
nodes make their ROS parameter descriptors (:mod:`msr_ros.runtime`).
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from enum import Enum
from typing import Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from msr_common.scenario import Scenario

RUN_PREFIX = "run."
"""Parameters of the run itself (graph nodes, speed), not of the scenario."""
ENABLED = "enabled"
"""The flag that stands for an optional section: ``<section>.enabled: false`` is ``<section>: null``."""


@dataclass(frozen=True)
class Bounds:
    """Bounds of a number (or of each element of an array); ``None`` where the schema gives none."""

    lower: float | None = None
    upper: float | None = None
    lower_exclusive: bool = False
    upper_exclusive: bool = False


@dataclass(frozen=True)
class FlatField:
    """One flat parameter of a scenario, as the schema defines it."""

    name: str
    """Dotted name (``fdi.threshold_m``)."""
    kind: type
    """Scalar type of the value or of each array element: bool, int, float or str (a choice is a str)."""
    description: str
    """The schema's description of the field (its unit and the source of its value and bounds)."""
    length: int | None = None
    """Number of elements of the flat array; None for a scalar."""
    row: int | None = None
    """Row length when the field is a list of fixed-length vectors, flattened row after row."""
    bounds: Bounds = Bounds()
    choices: tuple[str, ...] = ()
    """The allowed strings of a choice (a ``Literal`` or an enumeration)."""
    pattern: str | None = None
    max_length: int | None = None
    """Longest string (characters)."""


def _constraints(annotation: Any, metadata: list[Any]) -> tuple[Any, list[Any]]:
    """The bare type of ``annotation`` and every constraint attached to it (``Annotated`` unwrapped)."""
    info = FieldInfo.from_annotation(annotation)
    return info.annotation, [*metadata, *info.metadata]


def _first(constraints: list[Any], attribute: str) -> Any:
    """The value of the first constraint with ``attribute`` (pydantic's ``Ge(ge=0)``, ``MaxLen(max_length=3)``...)."""
    return next((getattr(c, attribute) for c in constraints if getattr(c, attribute, None) is not None), None)


def _bounds(constraints: list[Any]) -> Bounds:
    ge, gt, le, lt = (_first(constraints, a) for a in ("ge", "gt", "le", "lt"))
    return Bounds(
        gt if ge is None else ge, lt if le is None else le, ge is None and gt is not None, le is None and lt is not None
    )


def _optional(annotation: Any) -> Any | None:
    """``X`` when ``annotation`` is ``X | None``, else None."""
    if get_origin(annotation) in (Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        if len(args) == 1 and len(args) < len(get_args(annotation)):
            return args[0]
    return None


def _leaf(name: str, annotation: Any, constraints: list[Any], description: str) -> FlatField:
    """The flat parameter of a non-section field: a scalar, an array, or a list of fixed-length vectors."""
    if get_origin(annotation) is list:
        item, item_constraints = _constraints(get_args(annotation)[0], [])
        n = _first(constraints, "max_length")
        if get_origin(item) is list:  # a list of vectors: one flat array, row after row
            element, element_constraints = _constraints(get_args(item)[0], [])
            row = _first(item_constraints, "max_length")
            return FlatField(name, element, description, n * row, row, _bounds(element_constraints))
        return FlatField(name, item, description, n, bounds=_bounds(item_constraints))
    if get_origin(annotation) is Literal:
        return FlatField(name, str, description, choices=tuple(get_args(annotation)))
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        return FlatField(name, str, description, choices=tuple(e.value for e in annotation))
    if annotation not in (bool, int, float, str):
        raise TypeError(f"scenario field {name}: {annotation!r} has no ROS parameter type")
    return FlatField(
        name,
        annotation,
        description,
        bounds=_bounds(constraints),
        pattern=_first(constraints, "pattern"),
        max_length=_first(constraints, "max_length"),
    )


def flat_fields(model: type[BaseModel] = Scenario, prefix: str = "") -> list[FlatField]:
    """Every flat parameter of ``model`` (a scenario section), in schema order, the ``enabled`` flags of its
    optional sections included."""
    out: list[FlatField] = []
    for key, info in model.model_fields.items():
        name = f"{prefix}{key}"
        description = " ".join((info.description or "").split())
        annotation, constraints = _constraints(info.annotation, list(info.metadata))
        inner = _optional(annotation)
        if inner is not None:
            annotation, constraints = _constraints(inner, constraints)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if inner is not None:
                flag = f"{description} True when the section is given, false for {key}: null."
                out.append(FlatField(f"{name}.{ENABLED}", bool, flag))
            out.extend(flat_fields(annotation, prefix=f"{name}."))
        else:
            out.append(_leaf(name, annotation, constraints, description))
    return out


FIELDS = flat_fields()
MATRIX_FIELDS = {f.name: f.row for f in FIELDS if f.row is not None}
"""Fields that are lists of fixed-length rows, with their row length."""
OPTIONAL_SECTIONS = tuple(f.name.removesuffix(f".{ENABLED}") for f in FIELDS if f.name.endswith(f".{ENABLED}"))
"""Sections that may be null (typed ``X | None``)."""


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted-name parameters of a scenario mapping (``scenario_to_mapping`` output)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if name in OPTIONAL_SECTIONS and value is None:
            out[f"{name}.{ENABLED}"] = False
        elif value is None:
            continue  # an unset optional leaf: the schema's default (None) restores it
        elif isinstance(value, dict):
            if name in OPTIONAL_SECTIONS:
                out[f"{name}.{ENABLED}"] = True
            out.update(flatten(value, prefix=f"{name}."))
        elif name in MATRIX_FIELDS:
            out[name] = [float(c) for row in value for c in row]
        elif isinstance(value, list):
            out[name] = [c if isinstance(c, int) and not isinstance(c, bool) else float(c) for c in value]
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
        *parents, key = section.split(".")
        node = out
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        sub = node.get(key) if isinstance(node, dict) else None
        if isinstance(sub, dict) and ENABLED in sub and not sub.pop(ENABLED):
            node[key] = None
    return out
