"""The signature-matched GLR scheme: its statistics on its own linear model, and on short real flights.

The linear plant below is the GLR's model (CW, the world's exact pulse model, uniform LIDAR noise), so
the first tests check the test's mathematics: white innovations of the stated size, a fault-free
statistic far below the threshold, unbiased magnitudes, the right hypothesis among 16, and an unknown
initial velocity that raises no alarm. The flight tests check it on the project's physics (J2, drag,
attitude, closed-loop GNC) with the fault kinds the paper's threshold test cannot see.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from msr_common import cw
from msr_common.samples import DETECTED_BY_SEQUENTIAL, CommandSample, FdiSample, NavSample
from msr_common.scenario import FaultType, load_scenario
from msr_common.wire import FAULT_TYPE_CODES, to_ns
from msr_dynamics_node.pulses import PulseTrain, command_arrays
from msr_dynamics_node.thrusters import ThrusterFault
from msr_fdi_node.glr import GlrScheme, _book_pulses, _delivered, _periods, _rows_needed
from msr_fdi_node.schemes import scheme_from_scenario, scheme_inputs
from msr_fdi_node.validity import Validity
from msr_orchestrator.studies.fast_path import fly, replay_fdi

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
TS = 0.1


@pytest.fixture(scope="module")
def inputs():
    return scheme_inputs(load_scenario(SCENARIOS / "fault_free.yaml"))


def _plant(inputs, n, seed, fault=None, v0=(0.0, 0.0, 0.0), duty=0.005, gap=None):
    """NAV samples and commands of the GLR's own model: CW, exact pulses (with ``fault``), LIDAR ± a.

    Each thruster fires a 15-25 ms pulse in a period with probability ``duty / 0.2`` (mean open fraction
    ``duty``: 0.5 %, as the GNC's in the last metres).
    """
    rng = np.random.default_rng(seed)
    model = inputs.model
    phi, gamma = cw.cw_discrete(model.mean_motion_radps, TS)
    accel = model.thrust_n / model.mass_kg * np.array(model.directions_body).T
    x = np.array([-10.0, 0.0, 0.0, *v0])
    a = inputs.lidar_noise_m
    navs, commands = [], []
    for k in range(n):
        t = round(k * TS, 9)
        on = np.where(rng.random(8) < duty / 0.2, rng.uniform(0.015, 0.025, 8), 0.0)
        commands.append(CommandSample(t, on / TS, on, 0.1, np.full(8, 0.005), np.zeros(3), np.zeros(3)))
        y_m = -(x[:3] + rng.uniform(-a, a, 3))
        if gap is None or not gap[0] <= k < gap[1]:
            navs.append(NavSample(t, t, y_m, IDENTITY, IDENTITY))
        recent = commands[-4:]
        train = PulseTrain(
            np.array([[c.t_s + c.delay_s] * 8 for c in recent]),
            np.array([c.on_times_s for c in recent]),
            np.array([c.rise_times_s for c in recent]),
        )
        u = train.integrals_on_grid(np.array([t, t + TS]), fault)[0] / TS
        x = phi @ x + gamma @ (accel @ u)
    by_t = {c.t_s: c for c in commands}
    return [(nav, by_t[nav.measurement_t_s]) for nav in navs]


def _run(scheme, samples):
    return [scheme.step(nav, cmd) for nav, cmd in samples]


def test_fault_free_innovations_are_white_with_the_lidar_sigma_and_the_statistic_stays_low(inputs):
    statuses = _run(GlrScheme(inputs), _plant(inputs, 3000, seed=1))
    r = np.array([s.residual for s in statuses[300:]])
    sigma = inputs.lidar_noise_m / math.sqrt(3.0)
    assert np.allclose(r.std(axis=0), sigma, rtol=0.04)  # 2700 samples: the std's own spread is 1.4 %
    lag1 = [np.corrcoef(r[1:, j], r[:-1, j])[0, 1] for j in range(3)]
    assert np.all(np.abs(lag1) < 0.06)  # white: 3 sigma of a lag-1 correlation over 2700 samples
    stat = np.array([s.statistic for s in statuses])
    armed = np.array([s.armed for s in statuses])
    assert np.all(np.isnan(stat[~armed])) and armed.sum() > 2600
    assert 3.0 < np.max(stat[armed]) < 0.75 * inputs.settings.glr.threshold
    assert not any(s.detected for s in statuses)


def test_an_unknown_initial_velocity_raises_no_alarm(inputs):
    """The filter starts from the first position and a diffuse velocity prior: 3 cm/s is estimated, not assumed."""
    statuses = _run(GlrScheme(inputs), _plant(inputs, 1200, seed=2, v0=(0.03, -0.02, 0.01)))
    assert not any(s.detected for s in statuses)
    assert np.nanmax([s.statistic for s in statuses]) < 0.75 * inputs.settings.glr.threshold


@pytest.mark.parametrize(
    ("thruster", "kind", "value", "family"),
    [
        (3, FaultType.LOSS_OF_EFFICIENCY, 0.5, "deficit"),
        (1, FaultType.STUCK_CLOSED, None, "deficit"),
        (5, FaultType.STUCK_AT, 0.05, "excess"),
        (2, FaultType.STUCK_OPEN, None, "excess"),
    ],
)
def test_each_fault_kind_is_isolated_with_its_kind_magnitude_and_onset(inputs, thruster, kind, value, family):
    """Thruster 1 closed and thruster 5 at c = 0.05 (1.1 N) push along the same line (d5 = -d1); each is named."""
    onset = 60.0
    fault = ThrusterFault(thruster, kind, onset, 1e9, value)
    samples = _plant(inputs, 1800, seed=3, fault=fault)
    statuses = _run(GlrScheme(inputs), samples)
    # a deficit shows from the thruster's first pulse after the onset (nothing is missing before it)
    fired = [c.t_s for _, c in samples if c.t_s >= onset and c.on_times_s[thruster - 1] > 0]
    shows = onset if family == "excess" else fired[0] + 0.1
    before = [s for s in statuses if s.t_s < onset]
    assert not any(s.detected for s in before)
    last = statuses[-1]
    assert last.detected and last.detected_by == DETECTED_BY_SEQUENTIAL
    assert shows <= last.detection_time_s <= shows + 20.0
    assert last.isolated_thruster == thruster
    assert last.fault_kind == FAULT_TYPE_CODES[kind]
    truth = 1.0 if value is None else value
    assert abs(last.magnitude - truth) < (0.02 if family == "excess" else 0.1)
    assert onset - 1.0 <= last.onset_estimate_s <= shows + 1.0
    scores = last.excess_scores if family == "excess" else last.deficit_scores
    assert int(np.argmax(scores)) + 1 == thruster


def test_the_kind_waits_until_every_onset_not_ruled_out_agrees_on_the_magnitude(inputs):
    """Hypothesis 11 (thruster 4, loss of efficiency) with its best onset on track 0 at ψ̂ = 0.18 and S = 900
    (standard error 0.033): a second onset 4 nats less likely at ψ̂ = 0.55 keeps the kind unstated; once it is
    ruled out (more than 5 nats behind), or agrees within 0.1, the kind is stated with the best onset's ψ̂."""
    glr = GlrScheme(inputs)
    glr._empty[:2] = False
    glr.track_onset[:2] = [890.0, 897.5]
    glr.track_S[11, :2] = 900.0
    llr, nu = np.zeros_like(glr.track_S), np.zeros_like(glr.track_S)
    llr[11, :2], nu[11, :2] = [30.0, 26.0], [0.18, 0.55]
    assert glr._estimate(11, 0, llr, nu) == (0, 0.18, 890.0)
    llr[11, 1] = 24.9
    assert glr._estimate(11, 0, llr, nu) == (FAULT_TYPE_CODES[FaultType.LOSS_OF_EFFICIENCY], 0.18, 890.0)
    llr[11, 1], nu[11, 1] = 26.0, 0.27
    assert glr._estimate(11, 0, llr, nu)[0] == FAULT_TYPE_CODES[FaultType.LOSS_OF_EFFICIENCY]
    glr.track_S[11, 0] = 100.0  # standard error 0.1: not settled whatever the onsets say
    assert glr._estimate(11, 0, llr, nu)[0] == 0


def test_a_gap_restarts_the_filter_and_keeps_the_declaration(inputs):
    fault = ThrusterFault(2, FaultType.STUCK_OPEN, 40.0, 1e9)
    statuses = _run(GlrScheme(inputs), _plant(inputs, 1000, seed=4, fault=fault, gap=(600, 620)))
    after = next(i for i, s in enumerate(statuses) if s.t_s >= 62.0)
    assert statuses[after].validity == Validity.MISSING_PREVIOUS
    assert statuses[after - 1].detected and statuses[after].detected
    assert not statuses[after].armed and math.isnan(statuses[after].statistic)
    assert statuses[after].isolated_thruster == statuses[after - 1].isolated_thruster == 2


def test_rejected_samples_change_nothing_and_report_no_statistic(inputs):
    samples = _plant(inputs, 600, seed=5)
    scheme, reference = GlrScheme(inputs), GlrScheme(inputs)
    _run(scheme, samples[:390])
    _run(reference, samples[:390])
    bad = replace(samples[390][0], lidar_position_m=np.array([np.nan, 0.0, 0.0]))
    rejected = [scheme.step(bad, samples[390][1]), scheme.step(*samples[389])]
    assert [s.validity for s in rejected] == [Validity.REJECTED_NONFINITE, Validity.REJECTED_DUPLICATE]
    assert all(math.isnan(s.statistic) for s in rejected)
    after, expected = _run(scheme, samples[390:]), _run(reference, samples[390:])
    np.testing.assert_array_equal([s.statistic for s in after], [s.statistic for s in expected])
    assert np.isfinite(after[-1].statistic)


def test_pulses_reaching_many_periods_ahead_are_booked_exactly(inputs):
    """The filter's input is the pulse model's mean open fraction of every period, however far ahead a command's
    pulses reach: delays of 1-3 s book up to 33 periods ahead, past the bookings' first rows, which grow."""
    rng = np.random.default_rng(6)
    glr = GlrScheme(inputs)
    rows = glr._keys.size
    commands = []
    for k in range(40):
        on = np.where(rng.random(8) < 0.5, rng.uniform(0.015, 0.1, 8), 0.0)
        t, delay = round(k * TS, 9), rng.uniform(1.0, 3.0)
        commands.append(CommandSample(t, on / TS, on, delay, np.full(8, 0.005), np.zeros(3), np.zeros(3)))
        _book(glr, commands[-1])
    assert glr._keys.size > rows
    starts = np.round(np.arange(80) * TS, 9)
    delivered = [_delivered(glr._keys, glr._booked, to_ns(t), TS) for t in starts]
    expected = PulseTrain.from_commands(commands).mean_fractions_on_grid(np.append(starts, 8.0))
    np.testing.assert_allclose(delivered, expected, rtol=1e-12, atol=1e-12)  # the train sums 40 commands first
    assert np.sum(expected > 0) > 200


def _book(glr, command):
    """Book ``command``'s pulses as :func:`~msr_fdi_node.glr.glr_step` does, growing the bookings when needed."""
    on, rise, delay = command_arrays(command)
    periods = _periods(glr.ts, delay, on, rise)
    if needed := _rows_needed(glr._keys, False, periods):
        glr._grow(needed)
    _book_pulses(
        glr._keys, glr._booked, periods, to_ns(command.t_s), to_ns(glr.ts), command.t_s, glr.ts, delay, on, rise
    )


def test_statuses_are_the_records_fdi_sample_builds(inputs):
    """The scheme builds its statuses without FdiSample's __init__ (its cost): they must be what it would build."""
    samples = _plant(inputs, 400, seed=7, fault=ThrusterFault(2, FaultType.STUCK_OPEN, 32.0, 1e9))
    statuses = _run(GlrScheme(inputs), [(samples[0][0], None), *samples])
    assert statuses[0].validity == Validity.NO_COMMAND and statuses[-1].fault_kind
    names = [f.name for f in fields(FdiSample)]
    for status in statuses:
        assert list(vars(status)) == names
        assert status == FdiSample(**vars(status))
        assert all(type(v) is type(getattr(FdiSample(**vars(status)), k)) for k, v in vars(status).items())


FLIGHT_FAULTS = [
    ("loss_of_efficiency", 8, 0.5),  # the thruster fired least: 0.21 % of the time
    ("stuck_closed", 3, None),
    ("stuck_at", 6, 0.5),
]


@pytest.mark.parametrize(("kind", "thruster", "value"), FLIGHT_FAULTS)
def test_real_flights_see_the_faults_the_threshold_test_misses(kind, thruster, value):
    """150 s of the reference approach (J2, drag, SRP, attitude, closed-loop GNC), fault at 60 s, seed 101
    (a validation seed: the GLR threshold was chosen on seeds 1-20)."""
    overrides = [
        "time.duration_s=150",
        f"fault.thruster={thruster}",
        f"fault.type={kind}",
        f"fault.value={'null' if value is None else value}",
        "fault.onset_s=60",
        "fault.duration_s=90",
    ]
    scenario = load_scenario(SCENARIOS / "stuck_closed.yaml", overrides=overrides, seed=101)
    flight = fly(scenario)
    glr = replay_fdi(flight, scheme_from_scenario(scenario.model_copy(update={"fdi": _scheme(scenario, "glr")})))
    paper = replay_fdi(flight, scheme_from_scenario(scenario.model_copy(update={"fdi": _scheme(scenario, "paper")})))
    last = glr.statuses[-1]
    assert last.detected and 60.0 <= last.detection_time_s <= 80.0
    assert last.isolated_thruster == thruster
    assert last.fault_kind == FAULT_TYPE_CODES[FaultType(kind)]
    assert abs(last.magnitude - (1.0 if value is None else value)) < 0.15
    # and the magnitude was already right when the kind was first stated
    first = next(s for s in glr.statuses if s.fault_kind)
    assert first.fault_kind == last.fault_kind and abs(first.magnitude - (1.0 if value is None else value)) < 0.15
    paper_time = paper.statuses[-1].detection_time_s if paper.statuses[-1].detected else math.inf
    if kind != "stuck_at":  # a deficit is far below J_T: the threshold test is late or never declares
        assert paper_time > last.detection_time_s + 5.0


def _scheme(scenario, name):
    return scenario.fdi.model_copy(update={"scheme": name})
