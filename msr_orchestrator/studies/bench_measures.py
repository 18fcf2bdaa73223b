"""The figures ``msr-bench`` measures, each a function returning plain numbers.

Wall times are this machine's monotonic clock; the machine is shared, so these are figures to
compare within one ``msr-bench`` run, not limits a test asserts.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader

from msr_common import topics
from msr_common.scenario import load_scenario
from msr_fdi_node.schemes import scheme_from_scenario
from msr_orchestrator.bag.writer import BagWriter
from msr_orchestrator.graph.launch import GraphRun
from msr_orchestrator.studies.campaign.runner import run_campaign
from msr_orchestrator.studies.fast_path import fly, replay_fdi
from msr_orchestrator.warm_up import JOBS
from msr_ros.timing import read_timing

BARE = "msr_orchestrator.studies.bare_chain"


def graph_rtf(scenario_path: Path, overrides: list[str], bare: bool, work: Path) -> dict[str, Any]:
    """Real-time factor of the node graph (or of the bare chain on the same topology) at ``--speed max``.

    Returns sim seconds, stepping wall seconds, ``rtf`` (sim over stepping wall), total wall
    seconds (with start-up), ms per 0.1 s step, and the bag folder.
    """
    s = load_scenario(scenario_path, overrides=overrides)
    run_dir = work / ("bare" if bare else "graph")
    g = GraphRun(s, run_dir)
    if bare:
        g.modules = {n: BARE for n in topics.ALL_NODES}
        # a bare node subscribes to /clock as bytes, which the sim-time clock's typed subscription forbids
        g.extra_params = {n: {"use_sim_time": False} for n in topics.ALL_NODES}
    t0 = time.monotonic()
    prog = g.run()
    wall = time.monotonic() - t0
    stepping = prog.wall_now - prog.wall_start
    sim = prog.step * s.time.control_period_s
    return {
        "sim_s": sim,
        "stepping_wall_s": stepping,
        "rtf": sim / stepping,
        "total_wall_s": wall,
        "ms_per_step": 1e3 * stepping / max(prog.step, 1),
        "bag": str(g.folder.bag_dir),
    }


def fdi_timing(scenario_path: Path, overrides: list[str], speed: float, work: Path) -> dict[str, float]:
    """FDI per-sample time and NAV-publish to FDI-publish latency in the graph paced at ``speed``, µs."""
    s = load_scenario(scenario_path, overrides=overrides)
    nav_file, fdi_file = work / "nav_timing.txt", work / "fdi_timing.txt"
    g = GraphRun(
        s,
        work / "paced",
        speed=speed,
        extra_params={topics.NAV: {"run.timing_file": str(nav_file)}, topics.FDI: {"run.timing_file": str(fdi_file)}},
    )
    g.run()
    nav, fdi = read_timing(nav_file), read_timing(fdi_file)
    callback = np.array([d for _, d, _ in fdi.values()]) / 1e3
    core = np.array([c for _, _, c in fdi.values()]) / 1e3
    latency = np.array([w - nav[t][0] for t, (w, _, _) in fdi.items() if t in nav]) / 1e3
    return {
        "samples": float(len(callback)),
        "callback_p50_us": float(np.percentile(callback, 50)),
        "callback_p99_us": float(np.percentile(callback, 99)),
        "core_p50_us": float(np.percentile(core, 50)),
        "core_p99_us": float(np.percentile(core, 99)),
        "latency_p50_us": float(np.percentile(latency, 50)),
        "latency_p99_us": float(np.percentile(latency, 99)),
        "speed": speed,
        "sim_s": s.time.duration_s,
    }


def fast_path_rtf(scenario_path: Path, overrides: list[str]) -> dict[str, float]:
    """Real-time factor of the in-process fast path (flight + FDI) on one core."""
    s = load_scenario(scenario_path, overrides=overrides)
    fdi = scheme_from_scenario(s)  # the design is made once per campaign (cached), so it is not timed
    t0 = time.perf_counter()
    flight = fly(s)
    t1 = time.perf_counter()
    replay_fdi(flight, fdi)
    t2 = time.perf_counter()
    return {
        "sim_s": s.time.duration_s,
        "wall_s": t2 - t0,
        "rtf": s.time.duration_s / (t2 - t0),
        "fly_ms_per_step": 1e3 * (t1 - t0) / s.n_steps,
        "fdi_ms_per_step": 1e3 * (t2 - t1) / (s.n_steps + 1),
    }


def campaign_throughput(
    scenario_path: Path, workers: int, runs: int, duration_s: float, work: Path
) -> dict[str, float]:
    """Runs per minute of ``msr-campaign`` (local engine) on about ``runs`` stuck-open runs of ``duration_s``.

    The runs are thrusters 1..8 (fewer when ``runs`` < 8) x as many seeds as it takes: ``runs`` rounded up to
    a whole number of seeds, the count returned. The campaign's own start and end (checking every run, the
    aggregates and the figure) are in the time, as a user sees them.
    """
    thrusters = min(runs, 8)
    seeds = -(-runs // thrusters)
    spec = {
        "base": str(scenario_path.resolve()),
        "faults": {
            "thrusters": list(range(1, thrusters + 1)),
            "kinds": [{"type": "stuck_open"}],
            "onsets_s": [0.5 * duration_s],
            "duration_s": 0.25 * duration_s,
            "seeds": {"first": 1, "count": seeds},
        },
        "overrides": [f"time.duration_s={duration_s}"],
    }
    spec_path = work / f"spec-{workers}.yaml"
    spec_path.write_text(yaml.safe_dump(spec))
    t0 = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = run_campaign(spec_path, work / f"campaign-{workers}", workers)
    wall = time.monotonic() - t0
    if code != 0:
        raise RuntimeError(f"benchmark campaign with {workers} workers exited {code}")
    runs = thrusters * seeds
    return {"workers": workers, "runs": runs, "wall_s": wall, "runs_per_min": 60.0 * runs / wall}


_TIMED_WARM_UP = (
    "import sys, time; t0 = time.perf_counter(); from msr_orchestrator.warm_up import warm_up; "
    "t1 = time.perf_counter(); first = warm_up(jobs=int(sys.argv[1])); again = warm_up(jobs=1); "
    "print(t1 - t0, first, again)"
)


def compilation(work: Path) -> dict[str, float]:
    """What compiling the cores costs: a fresh process running :func:`msr_orchestrator.warm_up.warm_up` twice,
    first with an empty numba cache (as on a fresh clone, and as ``make`` runs it: its two processes at once),
    then another with the cache the first one wrote (as every later process: a node, a test, a campaign
    worker on another machine: one process).

    In each process the first call minus the second (the same short flight in one process, every core then in
    memory) is the cost of compiling, or of loading the cached machine code, s; ``import_s`` is the imports
    before it.
    """
    env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "numba-cache")}
    out: dict[str, float] = {}
    for name, jobs in (("compile_s", JOBS), ("load_s", 1)):
        done = subprocess.run(
            [sys.executable, "-c", _TIMED_WARM_UP, str(jobs)], env=env, capture_output=True, text=True, check=True
        )
        imports, first, again = (float(x) for x in done.stdout.split())
        out[name] = first - again
        out["import_s"] = imports
        out["warm_flight_s"] = again
    return out


def rewrite_bag(src_mcap: Path, dst_folder: Path, compression: str) -> Path:
    """Write the messages of ``src_mcap`` into a new bag folder with ``compression``; returns its MCAP path."""
    out = BagWriter(dst_folder, compression=compression)
    with src_mcap.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic not in out.counts():
                assert schema is not None
                qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
                out.add_topic(
                    channel.topic, schema.name, schema.data.decode(), qos, channel.metadata["topic_type_hash"]
                )
            out.write(channel.topic, message.data, message.log_time, message.publish_time)
    out.close()
    return out.mcap_path


def recording_figures(bag_folder: Path, sim_s: float, stepping_wall_s: float) -> dict[str, Any]:
    """Bytes per sim second, messages per wall second, and the bag size without and with zstd chunks."""
    mcap_path = next(bag_folder.glob("*.mcap"))
    with mcap_path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    messages = summary.statistics.message_count
    plain = mcap_path.stat().st_size
    zstd = rewrite_bag(mcap_path, bag_folder.parent / "bag-zstd", "zstd").stat().st_size
    return {
        "messages": messages,
        "bytes": plain,
        "bytes_per_sim_s": plain / sim_s,
        "messages_per_wall_s": messages / stepping_wall_s,
        "zstd_bytes": zstd,
        "zstd_ratio": plain / zstd,
    }
