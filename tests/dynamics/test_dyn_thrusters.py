"""Thruster geometry: the (6, 8) force/torque matrix and positive spanning of R^6."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from msr_common.scenario import load_scenario
from msr_dynamics_node.thrusters import ThrusterGeometry, positive_spanning

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def geometry():
    return ThrusterGeometry.of(load_scenario(SCENARIOS / "fault_free.yaml").thrusters)


def strictly_positive_dependence(A):
    """max t s.t. A λ = 0, t <= λ_i <= 1: the classical test (rank + positive null vector)."""
    m, k = A.shape
    c = np.zeros(k + 1)
    c[-1] = -1.0
    A_ub = np.hstack((-np.eye(k), np.ones((k, 1))))  # t - λ_i <= 0
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(k),
        A_eq=np.hstack((A, np.zeros((m, 1)))),
        b_eq=np.zeros(m),
        bounds=[(0, 1)] * k + [(None, None)],
        method="highs",
    )
    return -res.fun


def test_force_torque_matrix_columns(geometry):
    M = geometry.force_torque_matrix()
    assert M.shape == (6, 8)
    p, d, T = geometry.positions_body_m, geometry.directions_body, geometry.thrust_n
    for i in range(8):
        np.testing.assert_allclose(M[:3, i], T * d[i], rtol=1e-15)
        np.testing.assert_allclose(M[3:, i], T * np.cross(p[i], d[i]), rtol=1e-15)
    # thruster 1 and 5 push opposite ways along one line offset by 2.5 m in x: a pure -y torque couple
    pair = M[:, 0] + M[:, 4]
    np.testing.assert_allclose(pair[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(pair[3:], [0.0, -T * 2.5 * 0.819152, 0.0], rtol=1e-12, atol=1e-12)


def test_reference_layout_positively_spans_r6(geometry):
    M = geometry.force_torque_matrix()
    res = positive_spanning(M)
    print(f"positive spanning margin {res.margin:.3f}; axis authority {np.round(res.axis_authority, 3)}")
    assert res.spans
    # authority order: ±Fx, ±Fy, ±Fz (N), ±Tx, ±Ty, ±Tz (N m); symmetric in sign by the layout
    np.testing.assert_allclose(res.axis_authority[0::2], res.axis_authority[1::2], rtol=1e-9)
    # the weakest axes are Fy (17.0 N) and Tx (17.0 N m); Fx 25.2 N, Fz 36.0 N, Ty and Tz 45.1 N m
    np.testing.assert_allclose(res.axis_authority[0::2], [25.24, 17.00, 36.04, 17.00, 45.05, 45.05], atol=0.01)
    assert res.margin == pytest.approx(17.0, abs=0.01)
    # independent check: full rank and a strictly positive null combination
    assert np.linalg.matrix_rank(M) == 6
    assert strictly_positive_dependence(M) > 0.1


def test_all_thrusters_pushing_the_same_way_do_not_span(geometry):
    same = ThrusterGeometry(geometry.positions_body_m, np.tile([1.0, 0.0, 0.0], (8, 1)), geometry.thrust_n)
    res = positive_spanning(same.force_torque_matrix())
    assert not res.spans
    assert res.margin == 0.0
    assert res.axis_authority[0] == pytest.approx(8 * geometry.thrust_n)  # +x force: all eight
    assert res.axis_authority[1] == 0.0  # -x force: none
    assert strictly_positive_dependence(same.force_torque_matrix()) <= 1e-9
    # dropping a thruster of the reference layout (what a stuck-closed fault does) loses spanning
    M = geometry.force_torque_matrix()
    assert not positive_spanning(np.delete(M, 0, axis=1)).spans


def test_geometry_errors_name_the_problem(geometry):
    with pytest.raises(ValueError, match=r"rows \[3\] are not unit vectors"):
        d = geometry.directions_body.copy()
        d[2] *= 2
        ThrusterGeometry(geometry.positions_body_m, d, 22.0)
    with pytest.raises(ValueError, match="shape"):
        ThrusterGeometry(np.zeros((7, 3)), geometry.directions_body, 22.0)
    with pytest.raises(ValueError, match="2-D"):
        positive_spanning(np.zeros(6))
