"""Dispersions: draws reproducible per seed and inside their bounds, flown by the world and the NAV sensor only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from msr_common.dispersions import SHAPES, draw, draw_errors, drawn_columns, drawn_dispersions, with_drawn
from msr_common.random_streams import stream
from msr_common.scenario import Dispersion, ScenarioError, load_scenario, scenario_from_mapping, scenario_to_mapping
from msr_dynamics_node.thrusters import ThrusterGeometry
from msr_dynamics_node.world import World
from msr_fdi_node.schemes import scheme_inputs
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "stuck_open.yaml"
A_ONLY = ["thrusters.branch_b=null"]
"""The reference chaser without its branch B (stuck_open.yaml carries one): the draws are branch A's."""
DISPERSED = [*A_ONLY, "dispersions=dispersions/realistic.yaml"]


def dispersed(seed: int = 7, extra: list[str] | None = None):
    return load_scenario(SCENARIO, [*DISPERSED, *(extra or [])], seed=seed)


def test_the_same_seed_draws_the_same_errors_and_another_seed_others() -> None:
    a, b, c = drawn_dispersions(dispersed(7)), drawn_dispersions(dispersed(7)), drawn_dispersions(dispersed(8))
    assert a == b
    assert a != c
    assert a.thrust_fraction != c.thrust_fraction and a.lidar_bias_m != c.lidar_bias_m


def test_every_draw_is_inside_its_bound_and_uses_it() -> None:
    spec = dispersed().dispersions
    columns = {name: [] for name in SHAPES}
    for seed in range(200):
        d = draw(spec, seed, 0.1, 0.1)
        for name in SHAPES:
            columns[name].extend(np.ravel(getattr(d, name)).tolist())
    for name, values in columns.items():
        bound = getattr(spec, name).bound
        v = np.asarray(values)
        assert np.all(np.abs(v) <= bound + 1e-12), name
        assert np.max(np.abs(v)) > 0.5 * bound, name  # the draws reach out towards the bound
    assert set(np.round(np.asarray(columns["nav_latency_s"]) / 0.1).astype(int)) == {-1, 0, 1}
    assert min(columns["misalignment_deg"]) >= 0.0


def test_a_truncated_normal_has_its_sigma_inside_the_bound() -> None:
    d = Dispersion(distribution="normal", sigma=1.0, bound=3.0, source="test")
    x = draw_errors(d, stream(1, "test"), (20_000,))
    assert np.max(np.abs(x)) <= 3.0
    assert np.std(x) == pytest.approx(stats.truncnorm.std(-3, 3), rel=0.03)  # 0.986 for a ±3 sigma cut
    u = draw_errors(Dispersion(distribution="uniform", bound=2.0, source="test"), stream(1, "test"), (20_000,))
    assert np.std(u) == pytest.approx(2.0 / np.sqrt(3.0), rel=0.03)


def test_adding_a_parameter_changes_no_other_draw() -> None:
    full = drawn_dispersions(dispersed(3))
    fewer = drawn_dispersions(dispersed(3, ["dispersions.thrust_fraction=null"]))
    assert fewer.thrust_fraction == [0.0] * 8
    assert fewer.misalignment_deg == full.misalignment_deg and fewer.lidar_bias_m == full.lidar_bias_m


def test_the_world_flies_the_drawn_errors() -> None:
    nominal, flown = load_scenario(SCENARIO, A_ONLY, seed=7), dispersed(7)
    d = drawn_dispersions(flown)
    w0, w1 = World.from_scenario(nominal), World.from_scenario(flown)
    geometry = ThrusterGeometry.of(nominal.thrusters)
    ft0, ft1 = w0._ft_per_fraction, w1._ft_per_fraction
    thrust = np.linalg.norm(ft1[:3], axis=0)
    np.testing.assert_allclose(thrust, 22.0 * (1.0 + np.asarray(d.thrust_fraction)), rtol=1e-12)
    a, b = ft0[:3] / np.linalg.norm(ft0[:3], axis=0), ft1[:3] / thrust  # the layout's directions are 6-digit
    angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(a.T, b.T), axis=1), np.sum(a * b, axis=0)))
    np.testing.assert_allclose(angle, d.misalignment_deg, atol=1e-9)
    # torque about the flown centre of mass from the flown positions
    r = geometry.positions_body_m + np.asarray(d.position_m) - np.asarray(d.com_offset_m)
    np.testing.assert_allclose(ft1[3:], np.cross(r, ft1[:3].T).T, atol=1e-12)
    assert w1._load_per_fraction_T[0, 0] == pytest.approx(ft1[0, 0] / (2000.0 * (1 + d.mass_fraction)), rel=1e-12)
    np.testing.assert_array_equal(w1.rise_error_s, d.rise_time_s)
    assert not np.array_equal(w0._params, w1._params)  # inertia (and the chaser's ballistic coefficients)


def test_the_nav_sensor_flies_the_drawn_bias_scale_and_latency() -> None:
    flown = dispersed(7)
    d = drawn_dispersions(flown)
    nav = NavModel.from_scenario(flown)
    np.testing.assert_array_equal(nav.lidar_error, [*d.lidar_bias_m, d.lidar_scale_fraction])
    assert nav.latency_steps == round((0.1 + d.nav_latency_s) / 0.1)
    nominal = NavModel.from_scenario(load_scenario(SCENARIO, A_ONLY, seed=7))
    np.testing.assert_array_equal(nominal.lidar_error, np.zeros(4))


def test_gnc_and_fdi_are_built_from_the_nominal_values() -> None:
    nominal, flown = load_scenario(SCENARIO, A_ONLY, seed=7), dispersed(7)
    assert scheme_inputs(flown) == scheme_inputs(nominal)  # every FDI scheme's design and run-time inputs
    assert same(Gnc.from_scenario(flown).kernel_settings, Gnc.from_scenario(nominal).kernel_settings)


def same(x: object, y: object) -> bool:
    """Equal nested tuples of arrays and numbers."""
    if isinstance(x, tuple):
        return isinstance(y, tuple) and len(x) == len(y) and all(same(a, b) for a, b in zip(x, y, strict=True))
    return bool(np.array_equal(x, y))


def test_without_dispersions_nothing_changes() -> None:
    s = load_scenario(SCENARIO, A_ONLY, seed=7)
    assert drawn_dispersions(s) is None and with_drawn(s) is s and drawn_columns(None) == {}
    w = World.from_scenario(s)
    np.testing.assert_array_equal(w.rise_error_s, np.zeros(8))


def test_a_resolved_scenario_flies_its_drawn_errors_whatever_its_seed() -> None:
    resolved = with_drawn(dispersed(7))
    mapping = scenario_to_mapping(resolved)
    again = scenario_from_mapping({**mapping, "seed": 99})
    assert drawn_dispersions(again) == drawn_dispersions(dispersed(7))
    columns = drawn_columns(resolved.dispersions.drawn)
    assert len(columns) == 8 * 4 + 8 * 3 + 1 + 3 + 3 + 3 + 1 + 1  # per thruster, per thruster and axis, ...
    assert columns["drawn.position_m.8.z"] == resolved.dispersions.drawn.position_m[7][2]
    assert columns["drawn.lidar_bias_m.x"] == resolved.dispersions.drawn.lidar_bias_m[0]


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("dispersions.thrust_fraction.bound=1.5", "dispersions.thrust_fraction.bound=1.5 must be below 1"),
        ("dispersions.mass_fraction.sigma=null", "dispersions.mass_fraction.sigma=None: a normal dispersion needs"),
        ("dispersions.rise_time_s.sigma=0.001", "dispersions.rise_time_s.sigma=0.001 is only meaningful for"),
        ("dispersions.lidar_bias_m.sigma=0.01", "lidar_bias_m.bound=0.009 is below dispersions.lidar_bias_m.sigma"),
        ("dispersions.nav_latency_s.bound=0.15", "dispersions.nav_latency_s.bound=0.15 must be a whole number"),
        ("dispersions.rise_time_s.bound=0.2", "dispersions.rise_time_s.bound=0.2 is longer than one control period"),
        ("dispersions.com_offset_m.source=''", "dispersions.com_offset_m.source"),
        ("dispersions.bogus=1", "dispersions.bogus: unknown field"),
    ],
)
def test_a_bad_dispersion_is_refused_naming_the_field(override: str, needle: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(SCENARIO, [*DISPERSED, override])
    assert needle in str(err.value)


def test_an_unphysical_drawn_error_is_refused() -> None:
    mapping = scenario_to_mapping(with_drawn(dispersed(7)))
    mapping["dispersions"]["drawn"]["inertia_fraction"] = [0.9, -0.5, -0.5]
    with pytest.raises(ScenarioError, match=r"makes chaser\.inertia_kgm2"):
        scenario_from_mapping(mapping)
    mapping["dispersions"]["drawn"]["inertia_fraction"] = [0.0, 0.0, 0.0]
    mapping["dispersions"]["drawn"]["nav_latency_s"] = -0.2
    with pytest.raises(ScenarioError, match=r"dispersions\.drawn\.nav_latency_s=-0\.2"):
        scenario_from_mapping(mapping)


def test_a_missing_dispersions_file_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"nowhere\.yaml: cannot read dispersions"):
        load_scenario(SCENARIO, ["dispersions=dispersions/nowhere.yaml"])


def test_a_draw_that_makes_the_chaser_unphysical_is_refused_and_a_latency_stays_positive() -> None:
    wild = [*DISPERSED, "dispersions.inertia_fraction={distribution: uniform, bound: 0.99, source: test}"]
    refused = 0
    for seed in range(20):
        try:
            drawn_dispersions(load_scenario(SCENARIO, wild, seed=seed))
        except ScenarioError as err:
            assert "dispersions.drawn.inertia_fraction=" in str(err)
            refused += 1
    assert 0 < refused < 20
    late = [*DISPERSED, "dispersions.nav_latency_s={distribution: uniform, bound: 0.5, source: test}"]
    latencies = {drawn_dispersions(load_scenario(SCENARIO, late, seed=seed)).nav_latency_s for seed in range(60)}
    assert min(latencies) == pytest.approx(-0.1) and max(latencies) >= 0.3  # the nominal 0.1 s less at most 0.1
