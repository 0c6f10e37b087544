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

from dataclasses import dataclass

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


@dataclass
class PdrHeading:
    """The heading dead reckoning uses, and how it was made.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times (s).
    heading_deg : ndarray, shape (n,)
        Degrees clockwise from north (or from the start direction when ``absolute`` is False).
    offset_deg : float
        Constant added to the gyro heading (degrees).
    absolute : bool
        True when the offset came from a compass (the track is north-up), False for a relative one.
    source : str
        One sentence: which gyro heading, which offset.
    """

    t: np.ndarray
    heading_deg: np.ndarray
    offset_deg: float
    absolute: bool
    source: str


#: Crossover period (s) of the gyro/compass blend: turns (a few seconds) come from the gyro, the
#: direction over longer times from the compass. At the thesis walk's residual gyro drift of about
#: 0.5 deg/s (the program's "magic" 0.0085 rad/s) the gyro alone is off by 10 degrees after 20 s,
#: more than the compass' median error against the GPS course there (chapter 3), so the compass
#: must take over on that time scale.
BLEND_PERIOD_S = 20.0


def pdr_heading(walk, method: str = "blend", compass=None, bias_rad_s=None) -> PdrHeading:
    """Heading for dead reckoning from chapter 2's gyro attitude and chapter 3's compass.

    The turns come from chapter 2's tilt-compensated gyro attitude (:func:`walktraj.attitude.ahrs`:
    gyro and accelerometer, no magnetometer), which follows the phone's rotation about the vertical
    however it is held. The direction comes from chapter 3's compass
    (:func:`walktraj.magnetometer.compass_heading`, true north), samples flagged as disturbed left out.

    Parameters
    ----------
    walk : Walk
        Needs ``gyro``; ``mag`` for an absolute heading.
    method : {"blend", "gyro", "compass"}
        "blend": gyro plus the zero-phase low-pass (crossover :data:`BLEND_PERIOD_S`) of
        (compass - gyro), a complementary filter without delay; "gyro": the gyro heading turned
        by one constant, the circular median of (compass - gyro) over the walk, so the compass
        cannot bend the track but gyro drift can; "compass": the compass alone. Without a usable
        compass every method falls back to the gyro relative to the phone's first direction.
    compass : CompassHeading, optional
        Chapter 3's compass heading; computed here when None and the walk has a magnetometer.
    bias_rad_s : array_like, shape (3,), optional
        Gyro bias (rad/s) removed first (e.g. from a calibration log or stillness).

    Returns
    -------
    PdrHeading
    """
    from . import attitude, filters
    from .angles import angdiff, wrap360

    if method not in ("blend", "gyro", "compass"):
        raise ValueError(f"method must be 'blend', 'gyro' or 'compass', not {method!r}")
    est = attitude.ahrs(walk, bias_rad_s=bias_rad_s)
    gyro = est.heading_deg
    if compass is None and walk.mag is not None:
        from . import magnetometer

        try:
            compass = magnetometer.compass_heading(walk)
        except ValueError:
            compass = None
    ok = None if compass is None else np.isfinite(compass.true_deg) & ~np.asarray(compass.disturbed, dtype=bool)
    if ok is None or ok.sum() < 10:
        return PdrHeading(est.t, gyro, 0.0, False, "gyro (chapter 2 AHRS) relative to the first direction: no usable compass")
    cname = f"compass (chapter 3, {compass.calibration} calibration)"
    if method == "compass":
        return PdrHeading(compass.t[ok], compass.true_deg[ok], 0.0, True, cname)
    d = angdiff(compass.true_deg[ok], interp_angle(compass.t[ok], est.t, gyro))
    r = np.radians(d)
    mean = np.degrees(np.arctan2(np.sin(r).mean(), np.cos(r).mean()))
    off = float(mean + np.median(angdiff(d, mean)))  # circular median of compass - gyro
    if method == "gyro":
        return PdrHeading(est.t, wrap360(gyro + off), off, True,
                          f"gyro (chapter 2 AHRS) turned by {off:.1f} deg, the circular median of {cname} minus gyro")
    # Blend: the difference compass - gyro, unwrapped around the constant offset, on the gyro's
    # times, low-passed forward and backward (no delay) and added back to the gyro.
    diff = off + np.interp(est.t, compass.t[ok], angdiff(d, off))
    fs = float(1.0 / np.median(np.diff(est.t)))
    smooth = filters.zero_phase_lowpass(diff, fs, 1.0 / BLEND_PERIOD_S, order=2)
    return PdrHeading(est.t, wrap360(gyro + smooth), off, True,
                      f"gyro (chapter 2 AHRS) + {cname}, complementary blend, crossover {BLEND_PERIOD_S:g} s")


@dataclass
class TrackError:
    """How far a dead-reckoned track is from a reference track (both east/north, m).

    Attributes
    ----------
    end_m : float
        Distance between the two at the track's last time (m).
    rms_m : float
        Root-mean-square distance over the reference's times inside the track's span (m).
    max_m : float
        Largest such distance (m).
    end_pct : float
        ``end_m`` as a percentage of the track's path length.
    """

    end_m: float
    rms_m: float
    max_m: float
    end_pct: float


def track_error(track: Track, reference: Track) -> TrackError:
    """Compare ``track`` with ``reference`` after moving the reference to start where the track does.

    The reference (e.g. the smoothed GPS track) is shifted so that, at the track's first time, both
    are at the same point; then both are compared at the reference's times within the track's span.

    Parameters
    ----------
    track, reference : Track

    Returns
    -------
    TrackError
    """
    e0, n0 = reference.at(track.t[0])
    sel = (reference.t >= track.t[0]) & (reference.t <= track.t[-1])
    te, tn = track.at(reference.t[sel])
    d = np.hypot(te - (reference.east_m[sel] - e0), tn - (reference.north_m[sel] - n0))
    re, rn = reference.at(track.t[-1])
    end = float(np.hypot(track.east_m[-1] - (re - e0), track.north_m[-1] - (rn - n0)))
    return TrackError(end, float(np.sqrt(np.mean(d ** 2))) if len(d) else float("nan"),
                      float(d.max()) if len(d) else float("nan"), 100.0 * end / max(track.distance_m, 1e-9))
