"""Isolation: sliding sums, combination modes, confirmation (34), Remark 3, direction isolation."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.signal import cont2discrete

from msr_common.scenario import Scenario, load_scenario
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.isolation import (
    DEFICIT,
    EXCESS,
    ConfirmationWindow,
    CorrelationRule,
    DirectionAssessment,
    DirectionRule,
    Isolation,
    SlidingWindow,
    combine_single,
    combine_smallest,
    combine_vote,
    eligible_thrusters,
    fault_impulse_response,
    per_residual_sigma,
    rule_isolate,
)


def test_sliding_sums_match_brute_force_after_10000_steps():
    rng = np.random.default_rng(3)
    n_win = 37
    win = SlidingWindow(n_win, recompute_every=10**9)  # no exact recomputation: pure running sums
    rs = rng.normal(0.0, 1.0, (10_000, 3)) * 10.0 ** rng.uniform(-3, 1, (10_000, 1))
    us = rng.uniform(0.0, 1.0, (10_000, 8))
    for r, u in zip(rs, us, strict=True):
        win.push(r, u)
    brute = np.einsum("lj,li->ji", rs[-n_win:], us[-n_win:]) / n_win
    assert np.max(np.abs(win.correlations() - brute)) < 1e-9
    assert np.max(np.abs(win.mean_rates() - us[-n_win:].mean(axis=0))) < 1e-9
    assert np.max(np.abs(win.mean_residual() - rs[-n_win:].mean(axis=0))) < 1e-9
    win.recompute()
    assert np.max(np.abs(win.correlations() - brute)) < 1e-14


def test_partial_window_divides_by_count():
    win = SlidingWindow(5)
    win.push(np.array([1.0, 2.0, 3.0]), np.full(8, 0.5))
    win.push(np.array([3.0, 2.0, 1.0]), np.full(8, 1.0))
    assert np.allclose(win.correlations()[0], (0.5 + 3.0) / 2)


def test_per_residual_sigma_and_modes():
    corr = np.array(
        [
            [0.5, 0.1, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9],  # r1 -> 2
            [0.5, 0.4, -0.05, 0.4, 0.6, 0.7, 0.8, 0.9],  # r2 -> 3 (|-0.05| smallest overall)
            [0.5, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9],  # r3 -> 2
        ]
    )
    elig = np.ones(8, dtype=bool)
    sig = per_residual_sigma(corr, elig)
    assert list(sig) == [2, 3, 2]
    assert combine_vote(sig, corr) == 2  # 2 votes of 3
    assert combine_smallest(corr, elig) == 3
    assert combine_single(sig, 1) == 2 and combine_single(sig, 2) == 3


def test_vote_tie_rule():
    corr = np.full((3, 8), 1.0)
    corr[0, 4], corr[1, 6], corr[2, 1] = 0.3, 0.2, 0.25  # sigma = (5, 7, 2): three-way tie
    sig = per_residual_sigma(corr, np.ones(8, dtype=bool))
    assert list(sig) == [5, 7, 2]
    assert combine_vote(sig, corr) == 7  # the tied index with the smallest |correlation|
    assert combine_vote(np.array([0, 0, 0]), corr) == 0
    assert combine_vote(np.array([4, 0, 0]), corr) == 4


def test_remark3_excludes_idle_thrusters():
    rates = np.array([0.0, 0.2, 0.3, 0.001, 0.4, 0.0, 0.5, 0.6])
    corr = np.tile(rates * 0.1, (3, 1))  # idle thrusters give the smallest correlation
    corr[:, 2] = 0.001  # thruster 3: active but barely correlated
    assert list(per_residual_sigma(corr, eligible_thrusters(rates, 0.0))) == [1, 1, 1]
    elig = eligible_thrusters(rates, 0.01)
    assert list(np.flatnonzero(~elig) + 1) == [1, 4, 6]
    assert list(per_residual_sigma(corr, elig)) == [3, 3, 3]
    assert combine_smallest(corr, elig) == 3
    assert list(per_residual_sigma(corr, np.zeros(8, dtype=bool))) == [0, 0, 0]


def test_confirmation_window():
    cw = ConfirmationWindow(3)
    seq = [2, 2, 5, 5, 5, 5, 0, 5, 5, 5]
    out = [cw.update(s) for s in seq]
    assert out == [False, False, False, False, True, True, False, False, False, True]
    one = ConfirmationWindow(1)
    assert one.update(4) and not one.update(0)


def test_confirmation_state_is_the_array_the_compiled_step_advances():
    cw = ConfirmationWindow(2)
    cw.update(3)
    cw.update(3)
    assert (cw.last, cw.run) == (3, 2) and list(cw.state) == [3, 2]
    cw.reset()
    assert (cw.last, cw.run) == (0, 0)


def test_window_keeps_the_residuals_and_a_longer_command_history_in_time_order():
    win = SlidingWindow(5, history=12)
    rs = np.arange(30 * 3, dtype=float).reshape(30, 3)
    us = np.arange(30 * 8, dtype=float).reshape(30, 8)
    for k in range(3):
        win.push(rs[k], us[k])
    assert np.array_equal(win.residuals(), rs[:3]) and np.array_equal(win.command_history(), us[:3])
    for k in range(3, 30):
        win.push(rs[k], us[k])
    assert np.array_equal(win.residuals(), rs[-5:]) and np.array_equal(win.command_history(), us[-12:])
    assert np.array_equal(win.residual_history(), rs[-12:])
    win.clear()
    assert win.residuals().shape == (0, 3) and win.command_history().shape == (0, 8)
    assert win.residual_history().shape == (0, 3)
    assert SlidingWindow(20).history == 20 + 512
    with pytest.raises(ValueError, match="history"):
        SlidingWindow(5, history=4)


# ---------------------------------------------------------------- direction rule on the real design
# The reference scenario's layout (d_{i+4} = -d_i, 22 N), its improved design and its window N.

REFERENCE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
Array = NDArray[np.float64]


@cache
def _reference() -> tuple[Scenario, Design, DirectionRule]:
    scenario = load_scenario(REFERENCE)
    design = cached_design(design_inputs(scenario))
    return scenario, design, DirectionRule.from_design(design, scenario.fdi.min_rate)


def _fault_residual(design: Design, force: Array) -> Array:
    """(h, 3) residual, m, of the fault error system (16) to the LVLH force sequence ``force`` (h, 3), N.

    Stepped as a state-space system from zero state, so the rule's truncated convolution is
    checked against it rather than against itself.
    """
    Ac = design.cont[0]
    Phi, Gamma, C, D, _ = cont2discrete(
        (Ac, design.Ef, design.W @ design.C_model, np.zeros((3, 3))), design.ts_s, method="bilinear"
    )
    z = np.zeros(Phi.shape[0])
    out = np.empty_like(force)
    for k, f in enumerate(force):
        out[k] = C @ z + D @ f
        z = Phi @ z + Gamma @ f
    return out


def _commands(n_win: int, rate_5: float | None = None) -> Array:
    """(N + 512, 8) commanded open rates: thruster 1 pulsed at 0.04 every 10th sample (ū_1 = 0.004 over any
    window of 20), the others a seeded background in [0, 0.01]; thruster 5 held at ``rate_5`` if given."""
    rng = np.random.default_rng(11)
    u = rng.uniform(0.0, 0.01, (n_win + 512, 8))
    u[:, 0] = np.where(np.arange(n_win + 512) % 10 == 0, 0.04, 0.0)
    if rate_5 is not None:
        u[:, 4] = rate_5
    return u


def _thruster_1_loss(design: Design, u: Array, psi: float = 1.0) -> Array:
    """Residual of thruster 1 producing (1 - ψ) of its command over the whole history."""
    return _fault_residual(design, -psi * u[:, [0]] * design.thruster_matrix[:, 0])


def test_direction_rule_from_the_scenario_has_the_design_memory():
    scenario, design, rule = _reference()
    Ac = design.cont[0]
    dc = design.W @ design.C_model @ np.linalg.solve(-Ac, design.Ef)
    # the tail left out is < 1e-3 of the response
    assert np.linalg.norm(rule.fault_response.sum(axis=0) - dc) < 2e-3 * np.linalg.norm(dc)
    assert 300 < rule.memory < 400  # slowest error pole -0.2 rad/s: ≈ 35 s
    fdi = fdi_from_scenario(scenario)
    assert isinstance(fdi.rule, DirectionRule) and fdi.rule.memory == rule.memory
    assert fdi.window.history >= rule.memory + fdi.window.window - 1  # the window holds the whole memory
    assert np.array_equal(
        fault_impulse_response(Ac, design.Ef, design.W @ design.C_model, design.ts_s), rule.fault_response
    )


def test_direction_deficit_of_a_barely_commanded_thruster_is_not_its_opposite_excess():
    scenario, design, rule = _reference()
    n_win, M = scenario.fdi.window_samples, design.thruster_matrix
    assert np.array_equal(M[:, 4], -M[:, 0])  # d5 = -d1: "1 closed" and "5 open" point the same way
    u = _commands(n_win)
    r = _thruster_1_loss(design, u)
    a = rule.assess(r, u, np.eye(3), n_win)
    assert a.mean_rates[0] == pytest.approx(0.004)
    # (so small that the decision (32) would not declare it: ‖r‖ ≈ 1.3 mm < J_T; the rule is tested alone)
    assert np.linalg.norm(r[-1]) < 0.2 * scenario.fdi.threshold_m
    # the tie the former rule broke towards "5 open": f̂ ≈ ū_1 T = 0.088 N along d5, well
    # inside 5's excess range (≤ 1.5 (1 - ū_5) 22 N)
    assert np.linalg.norm(a.f_hat) == pytest.approx(0.004 * 22.0, rel=0.05)
    assert a.cosine[4] > 0.999 and a.excess_feasible[4]
    # the deficit fit: a complete loss of 1, predicted from its commands, explains the whole fit span
    assert a.psi[0] == pytest.approx(1.0, abs=2e-3) and a.match[0] > 0.9999
    assert (a.candidate, a.kind) == (1, DEFICIT)
    win = SlidingWindow(n_win)  # the same through the window, as Fdi calls the rule
    for rk, uk in zip(r, u, strict=True):
        win.push(rk, uk)
    iso = rule.isolate(win, np.eye(3))
    assert (iso.candidate, iso.sigma, iso.kind) == (1, (1, 1, 1), DEFICIT)
    assert iso.fitted == pytest.approx(1.0, abs=2e-3)
    assert iso.scores[0] == pytest.approx(-a.match[0]) and iso.scores[4] == pytest.approx(a.cosine[4])


@pytest.mark.parametrize("onset_samples", [10, 20, 400])
def test_direction_opposite_stuck_open_is_named_excess(onset_samples):
    scenario, design, rule = _reference()
    n_win, M = scenario.fdi.window_samples, design.thruster_matrix
    u = _commands(n_win)
    on = np.arange(u.shape[0]) >= u.shape[0] - onset_samples
    r = _fault_residual(design, ((1.0 - u[:, 4]) * on)[:, None] * M[:, 4])  # 5 stuck fully open
    a = rule.assess(r, u, np.eye(3), n_win)
    assert (a.candidate, a.kind) == (5, EXCESS) and not a.deficit_accepted[0]
    assert a.cosine[4] > 0.999
    if onset_samples == 10:
        # 1 s after the onset the residual is above J_T (a declaration), yet f̂ = 0.18 N is a
        # small fraction of 22 N: a lower bound on the excess would reject the true fault.
        # "1 lost 82 %" fits the magnitude (ψ̂ = 0.82) but not the time course: the force
        # appeared in the last 10 of the 50 fitted samples (ρ = 0.33)
        assert np.linalg.norm(r[-1]) > scenario.fdi.threshold_m
        assert np.linalg.norm(a.f_hat) == pytest.approx(0.18, abs=0.01)
        assert a.psi[0] == pytest.approx(0.82, abs=0.01) and a.match[0] == pytest.approx(0.33, abs=0.01)
    elif onset_samples == 20:
        # 2 s after: 1 would have to lose 6.6 times its command (and ρ = 0.48)
        assert a.psi[0] == pytest.approx(6.6, abs=0.1) and a.match[0] < rule.min_match
    else:
        # steady: ρ = 1 (a constant force along -d1 has the deficit's constant time course),
        # rejected by magnitude alone: ψ̂ = 249
        assert np.linalg.norm(a.f_hat) == pytest.approx((1.0 - a.mean_rates[4]) * 22.0, rel=2e-3)
        assert a.fitted == pytest.approx(1.0, abs=3e-3)  # the implied stuck rate c
        assert a.match[0] > 0.999 and a.psi[0] == pytest.approx(249.0, abs=1.0)


@pytest.mark.parametrize(
    ("psi", "expected"),
    [(0.2, (1, DEFICIT)), (1.0, (1, DEFICIT)), (1.49, (1, DEFICIT)), (1.51, (5, EXCESS)), (20.0, (5, EXCESS))],
)
def test_direction_deficit_magnitude_bound(psi, expected):
    # a loss ψ of thruster 1: accepted up to ψ̂ = 1 + margin = 1.5; beyond, 1 cannot lose that
    # much and the same force is 5 stuck slightly open (c ≈ ū_5 + ψ 0.088 N / 22 N)
    scenario, design, rule = _reference()
    n_win = scenario.fdi.window_samples
    u = _commands(n_win)
    a = rule.assess(_thruster_1_loss(design, u, psi), u, np.eye(3), n_win)
    assert (a.candidate, a.kind) == expected
    assert a.psi[0] == pytest.approx(psi, rel=2e-3) and a.match[0] > 0.9999
    if a.kind == EXCESS:
        assert a.fitted == pytest.approx(a.mean_rates[4] + psi * 0.004, rel=0.05)


@pytest.mark.parametrize(("match", "expected"), [(0.71, (1, DEFICIT)), (0.69, (5, EXCESS))])
def test_direction_deficit_match_bound(match, expected):
    # the deficit prediction plus, over the fit span, an alternating pattern orthogonal to it
    # (zero mean over the window): ψ̂ stays 1 and f̂ stays along d5, only the share of the span
    # the prediction explains (ρ²) changes
    scenario, design, rule = _reference()
    n_win, span = scenario.fdi.window_samples, rule.fit_samples
    u = _commands(n_win)
    q = _thruster_1_loss(design, u)
    p = np.zeros_like(q)
    p[-span:] = np.outer((-1.0) ** np.arange(span), [1.0, -2.0, 0.5])
    p -= (np.sum(p * q) / np.sum(q[-span:] * q[-span:])) * np.where(np.arange(len(q))[:, None] >= len(q) - span, q, 0.0)
    p *= np.linalg.norm(q[-span:]) * np.sqrt(1.0 / match**2 - 1.0) / np.linalg.norm(p)
    a = rule.assess(q + p, u, np.eye(3), n_win)
    assert a.match[0] == pytest.approx(match, abs=2e-3) and a.psi[0] == pytest.approx(1.0, abs=2e-3)
    assert a.cosine[4] > 0.99
    assert (a.candidate, a.kind) == expected


@pytest.mark.parametrize(("force_n", "expected"), [(3.2, 5), (3.4, 0)])
def test_direction_excess_magnitude_bound(force_n, expected):
    # 5 held at 0.9 can add at most (1 - 0.9) 22 = 2.2 N, accepted up to 1.5 x 2.2 = 3.3 N; the
    # opposite deficit (1, ū = 0.004) would need ψ̂ ≈ 38: a larger force along d5 has no explanation
    scenario, design, rule = _reference()
    n_win, M = scenario.fdi.window_samples, design.thruster_matrix
    u = _commands(n_win, rate_5=0.9)
    force = np.tile(force_n * M[:, 4] / 22.0, (u.shape[0], 1))
    a = rule.assess(_fault_residual(design, force), u, np.eye(3), n_win)
    assert np.linalg.norm(a.f_hat) == pytest.approx(force_n, rel=2e-3)
    assert a.excess_max_n[4] == pytest.approx(2.2)
    assert a.excess_feasible[4] == (expected == 5) and a.psi[0] > 30.0
    assert a.candidate == expected and a.kind == (EXCESS if expected else "")


def test_direction_opposite_pair_with_both_magnitudes_infeasible_names_no_thruster():
    # exactly opposite hypotheses (d5 = -d1), both out of range: a loss ψ = 5 of thruster 1
    # (deficit infeasible, ψ̂ > 1.5) while 5 is held at 0.99 (excess at most 0.22 N, bound
    # 0.33 N < ‖f̂‖ = 0.44 N). Defined answer: candidate 0 ("" kind, NaN size), so the
    # confirmation (34) waits; the neighbours 3, 6, 8 (cosines 0.33-0.34 with f̂) are below
    # min_cosine = 0.5 and are not named either
    scenario, design, rule = _reference()
    n_win = scenario.fdi.window_samples
    u = _commands(n_win, rate_5=0.99)
    r = _thruster_1_loss(design, u, psi=5.0)
    a = rule.assess(r, u, np.eye(3), n_win)
    assert a.psi[0] == pytest.approx(5.0, rel=2e-3) and not a.deficit_accepted.any()
    assert np.linalg.norm(a.f_hat) == pytest.approx(5.0 * 0.004 * 22.0, rel=0.05) and a.excess_max_n[4] < 0.23
    assert a.cosine[4] > 0.999 and not a.excess_feasible.any()
    assert np.allclose(np.sort(a.cosine)[-4:-1], [0.329, 0.329, 0.342], atol=2e-3)  # 6, 8, 3
    assert (a.candidate, a.kind, np.isnan(a.fitted)) == (0, "", True)
    win = SlidingWindow(n_win)
    for rk, uk in zip(r, u, strict=True):
        win.push(rk, uk)
    iso = rule.isolate(win, np.eye(3))
    assert (iso.candidate, iso.sigma, iso.kind) == (0, (0, 0, 0), "")
    assert np.array_equal(iso.scores, a.cosine)  # no deficit accepted: the scores are the cosines
    # without the cosine floor the best remaining direction (3, 70 degrees away) would be named
    loose = DirectionRule(rule.dc_gain_pinv, rule.thruster_matrix, 0.0, rule.fault_response, min_cosine=0.0)
    assert loose.assess(r, u, np.eye(3), n_win).candidate == 3


def test_direction_without_a_force_estimate_names_no_thruster():
    rule = _reference()[2]
    a = rule.assess(np.zeros((20, 3)), np.full((40, 8), 0.1), np.eye(3), 20)
    assert (a.candidate, a.kind) == (0, "") and not a.excess_feasible.any() and not a.deficit_accepted.any()
    a = rule.assess(np.full((20, 3), np.nan), np.full((40, 8), 0.1), np.eye(3), 20)
    assert a.candidate == 0


def test_deficit_prediction_is_the_truncated_convolution_of_the_commands():
    # the kernel's φ_i = -Y_i g_i, with Y_i = Σ_n h_n u_i(l-n), against the readable form
    # -Σ_n h_n (R M̄_i) u_i(l-n) with zeros before the first command (the rule before compilation)
    _, design, rule = _reference()
    rng = np.random.default_rng(5)
    angle = 0.05
    R = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    g = R @ design.thruster_matrix
    h = rule.fault_response
    for rows in (rule.memory + 60, 30):  # the whole memory, and fewer commands than it
        u = rng.uniform(0.0, 0.2, (rows, 8)) * (rng.uniform(size=(rows, 8)) < 0.7)
        n = min(50, rows)
        padded = np.concatenate([np.zeros((rule.memory, 8)), u])
        expected = np.zeros((8, n, 3))
        for k in range(n):
            last = padded.shape[0] - n + k
            for m in range(rule.memory):
                expected[:, k, :] -= padded[last - m][:, None] * (h[m] @ g).T
        phi = rule.deficit_prediction(u, R, n)
        assert phi.shape == (8, n, 3)
        assert np.allclose(phi, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def _same_isolation(iso: Isolation, a: DirectionAssessment) -> None:
    assert (iso.candidate, iso.kind, iso.sigma) == (a.candidate, a.kind, (a.candidate,) * 3)
    assert np.array_equal(iso.scores, a.scores, equal_nan=True)
    assert iso.fitted == a.fitted or (np.isnan(iso.fitted) and np.isnan(a.fitted))


def test_direction_rule_through_a_window_equals_its_assessment_of_the_windows_history():
    # isolate() keeps each sample's Y between calls (per window and clear); it must name what assess()
    # names from the window's history given in full, bit for bit, whatever the sequence of calls
    scenario, design, rule = _reference()
    n_win = scenario.fdi.window_samples
    rng = np.random.default_rng(8)
    u = np.clip(rng.normal(0.05, 0.05, (1300, 8)), 0.0, 1.0) * (rng.uniform(size=(1300, 8)) < 0.6)
    r = _thruster_1_loss(design, u, psi=0.8) + rng.normal(0.0, 2e-4, (1300, 3))
    # after the clear at 900, the loss as the cleared window sees it (no memory of before): its deficit
    # is accepted again within the fit span, so a Y kept from before the clear would show in the scores
    r[901:] = _thruster_1_loss(design, u[901:], psi=0.8) + rng.normal(0.0, 2e-4, (399, 3))
    u[650] = np.nan  # no isolation while a non-finite command is in the history
    kept = SlidingWindow(n_win)  # its history holds the fit span and the memory: Y is kept
    short = SlidingWindow(n_win, history=100)  # it does not: Y is recomputed at every call
    assert kept.history >= rule.fit_samples + rule.memory - 1 > short.history
    rules = {id(kept): rule, id(short): DirectionRule.from_design(design, scenario.fdi.min_rate)}
    kinds, after_clear = set(), set()
    for k in range(1300):
        for win in (kept, short):
            win.push(r[k], u[k])
        if k == 900:  # a new epoch: nothing kept of the former one may be used
            kept.clear()
            short.clear()
        if k < 30 or 500 <= k < 600:  # a pause longer than the fit span between calls
            continue
        angle = 0.02 * np.sin(0.01 * k)  # the rotation changes at every sample
        R = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(angle), -np.sin(angle)], [0.0, np.sin(angle), np.cos(angle)]])
        for win in (kept, short):
            a = rule.assess(win.residual_history(), win.command_history(), R, win.count)
            _same_isolation(rules[id(win)].isolate(win, R), a)
            kinds.add(a.kind)
            if win is kept and 900 < k < 950:
                after_clear.add(a.kind)
        if 1100 <= k < 1110:  # the kept window's rule asked about another window: what it kept is not that one's
            a = rule.assess(short.residual_history(), short.command_history(), R, short.count)
            _same_isolation(rule.isolate(short, R), a)
    assert kinds == {"", EXCESS, DEFICIT} and DEFICIT in after_clear


@pytest.mark.slow
def test_stuck_closed_flight_isolates_the_closed_thruster_not_its_opposite():
    from msr_orchestrator.studies.fast_path import run_inprocess

    # the paper's scheme with the direction rule (not the GLR of "paper+glr"), flown to 640 s
    overrides = ["time.duration_s=640", "fdi.scheme=paper", "fdi.isolation=direction"]
    scenario = load_scenario(REFERENCE.parent / "stuck_closed.yaml", overrides=overrides)
    assert scenario.fault is not None and scenario.fault.thruster == 5
    last = run_inprocess(scenario).statuses[-1]
    # declared ≈ 18 s after the onset (600 s), once the controller has pushed the dead thruster
    # enough; the former rule named 1 (its opposite) 0.9 s later
    assert last.detected and 600.0 < last.detection_time_s < 640.0
    assert last.isolated_thruster == 5 and last.isolation_time_s < last.detection_time_s + 2.0


@pytest.mark.parametrize(
    "rule",
    [
        CorrelationRule("vote"),
        CorrelationRule("smallest", min_rate=0.003),
        CorrelationRule("single", single_residual=2),
        CorrelationRule("vote", min_rate=2.0),  # no thruster eligible
        "direction",
    ],
)
def test_the_rule_by_its_code_is_the_rule_s_own_isolate(rule):
    """rule_isolate (what Fdi's compiled step calls) names what rule.isolate names, with the same σ_j and scores."""
    rule = _reference()[2] if rule == "direction" else rule
    rng = np.random.default_rng(5)
    win = SlidingWindow(20)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u = _commands(20)
    r = _thruster_1_loss(_reference()[1], u) + rng.normal(0.0, 1e-4, (u.shape[0], 3))
    for k in range(u.shape[0]):
        win.push(r[k], u[k])
        if k % 97 == 96:
            iso = rule.isolate(win, R)
            sigma, scores = np.zeros(3, dtype=np.int64), np.empty(8)
            candidate = rule_isolate(*rule.arguments, win.sums, win.hist, win.ints, win.n_r, R, sigma, scores)
            assert (candidate, tuple(sigma)) == (iso.candidate, iso.sigma)
            assert scores.tobytes() == iso.scores.tobytes()
    assert iso.candidate != 0 or rule.arguments[3] > 1.0  # the case without an eligible thruster names none
