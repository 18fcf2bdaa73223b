"""Design models of the FDI: the Clohessy-Wiltshire model (29) and its Padé augmentation (3)-(13).

Frame: the target's LVLH frame of eq. (29), x along V-bar, y along -H-bar, z along R-bar
(towards Mars). State ``x = (x, y, z, ẋ, ẏ, ż)`` in m and m/s, input ``u`` the thrust force in
LVLH (N), output ``y = C x = -y_m`` the relative position (m), ``y_m`` the LIDAR measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.cw import cw_input_matrix, cw_state_matrix

Array = NDArray[np.float64]


def cw_model(n_radps: float, mass_kg: float) -> tuple[Array, Array, Array]:
    """Clohessy-Wiltshire model of eq. (29) in the LVLH frame (x V-bar, y -H-bar, z R-bar).

    ẍ = 2n ż, ÿ = -n² y, z̈ = 3n² z - 2n ẋ, plus F/m on each axis.

    Parameters
    ----------
    n_radps : float
        Mean motion of the target orbit, rad/s.
    mass_kg : float
        Chaser mass m, kg.

    Returns
    -------
    A : (6, 6) ndarray
        State matrix, 1/s and 1/s².
    B : (6, 3) ndarray
        Input matrix (1/m)[0; I3], 1/kg; also E_f and E_w of eq. (29).
    C : (3, 6) ndarray
        Output matrix [I3 0].
    """
    if not (np.isfinite(n_radps) and n_radps >= 0):
        raise ValueError(f"cw_model: n_radps must be finite and >= 0, got {n_radps}")
    if not (np.isfinite(mass_kg) and mass_kg > 0):
        raise ValueError(f"cw_model: mass_kg must be finite and > 0, got {mass_kg}")
    B = cw_input_matrix() / mass_kg
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    return cw_state_matrix(n_radps), B, C


@dataclass(frozen=True)
class AugmentedModel:
    """Padé-augmented design model (13), state z = (x, x_d), 9 states.

    Attributes
    ----------
    A0 : (9, 9) ndarray
        Nominal part Â0 of eq. (10), with τ = τ0.
    B : (9, 3) ndarray
        B̂ = [B D_d; B_d] of eq. (5).
    C : (3, 9) ndarray
        Ĉ = [C 0].
    Ef : (9, 3) ndarray
        Ê_f = [E_f; 0], E_f = B.
    Ed : (9, 3) ndarray
        Ê_d = [-B C_d^τ0; -A_d^τ0] of eq. (12): direction of the unknown input d = δ* x_d.
    tau0_s : float
        Nominal delay τ0, s.
    """

    A0: Array
    B: Array
    C: Array
    Ef: Array
    Ed: Array
    tau0_s: float


def pade_matrices(tau_s: float, n_u: int = 3) -> tuple[Array, Array, Array, Array]:
    """First-order Padé realisation (4) of e^{-τ s} on ``n_u`` channels.

    Returns
    -------
    A_d, B_d, C_d, D_d : (n_u, n_u) ndarrays
        -(2/τ) I, I, (4/τ) I, -I, so that (1 - τs/2)/(1 + τs/2) = C_d (sI - A_d)⁻¹ B_d + D_d (eq. 3).
    """
    if not (np.isfinite(tau_s) and tau_s > 0):
        raise ValueError(f"pade_matrices: tau_s must be finite and > 0, got {tau_s}")
    eye = np.eye(n_u)
    return -(2.0 / tau_s) * eye, eye.copy(), (4.0 / tau_s) * eye, -eye


def pade_augmentation(A: Array, B: Array, C: Array, tau0_s: float, Ef: Array | None = None) -> AugmentedModel:
    """Augment (A, B, C) with a first-order Padé input delay and split it, eqs. (3)-(13).

    Parameters
    ----------
    A : (n, n) ndarray
    B : (n, n_u) ndarray
    C : (n_y, n) ndarray
    tau0_s : float
        Nominal delay τ0 of eq. (7), s.
    Ef : (n, n_f) ndarray, optional
        Fault distribution; defaults to B (the paper's choice, E_f = B).

    Returns
    -------
    AugmentedModel
        Â0, B̂, Ĉ, Ê_f, Ê_d of eqs. (5), (10) and (12).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    n, n_u = B.shape
    if A.shape != (n, n) or C.shape[1] != n:
        raise ValueError(f"pade_augmentation: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}")
    Ef = B if Ef is None else np.asarray(Ef, dtype=float)
    if Ef.shape[0] != n:
        raise ValueError(f"pade_augmentation: Ef has {Ef.shape[0]} rows, the state has {n}")
    Ad, Bd, Cd, Dd = pade_matrices(tau0_s, n_u)
    A0 = np.block([[A, B @ Cd], [np.zeros((n_u, n)), Ad]])  # eq. (10)
    Bh = np.vstack([B @ Dd, Bd])  # eq. (5)
    Ch = np.hstack([C, np.zeros((C.shape[0], n_u))])
    Efh = np.vstack([Ef, np.zeros((n_u, Ef.shape[1]))])
    Ed = np.vstack([-B @ Cd, -Ad])  # eq. (12)
    return AugmentedModel(A0=A0, B=Bh, C=Ch, Ef=Efh, Ed=Ed, tau0_s=float(tau0_s))


def thruster_matrix(thrust_n: float, directions_body: Array) -> Array:
    """Thruster configuration matrix M̄ = thrust · [d_1 ... d_8], (3, 8), N per unit open rate.

    Parameters
    ----------
    thrust_n : float
        Thrust of one fully open thruster, N.
    directions_body : (8, 3) array_like
        Unit force direction of each thruster on the chaser, body frame.
    """
    d = np.asarray(directions_body, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"thruster_matrix: directions_body must be (n_thr, 3), got {d.shape}")
    return float(thrust_n) * d.T
