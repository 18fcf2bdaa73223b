"""Figure plumbing shared by the bag and campaign reports: Agg rendering, one style, deterministic PNGs.

Figures are built on :class:`matplotlib.figure.Figure` directly (no ``pyplot``, so no display and no
global figure manager) and rendered by the Agg canvas; the report style applies inside :func:`styled`
only. The PNG carries no software version or date, so the same data give the same bytes.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 130
"""Pixels per inch of every PNG: a 10 in wide figure is 1300 px, readable in a README at full width."""
WIDTH_IN = 10.0

ONSET_COLOR = "tab:red"
FAULT_SPAN_COLOR = "tab:red"
CONFIRMATION_COLOR = "tab:green"
THRESHOLD_COLOR = "black"

_STYLE = {
    "font.size": 10.0,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10.0,
    "legend.fontsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
}


def styled() -> AbstractContextManager[Any]:
    """Context in which figures are built with the report style (fonts, grid, spines)."""
    return matplotlib.rc_context(_STYLE)


def new_figure(height_in: float, width_in: float = WIDTH_IN) -> Figure:
    """An empty figure of ``width_in`` x ``height_in`` inches, constrained layout, on the Agg canvas."""
    fig = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Render ``fig`` to the PNG ``path`` at :data:`DPI`, without metadata that would vary; returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png", metadata={"Software": None})
    return path


def mark_onset(ax: Axes, onset_s: float | None, end_s: float | None, label: bool = False) -> None:
    """The fault onset as a dashed red line, and the active fault as a light red band (when there is a fault)."""
    if onset_s is None:
        return
    ax.axvline(onset_s, color=ONSET_COLOR, ls="--", lw=1.2, label="fault onset" if label else None)
    if end_s is not None:
        ax.axvspan(onset_s, end_s, color=FAULT_SPAN_COLOR, alpha=0.06, lw=0)
