"""Run-time Fdi: validity handling, gaps, threshold selection and a synthetic closed test."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fdi_state import snapshot

from msr_common.scenario import load_scenario
from msr_fdi_node.decision import threshold_from_max, threshold_from_quantile
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.synthetic import simulate_linear
from msr_fdi_node.validity import Validity

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


def _scenario(**fdi):
    sc = load_scenario(SCENARIO)
    return sc.model_copy(update={"fdi": sc.fdi.model_copy(update=fdi)})


@pytest.fixture(scope="module")
def run():
    sc = _scenario()
    fdi = fdi_from_scenario(sc)
    d = fdi.design
    return simulate_linear(d.A_model[:6, :6], d.mass_kg, d.thruster_matrix, 400, seed=11)


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        elif isinstance(x, float) and math.isnan(x):
            assert math.isnan(y)
        else:
            assert x == y


def _prime(fdi, run, k_end):
    for nav, cmd in zip(run.navs[:k_end], run.commands[:k_end], strict=True):
        fdi.step(nav, cmd)


@pytest.mark.parametrize(
    ("case", "code"),
    [
        ("nan_lidar", Validity.REJECTED_NONFINITE),
        ("inf_quat", Validity.REJECTED_NONFINITE),
        ("nan_rates", Validity.REJECTED_NONFINITE),
        ("inf_time", Validity.REJECTED_NONFINITE),
        ("zero_quat", Validity.REJECTED_NONFINITE),
        ("out_of_order", Validity.REJECTED_OUT_OF_ORDER),
        ("duplicate", Validity.REJECTED_DUPLICATE),
        ("nav_invalid", Validity.REJECTED_NAV_INVALID),
        ("no_command", Validity.NO_COMMAND),
        ("stale_command", Validity.NO_COMMAND),
    ],
)
def test_bad_input_is_flagged_without_state_change(run, case, code):
    fdi = fdi_from_scenario(_scenario(), threshold_m=10.0)  # a 1e3 m LIDAR value, if it were used, would declare
    fdi.decision.arming_s = 5.0
    _prime(fdi, run, 100)
    assert not fdi.decision.detected
    nav, cmd = run.navs[100], run.commands[100]
    big = np.array([1e3, 1e3, 1e3])  # a huge residual if it were used
    if case == "nan_lidar":
        nav = replace(nav, lidar_position_m=np.array([np.nan, 0.0, 0.0]))
    elif case == "inf_quat":
        nav = replace(nav, q_chaser=np.array([0.0, 0.0, np.inf, 1.0]), lidar_position_m=big)
    elif case == "nan_rates":
        cmd = replace(cmd, open_rates=np.full(8, np.nan))
    elif case == "inf_time":
        nav = replace(nav, measurement_t_s=np.inf, lidar_position_m=big)
    elif case == "zero_quat":
        nav = replace(nav, q_target=np.zeros(4), lidar_position_m=big)
    elif case == "out_of_order":
        nav, cmd = replace(run.navs[50], lidar_position_m=big), run.commands[50]
    elif case == "duplicate":
        nav, cmd = replace(run.navs[99], lidar_position_m=big), run.commands[99]
    elif case == "nav_invalid":
        nav = replace(nav, valid=False, lidar_position_m=big)
    elif case == "no_command":
        nav, cmd = replace(nav, lidar_position_m=big), None
    elif case == "stale_command":
        nav, cmd = replace(nav, lidar_position_m=big), run.commands[99]
    before = snapshot(fdi)
    st = fdi.step(nav, cmd)
    assert st.validity == int(code)
    assert not st.detected and math.isnan(st.residual_norm)
    _same(before, snapshot(fdi))


def test_single_gap_no_false_alarm_and_flagged():
    sc = _scenario(design="paper")
    fdi = fdi_from_scenario(sc)
    d = fdi.design
    runs = [simulate_linear(d.A_model[:6, :6], d.mass_kg, d.thruster_matrix, 500, seed=s) for s in (21, 22)]
    norms = []
    for r in runs:
        fdi.reset()
        st = [fdi.step(n, c) for n, c in zip(r.navs, r.commands, strict=True)]
        norms.append(np.array([s.residual_norm for s in st if s.armed]))
    thr = threshold_from_max(norms, margin=1.5).value
    for r in runs:
        for skip in ([300], [300, 301, 302]):
            f = fdi_from_scenario(sc, threshold_m=thr)
            codes = []
            for k, (n, c) in enumerate(zip(r.navs, r.commands, strict=True)):
                if k in skip:
                    continue
                st = f.step(n, c)
                codes.append(st.validity)
                assert not st.detected, (k, st.residual_norm, thr)
            assert codes.count(int(Validity.MISSING_PREVIOUS)) == 1


def test_threshold_selection_is_reproducible():
    norms = [np.array([0.1, 0.3, 0.2]), np.array([0.25, 0.05])]
    sel = threshold_from_max(norms, margin=1.5)
    assert sel.value == pytest.approx(0.45) and sel.base == pytest.approx(0.3)
    assert list(sel.per_run) == [0.3, 0.25] and sel.n_samples == 5
    q = threshold_from_quantile(norms, quantile=0.5, margin=2.0)
    assert q.value == pytest.approx(2.0 * 0.2)
    with pytest.raises(ValueError, match="non-finite"):
        threshold_from_max([np.array([np.nan])])
    with pytest.raises(ValueError, match="at least one"):
        threshold_from_max([])
    assert "J_T" in sel.text()


@pytest.mark.parametrize(("design", "isolation"), [("paper", "correlation"), ("improved", "direction")])
def test_synthetic_closed_loop_stuck_open_is_detected_and_isolated(design, isolation):
    sc = _scenario(design=design, combination="vote", isolation=isolation, confirmation_samples=10)
    fdi = fdi_from_scenario(sc)
    d = fdi.design
    A = d.A_model[:6, :6]
    free = []
    for seed in (1, 2, 3):
        r = simulate_linear(A, d.mass_kg, d.thruster_matrix, 500, seed=seed)
        fdi.reset()
        free.append(
            np.array(
                [s.residual_norm for s in (fdi.step(n, c) for n, c in zip(r.navs, r.commands, strict=True)) if s.armed]
            )
        )
    sel = threshold_from_max(free, margin=1.5)
    onset = 40.0
    for thruster in (3, 6):
        r = simulate_linear(A, d.mass_kg, d.thruster_matrix, 600, seed=7, fault_thruster=thruster, fault_onset_s=onset)
        f = fdi_from_scenario(sc, design=d, threshold_m=sel.value)
        statuses = [f.step(n, c) for n, c in zip(r.navs, r.commands, strict=True)]
        last = statuses[-1]
        assert not any(s.detected for s in statuses if s.t_s < onset)
        assert last.detected and onset < last.detection_time_s < onset + 3.0
        assert last.isolated_thruster == thruster and last.confirmed
        assert last.isolation_time_s < onset + 5.0
        k_iso = round(last.isolation_time_s / 0.1)
        assert all(s.candidate == thruster for s in statuses[k_iso - 9 : k_iso + 1])  # N_c = 10 equal values


def test_a_status_built_by_fdi_sample_fast_is_the_dataclass_s_own():
    import dataclasses

    from msr_common.samples import FdiSample

    fdi_sample = FdiSample.fast

    given = {
        "t_s": 1.5,
        "residual": np.array([1e-3, -2e-3, 0.0]),
        "residual_norm": 2.2e-3,
        "threshold": 0.0135,
        "detected": True,
        "sigma": (3, 3, 1),
        "isolated_thruster": 3,
        "confirmed": True,
        "correlations": np.arange(8.0),
        "validity": int(Validity.MISSING_PREVIOUS),
        "detection_time_s": 1.2,
    }
    built, expected = fdi_sample(**given), FdiSample(**given)
    assert type(built) is FdiSample
    for f in dataclasses.fields(FdiSample):
        a, b = getattr(built, f.name), getattr(expected, f.name)
        assert type(a) is type(b), f.name
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), f.name
    assert fdi_sample(**given).excess_scores is not built.excess_scores  # fresh defaults, as the default factories
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.t_s = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        fdi_sample(**given, unknown=1)
    with pytest.raises(TypeError, match="missing"):
        fdi_sample(**{k: v for k, v in given.items() if k != "t_s"})
    with pytest.raises(TypeError, match="unknown"):  # a misspelt field is not taken for the one it replaces
        fdi_sample(**{k: v for k, v in given.items() if k != "residual"}, residul=given["residual"])
