"""Thruster allocation: exact and fuel-optimal inside the attainable set, best fit outside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from msr_common.scenario import load_scenario
from msr_common.thruster_layout import wrench_matrix
from msr_gnc_node.allocation import ThrusterAllocator

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


@pytest.fixture(scope="module")
def allocator() -> ThrusterAllocator:
    return ThrusterAllocator.of(load_scenario(FAULT_FREE).thrusters)


def test_matrix_columns_are_thrust_times_direction_and_moment() -> None:
    a = wrench_matrix(2.0, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    assert np.allclose(a[:, 0], [0.0, 2.0, 0.0, 0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match=r"shape \(k, 3\)"):
        wrench_matrix(1.0, [[1.0, 0.0]], [[0.0, 1.0]])


def test_feasible_wrenches_are_met_exactly_with_minimum_fuel(allocator: ThrusterAllocator) -> None:
    rng = np.random.default_rng(11)
    a = allocator.matrix
    assert allocator.full_rank
    for _ in range(300):
        u_gen = rng.uniform(0.0, 1.0, 8) * (rng.uniform(size=8) < 0.7)
        w = a @ u_gen
        u = allocator.allocate_wrench(w)
        assert u.min() >= 0.0 and u.max() <= 1.0
        assert np.abs(a @ u - w).max() < 1e-6
        lp = linprog(np.ones(8), A_eq=a, b_eq=w, bounds=[(0.0, 1.0)] * 8, method="highs")
        assert lp.status == 0
        assert u.sum() <= lp.fun + 1e-6  # fuel-optimal (λ = 1 makes the L1 term dominate)
    # the small demands of the approach (forces ~0.1 N, torques ~1 N m)
    for _ in range(300):
        w = np.concatenate([rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 3)])
        u = allocator.allocate_wrench(w)
        assert u.min() >= 0.0 and u.max() <= 1.0 and np.abs(a @ u - w).max() < 1e-6


def test_infeasible_wrenches_are_bounded_and_fit_as_well_as_bvls(allocator: ThrusterAllocator) -> None:
    rng = np.random.default_rng(12)
    an = allocator.matrix / allocator.scale[:, None]
    n_infeasible = 0
    for _ in range(200):
        w = rng.normal(0.0, 1.0, 6) * np.array([40.0, 40.0, 40.0, 80.0, 80.0, 80.0])
        n_infeasible += allocator.feasible_scale(w) < 1.0
        u = allocator.allocate_wrench(w)
        assert u.min() >= 0.0 and u.max() <= 1.0
        wn = w / allocator.scale
        ref = lsq_linear(an, wn, bounds=(0.0, 1.0), method="bvls", tol=1e-12)
        assert np.linalg.norm(an @ u - wn) <= np.linalg.norm(an @ ref.x - wn) + 1e-7
    assert n_infeasible > 150


def test_feasible_scale_is_the_boundary_of_the_attainable_set(allocator: ThrusterAllocator) -> None:
    rng = np.random.default_rng(13)
    a = allocator.matrix
    for _ in range(50):
        w = rng.normal(0.0, 1.0, 6) * np.array([10.0, 10.0, 10.0, 20.0, 20.0, 20.0])
        alpha = allocator.feasible_scale(w)
        inside = allocator.allocate_wrench(0.999 * alpha * w)
        assert np.abs(a @ inside - 0.999 * alpha * w).max() < 1e-6
        outside = allocator.allocate_wrench(1.01 * alpha * w)
        assert np.abs(a @ outside - 1.01 * alpha * w).max() > 1e-3
    assert allocator.feasible_scale(np.zeros(6)) == np.inf


def test_bad_wrench_is_refused(allocator: ThrusterAllocator) -> None:
    with pytest.raises(ValueError, match="finite"):
        allocator.allocate_wrench(np.array([np.nan, 0, 0, 0, 0, 0]))
