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
from msr_fdi_node.design import DesignReport, design_inputs, improved_design, paper_design, plain_design


def _g(x: float | None, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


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
