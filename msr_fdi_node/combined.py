"""The paper's threshold test as the fast first alarm, the GLR for everything else (``fdi.scheme: paper+glr``).

How the two combine
-------------------
Both run on every sample. A fault is declared at the first alarm of either: decision (32) on ‖r(k)‖
(fast for a large excess thrust such as a stuck-open thruster) or the GLR's sequential test (which
alone sees the small deficits). Isolation, fault kind, magnitude and onset are the GLR's: when the
threshold test declares first, the GLR is told (:meth:`GlrScheme.declare`) and starts confirming its
best hypothesis at once. The status carries the paper's residual, J_T, σ and correlations, the GLR's
statistic, scores and estimates, and which test declared (``detected_by``).

One compiled call per sample
----------------------------
:meth:`PaperAndGlr.step_fields` reads the sample once (the two schemes' gates read alike) and makes one
compiled call, :func:`paper_and_glr_sample`: the paper's :func:`~msr_fdi_node.fdi.fdi_sample`, the
declaration, the GLR's :func:`~msr_fdi_node.glr.glr_step` and the combination, which writes the status's
fields in place, in the order of ``msr_interfaces/FdiStatus`` (:func:`msr_common.cdr.encode_fdi_status_fields`
encodes them as they are). The FDI node publishes those; :meth:`PaperAndGlr.step` makes its record of them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from msr_common.columns import CommandColumns, NavColumns
from msr_common.jit import njit
from msr_common.samples import (
    DETECTED_BY_SEQUENTIAL,
    DETECTED_BY_THRESHOLD,
    CommandSample,
    FdiSample,
    FdiTrace,
    NavSample,
)
from msr_fdi_node.fdi import SIGMA, Fdi, fdi_sample
from msr_fdi_node.gate import COMMAND_UNREADABLE, NO_COMMAND_GIVEN, Rejected
from msr_fdi_node.glr import (
    DETECTED,
    OUT_ARMED,
    OUT_CANDIDATE,
    OUT_DETECTED,
    OUT_DETECTION,
    OUT_ISOLATED,
    OUT_ISOLATION,
    OUT_KIND,
    OUT_MAGNITUDE,
    OUT_ONSET,
    OUT_STATISTIC,
    OUT_VALIDITY,
    THRESHOLD,
    GlrScheme,
    booking_rows_needed,
    declare_fault,
    glr_step,
)
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

_VALID = int(Validity.VALID)

# A status's fields (:func:`paper_and_glr_sample`): first those of msr_interfaces/FdiStatus in its order
# (msr_common.cdr.FDI_STATUS_FLOATS, FDI_STATUS_INTS for 8 thrusters), then those only the record has.
F_RESIDUAL, F_NORM, F_THRESHOLD, F_CORRELATIONS = 0, 3, 4, 5
"""Entries of a status's floats before the (n_thr,) fields: r(k) (3,), ‖r(k)‖₂, J_T; the correlations from
:data:`F_CORRELATIONS` on (:func:`status_offsets` gives the rest)."""
(I_ARMED, I_DETECTED, I_SIGMA, I_ISOLATED, I_CONFIRMED, I_VALIDITY, I_DETECTED_BY, I_FAULT_KIND, I_CANDIDATE) = (
    0, 1, 2, 5, 6, 7, 8, 9, 10,
)  # fmt: skip
"""Entries of a status's integers: armed, detected (0/1), σ_1..σ_3 from :data:`I_SIGMA` on, the isolated
thruster, confirmed (0/1), the validity code, which test declared, the fault kind; then the candidate, which
only the record has."""
N_STATUS_INTS = 11


@njit
def status_offsets(n_thr: int) -> tuple[int, int, int, int, int]:
    """Where a status's floats hold, for ``n_thr`` thrusters: the statistic (then its threshold, the magnitude
    and the onset, s), the excess and the deficit scores (n_thr,) each, the record's own t_s, detection and
    isolation times (s), and their number."""
    statistic = F_CORRELATIONS + n_thr
    excess = statistic + 4
    deficit = excess + n_thr
    record = deficit + n_thr
    return statistic, excess, deficit, record, record + 3


@njit
def paper_and_glr_sample(
    read_code: int,
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    command: int,
    open_rates: Array,
    command_t_s: float,
    pulses_read: bool,
    on_s: Array,
    rise_s: Array,
    delay_s: float,
    paper_parts: tuple,
    paper_settings: tuple,
    rule: tuple,
    isolating: tuple,
    paper_residual: Array,
    glr_parts: tuple,
    glr_settings: Array,
    glr_counters: Ints,
    glr_times: Array,
    glr_keys: Ints,
    glr_outputs: tuple,
    latched: Ints,
    floats: Array,
    ints: Ints,
) -> int:
    """One NAV sample through both schemes and their combination (module doc), as :meth:`PaperAndGlr.step` does.

    Parameters
    ----------
    read_code, t_s ... command_t_s
        The sample as read (:func:`~msr_fdi_node.fdi.fdi_sample`'s first nine; for a rejected read the arrays
        are not read and ``command`` is the GLR's :data:`~msr_fdi_node.gate.NO_COMMAND_GIVEN` or
        :data:`~msr_fdi_node.gate.COMMAND_UNREADABLE`).
    pulses_read, on_s, rise_s, delay_s
        The command's pulses (:func:`~msr_fdi_node.glr.glr_step`'s).
    paper_parts, paper_settings, rule, isolating, paper_residual
        The paper scheme's (:func:`~msr_fdi_node.fdi.fdi_sample`), advanced in place.
    glr_parts, glr_settings, glr_counters, glr_times, glr_keys, glr_outputs
        The GLR's :meth:`~msr_fdi_node.glr.GlrScheme.parts` (its settings, counters, times and bookings' keys
        again, by name) and the
        outputs of :func:`~msr_fdi_node.glr.glr_step` (residual, excess, deficit, status ints and floats).
    latched : (1,) int64 ndarray
        Which test declared first (0 none yet), advanced in place.
    floats, ints : ndarray
        Outputs: the status's fields (:data:`F_RESIDUAL` ..., :func:`status_offsets`; :data:`I_ARMED` ...).

    Returns
    -------
    int
        0; or, nothing done, the booking rows the GLR needs first (:func:`~msr_fdi_node.glr.booking_rows_needed`).
    """
    needed = booking_rows_needed(pulses_read, on_s, rise_s, delay_s, glr_settings, glr_keys)
    if needed:
        return needed
    _, norm, p_armed, p_detected, p_detection_s, _, _, _, _, _ = fdi_sample(
        read_code, t_s, nav_t_s, lidar_m, q_chaser, q_target, command, open_rates, command_t_s, paper_parts,
        paper_settings, rule, isolating, paper_residual,
    )  # fmt: skip
    if p_detected and not glr_counters[DETECTED]:
        declare_fault(p_detection_s, glr_counters, glr_times)
        if not latched[0]:
            latched[0] = DETECTED_BY_THRESHOLD
    excess, deficit, glr_ints, glr_floats = glr_outputs[1], glr_outputs[2], glr_outputs[3], glr_outputs[4]
    glr_step(  # needs no more booking rows: they were made first
        t_s, nav_t_s, lidar_m, q_chaser, q_target, read_code, command, open_rates, command_t_s, pulses_read, on_s,
        rise_s, delay_s, *glr_parts, *glr_outputs,
    )  # fmt: skip
    g_detected = glr_ints[OUT_DETECTED] != 0
    if g_detected and not latched[0]:
        latched[0] = DETECTED_BY_SEQUENTIAL
    detection_s = glr_floats[OUT_DETECTION]
    if p_detected:
        detection_s = detection_s if g_detected and detection_s < p_detection_s else p_detection_s
    n_thr = excess.shape[0]
    statistic, excess_at, deficit_at, record, _ = status_offsets(n_thr)
    isolation, scores = isolating[1], isolating[3]
    floats[F_RESIDUAL : F_RESIDUAL + 3] = paper_residual
    floats[F_NORM] = norm
    floats[F_THRESHOLD] = paper_settings[3]
    floats[F_CORRELATIONS:statistic] = scores
    floats[statistic] = glr_floats[OUT_STATISTIC]
    floats[statistic + 1] = glr_settings[THRESHOLD]  # the GLR's h
    floats[statistic + 2] = glr_floats[OUT_MAGNITUDE]
    floats[statistic + 3] = glr_floats[OUT_ONSET]
    floats[excess_at:deficit_at] = excess
    floats[deficit_at:record] = deficit
    floats[record] = t_s
    floats[record + 1] = detection_s
    floats[record + 2] = glr_floats[OUT_ISOLATION]
    isolated = glr_ints[OUT_ISOLATED]
    ints[I_ARMED] = 1 if p_armed or glr_ints[OUT_ARMED] else 0
    ints[I_DETECTED] = 1 if p_detected or g_detected else 0
    ints[I_SIGMA : I_SIGMA + 3] = isolation[SIGMA:]
    ints[I_ISOLATED] = isolated
    ints[I_CONFIRMED] = 1 if isolated != 0 else 0
    ints[I_VALIDITY] = glr_ints[OUT_VALIDITY]
    ints[I_DETECTED_BY] = latched[0]
    ints[I_FAULT_KIND] = glr_ints[OUT_KIND]
    ints[I_CANDIDATE] = glr_ints[OUT_CANDIDATE]
    return 0


class PaperAndGlr:
    """The paper's :class:`~msr_fdi_node.fdi.Fdi` and a :class:`~msr_fdi_node.glr.GlrScheme`, combined (module doc).

    Parameters
    ----------
    paper : Fdi
        Its decision (32) is the first alarm; its isolation is reported (σ, correlations) but not used.
    glr : GlrScheme
        Its test is the second alarm; its isolation, kind, magnitude and onset are the scheme's.
    """

    def __init__(self, paper: Fdi, glr: GlrScheme) -> None:
        self.paper = paper
        self.glr = glr
        n_thr = glr.n_thr
        self._latched = np.zeros(1, dtype=np.int64)
        self._offsets = status_offsets(n_thr)
        self._floats = np.zeros(self._offsets[-1])
        self._ints = np.zeros(N_STATUS_INTS, dtype=np.int64)
        """The last status's fields (:func:`paper_and_glr_sample`), written in place."""
        self._paper_residual = np.empty(3)
        self._glr_outputs = (
            np.empty(3), np.empty(n_thr), np.empty(n_thr), glr._status_ints, glr._status_floats,
        )  # fmt: skip
        self._nan3, self._nan4 = np.full(3, math.nan), np.full(4, math.nan)
        self._no_rates = np.zeros(n_thr)
        """What :func:`paper_and_glr_sample` is given for the arrays of a sample it will not read."""
        self.reset()

    @property
    def threshold(self) -> float:
        """J_T of decision (32), m (the GLR's threshold is in each status's ``statistic_threshold``)."""
        return self.paper.threshold

    @property
    def detected_by(self) -> int:
        """Which test declared first (latched; 0 none yet)."""
        return int(self._latched[0])

    @detected_by.setter
    def detected_by(self, code: int) -> None:
        self._latched[0] = code

    def reset(self) -> None:
        """Forget every sample seen (as constructed)."""
        self.paper.reset()
        self.glr.reset()
        self.detected_by = 0

    def describe(self) -> list[str]:
        """The paper's design report and the GLR's settings, one line each."""
        return [*self.paper.describe(), *self.glr.describe(), "paper+glr: first alarm of either; GLR isolation"]

    def step_fields(self, nav: NavSample, command: CommandSample | None) -> tuple[Array, Ints]:
        """Both schemes on this sample; the combined status's fields in message order (module doc).

        Returns the scheme's own arrays, overwritten by the next call: the floats (:data:`F_RESIDUAL` ...,
        :func:`status_offsets`) and the integers (:data:`I_ARMED` ...), whose first entries are those of
        ``msr_interfaces/FdiStatus`` (:func:`msr_common.cdr.encode_fdi_status_fields`).
        """
        paper, glr = self.paper, self.glr
        read = paper.gate.read(nav, command)  # the GLR's gate reads alike; each kernel checks with its own state
        if type(read) is Rejected:
            unread = NO_COMMAND_GIVEN if command is None else COMMAND_UNREADABLE
            sample = (read.t_s, math.nan, self._nan3, self._nan4, self._nan4, unread, self._no_rates, math.nan)
            read_code = int(read.validity)
        else:
            sample, read_code = read, _VALID
        pulses = glr._pulses(command)
        settings, rule, isolating = paper.settings_now(), paper.rule.arguments, paper._isolating
        while needed := paper_and_glr_sample(
            read_code, *sample, *pulses, paper.parts, settings, rule, isolating, self._paper_residual, glr.parts(),
            glr._settings, glr._counters, glr._times, glr._keys, self._glr_outputs, self._latched, self._floats,
            self._ints,
        ):  # fmt: skip
            glr._grow(needed)
        return self._floats, self._ints

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Both schemes on this sample; the combined status (module doc)."""
        floats, ints = self.step_fields(nav, command)
        statistic, excess, deficit, record, _ = self._offsets
        f, i = floats.tolist(), ints.tolist()
        return FdiSample.fast(
            t_s=f[record],
            residual=floats[F_RESIDUAL : F_RESIDUAL + 3].copy(),
            residual_norm=f[F_NORM],
            threshold=f[F_THRESHOLD],
            detected=bool(i[I_DETECTED]),
            sigma=(i[I_SIGMA], i[I_SIGMA + 1], i[I_SIGMA + 2]),
            isolated_thruster=i[I_ISOLATED],
            confirmed=bool(i[I_CONFIRMED]),
            correlations=floats[F_CORRELATIONS:statistic].copy(),
            validity=i[I_VALIDITY],
            candidate=i[I_CANDIDATE],
            armed=bool(i[I_ARMED]),
            detection_time_s=f[record + 1],
            isolation_time_s=f[record + 2],
            statistic=f[statistic],
            statistic_threshold=f[statistic + 1],
            detected_by=i[I_DETECTED_BY],
            fault_kind=i[I_FAULT_KIND],
            magnitude=f[statistic + 2],
            onset_estimate_s=f[statistic + 3],
            excess_scores=floats[excess:deficit].copy(),
            deficit_scores=floats[deficit:record].copy(),
        )

    def replay(self, navs: NavColumns, commands: CommandColumns, matched: NDArray[np.int64]) -> FdiTrace:
        """:meth:`step` on NAV sample k with command ``matched[k]`` (-1: none), k = 0..P-1: the same statuses, as
        a trace, and the same state after, from the two schemes' compiled replays.

        The paper's test never reads the GLR, so it replays alone. The GLR reads the paper's test only through
        the one declaration :meth:`step` makes, at the first sample where the paper has declared and the GLR has
        not: the GLR replays the samples before it, is told, and replays the rest.
        """
        first = self.paper.replay(navs, commands, matched)
        p = matched.shape[0]
        declared = np.flatnonzero(first.detected)
        told = -1  # the sample before whose GLR step the GLR is told of the paper's declaration, -1 never
        if declared.size == 0:
            second = self.glr.replay(navs, commands, matched)
        else:
            i = int(declared[0])
            head = self.glr.replay(navs.rows(0, i), commands, matched[:i])
            if not self.glr.detected:
                self.glr.declare(float(first.detection_time_s[i]))  # type: ignore[index]
                told = i
            second = FdiTrace.concatenate([head, self.glr.replay(navs.rows(i, p), commands, matched[i:])])
        detected_by = np.full(p, self.detected_by, dtype=np.int64)
        if not self.detected_by:
            if told >= 0:
                detected_by[told:] = DETECTED_BY_THRESHOLD
            elif second.detected.any():
                detected_by[int(np.argmax(second.detected)) :] = DETECTED_BY_SEQUENTIAL
        if p:
            self.detected_by = int(detected_by[-1])
        t_first, t_second = first.detection_time_s, second.detection_time_s
        assert t_first is not None and t_second is not None  # compiled replays carry the record's fields
        earlier = np.where(t_second < t_first, t_second, t_first)  # min(t_first, t_second), as in step
        return dataclasses.replace(
            second,
            residual=first.residual,
            residual_norm=first.residual_norm,
            threshold=first.threshold,
            sigma=first.sigma,
            correlations=first.correlations,
            armed=first.armed | second.armed,
            detected=first.detected | second.detected,
            detection_time_s=np.where(first.detected, np.where(second.detected, earlier, t_first), t_second),
            detected_by=detected_by,
        )
