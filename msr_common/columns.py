"""A run's NAV samples and commands as columns: what the compiled loops write and read.

One row per control step k, in publication order, as the FDI node receives them (times through their
integer-nanosecond stamps, :func:`msr_common.wire.through_stamp`; commands without their wrench). The
records of :mod:`msr_common.samples` are rows of these (:meth:`NavColumns.sample`,
:meth:`CommandColumns.sample`), and :meth:`NavColumns.of` / :meth:`CommandColumns.of` go the other way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.samples import CommandSample, NavSample

Array = NDArray[np.float64]
Flags = NDArray[np.bool_]

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass(frozen=True)
class NavColumns:
    """K NAV samples (fields of :class:`~msr_common.samples.NavSample`).

    Attributes
    ----------
    t_s, measurement_t_s : (K,) ndarray
        Publication and measurement instants, s.
    lidar_position_m : (K, 3) ndarray
        y_m of eq. (28), LVLH frame, m.
    q_chaser, q_target : (K, 4) ndarray
        Q_chs and Q_tgt, scalar last.
    valid : (K,) bool ndarray
    """

    t_s: Array
    measurement_t_s: Array
    lidar_position_m: Array
    q_chaser: Array
    q_target: Array
    valid: Flags

    def __len__(self) -> int:
        return self.t_s.shape[0]

    def rows(self, start: int, stop: int) -> NavColumns:
        """Rows ``start..stop-1`` (views of these columns)."""
        return NavColumns(*(getattr(self, f.name)[start:stop] for f in dataclasses.fields(self)))

    def sample(self, i: int) -> NavSample:
        """Row ``i`` as a record (its arrays are views of the columns)."""
        return NavSample(
            float(self.t_s[i]),
            float(self.measurement_t_s[i]),
            self.lidar_position_m[i],
            self.q_chaser[i],
            self.q_target[i],
            bool(self.valid[i]),
        )

    @classmethod
    def of(cls, navs: Sequence[NavSample]) -> NavColumns:
        """The columns of ``navs``, in their order."""
        return cls(
            t_s=np.array([n.t_s for n in navs], dtype=np.float64),
            measurement_t_s=np.array([n.measurement_t_s for n in navs], dtype=np.float64),
            lidar_position_m=np.array([n.lidar_position_m for n in navs], dtype=np.float64).reshape(-1, 3),
            q_chaser=np.array([n.q_chaser for n in navs], dtype=np.float64).reshape(-1, 4),
            q_target=np.array([n.q_target for n in navs], dtype=np.float64).reshape(-1, 4),
            valid=np.array([n.valid for n in navs], dtype=bool),
        )


@dataclass(frozen=True)
class CommandColumns:
    """K thruster commands as the FDI receives them (fields of :class:`~msr_common.samples.CommandSample`).

    Attributes
    ----------
    t_s : (K,) ndarray
        Stamp: start of the period commanded, s.
    open_rates, on_times_s, rise_times_s : (K, n_thr) ndarray
        u_thr in [0, 1], pulse on-times s, pulse rise times s.
    delay_s : (K,) ndarray
        Modulator delay of each period's pulses, s.
    """

    t_s: Array
    open_rates: Array
    on_times_s: Array
    delay_s: Array
    rise_times_s: Array

    def __len__(self) -> int:
        return self.t_s.shape[0]

    def sample(self, i: int) -> CommandSample:
        """Row ``i`` as a record, as received (zero wrench; its arrays are views of the columns)."""
        return CommandSample(
            float(self.t_s[i]),
            self.open_rates[i],
            self.on_times_s[i],
            float(self.delay_s[i]),
            self.rise_times_s[i],
            _ZERO3,
            _ZERO3,
        )

    @classmethod
    def of(cls, commands: Sequence[CommandSample]) -> CommandColumns:
        """The columns of ``commands``, in their order (their wrench is not kept)."""
        n_thr = len(commands[0].open_rates) if commands else 0
        return cls(
            t_s=np.array([c.t_s for c in commands], dtype=np.float64),
            open_rates=np.array([c.open_rates for c in commands], dtype=np.float64).reshape(-1, n_thr),
            on_times_s=np.array([c.on_times_s for c in commands], dtype=np.float64).reshape(-1, n_thr),
            delay_s=np.array([c.delay_s for c in commands], dtype=np.float64),
            rise_times_s=np.array([c.rise_times_s for c in commands], dtype=np.float64).reshape(-1, n_thr),
        )
