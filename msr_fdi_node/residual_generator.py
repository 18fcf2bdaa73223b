"""Run-time discrete residual generator (14): one step per NAV sample, O(1), compiled.

The step is the kernel :func:`residual_step` (and :func:`residual_predict` across a missing sample),
called by :class:`ResidualGenerator` and, on the same arrays, by the compiled step of
:class:`~msr_fdi_node.fdi.Fdi`. The products are ``np.dot`` as in numpy, so the floats are numpy's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit

Array = NDArray[np.float64]


@njit
def residual_step(Phi: Array, Gamma: Array, C_r: Array, D_r: Array, z: Array, u: Array, y: Array, r: Array) -> None:
    """One step of (14): r(k) = C_r z(k) + D_r w(k) into ``r`` (3,), then z ← z(k+1) = Φ z(k) + Γ w(k) in place.

    ``w = (u, y)``: u (n_u,) the LVLH force, N, and y (3,) = -y_m the measured position, m.
    Φ (n, n), Γ (n, n_u + 3), C_r (3, n), D_r (3, n_u + 3); z (n,).
    """
    n_u = u.shape[0]
    w = np.empty(n_u + y.shape[0])
    w[:n_u] = u
    w[n_u:] = y
    r[:] = np.dot(C_r, z) + np.dot(D_r, w)
    z[:] = np.dot(Phi, z) + np.dot(Gamma, w)


@njit
def predicted_measurement(C_r: Array, D_u: Array, neg_D_y_inv: Array, z: Array, u: Array) -> Array:
    """The y (3,) for which r(k) = 0 at state z with input u: y = -D_y⁻¹ (C_r z + D_u u).

    D_u (3, n_u) and D_y (3, 3) are the input and measurement columns of D_r; ``neg_D_y_inv`` is -D_y⁻¹.
    """
    return np.dot(neg_D_y_inv, np.dot(C_r, z) + np.dot(D_u, u))


@njit
def residual_predict(
    Phi: Array, Gamma: Array, C_r: Array, D_r: Array, D_u: Array, neg_D_y_inv: Array, z: Array, u: Array, r: Array
) -> None:
    """One step of (14) without a measurement: y is the generator's own prediction, so r = 0 (up to rounding)."""
    residual_step(Phi, Gamma, C_r, D_r, z, u, predicted_measurement(C_r, D_u, neg_D_y_inv, z, u), r)


class ResidualGenerator:
    """Discrete residual generator z(k+1) = Φ z(k) + Γ w(k), r(k) = C_r z(k) + D_r w(k).

    ``w = (u, y)`` (6,): u the LVLH force (N) commanded for the sample's time, y = -y_m the
    measured position (m). With the Tustin discretisation D_r ≠ 0, so r(k) depends on w(k).

    Parameters
    ----------
    Phi : (n, n) ndarray
    Gamma : (n, 6) ndarray
    C_r : (3, n) ndarray
    D_r : (3, 6) ndarray
    """

    def __init__(self, Phi: Array, Gamma: Array, C_r: Array, D_r: Array) -> None:
        Phi, Gamma, C_r, D_r = (np.ascontiguousarray(np.asarray(m, dtype=float)) for m in (Phi, Gamma, C_r, D_r))
        n = Phi.shape[0]
        if (
            Phi.shape != (n, n)
            or Gamma.shape[0] != n
            or C_r.shape[1] != n
            or D_r.shape != (C_r.shape[0], Gamma.shape[1])
        ):
            raise ValueError(
                f"ResidualGenerator: inconsistent shapes Phi {Phi.shape}, Gamma {Gamma.shape}, "
                f"C_r {C_r.shape}, D_r {D_r.shape}"
            )
        self.Phi, self.Gamma, self.C_r, self.D_r = Phi, Gamma, C_r, D_r
        self.n_states = n
        self.n_in = Gamma.shape[1]
        self.n_u = self.n_in - C_r.shape[0]
        self.z = np.zeros(n)
        """(n,) the state z, advanced in place by the kernels (:attr:`state` is a copy)."""
        self.r = np.zeros(C_r.shape[0])
        """(3,) the last residual r(k), m, written in place by the kernels."""
        # measurement that makes r = 0 (the generator's own prediction): y = -D_y⁻¹ (C_r z + D_u u)
        D_y = D_r[:, self.n_u :]
        D_y_inv = np.linalg.inv(D_y) if D_y.shape[0] == D_y.shape[1] else np.linalg.pinv(D_y)
        self.D_u = np.ascontiguousarray(D_r[:, : self.n_u])
        self.neg_D_y_inv = np.ascontiguousarray(-D_y_inv)

    @property
    def state(self) -> Array:
        """Copy of the state z (n,)."""
        return self.z.copy()

    def reset(self, z0: Array | None = None) -> None:
        """Set the state to ``z0`` (n,) or to zero."""
        if z0 is None:
            self.z[:] = 0.0
        else:
            z0 = np.asarray(z0, dtype=float)
            if z0.shape != (self.n_states,):
                raise ValueError(f"ResidualGenerator.reset: z0 must have shape ({self.n_states},), got {z0.shape}")
            self.z[:] = z0

    def step(self, u: Array, y: Array) -> Array:
        """Residual r(k) (3,) for input u(k) (3,) and measurement y(k) (3,); advances the state.

        The returned array is an internal buffer, overwritten by the next call: copy it to keep it.
        """
        residual_step(self.Phi, self.Gamma, self.C_r, self.D_r, self.z, _floats(u), _floats(y), self.r)
        return self.r

    def predicted_measurement(self, u: Array) -> Array:
        """The y (3,) for which r(k) = 0 at the current state with input u (the generator's prediction)."""
        return predicted_measurement(self.C_r, self.D_u, self.neg_D_y_inv, self.z, _floats(u))

    def predict(self, u: Array) -> None:
        """Advance one step without a measurement: y is replaced by :meth:`predicted_measurement`.

        Used across missing NAV samples (open-loop propagation of the observer with the last input).
        """
        residual_predict(
            self.Phi, self.Gamma, self.C_r, self.D_r, self.D_u, self.neg_D_y_inv, self.z, _floats(u), self.r
        )


def _floats(a: Array) -> Array:
    return np.asarray(a, dtype=np.float64)
