"""Pedestrian dead reckoning (thesis 5.2.3): a track from steps (or speed) and a heading.

The thesis writes eq. 5.2.3.1 as ``X_n = X_(n-1) + L cos(h)``, ``Y_n = Y_(n-1) + L sin(h)`` with the
heading ``h`` measured clockwise from north. With that heading, its X axis points north and its Y
axis east (cos h is the northward part of a step, sin h the eastward part). Here tracks are
east/north (:class:`walktraj.track.Track`): ``east = Y``, ``north = X``; :func:`thesis_xy` gives the
thesis' (X, Y) back for its figures. Eq. 5.2.3.2 does the same per gyro sample with
``speed * (1 / sample frequency)``; :func:`dead_reckon_samples` uses each sample's real interval
instead, since phone logs are not evenly sampled.
"""
from __future__ import annotations

import numpy as np

from .angles import interp_angle
from .track import Track


def dead_reckon_steps(step_times_s, step_lengths_m, heading_t_s, heading_deg, t0_s: float | None = None,
                      label: str = "step dead reckoning") -> Track:
    """Eq. 5.2.3.1: one displacement of one step length per step, along the heading at that step.

    Parameters
    ----------
    step_times_s : ndarray, shape (n,)
        Step times (s).
    step_lengths_m : float or ndarray, shape (n,)
        Step lengths (m).
    heading_t_s : ndarray, shape (m,)
        Times (s) of the heading samples.
    heading_deg : ndarray, shape (m,)
        Heading (degrees clockwise from north), interpolated at each step across 0/360.
    t0_s : float, optional
        Time (s) of the track's starting point (0, 0); default one median step interval before the
        first step (the start of the first step), or the first step's time if there is only one.
    label : str

    Returns
    -------
    Track
        n + 1 points: the start, then the position after each step (east, north in m).
    """
    ts = np.asarray(step_times_s, dtype=float)
    L = np.broadcast_to(np.asarray(step_lengths_m, dtype=float), ts.shape)
    if len(ts) == 0:
        t0 = float(heading_t_s[0]) if t0_s is None else t0_s
        return Track(t=np.array([t0]), east_m=np.zeros(1), north_m=np.zeros(1), label=label)
    h = np.radians(interp_angle(ts, heading_t_s, heading_deg))
    if t0_s is None:
        t0_s = float(ts[0] - (np.median(np.diff(ts)) if len(ts) > 1 else 0.0))
    east = np.concatenate([[0.0], np.cumsum(L * np.sin(h))])
    north = np.concatenate([[0.0], np.cumsum(L * np.cos(h))])
    return Track(t=np.concatenate([[t0_s], ts]), east_m=east, north_m=north, label=label)


def dead_reckon_samples(t_s, speed_mps, heading_deg, label: str = "speed dead reckoning") -> Track:
    """Eq. 5.2.3.2 with the real sample interval: ``d = v_n (t_n - t_(n-1))`` along ``h_n``.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Sample times (s), e.g. the gyro's.
    speed_mps : ndarray, shape (n,)
        Speed at each sample (m/s); NaN counts as standing still.
    heading_deg : ndarray, shape (n,)
        Heading at each sample (degrees clockwise from north).
    label : str

    Returns
    -------
    Track
        One point per sample, starting at (0, 0).
    """
    t = np.asarray(t_s, dtype=float)
    v = np.nan_to_num(np.asarray(speed_mps, dtype=float), nan=0.0)
    h = np.radians(np.asarray(heading_deg, dtype=float))
    d = np.concatenate([[0.0], v[1:] * np.diff(t)])
    return Track(t=t, east_m=np.cumsum(d * np.sin(h)), north_m=np.cumsum(d * np.cos(h)), label=label)


def speed_at(t_s, step_times_s, step_speed_mps, walking=None) -> np.ndarray:
    """The step speed held from each step until the next (as the thesis' program does).

    Parameters
    ----------
    t_s : ndarray, shape (m,)
        Query times (s).
    step_times_s : ndarray, shape (n,)
        Step times (s).
    step_speed_mps : ndarray, shape (n,)
        Speed of each step (m/s), e.g. :func:`walktraj.steps.step_speed`.
    walking : list of (start_s, end_s), optional
        Walking segments; outside them the speed is 0 (the thesis holds it everywhere).

    Returns
    -------
    ndarray, shape (m,)
        Speed (m/s); 0 before the first step.
    """
    t = np.asarray(t_s, dtype=float)
    ts = np.asarray(step_times_s, dtype=float)
    v = np.asarray(step_speed_mps, dtype=float)
    i = np.searchsorted(ts, t, side="right") - 1
    out = np.where(i >= 0, v[np.clip(i, 0, max(len(v) - 1, 0))] if len(v) else 0.0, 0.0)
    if walking is not None:
        inside = np.zeros(len(t), dtype=bool)
        for a, b in walking:  # a few segments
            inside |= (t >= a) & (t <= b)
        out = np.where(inside, out, 0.0)
    return out


def thesis_xy(track: Track) -> tuple[np.ndarray, np.ndarray]:
    """The thesis' (X, Y) of eq. 5.2.3.1 for a track: X = north, Y = east (m)."""
    return track.north_m, track.east_m


def closure_error_m(track: Track) -> float:
    """Distance (m) between a track's first and last point (0 for a perfectly closed loop)."""
    return float(np.hypot(track.east_m[-1] - track.east_m[0], track.north_m[-1] - track.north_m[0]))
