"""The wire layer: stamps, and every record surviving its message both ways, rclpy messages and plain objects."""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from msr_common import wire
from msr_common.samples import (
    ACTION_SWITCH_BRANCH,
    BRANCH_B,
    MODE_RECONFIGURED,
    CommandSample,
    FdirDecision,
    FdiSample,
    FdiTrace,
    NavSample,
    Truth,
)
from msr_common.scenario import Fault, FaultType
from msr_interfaces.msg import FaultTruth, FdirCommand, ValveState
from msr_ros.convert import command_to_msgs, fault_truth_to_msg, nav_to_msg, stamp, status_to_msg, truth_to_msgs

RNG = np.random.default_rng(7)


def test_stamps_are_whole_nanoseconds_both_ways() -> None:
    assert wire.to_ns(1200.1) == 1_200_100_000_000
    assert wire.through_stamp(0.1 * 3) == 0.3  # 0.30000000000000004 comes back as 0.3
    t = stamp(wire.to_ns(1234.5678))
    assert (t.sec, t.nanosec) == (1234, 567_800_000)
    assert wire.stamp_ns(t) == 1_234_567_800_000 and wire.stamp_s(t) == 1234.5678
    plain = wire.fill_stamp(SimpleNamespace(sec=0, nanosec=0), 5 * wire.NS + 7)
    assert (plain.sec, plain.nanosec) == (5, 7)


def test_the_fault_type_codes_are_the_messages_constants() -> None:
    assert wire.FAULT_TYPE_CODES == {
        FaultType.STUCK_OPEN: FaultTruth.TYPE_STUCK_OPEN,
        FaultType.STUCK_CLOSED: FaultTruth.TYPE_STUCK_CLOSED,
        FaultType.STUCK_AT: FaultTruth.TYPE_STUCK_AT,
        FaultType.LOSS_OF_EFFICIENCY: FaultTruth.TYPE_LOSS_OF_EFFICIENCY,
    }
    assert FaultTruth.TYPE_NONE not in wire.FAULT_TYPES


def _wire(msg: object) -> object:
    """``msg`` through CDR, as a bag or a subscriber gets it."""
    return deserialize_message(serialize_message(msg), type(msg))


def test_truth_nav_and_command_records_survive_their_messages() -> None:
    truth = Truth(12.3, *(RNG.normal(size=n) for n in (3, 3, 4, 3, 4, 3, 3)))
    rel, tgt = truth_to_msgs(truth, wire.to_ns(truth.t_s))
    back = wire.truth(_wire(rel), _wire(tgt))
    for name in Truth.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(back, name), getattr(truth, name), err_msg=name)

    nav = NavSample(12.3, 12.1, RNG.normal(size=3), RNG.normal(size=4), RNG.normal(size=4), valid=False)
    back_nav = wire.nav_sample(_wire(nav_to_msg(nav)))
    for name in NavSample.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(back_nav, name), getattr(nav, name), err_msg=name)

    cmd = CommandSample(
        12.3, RNG.random(8), RNG.random(8), 0.041, RNG.random(8), RNG.normal(size=3), RNG.normal(size=3)
    )
    msg, wrench = command_to_msgs(cmd)
    back_cmd = wire.command_sample(_wire(msg))
    for name in ("t_s", "open_rates", "on_times_s", "delay_s", "rise_times_s"):
        np.testing.assert_array_equal(getattr(back_cmd, name), getattr(cmd, name), err_msg=name)
    assert not back_cmd.force_body_n.any() and not back_cmd.torque_body_nm.any()  # the wrench travels apart
    np.testing.assert_array_equal(wire.vec3(wrench.wrench.force), cmd.force_body_n)
    assert wrench.header.stamp == msg.header.stamp


def _status(k: int) -> FdiSample:
    return FdiSample(
        t_s=0.1 * k - 0.2,
        residual=RNG.normal(size=3),
        residual_norm=float(k),
        threshold=0.0135,
        detected=k > 2,
        sigma=(k, 2, 1),
        isolated_thruster=3 if k > 3 else 0,
        confirmed=k > 3,
        correlations=RNG.normal(size=8),
        validity=k % 2,
        candidate=4,
        armed=k > 1,
        statistic=math.nan if k == 0 else 7.5 * k,  # NaN (no statistic) must survive too
        statistic_threshold=20.0,
        detected_by=2 if k > 2 else 0,
        fault_kind=k % 5,
        magnitude=math.nan if k < 3 else 0.25 * k,
        onset_estimate_s=math.nan if k < 3 else 0.1 * k - 1.0,
        excess_scores=RNG.normal(size=8),
        deficit_scores=RNG.normal(size=8),
    )


def test_fdi_statuses_decode_to_the_trace_of_their_records() -> None:
    samples = [_status(k) for k in range(5)]
    t = [wire.through_stamp(0.1 * k) for k in range(5)]
    msgs = [_wire(status_to_msg(s, wire.to_ns(tk))) for s, tk in zip(samples, t, strict=True)]
    from_msgs, from_samples = wire.fdi_trace(msgs), FdiTrace.from_samples(samples, t)
    assert from_msgs.candidate is None and list(from_samples.candidate) == [4] * 5
    record_only = ("candidate", "measurement_t_s", "detection_time_s", "isolation_time_s")
    assert all(getattr(from_msgs, name) is None for name in record_only)
    for k, record in enumerate(samples):  # a trace of records gives the records back, field by field
        for name, value in vars(from_samples.sample(k)).items():
            np.testing.assert_array_equal(value, getattr(record, name), err_msg=f"{name} of status {k}")
            assert type(value) is type(getattr(record, name)), name
    with pytest.raises(ValueError, match="lacks candidate"):
        from_msgs.sample(0)
    for name in FdiTrace.__dataclass_fields__:
        if name not in record_only:
            np.testing.assert_array_equal(getattr(from_msgs, name), getattr(from_samples, name), err_msg=name)
    assert from_msgs.sigma.shape == (5, 3) and from_msgs.correlations.shape == (5, 8)
    assert from_msgs.excess_scores.shape == from_msgs.deficit_scores.shape == (5, 8)
    one = wire.fdi_sample(msgs[4])
    assert math.isnan(one.t_s) and one.sigma == (4, 2, 1) and one.isolated_thruster == 3 and one.armed
    assert (one.statistic, one.detected_by, one.fault_kind, one.magnitude) == (30.0, 2, 4, 1.0)
    assert math.isnan(wire.fdi_sample(msgs[0]).statistic) and math.isnan(wire.fdi_sample(msgs[0]).magnitude)
    with pytest.raises(ValueError, match="one time per status"):
        FdiTrace.from_samples(samples, t[:4])


def test_fault_truth_decodes_to_the_scenario_fault() -> None:
    state = SimpleNamespace(thruster=2, type="stuck_at", value=0.4, onset_s=1200.0, end_s=1260.0, active=True)
    msg = _wire(fault_truth_to_msg(state, wire.to_ns(1230.0)))
    assert msg.fault_type == FaultTruth.TYPE_STUCK_AT and msg.active and wire.stamp_s(msg.header.stamp) == 1230.0
    assert wire.fault(msg) == Fault(thruster=2, type=FaultType.STUCK_AT, onset_s=1200.0, duration_s=60.0, value=0.4)
    none = _wire(fault_truth_to_msg(None, 0))
    assert none.thruster == 0 and wire.fault(none) is None
    msg.fault_type = 9
    with pytest.raises(ValueError, match="fault_type=9"):
        wire.fault(msg)


def test_a_recovery_decision_survives_its_message_and_the_valve_state_fills_its_own() -> None:
    closed = np.zeros(16, dtype=bool)
    closed[[2, 11]] = True
    available = np.ones(8, dtype=bool)
    available[2] = False
    d = FdirDecision(
        24.9, MODE_RECONFIGURED, ACTION_SWITCH_BRANCH, BRANCH_B, available, closed, 3, "confirmed isolation of 3"
    )
    assert (FdirCommand.MODE_RECONFIGURED, FdirCommand.ACTION_SWITCH_BRANCH) == (
        MODE_RECONFIGURED,
        ACTION_SWITCH_BRANCH,
    )
    m = deserialize_message(serialize_message(wire.fill_fdir_command(FdirCommand(), d)), FdirCommand)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (24, 900_000_000)
    back = wire.fdir_decision(m)
    assert (back.t_s, back.mode, back.action, back.branch, back.isolated_thruster, back.reason) == (
        24.9, MODE_RECONFIGURED, ACTION_SWITCH_BRANCH, BRANCH_B, 3, "confirmed isolation of 3",
    )  # fmt: skip
    assert back.channel_available.tolist() == available.tolist() and back.valve_closed.tolist() == closed.tolist()
    assert back.valve_closed.dtype == np.bool_
    v = wire.fill_valve_state(ValveState(), ~closed, BRANCH_B, wire.to_ns(25.0))
    v = deserialize_message(serialize_message(v), ValveState)
    assert list(v.open) == (~closed).tolist() and v.branch == 1 and v.header.stamp.sec == 25


def test_wire_imports_no_ros() -> None:
    code = "import sys, msr_common.wire; print(sorted(m for m in sys.modules if m.split('.')[0] in "
    code += "('rclpy', 'rosidl_runtime_py', 'msr_interfaces', 'builtin_interfaces', 'msr_ros')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
