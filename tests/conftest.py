"""Settings and shared fixtures of the whole suite."""

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis.configuration import set_hypothesis_home_dir

# Hypothesis' caches and example database go to /tmp, never to .hypothesis/ in the work tree.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / f"msr-hypothesis-{os.getuid()}")


@pytest.fixture(scope="session")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run folder of one ``msr-run --json`` of the short stuck-open case (``hardening_helpers.SHORT``,
    seed 1), flown once for the whole session: the hardening tests that only read what it recorded
    (its bag, its result) share it, and copy what they damage."""
    from hardening_helpers import SHORT, run_msr  # on sys.path once a hardening module is collected

    run_dir = tmp_path_factory.mktemp("short") / "run"
    res = run_msr("stuck_open.yaml", run_dir, *SHORT, "--seed", "1", "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    return run_dir
