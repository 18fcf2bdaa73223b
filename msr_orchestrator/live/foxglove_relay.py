"""``msr-foxglove``: relay every topic of a running node graph to Foxglove, on 127.0.0.1 only.

Joins the graph's ROS domain (``--domain-id``, or the one domain a running ``msr-run`` /
``msr-replay`` holds), subscribes to every topic of the graph table as raw CDR bytes (best
effort, so it cannot hold back the lockstep) and logs each message unchanged on a Foxglove
channel with message encoding ``cdr`` and the type's ``ros2msg`` schema, at sim time: the header
stamp, or the latest ``/clock`` for a type without one, as the recorder stamps the bag. The
server announces ``/clock`` as its time, so Foxglove's playhead follows sim time, and starts a
new session when sim time goes back (a new run on the domain).

Beside the graph's topics it logs one JSON channel of its own, :data:`SCHEME_TOPIC`: each FDI status
as the dashboard reads it (the names of ``detected_by`` and ``fault_kind``, the c or ψ the magnitude
is, both tests' values over their thresholds, NaN as null) next to the last fault truth heard, so a
Foxglove panel can show the scheme's estimate in words. ``--layout FILE.json`` writes a Foxglove
layout of the FDI (both tests against their thresholds, which test declared, the estimate, the
per-thruster scores, and on a closed-loop graph the recovery's mode, action and branch from
``/msr/fdir/command``) and exits, without joining any domain.

Exit codes: 0, 1 the server cannot start (e.g. port in use), 2 bad arguments (any host but
127.0.0.1 included), 130, 143 and 129 on SIGINT, SIGTERM and SIGHUP.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import foxglove
import foxglove.layouts as fl
from foxglove.websocket import Capability, WebSocketServer
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from msr_common import cli_args, topics, wire
from msr_common.samples import FdiSample
from msr_common.scenario import Fault
from msr_interfaces.msg import FaultTruth, FdiStatus
from msr_orchestrator.live.view_session import UsageError, add_domain_argument, resolve_domain, ros_session
from msr_orchestrator.report.scheme_outputs import (
    comparison_text,
    detected_by_name,
    estimate_text,
    fault_kind,
    fault_kind_name,
    magnitude_symbol,
    true_magnitude,
)
from msr_ros import qos
from msr_ros.msgdefs import import_type, log_time_ns, schema_text

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
SCHEME_TOPIC = "/msr/fdi/scheme"
"""The relay's own JSON channel: each FDI status decoded for reading (see :func:`scheme_message`)."""

_NUMBER = {"type": ["number", "null"]}
_SCORES = {"type": "array", "items": _NUMBER, "minItems": 8, "maxItems": 8}
SCHEME_SCHEMA: dict[str, Any] = {
    "title": "msr FDI scheme outputs",
    "description": "One msr_interfaces/FdiStatus decoded for reading; null where the scheme has no value (NaN).",
    "type": "object",
    "properties": {
        "residual_norm": {**_NUMBER, "description": "‖r(k)‖, m"},
        "threshold": {**_NUMBER, "description": "J_T of the threshold test (32), m"},
        "residual_over_threshold": {**_NUMBER, "description": "‖r‖ / J_T: the threshold test declares at 1"},
        "statistic": {**_NUMBER, "description": "the scheme's sequential statistic (GLR: log-likelihood ratio)"},
        "statistic_threshold": {**_NUMBER, "description": "its threshold h; null: the scheme has no sequential test"},
        "statistic_over_threshold": {**_NUMBER, "description": "statistic / h: the sequential test declares at 1"},
        "detected": {"type": "boolean"},
        "detected_by": {"type": "string", "description": "none, threshold test (32) or sequential test"},
        "isolated_thruster": {"type": "integer", "description": "1..8, 0 none"},
        "confirmed": {"type": "boolean"},
        "fault_kind": {"type": "string", "description": "estimated kind of eq. (30), or none"},
        "magnitude_symbol": {"type": "string", "description": "c (stuck open, stuck at) or ψ (the others)"},
        "magnitude": {**_NUMBER, "description": "estimated c or ψ of eq. (30)"},
        "onset_estimate_s": {**_NUMBER, "description": "estimated fault onset, sim s"},
        "estimate": {"type": "string", "description": "kind, magnitude and onset estimated, in words"},
        "excess_scores": {**_SCORES, "description": "per thruster, score of the excess-thrust hypothesis"},
        "deficit_scores": {**_SCORES, "description": "per thruster, score of the deficit hypothesis"},
        "truth_kind": {"type": "string", "description": "the injected fault's kind (FaultTruth), or none"},
        "truth_thruster": {"type": "integer", "description": "the injected fault's thruster, 0 none"},
        "truth_magnitude": {**_NUMBER, "description": "its c or ψ (1 for stuck open and stuck closed)"},
        "truth_onset_s": {**_NUMBER, "description": "its onset, sim s"},
        "versus_truth": {"type": "string", "description": "the estimate against the truth, with the errors"},
    },
}
"""JSON schema of :data:`SCHEME_TOPIC`'s messages."""


def channel_for(topic: topics.Topic) -> foxglove.Channel:
    """The Foxglove channel of one graph topic: raw CDR with the type's ros2msg schema.

    The schema is the installed ``.msg`` text (with its nested types), so every field a message
    gains (the scheme's statistic, estimate and scores of ``FdiStatus``) is declared with no change here.
    """
    schema = foxglove.Schema(name=topic.type, encoding="ros2msg", data=schema_text(topic.type).encode())
    return foxglove.Channel(topic.name, schema=schema, message_encoding="cdr")


def scheme_channel() -> foxglove.Channel:
    """The JSON channel :data:`SCHEME_TOPIC` with :data:`SCHEME_SCHEMA`."""
    schema = foxglove.Schema(name="msr.FdiScheme", encoding="jsonschema", data=json.dumps(SCHEME_SCHEMA).encode())
    return foxglove.Channel(SCHEME_TOPIC, schema=schema, message_encoding="json")


def _number(x: float) -> float | None:
    """JSON has no NaN: a value the scheme does not have is null."""
    x = float(x)
    return x if math.isfinite(x) else None


def _ratio(num: float, den: float) -> float | None:
    return _number(num / den) if math.isfinite(den) and den > 0 else None


def _numbers(xs: Sequence[float]) -> list[float | None]:
    return [_number(x) for x in xs]


def scheme_message(s: FdiSample, fault: Fault | None) -> dict[str, Any]:
    """The :data:`SCHEME_TOPIC` message of one FDI record ``s``, beside the injected ``fault`` (None: none heard).

    A threshold of 0 or NaN means the scheme has no sequential test (a message that never set the
    field carries 0): its statistic, threshold and ratio are then null, as NaN ones are.
    """
    sequential = math.isfinite(s.statistic_threshold) and s.statistic_threshold > 0
    return {
        "residual_norm": _number(s.residual_norm),
        "threshold": _number(s.threshold),
        "residual_over_threshold": _ratio(s.residual_norm, s.threshold),
        "statistic": _number(s.statistic) if sequential else None,
        "statistic_threshold": _number(s.statistic_threshold) if sequential else None,
        "statistic_over_threshold": _ratio(s.statistic, s.statistic_threshold) if sequential else None,
        "detected": bool(s.detected),
        "detected_by": detected_by_name(s.detected_by),
        "isolated_thruster": int(s.isolated_thruster),
        "confirmed": bool(s.confirmed),
        "fault_kind": fault_kind_name(s.fault_kind),
        "magnitude_symbol": magnitude_symbol(fault_kind(s.fault_kind)),
        "magnitude": _number(s.magnitude),
        "onset_estimate_s": _number(s.onset_estimate_s),
        "estimate": estimate_text(s.fault_kind, s.magnitude, s.onset_estimate_s),
        "excess_scores": _numbers(s.excess_scores),
        "deficit_scores": _numbers(s.deficit_scores),
        "truth_kind": "none" if fault is None else fault.type.value,
        "truth_thruster": 0 if fault is None else int(fault.thruster),
        "truth_magnitude": None if fault is None else true_magnitude(fault),
        "truth_onset_s": None if fault is None else float(fault.onset_s),
        "versus_truth": comparison_text(s.fault_kind, s.magnitude, s.onset_estimate_s, fault),
    }


def _plot(title: str, series: list[fl.PlotSeries], y_label: str, **config: Any) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(paths=series, show_legend=True, y_axis_label=y_label, is_synced=True, **config),
    )


def build_layout() -> fl.Layout:
    """The Foxglove layout of the FDI: the paper's test and the scheme's, which declared, the estimate, the scores.

    Foxglove's plots have no log scale, so the two tests are also drawn over their own thresholds
    (declaring at 1) from :data:`SCHEME_TOPIC`, where an LLR of thousands of h and a ‖r‖ of a few
    J_T share one axis; the raw values against their thresholds have a plot each.
    """
    status, scheme, fdir = topics.FDI_STATUS, SCHEME_TOPIC, topics.FDIR_COMMAND
    tests = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                content=_plot(
                    "‖r‖ against J_T, threshold test (32)",
                    [
                        fl.PlotSeries(value=f"{status}.residual_norm", label="‖r(k)‖ (m)"),
                        fl.PlotSeries(value=f"{status}.threshold", label="J_T (m)", line_style="dashed"),
                    ],
                    "m",
                )
            ),
            fl.SplitItem(
                content=_plot(
                    "sequential statistic against its threshold h",
                    [
                        fl.PlotSeries(value=f"{status}.statistic", label="statistic (LLR)"),
                        fl.PlotSeries(value=f"{status}.statistic_threshold", label="h", line_style="dashed"),
                    ],
                    "LLR",
                )
            ),
            fl.SplitItem(
                content=_plot(
                    "both tests over their thresholds (declare at 1)",
                    [
                        fl.PlotSeries(value=f"{scheme}.residual_over_threshold", label="‖r‖ / J_T"),
                        fl.PlotSeries(value=f"{scheme}.statistic_over_threshold", label="statistic / h"),
                    ],
                    "× threshold",
                )
            ),
        ],
    )
    decisions = fl.StateTransitionsPanel(
        title="which test declared, estimated kind, isolated thruster; the recovery (closed loop)",
        config=fl.StateTransitionsConfig(
            paths=[
                fl.StateTransitionsSeries(value=f"{scheme}.detected_by", label="declared by"),
                fl.StateTransitionsSeries(value=f"{scheme}.fault_kind", label="estimated kind"),
                fl.StateTransitionsSeries(value=f"{scheme}.truth_kind", label="injected kind"),
                fl.StateTransitionsSeries(value=f"{status}.isolated_thruster", label="isolated thruster"),
                # FdirCommand's codes: mode 0 nominal, 1 reconfigured, 2 CAM; branch 0 A, 1 B
                fl.StateTransitionsSeries(value=f"{fdir}.mode", label="recovery mode"),
                fl.StateTransitionsSeries(value=f"{fdir}.branch", label="thruster branch"),
            ],
            is_synced=True,
        ),
    )
    estimate = _plot(
        "estimated magnitude (c or ψ) against the truth",
        [
            fl.PlotSeries(value=f"{scheme}.magnitude", label="estimated c or ψ"),
            fl.PlotSeries(value=f"{scheme}.truth_magnitude", label="injected c or ψ", line_style="dashed"),
        ],
        "c or ψ",
    )
    scores = _plot(
        "hypothesis scores per thruster (index 0 = T1), latest status",
        [
            fl.PlotSeries(value=f"{status}.excess_scores[:]", label="excess"),
            fl.PlotSeries(value=f"{status}.deficit_scores[:]", label="deficit"),
        ],
        "score",
        x_axis_val="index",
    )
    words = fl.RawMessagesPanel(
        title="the scheme's outputs in words", config=fl.RawMessagesConfig(topic_path=scheme, expansion="all")
    )
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=decisions),
            fl.SplitItem(content=estimate),
            fl.SplitItem(content=scores),
            fl.SplitItem(content=words, proportion=1.5),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[fl.SplitItem(content=tests), fl.SplitItem(content=right)])
    )


class RelayNode(Node):
    """Raw subscriptions to every graph topic, each logging to its channel on ``server``."""

    def __init__(self, server: WebSocketServer) -> None:
        super().__init__(topics.FOXGLOVE)
        self.server = server
        self.clock_ns: int | None = None
        self.fault: Fault | None = None
        """The last fault truth heard (None: none yet, or a fault-free run)."""
        self.channels = {t.name: channel_for(t) for t in topics.TOPICS}
        self.scheme = scheme_channel()
        for t in topics.TOPICS:
            self.create_subscription(import_type(t.type), t.name, self._callback(t), qos.VIEW, raw=True)

    def _callback(self, topic: topics.Topic) -> Callable[[bytes], None]:
        channel = self.channels[topic.name]
        is_clock = topic.name == topics.CLOCK
        is_status = topic.name == topics.FDI_STATUS
        is_fault = topic.name == topics.FAULT_TRUTH

        def on_message(data: bytes) -> None:
            t_ns = log_time_ns(topic.type, data, self.clock_ns or 0)
            if is_clock:
                if self.clock_ns is not None and t_ns < self.clock_ns:
                    self.server.clear_session()
                    self.fault = None
                self.clock_ns = t_ns
                self.server.broadcast_time(t_ns)
            channel.log(data, log_time=t_ns)
            if is_fault:
                self._on_fault(data)
            elif is_status:
                # decoded only here, at 10 Hz: every other topic stays raw bytes, relayed untouched
                sample = wire.fdi_sample(deserialize_message(data, FdiStatus))
                self.scheme.log(scheme_message(sample, self.fault), log_time=t_ns)

        return on_message

    def _on_fault(self, data: bytes) -> None:
        try:
            self.fault = wire.fault(deserialize_message(data, FaultTruth))
        except ValueError:  # a fault_type this build does not know: say nothing rather than something wrong
            self.fault = None


def build_parser() -> argparse.ArgumentParser:
    p = cli_args.Parser(prog="msr-foxglove", description=__doc__.split("\n")[0])
    add_domain_argument(p)
    p.add_argument(
        "--port", type=cli_args.port, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT}; 0: any free)"
    )
    p.add_argument("--host", default=HOST, help=f"address to bind: only {HOST} is accepted")
    p.add_argument(
        "--layout",
        type=Path,
        metavar="FILE.json",
        help="write the Foxglove layout of the FDI to FILE.json and exit (import it in Foxglove: Layouts, Import)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    prog = "msr-foxglove"
    args = build_parser().parse_args(argv)
    if args.layout is not None:
        try:
            args.layout.write_text(build_layout().to_json() + "\n")
        except OSError as err:
            print(f"{prog}: --layout {args.layout}: cannot write ({err.strerror})", file=sys.stderr)
            return 2
        print(f"{prog}: layout written to {args.layout}", file=sys.stderr)
        return 0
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
