"""Figures of chapter 2 (filtering and attitude: thesis 4.1-4.2).

Plotting boilerplate only: every function takes computed results (from :mod:`walktraj.filters` and
:mod:`walktraj.attitude`), draws them, and returns the figure. Titles name the walk and the method.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from walktraj import filters as F


def frequency_responses(fs_hz: float, f_step_hz: float, settings, cutoff_hz: float, order: int = 4,
                        psd=None, title: str = "") -> Figure:
    """Gain of the thesis' filters (text and program forms) and the zero-phase Butterworth.

    Parameters
    ----------
    fs_hz : float
        Sample rate (Hz).
    f_step_hz : float
        The walk's measured step frequency (Hz), drawn with its second harmonic.
    settings : iterable of (alpha, N)
    cutoff_hz : float
        Butterworth cut-off (Hz).
    psd : (f_hz, power) or None
        The walk's spectrum, drawn (scaled to 1 at its peak) behind the gains.
    """
    fig, ax = plt.subplots(figsize=(8, 4.2))
    if psd is not None:
        f, p = psd
        ax.fill_between(f, 0, p / np.nanmax(p), color="0.85", label="walk spectrum (scaled)")
    for k, (alpha, n) in enumerate(settings):
        c = f"C{k}"
        for kind, ls in (("text", "-"), ("program", "--")):
            b, a = F.thesis_filter_ba(alpha, n, kind)
            f, g = F.frequency_response(b, a, fs_hz)
            ax.plot(f, g, ls, color=c, label=f"{kind} form, a={alpha}, N={n}")
    b, a = F.butter_ba(fs_hz, cutoff_hz, order)
    f, g = F.frequency_response(b, a, fs_hz, zero_phase=True)
    ax.plot(f, g, color="k", lw=2, label=f"Butterworth {order} filtfilt, {cutoff_hz:.2f} Hz")
    for m, lab in ((1, "step frequency"), (2, "2 x step frequency")):
        ax.axvline(m * f_step_hz, color="r", ls=":" if m == 2 else "-", lw=1, label=f"{lab} {m * f_step_hz:.2f} Hz")
    ax.set(xlabel="frequency (Hz)", ylabel="gain |H(f)|", xlim=(0, fs_hz / 2), ylim=(0, 1.05),
           title=title or "Filter gains against the walking band")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def filtered_window(t: np.ndarray, raw: np.ndarray, variants: dict, start_s: float, length_s: float,
                    ylabel: str, title: str) -> Figure:
    """Raw signal and filtered versions over one window (to see noise removal and delay)."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    k = (t >= start_s) & (t < start_s + length_s)
    ax.plot(t[k], raw[k], color="0.6", lw=0.8, label="raw")
    for name, y in variants.items():
        ax.plot(t[k], y[k], lw=1.3, label=name)
    ax.set(xlabel="time (s)", ylabel=ylabel, title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def tilt_sets(t: np.ndarray, set1: tuple, set2: tuple, title: str) -> Figure:
    """Roll and pitch by eq. 4.1.2.1 set 1 and set 2 (degrees) over time, and their difference."""
    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, name, a1, a2 in ((axs[0], "roll", set1[0], set2[0]), (axs[1], "pitch", set1[1], set2[1])):
        ax.plot(t, a1, lw=0.7, label=f"set 1 {name}")
        ax.plot(t, a2, lw=0.7, label=f"set 2 {name} (literal)")
        ax.plot(t, -a2, lw=0.7, ls="--", label=f"minus set 2 {name}")
        ax.set_ylabel(f"{name} (deg)")
        ax.legend(fontsize=7, loc="upper right")
    axs[0].set_title(title)
    axs[1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def gyro_bias(t: np.ndarray, gyro_xyz: np.ndarray, bias: np.ndarray, title: str) -> Figure:
    """Figure 4.2.1.1 (left and right): the still log's gyro readings with the bias per axis."""
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    for k, c in enumerate("xyz"):
        for ax in axs:
            ax.plot(t, gyro_xyz[:, k], lw=0.7, color=f"C{k}", label=f"{c}")
            ax.axhline(bias[k], color=f"C{k}", ls="--", lw=1)
    axs[0].set(xlabel="time (s)", ylabel="rate (rad/s)", title=title)
    lo, hi = np.min(bias) - 0.01, np.max(bias) + 0.01
    axs[1].set(xlabel="time (s)", ylim=(lo, hi), title="zoom: dashed = bias")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def headings(curves: dict, title: str, ref: tuple | None = None, ylabel: str = "heading (deg)") -> Figure:
    """Heading/yaw curves (degrees, [0, 360)) against time; ``ref = (t, deg, label)`` drawn as dots."""
    fig, ax = plt.subplots(figsize=(9, 4))
    if ref is not None:
        ax.plot(ref[0], ref[1], ".", ms=1.5, color="0.5", label=ref[2])
    for name, (t, h) in curves.items():
        ax.plot(t, h, ".", ms=1.2, label=name)
    ax.set(xlabel="time (s)", ylabel=ylabel, ylim=(0, 360), title=title)
    ax.legend(fontsize=7, markerscale=6, loc="upper right")
    fig.tight_layout()
    return fig


def heading_error(curves: dict, title: str) -> Figure:
    """Continuous (unwrapped) heading difference to a reference, degrees, one curve per method."""
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for name, (t, d) in curves.items():
        ax.plot(t, d, lw=1, label=name)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="time (s)", ylabel="heading - phone heading (deg)", title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def attitude_comparison(estimates: dict, title: str, start_s: float | None = None,
                        length_s: float | None = None) -> Figure:
    """Roll and pitch (degrees) of several :class:`~walktraj.attitude.AttitudeEstimate` over time."""
    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, e in estimates.items():
        k = np.ones(len(e.t), bool)
        if start_s is not None:
            k = (e.t >= start_s) & (e.t < start_s + (length_s or np.inf))
        axs[0].plot(e.t[k], e.roll_deg[k], lw=0.8, label=name)
        axs[1].plot(e.t[k], e.pitch_deg[k], lw=0.8, label=name)
    axs[0].set(ylabel="roll (deg)", title=title)
    axs[1].set(ylabel="pitch (deg)", xlabel="time (s)")
    axs[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig
