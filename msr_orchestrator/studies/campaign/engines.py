"""Where a campaign's runs execute: one run (:func:`execute`, one flight and a row per scheme) and the engines
that run many in parallel.

Both engines take the same calls (``submit``, ``done``, ``result``, ``close``) and run the same
:func:`execute`, so they give the same rows: :class:`LocalEngine` a fork pool on this machine,
:class:`DaskEngine` a dask.distributed cluster. :func:`execute` turns any error of a run into a failed row,
so an exception from ``result`` means the engine lost the run (a worker killed, out of memory): the
campaign stops and names it rather than wait for a row that will not come.
"""

from __future__ import annotations

import math
import multiprocessing
import signal
import sys
import time
import traceback
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any, Protocol

from msr_common.dispersions import drawn_columns, drawn_dispersions
from msr_common.lifecycle import die_with_parent
from msr_common.scenario import Scenario, load_scenario
from msr_fdi_node.evaluation import (
    armed_time_s,
    commanded_impulse_ns,
    evaluate,
    max_active_norm,
    max_active_statistic,
)
from msr_fdi_node.schemes import scheme_from_scenario
from msr_orchestrator.studies.campaign.spec import RunSpec
from msr_orchestrator.studies.fast_path import Flight, fly, replay_fdi


def with_scheme(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` with ``fdi.scheme = name`` (a name the spec validated: the scenario needs no new check)."""
    return scenario.model_copy(update={"fdi": scenario.fdi.model_copy(update={"scheme": name})})


def _error(err: Exception) -> str:
    return f"{type(err).__name__}: {err}".replace("\n", " ")[:500]


def flight_cells(flight: Flight) -> dict[str, Any]:
    """A flight's outcome columns (:data:`~msr_orchestrator.studies.campaign.runner.OUTCOME_COLUMNS`): its
    capture and safety (:meth:`Flight.outcomes`) and, closed loop, the recovery's first action and its CAM."""
    capture, safety = flight.outcomes()
    recovery = flight.recovery()
    first = recovery["actions"][0] if recovery and recovery["actions"] else None
    return {
        "captured": capture["achieved"],
        "capture_time_lost_s": safety["time_lost_s"],
        "corridor_left": safety["corridor_left"],
        "corridor_excess_max_deg": safety["corridor_excess_max_deg"],
        "closest_approach_m": safety["closest_approach_m"],
        "keep_out_violated": safety["keep_out_violated"],
        "cam_triggered": safety["cam_triggered"],
        "cam_completed": bool(recovery and recovery["cam_completed"]),
        "delta_v_mps": safety["delta_v_mps"],
        "recovery_policy": flight.scenario.recovery.policy,
        "recovery_added_latency_s": flight.scenario.recovery.added_latency_s,
        "recovery_action": "" if first is None else first["action"],
        "recovery_time_s": None if first is None else first["t_s"],
        "recovery_thruster": None if first is None else first["isolated_thruster"],
    }


def _scheme_row(flight: Flight, name: str) -> dict[str, Any]:
    """The results of scheme ``name`` on ``flight``: its FdiResult and the sweep's maxima. Open loop the scheme is
    replayed on the flight; a closed-loop flight is its scheme's own (its statuses steered it)."""
    scenario, fault = flight.scenario, flight.scenario.fault
    if flight.steering is not None:
        trace = flight.steering
    else:
        trace = replay_fdi(flight, scheme_from_scenario(with_scheme(scenario, name))).trace
    return {
        **evaluate(trace, fault).as_dict(),
        "max_fault_norm": max_active_norm(trace, fault),
        "max_fault_statistic": max_active_statistic(trace, fault),
        "armed_before_onset_s": armed_time_s(trace, math.inf if fault is None else fault.onset_s),
    }


def execute(base: Path, run: RunSpec) -> list[dict[str, Any]]:
    """One run, in a worker process, one results.csv row per scheme; never raises (a failure is a row with its
    error). Open loop (no recovery) it is flown once and every scheme of ``run`` replayed on that flight (the FDI
    does not act on it); closed loop each scheme flies its own flight, steered by its diagnosis
    (:func:`~msr_orchestrator.studies.fast_path.fly_closed_loop`). Every row carries its flight's outcome
    (:func:`flight_cells`).

    ``wall_s`` of a row is its flight's wall time plus its scheme's replay, what the row would cost alone. A
    dispersed run's rows carry the errors it flew (``drawn.*``, :func:`~msr_common.dispersions.drawn_columns`).
    """
    head: dict[str, Any] = {
        "run_id": run.run_id,
        "variant": run.variant,
        "seed_set": run.seed_set,
        "seed": run.seed,
        "thruster": run.thruster,
        "fault_type": run.fault_type,
        "value": run.value,
        "onset_s": run.onset_s,
        "duration_s": run.duration_s,
    }
    t0 = time.monotonic()
    try:
        scenario = load_scenario(base, overrides=list(run.overrides), seed=run.seed)
        head.update(drawn_columns(drawn_dispersions(scenario)))
        closed_loop = scenario.recovery.policy != "none"
        shared = None if closed_loop else fly(scenario)
    except Exception as err:  # a failed run is data, not the end of the campaign
        traceback.print_exc(file=sys.stderr)
        wall = round(time.monotonic() - t0, 3)
        return [
            {**head, "scheme": name, "status": "failed", "error": _error(err), "wall_s": wall}
            for name in run.schemes or ("",)
        ]
    fly_s = time.monotonic() - t0
    rows = []
    for name in run.schemes or (scenario.fdi.scheme,):
        t1 = time.monotonic()
        row = {**head, "scheme": name, "sim_s": scenario.time.duration_s}
        try:
            flight = shared if shared is not None else fly(with_scheme(scenario, name))
            row["deficit_impulse_ns"] = commanded_impulse_ns(
                flight.command.t_s, flight.command.on_times_s, scenario.fault, scenario.thrusters.thrust_n
            )
            row.update(_scheme_row(flight, name), **flight_cells(flight), status="ok", error="")
        except Exception as err:  # one scheme failing leaves the others' rows
            row.update(status="failed", error=_error(err))
            traceback.print_exc(file=sys.stderr)
        row["wall_s"] = round((fly_s if shared is not None else 0.0) + time.monotonic() - t1, 3)
        rows.append(row)
    return rows


class Engine(Protocol):
    """What the campaign asks of an engine; a handle is whatever ``submit`` returns."""

    def submit(self, base: Path, run: RunSpec) -> Any: ...

    def done(self, handle: Any) -> bool: ...

    def result(self, handle: Any) -> list[dict[str, Any]]: ...

    def close(self) -> None: ...


def _worker_signals() -> None:
    """Workers leave Ctrl-C and a closed terminal's SIGHUP to the campaign, which stops them itself with
    SIGTERM (Pool.terminate); a forked worker would otherwise inherit the campaign's own handlers. A
    worker also dies with the campaign when that is killed outright."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent()


class LocalEngine:
    """A fork process pool on this machine (the default).

    A :class:`~concurrent.futures.ProcessPoolExecutor` rather than a ``multiprocessing.Pool``: when a worker
    dies mid-run (a signal sent to the whole process group, the OOM killer) the executor fails the runs it
    held, where a Pool waits for them forever and can deadlock in ``terminate`` on the task queue's lock the
    dead worker held.
    """

    def __init__(self, workers: int) -> None:
        self.pool = ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context("fork"), initializer=_worker_signals
        )

    def submit(self, base: Path, run: RunSpec) -> Future[list[dict[str, Any]]]:
        return self.pool.submit(execute, base, run)

    @staticmethod
    def done(handle: Future[list[dict[str, Any]]]) -> bool:
        return handle.done()

    @staticmethod
    def result(handle: Future[list[dict[str, Any]]]) -> list[dict[str, Any]]:
        return handle.result()

    def close(self) -> None:
        # an unfinished run is simply redone next time; the finished ones are on disk already. The executor
        # has no terminate: its workers (a private mapping, the same in every Python this supports) are
        # stopped here so that shutting down does not wait for the runs in flight
        for process in list(self.pool._processes.values()):
            process.terminate()
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """A dask.distributed cluster: the one at ``scheduler``, or a LocalCluster on 127.0.0.1.

    Workers must reach the same installation and the base scenario's path (a shared file system).
    """

    def __init__(self, workers: int, scheduler: str | None) -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler is None:
            self.cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
            )
            self.client = Client(self.cluster)
        else:
            self.client = Client(scheduler)

    def submit(self, base: Path, run: RunSpec) -> Any:
        return self.client.submit(execute, base, run, key=f"msr-{run.run_id}", pure=False)

    @staticmethod
    def done(handle: Any) -> bool:
        return bool(handle.done())

    @staticmethod
    def result(handle: Any) -> list[dict[str, Any]]:
        return handle.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
