"""Scenario loading: every reference file validates; bad input is refused naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from msr_common.flat_params import flatten, unflatten
from msr_common.scenario import (
    FaultType,
    ScenarioError,
    load_scenario,
    parse_yaml,
    scenario_from_mapping,
    scenario_to_mapping,
)

SCENARIOS = sorted(Path(__file__).resolve().parents[2].joinpath("scenarios").glob("*.yaml"))
STUCK_OPEN = next(p for p in SCENARIOS if p.stem == "stuck_open")


def test_reference_scenarios_cover_the_four_cases() -> None:
    kinds = {}
    for path in SCENARIOS:
        s = load_scenario(path)
        kinds[path.stem] = None if s.fault is None else s.fault.type
    assert kinds["fault_free"] is None
    assert kinds["stuck_open"] is FaultType.STUCK_OPEN
    assert kinds["stuck_closed"] is FaultType.STUCK_CLOSED
    assert kinds["loss_of_efficiency"] is FaultType.LOSS_OF_EFFICIENCY
    s = load_scenario(STUCK_OPEN)
    assert (s.fault.onset_s, s.fault.duration_s, s.n_steps, s.substeps) == (1200.0, 60.0, 14000, 10)


@pytest.mark.parametrize(
    ("override", "field", "value"),
    [
        ("fault.thruster=9", "fault.thruster", "9"),
        ("fault.thruster=0", "fault.thruster", "0"),
        ("fault.thruster=two", "fault.thruster", "'two'"),
        ("nav.lidar_noise_m=-0.001", "nav.lidar_noise_m", "-0.001"),
        ("fault.onset_s=5000", "fault.onset_s=5000", "duration_s=1400"),
        ("fault.type=melted", "fault.type", "'melted'"),
        ("nav.bogus=1", "nav.bogus", "unknown field"),
        ("fault.value=0.5", "value=0.5", "only meaningful"),
        ("time.integration_step_s=0.03", "integration_step_s=0.03", "whole number"),
        ("thrusters.delay.variation_bound_s=0.2", "variation_bound_s=0.2", "below nominal_s"),
    ],
)
def test_bad_fields_are_named_with_their_value(override: str, field: str, value: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(STUCK_OPEN, overrides=[override])
    text = str(err.value)
    assert field in text and value in text, text


def test_missing_key_is_named() -> None:
    data = scenario_to_mapping(load_scenario(STUCK_OPEN))
    del data["nav"]["lidar_noise_m"]
    with pytest.raises(ScenarioError, match=r"nav\.lidar_noise_m: missing"):
        scenario_from_mapping(data)


def test_override_sets_nested_values_and_null_fault() -> None:
    s = load_scenario(STUCK_OPEN, overrides=["fault.thruster=3", "nav.lidar_noise_m=0.003"], seed=7)
    assert (s.fault.thruster, s.nav.lidar_noise_m, s.seed) == (3, 0.003, 7)
    assert load_scenario(STUCK_OPEN, overrides=["fault=null"]).fault is None
    with pytest.raises(ScenarioError, match="not a section"):
        load_scenario(STUCK_OPEN, overrides=["seed.x=1"])
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        load_scenario(STUCK_OPEN, overrides=["fault.thruster"])


def test_unreadable_and_non_mapping_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(tmp_path / "list.yaml")
    (tmp_path / "broken.yaml").write_text("a: [1, 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(tmp_path / "broken.yaml")


def test_a_file_read_again_is_parsed_afresh_when_it_changed_and_each_read_is_its_own_copy(tmp_path: Path) -> None:
    first = parse_yaml("a: {b: [1, 2]}", "x")
    first["a"]["b"].append(3)
    assert parse_yaml("a: {b: [1, 2]}", "x") == {"a": {"b": [1, 2]}}
    path = tmp_path / "s.yaml"
    path.write_text(STUCK_OPEN.read_text())
    assert load_scenario(path, seed=5).seed == 5
    assert load_scenario(path).seed == load_scenario(STUCK_OPEN).seed
    path.write_text(STUCK_OPEN.read_text().replace("onset_s: 1200.0", "onset_s: 900.0"))
    assert load_scenario(path).fault.onset_s == 900.0


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_flat_ros_parameters_round_trip(path: Path) -> None:
    s = load_scenario(path)
    flat = flatten(scenario_to_mapping(s))
    assert all("." in k or k in ("name", "description", "seed") for k in flat)
    assert all(not isinstance(v, dict) and v is not None for v in flat.values())
    assert len(flat["thrusters.positions_body_m"]) == 24
    assert scenario_from_mapping(unflatten(flat)) == s
