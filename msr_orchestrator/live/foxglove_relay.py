"""``msr-foxglove``: relay every topic of a running node graph to Foxglove, on 127.0.0.1 only.

Joins the graph's ROS domain (``--domain-id``, or the one domain a running ``msr-run`` /
``msr-replay`` holds), subscribes to every topic of the graph table as raw CDR bytes (best
effort, so it cannot hold back the lockstep) and logs each message unchanged on a Foxglove
channel with message encoding ``cdr`` and the type's ``ros2msg`` schema, at sim time: the header
stamp, or the latest ``/clock`` for a type without one, as the recorder stamps the bag. The
server announces ``/clock`` as its time, so Foxglove's playhead follows sim time, and starts a
new session when sim time goes back (a new run on the domain).

Exit codes: 0, 1 the server cannot start (e.g. port in use), 2 bad arguments (any host but
127.0.0.1 included), 130, 143 and 129 on SIGINT, SIGTERM and SIGHUP.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import foxglove
from foxglove.websocket import Capability, WebSocketServer
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from msr_common import cli_args, topics
from msr_orchestrator.live.view_session import UsageError, add_domain_argument, resolve_domain, ros_session
from msr_ros import qos
from msr_ros.msgdefs import import_type, log_time_ns, schema_text

HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def channel_for(topic: topics.Topic) -> foxglove.Channel:
    """The Foxglove channel of one graph topic: raw CDR with the type's ros2msg schema."""
    schema = foxglove.Schema(name=topic.type, encoding="ros2msg", data=schema_text(topic.type).encode())
    return foxglove.Channel(topic.name, schema=schema, message_encoding="cdr")


class RelayNode(Node):
    """Raw subscriptions to every graph topic, each logging to its channel on ``server``."""

    def __init__(self, server: WebSocketServer) -> None:
        super().__init__(topics.FOXGLOVE)
        self.server = server
        self.clock_ns: int | None = None
        self.channels = {t.name: channel_for(t) for t in topics.TOPICS}
        for t in topics.TOPICS:
            self.create_subscription(import_type(t.type), t.name, self._callback(t), qos.VIEW, raw=True)

    def _callback(self, topic: topics.Topic) -> Callable[[bytes], None]:
        channel = self.channels[topic.name]
        is_clock = topic.name == topics.CLOCK

        def on_message(data: bytes) -> None:
            t_ns = log_time_ns(topic.type, data, self.clock_ns or 0)
            if is_clock:
                if self.clock_ns is not None and t_ns < self.clock_ns:
                    self.server.clear_session()
                self.clock_ns = t_ns
                self.server.broadcast_time(t_ns)
            channel.log(data, log_time=t_ns)

        return on_message


def build_parser() -> argparse.ArgumentParser:
    p = cli_args.Parser(prog="msr-foxglove", description=__doc__.split("\n")[0])
    add_domain_argument(p)
    p.add_argument(
        "--port", type=cli_args.port, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT}; 0: any free)"
    )
    p.add_argument("--host", default=HOST, help=f"address to bind: only {HOST} is accepted")
    return p


def main(argv: list[str] | None = None) -> int:
    prog = "msr-foxglove"
    args = build_parser().parse_args(argv)
    try:
        if args.host != HOST:
            raise UsageError(f"--host {args.host}: this project serves on {HOST} only")
        domain_id = resolve_domain(args.domain_id, prog)
    except UsageError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    with ros_session(domain_id) as stop:
        try:
            server = foxglove.start_server(
                name=f"msr-foxglove (ROS domain {domain_id})", host=HOST, port=args.port, capabilities=[Capability.Time]
            )
        except RuntimeError as err:
            print(f"{prog}: cannot serve on {HOST}:{args.port}: {err}", file=sys.stderr)
            return 1
        node = RelayNode(server)
        executor = EventsExecutor()
        executor.add_node(node)
        print(
            f"{prog}: relaying {len(node.channels)} topics of ROS domain {domain_id} on ws://{HOST}:{server.port}",
            flush=True,
        )
        try:
            while not stop.event.is_set():
                executor.spin_once(timeout_sec=0.1)
        finally:
            node.destroy_node()
            server.stop()
    return stop.exit_code


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
