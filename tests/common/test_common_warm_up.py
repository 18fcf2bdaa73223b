"""The warm-up compiles every core a process of the project runs: afterwards a new process compiles nothing.

numba's ``numba:compile`` events count the compilations (one per function and type signature that is not
loaded from the cache), not the time; and the stand-in flight the warm-up's second process compiles the
schemes on has the types of a flown one, so that process compiles what the replays of the real flight run.
"""

from __future__ import annotations

import subprocess
import sys

import numba
import numpy as np

from msr_common.jit import ROOT
from msr_common.scenario import load_scenario
from msr_orchestrator.studies.fast_path import fly
from msr_orchestrator.warm_up import DEFAULT_SCENARIO, SHORT, stand_in_flight

_COMPILED_AFTER_WARM_UP = """
from dataclasses import replace

from numba.core import event

from msr_common import wire
from msr_common.scenario import load_scenario
from msr_dynamics_node.world import World
from msr_fdi_node.schemes import BUILTIN, scheme_from_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel
from msr_orchestrator.studies.campaign.engines import with_scheme
from msr_orchestrator.warm_up import DEFAULT_SCENARIO, SHORT, VARIANTS, warm_up


class Compiled(event.Listener):
    def on_start(self, ev):
        fn = ev.data["dispatcher"].py_func
        print(f"{fn.__module__}.{fn.__qualname__}{ev.data['args']}")

    def on_end(self, ev):
        pass


event.register("numba:compile", Compiled())
warm_up(jobs=1)
# As the nodes step them: world, NAV model and GNC one message at a time, then every scheme on what they sent.
scenario = load_scenario(DEFAULT_SCENARIO, overrides=[*SHORT, "time.duration_s=40.0", "fault.onset_s=20.0"])
world, nav_model, gnc = World.from_scenario(scenario), NavModel.from_scenario(scenario), Gnc.from_scenario(scenario)
period_ns = wire.to_ns(scenario.time.control_period_s)
navs, commands = [], []
for k in range(scenario.n_steps):
    navs.append(wire.nav_as_received(nav_model.sample(replace(world.truth(), t_s=wire.to_s(k * period_ns)))))
    commands.append(wire.command_as_received(gnc.step(navs[-1])))
    world.apply(commands[-1])
    world.advance()
schemes = [scheme_from_scenario(with_scheme(scenario, name)) for name in BUILTIN]
schemes += [scheme_from_scenario(load_scenario(DEFAULT_SCENARIO, overrides=SHORT + v)) for v in VARIANTS]
for scheme in schemes:
    for k, nav in enumerate(navs):
        scheme.step(nav, commands[k - 1] if k else None)
"""


def test_after_the_warm_up_a_new_process_compiles_nothing() -> None:
    subprocess.run([sys.executable, "-m", "msr_orchestrator.warm_up"], cwd=ROOT, check=True, capture_output=True)
    done = subprocess.run(
        [sys.executable, "-c", _COMPILED_AFTER_WARM_UP], cwd=ROOT, check=True, capture_output=True, text=True
    )
    assert done.stdout.splitlines() == []


def test_the_stand_in_flight_has_the_types_of_a_flown_one() -> None:
    scenario = load_scenario(DEFAULT_SCENARIO, overrides=[*SHORT, "time.duration_s=20.0", "fault.onset_s=10.0"])
    flown, stand_in = fly(scenario), stand_in_flight(scenario)
    for part in ("nav", "command"):
        a, b = getattr(flown, part), getattr(stand_in, part)
        for name in a.__dataclass_fields__:
            column, standing = getattr(a, name), getattr(b, name)
            assert numba.typeof(standing) == numba.typeof(column), f"{part}.{name}"
            assert standing.shape == column.shape, f"{part}.{name}"
    assert np.array_equal(stand_in.nav.t_s, flown.nav.t_s)
    assert np.array_equal(stand_in.command.t_s, flown.command.t_s)
