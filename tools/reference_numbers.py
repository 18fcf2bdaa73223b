"""Write ``tests/data/reference_numbers.json``: what the reference scenarios give with the cores as they are.

The stored numbers are the yardstick of ``tests/common/test_reference_numbers.py``: a change meant not to
alter the model (a compiled core, a reordered sum) must give the same FDI verdicts and times and a
trajectory within the tolerance that test states. Run it only when the model itself changes, and say
why in the commit.

    .venv/bin/python tools/reference_numbers.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from msr_common.scenario import load_scenario
from msr_fdi_node.schemes import scheme_from_scenario
from msr_orchestrator.studies.fast_path import fly, replay_fdi

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("fault_free", "stuck_open", "stuck_closed", "loss_of_efficiency")
SAMPLE_EVERY_S = 50.0


def reference(name: str) -> dict:
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    flight = fly(scenario)
    run = replay_fdi(flight, scheme_from_scenario(scenario))
    every = round(SAMPLE_EVERY_S / scenario.time.control_period_s)
    return {
        "t_s": flight.t_s[::every].tolist(),
        "position_lvlh_m": flight.position_lvlh_m[::every].tolist(),
        "velocity_lvlh_mps": flight.velocity_lvlh_mps[::every].tolist(),
        "attitude_error_deg": flight.attitude_error_deg[::every].tolist(),
        "open_time_s": float(flight.open_rates.sum() * scenario.time.control_period_s),
        "residual_norm_m": run.trace.residual_norm[::every].tolist(),
        "fdi": run.fdi_result().as_dict(),
    }


def main() -> None:
    out = ROOT / "tests" / "data" / "reference_numbers.json"
    numbers = {name: reference(name) for name in SCENARIOS}
    out.write_text(json.dumps(numbers, indent=1) + "\n")
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
