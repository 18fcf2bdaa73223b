"""Run-time discrete residual generator (14): one step per NAV sample, O(1), no allocation."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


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
        self._z = np.zeros(n)
        self._z_next = np.zeros(n)
        self._tmp = np.zeros(n)
        self._w = np.zeros(self.n_in)
        self._r = np.zeros(C_r.shape[0])
        self._r2 = np.zeros(C_r.shape[0])
        # measurement that makes r = 0 (the generator's own prediction): y = -D_y⁻¹ (C_r z + D_u u)
        D_y = D_r[:, self.n_u :]
        self._D_y_inv = np.linalg.inv(D_y) if D_y.shape[0] == D_y.shape[1] else np.linalg.pinv(D_y)

    @property
    def state(self) -> Array:
        """Copy of the state z (n,)."""
        return self._z.copy()

    def reset(self, z0: Array | None = None) -> None:
        """Set the state to ``z0`` (n,) or to zero."""
        if z0 is None:
            self._z[:] = 0.0
        else:
            z0 = np.asarray(z0, dtype=float)
            if z0.shape != (self.n_states,):
                raise ValueError(f"ResidualGenerator.reset: z0 must have shape ({self.n_states},), got {z0.shape}")
            self._z[:] = z0

    def step(self, u: Array, y: Array) -> Array:
        """Residual r(k) (3,) for input u(k) (3,) and measurement y(k) (3,); advances the state.

        The returned array is an internal buffer, overwritten by the next call: copy it to keep it.
        """
        w = self._w
        w[: self.n_u] = u
        w[self.n_u :] = y
        np.dot(self.C_r, self._z, out=self._r)
        np.dot(self.D_r, w, out=self._r2)
        self._r += self._r2
        np.dot(self.Phi, self._z, out=self._z_next)
        np.dot(self.Gamma, w, out=self._tmp)
        self._z_next += self._tmp
        self._z, self._z_next = self._z_next, self._z
        return self._r

    def predicted_measurement(self, u: Array) -> Array:
        """The y (3,) for which r(k) = 0 at the current state with input u (the generator's prediction)."""
        return -self._D_y_inv @ (self.C_r @ self._z + self.D_r[:, : self.n_u] @ u)

    def predict(self, u: Array) -> None:
        """Advance one step without a measurement: y is replaced by :meth:`predicted_measurement`.

        Used across missing NAV samples (open-loop propagation of the observer with the last input).
        """
        self.step(u, self.predicted_measurement(u))
