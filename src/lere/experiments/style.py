"""One figure style for every plot of the report: page-width readable, labelled, PNG at 150 dpi."""

from __future__ import annotations

import io
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import matplotlib.pyplot as plt  # the backend is the user's (the ``lere`` command picks Agg for itself)

from lere.io import atomic_write_bytes

__all__ = ["figure", "save_figure", "METHOD_COLORS", "MOTION_STYLES"]

METHOD_COLORS: dict[str, str] = {
    "Human": "#4c72b0", "EUREKA-paper": "#dd8452", "LERE-paper": "#55a868", "EUREKA-ours": "#c44e52",
    "LERE-ours": "#2f7d3a", "K-means-PPA": "#8172b3",
    "Random": "#937860", "Hover": "#da8bc3", "Oracle": "#000000",
}
MOTION_STYLES: dict[str, str] = {"IM": "--", "FM": "-"}

_RC: dict[str, Any] = {
    "figure.dpi": 150, "savefig.dpi": 150, "font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10,
    "legend.fontsize": 8, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.6,
}


@contextmanager
def figure(ncols: int = 1, nrows: int = 1, width: float = 6.4, height: float = 4.0,
           **kwargs: Any) -> Iterator[tuple[Any, Any]]:
    """A figure and its axes under the report's rc style; the figure is closed on exit."""
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), **kwargs)
        try:
            yield fig, axes
        finally:
            plt.close(fig)


def save_figure(fig: Any, path: str | os.PathLike[str]) -> None:
    """Write ``fig`` as PNG atomically (tight layout)."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())
