"""Synthetic closed-loop data for checking the FDI on the linear model (29) (no ROS, no simulator).

The truth is the CW model (29) driven by the *delayed* thruster forces (true delay
τ(t) = τ0 + δ̄ sin(2π t / period), the command of period k acting from kTs + τ), with
uniform LIDAR noise, attitudes held at LVLH alignment, and a simple PD translation
controller whose force is allocated to the 8 thrusters as u = clip(u_base + M̄⁺ F, 0, 1)
(the base rate gives zero net force for the reference layout, whose directions sum to zero,
and keeps every thruster active as attitude pulses would). A stuck-open fault holds one
thruster at rate 1 from ``fault_onset_s``. The controller then drives the faulty thruster's
command towards 0, which is what the cross-correlation test (33) picks up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from msr_common.samples import CommandSample, NavSample

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SyntheticRun:
    """Samples of one synthetic run: ``navs[k]`` and ``commands[k]`` share the time k Ts."""

    navs: list[NavSample]
    commands: list[CommandSample]
    truth: Array
    """(n_steps, 6) true state at each sample time."""


def simulate_linear(
    A: Array,
    mass_kg: float,
    M_bar: Array,
    n_steps: int,
    ts_s: float = 0.1,
    tau0_s: float = 0.1,
    delay_variation_s: float = 0.03,
    delay_period_s: float = 13.0,
    lidar_noise_m: float = 0.002,
    fault_thruster: int = 0,
    fault_onset_s: float = np.inf,
    bandwidth_radps: float = 0.3,
    base_rate: float = 0.1,
    substeps: int = 20,
    seed: int = 0,
    x0: Array | None = None,
) -> SyntheticRun:
    """Simulate the linear model (29) with delayed thrust, noise and an optional stuck-open thruster.

    Parameters
    ----------
    A : (6, 6) CW state matrix (eq. 29).
    mass_kg : chaser mass, kg.
    M_bar : (3, 8) thruster matrix, N (body = LVLH here).
    n_steps : number of control periods.
    fault_thruster : 1..8, 0 for a fault-free run.
    fault_onset_s : fault start, s.
    bandwidth_radps : PD controller bandwidth (damping 0.9) towards the origin-bound reference.
    seed : noise seed.
    """
    rng = np.random.default_rng(seed)
    dt = ts_s / substeps
    Phi = expm(np.block([[A, np.eye(6)], [np.zeros((6, 12))]]) * dt)
    Ad, Gd = Phi[:6, :6], Phi[:6, 6:]
    B = np.vstack([np.zeros((3, 3)), np.eye(3)]) / mass_kg
    pinv = np.linalg.pinv(M_bar)
    x = np.array([-20.0, 0.0, 0.0, 0.02, 0.0, 0.0]) if x0 is None else np.asarray(x0, dtype=float).copy()
    q = np.array([0.0, 0.0, 0.0, 1.0])
    cmds: list[Array] = []
    navs, commands, truth = [], [], []
    zeta = 0.9
    for k in range(n_steps):
        t = k * ts_s
        truth.append(x.copy())
        y_m = -x[:3] + rng.uniform(-lidar_noise_m, lidar_noise_m, 3)
        v_ref = np.array([0.02, 0.0, 0.0])
        force = mass_kg * (
            -(bandwidth_radps**2) * (x[:3] - np.array([-20.0 + 0.02 * t, 0.0, 0.0]))
            - 2 * zeta * bandwidth_radps * (x[3:] - v_ref)
        )
        u = np.clip(base_rate + pinv @ force, 0.0, 1.0)
        cmds.append(u)
        navs.append(NavSample(t_s=t + ts_s, measurement_t_s=t, lidar_position_m=y_m, q_chaser=q, q_target=q))
        commands.append(
            CommandSample(
                t_s=t,
                open_rates=u,
                on_times_s=u * ts_s,
                delay_s=tau0_s,
                rise_times_s=np.zeros(8),
                force_body_n=force,
                torque_body_nm=np.zeros(3),
            )
        )
        for s in range(substeps):
            tt = t + s * dt
            tau = tau0_s + delay_variation_s * np.sin(2 * np.pi * tt / delay_period_s)
            kd = int(np.floor((tt - tau) / ts_s + 1e-9))
            ud = cmds[kd].copy() if 0 <= kd < len(cmds) else np.zeros(M_bar.shape[1])
            if fault_thruster and tt >= fault_onset_s:
                ud[fault_thruster - 1] = 1.0
            x = Ad @ x + Gd @ (B @ (M_bar @ ud))
    return SyntheticRun(navs=navs, commands=commands, truth=np.array(truth))
