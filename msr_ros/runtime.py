"""What every node of the graph shares: parameters, readiness, the spin loop, shutdown.

A node is an :class:`MsrNode` subclass. Its parameters come from the run's parameter file
(the scenario flattened, see :mod:`msr_common.flat_params`, plus ``run.*``); it declares each
one it reads, read-only, with a descriptor (type, description with unit and source, range)
made from the scenario schema or from :data:`RUN_PARAMETERS`, so ``ros2 param describe`` tells
a user what each is. It announces
itself on ``/msr/ready`` once each of its publishers has matched the subscribers the graph
table expects, so the dynamics starts time only when nothing can be missed. :func:`main_for`
spins it with an ``EventsExecutor`` driven by ``spin_once`` (``spin()`` on it hangs in this
rclpy) until it is finished or told to stop, then waits for its messages to be acknowledged.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from msr_common.flat_params import FIELDS, Bounds, FlatField, flatten, unflatten
from msr_common.lifecycle import STOP_SIGNALS, expected_parent, parent_gone
from msr_common.scenario import Scenario, ScenarioError, scenario_from_mapping, scenario_to_mapping
from msr_common.topics import READY, expected_subscribers, published_by
from msr_ros import qos
from msr_ros.environment import require_localhost


@dataclass(frozen=True)
class RunParameter:
    """A parameter of the run itself (``run.*``): set by the command that starts the graph, not a scenario's."""

    type: Parameter.Type
    default: Any
    """Its value when the parameter file does not give it."""
    description: str
    lower: float | None = None
    """Smallest value of a number (inclusive)."""


RUN_PARAMETERS = {
    "run.nodes": RunParameter(
        Parameter.Type.STRING_ARRAY,
        (),
        "ROS names of the run's graph nodes; each publisher waits for the subscribers they bring (msr_common.topics). "
        "Source: msr-run, msr-replay and msr-bench, for every node.",
    ),
    "run.speed": RunParameter(
        Parameter.Type.DOUBLE,
        0.0,
        "Sim-to-wall time ratio the node owning time paces to, 1; 0 runs as fast as possible. Source: --speed of "
        "msr-run and msr-replay.",
        lower=0.0,
    ),
    "run.progress_file": RunParameter(
        Parameter.Type.STRING,
        "",
        "File where the node owning time writes its step and wall times; empty: none. Source: msr-run "
        "(<run>/progress.txt), which watches it.",
    ),
    "run.timing_file": RunParameter(
        Parameter.Type.STRING,
        "",
        "File of the wall-clock time of each sample handled; empty: not timed. Source: msr-bench fdi.",
    ),
    "run.bag": RunParameter(
        Parameter.Type.STRING,
        "",
        "Folder of the rosbag2 MCAP bag the recorder writes (required). Source: msr-run (<run>/bag).",
    ),
    "run.compression": RunParameter(
        Parameter.Type.STRING,
        "none",
        "MCAP chunk compression of the bag: none or zstd. Source: --compression of msr-run.",
    ),
    "run.record_topics": RunParameter(
        Parameter.Type.STRING_ARRAY,
        (),
        "Topics the recorder records; unset or [''] (ROS has no empty array): every topic of the run's nodes. "
        "Source: msr-replay.",
    ),
    "run.bag_in": RunParameter(
        Parameter.Type.STRING,
        "",
        "Bag folder the player plays back. Source: the BAG argument of msr-replay.",
    ),
    "run.drop_topics": RunParameter(
        Parameter.Type.STRING_ARRAY,
        (),
        "Recorded topics the player does not publish ([''] for none): the FDI status when msr-replay --rerun-fdi "
        "runs the FDI node again. Source: msr-replay.",
    ),
}
"""Every ``run.*`` parameter a node may read; a node declares those it reads (:meth:`MsrNode._param`)."""

_SCALAR_TYPES = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}
_ARRAY_TYPES = {
    bool: Parameter.Type.BOOL_ARRAY,
    int: Parameter.Type.INTEGER_ARRAY,
    float: Parameter.Type.DOUBLE_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
}
INT64 = (-(2**63), 2**63 - 1)


def _interval(b: Bounds) -> str:
    lower = "(-inf" if b.lower is None else f"{'(' if b.lower_exclusive else '['}{b.lower:g}"
    upper = "inf)" if b.upper is None else f"{b.upper:g}{')' if b.upper_exclusive else ']'}"
    return f"{lower}, {upper}"


def _constraints(f: FlatField) -> str:
    """What a ROS range cannot say about ``f``: array shape, element bounds, exclusive bounds, choices, text."""
    out = []
    bounded = f.bounds != Bounds()
    if f.length is not None:
        shape = f"{f.length // f.row} rows of {f.row}, row after row" if f.row else "a vector"
        out.append(f"{f.length} elements ({shape})" + (f", each in {_interval(f.bounds)}" if bounded else ""))
    elif f.kind is float and (f.bounds.lower_exclusive or f.bounds.upper_exclusive):
        out.append(f"value in {_interval(f.bounds)}: the bound at the round bracket is excluded (a ROS range is not)")
    if f.choices:
        out.append("one of: " + ", ".join(f.choices))
    if f.max_length is not None:
        out.append(f"at most {f.max_length} characters")
    if f.pattern is not None:
        out.append(f"matches {f.pattern}")
    return "; ".join(out)


def scenario_descriptor(f: FlatField) -> ParameterDescriptor:
    """The read-only descriptor of a scenario parameter: its type, the schema's description (unit and source),
    its bounds as a ROS range where one can hold them, the rest in words (``additional_constraints``)."""
    d = ParameterDescriptor(
        name=f.name,
        description=f.description,
        additional_constraints=_constraints(f),
        read_only=True,  # the scenario is fixed for the run: every node validated it once, whole
    )
    if f.length is not None:
        d.type = _ARRAY_TYPES[f.kind].value
        return d
    d.type = _SCALAR_TYPES[f.kind].value
    b = f.bounds
    if f.kind is int and b != Bounds():
        # integers: an excluded bound is the next integer in, so the range is exact
        lower = INT64[0] if b.lower is None else int(b.lower) + b.lower_exclusive
        upper = INT64[1] if b.upper is None else int(b.upper) - b.upper_exclusive
        d.integer_range = [IntegerRange(from_value=lower, to_value=upper, step=1)]
    elif f.kind is float and b != Bounds():
        lower = -math.inf if b.lower is None else float(b.lower)
        upper = math.inf if b.upper is None else float(b.upper)
        d.floating_point_range = [FloatingPointRange(from_value=lower, to_value=upper, step=0.0)]
    return d


def run_descriptor(name: str, p: RunParameter) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, type=p.type.value, description=p.description, read_only=True)
    if p.lower is not None:
        d.floating_point_range = [FloatingPointRange(from_value=p.lower, to_value=math.inf, step=0.0)]
    return d


def _plain(value: Any) -> Any:
    """A parameter value as the schema reads it: arrays (tuples, ``array.array``) as lists."""
    return list(value) if isinstance(value, tuple | list) or hasattr(value, "typecode") else value


class MsrNode(Node):
    """Base of the project's nodes."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.graph_nodes: list[str] = list(self._param("run.nodes"))
        self.scenario: Scenario = self._scenario()
        self.finished = False
        self._ready_sent = False
        self._ready_pub = self.create_publisher(String, READY, qos.READY)
        self._expected: list[tuple[Publisher, int]] = []

    def _param(self, name: str) -> Any:
        """Declare the run parameter ``name`` (see :data:`RUN_PARAMETERS`) and return its value."""
        p = RUN_PARAMETERS[name]
        try:
            value = self.declare_parameter(name, p.type, run_descriptor(name, p)).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as err:
            raise SystemExit(f"{self.get_name()}: invalid parameters: {name}: {err}") from None
        return p.default if value is None else value

    def _scenario(self) -> Scenario:
        """Validate the scenario of the parameter file, whole, then declare each of its parameters."""
        sections = set(Scenario.model_fields)
        # Every name of a scenario section the file gives is read, declared or not, so that the schema refuses an
        # unknown one; rclpy keeps the file's values in _parameter_overrides and has no public accessor for them.
        given = {
            name: _plain(p.value) for name, p in self._parameter_overrides.items() if name.split(".", 1)[0] in sections
        }
        try:
            scenario = scenario_from_mapping(unflatten(given), source=f"{self.get_name()} parameters")
        except ScenarioError as err:
            raise SystemExit(f"{self.get_name()}: invalid parameters: {err}") from None
        flat = flatten(scenario_to_mapping(scenario))
        # the validated values (an integer the file gave for a float is a float here), so each fits its descriptor
        self.declare_parameters(
            "", [(f.name, flat[f.name], scenario_descriptor(f)) for f in FIELDS if f.name in flat], ignore_override=True
        )
        return scenario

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


SHUTDOWN_DEADLINE_S = 10
"""Wall seconds a node may take to drain, close and tear down once told to stop; then it is terminated.
Longer than the launcher's grace before SIGKILL, so it only bounds a node whose launcher is gone."""


def main_for(factory: Callable[[], MsrNode]) -> None:
    """Entry point body of a node process: exit 0 when finished or stopped, 1 on an error."""
    require_localhost()
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def _stop(signum: int, _frame: object) -> None:
        stop.set()

    for s in STOP_SIGNALS:
        signal.signal(s, _stop)
    parent = expected_parent()
    code = 0
    node: MsrNode | None = None
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        while not stop.is_set() and not node.finished:
            executor.spin_once(timeout_sec=node.spin_timeout())
            node.poll()
            if parent_gone(parent):  # the command that started us died without stopping us
                print(f"{node.get_name()}: its parent process {parent} is gone; stopping", file=sys.stderr, flush=True)
                break
        # Seen once under load: rclpy spinning forever in an event handler as every peer died at once.
        # Whatever happens from here, the process ends: SIGALRM's default action terminates it.
        signal.alarm(SHUTDOWN_DEADLINE_S)
        node.drain(lambda timeout: executor.spin_once(timeout_sec=timeout))
        node.close()
    except SystemExit as exc:
        if not isinstance(exc.code, int):  # an int code comes with its message already printed
            print(exc, file=sys.stderr, flush=True)
        code = exc.code if isinstance(exc.code, int) else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:
        traceback.print_exc()
        code = 1
    finally:
        if signal.getitimer(signal.ITIMER_REAL)[0] == 0:  # an error ended the loop: the same deadline
            signal.alarm(SHUTDOWN_DEADLINE_S)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    sys.exit(code)
