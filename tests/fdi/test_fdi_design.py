"""Design checks: Padé split, eigenstructure, Tustin images, norms against independent sweeps."""

from __future__ import annotations

import re
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.linalg import expm

from msr_common.scenario import load_scenario
from msr_fdi_node.design import (
    BAND_RADPS,
    design_inputs,
    improved_criterion,
    improved_design,
    paper_design,
    plain_design,
)
from msr_fdi_node.design_table import band_criterion_bound, decoupled, markdown
from msr_fdi_node.frequency import freqresp_batch
from msr_fdi_node.model import cw_model, pade_augmentation
from msr_fdi_node.residual_generator import ResidualGenerator

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def designs(scenario):
    inputs = design_inputs(scenario)
    return {"paper": paper_design(inputs), "improved": improved_design(inputs), "plain": plain_design(inputs)}


def test_model_and_pade_split(scenario):
    n = scenario.mean_motion_radps
    assert n == pytest.approx(np.sqrt(4.282837e13 / (3396200.0 + 500000.0) ** 3), rel=1e-12)
    A, B, C = cw_model(n, 2000.0)
    assert A[3, 5] == pytest.approx(2 * n) and A[4, 1] == pytest.approx(-(n**2))
    assert A[5, 2] == pytest.approx(3 * n**2) and A[5, 3] == pytest.approx(-2 * n)
    am = pade_augmentation(A, B, C, 0.1)
    assert np.array_equal(am.C @ am.Ed, np.zeros((3, 3)))  # Ĉ Ê_d = 0 exactly
    # Ê_d = [-B (4/τ0); (2/τ0) I]
    assert np.allclose(am.Ed[3:6], -np.eye(3) * 40.0 / 2000.0) and np.allclose(am.Ed[6:], 20.0 * np.eye(3))
    # Â(τ) = Â0 + ΔÂ(τ): Ê_d δ* x_d reproduces the exact augmented matrix at τ = 0.13
    tau = 0.13
    delta_star = (tau - 0.1) / tau
    exact = pade_augmentation(A, B, C, tau).A0
    assert np.allclose(am.A0 + delta_star * am.Ed @ np.hstack([np.zeros((3, 6)), np.eye(3)]), exact, atol=1e-12)


def test_tustin_images_of_eigenvalues(designs):
    ts = 0.1
    for kind, d in designs.items():
        rep = d.report
        assert np.max(np.abs(rep.achieved - rep.assigned)) < 1e-7, kind
        lam_d = np.sort(np.linalg.eigvals(d.disc[0]).real)
        if kind == "paper":
            # nine eigenvalues within 0.08 rad/s with three outputs: eigenvalue condition numbers
            # ~2e8, so numerically computed "achieved" eigenvalues carry ~1e-8 errors; compare with
            # the Tustin images of the assigned ones instead.
            ref = rep.assigned
        else:
            ref = np.sort(np.linalg.eigvals(d.A_obs).real)
        image = np.sort((1 + ref * ts / 2) / (1 - ref * ts / 2))
        assert np.max(np.abs(lam_d - image)) < 1e-9, kind


def test_wanted_eigenvector_distances_independent(scenario, designs):
    n = scenario.mean_motion_radps
    m, tau0 = scenario.chaser.mass_kg, 0.1
    A0 = np.zeros((9, 9))  # eq. (10) written out by hand
    A0[0, 3] = A0[1, 4] = A0[2, 5] = 1.0
    A0[3, 5], A0[4, 1], A0[5, 2], A0[5, 3] = 2 * n, -(n**2), 3 * n**2, -2 * n
    A0[3, 6] = A0[4, 7] = A0[5, 8] = 4.0 / tau0 / m
    A0[6, 6] = A0[7, 7] = A0[8, 8] = -2.0 / tau0
    Ch = np.eye(9)[:3]
    for i, lam in enumerate(scenario.fdi.eigenvalues[:3]):
        K = Ch @ np.linalg.inv(A0 - lam * np.eye(9))  # = -Ĉ (λI - Â0)⁻¹, eq. (23)
        e = np.eye(9)[i]
        coef = np.linalg.lstsq(K.T, e, rcond=None)[0]
        dist = np.linalg.norm(e - K.T @ coef)
        assert dist == pytest.approx(designs["paper"].report.wanted_distances[i], abs=1e-9)
        assert 0.88 < dist < 0.90


def _sweep(Ac, E, H, w):
    return np.array(
        [np.linalg.svd(H @ np.linalg.inv(1j * x * np.eye(len(Ac)) - Ac) @ E, compute_uv=False)[0] for x in w]
    )


def test_hinf_norms_against_sweep(designs):
    w = np.concatenate([[0.0], np.logspace(-4, 3, 4000)])
    for kind in ("paper", "improved"):
        d = designs[kind]
        H = d.W @ d.C_model
        grf = _sweep(d.A_obs, d.Ef, H, w)
        grd = _sweep(d.A_obs, d.Ed, H, w)
        assert d.report.grf_hinf[0] == pytest.approx(grf.max(), rel=1e-4)
        assert d.report.grd_hinf[0] == pytest.approx(grd.max(), rel=1e-4)
        assert d.report.grf_hinf[0] >= grf.max() * (1 - 1e-12)
        assert d.report.grd_hinf[0] >= grd.max() * (1 - 1e-12)
        # Tustin maps jω onto the unit circle: discrete and continuous H∞ norms coincide
        assert d.report.grd_hinf_discrete[0] == pytest.approx(d.report.grd_hinf[0], rel=1e-6)
        assert d.report.grf_hinf_discrete[0] == pytest.approx(d.report.grf_hinf[0], rel=1e-6)
        # G_rd = G_rf φ: no decoupling, zero at DC
        assert d.report.grd_hinf[0] > 1e-4 and d.report.grd_dc < 1e-12
        wi = 0.37
        Gf = H @ np.linalg.inv(1j * wi * np.eye(9) - d.A_obs) @ d.Ef
        Gd = H @ np.linalg.inv(1j * wi * np.eye(9) - d.A_obs) @ d.Ed
        phi = -(4 / 0.1) * 1j * wi / (1j * wi + 20.0)
        assert np.allclose(Gd, Gf * phi, rtol=1e-6, atol=1e-12)


def test_steady_residual_matches_dc_gain(scenario, designs):
    d = designs["paper"]
    A, B, C = cw_model(scenario.mean_motion_radps, scenario.chaser.mass_kg)
    f = np.array([1.0, -0.5, 0.3])  # N, constant fault force, u = 0
    ts = 0.1
    Phi = expm(np.block([[A, np.eye(6)], [np.zeros((6, 12))]]) * ts)
    x = np.zeros(6)
    gen = ResidualGenerator(*d.disc)
    for _ in range(900):
        r = gen.step(np.zeros(3), C @ x).copy()
        x = Phi[:6, :6] @ x + Phi[:6, 6:] @ (B @ f)
    H = d.W @ d.C_model
    dc = H @ np.linalg.solve(-d.A_obs, d.Ef) @ f
    assert np.linalg.norm(r) > 1e-2
    assert np.allclose(r, dc, rtol=2e-3, atol=1e-6)


def test_improved_beats_paper_on_its_criterion(scenario, designs):
    j_paper, noise_paper, _ = improved_criterion(design_inputs(scenario), np.array(scenario.fdi.eigenvalues))
    j_imp, noise_imp, cond = improved_criterion(design_inputs(scenario), designs["improved"].report.assigned)
    assert j_imp > 1.05 * j_paper
    assert noise_imp <= noise_paper * (1 + 1e-9) and cond <= 1e10
    lam = designs["improved"].report.assigned
    assert np.all(lam >= -8.0 - 1e-12) and np.all(lam <= -0.2 + 1e-12) and len(np.unique(lam)) == 9
    assert designs["improved"].report.fault_to_delay_band == pytest.approx(j_imp, rel=5e-3)


def _line(text: str, label: str) -> str:
    """The rest of the one report line that starts (after indentation) with ``label``."""
    (line,) = [x.strip() for x in text.splitlines() if x.strip().startswith(label)]
    return line[len(label) :].strip()


def _cells(table: str) -> list[list[str]]:
    """A markdown table's rows as lists of cells (split on the pipes that are not escaped)."""
    return [[c.strip() for c in re.split(r"(?<!\\)\|", x)[1:-1]] for x in table.splitlines() if x.startswith("|")]


def test_report_text_states_what_its_numbers_say(designs):
    """The report's decoupling claim, read from its text, agrees with its numbers; the numbers themselves are
    checked against what no design can beat (G_rd = G_rf φ, tests/fdi/test_fdi_delay_identity.py)."""
    for kind, d in designs.items():
        rep, text = d.report, d.report.text()
        # every printed distance of (24) and ‖G_rd‖∞ is the report's own number
        printed = _line(text, "distance of wanted left eigenvectors (rows of H) from span{K_i}:")
        distances = [float(v) for v in printed.split("(")[0].split(",")]
        assert np.allclose(distances, rep.wanted_distances, rtol=0, atol=5e-5), kind
        grd = _line(text, "||G_rd||inf =")
        if rep.grd_hinf is None:
            assert grd.startswith("n/a") and decoupled(rep) is None, kind
            assert rep.c_ed_max_abs is None and rep.fault_to_delay_band is None, kind
            continue
        assert float(grd.split()[0]) == pytest.approx(rep.grd_hinf[0], rel=1e-5), kind
        # Theorem 1's G_rd = 0 is reached only if the wanted eigenvectors are assignable and G_rd vanishes;
        # the text must say "NOT reached" exactly when the numbers say so
        reached = float(np.max(rep.wanted_distances)) <= 1e-9 and rep.grd_hinf[0] <= 1e-9 * rep.grf_hinf[0]
        assert decoupled(rep) is reached
        assert ("G_rd = 0 is NOT reached" in text) is (not reached), kind
        assert not reached and float(np.max(rep.wanted_distances)) > 0.85, kind
        # the smallest ‖G_rd‖∞ any L, W can have for this fault gain: |φ(jω)| σ_max(G_rf(jω)) at every ω
        H = d.W @ d.C_model
        w = np.concatenate([np.logspace(-4, 3, 3000), [BAND_RADPS]])
        tau0 = rep.tau0_s
        phi = np.abs((4 / tau0) * w / np.sqrt(w**2 + (2 / tau0) ** 2))
        floor = np.max(phi * _sweep(d.A_obs, d.Ef, H, w))
        assert floor > 1e-4  # > 0: no residual that sees the faults is blind to the delay
        assert rep.grd_hinf[0] >= floor * (1 - 1e-9), kind
        assert rep.grd_hinf[0] == pytest.approx(floor, rel=1e-4), kind  # and G_rd = G_rf φ reaches it
        # design-independent: ‖G_rd‖∞ >= |φ(jω_b)| min_{ω<=ω_b} σ_min(G_rf), so J <= 1/|φ(jω_b)| for every L, W
        phi_b = (4 / tau0) * BAND_RADPS / np.hypot(BAND_RADPS, 2 / tau0)
        assert band_criterion_bound(rep) == pytest.approx(1 / phi_b, rel=1e-14)
        assert rep.grd_hinf[0] >= phi_b * rep.grf_band_min[0] * (1 - 1e-9), kind
        assert rep.fault_to_delay_band <= band_criterion_bound(rep) * (1 + 1e-9), kind
    # the design table prints these verdicts and bounds, not literals
    table = markdown({k: d.report for k, d in designs.items()})
    cells_of = {row[0]: row[1:] for row in _cells(table)}
    expected = [{None: "-", True: "reached", False: "not reached"}[decoupled(d.report)] for d in designs.values()]
    assert cells_of["G_rd = 0 (Theorem 1)"] == expected
    (label,) = [k for k in cells_of if k.startswith("its bound for any L, W")]
    cells = cells_of[label]
    for cell, d in zip(cells, designs.values(), strict=True):
        bound = band_criterion_bound(d.report)
        assert cell == ("-" if bound is None else f"{bound:.4f} ({d.report.fault_to_delay_band / bound:.1%})")


def test_tustin_sampling_equals_python_control(designs):
    """The residual generator (14) sampled at Ts is python-control's Tustin discretisation, bit for bit.

    Tolerance 0: ``control.c2d(..., 'tustin')`` calls ``scipy.signal.cont2discrete`` with the same matrices,
    so any difference would mean a changed method (e.g. prewarping).
    """
    for kind, d in designs.items():
        expected = control.c2d(control.ss(*d.cont), d.ts_s, "tustin")
        for got, want in zip(d.disc, (expected.A, expected.B, expected.C, expected.D), strict=True):
            assert np.array_equal(got, want), kind


def test_frequency_responses_equal_python_control(designs):
    """``frequency.freqresp_batch`` (behind every norm of the report) against python-control's evaluation.

    Both solve (sI - A) X = B by LAPACK's LU per point, so only the order of floating-point sums may
    differ: max |ours - control| <= 1e-12 times the largest |G| over the sweep (relative to the sweep's
    peak, not entry by entry: G_rd is exactly 0 at ω = 0, where both give rounding noise ~1e-17).
    Continuous points s = jω and discrete points z = e^{jωTs}, the error systems (16) and (17) of every
    design.
    """

    def same(ours: np.ndarray, sys: control.StateSpace, points: np.ndarray) -> None:
        theirs = np.moveaxis(sys(points), -1, 0)
        gap = np.max(np.abs(ours - theirs))
        assert gap <= 1e-12 * np.max(np.abs(theirs)), gap

    w = np.concatenate([[0.0], np.logspace(-4, 3, 200)])
    for d in designs.values():
        H = d.W @ d.C_model
        for E in (d.Ef, d.Ed):
            if E is None:
                continue
            sys = control.ss(d.A_obs, E, H, np.zeros((3, E.shape[1])))
            same(freqresp_batch(d.A_obs, E, H, None, 1j * w), sys, 1j * w)
            sysd = control.c2d(sys, d.ts_s, "tustin")
            z = np.exp(1j * w[w < np.pi / d.ts_s] * d.ts_s)
            same(freqresp_batch(sysd.A, sysd.B, sysd.C, sysd.D, z), sysd, z)
