"""The simulated world: passive target and thrusting chaser around Mars, fixed-step RK4.

State and integration
---------------------
One stacked state of 19 floats, all in the Mars inertial frame (MCI):

====== ======================================================= =====
index  quantity                                                 unit
====== ======================================================= =====
0:3    target position r_t                                      m
3:6    target velocity v_t                                      m/s
6:9    chaser offset r_c - r_t                                  m
9:12   chaser velocity offset v_c - v_t                         m/s
12:16  chaser attitude q_inertial_body, scalar last             -
16:19  chaser rate relative to inertial, body frame             rad/s
====== ======================================================= =====

Carrying the chaser as its inertial offset from the target (rather than its absolute
position, whose float64 resolution is ~5e-10 m at 3.9e6 m) keeps the relative motion at
~1e-15 m resolution; its derivative is ``a(r_t + Δr) - a(r_t) + F/m``, all terms exact.

Each control period ``[t_k, t_k + Ts)`` is integrated in ``substeps`` classical RK4 steps of
``Ts / substeps`` (the scenario's ``time.integration_step_s``). Over each step the thrust is held at the exact
mean of the pulse profile over that step (:mod:`msr_dynamics_node.pulses`), in body axes,
so the impulse (and the angular impulse in body axes) per step is exact. The quaternion is
renormalised after every step. The derivative is a scalar transcription of
:mod:`msr_dynamics_node.environment` (plain float math: it is evaluated 40 times per period).

Modelled: two-body + J2 gravity, exponential-atmosphere drag (co-rotating atmosphere),
cannonball SRP with cylindrical shadow, thruster forces and torques, Euler's equations with
principal inertia, optional gravity-gradient torque. Not modelled: mass change with
propellant use, drag and SRP torques, plume impingement.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.samples import CommandSample, FaultSample, Truth
from msr_common.scenario import N_THRUSTERS, InitialState, Orbit, Scenario
from msr_dynamics_node import frames
from msr_dynamics_node.environment import BallisticCoefficients, MarsEnvironment
from msr_dynamics_node.pulses import PulseTrain, command_pulses
from msr_dynamics_node.thrusters import ThrusterFault, ThrusterGeometry

Array = NDArray[np.float64]

STATE_SIZE = 19


@dataclass(frozen=True)
class InertialState:
    """Full world state in the Mars inertial frame (copies).

    Attributes
    ----------
    t_s : float
    target_position_m, target_velocity_mps : ndarray, shape (3,)
    chaser_position_m, chaser_velocity_mps : ndarray, shape (3,)
    q_inertial_body : ndarray, shape (4,)
        Chaser attitude, rotates body vectors into inertial, scalar last.
    rate_body_radps : ndarray, shape (3,)
        Chaser rate relative to inertial, body frame.
    """

    t_s: float
    target_position_m: Array
    target_velocity_mps: Array
    chaser_position_m: Array
    chaser_velocity_mps: Array
    q_inertial_body: Array
    rate_body_radps: Array


def make_derivative(
    environment: MarsEnvironment,
    target: BallisticCoefficients,
    chaser: BallisticCoefficients,
    inertia_kgm2: Sequence[float] | Array,
    *,
    gravity_gradient: bool = True,
) -> Callable[..., tuple[float, ...]]:
    """Scalar state derivative of the world, ``f(s, ax, ay, az, tx, ty, tz) -> tuple`` of 19 floats.

    ``s`` is the 19-float state (see the module docstring); ``(ax, ay, az)`` is the thrust
    acceleration (N/kg) and ``(tx, ty, tz)`` the thruster torque (N m), both body frame.
    ``inertia_kgm2`` (3,) are the chaser's principal moments, kg m².
    """
    m = environment
    gm = m.gm_m3ps2
    R = m.radius_m
    R2 = R * R
    use_j2 = m.j2 != 0.0
    kj2 = -1.5 * m.j2 * gm * R2
    use_drag = m.reference_density_kgpm3 > 0.0
    rho_ref, h_ref, inv_H = m.reference_density_kgpm3, m.reference_altitude_m, 1.0 / m.scale_height_m
    wm = m.rotation_rate_radps
    use_srp = m.solar_pressure_npm2 > 0.0
    sx, sy, sz = (float(c) for c in m.sun_direction)
    tgt, chs = target, chaser
    hd_t, hd_c = -0.5 * rho_ref * tgt.drag_m2pkg, -0.5 * rho_ref * chs.drag_m2pkg
    ps_t, ps_c = m.solar_pressure_npm2 * tgt.srp_m2pkg, m.solar_pressure_npm2 * chs.srp_m2pkg
    Ix, Iy, Iz = (float(c) for c in inertia_kgm2)
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    iIx, iIy, iIz = 1.0 / Ix, 1.0 / Iy, 1.0 / Iz
    gg3 = 3.0 * gm if gravity_gradient else 0.0
    sqrt, exp = math.sqrt, math.exp

    def env(x, y, z, vx, vy, vz, hd, ps):
        r2 = x * x + y * y + z * z
        r = sqrt(r2)
        k = -gm / (r2 * r)
        ax, ay, az = k * x, k * y, k * z
        if use_j2:
            f = 1.0 - 5.0 * z * z / r2
            c = kj2 / (r2 * r2 * r)
            ax += c * x * f
            ay += c * y * f
            az += c * z * (f + 2.0)
        if use_drag:
            ux, uy = vx + wm * y, vy - wm * x
            kd = hd * exp((h_ref - (r - R)) * inv_H) * sqrt(ux * ux + uy * uy + vz * vz)
            ax += kd * ux
            ay += kd * uy
            az += kd * vz
        if use_srp:
            d = x * sx + y * sy + z * sz
            if d >= 0.0 or r2 - d * d >= R2:
                ax -= ps * sx
                ay -= ps * sy
                az -= ps * sz
        return ax, ay, az, r2

    def deriv(s, fx, fy, fz, tx, ty, tz):
        (rx, ry, rz, vx, vy, vz, dx, dy, dz, ex, ey, ez, qx, qy, qz, qw, wx, wy, wz) = s
        atx, aty, atz, _ = env(rx, ry, rz, vx, vy, vz, hd_t, ps_t)
        px, py, pz = rx + dx, ry + dy, rz + dz
        acx, acy, acz, pr2 = env(px, py, pz, vx + ex, vy + ey, vz + ez, hd_c, ps_c)
        # thrust acceleration body -> inertial: f + 2w (q×f) + 2 q×(q×f)
        ux = 2.0 * (qy * fz - qz * fy)
        uy = 2.0 * (qz * fx - qx * fz)
        uz = 2.0 * (qx * fy - qy * fx)
        gx = fx + qw * ux + qy * uz - qz * uy
        gy = fy + qw * uy + qz * ux - qx * uz
        gz = fz + qw * uz + qx * uy - qy * ux
        if gg3:
            # chaser position in body axes (rotation by the conjugate quaternion)
            ux = 2.0 * (qz * py - qy * pz)
            uy = 2.0 * (qx * pz - qz * px)
            uz = 2.0 * (qy * px - qx * py)
            bx = px + qw * ux - qy * uz + qz * uy
            by = py + qw * uy - qz * ux + qx * uz
            bz = pz + qw * uz - qx * uy + qy * ux
            k = gg3 / (pr2 * pr2 * sqrt(pr2))
            tx += k * (Iz - Iy) * by * bz
            ty += k * (Ix - Iz) * bz * bx
            tz += k * (Iy - Ix) * bx * by
        return (
            vx, vy, vz, atx, aty, atz,
            ex, ey, ez, acx - atx + gx, acy - aty + gy, acz - atz + gz,
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx),
            -0.5 * (qx * wx + qy * wy + qz * wz),
            tx * iIx + cx * wy * wz,
            ty * iIy + cy * wz * wx,
            tz * iIz + cz * wx * wy,
        )  # fmt: skip

    return deriv


def rk4_step(deriv: Callable[..., tuple[float, ...]], s: Sequence[float], h: float, load: Sequence[float]) -> tuple:
    """One classical RK4 step of ``deriv`` from state ``s`` (19 floats) over ``h`` s, input ``load`` held.

    The quaternion (entries 12:16) is renormalised at the end.
    """
    h2 = 0.5 * h
    k1 = deriv(s, *load)
    k2 = deriv([a + h2 * b for a, b in zip(s, k1, strict=False)], *load)
    k3 = deriv([a + h2 * b for a, b in zip(s, k2, strict=False)], *load)
    k4 = deriv([a + h * b for a, b in zip(s, k3, strict=False)], *load)
    h6 = h / 6.0
    out = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4, strict=False)]
    qx, qy, qz, qw = out[12:16]
    n = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    out[12:16] = qx * n, qy * n, qz * n, qw * n
    return tuple(out)


def initial_state(orbit: Orbit, gm_m3ps2: float, radius_m: float, initial: InitialState) -> Array:
    """Stacked state (19,) at t = 0 (see the module docstring) of the scenario's orbit and chaser start.

    Parameters
    ----------
    orbit : the target's circular orbit (altitude above ``radius_m``).
    gm_m3ps2 : GM, m³/s².
    radius_m : equatorial radius, m.
    initial : the chaser's state relative to the target (LVLH position and velocity, attitude error,
        body rate relative to LVLH).
    """
    r_t, v_t = frames.circular_orbit_state(orbit, gm_m3ps2, radius_m)
    dr, dv = frames.lvlh_to_offset(r_t, v_t, np.array(initial.position_lvlh_m), np.array(initial.velocity_lvlh_mps))
    q_i_l = frames.q_inertial_lvlh(r_t, v_t)
    q_l_b = rotations.from_rotation_vector(np.radians(initial.attitude_error_deg))
    q_i_b = rotations.multiply(q_i_l, q_l_b)
    w_lvlh = frames.lvlh_angular_velocity(r_t, v_t)
    w_body = np.array(initial.rate_body_radps, dtype=float) + rotations.dcm(q_l_b).T @ w_lvlh
    return np.concatenate((r_t, v_t, dr, dv, q_i_b, w_body))


class World:
    """Target and chaser dynamics, advanced one control period at a time.

    Parameters
    ----------
    state : (19,) stacked state at t = 0 (see the module docstring and :func:`initial_state`).
    derivative : the state derivative of :func:`make_derivative`.
    geometry : the chaser's thrusters.
    mass_kg : chaser mass, kg.
    period_s : control period Ts, s.
    substeps : RK4 steps per control period.
    fault : the thruster fault, or None.

    Notes
    -----
    Use per period: :meth:`truth` (and :meth:`fault_truth`) at ``t_k``, then
    :meth:`apply` the command stamped ``t_k``, then :meth:`advance` to ``t_{k+1}``.
    The run is deterministic: no random draws are made here (the pulse delays and rise
    times come with the commands).
    """

    def __init__(
        self,
        state: Array,
        derivative: Callable[..., tuple[float, ...]],
        geometry: ThrusterGeometry,
        mass_kg: float,
        period_s: float,
        substeps: int,
        fault: ThrusterFault | None = None,
    ) -> None:
        self.period_s = period_s
        self.substeps = substeps
        self.step_s = self.period_s / self.substeps
        self.geometry = geometry
        self._ft_per_fraction = self.geometry.force_torque_matrix()  # (6, 8)
        load = self._ft_per_fraction.copy()
        load[:3] /= mass_kg
        self._load_per_fraction_T = np.ascontiguousarray(load.T)  # (8, 6): accel N/kg, torque N m
        self.fault = fault
        self._deriv = derivative
        self._step_index = 0
        self._pending: list[tuple[float, Array, Array, Array]] = []  # (end_s, start, on, rise)
        self._applied_for: int | None = None
        self._delivered = np.zeros(N_THRUSTERS)
        self._sub = np.arange(self.substeps + 1) * self.step_s
        self._state = tuple(float(c) for c in state)

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, gravity_gradient: bool = True) -> World:
        """The world of ``scenario``; ``gravity_gradient`` says whether that torque acts on the chaser."""
        s = scenario
        environment = MarsEnvironment.of(s.mars, s.perturbations)
        derivative = make_derivative(
            environment,
            BallisticCoefficients.of(s.target),
            BallisticCoefficients.of(s.chaser),
            s.chaser.inertia_kgm2,
            gravity_gradient=gravity_gradient,
        )
        return cls(
            initial_state(s.orbit, s.mars.gm_m3ps2, s.mars.equatorial_radius_m, s.chaser.initial),
            derivative,
            ThrusterGeometry.of(s.thrusters),
            s.chaser.mass_kg,
            s.time.control_period_s,
            s.substeps,
            ThrusterFault.of(s.fault) if s.fault is not None else None,
        )

    # ------------------------------------------------------------------ time
    @property
    def step_index(self) -> int:
        """Index k of the current time ``t_k = k Ts``."""
        return self._step_index

    @property
    def t_s(self) -> float:
        """Current sim time ``t_k = k Ts``, s."""
        return self._step_index * self.period_s

    @property
    def delivered_fractions(self) -> Array:
        """(8,) mean delivered open fraction of each thruster over the last advanced period (faults included)."""
        return self._delivered.copy()

    # ------------------------------------------------------------------ outputs
    def inertial_state(self) -> InertialState:
        """Both bodies' inertial states at ``t_k``."""
        s = np.array(self._state)
        return InertialState(
            t_s=self.t_s,
            target_position_m=s[0:3].copy(),
            target_velocity_mps=s[3:6].copy(),
            chaser_position_m=s[0:3] + s[6:9],
            chaser_velocity_mps=s[3:6] + s[9:12],
            q_inertial_body=s[12:16].copy(),
            rate_body_radps=s[16:19].copy(),
        )

    def truth(self) -> Truth:
        """World state at ``t_k`` in the frames of :class:`msr_common.samples.Truth`.

        Same formulas as :func:`frames.offset_to_lvlh`, written in plain float math for speed.
        """
        (rx, ry, rz, vx, vy, vz, dx, dy, dz, ex, ey, ez, qx, qy, qz, qw, wx, wy, wz) = self._state
        rn = math.sqrt(rx * rx + ry * ry + rz * rz)
        hx, hy, hz = ry * vz - rz * vy, rz * vx - rx * vz, rx * vy - ry * vx
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        Z = (-rx / rn, -ry / rn, -rz / rn)
        Y = (-hx / hn, -hy / hn, -hz / hn)
        X = (Y[1] * Z[2] - Y[2] * Z[1], Y[2] * Z[0] - Y[0] * Z[2], Y[0] * Z[1] - Y[1] * Z[0])
        w_orb = hn / (rn * rn)  # LVLH rate about -y
        R_L_I = np.array((X, Y, Z))
        r_rel = R_L_I @ np.array((dx, dy, dz))
        v_rel = R_L_I @ np.array((ex, ey, ez))
        # v_rel -= (0, -w, 0) × r_rel = (-w z, 0, w x)
        v_rel[0] += w_orb * r_rel[2]
        v_rel[2] -= w_orb * r_rel[0]
        q_i_l = rotations.from_dcm(R_L_I.T)
        q_l_b = rotations.multiply(rotations.conjugate(q_i_l), np.array((qx, qy, qz, qw)))
        q_l_b /= math.sqrt(float(q_l_b @ q_l_b))
        if q_l_b[3] < 0:
            q_l_b = -q_l_b
        return Truth(
            t_s=self.t_s,
            position_lvlh_m=r_rel,
            velocity_lvlh_mps=v_rel,
            q_lvlh_body=q_l_b,
            rate_body_radps=np.array((wx, wy, wz)),
            q_inertial_lvlh=q_i_l,
            target_position_inertial_m=np.array((rx, ry, rz)),
            target_velocity_inertial_mps=np.array((vx, vy, vz)),
        )

    def fault_truth(self) -> FaultSample | None:
        """The scenario's fault at ``t_k`` (None for a fault-free scenario)."""
        f = self.fault
        if f is None:
            return None
        return FaultSample(
            thruster=f.thruster,
            type=f.type.value,
            value=f.value,
            onset_s=f.onset_s,
            end_s=f.end_s,
            active=f.is_active(self.t_s),
        )

    # ------------------------------------------------------------------ stepping
    def apply(self, command: CommandSample) -> None:
        """Take the thruster command for the period starting at ``t_k``; call once per period before :meth:`advance`.

        Raises
        ------
        ValueError
            If the command is not stamped ``t_k`` (within 1 µs) or its arrays are invalid.
        RuntimeError
            If a command was already applied for this period.
        """
        t_k = self.t_s
        if abs(float(command.t_s) - t_k) > 1e-6:
            raise ValueError(f"command stamped t={command.t_s} s applied at t_k={t_k} s (step {self._step_index})")
        if self._applied_for == self._step_index:
            raise RuntimeError(f"a command was already applied for step {self._step_index} (t={t_k} s)")
        start, on, rise = command_pulses(command)
        start = np.full(N_THRUSTERS, t_k + float(command.delay_s))  # stamp exactly on t_k
        end = float((start + on + rise).max())
        self._pending = [p for p in self._pending if p[0] > t_k]
        if end > t_k and np.any(on > 0):
            self._pending.append((end, start, on, rise))
        self._applied_for = self._step_index

    def advance(self) -> None:
        """Integrate one control period, ``t_k -> t_{k+1}`` (``substeps`` RK4 steps).

        Raises
        ------
        RuntimeError
            If no command was applied for the current period.
        """
        if self._applied_for != self._step_index:
            raise RuntimeError(
                f"advance() at step {self._step_index} (t={self.t_s} s) without a command: call apply() first"
            )
        t_k = self.t_s
        h = self.step_s
        deriv = self._deriv
        s = self._state
        fault = self.fault
        if fault is not None and (fault.end_s <= t_k or fault.onset_s >= t_k + self.period_s):
            fault = None
        if self._pending or fault is not None:
            if self._pending:
                train = PulseTrain(*(np.array([p[j] for p in self._pending]) for j in (1, 2, 3)))
            else:
                train = PulseTrain.from_commands([])
            integ = train.integrals_on_grid(t_k + self._sub, fault)  # (S, 8) open time, s
            self._delivered = integ.sum(axis=0) / self.period_s
            loads = (integ @ self._load_per_fraction_T / h).tolist()  # (S, 6)
            for load in loads:
                s = rk4_step(deriv, s, h, load)
        else:
            self._delivered = np.zeros(N_THRUSTERS)
            load = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            for _ in range(self.substeps):
                s = rk4_step(deriv, s, h, load)
        self._state = s
        self._step_index += 1
