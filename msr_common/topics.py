"""The node graph: every topic, its type, who publishes it and who subscribes.

One table serves the nodes (to know how many subscribers to wait for before time starts),
the recorder (what to record), the orchestrator (which node feeds which) and the README.
"""

from __future__ import annotations

from dataclasses import dataclass

DYNAMICS = "msr_dynamics"
NAV = "msr_nav"
GNC = "msr_gnc"
FDI = "msr_fdi"
FDIR = "msr_fdir"
"""The recovery: it runs only when the scenario's ``recovery.policy`` is not ``none`` (:func:`graph_nodes`)."""
RECORDER = "msr_recorder"
PLAYER = "msr_player"
"""Replays a bag: publishes the recorded topics of the nodes it stands for."""
DASHBOARD = "msr_dashboard"
FOXGLOVE = "msr_foxglove"
VIEWS: tuple[str, ...] = (DASHBOARD, FOXGLOVE)
"""The live views: they may join a run's domain (best-effort readers), so they are never foreign to it."""

CLOCK = "/clock"
TRUTH_RELATIVE = "/msr/truth/relative"
TRUTH_TARGET = "/msr/truth/target"
FAULT_TRUTH = "/msr/fault/truth"
DELIVERED = "/msr/thrusters/delivered"
NAV_SOLUTION = "/msr/nav/solution"
THRUSTER_COMMAND = "/msr/gnc/thruster_command"
WRENCH_COMMAND = "/msr/gnc/wrench"
FDI_STATUS = "/msr/fdi/status"
VALVE_STATE = "/msr/thrusters/valves"
FDIR_COMMAND = "/msr/fdir/command"
READY = "/msr/ready"
RECORDER_PROGRESS = "/msr/recorder/progress"
"""std_msgs/UInt64: /clock messages recorded so far, every RECORDER_REPORT_STEPS; the dynamics
never runs more than RECORDER_LAG_STEPS ahead of it, so the recorder cannot lose a message."""
RECORDER_REPORT_STEPS = 20
RECORDER_LAG_STEPS = 50


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    """ROS type name, ``pkg/msg/Type``."""
    publisher: str
    subscribers: tuple[str, ...]
    """Nodes other than the recorder (which records every topic)."""
    rate: str
    description: str


TOPICS: tuple[Topic, ...] = (
    Topic(
        CLOCK,
        "rosgraph_msgs/msg/Clock",
        DYNAMICS,
        (NAV, GNC, FDI),
        "10 Hz",
        "sim time t_k, published before the step-k truth",
    ),
    Topic(
        TRUTH_RELATIVE,
        "nav_msgs/msg/Odometry",
        DYNAMICS,
        (NAV,),
        "10 Hz",
        "chaser relative to target: position and velocity in target LVLH, attitude body->LVLH, "
        "body rate (inertial, body frame)",
    ),
    Topic(
        TRUTH_TARGET,
        "nav_msgs/msg/Odometry",
        DYNAMICS,
        (NAV,),
        "10 Hz",
        "target in Mars inertial: position, velocity, LVLH->inertial attitude",
    ),
    Topic(
        FAULT_TRUTH,
        "msr_interfaces/msg/FaultTruth",
        DYNAMICS,
        (),
        "10 Hz",
        "injected fault and whether it is active (evaluation only)",
    ),
    Topic(
        DELIVERED,
        "std_msgs/msg/Float64MultiArray",
        DYNAMICS,
        (),
        "10 Hz",
        "thrust fraction each thruster actually delivered over the last period, after faults",
    ),
    Topic(
        NAV_SOLUTION,
        "msr_interfaces/msg/NavSolution",
        NAV,
        (GNC, FDI, FDIR),
        "10 Hz",
        "LIDAR position y_m and quaternion estimates, with latency",
    ),
    Topic(
        THRUSTER_COMMAND,
        "msr_interfaces/msg/ThrusterCommand",
        GNC,
        (DYNAMICS, FDI),
        "10 Hz",
        "commanded open rates, modulator on-times, delay and rise times",
    ),
    Topic(
        WRENCH_COMMAND,
        "geometry_msgs/msg/WrenchStamped",
        GNC,
        (),
        "10 Hz",
        "force and torque asked by the controller, body frame",
    ),
    Topic(
        FDI_STATUS,
        "msr_interfaces/msg/FdiStatus",
        FDI,
        (DYNAMICS, PLAYER, FDIR),  # the first two count the statuses to keep the FDI in their lockstep
        "10 Hz",
        "residual, norm, threshold, detection, isolation, confirmation, validity",
    ),
    Topic(
        VALVE_STATE,
        "msr_interfaces/msg/ValveState",
        DYNAMICS,
        (),
        "10 Hz",
        "latch valves open or closed and the branch the thruster channels drive, as flown (truth)",
    ),
    Topic(
        FDIR_COMMAND,
        "msr_interfaces/msg/FdirCommand",
        FDIR,
        (DYNAMICS, GNC),
        "10 Hz",
        "the recovery's decision per FDI status: mode, action, branch, available channels, closed valves, reason",
    ),
)

NODES_WITHOUT_FDI: tuple[str, ...] = (DYNAMICS, NAV, GNC, RECORDER)
ALL_NODES: tuple[str, ...] = (DYNAMICS, NAV, GNC, FDI, RECORDER)
"""The open-loop graph: the FDI diagnoses, nothing acts on it."""
CLOSED_LOOP_NODES: tuple[str, ...] = (DYNAMICS, NAV, GNC, FDI, FDIR, RECORDER)
"""The graph of a scenario with a recovery policy: the FDIR acts on the FDI's diagnosis."""


def graph_nodes(recovery_policy: str, with_fdi: bool = True) -> tuple[str, ...]:
    """The nodes of a run: :data:`CLOSED_LOOP_NODES` with a recovery policy other than ``none``, else
    :data:`ALL_NODES` (:data:`NODES_WITHOUT_FDI` when ``with_fdi`` is False, which a recovery cannot do without)."""
    if recovery_policy != "none":
        if not with_fdi:
            raise ValueError(f"recovery.policy={recovery_policy} acts on the FDI: it cannot run without it")
        return CLOSED_LOOP_NODES
    return ALL_NODES if with_fdi else NODES_WITHOUT_FDI


def closed_loop(nodes: tuple[str, ...] | list[str]) -> bool:
    """Whether a graph made of ``nodes`` acts on the FDI's diagnosis (the recovery runs)."""
    return FDIR in nodes


def active_topics(nodes: tuple[str, ...] | list[str]) -> list[Topic]:
    """Topics whose publisher runs in a graph made of ``nodes``."""
    return [t for t in TOPICS if t.publisher in nodes]


def expected_subscribers(topic: Topic, nodes: tuple[str, ...] | list[str]) -> int:
    """Subscribers ``topic`` must have matched before time starts, recorder included."""
    return sum(1 for s in topic.subscribers if s in nodes) + (1 if RECORDER in nodes else 0)


def published_by(node: str, nodes: tuple[str, ...] | list[str]) -> list[Topic]:
    return [t for t in active_topics(nodes) if t.publisher == node]
