"""The campaign spec: its schema, its validation and the runs it enumerates.

A spec (``scenarios/campaigns/*.yaml``) names a base scenario, overrides applied to every run, the fault
cases (thrusters x fault kinds x onsets x seeds) and the fault-free seeds. :func:`load_spec` validates it
as a whole (a wrong field raises :class:`CampaignError` naming it); :func:`enumerate_runs` gives every run,
each a :class:`RunSpec` with a stable id and the scenario overrides that make it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from msr_common.scenario import (
    ScenarioError,
    check_fault_value,
    describe_validation_error,
    given_repr,
    parse_override,
    read_yaml_file,
)

MAX_RUNS = 100_000
"""Largest campaign: about 5 days of the fast path on 2 workers (15 runs per minute). Every run is
validated before the first starts, so the bound also keeps that check short."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True)


def _unique(name: str, items: list[Any], id_of: Any = repr) -> None:
    """Refuse two items with the same id text (the run ids are built from ``:g`` formatted numbers)."""
    seen: dict[str, Any] = {}
    for i, x in enumerate(items):
        key = id_of(x)
        if key in seen:
            raise ValueError(
                f"{name}.{i}={given_repr(x)} is given twice: it and {given_repr(seen[key])} make the same run id "
                f"({key})"
            )
        seen[key] = x


class FaultKind(_Strict):
    type: Literal["stuck_open", "stuck_closed", "stuck_at", "loss_of_efficiency"]
    """Fault kind of eq. (30), as in a scenario's ``fault.type``."""
    value: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] | None = None
    """c for stuck_at, psi for loss_of_efficiency, a fraction in [0, 1]; absent for the other kinds."""

    @model_validator(mode="after")
    def _value_matches_type(self) -> FaultKind:
        check_fault_value(self.type, self.value)
        return self


class SeedRange(_Strict):
    first: Annotated[int, Field(ge=0, le=2**32 - 1)]
    """First seed, a scenario seed 0..2^32-1."""
    count: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    """Number of consecutive seeds, at most MAX_RUNS; the last, first + count - 1, is a scenario seed too."""

    @model_validator(mode="after")
    def _last_seed(self) -> SeedRange:
        if self.first + self.count - 1 > 2**32 - 1:
            raise ValueError(f"count={self.count} from first={self.first} goes past the largest seed 2^32-1")
        return self

    def seeds(self) -> list[int]:
        return list(range(self.first, self.first + self.count))


class Faults(_Strict):
    thrusters: Annotated[list[Annotated[int, Field(ge=1, le=8)]], Field(min_length=1, max_length=8)]
    """Faulty thrusters, 1..8, each once."""
    kinds: Annotated[list[FaultKind], Field(min_length=1)]
    """Fault kinds, each once."""
    onsets_s: Annotated[list[Annotated[float, Field(ge=0.0, allow_inf_nan=False)]], Field(min_length=1)]
    """Fault onsets, s, each once (each must be before the base scenario's end: checked run by run)."""
    duration_s: Annotated[float, Field(ge=1e-3, le=1e6, allow_inf_nan=False)]
    """How long each fault lasts, s (the scenario's fault.duration_s bounds)."""
    seeds: SeedRange
    """Seeds of each fault case."""

    @model_validator(mode="after")
    def _distinct(self) -> Faults:
        _unique("thrusters", self.thrusters)
        _unique("kinds", self.kinds, lambda k: k.type + ("" if k.value is None else f"-v{k.value:g}"))
        _unique("onsets_s", self.onsets_s, lambda x: f"on{x:g}")
        return self


class CampaignSpec(_Strict):
    base: Annotated[str, Field(min_length=1)]
    """Base scenario file, relative to the spec file."""
    overrides: list[str] = []
    """KEY=VALUE applied to every run (validated like ``msr-run --set``)."""
    faults: Faults | None = None
    """The fault cases: thrusters x kinds x onsets x seeds."""
    fault_free_seeds: SeedRange | None = None
    """Seeds of the fault-free runs."""

    @model_validator(mode="after")
    def _size(self) -> CampaignSpec:
        f, free = self.faults, self.fault_free_seeds
        terms = []
        if f is not None:
            terms.append(
                f"faults.thrusters ({len(f.thrusters)}) x faults.kinds ({len(f.kinds)}) x faults.onsets_s "
                f"({len(f.onsets_s)}) x faults.seeds.count ({f.seeds.count})"
            )
        if free is not None:
            terms.append(f"fault_free_seeds.count ({free.count})")
        n = 0 if f is None else len(f.thrusters) * len(f.kinds) * len(f.onsets_s) * f.seeds.count
        n += 0 if free is None else free.count
        if n > MAX_RUNS:
            raise ValueError(f"{' + '.join(terms)} = {n} runs, more than {MAX_RUNS}")
        return self


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    seed: int
    overrides: tuple[str, ...]
    thruster: int | None = None
    fault_type: str | None = None
    value: float | None = None
    onset_s: float | None = None
    duration_s: float | None = None


class CampaignError(ValueError):
    """An invalid spec; the message names the file and the field."""


def load_spec(path: Path, require_base: bool = True) -> tuple[CampaignSpec, Path]:
    """Read and validate a campaign spec; return it and its base scenario's resolved path.

    Raises :class:`CampaignError` naming the file and the dotted field (``faults.kinds.1.value``).
    ``require_base=False`` reads a campaign folder's copy of the spec, whose relative base path
    points where the original spec was.
    """
    try:
        data = read_yaml_file(path, "campaign spec")
    except ScenarioError as err:
        raise CampaignError(str(err)) from None
    if not isinstance(data, dict):
        raise CampaignError(f"{path}: the spec must be a mapping of fields, got {type(data).__name__}")
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as err:
        raise CampaignError(f"{path}: {describe_validation_error(err, CampaignSpec)}") from None
    for i, text in enumerate(spec.overrides):
        try:
            parse_override(text)
        except ScenarioError as err:
            raise CampaignError(f"{path}: overrides.{i}: {err}") from None
    if spec.faults is None and spec.fault_free_seeds is None:
        raise CampaignError(f"{path}: faults and fault_free_seeds are both absent: nothing to run")
    try:
        base = (path.parent / spec.base).resolve()
        is_file = base.is_file()
    except (OSError, ValueError) as err:  # a name too long, a NUL byte
        raise CampaignError(f"{path}: base: {given_repr(spec.base)} is not a usable path ({err})") from None
    if require_base and not is_file:
        raise CampaignError(f"{path}: base: {given_repr(spec.base)} is not a file ({base})")
    return spec, base


def enumerate_runs(spec: CampaignSpec) -> list[RunSpec]:
    """Every run of the spec, in a fixed order, each with a stable id."""
    runs = []
    common = tuple(spec.overrides)
    if spec.faults is not None:
        f = spec.faults
        for kind in f.kinds:
            for thruster in f.thrusters:
                for onset in f.onsets_s:
                    for seed in f.seeds.seeds():
                        value = f"-v{kind.value:g}" if kind.value is not None else ""
                        run_id = f"{kind.type}{value}-t{thruster}-on{onset:g}-s{seed}"
                        over = (
                            *common,
                            f"fault.thruster={thruster}",
                            f"fault.type={kind.type}",
                            f"fault.onset_s={onset}",
                            f"fault.duration_s={f.duration_s}",
                            f"fault.value={'null' if kind.value is None else kind.value}",
                        )
                        runs.append(RunSpec(run_id, seed, over, thruster, kind.type, kind.value, onset, f.duration_s))
    if spec.fault_free_seeds is not None:
        for seed in spec.fault_free_seeds.seeds():
            runs.append(RunSpec(f"fault_free-s{seed}", seed, (*common, "fault=null")))
    return runs
