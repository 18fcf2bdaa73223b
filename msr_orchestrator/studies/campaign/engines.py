"""Where a campaign's runs execute: one run (:func:`execute`) and the engines that run many in parallel.

Both engines take the same calls (``submit``, ``done``, ``result``, ``close``) and run the same
:func:`execute`, so they give the same rows: :class:`LocalEngine` a fork pool on this machine,
:class:`DaskEngine` a dask.distributed cluster.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
import time
import traceback
from multiprocessing.pool import AsyncResult
from pathlib import Path
from typing import Any, Protocol

from msr_common.lifecycle import die_with_parent
from msr_common.scenario import load_scenario
from msr_fdi_node.evaluation import max_active_norm
from msr_orchestrator.studies.campaign.spec import RunSpec
from msr_orchestrator.studies.fast_path import run_inprocess


def execute(base: Path, run: RunSpec) -> dict[str, Any]:
    """One run, in a worker process: its results.csv row; never raises (a failure is a row with its error)."""
    row: dict[str, Any] = {
        "run_id": run.run_id,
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
        fdi_run = run_inprocess(scenario)
        row.update(fdi_run.fdi_result().as_dict(), status="ok", error="", sim_s=scenario.time.duration_s)
        if scenario.fault is not None:
            row["max_fault_norm"] = max_active_norm(fdi_run.trace, scenario.fault)
    except Exception as err:  # a failed run is data, not the end of the campaign
        row.update(status="failed", error=f"{type(err).__name__}: {err}".replace("\n", " ")[:500])
        traceback.print_exc(file=sys.stderr)
    row["wall_s"] = round(time.monotonic() - t0, 3)
    return row


class Engine(Protocol):
    """What the campaign asks of an engine; a handle is whatever ``submit`` returns."""

    def submit(self, base: Path, run: RunSpec) -> Any: ...

    def done(self, handle: Any) -> bool: ...

    def result(self, handle: Any) -> dict[str, Any]: ...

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
    """A fork pool on this machine (the default)."""

    def __init__(self, workers: int) -> None:
        self.pool = multiprocessing.get_context("fork").Pool(workers, initializer=_worker_signals)

    def submit(self, base: Path, run: RunSpec) -> AsyncResult[dict[str, Any]]:
        return self.pool.apply_async(execute, (base, run))

    @staticmethod
    def done(handle: AsyncResult[dict[str, Any]]) -> bool:
        return handle.ready()

    @staticmethod
    def result(handle: AsyncResult[dict[str, Any]]) -> dict[str, Any]:
        return handle.get()

    def close(self) -> None:
        # an unfinished run is simply redone next time; the finished ones are on disk already
        self.pool.terminate()
        self.pool.join()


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
    def result(handle: Any) -> dict[str, Any]:
        return handle.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
