"""Figures of the accuracy chapter: per-walk errors by method as box and strip plots."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

ORDER = ("thesis", "ours", "raw GPS", "phone")
COLOURS = {"thesis": "tab:orange", "ours": "tab:blue", "raw GPS": "tab:grey", "phone": "tab:green"}


def error_strip(df: pd.DataFrame, metric: str, title: str, ax=None, absolute: bool = False,
                target: float | None = None, log: bool = False, target_label: str | None = None):
    """Box plot per method of ``metric`` over walks, each walk a dot.

    Parameters
    ----------
    df : DataFrame
        Rows ``method, metric, value, unit`` (:mod:`walktraj.accuracy`).
    metric : str
    title : str
        Names the walks and methods shown.
    absolute : bool
        Plot |value|.
    target : float, optional
        Draw the target as a dashed line (and its negative for signed values).
    target_label : str, optional
        Its legend entry; by default "target <limit> <unit of the metric>" ("x" written "×").
    """
    d = df[df.metric == metric]
    methods = [m for m in ORDER if m in set(d.method)]
    vals = [np.abs(d[d.method == m].value.to_numpy()) if absolute else d[d.method == m].value.to_numpy()
            for m in methods]
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 3.4))
    ax.boxplot(vals, showfliers=False, widths=0.5)
    ax.set_xticks(range(1, len(methods) + 1), methods)
    rng = np.random.default_rng(0)
    for i, (m, v) in enumerate(zip(methods, vals), start=1):
        ax.plot(i + rng.uniform(-0.12, 0.12, len(v)), v, "o", ms=4, alpha=0.75, color=COLOURS[m])
    unit = str(d.unit.iloc[0]) if len(d) else ""
    if target is not None:
        if target_label is None:
            target_label = f"target {target:g} {'× ' + unit[2:] if unit.startswith('x ') else unit}".rstrip()
        ax.axhline(target, ls="--", color="k", lw=0.8, label=target_label)
        if not absolute and d.value.min() < 0:
            ax.axhline(-target, ls="--", color="k", lw=0.8)
        ax.legend(loc="best", fontsize=8)
    if log:
        from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

        ax.set_yscale("log")
        # Plain numbers at 1, 2, 5 x 10^k; unlabelled minor ticks (mathtext 6x10^1 labels are unreadable).
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    shown = "× " + unit[2:] if unit.startswith("x ") else unit
    ax.set_ylabel(f"{'|' + metric + '|' if absolute else metric} ({shown})")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return ax


def heading_boxes(errors: dict[str, np.ndarray], title: str, ax=None):
    """Distribution of |heading error| (degrees) per method, all walks pooled, log scale."""
    methods = [m for m in ORDER if m in errors]
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 3.4))
    ax.boxplot([np.maximum(np.abs(errors[m]), 1e-3) for m in methods], whis=(5, 95), showfliers=False,
               widths=0.5)
    ax.set_xticks(range(1, len(methods) + 1), methods)
    ax.set_yscale("log")
    ax.set_ylabel("|heading error| (deg); whiskers 5-95 %")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return ax


def heading_pitch_plot(df: pd.DataFrame, title: str, ax=None):
    """Median |heading error| (degrees) against the phone's pitch, one line per method."""
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 3.4))
    for m, g in df.groupby("method"):
        ax.plot(g.pitch_deg, g.median_abs_error_deg, "o-", color=COLOURS.get(m), label=m)
    ax.set_xlabel("pitch of the phone in the hand (deg, top up)")
    ax.set_ylabel("median |heading error| (deg)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    return ax
