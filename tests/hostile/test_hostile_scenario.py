"""Hostile scenarios: any YAML document and any value of any field gives a scenario that flies, or a
ScenarioError naming the field; never another exception, never an accepted out-of-range value.

The mutated fields are enumerated from the pydantic model (``hostile_support.field_paths``), so a new
field is covered without a change here. Accepted values are checked against physical ranges written
independently of the schema, round-tripped through the ROS parameters, and flown for a few periods.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hostile_support import (
    BASES,
    DELETE,
    DISPERSED,
    SCENARIO_FILES,
    SCENARIOS,
    FieldPath,
    anything,
    exercise,
    field_paths,
    hostile_values,
    mutable_paths,
    physical_problems,
    ros_parameter_problems,
    section_models,
    with_value,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from msr_common.scenario import (
    MAX_DOCUMENT_BYTES,
    Scenario,
    ScenarioError,
    dump_yaml,
    load_scenario,
    parse_yaml,
    scenario_from_mapping,
    scenario_to_mapping,
)
from msr_orchestrator.studies.campaign.spec import CampaignSpec

HYPOTHESIS = settings(
    max_examples=200,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
STUCK_OPEN = SCENARIOS / "stuck_open.yaml"
PATHS = {name: mutable_paths(base, Scenario) for name, base in BASES.items()}


def check(data: Any, fp: FieldPath | None, source: str = "scenario", fly: bool = True) -> Scenario | None:
    """The property: a ScenarioError naming ``fp`` (when given), or a meaningful scenario that flies."""
    try:
        s = scenario_from_mapping(data, source=source)
    except ScenarioError as err:
        text = str(err)
        assert text.startswith(f"{source}: "), text
        assert fp is None or fp.dotted in text, f"the error does not name {fp.dotted}: {text}"
        assert "\n" not in text, text
        return None
    assert physical_problems(s) == []
    assert ros_parameter_problems(s) == []
    if fly:
        exercise(s)
    return s


@st.composite
def mutations(draw: st.DrawFn) -> tuple[str, FieldPath, Any]:
    name = draw(st.sampled_from(sorted(BASES)))
    fp = draw(st.sampled_from(PATHS[name]))
    return name, fp, draw(hostile_values(fp))


def test_the_field_paths_cover_every_field_of_the_model() -> None:
    """Every key of a full scenario mapping (sections and leaves) is a mutated path, and nothing else is."""
    dotted = {fp.dotted for fp in field_paths(Scenario)}

    def keys(d: dict[str, Any], prefix: str = "") -> set[str]:
        out = set()
        for k, v in d.items():
            out.add(prefix + k)
            if isinstance(v, dict):
                out |= keys(v, f"{prefix}{k}.")
        return out

    assert dotted == keys(BASES[DISPERSED])  # the base with a fault and every dispersion
    elements = [fp.path for fp in field_paths(Scenario) if isinstance(fp.path[-1], int)]
    assert ("thrusters", "directions_body", 7, 2) in elements and ("fdi", "eigenvalues", 8) in elements


@pytest.mark.parametrize("model", [Scenario, CampaignSpec])
def test_every_field_states_what_it_is(model: type[BaseModel]) -> None:
    """The bounds' units and sources are in the field descriptions: none may be missing."""
    sections = section_models(model)
    assert len(sections) > 3
    missing = [f"{m.__name__}.{n}" for m in sections for n, f in m.model_fields.items() if not f.description]
    assert missing == []


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_the_reference_scenarios_are_physical_and_fly(path: Path) -> None:
    s = load_scenario(path)
    assert physical_problems(s) == [] and ros_parameter_problems(s) == []
    exercise(s)


@HYPOTHESIS
@given(mutations())
def test_one_mutated_field_gives_a_flying_scenario_or_an_error_naming_it(m: tuple[str, FieldPath, Any]) -> None:
    name, fp, value = m
    check(with_value(BASES[name], fp.path, value), fp)


FIXED_VALUES = [
    math.nan,
    math.inf,
    -math.inf,
    -1e308,
    1e308,
    -1,
    0,
    -0.0,
    2**64,
    "x",
    "1e-3",
    True,
    None,
    [],
    {},
    DELETE,
]


@pytest.mark.parametrize("fp", PATHS[DISPERSED], ids=lambda fp: ".".join(map(str, fp.path)))
def test_every_field_refuses_non_finite_values_and_checks_the_other_usual_ones(fp: FieldPath) -> None:
    """Each field against NaN, infinities, huge and negative numbers, wrong types and its removal.

    NaN and the infinities are refused everywhere, naming the field; the other values are refused
    naming it or accepted within physical range, and the accepted ones are flown in the slow variant
    below (the flights of the hypothesis test above cover the same ground at random)."""
    for value in FIXED_VALUES:
        s = check(with_value(BASES[DISPERSED], fp.path, value), fp, fly=False)
        if isinstance(value, float) and not math.isfinite(value):
            assert s is None, f"{fp.dotted}={value!r} was accepted"


@pytest.mark.slow
def test_every_accepted_usual_value_flies() -> None:
    flown: set[str] = set()
    for fp in PATHS[DISPERSED]:
        for value in FIXED_VALUES:
            s = check(with_value(BASES[DISPERSED], fp.path, value), fp, fly=False)
            if s is not None and (key := s.model_dump_json()) not in flown:
                flown.add(key)
                exercise(s)
    assert len(flown) > 100  # boundary values (0, -1, defaults) of most fields are accepted


def _yaml_value(value: Any) -> str:
    return dump_yaml(value, default_flow_style=True, width=10**6).removesuffix("\n...\n").strip()


@HYPOTHESIS
@given(mutations())
def test_the_same_through_set_overrides(m: tuple[str, FieldPath, Any]) -> None:
    """``msr-run --set KEY=VALUE`` is validated exactly like the file (list elements are not keys)."""
    name, fp, value = m
    if value is DELETE or not all(isinstance(p, str) for p in fp.path):
        return
    # the dispersed base is stuck_open with its dispersions, branch B, valves and recovery given as overrides first
    path = SCENARIOS / f"{'stuck_open' if name == DISPERSED else name}.yaml"
    base = BASES[DISPERSED]
    sections = {
        "dispersions": base["dispersions"],
        "thrusters.branch_b": base["thrusters"]["branch_b"],
        "thrusters.valves": base["thrusters"]["valves"],
        "recovery": base["recovery"],
    }
    before = [f"{k}={_yaml_value(v)}" for k, v in sections.items()] if name == DISPERSED else []
    text = f"{fp.dotted}={_yaml_value(value)}"
    try:
        s = load_scenario(path, overrides=[*before, text])
    except ScenarioError as err:
        assert fp.dotted in str(err), f"{text}: {err}"
        return
    assert s == check(with_value(BASES[name], fp.path, parse_yaml(_yaml_value(value), text)), fp)


@HYPOTHESIS
@given(st.text(max_size=60))
def test_any_override_text_is_refused_cleanly_or_applied(text: str) -> None:
    try:
        s = load_scenario(STUCK_OPEN, overrides=[text])
    except ScenarioError as err:
        assert "\n" not in str(err)
        return
    assert physical_problems(s) == []


@HYPOTHESIS
@given(st.one_of(anything(), st.dictionaries(st.sampled_from([*Scenario.model_fields, "x"]), anything())))
def test_any_yaml_document_gives_a_scenario_or_an_error_naming_the_file(tmp_path_factory, doc: Any) -> None:
    path = tmp_path_factory.mktemp("doc") / "s.yaml"
    path.write_text(dump_yaml(doc))
    try:
        s = load_scenario(path)
    except ScenarioError as err:
        assert str(err).startswith(f"{path}: "), err
        return
    assert physical_problems(s) == []


@HYPOTHESIS
@given(st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode)))
def test_any_bytes_give_an_error_naming_the_file(tmp_path_factory, raw: bytes) -> None:
    path = tmp_path_factory.mktemp("raw") / "s.yaml"
    path.write_bytes(raw)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(err.value).startswith(f"{path}: ")


def _deep(n: int) -> str:
    return "[" * n + "]" * n


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "must be a mapping of fields, got NoneType"),
        (b"- 1\n- 2\n", "got list"),
        (b"42\n", "got int"),
        (b"just text\n", "got str"),
        (b"\xff\xfe\x00n\x00a\x00m\x00e", "not UTF-8"),
        (b"name: caf\xe9\n", "not UTF-8 text (byte 9)"),
        (b"name: a\nname: b\n", "key 'name' is given twice"),
        (b"a: 1\n---\nb: 2\n", "not valid YAML"),
        (b"x: !!python/object/apply:os.system [echo hi]\n", "not valid YAML"),
        (_deep(20_000).encode(), "not valid YAML"),
        (b"seed: " + b"9" * 5000 + b"\n", "not valid YAML"),
        (
            b"a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
            b"c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
            b"e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n",
            "f: unknown field (given [[[...], [...], [...], [...], [...], [...], ...], [[...], ",
        ),
        (b"x" * (MAX_DOCUMENT_BYTES + 1), f"more than {MAX_DOCUMENT_BYTES}"),
    ],
    ids=[
        "empty",
        "list",
        "int",
        "text",
        "utf16",
        "latin1",
        "duplicate-key",
        "two-documents",
        "python-tag",
        "deep-nesting",
        "huge-int",
        "billion-laughs",
        "too-big",
    ],
)
def test_hostile_documents_are_refused_naming_the_problem(tmp_path: Path, content: bytes, message: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    text = str(err.value)
    assert text.startswith(f"{path}: ") and message in text and len(text) < 1500, text


def test_a_directory_or_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"cannot read scenario \(is a directory\)"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r"cannot read scenario \(No such file or directory\)"):
        load_scenario(tmp_path / "absent.yaml")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("fdi.eigenvalues=[-20, -0.51, -0.52, -0.53, -0.54, -0.55, -0.56, -0.57, -0.58]", "Padé pole"),
        ("fdi.eigenvalues=[.nan, -0.51, -0.52, -0.53, -0.54, -0.55, -0.56, -0.57, -0.58]", "fdi.eigenvalues.0"),
        ("chaser.inertia_kgm2=[100, 1800, 3000]", "triangle inequality"),
        ("chaser.initial.position_lvlh_m=[-1.0, 0.0, 0.0]", "within 1 mm of chaser.initial.position_lvlh_m"),
        ("time.duration_s=1400.05", "whole number of control periods"),
        ("time.integration_step_s=1e-7", "1 to 1000"),
        ("nav.latency_s=6.0", "at most 50"),
        ("thrusters.min_on_time_s=0.2", "longer than one control period"),
        ("control.attitude_bandwidth_radps=40.0", "Nyquist"),
        ("mars.atmosphere.reference_altitude_m=1000000.0", "more than 1e-07"),
        ("mars.gm_m3ps2=1e18 & mars.equatorial_radius_m=1000.0", "radians of the orbit (mars.gm_m3ps2=1e+18"),
        ("thrusters.delay.variation_bound_s=0.2", "thrusters.delay.nominal_s=0.1"),
        ("fault.type=stuck_at", "fault.value=None: a value is required for fault.type=stuck_at"),
        ("name=../../etc", "name: String should match pattern"),
        ("perturbations.j2=1", "perturbations.j2: Input should be a valid boolean"),
        ("fdi.window_samples=20.0", "fdi.window_samples: Input should be a valid integer"),
        ("chaser.mass_kg=true", "chaser.mass_kg: Input should be a valid number"),
        ("fault.duration_s=1e-300", "fault.duration_s: Input should be greater than or equal to 0.001"),
    ],
)
def test_tightened_constraints_name_every_field_involved(override: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(STUCK_OPEN, overrides=override.split(" & "))
    assert message in str(err.value), str(err.value)


def test_numbers_in_exponent_form_and_negative_zero_are_read_as_numbers() -> None:
    s = load_scenario(STUCK_OPEN, overrides=["nav.lidar_noise_m=2e-3", "nav.quaternion_noise_deg=-0.0"])
    assert s.nav.lidar_noise_m == 0.002 and math.copysign(1.0, s.nav.quaternion_noise_deg) == 1.0
    assert s == scenario_from_mapping(scenario_to_mapping(s))


@pytest.mark.parametrize(
    ("name", "description"),
    [
        ("stuck_open", "café 🚀, a: b # c\nline 2 'quoted' \"double\" ${x} - ~ null yes"),
        ("inf", "nan"),
        ("1e3", "-.5"),
        ("NaN", "Infinity"),
    ],
    ids=["text", "inf-nan", "exponent", "words"],
)
def test_scenario_strings_survive_the_ros_parameter_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, description: str
) -> None:
    """A node rebuilds from the run's parameter file (GraphRun.write_params) the scenario msr-run validated,
    and ``scenario.yaml`` (msr-run's copy, which msr-replay reads) gives it back: strings that look like
    numbers to rcl (inf, nan, 1e3) stay strings."""
    import rclpy

    from msr_common import topics
    from msr_orchestrator.graph.domain import DomainLease
    from msr_orchestrator.graph.launch import GraphRun
    from msr_ros.environment import LOCALHOST_ENV
    from msr_ros.runtime import MsrNode

    s = load_scenario(STUCK_OPEN, overrides=[f"name={_yaml_value(name)}", f"description={_yaml_value(description)}"])
    assert (s.name, s.description) == (name, description)
    assert scenario_from_mapping(parse_yaml(dump_yaml(scenario_to_mapping(s)), "scenario.yaml")) == s
    graph = GraphRun(s, tmp_path, nodes=(topics.FDI,))
    graph.write_params()
    lease = DomainLease()
    for key, value in LOCALHOST_ENV.items():
        monkeypatch.setenv(key, value)
    context = rclpy.Context()
    rclpy.init(
        args=["--ros-args", "-r", f"__node:={topics.FDI}", "--params-file", str(graph.folder.params_file)],
        context=context,
        domain_id=lease.domain_id,
    )
    try:
        monkeypatch.setattr(rclpy.node.Node, "__init__", _in_context(rclpy.node.Node.__init__, context))
        node = MsrNode(topics.FDI)
        try:
            assert node.scenario == s
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        lease.release()


def _in_context(init: Any, context: Any) -> Any:
    """``Node.__init__`` bound to ``context`` (MsrNode uses the default one)."""

    def wrapped(self: Any, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("context", context)
        init(self, *args, **kwargs)

    return wrapped
