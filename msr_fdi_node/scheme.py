"""What a fault diagnosis scheme is to the node, the fast path and the studies: one status per NAV sample.

A scheme is fed, in order, every NAV sample the FDI node receives, each with the command stamped at
its measurement instant or ``None`` (matched by the caller's :class:`~msr_fdi_node.gate.CommandMatcher`).
The command carries what a scheme may read of the actuation: open rates, delivered on-times, rise
times and the modulator delay. The scheme answers every sample with an
:class:`~msr_common.samples.FdiSample` (its statistic, latched detection and isolation, and the
validity of the sample, which it checks with its own :class:`~msr_fdi_node.gate.SampleGate`), never
raising on bad input. It is built from its settings and design inputs
(:class:`~msr_fdi_node.design.DesignInputs`), not from the whole scenario.

A scheme may also offer ``describe() -> list[str]``: lines on how it was designed and what it
tests (the paper's scheme gives its design report and J_T), which the FDI node logs at start-up.
It is optional, so it is not part of the protocol: callers look it up with ``getattr``. So is
``step_fields(nav, command) -> (floats, ints)``: :meth:`FdiScheme.step`'s status as the fields of
``msr_interfaces/FdiStatus`` in message order, in the scheme's own arrays
(:func:`msr_common.cdr.encode_fdi_status_fields` reads them), which the FDI node publishes instead of encoding
a record (``paper+glr`` offers it).

The paper's scheme, :class:`msr_fdi_node.fdi.Fdi`, is one implementation; ``fdi.scheme`` names the one
that runs (:mod:`msr_fdi_node.schemes`).
"""

from __future__ import annotations

from typing import Protocol

from msr_common.samples import CommandSample, FdiSample, NavSample


class FdiScheme(Protocol):
    """A fault detection and isolation scheme, stepped once per NAV sample."""

    @property
    def threshold(self) -> float:
        """The detection threshold its statuses report (J_T for the paper's scheme), in the statistic's unit."""
        ...

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """The status of ``nav`` given the command stamped at ``nav.measurement_t_s`` (``None``: none came)."""
        ...

    def reset(self) -> None:
        """Forget every sample seen (as constructed)."""
        ...
