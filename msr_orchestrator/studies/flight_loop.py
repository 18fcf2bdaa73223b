"""The in-process flight as one compiled loop over the control steps, on the arrays of the graph's own cores.

Step k of the loop is step k of the node graph (:mod:`msr_orchestrator.studies.fast_path`): the dynamics'
truth at ``t_k`` (:func:`msr_dynamics_node.world.lvlh_truth`) -> the NAV sample published at ``t_k``
(:func:`msr_gnc_node.nav_model.sample_step`) -> through its message stamps -> the GNC command for
``[t_k, t_k + Ts)`` (:func:`msr_gnc_node.gnc.gnc_period`) -> through its stamp -> the dynamics takes it
(:func:`msr_dynamics_node.world.apply_command`) and integrates to ``t_{k+1}``
(:func:`msr_dynamics_node.world.advance_period`). These are the kernels :class:`~msr_dynamics_node.world.World`,
:class:`~msr_gnc_node.nav_model.NavModel` and :class:`~msr_gnc_node.gnc.Gnc` call once per message, on
those objects' own state arrays, so the loop gives their floats bit for bit.

The random draws of the run are made before the loop, from the objects' own streams, in bulk (the same
numbers as one draw per step): the NAV noise, and the modulator's delay and rise-time draws, which
advance every period, coasting included.

The loop stops where the objects would stop: when a core refuses its input (the Python side then raises
what the object's method raises, with that object's own raising helper), and when a pulse table or an
input history is full (the object grows it, with its own method, and the loop resumes at that phase of
that step).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations, wire
from msr_common.columns import CommandColumns, NavColumns
from msr_common.jit import njit
from msr_common.samples import FdirDecision
from msr_dynamics_node.world import APPLIED, NOT_APPLIED, PULSES_FULL, World, advance_period, apply_command, lvlh_truth
from msr_gnc_node.gnc import COASTED, NO_ROOM, STEP_OK, Gnc, gnc_period
from msr_gnc_node.nav_model import NAV_OK, ROW_SIZE, NavModel, raise_for_status, sample_step

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

NAV, GNC, WORLD = range(3)
"""Phases of a step, in order: the loop may resume at any of them."""
FLOWN, NAV_REFUSED, GNC_REFUSED, GNC_NO_ROOM, WORLD_REFUSED, WORLD_NO_ROOM = range(6)
"""Outcomes of :func:`flight_loop`."""

_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
_NS = float(wire.NS)


@njit
def through_stamp(t_s: float) -> float:
    """``t_s`` (s) as it comes back from a message stamp: :func:`msr_common.wire.through_stamp` compiled.

    The integer nanoseconds are below 2**53, so the rounded float holds them exactly and its division
    is that of the integer.
    """
    return np.rint(t_s * _NS) / _NS


@njit
def flight_loop(
    k0: int,
    phase0: int,
    t_s: Array,
    position_lvlh_m: Array,
    velocity_lvlh_mps: Array,
    attitude_error_rad: Array,
    nav_t_s: Array,
    nav_measurement_t_s: Array,
    nav_lidar_m: Array,
    nav_q_chaser: Array,
    nav_q_target: Array,
    nav_valid: NDArray[np.bool_],
    command_t_s: Array,
    open_rates: Array,
    on_times_s: Array,
    delay_s: Array,
    rise_times_s: Array,
    lidar_noise_m: Array,
    chaser_noise_rad: Array,
    target_noise_rad: Array,
    lidar_error: Array,
    latency_s: float,
    fifo: Array,
    ring: Ints,
    last_t: Array,
    xi: Array,
    command: Array,
    estimate: Array,
    clock: Ints,
    histories: tuple,
    gnc_settings: tuple,
    state: Array,
    delivered: Array,
    delivered_fractions: Array,
    pulses: Array,
    pulse_end: Array,
    pulse_count: Ints,
    world_settings: tuple,
    rise_error_s: Array,
    branch: Ints,
    k_end: int,
) -> tuple[int, int, int, int, int]:
    """Steps ``k0`` (from its phase ``phase0``) to ``k_end - 1`` (at most K = ``t_s.size - 1``) of a flight,
    writing its columns.

    Parameters
    ----------
    t_s : (K+1,) ndarray
        ``t_k``, s, as the dynamics stamps its truth.
    position_lvlh_m, velocity_lvlh_mps : (K+1, 3) ndarray
        Output: the truth, LVLH, m and m/s.
    attitude_error_rad : (K+1,) ndarray
        Output: the chaser's attitude away from LVLH-aligned, rad.
    nav_t_s, ..., nav_valid : (K+1, ...) ndarray
        Output: the NAV samples as received (:class:`msr_common.columns.NavColumns`' columns).
    command_t_s, open_rates, on_times_s, delay_s, rise_times_s : (K+1, ...) ndarray
        Output: the commands as received (:class:`msr_common.columns.CommandColumns`' columns).
        ``rise_times_s`` holds the modulator's rise-time draws on entry (each row becomes its rise times).
    lidar_noise_m, chaser_noise_rad, target_noise_rad : (K+1, 3) ndarray
        The NAV noise draws of each step (:meth:`NavModel.draw_noise`).
    lidar_error, latency_s, fifo, ring, last_t
        The NAV's LIDAR error, latency and state arrays (:func:`msr_gnc_node.nav_model.sample_step`).
    xi : (K+1,) ndarray
        The modulator's delay draws.
    command, estimate, clock, histories, gnc_settings
        The GNC's work buffer (2 k_thr + 6,), estimate, clock, input histories and settings
        (:func:`msr_gnc_node.gnc.gnc_period`).
    state, delivered, pulses, pulse_end
        The world's state arrays (:attr:`World.kernel_state`).
    delivered_fractions : (K, n_physical) ndarray
        Output: row k is ``delivered`` after period k, the mean open fraction each thruster delivered over
        ``[t_k, t_{k+1})`` (what the dynamics node publishes on ``/msr/thrusters/delivered``).
    pulse_count : (1,) ndarray
        The number of pulses in flight (updated in place).
    world_settings : tuple
        :attr:`World.advance_settings`.
    rise_error_s : (n_physical,) ndarray
        :attr:`World.rise_error_s`.
    branch : (1,) ndarray
        The branch the channels drive (:attr:`World.routing`).
    k_end : int
        The step the loop stops at, before its NAV phase (K + 1: the whole flight), so that the world may act
        on a recovery's decision (:meth:`World.apply_fdir`) before the loop resumes there.

    Returns
    -------
    (outcome, k, phase, stage outcome, stage status)
        :data:`FLOWN` (k = ``min(k_end, K + 1)``), or why and where the loop stopped, with the stopping core's
        outcome and status (those of :func:`gnc_period`; the status of the others).
    """
    n_steps = t_s.size - 1
    n_thr = open_rates.shape[1]
    period_s = world_settings[3]
    row = np.empty(ROW_SIZE)
    phase = phase0
    k_stop = min(k_end, n_steps + 1)
    for k in range(k0, k_stop):
        if phase == NAV:
            truth = lvlh_truth(state)
            position_lvlh_m[k] = truth[0:3]
            velocity_lvlh_mps[k] = truth[3:6]
            attitude_error_rad[k] = rotations.angle_between(truth[6:10], _IDENTITY)
            status, valid = sample_step(
                t_s[k], truth[0:3], truth[13:17], truth[6:10], lidar_noise_m[k], chaser_noise_rad[k],
                target_noise_rad[k], lidar_error, latency_s, fifo, ring, last_t, row,
            )  # fmt: skip
            if status != NAV_OK:
                return NAV_REFUSED, k, NAV, 0, status
            nav_t_s[k] = through_stamp(t_s[k])
            nav_measurement_t_s[k] = through_stamp(row[0])
            nav_lidar_m[k] = row[1:4]
            nav_q_chaser[k] = row[4:8]
            nav_q_target[k] = row[8:12]
            nav_valid[k] = valid
            phase = GNC
        if phase == GNC:
            delay, outcome, status = gnc_period(
                nav_t_s[k], nav_measurement_t_s[k], nav_valid[k], nav_lidar_m[k], nav_q_target[k], nav_q_chaser[k],
                xi[k], rise_times_s[k], command, estimate, clock, *histories, *gnc_settings,
            )  # fmt: skip
            if outcome == NO_ROOM:
                return GNC_NO_ROOM, k, GNC, outcome, status
            if outcome != STEP_OK and outcome != COASTED:
                return GNC_REFUSED, k, GNC, outcome, status
            command_t_s[k] = through_stamp(nav_t_s[k])
            open_rates[k] = command[:n_thr]
            on_times_s[k] = command[n_thr : 2 * n_thr]
            delay_s[k] = delay
            phase = WORLD
        if k < n_steps:
            applied_for = k - 1 if k > 0 else NOT_APPLIED
            # A typed flag, not the literal True: the one signature World.apply compiles and loads.
            status, n_pulses = apply_command(
                pulses, pulse_end, pulse_count[0], applied_for, k, period_s, command_t_s[k], delay_s[k],
                on_times_s[k], rise_times_s[k], np.bool_(True), rise_error_s, branch,
            )  # fmt: skip
            if status == PULSES_FULL:
                return WORLD_NO_ROOM, k, WORLD, 0, status
            if status != APPLIED:
                return WORLD_REFUSED, k, WORLD, 0, status
            pulse_count[0] = n_pulses
            advance_period(state, delivered, pulses, n_pulses, k * period_s, *world_settings)
            delivered_fractions[k] = delivered
        phase = NAV
    return FLOWN, k_stop, NAV, 0, 0


def fly_columns(
    world: World,
    nav_model: NavModel,
    gnc: Gnc,
    n_steps: int,
    period_ns: int,
    decisions: Mapping[int, FdirDecision] | None = None,
) -> tuple[Array, Array, Array, Array, NavColumns, CommandColumns, Array]:
    """Fly ``n_steps`` control periods of ``period_ns`` ns with fresh objects of one run, in one compiled loop.

    ``decisions`` maps a step k to the recovery's decision that acts from it (the one stamped t_{k-1}): the
    loop stops at the start of step k, the world and the GNC take it (:meth:`World.apply_fdir`,
    :meth:`Gnc.apply_fdir`), as their nodes do before the step's command, and the loop goes on.

    The objects are those :mod:`msr_orchestrator.studies.fast_path` steps, built from the scenario and not
    yet stepped; their state arrays are advanced in place (their Python-side counters are not: they are
    spent afterwards). Returns the truth times (K+1,) s, positions and velocities (K+1, 3), LVLH, m and
    m/s, attitude errors (K+1,) deg, the NAV samples and commands as received, and the open fractions the
    thrusters delivered over each period (K, n_physical).

    Raises
    ------
    ValueError, RuntimeError
        What :meth:`NavModel.sample`, :meth:`Gnc.step` or :meth:`World.apply` raises at the step that
        refuses its input.
    """
    n = n_steps + 1
    n_thr = gnc.modulator.n_thrusters
    t = np.arange(n) * period_ns / wire.NS
    pos, vel, angle = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    nav = NavColumns(np.empty(n), np.empty(n), np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 4)), np.empty(n, bool))
    lidar, chaser, target = nav_model.draw_noise(n)
    xi = gnc.modulator.delay.draws(n)
    rise = gnc.modulator.draw_rise_noise(n)
    cmd = CommandColumns(np.empty(n), np.empty((n, n_thr)), np.empty((n, n_thr)), np.empty(n), rise)
    buffer = np.empty(2 * n_thr + 6)
    state, delivered, _, _, n_pulses = world.kernel_state
    delivered_fractions = np.empty((n_steps, delivered.size))
    pulse_count = np.array([n_pulses], dtype=np.int64)
    clock = gnc.load_clock()
    k, phase = 0, NAV
    pending = dict(decisions or {})
    stops = [s for s in sorted(pending) if 0 < s <= n_steps]
    while True:
        k_end = stops[0] if stops else n_steps + 1
        _, _, pulses, pulse_end, _ = world.kernel_state
        outcome, k, phase, stage_outcome, status = flight_loop(
            k, phase, t, pos, vel, angle,
            nav.t_s, nav.measurement_t_s, nav.lidar_position_m, nav.q_chaser, nav.q_target, nav.valid,
            cmd.t_s, cmd.open_rates, cmd.on_times_s, cmd.delay_s, cmd.rise_times_s,
            lidar, chaser, target, nav_model.lidar_error, nav_model.latency_s, nav_model.fifo, nav_model.ring,
            nav_model.last_t, xi, buffer, gnc.estimate_buffer, clock, gnc.histories, gnc.kernel_settings,
            state, delivered, delivered_fractions, pulses, pulse_end, pulse_count, world.advance_settings,
            world.rise_error_s, world.routing[0], k_end,
        )  # fmt: skip
        if outcome == FLOWN and stops:
            decision = pending[stops.pop(0)]
            world.apply_fdir(decision, k=k)
            gnc.apply_fdir(decision)
            continue
        if outcome == FLOWN:
            return t, pos, vel, np.degrees(angle), nav, cmd, delivered_fractions
        if outcome == GNC_NO_ROOM:
            gnc.make_room()
        elif outcome == WORLD_NO_ROOM:
            world.grow_pulses(int(pulse_count[0]))
        elif outcome == NAV_REFUSED:
            raise_for_status(status, float(t[k]), float(nav_model.last_t[0]))
        elif outcome == GNC_REFUSED:
            gnc.settle(stage_outcome, status, nav.sample(k), buffer)
        else:
            world.raise_for_apply(status, cmd.sample(k), k)
