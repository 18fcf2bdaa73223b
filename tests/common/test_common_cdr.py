"""The CDR codec: its bytes are rclpy's of the message :mod:`msr_common.wire` fills, and its decoding is wire's.

rclpy leaves the alignment padding of a serialized message uninitialised (its bytes change from process to
process), so bytes are compared outside the padding, and the codec's padding must be zero. Where the
padding and the primitives lie is worked out here independently of the codec, by walking the message
type's fields as rosidl generated them from the ``.msg`` definitions.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from msr_common import cdr, topics, wire
from msr_common.samples import CommandSample, FdiSample, NavSample, Truth
from msr_interfaces.msg import FaultTruth, FdiStatus, NavSolution, ThrusterCommand
from msr_orchestrator.studies.bare_chain import SIZES
from msr_ros.convert import command_to_msgs, fault_truth_to_msg, nav_to_msg, stamp, status_to_msg, truth_to_msgs
from msr_ros.msgdefs import import_type

RNG = np.random.default_rng(20261217)
SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -1.7976931348623157e308)
PRIMITIVE_SIZES = {"double": 8, "int32": 4, "uint32": 4, "uint8": 1, "octet": 1, "boolean": 1}


# ------------------------------------------------------------------ a reference layout walker


def _layout(msg: Any) -> tuple[int, list[tuple[int, int]], set[int]]:
    """(payload size, [(offset, size)] of every primitive incl. string and sequence lengths, padding offsets)
    of ``msg``'s CDR, offsets counted from after the encapsulation header."""
    prims: list[tuple[int, int]] = []
    pads: set[int] = set()
    offset = 0

    def primitive(size: int) -> None:
        nonlocal offset
        pads.update(range(offset, offset + (-offset % size)))
        offset += -offset % size
        prims.append((offset, size))
        offset += size

    def walk(value: Any, type_name: str) -> None:
        nonlocal offset
        array = re.fullmatch(r"(.+)\[(\d+)\]", type_name)
        sequence = re.fullmatch(r"sequence<(.+)>", type_name)
        if array or sequence:
            if sequence:
                primitive(4)
            for item in value:
                walk(item, (array or sequence).group(1))
        elif type_name == "string":
            primitive(4)
            offset += len(value.encode()) + 1
        elif type_name in PRIMITIVE_SIZES:
            primitive(PRIMITIVE_SIZES[type_name])
        else:
            pkg, name = type_name.split("/")
            assert isinstance(value, import_type(f"{pkg}/msg/{name}")), type_name
            for field, field_type in type(value).get_fields_and_field_types().items():
                walk(getattr(value, field), field_type)

    walk(msg, f"{type(msg).__module__.split('.')[0]}/{type(msg).__name__}")
    return offset, prims, pads


def assert_same_cdr(codec: bytes, msg: Any) -> None:
    """``codec`` is rclpy's serialization of ``msg`` byte for byte, but for its padding, which is zero."""
    ref = serialize_message(msg)
    size, _, pads = _layout(msg)
    assert len(codec) == len(ref) == 4 + size, type(msg).__name__
    assert codec[:4] == cdr.ENCAPSULATION == ref[:4]
    differ = [i for i in range(size) if codec[4 + i] != ref[4 + i] and i not in pads]
    assert differ == [], f"{type(msg).__name__}: bytes differ at payload offsets {differ}"
    assert [codec[4 + i] for i in sorted(pads)] == [0] * len(pads), type(msg).__name__


def big_endian(data: bytes, msg: Any) -> bytes:
    """The big-endian CDR of ``msg`` whose little-endian CDR is ``data``."""
    out = bytearray(data)
    out[:4] = b"\x00\x00\x00\x00"
    for offset, size in _layout(msg)[1]:
        out[4 + offset : 4 + offset + size] = data[4 + offset : 4 + offset + size][::-1]
    return bytes(out)


# ---------------------------------------------------------------------------- random records


def _floats(n: int, finite: bool = False) -> np.ndarray:
    """``n`` float64 over many magnitudes, some of them special values (NaN, infinities, signed zeros...)."""
    v = RNG.normal(size=n) * 10.0 ** RNG.integers(-6, 7, size=n)
    special = RNG.random(n) < (0.0 if finite else 0.2)
    v[special] = RNG.choice(SPECIAL, size=int(special.sum()))
    return v


def _time_s() -> float:
    return float(RNG.choice([0.0, -0.1, -1234.5678, 0.3, 1399.9, 12345.000000001, 1e-9]))


def _truth() -> Truth:
    return Truth(_time_s(), *(_floats(n) for n in (3, 3, 4, 3, 4, 3, 3)))


def _nav() -> NavSample:
    return NavSample(_time_s(), _time_s(), _floats(3), _floats(4), _floats(4), valid=bool(RNG.random() < 0.5))


def _command() -> CommandSample:
    return CommandSample(_time_s(), _floats(8), _floats(8), float(_floats(1)[0]), _floats(8), _floats(3), _floats(3))


def _status(finite: bool = False) -> FdiSample:
    def floats(n: int) -> np.ndarray:
        return _floats(n, finite)

    def one() -> float:
        return float(_floats(1, finite)[0])

    return FdiSample(
        t_s=_time_s(),
        residual=floats(3),
        residual_norm=one(),
        threshold=one(),
        detected=bool(RNG.random() < 0.5),
        sigma=tuple(int(j) for j in RNG.integers(0, 9, size=3)),
        isolated_thruster=int(RNG.integers(0, 9)),
        confirmed=bool(RNG.random() < 0.5),
        correlations=floats(8),
        validity=int(RNG.integers(0, 7)),
        armed=bool(RNG.random() < 0.5),
        statistic=one(),
        statistic_threshold=one(),
        detected_by=int(RNG.integers(0, 3)),
        fault_kind=int(RNG.integers(0, 5)),
        magnitude=one(),
        onset_estimate_s=one(),
        excess_scores=floats(8),
        deficit_scores=floats(8),
    )


def _fault() -> SimpleNamespace:
    kind = str(RNG.choice(["stuck_open", "stuck_closed", "stuck_at", "loss_of_efficiency"]))
    value = None if kind in ("stuck_open", "stuck_closed") else float(RNG.random())
    onset = float(RNG.uniform(0, 1400))
    return SimpleNamespace(
        thruster=int(RNG.integers(1, 9)), type=kind, value=value, onset_s=onset, end_s=onset + 60.0, active=True
    )


def _t_ns() -> int:
    return wire.to_ns(_time_s())


CASES = range(40)


# -------------------------------------------------------------------------- encoding = rclpy's


@pytest.mark.parametrize("case", CASES)
def test_the_codecs_bytes_are_rclpys_of_the_message_wire_fills(case: int) -> None:
    t_ns = _t_ns()
    assert_same_cdr(cdr.encode_clock(t_ns), Clock(clock=stamp(t_ns)))
    truth = _truth()
    for codec, msg in zip(cdr.encode_truth(truth, t_ns), truth_to_msgs(truth, t_ns), strict=True):
        assert_same_cdr(codec, msg)
    fault = _fault() if case % 2 else None
    assert_same_cdr(cdr.encode_fault_truth(fault, t_ns), fault_truth_to_msg(fault, t_ns))
    delivered = _floats(8)
    assert_same_cdr(cdr.encode_delivered(delivered), Float64MultiArray(data=[float(x) for x in delivered]))
    nav = _nav()
    assert_same_cdr(cdr.encode_nav(nav), nav_to_msg(nav))
    cmd = _command()
    msg, wrench = command_to_msgs(cmd)
    assert_same_cdr(cdr.encode_command(cmd), msg)
    assert_same_cdr(cdr.encode_wrench(cmd), wrench)
    status = _status()
    assert_same_cdr(cdr.encode_fdi_status(status, t_ns), status_to_msg(status, t_ns))


def test_the_bare_chain_sizes_are_the_codecs() -> None:
    truth, nav, cmd = _truth(), _nav(), _command()
    rel, tgt = cdr.encode_truth(truth, 0)
    sizes = {
        topics.CLOCK: cdr.encode_clock(0),
        topics.TRUTH_RELATIVE: rel,
        topics.TRUTH_TARGET: tgt,
        topics.FAULT_TRUTH: cdr.encode_fault_truth(None, 0),
        topics.DELIVERED: cdr.encode_delivered(np.zeros(8)),
        topics.NAV_SOLUTION: cdr.encode_nav(nav),
        topics.THRUSTER_COMMAND: cdr.encode_command(cmd),
        topics.WRENCH_COMMAND: cdr.encode_wrench(cmd),
        topics.FDI_STATUS: cdr.encode_fdi_status(_status(), 0),
    }
    assert {t: len(b) for t, b in sizes.items()} == SIZES


# -------------------------------------------------------------------------- decoding = wire's


def _assert_same_record(mine: object, ref: object) -> None:
    for name, value in vars(ref).items():
        np.testing.assert_array_equal(getattr(mine, name), value, err_msg=name)
        assert type(getattr(mine, name)) is type(value), name
        if isinstance(value, np.ndarray):
            assert getattr(mine, name).dtype == value.dtype and getattr(mine, name).shape == value.shape, name


def _both_orders(data: bytes, msg: Any) -> list[bytes]:
    return [data, big_endian(data, msg)]


@pytest.mark.parametrize("case", CASES)
def test_decoding_is_wires_of_the_deserialised_message(case: int) -> None:
    t_ns = _t_ns()
    truth = _truth()
    rel, tgt = truth_to_msgs(truth, t_ns)
    ref_truth = wire.truth(*(deserialize_message(serialize_message(m), Odometry) for m in (rel, tgt)))
    for r, t in zip(_both_orders(serialize_message(rel), rel), _both_orders(serialize_message(tgt), tgt), strict=True):
        _assert_same_record(cdr.decode_truth(r, t), ref_truth)
        assert cdr.stamp_ns(r) == cdr.stamp_ns(t) == t_ns
    _assert_same_record(cdr.decode_truth(*cdr.encode_truth(truth, t_ns)), ref_truth)

    nav = nav_to_msg(_nav())
    ref_nav = wire.nav_sample(deserialize_message(serialize_message(nav), NavSolution))
    for data in _both_orders(serialize_message(nav), nav):
        _assert_same_record(cdr.decode_nav(data), ref_nav)
        assert cdr.stamp_ns(data) == wire.stamp_ns(nav.header.stamp)

    cmd = command_to_msgs(_command())[0]
    ref_cmd = wire.command_sample(deserialize_message(serialize_message(cmd), ThrusterCommand))
    for data in _both_orders(serialize_message(cmd), cmd):
        _assert_same_record(cdr.decode_command(data), ref_cmd)
        assert cdr.stamp_ns(data) == wire.stamp_ns(cmd.header.stamp)


FRAMES = ["", "a", "ab", "abc", "abcd", "abcde", "abcdef", "abcdefg", "a_much_longer_frame_id_than_usual"]
"""Frame ids of every length modulo 8, so the fields after them start at every alignment."""


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("child", FRAMES[:3])
def test_any_frame_id_decodes(frame: str, child: str) -> None:
    rel, tgt = truth_to_msgs(_truth(), _t_ns())
    rel.header.frame_id, rel.child_frame_id, tgt.header.frame_id = frame, child, child
    got = cdr.decode_truth(serialize_message(rel), serialize_message(tgt))
    _assert_same_record(got, wire.truth(rel, tgt))
    for make, decode, ref in (
        (lambda: nav_to_msg(_nav()), cdr.decode_nav, wire.nav_sample),
        (lambda: command_to_msgs(_command())[0], cdr.decode_command, wire.command_sample),
    ):
        msg = make()
        msg.header.frame_id = frame
        for data in _both_orders(serialize_message(msg), msg):
            _assert_same_record(decode(data), ref(msg))


Decoder = Callable[[bytes], object]
DECODERS: list[tuple[Decoder, Callable[[], Any]]] = [
    (cdr.decode_nav, lambda: nav_to_msg(_nav())),
    (cdr.decode_command, lambda: command_to_msgs(_command())[0]),
    (lambda data: cdr.decode_truth(data, data), lambda: truth_to_msgs(_truth(), 0)[0]),
]


@pytest.mark.parametrize(("decode", "make"), DECODERS)
def test_malformed_bytes_are_refused_by_name(decode: Decoder, make: Callable[[], Any]) -> None:
    data = serialize_message(make())
    for cut in (0, 3, 4, 10, 16, len(data) - 1):
        with pytest.raises(cdr.CdrError, match=r"bytes end inside|encapsulation|string of length"):
            decode(data[:cut])
    with pytest.raises(cdr.CdrError, match="encapsulation header 00020000"):
        decode(b"\x00\x02\x00\x00" + data[4:])  # XCDR2 is not what ROS 2 Jazzy's rmw writes
    no_nul = bytearray(data)
    no_nul[4 + 12 + 11] = ord("x")  # where the NUL after the 11 characters of the frame id belongs
    with pytest.raises(cdr.CdrError, match="not NUL-terminated"):
        decode(bytes(no_nul))
    long = bytearray(data)
    long[4 + 8 : 4 + 12] = (10**6).to_bytes(4, "little")
    with pytest.raises(cdr.CdrError, match="string of length 1000000"):
        decode(bytes(long))


def test_stamps_before_zero_and_of_every_stamped_type() -> None:
    for t_ns in (0, 1, -1, -wire.NS, 5 * wire.NS + 7, -1_234_567_800_000):
        assert cdr.stamp_ns(cdr.encode_clock(t_ns)) == t_ns
        assert cdr.stamp_ns(cdr.encode_fault_truth(None, t_ns)) == t_ns
        assert cdr.stamp_ns(cdr.encode_fdi_status(_status(), t_ns)) == t_ns
        msg = deserialize_message(cdr.encode_clock(t_ns), Clock)
        assert wire.stamp_ns(msg.clock) == t_ns and 0 <= msg.clock.nanosec < wire.NS


def test_ros_reads_back_what_the_codec_writes() -> None:
    # NaN compares unequal, so finite contents here: every field of every message as ROS deserialises it
    truth = Truth(1.5, *(RNG.normal(size=n) for n in (3, 3, 4, 3, 4, 3, 3)))
    for data, msg in zip(
        cdr.encode_truth(truth, 15 * wire.NS // 10), truth_to_msgs(truth, 15 * wire.NS // 10), strict=True
    ):
        assert deserialize_message(data, Odometry) == msg
    nav = NavSample(0.3, 0.1, RNG.normal(size=3), RNG.normal(size=4), RNG.normal(size=4), True)
    assert deserialize_message(cdr.encode_nav(nav), NavSolution) == nav_to_msg(nav)
    cmd = CommandSample(0.3, RNG.random(8), RNG.random(8), 0.04, RNG.random(8), RNG.normal(size=3), RNG.normal(size=3))
    assert deserialize_message(cdr.encode_command(cmd), ThrusterCommand) == command_to_msgs(cmd)[0]
    assert deserialize_message(cdr.encode_wrench(cmd), WrenchStamped) == command_to_msgs(cmd)[1]
    status = _status(finite=True)
    assert deserialize_message(cdr.encode_fdi_status(status, 7), FdiStatus) == status_to_msg(status, 7)
    fault = _fault()
    assert deserialize_message(cdr.encode_fault_truth(fault, 9), FaultTruth) == fault_truth_to_msg(fault, 9)


def test_cdr_imports_no_ros() -> None:
    code = "import sys, msr_common.cdr; print(sorted(m for m in sys.modules if m.split('.')[0] in "
    code += "('rclpy', 'rosidl_runtime_py', 'msr_interfaces', 'builtin_interfaces', 'msr_ros', 'std_msgs')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
