"""Differential perturbations between chaser and target against analytic estimates.

Separation 20 m (the start of the approach). Estimates and the factors they are held to:

- two-body: the CW tidal term n² (3 (r̂·Δ) r̂ - Δ); second-order remainder <= 3 n² Δ²/a,
  i.e. relative 3 Δ/a ≈ 1.5e-5.
- J2: at the equator, the exact gradient of the J2 acceleration gives
  6, -1.5 and -4.5 J2 (R/a)² n² Δ for a separation along inertial x (radial), y, z (relative
  remainder ~ 5 Δ/a). Elsewhere, |Δa| is within a factor 2.5 of 3 J2 (R/a)² n² Δ for radial
  and cross-track separations (measured range 1.38-2.0) and below 2.5 times it along-track.
- drag: 0.5 rho v² [(Cd A/m)_c - (Cd A/m)_t], v the inertial speed. The co-rotating atmosphere
  changes the relative speed by at most ω_Mars a (276 m/s of 3136 m/s), so the ratio lies
  within [(1 - ω a/v)², (1 + ω a/v)²] = [0.83, 1.19].
- SRP: P Cr ΔA/m exactly (both lit), zero in the cylindrical shadow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import ReferenceModel

from msr_common.cw import mean_motion
from msr_common.scenario import load_scenario
from msr_dynamics_node import environment as env
from msr_dynamics_node import frames
from msr_dynamics_node.world import derivative, derivative_parameters, initial_state

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SEPARATION_M = 20.0


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIOS / "fault_free.yaml")


def target_state(scenario, u_deg=0.0):
    orb = scenario.orbit.model_copy(update={"argument_of_latitude_deg": u_deg})
    return frames.circular_orbit_state(orb, scenario.mars.gm_m3ps2, scenario.mars.equatorial_radius_m)


def test_two_body_differential_is_the_cw_tidal_term(scenario):
    gm = scenario.mars.gm_m3ps2
    r, v = target_state(scenario, 30.0)
    a = np.linalg.norm(r)
    n = mean_motion(gm, a)
    R = frames.lvlh_dcm(r, v)
    rhat = r / a
    for axis in range(3):
        d = SEPARATION_M * R[:, axis]
        da = env.two_body_acceleration(r + d, gm) - env.two_body_acceleration(r, gm)
        tidal = n**2 * (3 * (rhat @ d) * rhat - d)
        assert np.linalg.norm(da - tidal) <= 1.01 * 3 * n**2 * SEPARATION_M**2 / a  # (1 + O(Δ/a))


def test_j2_differential_matches_gradient_and_estimate(scenario):
    m = scenario.mars
    gm, Rm, j2 = m.gm_m3ps2, m.equatorial_radius_m, m.j2
    r, _ = target_state(scenario, 0.0)  # on the equator, along inertial +x
    a = np.linalg.norm(r)
    n = mean_motion(gm, a)
    unit = j2 * (Rm / a) ** 2 * n**2 * SEPARATION_M
    for axis, coeff in ((0, 6.0), (1, -1.5), (2, -4.5)):
        d = np.zeros(3)
        d[axis] = SEPARATION_M
        da = env.j2_acceleration(r + d, gm, Rm, j2) - env.j2_acceleration(r, gm, Rm, j2)
        assert da[axis] == pytest.approx(coeff * unit, rel=5 * SEPARATION_M / a)
        off = np.delete(da, axis)
        assert np.all(np.abs(off) < 1e-4 * abs(coeff * unit))
    estimate = 3 * unit
    for u in (0.0, 45.0, 90.0, 200.0):
        r, v = target_state(scenario, u)
        R = frames.lvlh_dcm(r, v)
        for axis in range(3):
            d = SEPARATION_M * R[:, axis]
            da = env.j2_acceleration(r + d, gm, Rm, j2) - env.j2_acceleration(r, gm, Rm, j2)
            ratio = np.linalg.norm(da) / estimate
            assert ratio < 2.5
            if axis != 0:  # along-track separations can see almost no gradient at high latitude
                assert ratio > 1 / 2.5


def test_drag_differential_matches_dynamic_pressure_estimate(scenario):
    m = scenario.mars
    model = env.MarsEnvironment.of(scenario.mars, scenario.perturbations)
    tgt = env.BallisticCoefficients.of(scenario.target)
    chs = env.BallisticCoefficients.of(scenario.chaser)
    r, v = target_state(scenario, 0.0)
    R = frames.lvlh_dcm(r, v)
    d = -SEPARATION_M * R[:, 0]  # chaser 20 m behind on V-bar
    da = model.drag(r + d, v, chs) - model.drag(r, v, tgt)
    speed = np.linalg.norm(v)
    rho = m.atmosphere.reference_density_kgpm3  # the orbit is at the reference altitude
    estimate = 0.5 * rho * speed**2 * (chs.drag_m2pkg - tgt.drag_m2pkg)
    ratio = np.linalg.norm(da) / abs(estimate)
    k = env.MARS_ROTATION_RATE_RADPS * np.linalg.norm(r) / speed
    assert (1 - k) ** 2 <= ratio <= (1 + k) ** 2
    # the target (larger Cd A/m) is braked harder: the chaser gains along +V-bar relative to it
    assert (da @ R[:, 0]) / np.linalg.norm(da) > 0.99
    assert abs(estimate) == pytest.approx(5.7e-9, rel=0.05)  # the reference size, m/s²
    # a still atmosphere gives the estimate to the density change over 20 m (exp(-20/H) - 1 ~ 7e-4)
    still_c = env.drag_acceleration(r + d, v, rho, chs.drag_m2pkg, 0.0)
    still = still_c - env.drag_acceleration(r, v, rho, tgt.drag_m2pkg, 0.0)
    assert np.linalg.norm(still) == pytest.approx(abs(estimate), rel=1e-3)


def test_srp_differential_and_shadow(scenario):
    m = scenario.mars
    model = env.MarsEnvironment.of(scenario.mars, scenario.perturbations)
    tgt = env.BallisticCoefficients.of(scenario.target)
    chs = env.BallisticCoefficients.of(scenario.chaser)
    sun = np.array(m.sun_direction_inertial)
    r, _ = target_state(scenario, 0.0)  # sub-solar side: lit
    da = model.srp(r + 20.0, chs) - model.srp(r, tgt)
    expected = -m.solar_pressure_npm2 * (chs.srp_m2pkg - tgt.srp_m2pkg) * sun
    np.testing.assert_allclose(da, expected, rtol=1e-12)
    assert np.linalg.norm(expected) == pytest.approx(1.04e-8, rel=0.02)
    behind = -np.linalg.norm(r) * sun
    assert env.in_cylindrical_shadow(behind, sun, m.equatorial_radius_m)
    assert np.all(model.srp(behind, chs) == 0.0)
    side = behind + 1.01 * m.equatorial_radius_m * np.array([0.0, 1.0, 0.0])  # behind Mars but outside the cylinder
    assert not env.in_cylindrical_shadow(side, sun, m.equatorial_radius_m)
    assert not env.in_cylindrical_shadow(np.linalg.norm(r) * sun, sun, m.equatorial_radius_m)


def test_switches_turn_each_perturbation_off(scenario):
    off = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=["perturbations.j2=false", "perturbations.drag=false", "perturbations.srp=false"],
    )
    model = env.MarsEnvironment.of(off.mars, off.perturbations)
    chs = env.BallisticCoefficients.of(off.chaser)
    r, v = target_state(off, 10.0)
    np.testing.assert_array_equal(model.acceleration(r, v, chs), env.two_body_acceleration(r, off.mars.gm_m3ps2))
    on = env.MarsEnvironment.of(scenario.mars, scenario.perturbations)
    assert np.linalg.norm(on.acceleration(r, v, chs) - model.acceleration(r, v, chs)) > 1e-3  # J2 dominates


@pytest.mark.parametrize("switches", [(True, True, True), (False, True, False), (True, False, True)])
def test_world_derivative_matches_reference_model(switches):
    j2, drag, srp = switches
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            f"perturbations.j2={str(j2).lower()}",
            f"perturbations.drag={str(drag).lower()}",
            f"perturbations.srp={str(srp).lower()}",
            "mars.atmosphere.reference_density_kgpm3=1.0e-9",  # drag made visible against J2
            "chaser.inertia_kgm2=[1500.0, 1800.0, 2100.0]",
        ],
    )
    params = derivative_parameters(
        env.MarsEnvironment.of(s.mars, s.perturbations),
        env.BallisticCoefficients.of(s.target),
        env.BallisticCoefficients.of(s.chaser),
        s.chaser.inertia_kgm2,
    )
    ref = ReferenceModel(s)
    rng = np.random.default_rng(7)
    for _ in range(5):
        st = initial_state(s.orbit, s.mars.gm_m3ps2, s.mars.equatorial_radius_m, s.chaser.initial)
        st[6:12] += rng.normal(size=6) * [20, 20, 20, 0.02, 0.02, 0.02]
        q = rng.normal(size=4)
        st[12:16] = q / np.linalg.norm(q)
        st[16:19] = rng.normal(size=3) * 0.05
        force = rng.normal(size=3) * 30
        torque = rng.normal(size=3) * 20
        fast = np.empty(19)
        derivative(st, params, np.concatenate((force / s.chaser.mass_kg, torque)), fast)
        slow = ref.derivative(ReferenceModel.from_world_state(st), force, torque)
        # fast carries the chaser as offsets: its derivative is the difference of the absolute ones
        np.testing.assert_allclose(fast[0:6], slow[0:6], rtol=1e-14, atol=1e-18)
        np.testing.assert_allclose(fast[6:9], slow[6:9] - slow[0:3], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fast[9:12], slow[9:12] - slow[3:6], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(fast[12:19], slow[12:19], rtol=1e-12, atol=1e-17)
