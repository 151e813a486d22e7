"""Figures for reports, drawn without a display, and atomic PNG writes.

Figures are :class:`matplotlib.figure.Figure` objects made directly, not through
``pyplot``: they need no backend, so drawing one changes nothing in the caller's
matplotlib session (a notebook keeps its own backend and its open figures).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from robopain.atomic import write_bytes_atomic


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kwargs: Any) -> tuple[Figure, Any]:
    """A new figure of ``figsize`` inches and its axes, as ``pyplot.subplots`` returns them.

    ``kwargs`` go to :meth:`matplotlib.figure.Figure.subplots` (``squeeze``, ``sharex``, ...).
    """
    figure = Figure(figsize=figsize)
    return figure, figure.subplots(nrows, ncols, **kwargs)


def save_figure(figure: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``figure`` as a PNG atomically (an old file survives a failed write)."""

    def write(handle):
        figure.savefig(handle, format="png", dpi=dpi, bbox_inches="tight")

    return write_bytes_atomic(path, write)
