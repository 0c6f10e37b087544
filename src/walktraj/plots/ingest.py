"""Figures and tables of chapter 1 (the logs: thesis chapter 3, data acquisition).

Plotting boilerplate only; the numbers shown come from :class:`walktraj.walk.Walk` and its streams.
Figures are made with pyplot, so a notebook shows each one with ``plt.show()``.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

#: The streams a summary table lists, in this order, with a readable name.
STREAM_NAMES = {
    "accel": "accelerometer",
    "gyro": "gyroscope",
    "mag": "magnetometer",
    "heading": "phone heading",
    "gps": "GPS fixes",
    "pedometer": "pedometer",
    "attitude": "phone attitude",
    "reference_steps": "reference steps",
}


def stream_table(summary: dict) -> pd.DataFrame:
    """One row per stream of a walk: samples, median rate, start, duration, gaps.

    Parameters
    ----------
    summary : dict
        ``Walk.summary()``.

    Returns
    -------
    DataFrame indexed by stream name, columns ``samples``, ``rate (Hz)`` (median interval),
    ``mean rate (Hz)`` (samples per second), ``start (s)``,
    ``duration (s)``, ``gaps`` (number of gaps) and ``longest gap (s)``.
    """
    rows = {}
    for name, s in summary["streams"].items():
        gaps = s["gaps"]
        rows[STREAM_NAMES.get(name, name)] = {
            "samples": s["count"],
            "rate (Hz)": s["rate_hz"],
            # Samples per second over the whole stream: differs from the median rate when the
            # timestamps jitter between two intervals (the 2015 gyroscope does).
            "mean rate (Hz)": (round((s["count"] - 1) / s["duration_s"], 3)
                               if s["count"] > 1 and s["duration_s"] > 0 else None),
            "start (s)": s["start_s"],
            "duration (s)": s["duration_s"],
            "gaps": len(gaps),
            "longest gap (s)": round(max(b - a for a, b in gaps), 3) if gaps else 0.0,
        }
    return pd.DataFrame.from_dict(rows, orient="index")


def _xyz(ax, stream, unit: str, label: str) -> None:
    for k, c in enumerate("xyz"):
        ax.plot(stream.t, stream.xyz[:, k], lw=0.6, label=c)
    ax.set_ylabel(f"{label}\n({unit})")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")


def _absent(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"{what}: not in this log", ha="center", va="center", transform=ax.transAxes)
    ax.set_yticks([])


def raw_streams(walk, title: str) -> Figure:
    """The raw accelerometer, gyroscope, magnetometer and phone heading of one walk against time.

    Parameters
    ----------
    walk : Walk
        As loaded (SI units: m/s^2, rad/s, µT; heading in degrees from north).
    title : str
        Figure title (say which walk).

    Returns
    -------
    matplotlib Figure with four panels sharing the time axis (s from the first accelerometer sample).
    """
    fig, axs = plt.subplots(4, 1, sharex=True, figsize=(9, 8), layout="constrained")
    _xyz(axs[0], walk.accel, "m/s²", "accelerometer")
    for ax, s, unit, label in ((axs[1], walk.gyro, "rad/s", "gyroscope"),
                               (axs[2], walk.mag, "µT", "magnetometer")):
        if s is None:
            _absent(ax, label)
        else:
            _xyz(ax, s, unit, label)
    h = walk.heading
    if h is None or not (np.isfinite(h.true_deg).any() or np.isfinite(h.magnetic_deg).any()):
        _absent(axs[3], "phone heading")
    else:
        # Dots, not lines: a heading wraps from 359 to 0 degrees.
        axs[3].plot(h.t, h.true_deg, ".", ms=1.5, label="true")
        axs[3].plot(h.t, h.magnetic_deg, ".", ms=1.5, label="magnetic")
        axs[3].set_ylim(0, 360)
        axs[3].set_yticks([0, 90, 180, 270, 360])
        axs[3].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small", markerscale=6)
    axs[3].set_ylabel("phone heading\n(° from north)")
    axs[3].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def interval_histogram(t: np.ndarray, title: str, marks: dict[str, float] | None = None,
                       what: str = "fix") -> Figure:
    """Histogram of the intervals between consecutive samples.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    title : str
        Figure title (say which walk and stream).
    marks : dict of label -> interval (s), optional
        Vertical lines to draw, e.g. the interval a text claims.
    what : str
        What one sample is, for the axis label.
    """
    dt = np.diff(np.asarray(t, dtype=float))
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    hi = max([float(np.max(dt)) if len(dt) else 1.0, *(marks or {}).values()])
    ax.hist(dt, bins=np.linspace(0, hi * 1.05, 60), color="0.4")
    for k, (label, v) in enumerate((marks or {}).items()):
        ax.axvline(v, color=f"C{k + 1}", ls="--", label=label)
    if marks:
        ax.legend(fontsize="small")
    ax.set_xlabel(f"interval between consecutive {what}es (s)" if what.endswith("x")
                  else f"interval between consecutive {what}s (s)")
    ax.set_ylabel("count")
    ax.set_title(title)
    return fig
