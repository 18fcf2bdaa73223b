"""The wire form of the records: sim-time stamps and the record <-> message codecs, without ROS.

Sim time travels as integer nanoseconds, so t_k = k * Ts is exact on every node and the in-process
path, which passes its times through the same stamps (:func:`through_stamp`), gives the graph's bytes.

The codecs read and write messages by field name only, so a decoder serves an rclpy message and one
``rosbags`` decoded from a bag alike, and an encoder fills a message instance the caller made
(``msr_ros.convert`` makes the rclpy ones): nothing here imports ROS. Field names and units are
those of ``msr_interfaces/msg`` and of the standard messages named in each function. The graph's
nodes skip the message objects: :mod:`msr_common.cdr` writes and reads the same messages' bytes
directly, and is tested against these codecs; bags, reports and the live views use these.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from msr_common.samples import Array, CommandSample, FaultSample, FdirDecision, FdiSample, FdiTrace, NavSample, Truth
from msr_common.scenario import Fault, FaultType

NS = 1_000_000_000
"""Nanoseconds per second."""

FAULT_TYPE_CODES: dict[FaultType, int] = {
    FaultType.STUCK_OPEN: 1,
    FaultType.STUCK_CLOSED: 2,
    FaultType.STUCK_AT: 3,
    FaultType.LOSS_OF_EFFICIENCY: 4,
}
"""``msr_interfaces/FaultTruth.fault_type`` of each fault kind (its ``TYPE_*`` constants; 0 is TYPE_NONE)."""
FAULT_TYPES: dict[int, FaultType] = {code: kind for kind, code in FAULT_TYPE_CODES.items()}
"""The fault kind of each ``fault_type`` code but TYPE_NONE."""


class Stamp(Protocol):
    """``builtin_interfaces/Time``: whole seconds and nanoseconds."""

    sec: int
    nanosec: int


S = TypeVar("S", bound=Stamp)


# ------------------------------------------------------------------------------------------ time


def to_ns(t_s: float) -> int:
    """Sim time ``t_s`` (s) as integer nanoseconds, rounded to the nearest."""
    return round(t_s * NS)


def to_s(t_ns: int) -> float:
    """Integer nanoseconds ``t_ns`` as seconds."""
    return t_ns / NS


def through_stamp(t_s: float) -> float:
    """``t_s`` (s) as it comes back from a message stamp."""
    return to_s(to_ns(t_s))


def nav_as_received(nav: NavSample) -> NavSample:
    """``nav`` as a node decodes it from its message: both times through their stamps."""
    return NavSample(
        through_stamp(nav.t_s), through_stamp(nav.measurement_t_s), nav.lidar_position_m, nav.q_chaser,
        nav.q_target, nav.valid,
    )  # fmt: skip


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def command_as_received(cmd: CommandSample) -> CommandSample:
    """``cmd`` as a node decodes it from its ``ThrusterCommand``: time through its stamp, no wrench (zeros)."""
    return CommandSample(
        through_stamp(cmd.t_s), cmd.open_rates, cmd.on_times_s, cmd.delay_s, cmd.rise_times_s, _ZERO3, _ZERO3
    )


def stamp_ns(stamp: Stamp) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def stamp_s(stamp: Stamp) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return to_s(stamp_ns(stamp))


def fill_stamp(stamp: S, t_ns: int) -> S:
    """Set a ``builtin_interfaces/Time`` to ``t_ns`` (ns, >= 0); returns it."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS)
    return stamp


# --------------------------------------------------------------------------------------- vectors


def vec3(v: Any) -> Array:
    """(3,) array of a ``geometry_msgs/Vector3`` or ``Point`` (fields x, y, z)."""
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def quat(q: Any) -> Array:
    """(4,) scalar-last array of a ``geometry_msgs/Quaternion``."""
    return np.array([q.x, q.y, q.z, q.w], dtype=np.float64)


def fill_vec3(target: Any, v: ArrayLike) -> None:
    """Set the x, y, z fields of ``target`` from the (3,) ``v``."""
    target.x, target.y, target.z = (float(c) for c in np.asarray(v, dtype=np.float64))


def fill_quat(target: Any, q: ArrayLike) -> None:
    """Set the x, y, z, w fields of ``target`` from the (4,) scalar-last ``q``."""
    target.x, target.y, target.z, target.w = (float(c) for c in np.asarray(q, dtype=np.float64))


# ------------------------------------------------------------------------------- truth (Odometry)


def _fill_odometry(m: Any, t_ns: int, frame: str, child: str, p: Array, q: Array, v: Array, w: Array) -> Any:
    fill_stamp(m.header.stamp, t_ns)
    m.header.frame_id = frame
    m.child_frame_id = child
    fill_vec3(m.pose.pose.position, p)
    fill_quat(m.pose.pose.orientation, q)
    fill_vec3(m.twist.twist.linear, v)
    fill_vec3(m.twist.twist.angular, w)
    return m


def fill_truth(rel: Any, tgt: Any, truth: Truth, t_ns: int) -> tuple[Any, Any]:
    """Fill the (relative, target) ``nav_msgs/Odometry`` pair of one truth record, stamped ``t_ns``.

    Relative: frame ``target_lvlh`` -> ``chaser_body``; ``twist.linear`` is the relative velocity in
    target LVLH (not in the child frame as ROS usually does), ``twist.angular`` the body rate.
    Target: ``mars_inertial`` -> ``target_lvlh``, zero angular twist.
    """
    _fill_odometry(
        rel,
        t_ns,
        "target_lvlh",
        "chaser_body",
        truth.position_lvlh_m,
        truth.q_lvlh_body,
        truth.velocity_lvlh_mps,
        truth.rate_body_radps,
    )
    _fill_odometry(
        tgt,
        t_ns,
        "mars_inertial",
        "target_lvlh",
        truth.target_position_inertial_m,
        truth.q_inertial_lvlh,
        truth.target_velocity_inertial_mps,
        np.zeros(3),
    )
    return rel, tgt


def truth(rel: Any, tgt: Any) -> Truth:
    """The truth record of a (relative, target) ``nav_msgs/Odometry`` pair (see :func:`fill_truth`)."""
    return Truth(
        t_s=stamp_s(rel.header.stamp),
        position_lvlh_m=vec3(rel.pose.pose.position),
        velocity_lvlh_mps=vec3(rel.twist.twist.linear),
        q_lvlh_body=quat(rel.pose.pose.orientation),
        rate_body_radps=vec3(rel.twist.twist.angular),
        q_inertial_lvlh=quat(tgt.pose.pose.orientation),
        target_position_inertial_m=vec3(tgt.pose.pose.position),
        target_velocity_inertial_mps=vec3(tgt.twist.twist.linear),
    )


# ----------------------------------------------------------------------------------- NavSolution


def fill_nav(m: Any, nav: NavSample) -> Any:
    """Fill an ``msr_interfaces/NavSolution``; returns it."""
    fill_stamp(m.header.stamp, to_ns(nav.t_s))
    m.header.frame_id = "target_lvlh"
    fill_stamp(m.measurement_stamp, to_ns(nav.measurement_t_s))
    fill_vec3(m.lidar_position_m, nav.lidar_position_m)
    fill_quat(m.chaser_attitude, nav.q_chaser)
    fill_quat(m.target_attitude, nav.q_target)
    m.valid = bool(nav.valid)
    return m


def nav_sample(m: Any) -> NavSample:
    """The NAV record of an ``msr_interfaces/NavSolution``."""
    return NavSample(
        t_s=stamp_s(m.header.stamp),
        measurement_t_s=stamp_s(m.measurement_stamp),
        lidar_position_m=vec3(m.lidar_position_m),
        q_chaser=quat(m.chaser_attitude),
        q_target=quat(m.target_attitude),
        valid=bool(m.valid),
    )


# ------------------------------------------------------------------------------- ThrusterCommand


def fill_command(m: Any, cmd: CommandSample) -> Any:
    """Fill an ``msr_interfaces/ThrusterCommand`` (the wrench goes in :func:`fill_wrench`); returns it."""
    fill_stamp(m.header.stamp, to_ns(cmd.t_s))
    m.header.frame_id = "chaser_body"
    m.open_rates = np.asarray(cmd.open_rates, dtype=np.float64)
    m.on_times_s = np.asarray(cmd.on_times_s, dtype=np.float64)
    m.delay_s = float(cmd.delay_s)
    m.rise_times_s = np.asarray(cmd.rise_times_s, dtype=np.float64)
    return m


def fill_wrench(w: Any, cmd: CommandSample) -> Any:
    """Fill a ``geometry_msgs/WrenchStamped`` with the command's force and torque (body frame); returns it."""
    fill_stamp(w.header.stamp, to_ns(cmd.t_s))
    w.header.frame_id = "chaser_body"
    fill_vec3(w.wrench.force, cmd.force_body_n)
    fill_vec3(w.wrench.torque, cmd.torque_body_nm)
    return w


def command_sample(m: Any) -> CommandSample:
    """The command record of an ``msr_interfaces/ThrusterCommand``; it carries no wrench (zeros)."""
    return CommandSample(
        t_s=stamp_s(m.header.stamp),
        open_rates=np.array(m.open_rates, dtype=np.float64),
        on_times_s=np.array(m.on_times_s, dtype=np.float64),
        delay_s=float(m.delay_s),
        rise_times_s=np.array(m.rise_times_s, dtype=np.float64),
        force_body_n=np.zeros(3),
        torque_body_nm=np.zeros(3),
    )


# ------------------------------------------------------------------------------------- FdiStatus


def fill_fdi_status(m: Any, status: FdiSample, t_ns: int) -> Any:
    """Fill an ``msr_interfaces/FdiStatus`` stamped ``t_ns`` (the NAV sample's publication instant); returns it."""
    fill_stamp(m.header.stamp, t_ns)
    m.header.frame_id = "target_lvlh"
    m.residual = np.asarray(status.residual, dtype=np.float64)
    m.residual_norm = float(status.residual_norm)
    m.threshold = float(status.threshold)
    m.armed = bool(status.armed)
    m.detected = bool(status.detected)
    m.sigma = np.asarray(status.sigma, dtype=np.uint8)
    m.isolated_thruster = int(status.isolated_thruster)
    m.confirmed = bool(status.confirmed)
    m.correlations = np.asarray(status.correlations, dtype=np.float64)
    m.validity = int(status.validity)
    m.statistic = float(status.statistic)
    m.statistic_threshold = float(status.statistic_threshold)
    m.detected_by = int(status.detected_by)
    m.fault_kind = int(status.fault_kind)
    m.magnitude = float(status.magnitude)
    m.onset_estimate_s = float(status.onset_estimate_s)
    m.excess_scores = np.asarray(status.excess_scores, dtype=np.float64)
    m.deficit_scores = np.asarray(status.deficit_scores, dtype=np.float64)
    return m


def fdi_sample(m: Any) -> FdiSample:
    """The FDI record of an ``msr_interfaces/FdiStatus``.

    The message carries its publication stamp, not the measurement time t_m, nor σ(k) or the event
    times: ``t_s``, ``detection_time_s`` and ``isolation_time_s`` are NaN and ``candidate`` is 0.
    """
    return FdiSample(
        t_s=math.nan,
        residual=np.array(m.residual, dtype=np.float64),
        residual_norm=float(m.residual_norm),
        threshold=float(m.threshold),
        detected=bool(m.detected),
        sigma=(int(m.sigma[0]), int(m.sigma[1]), int(m.sigma[2])),
        isolated_thruster=int(m.isolated_thruster),
        confirmed=bool(m.confirmed),
        correlations=np.array(m.correlations, dtype=np.float64),
        validity=int(m.validity),
        armed=bool(m.armed),
        statistic=float(m.statistic),
        statistic_threshold=float(m.statistic_threshold),
        detected_by=int(m.detected_by),
        fault_kind=int(m.fault_kind),
        magnitude=float(m.magnitude),
        onset_estimate_s=float(m.onset_estimate_s),
        excess_scores=np.array(m.excess_scores, dtype=np.float64),
        deficit_scores=np.array(m.deficit_scores, dtype=np.float64),
    )


def fdi_trace(msgs: Sequence[Any]) -> FdiTrace:
    """The columns of a sequence of ``msr_interfaces/FdiStatus`` at their stamps (no ``candidate``)."""
    return FdiTrace.from_samples(
        [fdi_sample(m) for m in msgs], [stamp_s(m.header.stamp) for m in msgs], with_record_fields=False
    )


# ------------------------------------------------------------------------ FdirCommand, ValveState


def fill_fdir_command(m: Any, decision: FdirDecision) -> Any:
    """Fill an ``msr_interfaces/FdirCommand`` with ``decision``, stamped its ``t_s`` (the FDI status's); returns it."""
    fill_stamp(m.header.stamp, to_ns(decision.t_s))
    m.mode = int(decision.mode)
    m.action = int(decision.action)
    m.branch = int(decision.branch)
    # Python bools: rclpy's bool arrays refuse numpy's
    m.channel_available = [bool(f) for f in decision.channel_available]
    m.valve_closed = [bool(f) for f in decision.valve_closed]
    m.isolated_thruster = int(decision.isolated_thruster)
    m.reason = str(decision.reason)
    return m


def fdir_decision(m: Any) -> FdirDecision:
    """The recovery's decision an ``msr_interfaces/FdirCommand`` carries, at its stamp (s)."""
    return FdirDecision(
        t_s=stamp_s(m.header.stamp),
        mode=int(m.mode),
        action=int(m.action),
        branch=int(m.branch),
        channel_available=np.array(m.channel_available, dtype=np.bool_),
        valve_closed=np.array(m.valve_closed, dtype=np.bool_),
        isolated_thruster=int(m.isolated_thruster),
        reason=str(m.reason),
    )


def fill_valve_state(m: Any, valve_open: Sequence[bool] | np.ndarray, branch: int, t_ns: int) -> Any:
    """Fill an ``msr_interfaces/ValveState`` stamped ``t_ns``: each latch valve open or not at that instant and the
    branch (0: A, 1: B) the thruster channels drive over the period it starts; returns it."""
    fill_stamp(m.header.stamp, t_ns)
    m.open = [bool(f) for f in valve_open]
    m.branch = int(branch)
    return m


# ------------------------------------------------------------------------------------ FaultTruth


def fill_fault_truth(m: Any, fault: FaultSample | None, t_ns: int) -> Any:
    """Fill an ``msr_interfaces/FaultTruth`` stamped ``t_ns``; ``None`` (no fault) leaves its fields zero."""
    fill_stamp(m.header.stamp, t_ns)
    if fault is not None:
        m.thruster = int(fault.thruster)
        m.fault_type = FAULT_TYPE_CODES[FaultType(fault.type)]
        m.value = float(fault.value or 0.0)
        m.onset_s = float(fault.onset_s)
        m.end_s = float(fault.end_s)
        m.active = bool(fault.active)
    return m


def fault(m: Any) -> Fault | None:
    """The scenario fault an ``msr_interfaces/FaultTruth`` describes; None for thruster 0 (no fault).

    Raises
    ------
    ValueError : ``fault_type`` is no known code.
    """
    if m.thruster == 0:
        return None
    if m.fault_type not in FAULT_TYPES:
        raise ValueError(f"FaultTruth.fault_type={m.fault_type} is no known fault type")
    kind = FAULT_TYPES[m.fault_type]
    with_value = kind in (FaultType.STUCK_AT, FaultType.LOSS_OF_EFFICIENCY)
    return Fault(
        thruster=int(m.thruster),
        type=kind,
        onset_s=float(m.onset_s),
        duration_s=float(m.end_s - m.onset_s),
        value=float(m.value) if with_value else None,
    )
