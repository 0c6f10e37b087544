"""Small overview plots of a walk's track: gallery thumbnails and the track figure of ``process``."""
from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from ..maps import COLOURS

_CYCLE = ["#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def track_figure(tracks: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = "",
                 size_in: tuple[float, float] = (6.0, 6.0), dpi: int = 100, axes: bool = True) -> Figure:
    """Tracks on a local east/north plane (m), equal aspect.

    Parameters
    ----------
    tracks : mapping of str to (east_m, north_m)
        Label -> coordinates (m) on one plane; NaN points are skipped.
    title : str
        Figure title (plain text; matplotlib does not interpret HTML).
    size_in : (float, float)
        Figure size (inches).
    dpi : int
    axes : bool
        False for a thumbnail: no ticks, labels or legend.

    Returns
    -------
    matplotlib.figure.Figure
        Built with the object API (no pyplot state), so it is safe in worker processes.
    """
    fig = Figure(figsize=size_in, dpi=dpi)
    ax = fig.add_subplot()
    for i, (label, (e, n)) in enumerate(tracks.items()):
        e = np.asarray(e, dtype=float)
        n = np.asarray(n, dtype=float)
        ax.plot(e, n, color=COLOURS.get(label, _CYCLE[i % len(_CYCLE)]), lw=1.5 if axes else 2.0,
                label=label, ls="--" if label == "GPS" else "-")
        ok = np.isfinite(e) & np.isfinite(n)
        if axes and ok.any():
            ax.plot(e[ok][0], n[ok][0], "o", color="green", ms=5)
    ax.set_aspect("equal", adjustable="datalim")
    if axes:
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        if tracks:
            ax.legend(loc="best", fontsize="small")
        if title:
            ax.set_title(title, fontsize="medium")
        ax.grid(alpha=0.3)
        fig.tight_layout()
    else:
        ax.set_axis_off()
        fig.subplots_adjust(0.02, 0.02, 0.98, 0.98)
    return fig


def thumbnail_png(tracks: Mapping[str, tuple[np.ndarray, np.ndarray]], px: int = 160) -> bytes:
    """A ``px`` x ``px`` PNG of the tracks (no axes), for the gallery."""
    import io

    fig = track_figure(tracks, size_in=(px / 80, px / 80), dpi=80, axes=False)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


def text_thumbnail_png(text: str, px: int = 160) -> bytes:
    """A ``px`` x ``px`` PNG saying why a walk has no track (e.g. an accelerometer-only log)."""
    import io
    import textwrap

    fig = Figure(figsize=(px / 80, px / 80), dpi=80)
    fig.text(0.5, 0.5, textwrap.fill(text, 18), ha="center", va="center", fontsize=9, color="#555")
    fig.patch.set_facecolor("#f2f2f2")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, facecolor=fig.get_facecolor())
    return buf.getvalue()
