"""Plain records passed between the cores, one per control step.

The nodes turn each of these into one ROS message and back (:mod:`msr_common.wire`); the
in-process runner passes them directly. Arrays are float64; times are sim seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Flags = NDArray[np.bool_]


@dataclass(frozen=True)
class Truth:
    """World state at sim time ``t_s`` (published by the dynamics)."""

    t_s: float
    position_lvlh_m: Array
    """(3,) chaser position relative to the target, target LVLH frame (eq. 29)."""
    velocity_lvlh_mps: Array
    """(3,) chaser velocity relative to the target, seen in the rotating LVLH frame."""
    q_lvlh_body: Array
    """(4,) chaser attitude: rotates body vectors into LVLH."""
    rate_body_radps: Array
    """(3,) chaser angular rate relative to inertial space, body frame."""
    q_inertial_lvlh: Array
    """(4,) target LVLH frame: rotates LVLH vectors into the Mars inertial frame."""
    target_position_inertial_m: Array
    """(3,) target position, Mars inertial frame."""
    target_velocity_inertial_mps: Array
    """(3,) target velocity, Mars inertial frame."""


@dataclass(frozen=True)
class NavSample:
    """NAV solution published at ``t_s`` for measurements taken at ``measurement_t_s``."""

    t_s: float
    measurement_t_s: float
    lidar_position_m: Array
    """(3,) y_m of eq. (28): target relative to chaser, LVLH frame (so y = -y_m)."""
    q_chaser: Array
    """(4,) estimate Q_chs: rotates chaser-body vectors into inertial."""
    q_target: Array
    """(4,) estimate Q_tgt: rotates target-LVLH vectors into inertial."""
    valid: bool = True


@dataclass(frozen=True)
class CommandSample:
    """Thruster management output for the control period starting at ``t_s``."""

    t_s: float
    open_rates: Array
    """(8,) commanded open rates u_thr in [0, 1] (what the FDI uses)."""
    on_times_s: Array
    """(8,) pulse on-times the modulator delivers, s."""
    delay_s: float
    """Modulator delay tau(t_k) = tau0 + delta(t_k) of every pulse of this period, s."""
    rise_times_s: Array
    """(8,) pulse rise times, s."""
    force_body_n: Array
    """(3,) force the controller asked for, body frame, N."""
    torque_body_nm: Array
    """(3,) torque the controller asked for, body frame, N m."""


@dataclass(frozen=True)
class FaultSample:
    """The scenario's thruster fault as seen at one time (published as ``msr_interfaces/FaultTruth``).

    Attributes
    ----------
    thruster : int
        1..8.
    type : str
        ``"stuck_open"``, ``"stuck_closed"``, ``"stuck_at"`` or ``"loss_of_efficiency"``.
    value : float or None
        ``c`` or ``ψ`` of eq. (30); None for stuck open/closed.
    onset_s, end_s : float
        Window ``[onset_s, end_s)``, sim s.
    active : bool
        Whether the fault acts at the time asked.
    """

    thruster: int
    type: str
    value: float | None
    onset_s: float
    end_s: float
    active: bool


MODE_NOMINAL, MODE_RECONFIGURED, MODE_CAM = range(3)
"""Modes of :class:`FdirDecision` (``msr_interfaces/FdirCommand``'s MODE_* constants)."""
ACTION_NONE, ACTION_SWITCH_BRANCH, ACTION_CLOSE_VALVE, ACTION_CAM = range(4)
"""Actions of :class:`FdirDecision` (``msr_interfaces/FdirCommand``'s ACTION_* constants)."""
BRANCH_A, BRANCH_B = range(2)
"""Thruster branches: the 8 channels drive thrusters 1..8 (A) or 9..16 (B)."""


@dataclass(frozen=True)
class FdirDecision:
    """The recovery's decision after the FDI status stamped ``t_s`` (published as ``msr_interfaces/FdirCommand``).

    Thruster management and the world act on it from the next control period, ``t_s + Ts``.
    """

    t_s: float
    mode: int
    """:data:`MODE_NOMINAL`, :data:`MODE_RECONFIGURED` or :data:`MODE_CAM`; it only moves forward."""
    action: int
    """What was decided at this sample (:data:`ACTION_NONE` at every other)."""
    branch: int
    """:data:`BRANCH_A` or :data:`BRANCH_B`: the branch the 8 channels drive."""
    channel_available: Flags
    """(8,) channels thruster management may allocate to."""
    valve_closed: Flags
    """(n_valves,) valves commanded closed (``thrusters.valves``)."""
    isolated_thruster: int = 0
    """The thruster the reconfiguration answers, 1..8; 0 before any."""
    reason: str = ""
    """The rule that decided at this sample, in words; empty when none did."""


@dataclass(frozen=True)
class FdiSample:
    """FDI output for one NAV sample (published as ``msr_interfaces/FdiStatus``).

    Attributes
    ----------
    t_s : float
        NAV measurement time t_m, s.
    residual : (3,) ndarray
        r(k), m (NaN when the sample was rejected).
    residual_norm : float
        ‖r(k)‖₂, m (NaN when rejected).
    threshold : float
        J_T, m.
    detected : bool
        Fault declared by (32) at or before this sample (latched).
    sigma : tuple[int, int, int]
        σ_j(k) of (33), 1..8, 0 before isolation starts or when no thruster is eligible.
    isolated_thruster : int
        Confirmed faulty thruster 1..8 (latched at the first confirmation), 0 none.
    confirmed : bool
        ``isolated_thruster != 0``.
    correlations : (8,) ndarray
        'single': (1/N) Σ r_j u_i of the residual used; 'smallest' and 'vote': per thruster the
        signed value of smallest magnitude over the three residuals; 'direction': -ρ_i where thruster
        i's deficit is accepted, else the cosine of the estimated fault force with its LVLH direction
        (:class:`msr_fdi_node.isolation.DirectionRule`). Zeros before isolation.
    validity : int
        :class:`msr_fdi_node.validity.Validity` code.
    candidate : int
        σ(k), the combined index before confirmation (0 none).
    armed : bool
        The decision test is active (start-up transient over).
    detection_time_s : float
        t_m of the declaration, NaN if none.
    isolation_time_s : float
        t_m of the confirmation, NaN if none.
    statistic : float
        The scheme's own sequential test statistic (the GLR's: largest log-likelihood ratio over
        hypotheses and onsets, dimensionless); NaN when the scheme has none or the sample was rejected.
    statistic_threshold : float
        Its threshold, same unit; NaN when the scheme has none.
    detected_by : int
        Which test declared (latched): 0 none, 1 the threshold test (32), 2 the sequential test
        (:data:`DETECTED_BY_THRESHOLD`, :data:`DETECTED_BY_SEQUENTIAL`).
    fault_kind : int
        Estimated fault kind, as ``msr_interfaces/FaultTruth.fault_type`` codes
        (``msr_common.wire.FAULT_TYPE_CODES``); 0 while none is estimated.
    magnitude : float
        Estimated magnitude of eq. (30): ``c`` (stuck open: 1, stuck at c) or ``ψ`` (stuck closed: 1,
        loss of efficiency); NaN while none is estimated.
    onset_estimate_s : float
        Estimated fault onset, sim s; NaN while none is estimated.
    excess_scores, deficit_scores : (8,) ndarray
        Per thruster, the scheme's score of an excess-thrust (stuck open, stuck at c > u) and of a
        deficit (stuck closed, loss of efficiency) hypothesis (the GLR: its log-likelihood ratio
        maximised over onsets); zeros when the scheme has none.
    """

    t_s: float
    residual: Array
    residual_norm: float
    threshold: float
    detected: bool
    sigma: tuple[int, int, int]
    isolated_thruster: int
    confirmed: bool
    correlations: Array
    validity: int
    candidate: int = 0
    armed: bool = False
    detection_time_s: float = math.nan
    isolation_time_s: float = math.nan
    statistic: float = math.nan
    statistic_threshold: float = math.nan
    detected_by: int = 0
    fault_kind: int = 0
    magnitude: float = math.nan
    onset_estimate_s: float = math.nan
    excess_scores: Array = field(default_factory=lambda: np.zeros(8))
    deficit_scores: Array = field(default_factory=lambda: np.zeros(8))

    @classmethod
    def fast(cls, **fields: object) -> FdiSample:
        """``FdiSample(**fields)``, built without the frozen dataclass's one ``__setattr__`` per field.

        The same object (fields, defaults and fresh default arrays) at a fraction of the cost: the dataclass's
        ``__init__`` costs more than a compiled FDI step. Raises TypeError, as ``__init__`` would, for an
        unknown or a missing field.
        """
        values = {**_FDI_DEFAULTS, **fields}
        for name, factory in _FDI_FACTORIES:
            if name not in values:
                values[name] = factory()
        if values.keys() != _FDI_NAMES:
            raise TypeError(
                f"FdiSample.fast: unknown {sorted(values.keys() - _FDI_NAMES)}, missing "
                f"{sorted(_FDI_NAMES - values.keys())}"
            )
        sample = object.__new__(cls)
        object.__setattr__(sample, "__dict__", {name: values[name] for name in _FDI_ORDER})  # __init__'s order
        return sample


_FDI_FIELDS = dataclasses.fields(FdiSample)
_FDI_DEFAULTS = {f.name: f.default for f in _FDI_FIELDS if f.default is not dataclasses.MISSING}
_FDI_FACTORIES = tuple((f.name, f.default_factory) for f in _FDI_FIELDS if f.default_factory is not dataclasses.MISSING)
_FDI_ORDER = tuple(f.name for f in _FDI_FIELDS)
_FDI_NAMES = frozenset(_FDI_ORDER)

DETECTED_BY_THRESHOLD = 1
""":attr:`FdiSample.detected_by`: the threshold test (32) on ‖r(k)‖₂ declared."""
DETECTED_BY_SEQUENTIAL = 2
""":attr:`FdiSample.detected_by`: the scheme's sequential test (its ``statistic``) declared."""


@dataclass(frozen=True)
class FdiTrace:
    """The FDI statuses of a run as columns, one row per status (K rows), in publication order.

    Built from :class:`FdiSample` records (:meth:`from_samples`) or from ``msr_interfaces/FdiStatus``
    messages (``msr_common.wire.fdi_trace``); the fields are those of :class:`FdiSample`.

    Attributes
    ----------
    t_s : (K,) ndarray
        Publication instants t_k of the NAV samples answered (the status stamps), s.
    residual : (K, 3) ndarray
        r(k), m; NaN rows for rejected samples.
    residual_norm : (K,) ndarray
        ‖r(k)‖₂, m; NaN for rejected samples.
    threshold : (K,) ndarray
        J_T, m.
    armed, detected : (K,) bool ndarray
        The decision test is active; the latched declaration of (32).
    sigma : (K, 3) int ndarray
        σ_j(k) of (33), 0 before isolation starts.
    candidate : (K,) int ndarray or None
        σ(k) before confirmation; None when built from messages, which do not carry it (nor the next three).
    isolated_thruster : (K,) int ndarray
        Latched confirmed thruster of (34), 0 none.
    confirmed : (K,) bool ndarray
    correlations : (K, 8) ndarray
        The isolation scores of each thruster (see :class:`FdiSample`).
    validity : (K,) int ndarray
        :class:`msr_fdi_node.validity.Validity` codes.
    statistic, statistic_threshold : (K,) ndarray
        The scheme's sequential statistic and its threshold (NaN where none).
    detected_by, fault_kind : (K,) int ndarray
        Which test declared; the estimated fault kind code (0 none).
    magnitude, onset_estimate_s : (K,) ndarray
        Estimated c or ψ, and onset, s (NaN where none).
    excess_scores, deficit_scores : (K, 8) ndarray
        Per-thruster scores of the excess and deficit hypotheses.
    measurement_t_s : (K,) ndarray or None
        The statuses' own ``t_s``: measurement instants t_m of the NAV samples answered, s.
    detection_time_s, isolation_time_s : (K,) ndarray or None
        t_m of the declaration and of the confirmation as each status reports them, s (NaN: none yet).
    """

    t_s: Array
    residual: Array
    residual_norm: Array
    threshold: Array
    armed: Flags
    detected: Flags
    sigma: Ints
    candidate: Ints | None
    isolated_thruster: Ints
    confirmed: Flags
    correlations: Array
    validity: Ints
    statistic: Array
    statistic_threshold: Array
    detected_by: Ints
    fault_kind: Ints
    magnitude: Array
    onset_estimate_s: Array
    excess_scores: Array
    deficit_scores: Array
    measurement_t_s: Array | None = None
    detection_time_s: Array | None = None
    isolation_time_s: Array | None = None

    def __len__(self) -> int:
        return self.t_s.shape[0]

    @classmethod
    def concatenate(cls, traces: Sequence[FdiTrace]) -> FdiTrace:
        """The rows of ``traces`` one after the other (at least one); a column None in any is None."""
        columns = {}
        for f in dataclasses.fields(cls):
            parts = [getattr(t, f.name) for t in traces]
            columns[f.name] = None if any(c is None for c in parts) else np.concatenate(parts)
        return cls(**columns)

    def sample(self, i: int) -> FdiSample:
        """Status ``i`` as the record the scheme returned.

        Raises
        ------
        ValueError : if the trace was built from messages, which lack some of the record's fields.
        """
        if self.candidate is None or self.measurement_t_s is None:
            raise ValueError("a trace built from FdiStatus messages lacks candidate and the record's own times")
        assert self.detection_time_s is not None and self.isolation_time_s is not None
        return FdiSample.fast(
            t_s=float(self.measurement_t_s[i]),
            residual=self.residual[i],
            residual_norm=float(self.residual_norm[i]),
            threshold=float(self.threshold[i]),
            detected=bool(self.detected[i]),
            sigma=tuple(int(j) for j in self.sigma[i]),
            isolated_thruster=int(self.isolated_thruster[i]),
            confirmed=bool(self.confirmed[i]),
            correlations=self.correlations[i],
            validity=int(self.validity[i]),
            candidate=int(self.candidate[i]),
            armed=bool(self.armed[i]),
            detection_time_s=float(self.detection_time_s[i]),
            isolation_time_s=float(self.isolation_time_s[i]),
            statistic=float(self.statistic[i]),
            statistic_threshold=float(self.statistic_threshold[i]),
            detected_by=int(self.detected_by[i]),
            fault_kind=int(self.fault_kind[i]),
            magnitude=float(self.magnitude[i]),
            onset_estimate_s=float(self.onset_estimate_s[i]),
            excess_scores=self.excess_scores[i],
            deficit_scores=self.deficit_scores[i],
        )

    @classmethod
    def from_samples(
        cls, samples: Sequence[FdiSample], t_s: Sequence[float] | Array, with_record_fields: bool = True
    ) -> FdiTrace:
        """The columns of ``samples`` (K) published at ``t_s`` (K,), s.

        ``with_record_fields=False`` leaves out what the ``FdiStatus`` message does not carry (``candidate``,
        ``measurement_t_s``, ``detection_time_s``, ``isolation_time_s``: None).
        """
        t = np.asarray(t_s, dtype=np.float64)
        if t.shape != (len(samples),):
            raise ValueError(f"t_s has shape {t.shape}, expected ({len(samples)},): one time per status")
        return cls(
            t_s=t,
            residual=np.array([s.residual for s in samples], dtype=np.float64).reshape(-1, 3),
            residual_norm=np.array([s.residual_norm for s in samples], dtype=np.float64),
            threshold=np.array([s.threshold for s in samples], dtype=np.float64),
            armed=np.array([s.armed for s in samples], dtype=bool),
            detected=np.array([s.detected for s in samples], dtype=bool),
            sigma=np.array([s.sigma for s in samples], dtype=np.int64).reshape(-1, 3),
            candidate=np.array([s.candidate for s in samples], dtype=np.int64) if with_record_fields else None,
            isolated_thruster=np.array([s.isolated_thruster for s in samples], dtype=np.int64),
            confirmed=np.array([s.confirmed for s in samples], dtype=bool),
            correlations=np.array([s.correlations for s in samples], dtype=np.float64).reshape(-1, 8),
            validity=np.array([s.validity for s in samples], dtype=np.int64),
            statistic=np.array([s.statistic for s in samples], dtype=np.float64),
            statistic_threshold=np.array([s.statistic_threshold for s in samples], dtype=np.float64),
            detected_by=np.array([s.detected_by for s in samples], dtype=np.int64),
            fault_kind=np.array([s.fault_kind for s in samples], dtype=np.int64),
            magnitude=np.array([s.magnitude for s in samples], dtype=np.float64),
            onset_estimate_s=np.array([s.onset_estimate_s for s in samples], dtype=np.float64),
            excess_scores=np.array([s.excess_scores for s in samples], dtype=np.float64).reshape(-1, 8),
            deficit_scores=np.array([s.deficit_scores for s in samples], dtype=np.float64).reshape(-1, 8),
            measurement_t_s=np.array([s.t_s for s in samples], dtype=np.float64) if with_record_fields else None,
            detection_time_s=np.array([s.detection_time_s for s in samples], dtype=np.float64)
            if with_record_fields
            else None,
            isolation_time_s=np.array([s.isolation_time_s for s in samples], dtype=np.float64)
            if with_record_fields
            else None,
        )
