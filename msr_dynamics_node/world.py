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
:mod:`msr_dynamics_node.environment` (it is evaluated 40 times per period).

Compiled cores
--------------
The per-period work is done by compiled kernels (:func:`msr_common.jit.njit`) on plain arrays:
:func:`derivative` (its constants are the parameter array of :func:`derivative_parameters`),
:func:`rk4_steps`, :func:`apply_command` (the command's checks and its pulses booked in the table in
flight), :func:`advance_period` (pulse integrals of :mod:`msr_dynamics_node.pulses` with
the eq. (30) fault, then RK4 over the substeps) and :func:`lvlh_truth`. :class:`World` holds the
state (19,) and the pulses in flight as arrays and calls them; the node graph and the in-process
fast path share it, so both give the same floats. The kernels keep the order of operations of the
numpy code they replaced; its small matrix products (thrust loads, LVLH rotation), which BLAS had
fused into multiply-adds, are plain sums in index order here, so results moved by the last bit.

Thrusters, valves and branches
------------------------------
The chaser carries branch A's 8 thrusters and optionally branch B's 8 (numbers 9..16); the pulse table,
the delivered fractions and the force/torque columns have one column per physical thruster. A command's
8 channels are booked on the branch they are routed to when it is taken, so a switch
(:meth:`World.apply_fdir`) acts from the next command while the pulses in flight finish where they
started. A latch valve closed at ``t_k`` stops the thrusters it feeds from ``t_k + closing_time_s`` exactly:
the substep it falls in keeps only the open time before it (:func:`msr_dynamics_node.pulses.cut_at_valves`).
The branch and the cut times are small arrays the kernels read, written in place by :class:`World`.

Modelled: two-body + J2 gravity, exponential-atmosphere drag (co-rotating atmosphere),
cannonball SRP with cylindrical shadow, thruster forces and torques, Euler's equations with
principal inertia, optional gravity-gradient torque. Not modelled: mass change with
propellant use, drag and SRP torques, plume impingement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.dispersions import drawn_dispersions
from msr_common.jit import njit
from msr_common.samples import CommandSample, FaultSample, FdirDecision, Truth
from msr_common.scenario import N_THRUSTERS, InitialState, Orbit, Scenario, flown_inertia, flown_mass_kg
from msr_dynamics_node import frames
from msr_dynamics_node.environment import BallisticCoefficients, MarsEnvironment
from msr_dynamics_node.pulses import (
    SHAPE_ERROR,
    book_command,
    command_fields,
    cut_at_valves,
    pulse_integrals,
    raise_for_command,
    validity_error,
)
from msr_dynamics_node.thrusters import (
    FAULT_END,
    FAULT_INDEX,
    FAULT_ONSET,
    ThrusterFault,
    ThrusterGeometry,
    fault_parameters,
)

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

STATE_SIZE = 19
TRUTH_SIZE = 23
"""Length of the :func:`lvlh_truth` vector: the array fields of :class:`~msr_common.samples.Truth` in order."""

# entries of the derivative_parameters array (see there)
(
    _GM, _RADIUS, _RADIUS2, _USE_J2, _KJ2, _USE_DRAG, _H_REF, _INV_H, _W_MARS, _USE_SRP, _SUN_X, _SUN_Y, _SUN_Z,
    _HD_T, _HD_C, _PS_T, _PS_C, _IX, _IY, _IZ, _CX, _CY, _CZ, _INV_IX, _INV_IY, _INV_IZ, _GG3,
) = range(27)  # fmt: skip
N_DERIVATIVE_PARAMETERS = _GG3 + 1
"""Length of the :func:`derivative_parameters` array."""

APPLIED = 0
"""Status of :func:`apply_command`: the command's pulses are booked. Its other statuses are the codes of
:func:`msr_dynamics_node.pulses.validity_error` (1, 2, 3), :data:`~msr_dynamics_node.pulses.SHAPE_ERROR`
and the three below."""
STAMP_MISMATCH = 4
"""Status: the command is not stamped ``t_k`` (within 1 µs)."""
APPLIED_TWICE = 5
"""Status: a command was already applied for this period."""
PULSES_FULL = 6
"""Status: the pulse table has no free row; nothing was done (grow it and apply again)."""
NOT_APPLIED = -2
"""``applied_for`` of :func:`apply_command` before any command was applied."""
_NO_PULSES = np.zeros(N_THRUSTERS)
_NO_PULSES.setflags(write=False)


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


def derivative_parameters(
    environment: MarsEnvironment,
    target: BallisticCoefficients,
    chaser: BallisticCoefficients,
    inertia_kgm2: Sequence[float] | Array,
    *,
    gravity_gradient: bool = True,
) -> Array:
    """Constants of :func:`derivative`, a float64 array (:data:`N_DERIVATIVE_PARAMETERS`,), built once per world.

    ``inertia_kgm2`` (3,) are the chaser's principal moments, kg m²; ``gravity_gradient`` says whether
    that torque acts on the chaser. A perturbation switched off in ``environment`` (its constant at
    zero) is skipped by the derivative, not added as zero. Entries: GM (m³/s²), the radius R (m) and
    R², the J2 switch and ``-3/2 J2 GM R²``, the drag switch, reference altitude (m) and inverse scale
    height (1/m) of the atmosphere and its rotation rate (rad/s), the SRP switch and the Sun direction,
    ``-rho_ref Cd A/(2m)`` (1/m) and ``P Cr A/m`` (m/s²) of target and chaser, the principal moments
    (kg m²), Euler's ``(I_y - I_z)/I_x`` etc., their inverses, and ``3 GM`` (0 without gravity gradient).
    """
    m = environment
    p = np.zeros(N_DERIVATIVE_PARAMETERS)
    gm = m.gm_m3ps2
    R = m.radius_m
    p[_GM], p[_RADIUS], p[_RADIUS2] = gm, R, R * R
    p[_USE_J2], p[_KJ2] = float(m.j2 != 0.0), -1.5 * m.j2 * gm * (R * R)
    rho_ref = m.reference_density_kgpm3
    p[_USE_DRAG], p[_H_REF], p[_INV_H] = float(rho_ref > 0.0), m.reference_altitude_m, 1.0 / m.scale_height_m
    p[_W_MARS] = m.rotation_rate_radps
    p[_USE_SRP] = float(m.solar_pressure_npm2 > 0.0)
    p[_SUN_X], p[_SUN_Y], p[_SUN_Z] = (float(c) for c in m.sun_direction)
    p[_HD_T], p[_HD_C] = -0.5 * rho_ref * target.drag_m2pkg, -0.5 * rho_ref * chaser.drag_m2pkg
    p[_PS_T], p[_PS_C] = m.solar_pressure_npm2 * target.srp_m2pkg, m.solar_pressure_npm2 * chaser.srp_m2pkg
    Ix, Iy, Iz = (float(c) for c in inertia_kgm2)
    p[_IX], p[_IY], p[_IZ] = Ix, Iy, Iz
    p[_CX], p[_CY], p[_CZ] = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    p[_INV_IX], p[_INV_IY], p[_INV_IZ] = 1.0 / Ix, 1.0 / Iy, 1.0 / Iz
    p[_GG3] = 3.0 * gm if gravity_gradient else 0.0
    return p


@njit
def _environment(
    x: float, y: float, z: float, vx: float, vy: float, vz: float, hd: float, ps: float, c: tuple
) -> tuple[float, float, float, float, float]:
    """Environmental acceleration (m/s², MCI) of a body at (x, y, z) m moving at (vx, vy, vz) m/s, |r|² and |r|.

    ``hd = -rho_ref Cd A / (2 m)`` and ``ps = P Cr A / m`` are the body's drag and SRP constants, ``c``
    the environment's (:func:`_environment_constants`). Formulas of
    :class:`msr_dynamics_node.environment.MarsEnvironment` (two-body, J2, drag, SRP).
    """
    gm, R, R2, use_j2, kj2, use_drag, h_ref, inv_H, wm, use_srp, sx, sy, sz = c
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    k = -gm / (r2 * r)
    ax, ay, az = k * x, k * y, k * z
    if use_j2:
        f = 1.0 - 5.0 * z * z / r2
        cj = kj2 / (r2 * r2 * r)
        ax += cj * x * f
        ay += cj * y * f
        az += cj * z * (f + 2.0)
    if use_drag:
        ux, uy = vx + wm * y, vy - wm * x  # velocity relative to the co-rotating atmosphere
        kd = hd * math.exp((h_ref - (r - R)) * inv_H) * math.sqrt(ux * ux + uy * uy + vz * vz)
        ax += kd * ux
        ay += kd * uy
        az += kd * vz
    if use_srp:
        d = x * sx + y * sy + z * sz
        if d >= 0.0 or r2 - d * d >= R2:  # outside the cylindrical shadow
            ax -= ps * sx
            ay -= ps * sy
            az -= ps * sz
    return ax, ay, az, r2, r


@njit
def _environment_constants(p: Array) -> tuple:
    """The environment's entries of the :func:`derivative_parameters` array ``p``, as :func:`_environment` takes them.

    A tuple of scalars rather than the array: the compiler then inlines :func:`_environment` into
    :func:`derivative`, with no reference counting of ``p`` per call.
    """
    return (
        p[_GM], p[_RADIUS], p[_RADIUS2], p[_USE_J2] != 0.0, p[_KJ2], p[_USE_DRAG] != 0.0, p[_H_REF], p[_INV_H],
        p[_W_MARS], p[_USE_SRP] != 0.0, p[_SUN_X], p[_SUN_Y], p[_SUN_Z],
    )  # fmt: skip


@njit
def derivative(s: Array, p: Array, load: Array, ds: Array) -> None:
    """State derivative of the world: writes ``ds`` (19,) for the state ``s`` (19,) (see the module docstring).

    Parameters
    ----------
    s : ndarray, shape (19,)
        Stacked state.
    p : ndarray, shape (N_DERIVATIVE_PARAMETERS,)
        Constants of :func:`derivative_parameters`.
    load : ndarray, shape (6,)
        Thrust acceleration (N/kg) and thruster torque (N m), both body frame.
    ds : ndarray, shape (19,)
        Output.
    """
    # indexed reads: unpacking an array checks its size at run time, which keeps reference counting in the loop
    rx, ry, rz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    dx, dy, dz, ex, ey, ez = s[6], s[7], s[8], s[9], s[10], s[11]
    qx, qy, qz, qw, wx, wy, wz = s[12], s[13], s[14], s[15], s[16], s[17], s[18]
    fx, fy, fz, tx, ty, tz = load[0], load[1], load[2], load[3], load[4], load[5]
    c = _environment_constants(p)
    atx, aty, atz, _, _ = _environment(rx, ry, rz, vx, vy, vz, p[_HD_T], p[_PS_T], c)
    px, py, pz = rx + dx, ry + dy, rz + dz
    acx, acy, acz, pr2, pr = _environment(px, py, pz, vx + ex, vy + ey, vz + ez, p[_HD_C], p[_PS_C], c)
    # thrust acceleration body -> inertial: f + 2w (q×f) + 2 q×(q×f)
    ux = 2.0 * (qy * fz - qz * fy)
    uy = 2.0 * (qz * fx - qx * fz)
    uz = 2.0 * (qx * fy - qy * fx)
    gx = fx + qw * ux + qy * uz - qz * uy
    gy = fy + qw * uy + qz * ux - qx * uz
    gz = fz + qw * uz + qx * uy - qy * ux
    if p[_GG3] != 0.0:
        # chaser position in body axes (rotation by the conjugate quaternion)
        ux = 2.0 * (qz * py - qy * pz)
        uy = 2.0 * (qx * pz - qz * px)
        uz = 2.0 * (qy * px - qx * py)
        bx = px + qw * ux - qy * uz + qz * uy
        by = py + qw * uy - qz * ux + qx * uz
        bz = pz + qw * uz - qx * uy + qy * ux
        k = p[_GG3] / (pr2 * pr2 * pr)  # pr = math.sqrt(pr2), from the gravity
        Ix, Iy, Iz = p[_IX], p[_IY], p[_IZ]
        tx += k * (Iz - Iy) * by * bz
        ty += k * (Ix - Iz) * bz * bx
        tz += k * (Iy - Ix) * bx * by
    ds[0], ds[1], ds[2] = vx, vy, vz
    ds[3], ds[4], ds[5] = atx, aty, atz
    ds[6], ds[7], ds[8] = ex, ey, ez
    ds[9], ds[10], ds[11] = acx - atx + gx, acy - aty + gy, acz - atz + gz
    ds[12] = 0.5 * (qw * wx + qy * wz - qz * wy)
    ds[13] = 0.5 * (qw * wy + qz * wx - qx * wz)
    ds[14] = 0.5 * (qw * wz + qx * wy - qy * wx)
    ds[15] = -0.5 * (qx * wx + qy * wy + qz * wz)
    ds[16] = tx * p[_INV_IX] + p[_CX] * wy * wz
    ds[17] = ty * p[_INV_IY] + p[_CY] * wz * wx
    ds[18] = tz * p[_INV_IZ] + p[_CZ] * wx * wy


@njit
def rk4_steps(s: Array, h: float, p: Array, loads: Array) -> None:
    """Classical RK4 steps of :func:`derivative` over ``h`` s each, one per row of ``loads``; updates ``s`` (19,).

    ``loads`` (S, 6) holds each step's input (thrust acceleration N/kg, torque N m, body frame), held
    over its step. The quaternion (entries 12:16) is renormalised after every step.
    """
    work = np.empty((5, STATE_SIZE))
    k1, k2, k3, k4, y = work[0], work[1], work[2], work[3], work[4]
    h2 = 0.5 * h
    h6 = h / 6.0
    for j in range(loads.shape[0]):
        load = loads[j]
        derivative(s, p, load, k1)
        for m in range(STATE_SIZE):
            y[m] = s[m] + h2 * k1[m]
        derivative(y, p, load, k2)
        for m in range(STATE_SIZE):
            y[m] = s[m] + h2 * k2[m]
        derivative(y, p, load, k3)
        for m in range(STATE_SIZE):
            y[m] = s[m] + h * k3[m]
        derivative(y, p, load, k4)
        for m in range(STATE_SIZE):
            s[m] = s[m] + h6 * (k1[m] + 2.0 * (k2[m] + k3[m]) + k4[m])
        n = 1.0 / math.sqrt(s[12] * s[12] + s[13] * s[13] + s[14] * s[14] + s[15] * s[15])
        for m in range(12, 16):
            s[m] = s[m] * n


@njit
def advance_period(
    s: Array,
    delivered: Array,
    pulses: Array,
    n_pulses: int,
    t_k: float,
    p: Array,
    load_per_fraction_T: Array,
    fault: Array,
    period_s: float,
    step_s: float,
    substeps: int,
    cut_s: Array,
) -> None:
    """Integrate one control period ``[t_k, t_k + period_s)`` in ``substeps`` RK4 steps of ``step_s``; updates ``s``.

    Over each step the thrust is held at the exact mean of the pulses over that step: the
    delivered open time per thruster (:func:`msr_dynamics_node.pulses.pulse_integrals` of the first
    ``n_pulses`` rows of the pulse table ``pulses``, with ``fault`` applied by eq. (30), and nothing from
    each thruster's valve cut time ``cut_s`` (n_physical,) s on, :func:`msr_dynamics_node.pulses.cut_at_valves`)
    times ``load_per_fraction_T`` (n_physical, 6) (body acceleration N/kg and torque N m per unit open
    fraction), over ``step_s``. Writes the period's mean delivered open fractions into ``delivered`` (n_physical,).
    """
    loads = np.zeros((substeps, load_per_fraction_T.shape[1]))
    faulty = int(fault[FAULT_INDEX]) >= 0 and not (fault[FAULT_END] <= t_k or fault[FAULT_ONSET] >= t_k + period_s)
    if n_pulses == 0 and not faulty:  # no thrust at all this period (most of a coast): no pulse integrals
        delivered[:] = 0.0
        rk4_steps(s, step_s, p, loads)
        return
    boundaries = np.empty(substeps + 1)
    for j in range(substeps + 1):
        boundaries[j] = t_k + j * step_s
    integ = pulse_integrals(boundaries, pulses, n_pulses, fault)  # (substeps, n_physical) open time, s
    cut_at_valves(integ, boundaries, pulses, n_pulses, fault, cut_s)
    n_thr, n_load = load_per_fraction_T.shape
    for i in range(n_thr):
        acc = 0.0
        for j in range(substeps):
            acc += integ[j, i]
        delivered[i] = acc / period_s
    for j in range(substeps):
        for c in range(n_load):
            acc = 0.0
            for i in range(n_thr):
                acc += integ[j, i] * load_per_fraction_T[i, c]
            loads[j, c] = acc / step_s
    rk4_steps(s, step_s, p, loads)


@njit
def apply_command(
    table: Array,
    end_s: Array,
    n_pulses: int,
    applied_for: int,
    k: int,
    period_s: float,
    t_s: float,
    delay_s: float,
    on_s: Array,
    rise_s: Array,
    shaped: bool,
    rise_error_s: Array,
    branch: Ints,
) -> tuple[int, int]:
    """Take the command stamped ``t_s`` for period ``k`` (``t_k = k period_s``, s): checks, then its pulses booked.

    The pulses in flight are the first ``n_pulses`` rows of ``table`` (4, cap, n_physical) and ``end_s``
    (cap,) (:func:`msr_dynamics_node.pulses.book_command`, which starts them at ``t_k + delay_s`` exactly, not
    at the command's own stamp). ``applied_for`` is the period of the last command applied
    (:data:`NOT_APPLIED` for none); ``on_s`` and ``rise_s`` (8,) s the command's on-times and rise times,
    ``shaped`` whether it had them as (8,) arrays. The 8 channels drive the thrusters of branch ``branch[0]``
    (0: A, columns 0..7; 1: B, columns 8..15). The pulses rise in the commanded rise times plus those
    thrusters' ``rise_error_s`` (n_physical,) s, at least 0 (a dispersed chaser's, :mod:`msr_common.dispersions`;
    zeros otherwise). Returns a status (:data:`APPLIED`, ...; see there) in the order the checks are made, and
    the new pulse count.
    """
    t_k = k * period_s
    if abs(t_s - t_k) > 1e-6:
        return STAMP_MISMATCH, n_pulses
    if applied_for == k:
        return APPLIED_TWICE, n_pulses
    error = validity_error(on_s, rise_s, delay_s) if shaped else SHAPE_ERROR
    if error != 0:
        return error, n_pulses
    if n_pulses == end_s.shape[0]:
        return PULSES_FULL, n_pulses
    c0 = N_THRUSTERS * branch[0]
    rise = np.maximum(rise_s + rise_error_s[c0 : c0 + N_THRUSTERS], 0.0)
    return APPLIED, book_command(table, end_s, n_pulses, t_k, delay_s, on_s, rise, c0)


@njit
def lvlh_truth(s: Array) -> Array:
    """The world state ``s`` (19,) in the frames of :class:`msr_common.samples.Truth`, one vector (23,).

    Entries: position (0:3, m) and velocity (3:6, m/s) relative to the target in its LVLH frame
    (eq. 29; the velocity seen in the rotating frame, as :func:`frames.offset_to_lvlh`), ``q_lvlh_body``
    (6:10, ``w >= 0``), the body rate relative to inertial (10:13, rad/s), ``q_inertial_lvlh`` (13:17)
    and the target's inertial position (17:20, m) and velocity (20:23, m/s).
    """
    rx, ry, rz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    dx, dy, dz, ex, ey, ez = s[6], s[7], s[8], s[9], s[10], s[11]
    rn = math.sqrt(rx * rx + ry * ry + rz * rz)
    hx, hy, hz = ry * vz - rz * vy, rz * vx - rx * vz, rx * vy - ry * vx
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    Zx, Zy, Zz = -rx / rn, -ry / rn, -rz / rn
    Yx, Yy, Yz = -hx / hn, -hy / hn, -hz / hn
    Xx, Xy, Xz = Yy * Zz - Yz * Zy, Yz * Zx - Yx * Zz, Yx * Zy - Yy * Zx
    w_orb = hn / (rn * rn)  # LVLH rate about -y
    out = np.empty(TRUTH_SIZE)
    px, py, pz = Xx * dx + Xy * dy + Xz * dz, Yx * dx + Yy * dy + Yz * dz, Zx * dx + Zy * dy + Zz * dz
    out[0], out[1], out[2] = px, py, pz
    # v_rel = R_L_I dv - (0, -w, 0) × r_rel = R_L_I dv + (w z, 0, -w x)
    out[3] = Xx * ex + Xy * ey + Xz * ez + w_orb * pz
    out[4] = Yx * ex + Yy * ey + Yz * ez
    out[5] = Zx * ex + Zy * ey + Zz * ez - w_orb * px
    R_I_L = np.empty((3, 3))  # columns: the LVLH axes in inertial coordinates
    R_I_L[0, 0], R_I_L[1, 0], R_I_L[2, 0] = Xx, Xy, Xz
    R_I_L[0, 1], R_I_L[1, 1], R_I_L[2, 1] = Yx, Yy, Yz
    R_I_L[0, 2], R_I_L[1, 2], R_I_L[2, 2] = Zx, Zy, Zz
    q_i_l = rotations.from_dcm(R_I_L)
    q_l_b = rotations.multiply(rotations.conjugate(q_i_l), s[12:16])
    n = math.sqrt(q_l_b[0] * q_l_b[0] + q_l_b[1] * q_l_b[1] + q_l_b[2] * q_l_b[2] + q_l_b[3] * q_l_b[3])
    out[6:10] = q_l_b / n
    if out[9] < 0:
        out[6:10] = -out[6:10]
    out[13:17] = q_i_l
    out[10:13] = s[16:19]
    out[17:23] = s[0:6]
    return out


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
    parameters : the constants of :func:`derivative` (:func:`derivative_parameters`).
    geometry : the chaser's thrusters.
    mass_kg : chaser mass, kg.
    period_s : control period Ts, s.
    substeps : RK4 steps per control period.
    fault : the thruster fault, or None.
    rise_error_s : (8,) or (n_physical,) added to every commanded rise time of each thruster, s (default
        zeros; a dispersed chaser's, :meth:`from_scenario`; 8 entries are branch A's, branch B's are then 0).
    valve_feeds : the thrusters (numbers 1..n_physical) each latch valve feeds (default: one valve per
        thruster; :meth:`~msr_common.scenario.Thrusters.valve_feeds`).
    closing_time_s : from a valve's close command to no flow, s.

    Notes
    -----
    Use per period: :meth:`truth` (and :meth:`fault_truth`) at ``t_k``, then in a closed loop
    :meth:`apply_fdir` the recovery's decision stamped ``t_{k-1}``, then :meth:`apply` the command
    stamped ``t_k``, then :meth:`advance` to ``t_{k+1}``. The 8 channels of a command drive branch A
    (thrusters 1..8) until a decision switches them to branch B (9..16).
    The run is deterministic: no random draws are made here (the pulse delays and rise
    times come with the commands).
    """

    def __init__(
        self,
        state: Array,
        parameters: Array,
        geometry: ThrusterGeometry,
        mass_kg: float,
        period_s: float,
        substeps: int,
        fault: ThrusterFault | None = None,
        rise_error_s: Array | None = None,
        valve_feeds: Sequence[Sequence[int]] | None = None,
        closing_time_s: float = 0.05,
    ) -> None:
        n_physical = geometry.n_physical
        self.rise_error_s = np.zeros(n_physical)
        """(n_physical,) added to every commanded rise time of each thruster, s."""
        if rise_error_s is not None:
            given = np.array(rise_error_s, dtype=float)
            if given.shape not in ((N_THRUSTERS,), (n_physical,)):
                raise ValueError(f"rise_error_s must have shape ({N_THRUSTERS},) or ({n_physical},), got {given.shape}")
            self.rise_error_s[: given.size] = given
        feeds = [[i] for i in range(1, n_physical + 1)] if valve_feeds is None else [list(f) for f in valve_feeds]
        fed = sorted(i for f in feeds for i in f)
        if fed != list(range(1, n_physical + 1)):
            raise ValueError(f"valve_feeds={feeds} must feed each of the thrusters 1..{n_physical} exactly once")
        self._valve_feeds = [np.array(f, dtype=np.int64) - 1 for f in feeds]
        self.closing_time_s = float(closing_time_s)
        self._valve_cut = np.full(len(feeds), math.inf)  # when each valve stops its flow, s
        self._cut = np.full(n_physical, math.inf)  # the same per thruster, as advance_period reads it
        self._branch = np.zeros(1, dtype=np.int64)  # the branch the channels drive, as apply_command reads it
        self.period_s = period_s
        self.substeps = substeps
        self.step_s = self.period_s / self.substeps
        self.geometry = geometry
        self._ft_per_fraction = self.geometry.force_torque_matrix()  # (6, n_physical)
        load = self._ft_per_fraction.copy()
        load[:3] /= mass_kg
        self._load_per_fraction_T = np.ascontiguousarray(load.T)  # (n_physical, 6): accel N/kg, torque N m
        self.fault = fault
        self._fault = fault_parameters(fault)
        self._params = np.ascontiguousarray(parameters, dtype=float)
        self._step_index = 0
        # pulses in flight: a pulse table (msr_dynamics_node.pulses) and each row's end time, first _n_pulses rows
        self._pulses = np.zeros((4, 8, n_physical))
        self._pulse_end = np.zeros(8)
        self._n_pulses = 0
        self._applied_for: int | None = None
        self._delivered = np.zeros(n_physical)
        self._state = np.array(state, dtype=float)
        self.advance_settings = (
            self._params,
            self._load_per_fraction_T,
            self._fault,
            self.period_s,
            self.step_s,
            self.substeps,
            self._cut,
        )
        """The arguments of :func:`advance_period` after the period's start, fixed for the run (the valves' cut
        times are an array :meth:`apply_fdir` writes in place)."""

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, gravity_gradient: bool = True) -> World:
        """The world of ``scenario``; ``gravity_gradient`` says whether that torque acts on the chaser.

        A scenario with dispersions flies its drawn errors (:func:`~msr_common.dispersions.drawn_dispersions`):
        thruster layout (:meth:`ThrusterGeometry.dispersed`), mass, principal moments and rise times (branch A's).
        The thrusters are both branches' when the chaser carries branch B, fed by the scenario's valves."""
        s = scenario
        geometry, chaser = ThrusterGeometry.of(s.thrusters), s.chaser
        drawn = drawn_dispersions(s)
        if drawn is not None:
            geometry = geometry.dispersed(drawn)
            chaser = chaser.model_copy(
                update={
                    "mass_kg": flown_mass_kg(chaser.mass_kg, drawn),
                    "inertia_kgm2": flown_inertia(chaser.inertia_kgm2, drawn),
                }
            )
        parameters = derivative_parameters(
            MarsEnvironment.of(s.mars, s.perturbations),
            BallisticCoefficients.of(s.target),
            BallisticCoefficients.of(chaser),
            chaser.inertia_kgm2,
            gravity_gradient=gravity_gradient,
        )
        return cls(
            initial_state(s.orbit, s.mars.gm_m3ps2, s.mars.equatorial_radius_m, s.chaser.initial),
            parameters,
            geometry,
            chaser.mass_kg,
            s.time.control_period_s,
            s.substeps,
            ThrusterFault.of(s.fault) if s.fault is not None else None,
            None if drawn is None else np.array(drawn.rise_time_s),
            s.thrusters.valve_feeds(),
            s.thrusters.valves.closing_time_s,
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
        """(n_physical,) mean delivered open fraction of each thruster over the last advanced period (faults and
        closed valves included)."""
        return self._delivered.copy()

    @property
    def branch(self) -> int:
        """The branch the 8 channels of the next command drive: 0 (A, thrusters 1..8) or 1 (B, 9..16)."""
        return int(self._branch[0])

    @property
    def valve_open(self) -> NDArray[np.bool_]:
        """(n_valves,) whether each latch valve lets propellant through at ``t_k`` (False from its cut time on)."""
        return self._valve_cut > self.t_s

    @property
    def routing(self) -> tuple[Ints, Array]:
        """The arrays the kernels read the recovery's acts from, written in place by :meth:`apply_fdir`: the branch
        the channels drive (1,) (:func:`apply_command`) and each thruster's valve cut time (n_physical,), s
        (``inf`` while open; :func:`advance_period`, also in :attr:`advance_settings`)."""
        return self._branch, self._cut

    # ------------------------------------------------------------------ outputs
    def inertial_state(self) -> InertialState:
        """Both bodies' inertial states at ``t_k``."""
        s = self._state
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
        """World state at ``t_k`` in the frames of :class:`msr_common.samples.Truth` (:func:`lvlh_truth`).

        Its arrays are views of one new vector per call.
        """
        v = lvlh_truth(self._state)
        return Truth(self._step_index * self.period_s, v[0:3], v[3:6], v[6:10], v[10:13], v[13:17], v[17:20], v[20:23])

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
    def apply_fdir(self, decision: FdirDecision, k: int | None = None) -> None:
        """Act on the recovery's decision from ``t_k`` on; call before :meth:`apply` of the command stamped ``t_k``.

        The commands from ``t_k`` on drive ``decision.branch`` (pulses in flight finish on the thrusters they
        started on). Each valve newly commanded closed in ``decision.valve_closed`` (n_valves,) stops the
        thrusters it feeds from ``t_k + closing_time_s`` on; a valve already closed keeps its cut time, and
        none reopens.

        Parameters
        ----------
        decision : the decision stamped ``t_{k-1}`` (:class:`~msr_common.samples.FdirDecision`).
        k : the period it acts from; default the world's current step (the compiled flight loop advances the
            world's arrays, not its step counter).

        Raises
        ------
        ValueError
            If the branch is not one the chaser carries or ``valve_closed`` is not one flag per valve.
        """
        n_branches = self.geometry.n_physical // N_THRUSTERS
        if not 0 <= decision.branch < n_branches:
            raise ValueError(f"branch={decision.branch} must be in 0..{n_branches - 1} (the chaser's branches)")
        closed = np.asarray(decision.valve_closed, dtype=bool)
        if closed.shape != self._valve_cut.shape:
            raise ValueError(f"valve_closed must have shape {self._valve_cut.shape}, got {closed.shape}")
        t_k = (self._step_index if k is None else k) * self.period_s
        self._branch[0] = decision.branch
        for v in np.flatnonzero(closed & np.isinf(self._valve_cut)):
            self._valve_cut[v] = t_k + self.closing_time_s
            self._cut[self._valve_feeds[v]] = self._valve_cut[v]

    def apply(self, command: CommandSample) -> None:
        """Take the thruster command for the period starting at ``t_k``; call once per period before :meth:`advance`.

        Raises
        ------
        ValueError
            If the command is not stamped ``t_k`` (within 1 µs) or its arrays are invalid.
        RuntimeError
            If a command was already applied for this period.
        """
        k = self._step_index
        on, rise, delay, shaped = command_fields(command)
        if not shaped:
            on = rise = _NO_PULSES
        applied_for = NOT_APPLIED if self._applied_for is None else self._applied_for
        while True:
            status, n = apply_command(
                self._pulses, self._pulse_end, self._n_pulses, applied_for, k, self.period_s,
                float(command.t_s), delay, on, rise, shaped, self.rise_error_s, self._branch,
            )  # fmt: skip
            if status != PULSES_FULL:
                break
            self.grow_pulses()
        if status != APPLIED:
            self.raise_for_apply(status, command, k)
        self._n_pulses = n
        self._applied_for = k

    def raise_for_apply(self, status: int, command: CommandSample, k: int) -> None:
        """Raise the error an :func:`apply_command` status other than :data:`APPLIED` stands for, at period ``k``."""
        t_k = k * self.period_s
        if status == STAMP_MISMATCH:
            raise ValueError(f"command stamped t={command.t_s} s applied at t_k={t_k} s (step {k})")
        if status == APPLIED_TWICE:
            raise RuntimeError(f"a command was already applied for step {k} (t={t_k} s)")
        raise_for_command(command, status)

    @property
    def kernel_state(self) -> tuple[Array, Array, Array, Array, int]:
        """The arrays the kernels write in place: the state (19,), the delivered fractions (n_physical,), the
        pulse table (4, cap, n_physical) and each row's end time (cap,), s, and the pulse count (the table may be
        replaced, :meth:`grow_pulses`)."""
        return self._state, self._delivered, self._pulses, self._pulse_end, self._n_pulses

    def grow_pulses(self, n_pulses: int | None = None) -> None:
        """Double the pulse table, keeping its first ``n_pulses`` rows (default: the rows in flight)."""
        n = self._n_pulses if n_pulses is None else n_pulses
        self._n_pulses = n
        table = np.zeros((4, 2 * n, self._pulses.shape[2]))
        table[:, :n] = self._pulses[:, :n]
        end = np.zeros(2 * n)
        end[:n] = self._pulse_end[:n]
        self._pulses, self._pulse_end = table, end

    def advance(self) -> None:
        """Integrate one control period, ``t_k -> t_{k+1}`` (``substeps`` RK4 steps, :func:`advance_period`).

        Raises
        ------
        RuntimeError
            If no command was applied for the current period.
        """
        k = self._step_index
        if self._applied_for != k:
            raise RuntimeError(f"advance() at step {k} (t={self.t_s} s) without a command: call apply() first")
        advance_period(
            self._state, self._delivered, self._pulses, self._n_pulses, k * self.period_s, *self.advance_settings
        )
        self._step_index = k + 1
