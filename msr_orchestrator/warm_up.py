"""Compile the per-step cores once: a short faulty flight through every core and every built-in FDI scheme.

numba compiles a core on its first call and writes the machine code to the checkout's cache folder of the
current sources (:mod:`msr_common.jit`); later processes load it. The folders of earlier sources are removed.
``make demo`` and ``make test`` run this module after set-up and after any change of a core's source, so
neither a node of the graph, nor a test, nor a campaign worker pays for compilation: each loads the machine
code once per process (``msr-bench`` measures both costs).

    python -m msr_orchestrator.warm_up [scenario.yaml]
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from msr_common.jit import CACHE_DIR
from msr_common.scenario import load_scenario
from msr_fdi_node.schemes import BUILTIN, scheme_from_scenario
from msr_orchestrator.studies.campaign.engines import with_scheme
from msr_orchestrator.studies.fast_path import fly, replay_fdi

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "stuck_open.yaml"
SHORT = ["time.duration_s=160.0", "fault.onset_s=100.0", "fault.type=stuck_open", "fault.thruster=1"]
"""A flight that arms the FDI (after its 30 s), then a fault it detects, isolates and names within 60 s, so
every branch that calls a core runs: coasting, firing, the fault window, each scheme's declaration."""
VARIANTS = [["fdi.scheme=paper", "fdi.isolation=correlation"]]
"""Replayed besides every built-in scheme with the scenario's settings: the paper's other isolation rule."""


def warm_up(path: Path = DEFAULT_SCENARIO) -> float:
    """Fly :data:`SHORT` on ``path``'s scenario and replay every built-in scheme and :data:`VARIANTS` on it; the
    wall time, s."""
    t0 = time.perf_counter()
    scenario = load_scenario(path, overrides=SHORT)
    flight = fly(scenario)
    for name in BUILTIN:
        replay_fdi(flight, scheme_from_scenario(with_scheme(scenario, name)))
    for variant in VARIANTS:
        replay_fdi(flight, scheme_from_scenario(load_scenario(path, overrides=SHORT + variant)))
    return time.perf_counter() - t0


def remove_stale_caches() -> None:
    """Delete the cache folders of other sources than the current ones (beside :data:`CACHE_DIR`)."""
    for folder in CACHE_DIR.parent.glob("*"):
        if folder.is_dir() and folder != CACHE_DIR:
            shutil.rmtree(folder, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else DEFAULT_SCENARIO
    remove_stale_caches()
    print(f"msr warm-up: cores compiled or loaded in {warm_up(path):.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
