"""``msr-fdi-design``: the FDI designs of a scenario side by side, as a markdown table.

The paper's design (section 2.3), the improved one (Remark 1) and, for reference, a plain
observer without the Padé augmentation; every figure is computed from the design, none is typed in.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from msr_common.cli_args import Parser, existing_file, override
from msr_common.scenario import ScenarioError, load_scenario
from msr_fdi_node.design import (
    BAND_RADPS,
    DesignReport,
    design_inputs,
    improved_design,
    paper_design,
    plain_design,
)

DECOUPLING_TOL = 1e-9
"""Below this, a distance of (24) counts as 0 and ‖G_rd‖∞ / ‖G_rf‖∞ as no delay gain (rounding level of the
design's computations; the designs here are at 0.89 and 0.2-0.4)."""


def pade_filter_gain(tau0_s: float, w_radps: float) -> float:
    """|φ(jω)| of φ(s) = -(4/τ0) s / (s + 2/τ0), the filter with G_rd = G_rf φ for every L and W.

    The delay input of (12) reaches the residual as the fault of (16) through φ (derivation in
    tests/fdi/test_fdi_delay_identity.py): |φ(jω)| = (4/τ0) ω / sqrt(ω² + (2/τ0)²).
    """
    return 4.0 / tau0_s * w_radps / float(np.hypot(w_radps, 2.0 / tau0_s))


def band_criterion_bound(report: DesignReport) -> float | None:
    """The largest band criterion J = min_{ω<=ω_b} σ_min(G_rf) / ‖G_rd‖∞ any gain L and weight W can reach.

    ‖G_rd‖∞ >= |φ(jω_b)| σ_max(G_rf(jω_b)) >= |φ(jω_b)| min_{ω<=ω_b} σ_min(G_rf(jω)), so J <= 1/|φ(jω_b)|,
    whatever the eigenvalues: the bound of Remark 1's freedom on this model. None without Ê_d (plain design).
    """
    return None if report.grd_hinf is None else 1.0 / pade_filter_gain(report.tau0_s, BAND_RADPS)


def decoupled(report: DesignReport) -> bool | None:
    """Whether G_rd = 0 of Theorem 1 is reached, from the report's numbers; None without Ê_d.

    Reached means both: every wanted left eigenvector lies in its assignable subspace (distance (24)
    at most :data:`DECOUPLING_TOL`), and the delay gain vanishes, ‖G_rd‖∞ <= DECOUPLING_TOL ‖G_rf‖∞.
    """
    if report.grd_hinf is None:
        return None
    assignable = report.wanted_distances.size == 0 or float(np.max(report.wanted_distances)) <= DECOUPLING_TOL
    return assignable and report.grd_hinf[0] <= DECOUPLING_TOL * report.grf_hinf[0]


def _g(x: float | None, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


def _bound(report: DesignReport) -> str:
    bound = band_criterion_bound(report)
    if bound is None or report.fault_to_delay_band is None:
        return "-"
    return f"{bound:.4f} ({report.fault_to_delay_band / bound:.1%})"


def rows(reports: dict[str, DesignReport]) -> list[tuple[str, list[str]]]:
    r = list(reports.values())
    eig = [", ".join(f"{v:.3g}" for v in sorted(np.real(x.achieved))) for x in r]
    return [
        ("observer eigenvalues (rad/s)", eig),
        (
            "max distance of wanted left eigenvector from span{K_i} (0 = exact decoupling)",
            [_g(float(np.max(x.wanted_distances)) if x.wanted_distances.size else None, ".3f") for x in r],
        ),
        ("max \\|C Ê_d\\| (eq. 20)", [_g(x.c_ed_max_abs) for x in r]),
        ("cond(P) (eq. 25)", [_g(x.cond_p, ".2e") for x in r]),
        ("‖G_rf‖∞ (m/N) at ω (rad/s)", [f"{x.grf_hinf[0]:.4g} at {x.grf_hinf[1]:.3g}" for x in r]),
        (
            "‖G_rd‖∞ at ω (rad/s)",
            ["-" if x.grd_hinf is None else f"{x.grd_hinf[0]:.4g} at {x.grd_hinf[1]:.3g}" for x in r],
        ),
        ("DC gain G_rf / G_rd", [f"{x.grf_dc:.4g} / {_g(x.grd_dc, '.1e')}" for x in r]),
        ("gain at π/Ts, G_rf / G_rd", [f"{x.grf_nyquist:.2e} / {_g(x.grd_nyquist, '.2e')}" for x in r]),
        ("fault-to-delay ratio ‖G_rf‖∞ / ‖G_rd‖∞", [_g(x.fault_to_delay_hinf, ".3f") for x in r]),
        ("band criterion min σ_min(G_rf) / ‖G_rd‖∞ on [0, 0.5] rad/s", [_g(x.fault_to_delay_band, ".4f") for x in r]),
        (
            "its bound for any L, W: 1/\\|φ(jω_b)\\| (G_rd = G_rf φ), and the share reached",
            [_bound(x) for x in r],
        ),
        ("G_rd = 0 (Theorem 1)", [{None: "-", True: "reached", False: "not reached"}[decoupled(x)] for x in r]),
        ("LIDAR noise to residual ‖G_ry‖∞", [f"{x.noise_gain_hinf[0]:.4g}" for x in r]),
        (
            "residual per N of input mismatch, true delay τ₀ ± δ̄ (m/N)",
            [", ".join(f"{v:.2e}" for v in x.delay_mismatch_gain.values()) or "-" for x in r],
        ),
    ]


def markdown(reports: dict[str, DesignReport]) -> str:
    lines = ["| | " + " | ".join(reports) + " |", "|---|" + "---|" * len(reports)]
    lines += [f"| {name} | " + " | ".join(vals) + " |" for name, vals in rows(reports)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="msr-fdi-design", description=__doc__.split("\n")[0])
    p.add_argument("scenario", type=existing_file, nargs="?", default=Path("scenarios/stuck_open.yaml"))
    p.add_argument("--set", dest="overrides", action="append", type=override, default=[], metavar="KEY=VALUE")
    p.add_argument("--text", action="store_true", help="print the full design reports instead")
    args = p.parse_args(argv)
    try:
        s = load_scenario(args.scenario, overrides=args.overrides)
    except ScenarioError as err:
        print(f"msr-fdi-design: {err}", file=sys.stderr)
        return 2
    inputs = design_inputs(s)
    designs = {
        "paper": paper_design(inputs),
        "improved": improved_design(inputs),
        "plain (no Padé)": plain_design(inputs),
    }
    if args.text:
        print("\n\n".join(d.report.text() for d in designs.values()))
    else:
        print(markdown({k: d.report for k, d in designs.items()}))
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
