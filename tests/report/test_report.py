"""msr-report: figures and markdown from a short graph run's bag and from a small campaign, numbers checked.

The bag comes from a real ``msr-run`` (thruster 1 stuck open at 40 s in a 60 s flight: the in-process
path writes no bag), the campaign from ``msr-campaign`` on a tiny spec; each is made once per module.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from msr_common import topics, wire
from msr_orchestrator.bag.reader import messages
from msr_orchestrator.report.cli import main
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


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report-bag") / "run"
    args = ("--set", "time.duration_s=60", "--set", "fault.onset_s=40", "--set", "fault.duration_s=15")
    done = _graph_helpers().run_msr("stuck_open.yaml", out, *args, timeout=180)
    assert done.returncode == 0, done.stderr
    return out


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
    sweep = markdown_table(text, "J_T / scenario J_T")
    faulty = [r for r in rows if r["thruster"]]
    free = [r for r in rows if not r["thruster"]]
    j_t = float(rows[0]["threshold"])
    for factor, cells in sweep.items():
        j = float(factor) * j_t
        hit = [float(r["max_fault_norm"]) >= j and float(r["max_fault_free_norm"]) < j for r in faulty]
        assert float(cells[1]) == pytest.approx(np.mean(hit), abs=5e-4)
        assert cells[2] == f"{sum(float(r['max_fault_free_norm']) >= j for r in free)}/2"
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
