"""A test oracle: the whole internal state of a :class:`msr_fdi_node.fdi.Fdi`, to check a sample left no trace."""

from __future__ import annotations

from msr_fdi_node.fdi import Fdi


def snapshot(fdi: Fdi) -> tuple:
    """Copies of everything a step can change, in a fixed order (compare element by element)."""
    sums = fdi.window.raw_sums()
    return (
        fdi.generator.state,
        sums[0],
        sums[1],
        sums[2],
        fdi.window.count,
        fdi.confirmation.last,
        fdi.confirmation.run,
        fdi.gate.last_t_s,
        fdi.decision.t_start,
        fdi.decision.detected,
        fdi.u_last.copy(),
        fdi.isolated,
        fdi.sigma,
        fdi.candidate,
    )
