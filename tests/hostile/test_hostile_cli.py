"""Hostile command lines: every command refuses bad arguments with exit 2 and a message naming the
problem on stderr (one line; no traceback), within seconds, without starting a node or a worker.

Most cases call each command's ``main(argv)`` in this process with everything that would start
processes replaced by a tripwire; a few run the installed console scripts as a user would.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import yaml
from hostile_support import SCENARIOS, child_processes, nodes_under
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from msr_orchestrator.bag.writer import BagWriter
from msr_orchestrator.graph.recorder import qos_entries
from msr_ros import qos
from msr_ros.convert import stamp
from msr_ros.msgdefs import schema_text, type_hash

MODULES = {
    "msr-run": "msr_orchestrator.graph.run",
    "msr-replay": "msr_orchestrator.graph.replay",
    "msr-campaign": "msr_orchestrator.studies.campaign.runner",
    "msr-table1": "msr_orchestrator.studies.table1",
    "msr-bench": "msr_orchestrator.studies.bench",
    "msr-fdi-design": "msr_fdi_node.design_table",
    "msr-report": "msr_orchestrator.report.cli",
    "msr-dashboard": "msr_orchestrator.live.dashboard",
    "msr-foxglove": "msr_orchestrator.live.foxglove_relay",
}


@pytest.fixture
def files(tmp_path: Path) -> dict[str, str]:
    """Every kind of hostile path a case refers to as ``{name}``."""
    scenario = tmp_path / "scenario.yaml"
    shutil.copy(SCENARIOS / "stuck_open.yaml", scenario)
    (tmp_path / "latin1.yaml").write_bytes(b"name: caf\xe9\n")
    (tmp_path / "empty.yaml").write_bytes(b"")
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "empty_bag").mkdir()
    (tmp_path / "random.mcap").write_bytes(bytes(range(256)) * 16)
    (tmp_path / "a_file").write_text("not a folder\n")
    run = tmp_path / "run"
    bag = BagWriter(run / "bag")
    bag.add_topic(
        "/clock", "rosgraph_msgs/msg/Clock", schema_text("rosgraph_msgs/msg/Clock"), qos_entries(qos.DATA),
        type_hash("rosgraph_msgs/msg/Clock"),
    )  # fmt: skip
    for k in range(3):
        bag.write("/clock", serialize_message(Clock(clock=stamp(k * 100_000_000))), k * 100_000_000)
    bag.close()
    shutil.copy(scenario, run / "scenario.yaml")
    lone = tmp_path / "lone"
    shutil.copytree(run / "bag", lone / "bag")  # a readable bag with no scenario.yaml beside it
    spec = {
        "base": str(scenario),
        "overrides": ["time.duration_s=80"],
        "fault_free_seeds": {"first": 1, "count": 1},
    }
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    spec["faults"] = {"thrusters": [9], "kinds": [{"type": "stuck_open"}], "onsets_s": [1.0], "duration_s": 1.0,
                      "seeds": {"first": 1, "count": 1}}  # fmt: skip
    (tmp_path / "bad_spec.yaml").write_text(yaml.safe_dump(spec))
    names = {
        "scenario": scenario,
        "latin1": tmp_path / "latin1.yaml",
        "empty": tmp_path / "empty.yaml",
        "dir": tmp_path / "a_dir",
        "nothere": tmp_path / "nothere.yaml",
        "empty_bag": tmp_path / "empty_bag",
        "random_mcap": tmp_path / "random.mcap",
        "file": tmp_path / "a_file",
        "bag": run / "bag",
        "lone_bag": lone / "bag",
        "spec": tmp_path / "spec.yaml",
        "bad_spec": tmp_path / "bad_spec.yaml",
        "out": tmp_path / "out",
    }
    return {k: str(v) for k, v in names.items()}


def _speeds(cli: str, *before: str) -> list[tuple[str, list[str], str]]:
    return [(cli, [*before, "--speed", v], "argument --speed") for v in ("0", "-1", "nan", "inf", "fast", "")]


CASES: list[tuple[str, list[str], str]] = [
    # msr-run
    ("msr-run", [], "the following arguments are required: scenario"),
    ("msr-run", ["{scenario}", "--bogus"], "unrecognized arguments: --bogus"),
    *_speeds("msr-run", "{scenario}"),
    ("msr-run", ["{nothere}"], "nothere.yaml: no such file"),
    ("msr-run", ["{dir}"], "a_dir: is a directory"),
    ("msr-run", ["{latin1}"], "not UTF-8"),
    ("msr-run", ["{empty}"], "must be a mapping of fields"),
    *[("msr-run", ["{scenario}", "--seed", v], "argument --seed") for v in ("-1", "1.5", "abc", "4294967296", "1e3")],
    *[("msr-run", ["{scenario}", "--set", v], "argument --set") for v in ("foo", "=3", "a..b=1", "fault.thruster=[")],
    ("msr-run", ["{scenario}", "--set", "fault.thruster=9"], "fault.thruster: Input should be less than or equal to 8"),
    ("msr-run", ["{scenario}", "--out", "{file}"], "a_file: exists and is not a directory"),
    ("msr-run", ["{scenario}", "--out", "{file}/x"], "is not a directory"),
    *[("msr-run", ["{scenario}", "--stall-timeout", v], "argument --stall-timeout") for v in ("0", "nan", "-5", "x")],
    ("msr-run", ["{scenario}", "--compression", "lz4"], "invalid choice: 'lz4'"),
    ("msr-run", ["x" * 5000], "(5000 characters): File name too long"),
    ("msr-run", ["{scenario}", "--out", "y/" * 3000], "(6000 characters): File name too long"),
    # msr-replay
    ("msr-replay", ["{random_mcap}"], "random.mcap: not an MCAP file"),
    ("msr-replay", ["{empty_bag}"], "empty_bag"),
    ("msr-replay", ["{nothere}"], "nothere.yaml"),
    ("msr-replay", ["{bag}", "--bogus"], "unrecognized arguments: --bogus"),
    *_speeds("msr-replay", "{bag}"),
    ("msr-replay", ["{bag}", "--param", "fdi.threshold_m=0.02"], "--param only applies with --rerun-fdi"),
    ("msr-replay", ["{bag}", "--rerun-fdi", "--param", "foo"], "expected KEY=VALUE"),
    ("msr-replay", ["{bag}", "--rerun-fdi", "--param", "fault.thruster=9"], "fault.thruster"),
    ("msr-replay", ["{bag}", "--rerun-fdi"], "the FDI cannot be rerun"),
    ("msr-replay", ["{lone_bag}"], "cannot read scenario"),
    # msr-campaign
    ("msr-campaign", ["{spec}"], "the following arguments are required: --out"),
    *[
        ("msr-campaign", ["{spec}", "--out", "{out}", "--workers", v], "argument --workers")
        for v in ("0", "-1", "x", "1000")
    ],
    ("msr-campaign", ["{nothere}", "--out", "{out}"], "no such file"),
    ("msr-campaign", ["{dir}", "--out", "{out}"], "is a directory"),
    ("msr-campaign", ["{spec}", "--out", "{file}"], "exists and is not a directory"),
    ("msr-campaign", ["{dir}/" + "z" * 300, "--out", "{out}"], "File name too long"),
    ("msr-campaign", ["{bad_spec}", "--out", "{out}"], "faults.thrusters.0: Input should be less than or equal to 8"),
    ("msr-campaign", ["{spec}", "--out", "{out}", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --engine"),
    ("msr-campaign", ["{spec}", "--out", "{out}", "--engine", "ray"], "invalid choice: 'ray'"),
    # msr-table1
    *[("msr-table1", ["--seeds", v], "argument --seeds") for v in ("0", "-1", "x", "1e9")],
    ("msr-table1", ["--validation-seeds", "-1"], "argument --validation-seeds"),
    *[("msr-table1", ["--margin", v], "argument --margin") for v in ("0.5", "nan", "inf", "x")],
    *[("msr-table1", ["--designs", v], "argument --designs") for v in ("bogus", "", "paper,paper")],
    ("msr-table1", ["--isolations", "nearest"], "argument --isolations"),
    *[("msr-table1", ["--thrusters", v], "argument --thrusters") for v in ("9", "0", "1,1", "a", "")],
    ("msr-table1", ["--workers", "0"], "argument --workers"),
    ("msr-table1", ["--scenario", "{nothere}"], "no such file"),
    ("msr-table1", ["--scenario", "{dir}"], "is a directory"),
    ("msr-table1", ["--set", "foo"], "argument --set"),
    ("msr-table1", ["--scenario", "{scenario}", "--set", "nav.lidar_noise_m=-1"], "nav.lidar_noise_m"),
    ("msr-table1", ["--out", "{file}"], "exists and is not a directory"),
    # msr-bench
    ("msr-bench", ["graph"], "unrecognized arguments: graph"),
    ("msr-bench", ["--only", "fast,nope"], "argument --only"),
    ("msr-bench", ["--only", "fdi,fdi"], "argument --only"),
    ("msr-bench", ["--repeat", "0"], "argument --repeat"),
    ("msr-bench", ["--campaign-runs", "1"], "argument --campaign-runs"),
    *[("msr-bench", ["--speed", v], "argument --speed") for v in ("0", "-1", "nan", "fast")],
    ("msr-bench", ["--scenario", "{nothere}"], "no such file"),
    ("msr-bench", ["--set", "foo"], "argument --set"),
    ("msr-bench", ["--scenario", "{scenario}", "--set", "fault.thruster=9"], "fault.thruster"),
    # msr-fdi-design
    ("msr-fdi-design", ["{nothere}"], "no such file"),
    ("msr-fdi-design", ["{dir}"], "is a directory"),
    ("msr-fdi-design", ["{latin1}"], "not UTF-8"),
    ("msr-fdi-design", ["{scenario}", "--set", "foo"], "argument --set"),
    ("msr-fdi-design", ["{scenario}", "--set", "fdi.eigenvalues=[1]"], "fdi.eigenvalues"),
    ("msr-fdi-design", ["--bogus"], "unrecognized arguments: --bogus"),
    # msr-report
    ("msr-report", ["{nothere}", "--out", "{out}"], "nothere.yaml"),
    ("msr-report", ["{empty_bag}", "--out", "{out}"], "empty_bag"),
    ("msr-report", ["{random_mcap}", "--out", "{out}"], "not an MCAP file"),
    ("msr-report", ["{bag}"], "the following arguments are required: --out"),
    ("msr-report", ["{bag}", "--out", "{out}", "--bogus"], "unrecognized arguments: --bogus"),
    # msr-dashboard
    *[("msr-dashboard", ["--duration", v], "--duration") for v in ("0", "-1", "nan", "fast")],
    *[("msr-dashboard", ["--width", v], "--width") for v in ("x", "10")],
    *[("msr-dashboard", ["--domain-id", v], "--domain-id") for v in ("x", "-1", "1000")],
    ("msr-dashboard", ["--wait-for", "status"], "--wait-for only applies with --once"),
    ("msr-dashboard", ["--save", "frame.txt"], "--save frame.txt"),
    ("msr-dashboard", ["--bogus"], "unrecognized arguments: --bogus"),
    # msr-foxglove
    *[("msr-foxglove", ["--port", v], "--port") for v in ("x", "-1", "70000")],
    ("msr-foxglove", ["--host", "0.0.0.0"], "--host 0.0.0.0"),
    ("msr-foxglove", ["--domain-id", "x"], "--domain-id"),
    ("msr-foxglove", ["--bogus"], "unrecognized arguments: --bogus"),
]


def _module(cli: str) -> ModuleType:
    return pytest.importorskip(MODULES[cli])


def _tripwires(monkeypatch: pytest.MonkeyPatch) -> None:
    """Everything a command would start (node processes, worker pools, a ROS session) raises."""

    def tripwire(*_a: object, **_k: object) -> None:
        raise AssertionError("a bad argument reached the code that starts processes")

    from msr_orchestrator.graph import launch as graph
    from msr_orchestrator.studies import table1
    from msr_orchestrator.studies.campaign import engines as campaign

    monkeypatch.setattr(graph.GraphRun, "start", tripwire)
    monkeypatch.setattr(campaign.LocalEngine, "__init__", tripwire)
    monkeypatch.setattr(campaign.DaskEngine, "__init__", tripwire)
    monkeypatch.setattr(table1, "ProcessPoolExecutor", tripwire)
    for name in ("msr_orchestrator.live.dashboard", "msr_orchestrator.live.foxglove_relay"):
        module = sys.modules.get(name)
        if module is not None and hasattr(module, "ros_session"):
            monkeypatch.setattr(module, "ros_session", tripwire)


def _fill(argv: list[str], files: dict[str, str]) -> list[str]:
    return [a.format(**files) for a in argv]


@pytest.mark.parametrize(("cli", "argv", "message"), CASES, ids=[f"{c}:{' '.join(a)}"[:100] for c, a, _ in CASES])
def test_a_bad_argument_exits_2_naming_the_problem(
    cli: str, argv: list[str], message: str, files: dict[str, str], monkeypatch, capsys
) -> None:
    module = _module(cli)
    _tripwires(monkeypatch)
    children = set(child_processes())  # earlier tests may leave helpers (a multiprocessing resource tracker)
    try:
        code = module.main(_fill(argv, files))
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and err.strip(), err
    assert message in err, err
    assert set(child_processes()) <= children


REQUIRED = {
    "msr-run": ["{scenario}"],
    "msr-replay": ["{bag}"],
    "msr-campaign": ["{spec}", "--out", "{out}"],
    "msr-report": ["{bag}", "--out", "{out}"],
}
"""The arguments each command requires, so that the unknown flag is the error."""


@pytest.mark.parametrize("cli", sorted(MODULES))
def test_argument_errors_are_one_line(cli: str, files: dict[str, str], capsys) -> None:
    """A usage error is one line (``PROG: error: ... (see PROG --help)``), not a usage block."""
    module = _module(cli)
    with pytest.raises(SystemExit) as exc:
        module.main([*_fill(REQUIRED.get(cli, []), files), "--bogus-flag"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.count("\n") == 1 and "--bogus-flag" in err and f"see {cli} --help" in err, err


def test_replay_names_an_out_that_is_a_file(files: dict[str, str], monkeypatch, capsys) -> None:
    """``msr-replay BAG --out FILE``: exit 2 naming --out, before any node starts."""
    module = _module("msr-replay")
    _tripwires(monkeypatch)
    try:
        code = module.main([files["bag"], "--out", files["file"]])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "--out" in err and "a_file" in err, err


SUBPROCESS_CASES = [
    ("msr-run", ["{scenario}", "--speed", "nan"], "argument --speed"),
    ("msr-run", ["{latin1}"], "not UTF-8"),
    ("msr-run", ["{scenario}", "--set", "fault.thruster=9", "--out", "{out}"], "fault.thruster"),
    ("msr-replay", ["{random_mcap}"], "not an MCAP file"),
    ("msr-campaign", ["{bad_spec}", "--out", "{out}"], "faults.thrusters.0"),
    ("msr-table1", ["--thrusters", "9"], "argument --thrusters"),
    ("msr-bench", ["--scenario", "{scenario}", "--set", "fault.thruster=9"], "fault.thruster"),
    ("msr-fdi-design", ["{dir}"], "is a directory"),
    ("msr-report", ["{random_mcap}", "--out", "{out}"], "not an MCAP file"),
    ("msr-dashboard", ["--duration", "nan"], "--duration"),
    ("msr-foxglove", ["--host", "0.0.0.0"], "--host 0.0.0.0"),
]


@pytest.mark.parametrize(
    ("cli", "argv", "message"), SUBPROCESS_CASES, ids=[f"{c}:{' '.join(a)}" for c, a, _ in SUBPROCESS_CASES]
)
def test_the_installed_command_exits_2_with_one_message(
    cli: str, argv: list[str], message: str, files: dict[str, str], tmp_path: Path
) -> None:
    _module(cli)
    script = Path(sys.executable).parent / cli
    command = [str(script)] if script.exists() else [sys.executable, "-m", MODULES[cli]]
    p = subprocess.run(
        [*command, *_fill(argv, files)],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
        cwd=tmp_path,  # default output folders (runs/...) would land here
    )
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and message in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1, p.stderr
    assert p.stdout == ""
    assert nodes_under(tmp_path) == []
    assert not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()
