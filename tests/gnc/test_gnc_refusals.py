"""Gnc.step refuses a NAV sample off the grid, out of order or older than its estimators, as before it was compiled.

Each case is a sequence of samples; the last raises. The errors and the estimators' state periods after
them are those the Python checks gave before they moved into the compiled period (gnc_period).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common.samples import NavSample
from msr_common.scenario import load_scenario
from msr_gnc_node.gnc import Gnc

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _nav(t_s: float, measurement_t_s: float, valid: bool = True) -> NavSample:
    return NavSample(t_s, measurement_t_s, np.array([20.0, 0.0, 0.0]), IDENTITY, IDENTITY, valid)


CASES = [
    ([_nav(0.05, 0.0)], ValueError, "nav.t_s=0.05 s is not a whole number of control periods (0.1 s)", None),
    ([_nav(np.nan, 0.0)], ValueError, "cannot convert float NaN to integer", None),
    ([_nav(np.inf, 0.0, False)], OverflowError, "cannot convert float infinity to integer", None),
    ([_nav(0.1, 0.2)], ValueError, "nav.measurement_t_s=0.2 is after nav.t_s=0.1", None),
    (
        [_nav(0.1, 0.05)],
        ValueError,
        "nav.measurement_t_s=0.05 s is not a whole number of control periods (0.1 s)",
        None,
    ),
    ([_nav(0.1, np.nan)], ValueError, "cannot convert float NaN to integer", None),
    ([_nav(0.0, -0.1, False)] * 2, ValueError, "nav.t_s=0.0 s does not follow the previous step at period 0", None),
    (
        [_nav(0.2, 0.1), _nav(0.3, 0.0)],
        ValueError,
        "measurement of period 0 is older than the estimator state (period 1)",
        1,
    ),
    ([_nav(0.2, 0.1)] * 2, ValueError, "nav.t_s=0.2 s does not follow the previous step at period 2", 1),
    (
        [_nav(0.1, 0.0, False), _nav(0.2, 0.1), _nav(0.3, 0.2), _nav(0.4, 0.1)],
        ValueError,
        "measurement of period 1 is older than the estimator state (period 2)",
        2,
    ),
]


@pytest.mark.parametrize(("navs", "error", "message", "state_period"), CASES)
def test_a_refused_sample_raises_as_the_python_checks_did(
    navs: list[NavSample], error: type, message: str, state_period: int | None
) -> None:
    gnc = Gnc.from_scenario(load_scenario(FAULT_FREE))
    for nav in navs[:-1]:
        gnc.step(nav)
    with pytest.raises(error) as raised:
        gnc.step(navs[-1])
    assert str(raised.value) == message
    assert gnc.translation.state_period == gnc.attitude.state_period == state_period
    assert (gnc.estimate is not None) == (state_period is not None)
