"""ROS messages <-> the cores' records (msr_common.samples), and sim time stamps.

Sim time is carried as integer nanoseconds so that t_k = k * Ts is exact on every node.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion, Vector3, WrenchStamped
from nav_msgs.msg import Odometry

from msr_common.samples import CommandSample, NavSample, Truth
from msr_interfaces.msg import FaultTruth, NavSolution, ThrusterCommand

NS = 1_000_000_000


def to_ns(t_s: float) -> int:
    return round(t_s * NS)


def stamp(t_ns: int) -> TimeMsg:
    return TimeMsg(sec=t_ns // NS, nanosec=t_ns % NS)


def from_stamp(msg: TimeMsg) -> int:
    return int(msg.sec) * NS + int(msg.nanosec)


def _vec(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(q: np.ndarray) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _arr3(v: Vector3) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _arr4(q: Quaternion) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w])


def _odometry(
    t_ns: int, frame: str, child: str, position: np.ndarray, q: np.ndarray, linear: np.ndarray, angular: np.ndarray
) -> Odometry:
    m = Odometry()
    m.header.stamp = stamp(t_ns)
    m.header.frame_id = frame
    m.child_frame_id = child
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = (float(c) for c in position)
    m.pose.pose.orientation = _quat(q)
    m.twist.twist.linear = _vec(linear)
    m.twist.twist.angular = _vec(angular)
    return m


def truth_to_msgs(truth: Truth, t_ns: int) -> tuple[Odometry, Odometry]:
    """(relative, target) odometry of one truth record.

    Relative: frame ``target_lvlh`` -> ``chaser_body``; ``twist.linear`` is the relative velocity
    in target LVLH (not in the child frame as ROS usually does), ``twist.angular`` the body rate.
    """
    rel = _odometry(
        t_ns,
        "target_lvlh",
        "chaser_body",
        truth.position_lvlh_m,
        truth.q_lvlh_body,
        truth.velocity_lvlh_mps,
        truth.rate_body_radps,
    )
    tgt = _odometry(
        t_ns,
        "mars_inertial",
        "target_lvlh",
        truth.target_position_inertial_m,
        truth.q_inertial_lvlh,
        truth.target_velocity_inertial_mps,
        np.zeros(3),
    )
    return rel, tgt


def truth_from_msgs(rel: Odometry, tgt: Odometry) -> Truth:
    p = rel.pose.pose.position
    q = tgt.pose.pose.position
    return Truth(
        t_s=from_stamp(rel.header.stamp) / NS,
        position_lvlh_m=np.array([p.x, p.y, p.z]),
        velocity_lvlh_mps=_arr3(rel.twist.twist.linear),
        q_lvlh_body=_arr4(rel.pose.pose.orientation),
        rate_body_radps=_arr3(rel.twist.twist.angular),
        q_inertial_lvlh=_arr4(tgt.pose.pose.orientation),
        target_position_inertial_m=np.array([q.x, q.y, q.z]),
        target_velocity_inertial_mps=_arr3(tgt.twist.twist.linear),
    )


def nav_to_msg(nav: NavSample) -> NavSolution:
    m = NavSolution()
    m.header.stamp = stamp(to_ns(nav.t_s))
    m.header.frame_id = "target_lvlh"
    m.measurement_stamp = stamp(to_ns(nav.measurement_t_s))
    m.lidar_position_m = _vec(nav.lidar_position_m)
    m.chaser_attitude = _quat(nav.q_chaser)
    m.target_attitude = _quat(nav.q_target)
    m.valid = bool(nav.valid)
    return m


def nav_from_msg(m: NavSolution) -> NavSample:
    return NavSample(
        t_s=from_stamp(m.header.stamp) / NS,
        measurement_t_s=from_stamp(m.measurement_stamp) / NS,
        lidar_position_m=_arr3(m.lidar_position_m),
        q_chaser=_arr4(m.chaser_attitude),
        q_target=_arr4(m.target_attitude),
        valid=bool(m.valid),
    )


def command_to_msgs(cmd: CommandSample) -> tuple[ThrusterCommand, WrenchStamped]:
    m = ThrusterCommand()
    m.header.stamp = stamp(to_ns(cmd.t_s))
    m.header.frame_id = "chaser_body"
    m.open_rates = np.asarray(cmd.open_rates, dtype=np.float64)
    m.on_times_s = np.asarray(cmd.on_times_s, dtype=np.float64)
    m.delay_s = float(cmd.delay_s)
    m.rise_times_s = np.asarray(cmd.rise_times_s, dtype=np.float64)
    w = WrenchStamped()
    w.header = m.header
    w.wrench.force = _vec(cmd.force_body_n)
    w.wrench.torque = _vec(cmd.torque_body_nm)
    return m, w


def command_from_msg(m: ThrusterCommand) -> CommandSample:
    return CommandSample(
        t_s=from_stamp(m.header.stamp) / NS,
        open_rates=np.array(m.open_rates, dtype=np.float64),
        on_times_s=np.array(m.on_times_s, dtype=np.float64),
        delay_s=float(m.delay_s),
        rise_times_s=np.array(m.rise_times_s, dtype=np.float64),
        force_body_n=np.zeros(3),
        torque_body_nm=np.zeros(3),
    )


FAULT_TYPE_CODES = {
    "stuck_open": FaultTruth.TYPE_STUCK_OPEN,
    "stuck_closed": FaultTruth.TYPE_STUCK_CLOSED,
    "stuck_at": FaultTruth.TYPE_STUCK_AT,
    "loss_of_efficiency": FaultTruth.TYPE_LOSS_OF_EFFICIENCY,
}
