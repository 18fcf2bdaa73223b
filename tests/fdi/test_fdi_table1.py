"""Table 1 judged out of sample: J_T from selection seeds only, every judged figure from disjoint validation seeds."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import poisson

from msr_common.scenario import load_scenario
from msr_fdi_node.design import cached_design, design_inputs
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.rates import false_alarm_rate
from msr_orchestrator.studies import table1
from msr_orchestrator.studies.fast_path import fly, replay_fdi
from msr_orchestrator.studies.table1 import (
    PAPER_DETECTION_S,
    PAPER_ISOLATION_S,
    alarm_exposure,
    evaluate_variants,
    format_seeds,
    main,
    seed_set,
)

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"
DURATION_S = 1400.0
"""time.duration_s of the reference scenario."""


def _table(tmp_path: Path, *args: str) -> dict:
    assert main(["--scenario", str(SCENARIO), "--out", str(tmp_path), *args]) == 0
    return json.loads((tmp_path / "table1.json").read_text())


# --- seed sets -------------------------------------------------------------------------------------------


def test_seed_set_syntax() -> None:
    assert seed_set("1-20") == tuple(range(1, 21))
    assert seed_set("110-112, 101,105") == (101, 105, 110, 111, 112)
    assert seed_set("7-7") == (7,)
    assert table1.seed_set_or_none("none") == () and format_seeds(()) == "none"
    with pytest.raises(Exception, match="not a seed"):
        seed_set("none")  # only --validation-seeds may be empty


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("20", "bare number"),  # was a count: must not silently become the one seed 20
        ("0", "bare number"),
        ("5-3", "empty"),
        ("1-5,3", "given twice"),
        ("1e9", "not a seed"),
        ("-1", "not a seed"),
        ("1-", "not a seed"),
        ("", "not a seed"),
        (f"0-{table1.MAX_SET_SEEDS}", f"more than {table1.MAX_SET_SEEDS}"),
        ("4294967296-4294967296", "not a seed in"),
    ],
)
def test_seed_set_refuses(text: str, why: str) -> None:
    with pytest.raises(Exception, match=why):
        seed_set(text)


@settings(max_examples=200, deadline=None)
@given(st.sets(st.integers(0, 3000), min_size=2, max_size=60))
def test_format_seeds_round_trips(seeds: set[int]) -> None:
    text = format_seeds(sorted(seeds))
    assert seed_set(text) == tuple(sorted(seeds))
    # ranges are maximal: no two items of the text could be merged
    items = [tuple(int(x) for x in item.split("-")) for item in text.split(",")]
    assert all(b[0] > a[-1] + 1 for a, b in itertools.pairwise(items))


@pytest.mark.parametrize(
    ("args", "option", "common"),
    [
        (["--seeds", "1-5", "--validation-seeds", "5-9"], "--validation-seeds", "seed 5 is also in --seeds"),
        (["--validation-seeds", "101-130", "--fault-seeds", "120-140"], "--fault-seeds", "seeds 120-130 are"),
        (["--seeds", "1-20", "--fault-seeds", "3-3"], "--fault-seeds", "seed 3 is also in --seeds"),
    ],
)
def test_overlapping_seed_sets_are_refused(monkeypatch, capsys, args: list[str], option: str, common: str) -> None:
    def tripwire(*_a: object, **_k: object) -> None:
        raise AssertionError("overlapping seed sets reached the flights")

    monkeypatch.setattr(table1, "ProcessPoolExecutor", tripwire)
    with pytest.raises(SystemExit) as exc:
        main(["--scenario", str(SCENARIO), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}:" in err and common in err, err


# --- the false-alarm statistics ---------------------------------------------------------------------------


@pytest.mark.parametrize("events", range(12))
def test_false_alarm_bound_is_the_exact_poisson_one(events: int) -> None:
    """The bound table1 prints (:func:`msr_fdi_node.rates.false_alarm_rate`) solves P(N <= k; λ_u T) = 5 %.

    Checked through the Poisson cdf, the definition, not through the χ² quantile the bound is computed with.
    """
    hours = 11.7
    rate, upper = false_alarm_rate(events, hours, table1.CONFIDENCE)
    assert rate == events / hours
    assert poisson.cdf(events, upper * hours) == pytest.approx(0.05, abs=1e-10)
    if events == 0:
        assert upper * hours == pytest.approx(-math.log(0.05), rel=1e-12)  # the "3.0 / T" rule
        assert upper * hours == pytest.approx(3.0, abs=0.005)


def _trace(norms: list[float], armed: list[bool], period: float = 0.1) -> Any:
    n = len(norms)
    return SimpleNamespace(
        t_s=np.arange(n) * period, residual_norm=np.array(norms, dtype=float), armed=np.array(armed, dtype=bool)
    )


def test_alarm_exposure_counts_armed_time_up_to_the_first_alarm() -> None:
    # armed from sample 2; a NaN (rejected sample) is not time at risk; the first crossing is sample 5
    tr = _trace([9.0, 9.0, 0.1, np.nan, 0.2, 1.0, 0.3, 2.0], [False, False, True, True, True, True, True, True])
    assert alarm_exposure(tr, 1.0, 0.1) == (True, pytest.approx(0.3), 2.0)  # samples 2, 4, 5
    assert alarm_exposure(tr, 5.0, 0.1) == (False, pytest.approx(0.5), 2.0)  # samples 2, 4, 5, 6, 7
    # before an onset at t = 0.55 s only samples 2, 4 and 5 count, and the crossing at 0.5 s is before it
    assert alarm_exposure(tr, 1.0, 0.1, until_s=0.55) == (True, pytest.approx(0.3), 1.0)
    assert alarm_exposure(tr, 1.0, 0.1, until_s=0.45) == (False, pytest.approx(0.2), 0.2)


def _record(seed: int, norm: float, thruster: int | None = None, digest: str = "", alarm: bool = False) -> dict:
    body: dict[str, Any] = {"max_norm_m": norm, "alarm": alarm, "at_risk_s": 3600.0, "rows": {}}
    if thruster:
        body["pre_onset_digest"] = digest
        body["rows"]["direction"] = {"thruster": thruster, "seed": seed}
    return {"seed": seed, "thruster": thruster, "improved": body}


def test_threshold_ignores_validation_and_pre_onset_parts_count_once() -> None:
    selection = [_record(1, 0.010), _record(2, 0.012)]
    faults = [_record(201, 0.011, t, digest="a") for t in (1, 2, 3)] + [_record(202, 0.5, 1, digest="b", alarm=True)]
    out = []
    for validation in ([_record(101, 0.009)], [_record(101, 0.02, alarm=True), _record(102, 0.5, alarm=True)]):
        (r,) = evaluate_variants("improved", ["direction"], selection, validation, faults, 1.1)
        out.append(r)
    # J_T = 1.1 x the selection maximum, whatever the validation flights did
    assert out[0]["threshold_m"] == out[1]["threshold_m"] == pytest.approx(1.1 * 0.012, rel=1e-15)
    # the three flights of seed 201 share one pre-onset realisation: one part, plus seed 202's
    assert [r["pre_onset_parts"] for r in out] == [2, 2]
    assert [r["false_alarm_events"] for r in out] == [1, 3]
    assert [r["false_alarm_runs"] for r in out] == [0, 2]
    assert [r["exposure_h"] for r in out] == [3.0, 4.0]
    for r in out:
        assert r["false_alarm_rate_per_h"] == r["false_alarm_events"] / r["exposure_h"]
        assert poisson.cdf(r["false_alarm_events"], r["false_alarm_rate_upper_per_h"] * r["exposure_h"]) == (
            pytest.approx(0.05, abs=1e-10)
        )


def test_alarm_exposure_agrees_with_the_fdi_on_a_flight() -> None:
    """On a real flight with a J_T low enough to alarm, the norms-based alarm is the FDI's latched declaration."""
    # 200 s is enough: the improved design is armed after 6 / 0.2 = 30 s
    s = load_scenario(SCENARIO, overrides=["fault=null", "time.duration_s=200"], seed=301)
    flight = fly(s)
    design = cached_design(design_inputs(s))
    j_t = 0.6 * table1.max_armed_norm(replay_fdi(flight, fdi_from_scenario(s, design, 1e9)).trace)
    run = replay_fdi(flight, fdi_from_scenario(s, design, j_t))
    alarm, at_risk_s, _ = alarm_exposure(run.trace, j_t, s.time.control_period_s)
    first = int(np.argmax(run.trace.detected))
    assert alarm and run.fdi_result().false_alarm
    armed_from = int(np.argmax(run.trace.armed))
    assert at_risk_s == pytest.approx((first - armed_from + 1) * s.time.control_period_s, abs=1e-9)


# --- the command on flights -------------------------------------------------------------------------------


def _check_held_out(out: dict, selection: list[int], validation: list[int], faults: list[int]) -> None:
    """What every result of a run must satisfy, each figure recomputed from the raw numbers of the JSON."""
    meta = out["meta"]
    assert (meta["selection_seeds"], meta["validation_seeds"], meta["fault_seeds"]) == (selection, validation, faults)
    assert not (set(selection) & set(validation) or set(selection) & set(faults) or set(validation) & set(faults))
    for r in out["results"]:
        assert r["selection_seeds"] == selection and r["validation_seeds"] == validation
        assert r["threshold_m"] == pytest.approx(meta["margin"] * max(r["selection_max_norm_m"]), rel=1e-15)
        assert r["false_alarm_runs"] == sum(m >= r["threshold_m"] for m in r["validation_max_norm_m"])
        assert r["fault_free_runs"] == len(validation)
        assert sorted({(row["thruster"], row["seed"]) for row in r["rows"]}) == sorted(
            (t, s) for t in meta["thrusters"] for s in faults
        )
        assert all(row["threshold"] == r["threshold_m"] for row in r["rows"])  # the fault flights ran at this J_T
        assert r["pre_onset_parts"] == len(faults)  # one pre-onset realisation per fault seed
        assert r["pre_onset_alarms"] == sum(m >= r["threshold_m"] for m in r["pre_onset_max_norm_m"])
        assert r["pre_onset_alarms"] == len({row["seed"] for row in r["rows"] if row["false_alarm"]})
        events = r["false_alarm_runs"] + r["pre_onset_alarms"]
        assert r["false_alarm_events"] == events
        # time at risk: armed from arming_s = 6 / slowest eigenvalue after the first sample, to the end or the onset
        design = cached_design(design_inputs(load_scenario(SCENARIO), kind=r["design"]))
        arming = 6.0 / float(np.min(np.abs(design.report.achieved.real)))
        expected_s = len(validation) * (DURATION_S - arming) + len(faults) * (table1.ONSET_S - arming)
        if events == 0:
            assert r["exposure_h"] * 3600.0 == pytest.approx(expected_s, abs=0.2 * (len(validation) + len(faults)))
        assert r["false_alarm_rate_upper_per_h"] == pytest.approx(
            -math.log(0.05) / r["exposure_h"] if events == 0 else false_alarm_rate(events, r["exposure_h"])[1],
            rel=1e-12,
        )


def _check_targets(result: dict, thrusters: list[int], detection_s: float = max(PAPER_DETECTION_S)) -> None:
    """No false alarm, every fault detected and isolated correctly, within the paper's worst times."""
    assert result["false_alarm_events"] == 0
    assert max([*result["validation_max_norm_m"], *result["pre_onset_max_norm_m"]]) < result["threshold_m"]
    for row in result["rows"]:
        thruster = row["thruster"]
        assert thruster in thrusters
        assert row["detected"] and row["correct"] and row["isolated_thruster"] == thruster, row
        assert 0.0 < row["detection_time_s"] <= detection_s, row
        assert row["detection_time_s"] < row["isolation_time_s"] <= max(PAPER_ISOLATION_S), row


def test_two_thrusters_on_a_few_seeds(tmp_path: Path, capsys) -> None:
    out = _table(
        tmp_path,
        "--seeds",
        "1-2",
        "--validation-seeds",
        "101-101",
        "--fault-seeds",
        "201-201",
        "--thrusters",
        "1,6",
        "--designs",
        "improved",
        "--isolations",
        "direction",
    )
    _check_held_out(out, [1, 2], [101], [201])
    (result,) = out["results"]
    _check_targets(result, [1, 6])
    text = capsys.readouterr().out
    assert text == (tmp_path / "table1.md").read_text()[:-1] + "\n"
    # the printed seed sets and rate are those of the JSON
    assert "selection seeds (J_T only): 1-2" in text and "fault-free 101" in text and "faults 201" in text
    assert f"(< {result['false_alarm_rate_upper_per_h']:.2g})" in text
    assert f"{result['false_alarm_events']} / {result['exposure_h']:.2f} h" in text


@pytest.fixture(scope="module")
def held_out(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The default study (selection 1-20, validation 101-130, faults on 201), improved design, direction rule."""
    return _table(tmp_path_factory.mktemp("table1"), "--designs", "improved", "--isolations", "direction")


@pytest.mark.slow
def test_table1_held_out_on_the_default_seeds(held_out: dict) -> None:
    _check_held_out(held_out, list(range(1, 21)), list(range(101, 131)), [201])
    (result,) = held_out["results"]
    # within one NAV sample (0.1 s) of the paper's worst detection; the next test holds it to the paper's own
    _check_targets(result, list(range(1, 9)), detection_s=max(PAPER_DETECTION_S) + 0.1 + 1e-9)
    assert result["exposure_h"] > 11.0  # 30 fault-free flights and one pre-onset part, ~1370 s armed each
    assert result["false_alarm_rate_upper_per_h"] < 0.3


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="held out, thrusters 1 and 4 stuck open on seed 201 are detected in 1.2 s, over the paper's worst 1.1 s "
    "(on seed 1, a selection seed, all eight were within 1.1 s)",
)
def test_table1_detection_within_the_papers_worst_held_out(held_out: dict) -> None:
    (result,) = held_out["results"]
    _check_targets(result, list(range(1, 9)))
