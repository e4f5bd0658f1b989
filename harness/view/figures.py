"""What the plot modules share: saving a figure as a PNG and reading a number from a record.

:mod:`harness.view.plots` and :mod:`harness.view.suite_plots` select Matplotlib's Agg backend
before they import ``pyplot``; this module only saves and closes the figures they make.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

__all__ = ["DPI", "as_number", "save_figure"]

DPI = 110
"""Resolution of every PNG (dots per inch)."""


def save_figure(figure: Figure, path: Path) -> Path:
    """Write ``figure`` to ``path`` at :data:`DPI`, close it, and return ``path``."""
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path


def as_number(value: object) -> float:
    """``float(value)``, or NaN when ``value`` is ``None`` or not a number."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan
