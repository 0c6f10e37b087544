"""Figures of chapter 4 (thesis chapter 5): steps, step speed, dead-reckoned tracks.

Every function draws one new pyplot figure and returns it; a notebook shows it with ``plt.show()``.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from ..steps import StepResult
from ..track import Track


def steps_figure(result: StepResult, title: str, t_range: tuple[float, float] | None = None,
                 truth_s: np.ndarray | None = None, ylabel: str | None = None,
                 size_in: tuple[float, float] = (9.0, 3.2)) -> Figure:
    """The detection signal with the detected steps marked (thesis figures 5.2.1.2 / 5.2.1.3).

    Parameters
    ----------
    result : StepResult
    title : str
        Should name the walk and the method.
    t_range : (float, float), optional
        Time window (s) to show; default the whole walk.
    truth_s : ndarray, optional
        Reference step times (s), drawn as ticks under the signal.
    ylabel : str, optional
        Default: roll (degrees) for the thesis method, vertical acceleration (m/s^2) otherwise.
    size_in : (float, float)
    """
    fig, ax = plt.subplots(figsize=size_in)
    t, y = result.signal_t, result.signal
    sel = np.ones(len(t), bool) if t_range is None else (t >= t_range[0]) & (t <= t_range[1])
    ax.plot(t[sel], y[sel], lw=0.8, color="#1f77b4", label="filtered roll" if result.method == "thesis"
            else "band-passed vertical acceleration")
    ts = result.times_s
    st = ts if t_range is None else ts[(ts >= t_range[0]) & (ts <= t_range[1])]
    ys = np.interp(st, t[np.isfinite(y)], y[np.isfinite(y)]) if len(st) else st
    ax.plot(st, ys, "v", color="#d62728", ms=4 if t_range else 2, label=f"{len(st)} steps detected")
    if result.method != "thesis":
        for a, b in result.walking:
            if t_range is None or (b >= t_range[0] and a <= t_range[1]):
                ax.axvspan(max(a, t[sel][0]), min(b, t[sel][-1]), color="#2ca02c", alpha=0.08, lw=0)
    if truth_s is not None:
        tt = truth_s if t_range is None else truth_s[(truth_s >= t_range[0]) & (truth_s <= t_range[1])]
        lo = np.nanmin(y[sel]) if sel.any() else 0.0
        ax.plot(tt, np.full(len(tt), lo), "|", color="k", ms=8, label=f"{len(tt)} reference steps")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel or ("roll (degrees)" if result.method == "thesis" else "vertical acceleration (m/s²)"))
    ax.set_title(title, fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def speed_figure(series: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str,
                 size_in: tuple[float, float] = (9.0, 3.2)) -> Figure:
    """Speed against time, several sources (thesis figure 5.2.2.1).

    Parameters
    ----------
    series : mapping of str to (t_s, speed_mps)
        Label -> times (s) and speeds (m/s). A label starting with "GPS" is drawn dashed.
    title : str
    size_in : (float, float)
    """
    fig, ax = plt.subplots(figsize=size_in)
    for label, (t, v) in series.items():
        gps = label.startswith("GPS")
        ax.plot(t, v, lw=1.2 if gps else 0.7, ls="--" if gps else "-", label=label,
                drawstyle="default" if gps else "steps-post", color="0.2" if gps else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(title, fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def tracks_figure(tracks: Sequence[Track], title: str, arrows: Track | None = None,
                  arrow_every: int = 20, heading_deg: np.ndarray | None = None,
                  size_in: tuple[float, float] = (6.5, 6.0)) -> Figure:
    """Dead-reckoned tracks on the east/north plane (thesis figures 5.2.3.1 / 5.2.3.2).

    Parameters
    ----------
    tracks : sequence of Track
        Drawn in order, labelled by ``Track.label``; the start is a green dot.
    title : str
    arrows : Track, optional
        A per-step track whose heading at every ``arrow_every``-th step is drawn as an arrow
        (the thesis' orange arrows).
    arrow_every : int
    heading_deg : ndarray, optional
        Heading (degrees clockwise from north) at each point of ``arrows`` after the start.
    size_in : (float, float)
    """
    fig, ax = plt.subplots(figsize=size_in)
    for tr in tracks:
        if tr.label.startswith("GPS"):
            ax.plot(tr.east_m, tr.north_m, "--", color="0.3", lw=1.3, label=tr.label)
        else:
            ax.plot(tr.east_m, tr.north_m, "-", lw=1.3, label=tr.label)
        ax.plot(tr.east_m[0], tr.north_m[0], "o", color="green", ms=5)
    if arrows is not None and heading_deg is not None and len(arrows) > 1:
        k = slice(1, None, arrow_every)
        h = np.radians(np.asarray(heading_deg)[::arrow_every])
        ax.quiver(arrows.east_m[k], arrows.north_m[k], np.sin(h), np.cos(h), color="#ff7f0e",
                  angles="xy", scale=25, width=0.004, label="heading")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m) = thesis Y")
    ax.set_ylabel("north (m) = thesis X")
    ax.set_title(title, fontsize="medium")
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def errors_figure(table, title: str, target_pct: float | None = None,
                  size_in: tuple[float, float] = (8.0, 3.4)) -> Figure:
    """Bar chart of step-count errors (%) per walk and method.

    Parameters
    ----------
    table : pandas.DataFrame
        Index = walk id; columns = methods; values = error in percent (NaN = no reference).
    title : str
        Should say what the dotted lines are when ``target_pct`` is given.
    target_pct : float, optional
        A target (%), drawn as dotted lines at plus and minus it (e.g.
        :data:`walktraj.steps.STEP_COUNT_TARGET_PCT`).
    size_in : (float, float)
    """
    fig, ax = plt.subplots(figsize=size_in)
    n = len(table.columns)
    x = np.arange(len(table.index))
    w = 0.8 / max(n, 1)
    for i, c in enumerate(table.columns):
        ax.bar(x + (i - (n - 1) / 2) * w, table[c].to_numpy(dtype=float), w, label=str(c))
    ax.axhline(0, color="k", lw=0.8)
    if target_pct is not None:
        for s in (-target_pct, target_pct):
            ax.axhline(s, color="grey", lw=0.6, ls=":")
    ax.set_xticks(x, [str(i) for i in table.index], rotation=20, ha="right", fontsize="small")
    ax.set_ylabel("count error (%)")
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig
