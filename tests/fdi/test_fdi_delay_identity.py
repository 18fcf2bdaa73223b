"""G_rd(s) = G_rf(s) φ(s), φ(s) = -(4/τ0) s / (s + 2/τ0), for every observer gain L and residual weight W.

Why it holds (the paper's equations, this project's matrices in :mod:`msr_fdi_node.model`)
---------------------------------------------------------------------------------------
The first-order Padé realisation (4) has A_d = -(2/τ) I, B_d = I, C_d = (4/τ) I, D_d = -I. At the
nominal delay τ0 of (7) the augmented model (10)-(13) has

    Â0 = [A  B C_d; 0  A_d] = [A  (4/τ0) B; 0  -(2/τ0) I],    Ĉ = [C  0],
    Ê_f = [B; 0]  (E_f = B),     Ê_d = [-B C_d; -A_d] = [-(4/τ0) B; (2/τ0) I]     (12).

Let N = [0; I] (the Padé states' directions), so Ĉ N = 0. Then

    (sI - Â0) N = [-(4/τ0) B; (s + 2/τ0) I],

and Ê_d is a combination of this and of Ê_f: matching the lower block gives the factor
α(s) = (2/τ0)/(s + 2/τ0), and the upper block then leaves -(4/τ0) B (1 - α(s)) = φ(s) B, so

    Ê_d = α(s) (sI - Â0) N + φ(s) Ê_f,      φ(s) = -(4/τ0) s / (s + 2/τ0).

The residual generator (14) has error dynamics A_c = Â0 - L Ĉ; because Ĉ N = 0,
(sI - Â0) N = (sI - A_c) N for every L, hence

    (sI - A_c)⁻¹ Ê_d = α(s) N + φ(s) (sI - A_c)⁻¹ Ê_f,

and multiplying by W Ĉ (which annihilates N) turns (17) into (16) times φ:

    G_rd(s) = W Ĉ (sI - A_c)⁻¹ Ê_d = φ(s) G_rf(s)      for every L, every W.

So G_rd = 0 (Theorem 1) would force G_rf = 0 wherever φ ≠ 0, i.e. at every s ≠ 0: no residual
decouples the delay without going blind to the faults. φ(0) = 0 (the delay term has no DC gain)
and |φ(jω)| → 4/τ0 above the corner 2/τ0.

The tests below check this for random stable L (pole placement on (Â0ᵀ, Ĉᵀ), not the project's
eigenstructure routine) and random W, at the jω points of a sweep that includes ω = 0, tiny ω and the
corner ω = 2/τ0, and at complex points beside the Padé pole s = -2/τ0, where φ → ∞ and G_rf must
vanish for G_rd to stay finite. Each response is computed twice: with the project's
:func:`~msr_fdi_node.frequency.freqresp_batch` on the project's model (:func:`pade_augmentation`), and
by a direct per-point solve on matrices written out by hand from (4), (10), (12) and (29). A wrong Ê_d,
Â0 or φ in either the model or the identity makes one of the comparisons fail.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.signal import place_poles

from msr_common.scenario import load_scenario
from msr_fdi_node.design import BAND_RADPS
from msr_fdi_node.frequency import band_min_sigma, freqresp_batch, hinf_norm
from msr_fdi_node.model import cw_model, pade_augmentation

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"
TOL = 1e-9
"""Relative tolerance of the identity, against the largest |G_rd| entry over the points checked."""

CArray = NDArray[np.complex128]


def phi(s: CArray, tau0: float) -> CArray:
    """The scalar filter φ(s) = -(4/τ0) s / (s + 2/τ0) derived in the module docstring."""
    return -(4.0 / tau0) * s / (s + 2.0 / tau0)


def hand_model(n: float, m: float, tau0: float) -> tuple[NDArray[np.float64], ...]:
    """Â0, Ĉ, Ê_f, Ê_d of (10), (12) from the CW model (29) and Padé (4), written out entry by entry."""
    A0 = np.zeros((9, 9))
    A0[0, 3] = A0[1, 4] = A0[2, 5] = 1.0
    A0[3, 5], A0[4, 1], A0[5, 2], A0[5, 3] = 2 * n, -(n**2), 3 * n**2, -2 * n  # eq. (29)
    A0[3, 6] = A0[4, 7] = A0[5, 8] = 4.0 / tau0 / m  # B C_d, C_d = (4/τ0) I
    A0[6, 6] = A0[7, 7] = A0[8, 8] = -2.0 / tau0  # A_d = -(2/τ0) I
    C = np.eye(9)[:3]
    Ef = np.zeros((9, 3))
    Ef[3:6] = np.eye(3) / m  # [B; 0], B = [0; I/m]
    Ed = np.zeros((9, 3))
    Ed[3:6] = -4.0 / tau0 / m * np.eye(3)  # -B C_d
    Ed[6:] = 2.0 / tau0 * np.eye(3)  # -A_d
    return A0, C, Ef, Ed


def direct(Ac: NDArray[np.float64], E: NDArray[np.float64], H: NDArray[np.float64], points: CArray) -> CArray:
    """H (sI - Ac)⁻¹ E by one linear solve per point, (n_points, n_y, n_e)."""
    eye = np.eye(Ac.shape[0])
    return np.array([H @ np.linalg.solve(s * eye - Ac, E.astype(complex)) for s in points])


def random_stable_gain(
    rng: np.random.Generator, A0: NDArray[np.float64], C: NDArray[np.float64]
) -> NDArray[np.float64]:
    """An observer gain L with Â0 - L Ĉ stable: three real and three complex pairs of random poles.

    The poles stay in 0.2..8 rad/s of magnitude, away from the Padé pole 2/τ0 (so the points beside
    it are not near a pole of the observer either) and apart from each other (a well-conditioned L).
    """
    while True:
        mags = np.sort(rng.uniform(np.log(0.2), np.log(8.0), 6))
        if np.min(np.diff(mags)) > 0.15:
            break
    mags = np.exp(mags)
    angles = rng.uniform(0.2, 1.2, 3)  # rad from the negative real axis, for the complex pairs
    real = -mags[:3]
    pairs = mags[3:] * np.exp(1j * (np.pi - angles))
    poles = np.concatenate([real, pairs, pairs.conj()])
    with warnings.catch_warnings():
        # YT's optional robustness iterations may stop early ("Convergence was not reached"); the poles
        # are placed regardless, which is all the test needs (checked on the next line)
        warnings.filterwarnings("ignore", "Convergence was not reached", UserWarning)
        L = place_poles(A0.T, C.T, poles).gain_matrix.T
    assert np.max(np.linalg.eigvals(A0 - L @ C).real) < -0.1
    return L


def sweep_points(tau0: float) -> CArray:
    """s = jω at 70 frequencies: 0, 10⁻⁶..10³ rad/s, and five around the corner ω = 2/τ0."""
    corner = 2.0 / tau0
    w = np.concatenate([[0.0, 1e-9], np.logspace(-6, 3, 63), corner * np.array([0.9, 0.99, 1.0, 1.01, 1.1])])
    return 1j * w


def beside_pole(tau0: float) -> CArray:
    """Complex points at distance 10⁻³..10⁻¹ from the Padé pole s = -2/τ0, in several directions."""
    eps = np.array([1e-3, 1e-2, 1e-1])
    directions = np.exp(1j * np.array([0.3, 1.5, 2.8, 4.0]))
    return (-2.0 / tau0 + eps[:, None] * directions[None, :]).ravel()


def assert_identity(grd: CArray, grf: CArray, s: CArray, tau0: float) -> float:
    """max |G_rd - φ G_rf| over the points, relative to the largest |G_rd| entry; asserts it is <= TOL."""
    peak = float(np.max(np.abs(grd)))
    assert peak > 0.0
    gap = float(np.max(np.abs(grd - phi(s, tau0)[:, None, None] * grf))) / peak
    assert gap <= TOL, gap
    return gap


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


def test_hand_model_is_the_projects(scenario) -> None:
    """The hand-written (10), (12) equal :func:`pade_augmentation`'s, so the direct solves are independent."""
    n, m = scenario.mean_motion_radps, scenario.chaser.mass_kg
    for tau0 in (0.05, 0.1, 0.13):
        am = pade_augmentation(*cw_model(n, m), tau0)
        A0, C, Ef, Ed = hand_model(n, m, tau0)
        for got, want in ((am.A0, A0), (am.C, C), (am.Ef, Ef), (am.Ed, Ed)):
            assert np.allclose(got, want, rtol=1e-14, atol=0.0)


@pytest.mark.parametrize("tau0", [0.1, 0.05, 0.13])
@pytest.mark.parametrize("seed", range(4))
def test_grd_is_grf_times_pade_filter(scenario, tau0: float, seed: int) -> None:
    """G_rd(s) = G_rf(s) φ(s) on the jω sweep and beside s = -2/τ0, project and direct evaluations."""
    rng = np.random.default_rng([seed, round(tau0 * 1000)])
    n, m = scenario.mean_motion_radps, scenario.chaser.mass_kg
    am = pade_augmentation(*cw_model(n, m), tau0)
    A0_h, C_h, Ef_h, Ed_h = hand_model(n, m, tau0)
    L = random_stable_gain(rng, A0_h, C_h)
    W = rng.normal(size=(3 if seed % 2 == 0 else 2, 3))  # square and fewer residuals than outputs
    jw = sweep_points(tau0)
    assert len(jw) >= 50
    for s in (jw, beside_pole(tau0)):
        # the project's model through the project's frequency response
        Ac = am.A0 - L @ am.C
        grf = freqresp_batch(Ac, am.Ef, W @ am.C, None, s)
        grd = freqresp_batch(Ac, am.Ed, W @ am.C, None, s)
        assert_identity(grd, grf, s, tau0)
        # the hand-written model through per-point solves
        Ac_h = A0_h - L @ C_h
        grf_h = direct(Ac_h, Ef_h, W @ C_h, s)
        grd_h = direct(Ac_h, Ed_h, W @ C_h, s)
        assert_identity(grd_h, grf_h, s, tau0)
        # and the two evaluations agree with each other
        for ours, theirs in ((grf, grf_h), (grd, grd_h)):
            assert np.max(np.abs(ours - theirs)) <= TOL * np.max(np.abs(theirs))
    # at ω = 0 (jw[0]) the delay term vanishes (φ(0) = 0) while the fault gain does not
    dc = np.array([0j])
    grd_dc, grf_dc, grd_sweep = (direct(Ac_h, E, W @ C_h, z) for E, z in ((Ed_h, dc), (Ef_h, dc), (Ed_h, jw)))
    assert np.max(np.abs(grd_dc)) <= 1e-12 * np.max(np.abs(grd_sweep))
    assert np.linalg.svd(grf_dc[0], compute_uv=False)[-1] > 1e-6 * np.max(np.abs(grd_sweep))


@pytest.mark.parametrize("seed", range(3))
def test_state_level_identity(scenario, seed: int) -> None:
    """(sI - A_c)⁻¹ Ê_d = α(s) N + φ(s) (sI - A_c)⁻¹ Ê_f, the step of the derivation before W Ĉ."""
    tau0 = 0.1
    rng = np.random.default_rng([seed, 7])
    n, m = scenario.mean_motion_radps, scenario.chaser.mass_kg
    A0, C, Ef, Ed = hand_model(n, m, tau0)
    Ac = A0 - random_stable_gain(rng, A0, C) @ C
    s = sweep_points(tau0)
    xd = direct(Ac, Ed, np.eye(9), s)
    xf = direct(Ac, Ef, np.eye(9), s)
    N = np.vstack([np.zeros((6, 3)), np.eye(3)])
    alpha = (2.0 / tau0) / (s + 2.0 / tau0)
    predicted = alpha[:, None, None] * N[None] + phi(s, tau0)[:, None, None] * xf
    assert np.max(np.abs(xd - predicted)) <= TOL * np.max(np.abs(xd))


def test_identity_fails_for_a_wrong_filter(scenario) -> None:
    """The check is sharp: a φ with the corner moved by 1 % or the gain 4/τ0 changed by 1 % is refused."""
    tau0 = 0.1
    rng = np.random.default_rng(11)
    n, m = scenario.mean_motion_radps, scenario.chaser.mass_kg
    A0, C, Ef, Ed = hand_model(n, m, tau0)
    Ac = A0 - random_stable_gain(rng, A0, C) @ C
    s = sweep_points(tau0)
    grf, grd = direct(Ac, Ef, C, s), direct(Ac, Ed, C, s)
    for wrong in (-(4.0 / tau0) * s / (s + 2.02 / tau0), -(4.04 / tau0) * s / (s + 2.0 / tau0)):
        gap = np.max(np.abs(grd - wrong[:, None, None] * grf)) / np.max(np.abs(grd))
        assert gap > 1e-3, gap


@pytest.mark.parametrize("seed", range(4))
def test_no_gain_beats_the_band_bound(scenario, seed: int) -> None:
    """Consequence for Remark 1's freedom: J = min_{ω<=ω_b} σ_min(G_rf) / ‖G_rd‖∞ <= 1/|φ(jω_b)| for every L, W.

    Computed with the project's norms (:func:`hinf_norm`, :func:`band_min_sigma`, the design report's own
    routines) for random stable L and W; the design table prints the same bound
    (:func:`msr_fdi_node.design_table.band_criterion_bound`).
    """
    tau0 = scenario.thrusters.delay.nominal_s
    rng = np.random.default_rng([seed, 19])
    am = pade_augmentation(*cw_model(scenario.mean_motion_radps, scenario.chaser.mass_kg), tau0)
    L = random_stable_gain(rng, am.A0, am.C)
    H = rng.normal(size=(3, 3)) @ am.C
    Ac = am.A0 - L @ am.C
    grd = hinf_norm(Ac, am.Ed, H)[0]
    band = band_min_sigma(Ac, am.Ef, H, None, BAND_RADPS)[0]
    bound = 1.0 / abs(phi(np.array([1j * BAND_RADPS]), tau0)[0])
    assert band / grd <= bound * (1 + 1e-9)
