"""The replay's command pairs (match_stamps) are the FDI node's CommandMatcher's, whatever the stamps."""

from __future__ import annotations

import numpy as np
import pytest

from msr_common.samples import CommandSample, NavSample
from msr_fdi_node.gate import CommandMatcher, match_stamps, stamps_ns

Z3, Z8, Q = np.zeros(3), np.zeros(8), np.array([0.0, 0.0, 0.0, 1.0])


def _matcher_pairs(t_m: np.ndarray, t_cmd: np.ndarray, history: int) -> list[int]:
    """What CommandMatcher hands over, NAV k arriving just before command k: the command index or -1."""
    matcher, pairs = CommandMatcher(history), []
    commands = [CommandSample(t, Z8, Z8, 0.0, Z8, Z3, Z3) for t in t_cmd]
    index = {id(c): j for j, c in enumerate(commands)}
    for k in range(t_m.size):
        matcher.add_nav(NavSample(0.1 * k, float(t_m[k]), Z3, Q, Q))
        pairs += [-1 if c is None else index[id(c)] for _, c in matcher.ready()]
        matcher.add_command(commands[k])
        pairs += [-1 if c is None else index[id(c)] for _, c in matcher.ready()]
    return pairs


@pytest.mark.parametrize("trial", range(200))
def test_pairs_equal_the_matchers_with_latency_jitter_gaps_and_a_short_history(trial: int) -> None:
    rng = np.random.default_rng(trial)
    k, latency, history = int(rng.integers(1, 60)), int(rng.integers(0, 4)), int(rng.integers(1, 10))
    t_m = 0.1 * (np.arange(k) - latency) + rng.choice([0, 0, 0, 0.05, -0.1, 0.1], k)
    t_cmd = np.cumsum(rng.choice([0.1, 0.1, 0.1, 0.2], k)) - 0.1  # some periods skipped
    got = match_stamps(stamps_ns(t_m), stamps_ns(t_cmd), history)
    assert list(got) == _matcher_pairs(t_m, t_cmd, history)


def test_the_reference_pattern_pairs_every_sample_with_its_measurement_period() -> None:
    latency, k = 2, 50
    got = match_stamps(stamps_ns(0.1 * (np.arange(k) - latency)), stamps_ns(0.1 * np.arange(k)), 64)
    assert list(got) == [-1] * latency + list(range(k - latency))  # the first L have no command


def test_a_time_without_a_stamp_is_refused() -> None:
    with pytest.raises(ValueError, match="no stamp"):
        stamps_ns(np.array([0.0, np.nan]))
