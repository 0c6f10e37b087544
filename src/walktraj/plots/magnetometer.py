"""Figures and tables of chapter 3 (thesis 4.3: magnetometer calibration and compass heading).

Plotting boilerplate only: the numbers come from :mod:`walktraj.magnetometer`. Every function
returns a matplotlib Figure (or a DataFrame) and takes the walk and method names for the titles.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..angles import angdiff, interp_angle


def calibration_3d(raw: np.ndarray, fit, title: str, radius: float | None = None) -> Figure:
    """The thesis' figure 4.3.1.6.1: raw and corrected samples in 3-D, fitted ellipsoid, ideal sphere.

    Parameters
    ----------
    raw : ndarray, shape (n, 3)
        Raw field (µT).
    fit : EllipsoidFit
    title : str
        Names the walk / log and the method.
    radius : float, optional
        Radius (µT) of the corrected sphere; default the shortest radius (the thesis' way).
    """
    cor = fit.correct(raw, radius)
    r = float(np.min(fit.radii)) if radius is None else radius
    fig = plt.figure(figsize=(11, 5))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    ax1.plot(*raw.T, ".", ms=3, color="tab:blue", label="raw")
    ax1.plot(*cor.T, ".", ms=3, color="tab:red", label="hard + soft iron removed")
    ax1.plot_wireframe(*fit.surface(24), color="tab:blue", lw=0.3, alpha=0.5)
    ax1.set_title("raw (blue) with the fitted ellipsoid,\ncorrected (red)")
    ax1.legend(loc="upper left", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 24))
    ax2.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v),
                       color="0.6", lw=0.3)
    ax2.plot(*cor.T, ".", ms=3, color="tab:red")
    ax2.set_title(f"corrected samples on the ideal sphere (r = {r:.1f} µT)")
    for ax in (ax1, ax2):
        ax.set_xlabel("x (µT)")
        ax.set_ylabel("y (µT)")
        ax.set_zlabel("z (µT)")
        ax.set_box_aspect((1, 1, 1))
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def coverage_projections(fields: dict[str, np.ndarray], title: str) -> Figure:
    """Field samples projected on the device x-y and x-z planes, one colour per log.

    A figure-eight waving fills a sphere; a walk with the phone held level traces a ring.

    Parameters
    ----------
    fields : dict of name -> ndarray, shape (n, 3)
        Field samples (µT) per log.
    """
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for name, xyz in fields.items():
        for ax, (i, j) in zip(axes, [(0, 1), (0, 2), (1, 2)]):
            ax.plot(xyz[:, i], xyz[:, j], ".", ms=1.5, alpha=0.5, label=name)
    for ax, (a, b) in zip(axes, ["xy", "xz", "yz"]):
        ax.set_xlabel(f"{a} (µT)")
        ax.set_ylabel(f"{b} (µT)")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend(fontsize=8, markerscale=6)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def heading_vs_phone(curves: dict[str, tuple[np.ndarray, np.ndarray]], t_phone: np.ndarray,
                     phone_deg: np.ndarray, title: str, phone_label: str = "phone") -> Figure:
    """The thesis' figure 4.3.2.3: computed headings against the phone's own over the walk.

    Parameters
    ----------
    curves : dict of label -> (t, heading_deg)
        Computed headings (s, degrees).
    t_phone, phone_deg : ndarray
        The phone's heading (s, degrees).
    """
    fig, (ax, axd) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    ax.plot(t_phone, phone_deg, color="k", lw=1.0, label=phone_label)
    for label, (t, h) in curves.items():
        ax.plot(t, h, lw=0.6, alpha=0.8, label=label)
        d = angdiff(interp_angle(t_phone, t, h), phone_deg)
        axd.plot(t_phone, d, lw=0.6, label=label)
    ax.set_ylabel("heading (deg)")
    ax.set_ylim(0, 360)
    ax.legend(fontsize=8, loc="upper right")
    axd.axhline(0, color="k", lw=0.5)
    axd.set_ylabel("minus phone (deg)")
    axd.set_xlabel("time (s)")
    axd.set_ylim(-40, 40)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def disturbance(ch, title: str) -> Figure:
    """Field strength and inclination over the walk, the model's values, flagged spans shaded.

    Parameters
    ----------
    ch : CompassHeading
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 5), sharex=True)
    a1.plot(ch.t, ch.field_uT, lw=0.5, label="measured")
    a2.plot(ch.t, ch.dip_deg, lw=0.5, label="measured")
    if ch.model is not None:
        a1.axhline(ch.model.total_uT, color="k", ls="--", lw=0.8, label=f"{ch.model.model}")
        a2.axhline(ch.model.inclination_deg, color="k", ls="--", lw=0.8, label=f"{ch.model.model}")
    for a, b in ch.disturbed_spans():
        for ax in (a1, a2):
            ax.axvspan(a, b + 0.05, color="tab:red", alpha=0.25, lw=0)
    a1.set_ylabel("field strength (µT)")
    a2.set_ylabel("inclination (deg)")
    a2.set_xlabel("time (s)")
    a1.legend(fontsize=8, loc="upper right")
    fig.suptitle(title + " (red: flagged as disturbed)")
    fig.tight_layout()
    return fig


def _fitted_on(source) -> str:
    """Readable "fitted on" cell: the thesis fits the walk itself without checking its coverage."""
    if not source:
        return "–"
    if str(source).startswith("walk itself"):
        return "the walk, no coverage check"
    return {"walk": "the walk (coverage checked)"}.get(source, str(source))


def difference_table(rows: list[dict]) -> pd.DataFrame:
    """Per walk and method: calibration (and what it was fitted on), declination, median / 95th
    percentile |difference|."""
    from ..magnetometer import METHODS

    if not rows:  # no walk of the selection has a magnetometer: an empty table, same columns
        rows = [{k: None for k in ("walk", "method", "calibration", "fitted_on", "declination_deg",
                                   "median_abs_diff_deg", "p95_abs_diff_deg", "bias_deg", "disturbed_fraction")}]
        return difference_table(rows).iloc[0:0]
    df = pd.DataFrame(rows)
    df["method"] = df["method"].map(METHODS)
    df["fitted_on"] = df["fitted_on"].map(_fitted_on) if "fitted_on" in df else "–"
    df = df.rename(columns={"walk": "walk", "calibration": "calibration", "fitted_on": "fitted on",
                            "declination_deg": "declination (deg)",
                            "median_abs_diff_deg": "median |diff| (deg)", "p95_abs_diff_deg": "95th pct |diff| (deg)",
                            "bias_deg": "median diff (deg)", "disturbed_fraction": "disturbed (share)"})
    cols = ["walk", "method", "calibration", "fitted on", "declination (deg)", "median |diff| (deg)",
            "95th pct |diff| (deg)", "median diff (deg)", "disturbed (share)"]
    if "reference" in df:
        cols.append("reference")
    return df[cols].set_index(["walk", "method"]).round(2)
