"""Figure helpers shared by the plotting modules: an Agg canvas (no pyplot, no global
backend switch, so a user's interactive session is left alone) and atomic PNG saving."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from .fileio import write_atomic

DPI = 130


def new_figure(figsize: tuple[float, float]) -> Any:
    """A matplotlib Figure on its own Agg canvas, constrained layout."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Any, path: str | Path) -> Path:
    """Render ``fig`` to PNG and write it atomically; returns the path."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return write_atomic(path, buf.getvalue())
