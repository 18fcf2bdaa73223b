"""Residual generator designs of the FDI: the paper's, an improved one (Remark 1), and a plain one.

* ``paper``: eqs. (3)-(25) as written. Padé-augmented model (13) with τ0, W from eq. (21)
  (W1 = I3, so W = I3 because Ĉ Ê_d = 0), the rows of H = W Ĉ projected onto their assignable
  subspaces (24) for the first three eigenvalues, the six free left eigenvectors chosen by SVD
  (:func:`~msr_fdi_node.eigenstructure.assign_left_eigenstructure`), L = P⁻¹ M (25), the
  scenario's nine eigenvalues, Tustin discretisation at Ts.
* ``improved``: same procedure, the nine eigenvalues chosen by a small deterministic
  optimisation that maximises the fault-to-delay gap (see :data:`IMPROVED_CRITERION`).
* ``plain``: the same eigenstructure routine on the 6-state model (29) without the Padé
  augmentation, with the first six scenario eigenvalues: the non-robust reference.

Exact decoupling G_rd = 0 (Theorem 1) is impossible for this model: the wanted left
eigenvectors lie ≈ 0.89 away from their assignable subspaces at λ ≈ -0.5, and, whatever
L and W, G_rd(s) = G_rf(s) φ(s) with φ(s) = -(4/τ0) s / (s + 2/τ0) (the delay input and the
fault enter the measured output through the same channel, up to this scalar filter). The
designs therefore differ only in how the fault gain is shaped over frequency; the report
measures what each achieves instead of claiming decoupling.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import CACHE_DIR
from msr_common.scenario import Scenario
from msr_fdi_node.eigenstructure import (
    EigenstructureResult,
    assign_left_eigenstructure,
    match_eigenvalues,
    residual_weighting,
)
from msr_fdi_node.frequency import band_min_sigma, hinf_norm, sigma_batch
from msr_fdi_node.isolation import fault_impulse_response
from msr_fdi_node.model import AugmentedModel, cw_model, pade_augmentation, thruster_matrix

Array = NDArray[np.float64]

BAND_RADPS = 0.5
"""ω_b: upper end of the fault band of the improved design's criterion, rad/s. A stuck
thruster is a step; what decides detection and isolation is the residual over its first
seconds, i.e. frequencies up to ~1/(2 s)."""

IMPROVED_INTERVAL = (-8.0, -0.2)
"""Interval (rad/s) the improved design's eigenvalues are kept in (real, stable; away from the
Padé pole -2/τ0 = -20 of Â0, where the assignable subspace is not defined)."""

GROUP_SPACING = 0.01
"""Relative spacing of the three eigenvalues of one group of the improved design (distinct)."""

IMPROVED_CRITERION = (
    "maximise J = min_{0<=w<=w_b} sigma_min(G_rf(jw)) / ||G_rd||_inf (fault-to-delay gap, "
    f"w_b = {BAND_RADPS} rad/s) over three eigenvalue groups g_k(1, 1+{GROUP_SPACING}, 1+{2 * GROUP_SPACING}) "
    f"in {list(IMPROVED_INTERVAL)} rad/s, subject to ||G_ry||_inf (LIDAR noise to residual) <= the paper "
    "design's and cond(P) <= 1e10; Nelder-Mead on log(-g) from the paper's eigenvalues"
)


DESIGN_KINDS = ("paper", "improved", "plain")


@dataclass(frozen=True)
class DesignInputs:
    """Exactly what a design reads: a hashable value, the key of :func:`cached_design`.

    Attributes
    ----------
    kind : {"paper", "improved", "plain"}
        The design procedure (module doc).
    eigenvalues : tuple of 9 floats
        Observer eigenvalues, rad/s (the plain design takes the first six; the improved one starts from them).
    ts_s : float
        Control period Ts, s (the Tustin sampling period).
    mass_kg : float
        Chaser mass m, kg.
    thrust_n : float
        Thrust of one fully open thruster, N.
    directions_body : tuple of n_thr (x, y, z) tuples
        Unit force direction of each thruster, chaser body frame.
    delay_nominal_s : float
        τ0 of eq. (7), s.
    delay_variation_bound_s : float
        δ̄ of eq. (7), s (the report's true-delay mismatch gains at τ0 - δ̄, τ0, τ0 + δ̄).
    mean_motion_radps : float
        Mean motion n of the target orbit, rad/s (eq. 26).
    """

    kind: str
    eigenvalues: tuple[float, ...]
    ts_s: float
    mass_kg: float
    thrust_n: float
    directions_body: tuple[tuple[float, ...], ...]
    delay_nominal_s: float
    delay_variation_bound_s: float
    mean_motion_radps: float

    def __post_init__(self) -> None:
        if self.kind not in DESIGN_KINDS:
            raise ValueError(f"DesignInputs: kind must be one of {DESIGN_KINDS}, got {self.kind!r}")


def design_inputs(scenario: Scenario, kind: str | None = None) -> DesignInputs:
    """What the design of ``scenario`` reads; ``kind`` overrides ``scenario.fdi.design``."""
    th = scenario.thrusters
    return DesignInputs(
        kind=scenario.fdi.design if kind is None else kind,
        eigenvalues=tuple(float(v) for v in scenario.fdi.eigenvalues),
        ts_s=float(scenario.time.control_period_s),
        mass_kg=float(scenario.chaser.mass_kg),
        thrust_n=float(th.thrust_n),
        directions_body=tuple(tuple(float(c) for c in d) for d in th.directions_body),
        delay_nominal_s=float(th.delay.nominal_s),
        delay_variation_bound_s=float(th.delay.variation_bound_s),
        mean_motion_radps=scenario.mean_motion_radps,
    )


@dataclass(frozen=True)
class DesignReport:
    """What a design achieves (all gains are largest singular values unless named otherwise).

    Units: G_rf and G_rd map force (N) to residual (m); G_ry (LIDAR noise to residual) is m/m.
    Frequencies in rad/s. ``None`` where the quantity does not exist (no Ê_d in the plain design).
    """

    kind: str
    criterion: str
    ts_s: float
    tau0_s: float
    assigned: Array
    """(n,) eigenvalues asked for, rad/s."""
    achieved: Array
    """(n,) eigenvalues of Â0 - L Ĉ, matched to ``assigned``."""
    discrete_expected: Array
    """(n,) Tustin images (1 + λ Ts/2)/(1 - λ Ts/2) of ``achieved``."""
    discrete_achieved: Array
    """(n,) eigenvalues of the discrete generator's state matrix, matched to ``discrete_expected``."""
    wanted_distances: Array
    """(3,) relative distance of each wanted left eigenvector (row of H) from span{K_i} (eq. 24)."""
    cond_p: float
    L_max_abs: float
    c_ed_max_abs: float | None
    """max |Ĉ Ê_d| (condition (20)); 0 for this model."""
    grf_hinf: tuple[float, float]
    """(‖G_rf‖∞, frequency of the peak), continuous."""
    grd_hinf: tuple[float, float] | None
    grf_hinf_discrete: tuple[float, float]
    grd_hinf_discrete: tuple[float, float] | None
    grf_dc: float
    grd_dc: float | None
    grf_nyquist: float
    """Continuous gain at ω = π/Ts."""
    grd_nyquist: float | None
    grf_near_nyquist_discrete: float
    """Discrete gain at ω = 0.99 π/Ts."""
    grd_near_nyquist_discrete: float | None
    grf_band_min: tuple[float, float]
    """(min σ_min(G_rf) over 0..ω_b, where), continuous."""
    fault_to_delay_hinf: float | None
    """‖G_rf‖∞ / ‖G_rd‖∞."""
    fault_to_delay_band: float | None
    """min_{0..ω_b} σ_min(G_rf) / ‖G_rd‖∞: the improved design's criterion J."""
    noise_gain_hinf: tuple[float, float]
    """‖G_ry‖∞ (LIDAR position noise to residual) and its frequency."""
    delay_mismatch_gain: dict[str, float] = field(default_factory=dict)
    """max over ω ≤ π/Ts of σ_max(G_rf(jω)) |e^{-jωτ} - P0(jω)|, N → m, for true delays τ (key),
    P0 the generator's delay model (Padé at τ0, or 1 for the plain design): the residual gain
    per newton of commanded force caused by the true delay differing from the modelled one."""

    def text(self) -> str:
        """Multi-line human-readable report."""

        def fmt(v: complex | float) -> str:
            return f"{complex(v).real:+.6f}" + (f"{complex(v).imag:+.2e}j" if abs(complex(v).imag) > 0 else "")

        def pair(p: tuple[float, float] | None) -> str:
            return "n/a" if p is None else f"{p[0]:.6g} at {p[1]:.4g} rad/s"

        def num(v: float | None) -> str:
            return "n/a" if v is None else f"{v:.6g}"

        lines = [
            f"FDI residual generator design '{self.kind}' (Ts = {self.ts_s} s, tau0 = {self.tau0_s} s)",
            f"  criterion: {self.criterion}",
            "  eigenvalues  assigned     achieved (cont)      Tustin image      achieved (discrete)",
        ]
        for a, c, de, da in zip(
            self.assigned, self.achieved, self.discrete_expected, self.discrete_achieved, strict=True
        ):
            lines.append(f"    {a:+.6f}   {fmt(c)}   {fmt(de)}   {fmt(da)}")
        lines += [
            f"  max |achieved - assigned| = {np.max(np.abs(self.achieved - self.assigned)):.3e}, "
            f"max |discrete - Tustin image| = {np.max(np.abs(self.discrete_achieved - self.discrete_expected)):.3e}",
            "  distance of wanted left eigenvectors (rows of H) from span{K_i}: "
            + ", ".join(f"{d:.4f}" for d in self.wanted_distances)
            + "  (0 = assignable; G_rd = 0 is NOT reached)",
            f"  cond(P) = {self.cond_p:.3e}, max |L| = {self.L_max_abs:.3e}, max |C Ed| = {num(self.c_ed_max_abs)}",
            f"  ||G_rf||inf = {pair(self.grf_hinf)} (discrete {pair(self.grf_hinf_discrete)})",
            f"  ||G_rd||inf = {pair(self.grd_hinf)} (discrete {pair(self.grd_hinf_discrete)})",
            f"  DC gain: G_rf {self.grf_dc:.6g}, G_rd {num(self.grd_dc)}",
            f"  at pi/Ts: G_rf {self.grf_nyquist:.6g}, G_rd {num(self.grd_nyquist)}; discrete at 0.99 pi/Ts: "
            f"G_rf {self.grf_near_nyquist_discrete:.6g}, G_rd {num(self.grd_near_nyquist_discrete)}",
            f"  min sigma_min(G_rf) on [0, {BAND_RADPS}] rad/s = {pair(self.grf_band_min)}",
            f"  fault-to-delay: ||G_rf||inf/||G_rd||inf = {num(self.fault_to_delay_hinf)}, "
            f"band J = {num(self.fault_to_delay_band)}",
            f"  LIDAR noise to residual ||G_ry||inf = {pair(self.noise_gain_hinf)}",
            "  true-delay mismatch gain (m/N): "
            + ", ".join(f"tau={k}: {v:.4g}" for k, v in self.delay_mismatch_gain.items()),
        ]
        return "\n".join(lines)


@dataclass(frozen=True)
class Design:
    """A residual generator (14): continuous matrices, its Tustin discretisation and its report.

    The generator has input ``(u, y)`` (6,) — u the LVLH force (N), y = -y_m the position (m) —
    state z_e (n,) and output r (3,) m:

        ż_e = (Â0 - L Ĉ) z_e + B̂ u + L y,   r = W (y - Ĉ z_e)       (14)

    and in discrete time z(k+1) = Φ z(k) + Γ (u(k), y(k)), r(k) = C_r z(k) + D_r (u(k), y(k)).
    """

    kind: str
    ts_s: float
    mass_kg: float
    mean_motion_radps: float
    thruster_matrix: Array
    """M̄ (3, 8), body frame, N per unit open rate."""
    A_obs: Array
    """Â_c = Â0 - L Ĉ, (n, n)."""
    B_u: Array
    """B̂, (n, 3)."""
    C_model: Array
    """Ĉ, (3, n)."""
    L: Array
    W: Array
    Ef: Array
    Ed: Array | None
    A_model: Array
    """Â0 (or A for the plain design), (n, n)."""
    cont: tuple[Array, Array, Array, Array]
    """(A, B, C, D) of (14) with inputs (u, y)."""
    disc: tuple[Array, Array, Array, Array]
    """(Φ, Γ, C_r, D_r), Tustin at ``ts_s``."""
    eigenstructure: EigenstructureResult
    report: DesignReport

    @functools.cached_property
    def fault_response(self) -> Array:
        """Markov parameters h_n (L, 3, n_f) of the fault error system (16), m per N
        (:func:`~msr_fdi_node.isolation.fault_impulse_response`), the direction rule's deficit model. Stored
        with the design (:func:`cached_design`): 0.1 s to compute and 0.7 s of scipy.signal import at every
        FDI node's start otherwise."""
        return fault_impulse_response(self.cont[0], self.Ef, self.W @ self.C_model, self.ts_s)


def _residual_generator(A0: Array, B: Array, C: Array, L: Array, W: Array) -> tuple[Array, Array, Array, Array]:
    Ac = A0 - L @ C
    n_y = C.shape[0]
    return Ac, np.hstack([B, L]), -W @ C, np.hstack([np.zeros((W.shape[0], B.shape[1])), W @ np.eye(n_y)])


def _tustin(sys: tuple[Array, Array, Array, Array], ts: float) -> tuple[Array, Array, Array, Array]:
    """(A, B, C, D) of the Tustin (bilinear) discretisation at ``ts`` s, without prewarping; the same as
    ``control.c2d(sys, ts, 'tustin')`` (tested), without python-control's import at every FDI node start."""
    from scipy.signal import cont2discrete  # design time only: 0.7 s of every FDI node's start otherwise

    Ad, Bd, Cd, Dd, _ = cont2discrete(sys, ts, method="bilinear")
    return Ad, Bd, Cd, Dd


def _match(expected: Array, computed: Array) -> Array:
    out = match_eigenvalues(expected, computed)
    return out.real if np.max(np.abs(out.imag)) < 1e-9 else out


def _delay_mismatch(
    Ac: Array, Ef: Array, H: Array, tau0: float | None, taus: list[float], ts: float
) -> dict[str, float]:
    w = np.linspace(0.0, np.pi / ts, 800)
    g = sigma_batch(Ac, Ef, H, None, 1j * w)[:, 0]
    p0 = np.ones_like(w, dtype=complex) if tau0 is None else (1 - 0.5 * tau0 * 1j * w) / (1 + 0.5 * tau0 * 1j * w)
    return {f"{t:.3f}": float(np.max(g * np.abs(np.exp(-1j * w * t) - p0))) for t in taus}


def _build(
    kind: str,
    criterion: str,
    inputs: DesignInputs,
    A0: Array,
    B: Array,
    C: Array,
    Ef: Array,
    Ed: Array | None,
    tau0: float | None,
    eigenvalues: Array,
    W: Array,
) -> Design:
    ts = inputs.ts_s
    es = assign_left_eigenstructure(A0, C, eigenvalues, W @ C)
    cont = _residual_generator(A0, B, C, es.L, W)
    disc = _tustin(cont, ts)
    Ac = cont[0]
    H = W @ C
    expected = (1 + es.achieved * ts / 2) / (1 - es.achieved * ts / 2)
    disc_eig = _match(expected, np.linalg.eigvals(disc[0]))
    # error systems (16), (17), continuous and Tustin-discretised
    fd = _tustin((Ac, Ef, H, np.zeros((3, Ef.shape[1]))), ts)
    nyq_d = np.exp(1j * 0.99 * np.pi)
    grf_dc = float(sigma_batch(Ac, Ef, H, None, np.array([0j]))[0, 0])
    grf_nyq = float(sigma_batch(Ac, Ef, H, None, np.array([1j * np.pi / ts]))[0, 0])
    grf_nyq_d = float(sigma_batch(*fd, np.array([nyq_d]))[0, 0])
    grf_hinf = hinf_norm(Ac, Ef, H)
    grf_hinf_d = hinf_norm(*fd, dt=ts)
    band = band_min_sigma(Ac, Ef, H, None, BAND_RADPS)
    if Ed is not None:
        dd = _tustin((Ac, Ed, H, np.zeros((3, Ed.shape[1]))), ts)
        grd_hinf = hinf_norm(Ac, Ed, H)
        grd_hinf_d = hinf_norm(*dd, dt=ts)
        grd_dc = float(sigma_batch(Ac, Ed, H, None, np.array([0j]))[0, 0])
        grd_nyq = float(sigma_batch(Ac, Ed, H, None, np.array([1j * np.pi / ts]))[0, 0])
        grd_nyq_d = float(sigma_batch(*dd, np.array([nyq_d]))[0, 0])
        ratio = grf_hinf[0] / grd_hinf[0]
        ratio_band = band[0] / grd_hinf[0]
        c_ed = float(np.max(np.abs(C @ Ed)))
    else:
        grd_hinf = grd_hinf_d = None
        grd_dc = grd_nyq = grd_nyq_d = ratio = ratio_band = c_ed = None
    noise = hinf_norm(Ac, es.L, -H, W)
    tau_nom, tau_var = inputs.delay_nominal_s, inputs.delay_variation_bound_s
    taus = [tau_nom - tau_var, tau_nom, tau_nom + tau_var]
    report = DesignReport(
        kind=kind,
        criterion=criterion,
        ts_s=ts,
        tau0_s=tau_nom,
        assigned=es.assigned,
        achieved=es.achieved,
        discrete_expected=expected,
        discrete_achieved=disc_eig,
        wanted_distances=es.distances,
        cond_p=es.cond_p,
        L_max_abs=float(np.max(np.abs(es.L))),
        c_ed_max_abs=c_ed,
        grf_hinf=grf_hinf,
        grd_hinf=grd_hinf,
        grf_hinf_discrete=grf_hinf_d,
        grd_hinf_discrete=grd_hinf_d,
        grf_dc=grf_dc,
        grd_dc=grd_dc,
        grf_nyquist=grf_nyq,
        grd_nyquist=grd_nyq,
        grf_near_nyquist_discrete=grf_nyq_d,
        grd_near_nyquist_discrete=grd_nyq_d,
        grf_band_min=band,
        fault_to_delay_hinf=ratio,
        fault_to_delay_band=ratio_band,
        noise_gain_hinf=noise,
        delay_mismatch_gain=_delay_mismatch(Ac, Ef, H, tau0, taus, ts),
    )
    return Design(
        kind=kind,
        ts_s=ts,
        mass_kg=inputs.mass_kg,
        mean_motion_radps=inputs.mean_motion_radps,
        thruster_matrix=thruster_matrix(inputs.thrust_n, np.array(inputs.directions_body)),
        A_obs=Ac,
        B_u=B,
        C_model=C,
        L=es.L,
        W=W,
        Ef=Ef,
        Ed=Ed,
        A_model=A0,
        cont=cont,
        disc=disc,
        eigenstructure=es,
        report=report,
    )


def _augmented(inputs: DesignInputs) -> AugmentedModel:
    A, B, C = cw_model(inputs.mean_motion_radps, inputs.mass_kg)
    return pade_augmentation(A, B, C, inputs.delay_nominal_s)


def paper_design(inputs: DesignInputs, eigenvalues: Array | None = None) -> Design:
    """The paper's design, section 2.3 and 3.2.1, with the inputs' (or the given) 9 eigenvalues."""
    am = _augmented(inputs)
    lam = np.asarray(inputs.eigenvalues if eigenvalues is None else eigenvalues, dtype=float)
    W = residual_weighting(am.C, am.Ed)  # eq. (21), W1 = I3
    return _build(
        "paper",
        "scenario eigenvalues, wanted left eigenvectors = rows of H = W C (eqs. 21-25)",
        inputs,
        am.A0,
        am.B,
        am.C,
        am.Ef,
        am.Ed,
        am.tau0_s,
        lam,
        W,
    )


def plain_design(inputs: DesignInputs) -> Design:
    """Observer on the 6-state model (29) without Padé augmentation, first six scenario eigenvalues."""
    A, B, C = cw_model(inputs.mean_motion_radps, inputs.mass_kg)
    lam = np.asarray(inputs.eigenvalues[:6], dtype=float)
    return _build(
        "plain",
        "no Pade augmentation (6 states), first six scenario eigenvalues, same eigenstructure routine",
        inputs,
        A,
        B,
        C,
        B,
        None,
        None,
        lam,
        np.eye(3),
    )


def group_eigenvalues(bases: Array) -> Array:
    """Nine eigenvalues g_k (1, 1 + s, 1 + 2s), k = 1..3, s = GROUP_SPACING, from three bases (rad/s)."""
    b = np.asarray(bases, dtype=float).ravel()
    return np.concatenate([g * (1.0 + GROUP_SPACING * np.arange(3)) for g in b])


def improved_criterion(inputs: DesignInputs, eigenvalues: Array) -> tuple[float, float, float]:
    """(J, ‖G_ry‖∞, cond P) of the augmented design with the given eigenvalues (see IMPROVED_CRITERION)."""
    am = _augmented(inputs)
    es = assign_left_eigenstructure(am.A0, am.C, eigenvalues, am.C)
    Ac = am.A0 - es.L @ am.C
    grd = hinf_norm(Ac, am.Ed, am.C, n_grid=300)[0]
    band = band_min_sigma(Ac, am.Ef, am.C, None, BAND_RADPS, n_grid=60)[0]
    noise = hinf_norm(Ac, es.L, -am.C, np.eye(3), n_grid=300)[0]
    return band / grd, noise, es.cond_p


def optimise_eigenvalues(inputs: DesignInputs, max_evaluations: int = 400) -> tuple[Array, dict[str, float]]:
    """Deterministic Nelder-Mead search of the improved design's eigenvalues (IMPROVED_CRITERION).

    Returns
    -------
    eigenvalues : (9,) ndarray
        rad/s, real, in IMPROVED_INTERVAL.
    info : dict
        ``J_paper``, ``J``, ``noise_paper``, ``noise``, ``evaluations``.
    """
    lam0 = np.asarray(inputs.eigenvalues, dtype=float)
    j_paper, noise_paper, _ = improved_criterion(inputs, lam0)
    lo, hi = np.log(-IMPROVED_INTERVAL[1]), np.log(-IMPROVED_INTERVAL[0] / (1 + 2 * GROUP_SPACING))

    def cost(p: Array) -> float:
        if np.any(p < lo) or np.any(p > hi):
            return 1e3
        try:
            j, noise, cond = improved_criterion(inputs, group_eigenvalues(-np.exp(p)))
        except (ValueError, np.linalg.LinAlgError):
            return 1e3
        penalty = 10.0 * max(0.0, noise / noise_paper - 1.0) + (1.0 if cond > 1e10 else 0.0)
        return -j + penalty

    from scipy.optimize import minimize  # design time only: 0.6 s of every FDI node's start otherwise

    starts = np.log(-lam0[[0, 3, 6]])
    best = minimize(
        cost, starts, method="Nelder-Mead", options={"maxfev": max_evaluations, "xatol": 1e-4, "fatol": 1e-7}
    )
    lam = group_eigenvalues(-np.exp(best.x))
    j, noise, _ = improved_criterion(inputs, lam)
    info = {"J_paper": j_paper, "J": j, "noise_paper": noise_paper, "noise": noise, "evaluations": float(best.nfev)}
    return lam, info


def improved_design(inputs: DesignInputs) -> Design:
    """Remark 1: the paper's procedure with eigenvalues that maximise the fault-to-delay gap."""
    lam, info = optimise_eigenvalues(inputs)
    am = _augmented(inputs)
    W = residual_weighting(am.C, am.Ed)
    crit = (
        IMPROVED_CRITERION
        + f"; achieved J = {info['J']:.4f} vs paper J = {info['J_paper']:.4f}, ||G_ry||inf = {info['noise']:.3f} "
        f"vs paper {info['noise_paper']:.3f} ({int(info['evaluations'])} evaluations)"
    )
    return _build("improved", crit, inputs, am.A0, am.B, am.C, am.Ef, am.Ed, am.tau0_s, lam, W)


def make_design(inputs: DesignInputs) -> Design:
    """The design named by ``inputs.kind``."""
    return {"paper": paper_design, "improved": improved_design, "plain": plain_design}[inputs.kind](inputs)


DESIGN_CACHE = CACHE_DIR / "designs"
"""Designs kept on disk beside the compiled cores, so a change of any core's source (this module's
included) starts an empty folder: a stored design is never older than the code that made it."""


def _stored_path(inputs: DesignInputs) -> Path:
    key = hashlib.sha256(repr(inputs).encode()).hexdigest()[:32]  # repr: floats round-trip exactly
    return DESIGN_CACHE / f"{inputs.kind}-{key}.pickle"


def _load_stored(inputs: DesignInputs) -> Design | None:
    """The design stored for ``inputs``; None if there is none or the file cannot be read back as one."""
    try:
        with _stored_path(inputs).open("rb") as f:
            stored_inputs, design = pickle.load(f)
    except Exception:  # a missing, truncated or foreign file is recomputed, whatever the error
        return None
    return design if stored_inputs == inputs and isinstance(design, Design) else None


def _store(inputs: DesignInputs, design: Design) -> None:
    """Write the design for the next process; a full disk or a read-only checkout only costs the recomputation."""
    path = _stored_path(inputs)
    written: Path | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.")
        written = Path(name)
        with os.fdopen(fd, "wb") as f:
            pickle.dump((inputs, design), f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(written, path)  # atomic: two processes designing at once each leave a whole file
    except OSError:
        if written is not None:
            written.unlink(missing_ok=True)


@functools.lru_cache(maxsize=16)
def cached_design(inputs: DesignInputs) -> Design:
    """:func:`make_design` memoised on its inputs, in this process and on disk (:data:`DESIGN_CACHE`).

    The improved design takes 2-4 s; every FDI node, campaign worker and study would otherwise pay it at start.
    Seeds, faults and noise levels of a campaign do not enter :class:`DesignInputs`, so they share one design.
    """
    design = _load_stored(inputs)
    if design is None:
        design = make_design(inputs)
        design.fault_response  # noqa: B018 -- computed before it is stored, so that no later process computes it
        _store(inputs, design)
    return design
