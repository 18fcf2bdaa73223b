"""The bag writer's output is a rosbag2 bag that rosbags and mcap read on their own."""

from __future__ import annotations

from pathlib import Path

import yaml
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from msr_interfaces.msg import FaultTruth
from msr_orchestrator.bag.writer import BagWriter
from msr_orchestrator.graph.recorder import qos_entries
from msr_ros import qos
from msr_ros.convert import stamp
from msr_ros.msgdefs import schema_text, type_hash


def _write(path: Path, n: int, compression: str = "none") -> None:
    bag = BagWriter(path, compression=compression)
    entries = qos_entries(qos.DATA)
    bag.add_topic(
        "/odom",
        "nav_msgs/msg/Odometry",
        schema_text("nav_msgs/msg/Odometry"),
        entries,
        type_hash("nav_msgs/msg/Odometry"),
    )
    bag.add_topic(
        "/fault",
        "msr_interfaces/msg/FaultTruth",
        schema_text("msr_interfaces/msg/FaultTruth"),
        entries,
        type_hash("msr_interfaces/msg/FaultTruth"),
    )
    for k in range(n):
        o = Odometry()
        o.header.stamp = stamp(k * 100_000_000)
        o.pose.pose.position.x = float(k)
        bag.write("/odom", serialize_message(o), k * 100_000_000)
        f = FaultTruth(thruster=3, fault_type=FaultTruth.TYPE_STUCK_OPEN, active=k >= 5)
        bag.write("/fault", serialize_message(f), k * 100_000_000)
    bag.close()


def test_rosbags_reads_every_message_and_the_qos(tmp_path: Path) -> None:
    _write(tmp_path / "bag", 20)
    with AnyReader([tmp_path / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        xs = [
            reader.deserialize(raw, c.msgtype).pose.pose.position.x
            for c, _, raw in reader.messages()
            if c.topic == "/odom"
        ]
        active = [reader.deserialize(raw, c.msgtype).active for c, _, raw in reader.messages() if c.topic == "/fault"]
        odom = next(c for c in reader.connections if c.topic == "/odom")
        assert odom.ext.offered_qos_profiles[0].depth == qos.DATA.depth
    assert counts == {"/odom": 20, "/fault": 20}
    assert xs == [float(k) for k in range(20)]
    assert sum(active) == 15
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["message_count"] == 40 and meta["storage_identifier"] == "mcap"
    assert meta["duration"]["nanoseconds"] == 19 * 100_000_000


def test_mcap_layout_is_the_one_rosbag2_writes(tmp_path: Path) -> None:
    _write(tmp_path / "bag", 3, compression="zstd")
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == "ros2"
    schemas = {s.name: s for s in summary.schemas.values()}
    odom = schemas["nav_msgs/msg/Odometry"]
    assert odom.encoding == "ros2msg"
    text = odom.data.decode()
    assert text.count("=" * 80) == 9 and "MSG: geometry_msgs/PoseWithCovariance" in text
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
    assert [m.name for m in metadata] == ["rosbag2"]
    assert "topics_with_message_count" in metadata[0].metadata["serialized_metadata"]
