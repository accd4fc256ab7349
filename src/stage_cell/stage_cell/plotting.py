"""Figures for the PNG plots of the analysis and the designs, drawn without pyplot.

Each figure gets its own Agg canvas, so plotting never selects a global matplotlib backend,
needs no display and leaves no pyplot state behind (nothing to close). matplotlib is imported
only when a figure is made.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    from matplotlib.figure import Figure


def figure(
    rows: int, height: float = 2.4, *, width: float = 10.0, sharex: bool = False
) -> tuple[Figure, np.ndarray]:
    """A figure of ``rows`` panels stacked in one column, on an Agg canvas (no pyplot).

    Parameters
    ----------
    rows : int
        Number of panels (>= 1).
    height : float
        Height of each panel in inches; the figure is ``1.2 + height * rows`` inches tall.
    width : float
        Figure width in inches.
    sharex : bool
        Share the x axis between the panels.

    Returns
    -------
    figure : matplotlib.figure.Figure
        The figure, with the constrained layout.
    axes : ndarray of matplotlib.axes.Axes
        The ``rows`` panels, top to bottom (always a 1-D array, also for one panel).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    result = Figure(figsize=(width, 1.2 + height * rows), layout="constrained")
    FigureCanvasAgg(result)
    axes = result.subplots(rows, 1, squeeze=False, sharex=sharex)[:, 0]
    return result, axes


def save(figure: Figure, path: Path, dpi: int = 100) -> Path:
    """Write ``figure`` as a PNG file at ``path``, creating the parent directories.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        A figure from :func:`figure` (or any figure with a canvas).
    path : pathlib.Path
        Target file.
    dpi : int
        Resolution in dots per inch.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, format="png", dpi=dpi)
    return path


__all__ = ["figure", "save"]
