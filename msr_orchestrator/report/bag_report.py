"""The report of one recorded run: figures in the manner of the paper's Fig. 3 and a markdown summary.

Every number and curve comes from the bag's messages (read with :mod:`msr_orchestrator.bag.reader`);
the detection and isolation figures are those of :func:`msr_fdi_node.evaluation.evaluate` on the
recorded FDI statuses and the recorded fault truth, the function ``msr-run`` writes ``result.json``
with, so the two agree (and the report says whether they do). ``scenario.yaml`` beside the bag, when
there is one, adds the scenario's name, seed and FDI settings (the confirmation window N_c). A dispersed
run's drawn errors come from the bag's ``custom_data`` (``msr.dispersions``, written by the recorder), or
from ``scenario.yaml`` for a bag that lacks them (one its recorder did not close), and get a table of their own.

Beside the paper's test, what the run's FDI scheme computes (its sequential statistic against its
threshold, which test declared, its estimated fault kind, magnitude and onset, its per-thruster scores)
has a figure of its own, ``scheme.png``, and rows of the summary, with the estimate set against the
recorded fault truth; a paper-only scheme, which computes none of it, gets one row saying so.

A closed-loop run (``recovery.policy`` other than ``none``) records the recovery's decisions
(``/msr/fdir/command``) and the latch valves and branch as flown (``/msr/thrusters/valves``): the
trajectory marks the recovery's actions on the path, the thruster figure shows which branch fires and
when valves closed, and the summary has a *Recovery* section, ``result.json``'s ``recovery``
(:func:`msr_orchestrator.outcomes.recovery_outcome` on the recorded decisions and truth). With the
scenario, the trajectory also draws the mission's approach corridor, capture box and keep-out sphere.
An open-loop bag, or one recorded before the recovery existed, has none of those topics and is
reported as before.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray
from pydantic import ValidationError

from msr_common import rotations, topics, wire
from msr_common.dispersions import AXES, drawn_dispersions
from msr_common.samples import (
    ACTION_CAM,
    ACTION_CLOSE_VALVE,
    ACTION_NONE,
    ACTION_SWITCH_BRANCH,
    BRANCH_B,
    FdirDecision,
    FdiTrace,
)
from msr_common.scenario import DrawnDispersions, Fault, FaultType, Scenario, ScenarioError, load_scenario
from msr_fdi_node.evaluation import FdiResult, evaluate, max_active_norm, max_active_statistic
from msr_gnc_node.guidance import ApproachGuidance
from msr_orchestrator.bag.reader import BagError, PartialBagWarning, custom_data, messages
from msr_orchestrator.outcomes import ACTION_NAMES, recovery_outcome
from msr_orchestrator.report import ReportError
from msr_orchestrator.report.figures import (
    CONFIRMATION_COLOR,
    ONSET_COLOR,
    THRESHOLD_COLOR,
    mark_onset,
    new_figure,
    save,
    styled,
)
from msr_orchestrator.report.scheme_outputs import (
    comparison_text,
    detected_by_name,
    magnitude_symbol,
    true_magnitude,
)

Array = NDArray[np.float64]

REPORT_TOPICS = [
    topics.TRUTH_RELATIVE,
    topics.FAULT_TRUTH,
    topics.DELIVERED,
    topics.NAV_SOLUTION,
    topics.THRUSTER_COMMAND,
    topics.WRENCH_COMMAND,
    topics.FDI_STATUS,
    topics.FDIR_COMMAND,
    topics.VALVE_STATE,
]


@dataclass
class BagData:
    """What the report reads from a bag; times are log times (sim time), s; K_* samples per topic."""

    bag: Path
    messages: int
    damage: str | None
    """What :mod:`msr_orchestrator.bag.reader` found wrong with a damaged bag it read in part, None if whole."""
    fault: Fault | None
    """The recorded fault truth (``/msr/fault/truth``), None for a fault-free run."""
    truth_t: Array
    position_m: Array
    """(K_truth, 3) chaser relative to the target, LVLH."""
    fdi: FdiTrace
    """The recorded FDI statuses (K_fdi), at their stamps."""
    command_t: Array
    open_rates: Array
    """(K_cmd, 8) commanded open rates u_thr,i in [0, 1]."""
    delivered_t: Array
    delivered: Array
    """(K_del, n_physical) mean thrust fraction each thruster delivered over the period ending at ``delivered_t``:
    branch A's thrusters 1..8, then branch B's 9..16 when the chaser carries it."""
    wrench_t: Array
    force_n: Array
    """(K_wrench, 3) force asked by the controller, body frame, N."""
    torque_nm: Array
    nav_t: Array
    """(K_nav_valid,) measurement instants of the valid NAV samples, s."""
    nav_position_error_m: Array
    """(K_nav_valid, 3) NAV position (-y_m) minus the truth at the measurement instant, LVLH, m."""
    nav_attitude_error_deg: Array
    """(K_nav_valid, 3) NAV attitude (conj(Q_tgt) ⊗ Q_chs) against the truth, small-angle vector, body, deg."""
    dispersions: DrawnDispersions | None = None
    """The errors flown, from the bag's ``msr.dispersions``; None for an undispersed run or a bag without them."""
    decisions: list[FdirDecision] = field(default_factory=list)
    """The recovery's decisions (``/msr/fdir/command``), one per FDI status at its stamp; empty open loop."""
    valve_t: Array = field(default_factory=lambda: np.zeros(0))
    valve_open: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=np.bool_))
    """(K_valve, n_valves) whether each latch valve lets propellant through at ``valve_t`` (the world's truth)."""
    valve_branch: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """(K_valve,) the branch the thruster channels drive over the period from ``valve_t`` (0: A, 1: B)."""

    @property
    def closed_loop(self) -> bool:
        """Whether the bag records a recovery acting on the FDI (its decisions)."""
        return bool(self.decisions)


def _fault(msg: Any, bag: Path) -> Fault | None:
    """The scenario fault a ``FaultTruth`` message describes (thruster 0: none)."""
    try:
        return wire.fault(msg)
    except ValueError:
        raise ReportError(f"{bag}: {topics.FAULT_TRUTH} has an unknown fault_type {msg.fault_type}") from None


def recorded_dispersions(bag: Path) -> DrawnDispersions | None:
    """The drawn errors the bag's ``custom_data`` records (``msr.dispersions``), None when it records none.

    Raises :class:`BagError` when they are there but do not read back as drawn errors."""
    text = custom_data(bag).get("msr.dispersions")
    if text is None:
        return None
    try:
        return DrawnDispersions.model_validate(yaml.safe_load(text))
    except (yaml.YAMLError, ValidationError) as err:
        raise BagError(f"{bag}: its custom_data msr.dispersions are no drawn errors ({err})") from None


def read_bag(bag: Path) -> BagData:
    """Read the report's topics from ``bag`` (a bag folder or its ``.mcap``).

    Raises
    ------
    BagError : the bag cannot be read (the message names the file).
    ReportError : the bag lacks the truth or the FDI status, which every report needs.

    A damaged bag is reported on from what it still holds; ``damage`` says what is missing.
    """
    rows: dict[str, list[tuple[int, Any]]] = {name: [] for name in REPORT_TOPICS}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PartialBagWarning)
        for topic, t_ns, msg in messages(bag, REPORT_TOPICS):
            rows[topic].append((t_ns, msg))
    damage = [str(w.message) for w in caught if issubclass(w.category, PartialBagWarning)]
    try:
        drawn = recorded_dispersions(bag)
    except BagError as err:  # the messages are still worth their report
        drawn = None
        damage.append(str(err))
    for needed in (topics.TRUTH_RELATIVE, topics.FDI_STATUS):
        if not rows[needed]:
            raise ReportError(f"{bag}: no {needed} message recorded (a run without the FDI cannot be reported on)")
    truth = rows[topics.TRUTH_RELATIVE]
    truth_ns = np.array([t for t, _ in truth], dtype=np.int64)
    position = np.array([wire.vec3(m.pose.pose.position) for _, m in truth])
    q_truth = np.array([wire.quat(m.pose.pose.orientation) for _, m in truth])
    fault_rows = rows[topics.FAULT_TRUTH]
    fault = _fault(fault_rows[-1][1], bag) if fault_rows else None
    by_truth = {int(t): i for i, t in enumerate(truth_ns)}
    nav_t, nav_dp, nav_dq = [], [], []
    for _, m in rows[topics.NAV_SOLUTION]:
        i = by_truth.get(wire.stamp_ns(m.measurement_stamp))
        if not m.valid or i is None:
            continue
        nav = wire.nav_sample(m)
        nav_t.append(wire.to_s(int(truth_ns[i])))
        nav_dp.append(-nav.lidar_position_m - position[i])
        nav_dq.append(np.degrees(rotations.error_vector(q_truth[i], rotations.relative(nav.q_target, nav.q_chaser))))
    cmd = rows[topics.THRUSTER_COMMAND]
    dlv = rows[topics.DELIVERED]
    wr = rows[topics.WRENCH_COMMAND]

    def times(items: list[tuple[int, Any]]) -> Array:
        return np.array([t for t, _ in items], dtype=float) / wire.NS

    def stack(items: list[Any], width: int) -> Array:
        return np.array(items, dtype=float).reshape(-1, width)

    # 8 thrusters, or 16 with branch B: every message of a run has the same length
    n_physical = len(dlv[0][1].data) if dlv else 8
    valves = rows[topics.VALVE_STATE]

    return BagData(
        bag=bag,
        messages=sum(len(v) for v in rows.values()),
        damage="; ".join(damage) or None,
        fault=fault,
        truth_t=truth_ns / wire.NS,
        position_m=position,
        fdi=wire.fdi_trace([m for _, m in rows[topics.FDI_STATUS]]),
        command_t=times(cmd),
        open_rates=stack([list(m.open_rates) for _, m in cmd], 8),
        delivered_t=times(dlv),
        delivered=stack([list(m.data) for _, m in dlv], n_physical),
        wrench_t=times(wr),
        force_n=stack([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, m in wr], 3),
        torque_nm=stack([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in wr], 3),
        nav_t=np.array(nav_t, dtype=float),
        nav_position_error_m=stack(nav_dp, 3),
        nav_attitude_error_deg=stack(nav_dq, 3),
        dispersions=drawn,
        decisions=[wire.fdir_decision(m) for _, m in rows[topics.FDIR_COMMAND]],
        valve_t=times(valves),
        valve_open=np.array([list(m.open) for _, m in valves], dtype=np.bool_) if valves else np.zeros((0, 0), bool),
        valve_branch=np.array([m.branch for _, m in valves], dtype=np.int64),
    )


def fdi_result(data: BagData) -> FdiResult:
    """The ``fdi`` result of the run (``result.json``'s ``fdi``) from the recorded statuses and fault truth."""
    return evaluate(data.fdi, data.fault)


@dataclass(frozen=True)
class Events:
    """Instants of the run's FDI events, s (sim time), None when they did not happen."""

    onset_s: float | None
    end_s: float | None
    detection_s: float | None
    """First status with ``detected`` (a false alarm included)."""
    window: tuple[float, float] | None
    """The N_c samples that confirmed it (eq. 34), when N_c is known."""
    zoom: tuple[float, float]
    """The span of the detail panels: around the onset and the FDI events, or the whole run."""


def events(data: BagData, confirmation_samples: int | None) -> Events:
    t = data.fdi.t_s
    onset = end = None
    if data.fault is not None:
        onset, end = data.fault.onset_s, data.fault.end_s
    detected, isolated = data.fdi.detected, data.fdi.isolated_thruster
    detection = float(t[np.argmax(detected)]) if detected.any() else None
    i_conf = int(np.argmax(isolated != 0)) if isolated.any() else None
    confirmation = None if i_conf is None else float(t[i_conf])
    window = None
    if i_conf is not None and confirmation_samples is not None:
        window = (float(t[max(i_conf - confirmation_samples + 1, 0)]), float(t[i_conf]))
    anchor = onset if onset is not None else detection
    if anchor is None:
        zoom = (float(t[0]), float(t[-1]))
    else:
        last = max([anchor + 10.0] + [x + 5.0 for x in (detection, confirmation) if x is not None])
        zoom = (max(anchor - 5.0, float(t[0])), min(last, float(t[-1])))
    return Events(onset, end, detection, window, zoom)


def _in(t: Array, span: tuple[float, float]) -> NDArray[np.bool_]:
    return (t >= span[0] - 1e-9) & (t <= span[1] + 1e-9)


def _shade_window(ax: Axes, ev: Events, label: bool = False) -> None:
    if ev.window is not None:
        ax.axvspan(
            *ev.window, color=CONFIRMATION_COLOR, alpha=0.25, lw=0, label="confirmation window" if label else None
        )


def fdi_figure(data: BagData, ev: Events, scenario: Scenario | None, path: Path) -> Path:
    """‖r(k)‖ with J_T over the run and around the onset, the decision signal, σ_j(k) and the isolation scores."""
    fig = new_figure(11.0)
    axes = fig.subplots(5, 1, height_ratios=[1.1, 1.3, 0.55, 1.1, 1.1])
    trace = data.fdi
    t, norm, j_t = trace.t_s, trace.residual_norm, trace.threshold
    faulty = None if data.fault is None else data.fault.thruster

    j_last = float(j_t[-1])
    has_j_t = math.isfinite(j_last) and j_last > 0  # a GLR-only scheme has no threshold test (32): J_T is NaN
    ax = axes[0]
    ok = np.isfinite(norm) & (norm > 0)
    ax.semilogy(t[ok], norm[ok], lw=0.7, color="tab:blue", label="‖r(k)‖")
    if has_j_t:
        ax.plot(t, j_t, color=THRESHOLD_COLOR, ls="--", lw=1.0, label="J_T")
    if not trace.armed.all():
        ax.axvspan(float(t[0]), float(t[np.argmax(trace.armed)]) if trace.armed.any() else float(t[-1]), color="0.85")
        ax.text(float(t[0]) + 2.0, float(np.nanmax(norm[ok])) if ok.any() else 1.0, "not armed", va="top", fontsize=8)
    mark_onset(ax, ev.onset_s, ev.end_s, label=True)
    if ev.zoom != (float(t[0]), float(t[-1])):
        ax.axvspan(*ev.zoom, fill=False, ec="0.4", ls=":", lw=1.0, label="detail below")
    if has_j_t:
        ax.set_ylim(bottom=1e-2 * j_last)
    ax.set_ylabel("‖r(k)‖ (m)")
    ax.set_title("(a) residual norm over the run, log scale" + ("" if has_j_t else " (this scheme has no J_T)"))
    ax.legend(loc="lower right", ncol=4)

    zoom = _in(t, ev.zoom)
    tz = t[zoom]
    ax = axes[1]
    ax.plot(tz, norm[zoom], lw=1.2, color="tab:blue", marker=".", ms=3, label="‖r(k)‖")
    if has_j_t:
        ax.plot(tz, j_t[zoom], color=THRESHOLD_COLOR, ls="--", lw=1.0, label=f"J_T = {j_last:.4g} m")
        ax.set_ylim(0.0, 4.0 * j_last)
        ax.set_title("(b) residual norm and threshold (32), up to 4 J_T")
    else:
        ax.set_title("(b) residual norm (this scheme has no threshold test (32))")
    ax.set_ylabel("‖r(k)‖ (m)")

    ax = axes[2]
    ax.step(tz, trace.detected[zoom].astype(float), where="post", color="tab:purple", lw=1.5)
    ax.set_ylim(-0.15, 1.25)
    ax.set_yticks([0, 1], ["no", "yes"])
    ax.set_ylabel("detected")
    ax.set_title("(c) decision signal")

    ax = axes[3]
    ax.step(
        tz, trace.isolated_thruster[zoom], where="post", color="black", lw=5.0, alpha=0.3, label="confirmed thruster"
    )
    for j, dy in zip(range(3), (-0.15, 0.0, 0.15), strict=True):
        ax.step(tz, trace.sigma[zoom, j] + dy, where="post", lw=1.3, label=f"σ_{j + 1}(k)")
    if faulty is not None:
        ax.axhline(faulty, color=ONSET_COLOR, ls=":", lw=1.2, label=f"faulty thruster (truth) = {faulty}")
    ax.set_ylim(-0.5, 8.5)
    ax.set_yticks(range(9), ["none", *map(str, range(1, 9))])
    ax.set_ylabel("thruster")
    ax.set_title("(d) isolation criteria σ_j(k) (33) and the confirmed thruster (34)")
    ax.legend(loc="upper left", ncol=5)

    ax = axes[4]
    for i in range(8):
        thick = faulty == i + 1
        ax.plot(tz, trace.correlations[zoom, i], lw=2.0 if thick else 0.9, color=f"C{i}", label=f"T{i + 1}")
    ax.set_ylabel(
        "cosine" if scenario is not None and scenario.fdi.isolation == "direction" else "|(1/N) Σ r_j u_thr,i|"
    )
    rule = "" if scenario is None else f" ({scenario.fdi.isolation} rule)"
    ax.set_title(f"(e) isolation score of each thruster{rule}")
    ax.legend(loc="upper left", ncol=8)
    ax.set_xlabel("sim time t (s)")

    for k, ax in enumerate(axes[1:]):
        mark_onset(ax, ev.onset_s, ev.end_s, label=k == 0)
        _shade_window(ax, ev, label=k == 0)
        if ev.detection_s is not None:
            ax.axvline(ev.detection_s, color="tab:purple", ls=":", lw=1.0, label="declared" if k == 0 else None)
        ax.set_xlim(*ev.zoom)
    axes[1].legend(loc="center right", ncol=3)
    return save(fig, path)


def sequential_mask(trace: FdiTrace) -> NDArray[np.bool_]:
    """Statuses whose scheme reports a sequential statistic against a usable threshold h (finite, > 0)."""
    h = trace.statistic_threshold
    return np.isfinite(h) & (h > 0)


def has_scheme_outputs(trace: FdiTrace) -> bool:
    """Whether the statuses carry anything beyond the paper's test: a sequential statistic, an estimate, scores.

    A paper-only scheme leaves the statistic NaN, the kind 0 and the scores zero: its report has no
    scheme figure, since every panel of it would be empty.
    """
    return bool(
        (sequential_mask(trace) & np.isfinite(trace.statistic)).any()
        or (trace.fault_kind != 0).any()
        or np.any(trace.excess_scores)
        or np.any(trace.deficit_scores)
    )


def estimate_index(trace: FdiTrace) -> int | None:
    """The status whose estimate the report states, where :func:`evaluate` reads it: the first one at or
    after the first confirmation that states a kind (else that confirmation); else the last status
    carrying an estimate (a declaration not yet isolated); else None."""
    iso = trace.isolated_thruster
    if iso.any():
        first = int(np.argmax(iso != 0))
        stated = np.flatnonzero(trace.fault_kind[first:] != 0)
        return first + int(stated[0]) if stated.size else first
    carrying = np.flatnonzero(trace.fault_kind != 0)
    return int(carrying[-1]) if carrying.size else None


def _kind_ticks(ax: Axes) -> None:
    ax.set_ylim(-0.5, len(FaultType) + 0.5)
    ax.set_yticks(range(len(FaultType) + 1), ["none", *(k.value for k in FaultType)])


def scheme_figure(data: BagData, ev: Events, path: Path) -> Path:
    """What the scheme computes beside the paper's test: its sequential statistic against h (log scale), both
    tests over their thresholds, which test declared, the estimated kind, magnitude and onset against the
    truth, and the per-thruster excess and deficit scores."""
    trace = data.fdi
    t = trace.t_s
    fault = data.fault
    faulty = None if fault is None else fault.thruster
    seq = sequential_mask(trace)
    stat = np.where(seq, trace.statistic, np.nan)
    h = np.where(seq, trace.statistic_threshold, np.nan)
    h_last = float(h[seq][-1]) if seq.any() else math.nan
    fig = new_figure(14.0)
    grid = fig.subplot_mosaic(
        [
            ["run", "run"],
            ["both", "both"],
            ["by", "by"],
            ["kind", "kind"],
            ["mag", "onset"],
            ["scores", "scores"],
            ["bars", "bars"],
        ],
        height_ratios=[1.1, 1.2, 0.55, 0.8, 0.9, 1.1, 1.0],
    )
    zoom = _in(t, ev.zoom)
    tz = t[zoom]

    # LLRs span decades (near 0 fault-free, thousands once a fault acts): log scale, positive values only
    ax = grid["run"]
    ok = np.isfinite(stat) & (stat > 0)
    if ok.any():
        ax.semilogy(t[ok], stat[ok], lw=0.7, color="tab:orange", label="sequential statistic")
        ax.semilogy(t[seq], h[seq], color=THRESHOLD_COLOR, ls="--", lw=1.0, label=f"h = {h_last:.4g}")
        ax.set_ylim(bottom=1e-3 * h_last)
        ax.legend(loc="lower right", ncol=3)
    else:
        ax.text(0.5, 0.5, "this scheme has no sequential statistic", transform=ax.transAxes, ha="center", color="0.5")
    mark_onset(ax, ev.onset_s, ev.end_s, label=ok.any())
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_ylabel("statistic")
    ax.set_title("(a) the scheme's sequential statistic (GLR: largest log-likelihood ratio) and its threshold h")

    ax = grid["both"]
    ratio_r = trace.residual_norm / trace.threshold
    ratio_s = stat / h
    for ratio, color, label in ((ratio_r, "tab:blue", "‖r(k)‖ / J_T (32)"), (ratio_s, "tab:orange", "statistic / h")):
        keep = zoom & np.isfinite(ratio) & (ratio > 0)
        if keep.any():
            ax.semilogy(t[keep], ratio[keep], lw=1.2, marker=".", ms=3, color=color, label=label)
    ax.axhline(1.0, color=THRESHOLD_COLOR, ls="--", lw=1.0, label="threshold (declares at 1)")
    ax.set_ylabel("× its threshold")
    ax.set_title("(b) both tests over their thresholds, log scale")

    ax = grid["by"]
    ax.step(tz, trace.detected_by[zoom], where="post", color="tab:purple", lw=1.5)
    ax.set_ylim(-0.3, 2.4)
    ax.set_yticks([0, 1, 2], ["none", "threshold (32)", "sequential"])
    ax.set_ylabel("declared by")
    ax.set_title("(c) which test declared")

    ax = grid["kind"]
    ax.step(tz, trace.fault_kind[zoom], where="post", color="black", lw=1.5, label="estimated kind")
    if fault is not None:
        code = wire.FAULT_TYPE_CODES[fault.type]
        ax.axhline(code, color=ONSET_COLOR, ls=":", lw=1.2, label=f"injected kind = {fault.type.value}")
    _kind_ticks(ax)
    ax.set_ylabel("fault kind")
    ax.set_title("(d) estimated fault kind of eq. (30)")
    ax.legend(loc="upper left", ncol=2)

    ax = grid["mag"]
    m = trace.magnitude[zoom]
    if np.isfinite(m).any():
        ax.step(tz, m, where="post", color="black", lw=1.3, label="estimated c or ψ")
    if fault is not None:
        symbol = magnitude_symbol(fault.type)
        ax.axhline(true_magnitude(fault), color=ONSET_COLOR, ls=":", lw=1.2, label=f"injected {symbol}")
    ax.set_ylim(-0.05, 1.1)
    ax.set_ylabel("c or ψ")
    ax.set_title("(e) estimated magnitude")
    ax.legend(loc="lower right", fontsize=7.5)

    ax = grid["onset"]
    o = trace.onset_estimate_s[zoom]
    if np.isfinite(o).any():
        ax.step(tz, o, where="post", color="black", lw=1.3, label="estimated onset")
    if fault is not None:
        ax.axhline(fault.onset_s, color=ONSET_COLOR, ls=":", lw=1.2, label="injected onset")
    ax.set_ylabel("onset (s)")
    ax.set_title("(f) estimated onset")
    ax.legend(loc="lower right", fontsize=7.5)

    ax = grid["scores"]
    drawn = False
    for i in range(8):
        thick = faulty == i + 1
        for values, ls in ((trace.excess_scores[zoom, i], "-"), (trace.deficit_scores[zoom, i], "--")):
            keep = np.isfinite(values) & (values > 0)
            if keep.any():
                drawn = True
                ax.semilogy(tz[keep], values[keep], ls=ls, lw=2.0 if thick else 0.8, color=f"C{i}")
    if drawn:
        for i in range(8):  # one legend entry per thruster; the line style tells excess from deficit
            ax.plot([], [], color=f"C{i}", label=f"T{i + 1}")
        ax.plot([], [], color="0.3", ls="-", label="excess")
        ax.plot([], [], color="0.3", ls="--", label="deficit")
        if math.isfinite(h_last):
            ax.axhline(h_last, color=THRESHOLD_COLOR, ls=":", lw=1.0)
            ax.set_ylim(bottom=1e-3 * h_last)  # scores of hypotheses far from the data fall to 1e-16: not of interest
        ax.legend(loc="upper left", ncol=10, fontsize=7.5)
    else:
        ax.text(0.5, 0.5, "this scheme scores no hypothesis", transform=ax.transAxes, ha="center", color="0.5")
    ax.set_ylabel("score")
    ax.set_title("(g) per-thruster scores: excess thrust (stuck open, stuck at) and deficit (stuck closed, loss)")

    for key in ("both", "by", "kind", "mag", "onset", "scores"):
        ax = grid[key]
        mark_onset(ax, ev.onset_s, ev.end_s, label=key == "both")
        _shade_window(ax, ev, label=key == "both")
        if ev.detection_s is not None:
            ax.axvline(ev.detection_s, color="tab:purple", ls=":", lw=1.0, label="declared" if key == "both" else None)
        ax.set_xlim(*ev.zoom)
    grid["both"].legend(loc="upper left", ncol=3)
    grid["scores"].set_xlabel("sim time t (s)")

    ax = grid["bars"]
    k = estimate_index(trace)
    k = int(np.flatnonzero(zoom)[-1]) if k is None else k
    x = np.arange(1, 9)
    ax.bar(x - 0.2, trace.excess_scores[k], width=0.4, color="tab:red", label="excess")
    ax.bar(x + 0.2, trace.deficit_scores[k], width=0.4, color="tab:blue", label="deficit")
    if math.isfinite(h_last):
        ax.axhline(h_last, color=THRESHOLD_COLOR, ls="--", lw=1.0, label=f"h = {h_last:.4g}")
    ax.set_xticks(x, [f"T{i}" + (" (faulty)" if i == faulty else "") for i in x])
    ax.set_ylabel("score")
    ax.set_title(f"(h) scores at t = {t[k]:.1f} s (the estimate's instant, see report.md)")
    ax.legend(loc="upper right", ncol=3)
    return save(fig, path)


ACTION_STYLES = {
    ACTION_SWITCH_BRANCH: ("D", "tab:purple"),
    ACTION_CLOSE_VALVE: ("s", "tab:brown"),
    ACTION_CAM: ("^", "tab:red"),
}
"""Marker and colour of each recovery action on the figures."""


def recovery_actions(data: BagData) -> list[FdirDecision]:
    """The decisions that acted (switch_branch, close_valve, CAM), in time order."""
    return [d for d in data.decisions if d.action != ACTION_NONE]


def corridor_section(axis: Array, half_angle_deg: float, plane: tuple[int, int]) -> tuple[float, float] | None:
    """Where the corridor cone meets a coordinate plane through its apex (the target): the polar angles, rad, of
    the two generators bounding it in that plane, or None when the plane meets the cone at its apex only.

    ``axis`` (3,) is the cone's unit axis (LVLH), ``plane`` the indices (i, j) of the plane's two LVLH axes; the
    angles are measured from axis i towards axis j. A unit direction u of the plane is inside the cone when
    u · axis >= cos(half-angle); with a_p the axis's part in the plane, of norm ρ at polar angle φ0, that is
    ρ cos(φ - φ0) >= cos(half-angle): the section spans φ0 ± arccos(cos(half-angle) / ρ) (the half-angle
    itself when the axis lies in the plane, as on a V-bar approach).
    """
    a_i, a_j = float(axis[plane[0]]), float(axis[plane[1]])
    rho = math.hypot(a_i, a_j)
    cos_half = math.cos(math.radians(half_angle_deg))
    if rho <= cos_half:
        return None
    phi0, spread = math.atan2(a_j, a_i), math.acos(cos_half / rho)
    return phi0 - spread, phi0 + spread


def _draw_mission(ax: Axes, scenario: Scenario, plane: tuple[int, int], reach_m: float) -> None:
    """The corridor's section out to ``reach_m`` (shaded), the capture box and the keep-out sphere in one panel."""
    mission = scenario.mission
    guidance = ApproachGuidance.of(scenario.guidance, np.array(scenario.chaser.initial.position_lvlh_m))
    section = corridor_section(-guidance.axis, mission.corridor_half_angle_deg, plane)
    label = f"corridor, {mission.corridor_half_angle_deg:g} deg half-angle"
    if section is not None:
        phi = np.linspace(*section, 25)
        edge = np.column_stack([np.cos(phi), np.sin(phi)]) * reach_m
        ax.add_patch(Polygon(np.vstack([[0.0, 0.0], edge]), color="tab:green", alpha=0.12, lw=0, label=label))
        for k in (0, -1):
            ax.plot([0.0, edge[k, 0]], [0.0, edge[k, 1]], color="tab:green", lw=0.8, ls="--")
    # the box in the plane: its axial extent along the approach line's part in it, the lateral one across it
    along = np.array([guidance.axis[plane[0]], guidance.axis[plane[1]]])
    if np.linalg.norm(along) > 0:
        along /= np.linalg.norm(along)
        across = np.array([-along[1], along[0]])
        centre = np.array([guidance.capture_position[plane[0]], guidance.capture_position[plane[1]]])
        a, b = mission.capture_axial_tolerance_m * along, mission.capture_lateral_tolerance_m * across
        corners = [centre + a + b, centre + a - b, centre - a - b, centre - a + b]
        ax.add_patch(Polygon(corners, fill=False, ec="tab:green", lw=1.2, label="capture box"))
    if mission.keep_out_radius_m > 0:
        ax.add_patch(
            Circle((0.0, 0.0), mission.keep_out_radius_m, fill=False, ec="black", ls=":", lw=1.0, label="keep-out")
        )


def _truth_index(data: BagData, t_s: float) -> int:
    """The truth sample at the instant ``t_s`` (s) of a decision's stamp (the last one for a later instant)."""
    return min(int(np.searchsorted(data.truth_t, t_s - 1e-9)), data.truth_t.size - 1)


def _mark_actions(ax: Axes, data: BagData, axis: int | None, label: bool) -> None:
    """The recovery's actions: on the path at the truth of their stamp (axis: the panel's second LVLH axis),
    or as vertical lines at their time (axis None)."""
    for d in recovery_actions(data):
        marker, color = ACTION_STYLES[d.action]
        text = f"{ACTION_NAMES[d.action]} {d.t_s:.1f} s"
        if axis is None:
            ax.axvline(d.t_s, color=color, ls="-.", lw=1.0, label=text if label else None)
            continue
        i = _truth_index(data, d.t_s)
        x, y = data.position_m[i, 0], data.position_m[i, axis]
        ax.plot(x, y, marker, color=color, ms=8, mec="black", mew=0.6, label=text if label else None)
        ax.annotate(text, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=7.5, color=color)


def _plan_view(
    ax: Axes, data: BagData, scenario: Scenario | None, active: NDArray[np.bool_], axis: int, reach_m: float
) -> None:
    """One projection of the approach (x against LVLH ``axis``): mission geometry, path, and the recovery's actions."""
    p = data.position_m
    if scenario is not None:
        _draw_mission(ax, scenario, (0, axis), reach_m)
    ax.plot(p[:, 0], p[:, axis], color="tab:blue", lw=1.2, label="chaser (truth)")
    if active.any():
        ax.plot(p[active, 0], p[active, axis], color=ONSET_COLOR, lw=2.0, label="fault active")
    ax.plot(p[0, 0], p[0, axis], "o", color="tab:blue", ms=6, label="start")
    ax.plot(0.0, 0.0, "X", color="black", ms=8, label="target")
    if scenario is not None:
        capture = scenario.guidance.capture_position_lvlh_m
        ax.plot(capture[0], capture[axis], "*", color="tab:green", ms=11, label="capture point")
    _mark_actions(ax, data, axis, label=True)


def trajectory_figure(data: BagData, ev: Events, scenario: Scenario | None, path: Path) -> Path:
    """The approach in target LVLH: x-z and x-y views to scale with the mission's corridor, capture box and
    keep-out sphere (from the scenario; an inset shows them near the target) and the recovery's actions, and
    the range to the target against time."""
    fig = new_figure(7.5)
    grid = fig.subplot_mosaic([["xz", "xy"], ["range", "range"]], height_ratios=[1.2, 1.0])
    p, t = data.position_m, data.truth_t
    active = np.zeros(t.shape, dtype=bool) if ev.onset_s is None else (t >= ev.onset_s) & (t < ev.end_s)
    capture = None if scenario is None else scenario.guidance.capture_position_lvlh_m
    reach = 1.1 * float(np.linalg.norm(p, axis=1).max())
    for key, axis, name in (("xz", 2, "z, R-bar (m)"), ("xy", 1, "y, -H-bar (m)")):
        ax = grid[key]
        _plan_view(ax, data, scenario, active, axis, reach)
        ax.set_aspect("equal", adjustable="datalim")  # to scale: the corridor's angle and the sphere as they are
        ax.set_xlabel("x, V-bar (m)")
        ax.set_ylabel(name)
        if scenario is not None:
            # the capture box and the keep-out sphere are centimetres to a metre across: a detail near the target
            near = 1.3 * max(float(np.linalg.norm(capture)), scenario.mission.keep_out_radius_m) + 0.2
            centre = 0.5 * np.array([capture[0], capture[axis]])
            for d in recovery_actions(data):  # an action near the target too, up to a quarter of the whole view
                i = _truth_index(data, d.t_s)
                off = float(np.abs(np.array([p[i, 0], p[i, axis]]) - centre).max()) + 0.3
                near = max(near, min(off, 0.25 * reach))
            inset = ax.inset_axes((0.6, 0.56, 0.38, 0.36))
            _plan_view(inset, data, scenario, active, axis, reach)
            inset.set_xlim(centre[0] - near, centre[0] + near)
            inset.set_ylim(centre[1] - near, centre[1] + near)
            inset.set_aspect("equal")
            inset.tick_params(labelsize=7)
            inset.set_title("near the target", fontsize=7.5)
            if axis == 2:
                inset.invert_yaxis()
        if axis == 2:
            ax.invert_yaxis()  # R-bar points down, towards Mars
    grid["xz"].set_title("(a) x-z plane (R-bar down)")
    grid["xy"].set_title("(b) x-y plane")
    grid["xz"].legend(loc="lower left", fontsize=7)
    ax = grid["range"]
    ax.plot(t, np.linalg.norm(p, axis=1), color="tab:blue", lw=1.2, label="range ‖p‖ to the target")
    if capture is not None:
        ax.plot(t, np.linalg.norm(p - np.asarray(capture), axis=1), color="tab:green", lw=1.0, label="to capture")
    mark_onset(ax, ev.onset_s, ev.end_s, label=True)
    _mark_actions(ax, data, None, label=True)
    ax.set_xlabel("sim time t (s)")
    ax.set_ylabel("distance (m)")
    ax.set_title("(c) range against time")
    ax.legend(loc="upper right")
    return save(fig, path)


def valve_closures(data: BagData) -> list[tuple[float, int]]:
    """(instant, valve number 1..) of each latch valve's closing as flown: the first ``/msr/thrusters/valves``
    sample at which it no longer lets propellant through (the end of its closing time), in time order."""
    closures = []
    for v in range(data.valve_open.shape[1]):
        shut = np.flatnonzero(~data.valve_open[:, v])
        if shut.size:
            closures.append((float(data.valve_t[shut[0]]), v + 1))
    return sorted(closures)


def _fed_thrusters(data: BagData, scenario: Scenario | None) -> list[list[int]]:
    """The thrusters (1..n_physical) each valve feeds: the scenario's, else one valve per thruster when the
    counts agree (the default), else every thruster (a bag without its scenario cannot tell)."""
    n_valves, n_physical = data.valve_open.shape[1], data.delivered.shape[1]
    if scenario is not None:
        return scenario.thrusters.valve_feeds()
    if n_valves == n_physical:
        return [[v] for v in range(1, n_valves + 1)]
    return [list(range(1, n_physical + 1))] * n_valves


def branch_switch_s(data: BagData) -> float | None:
    """The first instant the thruster channels drive branch B as flown (``/msr/thrusters/valves``), None if never."""
    on_b = np.flatnonzero(data.valve_branch == BRANCH_B)
    return None if on_b.size == 0 else float(data.valve_t[on_b[0]])


def thrusters_figure(data: BagData, ev: Events, path: Path, scenario: Scenario | None = None) -> Path:
    """Commanded open rates against delivered thrust fractions per thruster channel (branch A's thruster and, on
    a chaser with branch B, B's on the same channel), the valve closures and the branch switch as flown, and
    the commanded wrench. ``scenario`` gives which thrusters each valve feeds."""
    span = ev.zoom if ev.onset_s is None else (max(ev.onset_s - 20.0, 0.0), ev.end_s + 20.0)
    fig = new_figure(12.0)
    axes = fig.subplots(10, 1, sharex=True, height_ratios=[1.0] * 8 + [1.3, 1.3])
    faulty = None if data.fault is None else data.fault.thruster
    c, d = _in(data.command_t, span), _in(data.delivered_t, span)
    with_b = data.delivered.shape[1] > 8
    for i in range(8):
        ax = axes[i]
        ax.fill_between(
            data.delivered_t[d],
            data.delivered[d, i],
            step="pre",
            color="tab:orange",
            alpha=0.45,
            lw=0,
            label="delivered" + (", branch A" if with_b else ""),
        )
        if with_b:
            ax.fill_between(
                data.delivered_t[d],
                data.delivered[d, i + 8],
                step="pre",
                color="tab:purple",
                alpha=0.45,
                lw=0,
                label="delivered, branch B",
            )
        ax.step(data.command_t[c], data.open_rates[c, i], where="post", color="tab:blue", lw=0.9, label="commanded")
        mark_onset(ax, ev.onset_s, ev.end_s)
        ax.set_ylim(-0.08, 1.08)
        ax.set_yticks([0, 1])
        ax.set_ylabel(
            f"T{i + 1}" + (f"\nT{i + 9}" if with_b else ""),
            rotation=0,
            labelpad=12,
            color=ONSET_COLOR if faulty == i + 1 else "black",
        )
    feeds = _fed_thrusters(data, scenario)
    for t_closed, valve in valve_closures(data):
        for thruster in feeds[valve - 1]:
            ax = axes[(thruster - 1) % 8]
            ax.axvline(t_closed, color="tab:brown", lw=1.5, label="valve closed (as flown)")
            ax.text(t_closed, 0.5, f" valve {valve} closed (T{thruster})", fontsize=7.5, color="tab:brown")
    switched = branch_switch_s(data)
    if switched is not None:
        for ax in axes[:8]:
            ax.axvline(switched, color="tab:purple", ls="--", lw=1.0, label="channels on branch B")
    axes[0].set_title(
        "(a) open rate u_thr,i commanded over [t_k, t_k + Ts) and mean thrust fraction delivered over it"
        + ("" if faulty is None else f" (faulty thruster T{faulty} in red)")
    )
    handles: dict[str, Any] = {}  # one legend for the eight panels: a valve's line is on its thrusters' only
    for ax in axes[:8]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    axes[0].legend(list(handles.values()), list(handles), loc="upper right", ncol=len(handles), fontsize=7.5)
    w = _in(data.wrench_t, span)
    for ax, values, unit, name in ((axes[8], data.force_n, "N", "force"), (axes[9], data.torque_nm, "N·m", "torque")):
        for k, axis in enumerate("xyz"):
            ax.step(data.wrench_t[w], values[w, k], where="post", lw=0.9, label=f"{name} {axis}")
        mark_onset(ax, ev.onset_s, ev.end_s)
        ax.set_ylabel(f"{name} ({unit})")
        ax.legend(loc="upper right", ncol=3)
    axes[8].set_title("(b) wrench asked by the controller, body frame")
    axes[9].set_xlabel("sim time t (s)")
    axes[9].set_xlim(*span)
    return save(fig, path)


def _binned(t: Array, values: Array, width_s: float) -> tuple[Array, Array, Array]:
    """Bin edges (B+1,), per-axis RMS (B, 3) and largest |value| over the axes (B,) of ``values`` (K, 3) in
    ``width_s`` bins of ``t`` (K,)."""
    edges = np.arange(float(t[0]), float(t[-1]) + width_s, width_s)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, edges.size - 2)
    count = np.bincount(idx, minlength=edges.size - 1).astype(float)
    rms = np.sqrt(np.stack([np.bincount(idx, values[:, k] ** 2, edges.size - 1) for k in range(3)], 1) / count[:, None])
    peak = np.zeros(edges.size - 1)
    np.maximum.at(peak, idx, np.abs(values).max(axis=1))
    return edges, rms, peak


def nav_error_figure(data: BagData, ev: Events, path: Path) -> Path:
    """NAV solution minus truth at the measurement instant, position (LVLH, mm) and attitude (body, deg): RMS and
    peak per 10 s of sim time, and the distribution over the run."""
    fig = new_figure(7.0)
    axes = fig.subplots(2, 2, width_ratios=[2.4, 1.0])
    panels = (
        (data.nav_position_error_m * 1000.0, "mm", "position, -y_m minus the truth, LVLH"),
        (data.nav_attitude_error_deg, "deg", "attitude, conj(Q_tgt) ⊗ Q_chs against the truth, body"),
    )
    for row, (values, unit, name) in enumerate(panels):
        ax, hist = axes[row]
        edges, rms, peak = _binned(data.nav_t, values, 10.0)
        for k, axis in enumerate("xyz"):
            ax.stairs(rms[:, k], edges, baseline=None, lw=1.2, label=f"RMS {axis}")
        ax.stairs(peak, edges, baseline=None, color="0.4", ls="--", lw=1.0, label="max |error|, any axis")
        mark_onset(ax, ev.onset_s, ev.end_s, label=row == 0)
        ax.set_ylim(bottom=0.0, top=1.25 * float(peak.max()))
        ax.set_ylabel(f"error ({unit})")
        ax.set_title(f"({'ab'[row]}) {name}, per 10 s")
        ax.legend(loc="upper left", ncol=5)
        total = np.sqrt(np.mean(values**2, axis=0))
        for k, axis in enumerate("xyz"):
            hist.hist(values[:, k], bins=60, histtype="step", lw=1.2, label=f"{axis}: RMS {total[k]:.3g} {unit}")
        hist.set_xlabel(f"error ({unit})")
        hist.set_ylabel("samples")
        hist.set_title(f"({'cd'[row]}) distribution over the run")
        hist.legend(loc="lower center", fontsize=7.5)
    axes[1, 0].set_xlabel("measurement time (s)")
    return save(fig, path)


def _num(x: float | None, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _yes(x: bool | None) -> str:
    return "-" if x is None else ("yes" if x else "no")


def compare_with_result(fdi: FdiResult, result_json: Path) -> list[str]:
    """The ``fdi`` keys on which ``result_json`` disagrees with the bag, as readable differences."""
    try:
        recorded = json.loads(result_json.read_text()).get("fdi", {})
    except (OSError, ValueError) as err:
        raise ReportError(f"{result_json}: cannot read it ({err})") from None
    return [
        f"{k}: bag {v!r}, result.json {recorded.get(k)!r}"
        for k, v in fdi.as_dict().items()
        if not _same(recorded.get(k), v)
    ]


def _same(a: object, b: object) -> bool:
    """Equal, a NaN equal to a NaN: a scheme without the threshold test (32) records J_T as NaN on both sides."""
    both_nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    return both_nan or a == b


def scheme_rows(data: BagData, fdi: FdiResult) -> list[tuple[str, str]]:
    """The summary rows of what the scheme computes beside the paper's test (one row when it computes nothing).

    The kind, magnitude and errors are :func:`evaluate`'s (read when the kind is first stated at or after
    the first confirmation, as ``result.json`` has them); the onset estimate is the status's at that instant.
    """
    trace = data.fdi
    detected = np.flatnonzero(trace.detected)
    by = int(trace.detected_by[detected[0]]) if detected.size else 0
    rows = [("declared by", detected_by_name(by) if by else "-")]
    if not has_scheme_outputs(trace):
        return [*rows, ("sequential test, fault estimate", "none in this scheme")]
    seq = sequential_mask(trace)
    h = float(trace.statistic_threshold[seq][-1]) if seq.any() else math.nan
    k = estimate_index(trace) if trace.isolated_thruster.any() else None
    onset = math.nan if k is None else float(trace.onset_estimate_s[k])
    kind = None if fdi.fault_kind is None else FaultType(fdi.fault_kind)
    magnitude = "-" if fdi.magnitude is None else f"{magnitude_symbol(kind)} = {fdi.magnitude:.4g}"
    return [
        *rows,
        ("sequential test threshold h", _num(h, ".6g")),
        ("max fault-free statistic", _num(fdi.max_fault_free_statistic, ".6g")),
        ("max statistic while the fault is active", _num(max_active_statistic(trace, data.fault), ".6g")),
        ("estimated fault kind", "-" if kind is None else kind.value),
        ("estimated magnitude", magnitude),
        ("estimated onset (s)", _num(onset, ".3f")),
        ("estimated kind correct", _yes(fdi.kind_correct)),
        ("magnitude error, absolute", _num(fdi.magnitude_error, ".4g")),
        ("onset error, estimated - true (s)", _num(fdi.onset_error_s, "+.3f")),
    ]


def estimate_line(data: BagData) -> list[str]:
    """The paragraph stating the scheme's estimate against the injected fault; none for a scheme without
    outputs of its own, or without an estimate on a fault-free run."""
    trace = data.fdi
    if not has_scheme_outputs(trace):  # the paper's scheme estimates nothing: its row says so already
        return []
    k = estimate_index(trace)
    if k is None:
        if data.fault is None:
            return []
        return [f"**Estimate against the truth**: {comparison_text(0, math.nan, math.nan, data.fault)}.", ""]
    when = "the confirmed kind" if trace.isolated_thruster[k] else "the last estimate, not isolated"
    text = comparison_text(
        int(trace.fault_kind[k]), float(trace.magnitude[k]), float(trace.onset_estimate_s[k]), data.fault
    )
    return [f"**Estimate against the truth** (at t = {trace.t_s[k]:.1f} s, {when}): {text}.", ""]


def _unit(name: str) -> str:
    """The unit a dispersed parameter's name ends with."""
    return {"fraction": "fraction of nominal", "deg": "deg", "m": "m", "s": "s"}[name.rsplit("_", 1)[1]]


def dispersion_rows(drawn: DrawnDispersions) -> list[tuple[str, str, str]]:
    """(parameter, values, unit) of each drawn error: per thruster T1..T8, per axis x, y, z (a thruster's
    position error as its (x, y, z), body frame), or one value; 4 significant digits."""
    rows = []
    for name, value in drawn.model_dump().items():
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            text = f"{a:+.4g}"
        elif a.shape == (3,):
            text = ", ".join(f"{axis} {x:+.4g}" for axis, x in zip(AXES, a, strict=True))
        elif a.ndim == 1:
            text = ", ".join(f"T{i + 1} {x:+.4g}" for i, x in enumerate(a))
        else:
            text = ", ".join(f"T{i + 1} ({', '.join(f'{x:+.4g}' for x in row)})" for i, row in enumerate(a))
        rows.append((name, text, _unit(name)))
    return rows


def dispersions_markdown(data: BagData, scenario: Scenario | None) -> list[str]:
    """The section of the errors the run flew with; none for an undispersed run."""
    drawn, where = data.dispersions, "the bag's custom_data `msr.dispersions`"
    if drawn is None and scenario is not None:
        drawn, where = drawn_dispersions(scenario), "scenario.yaml (the bag does not record them)"
    if drawn is None:
        return []
    return [
        "## Dispersions flown",
        "",
        f"The errors the world and the NAV sensor flew with, from {where}; GNC and FDI used the nominal values.",
        "",
        "| parameter | values | unit |",
        "|---|---|---|",
        *(f"| {name} | {values} | {unit} |" for name, values, unit in dispersion_rows(drawn)),
        "",
    ]


def bag_recovery(data: BagData, scenario: Scenario | None) -> dict[str, Any] | None:
    """``result.json``'s ``recovery`` from the bag's decisions and truth (:func:`recovery_outcome`); None without
    a recovery policy, or without the scenario, which holds the policy and the CAM's hold point."""
    if scenario is None:
        return None
    return recovery_outcome(scenario, data.decisions, data.truth_t, data.position_m)


def _cell(text: str) -> str:
    """``text`` as one markdown table cell (a ``|`` in it would end the cell)."""
    return text.replace("|", "\\|")


def compare_recovery_with_result(recovery: dict[str, Any] | None, result_json: Path) -> list[str]:
    """The ``recovery`` keys on which ``result_json`` disagrees with the bag's :func:`bag_recovery`, readable."""
    try:
        recorded = json.loads(result_json.read_text()).get("recovery")
    except (OSError, ValueError) as err:
        raise ReportError(f"{result_json}: cannot read it ({err})") from None
    if recorded is None or recovery is None:
        if recorded is recovery:
            return []
        return ["result.json records no recovery" if recorded is None else "the bag states no recovery"]
    ours = json.loads(json.dumps(recovery))  # as result.json writes it: tuples become lists
    return [
        f"{k}: bag {ours.get(k)!r}, result.json {recorded.get(k)!r}"
        for k in sorted(set(ours) | set(recorded))
        if ours.get(k) != recorded.get(k)
    ]


def recovery_markdown(data: BagData, scenario: Scenario | None, differences: list[str] | None = None) -> list[str]:
    """The *Recovery* section of a closed-loop run: its policy, each action with its time and reason, the final
    mode, branch and closed valves, the CAM and whether it completed (``result.json``'s ``recovery``); none for
    an open-loop run. ``differences``: against ``result.json``'s (None: no result.json to compare with)."""
    recovery = bag_recovery(data, scenario)
    if recovery is None:
        if not data.closed_loop:
            return []
        return [
            "## Recovery",
            "",
            f"The bag records {len(data.decisions)} decisions of the recovery ({len(recovery_actions(data))} "
            "actions), but no scenario.yaml with a recovery policy lies beside it: its outcome is not stated.",
            "",
        ]
    cam = recovery["cam_time_s"]
    rows = [
        ("policy", recovery["policy"]),
        ("final mode", recovery["mode"]),
        ("final branch", recovery["branch"]),
        ("valves closed", ", ".join(map(str, recovery["valves_closed"])) or "none"),
        ("CAM triggered at (s)", _num(cam, ".3f")),
        ("CAM completed (hold point reached)", _yes(recovery["cam_completed"]) if cam is not None else "-"),
    ]
    if differences is not None:
        rows.append(("agrees with result.json", "yes" if not differences else "NO: " + "; ".join(differences)))
    actions = recovery["actions"]
    lines = [
        "## Recovery",
        "",
        "From the recovery's decisions (`/msr/fdir/command`) and the truth; each acts from the control period after "
        "its stamp.",
        "",
        "| recovery | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in rows),
        "",
    ]
    if not actions:
        return [*lines, "No action was taken.", ""]
    return [
        *lines,
        "| t (s) | action | isolated thruster | reason |",
        "|---|---|---|---|",
        *(
            f"| {a['t_s']:.3f} | {a['action']} | {a['isolated_thruster'] or '-'} | {_cell(a['reason'])} |"
            for a in actions
        ),
        "",
    ]


def summary_markdown(
    data: BagData,
    fdi: FdiResult,
    ev: Events,
    scenario: Scenario | None,
    differences: list[str] | None,
    figures: list[Path],
    recovery_differences: list[str] | None = None,
) -> str:
    """``report.md``: the run's fault truth and FDI figures as one table, the recovery (a closed-loop run), the
    errors it flew with (a dispersed run), then the figures."""
    f = data.fault
    name = "unknown (no scenario.yaml beside the bag)" if scenario is None else scenario.name
    truth = "none (fault-free run)"
    if f is not None:
        value = "" if f.value is None else f" {f.value:g}"
        truth = f"thruster {f.thruster} {f.type.value}{value} from {f.onset_s:.1f} s to {f.end_s:.1f} s"
    rows = [
        ("scenario", name),
        ("seed", "-" if scenario is None else str(scenario.seed)),
        ("fault truth", truth),
        ("fault thruster", "-" if f is None else str(f.thruster)),
        ("fault onset (s)", "-" if f is None else f"{f.onset_s:.3f}"),
        ("detected", _yes(fdi.detected)),
        ("detection time after the onset (s)", _num(fdi.detection_time_s, ".3f")),
        ("first declaration instant (s)", _num(ev.detection_s, ".3f")),
        ("isolation time after the onset (s)", _num(fdi.isolation_time_s, ".3f")),
        ("isolated thruster", "-" if fdi.isolated_thruster is None else str(fdi.isolated_thruster)),
        ("correct", _yes(fdi.correct)),
        ("false alarm", _yes(fdi.false_alarm)),
        ("max fault-free ‖r‖ (m)", _num(fdi.max_fault_free_norm, ".6g")),
        ("threshold J_T (m)", _num(fdi.threshold, ".6g")),
        ("max ‖r‖ while the fault is active (m)", _num(max_active_norm(data.fdi, data.fault), ".6g")),
        *scheme_rows(data, fdi),
    ]
    if scenario is not None:
        s = scenario.fdi
        rows += [
            ("FDI scheme", s.scheme),
            ("FDI design, isolation rule", f"{s.design}, {s.isolation} ({s.combination})"),
            ("N, N_c (samples)", f"{s.window_samples}, {s.confirmation_samples}"),
        ]
    if differences is not None:
        rows.append(("agrees with result.json", "yes" if not differences else "NO: " + "; ".join(differences)))
    lines = [
        f"# Run report: {name}",
        "",
        f"From `{data.bag}` ({data.messages} messages read on {len(REPORT_TOPICS)} topics); every number is computed "
        "from the recorded messages (FDI status and fault truth).",
        "",
        *(
            []
            if data.damage is None
            else [f"**Damaged bag, read in part** (the numbers cover only what was recovered): {data.damage}", ""]
        ),
        "| quantity | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in rows),
        "",
        *estimate_line(data),
        *recovery_markdown(data, scenario, recovery_differences),
        *dispersions_markdown(data, scenario),
    ]
    captions = {
        "fdi.png": "Residual norm with J_T, decision signal, confirmation window (green), σ_j(k) and isolation scores",
        "scheme.png": "The scheme's sequential statistic against h, which test declared, its estimated kind, magnitude "
        "and onset against the truth, and its per-thruster scores",
        "trajectory.png": "Approach in target LVLH (truth), with the corridor and the recovery's actions",
        "thrusters.png": "Thruster commands and delivered thrust per branch, valve closures, commanded wrench",
        "nav_error.png": "NAV solution minus truth",
    }
    for p in figures:
        lines += [f"![{captions[p.name]}]({p.name})", ""]
    return "\n".join(lines)


def render_bag_report(bag: Path, run_dir: Path | None, out: Path) -> list[Path]:
    """Write the figures and ``report.md`` of the run recorded in ``bag`` into ``out``; returns the files.

    ``run_dir`` is the folder that may hold ``scenario.yaml`` and ``result.json`` (the bag folder's parent).
    """
    scenario = None
    if run_dir is not None and (run_dir / "scenario.yaml").is_file():
        try:
            scenario = load_scenario(run_dir / "scenario.yaml")
        except ScenarioError as err:
            raise ReportError(f"{run_dir / 'scenario.yaml'}: {err}") from None
    data = read_bag(bag)
    fdi = fdi_result(data)
    result_json = None if run_dir is None else run_dir / "result.json"
    has_result = result_json is not None and result_json.is_file()
    differences = compare_with_result(fdi, result_json) if has_result else None
    recovery = bag_recovery(data, scenario)
    recovery_differences = compare_recovery_with_result(recovery, result_json) if has_result and recovery else None
    ev = events(data, None if scenario is None else scenario.fdi.confirmation_samples)
    out.mkdir(parents=True, exist_ok=True)
    with styled():
        figures = [fdi_figure(data, ev, scenario, out / "fdi.png")]
        if has_scheme_outputs(data.fdi):  # a paper-only scheme: every panel of it would be empty
            figures.append(scheme_figure(data, ev, out / "scheme.png"))
        figures += [
            trajectory_figure(data, ev, scenario, out / "trajectory.png"),
            thrusters_figure(data, ev, out / "thrusters.png", scenario),
            nav_error_figure(data, ev, out / "nav_error.png"),
        ]
    if data.damage is not None:
        print(f"msr-report: warning: damaged bag, reported from what it still holds: {data.damage}", file=sys.stderr)
    report = out / "report.md"
    report.write_text(summary_markdown(data, fdi, ev, scenario, differences, figures, recovery_differences))
    return [*figures, report]
