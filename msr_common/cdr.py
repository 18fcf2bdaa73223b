"""CDR bytes of the graph's per-step messages, straight from and to the records, without ROS.

The nodes publish these bytes and decode what their raw subscriptions hand over, so no rclpy message
object is built on the hot path. The bytes equal ``rclpy.serialization.serialize_message`` of the
message :mod:`msr_common.wire` fills (tests/common/test_common_cdr.py), so the wire, the bags and
``ros2 topic echo`` see the same messages as before.

The rules are ROS 2's XCDR1 (plain CDR): a 4-byte encapsulation header (``00 01 00 00``, little
endian; ``00 00 00 00`` is big endian), then the fields in definition order, each primitive aligned
to its own size counted from after the header; a string is a uint32 length (NUL included), its bytes
and a NUL; a fixed array has no length, a sequence a uint32 one. Each layout below lists the fields
of its ``.msg`` definition, nested types flattened (``builtin_interfaces/Time`` is ``int32 sec, uint32
nanosec``; a ``std_msgs/Header`` is a Time and the string ``frame_id``).

Encoders write the frame ids :mod:`msr_common.wire` sets. Decoders read any valid CDR of the type
(either byte order, any frame id length; frame ids are skipped, as the wire decoders ignore them),
and refuse truncated or malformed bytes with :class:`CdrError`.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import cache

import numpy as np

from msr_common.samples import CommandSample, FaultSample, FdiSample, NavSample, Truth
from msr_common.scenario import FaultType
from msr_common.wire import FAULT_TYPE_CODES, NS, to_ns, to_s

ENCAPSULATION = b"\x00\x01\x00\x00"
"""CDR_LE with no options: what every ROS 2 publisher of this project writes."""
_BYTE_ORDERS = {b"\x00\x01": "<", b"\x00\x00": ">"}  # CDR_LE, CDR_BE

Token = tuple[str, int]
"""One run of fields: a ``struct`` code and a count. Codes: ``i`` int32, ``I`` uint32, ``d`` float64,
``B`` uint8, ``?`` bool, ``s`` bytes (a string's characters and NUL), ``z`` float64 always zero."""
_SIZE = {"i": 4, "I": 4, "d": 8, "B": 1, "?": 1, "s": 1, "z": 8}
"""Bytes of one field of each code, which is also its alignment."""

STAMP: tuple[Token, ...] = (("i", 1), ("I", 1))
"""``builtin_interfaces/Time``: sec, nanosec."""


class CdrError(ValueError):
    """Bytes that are no valid CDR of the message type asked for."""


def _format(tokens: Sequence[Token], start: int) -> str:
    """``struct`` format (no byte order) of ``tokens`` laid out from payload offset ``start``, padding included.

    Zero float64 (``z``) become pad bytes: all-zero bytes are +0.0, and a decoder skips them.
    """
    out, offset = [], start
    for code, n in tokens:
        pad = -offset % _SIZE[code]
        if pad:
            out.append(f"{pad}x")
        out.append(f"{8 * n}x" if code == "z" else f"{n}{code}")
        offset += pad + n * _SIZE[code]
    return "".join(out)


def _encoder(*tokens: Token) -> struct.Struct:
    """Little-endian ``Struct`` of a whole message: the encapsulation header (one ``4s``), then ``tokens``."""
    return struct.Struct("<4s" + _format(tokens, 0))


@cache
def _decoder(tokens: tuple[Token, ...], order: str, start_mod_8: int) -> struct.Struct:
    """``Struct`` reading ``tokens`` from a payload offset ``start`` with ``start % 8 == start_mod_8``."""
    return struct.Struct(order + _format(tokens, start_mod_8))


def _string(text: str) -> tuple[Token, Token]:
    """Layout of the constant string ``text``: its length, then its bytes and NUL."""
    return ("I", 1), ("s", len(text.encode()) + 1)


def _string_value(text: str) -> tuple[int, bytes]:
    """Pack arguments of the constant string ``text`` (see :func:`_string`)."""
    raw = text.encode() + b"\0"
    return len(raw), raw


def _sec_nsec(t_ns: int) -> tuple[int, int]:
    """``builtin_interfaces/Time`` fields of ``t_ns`` (ns; negative times have sec < 0, 0 <= nanosec < 1e9)."""
    return divmod(int(t_ns), NS)


# ------------------------------------------------------------------------------------ decoding


def _byte_order(data: bytes, type_name: str) -> str:
    order = _BYTE_ORDERS.get(bytes(data[:2]))
    if order is None or len(data) < 4:
        raise CdrError(f"{type_name}: encapsulation header {bytes(data[:4]).hex()} is no plain CDR (00 01 or 00 00)")
    return order


def _unpack(s: struct.Struct, data: bytes, offset: int, type_name: str) -> tuple:
    """``s`` unpacked at payload offset ``offset``; CdrError when the bytes end before it does."""
    if 4 + offset + s.size > len(data):
        raise CdrError(
            f"{type_name}: {len(data)} bytes end inside the message (expected at least {4 + offset + s.size})"
        )
    return s.unpack_from(data, 4 + offset)


def _skip_string(data: bytes, offset: int, order: str, type_name: str) -> int:
    """Payload offset after the string whose length field is at (or aligned after) ``offset``."""
    offset += -offset % 4
    (n,) = _unpack(_decoder((("I", 1),), order, 0), data, offset, type_name)
    end = offset + 4 + n
    if n < 1 or 4 + end > len(data) or data[3 + end] != 0:
        raise CdrError(f"{type_name}: string of length {n} at offset {offset} is not NUL-terminated inside the message")
    return end


def _stamp_ns(data: bytes, order: str, type_name: str) -> int:
    sec, nanosec = _unpack(_decoder(STAMP, order, 0), data, 0, type_name)
    return sec * NS + nanosec


def stamp_ns(data: bytes, type_name: str = "message") -> int:
    """Integer nanoseconds of the ``builtin_interfaces/Time`` a message's payload starts with (its header's stamp)."""
    return _stamp_ns(data, _byte_order(data, type_name), type_name)


def _header(data: bytes, type_name: str) -> tuple[str, int, int]:
    """Byte order, ``header.stamp`` (ns) and the payload offset after ``header.frame_id`` of a stamped message."""
    order = _byte_order(data, type_name)
    return order, _stamp_ns(data, order, type_name), _skip_string(data, 8, order, type_name)


# ------------------------------------------------------------------------------- /clock (Clock)

_CLOCK = _encoder(*STAMP)  # rosgraph_msgs/Clock: builtin_interfaces/Time clock


def encode_clock(t_ns: int) -> bytes:
    """``rosgraph_msgs/Clock`` of sim time ``t_ns`` (ns)."""
    return _CLOCK.pack(ENCAPSULATION, *_sec_nsec(t_ns))


# ------------------------------------------------------------------------------- truth (Odometry)

ODOMETRY_FIXED: tuple[Token, ...] = (("d", 7), ("z", 36), ("d", 6), ("z", 36))
"""``nav_msgs/Odometry`` after its header and ``child_frame_id``: pose.pose (position x y z, orientation x y z
w), pose.covariance (36), twist.twist (linear x y z, angular x y z), twist.covariance (36). The covariances
are zero in what the dynamics publishes, and a decoder skips them."""
_REL_FRAMES = (*_string_value("target_lvlh"), *_string_value("chaser_body"))
_TGT_FRAMES = (*_string_value("mars_inertial"), *_string_value("target_lvlh"))
_REL = _encoder(*STAMP, *_string("target_lvlh"), *_string("chaser_body"), *ODOMETRY_FIXED)
_TGT = _encoder(*STAMP, *_string("mars_inertial"), *_string("target_lvlh"), ("d", 7), ("z", 36), ("d", 3), ("z", 39))
# the target's twist.angular is zero: three more zero float64 before its covariance


def encode_truth(truth: Truth, t_ns: int) -> tuple[bytes, bytes]:
    """The (relative, target) ``nav_msgs/Odometry`` of one truth record, stamped ``t_ns`` (ns).

    As :func:`msr_common.wire.fill_truth`: relative ``target_lvlh`` -> ``chaser_body`` (position, attitude
    body->LVLH, velocity in LVLH, body rate); target ``mars_inertial`` -> ``target_lvlh`` (position, attitude
    LVLH->inertial, velocity, zero angular twist). Covariances are zero.
    """
    sec, nanosec = _sec_nsec(t_ns)
    rel = _REL.pack(
        ENCAPSULATION, sec, nanosec, *_REL_FRAMES, *truth.position_lvlh_m.tolist(), *truth.q_lvlh_body.tolist(),
        *truth.velocity_lvlh_mps.tolist(), *truth.rate_body_radps.tolist(),
    )  # fmt: skip
    tgt = _TGT.pack(
        ENCAPSULATION, sec, nanosec, *_TGT_FRAMES, *truth.target_position_inertial_m.tolist(),
        *truth.q_inertial_lvlh.tolist(), *truth.target_velocity_inertial_mps.tolist(),
    )  # fmt: skip
    return rel, tgt


def _odometry(data: bytes) -> tuple[int, np.ndarray]:
    """Stamp (ns) and the 13 float64 of pose.pose then twist.twist of a ``nav_msgs/Odometry``."""
    name = "nav_msgs/Odometry"
    order, t_ns, offset = _header(data, name)
    offset = _skip_string(data, offset, order, name)  # child_frame_id
    values = _unpack(_decoder(ODOMETRY_FIXED, order, offset % 8), data, offset, name)
    return t_ns, np.array(values, dtype=np.float64)


def decode_truth(relative: bytes, target: bytes) -> Truth:
    """The truth record of a (relative, target) ``nav_msgs/Odometry`` pair, as :func:`msr_common.wire.truth`."""
    t_ns, rel = _odometry(relative)
    tgt = _odometry(target)[1]
    return Truth(
        t_s=to_s(t_ns),
        position_lvlh_m=rel[0:3],
        velocity_lvlh_mps=rel[7:10],
        q_lvlh_body=rel[3:7],
        rate_body_radps=rel[10:13],
        q_inertial_lvlh=tgt[3:7],
        target_position_inertial_m=tgt[0:3],
        target_velocity_inertial_mps=tgt[7:10],
    )


# ------------------------------------------------------------------------------- FaultTruth

FAULT_TRUTH_FIXED: tuple[Token, ...] = (("B", 2), ("d", 3), ("?", 1))
"""``msr_interfaces/FaultTruth`` after its header: thruster, fault_type, value, onset_s, end_s, active."""
_FAULT = _encoder(*STAMP, *_string(""), *FAULT_TRUTH_FIXED)
_NO_FRAME = _string_value("")


def encode_fault_truth(fault: FaultSample | None, t_ns: int) -> bytes:
    """``msr_interfaces/FaultTruth`` stamped ``t_ns`` (ns), as :func:`msr_common.wire.fill_fault_truth`;
    ``None`` (no fault): every field zero."""
    if fault is None:
        return _FAULT.pack(ENCAPSULATION, *_sec_nsec(t_ns), *_NO_FRAME, 0, 0, 0.0, 0.0, 0.0, False)
    return _FAULT.pack(
        ENCAPSULATION, *_sec_nsec(t_ns), *_NO_FRAME, int(fault.thruster), FAULT_TYPE_CODES[FaultType(fault.type)],
        float(fault.value or 0.0), float(fault.onset_s), float(fault.end_s), bool(fault.active),
    )  # fmt: skip


# ------------------------------------------------------------------ delivered (Float64MultiArray)


@cache
def _float64_multi_array(n: int) -> struct.Struct:
    # layout.dim (empty sequence), layout.data_offset, data (sequence of n float64)
    return _encoder(("I", 1), ("I", 1), ("I", 1), ("d", n))


def encode_delivered(fractions: Sequence[float] | np.ndarray) -> bytes:
    """``std_msgs/Float64MultiArray`` of the delivered thrust fractions, no layout dimensions."""
    values = np.asarray(fractions, dtype=np.float64).tolist()
    return _float64_multi_array(len(values)).pack(ENCAPSULATION, 0, 0, len(values), *values)


# ----------------------------------------------------------------------------------- NavSolution

NAV_FIXED: tuple[Token, ...] = (*STAMP, ("d", 11), ("?", 1))
"""``msr_interfaces/NavSolution`` after its header: measurement_stamp, lidar_position_m (x y z),
chaser_attitude (x y z w), target_attitude (x y z w), valid."""
_NAV = _encoder(*STAMP, *_string("target_lvlh"), *NAV_FIXED)
_TARGET_LVLH = _string_value("target_lvlh")


def encode_nav(nav: NavSample) -> bytes:
    """``msr_interfaces/NavSolution`` of a NAV record, as :func:`msr_common.wire.fill_nav`."""
    return _NAV.pack(
        ENCAPSULATION, *_sec_nsec(to_ns(nav.t_s)), *_TARGET_LVLH, *_sec_nsec(to_ns(nav.measurement_t_s)),
        *nav.lidar_position_m.tolist(), *nav.q_chaser.tolist(), *nav.q_target.tolist(), bool(nav.valid),
    )  # fmt: skip


def decode_nav(data: bytes) -> NavSample:
    """The NAV record of an ``msr_interfaces/NavSolution``, as :func:`msr_common.wire.nav_sample`."""
    name = "msr_interfaces/NavSolution"
    order, t_ns, offset = _header(data, name)
    sec, nanosec, *values, valid = _unpack(_decoder(NAV_FIXED, order, offset % 8), data, offset, name)
    v = np.array(values, dtype=np.float64)
    return NavSample(
        t_s=to_s(t_ns),
        measurement_t_s=to_s(sec * NS + nanosec),
        lidar_position_m=v[0:3],
        q_chaser=v[3:7],
        q_target=v[7:11],
        valid=valid,
    )


# ------------------------------------------------------------------- ThrusterCommand and wrench

COMMAND_FIXED: tuple[Token, ...] = (("d", 25),)
"""``msr_interfaces/ThrusterCommand`` after its header: open_rates (8), on_times_s (8), delay_s, rise_times_s (8)."""
_COMMAND = _encoder(*STAMP, *_string("chaser_body"), *COMMAND_FIXED)
_WRENCH = _encoder(*STAMP, *_string("chaser_body"), ("d", 6))  # wrench.force x y z, wrench.torque x y z
_CHASER_BODY = _string_value("chaser_body")


def encode_command(cmd: CommandSample) -> bytes:
    """``msr_interfaces/ThrusterCommand`` of a command record, as :func:`msr_common.wire.fill_command`."""
    return _COMMAND.pack(
        ENCAPSULATION, *_sec_nsec(to_ns(cmd.t_s)), *_CHASER_BODY, *cmd.open_rates.tolist(), *cmd.on_times_s.tolist(),
        float(cmd.delay_s), *cmd.rise_times_s.tolist(),
    )  # fmt: skip


def encode_wrench(cmd: CommandSample) -> bytes:
    """``geometry_msgs/WrenchStamped`` of the command's force and torque (body frame), as
    :func:`msr_common.wire.fill_wrench`."""
    return _WRENCH.pack(
        ENCAPSULATION,
        *_sec_nsec(to_ns(cmd.t_s)),
        *_CHASER_BODY,
        *cmd.force_body_n.tolist(),
        *cmd.torque_body_nm.tolist(),
    )


def decode_command(data: bytes) -> CommandSample:
    """The command record of an ``msr_interfaces/ThrusterCommand``, as :func:`msr_common.wire.command_sample`
    (no wrench: zeros)."""
    name = "msr_interfaces/ThrusterCommand"
    order, t_ns, offset = _header(data, name)
    values = _unpack(_decoder(COMMAND_FIXED, order, offset % 8), data, offset, name)
    v = np.array(values, dtype=np.float64)
    return CommandSample(
        t_s=to_s(t_ns),
        open_rates=v[0:8],
        on_times_s=v[8:16],
        delay_s=values[16],
        rise_times_s=v[17:25],
        force_body_n=np.zeros(3),
        torque_body_nm=np.zeros(3),
    )


# ------------------------------------------------------------------------------------- FdiStatus

FDI_STATUS_FIXED: tuple[Token, ...] = (
    ("d", 5), ("?", 2), ("B", 4), ("?", 1), ("d", 8), ("B", 1), ("d", 2), ("B", 2), ("d", 18),
)  # fmt: skip
"""``msr_interfaces/FdiStatus`` after its header: residual (3), residual_norm, threshold, armed, detected,
sigma (3), isolated_thruster, confirmed, correlations (8), validity, statistic, statistic_threshold,
detected_by, fault_kind, magnitude, onset_estimate_s, excess_scores (8), deficit_scores (8)."""
_FDI_STATUS = _encoder(*STAMP, *_string("target_lvlh"), *FDI_STATUS_FIXED)


FDI_STATUS_FLOATS = 33
"""float64 fields of an ``msr_interfaces/FdiStatus`` after its header, in message order: residual (3),
residual_norm, threshold, correlations (8), statistic, statistic_threshold, magnitude, onset_estimate_s,
excess_scores (8), deficit_scores (8) (:func:`encode_fdi_status_fields`' ``floats``)."""
FDI_STATUS_INTS = 10
"""Its bool and uint8 fields, in message order: armed, detected, sigma (3), isolated_thruster, confirmed,
validity, detected_by, fault_kind (:func:`encode_fdi_status_fields`' ``ints``)."""


def encode_fdi_status_fields(floats: np.ndarray, ints: np.ndarray, t_ns: int) -> bytes:
    """``msr_interfaces/FdiStatus`` stamped ``t_ns`` (ns) of the fields in message order: ``floats`` (float64,
    the first :data:`FDI_STATUS_FLOATS` read) and ``ints`` (int64, the first :data:`FDI_STATUS_INTS` read; the
    bools 0 or 1), as a scheme writes them in place (no record per status)."""
    f, i = floats.tolist(), ints.tolist()
    return _FDI_STATUS.pack(
        ENCAPSULATION, *_sec_nsec(t_ns), *_TARGET_LVLH, *f[0:5], *i[0:7], *f[5:13], i[7], *f[13:15], *i[8:10],
        *f[15:FDI_STATUS_FLOATS],
    )  # fmt: skip


def encode_fdi_status(status: FdiSample, t_ns: int) -> bytes:
    """``msr_interfaces/FdiStatus`` stamped ``t_ns`` (ns), as :func:`msr_common.wire.fill_fdi_status`."""
    floats = np.array(
        [
            *status.residual.tolist(), float(status.residual_norm), float(status.threshold),
            *status.correlations.tolist(), float(status.statistic), float(status.statistic_threshold),
            float(status.magnitude), float(status.onset_estimate_s), *status.excess_scores.tolist(),
            *status.deficit_scores.tolist(),
        ]
    )  # fmt: skip
    ints = np.array(
        [
            bool(status.armed), bool(status.detected), *status.sigma, int(status.isolated_thruster),
            bool(status.confirmed), int(status.validity), int(status.detected_by), int(status.fault_kind),
        ],
        dtype=np.int64,
    )  # fmt: skip
    return encode_fdi_status_fields(floats, ints, t_ns)
