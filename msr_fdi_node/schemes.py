"""Which FDI scheme runs: ``fdi.scheme`` names one, built from :class:`SchemeInputs`.

``fdi.scheme`` is ``paper`` (:class:`msr_fdi_node.fdi.Fdi`), ``glr``
(:class:`msr_fdi_node.glr.GlrScheme`), ``paper+glr`` (:class:`msr_fdi_node.combined.PaperAndGlr`),
or a user's scheme ``<module>:<Class>``: any class, importable from ``sys.path`` or the working
directory, that is constructed from one :class:`SchemeInputs` and has the methods of
:class:`~msr_fdi_node.scheme.FdiScheme`. The FDI node,
``msr-replay --rerun-fdi``, the fast path, ``msr-table1`` and ``msr-campaign`` all build their scheme
here, so a user's scheme runs everywhere with no change to the project.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

from msr_common.scenario import FdiSettings, Scenario
from msr_fdi_node.design import DesignInputs, cached_design, design_inputs
from msr_fdi_node.scheme import FdiScheme


@dataclass(frozen=True)
class SchemeInputs:
    """What a scheme is built from: its settings and the on-board knowledge of the chaser and its sensors.

    Attributes
    ----------
    settings : FdiSettings
        The scenario's ``fdi`` section (``scheme``, the paper's fields, ``glr``).
    model : DesignInputs
        The chaser model the design reads: period Ts, mass, thrust, thruster directions (body frame),
        modulator delay τ0 and δ̄, mean motion n.
    positions_body_m : tuple of n_thr (x, y, z) tuples
        Thruster positions, chaser body frame, m.
    inertia_kgm2 : tuple of 3 floats
        Principal inertia of the chaser, kg m².
    lidar_noise_m : float
        Half-width of the uniform LIDAR noise per axis, m (standard deviation ``lidar_noise_m / sqrt(3)``).
    quaternion_noise_deg : float
        Half-width of the uniform attitude-estimate noise per axis, deg.
    """

    settings: FdiSettings
    model: DesignInputs
    positions_body_m: tuple[tuple[float, ...], ...]
    inertia_kgm2: tuple[float, ...]
    lidar_noise_m: float
    quaternion_noise_deg: float


def scheme_inputs(scenario: Scenario) -> SchemeInputs:
    """The inputs of ``scenario``'s scheme (the only place a scheme's knowledge is read from a scenario)."""
    return SchemeInputs(
        settings=scenario.fdi,
        model=design_inputs(scenario),
        positions_body_m=tuple(tuple(float(c) for c in p) for p in scenario.thrusters.positions_body_m),
        inertia_kgm2=tuple(float(v) for v in scenario.chaser.inertia_kgm2),
        lidar_noise_m=float(scenario.nav.lidar_noise_m),
        quaternion_noise_deg=float(scenario.nav.quaternion_noise_deg),
    )


def _paper(inputs: SchemeInputs) -> FdiScheme:
    from msr_fdi_node.fdi import Fdi

    return Fdi(inputs.settings, cached_design(inputs.model))


def _glr(inputs: SchemeInputs) -> FdiScheme:
    from msr_fdi_node.glr import GlrScheme

    return GlrScheme(inputs)


def _paper_and_glr(inputs: SchemeInputs) -> FdiScheme:
    from msr_fdi_node.combined import PaperAndGlr

    return PaperAndGlr(_paper(inputs), _glr(inputs))


BUILTIN: dict[str, Callable[[SchemeInputs], FdiScheme]] = {"paper": _paper, "glr": _glr, "paper+glr": _paper_and_glr}
"""The project's schemes by ``fdi.scheme`` name."""


def scheme_class(name: str) -> Callable[[SchemeInputs], FdiScheme]:
    """The builder ``fdi.scheme = name`` stands for: a built-in, or the class ``<module>:<Class>`` imported.

    Raises
    ------
    ValueError
        Naming ``fdi.scheme`` and why: not of the form ``<module>:<Class>``, module not importable,
        no such class, or not a class with ``step``, ``reset`` and ``threshold``.
    """
    if name in BUILTIN:
        return BUILTIN[name]
    module_name, sep, class_name = name.partition(":")
    if not sep or not module_name or not class_name:
        raise ValueError(f"fdi.scheme={name!r}: expected one of {sorted(BUILTIN)} or '<module>:<Class>'")
    if os.getcwd() not in sys.path:
        # Searched as `python -m` (the graph's nodes) searches it, so that msr-run and msr-campaign, console
        # scripts without it on their path, find a module beside where the user runs them as their nodes do.
        sys.path.append(os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"fdi.scheme={name!r}: module {module_name!r} cannot be imported ({err})") from err
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ValueError(f"fdi.scheme={name!r}: module {module_name!r} has no class {class_name!r}")
    missing = [m for m in ("step", "reset", "threshold") if not hasattr(cls, m)]
    if missing:
        raise ValueError(f"fdi.scheme={name!r}: class {class_name!r} lacks {', '.join(missing)} of an FDI scheme")
    return cls


def make_scheme(inputs: SchemeInputs) -> FdiScheme:
    """The scheme ``inputs.settings.scheme`` names, built from ``inputs``."""
    return scheme_class(inputs.settings.scheme)(inputs)


def scheme_from_scenario(scenario: Scenario) -> FdiScheme:
    """The scheme of ``scenario`` (``fdi.scheme``), built from its :class:`SchemeInputs`."""
    return make_scheme(scheme_inputs(scenario))
