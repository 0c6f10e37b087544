"""Figures of chapter 5 (thesis chapter 6): heading fusion, paths in metres, the alpha sweep, outages."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..angles import wrap360

_STYLE = {
    "GPS": dict(color="0.35", lw=1.0, ls="--"),
    "gyro dead reckoning": dict(color="tab:blue", lw=1.2),
    "thesis fusion": dict(color="tab:red", lw=1.4),
    "EKF": dict(color="tab:green", lw=1.4),
    "truth": dict(color="black", lw=1.0),
}


def _style(label: str) -> dict:
    if label.startswith("thesis fusion") and "raw" in label:
        return dict(color="lightcoral", lw=0.8)
    if label.startswith("thesis fusion") and "own" in label:
        return dict(color="tab:orange", lw=1.2)
    if label.startswith("EKF") and "position" in label:  # the EKF scored on its position
        return dict(color="mediumpurple", lw=1.2)
    for k, v in _STYLE.items():
        if label.startswith(k):
            return v
    return {}


def heading_fusion(t_s, series: dict, title: str, ylabel: str = "heading (degrees from true north)"):
    """Figure 6.3.1: headings against time, each wrapped to [0, 360) and drawn as dots so the 0/360
    seam shows as a seam, not as a vertical line.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Times (s).
    series : dict of str to ndarray, shape (n,)
        Label -> heading (degrees).
    title : str
    """
    fig, ax = plt.subplots(figsize=(9, 3.8))
    # earlier series drawn larger, so a later one lying on top of them leaves them visible
    sizes = np.linspace(3.5, 1.0, max(len(series), 1))
    for (label, h), ms in zip(series.items(), sizes):
        ax.plot(t_s, wrap360(np.asarray(h, dtype=float)), ".", ms=ms, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 360)
    ax.set_yticks(range(0, 361, 90))
    ax.set_title(title)
    ax.legend(markerscale=8, fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def heading_difference(t_s, diffs: dict, title: str):
    """Signed heading differences (degrees) against time, e.g. raw-degree minus wrap-handled fusion."""
    fig, ax = plt.subplots(figsize=(9, 3.0))
    for label, d in diffs.items():
        ax.plot(t_s, d, lw=0.8, label=label)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("difference (degrees)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def paths(tracks: dict, title: str, gps=None):
    """Figure 6.3.2: paths in metres on the walk's local east/north plane.

    Parameters
    ----------
    tracks : dict of str to (east_m, north_m)
    title : str
    gps : (east_m, north_m), optional
        GPS fixes, drawn as small grey dots.
    """
    fig, ax = plt.subplots(figsize=(7, 6.5))
    if gps is not None:
        ax.plot(gps[0], gps[1], ".", color="0.55", ms=3, label="GPS fixes")
    for label, (e, n) in tracks.items():
        ax.plot(e, n, label=label, **_style(label))
    for label, (e, n) in list(tracks.items())[:1]:
        ax.plot(e[0], n[0], "o", color="green", ms=6, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def alpha_sweep(table, title: str, mark=(0.8, 0.8)):
    """Heat map of the alpha sweep (median end-of-outage error, m), the thesis' choice ringed.

    Parameters
    ----------
    table : pandas.DataFrame
        Index alpha_theta, columns alpha_p (from :func:`walktraj.fusion.alpha_sweep`).
    mark : (alpha_theta, alpha_p)
        Cell to ring (the thesis' 0.8, 0.8); the best cell is starred.
    """
    at = np.asarray(table.index, dtype=float)
    ap = np.asarray(table.columns, dtype=float)
    v = table.to_numpy(dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    im = ax.imshow(v, origin="lower", cmap="viridis_r", aspect="auto",
                   extent=(ap[0] - 0.05, ap[-1] + 0.05, at[0] - 0.05, at[-1] + 0.05))
    fig.colorbar(im, ax=ax, label="median error at the end of the outages (m)")
    i, j = np.unravel_index(np.nanargmin(v), v.shape)
    ax.plot(ap[j], at[i], "*", color="white", ms=14, mec="black", label=f"best ({at[i]:.1f}, {ap[j]:.1f})")
    ax.plot(mark[1], mark[0], "o", mfc="none", mec="red", ms=16, mew=2, label=f"thesis ({mark[0]:.1f}, {mark[1]:.1f})")
    ax.set_xlabel(r"$\alpha_p$ (GPS weight)")
    ax.set_ylabel(r"$\alpha_\theta$ (compass weight)")
    ax.set_title(title)
    # Below the axes: inside, the legend would hide the cells of the top-left corner.
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    return fig


def outage_errors(df, title: str):
    """Box plots of the end-of-outage error (m, log scale) per method, one group per outage length.

    Parameters
    ----------
    df : pandas.DataFrame
        From :func:`walktraj.fusion.outage_evaluation` (columns duration_s, method, error_m).
    """
    methods = list(dict.fromkeys(df["method"]))
    durs = sorted(df["duration_s"].unique())
    fig, ax = plt.subplots(figsize=(9, 4.2))
    w = 0.8 / max(len(methods), 1)
    for k, m in enumerate(methods):
        data = [df.loc[(df.method == m) & (df.duration_s == d), "error_m"].to_numpy() for d in durs]
        pos = np.arange(len(durs)) + (k - (len(methods) - 1) / 2) * w
        bp = ax.boxplot(data, positions=pos, widths=w * 0.9, patch_artist=True, showfliers=True,
                        flierprops=dict(ms=2))
        col = _style(m).get("color", f"C{k}")
        if m.startswith("thesis") and "own" in m:
            col = "tab:orange"
        for b in bp["boxes"]:
            b.set_facecolor(col)
            b.set_alpha(0.6)
        ax.plot([], [], "s", color=col, alpha=0.6, label=m)
    ax.set_xticks(range(len(durs)))
    ax.set_xticklabels([f"{d:.0f} s outage" for d in durs])
    ax.set_yscale("log")
    ax.set_ylabel("error at the end of the outage (m)")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig
