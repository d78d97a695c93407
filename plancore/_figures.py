"""Figure helpers shared by the plotting modules: an Agg canvas (no pyplot, no global
backend switch, so a user's interactive session is left alone) and atomic PNG saving."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from .fileio import write_atomic

DPI = 130


def new_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Any:
    """A matplotlib Figure on its own Agg canvas, constrained layout by default.

    ``layout=None``: the caller places the axes (``subplots_adjust``); constrained layout
    measures every text of the figure in extra passes, which for a figure of fixed content
    is a third of its rendering time.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Any, path: str | Path) -> Path:
    """Render ``fig`` to PNG and write it atomically; returns the path.

    One render: the figure's layout keeps everything inside it (no tight-bbox pass).
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, pil_kwargs={"compress_level": 3})
    return write_atomic(path, buf.getvalue())
