"""QoS of the graph: reliable, deep enough that nothing is dropped in lockstep."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Every data topic. The node owning time lets no follower trail by more than RECORDER_LAG_STEPS
(50) steps, so at most about 52 samples of a topic are ever unacknowledged and 100 never drops
one; a deeper history costs time on every publish (2x at 1000, measured)."""

READY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=20,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Readiness announcements: latched, so the dynamics sees nodes that were ready first."""

VIEW = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""Subscriptions of a live view (dashboard, Foxglove relay): a best-effort reader matches the graph's
reliable writers but never acknowledges, so a slow view loses samples instead of holding back the
lockstep."""


def qos_yaml(profile: QoSProfile) -> str:
    """The ``offered_qos_profiles`` entry rosbag2 writes for one publisher (Jazzy spelling)."""

    def duration(d: object) -> str:
        ns = int(getattr(d, "nanoseconds", 0))
        # rosbag2 writes "infinite" as the largest representable duration
        if ns <= 0 or ns >= 2**63 - 1:
            return "{sec: 9223372036, nsec: 854775807}"
        return f"{{sec: {ns // 10**9}, nsec: {ns % 10**9}}}"

    history = {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all"}
    reliability = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"}
    durability = {DurabilityPolicy.VOLATILE: "volatile", DurabilityPolicy.TRANSIENT_LOCAL: "transient_local"}
    return (
        f"- history: {history.get(profile.history, 'unknown')}\n"
        f"  depth: {profile.depth}\n"
        f"  reliability: {reliability.get(profile.reliability, 'unknown')}\n"
        f"  durability: {durability.get(profile.durability, 'unknown')}\n"
        f"  deadline: {duration(profile.deadline)}\n"
        f"  lifespan: {duration(profile.lifespan)}\n"
        f"  liveliness: automatic\n"
        f"  liveliness_lease_duration: {duration(profile.liveliness_lease_duration)}\n"
        f"  avoid_ros_namespace_conventions: false"
    )
