"""The design cache on disk: a later process reads back the same design, and a bad file costs only a redesign."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from msr_common.scenario import load_scenario
from msr_fdi_node import design as design_module
from msr_fdi_node.design import cached_design, design_inputs, make_design

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty design folder, and no design memoised in this process."""
    monkeypatch.setattr(design_module, "DESIGN_CACHE", tmp_path / "designs")
    cached_design.cache_clear()
    yield tmp_path / "designs"
    cached_design.cache_clear()


def _assert_same(a: object, b: object, where: str = "design") -> None:
    """Equal field by field, arrays bit for bit, through nested records, tuples and dicts."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where  # type: ignore[arg-type]
        for i, (u, v) in enumerate(zip(a, b, strict=True)):  # type: ignore[call-overload]
            _assert_same(u, v, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where  # type: ignore[attr-defined]
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")  # type: ignore[index]
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


def _count_designs(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls = [0]

    def counted(inputs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return make_design(inputs)

    monkeypatch.setattr(design_module, "make_design", counted)
    return calls


@pytest.mark.parametrize("kind", ["plain", "paper"])
def test_a_new_process_reads_the_stored_design_back_bit_for_bit(
    kind: str, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    inputs = design_inputs(load_scenario(SCENARIO), kind=kind)
    calls = _count_designs(monkeypatch)
    first = cached_design(inputs)
    assert calls == [1] and len(list(store.glob(f"{kind}-*.pickle"))) == 1
    cached_design.cache_clear()  # what a new process starts with
    again = cached_design(inputs)
    assert calls == [1], "the second process designed again instead of reading the stored design"
    _assert_same(first, again)
    _assert_same(first, make_design(inputs))
    # the direction rule's impulse response comes stored with the design, as computed: no process recomputes it
    assert "fault_response" in vars(again)
    np.testing.assert_array_equal(again.fault_response, make_design(inputs).fault_response)


def test_other_inputs_get_their_own_design(store: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    inputs = design_inputs(load_scenario(SCENARIO), kind="plain")
    heavier = dataclasses.replace(inputs, mass_kg=inputs.mass_kg * 1.5)
    calls = _count_designs(monkeypatch)
    a, b = cached_design(inputs), cached_design(heavier)
    assert calls == [2] and len(list(store.glob("plain-*.pickle"))) == 2
    assert (a.mass_kg, b.mass_kg) == (inputs.mass_kg, heavier.mass_kg)


def test_a_truncated_or_foreign_file_is_designed_again_and_replaced(
    store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    inputs = design_inputs(load_scenario(SCENARIO), kind="plain")
    cached_design(inputs)
    (path,) = store.glob("plain-*.pickle")
    calls = _count_designs(monkeypatch)
    for damage in (path.read_bytes()[:40], b"not a pickle"):
        path.write_bytes(damage)
        cached_design.cache_clear()
        _assert_same(cached_design(inputs), make_design(inputs))
    assert calls == [2] and path.stat().st_size > 1000  # designed again each time, and stored whole again


def test_an_unwritable_folder_only_costs_the_design(store: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store.parent.mkdir(parents=True, exist_ok=True)
    store.write_text("a file where the folder should be")  # mkdir fails: OSError, as on a full or read-only disk
    inputs = design_inputs(load_scenario(SCENARIO), kind="plain")
    _assert_same(cached_design(inputs), make_design(inputs))
    assert store.is_file() and not list(store.parent.glob("*.pickle*"))
