"""Quaternion helpers against scipy's Rotation (an independent implementation)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from msr_common import rotations


def test_dcm_multiply_and_inverse_match_scipy() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        p, q = Rotation.random(2, random_state=rng).as_quat()
        assert np.allclose(rotations.dcm(p), Rotation.from_quat(p).as_matrix(), atol=1e-12)
        pq = rotations.multiply(p, q)
        assert np.allclose(rotations.dcm(pq), rotations.dcm(p) @ rotations.dcm(q), atol=1e-12)
        assert np.allclose(rotations.dcm(rotations.conjugate(p)), rotations.dcm(p).T, atol=1e-12)
        back = rotations.from_dcm(rotations.dcm(p))
        assert min(np.linalg.norm(back - p), np.linalg.norm(back + p)) < 1e-10


def test_rotation_vector_and_error_are_inverse_for_small_angles() -> None:
    phi = np.array([1e-3, -2e-3, 0.5e-3])
    q = rotations.from_rotation_vector(phi)
    assert np.allclose(Rotation.from_quat(q).as_rotvec(), phi, atol=1e-15)
    assert np.allclose(rotations.error_vector(np.array([0, 0, 0, 1.0]), q), phi, atol=1e-9)
    assert abs(rotations.angle_between(np.array([0, 0, 0, 1.0]), q) - np.linalg.norm(phi)) < 1e-12
