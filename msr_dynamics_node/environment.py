"""Orbital environment of Mars: gravity (two-body + J2), drag, solar radiation pressure, gravity gradient.

All accelerations are in the Mars-centred inertial frame (MCI), whose xy plane is Mars'
equator and whose z axis is the rotation pole, in m/s². These are the readable reference
implementations; :mod:`msr_dynamics_node.world` uses a scalar transcription of the same
formulas for speed, and the tests check the two against each other.

Model choices
-------------
- J2 only (zonal, pole along inertial z); Mars is a sphere of the equatorial radius for
  the altitude used by the atmosphere and for the shadow.
- Drag: exponential density ``rho = rho_ref exp(-(h - h_ref)/H)``, acceleration
  ``-0.5 rho (Cd A/m) |v_rel| v_rel`` with ``v_rel = v - ω_Mars × r`` relative to an
  atmosphere co-rotating with Mars.
- SRP: cannonball ``-P Cr (A/m) ŝ`` (ŝ from Mars to the Sun) with a cylindrical shadow:
  no SRP when ``r·ŝ < 0`` and the distance from the Mars-Sun line is below the radius.
- No drag or SRP torques on the chaser (their lever arms are unknown and their size,
  below 1e-5 N m, is far below the thruster torques).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.scenario import Body, Mars, Perturbations

Array = NDArray[np.float64]

MARS_ROTATION_RATE_RADPS = 7.088218e-5
"""Mars sidereal rotation rate, rad/s: W' = 350.89198226 deg/day of the IAU WGCCRE 2015 report
(Archinal et al., Celest. Mech. Dyn. Astron. 130:22, 2018), i.e. 350.89198226·π/180/86400."""


@dataclass(frozen=True)
class BallisticCoefficients:
    """Area-to-mass coefficients of one body.

    Attributes
    ----------
    drag_m2pkg : float
        ``Cd A / m``, m²/kg.
    srp_m2pkg : float
        ``Cr A / m``, m²/kg.
    """

    drag_m2pkg: float
    srp_m2pkg: float

    @classmethod
    def of(cls, body: Body) -> BallisticCoefficients:
        """Coefficients of a scenario body (target or chaser)."""
        return cls(
            drag_m2pkg=body.drag_coefficient * body.drag_area_m2 / body.mass_kg,
            srp_m2pkg=body.reflectivity_coefficient * body.srp_area_m2 / body.mass_kg,
        )


def two_body_acceleration(r_m: Array, gm_m3ps2: float) -> Array:
    """Point-mass gravity ``-GM r / |r|³`` (3,), m/s², for a position ``r_m`` (3,), m."""
    r = np.asarray(r_m, dtype=float)
    rn = math.sqrt(float(r @ r))
    return -gm_m3ps2 / rn**3 * r


def j2_acceleration(r_m: Array, gm_m3ps2: float, radius_m: float, j2: float) -> Array:
    """J2 acceleration (3,), m/s², pole along inertial z, for a position ``r_m`` (3,), m.

    ``a = -(3/2) J2 GM R² / r⁵ [x (1 - 5 z²/r²), y (1 - 5 z²/r²), z (3 - 5 z²/r²)]``.
    """
    x, y, z = np.asarray(r_m, dtype=float)
    r2 = x * x + y * y + z * z
    k = -1.5 * j2 * gm_m3ps2 * radius_m**2 / (r2 * r2 * math.sqrt(r2))
    f = 1.0 - 5.0 * z * z / r2
    return k * np.array([x * f, y * f, z * (f + 2.0)])


def atmosphere_density(
    altitude_m: float, reference_density_kgpm3: float, reference_altitude_m: float, scale_height_m: float
) -> float:
    """Exponential atmosphere ``rho_ref exp(-(h - h_ref) / H)``, kg/m³, at ``altitude_m``, m."""
    return reference_density_kgpm3 * math.exp(-(altitude_m - reference_altitude_m) / scale_height_m)


def drag_acceleration(
    r_m: Array,
    v_mps: Array,
    density_kgpm3: float,
    drag_m2pkg: float,
    rotation_rate_radps: float = MARS_ROTATION_RATE_RADPS,
) -> Array:
    """Drag ``-0.5 rho (Cd A/m) |v_rel| v_rel`` (3,), m/s², ``v_rel = v - (0, 0, ω) × r``.

    Parameters
    ----------
    r_m, v_mps : array_like, shape (3,)
        Inertial position (m) and velocity (m/s).
    density_kgpm3 : float
        Local density, kg/m³.
    drag_m2pkg : float
        ``Cd A / m``, m²/kg.
    rotation_rate_radps : float
        Rotation rate of the atmosphere about inertial z, rad/s (0 for a still atmosphere).
    """
    r = np.asarray(r_m, dtype=float)
    v = np.asarray(v_mps, dtype=float)
    v_rel = v - np.cross([0.0, 0.0, rotation_rate_radps], r)
    return -0.5 * density_kgpm3 * drag_m2pkg * np.linalg.norm(v_rel) * v_rel


def in_cylindrical_shadow(r_m: Array, sun_direction: Array, radius_m: float) -> bool:
    """True when ``r_m`` (3,), m, is in Mars' cylindrical shadow; ``sun_direction`` (3,): unit vector to the Sun."""
    r = np.asarray(r_m, dtype=float)
    s = np.asarray(sun_direction, dtype=float)
    d = float(r @ s)
    return d < 0.0 and float(r @ r) - d * d < radius_m * radius_m


def srp_acceleration(
    r_m: Array, sun_direction: Array, pressure_npm2: float, srp_m2pkg: float, radius_m: float
) -> Array:
    """Cannonball SRP ``-P Cr (A/m) ŝ`` (3,), m/s², zero in the cylindrical shadow.

    Parameters
    ----------
    r_m : array_like, shape (3,)
        Inertial position, m.
    sun_direction : array_like, shape (3,)
        Unit vector from Mars to the Sun, inertial frame.
    pressure_npm2 : float
        Solar radiation pressure at Mars, N/m².
    srp_m2pkg : float
        ``Cr A / m``, m²/kg.
    radius_m : float
        Radius of the shadow cylinder, m.
    """
    s = np.asarray(sun_direction, dtype=float)
    if in_cylindrical_shadow(r_m, s, radius_m):
        return np.zeros(3)
    return -pressure_npm2 * srp_m2pkg * s


def gravity_gradient_torque(r_body_m: Array, gm_m3ps2: float, inertia_kgm2: Array) -> Array:
    """Gravity-gradient torque ``3 GM / |r|⁵ (r × I r)`` (3,), N m, body frame.

    Parameters
    ----------
    r_body_m : array_like, shape (3,)
        Position of the centre of mass from Mars' centre, body frame, m.
    gm_m3ps2 : float
        GM, m³/s².
    inertia_kgm2 : array_like, shape (3,)
        Principal moments of inertia about the body axes, kg m².
    """
    r = np.asarray(r_body_m, dtype=float)
    rn = math.sqrt(float(r @ r))
    return 3.0 * gm_m3ps2 / rn**5 * np.cross(r, np.asarray(inertia_kgm2, dtype=float) * r)


@dataclass(frozen=True)
class MarsEnvironment:
    """Mars' environment as the dynamics models it: a perturbation switched off has its constant at zero.

    Attributes
    ----------
    gm_m3ps2 : float
        GM, m³/s².
    radius_m : float
        Equatorial radius (the sphere of the altitude and of the shadow), m.
    j2 : float
        Unnormalised J2; 0 when J2 is off.
    reference_density_kgpm3, reference_altitude_m, scale_height_m : float
        Exponential atmosphere; the density is 0 when drag is off.
    solar_pressure_npm2 : float
        Solar radiation pressure at Mars, N/m²; 0 when SRP is off.
    sun_direction : ndarray, shape (3,)
        Unit vector from Mars to the Sun, inertial frame.
    rotation_rate_radps : float
        Rotation rate of the atmosphere about inertial z, rad/s.
    """

    gm_m3ps2: float
    radius_m: float
    j2: float
    reference_density_kgpm3: float
    reference_altitude_m: float
    scale_height_m: float
    solar_pressure_npm2: float
    sun_direction: Array
    rotation_rate_radps: float = MARS_ROTATION_RATE_RADPS

    @classmethod
    def of(
        cls, mars: Mars, perturbations: Perturbations, rotation_rate_radps: float = MARS_ROTATION_RATE_RADPS
    ) -> MarsEnvironment:
        """The environment of a scenario's ``mars`` section with its ``perturbations`` switches applied."""
        atm = mars.atmosphere
        return cls(
            gm_m3ps2=mars.gm_m3ps2,
            radius_m=mars.equatorial_radius_m,
            j2=mars.j2 if perturbations.j2 else 0.0,
            reference_density_kgpm3=atm.reference_density_kgpm3 if perturbations.drag else 0.0,
            reference_altitude_m=atm.reference_altitude_m,
            scale_height_m=atm.scale_height_m,
            solar_pressure_npm2=mars.solar_pressure_npm2 if perturbations.srp else 0.0,
            sun_direction=np.array(mars.sun_direction_inertial, dtype=float),
            rotation_rate_radps=rotation_rate_radps,
        )

    def gravity(self, r_m: Array) -> Array:
        """Two-body plus J2 acceleration (3,), m/s², at inertial ``r_m`` (3,), m."""
        a = two_body_acceleration(r_m, self.gm_m3ps2)
        if self.j2 != 0.0:
            a = a + j2_acceleration(r_m, self.gm_m3ps2, self.radius_m, self.j2)
        return a

    def drag(self, r_m: Array, v_mps: Array, body: BallisticCoefficients) -> Array:
        """Drag acceleration (3,), m/s² (zero without an atmosphere)."""
        if self.reference_density_kgpm3 == 0.0:
            return np.zeros(3)
        h = float(np.linalg.norm(r_m)) - self.radius_m
        rho = atmosphere_density(h, self.reference_density_kgpm3, self.reference_altitude_m, self.scale_height_m)
        return drag_acceleration(r_m, v_mps, rho, body.drag_m2pkg, self.rotation_rate_radps)

    def srp(self, r_m: Array, body: BallisticCoefficients) -> Array:
        """SRP acceleration (3,), m/s² (zero when switched off or in shadow)."""
        if self.solar_pressure_npm2 == 0.0:
            return np.zeros(3)
        return srp_acceleration(r_m, self.sun_direction, self.solar_pressure_npm2, body.srp_m2pkg, self.radius_m)

    def acceleration(self, r_m: Array, v_mps: Array, body: BallisticCoefficients) -> Array:
        """Total environmental acceleration (3,), m/s², at inertial ``r_m`` (m) and ``v_mps`` (m/s)."""
        return self.gravity(r_m) + self.drag(r_m, v_mps, body) + self.srp(r_m, body)
