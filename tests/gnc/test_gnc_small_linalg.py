"""The GNC's small products are sums in index order, and the designs kept per settings are not shared."""

from __future__ import annotations

import numpy as np

from msr_gnc_node.estimation import AttitudeEstimator, TranslationEstimator
from msr_gnc_node.small_linalg import matvec, matvec_transposed


def _index_order(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = []
    for row in a:
        acc = float(row[0] * x[0])
        for j in range(1, x.size):
            acc += float(row[j] * x[j])
        out.append(acc)
    return np.array(out)


def test_products_are_the_index_order_sums_and_within_rounding_of_numpy() -> None:
    rng = np.random.default_rng(3)
    for m, n in [(6, 6), (6, 3), (3, 3), (6, 8), (96, 6), (648, 6)]:
        a, x, y = rng.normal(size=(m, n)), rng.normal(size=n), rng.normal(size=m)
        np.testing.assert_array_equal(matvec(a, x), _index_order(a, x))
        np.testing.assert_array_equal(matvec_transposed(a, y), _index_order(a.T, y))
        scale = np.abs(a) @ np.abs(x)  # the rounding of any summation order is below n ε of it
        assert np.all(np.abs(matvec(a, x) - a @ x) <= n * 2.3e-16 * scale)


def test_estimators_of_the_same_settings_get_equal_designs_of_their_own() -> None:
    a, b = TranslationEstimator(1e-3, 0.1, 0.01, 0.05), TranslationEstimator(1e-3, 0.1, 0.01, 0.05)
    for x, y in ((a.phi, b.phi), (a.gamma, b.gamma), (a.gain, b.gain)):
        np.testing.assert_array_equal(x, y)
        assert not np.shares_memory(x, y)
    a.gain[0, 0] += 1.0
    assert TranslationEstimator(1e-3, 0.1, 0.01, 0.05).gain[0, 0] == b.gain[0, 0]
    assert TranslationEstimator(1e-3, 0.1, 0.02, 0.05).gain[0, 0] != b.gain[0, 0]
    att = AttitudeEstimator(0.1, 1e-3, 0.1)
    assert (att.gain_angle, att.gain_rate) == (AttitudeEstimator(0.1, 1e-3, 0.1).gain_angle, att.gain_rate)
    assert 0.0 < att.gain_angle < 1.0 and att.gain_rate > 0.0
