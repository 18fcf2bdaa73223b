"""Unperturbed, unforced relative motion against the Clohessy-Wiltshire closed form.

Closed form in the frame of eq. (29) (x V-bar, y -H-bar, z R-bar), Fehse, "Automated
Rendezvous and Docking of Spacecraft" (CUP 2003), eq. (3.25) with no forcing::

    x(t) = (4 ẋ0/n - 6 z0) sin nt - (2 ż0/n) cos nt + (6 n z0 - 3 ẋ0) t + x0 + 2 ż0/n
    y(t) = y0 cos nt + (ẏ0/n) sin nt
    z(t) = (2 ẋ0/n - 3 z0) cos nt + (ż0/n) sin nt + 4 z0 - 2 ẋ0/n

Tolerance. The CW equations drop the second-order part of the relative gravity, whose size
is at most 3 n² ρ²/a for a separation ρ (the radial term of μ/(a+ρ)²). Driven by an
acceleration bounded by δa, the CW response grows at most like the along-track secular
term 1.5 δa t² (constant along-track acceleration), so over one period T

    |error| <= 3 n² ρ_max²/a · 1.5 T² = 4.5 (2π)² ρ_max²/a ≈ 178 ρ_max²/a.

With ρ_max ≈ 26 m this is about 3 cm. The integration error (RK4, h = 2 s, n h = 1.7e-3)
is far below it. The residual is checked to be nonlinearity by halving the initial state:
a quadratic error drops by 4.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from msr_common.cw import mean_motion
from msr_common.scenario import load_scenario
from msr_dynamics_node.pulses import idle_command
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def cw_closed_form(t: np.ndarray, r0: np.ndarray, v0: np.ndarray, n: float) -> np.ndarray:
    x0, y0, z0 = r0
    vx0, vy0, vz0 = v0
    s, c = np.sin(n * t), np.cos(n * t)
    x = (4 * vx0 / n - 6 * z0) * s - 2 * vz0 / n * c + (6 * n * z0 - 3 * vx0) * t + x0 + 2 * vz0 / n
    y = y0 * c + vy0 / n * s
    z = (2 * vx0 / n - 3 * z0) * c + vz0 / n * s + 4 * z0 - 2 * vx0 / n
    return np.stack((x, y, z), axis=-1)


def run_unperturbed(r0, v0):
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            "perturbations.j2=false",
            "perturbations.drag=false",
            "perturbations.srp=false",
            "time.control_period_s=10.0",
            "time.integration_step_s=2.0",
            "time.duration_s=7400.0",
            "nav.latency_s=10.0",
            f"chaser.initial.position_lvlh_m=[{float(r0[0])!r}, {float(r0[1])!r}, {float(r0[2])!r}]",
            f"chaser.initial.velocity_lvlh_mps=[{float(v0[0])!r}, {float(v0[1])!r}, {float(v0[2])!r}]",
        ],
    )
    a = s.mars.equatorial_radius_m + s.orbit.altitude_m
    n = mean_motion(s.mars.gm_m3ps2, a)
    w = World.from_scenario(s, gravity_gradient=False)
    n_periods = math.ceil(2 * math.pi / n / s.time.control_period_s)
    t, pos = [], []
    for _ in range(n_periods + 1):
        tr = w.truth()
        t.append(tr.t_s)
        pos.append(tr.position_lvlh_m)
        w.apply(idle_command(w.t_s))
        w.advance()
    return np.array(t), np.array(pos), n, a


def test_free_motion_matches_clohessy_wiltshire_over_one_orbit():
    r0 = np.array([-20.0, 0.0, 0.0])
    v0 = np.array([2e-4, 5e-4, 1e-3])
    t, pos, n, a = run_unperturbed(r0, v0)
    assert t[-1] >= 2 * math.pi / n  # at least one orbit (≈ 7384 s)
    cw = cw_closed_form(t, r0, v0, n)
    rho_max = np.linalg.norm(pos, axis=1).max()
    tol = 4.5 * (2 * math.pi) ** 2 * rho_max**2 / a
    err = np.linalg.norm(pos - cw, axis=1).max()
    print(f"CW: rho_max={rho_max:.2f} m, max error {err:.3e} m, tolerance {tol:.3e} m")
    assert err < tol
    # the CW motion itself is metres: the comparison is not trivially small
    assert np.linalg.norm(cw - r0, axis=1).max() > 2.0

    # the residual is the quadratic nonlinearity: half the initial state, a quarter of the error
    _, pos_h, _, _ = run_unperturbed(r0 / 2, v0 / 2)
    err_h = np.linalg.norm(pos_h - cw_closed_form(t, r0 / 2, v0 / 2, n), axis=1).max()
    ratio = err / err_h
    print(f"CW: error ratio for half amplitude {ratio:.3f} (4 for a quadratic residual)")
    assert 3.5 < ratio < 4.5
