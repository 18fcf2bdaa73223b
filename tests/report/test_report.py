"""msr-report: figures and markdown from a short graph run's bag and from a small campaign, numbers checked.

The bag comes from a real ``msr-run`` (thruster 1 stuck open at 40 s in a 60 s flight: the in-process
path writes no bag; open loop, and closed loop with the recovery switching to branch B), the campaign
from ``msr-campaign`` on a tiny spec; each is made once per module.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import json
import math
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from msr_common import topics, wire
from msr_common.dispersions import drawn_dispersions, with_drawn
from msr_common.samples import (
    ACTION_NONE,
    ACTION_SWITCH_BRANCH,
    BRANCH_A,
    BRANCH_B,
    DETECTED_BY_SEQUENTIAL,
    DETECTED_BY_THRESHOLD,
    MODE_NOMINAL,
    MODE_RECONFIGURED,
    FdirDecision,
    FdiSample,
    FdiTrace,
)
from msr_common.scenario import DrawnDispersions, Fault, FaultType, Scenario, load_scenario
from msr_fdi_node.evaluation import max_active_statistic
from msr_orchestrator.bag.reader import messages
from msr_orchestrator.outcomes import recovery_outcome
from msr_orchestrator.report import bag_report
from msr_orchestrator.report.cli import main
from msr_orchestrator.report.figures import styled
from msr_orchestrator.report.scheme_outputs import (
    comparison_text,
    detected_by_name,
    estimate_text,
    fault_kind_name,
    magnitude_symbol,
)
from msr_orchestrator.studies.campaign import runner as campaign
from msr_orchestrator.studies.table1 import PAPER_DETECTION_S, PAPER_ISOLATION_S

ROOT = Path(__file__).resolve().parents[2]
BAG_FIGURES = ("fdi.png", "trajectory.png", "thrusters.png", "nav_error.png")
CAMPAIGN_FIGURES = ("detection_times.png", "isolation_times.png", "roc.png")


def _graph_helpers():
    """tests/graph/conftest.py (run_msr), loaded under its own name: it is not importable from here."""
    spec = importlib.util.spec_from_file_location("graph_helpers", ROOT / "tests" / "graph" / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["graph_helpers"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def assert_png(path: Path) -> tuple[int, int]:
    """A valid PNG of at least 600 x 600 px and 10 kB; returns (width, height) from its IHDR."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert data[12:16] == b"IHDR", path
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width >= 600 and height >= 600, (path, width, height)
    assert len(data) > 10_000, (path, len(data))
    assert data[-8:-4] == b"IEND", path
    return width, height


def markdown_table(text: str, first_header: str) -> dict[str, list[str]]:
    """The rows of the markdown table whose header starts with ``| first_header |``: first cell -> other cells."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def _files(stdout: str) -> list[str]:
    return [Path(line).name for line in stdout.split()]


# ---------------------------------------------------------------------------------------------- bag


def _short_run(tmp_path_factory: pytest.TempPathFactory, scheme: str, *overrides: str) -> Path:
    """60 s of the graph on stuck_open.yaml, thruster 1 open from 40 s for 15 s, with ``fdi.scheme = scheme``
    and the further ``overrides`` (``key=value``)."""
    out = tmp_path_factory.mktemp(f"report-{scheme}") / "run"
    args = ["time.duration_s=60", "fault.onset_s=40", "fault.duration_s=15", f"fdi.scheme={scheme}", *overrides]
    done = _graph_helpers().run_msr("stuck_open.yaml", out, *(x for a in args for x in ("--set", a)), timeout=180)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # the paper's scheme alone: no scheme.png (test_report_of_a_glr_run covers the sequential test's outputs)
    return _short_run(tmp_path_factory, "paper")


@pytest.mark.graph
def test_bag_report_figures_and_numbers_match_the_run(run_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main([str(run_dir), "--out", str(out)]) == 0
    assert _files(capsys.readouterr().out) == [*BAG_FIGURES, "report.md"]
    sizes = {name: assert_png(out / name) for name in BAG_FIGURES}
    assert sizes["fdi.png"] == (1300, 1430)  # 10 x 11 in at 130 dpi
    text = (out / "report.md").read_text()
    for name in BAG_FIGURES:
        assert f"]({name})" in text
    table = {k: v[0] for k, v in markdown_table(text, "quantity").items()}
    result = json.loads((run_dir / "result.json").read_text())
    fdi = result["fdi"]
    assert fdi["detected"] and fdi["correct"]  # the short flight still shows the paper's case
    assert table["scenario"] == result["scenario"] == "stuck_open"
    assert table["seed"] == str(result["seed"])
    assert table["fault truth"] == "thruster 1 stuck_open from 40.0 s to 55.0 s"
    assert table["detected"] == "yes" and table["correct"] == "yes" and table["false alarm"] == "no"
    assert float(table["detection time after the onset (s)"]) == pytest.approx(fdi["detection_time_s"], abs=5e-4)
    assert float(table["isolation time after the onset (s)"]) == pytest.approx(fdi["isolation_time_s"], abs=5e-4)
    assert int(table["isolated thruster"]) == fdi["isolated_thruster"] == 1
    assert float(table["max fault-free ‖r‖ (m)"]) == pytest.approx(fdi["max_fault_free_norm"], rel=1e-5)
    assert float(table["threshold J_T (m)"]) == pytest.approx(fdi["threshold"], rel=1e-6)
    assert table["agrees with result.json"] == "yes"
    assert table["N, N_c (samples)"] == "20, 10"
    # the paper's scheme: its own test declared, and it computes no sequential statistic nor estimate
    assert table["FDI scheme"] == "paper" and table["declared by"] == "threshold test (32)"
    assert table["sequential test, fault estimate"] == "none in this scheme"
    assert "estimated fault kind" not in table and "**Estimate against the truth**" not in text
    assert "## Recovery" not in text  # open loop: no recovery acted

    # and the same numbers straight from the FdiStatus messages, without the report's reader
    t, norm, armed, detected, isolated = [], [], [], [], []
    for _, t_ns, msg in messages(run_dir / "bag", [topics.FDI_STATUS]):
        t.append(wire.to_s(t_ns))
        norm.append(msg.residual_norm)
        armed.append(msg.armed)
        detected.append(msg.detected)
        isolated.append(msg.isolated_thruster)
    t, norm, armed = np.array(t), np.array(norm), np.array(armed, dtype=bool)
    before = armed & (t < 40.0 - 1e-9) & np.isfinite(norm)
    assert float(table["max fault-free ‖r‖ (m)"]) == pytest.approx(norm[before].max(), rel=1e-5)
    first_detection = t[np.argmax(detected)]
    assert float(table["first declaration instant (s)"]) == pytest.approx(first_detection, abs=5e-4)
    assert 40.0 < first_detection <= 41.5
    assert float(table["isolation time after the onset (s)"]) == pytest.approx(
        t[np.argmax(np.array(isolated) != 0)] - 40.0, abs=5e-4
    )
    active = armed & (t >= 40.0) & (t < 55.0)
    assert float(table["max ‖r‖ while the fault is active (m)"]) == pytest.approx(norm[active].max(), rel=1e-5)


@pytest.mark.graph
def test_bag_folder_and_mcap_give_the_same_report_byte_for_byte(run_dir: Path, tmp_path: Path) -> None:
    reference = tmp_path / "from-run"
    assert main([str(run_dir), "--out", str(reference)]) == 0
    for name, source in (("from-bag", run_dir / "bag"), ("from-mcap", run_dir / "bag" / "bag_0.mcap")):
        assert main([str(source), "--out", str(tmp_path / name)]) == 0
        for figure in BAG_FIGURES:  # deterministic rendering, and scenario.yaml found from either path
            assert (tmp_path / name / figure).read_bytes() == (reference / figure).read_bytes(), (name, figure)
        ref_lines = (reference / "report.md").read_text().splitlines()
        lines = (tmp_path / name / "report.md").read_text().splitlines()
        assert [a for a in ref_lines if not a.startswith("From")] == [b for b in lines if not b.startswith("From")]
        assert any(line.startswith(f"From `{source}` (") for line in lines)


@pytest.mark.graph
def test_a_bag_without_a_scenario_still_reports_from_its_messages(run_dir: Path, tmp_path: Path) -> None:
    bag = tmp_path / "lonely" / "bag"
    shutil.copytree(run_dir / "bag", bag)
    assert main([str(bag), "--out", str(tmp_path / "out")]) == 0
    table = {k: v[0] for k, v in markdown_table((tmp_path / "out" / "report.md").read_text(), "quantity").items()}
    fdi = json.loads((run_dir / "result.json").read_text())["fdi"]
    assert table["scenario"].startswith("unknown") and table["seed"] == "-"
    assert float(table["detection time after the onset (s)"]) == pytest.approx(fdi["detection_time_s"], abs=5e-4)
    assert "agrees with result.json" not in table


@pytest.mark.graph
def test_a_cut_bag_is_reported_in_part_and_a_file_that_is_no_bag_exits_2(run_dir: Path, tmp_path: Path, capsys) -> None:
    data = (run_dir / "bag" / "bag_0.mcap").read_bytes()
    cut = tmp_path / "cut" / "bag_0.mcap"
    cut.parent.mkdir()
    cut.write_bytes(data[: len(data) // 2])  # a recorder killed half way: the first half of the flight
    assert main([str(cut), "--out", str(tmp_path / "cut-report")]) == 0
    err = capsys.readouterr().err
    assert "damaged bag" in err and str(cut) in err
    text = (tmp_path / "cut-report" / "report.md").read_text()
    assert "**Damaged bag, read in part**" in text
    table = {k: v[0] for k, v in markdown_table(text, "quantity").items()}
    assert table["fault truth"] == "thruster 1 stuck_open from 40.0 s to 55.0 s" and table["detected"] == "no"
    assert "agrees with result.json" not in table  # no run folder beside a bare .mcap: nothing to compare
    garbage = tmp_path / "garbage" / "bag_0.mcap"
    garbage.parent.mkdir()
    garbage.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    assert main([str(garbage), "--out", str(tmp_path / "garbage-report")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"msr-report: {garbage}:") and "Traceback" not in err, err


def test_a_path_that_is_neither_exits_2(tmp_path: Path, capsys) -> None:
    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "empty", tmp_path / "missing", ROOT / "scenarios" / "stuck_open.yaml"):
        assert main([str(path), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"msr-report: {path}:"), err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def closed_loop_run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same short flight closed loop: the recovery closes thruster 1's valve and switches to branch B."""
    return _short_run(tmp_path_factory, "paper", *CLOSED_LOOP)


@pytest.mark.graph
def test_bag_report_of_a_closed_loop_run_shows_its_recovery(closed_loop_run_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main([str(closed_loop_run_dir), "--out", str(out)]) == 0
    assert _files(capsys.readouterr().out) == [*BAG_FIGURES, "report.md"]
    for name in BAG_FIGURES:
        assert_png(out / name)
    text = (out / "report.md").read_text()
    recovery = json.loads((closed_loop_run_dir / "result.json").read_text())["recovery"]
    assert (recovery["policy"], recovery["branch"], recovery["valves_closed"]) == ("switch_branch", "B", [1])
    (action,) = recovery["actions"]
    assert action["action"] == "switch_branch" and action["isolated_thruster"] == 1 and 40.0 < action["t_s"] < 45.0
    table = {k: v[0] for k, v in markdown_table(text, "recovery").items()}
    assert table["agrees with result.json"] == "yes"
    assert (table["policy"], table["final mode"], table["final branch"]) == ("switch_branch", recovery["mode"], "B")
    assert table["valves closed"] == "1" and table["CAM triggered at (s)"] == "-"
    assert markdown_table(text, "t (s)") == {f"{action['t_s']:.3f}": ["switch_branch", "1", action["reason"]]}
    assert {k: v[0] for k, v in markdown_table(text, "quantity").items()}["agrees with result.json"] == "yes"

    # the timing contract as recorded: the channels drive B from the next period, the valve is shut 0.05 s
    # into it (so the stuck-open T1 delivers half of that period), and branch A is silent from then on
    data = bag_report.read_bag(closed_loop_run_dir / "bag")
    assert data.delivered.shape[1] == 16 and data.valve_open.shape[1] == 16
    assert bag_report.branch_switch_s(data) == pytest.approx(action["t_s"] + 0.1)
    assert bag_report.valve_closures(data) == [(pytest.approx(action["t_s"] + 0.2), 1)]
    closing = int(np.argmin(np.abs(data.delivered_t - (action["t_s"] + 0.2))))
    assert data.delivered[closing, 0] == pytest.approx(0.5, abs=1e-9)
    after = data.delivered_t > action["t_s"] + 0.3 - 1e-9
    assert not data.delivered[after, :8].any() and data.delivered[after, 8:].sum() > 0


@pytest.fixture(scope="module")
def glr_run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same short flight with the GLR scheme: a sequential statistic, an estimate and scores to report."""
    return _short_run(tmp_path_factory, "glr")


@pytest.mark.graph
def test_bag_report_of_a_glr_run_shows_its_statistic_and_estimate(glr_run_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main([str(glr_run_dir), "--out", str(out)]) == 0
    assert _files(capsys.readouterr().out) == ["fdi.png", "scheme.png", *BAG_FIGURES[1:], "report.md"]
    assert assert_png(out / "scheme.png") == (1300, 1820)  # 10 x 14 in at 130 dpi
    text = (out / "report.md").read_text()
    assert "](scheme.png)" in text
    table = {k: v[0] for k, v in markdown_table(text, "quantity").items()}
    fdi = json.loads((glr_run_dir / "result.json").read_text())["fdi"]
    assert table["agrees with result.json"] == "yes"  # J_T is NaN on both sides: no disagreement claimed
    assert table["FDI scheme"] == "glr" and table["threshold J_T (m)"] == "-"
    assert fdi["detected_by"] == "sequential" and table["declared by"] == "sequential test"
    assert table["estimated fault kind"] == fdi["fault_kind"] == "stuck_open"
    assert table["estimated magnitude"] == f"c = {fdi['magnitude']:.4g}"
    assert table["estimated kind correct"] == "yes" and fdi["kind_correct"]
    assert float(table["magnitude error, absolute"]) == pytest.approx(fdi["magnitude_error"], abs=5e-5)
    assert float(table["onset error, estimated - true (s)"]) == pytest.approx(fdi["onset_error_s"], abs=5e-4)
    assert float(table["max fault-free statistic"]) == pytest.approx(fdi["max_fault_free_statistic"], rel=1e-5)

    # and straight from the FdiStatus messages: h, the statistic while active, the estimate at the confirmation
    msgs = [(wire.to_s(t_ns), m) for _, t_ns, m in messages(glr_run_dir / "bag", [topics.FDI_STATUS])]
    h = {m.statistic_threshold for _, m in msgs}
    assert len(h) == 1 and float(table["sequential test threshold h"]) == pytest.approx(h.pop(), rel=1e-6)
    active = [m.statistic for t, m in msgs if 40.0 <= t < 55.0 and m.armed and math.isfinite(m.statistic)]
    assert float(table["max statistic while the fault is active"]) == pytest.approx(max(active), rel=1e-5)
    t_conf, first = next((t, m) for t, m in msgs if m.isolated_thruster and m.fault_kind)  # the kind, once stated
    assert fault_kind_name(first.fault_kind) == "stuck_open"
    assert float(table["estimated onset (s)"]) == pytest.approx(first.onset_estimate_s, abs=5e-4)
    line = next(line for line in text.splitlines() if line.startswith("**Estimate against the truth**"))
    assert f"(at t = {t_conf:.1f} s, the confirmed kind)" in line
    assert f"estimated {estimate_text(first.fault_kind, first.magnitude, first.onset_estimate_s)};" in line
    assert "truth stuck_open, c = 1.000, onset 40.0 s (kind right" in line


def _synthetic(kind: int, magnitude: float, onset_s: float, sequential: bool, paper: bool = True) -> FdiTrace:
    """60 s of statuses at 10 Hz: armed from 5 s, a fault seen from 40 s, declared at 41 s, T2 confirmed at 42 s;
    with ``sequential``, a statistic (h = 20) and scores, and from 41 s the estimate (``kind``, ...)."""
    samples = []
    times = np.round(np.arange(0.0, 60.0, 0.1), 1)
    for t in times:
        active, declared, confirmed = t >= 40.0, t >= 41.0, t >= 42.0
        statistic = 0.5 + (30.0 * (t - 40.0) if active else 0.0)
        estimate = sequential and declared
        samples.append(
            FdiSample(
                t_s=t,
                residual=np.zeros(3),
                residual_norm=0.004 + (0.03 if active else 0.0),
                threshold=0.0135 if paper else math.nan,
                detected=declared,
                sigma=(2, 2, 2) if confirmed else (0, 0, 0),
                isolated_thruster=2 if confirmed else 0,
                confirmed=confirmed,
                correlations=np.zeros(8),
                validity=0,
                armed=t >= 5.0,
                statistic=statistic if sequential else math.nan,
                statistic_threshold=20.0 if sequential else math.nan,
                detected_by=0 if not declared else (DETECTED_BY_SEQUENTIAL if sequential else DETECTED_BY_THRESHOLD),
                fault_kind=kind if estimate else 0,
                magnitude=magnitude if estimate else math.nan,
                onset_estimate_s=onset_s if estimate else math.nan,
                excess_scores=np.array([0.1, 2.0, 0, 0, 0, 0, 0, 0]) if sequential else np.zeros(8),
                deficit_scores=np.array([0, statistic, 0, 0, 0, 0.3, 0, 0]) if sequential else np.zeros(8),
            )
        )
    return FdiTrace.from_samples(samples, list(times), with_record_fields=False)


def _bag_data(trace: FdiTrace, fault: Fault | None) -> bag_report.BagData:
    """A bag of FDI statuses and fault truth only (the scheme figure and the summary read nothing else)."""
    none8, none3 = np.zeros((0, 8)), np.zeros((0, 3))
    return bag_report.BagData(
        bag=Path("synthetic"),
        messages=trace.t_s.size,
        damage=None,
        fault=fault,
        truth_t=trace.t_s,
        position_m=np.zeros((trace.t_s.size, 3)),
        fdi=trace,
        command_t=np.zeros(0),
        open_rates=none8,
        delivered_t=np.zeros(0),
        delivered=none8,
        wrench_t=np.zeros(0),
        force_n=none3,
        torque_nm=none3,
        nav_t=np.zeros(0),
        nav_position_error_m=none3,
        nav_attitude_error_deg=none3,
    )


LOSS = Fault(thruster=2, type=FaultType.LOSS_OF_EFFICIENCY, onset_s=40.0, duration_s=15.0, value=0.5)


def _report(data: bag_report.BagData, out: Path) -> tuple[str, dict[str, str], list[Path]]:
    fdi = bag_report.fdi_result(data)
    ev = bag_report.events(data, 10)
    with styled():
        figures = [bag_report.fdi_figure(data, ev, None, out / "fdi.png")]
        if bag_report.has_scheme_outputs(data.fdi):
            figures.append(bag_report.scheme_figure(data, ev, out / "scheme.png"))
    text = bag_report.summary_markdown(data, fdi, ev, None, None, figures)
    return text, {k: v[0] for k, v in markdown_table(text, "quantity").items()}, figures


def test_the_estimate_of_known_statuses_is_stated_against_the_truth(tmp_path: Path) -> None:
    trace = _synthetic(wire.FAULT_TYPE_CODES[FaultType.LOSS_OF_EFFICIENCY], 0.42, 39.8, sequential=True)
    text, table, figures = _report(_bag_data(trace, LOSS), tmp_path)
    assert [f.name for f in figures] == ["fdi.png", "scheme.png"] and "](scheme.png)" in text
    assert_png(tmp_path / "scheme.png")
    assert table["declared by"] == "sequential test" and table["sequential test threshold h"] == "20"
    assert table["max fault-free statistic"] == "0.5"  # armed, before the onset
    assert float(table["max statistic while the fault is active"]) == pytest.approx(0.5 + 30.0 * 14.9)
    assert table["estimated fault kind"] == "loss_of_efficiency" and table["estimated magnitude"] == "ψ = 0.42"
    assert table["estimated onset (s)"] == "39.800" and table["estimated kind correct"] == "yes"
    assert float(table["magnitude error, absolute"]) == pytest.approx(0.08)
    assert table["onset error, estimated - true (s)"] == "-0.200"
    assert (
        "**Estimate against the truth** (at t = 42.0 s, the confirmed kind): estimated loss_of_efficiency, "
        "ψ = 0.420, onset 39.8 s; truth loss_of_efficiency, ψ = 0.500, onset 40.0 s "
        "(kind right, ψ error -0.080, onset error -0.20 s)." in text
    )
    # a wrong kind of the other parameter gets no magnitude error: a c is no ψ
    wrong = _synthetic(wire.FAULT_TYPE_CODES[FaultType.STUCK_AT], 0.3, 40.1, sequential=True)
    text, table, _ = _report(_bag_data(wrong, LOSS), tmp_path / "wrong")
    assert table["estimated fault kind"] == "stuck_at" and table["estimated magnitude"] == "c = 0.3"
    assert table["estimated kind correct"] == "no" and table["magnitude error, absolute"] == "-"
    assert "(kind WRONG, onset error +0.10 s)." in text


def test_a_paper_only_run_has_no_scheme_figure_and_a_glr_only_run_no_j_t(tmp_path: Path) -> None:
    paper = _synthetic(0, math.nan, math.nan, sequential=False)
    assert not bag_report.has_scheme_outputs(paper)  # NaN statistic, kind 0, zero scores
    text, table, figures = _report(_bag_data(paper, LOSS), tmp_path / "paper")
    assert [f.name for f in figures] == ["fdi.png"] and "scheme.png" not in text
    assert table["declared by"] == "threshold test (32)"
    assert table["sequential test, fault estimate"] == "none in this scheme"
    assert "Estimate against the truth" not in text and "nan" not in text.lower()
    glr = _synthetic(wire.FAULT_TYPE_CODES[FaultType.STUCK_CLOSED], 1.0, 40.0, sequential=True, paper=False)
    text, table, figures = _report(_bag_data(glr, None), tmp_path / "glr")  # a fault-free run's false alarm
    assert [f.name for f in figures] == ["fdi.png", "scheme.png"]
    assert table["threshold J_T (m)"] == "-" and table["false alarm"] == "yes"
    assert "estimated stuck_closed, ψ = 1.000, onset 40.0 s on a fault-free run." in text
    assert max_active_statistic(glr, None) is None and table["max statistic while the fault is active"] == "-"


def test_a_dispersed_run_tables_its_drawn_errors_and_an_undispersed_one_none(tmp_path: Path) -> None:
    scenario = load_scenario(ROOT / "scenarios" / "stuck_open.yaml", ["dispersions=dispersions/realistic.yaml"], seed=4)
    drawn = drawn_dispersions(scenario)
    trace = _synthetic(0, math.nan, math.nan, sequential=False)
    text, _, _ = _report(dataclasses.replace(_bag_data(trace, LOSS), dispersions=drawn), tmp_path)
    assert "## Dispersions flown" in text and "from the bag's custom_data `msr.dispersions`" in text
    rows = markdown_table(text, "parameter")
    assert list(rows) == list(DrawnDispersions.model_fields)
    for name, (values, _) in rows.items():
        shown = [float(x) for x in re.findall(r"[-+][0-9.]+(?:e[-+][0-9]+)?", values)]
        np.testing.assert_allclose(shown, np.ravel(getattr(drawn, name)), rtol=5e-4, atol=1e-15, err_msg=name)
    assert rows["thrust_fraction"][0].startswith(f"T1 {drawn.thrust_fraction[0]:+.4g}, T2 ")
    assert rows["position_m"][0].startswith("T1 (") and rows["position_m"][1] == "m"
    assert rows["lidar_bias_m"][0] == ", ".join(f"{a} {x:+.4g}" for a, x in zip("xyz", drawn.lidar_bias_m, strict=True))
    assert rows["mass_fraction"] == [f"{drawn.mass_fraction:+.4g}", "fraction of nominal"]
    assert rows["misalignment_azimuth_deg"][1] == "deg" and rows["nav_latency_s"][1] == "s"
    plain, _, _ = _report(_bag_data(trace, LOSS), tmp_path / "plain")
    assert "Dispersions flown" not in plain and "| parameter |" not in plain
    # a bag that does not record them (its recorder never closed it), beside the run's resolved scenario
    fallback = "\n".join(bag_report.dispersions_markdown(_bag_data(trace, LOSS), with_drawn(scenario)))
    assert "from scenario.yaml (the bag does not record them)" in fallback
    assert markdown_table(fallback, "parameter") == rows


def test_the_corridor_meets_a_plane_through_its_apex_at_the_half_angle_about_the_axis() -> None:
    half = math.radians(10.0)
    xz, xy = (0, 2), (0, 1)
    low, high = bag_report.corridor_section(np.array([-1.0, 0.0, 0.0]), 10.0, xz)  # the reference, -V-bar
    assert (low, high) == pytest.approx((math.pi - half, math.pi + half))
    tilted = np.array([-math.cos(math.radians(30.0)), math.sin(math.radians(30.0)), 0.0])  # 30 deg out of x-z
    assert bag_report.corridor_section(tilted, 10.0, xz) is None  # that plane only touches the apex
    low, high = bag_report.corridor_section(tilted, 10.0, xy)  # the plane holding the axis: the half-angle itself
    assert (low, high) == pytest.approx((math.radians(150.0) - half, math.radians(150.0) + half))
    slight = np.array([-math.cos(math.radians(5.0)), math.sin(math.radians(5.0)), 0.0])  # 5 deg out of x-z
    low, high = bag_report.corridor_section(slight, 10.0, xz)
    for phi in (low, high):  # each bound lies on the cone's surface: 10 deg from its axis
        u = np.array([math.cos(phi), 0.0, math.sin(phi)])
        assert math.degrees(math.acos(u @ slight)) == pytest.approx(10.0)
    assert 0.0 < high - low < 2.0 * half  # off the axis's plane the section narrows


CLOSED_LOOP = ["thrusters.branch_b={}", "recovery.policy=switch_branch"]
SWITCH_REASON = "FDI isolated thruster 2: valve 2 closed, thruster channels switched to branch B"


def _closed_loop_bag(t_switch: float = 41.9) -> tuple[bag_report.BagData, Scenario]:
    """The synthetic statuses of :func:`_synthetic` flown closed loop: the recovery switches to branch B at
    ``t_switch`` (valve 2 closed), channel 2's thrust moves to thruster 10, the valve stops it 0.2 s after."""
    scenario = load_scenario(
        ROOT / "scenarios" / "stuck_open.yaml",
        ["time.duration_s=60", "fault.onset_s=40", "fault.duration_s=15", *CLOSED_LOOP],
    )
    base = _bag_data(_synthetic(0, math.nan, math.nan, sequential=False), LOSS)
    t = base.truth_t
    position = np.column_stack([-20.0 + 0.02 * t, 0.01 * t, -0.005 * t])
    decisions = []
    for tk in t:
        switched = tk >= t_switch - 1e-9
        closed = np.zeros(16, dtype=np.bool_)
        closed[1] = switched
        decisions.append(
            FdirDecision(
                t_s=float(tk),
                mode=MODE_RECONFIGURED if switched else MODE_NOMINAL,
                action=ACTION_SWITCH_BRANCH if abs(tk - t_switch) < 1e-9 else ACTION_NONE,
                branch=BRANCH_B if switched else BRANCH_A,
                channel_available=np.ones(8, dtype=np.bool_),
                valve_closed=closed,
                isolated_thruster=2 if switched else 0,
                reason=SWITCH_REASON if abs(tk - t_switch) < 1e-9 else "",
            )
        )
    on_b = t >= t_switch + 0.1 - 1e-9
    valve_open = np.ones((t.size, 16), dtype=np.bool_)
    valve_open[t >= t_switch + 0.2 - 1e-9, 1] = False
    delivered = np.zeros((t.size, 16))
    delivered[~on_b, 1], delivered[on_b, 9] = 0.3, 0.3
    data = dataclasses.replace(
        base,
        position_m=position,
        command_t=t,
        open_rates=np.full((t.size, 8), 0.3),
        delivered_t=t,
        delivered=delivered,
        wrench_t=t,
        force_n=np.zeros((t.size, 3)),
        torque_nm=np.zeros((t.size, 3)),
        decisions=decisions,
        valve_t=t,
        valve_open=valve_open,
        valve_branch=on_b.astype(np.int64),
    )
    return data, scenario


def test_a_closed_loop_bag_states_its_recovery_as_result_json_does(tmp_path: Path) -> None:
    data, scenario = _closed_loop_bag()
    assert bag_report.valve_closures(data) == [(pytest.approx(42.1), 2)] and bag_report.branch_switch_s(data) == 42.0
    expected = recovery_outcome(scenario, data.decisions, data.truth_t, data.position_m)
    assert bag_report.bag_recovery(data, scenario) == expected
    result_json = tmp_path / "result.json"
    result_json.write_text(json.dumps({"recovery": expected}))
    assert bag_report.compare_recovery_with_result(expected, result_json) == []
    result_json.write_text(json.dumps({"recovery": {**expected, "branch": "A"}}))
    assert bag_report.compare_recovery_with_result(expected, result_json) == ["branch: bag 'B', result.json 'A'"]
    result_json.write_text(json.dumps({"recovery": None}))
    assert bag_report.compare_recovery_with_result(expected, result_json) == ["result.json records no recovery"]

    lines = bag_report.recovery_markdown(data, scenario, [])
    text = "\n".join(lines)
    table = {k: v[0] for k, v in markdown_table(text, "recovery").items()}
    assert table == {
        "policy": "switch_branch",
        "final mode": "reconfigured",
        "final branch": "B",
        "valves closed": "2",
        "CAM triggered at (s)": "-",
        "CAM completed (hold point reached)": "-",
        "agrees with result.json": "yes",
    }
    actions = markdown_table(text, "t (s)")
    assert actions == {"41.900": ["switch_branch", "2", SWITCH_REASON]}
    # the figures draw from the same columns: 16 delivered, the valves, the decisions, the corridor
    ev = bag_report.events(data, 10)
    with styled():
        bag_report.trajectory_figure(data, ev, scenario, tmp_path / "trajectory.png")
        bag_report.thrusters_figure(data, ev, tmp_path / "thrusters.png", scenario)
    assert_png(tmp_path / "trajectory.png") and assert_png(tmp_path / "thrusters.png")


def test_an_open_loop_bag_has_no_recovery_and_a_closed_loop_one_without_its_scenario_says_why() -> None:
    data, _ = _closed_loop_bag()
    open_loop = dataclasses.replace(data, decisions=[])
    assert bag_report.recovery_markdown(open_loop, None) == []
    assert bag_report.recovery_markdown(open_loop, load_scenario(ROOT / "scenarios" / "stuck_open.yaml")) == []
    text = "\n".join(bag_report.recovery_markdown(data, None))
    assert (
        text.startswith("## Recovery") and f"records {data.truth_t.size} decisions of the recovery (1 actions)" in text
    )
    assert "| recovery |" not in text


def test_scheme_outputs_are_named_for_any_code() -> None:
    assert [detected_by_name(c) for c in (0, 1, 2, 7)] == [
        "none",
        "threshold test (32)",
        "sequential test",
        "unknown test 7",
    ]
    assert [fault_kind_name(c) for c in (0, 1, 4, 9)] == ["none", "stuck_open", "loss_of_efficiency", "unknown kind 9"]
    assert [magnitude_symbol(k) for k in (*FaultType, None)] == ["c", "ψ", "c", "ψ", "c/ψ"]
    assert estimate_text(2, math.nan, math.nan) == "stuck_closed" and estimate_text(0, 0.5, 3.0) == "none"
    assert estimate_text(9, 0.25, math.nan) == "unknown kind 9, c/ψ = 0.250"
    stuck_open = Fault(thruster=1, type=FaultType.STUCK_OPEN, onset_s=10.0, duration_s=5.0)
    assert comparison_text(0, math.nan, math.nan, stuck_open) == (
        "no fault estimated (truth: stuck_open, c = 1.000, onset 10.0 s)"
    )
    assert comparison_text(0, math.nan, math.nan, None) == "no fault estimated on a fault-free run"


# ----------------------------------------------------------------------------------------- campaign


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("report-campaign")
    spec = base / "spec.yaml"
    spec.write_text(
        f"base: {ROOT / 'scenarios' / 'stuck_open.yaml'}\n"
        "overrides: [time.duration_s=80]\n"
        "faults:\n"
        "  thrusters: [1, 5]\n"
        "  kinds: [{type: stuck_open}, {type: stuck_at, value: 0.5}]\n"
        "  onsets_s: [50.0]\n"
        "  duration_s: 20.0\n"
        "  seeds: {first: 1, count: 1}\n"
        "fault_free_seeds: {first: 101, count: 2}\n"
    )
    out = base / "campaign"
    assert campaign.main([str(spec), "--out", str(out), "--workers", "2"]) == 0
    return out


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_campaign_report_table1_matches_the_results(campaign_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    assert main([str(campaign_dir), "--out", str(out)]) == 0
    assert _files(capsys.readouterr().out) == [*CAMPAIGN_FIGURES, "report.md"]
    for name in CAMPAIGN_FIGURES:
        assert_png(out / name)
    text = (out / "report.md").read_text()
    table = markdown_table(text, "thruster")
    assert list(table) == [
        "Fonod et al. Table 1: detection (s)",
        "Fonod et al. Table 1: isolation (s)",
        *(
            f"{kind}: {what}"
            for kind in ("stuck_open", "stuck_at 0.5")
            for what in (
                "detected, correctly isolated",
                "detection median (worst) (s)",
                "correct isolation median (worst) (s)",
            )
        ),
    ]
    assert table["Fonod et al. Table 1: detection (s)"] == [f"{PAPER_DETECTION_S[i - 1]:.1f}" for i in (1, 5)]
    assert table["Fonod et al. Table 1: isolation (s)"] == [f"{PAPER_ISOLATION_S[i - 1]:.1f}" for i in (1, 5)]
    rows = _rows(campaign_dir)
    for kind, fault_type, value in (("stuck_open", "stuck_open", ""), ("stuck_at 0.5", "stuck_at", "0.5")):
        for col, thruster in enumerate((1, 5)):
            (row,) = [r for r in rows if r["fault_type"] == fault_type and r["thruster"] == str(thruster)]
            assert row["value"] == value
            det, iso = float(row["detection_time_s"]), float(row["isolation_time_s"])
            assert row["correct"] == "True" and 0.0 < det < iso < 5.0
            assert table[f"{kind}: detected, correctly isolated"][col] == "1/1, 1/1"
            assert table[f"{kind}: detection median (worst) (s)"][col] == f"{det:.2f} ({det:.2f})"
            assert table[f"{kind}: correct isolation median (worst) (s)"][col] == f"{iso:.2f} ({iso:.2f})"
    # the aggregates are the campaign's own, and their threshold sweep is the one the ROC figure shows
    assert (campaign_dir / "aggregates.md").read_text().strip() in text
    sweep = markdown_table(text, "threshold factor")
    faulty = [r for r in rows if r["thruster"]]
    free = [r for r in rows if not r["thruster"]]

    def reached(r: dict[str, str], f: float, when: str) -> bool:  # either test of the scheme, at f x its threshold
        pairs = [(f"max_{when}norm", "threshold"), (f"max_{when}statistic", "statistic_threshold")]
        given = [(r[m], r[j]) for m, j in pairs if r[m] not in ("", "nan") and r[j] not in ("", "nan")]
        return any(float(m) >= f * float(j) for m, j in given)

    for factor, cells in sweep.items():
        f = float(factor)
        hit = [reached(r, f, "fault_") and not reached(r, f, "fault_free_") for r in faulty]
        assert float(cells[1]) == pytest.approx(np.mean(hit), abs=5e-4)
        assert cells[2] == f"{sum(reached(r, f, 'fault_free_') for r in free)}/2"
    assert sweep["1"][1:3] == ["1.000", "0/2"]


def test_campaign_report_is_deterministic_and_needs_no_row_order(campaign_dir: Path, tmp_path: Path) -> None:
    shuffled = tmp_path / "shuffled"
    shutil.copytree(campaign_dir, shuffled)
    lines = (shuffled / "results.csv").read_text().splitlines()
    (shuffled / "results.csv").write_text("\n".join([lines[0], *reversed(lines[1:])]) + "\n")
    assert main([str(campaign_dir), "--out", str(tmp_path / "a")]) == 0
    assert main([str(shuffled), "--out", str(tmp_path / "b")]) == 0
    for name in CAMPAIGN_FIGURES:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_an_older_results_table_without_max_fault_norm_has_no_roc(campaign_dir: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(campaign_dir, old)
    rows = _rows(old)
    columns = [c for c in campaign.COLUMNS if c != "max_fault_norm"]
    with (old / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    assert main([str(old), "--out", str(tmp_path / "out")]) == 0
    assert not (tmp_path / "out" / "roc.png").exists()
    text = (tmp_path / "out" / "report.md").read_text()
    assert "No threshold sweep" in text and "| detection rate | 4/4 = 1.000 |" in text


def test_a_campaign_of_two_schemes_is_reported_scheme_by_scheme_from_its_validation_runs(
    campaign_dir: Path, tmp_path: Path
) -> None:
    two = tmp_path / "two"
    shutil.copytree(campaign_dir, two)
    rows = _rows(two)
    (scheme,) = {r["scheme"] for r in rows}
    # the same flights under a second scheme that declares 10 s later, and a selection row that judges nothing
    later = [
        r | {"scheme": "other", "detection_time_s": f"{float(r['detection_time_s']) + 10.0}"}
        if r["thruster"]
        else r | {"scheme": "other"}
        for r in rows
    ]
    (t1,) = [r for r in rows if r["thruster"] == "1" and r["fault_type"] == "stuck_open"]
    selection = t1 | {"run_id": "stuck_open-t1-sel", "seed": "7", "seed_set": "selection", "detection_time_s": "99.0"}
    with (two / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=campaign.COLUMNS)
        writer.writeheader()
        writer.writerows([*rows, *later, selection])
    assert main([str(two), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    for name, shift in ((scheme, 0.0), ("other", 10.0)):
        table = markdown_table(text[text.index(f"Scheme `{name}`:") :], "thruster")
        det = float(t1["detection_time_s"]) + shift
        assert table["stuck_open: detected, correctly isolated"][0] == "1/1, 1/1"  # not the selection row's 2/2
        assert table["stuck_open: detection median (worst) (s)"][0] == f"{det:.2f} ({det:.2f})"
    for figure in CAMPAIGN_FIGURES:
        assert_png(tmp_path / "out" / figure)


def test_a_results_table_of_something_else_exits_2(campaign_dir: Path, tmp_path: Path, capsys) -> None:
    other = tmp_path / "other"
    shutil.copytree(campaign_dir, other)
    (other / "results.csv").write_text("a,b\n1,2\n")
    assert main([str(other), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(other / "results.csv") in err and "run_id" in err
    (other / "spec.yaml").unlink()
    shutil.copy(campaign_dir / "results.csv", other / "results.csv")
    assert main([str(other), "--out", str(tmp_path / "out")]) == 2
    assert str(other / "spec.yaml") in capsys.readouterr().err
