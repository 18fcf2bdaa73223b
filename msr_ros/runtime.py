"""What every node of the graph shares: parameters, readiness, the spin loop, shutdown.

A node is an :class:`MsrNode` subclass. Its parameters come from the run's parameter file
(the scenario flattened, see :mod:`msr_common.flat_params`, plus ``run.*``); it announces
itself on ``/msr/ready`` once each of its publishers has matched the subscribers the graph
table expects, so the dynamics starts time only when nothing can be missed. :func:`main_for`
spins it with an ``EventsExecutor`` driven by ``spin_once`` (``spin()`` on it hangs in this
rclpy) until it is finished or told to stop, then waits for its messages to be acknowledged.
"""

from __future__ import annotations

import signal
import sys
import threading
import traceback
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from msr_common.flat_params import unflatten
from msr_common.scenario import Scenario, ScenarioError, scenario_from_mapping
from msr_common.topics import READY, expected_subscribers, published_by
from msr_ros import qos
from msr_ros.environment import require_localhost


class MsrNode(Node):
    """Base of the project's nodes."""

    def __init__(self, name: str) -> None:
        super().__init__(
            name,
            allow_undeclared_parameters=True,
            automatically_declare_parameters_from_overrides=True,
        )
        self.graph_nodes: list[str] = list(self._param("run.nodes", []))
        self.scenario: Scenario = self._scenario()
        self.finished = False
        self._ready_sent = False
        self._ready_pub = self.create_publisher(String, READY, qos.READY)
        self._expected: list[tuple[Publisher, int]] = []

    def _param(self, name: str, default: Any) -> Any:
        if not self.has_parameter(name):
            return default
        value = self.get_parameter(name).value
        return default if value is None else value

    def _scenario(self) -> Scenario:
        sections = set(Scenario.model_fields)
        params = {}
        for name, p in self.get_parameters_by_prefix("").items():
            if name.split(".", 1)[0] not in sections:
                continue  # rclpy's own parameters and the run's (run.*)
            value = p.value
            params[name] = list(value) if isinstance(value, tuple | list) or hasattr(value, "typecode") else value
        try:
            return scenario_from_mapping(unflatten(params), source=f"{self.get_name()} parameters")
        except ScenarioError as err:
            raise SystemExit(f"{self.get_name()}: invalid parameters: {err}") from None

    def publisher(self, msg_type: Any, topic: str, stands_for: str | None = None) -> Publisher:
        """Create a data publisher and remember how many subscribers it must match.

        ``stands_for`` names the graph node whose topic this is when another process publishes it
        (the bag player); by default it is this node.
        """
        pub = self.create_publisher(msg_type, topic, qos.DATA)
        for t in published_by(stands_for or self.get_name(), self.graph_nodes):
            if t.name == topic:
                self._expected.append((pub, expected_subscribers(t, self.graph_nodes)))
        return pub

    def matched(self) -> bool:
        """True when every publisher has matched all its expected subscribers."""
        return all(pub.get_subscription_count() >= n for pub, n in self._expected)

    def unmatched(self) -> list[str]:
        return [
            f"{p.topic_name} ({p.get_subscription_count()}/{n})"
            for p, n in self._expected
            if p.get_subscription_count() < n
        ]

    def poll(self) -> None:
        """Called after each executor turn; announces readiness once matched."""
        if not self._ready_sent and self.matched():
            self._ready_pub.publish(String(data=self.get_name()))
            self._ready_sent = True

    def spin_timeout(self) -> float:
        return 0.05

    def drain(self, executor_turn: Callable[[float], None]) -> None:
        """Called once after the loop ends, with a function that runs one executor turn."""

    def close(self) -> None:
        """Wait (bounded) until subscribers acknowledged everything this node published."""
        for pub, _ in self._expected:
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))


def main_for(factory: Callable[[], MsrNode]) -> None:
    """Entry point body of a node process: exit 0 when finished or stopped, 1 on an error."""
    require_localhost()
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def _stop(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    code = 0
    node: MsrNode | None = None
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        while not stop.is_set() and not node.finished:
            executor.spin_once(timeout_sec=node.spin_timeout())
            node.poll()
        node.drain(lambda timeout: executor.spin_once(timeout_sec=timeout))
        node.close()
    except SystemExit as exc:
        print(exc, file=sys.stderr, flush=True)
        code = exc.code if isinstance(exc.code, int) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:
        traceback.print_exc()
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    sys.exit(code)
