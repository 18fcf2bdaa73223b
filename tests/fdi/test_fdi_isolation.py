"""Isolation: sliding sums, combination modes, confirmation (34), Remark 3, direction isolation."""

from __future__ import annotations

import numpy as np

from msr_fdi_node.isolation import (
    ConfirmationWindow,
    DirectionRule,
    SlidingWindow,
    combine_single,
    combine_smallest,
    combine_vote,
    eligible_thrusters,
    per_residual_sigma,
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


def test_direction_isolation_takes_the_sign_into_account():
    d = np.array([[-0.573576, 0.0, 0.819152], [0.573576, 0.0, -0.819152], [0.0, 1.0, 0.0]]).T * 22.0  # 3 thrusters
    iso = DirectionRule(np.eye(3), d, 0.0)
    rates = np.array([0.05, 0.3, 0.2])
    # thruster 1 stuck open: +(1 - u1) thrust along d1; equally "thruster 2 stuck closed" (d2 = -d1),
    # whose expected force u2 * thrust is smaller, so thruster 1 wins
    f = (1 - 0.05) * d[:, 0]
    idx, cos = iso.scores(f, np.eye(3), rates)
    assert idx == 1 and cos[0] > 0.999 and cos[1] < -0.999
    # thruster 3 stuck closed: -u3 thrust along d3
    idx, _ = iso.scores(-0.2 * d[:, 2], np.eye(3), rates)
    assert idx == 3
    # thruster 3 idle (u = 0) cannot be stuck closed: force -d3 then has no feasible explanation but open ones
    idx, _ = iso.scores(-0.2 * d[:, 2], np.eye(3), np.array([0.05, 0.3, 0.0]))
    assert idx != 3
