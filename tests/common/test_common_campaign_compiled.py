"""A campaign's rows are the same whether each scheme runs its compiled replay or is stepped sample by sample.

The compiled replays (and the compiled flight) are what make a campaign fast; the stepped path is what the FDI
node runs. Every results.csv cell but the wall time must agree, for each built-in scheme, fault kind and a
fault-free run.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from msr_common.samples import CommandSample, FdiSample, NavSample
from msr_fdi_node.scheme import FdiScheme
from msr_orchestrator.studies.campaign import engines
from msr_orchestrator.studies.campaign.runner import COLUMNS
from msr_orchestrator.studies.campaign.spec import enumerate_runs, load_spec

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


class Stepped:
    """``scheme`` without its compiled replay: the fast path then steps it, as the FDI node does."""

    def __init__(self, scheme: FdiScheme) -> None:
        self.scheme = scheme

    @property
    def threshold(self) -> float:
        return self.scheme.threshold

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        return self.scheme.step(nav, command)

    def reset(self) -> None:
        self.scheme.reset()


def _same(a: Any, b: Any) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def test_every_scheme_gives_the_same_rows_compiled_and_stepped(tmp_path: Path, monkeypatch) -> None:
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text(
        f"base: {SCENARIO}\n"
        "overrides: [time.duration_s=120]\n"
        "schemes: [paper, glr, paper+glr]\n"
        "faults:\n"
        "  thrusters: [1, 5]\n"
        "  kinds: [{type: stuck_open}, {type: stuck_closed}, {type: loss_of_efficiency, value: 0.3}]\n"
        "  onsets_s: [60.0]\n"
        "  duration_s: 50.0\n"
        "  seeds: {first: 1, count: 1}\n"
        "fault_free_seeds: {first: 101, count: 1}\n"
    )
    spec, base = load_spec(spec_path)
    runs = enumerate_runs(spec)
    compiled = [row for run in runs for row in engines.execute(base, run)]
    build = engines.scheme_from_scenario
    monkeypatch.setattr(engines, "scheme_from_scenario", lambda scenario: Stepped(build(scenario)))
    stepped = [row for run in runs for row in engines.execute(base, run)]
    assert len(compiled) == len(stepped) == 3 * len(runs) == 21
    assert all(row["status"] == "ok" for row in compiled), [row["error"] for row in compiled if row["error"]]
    detected = {row["scheme"]: 0 for row in compiled}
    for a, b in zip(compiled, stepped, strict=True):
        for column in COLUMNS:
            if column != "wall_s":
                assert _same(a.get(column), b.get(column)), (a["run_id"], a["scheme"], column, a.get(column))
        detected[a["scheme"]] += a["detected"] is True
    assert all(n >= 3 for n in detected.values()), detected  # the rows compared hold declarations, not only silence
