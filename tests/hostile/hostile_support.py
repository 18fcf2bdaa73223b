"""Shared by the hostile-input tests: the field paths of a pydantic model, hostile values for each,
an independent check of the physical ranges of an accepted scenario, and a short flight of it.

The field paths and the typed values are read from the model itself (annotations and their
``Ge``/``Le``/``MinLen``... metadata), so a field added to the schema is mutated without a change here.
The range check does *not* read the model: it states what a physically meaningful scenario is.
"""

from __future__ import annotations

import copy
import math
import os
import types
import warnings
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types as at
import numpy as np
from hypothesis import strategies as st
from pydantic import BaseModel

from msr_common.dispersions import drawn_dispersions, with_drawn
from msr_common.flat_params import flatten, unflatten
from msr_common.scenario import (
    Scenario,
    dump_yaml,
    flown_inertia,
    load_scenario,
    parse_yaml,
    read_scenario_mapping,
    scenario_from_mapping,
    scenario_to_mapping,
)

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SCENARIO_FILES = sorted(SCENARIOS.glob("*.yaml"))
DISPERSED = "stuck_open_dispersed"
"""The base that holds every field: stuck_open with the realistic dispersions and their draw written in, branch B
(its layout written out: branch A's), every valve written out and a recovery that acts."""
BASES: dict[str, dict[str, Any]] = {p.stem: read_scenario_mapping(p) for p in SCENARIO_FILES}
BASES[DISPERSED] = scenario_to_mapping(
    with_drawn(load_scenario(SCENARIOS / "stuck_open.yaml", ["dispersions=dispersions/realistic.yaml"]))
)
_thrusters = BASES[DISPERSED]["thrusters"]
_thrusters["branch_b"] = {k: _thrusters[k] for k in ("positions_body_m", "directions_body")}
_thrusters["valves"]["valve_of_thruster"] = list(range(1, 17))
BASES[DISPERSED]["recovery"]["policy"] = "switch_branch"
DELETE = object()
"""Sentinel value: remove the key instead of setting it."""


@dataclass(frozen=True)
class FieldPath:
    """One mutable place of a model: a section, a field or a list element, with its type and constraints."""

    path: tuple[str | int, ...]
    annotation: Any
    metadata: tuple[Any, ...]

    @property
    def dotted(self) -> str:
        """The field's dotted name (list indices left out: an error names the list)."""
        return ".".join(p for p in self.path if isinstance(p, str))


def _unwrap(annotation: Any, metadata: tuple[Any, ...] = ()) -> tuple[Any, tuple[Any, ...]]:
    """(bare type, constraints) of an ``Annotated[...]`` (nested FieldInfo metadata flattened)."""
    meta = list(metadata)
    while get_origin(annotation) is Annotated:
        annotation, *extra = get_args(annotation)
        for m in extra:
            meta.extend(getattr(m, "metadata", [m]))
    return annotation, tuple(meta)


def _optional_args(annotation: Any) -> list[Any] | None:
    """The members of a union (``X | None``), or None for any other annotation."""
    if get_origin(annotation) in (Union, types.UnionType):
        return list(get_args(annotation))
    return None


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def field_paths(model: type[BaseModel], prefix: tuple[str | int, ...] = ()) -> list[FieldPath]:
    """Every section, leaf field and list element path of ``model``, depth first."""
    out: list[FieldPath] = []
    for name, info in model.model_fields.items():
        ann, meta = _unwrap(info.annotation, tuple(info.metadata))
        path = (*prefix, name)
        out.append(FieldPath(path, ann, meta))
        inner = [a for a in (_optional_args(ann) or [ann]) if a is not type(None)]
        for a in inner:
            a, m = _unwrap(a, meta if a is ann else ())
            if _is_model(a):
                out.extend(field_paths(a, path))
            elif get_origin(a) is list:
                out.extend(_list_elements(a, m, path))
    return out


def section_models(model: type[BaseModel]) -> set[type[BaseModel]]:
    """``model`` and every model class among its fields (sections, optional sections, list items)."""
    out = {model}
    for fp in field_paths(model):
        for a in _optional_args(fp.annotation) or [fp.annotation]:
            if _is_model(a):
                out.add(a)
    return out


def _list_elements(ann: Any, meta: tuple[Any, ...], path: tuple[str | int, ...]) -> list[FieldPath]:
    (item,) = get_args(ann)
    item, item_meta = _unwrap(item)
    n = next((m.min_length for m in meta if isinstance(m, at.MinLen)), 1)
    out = []
    for i in range(n):
        out.append(FieldPath((*path, i), item, item_meta))
        if get_origin(item) is list:
            out.extend(_list_elements(item, item_meta, (*path, i)))
    return out


# --------------------------------------------------------------------------- values
FINITE_EDGES = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, 1.7976931348623157e308, 5e-324]
NON_FINITE = [math.nan, math.inf, -math.inf]


def anything() -> st.SearchStrategy[Any]:
    """Any YAML-representable value: scalars of every kind (NaN, inf, huge ints), lists, mappings."""
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(),
        st.integers(min_value=-(2**80), max_value=2**80),
        st.floats(),
        st.sampled_from(FINITE_EDGES + NON_FINITE),
        st.text(max_size=20),
        st.sampled_from(["", "nan", "1e400", "0x10", "yes", "null", "~", "-1", "1.0", "stuck_open", "paper"]),
    )
    return st.recursive(
        scalars,
        lambda inner: st.one_of(st.lists(inner, max_size=10), st.dictionaries(st.text(max_size=10), inner, max_size=5)),
        max_leaves=12,
    )


def _edges(meta: tuple[Any, ...]) -> list[float]:
    """Values at and just beyond each bound of ``meta``, and far outside."""
    out: list[float] = []
    for m in meta:
        for attr in ("ge", "gt", "le", "lt"):
            x = getattr(m, attr, None)
            if x is None:
                continue
            x = float(x)
            out += [x, math.nextafter(x, math.inf), math.nextafter(x, -math.inf), -x, 10 * x, x + 1, x - 1]
    return out


def typed_values(ann: Any, meta: tuple[Any, ...]) -> st.SearchStrategy[Any]:
    """Values of roughly the right type for a field, near and beyond its bounds."""
    opts = _optional_args(ann)
    if opts is not None:
        return st.one_of(*[st.none() if a is type(None) else typed_values(*_unwrap(a)) for a in opts])
    if ann is bool:
        return st.one_of(st.booleans(), st.sampled_from([0, 1, "true", "yes"]))
    if ann is int:
        edges = [int(x) for x in _edges(meta) if math.isfinite(x) and abs(x) < 2**70]
        return st.one_of(
            st.integers(min_value=-(2**70), max_value=2**70),
            st.sampled_from(edges or [0]),
            st.sampled_from([0.0, 1.0, 2.5, True]),
        )
    if ann is float:
        edges = _edges(meta)
        lo = next((float(getattr(m, a)) for m in meta for a in ("ge", "gt") if getattr(m, a, None) is not None), None)
        hi = next((float(getattr(m, a)) for m in meta for a in ("le", "lt") if getattr(m, a, None) is not None), None)
        return st.one_of(
            st.floats(min_value=lo, max_value=hi, allow_nan=False),  # inside the bounds: mostly accepted
            st.floats(),
            st.sampled_from(edges + FINITE_EDGES + NON_FINITE),
            st.integers(min_value=-(10**6), max_value=10**6),
            st.sampled_from(["0.1", True]),
        )
    if ann is str:
        pattern = next((m.pattern for m in meta if getattr(m, "pattern", None)), None)
        base = [
            st.text(max_size=120),
            st.sampled_from(["", ".", "..", "../x", "a/b", "x" * 200, "1e3", "-.5", "inf", "NaN", "\x00", "\x1b[0m"]),
        ]
        if pattern:
            base.append(st.from_regex(pattern, fullmatch=True))
        return st.one_of(*base)
    if get_origin(ann) is Literal:
        return st.one_of(st.sampled_from(get_args(ann)), st.text(max_size=12))
    if isinstance(ann, type) and issubclass(ann, Enum):
        return st.one_of(st.sampled_from([e.value for e in ann]), st.text(max_size=12))
    if get_origin(ann) is list:
        (item,) = get_args(ann)
        lo = next((m.min_length for m in meta if isinstance(m, at.MinLen)), 0)
        hi = next((m.max_length for m in meta if isinstance(m, at.MaxLen)), lo + 3)
        return st.lists(typed_values(*_unwrap(item)), min_size=max(0, lo - 1), max_size=hi + 1)
    if get_origin(ann) is dict:
        key, value = get_args(ann)
        hi = next((m.max_length for m in meta if isinstance(m, at.MaxLen)), 3)
        return st.dictionaries(typed_values(*_unwrap(key)), typed_values(*_unwrap(value)), max_size=min(hi + 1, 4))
    if _is_model(ann):
        return st.dictionaries(st.sampled_from([*ann.model_fields, "bogus"]), anything(), max_size=4)
    raise AssertionError(f"no strategy for the field type {ann!r}: extend typed_values")


def hostile_values(fp: FieldPath) -> st.SearchStrategy[Any]:
    return st.one_of(typed_values(fp.annotation, fp.metadata), anything(), st.just(DELETE))


# --------------------------------------------------------------------------- mappings
def get_in(data: Any, path: tuple[str | int, ...]) -> Any:
    node = data
    for p in path:
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                return None
            node = node[p]
        else:
            if not isinstance(node, dict):
                return None
            node = node.get(p)
    return node


def with_value(data: dict[str, Any], path: tuple[str | int, ...], value: Any) -> dict[str, Any]:
    """A deep copy of ``data`` with ``path`` set to ``value`` (or removed for DELETE); sections are created."""
    out = copy.deepcopy(data)
    node: Any = out
    for p in path[:-1]:
        if isinstance(p, int):
            node = node[p]
        else:
            if node.get(p) is None:
                node[p] = {}
            node = node[p]
    last = path[-1]
    if value is DELETE:
        if isinstance(last, int):
            del node[last]
        else:
            node.pop(last, None)
    else:
        node[last] = value
    return out


def mutable_paths(base: dict[str, Any], model: type[BaseModel]) -> list[FieldPath]:
    """Field paths of ``model`` not inside a section that ``base`` sets to null (``fault: null``) or leaves out
    when that section has required fields (a lone field of it would be refused for the others it lacks), nor an
    element of a list ``base`` does not give (there is no element to change: the whole list is mutated)."""
    required = {fp.path: _has_required(fp.annotation) for fp in field_paths(model)}
    return [
        fp
        for fp in field_paths(model)
        if not any(
            _is_null(base, fp.path[:i])
            or (required.get(fp.path[:i]) and _is_absent(base, fp.path[:i]))
            or (isinstance(fp.path[i], int) and _is_absent(base, fp.path[:i]))
            for i in range(1, len(fp.path))
        )
    ]


def _has_required(annotation: Any) -> bool:
    return any(
        _is_model(a) and any(f.is_required() for f in a.model_fields.values())
        for a in _optional_args(annotation) or [annotation]
    )


def _is_absent(base: dict[str, Any], path: tuple[str | int, ...]) -> bool:
    parent = get_in(base, path[:-1]) if len(path) > 1 else base
    return not isinstance(parent, dict) or path[-1] not in parent


def _is_null(base: dict[str, Any], path: tuple[str | int, ...]) -> bool:
    parent = get_in(base, path[:-1]) if len(path) > 1 else base
    return isinstance(parent, dict) and path[-1] in parent and parent[path[-1]] is None


# --------------------------------------------------------------------------- oracles
def _leaves(data: Any, path: str = "") -> list[tuple[str, Any]]:
    if isinstance(data, dict):
        return [x for k, v in data.items() for x in _leaves(v, f"{path}.{k}" if path else str(k))]
    if isinstance(data, list):
        return [x for i, v in enumerate(data) for x in _leaves(v, f"{path}.{i}")]
    return [(path, data)]


def physical_problems(s: Scenario) -> list[str]:
    """What is physically out of range in an accepted scenario (empty when it is meaningful).

    Written from the physics, not from the schema: finite numbers, positive masses, periods and
    durations, fractions in [0, 1], thruster indices 1..8, unit directions, stable eigenvalues.
    """
    m = scenario_to_mapping(s)
    bad = []
    for path, v in _leaves(m):
        if isinstance(v, float) and not math.isfinite(v):
            bad.append(f"{path}={v} is not finite")
    positive = [
        "time.control_period_s",
        "time.integration_step_s",
        "time.duration_s",
        "mars.gm_m3ps2",
        "mars.equatorial_radius_m",
        "mars.atmosphere.scale_height_m",
        "orbit.altitude_m",
        "target.mass_kg",
        "chaser.mass_kg",
        "thrusters.thrust_n",
        "thrusters.delay.nominal_s",
        "thrusters.delay.correlation_time_s",
        "guidance.closing_speed_far_mps",
        "guidance.closing_speed_near_mps",
        "control.translation_bandwidth_radps",
        "control.translation_damping",
        "control.attitude_bandwidth_radps",
        "control.attitude_damping",
        "fdi.threshold_m",
    ]
    flat = dict(_leaves(m))
    for p in positive:
        if not flat[p] > 0:
            bad.append(f"{p}={flat[p]} is not positive")
    for path, v in flat.items():
        last = path.rsplit(".", 1)[-1]
        if path.startswith("dispersions.drawn."):
            continue  # errors: signed by nature (the schema bounds them; the flown values are checked below)
        if (
            (
                last.endswith(("_s", "_m2", "_kgpm3", "_npm2", "noise_m", "noise_deg", "coefficient"))
                or last in ("j2", "min_rate")
            )
            and not isinstance(v, bool)
            and isinstance(v, int | float)
            and not v >= 0
        ):
            bad.append(f"{path}={v} is negative")
    if s.fault is not None:
        f = s.fault
        if not (isinstance(f.thruster, int) and 1 <= f.thruster <= 8):
            bad.append(f"fault.thruster={f.thruster} is not a thruster 1..8")
        if f.value is not None and not 0 <= f.value <= 1:
            bad.append(f"fault.value={f.value} is not a fraction")
        if not f.onset_s < s.time.duration_s:
            bad.append("the fault starts after the run")
        if f.duration_s <= 0:
            bad.append("fault.duration_s is not positive")
    if not 0 <= s.fdi.min_rate <= 1:
        bad.append("fdi.min_rate is not a fraction")
    if s.fdi.single_residual not in (1, 2, 3):
        bad.append("fdi.single_residual is not 1..3")
    if s.fdi.window_samples < 1 or s.fdi.confirmation_samples < 1:
        bad.append("an FDI window is empty")
    if not all(e < 0 for e in s.fdi.eigenvalues) or len(set(s.fdi.eigenvalues)) != 9:
        bad.append(f"fdi.eigenvalues={s.fdi.eigenvalues} are not 9 distinct stable eigenvalues")
    if not 1 <= s.substeps or abs(s.substeps * s.time.integration_step_s - s.time.control_period_s) > 1e-9:
        bad.append("the integration step does not divide the control period")
    if s.n_steps < 1:
        bad.append("the run has no control period")
    if not 0 <= s.seed < 2**32:
        bad.append(f"seed={s.seed} is not a 32-bit seed")
    for name, v in [("mars.sun_direction_inertial", s.mars.sun_direction_inertial)] + [
        (f"thrusters.directions_body.{i}", d) for i, d in enumerate(s.thrusters.directions_body)
    ]:
        if abs(np.linalg.norm(v) - 1.0) > 1e-6:
            bad.append(f"{name}={v} is not a unit vector")
    inertia = np.array(s.chaser.inertia_kgm2)
    if not np.all(inertia > 0) or np.any(2 * inertia > inertia.sum() * (1 + 1e-9)):
        bad.append(f"chaser.inertia_kgm2={inertia.tolist()} are not the principal moments of a rigid body")
    drawn = drawn_dispersions(s)
    if drawn is not None:  # what flies: thrust and mass positive, a rigid body, a latency >= 0, small tilts
        flown = np.array(flown_inertia(s.chaser.inertia_kgm2, drawn))
        if not np.all(flown > 0) or np.any(2 * flown > flown.sum() * (1 + 1e-9)):
            bad.append(f"the flown inertia {flown.tolist()} is not a rigid body's")
        if not all(f > -1.0 for f in drawn.thrust_fraction) or not drawn.mass_fraction > -1.0:
            bad.append("a flown thrust or the flown mass is not positive")
        if not s.nav.latency_s + drawn.nav_latency_s >= -1e-12:
            bad.append("the flown NAV latency is negative")
        if not all(0.0 <= a <= 90.0 for a in drawn.misalignment_deg):
            bad.append("a thrust direction is tilted by more than 90 deg")
    if not 1.0 <= s.chaser.reflectivity_coefficient <= 2.0 or not 1.0 <= s.target.reflectivity_coefficient <= 2.0:
        bad.append("a reflectivity coefficient is outside [1, 2]")
    if s.thrusters.delay.variation_bound_s >= s.thrusters.delay.nominal_s:
        bad.append("the modulator delay can reach zero")
    if not 0 <= s.orbit.inclination_deg <= 180:
        bad.append("orbit.inclination_deg is outside [0, 180]")
    return bad


ROS_SCALARS = (bool, int, float, str)


def ros_parameter_problems(s: Scenario) -> list[str]:
    """What in ``flatten(scenario)`` is not a ROS parameter, or does not come back as the same scenario
    (nor from the scenario's own YAML dump)."""
    params = flatten(scenario_to_mapping(s))
    bad = []
    for name, v in params.items():
        if isinstance(v, list):
            kinds = {type(x) for x in v}
            if not v or len(kinds) != 1 or kinds.pop() not in ROS_SCALARS:
                bad.append(f"{name}={v!r} is not a homogeneous non-empty ROS array")
        elif not isinstance(v, ROS_SCALARS):
            bad.append(f"{name}={v!r} is not a ROS parameter type")
        elif isinstance(v, int) and not isinstance(v, bool) and not -(2**63) <= v < 2**63:
            bad.append(f"{name}={v} overflows a ROS int64")
    if scenario_from_mapping(unflatten(params)) != s:
        bad.append("unflatten(flatten(scenario)) is not the same scenario")
    if scenario_from_mapping(parse_yaml(dump_yaml(scenario_to_mapping(s)), "scenario.yaml")) != s:
        bad.append("the scenario does not read back from its YAML dump (msr-run's scenario.yaml)")
    return bad


def exercise(s: Scenario, max_steps: int = 25) -> None:
    """Fly an accepted scenario for a few control periods through the graph's cores and run the FDI.

    Raises (AssertionError or the core's own error) when the scenario makes the flight or the FDI
    fail: a value the schema should have refused. The run is shortened (the fault moved into it) and
    the paper design is used (the improved one optimises for 2 s; it starts from the same eigenstructure).
    """
    ts = s.time.control_period_s
    drawn = drawn_dispersions(s)  # a dispersed NAV flies its drawn latency
    latency = s.nav_latency_steps + (0 if drawn is None else round(drawn.nav_latency_s / ts))
    steps = min(s.n_steps, latency + max_steps)
    update: dict[str, Any] = {
        "time": s.time.model_copy(update={"duration_s": steps * ts}),
        "fdi": s.fdi.model_copy(update={"design": "paper"}),
    }
    if s.fault is not None:
        update["fault"] = s.fault.model_copy(update={"onset_s": min(s.fault.onset_s, 0.5 * steps * ts)})
    short = s.model_copy(update=update)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # an overflow or a NaN in the cores is a failure
        _exercise(short, steps, latency)


def _exercise(short: Scenario, steps: int, latency_steps: int) -> None:
    from msr_fdi_node.design import design_inputs, plain_design
    from msr_fdi_node.fdi import fdi_from_scenario
    from msr_orchestrator.studies.fast_path import fly, replay_fdi

    flight = fly(short, make_scheme=lambda: fdi_from_scenario(short))  # closed loop on the paper's scheme
    for name in ("position_lvlh_m", "velocity_lvlh_mps", "attitude_error_deg"):
        a = getattr(flight, name)
        assert np.all(np.isfinite(a)), f"{name} of the flight is not finite: {a}"
    rates = flight.open_rates
    assert np.all(np.isfinite(rates)) and rates.min() >= 0 and rates.max() <= 1 + 1e-12, rates
    run = replay_fdi(flight, fdi_from_scenario(short))
    valid = [x for x in run.statuses if x.validity in (0, 4)]
    assert len(valid) == steps + 1 - latency_steps, [x.validity for x in run.statuses]
    assert all(np.all(np.isfinite(x.residual)) for x in valid)
    plain_design(design_inputs(short))


# --------------------------------------------------------------------------- processes
def nodes_under(folder: Path) -> list[int]:
    """Pids of project node processes (``graph.node_processes``) whose command line mentions ``folder``."""
    from msr_orchestrator.graph.processes import node_processes

    out = []
    for pid in node_processes():
        try:
            if str(folder) in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace"):
                out.append(pid)
        except OSError:
            continue
    return out


def child_processes() -> list[int]:
    """Pids of the live children of this process (a CLI that started nodes would leave some)."""
    me = str(os.getpid())
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[1] == me and fields[0] != "Z":
            out.append(int(entry.name))
    return out
