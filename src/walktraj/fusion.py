"""Data fusion (thesis chapter 6): the thesis' complementary fusion and an extended Kalman filter.

Thesis fusion (:func:`thesis_fusion`), per gyro sample ``k`` (eq. 6.2.1), heading clockwise from
north, so ``cos`` is the northward and ``sin`` the eastward part:

* prediction: ``n_k = n_(k-1) + dt v cos(h_(k-1))``, ``e_k = e_(k-1) + dt v sin(h_(k-1))``,
  ``h_k = h_(k-1) + dt * hdot_k``;
* heading update every ``heading_every`` samples (eq. 6.2.2): ``h = (1 - a_h) h + a_h compass``;
* position update every ``position_every`` samples (eq. 6.2.4): ``p = (1 - a_p) p + a_p gps``.

Both updates are first-order recursions of the *correction* (fused minus dead-reckoned), so they are
written as :func:`scipy.signal.lfilter` over the update samples, no per-sample loop. The thesis
averaged raw degrees; with ``wrap=True`` the compass-minus-prediction difference is unwrapped first,
which is the same as averaging on the circle while the correction stays below 180 degrees.

The EKF (:func:`ekf`) has the state ``[east_m, north_m, heading_rad, gyro_bias_rad_s, step_scale,
gps_err_east_m, gps_err_north_m, compass_offset_rad]``. It is driven per event (every step, GPS fix and 1 Hz compass
sample), not per gyro sample: between events the gyro's heading change and the steps' distance are
integrated vectorised beforehand (:func:`ekf_inputs`). Prediction over an event interval with distance
``d``, gyro heading change ``dh`` and duration ``dt``::

    h' = h + dh - b dt,     hm = h + (dh - b dt) / 2
    e' = e + s d sin(hm),   n' = n + s d cos(hm),   b' = b,   s' = s
    g' = phi g,             phi = exp(-dt / tau),   c' = c

The GPS error ``g`` is first-order Gauss-Markov, its correlation time measured on each walk
(:func:`gps_error_model`, maximum likelihood on the fix-minus-dead-reckoning difference). A fix
measures ``(e + g_e, n + g_n)`` plus white noise; its per-axis standard deviation ``h_acc / 1.515``
(the platform's horizontal accuracy read as the radius of a 68 % circle of a circular Gaussian) is split
into the white part measured on the walk (:func:`gps_white_sd`) and the correlated rest. The compass
heading measures ``h + c`` (``c``: the offset of the phone's top from the walking direction, a slow
random walk) where Chapter 3 does not flag the field as disturbed; both are gated by a
chi-square test (99.9 %). ``ekf(..., smooth=True)`` adds a Rauch-Tung-Striebel backward pass
(:func:`rts_smooth`) for offline tracks; outage evaluations use the forward (causal) filter only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import signal
from scipy.special import ndtri

from ._rows import dot_rows
from .angles import wrap180, wrap360
from .geo import LocalPlane, destination_geodesic, destination_spherical
from .steps import THESIS_STEP_PROGRAM_M
from .track import Track

#: The thesis' fusion weights (eq. 6.2.2 and 6.2.4), "from multiple experiments".
THESIS_ALPHA_THETA = 0.8
THESIS_ALPHA_P = 0.8
#: The thesis program's update rates, in gyro samples: heading every 2nd, position every 100th.
THESIS_HEADING_EVERY = 2
THESIS_POSITION_EVERY = 100
#: The program's step size (m) for its step speed (its text says 0.65 m; Chapter 4).
THESIS_STEP_M = THESIS_STEP_PROGRAM_M
#: A held GPS fix older than this (s) does not update the thesis fusion (SensorLog repeats the
#: last fix on every row; withheld or lost fixes must not be re-applied).
MAX_FIX_AGE_S = 1.5
#: CoreLocation's horizontal accuracy read as a 68 % radius: per-axis sigma = h_acc / this.
ACC68_PER_SIGMA = 1.515
#: Probability mass of the EKF's chi-square gates: an innovation further out is rejected.
GATE_PROB = 0.999
#: The gates for the 2-D GPS and the 1-D compass innovation: chi-square quantiles at GATE_PROB
#: (2 degrees of freedom: -2 ln(1 - p); 1: the squared normal quantile of (1 + p) / 2).
GATE_GPS = float(-2.0 * math.log(1.0 - GATE_PROB))
GATE_COMPASS = float(ndtri(0.5 * (1.0 + GATE_PROB)) ** 2)

METHODS = ("pdr", "thesis", "ekf")


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------

def hold(t_query, t, x):
    """The last value of ``x`` at or before each ``t_query`` (NaN before the first), and its age (s).

    SensorLog repeats the last GPS fix / heading on every row; this is that behaviour for streams
    stored at their own rate.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    tq = np.asarray(t_query, dtype=float)
    i = np.searchsorted(t, tq, side="right") - 1
    ok = i >= 0
    ic = np.clip(i, 0, max(len(t) - 1, 0))
    if len(t) == 0:
        return np.full(tq.shape + x.shape[1:], np.nan), np.full(tq.shape, np.inf)
    vals = np.where(ok.reshape(ok.shape + (1,) * (x.ndim - 1)), x[ic], np.nan)
    age = np.where(ok, tq - t[ic], np.inf)
    return vals, age


def unwrap_deg(deg):
    """Continuous angle (degrees) from wrapped values, NaN kept (np.unwrap on the finite samples)."""
    d = np.asarray(deg, dtype=float).copy()
    ok = np.isfinite(d)
    d[ok] = np.degrees(np.unwrap(np.radians(d[ok])))
    return d


def gps_mask(gps_t, outages=()) -> np.ndarray:
    """True for the GPS fixes kept, False for those inside any ``(start_s, end_s]`` outage."""
    t = np.asarray(gps_t, dtype=float)
    keep = np.ones(len(t), dtype=bool)
    for a, b in outages:
        keep &= ~((t > a) & (t <= b))
    return keep


def _hold_corrections(n, idx, values):
    """Piecewise-constant array of length n: ``values[j]`` from sample ``idx[j]`` on, 0 before."""
    out = np.zeros(n)
    if len(idx) == 0:
        return out
    j = np.searchsorted(idx, np.arange(n), side="right") - 1
    return np.where(j >= 0, np.asarray(values)[np.clip(j, 0, None)], 0.0)


# --------------------------------------------------------------------------------------------
# The thesis' fusion
# --------------------------------------------------------------------------------------------

@dataclass
class ThesisFusion:
    """Result of :func:`thesis_fusion`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Gyro sample times (s).
    heading_gyro_deg : ndarray
        The prediction alone (gyro heading, continuous, degrees).
    heading_deg : ndarray
        Fused heading, continuous (degrees); ``wrap360`` for display.
    compass_deg : ndarray
        The compass heading held at each sample (degrees, as given).
    east_m, north_m : ndarray
        Fused position (m) on the walk's local plane, before any smoothing.
    heading_updates, position_updates : ndarray of int
        Sample indices where each update happened.
    params : dict
    """

    t: np.ndarray
    heading_gyro_deg: np.ndarray
    heading_deg: np.ndarray
    compass_deg: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_updates: np.ndarray
    position_updates: np.ndarray
    params: dict = field(default_factory=dict)

    def track(self, label: str = "thesis fusion", origin=None) -> Track:
        return Track(self.t, self.east_m, self.north_m, label, origin)


def thesis_fusion(t_s, gyro_heading_deg, speed_mps, compass_deg, gps_t_s=None, gps_east_m=None,
                  gps_north_m=None, *, alpha_theta: float = THESIS_ALPHA_THETA,
                  alpha_p: float = THESIS_ALPHA_P, heading_every: int = THESIS_HEADING_EVERY,
                  position_every: int = THESIS_POSITION_EVERY, wrap: bool = True,
                  constant_dt: bool = True, start_m=(0.0, 0.0), max_fix_age_s: float = MAX_FIX_AGE_S
                  ) -> ThesisFusion:
    """The thesis' fusion, eq. 6.2.1, 6.2.2 and 6.2.4, at the program's rates.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Gyro sample times (s).
    gyro_heading_deg : ndarray, shape (n,)
        Heading from the gyro alone (degrees clockwise from north): the prediction follows its
        sample-to-sample increments (``dt * hdot``). With ``wrap=True`` it is unwrapped first; with
        ``wrap=False`` it is used as given (a wrapped input's 360-degree jumps included).
    speed_mps : ndarray, shape (n,)
        Speed at each sample (m/s): the thesis' step speed or the GPS speed, held; NaN = 0.
    compass_deg : ndarray, shape (n,)
        Compass heading at each sample (degrees, [0, 360) as logged); NaN = no update.
    gps_t_s, gps_east_m, gps_north_m : ndarray, shape (m,), optional
        GPS fixes (s, m on the walk's plane). At every ``position_every``-th sample the last fix is
        used if it is at most ``max_fix_age_s`` old.
    alpha_theta, alpha_p : float
        Compass and GPS weights (the thesis: 0.8 and 0.8).
    heading_every, position_every : int
        Update periods in samples (the program: 2 and 100).
    wrap : bool
        True: headings handled on the circle (gyro heading unwrapped, compass-minus-prediction
        unwrapped). False: the thesis' raw-degree arithmetic.
    constant_dt : bool
        True: ``dt`` = the first sample interval for every sample, as the program; False: real intervals.
    start_m : (float, float)
        Starting (east, north) in metres.

    Returns
    -------
    ThesisFusion
    """
    t = np.asarray(t_s, dtype=float)
    # Handled: the gyro heading made continuous. Not handled (the thesis): taken as given, so a
    # wrapped yaw's 360-degree jumps enter the prediction.
    g = unwrap_deg(gyro_heading_deg) if wrap else np.asarray(gyro_heading_deg, dtype=float)
    c = np.asarray(compass_deg, dtype=float)
    h, upd = thesis_heading(g, c, alpha_theta, heading_every, wrap)
    east, north, pidx = thesis_position(t, h, speed_mps, gps_t_s, gps_east_m, gps_north_m, alpha_p=alpha_p,
                                        position_every=position_every, constant_dt=constant_dt,
                                        start_m=start_m, max_fix_age_s=max_fix_age_s)
    return ThesisFusion(t, g, h, c, east, north, upd, pidx,
                        dict(alpha_theta=alpha_theta, alpha_p=alpha_p, heading_every=heading_every,
                             position_every=position_every, wrap=wrap, constant_dt=constant_dt))


def thesis_heading(gyro_heading_deg, compass_deg, alpha_theta: float = THESIS_ALPHA_THETA,
                   heading_every: int = THESIS_HEADING_EVERY, wrap: bool = True):
    """Eq. 6.2.1 (heading row) and 6.2.2: the fused heading (degrees, continuous) and update indices.

    The fused heading is the gyro heading plus a correction ``delta`` that changes only at updates,
    ``delta_j = (1 - a) delta_(j-1) + a (compass_j - gyro_j)``: a first-order recursion, run by
    ``lfilter`` over the update samples. ``wrap=True`` unwraps ``compass - gyro`` (averaging on the
    circle); ``wrap=False`` averages raw degrees as the thesis did.

    Parameters
    ----------
    gyro_heading_deg : ndarray, shape (n,)
        Continuous gyro heading (degrees).
    compass_deg : ndarray, shape (n,)
        Compass at each sample (degrees), NaN = no update.
    """
    g = np.asarray(gyro_heading_deg, dtype=float)
    c = np.asarray(compass_deg, dtype=float)
    n = len(g)
    upd = np.arange(heading_every, n, heading_every) if heading_every > 0 else np.zeros(0, int)
    upd = upd[np.isfinite(c[upd])]
    r = c[upd] - g[upd]
    if wrap:
        r = unwrap_deg(wrap180(r))
    delta = signal.lfilter([alpha_theta], [1.0, -(1.0 - alpha_theta)], r) if len(r) else r
    return g + _hold_corrections(n, upd, delta), upd


def thesis_position(t_s, heading_deg, speed_mps, gps_t_s=None, gps_east_m=None, gps_north_m=None, *,
                    alpha_p: float = THESIS_ALPHA_P, position_every: int = THESIS_POSITION_EVERY,
                    constant_dt: bool = True, start_m=(0.0, 0.0), max_fix_age_s: float = MAX_FIX_AGE_S):
    """Eq. 6.2.1 (position rows) and 6.2.4: fused east/north (m) and the position-update indices.

    Parameters as :func:`thesis_fusion`; ``heading_deg`` is the fused heading (degrees).
    """
    t = np.asarray(t_s, dtype=float)
    de, dn = _thesis_dead_reckoning(t, heading_deg, speed_mps, constant_dt)
    pidx, ge, gn = _thesis_gps_updates(t, gps_t_s, gps_east_m, gps_north_m, position_every, max_fix_age_s)
    ee, en = _thesis_corrections(pidx, ge, gn, de, dn, alpha_p, start_m)
    n = len(t)
    return (start_m[0] + de + _hold_corrections(n, pidx, ee), start_m[1] + dn + _hold_corrections(n, pidx, en), pidx)


def _thesis_dead_reckoning(t, heading_deg, speed_mps, constant_dt=True):
    """Cumulative east/north (m) of eq. 6.2.1 with no GPS: each sample moves along the previous heading."""
    n = len(t)
    v = np.nan_to_num(np.asarray(speed_mps, dtype=float), nan=0.0)
    dt = np.full(n, (t[1] - t[0]) if n > 1 else 0.0) if constant_dt else np.diff(t, prepend=t[0])
    hr = np.radians(np.asarray(heading_deg, dtype=float))
    de = np.cumsum(np.r_[0.0, dt[1:] * v[1:] * np.sin(hr[:-1])])
    dn = np.cumsum(np.r_[0.0, dt[1:] * v[1:] * np.cos(hr[:-1])])
    return de, dn


def _thesis_gps_updates(t, gps_t_s, gps_east_m, gps_north_m, position_every, max_fix_age_s):
    """Update sample indices and the (held) GPS east/north (m) used there."""
    if gps_t_s is None or not len(gps_t_s) or position_every <= 0:
        return np.zeros(0, dtype=int), np.zeros(0), np.zeros(0)
    cand = np.arange(position_every, len(t), position_every)
    ge, age = hold(t[cand], gps_t_s, gps_east_m)
    gn, _ = hold(t[cand], gps_t_s, gps_north_m)
    ok = (age <= max_fix_age_s) & np.isfinite(ge) & np.isfinite(gn)
    return cand[ok], ge[ok], gn[ok]


def _thesis_corrections(pidx, ge, gn, de, dn, alpha_p, start_m=(0.0, 0.0)):
    """The GPS correction after each update, ``eps_j = (1 - a) eps_(j-1) + a (gps_j - dr_j)``."""
    if not len(pidx):
        return np.zeros(0), np.zeros(0)
    b, a = [alpha_p], [1.0, -(1.0 - alpha_p)]
    return (signal.lfilter(b, a, ge - start_m[0] - de[pidx]), signal.lfilter(b, a, gn - start_m[1] - dn[pidx]))

def thesis_smoothing(east_m, north_m, t_s, gps_t_s=None, gps_east_m=None, gps_north_m=None, *,
                     passes: int = 15, alpha: float = 0.8, gps_weight: float = 0.7,
                     max_fix_age_s: float = MAX_FIX_AGE_S, circular: bool = True):
    """The program's post-smoothing of the fused track (figure 6.3.2's red line).

    First ``passes`` passes of ``x_i = alpha x_i + (1 - alpha) x_(i-1)`` (the program's neighbour
    average, :func:`walktraj.filters.thesis_program_filter`), then one pass of
    ``y_i = (1 - gps_weight) y_i + gps_weight gps_(i-1)`` with the last GPS fix held at the previous
    sample (skipped where that fix is older than ``max_fix_age_s``). The second step pulls the track
    70 % of the way onto the GPS: the "fused" red line is mostly GPS.

    ``circular=True`` is the program's circular shift, which mixes the first samples with the last
    ones (the smoothed track starts near where the walk ended); ``circular=False`` repeats the first
    sample instead.

    Returns
    -------
    east_m, north_m : ndarray
    """
    from .filters import thesis_program_filter

    e = np.asarray(east_m, dtype=float)
    n = np.asarray(north_m, dtype=float)
    if circular:
        e = thesis_program_filter(e, alpha, passes)
        n = thesis_program_filter(n, alpha, passes)
    else:
        for _ in range(passes):
            e = alpha * e + (1.0 - alpha) * np.r_[e[:1], e[:-1]]
            n = alpha * n + (1.0 - alpha) * np.r_[n[:1], n[:-1]]
    if gps_t_s is None or not len(gps_t_s) or gps_weight <= 0:
        return e, n
    t = np.asarray(t_s, dtype=float)
    tprev = np.r_[t[0], t[:-1]]
    ge, age = hold(tprev, gps_t_s, gps_east_m)
    gn, _ = hold(tprev, gps_t_s, gps_north_m)
    ok = (age <= max_fix_age_s) & np.isfinite(ge)
    e = np.where(ok, (1 - gps_weight) * e + gps_weight * np.nan_to_num(ge), e)
    n = np.where(ok, (1 - gps_weight) * n + gps_weight * np.nan_to_num(gn), n)
    return e, n


def thesis_latitude_offset_deg(n_samples: int) -> np.ndarray:
    """The program's unexplained latitude offsets, ``-0.000008 - (i - 1) / 30000000`` degrees, i = 1..n."""
    i = np.arange(1, n_samples + 1)
    return -0.000008 - (i - 1) / 30_000_000.0


def to_latlon_thesis(plane: LocalPlane, east_m, north_m):
    """Metres to degrees as the thesis: eq. 6.2.3 on the sphere (R = 6370.8 km), from the origin.

    Each point's distance ``hypot(e, n)`` and bearing ``atan2(e, n)`` from the plane's origin go
    into the destination-point formula.
    """
    e = np.asarray(east_m, dtype=float)
    n = np.asarray(north_m, dtype=float)
    return destination_spherical(plane.lat0, plane.lon0, np.degrees(np.arctan2(e, n)), np.hypot(e, n))


def to_latlon_exact(plane: LocalPlane, east_m, north_m):
    """Metres to degrees on WGS84 with geographiclib's exact ``Direct`` from the origin (per point)."""
    e = np.asarray(east_m, dtype=float)
    n = np.asarray(north_m, dtype=float)
    return destination_geodesic(plane.lat0, plane.lon0, np.degrees(np.arctan2(e, n)), np.hypot(e, n))


# --------------------------------------------------------------------------------------------
# The EKF
# --------------------------------------------------------------------------------------------

@dataclass
class EKFNoise:
    """Noise model of :func:`ekf` (standard deviations), each with its reason.

    Attributes
    ----------
    heading_rw_deg_sqrt_s : float
        Heading random walk (deg/sqrt(s)): gyro noise plus the hand's yaw sway relative to the path.
    turn_scale_frac : float
        Gyro scale error (fraction of each turn).
    bias_rw_rad_s_sqrt_s : float
        Gyro bias random walk (rad/s/sqrt(s)): MEMS bias instability, slow.
    step_frac : float
        One step's length error (fraction), step-to-step variation around the model.
    scale_rw_per_sqrt_s : float
        Drift of the step-length scale (1/sqrt(s)): pace changes slowly.
    pos_rw_m_sqrt_s : float
        Unmodelled motion (m/sqrt(s)), e.g. side steps.
    compass_deg : float
        Compass heading error (deg) in an undisturbed field: calibration residual plus hand sway.
    compass_offset_deg, compass_offset_rw_deg_sqrt_s : float
        Initial spread (deg) and random walk (deg/sqrt(s)) of the compass offset: the phone's top
        points a few degrees off the walking direction in the hand, and the calibration leaves a
        residual; both change slowly.
    gps_floor_m : float
        Smallest per-axis GPS sigma (m) whatever the platform reports.
    gps_tau_s : float or None
        Correlation time (s) of the GPS position error, modelled as first-order Gauss-Markov with
        the per-axis sigma of the reported accuracy: multipath and atmospheric errors of a
        pedestrian receiver change over tens of seconds, not from fix to fix. None (default): the
        walk's own, measured by :func:`gps_error_model` (``EKFInputs.gps_tau_s``), or
        :data:`GPS_TAU_FALLBACK_S` where the walk has too few fixes; a number overrides both.
    gps_white_frac : float
        Share of a fix's error variance (the reported accuracy's) that is white (receiver noise,
        independent from fix to fix); the rest is the correlated part.
    init_bias_rad_s, init_scale : float
        Initial spread of the bias (after the calibration log or stillness) and the step scale.
    """

    heading_rw_deg_sqrt_s: float = 0.5
    turn_scale_frac: float = 0.02
    bias_rw_rad_s_sqrt_s: float = 2e-5
    step_frac: float = 0.10
    scale_rw_per_sqrt_s: float = 0.002
    pos_rw_m_sqrt_s: float = 0.05
    compass_deg: float = 12.0
    compass_offset_deg: float = 10.0
    compass_offset_rw_deg_sqrt_s: float = 0.1
    gps_floor_m: float = 1.5
    gps_tau_s: float | None = None
    gps_white_frac: float = 0.25
    init_bias_rad_s: float = 0.003
    init_scale: float = 0.15


@dataclass
class EKFInputs:
    """Everything the EKF consumes, on its event grid.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Event times (s), increasing: steps, GPS fixes, compass samples (1 Hz).
    d_m : ndarray, shape (k,)
        Walked distance (m) from the previous event (step model, before the scale state).
    dh_rad : ndarray, shape (k,)
        Gyro heading change (rad, clockwise) from the previous event, bias not removed.
    gps_e, gps_n, gps_sd : ndarray, shape (k,)
        GPS fix at the event (m, m, per-axis sigma m), NaN where none.
    gps_withheld : ndarray of bool
        A fix exists at this event but is withheld (outage); still an event, for evaluation.
    compass_rad : ndarray, shape (k,)
        Compass heading (rad clockwise from true north), NaN where none / disturbed.
    h0_rad, h0_sd_rad : float
        Initial heading and its spread.
    e0, n0 : float
        Initial position (m).
    gps_white_sd : float
        Per-axis sigma (m) of the white part of the GPS error, measured on the walk
        (:func:`gps_white_sd`); NaN: ``EKFNoise.gps_white_frac`` of the reported variance.
    gap_s : ndarray, shape (k,), optional
        Time (s) since the previous event that the gyroscope did not record (a gap in the log):
        no gyro bias accrues there, and the walker's motion is unknown (see
        :data:`WALK_SPEED_MAX_MPS`). None: no gap.
    gap_len_s : ndarray, shape (k,), optional
        Length (s) of the whole gap that ``gap_s`` belongs to (a gap spans several events: each
        adds its share of the gap's uncertainty).
    gps_tau_s : float
        Correlation time (s) of the GPS error's correlated part, measured on the walk
        (:func:`gps_error_model`); NaN: :data:`GPS_TAU_FALLBACK_S`. ``EKFNoise.gps_tau_s``,
        when given, overrides it.
    """

    t: np.ndarray
    d_m: np.ndarray
    dh_rad: np.ndarray
    gps_e: np.ndarray
    gps_n: np.ndarray
    gps_sd: np.ndarray
    gps_withheld: np.ndarray
    compass_rad: np.ndarray
    h0_rad: float
    h0_sd_rad: float
    e0: float = 0.0
    n0: float = 0.0
    gps_white_sd: float = float("nan")
    gap_s: np.ndarray | None = None
    gap_len_s: np.ndarray | None = None
    gps_tau_s: float = float("nan")


@dataclass
class EKFResult:
    """Output of :func:`ekf`, one row per event.

    Attributes
    ----------
    t : ndarray, shape (k,)
    x : ndarray, shape (k, 8)
        State after each event: east (m), north (m), heading (rad), gyro bias (rad/s), step scale,
        GPS error east and north (m), compass offset (rad); smoothed when the run was
        (``smooth=True``).
    P_diag : ndarray, shape (k, 8)
        Variances of the state.
    gps_used, gps_rejected, compass_used, compass_rejected : int
    x_filtered : ndarray, shape (k, 8), or None
        The forward (causal) states of a smoothed run.
    gps_var_m2 : ndarray, shape (k,), or None
        After each event, the variance (m^2, per axis) the Gauss-Markov model allows the GPS error
        (its unconditional variance; see :func:`ekf`), to resume a run from any event.
    gps_tau_s : float
        The GPS error's correlation time (s) the run used (:func:`gps_tau_used`).
    gps_tau_source : str
        Where it came from: "given" (``EKFNoise.gps_tau_s``), "measured" (on the walk's fixes,
        :func:`gps_error_model`) or "fallback" (too few fixes: :data:`GPS_TAU_FALLBACK_S`).
    """

    t: np.ndarray
    x: np.ndarray
    P_diag: np.ndarray
    gps_used: int
    gps_rejected: int
    compass_used: int
    compass_rejected: int
    P_last: np.ndarray | None = None
    P_all: np.ndarray | None = None
    x_filtered: np.ndarray | None = None
    gps_var_m2: np.ndarray | None = None
    gps_tau_s: float = float("nan")
    gps_tau_source: str = ""

    @property
    def heading_deg(self) -> np.ndarray:
        return wrap360(np.degrees(self.x[:, 2]))

    def track(self, label: str = "EKF", origin=None) -> Track:
        return Track(self.t, self.x[:, 0], self.x[:, 1], label, origin)


#: Across a gap in the recording the walker may have gone anywhere within this speed (m/s, a brisk
#: walk) times the gap, and turned any way: the EKF's position and heading spreads grow so.
WALK_SPEED_MAX_MPS = 2.0
#: ... and turned at most this fast (rad/s: a U-turn in a second); past a few seconds, any way.
WALK_TURN_MAX_RAD_S = math.pi

#: Indices of the state: east, north (m), heading (rad), gyro bias (rad/s), step scale, GPS
#: error east, north (m), compass offset (rad).
NX = 8


def ekf(inp: EKFInputs, noise: EKFNoise | None = None, *, i_start: int = 0, i_stop: int | None = None,
        x0=None, P0=None, gps_var0: float | None = None, keep_cov: bool = False,
        smooth: bool = False) -> EKFResult:
    """Run the EKF over events ``i_start..i_stop-1`` (a Python loop at event rate, small matrices).

    Parameters
    ----------
    inp : EKFInputs
    noise : EKFNoise, optional
    i_start, i_stop : int
        Event range; with ``x0``/``P0`` the run resumes from a stored state (the filter is causal,
        so an outage evaluation only re-runs the outage itself).
    x0 : ndarray, shape (8,), optional
        State just before event ``i_start``; default from ``inp`` (h0, e0, n0, bias 0, scale 1,
        GPS error 0, compass offset 0).
    P0 : ndarray, shape (8, 8), optional
    gps_var0 : float, optional
        With ``x0``: the GPS error's model variance there (``EKFResult.gps_var_m2``); default the
        stationary variance of the last used fix before ``i_start`` (of the median fix, from the
        start).
    keep_cov : bool
        Keep the full covariance after every event (``P_all``), to resume from any event.
    smooth : bool
        Follow the forward pass with a Rauch-Tung-Striebel backward pass (:func:`rts_smooth`):
        every state then uses all the fixes, past and future (offline processing). ``x_filtered``
        keeps the forward (causal) states.

    Returns
    -------
    EKFResult
    """
    q = noise or EKFNoise()
    k_end = len(inp.t) if i_stop is None else i_stop
    has_gps = np.isfinite(inp.gps_e).any()
    sd_ok = inp.gps_sd[np.isfinite(inp.gps_sd)]
    white = float(inp.gps_white_sd)
    def split(sd):
        """(correlated, white) per-axis sigmas (m) of a fix of reported per-axis sigma ``sd``."""
        sd = max(float(sd), q.gps_floor_m)
        w2 = min(white ** 2, 0.99 * sd * sd) if math.isfinite(white) else q.gps_white_frac * sd * sd
        return math.sqrt(sd * sd - w2), math.sqrt(w2)

    sig_g = split(float(np.median(sd_ok)) if len(sd_ok) else 10.0)[0]
    if i_start > 0:
        # resumed: the correlated error's size is the last used fix's, as in a run from the start
        used_before = np.flatnonzero(np.isfinite(inp.gps_e[:i_start]) & np.isfinite(inp.gps_sd[:i_start])
                                     & ~np.asarray(inp.gps_withheld[:i_start], dtype=bool))
        if len(used_before):
            sig_g = split(float(inp.gps_sd[used_before[-1]]))[0]
    if x0 is None:
        x = np.array([inp.e0, inp.n0, inp.h0_rad, 0.0, 1.0, 0.0, 0.0, 0.0])
        gps0 = float(np.nanmax(inp.gps_sd)) if len(sd_ok) else 10.0
        pp = gps0 ** 2 if has_gps else 0.0
        fixes = np.flatnonzero(np.isfinite(inp.gps_e))
        kept = fixes[~np.asarray(inp.gps_withheld, dtype=bool)[fixes]]
        if len(kept) and kept[0] != fixes[0]:
            # The plane's origin is the log's first fix; withheld, it must say nothing: the start
            # is then known only to be within walking distance of the first kept fix.
            k = int(kept[0])
            x[0], x[1] = inp.gps_e[k], inp.gps_n[k]
            pp = (gps0 + WALK_SPEED_MAX_MPS * (inp.t[k] - inp.t[0])) ** 2
        P = np.diag([pp, pp, inp.h0_sd_rad ** 2, q.init_bias_rad_s ** 2, q.init_scale ** 2, sig_g ** 2, sig_g ** 2,
                     np.radians(q.compass_offset_deg) ** 2])
    else:
        x = np.array(x0, dtype=float)
        P = np.array(P0, dtype=float)
    n_out = max(k_end - i_start, 0)
    X = np.empty((n_out, NX))
    PD = np.empty((n_out, NX))
    PA = np.empty((n_out, NX, NX)) if keep_cov or smooth else None
    XP = np.empty((n_out, NX)) if smooth else None
    PP = np.empty((n_out, NX, NX)) if smooth else None
    FF = np.empty((n_out, NX, NX)) if smooth else None
    used = rej = cused = crej = 0
    # The variance the model allows the GPS error (its unconditional variance): it decays towards
    # the current fix's stationary sigma^2 like the error itself. A fix reporting a worse accuracy
    # raises the filter's uncertainty only by what exceeds it, so an accuracy that jitters from fix
    # to fix does not ratchet that uncertainty up, while a re-acquisition after an outage still
    # raises it at once.
    v_g = sig_g ** 2 if gps_var0 is None else float(gps_var0)
    VG = np.empty(n_out)
    # plain floats (numpy scalars would make every product in the loop a numpy scalar)
    q_h = math.radians(q.heading_rw_deg_sqrt_s) ** 2
    q_b = float(q.bias_rw_rad_s_sqrt_s) ** 2
    q_s = float(q.scale_rw_per_sqrt_s) ** 2
    q_p = float(q.pos_rw_m_sqrt_s) ** 2
    r_c = math.radians(q.compass_deg) ** 2
    q_c = math.radians(q.compass_offset_rw_deg_sqrt_s) ** 2
    tau, step_frac, turn_frac = gps_tau_used(inp, q), float(q.step_frac), float(q.turn_scale_frac)
    H_c = np.zeros(NX)
    H_c[2] = H_c[7] = 1.0
    H_g = np.zeros((2, NX))
    H_g[0, 0] = H_g[0, 5] = H_g[1, 1] = H_g[1, 6] = 1.0
    I = np.eye(NX)
    F = I.copy()
    Q = np.zeros((NX, NX))
    two_pi = 2.0 * math.pi
    # per-event values as Python floats: scalar arithmetic on them is several times faster than
    # on numpy scalars, and this loop runs once per step, fix and compass sample
    sl = slice(i_start, k_end)
    t_all, d_all, dh_all = inp.t[sl].tolist(), inp.d_m[sl].tolist(), inp.dh_rad[sl].tolist()
    fix = (np.isfinite(inp.gps_e[sl]) & ~np.asarray(inp.gps_withheld[sl], dtype=bool)).tolist()
    ge_all, gn_all, gsd_all = inp.gps_e[sl].tolist(), inp.gps_n[sl].tolist(), inp.gps_sd[sl].tolist()
    comp_all = inp.compass_rad[sl].tolist()
    gap_all = inp.gap_s[sl].tolist() if inp.gap_s is not None else [0.0] * n_out
    gap_len_all = inp.gap_len_s[sl].tolist() if inp.gap_s is not None else gap_all
    v_gap2 = WALK_SPEED_MAX_MPS ** 2 / 2.0  # per axis, for a uniformly random direction
    t_prev = float(inp.t[i_start - 1] if i_start > 0 else inp.t[0])
    for j in range(n_out):
        tk = t_all[j]
        dt = tk - t_prev
        t_prev = tk
        d = d_all[j]
        dh = dh_all[j]
        gap = gap_all[j]
        dti = dt - gap  # the time the gyro integrated (its bias accrues only then)
        # --- predict
        e, nn, h, b, s, ge, gn, co = x.tolist()
        dth = dh - b * dti
        hm = h + 0.5 * dth
        sh, ch = math.sin(hm), math.cos(hm)
        # the GPS error decays towards zero with its correlation time (first-order Gauss-Markov)
        phi = math.exp(-dt / tau)
        sd_ = s * d
        x = np.array([e + sd_ * sh, nn + sd_ * ch, h + dth, b, s, phi * ge, phi * gn, co])
        F[0, 2] = sd_ * ch
        F[0, 3] = -0.5 * dti * sd_ * ch
        F[0, 4] = d * sh
        F[1, 2] = -sd_ * sh
        F[1, 3] = 0.5 * dti * sd_ * sh
        F[1, 4] = d * ch
        F[2, 3] = -dti
        F[5, 5] = F[6, 6] = phi
        var_d = (step_frac * d) ** 2
        Q[0, 0] = var_d * sh * sh + q_p * dt
        Q[1, 1] = var_d * ch * ch + q_p * dt
        Q[0, 1] = Q[1, 0] = var_d * sh * ch
        Q[2, 2] = q_h * dt + (turn_frac * dh) ** 2
        if gap > 0.0:
            # unrecorded: anywhere within a walk's reach of where it began, turned by up to the
            # fastest turn times the gap (any way, past a second). Each event in a gap of length L
            # adds its share gap / L, so the gap as a whole adds (v L)^2 / 2 per axis (a uniformly
            # random direction) and (min(w L, pi))^2 / 3 (a uniformly random turn).
            glen = max(gap_len_all[j], gap)
            share = gap / glen
            Q[0, 0] += v_gap2 * glen * glen * share
            Q[1, 1] += v_gap2 * glen * glen * share
            Q[2, 2] += min(WALK_TURN_MAX_RAD_S * glen, math.pi) ** 2 / 3.0 * share
        Q[3, 3] = q_b * dt
        Q[4, 4] = q_s * dt
        Q[5, 5] = Q[6, 6] = sig_g ** 2 * (1.0 - phi * phi)
        v_g = phi * phi * v_g + Q[5, 5]
        Q[7, 7] = q_c * dt
        P = F @ P @ F.T + Q
        if fix[j]:
            # the correlated error's size follows the accuracy the receiver reports now; worse than
            # the model allows, the error may already be that large (process noise of this event,
            # so the smoother sees it too)
            new_sig, w_k = split(gsd_all[j])
            if new_sig * new_sig > v_g:
                P[5, 5] += new_sig * new_sig - v_g
                P[6, 6] += new_sig * new_sig - v_g
                v_g = new_sig * new_sig
            sig_g = new_sig
        if smooth:
            XP[j], PP[j], FF[j] = x, P, F
        # --- GPS update: the fix is the position plus the correlated GPS error plus white noise
        if fix[j]:
            y0 = ge_all[j] - x[0] - x[5]
            y1 = gn_all[j] - x[1] - x[6]
            PH = P[:, [0, 1]] + P[:, [5, 6]]  # P H^T for H = [I2 0 0 I2 0]
            s00 = PH[0, 0] + PH[5, 0] + w_k * w_k
            s01 = PH[0, 1] + PH[5, 1]
            s10 = PH[1, 0] + PH[6, 0]
            s11 = PH[1, 1] + PH[6, 1] + w_k * w_k
            det = s00 * s11 - s01 * s10
            i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det  # S^-1, closed form
            if y0 * (i00 * y0 + i01 * y1) + y1 * (i10 * y0 + i11 * y1) <= GATE_GPS:
                K = PH @ np.array([[i00, i01], [i10, i11]])
                x = x + K @ np.array([y0, y1])
                P = P - K @ PH.T  # (I - K H) P, with H P = PH^T
                used += 1
            else:
                rej += 1
        # --- compass update
        c = comp_all[j]
        if c == c:  # not NaN
            # the compass reads the phone's top: the walking heading plus the hand's offset
            y = (c - x[2] - x[7] + math.pi) % two_pi - math.pi
            PH = P[:, 2] + P[:, 7]
            S = PH[2] + PH[7] + r_c
            if y * y / S <= GATE_COMPASS:
                K = PH / S
                x = x + K * y
                P = P - np.outer(K, PH)
                cused += 1
            else:
                crej += 1
        P = 0.5 * (P + P.T)
        X[j] = x
        VG[j] = v_g
        if PA is not None:
            PA[j] = P
        else:
            PD[j] = P.diagonal()
    if PA is not None:
        PD = np.diagonal(PA, axis1=1, axis2=2).copy()
    res = EKFResult(inp.t[i_start:k_end], X, PD, used, rej, cused, crej, P, PA if keep_cov else None,
                    gps_var_m2=VG, gps_tau_s=tau, gps_tau_source=gps_tau_source(inp, q))
    if smooth and n_out > 1:
        xs, Ps = rts_smooth(X, PA, XP, PP, FF)
        res = replace(res, x=xs, P_diag=np.diagonal(Ps, axis1=1, axis2=2).copy(), x_filtered=X)
    return res


def rts_smooth(x_f, P_f, x_p, P_p, F):
    """Rauch-Tung-Striebel backward pass over stored forward-filter states (a loop at event rate).

    With ``x_f[k], P_f[k]`` the filtered state and covariance after event k, ``x_p[k], P_p[k]`` the
    prediction before its measurements and ``F[k]`` the Jacobian of the prediction into event k::

        C_k = P_f[k] F[k+1]^T P_p[k+1]^-1
        x_s[k] = x_f[k] + C_k (x_s[k+1] - x_p[k+1])
        P_s[k] = P_f[k] + C_k (P_s[k+1] - P_p[k+1]) C_k^T

    Returns
    -------
    x_s : ndarray, shape (k, n)
    P_s : ndarray, shape (k, n, n)
    """
    xs = np.array(x_f, dtype=float)
    Ps = np.array(P_f, dtype=float)
    if len(xs) < 2:
        return xs, Ps
    # the gains do not depend on the backward pass: one batched solve for all of them
    # (C_k^T = P_p[k+1]^-T (P_f[k] F[k+1]^T)^T, P_p symmetric)
    C = np.swapaxes(np.linalg.solve(np.swapaxes(P_p[1:], 1, 2), F[1:] @ np.swapaxes(P_f[:-1], 1, 2)), 1, 2)
    for k in range(len(xs) - 2, -1, -1):
        Ck = C[k]
        xs[k] = x_f[k] + Ck @ (xs[k + 1] - x_p[k + 1])
        Ps[k] = P_f[k] + Ck @ (Ps[k + 1] - P_p[k + 1]) @ Ck.T
    return xs, Ps


# --------------------------------------------------------------------------------------------
# From a walk to the inputs
# --------------------------------------------------------------------------------------------

def step_distance_at(t_query, step_times_s, step_lengths_m, step_intervals_s=None):
    """Cumulative walked distance (m) at times ``t_query``: each step's length accrues linearly over
    the step (from ``t_k - interval_k`` to ``t_k``), nothing between walking bouts.

    Parameters
    ----------
    t_query : ndarray (s)
    step_times_s : ndarray, shape (n,)
        Step times (s), increasing.
    step_lengths_m : ndarray, shape (n,)
        Step lengths (m).
    step_intervals_s : ndarray, shape (n,), optional
        Duration of each step (s); default the gap to the previous step (the first: the median gap).
    """
    ts = np.asarray(step_times_s, dtype=float)
    L = np.broadcast_to(np.asarray(step_lengths_m, dtype=float), ts.shape)
    if len(ts) == 0:
        return np.zeros(np.shape(t_query))
    if step_intervals_s is None:
        gaps = np.diff(ts)
        med = float(np.median(gaps)) if len(gaps) else 0.5
        step_intervals_s = np.r_[med, np.minimum(gaps, 2 * med)]
    iv = np.asarray(step_intervals_s, dtype=float)
    start = np.maximum(ts - iv, np.r_[-np.inf, ts[:-1]])
    start = np.minimum(start, ts - 1e-6)
    cum = np.cumsum(L)
    knots_t = np.column_stack([start, ts]).ravel()
    knots_d = np.column_stack([np.r_[0.0, cum[:-1]], cum]).ravel()
    return np.interp(t_query, knots_t, knots_d, left=0.0, right=cum[-1])


def vertical_rate(walk, bias_xyz=None) -> tuple[np.ndarray, np.ndarray]:
    """Clockwise heading rate (rad/s) from the gyro projected on the vertical, at gyro times.

    ``-w . up`` with ``up`` from the low-passed accelerometer (Chapter 3's
    :func:`walktraj.magnetometer.gravity_up`): a turn to the right is positive whatever the phone's
    tilt, and for a level phone this is ``-gz``.

    Returns
    -------
    t_s, rate_rad_s : ndarray
    """
    from .magnetometer import gravity_up

    g = walk.gyro.xyz - (0.0 if bias_xyz is None else np.asarray(bias_xyz, dtype=float))
    up = gravity_up(walk.accel.t, walk.accel.xyz, walk.gyro.t)
    rate = -dot_rows(g, up)
    return walk.gyro.t, np.nan_to_num(rate, nan=0.0)


def cumulative_heading(t_s, rate_rad_s) -> np.ndarray:
    """Integral (rad) of a rate (rad/s) from the first sample, trapezoid rule on the real intervals.

    Nothing is integrated across a gap in the recording (:func:`walktraj.walk.gap_mask`): the
    rates at its two ends say nothing about the turns in between, and a trapezoid over a 900 s
    pause would turn the heading by whatever bias the two samples carry, times 900 s.
    """
    from .walk import gap_mask

    t = np.asarray(t_s, dtype=float)
    r = np.asarray(rate_rad_s, dtype=float)
    inc = 0.5 * (r[1:] + r[:-1]) * np.diff(t)
    inc[gap_mask(t)] = 0.0
    return np.concatenate([[0.0], np.cumsum(inc)])


def gap_time_at(t_query, t_s) -> np.ndarray:
    """Total time (s) spent in recording gaps of a stream sampled at ``t_s`` up to each ``t_query``.

    Piecewise linear: flat while the stream records, slope 1 inside its gaps
    (:func:`walktraj.walk.gap_mask`); the difference between two query times is the gap time
    between them.
    """
    from .walk import gap_mask

    t = np.asarray(t_s, dtype=float)
    g = np.flatnonzero(gap_mask(t))
    if not len(g):
        return np.zeros(np.shape(t_query))
    a, b = t[g], t[g + 1]
    before = np.concatenate([[0.0], np.cumsum(b - a)[:-1]])
    knots_t = np.column_stack([a, b]).ravel()
    knots_g = np.column_stack([before, before + (b - a)]).ravel()
    return np.interp(t_query, knots_t, knots_g, left=0.0, right=float(knots_g[-1]))


def gyro_bias(walk, gyro_calibration=None) -> tuple[np.ndarray, str]:
    """Gyro bias (rad/s, 3 axes) and where it came from: the still calibration log's mean, else the
    walk's own still periods, else zero.

    The source says when a calibration log was given but has no gyro (so it was not used); it
    does not say what a method does about a zero bias (the EKF estimates it, the others do not).
    """
    from .attitude import gyro_bias_from_stillness, thesis_gyro_bias

    if gyro_calibration is not None and gyro_calibration.gyro is not None and len(gyro_calibration.gyro):
        return thesis_gyro_bias(gyro_calibration.gyro.xyz), "mean of the still calibration log"
    unused = "the calibration log has no gyro; " if gyro_calibration is not None else ""
    try:
        sb = gyro_bias_from_stillness(walk)
        if sb.n_samples and np.all(np.isfinite(sb.bias_rad_s)):
            return np.asarray(sb.bias_rad_s), f"{unused}still periods inside the walk ({sb.n_samples} samples)"
    except ValueError:  # the stillness search needs accel + gyro; fall back to zero, reported
        pass
    return np.zeros(3), f"{unused}none found: zero"


def initial_heading(walk, compass=None) -> tuple[float, float, str]:
    """Initial heading (degrees), its spread (degrees) and its source.

    The circular mean of the first 3 s of undisturbed compass; else the phone's own true heading;
    else the GPS course once moving; else 0 with a 180-degree spread.
    """
    from .angles import circular_mean

    if compass is not None and len(compass.t):
        sel = (compass.t <= compass.t[0] + 3.0) & ~np.asarray(compass.disturbed) & np.isfinite(compass.true_deg)
        if sel.any():
            return circular_mean(compass.true_deg[sel]), 20.0, "own compass, first 3 s"
    hd = walk.heading
    if hd is not None and len(hd) and np.isfinite(hd.true_deg).any():
        i = np.flatnonzero(np.isfinite(hd.true_deg))[0]
        return float(hd.true_deg[i]), 20.0, "phone's first true heading"
    gps = walk.gps
    if gps is not None and len(gps):
        ok = np.isfinite(gps.course_deg) & (np.nan_to_num(gps.speed_mps) > 0.7)
        if ok.any():
            return float(gps.course_deg[np.flatnonzero(ok)[0]]), 30.0, "first GPS course while moving"
    return 0.0, 180.0, "unknown: 0 with a 180-degree spread"


#: The initial heading from GPS uses the good fixes until the dead-reckoned path is this long (m)
#: or this much time (s) has passed since the first step, whichever comes first.
H0_GPS_PATH_M = 40.0
H0_GPS_TIME_S = 60.0


def initial_heading_from_gps(t_gyro, cum_h, step_times_s, step_lengths_m, gps_t, gps_e, gps_n, gps_acc,
                             max_acc_m: float = 10.0):
    """Initial heading (degrees), its spread (degrees) from the first good GPS fixes, or None.

    The gyro-only dead-reckoned track started at heading 0 (steps along ``cum_h``) is rotated onto
    the good fixes (horizontal accuracy at most ``max_acc_m``) of the first :data:`H0_GPS_PATH_M`
    metres or :data:`H0_GPS_TIME_S` seconds of walking: the least-squares rotation of the centred
    point sets (2-D Procrustes), ``theta = atan2(sum(g_e n_p - g_n e_p), sum(g_e e_p + g_n n_p))``.
    Turns inside the window do not matter (the gyro has them), and a compass that is far off at
    the start (uncalibrated, disturbed) does not enter. Spread: the fixes' per-axis sigma over the
    RMS radius of the dead-reckoned points (the fixes' errors are correlated, so no 1/sqrt(n));
    None when that is above 20 degrees (too short a path for the GPS error).

    Parameters
    ----------
    t_gyro, cum_h : ndarray
        Gyro times (s) and the clockwise heading change from the first of them (rad).
    step_times_s, step_lengths_m : ndarray
    gps_t, gps_e, gps_n, gps_acc : ndarray
        Fixes (s, m, m, m of horizontal accuracy).
    """
    ts = np.asarray(step_times_s, dtype=float)
    gt = np.asarray(gps_t, dtype=float)
    if len(ts) < 10 or len(gt) < 5:
        return None
    D = step_distance_at(t_gyro, ts, step_lengths_m)
    dD = np.r_[0.0, np.diff(D)]
    pe, pn = np.cumsum(dD * np.sin(cum_h)), np.cumsum(dD * np.cos(cum_h))
    t_end = min(float(np.interp(H0_GPS_PATH_M, D, t_gyro)) if D[-1] > H0_GPS_PATH_M else float(t_gyro[-1]),
                float(ts[0]) + H0_GPS_TIME_S)
    acc = np.asarray(gps_acc, dtype=float)
    sel = (gt >= ts[0] - 1.0) & (gt <= t_end) & np.isfinite(acc) & (acc <= max_acc_m)
    if sel.sum() < 5:
        return None
    xe, xn = np.interp(gt[sel], t_gyro, pe), np.interp(gt[sel], t_gyro, pn)
    ge, gn = np.asarray(gps_e, dtype=float)[sel], np.asarray(gps_n, dtype=float)[sel]
    xe, xn, ge, gn = xe - xe.mean(), xn - xn.mean(), ge - ge.mean(), gn - gn.mean()
    theta = np.arctan2(np.sum(ge * xn - gn * xe), np.sum(ge * xe + gn * xn))
    radius = float(np.sqrt(np.mean(xe ** 2 + xn ** 2)))
    sd = np.degrees(float(np.median(acc[sel])) / ACC68_PER_SIGMA / max(radius, 1e-9))
    if sd > 20.0:
        return None
    return float(wrap360(np.degrees(theta))), float(max(sd, 2.0))


#: What :func:`good_gps` asks of a walk's GPS before scoring against it: the median reported
#: accuracy (m), the number of fixes and their rate (Hz).
GOOD_GPS_MEDIAN_ACC_M = 10.0
GOOD_GPS_MIN_FIXES = 60
GOOD_GPS_MIN_RATE_HZ = 0.5


def good_gps(walk, max_median_acc_m: float = GOOD_GPS_MEDIAN_ACC_M, min_fixes: int = GOOD_GPS_MIN_FIXES,
             min_rate_hz: float = GOOD_GPS_MIN_RATE_HZ) -> bool:
    """Whether a walk's GPS is good enough to evaluate against: at least ``min_fixes`` fixes at
    ``min_rate_hz`` or more, median reported accuracy at most ``max_median_acc_m``."""
    g = walk.gps
    if g is None or len(g) < min_fixes:
        return False
    acc = np.asarray(g.h_acc_m, dtype=float)
    med = float(np.nanmedian(acc)) if np.isfinite(acc).any() else np.inf
    return bool(med <= max_median_acc_m and g.rate_hz >= min_rate_hz)


@dataclass
class WalkSources:
    """The prepared sensor sources of one walk, shared by every method (computed once).

    Attributes
    ----------
    plane : LocalPlane or None
        The walk's local plane (origin: first GPS fix), None without GPS.
    gps_t, gps_e, gps_n, gps_acc : ndarray
        All GPS fixes on the plane (s, m, m, m).
    steps, step_lengths_m : StepResult, ndarray
        Chapter 4's default detector and Weinberg lengths, K calibrated on the walk's good GPS
        (:func:`walktraj.steps.calibrate_weinberg`) where it has some, else the default K.
    thesis_steps : StepResult or None
        The thesis' detector (for the thesis' step speed).
    t_gyro, rate, cum_h : ndarray
        Gyro times (s), clockwise vertical rate (rad/s, bias removed), its integral (rad).
    bias_xyz, bias_source
    compass : CompassHeading or None
        Chapter 3's default compass (true north).
    thesis_compass : CompassHeading or None
        Chapter 3's thesis-method compass.
    h0_deg, h0_sd_deg, h0_source
    notes : list of str
    """

    walk: object
    plane: LocalPlane | None
    gps_t: np.ndarray
    gps_e: np.ndarray
    gps_n: np.ndarray
    gps_acc: np.ndarray
    steps: object
    step_lengths_m: np.ndarray
    thesis_steps: object
    t_gyro: np.ndarray
    rate: np.ndarray
    cum_h: np.ndarray
    bias_xyz: np.ndarray
    bias_source: str
    compass: object
    thesis_compass: object
    h0_deg: float
    h0_sd_deg: float
    h0_source: str
    gyro_calibration: object = None
    notes: list = field(default_factory=list)


def _start(fn):
    """``fn()`` running in a thread; ``.result()`` waits for it (and raises what it raised)."""
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(1)
    fut = pool.submit(fn)
    pool.shutdown(wait=False)
    return fut


def _compasses(walk, compass_calibration, thesis: bool):
    """The default and (``thesis``) the thesis compass of a walk, and notes on any refused."""
    from . import magnetometer

    notes, out = [], []
    for method, wanted in (("default", True), ("thesis", thesis)):
        c = None
        if wanted:
            try:
                c = magnetometer.compass_heading(walk, compass_calibration, method)
            except ValueError as e:  # a calibration refused (Chapter 3): reported, no compass
                notes.append(f"compass ({method}) failed: {e}")
        out.append(c)
    return out[0], out[1], notes


#: The shortest log a track (or the pipeline) is made from: below this there is no step to count,
#: no 1 Hz compass update and no 3 s of compass for the initial heading, and the stages fail
#: in ways that say nothing about the cause.
MIN_LOG_SAMPLES = 10
MIN_LOG_S = 2.0


def check_long_enough(walk) -> None:
    """Raise ValueError, naming the log, when its accelerometer or gyroscope stream is too short.

    Too short: fewer than :data:`MIN_LOG_SAMPLES` samples or less than :data:`MIN_LOG_S` seconds.
    """
    for name, s in (("accelerometer", walk.accel), ("gyroscope", walk.gyro)):
        if s is None:
            continue
        n, d = len(s), s.duration_s
        if n < MIN_LOG_SAMPLES or d < MIN_LOG_S:
            raise ValueError(f"{walk.source}: too short: {n} {name} samples over {d:.1f} s; "
                             f"at least {MIN_LOG_SAMPLES} samples over {MIN_LOG_S:g} s are needed")


#: How each note of :func:`coverage_notes` begins (so a report can pick them out of the others).
COVERAGE_NOTE_STARTS = ("the gyroscope did not record", "the gyroscope starts", "the gyroscope stops",
                        "no GPS fix over", "the GPS stops")


def coverage_notes(walk) -> list[str]:
    """Notes on where a walk's gyroscope or GPS stops recording: gaps and a GPS that ends early
    (each starts as one of :data:`COVERAGE_NOTE_STARTS`)."""
    def spans(gaps):
        shown = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in gaps[:3])
        return shown + (f" and {len(gaps) - 3} more" if len(gaps) > 3 else "")

    notes = []
    ta = walk.accel.t if walk.accel is not None and len(walk.accel) else walk.gyro.t
    if float(walk.gyro.t[0]) - float(ta[0]) > GAP_NOTE_S:
        notes.append(f"the gyroscope starts at {walk.gyro.t[0]:.1f} s, {walk.gyro.t[0] - ta[0]:.0f} s after the "
                     "accelerometer: the track starts there")
    if float(ta[-1]) - float(walk.gyro.t[-1]) > GAP_NOTE_S:
        notes.append(f"the gyroscope stops at {walk.gyro.t[-1]:.1f} s, {ta[-1] - walk.gyro.t[-1]:.0f} s before the "
                     "accelerometer: the track ends there, and the steps after it are not placed on it")
    gg = walk.gyro.gaps()
    if gg:
        notes.append(f"the gyroscope did not record over {spans(gg)}: no turn is integrated there, and "
                     "the EKF takes the walker's motion there as unknown")
    g = walk.gps
    if g is not None and len(g) >= 3:
        lost = [(a, b) for a, b in g.gaps() if b - a > GAP_NOTE_S]
        if lost:
            notes.append(f"no GPS fix over {spans(lost)}: dead-reckoned there")
        end, last = float(walk.gyro.t[-1]), float(g.t[-1])
        if end - last > GAP_NOTE_S:
            notes.append(f"the GPS stops at {last:.1f} s: the last {end - last:.0f} s are dead-reckoned")
    return notes


#: A GPS gap longer than this (s), or a GPS that ends this long before the log, is reported
#: (:func:`coverage_notes`).
GAP_NOTE_S = 10.0


#: How :func:`prepare`'s note on a step length not fitted on the walk's GPS begins.
STEP_LENGTH_FIT_NOTE = "no good GPS to calibrate the step length"


def prepare(walk, gyro_calibration=None, compass_calibration=None, thesis: bool = True) -> WalkSources:
    """Compute every source the fusion methods need, once per walk (steps, gyro, compasses, GPS).

    ``thesis=False`` skips what only the thesis' fusion uses (its step detector and its compass:
    ``thesis_steps`` and ``thesis_compass`` are then None), for the EKF or dead reckoning alone.
    """
    from . import steps as st

    if walk.gyro is None or len(walk.gyro) < 2:
        raise ValueError(f"{walk.source}: the log has no gyroscope stream, so no track can be dead-reckoned")
    check_long_enough(walk)
    notes = []
    plane = None
    g = walk.gps
    if g is not None and len(g) and np.isfinite(g.lat).any():
        ok = np.isfinite(g.lat) & np.isfinite(g.lon)
        plane = LocalPlane.at_first_valid(g.lat, g.lon)
        gt = np.asarray(g.t, dtype=float)[ok]
        ge, gn = plane.to_enu(g.lat[ok], g.lon[ok])
        gacc = np.asarray(g.h_acc_m, dtype=float)[ok]
    else:
        gt = ge = gn = gacc = np.zeros(0)
        notes.append("no GPS fix: the track is on a local frame with an arbitrary origin")
    # The compass is independent of the steps and the gyro: it runs in a second thread (numpy
    # and scipy release the GIL in their array loops), which takes ~0.3 s off a one-hour log.
    compass_job = _start(lambda: _compasses(walk, compass_calibration, thesis)) if (
        walk.mag is not None and len(walk.mag) >= 10) else None
    res = st.detect_steps(walk, "default")
    # Weinberg lengths with K calibrated on the walk's own good GPS (its speed where logged),
    # else the default K: the EKF's step-scale state then only has to follow small changes.
    sl = st.resolve_step_lengths(walk, res, "auto")
    lengths = sl.lengths_m
    if res.count and sl.model != "gps":
        notes.append(f"{STEP_LENGTH_FIT_NOTE}: Weinberg K = {st.WEINBERG_K_DEFAULT}")
    tres = None
    try:
        tres = st.detect_steps(walk, "thesis") if thesis else None
    except ValueError as e:  # reported; the thesis' speed then falls back
        notes.append(f"thesis step detector failed: {e}")
    bias, bias_src = gyro_bias(walk, gyro_calibration)
    notes += coverage_notes(walk)
    tg, rate = vertical_rate(walk, bias)
    cum = cumulative_heading(tg, rate)
    comp = tcomp = None
    if compass_job is not None:
        comp, tcomp, compass_notes = compass_job.result()
        notes += compass_notes
    else:
        notes.append("no magnetometer: no compass updates")
    h0, h0sd, h0src = initial_heading(walk, comp)
    # With good GPS at the start, the heading comes from the GPS track itself (robust to a compass
    # that is far off at the start); the compass one is the fallback.
    hg = initial_heading_from_gps(tg, cum, res.times_s, lengths, gt, ge, gn, gacc) if res.count else None
    if hg is not None:
        h0, h0sd, h0src = hg[0], hg[1], "dead-reckoned track rotated onto the first good GPS fixes"
    return WalkSources(walk, plane, gt, ge, gn, gacc, res, lengths, tres, tg, rate, cum, bias, bias_src,
                       comp, tcomp, h0, h0sd, h0src, gyro_calibration, notes)


def ekf_inputs(src: WalkSources, gps_keep=None, compass_rate_hz: float = 1.0) -> EKFInputs:
    """The EKF's event grid for a walk: steps, GPS fixes (withheld ones included as events), and the
    compass every ``1 / compass_rate_hz`` s (circular mean over that second, dropped if any sample in
    it is flagged disturbed). A fix without a reported accuracy gets 10 m (the median accuracy
    :func:`good_gps` still accepts); ``gps_keep`` (bool per fix) marks the fixes not withheld.

    The GPS error's correlation time comes from :func:`gps_error_model` on the kept fixes. Its
    white part stays the one the fix-to-fix jumps give (:func:`gps_white_sd`), not the model's:
    in the filter it also stands for the dead reckoning's own error from one fix to the next,
    which it models nowhere else. Both come from one dead reckoning of the kept fixes with the
    gyro's residual bias removed (:func:`residual_gyro_bias`), as the filter removes it."""
    ts = src.steps.times_s if src.steps is not None else np.zeros(0)
    t0, t1 = float(src.t_gyro[0]), float(src.t_gyro[-1])
    comp = src.compass
    tc = np.zeros(0)
    c_rad = np.zeros(0)
    if comp is not None and len(comp.t):
        tc = np.arange(max(t0, float(comp.t[0])) + 1.0 / compass_rate_hz, min(t1, float(comp.t[-1])), 1.0 / compass_rate_hz)
    if len(tc):  # (a compass shorter than one bin gives no update)
        # circular mean of the samples in each bin
        bins = np.searchsorted(tc, comp.t, side="left")
        r = np.radians(np.asarray(comp.true_deg, dtype=float))
        okc = np.isfinite(r)
        nb = len(tc)
        inb = okc & (bins < nb) & (comp.t >= tc[0] - 1.0 / compass_rate_hz)
        S = np.bincount(bins[inb], weights=np.sin(r[inb]), minlength=nb)
        C = np.bincount(bins[inb], weights=np.cos(r[inb]), minlength=nb)
        cnt = np.bincount(bins[inb], minlength=nb)
        dist = np.bincount(bins[inb], weights=np.asarray(comp.disturbed, dtype=float)[inb], minlength=nb)
        c_rad = np.where((cnt > 0) & (dist == 0), np.arctan2(S, C), np.nan)
    gt = src.gps_t
    keep = np.ones(len(gt), dtype=bool) if gps_keep is None else np.asarray(gps_keep, dtype=bool)
    sel_g = (gt >= t0) & (gt <= t1)
    t_all = np.concatenate([ts[(ts > t0) & (ts <= t1)], gt[sel_g], tc])
    kind = np.concatenate([np.zeros(int(((ts > t0) & (ts <= t1)).sum()), int), np.ones(int(sel_g.sum()), int),
                           np.full(len(tc), 2)])
    ref = np.concatenate([np.zeros(int(((ts > t0) & (ts <= t1)).sum()), int), np.flatnonzero(sel_g),
                          np.arange(len(tc))])
    order = np.argsort(t_all, kind="stable")
    t_all, kind, ref = t_all[order], kind[order], ref[order]
    t_ev = np.r_[t0, t_all]
    D = step_distance_at(t_ev, ts, src.step_lengths_m,
                         getattr(src.steps, "intervals_s", None) if src.steps is not None and src.steps.count else None)
    H = np.interp(t_ev, src.t_gyro, src.cum_h)
    k = len(t_ev)
    ge = np.full(k, np.nan)
    gn = np.full(k, np.nan)
    gsd = np.full(k, np.nan)
    wh = np.zeros(k, dtype=bool)
    cr = np.full(k, np.nan)
    isg = np.flatnonzero(kind == 1) + 1
    gi = ref[kind == 1]
    ge[isg], gn[isg] = src.gps_e[gi], src.gps_n[gi]
    acc = src.gps_acc[gi]
    gsd[isg] = np.where(np.isfinite(acc), acc, 10.0) / ACC68_PER_SIGMA
    wh[isg] = ~keep[gi]
    isc = np.flatnonzero(kind == 2) + 1
    cr[isc] = c_rad[ref[kind == 2]]
    # start where the first kept GPS fix is, if there is one at the very start, else at (0, 0)
    e0 = n0 = 0.0
    d_ev, dh_ev = np.r_[0.0, np.diff(D)], np.r_[0.0, np.diff(H)]
    gap = np.r_[0.0, np.diff(gap_time_at(t_ev, src.t_gyro))]
    gap_len = None
    if gap.any():
        from .walk import gap_mask

        g = np.flatnonzero(gap_mask(src.t_gyro))
        a, b = src.t_gyro[g], src.t_gyro[g + 1]
        i = np.clip(np.searchsorted(a, t_ev, side="left") - 1, 0, len(a) - 1)  # the gap begun last
        gap_len = np.where(gap > 0, np.maximum((b - a)[i], gap), 0.0)
    inp = EKFInputs(t_ev, d_ev, dh_ev, ge, gn, gsd, wh, cr,
                    float(np.radians(src.h0_deg)), float(np.radians(src.h0_sd_deg)), e0, n0, float("nan"),
                    gap if gap.any() else None, gap_len)
    kept = _kept_fixes(inp)  # the white part and the model both from one dead reckoning
    model = gps_error_model(*kept)
    return replace(inp, gps_white_sd=gps_white_sd(*kept[:5]),
                   gps_tau_s=model.tau_s if model is not None else float("nan"))


def _kept_fixes(inp: EKFInputs):
    """(t, gps_e, gps_n, dr_e, dr_n, gps_sd) at the kept fixes of the EKF's inputs, with their gyro
    dead reckoning from the initial heading, the gyro's residual bias removed
    (:func:`residual_gyro_bias`)."""
    kept = _kept_mask(inp)
    bias = residual_gyro_bias(inp, kept)
    dr = _dead_reckon_events(inp.d_m, inp.dh_rad - bias * _gyro_dt(inp), inp.h0_rad, kept)
    return inp.t[kept], inp.gps_e[kept], inp.gps_n[kept], *dr, inp.gps_sd[kept]


def _kept_mask(inp: EKFInputs) -> np.ndarray:
    """The events of the EKF's inputs that hold a fix the filter may use (not withheld)."""
    return np.isfinite(inp.gps_e) & ~np.asarray(inp.gps_withheld, dtype=bool)


def _gyro_dt(inp: EKFInputs) -> np.ndarray:
    """Time (s) the gyro integrated from the previous event to each (gaps in the log left out)."""
    dt = np.r_[0.0, np.diff(inp.t)]
    return dt - inp.gap_s if inp.gap_s is not None else dt


#: :func:`residual_gyro_bias` searches this far either side of zero (rad/s: 3 deg/s, more than a
#: phone gyro's bias left after any calibration) ...
RESIDUAL_BIAS_MAX_RAD_S = 0.05
#: ... on a grid this fine (rad/s), then refines the best point.
RESIDUAL_BIAS_GRID_RAD_S = 5e-4


def residual_gyro_bias(inp: EKFInputs, kept=None) -> float:
    """The gyro bias (rad/s) left in the EKF's heading changes that best fits the dead reckoning to
    the fixes.

    The EKF learns this bias as a state; a fit of the whole walk's dead reckoning to its fixes
    must remove it as well, or a bias the calibration log missed bends the dead-reckoned track
    away from the fixes, and the difference, which :func:`gps_error_model` takes for the GPS error,
    is the gyro's. (On the thesis walk set 1's bias leaves 0.5 deg/s: the uncorrected dead
    reckoning turns by 222 degrees over the walk.) For each candidate bias the dead reckoning is
    fitted to the fixes by one offset, scale and rotation (linear least squares, positions as
    complex numbers); the bias is the one with the smallest residual, on a grid of
    :data:`RESIDUAL_BIAS_GRID_RAD_S` within :data:`RESIDUAL_BIAS_MAX_RAD_S`, refined by
    :func:`scipy.optimize.minimize_scalar` around the best grid point.

    Parameters
    ----------
    inp : EKFInputs
    kept : ndarray of bool, optional
        The events whose fixes to fit (default: every kept fix).

    Returns
    -------
    float
        rad/s, clockwise positive like ``inp.dh_rad``; 0.0 with fewer than
        :data:`GPS_MODEL_MIN_FIXES` fixes (too few to measure the model it serves).
    """
    from scipy.optimize import minimize_scalar

    if kept is None:
        kept = _kept_mask(inp)
    if int(np.sum(kept)) < GPS_MODEL_MIN_FIXES:
        return 0.0
    h = inp.h0_rad + np.cumsum(inp.dh_rad)
    step = inp.d_m * 1j * np.exp(-1j * (h - 0.5 * inp.dh_rad))  # east + i north of each event's move
    dtg = _gyro_dt(inp)
    tgm = np.cumsum(dtg) - 0.5 * dtg  # a bias b turns the move at its middle by -b tgm
    z = inp.gps_e[kept] + 1j * inp.gps_n[kept]
    z = z - z.mean()

    def cost(b):
        d = np.cumsum(step * np.exp(1j * b * tgm))[kept]
        d = d - d.mean()
        dd = float(np.vdot(d, d).real)
        # residual of z ~ offset + c d (complex c: scale and rotation), both centred
        return float(np.vdot(z, z).real) - (abs(np.vdot(d, z)) ** 2 / dd if dd > 0 else 0.0)

    grid = np.arange(-RESIDUAL_BIAS_MAX_RAD_S, RESIDUAL_BIAS_MAX_RAD_S + 1e-12, RESIDUAL_BIAS_GRID_RAD_S)
    costs = [cost(b) for b in grid]
    i = int(np.argmin(costs))
    b0 = float(grid[i])
    r = minimize_scalar(cost, bounds=(b0 - RESIDUAL_BIAS_GRID_RAD_S, b0 + RESIDUAL_BIAS_GRID_RAD_S), method="bounded",
                        options={"xatol": 1e-6})
    return float(r.x) if r.fun <= costs[i] else b0


def inputs_gps_error_model(inp: EKFInputs) -> GPSErrorModel | None:
    """:func:`gps_error_model` on the kept fixes of the EKF's inputs, against their gyro dead
    reckoning from the initial heading with the residual bias removed (:func:`_kept_fixes`;
    None: too few fixes)."""
    return gps_error_model(*_kept_fixes(inp))


def _dead_reckon_events(d_m, dh_rad, h0_rad, sel):
    """Gyro dead reckoning (east, north m) over the event grid, at the events ``sel``."""
    h = h0_rad + np.cumsum(dh_rad)
    hm = h - 0.5 * dh_rad
    return np.cumsum(d_m * np.sin(hm))[sel], np.cumsum(d_m * np.cos(hm))[sel]


#: Consecutive fixes at most this far apart (s) measure the white part of the GPS error.
WHITE_PAIR_S = 1.5


def gps_white_sd(t_s, gps_e, gps_n, dr_e, dr_n) -> float:
    """Per-axis sigma (m) of the white part of a walk's GPS error, from its fix-to-fix jumps.

    Between consecutive fixes (at most :data:`WHITE_PAIR_S` apart) the correlated part of the error
    and the dead reckoning's own drift hardly change, so the fix-minus-dead-reckoning difference
    changes by the white part alone, twice over: ``sigma_w^2 = var(diff(gps - dr)) / 2``, the
    variance taken robustly (1.4826 x the median absolute deviation, per axis, averaged). NaN with
    fewer than 10 pairs.

    Parameters
    ----------
    t_s, gps_e, gps_n, dr_e, dr_n : ndarray
        Fix times (s), fixes and dead-reckoned positions there (m).
    """
    t = np.asarray(t_s, dtype=float)
    if len(t) < 11:
        return float("nan")
    ok = np.diff(t) <= WHITE_PAIR_S
    if ok.sum() < 10:
        return float("nan")
    var = []
    for g, d in ((gps_e, dr_e), (gps_n, dr_n)):
        j = np.diff(np.asarray(g, dtype=float) - np.asarray(d, dtype=float))[ok]
        var.append((1.4826 * np.median(np.abs(j - np.median(j)))) ** 2)
    return float(np.sqrt(np.mean(var) / 2.0))


#: Without enough fixes to measure it (:func:`gps_error_model`), the EKF takes the GPS error's
#: correlation time (s) as this: multipath and atmospheric errors of a pedestrian receiver change
#: over tens of seconds.
GPS_TAU_FALLBACK_S = 60.0
#: The GPS error model is measured only on a walk with at least this many fixes ...
GPS_MODEL_MIN_FIXES = 30
#: ... its correlation time searched between these bounds (s): from a few fixes to longer than
#: most walks' stretches between outages ...
GPS_TAU_BOUNDS_S = (5.0, 300.0)
#: ... and its white part's share of the reported variance between these.
GPS_WHITE_FRAC_BOUNDS = (1e-3, 0.9)


@dataclass
class GPSErrorModel:
    """A walk's GPS error model, as :func:`gps_error_model` measured it.

    Attributes
    ----------
    tau_s : float
        Correlation time (s) of the correlated part.
    white_sd_m : float
        Per-axis sigma (m) of the white part.
    sigma_m : float
        Per-axis sigma (m) of the whole error: the walk's median reported accuracy's.
    n_fixes : int
        Fixes it was measured on.
    """

    tau_s: float
    white_sd_m: float
    sigma_m: float
    n_fixes: int


def _gm_white_nll(t_s, r_e, r_n, var_m2, tau_s, white_frac):
    """Negative log-likelihood of residuals under Gauss-Markov plus white noise, for many models.

    One scalar Kalman filter per candidate ``(tau_s[i], white_frac[i])``, all run together along
    the fixes (a loop at fix rate over arrays of candidates). Both axes share the model.
    """
    sig2 = var_m2 * (1.0 - white_frac)
    w2 = var_m2 * white_frac
    rate = -1.0 / tau_s
    dts = np.r_[0.0, np.diff(t_s)]
    chunk = 512  # fixes whose decay factors are computed at once: fast, and memory O(chunk m)
    xe = np.zeros(len(tau_s))
    xn = np.zeros(len(tau_s))
    p = sig2.copy()
    total = np.zeros(len(tau_s))
    for k in range(len(t_s)):
        if k % chunk == 0:
            phis = np.exp(dts[k:k + chunk, None] * rate[None, :])
        if k:
            phi = phis[k % chunk]
            p = phi * phi * p + sig2 * (1.0 - phi * phi)
            xe *= phi
            xn *= phi
        s_ = p + w2
        ye, yn = r_e[k] - xe, r_n[k] - xn
        total += 2.0 * np.log(s_) + (ye * ye + yn * yn) / s_
        g = p / s_
        xe += g * ye
        xn += g * yn
        p = (1.0 - g) * p
    return 0.5 * total


def gps_error_model(t_s, gps_e, gps_n, dr_e, dr_n, gps_sd, floor_m: float | None = None) -> GPSErrorModel | None:
    """A walk's GPS error model (correlation time and white part), by maximum likelihood on its fixes.

    The fix-minus-dead-reckoning difference, once the dead reckoning is fitted to the fixes by one
    offset, scale and rotation (least squares: its start, step scale and initial heading, which the
    EKF learns as well; :func:`ekf_inputs` passes a dead reckoning with the gyro's residual bias,
    the EKF's fourth state, already removed by :func:`residual_gyro_bias`), is the GPS error plus
    what the dead reckoning still gets wrong. It is
    modelled as the EKF models the GPS error: a first-order Gauss-Markov part plus a white part,
    each axis alike, together as large as the walk's median reported accuracy says. The
    correlation time and the white part's share are those that make the differences most likely
    (scalar Kalman filters at fix rate give the likelihood, over a grid of candidates, then a finer
    grid around the best).

    Both are measured together because each changes what the other must explain: over one second a
    Gauss-Markov error of sigma 4 m and a 30 s correlation time already moves by 1 m, which a white
    part measured from fix-to-fix jumps alone (:func:`gps_white_sd`) counts as white.

    Parameters
    ----------
    t_s : ndarray, shape (k,)
        Fix times (s), increasing.
    gps_e, gps_n, dr_e, dr_n : ndarray, shape (k,)
        Fixes and dead-reckoned positions there (m).
    gps_sd : ndarray, shape (k,)
        Per-axis sigma (m) of each fix from its reported accuracy.
    floor_m : float, optional
        Smallest per-axis sigma (m), as in the EKF (default ``EKFNoise.gps_floor_m``).

    Returns
    -------
    GPSErrorModel or None
        None with fewer than :data:`GPS_MODEL_MIN_FIXES` fixes that have a reported accuracy.
    """
    t = np.asarray(t_s, dtype=float)
    sd = np.asarray(gps_sd, dtype=float)
    ok = np.isfinite(t) & np.isfinite(sd) & np.isfinite(gps_e) & np.isfinite(gps_n) & np.isfinite(dr_e)
    if ok.sum() < GPS_MODEL_MIN_FIXES:
        return None
    z = (np.asarray(gps_e, dtype=float) + 1j * np.asarray(gps_n, dtype=float))[ok]
    d = (np.asarray(dr_e, dtype=float) + 1j * np.asarray(dr_n, dtype=float))[ok]
    A = np.column_stack([np.ones_like(d), d])
    r = z - A @ np.linalg.lstsq(A, z, rcond=None)[0]
    sd_m = max(float(np.median(sd[ok])), EKFNoise.gps_floor_m if floor_m is None else float(floor_m))
    tt = t[ok]
    lt_lo, lt_hi = (math.log(b) for b in GPS_TAU_BOUNDS_S)
    lw_lo, lw_hi = (math.log(b) for b in GPS_WHITE_FRAC_BOUNDS)

    def best(lt, lw):
        LT, LW = (a.ravel() for a in np.meshgrid(lt, lw, indexing="ij"))
        i = int(np.argmin(_gm_white_nll(tt, r.real, r.imag, sd_m * sd_m, np.exp(LT), np.exp(LW))))
        return LT[i], LW[i]

    # coarse grid, then a grid of one coarse step either side (log tau, log white share)
    lt, lw = np.linspace(lt_lo, lt_hi, 25), np.linspace(lw_lo, lw_hi, 13)
    c_t, c_w = best(lt, lw)
    st, sw = lt[1] - lt[0], lw[1] - lw[0]
    c_t, c_w = best(np.clip(np.linspace(c_t - st, c_t + st, 9), lt_lo, lt_hi),
                    np.clip(np.linspace(c_w - sw, c_w + sw, 9), lw_lo, lw_hi))
    return GPSErrorModel(float(math.exp(c_t)), float(sd_m * math.sqrt(math.exp(c_w))), sd_m, int(ok.sum()))


def gps_tau_source(inp: EKFInputs, noise: EKFNoise | None = None) -> str:
    """Where :func:`gps_tau_used` takes the correlation time from: "given", "measured" or
    "fallback"."""
    if noise is not None and noise.gps_tau_s is not None:
        return "given"
    return "measured" if math.isfinite(inp.gps_tau_s) else "fallback"


def gps_tau_used(inp: EKFInputs, noise: EKFNoise | None = None) -> float:
    """The GPS error's correlation time (s) :func:`ekf` uses: ``noise.gps_tau_s`` if given, else the
    walk's measured ``inp.gps_tau_s``, else :data:`GPS_TAU_FALLBACK_S` (:func:`gps_tau_source`)."""
    source = gps_tau_source(inp, noise)
    return float(noise.gps_tau_s) if source == "given" else float(inp.gps_tau_s) if source == "measured" \
        else GPS_TAU_FALLBACK_S


# --------------------------------------------------------------------------------------------
# Methods on a walk
# --------------------------------------------------------------------------------------------

def gyro_heading_deg(src: WalkSources) -> np.ndarray:
    """Gyro-only heading (degrees, continuous) at gyro times, started at the initial heading."""
    return src.h0_deg + np.degrees(src.cum_h)


def pdr_track(src: WalkSources) -> Track:
    """Gyro-only dead reckoning: Chapter 4's steps and Weinberg lengths along the gyro heading."""
    from .pdr import dead_reckon_steps

    if src.steps is None or not src.steps.count:
        return Track(src.t_gyro[:1], np.zeros(1), np.zeros(1), "gyro dead reckoning",
                     (src.plane.lat0, src.plane.lon0) if src.plane else None)
    # only the steps the gyroscope saw: outside its span the heading is unknown (the EKF's track
    # ends there too)
    ts = src.steps.times_s
    inside = (ts >= src.t_gyro[0]) & (ts <= src.t_gyro[-1])
    tr = dead_reckon_steps(ts[inside], np.asarray(src.step_lengths_m)[inside], src.t_gyro,
                           wrap360(gyro_heading_deg(src)), label="gyro dead reckoning")
    return replace(tr, origin=(src.plane.lat0, src.plane.lon0) if src.plane else None)


@dataclass
class ThesisConfig:
    """Which sources the thesis' fusion uses.

    Attributes
    ----------
    speed : {"gps", "steps"}
        The program's speed mode 2 (GPS ``locationSpeed``) or its step speed (0.7 m / gap).
    heading : {"phone", "own"}
        The phone's own ``locationTrueHeading`` (the final run) or Chapter 3's thesis compass.
    magic : bool
        The program's +0.0085 rad/s on the gyro z.
    """

    speed: str = "gps"
    heading: str = "phone"
    magic: bool = True

    @property
    def label(self) -> str:
        return (f"thesis fusion ({'GPS speed' if self.speed == 'gps' else 'step speed'}, "
                f"{'phone heading' if self.heading == 'phone' else 'own compass'})")


#: The thesis' final run and its own-sensors counterpart.
THESIS_FINAL = ThesisConfig("gps", "phone", True)
THESIS_OWN = ThesisConfig("steps", "own", True)


#: Source of the thesis fusion's initial heading when the log has the phone's own.
PHONE_H0 = "phone's first true heading"


def thesis_initial_heading(src: WalkSources) -> tuple[float, str]:
    """The thesis fusion's initial heading (degrees) and its source: the phone's first true
    heading, as the program, else the walk's own (:attr:`WalkSources.h0_deg`)."""
    hd = src.walk.heading
    if hd is not None and len(hd) and np.isfinite(hd.true_deg).any():
        return float(hd.true_deg[np.flatnonzero(np.isfinite(hd.true_deg))[0]]), PHONE_H0
    return float(src.h0_deg), src.h0_source


def thesis_step_source(src: WalkSources) -> tuple[object, str]:
    """The steps behind the thesis' step speed and their detector: the thesis' roll peaks, else
    (none found, or the detector failed) Chapter 4's default detector."""
    if src.thesis_steps is not None and src.thesis_steps.count:
        return src.thesis_steps, "thesis"
    return src.steps, "default, as the thesis detector found none"


def _has_gps_speed(walk) -> bool:
    return walk.gps is not None and bool(np.isfinite(walk.gps.speed_mps).any())


def thesis_inputs(src: WalkSources, config: ThesisConfig = THESIS_FINAL, gps_keep=None) -> dict:
    """Arrays for :func:`thesis_fusion` from a walk, with the chosen sources (falling back, noted).

    Returns
    -------
    dict with t_s, gyro_heading_deg, speed_mps, compass_deg, gps_t_s, gps_east_m, gps_north_m,
    and "notes" (list of str, the fallbacks taken).
    """
    from .attitude import THESIS_GYRO_MAGIC_RAD_S, thesis_gyro_bias, thesis_yaw
    from .pdr import speed_at
    from .steps import step_speed

    walk = src.walk
    notes = []
    # The program's time column: SensorLog 2015 writes one row per accelerometer sample with the gyro
    # on the same rows, and the program used the accelerometer timestamps.
    t = walk.accel.t if walk.accel is not None and len(walk.accel) == len(walk.gyro) else walk.gyro.t
    hd = walk.heading
    h0, h0_source = thesis_initial_heading(src)
    if h0_source != PHONE_H0:
        notes.append(f"no phone heading: initial heading from {src.h0_source}")
    if src.gyro_calibration is not None and src.gyro_calibration.gyro is not None:
        bz = float(thesis_gyro_bias(src.gyro_calibration.gyro.xyz)[2])
    else:
        bz = float(src.bias_xyz[2])
        notes.append(f"no gyro calibration log: bias from {src.bias_source}")
    ty = thesis_yaw(t, np.nan_to_num(walk.gyro.z), bz, magic=THESIS_GYRO_MAGIC_RAD_S if config.magic else 0.0,
                    initial_true_heading_deg=h0)
    gps_t = src.gps_t
    keep = np.ones(len(gps_t), dtype=bool) if gps_keep is None else np.asarray(gps_keep, dtype=bool)
    speed = None
    if config.speed == "gps" and _has_gps_speed(walk):
        ok = np.isfinite(walk.gps.speed_mps) & np.isin(walk.gps.t, gps_t[keep])
        # SensorLog repeats the last fix: a withheld fix's speed is not seen, the last one is held
        speed, _ = hold(t, walk.gps.t[ok], walk.gps.speed_mps[ok])
        speed = np.nan_to_num(speed)
    if speed is None:
        if config.speed == "gps":
            notes.append("no GPS speed: step speed used")
        ts, _ = thesis_step_source(src)
        if ts is not None and ts.count:
            speed = speed_at(t, ts.times_s, step_speed(ts, THESIS_STEP_M))
        else:
            speed = np.zeros(len(t))
            notes.append("no steps: speed 0")
    comp = None
    if config.heading == "phone" and hd is not None and np.isfinite(hd.true_deg).any():
        ok = np.isfinite(hd.true_deg)
        comp, _ = hold(t, hd.t[ok], hd.true_deg[ok])
    if comp is None:
        if config.heading == "phone":
            notes.append("no phone heading: own thesis compass used")
        c = src.thesis_compass if src.thesis_compass is not None else src.compass
        if c is not None:
            comp, _ = hold(t, c.t, c.true_deg)
        else:
            comp = np.full(len(t), np.nan)
            notes.append("no compass: gyro heading only")
    return dict(t_s=t, gyro_heading_deg=ty.heading_raw_deg, speed_mps=speed, compass_deg=comp,
                gps_t_s=gps_t[keep], gps_east_m=src.gps_e[keep], gps_north_m=src.gps_n[keep], notes=notes)


def run_thesis(src: WalkSources, config: ThesisConfig = THESIS_FINAL, gps_keep=None, **kw) -> ThesisFusion:
    """:func:`thesis_fusion` on a prepared walk (keyword arguments go to :func:`thesis_fusion`)."""
    d = thesis_inputs(src, config, gps_keep)
    notes = d.pop("notes")
    r = thesis_fusion(**d, **kw)
    r.params["notes"] = notes
    r.params["config"] = config.label
    return r


def run_ekf(src: WalkSources, gps_keep=None, noise: EKFNoise | None = None, smooth: bool = False) -> EKFResult:
    """:func:`ekf` on a prepared walk (``smooth=True``: with the RTS backward pass)."""
    return ekf(ekf_inputs(src, gps_keep), noise, smooth=smooth)


# --------------------------------------------------------------------------------------------
# The entry point for the CLI and the pipeline
# --------------------------------------------------------------------------------------------

@dataclass
class TrackResult:
    """One walk's track by one method.

    Attributes
    ----------
    track : Track
        East/north (m) on the walk's local plane; ``origin`` is the plane's (lat, lon), or None
        without GPS.
    lat, lon : ndarray or None
        The track in degrees (the local plane's exact inverse), None without GPS.
    distance_m : float
        Path length (m).
    method : str
    details : dict
        Sources used, fallbacks, update counts.
    """

    track: Track
    lat: np.ndarray | None
    lon: np.ndarray | None
    distance_m: float
    method: str
    details: dict = field(default_factory=dict)


def run_track(walk, method: str = "ekf", gyro_calibration=None, compass_calibration=None,
              gps_outages=(), sources: WalkSources | None = None, smooth: bool = True) -> TrackResult:
    """A walk's track by ``method``: "pdr" (gyro dead reckoning), "thesis" (the thesis' final run:
    GPS speed, phone heading, 0.8/0.8, smoothed as its program did but without the circular wrap
    of its filter) or "ekf".

    Parameters
    ----------
    walk : Walk
    method : {"pdr", "thesis", "ekf"}
    gyro_calibration, compass_calibration : Walk, optional
        The still (set 1) and figure-eight (set 2) logs.
    gps_outages : sequence of (start_s, end_s)
        GPS fixes in these spans (s from the log's first sample) are withheld.
    sources : WalkSources, optional
        Already prepared sources (:func:`prepare`), to save recomputing them.
    smooth : bool
        "ekf": the forward filter followed by the RTS smoother (a log is processed after the walk,
        so every position may use the fixes after it); False: the forward filter alone (causal:
        what a phone would know at that moment, for outage evaluations).

    Returns
    -------
    TrackResult
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")
    src = sources or prepare(walk, gyro_calibration, compass_calibration, thesis=method == "thesis")
    keep = gps_mask(src.gps_t, gps_outages)
    origin = (src.plane.lat0, src.plane.lon0) if src.plane else None
    # the thesis' fusion takes no step length from the fitted model: that note is not about it
    notes = [n for n in src.notes if not (method == "thesis" and n.startswith(STEP_LENGTH_FIT_NOTE))]
    details = {"notes": notes, "gyro_bias_source": src.bias_source,
               "initial_heading_deg": src.h0_deg, "initial_heading_source": src.h0_source,
               "steps": int(src.steps.count) if src.steps is not None else 0, "steps_method": "default",
               "gps_fixes": int(len(src.gps_t)), "gps_withheld": int((~keep).sum()),
               "gps_outages": [list(map(float, o)) for o in gps_outages]}
    if method == "pdr":
        tr = pdr_track(src)
        if len(keep) and not keep[0] and keep.any():
            # placed on the first fix it may use, not on the plane's origin (a withheld fix)
            k = int(np.argmax(keep))
            e, n = tr.at(src.gps_t[k])
            tr = replace(tr, east_m=tr.east_m + src.gps_e[k] - e, north_m=tr.north_m + src.gps_n[k] - n)
    elif method == "thesis":
        r = run_thesis(src, THESIS_FINAL, keep)
        # the program's smoothing, without its circular wrap (which drags the start to the end)
        e, n = thesis_smoothing(r.east_m, r.north_m, r.t, src.gps_t[keep], src.gps_e[keep], src.gps_n[keep],
                                circular=False)
        tr = Track(r.t, e, n, "thesis fusion", origin)
        # What the thesis fusion used, not what the other methods would: its own steps (their
        # speed drives it only without GPS speed: the final run takes the GPS speed) and heading.
        ts, ts_method = thesis_step_source(src)
        h0, h0_source = thesis_initial_heading(src)
        speed = ("GPS speed" if THESIS_FINAL.speed == "gps" and _has_gps_speed(src.walk)
                 else f"step speed, {THESIS_STEP_M} m per step (steps: {ts_method})")
        details.update(steps=int(ts.count) if ts is not None else 0, steps_method=ts_method, speed=speed,
                       initial_heading_deg=h0, initial_heading_source=h0_source,
                       heading_updates=int(len(r.heading_updates)), position_updates=int(len(r.position_updates)),
                       thesis_notes=r.params["notes"], config=r.params["config"])
    else:
        r = run_ekf(src, keep, smooth=smooth)
        tr = r.track("EKF" if smooth else "EKF (forward)", origin)
        details["gyro_bias_source"] = f"{src.bias_source} (the EKF estimates what remains)"
        details.update(gps_used=r.gps_used, gps_rejected=r.gps_rejected, compass_used=r.compass_used,
                       compass_rejected=r.compass_rejected, smoothed=bool(smooth),
                       final_gyro_bias_rad_s=float(r.x[-1, 3]) if len(r.x) else None,
                       final_step_scale=float(r.x[-1, 4]) if len(r.x) else None,
                       gps_tau_s=r.gps_tau_s, gps_tau_source=r.gps_tau_source)
    lat = lon = None
    if src.plane is not None:
        lat, lon = src.plane.to_latlon(tr.east_m, tr.north_m)
    return TrackResult(tr, lat, lon, tr.distance_m, method, details)


# --------------------------------------------------------------------------------------------
# GPS outages: withhold the GPS, measure the error at the end against the withheld fix
# --------------------------------------------------------------------------------------------

#: Outage lengths (s) and spacing of their starts along a walk (s).
OUTAGE_DURATIONS_S = (30.0, 60.0, 120.0)
OUTAGE_SPACING_S = 10.0
#: No outage starts in the first ``OUTAGE_MARGIN_S`` of GPS (the filters are still converging).
OUTAGE_MARGIN_S = 20.0
#: The Chapter 5 target: the EKF's median error at the end of 60 s outages at most this fraction
#: of the thesis fusion's (its final run).
OUTAGE_RATIO_TARGET = 0.5
#: The synthetic walks Chapter 5 and ``benchmarks/gps_outage.py`` score outages on against the
#: truth: this many walks of :func:`walktraj.simulate.suite`, of about this much walking (s) each.
OUTAGE_SIM_WALKS = 6
OUTAGE_SIM_WALK_S = 270.0
#: Method label of the EKF scored on its position against a withheld fix (``"EKF"`` is scored on
#: the fix it predicts there: position plus its estimate of the fix's correlated error).
EKF_POSITION = "EKF, its position"


def outage_windows(gps_t, duration_s: float, spacing_s: float = OUTAGE_SPACING_S,
                   margin_s: float = OUTAGE_MARGIN_S) -> list[tuple[float, float]]:
    """Outage spans ``(a, a + duration_s]``, ``a`` every ``spacing_s`` from ``margin_s`` after the first
    fix, ending before the last fix."""
    gt = np.asarray(gps_t, dtype=float)
    if len(gt) < 2:
        return []
    starts = np.arange(gt[0] + margin_s, gt[-1] - duration_s + 1e-9, spacing_s)
    return [(float(a), float(a + duration_s)) for a in starts]


def kept_walk(walk, outages):
    """``walk`` without the GPS fixes inside ``outages`` (``(start_s, end_s]`` spans, s)."""
    if not len(outages) or walk.gps is None:
        return walk
    return replace(walk, gps=walk.gps.select(gps_mask(walk.gps.t, outages)))


def withhold_fixes(src: WalkSources, outages, step_length="auto", lengths_m=None) -> WalkSources:
    """The sources as a walk without the GPS fixes in ``outages`` would have given them.

    Of everything :func:`prepare` computes, two things are fitted on GPS: the step lengths
    (Weinberg's K, :func:`walktraj.steps.calibrate_weinberg`) and the initial heading
    (:func:`initial_heading_from_gps`). Both are computed again on the kept fixes alone, so an
    evaluation against withheld fixes does not use them twice, and a track asked to withhold
    fixes uses them for nothing. (The GPS white-noise level is measured on the kept fixes by
    :func:`ekf_inputs` given ``gps_keep``.)

    Parameters
    ----------
    src : WalkSources
    outages : sequence of (start_s, end_s)
        Fixes in ``(start_s, end_s]`` (s) are withheld.
    step_length : str or float
        The step-length choice (:func:`walktraj.steps.resolve_step_lengths`), resolved on the kept
        fixes.
    lengths_m : ndarray, optional
        Step lengths (m) already resolved on the kept fixes, used instead of ``step_length``.

    Raises
    ------
    ValueError
        ``step_length="gps"`` when the kept fixes hold no good GPS stretch.
    """
    from . import steps as st

    walk = src.walk
    if not len(outages) or walk.gps is None or src.steps is None or not src.steps.count:
        return src if lengths_m is None else replace(src, step_lengths_m=lengths_m)
    kept = kept_walk(walk, outages)
    lengths = st.resolve_step_lengths(kept, src.steps, step_length).lengths_m if lengths_m is None else lengths_m
    keep = gps_mask(src.gps_t, outages)
    hg = initial_heading_from_gps(src.t_gyro, src.cum_h, src.steps.times_s, lengths, src.gps_t[keep],
                                  src.gps_e[keep], src.gps_n[keep], src.gps_acc[keep])
    if hg is not None:
        h0, h0sd, h0src = hg[0], hg[1], "dead-reckoned track rotated onto the first good GPS fixes"
    else:
        h0, h0sd, h0src = initial_heading(kept, src.compass)
    return replace(src, step_lengths_m=lengths, h0_deg=h0, h0_sd_deg=h0sd, h0_source=h0src)


def outage_evaluation(src: WalkSources, durations=OUTAGE_DURATIONS_S, spacing_s: float = OUTAGE_SPACING_S,
                      thesis_configs=(THESIS_FINAL, THESIS_OWN), noise: EKFNoise | None = None,
                      walk_id: str = "", truth=None):
    """Error (m) at the end of simulated GPS outages for gyro dead reckoning, the thesis fusion and the EKF.

    For each outage ``(a, b]`` the GPS fixes inside it are withheld; the error is the distance between
    each method's position at the last withheld fix and that fix. The EKF is scored twice there:
    ``"EKF"`` on the fix it predicts (its position plus its estimate of the fix's correlated
    error) and :data:`EKF_POSITION` on its position, like the other methods; against ``truth``
    once, on its position. Gyro dead reckoning (no GPS at all)
    is re-anchored at the last fix before the outage, so it measures its drift over the outage. The
    thesis fusion is scored unsmoothed (its smoothing mixes in GPS, which an outage does not have).
    Each outage is a run of its own: the step lengths are fitted again without its fixes
    (:func:`withhold_fixes`), the EKF measures the GPS white noise on the kept ones and runs from
    the walk's start, causally, to the outage's end.

    Parameters
    ----------
    truth : callable, optional
        ``truth(t_s) -> (east_m, north_m)`` on the walk's plane (a synthetic walk's ground truth):
        errors are then measured against it instead of the withheld fix (which has its own error).

    Returns
    -------
    pandas.DataFrame
        Columns walk, duration_s, start_s, t_eval_s, method, error_m.
    """
    import pandas as pd

    rows = []
    gt, ge, gn = src.gps_t, src.gps_e, src.gps_n
    gt_e, gt_n = ge, gn
    for dur in durations:
        for a, b in outage_windows(gt, dur, spacing_s):
            keep = gps_mask(gt, [(a, b)])
            inside = np.flatnonzero(~keep)
            before = np.flatnonzero(gt <= a)
            if not len(inside) or not len(before):
                continue
            j, j0 = inside[-1], before[-1]
            te = float(gt[j])
            src_w = withhold_fixes(src, [(a, b)])
            dr = pdr_track(src_w)
            if truth is not None:
                ge, gn = gt_e.copy(), gt_n.copy()
                ge[[j0, j]], gn[[j0, j]] = np.asarray(truth(gt[[j0, j]]), dtype=float)
            base = dict(walk=walk_id, duration_s=float(dur), start_s=a, t_eval_s=te)
            # gyro dead reckoning, anchored at the last fix before the outage
            e1, n1 = dr.at(te)
            e0, n0 = dr.at(gt[j0])
            rows.append(base | dict(method="gyro dead reckoning",
                                    error_m=float(np.hypot(e1 - e0 + ge[j0] - ge[j], n1 - n0 + gn[j0] - gn[j]))))
            for cfg in thesis_configs:
                r = run_thesis(src, cfg, keep)
                e, n = r.track().at(te)
                rows.append(base | dict(method=cfg.label, error_m=float(np.hypot(e - ge[j], n - gn[j]))))
            # EKF: from the start, the fixes in (a, b] withheld, to the last of them
            inp = ekf_inputs(src_w, keep)
            ie = int(np.flatnonzero(np.isfinite(inp.gps_e) & (inp.t <= te + 1e-9))[-1])
            r = ekf(inp, noise, i_stop=ie + 1)
            # Against a withheld fix the EKF is scored on the fix it predicts (position plus its
            # estimate of the fix's correlated error), and also on its position, as the other
            # methods are (they have no model of the fix's error); against the truth on its position.
            x = r.x[-1]
            if truth is None:
                rows.append(base | dict(method="EKF", error_m=float(np.hypot(x[0] + x[5] - ge[j], x[1] + x[6] - gn[j]))))
                rows.append(base | dict(method=EKF_POSITION, error_m=float(np.hypot(x[0] - ge[j], x[1] - gn[j]))))
            else:
                rows.append(base | dict(method="EKF", error_m=float(np.hypot(x[0] - ge[j], x[1] - gn[j]))))
    return pd.DataFrame(rows, columns=["walk", "duration_s", "start_s", "t_eval_s", "method", "error_m"])


def outage_table(df):
    """Median (and 90th percentile) end-of-outage error per method and outage length (m)."""
    import pandas as pd

    if df.empty:
        return pd.DataFrame()
    g = df.groupby(["method", "duration_s"])["error_m"]
    out = pd.DataFrame({"median_m": g.median(), "p90_m": g.quantile(0.9), "n": g.size()}).reset_index()
    med = out.pivot(index="method", columns="duration_s", values="median_m")
    med.columns = [f"median {c:.0f} s (m)" for c in med.columns]
    p90 = out.pivot(index="method", columns="duration_s", values="p90_m")
    p90.columns = [f"p90 {c:.0f} s (m)" for c in p90.columns]
    n = out.pivot(index="method", columns="duration_s", values="n")
    n.columns = [f"n {c:.0f} s" for c in n.columns]
    return pd.concat([med, p90, n], axis=1)


#: The alpha grid of the sweep.
ALPHA_GRID = tuple(np.round(np.arange(0.1, 1.0001, 0.1), 2))


def alpha_sweep(src: WalkSources, config: ThesisConfig = THESIS_FINAL, alphas=ALPHA_GRID,
                duration_s: float = 60.0, spacing_s: float = OUTAGE_SPACING_S):
    """The thesis fusion's end-of-outage error over a grid of ``alpha_theta`` x ``alpha_p``.

    Criterion: the median, over all ``duration_s`` outages along the walk, of the distance between
    the (unsmoothed) fused position at the last withheld fix and that fix.

    Returns
    -------
    pandas.DataFrame
        Median error (m), index ``alpha_theta``, columns ``alpha_p``.
    """
    import pandas as pd

    gt, ge, gn = src.gps_t, src.gps_e, src.gps_n
    alphas = [float(a) for a in alphas]
    errs = {(at, ap): [] for at in alphas for ap in alphas}
    for a, b in outage_windows(gt, duration_s, spacing_s):
        keep = gps_mask(gt, [(a, b)])
        inside = np.flatnonzero(~keep)
        if not len(inside):
            continue
        j = inside[-1]
        d = thesis_inputs(src, config, keep)
        t = d["t_s"]
        g = unwrap_deg(d["gyro_heading_deg"])
        pidx, pe, pn = _thesis_gps_updates(t, d["gps_t_s"], d["gps_east_m"], d["gps_north_m"],
                                           THESIS_POSITION_EVERY, MAX_FIX_AGE_S)
        # the fused position at the fix time, by linear interpolation between the two samples around it
        k = int(np.clip(np.searchsorted(t, gt[j]) - 1, 0, len(t) - 2))
        w = (gt[j] - t[k]) / (t[k + 1] - t[k])
        last = np.searchsorted(pidx, [k, k + 1], side="right") - 1   # last update at or before k, k+1
        for at in alphas:
            h, _ = thesis_heading(g, d["compass_deg"], at)
            de, dn = _thesis_dead_reckoning(t, h, d["speed_mps"])
            for ap in alphas:
                ee, en = _thesis_corrections(pidx, pe, pn, de, dn, ap)
                ce = [ee[i] if i >= 0 else 0.0 for i in last]
                cn = [en[i] if i >= 0 else 0.0 for i in last]
                e = (1 - w) * (de[k] + ce[0]) + w * (de[k + 1] + ce[1])
                n = (1 - w) * (dn[k] + cn[0]) + w * (dn[k + 1] + cn[1])
                errs[(at, ap)].append(float(np.hypot(e - ge[j], n - gn[j])))
    tab = pd.DataFrame([[np.median(errs[(at, ap)]) if errs[(at, ap)] else np.nan for ap in alphas] for at in alphas],
                       index=pd.Index(alphas, name="alpha_theta"), columns=pd.Index(alphas, name="alpha_p"))
    return tab
