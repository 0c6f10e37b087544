"""How well does it work: the thesis' method and ours against ground truth.

On synthetic walks (:mod:`walktraj.simulate`, exact truth) every error is measured: step count,
distance, compass heading, track (RMSE and maximum), and the error at the end of the walk's GPS
outage, with raw GPS (and, for the heading, the phone's own compass) as the baseline. On real logs
only what their ground truth allows: step count (foot pads or a stated count) and distance (stated).

Methods compared:

* **thesis**: the thesis' step detector, its compass heading, its fusion (final run);
* **ours**: the default step detector, our calibrated, tilt-compensated compass, the EKF;
* **raw GPS**: the fixes themselves (for the outage: the last fix before it, held);
* **GPS floor**: not a method but a limit: the root-mean-square error of the best estimate any
  method could make from the walk's fixes even if it knew the track's shape exactly (perfect dead
  reckoning) and the GPS error's true statistics (:func:`gps_offset_floor`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .angles import angdiff, interp_angle
from .steps import STEP_MATCH_S  # noqa: F401  (one matching tolerance for every chapter)


def _path_length(e, n) -> float:
    return float(np.sum(np.hypot(np.diff(e), np.diff(n))))


@dataclass
class SyntheticResult:
    """The errors of one synthetic walk.

    Attributes
    ----------
    walk : str
        The config's name.
    rows : list of dict
        One per (method, metric): ``walk, rate_hz, method, metric, value, unit``.
    heading_errors : dict of str to ndarray
        Signed heading errors (degrees) per method, for distributions.
    """

    walk: str
    rows: list
    heading_errors: dict


def gps_offset_floor(t_s, sigma_m, tau_s: float) -> float:
    """RMS error (m, horizontal) of the best estimate of where a track lies, from its fixes alone.

    With dead reckoning perfect, the track's shape is known and only its position is not: the
    fixes ``y_k = c + g_k`` measure that offset ``c`` through a GPS error ``g`` that is first-order
    Gauss-Markov, ``g_k = sigma_k z_k`` (``z`` of unit variance, correlation time ``tau_s``), on
    each axis. The best linear unbiased estimate of ``c`` has variance ``1 / (1' S^-1 1)`` with
    ``S_ij = sigma_i sigma_j exp(-|t_i - t_j| / tau)``; the horizontal RMS is that times 2, rooted.
    No method that uses these fixes (and no other absolute reference) can do better on average;
    a single walk's realised error scatters around it (the median of a 2-D Gaussian error is 0.83
    of its RMS).

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Fix times (s).
    sigma_m : ndarray, shape (n,)
        Per-axis sigma (m) of each fix's error.
    tau_s : float
        Correlation time (s) of the error.
    """
    t = np.asarray(t_s, dtype=float)
    sig = np.broadcast_to(np.asarray(sigma_m, dtype=float), t.shape)
    if len(t) == 0:
        return float("nan")
    if not np.any(sig > 0):  # exact fixes: the offset is known exactly
        return 0.0
    S = np.outer(sig, sig) * np.exp(-np.abs(t[:, None] - t[None, :]) / float(tau_s))
    # a tiny white part keeps S invertible for fixes a few ms apart; it adds 1e-6 of the variance
    S[np.diag_indices_from(S)] *= 1.0 + 1e-6
    one = np.ones(len(t))
    return float(np.sqrt(2.0 / (one @ np.linalg.solve(S, one))))


def _floor_rows(config, truth, gps_t, walked_m: dict) -> list[tuple[str, float, str]]:
    """(metric, value, unit) of the GPS floor for a synthetic walk (see :func:`gps_offset_floor`)."""
    from .simulate import gps_error_scale

    t = np.asarray(gps_t, dtype=float)
    sig = config.gps_sigma_m * gps_error_scale(t, truth.gps_outages, config.gps_reacquire_factor)
    out = []
    raw_rms = float(np.sqrt(np.mean(2.0 * sig ** 2)))  # the raw fixes' expected RMS error
    floor_m = gps_offset_floor(t, sig, config.gps_tau_s)
    out.append(("track RMSE", floor_m, "m"))
    out.append(("track RMSE ratio", floor_m / raw_rms if raw_rms > 0 else float("nan"), "x raw GPS"))
    for (a, _), walked in walked_m.items():
        before = t < a
        out.append(("outage end error", 100.0 * gps_offset_floor(t[before], sig[before], config.gps_tau_s) / walked,
                    "% of distance in outage"))
    return out


@dataclass
class _Outage:
    """One GPS outage of a synthetic walk, with what scoring a track at its end needs."""

    start_s: float
    end_s: float
    t_end: float      # the first fix after the outage (s)
    t_last: float     # the last fix before it (s)
    walked_m: float   # true distance walked from the outage's start to t_end
    drift_m: float    # ... from t_last to t_end
    xe: float         # true position at t_end (m)
    xn: float
    se: float         # true position at t_last (m)
    sn: float
    before: np.ndarray  # indices of the fixes before the outage

    def score(self, tr) -> tuple[float, float]:
        """(end error, drift) of a causal track, both % of the distance walked.

        The end error is the distance from the truth just before the first fix after the outage;
        the drift is how much the error grew from the last fix before it, i.e. what the dead
        reckoning added to the error the fixes had set.
        """
        e, n = tr.at(self.t_end - 1e-3)
        e0, n0 = tr.at(self.t_last)
        end = 100.0 * np.hypot(e - self.xe, n - self.xn) / self.walked_m
        drift = 100.0 * np.hypot((e - self.xe) - (e0 - self.se), (n - self.xn) - (n0 - self.sn)) / self.drift_m
        return float(end), float(drift)


def _outages(gps_t, truth, te, tn, cum) -> list[_Outage]:
    """The walk's outages that have a fix on both sides, on the local plane of ``te, tn``."""
    out = []
    for a, b in truth.gps_outages:
        after = gps_t[gps_t >= b]
        before = np.flatnonzero(gps_t < a)
        if not len(after) or not len(before):
            continue
        t_end, t_last = float(after[0]), float(gps_t[before[-1]])
        c_end = np.interp(t_end, truth.t, cum)
        out.append(_Outage(a, b, t_end, t_last, float(c_end - np.interp(a, truth.t, cum)),
                           float(c_end - np.interp(t_last, truth.t, cum)),
                           float(np.interp(t_end, truth.t, te)), float(np.interp(t_end, truth.t, tn)),
                           float(np.interp(t_last, truth.t, te)), float(np.interp(t_last, truth.t, tn)), before))
    return out


@dataclass
class _TruthOnPlane:
    """A synthetic walk's truth on the fusion's local plane, with what the scores need.

    Attributes
    ----------
    te, tn : ndarray, shape (n,)
        The truth's east and north (m) at ``truth.t``.
    cum : ndarray, shape (n,)
        Distance walked (m) at ``truth.t``.
    raw_gps_rmse_m : float
        RMS distance (m) of the walk's fixes from the truth.
    outages : list of _Outage
    """

    te: np.ndarray
    tn: np.ndarray
    cum: np.ndarray
    raw_gps_rmse_m: float
    outages: list


def _truth_on_plane(w, src, truth) -> _TruthOnPlane:
    """The truth of walk ``w`` on the plane of its sources ``src`` (:func:`walktraj.fusion.prepare`)."""
    te, tn = src.plane.to_enu(truth.lat, truth.lon)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(te), np.diff(tn)))])
    return _TruthOnPlane(te, tn, cum, _raw_gps_rmse(w, src.plane, truth, te, tn), _outages(w.gps.t, truth, te, tn, cum))


def _ekf_scores(inp, noise, truth, frame: _TruthOnPlane):
    """Our EKF on ``inp`` with ``noise``: its smoothed track, and the forward pass's
    (end error, drift) at each of ``frame``'s outages (:meth:`_Outage.score`)."""
    from . import fusion

    smoothed = fusion.ekf(inp, noise, smooth=True).track()
    causal = fusion.ekf(inp, noise, smooth=False).track()
    return smoothed, [o.score(causal) for o in frame.outages]


#: The outage scores of a run that fits nothing on the fixes from the outage's start on
#: (:func:`_fitted_before`): end error and drift, as ``"outage end error"`` and ``"outage drift"``.
OUTAGE_FITTED_BEFORE = ("outage end error, fits before it", "outage drift, fits before it")


def _fitted_before(walk, src, start_s: float) -> dict:
    """Each method's causal track as a phone would have it at the end of an outage from ``start_s``:
    every fix from the outage's start on withheld, so neither the walk-level fits (step length,
    initial heading, the GPS error's white part and correlation time, :func:`walktraj.fusion.withhold_fixes`
    and :func:`walktraj.fusion.ekf_inputs`) nor the filter see a fix after it."""
    import math

    from . import fusion

    outs = [(float(start_s), math.inf)]
    kept = fusion.withhold_fixes(src, outs)
    return {"thesis": fusion.run_track(walk, "thesis", sources=kept, gps_outages=outs).track,
            "ours": fusion.run_track(walk, "ekf", sources=kept, gps_outages=outs, smooth=False).track}


def evaluate_synthetic(log, truth, gyro_calibration=None, compass_calibration=None, name: str = "",
                       config=None) -> SyntheticResult:
    """Run both methods on one synthetic log and measure them against its truth.

    Parameters
    ----------
    log, gyro_calibration, compass_calibration : path-like
        The files :func:`walktraj.simulate.write_suite` wrote (loaded here like any log).
    truth : walktraj.simulate.Truth
    name : str
    config : walktraj.simulate.SimConfig, optional
        The walk's configuration: with it, the GPS floor (its true GPS error statistics) is added.

    Returns
    -------
    SyntheticResult
    """
    from . import fusion, load, magnetometer, steps

    w = load(log)
    gc = load(gyro_calibration) if gyro_calibration is not None else None
    cc = load(compass_calibration) if compass_calibration is not None else None
    rate = float(w.accel.rate_hz)
    rows = []

    def add(method, metric, value, unit):
        rows.append({"walk": name, "rate_hz": rate, "method": method, "metric": metric,
                     "value": float(value), "unit": unit})

    # Steps.
    n_true = truth.step_count
    # A walking bout starts after a gap of more than a second between true steps.
    first_of_bout = np.r_[True, np.diff(truth.step_times) > 1.0]
    for method, m in (("thesis", "thesis"), ("ours", "default")):
        det = steps.detect_steps(w, m).times_s
        add(method, "step count error", 100.0 * (len(det) - n_true) / n_true, "%")
        # Missed and extra steps by one-to-one matching within STEP_MATCH_S (chapter 4's
        # match_steps); a first step of a bout with no detection near it at all is also counted.
        _, n_missed, n_extra, _ = steps.match_steps(det, truth.step_times, STEP_MATCH_S)
        alone = (np.abs(truth.step_times[:, None] - det[None, :]).min(axis=1) > STEP_MATCH_S
                 if len(det) else np.ones(n_true, bool))
        add(method, "steps missed", n_missed, "steps")
        add(method, "first steps of bouts missed", (alone & first_of_bout).sum(), "steps")
        add(method, "extra steps", n_extra, "steps")

    # Tracks, on the fusion's own local plane; the truth goes onto the same plane.
    src = fusion.prepare(w, gc, cc)
    plane = src.plane
    frame = _truth_on_plane(w, src, truth)
    te, tn, cum = frame.te, frame.tn, frame.cum
    tracks = {"thesis": fusion.run_track(w, "thesis", sources=src).track,
              "ours": fusion.run_track(w, "ekf", sources=src).track}
    # At the end of an outage only what was known then counts: the EKF's forward (causal) pass.
    causal = dict(tracks, ours=fusion.run_track(w, "ekf", sources=src, smooth=False).track)
    ge, gn = plane.to_enu(w.gps.lat, w.gps.lon)
    for method, tr in tracks.items():
        err = np.hypot(tr.east_m - np.interp(tr.t, truth.t, te), tr.north_m - np.interp(tr.t, truth.t, tn))
        add(method, "track RMSE", np.sqrt(np.mean(err**2)), "m")
        add(method, "track max error", err.max(), "m")
        add(method, "track length error", 100.0 * (tr.distance_m - truth.distance_m) / truth.distance_m, "%")
    gerr = np.hypot(ge - np.interp(w.gps.t, truth.t, te), gn - np.interp(w.gps.t, truth.t, tn))
    add("raw GPS", "track RMSE", np.sqrt(np.mean(gerr**2)), "m")
    add("raw GPS", "track max error", gerr.max(), "m")
    add("raw GPS", "track length error", 100.0 * (_path_length(ge, gn) - truth.distance_m) / truth.distance_m, "%")
    # Distance from the steps (chapter 4): the thesis' count x 0.7 m; ours Weinberg lengths with K
    # fitted on the walk's GPS; raw GPS: the smoothed good fixes' path length.
    row = steps.summary_row(w, None, name)
    for method, key in (("thesis", "thesis_0.7m"), ("ours", "weinberg_gps"), ("raw GPS", "gps_m")):
        if np.isfinite(row[key]):
            add(method, "distance error", 100.0 * (row[key] - truth.distance_m) / truth.distance_m, "%")
    # That GPS distance sums only the runs of good fixes (steps.gps_distance): the share of the
    # true distance walked inside them says how much of the walk it saw at all.
    gd = steps.gps_distance(w)
    if gd is not None and truth.distance_m > 0:
        covered = sum(np.interp(b, truth.t, cum) - np.interp(a, truth.t, cum) for a, b in gd.stretches)
        add("raw GPS", "GPS distance coverage", 100.0 * covered / truth.distance_m, "% of true distance")

    # The end of each GPS outage of the walk: the error at the first fix after it.
    walked_in = {}
    for o in frame.outages:
        walked_in[(o.start_s, o.end_s)] = o.walked_m
        for method, tr in causal.items():
            end, drift = o.score(tr)
            add(method, "outage end error", end, "% of distance in outage")
            add(method, "outage drift", drift, "% of distance in outage")
        for method, tr in _fitted_before(w, src, o.start_s).items():
            for metric, v in zip(OUTAGE_FITTED_BEFORE, o.score(tr)):
                add(method, metric, v, "% of distance in outage")
        k = o.before[-1]
        add("raw GPS", "outage end error", 100.0 * np.hypot(ge[k] - o.xe, gn[k] - o.xn) / o.walked_m,
            "% of distance in outage")
        add("truth", "outage length", o.t_end - o.start_s, "s")
    if config is not None:
        for metric, value, unit in _floor_rows(config, truth, w.gps.t, walked_in):
            add("GPS floor", metric, value, unit)

    # Compass heading against the true heading of the phone's top.
    truth_h = lambda t: interp_angle(t, truth.t, truth.phone_heading_deg)  # noqa: E731
    herr = {}
    for method, m in (("thesis", "thesis"), ("ours", "default")):
        ch = magnetometer.compass_heading(w, cc, method=m)
        ok = np.isfinite(ch.true_deg)
        herr[method] = angdiff(ch.true_deg[ok], truth_h(ch.t[ok]))
    if w.heading is not None:
        ok = np.isfinite(w.heading.true_deg)
        herr["phone"] = angdiff(w.heading.true_deg[ok], truth_h(w.heading.t[ok]))
    for method, d in herr.items():
        add(method, "heading median |error|", np.median(np.abs(d)), "deg")
        add(method, "heading 95th percentile |error|", np.percentile(np.abs(d), 95), "deg")
    return SyntheticResult(name, rows, herr)


#: The runs of :func:`oracle_runs`: our EKF, then with parts of its dead reckoning replaced by
#: the truth.
ORACLE_VARIANTS = ("ours", "true step lengths", "true phone heading as compass", "true direction and step lengths",
                   "true direction and step lengths, trusted", "ideal: trusted, exact GPS error model",
                   "true walking turns as the gyro's")

#: The EKF's dead-reckoning noise terms (:class:`walktraj.fusion.EKFNoise`), and the factor the
#: "trusted" oracle run divides each of them by: told that its heading, steps and compass are
#: about exact, the filter learns little of them from the fixes.
DR_NOISE_FIELDS = ("heading_rw_deg_sqrt_s", "turn_scale_frac", "bias_rw_rad_s_sqrt_s", "step_frac",
                   "scale_rw_per_sqrt_s", "pos_rw_m_sqrt_s", "compass_deg", "compass_offset_deg",
                   "compass_offset_rw_deg_sqrt_s", "init_bias_rad_s", "init_scale")
TRUSTED_DR_FACTOR = 10.0


def _track_rmse(tr, truth, te, tn) -> float:
    """RMS distance (m) of a track from the truth (``te, tn`` on the track's plane)."""
    err2 = (tr.east_m - np.interp(tr.t, truth.t, te)) ** 2 + (tr.north_m - np.interp(tr.t, truth.t, tn)) ** 2
    return float(np.sqrt(np.mean(err2)))


def track_error_parts(tr, truth, te, tn) -> tuple[float, float]:
    """A track's error against the truth split in two (m): its offset and its shape.

    The offset is the length of the mean error vector over the track's samples: where the whole
    track lies, which only the fixes can tell (the part :func:`gps_offset_floor` bounds). The shape
    is the RMS of what is left, the errors about that mean: how the track bends away from the
    walk, which the dead reckoning decides. ``offset**2 + shape**2`` is the track's RMSE squared.

    Parameters
    ----------
    tr : walktraj.track.Track
        The track (m, on its plane).
    truth : walktraj.simulate.Truth
    te, tn : ndarray, shape (n,)
        The truth's east and north (m) at ``truth.t``, on the track's plane.

    Returns
    -------
    tuple of float
        (offset, shape), m.
    """
    de = tr.east_m - np.interp(tr.t, truth.t, te)
    dn = tr.north_m - np.interp(tr.t, truth.t, tn)
    me, mn = float(np.mean(de)), float(np.mean(dn))
    return float(np.hypot(me, mn)), float(np.sqrt(np.mean((de - me) ** 2 + (dn - mn) ** 2)))


#: The rows :func:`oracle_runs` adds for each run's track beside its RMSE ratio: its
#: :func:`track_error_parts`, each over the raw GPS RMSE.
TRACK_PARTS = ("track offset ratio", "track shape ratio")


def _raw_gps_rmse(w, plane, truth, te, tn) -> float:
    """RMS distance (m) of a walk's GPS fixes from the truth, on ``plane``."""
    ge, gn = plane.to_enu(w.gps.lat, w.gps.lon)
    return float(np.sqrt(np.mean((ge - np.interp(w.gps.t, truth.t, te)) ** 2
                                 + (gn - np.interp(w.gps.t, truth.t, tn)) ** 2)))


def _with_turns(inp, t_s, heading_deg):
    """EKF inputs whose gyro heading changes are those of ``heading_deg`` (deg at times ``t_s``)."""
    from dataclasses import replace

    h = np.interp(inp.t, t_s, np.unwrap(np.radians(heading_deg)))
    return replace(inp, dh_rad=np.r_[0.0, np.diff(h)])


def oracle_runs(log, truth, gyro_calibration=None, compass_calibration=None, name: str = "",
                config=None) -> list[dict]:
    """Our EKF on a synthetic walk again, with parts of its dead reckoning replaced by the truth.

    It says whether better sensors would bring the track nearer the GPS floor:

    * "true step lengths": every detected step gets the length of the true step nearest it;
    * "true phone heading as compass": each compass update is the true heading of the phone's top
      (an ideal compass; the hand still points the phone a little off the way it walks, and that
      offset wanders);
    * "true direction and step lengths": the true step lengths, and the true direction of travel
      for the gyro's heading changes and for the compass;
    * "..., trusted": the same, with each of the filter's dead-reckoning noise terms
      (:data:`DR_NOISE_FIELDS`) divided by :data:`TRUSTED_DR_FACTOR`;
    * "ideal: ...": the trusted run told the simulator's exact GPS error model as well (each
      fix's true sigma, no white part, the true correlation time; needs ``config``). It is
      nearly the estimator :func:`gps_offset_floor` describes (its correlated-error state keeps
      one sigma, the median fix's), so in expectation it comes close to the GPS floor: what it
      scores on a suite shows how far a suite's realised figures scatter around the floor;
    * "true walking turns as the gyro's": our inputs, with only the gyro's heading changes
      replaced by those of the direction of travel (the gyro measures the phone, which the hand
      also turns a little against the path).

    In the other runs the filter is not told: its noise model is unchanged, so it still learns
    its heading, step scale and compass offset from the fixes.

    Parameters
    ----------
    log, gyro_calibration, compass_calibration : path-like
        The files :func:`walktraj.simulate.write_suite` wrote.
    truth : walktraj.simulate.Truth
    name : str
    config : walktraj.simulate.SimConfig, optional
        The walk's configuration (its GPS error statistics), for the ideal run; without it that
        run is left out.

    Returns
    -------
    list of dict
        Rows (walk, variant, metric, value, unit): "track RMSE ratio" (the smoothed track's RMSE
        over the raw GPS RMSE, x raw GPS), its two parts :data:`TRACK_PARTS` (its
        :func:`track_error_parts` over the same RMSE), "outage end error" and "outage drift" (the forward
        filter, % of the distance walked in the outage; see :class:`_Outage`).
    """
    from dataclasses import replace

    from . import fusion, load

    w = load(log)
    src = fusion.prepare(w, load(gyro_calibration) if gyro_calibration is not None else None,
                         load(compass_calibration) if compass_calibration is not None else None)
    frame = _truth_on_plane(w, src, truth)
    te, tn, gps_rmse = frame.te, frame.tn, frame.raw_gps_rmse_m
    # each detected step's nearest true step
    ts, tt = src.steps.times_s, truth.step_times
    j = np.clip(np.searchsorted(tt, ts), 1, len(tt) - 1)
    j = np.where(np.abs(tt[j - 1] - ts) < np.abs(tt[j] - ts), j - 1, j)
    true_lengths = replace(src, step_lengths_m=truth.step_lengths_m[j])
    rows = []
    default = fusion.EKFNoise()
    trusted = replace(default, **{f: getattr(default, f) / TRUSTED_DR_FACTOR for f in DR_NOISE_FIELDS})
    for variant in ORACLE_VARIANTS:
        ideal = variant.startswith("ideal")
        if ideal and config is None:
            continue
        true_direction = variant.startswith("true direction") or ideal
        walk_turns = variant == "true walking turns as the gyro's"
        inp = fusion.ekf_inputs(src if variant in ("ours", "true phone heading as compass") or walk_turns
                                else true_lengths)
        if walk_turns:
            inp = _with_turns(inp, truth.t, truth.walk_heading_deg)
        if variant == "true phone heading as compass" or true_direction:
            key = truth.phone_heading_deg if variant == "true phone heading as compass" else truth.walk_heading_deg
            ok = np.isfinite(inp.compass_rad)
            compass = inp.compass_rad.copy()
            compass[ok] = np.radians(interp_angle(inp.t[ok], truth.t, key))
            inp = replace(inp, compass_rad=compass)
        if true_direction:
            inp = _with_turns(inp, truth.t, truth.walk_heading_deg)
        noise = trusted if variant.endswith("trusted") else default
        if ideal:
            from .simulate import gps_error_scale

            fix = np.isfinite(inp.gps_sd)
            sd = inp.gps_sd.copy()
            sd[fix] = config.gps_sigma_m * gps_error_scale(inp.t[fix], truth.gps_outages, config.gps_reacquire_factor)
            inp = replace(inp, gps_sd=sd, gps_white_sd=1e-3)  # (a white part of zero: 1 mm)
            noise = replace(trusted, gps_tau_s=config.gps_tau_s, gps_floor_m=1e-3)
        tr, scores = _ekf_scores(inp, noise, truth, frame)
        for metric, v in zip(("track RMSE ratio",) + TRACK_PARTS,
                             (_track_rmse(tr, truth, te, tn),) + track_error_parts(tr, truth, te, tn)):
            rows.append({"walk": name, "variant": variant, "metric": metric, "value": v / gps_rmse,
                         "unit": "x raw GPS"})
        for score in scores:
            for metric, v in zip(("outage end error", "outage drift"), score):
                rows.append({"walk": name, "variant": variant, "metric": metric, "value": v,
                             "unit": "% of distance in outage"})
    return rows


#: On a real walk with good GPS, outages are made by withholding the fixes of windows this long
#: (s) (:func:`walktraj.fusion.outage_evaluation`).
REAL_OUTAGE_S = 60.0

#: Cross-validation blocks of :func:`withheld_track_errors`: this long (s) ...
WITHHELD_BLOCK_S = 15.0
#: ... one starting every this many seconds, the first this long after the first fix (s).
WITHHELD_EVERY_S = 45.0


def withheld_track_errors(walk, src) -> list[tuple[str, str, float]]:
    """Track error against fixes the methods did not see, on a real walk: (method, metric, m) rows.

    Fixes are withheld in blocks of :data:`WITHHELD_BLOCK_S` (one every :data:`WITHHELD_EVERY_S`,
    the first that long after the first fix, the last ending before the last fix), each method is
    run without them, and its track is compared with them at their times: RMSE and maximum. Raw
    GPS is the line between the last kept fix before a block and the first after it. A withheld
    fix is itself a few metres off, with an error correlated with its neighbours', so this ranks
    tracks against GPS, not against truth: a track that removes the GPS's slowly varying error
    scores worse here than its true error, and raw GPS's interpolation better.

    Parameters
    ----------
    walk : Walk
    src : walktraj.fusion.WalkSources
        The walk's prepared sources (:func:`walktraj.fusion.prepare`).
    """
    from . import fusion

    t, ge, gn = np.asarray(src.gps_t, dtype=float), np.asarray(src.gps_e), np.asarray(src.gps_n)
    if len(t) < 10:
        return []
    starts = np.arange(t[0] + WITHHELD_EVERY_S, t[-1] - WITHHELD_BLOCK_S - 1.0, WITHHELD_EVERY_S)
    blocks = [(float(a), float(a + WITHHELD_BLOCK_S)) for a in starts]
    keep = fusion.gps_mask(t, blocks)
    if not blocks or keep.all() or keep.sum() < 2:
        return []
    out = []
    src = fusion.withhold_fixes(src, blocks)  # the step lengths fitted without the withheld fixes
    est = {"ours": fusion.run_track(walk, "ekf", sources=src, gps_outages=blocks).track.at(t[~keep]),
           "thesis": fusion.run_track(walk, "thesis", sources=src, gps_outages=blocks).track.at(t[~keep]),
           "raw GPS": (np.interp(t[~keep], t[keep], ge[keep]), np.interp(t[~keep], t[keep], gn[keep]))}
    for method, (e, n) in est.items():
        err = np.hypot(e - ge[~keep], n - gn[~keep])
        out.append((method, "track RMSE vs withheld fixes", float(np.sqrt(np.mean(err ** 2)))))
        out.append((method, "track max error vs withheld fixes", float(err.max())))
    return out


def evaluate_real(walk, truth: dict, walk_id: str, gyro_calibration=None, compass_calibration=None) -> list[dict]:
    """Errors of both methods on a real log, as far as its references allow.

    * step count (and, where stated, distance) against an independent count: foot pads or a
      stated count. A phone's pedometer is not ground truth, nor a count the thesis reports for
      its own detector: those are left out;
    * loop closure, for a walk stated to end where it started: the distance between the track's
      first and last points, in % of the stated distance;
    * the track, for a walk with good GPS: RMSE and maximum distance from fixes withheld in blocks
      (:func:`withheld_track_errors`), each method run without them, raw GPS interpolated across;
    * the end of GPS outages, for a walk with good GPS: fixes withheld over :data:`REAL_OUTAGE_S` windows
      (:func:`walktraj.fusion.outage_evaluation`), the error of each method's position against the
      withheld fix (itself a few metres off: a reference, not truth).

    Returns
    -------
    list of dict
        Rows as in :class:`SyntheticResult` plus ``reference`` (empty when nothing applies).
    """
    from . import fusion, steps

    rows = []
    rate = float(walk.accel.rate_hz)

    def add(method, metric, value, unit, reference):
        rows.append({"walk": walk_id, "rate_hz": rate, "method": method, "metric": metric,
                     "value": float(value), "unit": unit, "reference": reference})

    ref = steps.reference_count(walk, truth)
    if ref is not None and ref.is_truth:
        row = steps.summary_row(walk, truth, walk_id)
        for method, key in (("thesis", "thesis_error_pct"), ("ours", "our_error_pct")):
            add(method, "step count error", row[key], "%", ref.kind)
        if truth.get("distance_m"):
            d = float(truth["distance_m"])
            ours = row["weinberg_gps"] if np.isfinite(row["weinberg_gps"]) else row["weinberg"]
            for method, v in (("thesis", row["thesis_0.7m"]), ("ours", ours)):
                add(method, "distance error", 100.0 * (float(v) - d) / d, "%", "stated distance")
    if walk.gyro is None or len(walk.gyro) < 2:
        return rows
    src = None
    if truth.get("closed_loop") and truth.get("distance_m"):
        src = fusion.prepare(walk, gyro_calibration, compass_calibration)
        for method, m in (("thesis", "thesis"), ("ours", "ekf"), ("gyro dead reckoning", "pdr")):
            tr = fusion.run_track(walk, m, sources=src).track
            gap = np.hypot(tr.east_m[-1] - tr.east_m[0], tr.north_m[-1] - tr.north_m[0])
            add(method, "loop closure error", 100.0 * gap / float(truth["distance_m"]), "% of distance",
                "stated closed loop")
    if walk.gps is not None and fusion.good_gps(walk):
        src = src or fusion.prepare(walk, gyro_calibration, compass_calibration)
        for method, metric, value in withheld_track_errors(walk, src):
            add(method, metric, value, "m", f"fixes withheld in {WITHHELD_BLOCK_S:g} s blocks")
        out = fusion.outage_evaluation(src, durations=(REAL_OUTAGE_S,), walk_id=walk_id)
        # like for like: the EKF on its position, as the thesis' fusion (chapter 5 also scores it
        # on the fix it predicts, which takes part of the reference's own error out of its score)
        names = {fusion.EKF_POSITION: "ours", fusion.THESIS_FINAL.label: "thesis"}
        for label, g in out.groupby("method"):
            if label in names:
                add(names[label], f"{REAL_OUTAGE_S:g} s outage end error (median)", g.error_m.median(), "m",
                    "withheld GPS fix, each method's position")
    return rows


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Median, 95th percentile and maximum of |value| per metric and method (rows: metric, method).

    The ``unit`` column says what the three figures are in (%, deg, m, steps...): the metrics mix them.
    """
    d = df.assign(abs_value=df.value.abs())
    g = d.groupby(["metric", "method"]).abs_value
    # A metric has one unit; joining the distinct ones shows it if a row ever disagrees.
    units = d.groupby(["metric", "method"]).unit.agg(lambda u: ", ".join(sorted(set(map(str, u)))))
    return pd.DataFrame({"unit": units, "median |error|": g.median(), "95th percentile": g.quantile(0.95),
                         "max": g.max(), "walks": g.count()})


def missed_steps_sentence(missed: int, missed_first: int, who: str = "our detector") -> str:
    """The sentence on missed steps, worded for the counts (none, all or some of them bout starts).

    Parameters
    ----------
    missed : int
        True steps not detected, over all walks.
    missed_first : int
        How many of those were the first step of a walking bout.
    """
    if missed == 0:
        return f"{who} missed no true step"
    if missed == 1:
        return f"{who} missed 1 true step, {'' if missed_first else 'not '}the first step of a walking bout"
    if missed_first == 0:
        return f"{who} missed {missed} true steps, none of them the first step of a walking bout"
    if missed_first == missed:
        return f"{who} missed {missed} true steps, all of them first steps of walking bouts"
    return f"{who} missed {missed} true steps, {missed_first} of them the first step of a walking bout"


@dataclass
class SpeedFigures:
    """The last throughput benchmark run (``benchmarks/throughput.py --save``), as the book shows it.

    Attributes
    ----------
    stages : DataFrame
        stage, seconds, samples/s (the parse first; stages not timed have NaN).
    figures : dict
        rows, parse_s, pipeline_s, ratio, peak_mem_mb, decoded_mb, peak_over_decoded, their
        targets, ``ratio_met`` / ``memory_met`` (bool), ``machine`` (one line), ``date`` (UTC),
        ``commit`` (the code timed; "+changes" if the work tree differed from it) and ``book`` (a
        sentence on the full book build's time, or that it was not timed).
    """

    stages: pd.DataFrame
    figures: dict


#: The columns of :func:`large_suite_table`, in order.
LARGE_SUITE_COLUMNS = ("walks", "design", "track ratio (median)", "track ratio, 95 % low", "track ratio, 95 % high",
                       "track ratio (pooled)", "GPS floor (pooled)", "outage end (median %)", "outage end, 95 % low",
                       "outage end, 95 % high", "outage end, fits before it (median %)", "distance error (median %)",
                       "commit", "date")


def large_suite_table(paths) -> pd.DataFrame:
    """The figures ``benchmarks/accuracy_suite.py --save`` wrote, one row per JSON file.

    Raises FileNotFoundError for a missing file, ValueError naming the file and the key if a
    figure is missing.
    """
    import json
    from pathlib import Path

    rows = []
    for path in map(Path, paths):
        rep = json.loads(path.read_text())
        try:
            t = rep["targets"]
            tr, oe = t["track RMSE ratio"], t["outage end error"]
            rows.append(dict(zip(LARGE_SUITE_COLUMNS, (
                int(rep["walks"]), rep["design"], tr["median"], tr["median_95_low"], tr["median_95_high"],
                rep["track_ratio_pooled"], rep["track_ratio_floor_pooled"], oe["median"], oe["median_95_low"],
                oe["median_95_high"], rep["outage_end_fitted_before_median"], t["distance error"]["median"],
                rep["commit"], rep["date_utc"]))))
        except KeyError as e:
            raise ValueError(f"{path}: no {e.args[0]} in the benchmark's JSON (expected the output of "
                             "benchmarks/accuracy_suite.py --save)") from None
    return pd.DataFrame(rows, columns=list(LARGE_SUITE_COLUMNS))


def speed_figures(path) -> SpeedFigures:
    """Read the JSON ``benchmarks/throughput.py --save`` wrote.

    Raises FileNotFoundError if ``path`` does not exist, ValueError naming the file and the key
    if a figure the book needs is missing.
    """
    import json
    from pathlib import Path

    path = Path(path)
    rep = json.loads(path.read_text())
    need = ("rows", "parse_s", "pipeline_s", "ratio", "peak_mem_mb", "decoded_mb", "stages", "machine")
    missing = [k for k in need if rep.get(k) is None]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} in the benchmark's JSON (expected the output of "
                         "benchmarks/throughput.py --save)")
    rows = int(rep["rows"])
    table = [{"stage": "pandas.read_csv (parse only)", "seconds": float(rep["parse_s"])}]
    for name, v in rep["stages"].items():
        # A stage that did not run holds its status ("not available", "error: ...") instead of seconds.
        table.append({"stage": name if isinstance(v, (int, float)) else f"{name} ({v})",
                      "seconds": float(v) if isinstance(v, (int, float)) else float("nan")})
    stages = pd.DataFrame(table)
    # The JSON keeps 3 decimals: a stage faster than a millisecond has no meaningful rate.
    stages["samples/s"] = (rows / stages.seconds.where(stages.seconds > 0)).round().astype("Int64")
    m = rep["machine"]
    load = m.get("load_avg") or [m.get("load_avg_1min")]
    machine = (f"{m.get('nproc')} cores ({m.get('cpu')}), {m.get('mem_gb')} GB, "
               f"load average {' / '.join(f'{x:.2f}' for x in load if x is not None)}"
               f"{' (1 / 5 / 15 min)' if len(load) == 3 else ''}; Python {m.get('python')}, "
               f"numpy {m.get('numpy')}, pandas {m.get('pandas')}")
    date = str(rep.get("date_utc") or "unknown date").replace("T", " ").replace("+00:00", " UTC")
    ratio_t = float(rep.get("ratio_target", 1.0))
    mem_t = float(rep.get("peak_over_decoded_target", 5.0))
    pod = float(rep["peak_mem_mb"]) / float(rep["decoded_mb"])
    fig = {"rows": rows, "parse_s": float(rep["parse_s"]), "pipeline_s": float(rep["pipeline_s"]),
           "ratio": float(rep["ratio"]), "ratio_target": ratio_t, "peak_mem_mb": float(rep["peak_mem_mb"]),
           "decoded_mb": float(rep["decoded_mb"]), "peak_over_decoded": pod, "peak_over_decoded_target": mem_t,
           "ratio_met": bool(rep["ratio"] <= ratio_t), "memory_met": bool(pod <= mem_t),
           "machine": machine, "date": date, "commit": str(rep.get("commit") or "unknown"),
           "repeat": rep.get("repeat"), "book": _book_sentence(rep)}
    return SpeedFigures(stages, fig)


def _book_sentence(rep: dict) -> str:
    """What the run says about the full book build (``--book``), as a sentence without its full stop."""
    if rep.get("book_s") is None:
        return "That run did not time the full book build (its --book option does)"
    if rep.get("book_rc", 0) != 0:
        return f"The full book build failed in that run (exit status {rep['book_rc']}, after {rep['book_s']:.0f} s)"
    return f"The full book build, every notebook executed, took {rep['book_s']:.0f} s in that run"


#: Targets for our method on the synthetic suite (issue 7): metric -> (limit, unit, wording).
TARGETS = {
    "step count error": (1.0, "%", "step count within {:g} % of the truth"),
    "distance error": (2.0, "%", "distance within {:g} % of the truth"),
    "track RMSE ratio": (0.6, "x raw GPS", "fused track RMSE at most {:g} x the raw GPS RMSE"),
    "outage end error": (3.0, "% of distance in outage",
                         "error at the end of a 60 s outage at most {:g} % of the distance walked in it"),
}


def rmse_ratio(df: pd.DataFrame) -> pd.DataFrame:
    """Per walk and method, track RMSE divided by the raw GPS RMSE of the same walk (and the GPS
    floor's ratio, when the rows hold it)."""
    r = df[df.metric == "track RMSE"].pivot(index="walk", columns="method", values="value")
    # (the floor's ratio is given below as expected over expected, not over this walk's raw RMSE)
    out = r.drop(columns=["raw GPS", "GPS floor"], errors="ignore").div(r["raw GPS"], axis=0)
    out = out.reset_index().melt(id_vars="walk", var_name="method", value_name="value").assign(
        metric="track RMSE ratio", unit="x raw GPS")
    # ratios measured directly (the GPS floor's, an expected RMS over an expected RMS) join them
    given = df.loc[df.metric == "track RMSE ratio", ["walk", "method", "value", "metric", "unit"]]
    return pd.concat([out, given], ignore_index=True) if len(given) else out


def pooled_ratio(track_rmse_m, raw_rmse_m) -> float:
    """RMS over walks of a track's RMSE over the RMS over the same walks of raw GPS's (both m):
    one ratio for a suite, which a walk with unusually good fixes does not inflate."""
    a, b = np.asarray(track_rmse_m, dtype=float), np.asarray(raw_rmse_m, dtype=float)
    return float(np.sqrt(np.mean(a ** 2)) / np.sqrt(np.mean(b ** 2)))


#: Confidence of :func:`median_interval` and the bootstrap's resamples (seeded: the book's figures
#: do not change from build to build).
MEDIAN_CONFIDENCE = 0.95
MEDIAN_RESAMPLES = 9999


def median_interval(values, confidence: float = MEDIAN_CONFIDENCE, seed: int = 0) -> tuple[float, float]:
    """Bootstrap interval of the median of ``values`` (one per walk): how far the median of a
    dozen walks could as well have fallen (percentile bootstrap over the walks,
    :func:`scipy.stats.bootstrap`, :data:`MEDIAN_RESAMPLES` resamples, seeded).

    Returns
    -------
    (low, high) : float
        NaN for fewer than two values.
    """
    from scipy.stats import bootstrap

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return float("nan"), float("nan")
    if np.ptp(v) == 0:
        return float(v[0]), float(v[0])
    ci = bootstrap((v,), np.median, confidence_level=confidence, n_resamples=MEDIAN_RESAMPLES, method="percentile",
                   rng=np.random.default_rng(seed)).confidence_interval
    return float(ci.low), float(ci.high)


def interval_words(low: float, high: float, limit: float) -> str:
    """Where a target's ``limit`` lies against a median's interval (a lower value is better):
    "lies inside the interval", "lies above the interval: met beyond the scatter" or "lies below
    the interval: missed beyond the scatter"."""
    if low <= limit <= high:
        return "lies inside the interval"
    return "lies above the interval: met beyond the scatter" if limit > high else \
        "lies below the interval: missed beyond the scatter"


def targets_table(df: pd.DataFrame) -> pd.DataFrame:
    """Our method against each target: the median and the worst walk, and whether each meets it.

    ``GPS floor (RMS over walks)`` is the root mean square over the walks of
    :func:`gps_offset_floor` where it applies (NaN elsewhere), to be read against ``RMS over
    walks`` (both mean squares): no method using the walks' fixes, however good its dead
    reckoning, gets below it on average. A median can (a walk's realised error scatters around
    its expected RMS), so the floor is not compared with the median.

    For the track ratio both are ratios of root mean squares: the RMS over the walks of the
    track's RMSE (m), ours or the floor's, over the RMS over the walks of the raw GPS RMSE. The
    RMS of the per-walk ratios would not do: a walk whose fixes happen to be good divides by a
    small number, so even an estimator that reaches the floor scores above it that way.

    ``median, 95 % low`` and ``... high`` bound the median by a bootstrap over the walks
    (:func:`median_interval`): a target whose limit lies inside is met or missed within the
    scatter of the suite's walks.
    """
    both = pd.concat([df[df.metric != "track RMSE ratio"], rmse_ratio(df)], ignore_index=True)
    metres = df[df.metric == "track RMSE"].pivot(index="walk", columns="method", values="value")
    rows = []
    for metric, (limit, unit, text) in TARGETS.items():
        v = both[(both.metric == metric) & (both.method == "ours")].value.abs()
        f = both[(both.metric == metric) & (both.method == "GPS floor")].value.abs()
        rms = float(np.sqrt(np.mean(v ** 2)))
        floor = float(np.sqrt(np.mean(f ** 2))) if len(f) else float("nan")
        if metric == "track RMSE ratio":
            rms = pooled_ratio(metres["ours"], metres["raw GPS"])
            floor = pooled_ratio(metres["GPS floor"], metres["raw GPS"]) if "GPS floor" in metres else float("nan")
        lo, hi = median_interval(v)
        rows.append({"target": text.format(limit), "metric": metric, "limit": limit, "unit": unit,
                     "median": float(v.median()), "median, 95 % low": lo, "median, 95 % high": hi,
                     "worst walk": float(v.max()),
                     "RMS over walks": rms, "GPS floor (RMS over walks)": floor,
                     "median meets it": bool(v.median() <= limit), "every walk meets it": bool(v.max() <= limit)})
    return pd.DataFrame(rows).set_index("target")


def evaluate_suite(suite) -> pd.DataFrame:
    """:func:`evaluate_synthetic` on every walk of a suite, its rows as one table.

    Parameters
    ----------
    suite : list of dict
        What :func:`walktraj.simulate.write_suite` returns (log, truth, calibration logs, config).

    Returns
    -------
    pandas.DataFrame
        Rows (walk, rate_hz, method, metric, value, unit).
    """
    return pd.DataFrame([r for it in suite for r in evaluate_synthetic(
        it["log"], it["truth"], it["gyro_calibration"], it["compass_calibration"], it["config"].name,
        config=it["config"]).rows])


#: The columns of :func:`suite_figures`, in order.
SUITE_FIGURES = ("walks", "median walk (s)", "median outage start (s)", "raw GPS RMSE (median m)",
                 "track ratio, ours (median)", "track ratio, ours (median, 95 % low)",
                 "track ratio, ours (median, 95 % high)",
                 "track ratio, thesis (median)", "track ratio, ours (pooled)", "track ratio, GPS floor (pooled)",
                 "outage end, ours (median %)", "outage end, GPS floor (RMS %)", "outage drift, ours (median %)",
                 "outage drift, thesis (median %)")


def suite_figures(df: pd.DataFrame, suite) -> dict:
    """One suite's headline figures (the track and outage targets), to set suites side by side.

    Parameters
    ----------
    df : pandas.DataFrame
        :func:`evaluate_suite`'s rows for ``suite``.
    suite : list of dict
        The suite (for its walks' lengths and outage starts).

    Returns
    -------
    dict
        Keyed by :data:`SUITE_FIGURES`: medians over the walks (our track ratio's with its
        bootstrap interval, :func:`median_interval`), pooled track ratios
        (:func:`pooled_ratio`) and the outage's GPS floor (RMS over the walks, see
        :func:`targets_table`).
    """
    tt = targets_table(df)
    by_unit = tt.reset_index().set_index("unit")
    ratio = rmse_ratio(df)
    med = lambda frame, metric, method: float(frame[(frame.metric == metric) & (frame.method == method)]  # noqa: E731
                                             .value.median())
    walk_s = [it["truth"].t[-1] - it["truth"].t[0] for it in suite]
    starts = [o[0] for it in suite for o in it["truth"].gps_outages]
    return dict(zip(SUITE_FIGURES, (
        len(suite), float(np.median(walk_s)), float(np.median(starts)) if starts else float("nan"),
        med(df, "track RMSE", "raw GPS"),
        med(ratio, "track RMSE ratio", "ours"),
        *median_interval(ratio[(ratio.metric == "track RMSE ratio") & (ratio.method == "ours")].value),
        med(ratio, "track RMSE ratio", "thesis"),
        float(by_unit.loc["x raw GPS", "RMS over walks"]), float(by_unit.loc["x raw GPS", "GPS floor (RMS over walks)"]),
        med(df, "outage end error", "ours"), float(by_unit.loc["% of distance in outage", "GPS floor (RMS over walks)"]),
        med(df, "outage drift", "ours"), med(df, "outage drift", "thesis"))))


def tau_sensitivity(suite, taus_s) -> pd.DataFrame:
    """Our smoothed track's RMSE over raw GPS's, per walk, with the EKF told other GPS error
    correlation times (:attr:`walktraj.fusion.EKFNoise.gps_tau_s`) than the one it measures on
    the walk (:func:`walktraj.fusion.gps_error_model`), everything else unchanged.

    Parameters
    ----------
    suite : list of dict
        What :func:`walktraj.simulate.write_suite` returns.
    taus_s : sequence of float
        Correlation times (s) to try.

    Returns
    -------
    pandas.DataFrame
        Columns walk, true tau (s) (the simulator's), measured tau (s) (the walk's, as our EKF
        measures it; NaN: too few fixes), tau (s) (the one told), track RMSE ratio (x raw GPS).
    """
    from dataclasses import replace

    from . import fusion, load

    rows = []
    for it in suite:
        w, truth = load(it["log"]), it["truth"]
        src = fusion.prepare(w, load(it["gyro_calibration"]), load(it["compass_calibration"]))
        frame = _truth_on_plane(w, src, truth)
        te, tn, raw = frame.te, frame.tn, frame.raw_gps_rmse_m
        inp = fusion.ekf_inputs(src)
        for tau in taus_s:
            tr = fusion.ekf(inp, replace(fusion.EKFNoise(), gps_tau_s=float(tau)), smooth=True).track()
            rows.append({"walk": it["config"].name, "true tau (s)": it["config"].gps_tau_s,
                         "measured tau (s)": float(inp.gps_tau_s), "tau (s)": float(tau),
                         "track RMSE ratio": _track_rmse(tr, truth, te, tn) / raw})
    return pd.DataFrame(rows)


#: The EKF's dead-reckoning noise terms (:class:`walktraj.fusion.EKFNoise`) in the groups
#: :func:`noise_sensitivity` scales together: what the heading rests on, the gyro's bias, and the
#: steps; and all of them at once.
NOISE_GROUPS = {
    "heading (gyro turns, compass)": ("heading_rw_deg_sqrt_s", "turn_scale_frac", "compass_deg", "compass_offset_deg",
                                      "compass_offset_rw_deg_sqrt_s"),
    "gyro bias": ("bias_rw_rad_s_sqrt_s", "init_bias_rad_s"),
    "steps": ("step_frac", "scale_rw_per_sqrt_s", "init_scale", "pos_rw_m_sqrt_s"),
    "all of them": DR_NOISE_FIELDS,
}


def _noise_settings(groups, factors) -> list[tuple[str, float, object]]:
    """(group, factor, noise) of each run of the noise sensitivity studies: the default
    :class:`walktraj.fusion.EKFNoise` with the group's terms times the factor. Factor 1 is the
    same run in every group: its noise is None after the first (reuse that run's result)."""
    from dataclasses import replace

    from . import fusion

    d = fusion.EKFNoise()
    out, have_default = [], False
    for name, fields in groups.items():
        for f in fields:
            getattr(d, f)  # a misspelt field fails here, not as a silent no-op
        for k in map(float, factors):
            out.append((name, k, None if k == 1.0 and have_default else
                        replace(d, **{f: getattr(d, f) * k for f in fields})))
            have_default = have_default or k == 1.0
    return out


def noise_sensitivity(suite, factors, groups=None) -> pd.DataFrame:
    """Our EKF on each walk again with a group of its dead-reckoning noise terms multiplied by a
    factor, everything else unchanged: whether the hand-picked noise model decides the scores.

    Parameters
    ----------
    suite : list of dict
        What :func:`walktraj.simulate.write_suite` returns.
    factors : sequence of float
        Factors to multiply each group's standard deviations by (1: the default model).
    groups : dict of str to tuple of str, optional
        Group name to :class:`walktraj.fusion.EKFNoise` fields; default :data:`NOISE_GROUPS`.

    Returns
    -------
    pandas.DataFrame
        Columns walk, group, factor, track RMSE (m, the smoothed track), raw GPS RMSE (m),
        track RMSE ratio (x raw GPS), outage end error and outage drift (% of the distance walked
        in the outage, the forward filter, median over the walk's outages; see :class:`_Outage`).
    """
    from . import fusion, load

    settings = _noise_settings(NOISE_GROUPS if groups is None else groups, factors)
    rows = []
    for it in suite:
        w, truth = load(it["log"]), it["truth"]
        src = fusion.prepare(w, load(it["gyro_calibration"]), load(it["compass_calibration"]))
        frame = _truth_on_plane(w, src, truth)
        raw = frame.raw_gps_rmse_m
        inp = fusion.ekf_inputs(src)
        default = None
        for name, k, q in settings:
            if q is None:
                rows.append({**default, "group": name})
                continue
            tr, scores = _ekf_scores(inp, q, truth, frame)
            rmse = _track_rmse(tr, truth, frame.te, frame.tn)
            scores = scores or [(np.nan, np.nan)]
            rows.append({"walk": it["config"].name, "group": name, "factor": k, "track RMSE": rmse,
                         "raw GPS RMSE": raw, "track RMSE ratio": rmse / raw,
                         "outage end error": float(np.median([a for a, _ in scores])),
                         "outage drift": float(np.median([b for _, b in scores]))})
            default = rows[-1] if k == 1.0 else default
    return pd.DataFrame(rows)


def outage_noise_sensitivity(src, factors, groups=None, duration_s: float = REAL_OUTAGE_S) -> pd.DataFrame:
    """:func:`noise_sensitivity` on a real walk: our EKF's error at the end of GPS outages made by
    withholding fixes (:func:`walktraj.fusion.outage_evaluation`), with each group of its
    dead-reckoning noise terms multiplied by each factor.

    Parameters
    ----------
    src : walktraj.fusion.WalkSources
        The walk (:func:`walktraj.fusion.prepare`), with good GPS.
    factors : sequence of float
    groups : dict of str to tuple of str, optional
        Default :data:`NOISE_GROUPS`.
    duration_s : float
        Length (s) of each outage.

    Returns
    -------
    pandas.DataFrame
        Columns group, factor, outages (how many), outage end error (m: the median over the
        outages of the distance from the withheld fix at the outage's end).
    """
    from . import fusion

    rows, default = [], None
    for name, k, q in _noise_settings(NOISE_GROUPS if groups is None else groups, factors):
        if q is None:
            rows.append({**default, "group": name})
            continue
        df = fusion.outage_evaluation(src, durations=(float(duration_s),), thesis_configs=(), noise=q)
        err = df[df.method == "EKF"].error_m
        rows.append({"group": name, "factor": k, "outages": int(len(err)),
                     "outage end error": float(err.median()) if len(err) else float("nan")})
        default = rows[-1] if k == 1.0 else default
    return pd.DataFrame(rows)


def heading_vs_pitch(config, pitches_deg, folder) -> pd.DataFrame:
    """Compass heading error against how far the hand tilts the phone's top up.

    One synthetic walk per pitch (roll 0, otherwise ``config``), written as a log with its compass
    calibration log into ``folder`` and read back.

    Returns
    -------
    DataFrame
        Columns ``pitch_deg, method, median_abs_error_deg, p95_abs_error_deg``.
    """
    from pathlib import Path

    from . import load, magnetometer, simulate

    folder = Path(folder)
    rows = []
    for pitch in pitches_deg:
        cfg = config.with_(pitch_deg=float(pitch), roll_deg=0.0, name=f"{config.name}-pitch{pitch:g}")
        sim = simulate.simulate_walk(cfg)
        w = load(simulate.write_sensorlog(sim, folder / f"{cfg.name}.csv", style="2015" if cfg.rate_hz < 20 else "v5"))
        cal = load(simulate.write_calibration_logs(cfg, folder, style="2015" if cfg.rate_hz < 20 else "v5")["compass_calibration"])
        for method, m in (("thesis", "thesis"), ("ours", "default")):
            ch = magnetometer.compass_heading(w, cal, method=m)
            ok = np.isfinite(ch.true_deg)
            d = np.abs(angdiff(ch.true_deg[ok], interp_angle(ch.t[ok], sim.truth.t, sim.truth.phone_heading_deg)))
            rows.append({"pitch_deg": float(pitch), "method": method, "median_abs_error_deg": float(np.median(d)),
                         "p95_abs_error_deg": float(np.percentile(d, 95))})
    return pd.DataFrame(rows)
