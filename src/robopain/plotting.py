"""Figures for reports: a headless pyplot, and atomic PNG writes."""

from __future__ import annotations

from pathlib import Path

from robopain.atomic import write_bytes_atomic


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``figure`` as a PNG atomically (an old file survives a failed write), then close it."""

    def write(handle):
        figure.savefig(handle, format="png", dpi=dpi, bbox_inches="tight")

    path = write_bytes_atomic(path, write)
    pyplot().close(figure)
    return path
