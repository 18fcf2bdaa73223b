"""A running node's parameters through the standard ROS parameter services: declared, typed, described, read-only.

One real FDI node process, started as ``msr-run`` starts it (the run's parameter file, loopback-only DDS on a
leased domain), is asked ``/msr_fdi/list_parameters``, ``describe_parameters``, ``get_parameters`` and
``set_parameters`` from this process; a parameter file the schema refuses stops a node with a message naming
the field.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml
from conftest import SCENARIOS
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor

from msr_common import topics
from msr_common.flat_params import flatten
from msr_common.scenario import Scenario, load_scenario, scenario_to_mapping
from msr_orchestrator.graph.domain import DomainLease
from msr_orchestrator.graph.launch import MODULES, GraphRun
from msr_ros.environment import LOCALHOST_ENV, ros_environment

pytestmark = pytest.mark.graph

NODE = topics.FDI
SERVICE_TIMEOUT_S = 60.0
"""The FDI node answers once its design is computed (a few seconds on a loaded machine)."""
RUN_READ = {"run.nodes", "run.timing_file"}
"""The ``run.*`` parameters the FDI node reads."""
ROS_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters every rclpy node of Jazzy declares itself."""


@dataclass
class Running:
    scenario: Scenario
    process: subprocess.Popen[bytes]
    domain_id: int
    log: Path


def _params_file(tmp_path: Path, scenario: Scenario) -> Path:
    """The parameter file msr-run writes for a run of the FDI node alone."""
    graph = GraphRun(scenario, tmp_path, nodes=(NODE,))
    graph.write_params()
    return graph.folder.params_file


def _start(params_file: Path, lease: DomainLease) -> tuple[subprocess.Popen[bytes], Path]:
    log = params_file.parent / f"{NODE}.log"
    with open(log, "wb") as out:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                MODULES[NODE],
                "--ros-args",
                "-r",
                f"__node:={NODE}",
                "--params-file",
                str(params_file),
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=ros_environment(lease.domain_id),
            start_new_session=True,
        )
    return p, log


def _stop(p: subprocess.Popen[bytes]) -> int:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=5)
    return p.returncode


@pytest.fixture
def fdi_node(tmp_path: Path) -> Iterator[Running]:
    scenario = load_scenario(SCENARIOS / "stuck_open.yaml")
    lease = DomainLease()
    p, log = _start(_params_file(tmp_path, scenario), lease)
    try:
        yield Running(scenario, p, lease.domain_id, log)
    finally:
        code = _stop(p)
        lease.release()
    assert code == 0, log.read_text(errors="replace")


class Client:
    """A node of this process on the running node's domain that calls its parameter services."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("msr_parameter_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, srv_type: Any, service: str, request: Any) -> Any:
        client = self.node.create_client(srv_type, f"/{NODE}/{service}")
        assert client.wait_for_service(timeout_sec=SERVICE_TIMEOUT_S), f"/{NODE}/{service} did not come up"
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.done(), f"/{NODE}/{service} did not answer"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def client(fdi_node: Running, monkeypatch: pytest.MonkeyPatch) -> Iterator[Client]:
    for key, value in LOCALHOST_ENV.items():
        monkeypatch.setenv(key, value)
    c = Client(fdi_node.domain_id)
    try:
        yield c
    finally:
        c.close()


def _describe(client: Client, names: list[str]) -> dict[str, Any]:
    res = client.call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names))
    return {d.name: d for d in res.descriptors}


def _get(client: Client, name: str) -> Any:
    (value,) = client.call(GetParameters, "get_parameters", GetParameters.Request(names=[name])).values
    return value


def test_every_parameter_read_is_declared_typed_described_and_read_only(fdi_node: Running, client: Client) -> None:
    listed = client.call(ListParameters, "list_parameters", ListParameters.Request()).result.names
    flat = flatten(scenario_to_mapping(fdi_node.scenario))
    assert set(flat) | RUN_READ <= set(listed)
    assert set(listed) - set(flat) - RUN_READ <= ROS_OWN

    d = _describe(client, [*flat, *RUN_READ])
    assert all(d[n].read_only and d[n].description for n in [*flat, *RUN_READ])

    threshold = d["fdi.threshold_m"]
    assert threshold.type == ParameterType.PARAMETER_DOUBLE
    (r,) = threshold.floating_point_range
    assert (r.from_value, r.to_value, r.step) == (0.0, 1000.0, 0.0)
    assert threshold.description.startswith("J_T of decision (32), m.")  # the unit, and the paper's equation
    assert "(0, 1000]" in threshold.additional_constraints  # the lower bound is exclusive: said in words

    window = d["fdi.window_samples"]
    assert window.type == ParameterType.PARAMETER_INTEGER
    (w,) = window.integer_range
    assert (w.from_value, w.to_value, w.step) == (1, 10000, 1)
    assert "samples" in window.description

    (t,) = d["fault.thruster"].integer_range
    assert (d["fault.thruster"].type, t.from_value, t.to_value) == (ParameterType.PARAMETER_INTEGER, 1, 8)
    assert d["fault.type"].type == ParameterType.PARAMETER_STRING
    assert "one of: stuck_open, stuck_closed, stuck_at, loss_of_efficiency" in d["fault.type"].additional_constraints
    positions = d["thrusters.positions_body_m"]
    assert positions.type == ParameterType.PARAMETER_DOUBLE_ARRAY and not positions.floating_point_range
    assert positions.additional_constraints.startswith("24 elements (8 rows of 3")
    (e,) = [c for c in d["fdi.eigenvalues"].additional_constraints.split("; ") if c.startswith("9 elements")]
    assert e.endswith("each in [-1000, -0.001]")
    assert d["run.nodes"].type == ParameterType.PARAMETER_STRING_ARRAY
    assert (
        d["run.timing_file"].type == ParameterType.PARAMETER_STRING and "msr-bench" in d["run.timing_file"].description
    )

    assert _get(client, "fdi.threshold_m").double_value == fdi_node.scenario.fdi.threshold_m == 0.0135
    assert list(_get(client, "run.nodes").string_array_value) == [NODE]


def test_a_read_only_parameter_refuses_a_set(fdi_node: Running, client: Client) -> None:
    wanted = ParameterMsg(
        name="fdi.threshold_m", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5)
    )
    (result,) = client.call(SetParameters, "set_parameters", SetParameters.Request(parameters=[wanted])).results
    assert not result.successful and "read-only" in result.reason
    assert _get(client, "fdi.threshold_m").double_value == 0.0135
    assert fdi_node.process.poll() is None  # refused, not fallen over


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("fault.bogus", 1, "fault.bogus: unknown field (given 1)"),
        ("fdi.window_samples", 0, "fdi.window_samples: Input should be greater than or equal to 1 (given 0)"),
        ("fdi.threshold_m", "0.5", "fdi.threshold_m: Input should be a valid number (given '0.5')"),
    ],
    ids=["unknown-key", "out-of-range", "wrong-type"],
)
def test_a_parameter_file_the_schema_refuses_stops_the_node(tmp_path: Path, key: str, value: Any, message: str) -> None:
    lease = DomainLease()
    try:
        params_file = _params_file(tmp_path, load_scenario(SCENARIOS / "stuck_open.yaml"))
        doc = yaml.safe_load(params_file.read_text())
        doc["/**"]["ros__parameters"][key] = value
        params_file.write_text(yaml.safe_dump(doc))
        p, log = _start(params_file, lease)
        code = p.wait(timeout=60)
    finally:
        lease.release()
    text = log.read_text(errors="replace")
    assert code == 1, text
    assert f"{NODE}: invalid parameters: {NODE} parameters: {message}" in text
