"""Scenario schema: every physical parameter of a run, with its unit in its name.

A scenario is a YAML document validated by :func:`load_scenario`. Unknown keys, missing
keys, duplicated keys, wrong types (no coercion: ``"0.1"``, ``true`` or ``2.5`` for an integer
are refused) and out-of-range values are refused with :class:`ScenarioError`, whose message
names the dotted path of the field and the value that was given. The sources of the reference
values are written beside them in ``scenarios/*.yaml`` and in the README; the source or reason
of each bound is written in the field's description (the docstring under it).

A cross-field check writes each field it names as ``name=value``, with the name relative to its
section; :func:`describe_validation_error` turns them into dotted paths (``time.duration_s=10``).
"""

from __future__ import annotations

import copy
import functools
import itertools
import math
import re
import reprlib
import types
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]

N_THRUSTERS = 8
MAX_RANGE_M = 10_000.0
"""Largest relative distance (initial chaser position, capture point), m. Chosen: the emulator covers
the close-range LIDAR phase (the reference approach starts at 20 m); 10 km bounds it generously."""
MAX_STEPS = 1_000_000
"""Largest number of control periods in a run: at 10 Hz, 27.8 h of sim time. Chosen: bounds the bag
(about 1 kB per step on the eight recorded topics) and the memory of the in-process fast path."""
MAX_SUBSTEPS = 1000
"""Largest number of RK4 steps per control period (the reference uses 10). Chosen: bounds the CPU time
of one step of the dynamics."""
MAX_NAV_LATENCY_STEPS = 50
"""Largest NAV latency in control periods: the FDI node keeps the last 64 commands by stamp
(``COMMAND_HISTORY`` in msr_fdi_node/gate.py) to match each sample's measurement instant."""
MAX_DRAG_DENSITY_KGPM3 = 1e-7
"""Largest atmospheric density at the target's altitude, kg/m³. Chosen: 10^6 times the reference
exosphere (1e-13); above it drag on the chaser (~13 N at 3.4 km/s for 22 m² C_D A) rivals its 22 N
thrusters and is no longer a perturbation of a rendezvous."""
MAX_ORBIT_RATE_X_PERIOD = 0.1
"""Largest n·Ts (orbital rate times control period): at least 63 control periods per orbit. Chosen:
the discrete FDI and GNC models are Tustin/zero-order-hold images of the CW model over one period
(the reference has n·Ts = 8.5e-5; tests/dynamics/test_dyn_cw.py flies n·Ts = 8.5e-3)."""
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$"
"""A scenario name: it names the run folder (runs/<name>-<time>-seed<N>), so no path separators."""


class ScenarioError(ValueError):
    """A scenario (file, override or mapping) that does not validate; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True)

    @field_validator("*", mode="after")
    @classmethod
    def _no_negative_zero(cls, v: Any) -> Any:
        """-0.0 is 0.0: numpy refuses a uniform noise of half-width -0.0 (found by tests/hostile)."""
        return 0.0 if isinstance(v, float) and v == 0.0 else v


class FaultType(StrEnum):
    """Thruster fault kinds of eq. (30)."""

    STUCK_OPEN = "stuck_open"
    STUCK_CLOSED = "stuck_closed"
    STUCK_AT = "stuck_at"
    LOSS_OF_EFFICIENCY = "loss_of_efficiency"


def check_fault_value(fault_type: str, value: float | None) -> None:
    """Refuse a fault value that does not fit the kind: c of stuck_at and psi of loss_of_efficiency (eq. 30) are
    required, the other kinds take none. Raises ValueError naming the value and the type."""
    kind = FaultType(fault_type)
    needs = kind in (FaultType.STUCK_AT, FaultType.LOSS_OF_EFFICIENCY)
    if needs and value is None:
        raise ValueError(f"value=None: a value is required for type={kind.value}")
    if not needs and value is not None:
        raise ValueError(f"value={value} is only meaningful for stuck_at and loss_of_efficiency, not type={kind.value}")


def _whole(ratio: float) -> bool:
    return math.isfinite(ratio) and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, abs(ratio))


def _norm(v: list[float]) -> float:
    return math.sqrt(sum(c * c for c in v))


class Time(_Strict):
    control_period_s: Annotated[float, Field(ge=1e-3, le=10.0, allow_inf_nan=False)] = 0.1
    """Ts: NAV, guidance, control and FDI period, s (the paper's 0.1 s). Bounds chosen: 1 ms (1 kHz, faster than
    the graph steps: 1.85 ms per step at --speed max) to 10 s (tests/dynamics/test_dyn_cw.py flies 10 s periods)."""
    integration_step_s: Pos = 0.01
    """Fixed RK4 step of the dynamics, s; must divide the control period into 1..MAX_SUBSTEPS (1000) steps."""
    duration_s: Annotated[float, Field(gt=0.0, le=86_400.0, allow_inf_nan=False)]
    """Sim time at which the run ends, s: a whole number of control periods, at most MAX_STEPS (10^6) of
    them and at most one day (chosen: the reference approach takes 1400 s)."""

    @model_validator(mode="after")
    def _steps_divide(self) -> Time:
        ratio = self.control_period_s / self.integration_step_s
        if not (_whole(ratio) and 1 <= round(ratio) <= MAX_SUBSTEPS):
            raise ValueError(
                f"integration_step_s={self.integration_step_s} must divide control_period_s="
                f"{self.control_period_s} into a whole number of steps, 1 to {MAX_SUBSTEPS}"
            )
        periods = self.duration_s / self.control_period_s
        if self.duration_s < self.control_period_s:
            raise ValueError(
                f"duration_s={self.duration_s} is shorter than one control period control_period_s="
                f"{self.control_period_s}"
            )
        if not _whole(periods):
            raise ValueError(
                f"duration_s={self.duration_s} must be a whole number of control periods control_period_s="
                f"{self.control_period_s}"
            )
        if round(periods) > MAX_STEPS:
            raise ValueError(
                f"duration_s={self.duration_s} is {round(periods)} control periods of control_period_s="
                f"{self.control_period_s}, more than {MAX_STEPS}"
            )
        return self


class Atmosphere(_Strict):
    reference_density_kgpm3: Annotated[float, Field(ge=0.0, le=2.0, allow_inf_nan=False)]
    """Density at the reference altitude, kg/m³ (0 = no drag). Bound chosen: Earth's sea level (1.2)
    and Mars' surface (0.02) are below 2; the density at the orbit is checked against
    MAX_DRAG_DENSITY_KGPM3."""
    reference_altitude_m: Annotated[float, Field(ge=0.0, le=1e7, allow_inf_nan=False)]
    """Altitude of the reference density above the equatorial radius, m (chosen bound: 10,000 km)."""
    scale_height_m: Annotated[float, Field(ge=1e3, le=1e6, allow_inf_nan=False)]
    """Exponential scale height, m. Chosen bounds: 1 km to 1000 km (Mars' is 11 km at the surface and
    about 30 km in the exosphere)."""


class Mars(_Strict):
    gm_m3ps2: Annotated[float, Field(ge=1e5, le=1e18, allow_inf_nan=False)]
    """Gravitational parameter, m³/s² (Mars 4.28e13, JPL). Bounds: 1e5, below Phobos' 7.1e5, to 1e18, above
    Jupiter's 1.27e17 (a vanishing GM leaves the target without orbital velocity and the LVLH frame undefined)."""
    equatorial_radius_m: Annotated[float, Field(gt=0.0, le=1e8, allow_inf_nan=False)]
    """Equatorial radius, m (Mars 3396.2 km). Bound: Jupiter's 71,492 km is the largest of a planet."""
    j2: Annotated[float, Field(ge=0.0, le=0.1, allow_inf_nan=False)]
    """Unnormalised J2 (Mars 1.96e-3). Bound chosen: Jupiter's 1.47e-2 is below 0.1."""
    atmosphere: Atmosphere
    """Exponential atmosphere of the drag model."""
    solar_pressure_npm2: Annotated[float, Field(ge=0.0, le=1e-2, allow_inf_nan=False)]
    """Solar radiation pressure at Mars' distance from the Sun, N/m² (1.96e-6). Bound chosen: 1e-2, 5000
    times Mercury's (tests/dynamics/test_dyn_integration.py magnifies it 1000 times to see it)."""
    sun_direction_inertial: Vec3
    """Unit vector from Mars to the Sun in the Mars inertial frame (held fixed over a run)."""

    @model_validator(mode="after")
    def _unit_sun(self) -> Mars:
        n = _norm(self.sun_direction_inertial)
        if abs(n - 1.0) > 1e-6:
            raise ValueError(
                f"sun_direction_inertial={self.sun_direction_inertial} must be a unit vector (norm {n:.6g})"
            )
        return self


class Perturbations(_Strict):
    j2: bool = True
    """Mars' J2 on both bodies (the gravity field's oblateness term)."""
    drag: bool = True
    """Atmospheric drag on both bodies (exponential atmosphere)."""
    srp: bool = True
    """Solar radiation pressure on both bodies (cannonball model)."""


class Orbit(_Strict):
    """Target orbit: circular, given by altitude and orientation."""

    altitude_m: Annotated[float, Field(gt=0.0, le=1e9, allow_inf_nan=False)]
    """Altitude above the equatorial radius, m (reference 500 km). Bound chosen: 10^6 km, beyond Mars'
    sphere of influence (5.8e5 km)."""
    inclination_deg: Annotated[float, Field(ge=0.0, le=180.0, allow_inf_nan=False)]
    """Inclination, deg, 0 to 180 by definition."""
    raan_deg: Annotated[float, Field(ge=-360.0, le=360.0, allow_inf_nan=False)]
    """Right ascension of the ascending node, deg, within one turn either way."""
    argument_of_latitude_deg: Annotated[float, Field(ge=-360.0, le=360.0, allow_inf_nan=False)]
    """Target position along its orbit at t = 0, deg, within one turn either way."""


class Body(_Strict):
    mass_kg: Annotated[float, Field(ge=0.1, le=1e6, allow_inf_nan=False)]
    """Mass, kg. Chosen bounds: 0.1 kg to 1000 t (the sample container is 5 kg, the ISS 420 t)."""
    drag_area_m2: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)]
    """Cross-section for drag, m². Chosen bound: 10^4 m² (the ISS with its arrays is about 2500 m²)."""
    drag_coefficient: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)]
    """C_D (free-molecular flow 2 to 4). Chosen bound: 10."""
    srp_area_m2: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)]
    """Cross-section for solar radiation pressure, m² (same bound as drag_area_m2)."""
    reflectivity_coefficient: Annotated[float, Field(ge=1.0, le=2.0, allow_inf_nan=False)]
    """C_R of the cannonball model, 1 (absorbing) to 2 (mirror) by definition (C_R = 1 + reflectivity)."""


class InitialState(_Strict):
    position_lvlh_m: Vec3
    """Chaser position relative to the target, target LVLH frame (x V-bar, z R-bar), m; at most
    MAX_RANGE_M (10 km) from it."""
    velocity_lvlh_mps: Vec3
    """Chaser velocity relative to the target, as seen in the rotating LVLH frame, m/s; at most 10 m/s
    (chosen: 500 times the reference closing speed)."""
    attitude_error_deg: Vec3 = [0.0, 0.0, 0.0]
    """Rotation vector from the LVLH-aligned attitude to the initial chaser attitude, deg; at most 180
    (a larger rotation is the same attitude as a smaller one)."""
    rate_body_radps: Vec3 = [0.0, 0.0, 0.0]
    """Chaser angular rate relative to LVLH, body frame, rad/s; at most 1 rad/s (chosen: 57 deg/s, a
    tumbling spacecraft)."""

    @model_validator(mode="after")
    def _magnitudes(self) -> InitialState:
        for name, limit in (
            ("position_lvlh_m", MAX_RANGE_M),
            ("velocity_lvlh_mps", 10.0),
            ("attitude_error_deg", 180.0),
            ("rate_body_radps", 1.0),
        ):
            v = getattr(self, name)
            if _norm(v) > limit:
                raise ValueError(f"{name}={v} has norm {_norm(v):.6g}, more than {limit:g}")
        return self


class Chaser(Body):
    inertia_kgm2: Vec3
    """Principal moments of inertia about the body axes, kg m²: each in [1, 1e9] (chosen bounds: below 1 kg m²
    a 22 N thruster's torque spins the body faster than the RK4 step resolves) and each at most the sum of
    the other two (a rigid body's moments satisfy the triangle inequality)."""
    initial: InitialState
    """State at t = 0 relative to the target."""

    @model_validator(mode="after")
    def _physical_inertia(self) -> Chaser:
        a, b, c = self.inertia_kgm2
        if not all(1.0 <= x <= 1e9 for x in (a, b, c)):
            raise ValueError(f"inertia_kgm2={self.inertia_kgm2} must each be in [1, 1e9]")
        tol = 1e-9 * (a + b + c)
        if a > b + c + tol or b > a + c + tol or c > a + b + tol:
            raise ValueError(f"inertia_kgm2={self.inertia_kgm2} breaks the triangle inequality of principal moments")
        return self


class Delay(_Strict):
    nominal_s: Annotated[float, Field(ge=1e-3, le=1.0, allow_inf_nan=False)] = 0.1
    """tau0 of eq. (7), s, at most 10 control periods. Chosen bounds: 1 ms to 1 s (the paper's is Ts =
    0.1 s); the first-order Padé model of the delay (eq. 8) is meant for delays of the order of Ts."""
    variation_bound_s: NonNeg = 0.03
    """delta-bar of eq. (7), s: |delta(t)| <= delta-bar, below nominal_s (the delay stays positive)."""
    correlation_time_s: Annotated[float, Field(gt=0.0, le=1e4, allow_inf_nan=False)] = 2.0
    """delta(t) is a seeded, band-limited random signal with this correlation time, s (chosen bound 10^4 s,
    longer than any run of the reference length)."""

    @model_validator(mode="after")
    def _positive_delay(self) -> Delay:
        if self.variation_bound_s >= self.nominal_s:
            raise ValueError(
                f"variation_bound_s={self.variation_bound_s} must be below nominal_s (nominal_s={self.nominal_s})"
            )
        return self


class Branch(_Strict):
    """A redundant thruster branch (B): 8 more thrusters, numbered 9..16, driven by the same 8 channels of
    thruster management when the drive electronics are switched to it (a recovery's action; branch A flies
    until then). Rendezvous chasers carry such a second, separately valved set so that one thruster failure
    is tolerated; no layout of the MSR chaser's branches is public, so the layout defaults to branch A's (each
    B thruster beside its A twin, chosen). The count is the channels', 8."""

    positions_body_m: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)] | None = None
    """Positions of thrusters 9..16 in the body frame, m (null: branch A's), each within 100 m of the centre of mass."""
    directions_body: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)] | None = None
    """Unit thrust directions of thrusters 9..16, body frame (null: branch A's)."""


class Valves(_Strict):
    """The latch valves between the propellant tanks and the thrusters. A closed valve stops every thruster
    it feeds, whatever that thruster's fault: a stuck-open valve seat downstream of it gets no propellant."""

    valve_of_thruster: (
        Annotated[
            list[Annotated[int, Field(ge=1, le=2 * N_THRUSTERS)]],
            Field(min_length=N_THRUSTERS, max_length=2 * N_THRUSTERS),
        ]
        | None
    ) = None
    """The valve each thruster is fed through, thruster 1 first (thrusters 1..8 are branch A, 9..16 branch B),
    the valves numbered 1.. with none skipped: one entry per thruster on board. Null: one valve per thruster,
    valve i feeding thruster i (the finest isolation a recovery can make)."""
    closing_time_s: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)] = 0.05
    """From the close command to no flow, s. Reference 50 ms, chosen: latching isolation valves of this class
    switch in 10-50 ms (the slow end taken); the recovery commands at a control instant, so the thrust stops
    this long after it. Chosen bound: 10 s."""


class Thrusters(_Strict):
    thrust_n: Annotated[float, Field(ge=1e-3, le=1e4, allow_inf_nan=False)]
    """Thrust of each thruster fully open, N (reference 22 N). Chosen bounds: 1 mN (cold-gas micro-thrusters;
    at 5e-324 N the allocator's normalisation overflows) to 10 kN."""
    positions_body_m: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]
    """Thruster positions in the body frame, m, each within 100 m of the centre of mass (chosen bound;
    the body is 2.5 x 2 x 2 m)."""
    directions_body: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]
    """Unit thrust direction of each thruster (the force on the chaser), body frame."""
    min_on_time_s: NonNeg = 0.015
    """Minimum on-time of a pulse, s, at most one control period (the modulator's quantum)."""
    rise_time_s: NonNeg = 0.005
    """Linear thrust ramp of each pulse, s, at most one control period."""
    rise_time_uncertainty_s: NonNeg = 0.002
    """Each pulse's rise time is drawn uniformly in rise_time_s ± this, s (at most rise_time_s)."""
    delay: Delay = Delay()
    """Modulator delay of eq. (7)."""
    specific_impulse_s: Annotated[float, Field(ge=10.0, le=1e4, allow_inf_nan=False)] = 290.0
    """Isp of each thruster, s: the propellant of a run is its delivered impulse / (Isp g0). Reference 290 s,
    the 22 N MMH/MON bipropellant thruster class (about 285-295 s in manufacturers' data sheets). Only the
    run's outcome reads it (the flown mass is constant over a 20 m approach: about 1 kg of 2000). Chosen
    bounds: 10 s (below cold gas, about 70 s) to 10^4 s (above ion engines)."""

    branch_b: Branch | None = None
    """The redundant thruster branch B (thrusters 9..16), or null for a chaser with branch A alone."""
    valves: Valves = Valves()
    """The latch valves that feed the thrusters of both branches."""

    @property
    def n_physical(self) -> int:
        """Thrusters on board: 8 (branch A) or 16 (A then B)."""
        return N_THRUSTERS * (1 if self.branch_b is None else 2)

    def valve_feeds(self) -> list[list[int]]:
        """The thrusters (numbers 1..n_physical) each valve feeds: ``valves.feeds``, or one valve per thruster."""
        valve_of = self.valves.valve_of_thruster
        if valve_of is None:
            return [[i] for i in range(1, self.n_physical + 1)]
        return [[t for t, v in enumerate(valve_of, 1) if v == valve] for valve in range(1, max(valve_of) + 1)]

    def branch_layout(self, branch: int) -> tuple[list[list[float]], list[list[float]]]:
        """Positions (8, 3) m and unit directions (8, 3) of branch ``branch`` (0: A, 1: B), body frame."""
        if branch == 0:
            return self.positions_body_m, self.directions_body
        b = self.branch_b
        if b is None:
            raise ValueError("thrusters.branch_b is null: the chaser has no branch B")
        return (
            self.positions_body_m if b.positions_body_m is None else b.positions_body_m,
            self.directions_body if b.directions_body is None else b.directions_body,
        )

    @model_validator(mode="after")
    def _geometry(self) -> Thrusters:
        valve_of = self.valves.valve_of_thruster
        if valve_of is not None:
            if len(valve_of) != self.n_physical:
                raise ValueError(
                    f"valves.valve_of_thruster={valve_of} must name one valve for each of the {self.n_physical} "
                    f"thrusters on board (branch_b={'null' if self.branch_b is None else 'given'})"
                )
            if sorted(set(valve_of)) != list(range(1, max(valve_of) + 1)):
                raise ValueError(f"valves.valve_of_thruster={valve_of} must number the valves 1.. with none skipped")
        if self.branch_b is not None:
            for i, v in enumerate(self.branch_b.positions_body_m or []):
                if _norm(v) > 100.0:
                    raise ValueError(f"branch_b.positions_body_m.{i}={v} is more than 100 m from the centre of mass")
            for i, v in enumerate(self.branch_b.directions_body or []):
                if abs(_norm(v) - 1.0) > 1e-6:
                    raise ValueError(f"branch_b.directions_body.{i}={v} must be a unit vector (norm {_norm(v):.6g})")
        for i, p in enumerate(self.positions_body_m):
            if _norm(p) > 100.0:
                raise ValueError(f"positions_body_m.{i}={p} is more than 100 m from the centre of mass")
        for i, d in enumerate(self.directions_body):
            n = _norm(d)
            if abs(n - 1.0) > 1e-6:
                raise ValueError(f"directions_body.{i}={d} must be a unit vector (norm {n:.6g})")
        if self.rise_time_uncertainty_s > self.rise_time_s:
            raise ValueError(
                f"rise_time_uncertainty_s={self.rise_time_uncertainty_s} exceeds rise_time_s={self.rise_time_s}"
            )
        return self


class Nav(_Strict):
    lidar_noise_m: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
    """Half-width of the uniform LIDAR noise per axis, m (reference 2 mm). Chosen bound: 1 m."""
    quaternion_noise_deg: Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)]
    """Half-width of the uniform small-angle noise per axis, both attitude estimates, deg (reference 0.02).
    Bound: 10 deg, where the small-angle noise model still holds (chosen)."""
    latency_s: Annotated[float, Field(ge=0.0, le=500.0, allow_inf_nan=False)] = 0.1
    """NAV-to-control delay, s: a whole number of control periods, at most MAX_NAV_LATENCY_STEPS (50)."""


class Guidance(_Strict):
    capture_position_lvlh_m: Vec3
    """Where the approach ends (the capture point), target LVLH frame, m; within MAX_RANGE_M (10 km) of the
    target and at least 1 mm from the chaser's initial position (the approach needs an axis)."""
    closing_speed_far_mps: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)]
    """Closing speed at the start of the last 20 m, m/s (reference 2 cm/s). Chosen bound: 1 m/s."""
    closing_speed_near_mps: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)]
    """Closing speed at the capture point, m/s; the profile is linear in distance between the two."""


class Control(_Strict):
    translation_bandwidth_radps: Annotated[float, Field(ge=1e-5, allow_inf_nan=False)] = 0.05
    """Translation loop (and estimator) bandwidth, rad/s, below the Nyquist rate π/Ts of the control period.
    Floor chosen at 1e-5 rad/s, a hundredth of a low orbit's rate: at 1e-9 the estimator's Riccati
    equation has no finite solution (found by tests/hostile)."""
    translation_damping: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 0.9
    """Translation loop damping ratio (chosen bound 10: far overdamped)."""
    attitude_bandwidth_radps: Annotated[float, Field(ge=1e-5, allow_inf_nan=False)] = 0.3
    """Attitude loop (and estimator) bandwidth, rad/s, below the Nyquist rate π/Ts; same floor as translation."""
    attitude_damping: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 0.9
    """Attitude loop damping ratio (chosen bound 10: far overdamped)."""


class Mission(_Strict):
    """What a run's outcome is measured against (``capture`` and ``safety`` of its result): the approach
    corridor, the capture box and the keep-out sphere. Nothing on board reads them: no function acts on
    them yet (no collision avoidance manoeuvre, no recovery), so they measure the flight, they never change it.

    The corridor is a cone with its apex at the target (the LVLH origin) and its axis along the guidance's
    approach line reversed (from the capture point towards the chaser's initial position; -V-bar for the
    reference approach). The capture box is centred on ``guidance.capture_position_lvlh_m``, its axial
    direction along the approach line."""

    corridor_half_angle_deg: Annotated[float, Field(gt=0.0, lt=90.0, allow_inf_nan=False)] = 10.0
    """Half-angle of the approach corridor cone, deg. Reference 10 deg: Fehse, "Automated Rendezvous and
    Docking of Spacecraft", Cambridge 2003, gives approach corridors of 10-15 deg half-angle for the final
    approach (the narrow end of that range, chosen: the capture point is 1 m from the apex, where 10 deg is
    0.18 m of lateral room). Bound: below 90 deg (a cone)."""
    capture_lateral_tolerance_m: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] = 0.1
    """Largest distance of the chaser from the approach line at capture, m. Reference 0.1 m, chosen: the
    0.25 m orbiting sample container must meet a capture mechanism of the chaser's size (2 m face).
    Chosen bound: 100 m."""
    capture_axial_tolerance_m: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] = 0.1
    """Largest distance of the chaser from the capture point along the approach line at capture (short of
    it or beyond it), m. Reference 0.1 m, chosen as the lateral one. Chosen bound: 100 m."""
    capture_speed_tolerance_mps: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 0.02
    """Largest relative speed at capture, m/s. Reference 2 cm/s, chosen: twice the guidance's 1 cm/s
    arrival speed (guidance.closing_speed_near_mps). Chosen bound: 10 m/s."""
    capture_attitude_tolerance_deg: Annotated[float, Field(gt=0.0, le=180.0, allow_inf_nan=False)] = 5.0
    """Largest chaser attitude error (away from LVLH-aligned, the guidance's attitude) at capture, deg.
    Reference 5 deg, chosen. Bound: 180 deg (every attitude)."""
    keep_out_radius_m: Annotated[float, Field(ge=0.0, le=MAX_RANGE_M, allow_inf_nan=False)] = 0.5
    """Radius of the sphere about the target that the chaser may enter only once captured, m (0: none).
    Reference 0.5 m, chosen: inside the 1 m of the reference capture point, outside the 0.125 m radius of
    the container. Bound: MAX_RANGE_M (10 km)."""


class Cam(_Strict):
    """The collision avoidance manoeuvre: a boost away from the target along the approach line to a hold
    point, then hold. It is the retreat Fehse 2003 (ch. 4, approach safety and collision avoidance) describes for
    the final approach: a manoeuvre opposite to the approach direction, which leaves the corridor's axis
    and cannot bring the chaser nearer to the target. Here thruster management flies it, closed loop, on
    the thrusters the recovery left available."""

    retreat_speed_mps: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] = 0.05
    """Speed of the retreat along the approach line, m/s. Reference 5 cm/s, chosen: 2.5 times the far closing
    speed of the approach (guidance.closing_speed_far_mps, 2 cm/s), which reverses a 1 cm/s closing within a
    few seconds of 22 N thrust. Chosen bound: 1 m/s."""
    hold_range_m: Annotated[float, Field(gt=0.0, le=MAX_RANGE_M, allow_inf_nan=False)] = 10.0
    """Range from the target of the hold point, on the approach line, m. Reference 10 m, chosen: half way back
    along the last 20 m, outside any keep-out sphere. Bound: MAX_RANGE_M (10 km)."""
    time_margin_s: Annotated[float, Field(gt=0.0, le=1e5, allow_inf_nan=False)] = 120.0
    """A CAM is made when the chaser is not in the capture box this long after the guidance's planned capture
    instant, s. Reference 120 s, chosen: the capture window of a passive container is not bounded by the
    target (it drifts with the chaser), so the margin bounds the time lost. Chosen bound: 10^5 s."""


class Recovery(_Strict):
    """What the on-board recovery (``msr_fdir``) does with the FDI's diagnosis.

    * ``none``: nothing (the flight is the FDI's open loop; no recovery node runs).
    * ``switch_branch``: on the first confirmed isolation, close the isolated thruster's valve(s) and switch
      the 8 thruster channels to branch B (``thrusters.branch_b`` must exist).
    * ``close_valve``: on the first confirmed isolation, close the isolated thruster's valve(s) and allocate
      over branch A's remaining thrusters (7 of 8 do not positively span the wrench space on the reference
      layout: the policy shows why branch B is carried).

    With either of the last two, a CAM (``cam``) is made whenever the capture can no longer be met: the NAV
    position outside the corridor (``mission.corridor_half_angle_deg``), or no capture ``cam.time_margin_s``
    after the planned instant."""

    policy: Literal["none", "switch_branch", "close_valve"] = "none"
    """The recovery policy (see the section)."""
    added_latency_s: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)] = 0.0
    """Extra time between the FDI's confirmed isolation and the recovery's action, s: a whole number of
    control periods. 0 in flight; the latency study sets it to find how late an isolation may come. Chosen
    bound: 10^4 s."""
    cam: Cam = Cam()
    """The collision avoidance manoeuvre."""


class Fault(_Strict):
    thruster: Annotated[int, Field(ge=1, le=N_THRUSTERS)]
    """Faulty thruster, 1..8 (the layout's index)."""
    type: Annotated[FaultType, Field(strict=False)]
    """Fault kind of eq. (30): stuck_open, stuck_closed, stuck_at (value = c) or loss_of_efficiency (value = psi)."""
    onset_s: NonNeg
    """Sim time at which the fault starts, s; before the end of the run."""
    duration_s: Annotated[float, Field(ge=1e-3, le=1e6, allow_inf_nan=False)]
    """How long the fault lasts, s (it may outlast the run). Chosen bounds: 1 ms (shorter than the 15 ms
    minimum on-time it has no effect, and onset + duration must differ from the onset) to 10^6 s."""
    value: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] | None = None
    """c for stuck_at, psi for loss_of_efficiency (eq. 30), a fraction in [0, 1]; must be absent otherwise."""

    @model_validator(mode="after")
    def _value_matches_type(self) -> Fault:
        check_fault_value(self.type, self.value)
        return self

    @property
    def end_s(self) -> float:
        return self.onset_s + self.duration_s


class Dispersion(_Strict):
    """How one physical parameter of the flight is drawn about the value the on-board functions use.

    The draw is the flown value's error (in the unit of the field's name); a vector or per-thruster
    parameter draws each component independently from the same distribution."""

    distribution: Literal["uniform", "normal"]
    """'uniform': on [-bound, bound]; 'normal': zero mean, standard deviation ``sigma``, truncated to
    [-bound, bound] (a draw outside is drawn again)."""
    bound: Annotated[float, Field(gt=0.0, le=1e3, allow_inf_nan=False)]
    """The largest error drawn, in the unit of the field (chosen bound 1e3; each field bounds it further)."""
    sigma: Annotated[float, Field(gt=0.0, le=1e3, allow_inf_nan=False)] | None = None
    """Standard deviation of 'normal', required there and refused for 'uniform'; at most ``bound`` (the
    truncation then keeps at least 68 % of the draws)."""
    source: Annotated[str, Field(min_length=1, max_length=500, pattern=r"^[^\x00-\x1f]*$")]
    """Where the bound (and sigma) come from: a specification, a standard or the reason of a choice."""

    @model_validator(mode="after")
    def _sigma_fits(self) -> Dispersion:
        if self.distribution == "normal" and self.sigma is None:
            raise ValueError("sigma=None: a normal dispersion needs its standard deviation")
        if self.distribution == "uniform" and self.sigma is not None:
            raise ValueError(f"sigma={self.sigma} is only meaningful for distribution=normal")
        if self.sigma is not None and self.bound < self.sigma:
            raise ValueError(f"bound={self.bound} is below sigma={self.sigma}: truncate at one sigma or more")
        return self


PerThruster = Annotated[list[Finite], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]


class DrawnDispersions(_Strict):
    """The errors a run flies with, one per component (:class:`Dispersions` says how each is drawn)."""

    thrust_fraction: PerThruster
    """Thrust error of each thruster, fraction of ``thrusters.thrust_n`` (flown thrust = T (1 + e))."""
    misalignment_deg: PerThruster
    """Angle between each thruster's flown and nominal directions, deg."""
    misalignment_azimuth_deg: PerThruster
    """Direction of that tilt about the nominal direction, deg (0 along d x e_k, e_k the body axis least
    aligned with d; 90 along d x (d x e_k) reversed: a right-handed turn about d)."""
    position_m: Annotated[list[Vec3], Field(min_length=N_THRUSTERS, max_length=N_THRUSTERS)]
    """Position error of each thruster, body frame, m."""
    mass_fraction: Finite
    """Chaser mass error, fraction of ``chaser.mass_kg``."""
    com_offset_m: Vec3
    """Centre-of-mass offset from the nominal, body frame, m (thrusters act about the flown one)."""
    inertia_fraction: Vec3
    """Error of each principal moment, fraction of ``chaser.inertia_kgm2``."""
    rise_time_s: PerThruster
    """Added to every commanded rise time of each thruster, s (a flown rise time is at least 0)."""
    lidar_bias_m: Vec3
    """LIDAR position bias, LVLH axes, m."""
    lidar_scale_fraction: Finite
    """LIDAR range scale error, fraction (measured position = (1 + e) x true, plus bias and noise)."""
    nav_latency_s: Finite
    """Added to ``nav.latency_s``, s: a whole number of control periods."""


def _components(value: float | list[Any]) -> list[tuple[str, float]]:
    """(``.i[.j]`` suffix, number) of a number or a nested list of them, in order."""
    if not isinstance(value, list):
        return [("", value)]
    return [(f".{i}{where}", x) for i, v in enumerate(value) for where, x in _components(v)]


def flown_mass_kg(mass_kg: float, drawn: DrawnDispersions | None) -> float:
    """The chaser mass flown, kg (nominal times 1 + the drawn fraction; the nominal without a draw)."""
    return mass_kg if drawn is None else mass_kg * (1.0 + drawn.mass_fraction)


def flown_inertia(inertia_kgm2: list[float], drawn: DrawnDispersions) -> list[float]:
    """The principal moments flown, kg m² (nominal times 1 + the drawn fractions)."""
    return [i * (1.0 + f) for i, f in zip(inertia_kgm2, drawn.inertia_fraction, strict=True)]


class Dispersions(_Strict):
    """How the flown chaser and sensors differ from the values GNC and FDI are designed with (issue 13).

    Every parameter is optional (absent: flown as designed). The world and the NAV sensor fly the drawn
    values; the guidance, control, thruster management and every FDI scheme keep the nominal ones."""

    thrust_fraction: Dispersion | None = None
    """Thrust magnitude error per thruster, fraction of thrusters.thrust_n; bound below 1."""
    misalignment_deg: Dispersion | None = None
    """Thrust direction error per thruster, deg: the cone angle is the draw's magnitude, its azimuth about
    the nominal direction uniform; bound at most 90."""
    position_m: Dispersion | None = None
    """Thruster position error per axis and thruster, body frame, m; bound at most 1 m."""
    mass_fraction: Dispersion | None = None
    """Chaser mass error, fraction of chaser.mass_kg; bound below 1."""
    com_offset_m: Dispersion | None = None
    """Centre-of-mass offset per body axis, m; bound at most 1 m."""
    inertia_fraction: Dispersion | None = None
    """Principal moment error per axis, fraction of chaser.inertia_kgm2; bound below 1 (the flown
    moments must still be physical)."""
    rise_time_s: Dispersion | None = None
    """Rise time error per thruster, s, added to every commanded rise time; bound at most one control period."""
    lidar_bias_m: Dispersion | None = None
    """LIDAR bias per LVLH axis, m; bound at most 1 m."""
    lidar_scale_fraction: Dispersion | None = None
    """LIDAR scale factor error, fraction; bound below 1."""
    nav_latency_s: Dispersion | None = None
    """NAV latency error, s, rounded to whole control periods (the flown latency stays >= 0); bound a whole
    number of control periods."""
    drawn: DrawnDispersions | None = None
    """The errors flown. Absent, they are drawn from the run's seed (:mod:`msr_common.dispersions`); a run
    writes them here in its resolved scenario, so that scenario flies them again whatever its seed."""


Eigenvalue = Annotated[float, Field(ge=-1e3, le=-1e-3, allow_inf_nan=False)]
"""An observer eigenvalue, rad/s. Chosen bounds: -1000 to -0.001 rad/s (the start-up arming time is six
time constants of the slowest, 6/0.001 s = 100 min)."""


BUILTIN_SCHEMES = ("paper", "glr", "paper+glr")
"""The FDI schemes of this project (``msr_fdi_node.schemes``); any other is named ``<module>:<Class>``."""
SCHEME_PATTERN = r"^(paper|glr|paper\+glr|[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*)$"


class GlrSettings(_Strict):
    """The signature-matched GLR test (``msr_fdi_node.glr``; Willsky & Jones 1976) and its isolation."""

    threshold: Annotated[float, Field(gt=0.0, le=1e4, allow_inf_nan=False)] = 19.0
    """h: a fault is declared when the largest log-likelihood ratio over hypotheses and onsets reaches it
    (dimensionless; chosen on selection seeds, see README). Chosen bound: 1e4."""
    horizon_s: Annotated[float, Field(gt=0.0, le=600.0, allow_inf_nan=False)] = 40.0
    """Oldest onset searched, s before the current sample (the GLR's sliding window). Chosen bound: 600 s."""
    onsets_per_level: Annotated[int, Field(ge=1, le=1000)] = 10
    """Onsets searched per level of the geometric grid: every Ts for the last this-many samples, every 5 Ts for
    five times as long, and so on to the horizon (10: 0.1 s resolution for the last second, 2.5 s beyond
    25 s; 28 onsets over 40 s). Cost is in proportion (chosen)."""
    confirmation_samples: Annotated[int, Field(ge=1, le=10000)] = 10
    """The same best hypothesis for this many consecutive samples confirms the isolation (as N_c of eq. 34)."""
    isolation_margin: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)] = 5.0
    """The best hypothesis counts towards the confirmation only while its log-likelihood ratio exceeds every
    other's by this much (5: e^5 ≈ 150 times likelier), so an early tie (a deficit of thruster i against an
    excess of the opposite one, when the data cannot yet tell a pulse train from a constant force) waits
    for the evidence instead of being settled by the confirmation count (chosen)."""
    process_noise_mps2: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] = 2e-6
    """Standard deviation of the unmodelled acceleration per axis held over a period, m/s² (relative J2,
    drag and solar pressure, thrust-direction errors; chosen on selection seeds). Chosen bound: 1 m/s²."""
    min_excess_fraction: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = 0.02
    """Smallest excess thrust an excess hypothesis may claim, fraction of full thrust (0.02 = 0.44 N of
    22 N): below it a slow force is a deficit of the opposite thruster, not a stuck valve (chosen)."""
    arming_s: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)] = 30.0
    """Time from the first sample to the first test: the filter's convergence from its unknown initial state
    (chosen: about 5 time constants of its slowest mode). Chosen bound: 1e4 s."""


class FdiSettings(_Strict):
    """FDI design and run-time settings (section 3.2)."""

    scheme: Annotated[str, Field(pattern=SCHEME_PATTERN, max_length=200)] = "paper"
    """The fault diagnosis scheme: 'paper' (the paper's residual generator, decision 32, isolation 33-34),
    'glr' (the signature-matched GLR of ``fdi.glr``), 'paper+glr' (the first alarm of either; isolation,
    kind and magnitude from the GLR), or a user's scheme '<module>:<Class>' (``msr_fdi_node.schemes``)."""
    design: Literal["paper", "improved"] = "paper"
    """'paper': the paper's eigenvalues (section 2.3); 'improved': Remark 1's optimised ones (design.py)."""
    eigenvalues: Annotated[list[Eigenvalue], Field(min_length=9, max_length=9)] = [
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
    """Observer eigenvalues, rad/s (all near -0.5 in the paper), each in [-1000, -0.001], distinct by at
    least 1e-6 relative, and away from the Padé pole -2/tau0 of the model (eq. 23 is undefined there)."""
    threshold_m: Annotated[float, Field(gt=0.0, le=1e3, allow_inf_nan=False)] = 0.01
    """J_T of decision (32), m. Chosen bound: 1 km, beyond any residual of a 10 km approach."""
    window_samples: Annotated[int, Field(ge=1, le=10000)] = 20
    """N of isolation (33), samples (chosen bound 10^4: 1000 s at 10 Hz)."""
    confirmation_samples: Annotated[int, Field(ge=1, le=10000)] = 10
    """N_c of eq. (34), samples (chosen bound 10^4)."""
    combination: Literal["smallest", "single", "vote"] = "vote"
    """How the three residuals' isolation indices are combined (section 3.3: majority vote)."""
    single_residual: Annotated[int, Field(ge=1, le=3)] = 1
    """Residual used when combination is 'single', 1..3 (there are three)."""
    min_rate: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = 0.0
    """Remark 3: thrusters whose windowed mean open rate is below this are left out (0 = off); an open
    rate is a fraction in [0, 1]."""
    isolation: Literal["correlation", "direction"] = "correlation"
    """'correlation': eq. (33); 'direction': the estimated fault force against each thruster's direction."""
    glr: GlrSettings = GlrSettings()
    """The GLR test of the 'glr' and 'paper+glr' schemes."""

    @model_validator(mode="after")
    def _stable_distinct(self) -> FdiSettings:
        ev = sorted(self.eigenvalues)
        for a, b in itertools.pairwise(ev):
            if b - a < 1e-6 * max(abs(a), abs(b)):
                raise ValueError(f"eigenvalues={self.eigenvalues} must be distinct ({a} and {b} are not)")
        return self


class Scenario(_Strict):
    name: Annotated[str, Field(pattern=NAME_PATTERN)]
    """Scenario name (letters, digits, '_', '.', '-'; at most 100): it names the run folder."""
    description: Annotated[str, Field(max_length=10_000, pattern=r"^[^\x00-\x08\x0b\x0c\x0e-\x1f]*$")] = ""
    """Free text, at most 10,000 characters, no control characters but tab and newlines: it travels as a
    ROS string parameter, a C string (a NUL would cut it short in the nodes)."""
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = 0
    """Seed of every random stream of the run, 0..2^32-1 (numpy's SeedSequence entropy of one word)."""
    time: Time
    """Periods and duration of the run."""
    mars: Mars
    """The central body: gravity, atmosphere, solar pressure."""
    perturbations: Perturbations = Perturbations()
    """Which perturbations the dynamics applies."""
    orbit: Orbit
    """The target's circular orbit."""
    target: Body
    """The orbiting sample container (passive)."""
    chaser: Chaser
    """The chaser spacecraft, its inertia and initial state."""
    thrusters: Thrusters
    """The chaser's thrusters (branch A's 8, optionally branch B's 8), their valves and their modulator."""
    nav: Nav
    """Sensor errors and latency of the NAV solution."""
    guidance: Guidance
    """The approach profile to the capture point."""
    control: Control = Control()
    """The 6-DOF PD controller."""
    fault: Fault | None
    """The injected thruster fault, or null for a fault-free run."""
    fdi: FdiSettings = FdiSettings()
    """FDI design and run-time settings."""
    dispersions: Dispersions | None = None
    """How the flown chaser and sensors differ from the design values (null: not at all). In a file, a path
    (relative to the scenario file) to a YAML file holding the section."""
    mission: Mission = Mission()
    """The corridor, capture box and keep-out sphere the run's outcome is measured against."""
    recovery: Recovery = Recovery()
    """What the recovery does with the FDI's diagnosis (``none``: nothing)."""

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        ts = self.time.control_period_s
        steps = self.nav.latency_s / ts
        if not _whole(steps) or round(steps) > MAX_NAV_LATENCY_STEPS:
            raise ValueError(
                f"nav.latency_s={self.nav.latency_s} must be a whole number of control periods "
                f"(time.control_period_s={ts}), at most {MAX_NAV_LATENCY_STEPS}"
            )
        if self.fault is not None and self.fault.onset_s >= self.time.duration_s:
            raise ValueError(f"fault.onset_s={self.fault.onset_s} is not before time.duration_s={self.time.duration_s}")
        th = self.thrusters
        for name in ("min_on_time_s", "rise_time_s"):
            if getattr(th, name) > ts:
                raise ValueError(
                    f"thrusters.{name}={getattr(th, name)} is longer than one control period "
                    f"(time.control_period_s={ts})"
                )
        if th.delay.nominal_s > 10 * ts:
            raise ValueError(
                f"thrusters.delay.nominal_s={th.delay.nominal_s} is more than 10 control periods "
                f"(time.control_period_s={ts})"
            )
        for name in ("translation_bandwidth_radps", "attitude_bandwidth_radps"):
            bw = getattr(self.control, name)
            if bw * ts >= math.pi:
                raise ValueError(
                    f"control.{name}={bw} is not below the Nyquist rate pi/Ts of time.control_period_s={ts}"
                )
        capture, start = self.guidance.capture_position_lvlh_m, self.chaser.initial.position_lvlh_m
        if _norm(capture) > MAX_RANGE_M:
            raise ValueError(f"guidance.capture_position_lvlh_m={capture} is more than {MAX_RANGE_M:g} m away")
        if _norm([a - b for a, b in zip(capture, start, strict=True)]) < 1e-3:
            raise ValueError(
                f"guidance.capture_position_lvlh_m={capture} is within 1 mm of chaser.initial.position_lvlh_m={start}"
            )
        n = self.mean_motion_radps
        if n * ts > MAX_ORBIT_RATE_X_PERIOD:
            raise ValueError(
                f"time.control_period_s={ts} is {n * ts:.3g} radians of the orbit (mars.gm_m3ps2="
                f"{self.mars.gm_m3ps2}, mars.equatorial_radius_m={self.mars.equatorial_radius_m}, "
                f"orbit.altitude_m={self.orbit.altitude_m}), more than {MAX_ORBIT_RATE_X_PERIOD}"
            )
        atm = self.mars.atmosphere
        if atm.reference_density_kgpm3 > 0:
            log_rho = (
                math.log(atm.reference_density_kgpm3)
                - (self.orbit.altitude_m - atm.reference_altitude_m) / atm.scale_height_m
            )
            if log_rho > math.log(MAX_DRAG_DENSITY_KGPM3):
                raise ValueError(
                    f"mars.atmosphere.reference_density_kgpm3={atm.reference_density_kgpm3} gives "
                    f"{math.exp(min(log_rho, 700.0)):.3g} kg/m3 at orbit.altitude_m={self.orbit.altitude_m} "
                    f"(mars.atmosphere.reference_altitude_m={atm.reference_altitude_m}, "
                    f"mars.atmosphere.scale_height_m={atm.scale_height_m}), more than {MAX_DRAG_DENSITY_KGPM3:g}"
                )
        if self.dispersions is not None:
            self._check_dispersions(self.dispersions)
        rec = self.recovery
        if rec.policy == "switch_branch" and th.branch_b is None:
            raise ValueError("recovery.policy=switch_branch needs a branch to switch to: thrusters.branch_b is null")
        if not _whole(rec.added_latency_s / ts):
            raise ValueError(
                f"recovery.added_latency_s={rec.added_latency_s} must be a whole number of control periods "
                f"(time.control_period_s={ts})"
            )
        pade_pole = -2.0 / th.delay.nominal_s
        for lam in self.fdi.eigenvalues:
            if abs(lam - pade_pole) < 1e-6 * abs(pade_pole):
                raise ValueError(
                    f"fdi.eigenvalues={self.fdi.eigenvalues} holds {lam}, the Padé pole -2/tau0 of "
                    f"thrusters.delay.nominal_s={th.delay.nominal_s}"
                )
        return self

    def _check_dispersions(self, d: Dispersions) -> None:
        ts = self.time.control_period_s
        # the largest error of each parameter, a section's bound and a written draw alike (a fraction's below it)
        limits = {
            "thrust_fraction": 1.0,
            "misalignment_deg": 90.0,
            "position_m": 1.0,
            "mass_fraction": 1.0,
            "com_offset_m": 1.0,
            "inertia_fraction": 1.0,
            "rise_time_s": ts,
            "lidar_bias_m": 1.0,
            "lidar_scale_fraction": 1.0,
        }
        for name, limit in limits.items():
            spec, fraction = getattr(d, name), name.endswith("_fraction")
            if spec is None or (spec.bound < limit if fraction else spec.bound <= limit):
                continue
            if name == "rise_time_s":
                raise ValueError(
                    f"dispersions.rise_time_s.bound={spec.bound} is longer than one control period "
                    f"(time.control_period_s={ts})"
                )
            relation = "below" if fraction else "at most"
            raise ValueError(f"dispersions.{name}.bound={spec.bound} must be {relation} {limit:g}")
        if d.nav_latency_s is not None and not _whole(d.nav_latency_s.bound / ts):
            raise ValueError(
                f"dispersions.nav_latency_s.bound={d.nav_latency_s.bound} must be a whole number of control "
                f"periods (time.control_period_s={ts})"
            )
        if d.drawn is None:
            return
        e = d.drawn
        for name, limit in limits.items():
            low, fraction = (0.0 if name == "misalignment_deg" else -limit), name.endswith("_fraction")
            for where, x in _components(getattr(e, name)):
                if not (low < x < limit if fraction else low <= x <= limit):
                    raise ValueError(f"dispersions.drawn.{name}{where}={x} is outside [{low:g}, {limit:g}]")
        for name, field, value in (
            ("mass_fraction", "mass_kg", flown_mass_kg(self.chaser.mass_kg, e)),
            ("inertia_fraction", "inertia_kgm2", flown_inertia(self.chaser.inertia_kgm2, e)),
        ):
            try:
                Chaser.model_validate({**self.chaser.model_dump(), field: value})
            except ValidationError:
                raise ValueError(
                    f"dispersions.drawn.{name}={getattr(e, name)} makes chaser.{field}="
                    f"{getattr(self.chaser, field)} unphysical"
                ) from None
        steps = (self.nav.latency_s + e.nav_latency_s) / ts
        if not _whole(steps) or not 0 <= round(steps) <= MAX_NAV_LATENCY_STEPS:
            raise ValueError(
                f"dispersions.drawn.nav_latency_s={e.nav_latency_s} must make nav.latency_s={self.nav.latency_s} "
                f"a whole number of control periods from 0 to {MAX_NAV_LATENCY_STEPS}"
            )

    @property
    def mean_motion_radps(self) -> float:
        """Orbital rate n of the target, rad/s (eq. 26, a = equatorial radius + altitude)."""
        from msr_common.cw import mean_motion  # cw loads scipy: not at import for the light CLIs

        return mean_motion(self.mars.gm_m3ps2, self.mars.equatorial_radius_m + self.orbit.altitude_m)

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


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple, _REPR.maxset = 2, 4, 6, 6, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 80, 80, 40
MAX_GIVEN_CHARS = 120


def given_repr(value: Any) -> str:
    """A bounded ``repr`` of a given value for an error message (never raises, at most MAX_GIVEN_CHARS)."""
    try:
        text = _REPR.repr(value)
    except ValueError:  # an int too long for str() (sys.int_info.default_max_str_digits)
        return f"<{type(value).__name__} too long to print>"
    return text if len(text) <= MAX_GIVEN_CHARS else text[: MAX_GIVEN_CHARS - 3] + "..."


def _section_at(loc: tuple[Any, ...], root: type[BaseModel]) -> type[BaseModel] | None:
    """The model class of the section at ``loc`` (a pydantic error location, list indices included), or None."""
    ann: Any = root
    for part in loc:
        if isinstance(part, int) and get_origin(ann) is list:
            ann = get_args(ann)[0]
        elif (
            isinstance(part, str) and isinstance(ann, type) and issubclass(ann, BaseModel) and part in ann.model_fields
        ):
            ann = ann.model_fields[part].annotation
        else:
            return None
        while get_origin(ann) is Annotated:
            ann = get_args(ann)[0]
        if get_origin(ann) in (Union, types.UnionType):
            ann = next((a for a in get_args(ann) if a is not type(None)), ann)
    return ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None


def describe_validation_error(err: ValidationError, root: type[BaseModel]) -> str:
    """One line per error of ``err`` (a validation of ``root``), joined by '; ', each naming its dotted path."""
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = ".".join(p if isinstance(p, str) and p.isprintable() else given_repr(p) for p in map(str, loc))
        path = path or "(document)"
        given = given_repr(e.get("input"))
        msg = e["msg"]
        if e["type"] == "missing":
            lines.append(f"{path}: missing (required field)")
        elif e["type"] == "extra_forbidden":
            lines.append(f"{path}: unknown field (given {given})")
        elif e["type"] == "value_error":
            # a cross-field check: it writes the fields it names as name=value, relative to its section
            text = msg.removeprefix("Value error, ")
            section = _section_at(loc, root)
            if loc and section is not None:
                names = "|".join(sorted(section.model_fields, key=len, reverse=True))
                text = re.sub(rf"(?<![\w.])({names})(?=(\.\w+)*=)", rf"{path}.\1", text)
            lines.append(text)
        else:
            lines.append(f"{path}: {msg} (given {given})")
    return "; ".join(lines)


def scenario_from_mapping(data: Any, source: str = "scenario") -> Scenario:
    """Validate a mapping (parsed YAML) into a :class:`Scenario`, or raise :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the document must be a mapping of fields, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_validation_error(err, Scenario)}") from None


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """The safe loader (libyaml's parser when PyYAML has it: 10 times faster) that refuses a key given twice
    in one mapping (PyYAML keeps the last silently) and reads ``1e-3`` as a number (YAML 1.2; PyYAML's
    YAML 1.1 rule needs a dot and gives a string)."""

    yaml_implicit_resolvers: ClassVar[dict[Any, list[Any]]] = {
        k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:
                continue  # an unhashable key: the base class reports it
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {given_repr(key)} is given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$"), list("-+0123456789.")
)


class _QuotingDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes every string the loader above or rcl (the ROS parameter-file
    parser) would read as a number: ``1e3``, ``-.5``, ``inf``, ``nan``. Without it a scenario named
    ``inf`` or described as ``1e3`` passed validation and every node refused its parameters."""

    yaml_implicit_resolvers: ClassVar[dict[Any, list[Any]]] = {
        k: list(v) for k, v in yaml.SafeDumper.yaml_implicit_resolvers.items()
    }


_QuotingDumper.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?([0-9][0-9_]*\.?[0-9_]*|\.[0-9][0-9_]*)([eE][-+]?[0-9]+)?$|^[-+]?(inf(inity)?|nan)$", re.I),
    list("-+0123456789.iInN"),
)


def dump_yaml(data: Any, **options: Any) -> str:
    """YAML text of ``data`` that reads back as written, with the project's loader and with rcl.

    ``options`` go to ``yaml.dump`` (e.g. ``default_flow_style``, ``width``)."""
    return yaml.dump(data, Dumper=_QuotingDumper, **{"sort_keys": False, **options})


MAX_DOCUMENT_BYTES = 1_000_000
"""Largest YAML document read (a scenario is about 5 kB): bounds parsing time and memory."""


@functools.lru_cache(maxsize=16)
def _parsed(text: str) -> Any:
    return yaml.load(text, Loader=_UniqueKeyLoader)


def parse_yaml(text: str, where: str) -> Any:
    """Parse one YAML document, or raise :class:`ScenarioError` naming ``where`` and the problem.

    A campaign reads its base scenario again for every run (thousands of times): the last texts' parses are
    kept and each call gets its own copy."""
    try:
        return copy.deepcopy(_parsed(text))
    except yaml.YAMLError as err:
        raise ScenarioError(f"{where}: not valid YAML ({' '.join(str(err).split())})") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not valid YAML (nested too deeply)") from None
    except ValueError as err:  # e.g. an integer literal longer than Python converts
        raise ScenarioError(f"{where}: not valid YAML ({err})") from None


def read_yaml_file(path: str | Path, what: str = "scenario") -> Any:
    """Read and parse a YAML file (UTF-8, at most MAX_DOCUMENT_BYTES), or raise :class:`ScenarioError`."""
    p = Path(path)
    try:
        if p.is_dir():
            raise ScenarioError(f"{p}: cannot read {what} (is a directory)")
        raw = p.read_bytes()
    except OSError as err:
        raise ScenarioError(f"{p}: cannot read {what} ({err.strerror})") from None
    except ValueError as err:  # a NUL byte in the path
        raise ScenarioError(f"{given_repr(str(p))}: cannot read {what} ({err})") from None
    if len(raw) > MAX_DOCUMENT_BYTES:
        raise ScenarioError(f"{p}: {what} is {len(raw)} bytes, more than {MAX_DOCUMENT_BYTES}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{p}: {what} is not UTF-8 text (byte {err.start})") from None
    return parse_yaml(text, str(p))


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` into a dotted path and a YAML-parsed value."""
    if "=" not in text:
        raise ScenarioError(f"override {text!r}: expected KEY=VALUE with a dotted key, e.g. fault.thruster=3")
    key, raw = text.split("=", 1)
    path = key.strip().split(".")
    if not all(path):
        raise ScenarioError(f"override {text!r}: empty component in key {key!r}")
    return path, parse_yaml(raw, f"override {text!r}: value")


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
        node[path[-1]] = value
    return out


def read_scenario_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a scenario YAML file into a mapping, or raise :class:`ScenarioError`."""
    data = read_yaml_file(path, "scenario")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: the document must be a mapping of fields, got {type(data).__name__}")
    return data


def load_scenario(path: str | Path, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    """Load, override and validate a scenario file.

    Parameters
    ----------
    path : scenario YAML file.
    overrides : ``KEY=VALUE`` strings with dotted keys, validated exactly like the file.
    seed : replaces the scenario's ``seed`` when given.
    """
    data = _with_dispersions_read(read_scenario_mapping(path), Path(path))
    for text in overrides or ():  # one at a time: a later override may set a field of a section a file gave
        data = _with_dispersions_read(apply_overrides(data, [text]), Path(path))
    if seed is not None:
        data["seed"] = seed
    return scenario_from_mapping(data, source=str(path))


def _with_dispersions_read(data: dict[str, Any], scenario_path: Path) -> dict[str, Any]:
    """``data`` with a ``dispersions`` given as a path (relative to the scenario file's folder) replaced by the
    file's section; the errors name the scenario file first."""
    section = data.get("dispersions")
    if isinstance(section, str):
        section_path = scenario_path.parent / section
        try:
            data["dispersions"] = read_yaml_file(section_path, "dispersions")
        except ScenarioError as err:
            raise ScenarioError(f"{scenario_path}: dispersions: {err}") from None
        if not isinstance(data["dispersions"], dict):
            raise ScenarioError(f"{scenario_path}: dispersions: {section_path} must hold a mapping of fields")
    return data


def scenario_to_mapping(s: Scenario) -> dict[str, Any]:
    """Plain mapping (YAML-ready) of a validated scenario; ``scenario_from_mapping`` inverts it."""
    return s.model_dump(mode="json")
