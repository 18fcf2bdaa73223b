"""A user's FDI scheme, defined here, runs through the fast path, the node graph and a campaign unchanged.

:class:`UnexplainedForce` is the user's scheme: it knows nothing of the project but
:class:`~msr_fdi_node.schemes.SchemeInputs`, the :class:`~msr_fdi_node.scheme.FdiScheme` calls and the
:class:`~msr_fdi_node.gate.SampleGate`, and is named ``fdi.scheme=test_fdi_user_scheme:UnexplainedForce``
as a user would name a module of theirs, found on ``PYTHONPATH`` (the graph run) or in the working
directory (the campaign). So this file is also imported by the FDI node processes: at module level it
only defines things.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections import deque
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from msr_common import wire
from msr_common.samples import DETECTED_BY_SEQUENTIAL, CommandSample, FdiSample, NavSample
from msr_common.scenario import Scenario, ScenarioError, load_scenario
from msr_fdi_node.gate import Admitted, SampleGate
from msr_fdi_node.schemes import SchemeInputs
from msr_fdi_node.validity import Validity

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[1] / "scenarios" / "stuck_open.yaml"
SHORT = ("time.duration_s=120", "fault.onset_s=40")
"""Thruster 1 stuck open at 40 s for 60 s, in a 120 s flight."""
STUCK_OPEN = 1
"""``FaultTruth.TYPE_STUCK_OPEN``."""


class UnexplainedForce:
    """Detects the force the commands do not explain, and names the thruster that would push it.

    The chaser's track, ``y = -y_m`` (eq. 31), less the double integral of the commanded thrust
    acceleration, moves at constant velocity while every thruster delivers what it is told (the
    orbital and environmental accelerations are below 1e-4 m/s² here). A parabola fitted by least
    squares to the last :attr:`WINDOW` samples of it gives the unexplained acceleration; times the
    mass over one thruster's thrust, it is the unexplained force in thrusts of one thruster, whose norm
    is the statistic. A stuck-open thruster adds up to one thrust along its direction.

    Parameters
    ----------
    inputs : SchemeInputs
        Reads the period Ts, the mass, the thrust and the thruster directions (body frame).
    """

    WINDOW = 30
    """Samples of the fit (3 s): the LIDAR noise (1.2 mm rms) leaves 0.2 thrust of scatter."""
    THRESHOLD = 0.5
    """Statistic that declares, thrusts of one thruster (dimensionless)."""
    CONFIRMATION = 10
    """The same best thruster this many samples in a row isolates it."""

    def __init__(self, inputs: SchemeInputs) -> None:
        model = inputs.model
        self.ts = model.ts_s
        self.mass_kg, self.thrust_n = model.mass_kg, model.thrust_n
        self.directions = np.array(model.directions_body)  # (n_thr, 3)
        tau = (np.arange(self.WINDOW) - (self.WINDOW - 1)) * self.ts  # s, 0 at the newest sample
        basis = np.stack([np.ones_like(tau), tau, tau * tau], axis=1)
        self.acceleration_weights = 2.0 * np.linalg.pinv(basis)[2]  # (WINDOW,): samples -> d²/dt² of the fit
        self.gate = SampleGate(self.ts, len(self.directions))
        self.reset()

    @property
    def threshold(self) -> float:
        """:attr:`THRESHOLD`, thrusts of one thruster."""
        return self.THRESHOLD

    def describe(self) -> list[str]:
        """What the FDI node logs at start-up."""
        return [f"unexplained force: {self.WINDOW}-sample parabola, declares at {self.THRESHOLD} thrust"]

    def reset(self) -> None:
        """Forget every sample seen."""
        self.gate.reset()
        self.track: deque[np.ndarray] = deque(maxlen=self.WINDOW)  # (3,) m, LVLH
        self.rates: deque[np.ndarray] = deque(maxlen=self.WINDOW)  # (n_thr,) commanded open rates
        self.commanded_position = np.zeros(3)  # m, the double integral of the commanded acceleration
        self.commanded_velocity = np.zeros(3)  # m/s
        self.excess = np.zeros(len(self.directions))
        self.detection_time_s = self.isolation_time_s = math.nan
        self.magnitude = self.onset_s = math.nan
        self.candidate = self.in_a_row = self.isolated = 0

    def _status(self, t: float, force: np.ndarray, statistic: float, validity: int) -> FdiSample:
        return FdiSample(
            t_s=t,
            residual=force,
            residual_norm=statistic,
            threshold=self.THRESHOLD,
            detected=not math.isnan(self.detection_time_s),
            sigma=(0, 0, 0),
            isolated_thruster=self.isolated,
            confirmed=self.isolated != 0,
            correlations=self.excess.copy(),
            validity=validity,
            candidate=self.candidate,
            armed=len(self.track) == self.WINDOW,
            detection_time_s=self.detection_time_s,
            isolation_time_s=self.isolation_time_s,
            statistic=statistic,
            statistic_threshold=self.THRESHOLD,
            detected_by=0 if math.isnan(self.detection_time_s) else DETECTED_BY_SEQUENTIAL,
            fault_kind=STUCK_OPEN if self.isolated else 0,
            magnitude=self.magnitude,
            onset_estimate_s=self.onset_s,
            excess_scores=self.excess.copy(),
        )

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """The status of ``nav``, with the command stamped at its measurement instant."""
        nan3 = np.full(3, math.nan)
        sample = self.gate.admit(nav, command)
        if not isinstance(sample, Admitted):
            return self._status(sample.t_s, nan3, math.nan, int(sample.validity))
        validity = Validity.VALID
        if not math.isnan(sample.previous_t_s) and sample.t_s - sample.previous_t_s > 1.5 * self.ts:
            validity = Validity.MISSING_PREVIOUS
            self.track.clear()  # the fit needs equally spaced samples
            self.rates.clear()
        self.track.append(-sample.lidar_position_m - self.commanded_position)
        self.rates.append(sample.open_rates.copy())
        force_body = self.directions.T @ sample.open_rates  # thrusts
        acceleration = (self.thrust_n / self.mass_kg) * (sample.body_to_lvlh @ force_body)  # m/s², LVLH
        self.commanded_position += self.commanded_velocity * self.ts + 0.5 * acceleration * self.ts**2
        self.commanded_velocity += acceleration * self.ts
        if len(self.track) < self.WINDOW:
            return self._status(sample.t_s, nan3, math.nan, int(validity))
        force = (self.mass_kg / self.thrust_n) * (self.acceleration_weights @ np.array(self.track))  # LVLH
        statistic = float(np.linalg.norm(force))
        self.excess = self.directions @ (sample.body_to_lvlh.T @ force)
        if math.isnan(self.detection_time_s) and statistic >= self.THRESHOLD:
            self.detection_time_s = sample.t_s
            self.onset_s = sample.t_s - 0.5 * self.WINDOW * self.ts  # a step reaches half its size mid-window
        if not math.isnan(self.detection_time_s) and self.isolated == 0:
            best = int(np.argmax(self.excess)) + 1
            self.in_a_row = self.in_a_row + 1 if best == self.candidate else 1
            self.candidate = best
            if self.in_a_row >= self.CONFIRMATION:
                self.isolated, self.isolation_time_s = best, sample.t_s
                # c of eq. (30): what it was told, plus what it delivered beyond that
                self.magnitude = float(self.excess[best - 1] + np.mean([r[best - 1] for r in self.rates]))
        return self._status(sample.t_s, force, statistic, int(validity))


# ------------------------------------------------------------------------------------------ helpers


def _scenario(name: str) -> Scenario:
    return load_scenario(SCENARIO, overrides=[*SHORT, f"fdi.scheme={name}:UnexplainedForce"])


def _command(tool: str, *args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run the project's console script ``tool`` as a user would, this file's folder on ``PYTHONPATH``
    unless ``cwd`` is given (then it is found in the working directory instead)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if cwd is None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH")) if p)
    script = Path(sys.executable).with_name(tool)
    return subprocess.run(
        [str(script), *args], capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd or HERE.parents[1]
    )


def _bits(status: FdiSample) -> tuple[bytes, ...]:
    """Every field of a status as exact bits (NaN included)."""
    return tuple(np.asarray(getattr(status, f.name)).tobytes() for f in fields(FdiSample))


@pytest.fixture(scope="module")
def fast() -> Any:
    from msr_orchestrator.studies.fast_path import run_inprocess

    return run_inprocess(_scenario(__name__))


# ------------------------------------------------------------------------------------------ tests


def test_the_user_scheme_detects_isolates_and_sizes_a_stuck_open_thruster_on_the_fast_path(fast: Any) -> None:
    from msr_fdi_node.schemes import scheme_from_scenario

    assert type(scheme_from_scenario(fast.flight.scenario)).__name__ == "UnexplainedForce"
    tr = fast.trace
    result = fast.fdi_result()
    assert (result.detection_time_s, result.isolation_time_s, result.isolated_thruster) == (1.7, 2.6, 1)
    assert result.correct and not result.false_alarm
    before = tr.t_s < 40.0
    assert np.isnan(tr.statistic[:30]).all() and not tr.armed[:30].any()  # the first fit needs 3 s
    assert 0.15 < np.nanmax(tr.statistic[before]) < 0.25  # LIDAR noise and unmodelled pulses: half the threshold
    assert 1.05 < np.nanmax(tr.statistic[~before]) < 1.2  # one full thrust, and the noise
    k = int(np.argmax(tr.detected))
    assert tr.t_s[k] == 41.7 and tr.statistic[k] >= 0.5 > tr.statistic[k - 1]
    assert (tr.statistic_threshold == 0.5).all() and tr.detected_by[k] == DETECTED_BY_SEQUENTIAL
    assert (tr.detected_by[:k] == 0).all() and tr.onset_estimate_s[k] == pytest.approx(40.1)
    i = int(np.argmax(tr.isolated_thruster != 0))
    assert tr.t_s[i] == 42.6 and tr.fault_kind[i] == STUCK_OPEN and (tr.fault_kind[:i] == 0).all()
    assert tr.magnitude[i] == pytest.approx(0.966, abs=0.01) and np.isnan(tr.magnitude[:i]).all()
    # thruster 1's excess is the largest; thruster 5 pushes the other way (its direction is -d_1)
    assert np.argmax(tr.excess_scores[i]) == 0 and tr.excess_scores[i, 4] == pytest.approx(-tr.excess_scores[i, 0])
    assert not tr.deficit_scores.any()


def test_the_paper_specific_arguments_of_the_fast_path_still_run_the_papers_scheme() -> None:
    from msr_orchestrator.studies.fast_path import run_inprocess

    paper = run_inprocess(_scenario(__name__), threshold_m=0.0135).trace
    assert np.isnan(paper.statistic).all() and set(paper.detected_by) == {0, 1} and paper.threshold[-1] == 0.0135


@pytest.mark.graph
def test_the_graph_runs_the_user_scheme_and_gives_the_fast_paths_statuses_bit_for_bit(
    fast: Any, tmp_path: Path
) -> None:
    from rosbags.highlevel import AnyReader

    from msr_common import topics
    from msr_ros.convert import status_to_msg

    run_dir = tmp_path / "run"
    sets = [a for s in (*SHORT, f"fdi.scheme={Path(__file__).stem}:UnexplainedForce") for a in ("--set", s)]
    res = _command("msr-run", str(SCENARIO), "--out", str(run_dir), "--json", *sets)
    assert res.returncode == 0, res.stderr
    with AnyReader([run_dir / "bag"]) as reader:
        graph = [
            wire.fdi_sample(reader.deserialize(raw, c.msgtype))  # rosbags' messages, decoded by field name
            for c, _, raw in reader.messages()
            if c.topic == topics.FDI_STATUS
        ]
    mine = [wire.fdi_sample(status_to_msg(s, 0)) for s in fast.statuses]
    assert len(graph) == len(mine) == 1201
    assert [k for k, (a, b) in enumerate(zip(mine, graph, strict=True)) if _bits(a) != _bits(b)] == []
    assert json.loads(res.stdout)["fdi"] == fast.fdi_result().as_dict()
    log = (run_dir / "logs" / f"{topics.FDI}.log").read_text()
    assert "fdi.scheme = test_fdi_user_scheme:UnexplainedForce (UnexplainedForce)" in log
    assert "unexplained force: 30-sample parabola, declares at 0.5 thrust" in log
    assert "threshold J_T" not in log  # the paper's design report is the paper scheme's alone
    rerun = _command(
        "msr-replay", str(run_dir / "bag"), "--rerun-fdi", "--param", "fdi.scheme=no_such_module:Scheme", timeout=60
    )
    assert rerun.returncode == 2 and "fdi.scheme='no_such_module:Scheme'" in rerun.stderr, rerun.stderr


def test_a_campaign_runs_the_user_scheme_found_in_the_working_directory(tmp_path: Path) -> None:
    import csv

    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"base: {SCENARIO}\n"
        f"overrides: [time.duration_s=80, 'fdi.scheme={Path(__file__).stem}:UnexplainedForce']\n"
        "faults:\n"
        "  thrusters: [1, 5]\n"
        "  kinds: [{type: stuck_open}]\n"
        "  onsets_s: [50.0]\n"
        "  duration_s: 20.0\n"
        "  seeds: {first: 1, count: 1}\n"
    )
    out = tmp_path / "out"
    res = _command("msr-campaign", str(spec), "--out", str(out), "--workers", "2", cwd=HERE)
    assert res.returncode == 0, res.stderr
    with (out / "results.csv").open(newline="") as f:
        rows = {r["run_id"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"stuck_open-t1-on50-s1", "stuck_open-t5-on50-s1"}
    for thruster, detection, isolation in ((1, 1.7, 2.6), (5, 1.5, 2.4)):
        row = rows[f"stuck_open-t{thruster}-on50-s1"]
        assert row["status"] == "ok", row["error"]
        assert (row["isolated_thruster"], row["correct"], row["threshold"]) == (str(thruster), "True", "0.5")
        assert (float(row["detection_time_s"]), float(row["isolation_time_s"])) == (detection, isolation)


@pytest.mark.parametrize(
    ("scheme", "why"),
    [
        ("no_such_module:Scheme", "module 'no_such_module' cannot be imported"),
        (f"{__name__}:NoSuchClass", "has no class 'NoSuchClass'"),
        ("collections:OrderedDict", "lacks step, reset, threshold"),
    ],
)
def test_a_scheme_that_cannot_be_built_is_named_with_why(scheme: str, why: str) -> None:
    from msr_orchestrator.graph.run import check_fdi_scheme

    with pytest.raises(ValueError, match="^" + re.escape(f"fdi.scheme={scheme!r}: ")) as err:
        check_fdi_scheme(scheme)
    assert why in str(err.value)


def test_a_malformed_scheme_name_is_refused_by_the_scenario() -> None:
    with pytest.raises(ScenarioError, match=r"fdi\.scheme: String should match pattern .* \(given 'not a scheme'\)"):
        load_scenario(SCENARIO, overrides=["fdi.scheme=not a scheme"])


def test_msr_run_refuses_a_bad_scheme_before_anything_starts(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    res = _command("msr-run", str(SCENARIO), "--out", str(run_dir), "--set", "fdi.scheme=no_such_module:Scheme")
    assert res.returncode == 2, res.stderr
    assert "invalid scenario: fdi.scheme='no_such_module:Scheme': module 'no_such_module' cannot be" in res.stderr
    assert not run_dir.exists()
