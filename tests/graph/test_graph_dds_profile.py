"""The Fast DDS profile the launcher gives the nodes: writers' heartbeat every 0.1 s, a user's own profile kept.

A node is started as ``msr-run`` starts it (:class:`GraphRun`, the FDI node alone); its environment, read
from ``/proc``, names the run folder's profile, and its log holds no complaint of Fast DDS's XML parser.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import SCENARIOS

from msr_common import topics
from msr_common.scenario import load_scenario
from msr_orchestrator.graph.domain import DomainLease
from msr_orchestrator.graph.launch import DDS_PROFILES_ENV, GraphRun
from msr_orchestrator.graph.processes import read_process

pytestmark = pytest.mark.graph

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _heartbeat_s(profile: Path) -> float:
    """The default data writer's heartbeat period of a Fast DDS profile file (s)."""
    writer = ET.parse(profile).getroot().find("p:data_writer[@is_default_profile='true']", NS)
    assert writer is not None
    period = writer.find("p:times/p:heartbeatPeriod", NS)
    assert period is not None
    return int(period.findtext("p:sec", namespaces=NS)) + int(period.findtext("p:nanosec", namespaces=NS)) * 1e-9


def _wait_for_log(graph: GraphRun, text: str, timeout_s: float = 120.0) -> None:
    """Until the FDI node's log holds ``text``; fails if the node exits first."""
    end = time.monotonic() + timeout_s
    log = graph.folder.log_file(topics.FDI)
    while text not in log.read_text(errors="replace"):
        assert graph.procs[topics.FDI].poll() is None, log.read_text(errors="replace")
        assert time.monotonic() < end, f"no {text!r} in {log} within {timeout_s:.0f} s"
        time.sleep(0.05)


def test_the_nodes_read_the_run_folders_profile(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in DDS_PROFILES_ENV:
        monkeypatch.delenv(name, raising=False)
    graph = GraphRun(load_scenario(SCENARIOS / "stuck_open.yaml"), tmp_path / "run", nodes=(topics.FDI,))
    lease = DomainLease()
    try:
        graph.start(lease)
        node = read_process(graph.procs[topics.FDI].pid)
        assert node is not None
        environ = node.environ
        _wait_for_log(graph, "fdi.scheme")  # stopped once up, not while it imports
    finally:
        graph.stop()
        lease.release()
    profile = graph.folder.dds_profile_file
    assert environ[DDS_PROFILES_ENV[0]] == str(profile)
    assert _heartbeat_s(profile) == 0.1
    assert graph.procs[topics.FDI].returncode == 0
    log = graph.folder.log_file(topics.FDI).read_text(errors="replace")
    assert "fdi.scheme" in log and "XMLPARSER" not in log  # the node came up, its profile parsed


def test_a_users_own_profile_is_left_in_place(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mine = tmp_path / "mine.xml"
    mine.write_text("<profiles/>\n")
    monkeypatch.setenv(DDS_PROFILES_ENV[0], str(mine))
    graph = GraphRun(load_scenario(SCENARIOS / "stuck_open.yaml"), tmp_path / "run", nodes=())
    lease = DomainLease()
    try:
        graph.start(lease)  # no node: only the run folder's files are written
    finally:
        graph.stop()
        lease.release()
    assert graph.folder.params_file.exists() and not graph.folder.dds_profile_file.exists()
    assert mine.read_text() == "<profiles/>\n"
