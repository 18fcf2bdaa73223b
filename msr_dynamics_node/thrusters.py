"""Thruster geometry, force/torque matrix, positive-spanning check and the fault model of eq. (30).

Thrusters are numbered 1..8 (branch A) and 9..16 (branch B, when the chaser carries it) in the scenario;
arrays are indexed 0..15, branch A first. A fault (:class:`ThrusterFault.thruster`) is on one of branch A's
1..8. An "open fraction" is the fraction of full thrust a thruster delivers.

The compiled cores take a fault as the plain parameter array of :meth:`ThrusterFault.parameters`
(:data:`NO_FAULT` for none) and apply eq. (30) with :func:`delivered_open_time`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.dispersions import tilted_directions
from msr_common.jit import njit
from msr_common.scenario import N_THRUSTERS, DrawnDispersions, Fault, FaultType, Thrusters
from msr_common.thruster_layout import wrench_matrix

Array = NDArray[np.float64]

FAULT_INDEX, FAULT_BIAS, FAULT_GAIN, FAULT_ONSET, FAULT_END = range(5)
"""Entries of the fault parameter array (5,) of :meth:`ThrusterFault.parameters`: the faulty thruster's
array index 0..7 (-1: no fault), the bias and gain of eq. (30) (:attr:`ThrusterFault.bias`,
:attr:`ThrusterFault.gain`) and the window ``[onset, end)``, sim s."""

_LAYOUT_SHAPES = ((N_THRUSTERS, 3), (2 * N_THRUSTERS, 3))
"""Shapes of a layout: branch A alone, or branch A then branch B."""

NO_FAULT = np.array([-1.0, 0.0, 1.0, math.inf, -math.inf])
"""Fault parameter array of a fault-free thruster set (an empty window that never acts)."""
NO_FAULT.flags.writeable = False


@njit
def delivered_open_time(bias: float, gain: float, nominal_s: float, duration_s: float) -> float:
    """Delivered open time (fraction × s) of eq. (30) over a stretch inside the fault window.

    ``bias · duration + gain · nominal``: with (bias, gain) from :attr:`ThrusterFault.bias` and
    :attr:`ThrusterFault.gain`, ``duration`` (s) the length of the stretch and ``nominal`` (s) the
    integral of the nominal open fraction over it.
    """
    return bias * duration_s + gain * nominal_s


@njit
def _delivered_open_times(bias: float, gain: float, nominal_s: Array, duration_s: Array) -> Array:
    """:func:`delivered_open_time` of each stretch, (n,) from (n,) and (n,)."""
    out = np.empty(nominal_s.size)
    for j in range(nominal_s.size):
        out[j] = delivered_open_time(bias, gain, nominal_s[j], duration_s[j])
    return out


@dataclass(frozen=True)
class ThrusterGeometry:
    """Thruster layout in the chaser body frame (origin at the centre of mass).

    Attributes
    ----------
    positions_body_m : ndarray, shape (n, 3)
        Thruster positions, m: n = 8 (branch A) or 16 (branch A's 8, then branch B's).
    directions_body : ndarray, shape (n, 3)
        Unit directions of the force each thruster exerts on the chaser.
    thrust_n : float
        Full thrust of each thruster, N.
    thrust_scale : ndarray, shape (n,), optional
        Each thruster's thrust as a multiple of ``thrust_n`` (a dispersed chaser's, :meth:`dispersed`);
        None: all 1.
    """

    positions_body_m: Array
    directions_body: Array
    thrust_n: float
    thrust_scale: Array | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.positions_body_m, dtype=float)
        d = np.asarray(self.directions_body, dtype=float)
        if p.shape != d.shape or p.shape not in _LAYOUT_SHAPES:
            raise ValueError(
                f"positions_body_m and directions_body must have shape ({N_THRUSTERS}, 3) or ({2 * N_THRUSTERS}, 3), "
                f"got {p.shape} and {d.shape}"
            )
        norms = np.linalg.norm(d, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
        if bad.size:
            raise ValueError(
                f"directions_body rows {[int(i) for i in bad + 1]} are not unit vectors (norms {norms[bad]})"
            )
        if not self.thrust_n > 0:
            raise ValueError(f"thrust_n={self.thrust_n} must be positive")
        if self.thrust_scale is not None:
            scale = np.asarray(self.thrust_scale, dtype=float)
            if scale.shape != (p.shape[0],) or not np.all(scale > 0):
                raise ValueError(f"thrust_scale must be {p.shape[0]} positive factors, got {scale}")
            object.__setattr__(self, "thrust_scale", scale)
        object.__setattr__(self, "positions_body_m", p)
        object.__setattr__(self, "directions_body", d)

    @property
    def n_physical(self) -> int:
        """Thrusters on board: 8 or 16."""
        return self.positions_body_m.shape[0]

    @classmethod
    def of(cls, thrusters: Thrusters) -> ThrusterGeometry:
        """Geometry of every thruster of a scenario's ``thrusters`` section: branch A's, then branch B's if any."""
        t = thrusters
        layouts = [t.branch_layout(b) for b in range(t.n_physical // N_THRUSTERS)]
        return cls(
            np.array([p for positions, _ in layouts for p in positions], dtype=float),
            np.array([d for _, directions in layouts for d in directions], dtype=float),
            t.thrust_n,
        )

    def dispersed(self, drawn: DrawnDispersions) -> ThrusterGeometry:
        """The layout a chaser with the errors ``drawn`` flies: thrust scaled by 1 + the thrust fractions,
        directions tilted by the misalignments, positions moved by their errors and taken about the
        flown centre of mass (the nominal one plus ``com_offset_m``).

        The drawn thruster errors are branch A's (8 of each): branch B keeps its nominal thrust, directions
        and positions, taken about the flown centre of mass like every thruster."""
        a = slice(0, N_THRUSTERS)
        position_error = np.zeros_like(self.positions_body_m)
        position_error[a] = drawn.position_m
        positions = self.positions_body_m + position_error - np.asarray(drawn.com_offset_m)
        directions = self.directions_body.copy()
        directions[a] = tilted_directions(directions[a], drawn.misalignment_deg, drawn.misalignment_azimuth_deg)
        scale = np.ones(self.n_physical)
        scale[a] = 1.0 + np.asarray(drawn.thrust_fraction)
        if self.thrust_scale is not None:
            scale = scale * self.thrust_scale
        return ThrusterGeometry(positions, directions, self.thrust_n, scale)

    def force_torque_matrix(self) -> Array:
        """Body force and torque per unit open fraction, shape (6, n): column i is ``T_i [d_i; r_i × d_i]``
        (``T_i`` = ``thrust_n`` times ``thrust_scale[i]``).

        Rows 0-2 are forces (N), rows 3-5 torques about the centre of mass (N m).
        """
        matrix = wrench_matrix(self.thrust_n, self.positions_body_m, self.directions_body)
        return matrix if self.thrust_scale is None else matrix * self.thrust_scale


@dataclass(frozen=True)
class SpanningResult:
    """Outcome of :func:`positive_spanning`.

    Attributes
    ----------
    spans : bool
        Whether the columns positively span R^6 (every force/torque is a non-negative combination).
    margin : float
        Smallest entry of ``axis_authority``, in the units of the matrix rows (N or N m).
    axis_authority : ndarray, shape (12,)
        For each direction ``+e_0, -e_0, +e_1, ..., -e_5``: the largest ``s`` with ``A u = s e``
        and every open fraction ``0 <= u_i <= 1``.
    """

    spans: bool
    margin: float
    axis_authority: Array


def positive_spanning(matrix: Array, tol: float = 1e-9) -> SpanningResult:
    """Test whether the columns of ``matrix`` (m, k) positively span R^m, with a margin, by linear programs.

    For each of the 2m signed unit directions ``±e_j`` solve
    ``max s  s.t.  A u = s e,  0 <= u <= 1,  s >= 0`` (``scipy.optimize.linprog``, HiGHS).
    The columns positively span R^m iff every ``±e_j`` lies in their conic hull, i.e. iff all
    2m optima are positive; the smallest optimum is the margin: the weakest pure force or
    torque along a body axis that the set can produce with every thruster within [0, 1].

    Parameters
    ----------
    matrix : array_like, shape (m, k)
        Columns are the generating vectors (here the (6, 8) force/torque matrix).
    tol : float
        ``spans`` is ``margin > tol * max|matrix|``.
    """
    from scipy.optimize import linprog  # an analysis, not a run's: 0.6 s of every node's start otherwise

    A = np.asarray(matrix, dtype=float)
    if A.ndim != 2 or A.shape[1] < 1:
        raise ValueError(f"matrix must be 2-D with at least one column, got shape {A.shape}")
    m, k = A.shape
    c = np.zeros(k + 1)
    c[-1] = -1.0
    bounds = [(0.0, 1.0)] * k + [(0.0, None)]
    authority = np.empty(2 * m)
    for j in range(m):
        for sign_index, sign in enumerate((1.0, -1.0)):
            e = np.zeros(m)
            e[j] = sign
            res = linprog(c, A_eq=np.hstack((A, -e[:, None])), b_eq=np.zeros(m), bounds=bounds, method="highs")
            if res.status != 0:
                raise RuntimeError(f"linprog failed for direction {sign:+.0f}e_{j}: {res.message}")
            authority[2 * j + sign_index] = -res.fun + 0.0  # + 0.0: no -0.0
    margin = float(authority.min())
    return SpanningResult(spans=margin > tol * float(np.abs(A).max()), margin=margin, axis_authority=authority)


@dataclass(frozen=True)
class ThrusterFault:
    """One thruster fault of eq. (30), active while ``onset_s <= t < end_s``.

    With ``u_f = (I - Ψ) u``: stuck open delivers 1, stuck closed 0, stuck at ``c`` delivers
    ``c`` (``ψ = 1 - c/u``), loss of efficiency ``ψ`` delivers ``(1 - ψ) u``. All four are
    ``u_f = bias + gain · u`` (:attr:`bias`, :attr:`gain`), which is how the compiled cores apply it.

    Attributes
    ----------
    thruster : int
        Thruster number, 1..8.
    type : FaultType
    onset_s, end_s : float
        Window of the fault, sim s.
    value : float or None
        ``c`` (stuck_at) or ``ψ`` (loss_of_efficiency); None otherwise.
    """

    thruster: int
    type: FaultType
    onset_s: float
    end_s: float
    value: float | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.thruster <= N_THRUSTERS:
            raise ValueError(f"thruster={self.thruster} must be in 1..{N_THRUSTERS}")
        if not self.end_s > self.onset_s:
            raise ValueError(f"fault window [{self.onset_s}, {self.end_s}) is empty")
        needs = self.type in (FaultType.STUCK_AT, FaultType.LOSS_OF_EFFICIENCY)
        if needs != (self.value is not None):
            raise ValueError(f"value={self.value} does not match fault type {self.type.value}")
        if self.value is not None and not 0.0 <= self.value <= 1.0:
            raise ValueError(f"value={self.value} must be in [0, 1]")

    @classmethod
    def of(cls, fault: Fault) -> ThrusterFault:
        """Fault of a scenario's ``fault`` section."""
        return cls(fault.thruster, fault.type, fault.onset_s, fault.end_s, fault.value)

    @property
    def index(self) -> int:
        """Array index 0..7 of the faulty thruster."""
        return self.thruster - 1

    @property
    def bias(self) -> float:
        """Open fraction delivered whatever the command (eq. 30): 1 stuck open, ``c`` stuck at c, else 0."""
        if self.type is FaultType.STUCK_OPEN:
            return 1.0
        if self.type is FaultType.STUCK_AT:
            return float(self.value)  # type: ignore[arg-type]
        return 0.0

    @property
    def gain(self) -> float:
        """Share of the nominal open fraction still delivered (eq. 30): ``1 - ψ`` for a loss of efficiency, else 0."""
        if self.type is FaultType.LOSS_OF_EFFICIENCY:
            return 1.0 - float(self.value)  # type: ignore[arg-type]
        return 0.0

    def parameters(self) -> Array:
        """The fault as the compiled cores take it: (5,) array indexed by :data:`FAULT_INDEX` ... :data:`FAULT_END`."""
        return np.array([float(self.index), self.bias, self.gain, self.onset_s, self.end_s])

    def is_active(self, t_s: float) -> bool:
        """Whether the fault acts at time ``t_s``."""
        return self.onset_s <= t_s < self.end_s

    def delivered(self, nominal_fraction: float) -> float:
        """Open fraction delivered while active (eq. 30) for a nominal (commanded) fraction."""
        return float(delivered_open_time(self.bias, self.gain, float(nominal_fraction), 1.0))

    def delivered_integral(self, nominal_integral_s: Array | float, duration_s: Array | float) -> Array:
        """Delivered open time (fraction × s) over stretches inside the window, from their nominal open time.

        Parameters
        ----------
        nominal_integral_s : float or ndarray
            Integral of the nominal open fraction over each stretch, s.
        duration_s : float or ndarray, same shape
            Length of each stretch (all of it inside the fault window), s.

        Returns
        -------
        ndarray, same shape
            ``duration`` (stuck open), 0 (stuck closed), ``c duration`` (stuck at c) or
            ``(1 - ψ) nominal`` (loss of efficiency): :func:`delivered_open_time`.
        """
        nominal, duration = np.broadcast_arrays(
            np.asarray(nominal_integral_s, dtype=float), np.asarray(duration_s, dtype=float)
        )
        out = _delivered_open_times(self.bias, self.gain, nominal.ravel(), duration.ravel())
        return out.reshape(nominal.shape)


def fault_parameters(fault: ThrusterFault | None) -> Array:
    """:meth:`ThrusterFault.parameters` of ``fault``, or a writeable copy of :data:`NO_FAULT` for None.

    Writeable either way, so that a compiled core takes both with one compiled version.
    """
    return NO_FAULT.copy() if fault is None else fault.parameters()
