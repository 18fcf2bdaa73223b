"""Scenario schema: every physical parameter of a run, with its unit in its name.

A scenario is a YAML document validated by :func:`load_scenario`. Unknown keys, missing
keys, wrong types and out-of-range values are refused with :class:`ScenarioError`, whose
message names the dotted path of the field and the value that was given. The sources of
the reference values are written beside them in ``scenarios/*.yaml`` and in the README.
"""

from __future__ import annotations

import copy
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]

N_THRUSTERS = 8


class ScenarioError(ValueError):
    """A scenario (file, override or mapping) that does not validate; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class FaultType(StrEnum):
    """Thruster fault kinds of eq. (30)."""

    STUCK_OPEN = "stuck_open"
    STUCK_CLOSED = "stuck_closed"
    STUCK_AT = "stuck_at"
    LOSS_OF_EFFICIENCY = "loss_of_efficiency"


class Time(_Strict):
    control_period_s: Pos = 0.1
    """Ts: NAV, guidance, control and FDI period (the paper's 0.1 s)."""
    integration_step_s: Pos = 0.01
    """Fixed RK4 step of the dynamics; must divide the control period."""
    duration_s: Pos
    """Sim time at which the run ends."""

    @model_validator(mode="after")
    def _steps_divide(self) -> Time:
        ratio = self.control_period_s / self.integration_step_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"integration_step_s={self.integration_step_s} must divide control_period_s="
                f"{self.control_period_s} into a whole number of steps"
            )
        if self.duration_s < self.control_period_s:
            raise ValueError(f"duration_s={self.duration_s} is shorter than one control period")
        return self


class Atmosphere(_Strict):
    reference_density_kgpm3: NonNeg
    reference_altitude_m: NonNeg
    scale_height_m: Pos


class Mars(_Strict):
    gm_m3ps2: Pos
    equatorial_radius_m: Pos
    j2: NonNeg
    atmosphere: Atmosphere
    solar_pressure_npm2: NonNeg
    """Solar radiation pressure at Mars' distance from the Sun."""
    sun_direction_inertial: Vec3
    """Unit vector from Mars to the Sun in the Mars inertial frame (held fixed over a run)."""

    @model_validator(mode="after")
    def _unit_sun(self) -> Mars:
        n = sum(c * c for c in self.sun_direction_inertial) ** 0.5
        if abs(n - 1.0) > 1e-6:
            raise ValueError(f"sun_direction_inertial={self.sun_direction_inertial} must be a unit vector")
        return self


class Perturbations(_Strict):
    j2: bool = True
    drag: bool = True
    srp: bool = True


class Orbit(_Strict):
    """Target orbit: circular, given by altitude and orientation."""

    altitude_m: Pos
    inclination_deg: Annotated[float, Field(ge=0.0, le=180.0)]
    raan_deg: Finite
    argument_of_latitude_deg: Finite
    """Target position along its orbit at t = 0."""


class Body(_Strict):
    mass_kg: Pos
    drag_area_m2: NonNeg
    drag_coefficient: NonNeg
    srp_area_m2: NonNeg
    reflectivity_coefficient: Annotated[float, Field(ge=0.0, le=2.0)]
    """C_R of the cannonball model, 1 (absorbing) to 2 (mirror)."""


class InitialState(_Strict):
    position_lvlh_m: Vec3
    """Chaser position relative to the target, target LVLH frame (x V-bar, z R-bar)."""
    velocity_lvlh_mps: Vec3
    """Chaser velocity relative to the target, as seen in the rotating LVLH frame."""
    attitude_error_deg: Vec3 = [0.0, 0.0, 0.0]
    """Rotation vector from the LVLH-aligned attitude to the initial chaser attitude."""
    rate_body_radps: Vec3 = [0.0, 0.0, 0.0]
    """Chaser angular rate relative to LVLH, body frame."""


class Chaser(Body):
    inertia_kgm2: Vec3
    """Principal moments of inertia about the body axes."""
    initial: InitialState


class Delay(_Strict):
    nominal_s: Pos = 0.1
    """tau0 of eq. (7)."""
    variation_bound_s: NonNeg = 0.03
    """delta-bar of eq. (7): |delta(t)| <= delta-bar."""
    correlation_time_s: Pos = 2.0
    """delta(t) is a seeded, band-limited random signal with this correlation time."""

    @model_validator(mode="after")
    def _positive_delay(self) -> Delay:
        if self.variation_bound_s >= self.nominal_s:
            raise ValueError(f"variation_bound_s={self.variation_bound_s} must be below nominal_s={self.nominal_s}")
        return self


class Thrusters(_Strict):
    thrust_n: Pos
    positions_body_m: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]
    directions_body: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]
    """Unit thrust direction of each thruster (the force on the chaser), body frame."""
    min_on_time_s: NonNeg = 0.015
    rise_time_s: NonNeg = 0.005
    rise_time_uncertainty_s: NonNeg = 0.002
    """Each pulse's rise time is drawn uniformly in rise_time_s ± this."""
    delay: Delay = Delay()

    @model_validator(mode="after")
    def _unit_directions(self) -> Thrusters:
        for i, d in enumerate(self.directions_body):
            n = sum(c * c for c in d) ** 0.5
            if abs(n - 1.0) > 1e-6:
                raise ValueError(f"directions_body[{i}]={d} must be a unit vector (norm {n:.6g})")
        if self.rise_time_uncertainty_s > self.rise_time_s:
            raise ValueError(
                f"rise_time_uncertainty_s={self.rise_time_uncertainty_s} exceeds rise_time_s={self.rise_time_s}"
            )
        return self


class Nav(_Strict):
    lidar_noise_m: NonNeg
    """Half-width of the uniform LIDAR noise per axis."""
    quaternion_noise_deg: NonNeg
    """Half-width of the uniform small-angle noise per axis, both attitude estimates."""
    latency_s: NonNeg = 0.1
    """NAV-to-control delay; a whole number of control periods."""


class Guidance(_Strict):
    capture_position_lvlh_m: Vec3
    """Where the approach ends (the capture point), target LVLH frame."""
    closing_speed_far_mps: Pos
    """Closing speed at the start of the last 20 m."""
    closing_speed_near_mps: Pos
    """Closing speed at the capture point; the profile is linear in distance between the two."""


class Control(_Strict):
    translation_bandwidth_radps: Pos = 0.05
    translation_damping: Pos = 0.9
    attitude_bandwidth_radps: Pos = 0.3
    attitude_damping: Pos = 0.9


class Fault(_Strict):
    thruster: Annotated[int, Field(ge=1, le=N_THRUSTERS, strict=True)]
    type: FaultType
    onset_s: NonNeg
    duration_s: Pos
    value: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    """c for stuck_at, psi for loss_of_efficiency (eq. 30); must be absent otherwise."""

    @model_validator(mode="after")
    def _value_matches_type(self) -> Fault:
        needs = self.type in (FaultType.STUCK_AT, FaultType.LOSS_OF_EFFICIENCY)
        if needs and self.value is None:
            raise ValueError(f"value is required for type {self.type.value}")
        if not needs and self.value is not None:
            raise ValueError(f"value={self.value} is only meaningful for stuck_at and loss_of_efficiency")
        return self

    @property
    def end_s(self) -> float:
        return self.onset_s + self.duration_s


class Fdi(_Strict):
    """FDI design and run-time settings (section 3.2)."""

    design: Literal["paper", "improved"] = "paper"
    eigenvalues: Annotated[list[float], Field(min_length=9, max_length=9)] = [
        -0.50,
        -0.51,
        -0.52,
        -0.53,
        -0.54,
        -0.55,
        -0.56,
        -0.57,
        -0.58,
    ]
    """Observer eigenvalues, rad/s (all near -0.5 in the paper), distinct and negative."""
    threshold_m: Pos = 0.01
    """J_T of decision (32)."""
    window_samples: Annotated[int, Field(ge=1, le=10000)] = 20
    """N of isolation (33)."""
    confirmation_samples: Annotated[int, Field(ge=1, le=10000)] = 10
    """N_c of eq. (34)."""
    combination: Literal["smallest", "single", "vote"] = "vote"
    single_residual: Annotated[int, Field(ge=1, le=3)] = 1
    """Residual used when combination is 'single'."""
    min_rate: NonNeg = 0.0
    """Remark 3: thrusters whose windowed mean open rate is below this are left out (0 = off)."""
    isolation: Literal["correlation", "direction"] = "correlation"

    @model_validator(mode="after")
    def _stable_distinct(self) -> Fdi:
        if any(e >= 0 for e in self.eigenvalues):
            raise ValueError(f"eigenvalues={self.eigenvalues} must all be negative")
        if len(set(self.eigenvalues)) != len(self.eigenvalues):
            raise ValueError(f"eigenvalues={self.eigenvalues} must be distinct")
        return self


class Scenario(_Strict):
    name: str
    description: str = ""
    seed: Annotated[int, Field(ge=0, le=2**32 - 1, strict=True)] = 0
    time: Time
    mars: Mars
    perturbations: Perturbations = Perturbations()
    orbit: Orbit
    target: Body
    chaser: Chaser
    thrusters: Thrusters
    nav: Nav
    guidance: Guidance
    control: Control = Control()
    fault: Fault | None
    fdi: Fdi = Fdi()

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        ts = self.time.control_period_s
        steps = self.nav.latency_s / ts
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(f"nav.latency_s={self.nav.latency_s} must be a whole number of control periods ({ts} s)")
        if self.fault is not None and self.fault.onset_s >= self.time.duration_s:
            raise ValueError(f"fault.onset_s={self.fault.onset_s} is not before time.duration_s={self.time.duration_s}")
        return self

    @property
    def nav_latency_steps(self) -> int:
        return round(self.nav.latency_s / self.time.control_period_s)

    @property
    def substeps(self) -> int:
        return round(self.time.control_period_s / self.time.integration_step_s)

    @property
    def n_steps(self) -> int:
        """Number of control periods in the run."""
        return round(self.time.duration_s / self.time.control_period_s)


def _describe(err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        path = ".".join(str(p) for p in e["loc"]) or "(document)"
        given = e.get("input")
        msg = e["msg"]
        if e["type"] == "missing":
            lines.append(f"{path}: missing (required field)")
        elif e["type"] == "extra_forbidden":
            lines.append(f"{path}: unknown field (given {given!r})")
        elif e["type"] == "value_error":
            # raised by a cross-field check, whose message names the fields and their values
            where = "" if path == "(document)" else f"{path}: "
            lines.append(f"{where}{msg.removeprefix('Value error, ')}")
        else:
            lines.append(f"{path}: {msg} (given {given!r})")
    return "; ".join(lines)


def scenario_from_mapping(data: Any, source: str = "scenario") -> Scenario:
    """Validate a mapping (parsed YAML) into a :class:`Scenario`, or raise :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the document must be a mapping of fields, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {_describe(err)}") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` into a dotted path and a YAML-parsed value."""
    if "=" not in text:
        raise ScenarioError(f"override {text!r}: expected KEY=VALUE with a dotted key, e.g. fault.thruster=3")
    key, raw = text.split("=", 1)
    path = key.strip().split(".")
    if not all(path):
        raise ScenarioError(f"override {text!r}: empty component in key {key!r}")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as err:
        raise ScenarioError(f"override {text!r}: value is not valid YAML ({err})") from None
    return path, value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Return a copy of ``data`` with each ``KEY=VALUE`` override set at its dotted path."""
    out = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        node: Any = out
        for i, part in enumerate(path[:-1]):
            if isinstance(node, dict) and isinstance(node.get(part), dict):
                node = node[part]
            elif isinstance(node, dict) and node.get(part) is None:
                # an absent or null section (fdi: defaults, fault: null): validation names a wrong one
                node[part] = {}
                node = node[part]
            else:
                where = ".".join(path[: i + 1])
                raise ScenarioError(f"override {text!r}: {where} is not a section of the scenario")
        if not isinstance(node, dict):
            raise ScenarioError(f"override {text!r}: {'.'.join(path[:-1])} is not a section")
        node[path[-1]] = value
    return out


def read_scenario_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a scenario YAML file into a mapping, or raise :class:`ScenarioError`."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ScenarioError(f"{p}: cannot read scenario ({err.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ScenarioError(f"{p}: not valid YAML ({err})") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{p}: the document must be a mapping of fields, got {type(data).__name__}")
    return data


def load_scenario(path: str | Path, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    """Load, override and validate a scenario file.

    Parameters
    ----------
    path : scenario YAML file.
    overrides : ``KEY=VALUE`` strings with dotted keys, validated exactly like the file.
    seed : replaces the scenario's ``seed`` when given.
    """
    data = read_scenario_mapping(path)
    if overrides:
        data = apply_overrides(data, overrides)
    if seed is not None:
        data["seed"] = seed
    return scenario_from_mapping(data, source=str(path))


def scenario_to_mapping(s: Scenario) -> dict[str, Any]:
    """Plain mapping (YAML-ready) of a validated scenario; ``scenario_from_mapping`` inverts it."""
    return s.model_dump(mode="json")
