"""The paper's FDI scheme at run time: residual generation (14), decision (32), isolation (33)-(34).

One NAV sample per call, in parts: the :class:`~msr_fdi_node.gate.SampleGate` checks the sample
and its command, the :class:`~msr_fdi_node.residual_generator.ResidualGenerator` gives r(k), the
:class:`~msr_fdi_node.decision.Decision` tests (32), an
:class:`~msr_fdi_node.isolation.IsolationRule` chosen at construction names σ(k) and the
:class:`~msr_fdi_node.isolation.ConfirmationWindow` confirms it (34). :class:`Fdi` is one
implementation of :class:`~msr_fdi_node.scheme.FdiScheme`.

Time alignment
--------------
The residual at NAV measurement time t_m uses the thruster open rates commanded for t_m,
i.e. the :class:`~msr_common.samples.CommandSample` stamped (integer nanoseconds) at
``nav.measurement_t_s``. The caller (the ROS node or the fast path's replay) matches it with a
:class:`~msr_fdi_node.gate.CommandMatcher` and passes it, or ``None``; a missing or
mismatched command gives ``NO_COMMAND``.

Bad input
---------
A sample with nav.valid False, a non-finite value anywhere (times, LIDAR, quaternions, open
rates) or a zero quaternion, a time equal to (duplicate) or before (out of order) the last
accepted one, or no command, is answered with a status carrying its validity code, NaN
residual, and the latched detection/isolation of before: no state changes, no declaration
can come from it, and no exception is raised (:class:`~msr_fdi_node.gate.SampleGate`).

Gaps
----
When a valid sample arrives more than 1.5 Ts after the last accepted one, the
``m = round(Δt/Ts) - 1`` missing steps are propagated by running the generator open loop
(:meth:`ResidualGenerator.predict`: last input, measurement replaced by the generator's own
prediction, so the missing steps themselves contribute a zero residual); the isolation
windows skip them. The sample is then processed normally and flagged ``MISSING_PREVIOUS``.
Gaps longer than ``max_gap_samples`` re-initialise the generator and re-arm the decision.

Start-up
--------
The generator is initialised at the first accepted sample with the position y, zero
velocity and the Padé states at their steady value (τ0/2)u, and the decision test is armed
only after ``arming_s`` (default: six time constants of the slowest observer eigenvalue),
so the initial velocity error transient cannot declare a fault.

Compiled step
-------------
A sample's whole processing is one compiled kernel, :func:`fdi_sample`: the gate's checks, the
rotation, the generator, the gaps, the window and the decision (32) (:func:`fdi_step`, on the
arrays the parts hold, with each part's own kernels), then the rule, by its code
(:func:`~msr_fdi_node.isolation.rule_isolate`), and the confirmation (34)
(:func:`~msr_fdi_node.isolation.confirm`). :meth:`Fdi.step` reads the records
(:meth:`SampleGate.read`), calls it once and builds the :class:`~msr_common.samples.FdiSample`
from what it returns; :meth:`Fdi.replay` runs a whole flight's columns through it in one compiled
loop, :func:`fdi_replay`, which writes the :class:`~msr_common.samples.FdiTrace` columns. Both
advance the same state arrays, so stepping can go on after a replay.

Isolation windows
-----------------
The sliding sums of (33) run from the first sample (running window), so that when the
decision test declares a fault the window already holds the last N samples, among them the
fault-affected ones preceding the declaration (the fault starts before it is detected);
isolation — σ_j, the combination and the confirmation window (34) — starts at the
declaration, as in the paper. ``window_from_detection=True`` instead clears the window at
the declaration and fills it from there.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common.columns import CommandColumns, NavColumns
from msr_common.jit import njit
from msr_common.samples import DETECTED_BY_THRESHOLD, CommandSample, FdiSample, FdiTrace, NavSample
from msr_common.scenario import FdiSettings, Scenario
from msr_fdi_node.decision import DETECTION_TIME, T_START, Decision, decide, is_armed
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.gate import COMMAND_READ, NO_COMMAND_GIVEN, Rejected, SampleGate, nav_validity, sample_validity
from msr_fdi_node.isolation import (
    ConfirmationWindow,
    CorrelationRule,
    DirectionRule,
    IsolationRule,
    SlidingWindow,
    confirm,
    rule_isolate,
    window_clear,
    window_push,
)
from msr_fdi_node.residual_generator import ResidualGenerator, residual_predict, residual_step
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Flags = NDArray[np.bool_]

_VALID = int(Validity.VALID)
_MISSING_PREVIOUS = int(Validity.MISSING_PREVIOUS)

ISOLATED, CANDIDATE, SIGMA = 0, 1, 2
"""Indices in :attr:`Fdi.isolation`: the latched confirmed thruster, σ(k), and σ_1..σ_3 from :data:`SIGMA` on."""


def isolation_rule(settings: FdiSettings, design: Design) -> IsolationRule:
    """The rule ``settings.isolation`` names: correlation (33) with ``settings.combination``, or direction.

    The direction rule uses G_rf(0)⁺ and the impulse response of the fault error system (16) of ``design``.
    """
    if settings.isolation == "direction":
        return DirectionRule.from_design(design, settings.min_rate)
    return CorrelationRule(settings.combination, settings.single_residual, settings.min_rate)


@njit
def _initialise(
    t_s: float,
    u: Array,
    y: Array,
    init_left: Array,
    init_B: Array,
    half_tau0: float,
    n_pade: int,
    z: Array,
    ring: Array,
    sums: Array,
    hist: Array,
    ints: Ints,
    decision: Array,
) -> None:
    """Generator at y, zero velocity and the Padé states at (τ0/2) u (Tustin state); empty window; re-arm."""
    x0 = np.zeros(init_left.shape[0])
    x0[0:3] = y
    if n_pade:
        x0[6:9] = half_tau0 * u
    w = np.empty(u.shape[0] + y.shape[0])
    w[: u.shape[0]] = u
    w[u.shape[0] :] = y
    z[:] = np.dot(init_left, x0) - np.dot(init_B, w)  # z = (I - Ts/2 A) x - Ts/2 B w
    window_clear(ring, sums, hist, ints)
    decision[T_START] = t_s


@njit
def fdi_step(
    read_code: int,
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    command: int,
    open_rates: Array,
    command_t_s: float,
    gate_last: Array,
    ts_s: float,
    thruster_matrix: Array,
    body_to_lvlh: Array,
    u_last: Array,
    init_left: Array,
    init_B: Array,
    half_tau0: float,
    n_pade: int,
    Phi: Array,
    Gamma: Array,
    C_r: Array,
    D_r: Array,
    D_u: Array,
    neg_D_y_inv: Array,
    z: Array,
    r: Array,
    ring: Array,
    sums: Array,
    hist: Array,
    ints: Ints,
    decision: Array,
    max_gap_samples: int,
    window_from_detection: bool,
    recompute_every: int,
    threshold: float,
    arming_s: float,
) -> tuple[int, float, bool, bool, float]:
    """One NAV sample through the gate, the generator (14), the window and the decision (32) (module doc).

    ``read_code`` is the verdict of reading the sample: ``VALID`` when it was read, else the code of the
    rejection (the sample's numbers are then not read). The next eight arguments are :meth:`SampleGate.read`'s.
    Then what :class:`Fdi` builds once
    (``Fdi.parts``): the parts' arrays, advanced in place — ``gate_last`` (1,) the gate's last admitted
    time, ``body_to_lvlh`` (3, 3) receives R(Q_tgt, Q_chs), ``u_last`` (3,) the last LVLH force, N,
    Φ … ``neg_D_y_inv`` and ``z``, ``r`` (3,) the generator's (:mod:`~msr_fdi_node.residual_generator`),
    ``ring`` … ``ints`` the window's (:class:`~msr_fdi_node.isolation.SlidingWindow`), ``decision`` (2,)
    the decision's — and the design's constants; last the settings a caller may change between samples.

    Returns
    -------
    (validity code, ‖r(k)‖₂ (NaN if rejected), armed, detected, detection time (NaN if none))
    """
    code = read_code
    if code == _VALID:
        code = sample_validity(
            t_s,
            nav_t_s,
            lidar_m,
            q_chaser,
            q_target,
            command,
            open_rates,
            command_t_s,
            gate_last[0],
            ts_s,
            body_to_lvlh,
        )
    if code != _VALID:
        armed = is_armed(t_s, decision[T_START], arming_s)
        return code, math.nan, armed, not np.isnan(decision[DETECTION_TIME]), decision[DETECTION_TIME]
    t_prev = gate_last[0]
    gate_last[0] = t_s
    u = np.dot(body_to_lvlh, np.dot(thruster_matrix, open_rates))  # LVLH force, N
    y = -lidar_m  # y = -y_m (eq. 31)
    if np.isnan(t_prev):
        _initialise(t_s, u, y, init_left, init_B, half_tau0, n_pade, z, ring, sums, hist, ints, decision)
    else:
        dt = t_s - t_prev
        missing = int(np.rint(dt / ts_s)) - 1 if dt > 1.5 * ts_s else 0
        if missing > 0:
            code = _MISSING_PREVIOUS
            if missing > max_gap_samples:
                _initialise(t_s, u, y, init_left, init_B, half_tau0, n_pade, z, ring, sums, hist, ints, decision)
            else:
                for _ in range(missing):
                    residual_predict(Phi, Gamma, C_r, D_r, D_u, neg_D_y_inv, z, u_last, r)
    residual_step(Phi, Gamma, C_r, D_r, z, u, y, r)
    norm = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    window_push(ring, sums, hist, ints, r, open_rates, recompute_every)
    u_last[:] = u
    if decide(decision, t_s, norm, threshold, arming_s) and window_from_detection:
        window_clear(ring, sums, hist, ints)
        window_push(ring, sums, hist, ints, r, open_rates, recompute_every)
    detected = not np.isnan(decision[DETECTION_TIME])
    return code, norm, is_armed(t_s, decision[T_START], arming_s), detected, decision[DETECTION_TIME]


@njit
def fdi_sample(
    read_code: int,
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    command: int,
    open_rates: Array,
    command_t_s: float,
    parts: tuple,
    settings: tuple,
    rule: tuple,
    isolating: tuple,
    residual: Array,
) -> tuple[int, float, bool, bool, float, int, int, int, bool, float]:
    """One NAV sample's whole processing (module doc): :func:`fdi_step`, then the rule and the confirmation (34).

    Parameters
    ----------
    read_code, t_s ... command_t_s
        :func:`fdi_step`'s first nine.
    parts : tuple
        ``Fdi.parts``, :func:`fdi_step`'s arguments after the sample's (advanced in place).
    settings : tuple
        (max_gap_samples, window_from_detection, recompute_every, J_T m, arming_s s, N_c): those a caller may
        change between samples (``Fdi.settings_now``).
    rule : tuple
        The rule's ``arguments`` (:func:`~msr_fdi_node.isolation.rule_isolate`).
    isolating : tuple
        (confirmation state (2,), ``Fdi.isolation`` (2 + n_r,), isolation time (1,) s, ``Fdi.correlations``
        (n_thr,)): the latched isolation, advanced in place.
    residual : (3,) ndarray
        Output: r(k), m, NaN if the sample was rejected.

    Returns
    -------
    (validity code, ‖r(k)‖₂ (NaN if rejected), armed, detected, detection time s (NaN if none), detected_by,
    candidate σ(k), isolated thruster, confirmed, isolation time s (NaN if none)): the status's scalars; its σ_j and
    correlations are ``isolating``'s arrays.
    """
    max_gap_samples, window_from_detection, recompute_every, threshold, arming_s, n_c = settings
    confirmation, isolation, isolation_time, scores = isolating
    body_to_lvlh, r = parts[3], parts[16]  # of Fdi.parts: R (3, 3) and r(k) (3,), which fdi_step writes
    sums, hist, ints = parts[18], parts[19], parts[20]  # the window's
    code, norm, armed, detected, detection_time_s = fdi_step(
        read_code,
        t_s,
        nav_t_s,
        lidar_m,
        q_chaser,
        q_target,
        command,
        open_rates,
        command_t_s,
        *parts,
        max_gap_samples,
        window_from_detection,
        recompute_every,
        threshold,
        arming_s,
    )
    if code == _VALID or code == _MISSING_PREVIOUS:
        residual[:] = r
        if detected:
            candidate = rule_isolate(*rule, sums, hist, ints, r.shape[0], body_to_lvlh, isolation[SIGMA:], scores)
            isolation[CANDIDATE] = candidate
            if confirm(confirmation, n_c, candidate) and isolation[ISOLATED] == 0:  # eq. (34)
                isolation[ISOLATED] = candidate
                isolation_time[0] = t_s
    else:
        residual[:] = math.nan
    isolated = isolation[ISOLATED]
    detected_by = DETECTED_BY_THRESHOLD if detected else 0
    return (
        code,
        norm,
        armed,
        detected,
        detection_time_s,
        detected_by,
        isolation[CANDIDATE],
        isolated,
        isolated != 0,
        isolation_time[0],
    )


@njit
def fdi_replay(
    measurement_t_s: Array,
    nav_t_s: Array,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    nav_valid: Flags,
    command_t_s: Array,
    open_rates: Array,
    matched: Ints,
    parts: tuple,
    settings: tuple,
    rule: tuple,
    isolating: tuple,
    columns: tuple,
) -> None:
    """:func:`fdi_sample` on NAV sample k of the columns and the command ``matched[k]``, k = 0..P-1, in order.

    The NAV columns are :class:`~msr_common.columns.NavColumns`' (K rows); ``command_t_s`` (J,) and ``open_rates``
    (J, n_thr) the commands'; ``matched`` (P,) the command of each of the first P NAV samples, -1 for none
    (:func:`~msr_fdi_node.gate.match_stamps`). ``parts`` ... ``isolating`` as :func:`fdi_sample`. ``columns``
    receives row k of each status: (residual (P, 3), residual_norm, armed, detected, detection_time_s,
    detected_by, candidate, isolated_thruster, confirmed, isolation_time_s, validity (P,), sigma (P, 3),
    correlations (P, n_thr)).
    """
    (
        residual,
        residual_norm,
        armed,
        detected,
        detection_time_s,
        detected_by,
        candidate,
        isolated,
        confirmed,
        isolation_time_s,
        validity,
        sigma,
        correlations,
    ) = columns
    isolation, scores = isolating[1], isolating[3]
    no_rates = np.zeros(open_rates.shape[1])
    for k in range(matched.shape[0]):
        j = matched[k]
        given = j >= 0
        status = fdi_sample(
            nav_validity(nav_valid[k]),
            measurement_t_s[k],
            nav_t_s[k],
            lidar_m[k],
            q_chaser[k],
            q_target[k],
            COMMAND_READ if given else NO_COMMAND_GIVEN,
            open_rates[j] if given else no_rates,
            command_t_s[j] if given else 0.0,
            parts,
            settings,
            rule,
            isolating,
            residual[k],
        )
        validity[k], residual_norm[k], armed[k], detected[k], detection_time_s[k] = status[:5]
        detected_by[k], candidate[k], isolated[k], confirmed[k], isolation_time_s[k] = status[5:]
        sigma[k] = isolation[SIGMA:]
        correlations[k] = scores


class Fdi:
    """Thruster FDI of Fonod et al., fed one NAV sample and its matched command per call.

    Parameters
    ----------
    settings : FdiSettings
        Uses threshold_m, window_samples, confirmation_samples, combination, single_residual,
        min_rate and isolation (the design fields are the ``design``'s business).
    design : Design
        The residual generator (see :func:`fdi_from_scenario` for the scenario's own).
    threshold_m : float, optional
        Overrides ``settings.threshold_m``.
    arming_s : float, optional
        Start-up time before the decision test is active; default six time constants of the
        slowest observer eigenvalue.
    max_gap_samples : int
        Longest gap propagated open loop; longer gaps re-initialise.
    window_from_detection : bool
        Clear the isolation window at the declaration (see module doc).
    recompute_every : int
        Exact recomputation period of the sliding sums.
    """

    def __init__(
        self,
        settings: FdiSettings,
        design: Design,
        threshold_m: float | None = None,
        arming_s: float | None = None,
        max_gap_samples: int = 50,
        window_from_detection: bool = False,
        recompute_every: int = 1000,
    ) -> None:
        self.settings = settings
        self.design = design
        self.ts = float(design.ts_s)
        slowest = float(np.min(np.abs(np.real(design.report.achieved))))
        self.decision = Decision(
            settings.threshold_m if threshold_m is None else threshold_m,
            6.0 / slowest if arming_s is None else arming_s,
        )
        self.max_gap_samples = int(max_gap_samples)
        self.window_from_detection = bool(window_from_detection)
        self.M_bar = np.ascontiguousarray(design.thruster_matrix)
        self.n_thr = self.M_bar.shape[1]
        self.gate = SampleGate(self.ts, self.n_thr)
        self.generator = ResidualGenerator(*design.disc)
        self.window = SlidingWindow(settings.window_samples, 3, self.n_thr, recompute_every)
        self.rule = isolation_rule(settings, design)
        self.confirmation = ConfirmationWindow(settings.confirmation_samples)
        Ac, Br, _, _ = design.cont
        self._init_left = np.eye(Ac.shape[0]) - 0.5 * self.ts * Ac  # z = (I - Ts/2 A) x - Ts/2 B w (Tustin state)
        self._init_B = 0.5 * self.ts * Br
        self._n_pade = design.A_model.shape[0] - 6
        self._half_tau0 = 0.5 * design.report.tau0_s
        self._R = np.zeros((3, 3))
        self.u_last = np.zeros(3)
        gen, win = self.generator, self.window
        self.parts = (
            self.gate.state,
            self.ts,
            self.M_bar,
            self._R,
            self.u_last,
            self._init_left,
            self._init_B,
            self._half_tau0,
            self._n_pade,
            gen.Phi,
            gen.Gamma,
            gen.C_r,
            gen.D_r,
            gen.D_u,
            gen.neg_D_y_inv,
            gen.z,
            gen.r,
            win.ring,
            win.sums,
            win.hist,
            win.ints,
            self.decision.state,
        )
        """The arguments of :func:`fdi_step` after the sample's: the parts' arrays (advanced in place, never
        replaced) and the design's constants, gathered once."""
        self.isolation = np.zeros(SIGMA + 3, dtype=np.int64)
        """(5,) the latched isolation: :data:`ISOLATED`, :data:`CANDIDATE` and σ_1..σ_3 from :data:`SIGMA`."""
        self._isolation_time = np.full(1, math.nan)
        self.correlations = np.zeros(self.n_thr)
        """(n_thr,) the rule's last scores (``FdiSample.correlations``), written in place."""
        self._isolating = (self.confirmation.state, self.isolation, self._isolation_time, self.correlations)
        self._unread = (math.nan, np.zeros(3), np.zeros(4), np.zeros(4), NO_COMMAND_GIVEN, np.zeros(self.n_thr), 0.0)
        """What :func:`fdi_sample` is given after a rejected read's time: numbers it does not read."""
        self.reset()

    @property
    def threshold(self) -> float:
        """J_T, m."""
        return self.decision.threshold

    def describe(self) -> list[str]:
        """The design report (:class:`~msr_fdi_node.design.Design`), then J_T: what the FDI node logs."""
        return [*self.design.report.text().splitlines(), f"threshold J_T = {self.threshold:.6g} m"]

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything (as constructed)."""
        self.gate.reset()
        self.generator.reset()
        self.window.clear()
        self.decision.reset()
        self.confirmation.reset()
        self.u_last[:] = 0.0
        self.isolation[:] = 0
        self._isolation_time[0] = math.nan
        self.correlations[:] = 0.0

    @property
    def isolated(self) -> int:
        """The confirmed thruster (34), latched at the first confirmation; 0 none."""
        return int(self.isolation[ISOLATED])

    @property
    def isolation_time_s(self) -> float:
        """t_m of the confirmation, s; NaN if none."""
        return float(self._isolation_time[0])

    @property
    def sigma(self) -> tuple[int, int, int]:
        """σ_j(k) of (33) at the last isolating sample; zeros before the declaration."""
        s = self.isolation[SIGMA:]
        return int(s[0]), int(s[1]), int(s[2])

    @property
    def candidate(self) -> int:
        """σ(k) at the last isolating sample, before confirmation; 0 none."""
        return int(self.isolation[CANDIDATE])

    def settings_now(self) -> tuple[int, bool, int, float, float, int]:
        """:func:`fdi_sample`'s ``settings``: the options as they are now (a caller may change them between samples)."""
        d = self.decision
        return (
            int(self.max_gap_samples),
            bool(self.window_from_detection),
            int(self.window.recompute_every),
            float(d.threshold),
            float(d.arming_s),
            int(self.confirmation.n_c),
        )

    # ---------------------------------------------------------------- step
    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command matched to its measurement time (see module doc)."""
        read = self.gate.read(nav, command)
        if type(read) is Rejected:
            read_code, read = int(read.validity), (read.t_s, *self._unread)
        else:
            read_code = _VALID
        residual = np.empty(3)
        code, norm, armed, detected, detection_time_s, detected_by, candidate, isolated, confirmed, isolation_time_s = (
            fdi_sample(
                read_code, *read, self.parts, self.settings_now(), self.rule.arguments, self._isolating, residual
            )
        )
        return FdiSample.fast(
            t_s=read[0],
            residual=residual,
            residual_norm=norm,
            threshold=self.decision.threshold,
            detected=detected,
            sigma=self.sigma,
            isolated_thruster=isolated,
            confirmed=confirmed,
            correlations=self.correlations.copy(),
            validity=code,
            candidate=candidate,
            armed=armed,
            detection_time_s=detection_time_s,
            isolation_time_s=isolation_time_s,
            detected_by=detected_by,
        )

    def replay(self, navs: NavColumns, commands: CommandColumns, matched: Ints) -> FdiTrace:
        """:meth:`step` on NAV sample k with command ``matched[k]`` (-1: none), k = 0..P-1, in one compiled loop.

        The statuses and the state after are :meth:`step`'s, bit for bit (:func:`fdi_replay`); the trace's
        ``t_s`` are the NAV samples' publication instants.

        Parameters
        ----------
        navs : NavColumns
            K ≥ P NAV samples in arrival order.
        commands : CommandColumns
            The commands ``matched`` indexes, with this scheme's n_thr open rates each.
        matched : (P,) int64 ndarray
            The command of each of the first P NAV samples, -1 for none (:func:`~msr_fdi_node.gate.match_stamps`).

        Raises
        ------
        ValueError : if the columns are not shaped as the records :meth:`step` reads, or P > K.
        IndexError : if ``matched`` names a command that is not there.
        """
        p, k_nav = matched.shape[0], len(navs)
        if p > k_nav:
            raise ValueError(f"Fdi.replay: {p} pairs for {k_nav} NAV samples")
        shapes = (navs.lidar_position_m.shape, navs.q_chaser.shape, navs.q_target.shape, commands.open_rates.shape)
        if shapes != ((k_nav, 3), (k_nav, 4), (k_nav, 4), (len(commands), self.n_thr)):
            raise ValueError(
                f"Fdi.replay: NAV columns (y_m, Q_chs, Q_tgt) and open rates have shapes {shapes}, expected "
                f"(K, 3), (K, 4), (K, 4) and (J, {self.n_thr})"
            )
        if p and not -1 <= int(matched.min()) <= int(matched.max()) < len(commands):
            raise IndexError(f"Fdi.replay: a pair names a command outside -1..{len(commands) - 1}")
        columns = (
            np.empty((p, 3)),
            np.empty(p),
            np.empty(p, dtype=np.bool_),
            np.empty(p, dtype=np.bool_),
            np.empty(p),
            np.empty(p, dtype=np.int64),
            np.empty(p, dtype=np.int64),
            np.empty(p, dtype=np.int64),
            np.empty(p, dtype=np.bool_),
            np.empty(p),
            np.empty(p, dtype=np.int64),
            np.empty((p, 3), dtype=np.int64),
            np.empty((p, self.n_thr)),
        )
        fdi_replay(
            *(_floats(c) for c in (navs.measurement_t_s, navs.t_s, navs.lidar_position_m, navs.q_chaser)),
            _floats(navs.q_target),
            np.ascontiguousarray(navs.valid, dtype=np.bool_),
            _floats(commands.t_s),
            _floats(commands.open_rates),
            np.ascontiguousarray(matched, dtype=np.int64),
            self.parts,
            self.settings_now(),
            self.rule.arguments,
            self._isolating,
            columns,
        )
        residual, norm, armed, detected, detection_time_s, detected_by = columns[:6]
        candidate, isolated, confirmed, isolation_time_s, validity, sigma, correlations = columns[6:]
        no_statistic = np.full(p, math.nan)
        return FdiTrace(
            t_s=navs.t_s[:p].copy(),
            residual=residual,
            residual_norm=norm,
            threshold=np.full(p, self.decision.threshold),
            armed=armed,
            detected=detected,
            sigma=sigma,
            candidate=candidate,
            isolated_thruster=isolated,
            confirmed=confirmed,
            correlations=correlations,
            validity=validity,
            statistic=no_statistic,
            statistic_threshold=no_statistic.copy(),
            detected_by=detected_by,
            fault_kind=np.zeros(p, dtype=np.int64),
            magnitude=no_statistic.copy(),
            onset_estimate_s=no_statistic.copy(),
            excess_scores=np.zeros((p, self.n_thr)),
            deficit_scores=np.zeros((p, self.n_thr)),
            measurement_t_s=navs.measurement_t_s[:p].copy(),
            detection_time_s=detection_time_s,
            isolation_time_s=isolation_time_s,
        )


def _floats(a: Array) -> Array:
    """``a`` as a C-contiguous float64 array (itself when it is one): the layout the compiled loop is built for."""
    return np.ascontiguousarray(a, dtype=np.float64)


def fdi_from_scenario(scenario: Scenario, design: Design | None = None, threshold_m: float | None = None) -> Fdi:
    """The scenario's FDI: its ``fdi`` settings and its design (cached), or the given ``design``.

    ``threshold_m`` overrides ``scenario.fdi.threshold_m``.
    """
    chosen = cached_design(design_inputs(scenario)) if design is None else design
    return Fdi(scenario.fdi, chosen, threshold_m=threshold_m)
