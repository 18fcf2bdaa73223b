"""The dashboard's state and frame, without ROS traffic: known messages in, numbers on screen."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest
from live_producer import POSITION_M, STEP_NS, T0_NS, THRESHOLD_M, VELOCITY_MPS, status_for
from matplotlib import image as mpimg
from rich.console import Console

from msr_interfaces.msg import FaultTruth, FdiStatus
from msr_orchestrator.graph import domain
from msr_orchestrator.live.dashboard import fault_view, spark_columns_for, status_view
from msr_orchestrator.live.view_state import (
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
