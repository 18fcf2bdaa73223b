"""What a live view of the node graph keeps and shows, without ROS: ``msr-dashboard`` feeds it.

:class:`ViewState` is updated with plain values taken from the graph's messages (sim times in
integer nanoseconds, wall times in seconds of any monotonic clock) and :func:`render` turns it
into one rich renderable, so a test can build a state from known messages and read the frame
back as text.
"""

from __future__ import annotations

import io
import math
import re
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from rich.console import CONSOLE_SVG_FORMAT, Console, Group, RenderableType
from rich.panel import Panel
from rich.table import Table
from rich.terminal_theme import SVG_EXPORT_THEME
from rich.text import Text

from msr_common.samples import DETECTED_BY_SEQUENTIAL, DETECTED_BY_THRESHOLD
from msr_common.wire import to_s
from msr_orchestrator.report.scheme_outputs import detected_by_name, estimate_text

Array = NDArray[np.float64]

RTF_WINDOW_S = 2.0
"""Wall seconds over which the real-time factor is averaged."""
NAV_BASELINE_S = 2.0
"""Sim seconds between the two NAV ranges whose difference gives the closing speed."""
STALE_S = 2.0
"""Wall seconds without a /clock after which the view says that sim time stopped."""
SPARK_BIN_S = 0.5
"""Sim seconds per sparkline column (the column shows the largest ‖r‖ of its bin)."""
SPARK_CAPACITY = 400
"""Sparkline columns kept (200 s of sim time)."""
SPARK_HEIGHT = 5
"""Rows of the sparkline; odd, so that J_T (half of full scale) lies in the middle of the middle row."""
STATISTIC_DECADES = 2.0
"""Decades either side of the sequential test's threshold h in its log-scale sparkline (h/100 to 100 h): a
log-likelihood ratio grows by orders of magnitude once a fault acts, so a linear scale would hide its
fault-free level."""
SVG_FORMAT = re.sub(r',\s*url\("[^"]+"\) format\("[^"]+"\)', "", CONSOLE_SVG_FORMAT)
"""rich's SVG template without its web-font URLs: the file asks for no download (local Fira Code or monospace)."""
DECLARED_BY_SHORT = {DETECTED_BY_THRESHOLD: "test (32)", DETECTED_BY_SEQUENTIAL: "sequential"}
"""``detected_by`` as the grid's last column shows it: short, so that a 100-column frame keeps σ whole."""
BLOCKS = " ▁▂▃▄▅▆▇█"
THRESHOLD_MARK = "╌"


class RtfEstimator:
    """Real-time factor: sim time advanced over the last ``window_s`` wall seconds, divided by them.

    Samples older than the window are dropped but for the last one before it (the baseline), so
    a steady run gives its exact factor, the first seconds use what is there, and a stopped run
    decays to 0 within the window.
    """

    def __init__(self, window_s: float = RTF_WINDOW_S) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()
        self._count = 0

    def reset(self) -> None:
        self._samples.clear()
        self._count = 0

    def add(self, wall_s: float, sim_s: float) -> None:
        self._samples.append((wall_s, sim_s))
        self._count += 1

    def value(self, wall_s: float) -> float | None:
        """Factor at wall time ``wall_s``; None before two samples."""
        if self._count < 2:
            return None
        while len(self._samples) > 1 and self._samples[1][0] <= wall_s - self.window_s:
            self._samples.popleft()
        wall0, sim0 = self._samples[0]
        span = max(wall_s, self._samples[-1][0]) - wall0
        if span <= 0:
            return None
        return (self._samples[-1][1] - sim0) / span


class ResidualHistory:
    """‖r‖ (or the sequential statistic) per sim-time bin for a sparkline: the largest value of each ``bin_s``
    bin, and whether armed."""

    def __init__(self, bin_s: float = SPARK_BIN_S, capacity: int = SPARK_CAPACITY) -> None:
        self.bin_s = bin_s
        self.capacity = capacity
        self._bins: dict[int, tuple[float, bool]] = {}
        self._latest: int | None = None

    def reset(self) -> None:
        self._bins.clear()
        self._latest = None

    def add(self, t_s: float, norm_m: float, armed: bool) -> None:
        """One status at sim time ``t_s`` (s) with ‖r‖ = ``norm_m`` (m); NaN norms are skipped."""
        if not math.isfinite(norm_m):
            return
        b = math.floor(t_s / self.bin_s + 1e-9)
        if self._latest is not None and b <= self._latest - self.capacity:
            return
        old = self._bins.get(b)
        self._bins[b] = (norm_m, armed) if old is None else (max(old[0], norm_m), old[1] or armed)
        if self._latest is None or b > self._latest:
            self._latest = b
            for stale in [k for k in self._bins if k <= b - self.capacity]:
                del self._bins[stale]

    def columns(self, n: int) -> list[tuple[float, bool] | None]:
        """The last ``n`` bins, oldest first (None where no status arrived), ending at the latest."""
        if self._latest is None:
            return [None] * n
        return [self._bins.get(b) for b in range(self._latest - n + 1, self._latest + 1)]


@dataclass(frozen=True)
class StatusView:
    """One FDI status, as shown (fields of msr_interfaces/FdiStatus)."""

    t_s: float
    residual_norm_m: float
    threshold_m: float
    armed: bool
    detected: bool
    sigma: tuple[int, int, int]
    isolated_thruster: int
    """1..8, 0 none."""
    confirmed: bool
    validity: str
    """Name of the validity code (``VALID``, ``REJECTED_NONFINITE``, ...)."""
    statistic: float = math.nan
    """The scheme's sequential statistic (the GLR's log-likelihood ratio); NaN when it has none."""
    statistic_threshold: float = math.nan
    """Its threshold h; NaN (or 0, a message that never set it) when the scheme has no sequential test."""
    detected_by: int = 0
    """Which test declared: 0 none, 1 the threshold test (32), 2 the sequential test."""
    fault_kind: int = 0
    """Estimated fault kind, a ``FaultTruth.fault_type`` code; 0 none estimated."""
    magnitude: float = math.nan
    """Estimated c or ψ of eq. (30); NaN none."""
    onset_estimate_s: float = math.nan
    """Estimated fault onset, sim s; NaN none."""
    excess_scores: tuple[float, ...] = (0.0,) * 8
    """Per thruster, the score of the excess-thrust hypothesis (stuck open, stuck at c > u)."""
    deficit_scores: tuple[float, ...] = (0.0,) * 8
    """Per thruster, the score of the deficit hypothesis (stuck closed, loss of efficiency)."""

    @property
    def has_sequential_test(self) -> bool:
        """Whether the scheme reports a sequential statistic against a usable threshold."""
        return math.isfinite(self.statistic_threshold) and self.statistic_threshold > 0

    @property
    def has_scores(self) -> bool:
        """Whether the scheme scores the per-thruster hypotheses (a paper-only scheme leaves them zero)."""
        return any(v != 0 for v in (*self.excess_scores, *self.deficit_scores))


@dataclass(frozen=True)
class RecoveryView:
    """One decision of the recovery (fields of msr_interfaces/FdirCommand), as shown."""

    t_s: float
    """Stamp of the FDI status it answers, sim s."""
    mode: str
    """``nominal``, ``reconfigured`` or ``cam`` (``result.json``'s names)."""
    action: str
    """``none`` or the action decided at this sample: ``switch_branch``, ``close_valve`` or ``cam``."""
    branch: str
    """``A`` (thrusters 1..8) or ``B`` (9..16): the branch the 8 channels drive."""
    channels_available: int
    """Channels of the 8 thruster management may allocate to."""
    valves_closed: tuple[int, ...]
    """Valves commanded closed, numbers 1..."""
    isolated_thruster: int = 0
    """The thruster the reconfiguration answers, 1..8; 0 before any."""
    reason: str = ""
    """The rule that decided at this sample, in words; empty when none did."""


MODE_STYLES = {"nominal": "green", "reconfigured": "bold yellow", "cam": "bold red"}
"""How the recovery's mode is coloured: nominal is well, a reconfiguration a warning, a CAM an abort."""


@dataclass(frozen=True)
class FaultView:
    """The injected fault's truth (fields of msr_interfaces/FaultTruth)."""

    t_s: float
    thruster: int
    """1..8, 0 when the scenario has no fault."""
    kind: str
    """``stuck_open``, ``stuck_closed``, ``stuck_at``, ``loss_of_efficiency`` or ``none``."""
    value: float
    onset_s: float
    end_s: float
    active: bool


class ViewState:
    """Everything a frame shows, updated message by message.

    A sim time earlier than the last one seen (a new run or replay on the same domain) starts
    the state afresh.
    """

    def __init__(self, domain_id: int) -> None:
        self.domain_id = domain_id
        self.rtf = RtfEstimator()
        self.history = ResidualHistory()
        self.statistic_history = ResidualHistory()
        """The sequential statistic per bin (empty for a scheme without one: NaN statistics are skipped)."""
        self._nav_ranges: deque[tuple[float, float]] = deque()
        self.reset()

    def reset(self) -> None:
        self.rtf.reset()
        self.history.reset()
        self.statistic_history.reset()
        self._nav_ranges.clear()
        self.sim_time_s: float | None = None
        self.clock_wall_s: float | None = None
        """Wall time of the last /clock."""
        self.clocks = 0
        self.statuses = 0
        self.position_lvlh_m: Array | None = None
        """(3,) chaser relative to the target, LVLH, m (truth, or -y_m from NAV)."""
        self.range_m: float | None = None
        self.closing_mps: float | None = None
        """-d‖p‖/dt, m/s: positive while the chaser closes in."""
        self.range_source: str | None = None
        """``truth`` or ``NAV``."""
        self.status: StatusView | None = None
        self.detected_since_s: float | None = None
        """Sim time of the first status with the detection flag set, when the one before it was seen unset."""
        self._seen_undetected = False
        self.fault: FaultView | None = None
        self.recovery: RecoveryView | None = None
        """The recovery's last decision; None open loop (no /msr/fdir/command heard)."""
        self.last_action: RecoveryView | None = None
        """The recovery's last decision that acted (its action is not ``none``)."""
        self.decisions = 0

    def on_clock(self, sim_ns: int, wall_s: float) -> None:
        """/clock: sim time ``sim_ns`` (ns) received at wall time ``wall_s`` (s)."""
        t_s = to_s(sim_ns)
        if self.sim_time_s is not None and t_s < self.sim_time_s:
            self.reset()
        self.sim_time_s = t_s
        self.clock_wall_s = wall_s
        self.clocks += 1
        self.rtf.add(wall_s, t_s)

    def on_relative(self, position_lvlh_m: Array, velocity_lvlh_mps: Array) -> None:
        """/msr/truth/relative: (3,) position (m) and velocity (m/s) of the chaser in target LVLH."""
        p = np.asarray(position_lvlh_m, dtype=np.float64)
        r = float(np.linalg.norm(p))
        self.position_lvlh_m = p
        self.range_m = r
        self.closing_mps = -float(p @ np.asarray(velocity_lvlh_mps, dtype=np.float64)) / r if r > 0 else 0.0
        self.range_source = "truth"

    def on_nav(self, t_ns: int, lidar_position_m: Array) -> None:
        """/msr/nav/solution: y_m (3,), the target relative to the chaser (m); used when no truth is heard."""
        if self.range_source == "truth":
            return
        t_s = to_s(t_ns)
        p = -np.asarray(lidar_position_m, dtype=np.float64)
        r = float(np.linalg.norm(p))
        self._nav_ranges.append((t_s, r))
        while len(self._nav_ranges) > 1 and self._nav_ranges[1][0] <= t_s - NAV_BASELINE_S:
            self._nav_ranges.popleft()
        t0, r0 = self._nav_ranges[0]
        self.position_lvlh_m = p
        self.range_m = r
        self.closing_mps = (r0 - r) / (t_s - t0) if t_s > t0 else None
        self.range_source = "NAV"

    def on_status(self, status: StatusView) -> None:
        self.statuses += 1
        self.status = status
        self.history.add(status.t_s, status.residual_norm_m, status.armed)
        if status.has_sequential_test:
            self.statistic_history.add(status.t_s, status.statistic, status.armed)
        if not status.detected:
            self._seen_undetected = True
        elif self.detected_since_s is None and self._seen_undetected:
            self.detected_since_s = status.t_s

    def on_fault(self, fault: FaultView) -> None:
        self.fault = fault

    def on_recovery(self, decision: RecoveryView) -> None:
        """/msr/fdir/command: the recovery's decision after one FDI status."""
        self.decisions += 1
        self.recovery = decision
        if decision.action != "none":
            self.last_action = decision


def _scale(value: float, threshold: float, log_decades: float | None) -> float:
    """Fraction of full scale of ``value``: linear up to 2 ``threshold``, or log over ``log_decades`` either side."""
    if log_decades is None:
        return value / (2.0 * threshold)
    if value <= 0:
        return 0.0
    return (math.log10(value / threshold) + log_decades) / (2.0 * log_decades)


def spark_rows(
    columns: list[tuple[float, bool] | None],
    threshold_m: float,
    height: int = SPARK_HEIGHT,
    log_decades: float | None = None,
) -> list[Text]:
    """Sparkline of ``columns`` ((‖r‖ m, armed) or None), ``height`` rows, top row first.

    Full scale is 2 J_T, so J_T lies in the middle of the middle row, where a dashed line marks it
    behind the bars; a column at or above J_T is red, an armed one below it green, one from before
    the test was armed grey. Values above full scale are clipped to a full bar. With ``log_decades``
    the scale is logarithmic from ``threshold_m`` / 10^d to ``threshold_m`` · 10^d (the sequential
    statistic against its threshold h), the threshold still in the middle.
    """
    levels = 8 * height
    mid = height // 2
    rows = [Text() for _ in range(height)]
    for col in columns:
        if col is None or not threshold_m > 0:
            n, style = 0, "grey50"
        else:
            value, armed = col
            n = min(levels, max(0, round(_scale(value, threshold_m, log_decades) * levels)))
            if value > 0 and n == 0:
                n = 1  # a non-zero residual is never invisible
            style = "bold red" if value >= threshold_m else ("green" if armed else "grey50")
        for j in range(height):  # j = 0 is the bottom row
            fill = min(8, max(0, n - 8 * j))
            row = rows[height - 1 - j]
            if fill == 0 and j == mid:
                row.append(THRESHOLD_MARK, style="yellow")
            else:
                row.append(BLOCKS[fill], style=style)
    return rows


def _fmt(value: float | None, spec: str, unit: str = "") -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:{spec}}{unit}"


def _statistic_cell(s: StatusView) -> Text:
    """The sequential statistic against its threshold h, or grey when the scheme has none."""
    if not s.has_sequential_test:
        return Text("none (this scheme has no sequential test)", style="grey50")
    ratio = s.statistic / s.statistic_threshold
    value = Text(_fmt(s.statistic, ".4g"))
    # an LLR runs to thousands of h once a fault acts: two decimals would only widen the column
    value.append(f" = {_fmt(ratio, '.2f' if abs(ratio) < 100 else '.3g')} h", style="bold red" if ratio >= 1 else "")
    value.append(f"  (h {s.statistic_threshold:.4g})", style="grey70")
    return value


def _declared_by_cell(s: StatusView) -> Text:
    """Which test declared, in the grid's narrow last column; a dash before any declaration."""
    if not s.detected_by:
        return Text("—", style="grey50")
    return Text(DECLARED_BY_SHORT.get(s.detected_by, detected_by_name(s.detected_by)), style="bold red")


def _branch_cell(r: RecoveryView) -> Text:
    """The branch the channels drive, with its thrusters; yellow once switched to B."""
    return Text(
        f"{r.branch} (T1–T8)" if r.branch == "A" else f"{r.branch} (T9–T16)",
        style="" if r.branch == "A" else "bold yellow",
    )


def _last_action_line(d: RecoveryView | None) -> Text:
    """The recovery's last action, its time, the thruster it answers and its reason; it wraps, being long."""
    if d is None:
        return Text("recovery: no action yet", style="green")
    line = Text("last action ", style="bold cyan")
    line.append(f"{d.action} at {d.t_s:.1f} s", style=MODE_STYLES.get(d.mode, "bold"))
    if d.isolated_thruster:
        line.append(f" (thruster {d.isolated_thruster})")
    if d.reason:
        line.append(f": {d.reason}")
    return line


def _statistic_spark(state: ViewState, threshold: float, spark_columns: int) -> list[RenderableType]:
    """Title and log-scale sparkline of the sequential statistic against its threshold h."""
    rows = spark_rows(state.statistic_history.columns(spark_columns), threshold, log_decades=STATISTIC_DECADES)
    height = len(rows)
    factor = 10**STATISTIC_DECADES
    labels = {
        0: f" {factor:g} h {factor * threshold:.4g}",
        height // 2: f" h {threshold:.4g}",
        height - 1: f" h/{factor:g}",
    }
    span = spark_columns * state.statistic_history.bin_s
    title = f"sequential statistic against its threshold h, log scale, last {span:.0f} s of sim time"
    return [Text(""), Text(title, style="bold cyan"), _spark_grid(rows, labels)]


def _spark_grid(rows: list[Text], labels: dict[int, str]) -> Table:
    """Sparkline ``rows`` with a scale label right of some of them (row index -> label)."""
    spark = Table.grid(padding=(0, 0))
    spark.add_column(no_wrap=True)
    spark.add_column(no_wrap=True, style="grey70")
    for i, row in enumerate(rows):
        spark.add_row(row, labels.get(i, ""))
    return spark


def score_table(s: StatusView) -> Table:
    """The excess and deficit scores of each thruster, a bar (share of the largest score) before each value.

    The largest score is bold, and red when it reaches the sequential threshold h: that hypothesis is
    the one the sequential test would declare on.
    """
    table = Table.grid(padding=(0, 1))
    table.add_column(style="bold cyan", no_wrap=True)
    for _ in range(8):
        table.add_column(no_wrap=True, justify="right")
    table.add_row("", *(f"T{i + 1}" for i in range(8)))
    scores = [*s.excess_scores, *s.deficit_scores]
    finite = [v for v in scores if math.isfinite(v)]
    top = max(finite, default=0.0)
    for name, values in (("excess", s.excess_scores), ("deficit", s.deficit_scores)):
        cells = []
        for v in values:
            level = 0 if not (top > 0 and math.isfinite(v)) else min(8, max(0, round(v / top * 8)))
            if level == 0 and v > 0:
                level = 1  # as in the sparklines: a non-zero score is never invisible
            style = ""
            if top > 0 and v == top:
                style = "bold red" if s.has_sequential_test and v >= s.statistic_threshold else "bold"
            cells.append(Text(f"{BLOCKS[level]} {_fmt(v, '.3g')}", style=style))
        table.add_row(name, *cells)
    return table


def render(state: ViewState, wall_s: float, spark_columns: int = 60) -> RenderableType:
    """One frame of the dashboard for ``state`` at wall time ``wall_s`` (s, same clock as the updates)."""
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold cyan", no_wrap=True)
    grid.add_column(no_wrap=True)
    grid.add_column(style="bold cyan", no_wrap=True)
    grid.add_column(no_wrap=True)

    rtf = state.rtf.value(wall_s)
    sim = Text(_fmt(state.sim_time_s, ".1f", " s"))
    if state.clock_wall_s is None:
        sim = Text(f"waiting for /clock on ROS domain {state.domain_id}", style="yellow")
    elif wall_s - state.clock_wall_s > STALE_S:
        sim.append(f"  (no /clock for {wall_s - state.clock_wall_s:.0f} s)", style="yellow")
    grid.add_row("sim time", sim, "real-time factor", _fmt(rtf, ".1f", "×"))

    source = f" ({state.range_source})" if state.range_source else ""
    closing = _fmt(state.closing_mps, "+.4f", " m/s")
    grid.add_row("range", _fmt(state.range_m, ".3f", " m") + source, "closing speed", closing)
    if state.position_lvlh_m is not None:
        p = state.position_lvlh_m
        grid.add_row("position (LVLH)", f"[{p[0]:+.3f}, {p[1]:+.3f}, {p[2]:+.3f}] m", "", "")

    s = state.status
    if s is None:
        grid.add_row("FDI", Text("no status yet", style="yellow"), "", "")
    else:
        if s.detected:
            since = "" if state.detected_since_s is None else f" (since {state.detected_since_s:.1f} s)"
            flag = Text(f"● FAULT DETECTED{since}", style="bold red")
        else:
            flag = Text("○ no fault detected", style="green")
        flag.append("" if s.armed else "  (not armed yet)", style="grey50")
        ratio = s.residual_norm_m / s.threshold_m if s.threshold_m > 0 else math.nan
        norm = Text(f"‖r‖ {_fmt(s.residual_norm_m, '.4f', ' m')}")
        if s.threshold_m > 0:  # False for NaN: a scheme without the threshold test (32) has no ratio to give
            norm.append(f" = {_fmt(ratio, '.2f')} J_T", style="bold red" if ratio >= 1 else "")
        grid.add_row("FDI", flag, "J_T", _fmt(s.threshold_m, ".4f", " m"))
        grid.add_row("residual", norm, "validity", Text(s.validity, style="" if s.validity == "VALID" else "yellow"))
        grid.add_row("statistic", _statistic_cell(s), "declared by", _declared_by_cell(s))
        sigma = ", ".join(str(x) for x in s.sigma)
        if s.isolated_thruster:
            iso = Text(f"thruster {s.isolated_thruster} ", style="bold red")
            iso.append("confirmed" if s.confirmed else "not confirmed", style="bold" if s.confirmed else "yellow")
        else:
            iso = Text("none", style="green")
        grid.add_row("isolated", iso, "σ (per residual)", f"({sigma})")
        estimate = estimate_text(s.fault_kind, s.magnitude, s.onset_estimate_s)
        grid.add_row("estimate", Text(estimate, style="grey50" if s.fault_kind == 0 else "bold"), "", "")

    f = state.fault
    if f is not None:
        if f.thruster == 0:
            truth = Text("no fault in this scenario", style="green")
        else:
            value = f" {f.value:g}" if f.kind in ("stuck_at", "loss_of_efficiency") else ""
            truth = Text(f"thruster {f.thruster} {f.kind}{value}, {f.onset_s:.1f}–{f.end_s:.1f} s: ")
            truth.append("ACTIVE" if f.active else "inactive", style="bold red" if f.active else "green")
        grid.add_row("fault truth", truth, "", "")

    r = state.recovery
    if r is not None:
        grid.add_row("recovery", Text(r.mode, style=MODE_STYLES.get(r.mode, "")), "branch", _branch_cell(r))
        closed = ", ".join(map(str, r.valves_closed))
        grid.add_row(
            "valves closed",
            Text(closed or "none", style="bold" if closed else "green"),
            "channels",
            f"{r.channels_available} of 8",  # narrow: the frame keeps its 100 columns
        )

    parts: list[RenderableType] = [grid]
    if r is not None:
        parts.append(_last_action_line(state.last_action))
    if s is not None:
        if s.threshold_m > 0:  # False for NaN too: a scheme without the threshold test (32) has no J_T
            rows = spark_rows(state.history.columns(spark_columns), s.threshold_m)
            height = len(rows)
            labels = {0: f" 2 J_T {2 * s.threshold_m:.4f} m", height // 2: " J_T", height - 1: " 0"}
            span = spark_columns * state.history.bin_s
            title = f"‖r‖ against J_T, last {span:.0f} s of sim time (largest per {state.history.bin_s:g} s)"
            parts += [
                Text(""),
                Text(title, style="bold cyan"),
                _spark_grid(rows, labels),
            ]
        else:
            parts += [Text(""), Text("‖r‖ against J_T: this scheme has no threshold test (32)", style="grey50")]
        if s.has_sequential_test:
            parts += _statistic_spark(state, s.statistic_threshold, spark_columns)
        if s.has_scores or s.has_sequential_test:
            parts += [Text(""), Text("hypothesis scores per thruster", style="bold cyan"), score_table(s)]
    footer = f"{state.clocks} /clock, {state.statuses} FDI statuses" + (
        f", {state.decisions} recovery decisions received" if state.decisions else " received"
    )
    return Panel(
        Group(*parts),
        title=f"[bold]MSR rendezvous FDI[/bold] · ROS domain {state.domain_id}",
        subtitle=footer,
        expand=False,
    )


def save_frame(frame: RenderableType, path: Path, width: int) -> None:
    """Write ``frame`` rendered ``width`` columns wide to ``path``: ``.svg`` (rich) or ``.png`` (matplotlib).

    The PNG draws each character in DejaVu Sans Mono on the colours of rich's SVG theme, and the
    block elements of the sparkline as filled rectangles, so both files look alike.
    """
    console = Console(record=True, width=width, file=io.StringIO(), color_system="truecolor", force_terminal=True)
    if path.suffix.lower() == ".svg":
        console.print(frame)
        console.save_svg(str(path), title="msr-dashboard", theme=SVG_EXPORT_THEME, code_format=SVG_FORMAT)
        return
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.patches import Rectangle

    lines = console.render_lines(frame, console.options, pad=False)
    theme = SVG_EXPORT_THEME
    n_cols = max(sum(len(seg.text) for seg in line) for line in lines)
    font_pt, margin = 11.0, 1.0
    cell_w, cell_h = 0.602 * font_pt, 1.17 * font_pt  # points; DejaVu Sans Mono advances 0.602 em
    fig_w, fig_h = (n_cols + 2 * margin) * cell_w, (len(lines) + 2 * margin) * cell_h
    fig = plt.figure(figsize=(fig_w / 72, fig_h / 72), dpi=144)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, fig_w)
    ax.set_ylim(fig_h, 0)
    ax.set_axis_off()
    fig.patch.set_facecolor(tuple(c / 255 for c in theme.background_color))
    for row, line in enumerate(lines):
        col = 0
        y = (row + margin) * cell_h
        for seg in line:
            style = seg.style
            fg = style.color.get_truecolor(theme) if style and style.color else theme.foreground_color
            rgb = tuple(c / 255 for c in fg)
            bold = bool(style and style.bold)
            for ch in seg.text:
                x = (col + margin) * cell_w
                level = BLOCKS.find(ch)
                if level > 0:
                    h = cell_h * level / 8
                    ax.add_patch(Rectangle((x, y + cell_h - h), cell_w, h, color=rgb, linewidth=0))
                elif not ch.isspace():
                    ax.text(
                        x,
                        y + cell_h * 0.5,
                        ch,
                        color=rgb,
                        fontsize=font_pt,
                        family="DejaVu Sans Mono",
                        weight="bold" if bold else "normal",
                        va="center_baseline",
                        ha="left",
                    )
                col += 1
    fig.savefig(path, facecolor=fig.get_facecolor())
    plt.close(fig)
