"""The dashboard's state and frame, without ROS traffic: known messages in, numbers on screen."""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from live_producer import (
    MAGNITUDE,
    ONSET_ESTIMATE_S,
    POSITION_M,
    STATISTIC_THRESHOLD,
    STEP_NS,
    T0_NS,
    THRESHOLD_M,
    VELOCITY_MPS,
    status_for,
)
from matplotlib import image as mpimg
from rclpy.serialization import serialize_message
from rich.console import Console

from msr_common import topics, wire
from msr_common.samples import (
    ACTION_NONE,
    ACTION_SWITCH_BRANCH,
    BRANCH_A,
    BRANCH_B,
    DETECTED_BY_SEQUENTIAL,
    DETECTED_BY_THRESHOLD,
    MODE_NOMINAL,
    MODE_RECONFIGURED,
    FdirDecision,
    FdiSample,
)
from msr_common.scenario import Fault, FaultType
from msr_interfaces.msg import FaultTruth, FdirCommand, FdiStatus, ValveState
from msr_orchestrator.graph import domain
from msr_orchestrator.live import foxglove_relay
from msr_orchestrator.live.dashboard import fault_view, recovery_view, sample_view, spark_columns_for, status_view
from msr_orchestrator.live.view_state import (
    STATISTIC_DECADES,
    THRESHOLD_MARK,
    ResidualHistory,
    RtfEstimator,
    StatusView,
    ViewState,
    render,
    save_frame,
    spark_rows,
)
from msr_ros.convert import stamp


def _text(frame: object, width: int = 100) -> str:
    console = Console(record=True, width=width, file=io.StringIO())
    console.print(frame)
    return console.export_text()


def _flat(text: str) -> str:
    """``text`` with every run of blanks, line ends and box borders made one space: a frame's words in order."""
    return " ".join(text.replace("│", " ").split())


def _status(t_s: float, norm: float, detected: bool = False, armed: bool = True) -> StatusView:
    return StatusView(t_s, norm, THRESHOLD_M, armed, detected, (0, 0, 0), 0, False, "VALID")


def _fault_msg() -> FaultTruth:
    f = FaultTruth(thruster=3, fault_type=FaultTruth.TYPE_STUCK_AT, value=0.5, onset_s=1000.0, end_s=1060.0)
    f.header.stamp, f.active = stamp(T0_NS), True
    return f


def _fed_state(steps: int = 40, wall_step_s: float = 0.05) -> ViewState:
    """The producer's messages of steps 0..steps-1, received every ``wall_step_s``."""
    state = ViewState(domain_id=17)
    for k in range(steps):
        state.on_clock(T0_NS + k * STEP_NS, 500.0 + k * wall_step_s)
        state.on_relative(POSITION_M, VELOCITY_MPS)
        state.on_status(status_view(status_for(k)))
    state.on_fault(fault_view(_fault_msg()))
    return state


SWITCH_REASON = "FDI isolated thruster 1: valve 1 closed, thruster channels switched to branch B"


def _decision_msg(t_s: float, switched: bool, action: int = ACTION_NONE, reason: str = "") -> FdirCommand:
    """An ``FdirCommand`` as msr_fdir publishes it: 16 valves (branch B on board), valve 1 closed once switched."""
    closed = np.zeros(16, dtype=np.bool_)
    closed[0] = switched
    decision = FdirDecision(
        t_s=t_s,
        mode=MODE_RECONFIGURED if switched else MODE_NOMINAL,
        action=action,
        branch=BRANCH_B if switched else BRANCH_A,
        channel_available=np.ones(8, dtype=np.bool_),
        valve_closed=closed,
        isolated_thruster=1 if switched else 0,
        reason=reason,
    )
    return wire.fill_fdir_command(FdirCommand(), decision)


def test_rtf_is_sim_advance_over_wall_time_and_decays_when_time_stops() -> None:
    rtf = RtfEstimator(window_s=2.0)
    assert rtf.value(0.0) is None
    rtf.add(0.0, 100.0)
    assert rtf.value(0.5) is None  # one sample says nothing
    for i in range(1, 101):  # 20x: 0.1 s of sim time every 5 ms
        rtf.add(i * 0.005, 100.0 + i * 0.1)
    assert rtf.value(0.5) == pytest.approx(20.0)
    for i in range(101, 1001):
        rtf.add(i * 0.005, 100.0 + i * 0.1)
    assert rtf.value(5.0) == pytest.approx(20.0, rel=2e-3)  # a full window behind the latest sample
    assert rtf.value(6.0) == pytest.approx(10.0, rel=2e-3)  # stopped at 5 s: half the window advanced
    assert rtf.value(7.5) == 0.0


def test_residual_history_keeps_the_largest_value_per_bin_and_marks_gaps() -> None:
    h = ResidualHistory(bin_s=0.5, capacity=4)
    for t, v in [(10.0, 0.002), (10.1, 0.007), (10.4, 0.001), (11.0, 0.003), (11.6, float("nan"))]:
        h.add(t, v, armed=True)
    assert h.columns(4) == [None, (0.007, True), None, (0.003, True)]  # bins 19, 20, 21, 22
    h.add(12.1, 0.004, armed=False)  # bin 24: bins 20 and older fall out of the 4 kept
    assert h.columns(3) == [(0.003, True), None, (0.004, False)]
    assert h.columns(5)[:2] == [None, None]
    h.add(10.2, 0.5, armed=True)  # older than the capacity: ignored
    assert max(c[0] for c in h.columns(5) if c) == 0.004


def test_sparkline_scales_to_twice_the_threshold_and_marks_it() -> None:
    j = 0.01  # full scale 0.02 m over 5 rows of 8 levels: 0.0005 m per level
    cols = [(0.0, True), (0.005, True), (0.01, True), (0.0149, True), (0.05, True), None, (0.004, False)]
    rows = spark_rows(cols, j, height=5)
    assert [r.plain for r in rows] == [
        "    █  ",
        "   ▆█  ",  # 0.0149 m: 30 levels
        "╌╌▄██╌╌",  # the middle row holds J_T at its middle: 0.01 m is 4 of its 8 levels
        " ▂███  ",  # 0.005 m: 10 levels
        " ████ █",  # 0.004 m: 8 levels, one full row
    ]
    styles = [str(s.style) for s in rows[3].spans if rows[3].plain[s.start : s.end] == "▂"]
    assert styles == ["green"]
    assert [str(s.style) for s in rows[4].spans if s.start == 6] == ["grey50"]  # not armed yet
    top_red = [s.start for s in rows[0].spans if "red" in str(s.style) and rows[0].plain[s.start] != " "]
    assert top_red == [4]  # only the clipped 0.05 m column reaches the top row
    assert [s.start for s in rows[1].spans if "red" in str(s.style) and rows[1].plain[s.start] != " "] == [3, 4]
    assert THRESHOLD_MARK in rows[2].plain


def test_frame_shows_the_numbers_of_the_messages() -> None:
    state = _fed_state()
    text = _text(render(state, wall_s=500.0 + 39 * 0.05, spark_columns=40))
    k = 39
    assert "sim time         1003.9 s" in text
    assert "13.000 m (truth)" in text
    assert "+0.0260 m/s" in text  # -(p . v)/|p| = 0.338 / 13
    assert "[-12.000, +0.000, -5.000] m" in text
    assert f"‖r‖ {0.0005 * k:.4f} m = {0.0005 * k / THRESHOLD_M:.2f} J_T" in text
    assert "J_T               0.0135 m" in text
    assert "● FAULT DETECTED" in text and "since" not in text  # never seen undetected: no onset claimed
    assert "thruster 3 confirmed" in text and "(3, 3, 1)" in text
    assert "thruster 3 stuck_at 0.5, 1000.0–1060.0 s: ACTIVE" in text
    assert "real-time factor  2.0×" in text
    assert "40 /clock, 40 FDI statuses received" in text
    assert "2 J_T 0.0270 m" in text
    # what the producer's sequential scheme computes: 1.5 k against h = 20, the stuck-at estimate, the scores
    statistic = 1.5 * k
    flat = _flat(text)
    assert f"statistic {statistic:.4g} = {statistic / STATISTIC_THRESHOLD:.2f} h (h 20)" in flat
    assert "declared by sequential" in flat
    assert f"estimate stuck_at, c = {MAGNITUDE:.3f}, onset {ONSET_ESTIMATE_S:.1f} s" in flat
    assert "sequential statistic against its threshold h, log scale" in text and "100 h 2000" in text
    scores = next(line for line in text.splitlines() if "excess" in line)
    assert [float(v) for v in scores.split()[3::2]] == [i + 0.5 * k for i in range(8)]  # bar, value, bar, value...
    assert "deficit" in text and text.count("0.25") == 8
    # the sparkline: 20 bins of 0.5 s; bin b holds steps 5b..5b+4, ‖r‖ max 0.0005 (5b+4) m
    assert state.history.columns(12)[:4] == [None] * 4  # steps 0..39 fill 8 bins of 5 steps
    rows = spark_rows(state.history.columns(8), THRESHOLD_M)
    assert all(row.plain in text for row in rows)
    tops = [round(0.0005 * (5 * b + 4) / (2 * THRESHOLD_M) * 40) for b in range(8)]
    assert [sum(" ▁▂▃▄▅▆▇█".index(r.plain[b]) for r in rows if r.plain[b] != THRESHOLD_MARK) for b in range(8)] == tops


def test_detection_onset_is_shown_only_when_seen() -> None:
    state = ViewState(domain_id=3)
    state.on_status(_status(1200.0, 0.004))
    state.on_status(_status(1200.1, 0.02, detected=True))
    state.on_status(_status(1200.2, 0.03, detected=True))
    text = _text(render(state, wall_s=0.0))
    assert "● FAULT DETECTED (since 1200.1 s)" in text
    assert "‖r‖ 0.0300 m = 2.22 J_T" in text
    assert "waiting for /clock on ROS domain 3" in text
    assert any(line.split()[1:3] == ["isolated", "none"] for line in text.splitlines())


def test_nav_gives_range_and_closing_speed_without_truth() -> None:
    state = ViewState(domain_id=1)
    for k in range(40):  # approaching along +x at 0.05 m/s; y_m is the target seen from the chaser
        state.on_nav(T0_NS + k * STEP_NS, [15.0 - 0.005 * k, 0.3, 0.4])
    assert state.range_source == "NAV"
    assert state.range_m == pytest.approx(np.linalg.norm([15.0 - 0.005 * 39, 0.3, 0.4]))
    assert state.closing_mps == pytest.approx(0.05, rel=2e-3)  # range differs from x by 0.03 %
    state.on_relative(POSITION_M, VELOCITY_MPS)
    state.on_nav(T0_NS + 40 * STEP_NS, [1.0, 0.0, 0.0])  # truth heard: NAV no longer used
    assert state.range_m == pytest.approx(13.0) and state.range_source == "truth"


def test_sim_time_going_back_starts_afresh() -> None:
    state = _fed_state()
    state.on_clock(T0_NS - 10 * STEP_NS, 600.0)  # a new run on the domain
    assert state.clocks == 1 and state.statuses == 0 and state.status is None and state.range_m is None
    assert state.history.columns(3) == [None, None, None]
    assert state.sim_time_s == pytest.approx(999.0)


def test_status_view_names_the_validity_and_fault_view_the_kind() -> None:
    msg = status_for(3)
    msg.validity = FdiStatus.REJECTED_NAV_INVALID
    view = status_view(msg)
    assert view.validity == "REJECTED_NAV_INVALID" and view.t_s == pytest.approx(1000.3)
    assert view.sigma == (3, 3, 1) and view.residual_norm_m == pytest.approx(0.0015)
    fault = fault_view(_fault_msg())
    assert (fault.thruster, fault.kind, fault.value, fault.active) == (3, "stuck_at", 0.5, True)
    assert spark_columns_for(100) == 76 and spark_columns_for(20) == 10


def test_leased_domains_finds_a_held_lease_and_its_holder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(domain, "LOCK_DIR", tmp_path)
    assert domain.leased_domains(tmp_path) == []
    lease = domain.DomainLease()
    try:
        (tmp_path / "7.lock").touch()  # a lease file nobody holds
        found = domain.leased_domains(tmp_path)
        assert [(h.domain_id, h.pid) for h in found] == [(lease.domain_id, os.getpid())]
        assert "pytest" in found[0].command
    finally:
        lease.release()
    assert domain.leased_domains(tmp_path) == []


def test_frame_is_saved_as_svg_and_png(tmp_path: Path) -> None:
    frame = render(_fed_state(), wall_s=502.0, spark_columns=40)
    save_frame(frame, tmp_path / "f.svg", 100)
    svg = (tmp_path / "f.svg").read_text()
    assert svg.startswith("<svg") and "13.000" in svg and "msr-dashboard" in svg
    assert "Fira Code" in svg and "url(" not in svg.replace("url(#", "")  # no web font to download
    save_frame(frame, tmp_path / "f.png", 100)
    img = mpimg.imread(tmp_path / "f.png")
    lines = len(_text(frame).splitlines())
    assert img.shape[0] == pytest.approx(round((lines + 2) * 1.17 * 11 * 2), abs=2)  # 144 dpi: 2 px per point
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.45) & (img[..., 2] < 0.45)
    assert red.sum() > 500  # the detection flag and the sparkline's bars above J_T are drawn in red


def _sample(**scheme: object) -> FdiSample:
    """A detected status with thruster 2 confirmed; ``scheme`` sets the scheme's fields (paper-only without)."""
    values: dict[str, object] = {
        "t_s": math.nan,
        "residual": np.zeros(3),
        "residual_norm": 0.02,
        "threshold": THRESHOLD_M,
        "detected": True,
        "sigma": (2, 2, 2),
        "isolated_thruster": 2,
        "confirmed": True,
        "correlations": np.zeros(8),
        "validity": 0,
        "armed": True,
        "detected_by": DETECTED_BY_THRESHOLD,
    }
    values.update(scheme)
    return FdiSample(**values)  # type: ignore[arg-type]


GLR_SCHEME = {
    "statistic": 350.0,
    "statistic_threshold": 20.0,
    "detected_by": DETECTED_BY_SEQUENTIAL,
    "fault_kind": FaultTruth.TYPE_LOSS_OF_EFFICIENCY,
    "magnitude": 0.4,
    "onset_estimate_s": 1199.6,
    "excess_scores": np.array([0.0, 3.0, 0, 0, 0, 0, 0, 0]),
    "deficit_scores": np.array([0.0, 350.0, 0, 0, 0, 0, 1.5, 0]),
}


def test_a_status_message_carries_the_schemes_fields_into_the_view() -> None:
    view = status_view(status_for(10))
    assert (view.statistic, view.statistic_threshold) == (15.0, STATISTIC_THRESHOLD)
    assert (view.detected_by, view.fault_kind) == (FdiStatus.DETECTED_BY_SEQUENTIAL, FaultTruth.TYPE_STUCK_AT)
    assert (view.magnitude, view.onset_estimate_s) == (MAGNITUDE, ONSET_ESTIMATE_S)
    assert view.excess_scores == tuple(i + 5.0 for i in range(8)) and view.deficit_scores == (0.25,) * 8
    assert view.has_sequential_test and view.has_scores


def test_a_glr_status_shows_its_kind_magnitude_and_onset_and_the_leading_score() -> None:
    state = ViewState(domain_id=2)
    state.on_status(sample_view(_sample(**GLR_SCHEME), 1201.0))
    frame = render(state, wall_s=0.0, spark_columns=40)
    text = _flat(_text(frame))
    assert "estimate loss_of_efficiency, ψ = 0.400, onset 1199.6 s" in text
    assert "statistic 350 = 17.50 h (h 20)" in text and "declared by sequential" in text
    assert "█ 350" in text and "▁ 3" in text and "▁ 1.5" in text  # bars: shares of the largest; 3/350 still shows
    console = Console(record=True, width=100, file=io.StringIO(), force_terminal=True, color_system="truecolor")
    console.print(frame)
    lead = [seg for line in console.render_lines(frame) for seg in line if "350" in seg.text and "█" in seg.text]
    assert lead and all(seg.style is not None and seg.style.bold and seg.style.color.name == "red" for seg in lead)
    # a large ratio reads in 3 significant digits, not as a long fixed-point number
    state.on_status(sample_view(_sample(**{**GLR_SCHEME, "statistic": 41_000.0}), 1201.1))
    assert "4.1e+04 = 2.05e+03 h" in _text(render(state, wall_s=0.0))


def test_a_paper_only_status_greys_the_sequential_test_and_hides_its_panels() -> None:
    state = ViewState(domain_id=2)
    state.on_status(sample_view(_sample(), 1201.0))  # statistic NaN, kind 0, scores zero: the paper's scheme
    text = _flat(_text(render(state, wall_s=0.0, spark_columns=40)))
    assert "statistic none (this scheme has no sequential test)" in text
    assert "declared by test (32)" in text and "estimate none" in text
    assert "sequential statistic against" not in text and "hypothesis scores" not in text and "nan" not in text
    assert state.statistic_history.columns(3) == [None] * 3
    # a message that never set the fields (zeros, not NaN) reads the same
    zeros = _sample(statistic=0.0, statistic_threshold=0.0, detected_by=0)
    state.on_status(sample_view(zeros, 1201.1))
    text = _flat(_text(render(state, wall_s=0.0)))
    assert "none (this scheme has no sequential test)" in text and "declared by —" in text


def test_a_scheme_without_the_threshold_test_has_no_j_t_sparkline() -> None:
    state = ViewState(domain_id=2)
    state.on_status(sample_view(_sample(threshold=math.nan, **GLR_SCHEME), 1201.0))
    text = _flat(_text(render(state, wall_s=0.0, spark_columns=40)))
    assert "‖r‖ against J_T: this scheme has no threshold test (32)" in text
    assert "J_T — " in text and "nan" not in text and "residual ‖r‖ 0.0200 m validity" in text
    assert "sequential statistic against its threshold h" in text


def test_statistic_sparkline_is_log_scale_with_h_in_the_middle() -> None:
    h = 20.0  # 5 rows of 8 levels over 4 decades: 10 levels per decade, h at 20 levels
    cols = [(h / 100, True), (h / 10, True), (h, True), (10 * h, True), (1e6, True), (0.0, True), (1e-9, False)]
    rows = spark_rows(cols, h, log_decades=STATISTIC_DECADES)
    levels = [sum(" ▁▂▃▄▅▆▇█".index(r.plain[c]) for r in rows if r.plain[c] != THRESHOLD_MARK) for c in range(7)]
    assert levels == [1, 10, 20, 30, 40, 0, 1]  # below scale but positive: one level, never invisible
    assert [str(s.style) for s in rows[2].spans if s.start == 2] == ["bold red"]  # h reached
    assert [str(s.style) for s in rows[4].spans if s.start == 6] == ["grey50"]  # not armed yet
    assert spark_rows([(5.0, True)], math.nan, log_decades=2.0)[4].plain == " "  # no threshold: nothing drawn


def test_foxglove_scheme_message_names_the_codes_and_writes_nan_as_null() -> None:
    fault = Fault(thruster=2, type=FaultType.LOSS_OF_EFFICIENCY, onset_s=1200.0, duration_s=60.0, value=0.5)
    msg = foxglove_relay.scheme_message(_sample(**GLR_SCHEME), fault)
    assert set(msg) == set(foxglove_relay.SCHEME_SCHEMA["properties"])
    assert (msg["detected_by"], msg["fault_kind"], msg["magnitude_symbol"]) == (
        "sequential test",
        "loss_of_efficiency",
        "ψ",
    )
    assert (msg["magnitude"], msg["onset_estimate_s"], msg["statistic_over_threshold"]) == (0.4, 1199.6, 17.5)
    assert msg["residual_over_threshold"] == pytest.approx(0.02 / THRESHOLD_M)
    assert msg["deficit_scores"][1] == 350.0 and msg["truth_magnitude"] == 0.5 and msg["truth_thruster"] == 2
    assert msg["versus_truth"] == (
        "estimated loss_of_efficiency, ψ = 0.400, onset 1199.6 s; truth loss_of_efficiency, ψ = 0.500, "
        "onset 1200.0 s (kind right, ψ error -0.100, onset error -0.40 s)"
    )
    paper = foxglove_relay.scheme_message(_sample(excess_scores=np.full(8, np.nan)), None)
    json.dumps(paper, allow_nan=False)  # JSON has no NaN: every missing value is null
    assert paper["statistic"] is None and paper["statistic_threshold"] is None and paper["magnitude"] is None
    assert paper["excess_scores"] == [None] * 8 and paper["fault_kind"] == "none" and paper["truth_kind"] == "none"
    assert (paper["detected_by"], paper["estimate"]) == ("threshold test (32)", "none")


def test_foxglove_layout_plots_only_fields_that_exist(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "layout.json"
    assert foxglove_relay.main(["--layout", str(out)]) == 0  # no domain joined, no run needed
    assert f"layout written to {out}" in capsys.readouterr().err
    layout = json.loads(out.read_text())
    paths = []

    def walk(node: object) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("value", "topicPath") and isinstance(value, str) and value.startswith("/"):
                    paths.append(value)
                walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(layout)
    fields = {
        topics.FDI_STATUS: set(FdiStatus.get_fields_and_field_types()),
        foxglove_relay.SCHEME_TOPIC: set(foxglove_relay.SCHEME_SCHEMA["properties"]),
        topics.FDIR_COMMAND: set(FdirCommand.get_fields_and_field_types()),
    }
    plotted = set()
    for path in paths:
        topic, _, field = path.partition(".")
        assert topic in fields, path
        if field:
            name = field.split("[")[0]
            assert name in fields[topic], path
            plotted.add(name)
    new_fields = {"statistic", "statistic_threshold", "excess_scores", "deficit_scores", "magnitude"}
    assert new_fields <= plotted and {"residual_norm", "threshold", "detected_by", "fault_kind"} <= plotted
    assert f"{topics.FDIR_COMMAND}.mode" in paths and f"{topics.FDIR_COMMAND}.branch" in paths


def test_a_closed_loop_frame_shows_the_recoverys_mode_branch_valves_and_last_action() -> None:
    state = _fed_state()
    open_loop = _flat(_text(render(state, wall_s=502.0)))
    assert "recovery" not in open_loop and "valves closed" not in open_loop and "branch" not in open_loop
    state.on_recovery(recovery_view(wire.fdir_decision(_decision_msg(1003.7, switched=False))))
    text = _flat(_text(render(state, wall_s=502.0)))
    assert "recovery nominal branch A (T1–T8)" in text and "valves closed none channels 8 of 8" in text
    assert "recovery: no action yet" in text and "1 recovery decisions received" in text
    state.on_recovery(
        recovery_view(wire.fdir_decision(_decision_msg(1003.8, True, ACTION_SWITCH_BRANCH, SWITCH_REASON)))
    )
    state.on_recovery(recovery_view(wire.fdir_decision(_decision_msg(1003.9, switched=True))))  # acts no more
    assert state.recovery.action == "none" and state.last_action.t_s == pytest.approx(1003.8)
    text = _flat(_text(render(state, wall_s=502.0), width=140))
    assert "recovery reconfigured branch B (T9–T16)" in text and "valves closed 1 channels 8 of 8" in text
    assert f"last action switch_branch at 1003.8 s (thruster 1): {SWITCH_REASON}" in text
    assert "40 /clock, 40 FDI statuses, 3 recovery decisions received" in text
    state.on_clock(T0_NS - 10 * STEP_NS, 600.0)  # a new run on the domain: open loop until a decision is heard
    assert state.recovery is None and state.last_action is None and state.decisions == 0


def test_recovery_view_names_the_codes_as_result_json_does() -> None:
    msg = _decision_msg(1201.9, True, ACTION_SWITCH_BRANCH, SWITCH_REASON)
    msg.channel_available = [True] * 7 + [False]
    msg.valve_closed = [True, False, True] + [False] * 13
    view = recovery_view(wire.fdir_decision(msg))
    assert (view.t_s, view.mode, view.action, view.branch) == (
        pytest.approx(1201.9),
        "reconfigured",
        "switch_branch",
        "B",
    )
    assert view.valves_closed == (1, 3) and view.channels_available == 7 and view.isolated_thruster == 1
    msg.mode, msg.action, msg.branch = FdirCommand.MODE_CAM, FdirCommand.ACTION_CAM, BRANCH_A
    cam = recovery_view(wire.fdir_decision(msg))
    assert (cam.mode, cam.action, cam.branch) == ("cam", "cam", "A")


def test_foxglove_relays_the_recoverys_topics_with_their_schemas_at_their_stamps() -> None:
    relayed = {t.name: t for t in topics.TOPICS}  # the relay subscribes to every topic of the table
    for name, type_name, lines in (
        (
            topics.FDIR_COMMAND,
            "msr_interfaces/msg/FdirCommand",
            ["uint8 ACTION_SWITCH_BRANCH=1", "bool[] valve_closed"],
        ),
        (topics.VALVE_STATE, "msr_interfaces/msg/ValveState", ["bool[] open", "uint8 branch"]),
    ):
        assert relayed[name].type == type_name
        channel = foxglove_relay.channel_for(relayed[name])
        assert channel.topic() == name and channel.message_encoding == "cdr"
        schema = channel.schema()
        assert (schema.name, schema.encoding) == (type_name, "ros2msg")
        assert all(line in schema.data.decode().splitlines() for line in lines), schema.data.decode()
    decision = serialize_message(_decision_msg(1201.9, True, ACTION_SWITCH_BRANCH, SWITCH_REASON))
    valves = serialize_message(wire.fill_valve_state(ValveState(), [False] + [True] * 15, BRANCH_B, 1_202_000_000_000))
    # log time: the message's own stamp, not the latest /clock (here 0)
    assert foxglove_relay.log_time_ns("msr_interfaces/msg/FdirCommand", decision, 0) == 1_201_900_000_000
    assert foxglove_relay.log_time_ns("msr_interfaces/msg/ValveState", valves, 0) == 1_202_000_000_000
