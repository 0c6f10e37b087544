"""Attitude (thesis 4.1.2 and 4.2): tilt from the accelerometer, gyro bias, yaw by integration."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from walktraj._rows import dot_rows, finite_rows
from walktraj.angles import angdiff, interp_angle, wrap360
from walktraj.walk import G0


def thesis_tilt(acc_ios_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (degrees) from the accelerometer, eq. 4.1.2.1 set 1, as the thesis computed them.

    Parameters
    ----------
    acc_ios_g : ndarray, shape (n, 3)
        Acceleration in the iOS convention, units of g (``Accelerometer.ios_g()``), which the
        thesis' formulas were written for.

    Returns
    -------
    roll_deg, pitch_deg : ndarray, shape (n,)
        ``roll = atan2(ay, sqrt(ax^2 + az^2))``, ``pitch = atan2(ax, sqrt(ay^2 + az^2))``.
    """
    ax, ay, az = np.asarray(acc_ios_g, dtype=float).T
    roll = np.degrees(np.arctan2(ay, np.hypot(ax, az)))
    pitch = np.degrees(np.arctan2(ax, np.hypot(ay, az)))
    return roll, pitch


def thesis_tilt_set2(acc_ios_g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (degrees) by eq. 4.1.2.1 set 2, literally: ``atan(ay / az)``, ``atan(ax / az)``.

    Parameters
    ----------
    acc_ios_g : ndarray, shape (n, 3)
        Acceleration in the iOS convention, units of g.

    Returns
    -------
    roll_deg, pitch_deg : ndarray, shape (n,)
        In (-90, 90). On an iOS phone lying face up ``az`` is -1 g, so these have the opposite sign
        of set 1; they also ignore the other axis' tilt, so they part from set 1 as it grows.
    """
    ax, ay, az = np.asarray(acc_ios_g, dtype=float).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.degrees(np.arctan(ay / az)), np.degrees(np.arctan(ax / az))


def coremotion_tilt(acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (degrees) from specific force, in Apple CoreMotion's definitions.

    CoreMotion composes the attitude as yaw about the vertical, then pitch about the device x axis,
    then roll about the device y axis (``R = Rz(yaw) Rx(pitch) Ry(roll)``, device to earth, z up).
    The specific force of a still phone is then ``g (-sin r cos p, sin p, cos p cos r)``, so
    ``pitch = atan2(ay, hypot(ax, az))`` (top edge up is positive) and ``roll = atan2(-ax, az)``
    (right edge down is positive, range +-180).

    Relation to the thesis' angles (:func:`thesis_tilt`, iOS g-units ``-acc / g``): the thesis'
    "roll" is exactly minus this pitch; the thesis' "pitch" equals this roll only while the pitch is 0.

    Parameters
    ----------
    acc : ndarray, shape (n, 3)
        Specific force in the walk's convention (m/s^2, +9.81 on z face up); any unit works.

    Returns
    -------
    roll_deg, pitch_deg : ndarray, shape (n,)
    """
    ax, ay, az = np.asarray(acc, dtype=float).T
    return np.degrees(np.arctan2(-ax, az)), np.degrees(np.arctan2(ay, np.hypot(ax, az)))


# --------------------------------------------------------------------------------------------
# Gyro bias
# --------------------------------------------------------------------------------------------

def thesis_gyro_bias(gyro_xyz: np.ndarray, window: float = 10.0) -> np.ndarray:
    """Gyro bias (rad/s) by the thesis program's rule, per axis.

    Per axis: the reading closest to zero, then the mean of all readings within ``window`` of it.
    With the program's window of 10 rad/s this is in practice the plain mean of the still log (set 1).

    Parameters
    ----------
    gyro_xyz : ndarray, shape (n, 3)
        Angular rate (rad/s) of a still phone.
    window : float
        Half-width (rad/s) of the band around the reading closest to zero.

    Returns
    -------
    ndarray, shape (3,)
        Bias per axis (rad/s).
    """
    g = np.asarray(gyro_xyz, dtype=float)
    g = g[np.all(np.isfinite(g), axis=1)]
    if len(g) == 0:
        raise ValueError("thesis_gyro_bias: no finite gyro samples")
    ref = g[np.argmin(np.abs(g), axis=0), np.arange(g.shape[1])]
    near = np.abs(g - ref) <= window
    return np.sum(np.where(near, g, 0.0), axis=0) / np.sum(near, axis=0)


@dataclass
class StillnessBias:
    """Gyro bias estimated from the still periods found inside a log.

    Attributes
    ----------
    bias_rad_s : ndarray, shape (3,)
        Mean gyro reading over the still samples (rad/s); NaN when none was found.
    std_rad_s : ndarray, shape (3,)
        Spread of those readings (rad/s), NaN when none.
    intervals : list of (start_s, end_s)
        The still intervals (s, walk time).
    n_samples : int
        Gyro samples averaged.
    window_s, accel_std_max, gyro_std_max, min_still_s : float
        The detector's settings (s, m/s^2, rad/s, s).
    min_accel_std, min_gyro_std : float
        Smallest moving-window spread seen in the log (m/s^2, rad/s): how close it came to still.
    min_accel_std_t_s : float
        Time (s) of the accelerometer's smallest spread.
    """

    bias_rad_s: np.ndarray
    std_rad_s: np.ndarray
    intervals: list
    n_samples: int
    window_s: float
    accel_std_max: float
    gyro_std_max: float
    min_still_s: float
    min_accel_std: float
    min_gyro_std: float
    min_accel_std_t_s: float = float("nan")

    @property
    def found(self) -> bool:
        return self.n_samples > 0

    @property
    def still_s(self) -> float:
        """Total still time (s)."""
        return float(sum(b - a for a, b in self.intervals))


def _moving_std(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving standard deviation over ``n`` samples along axis 0, max over columns; NaN
    where the window runs past either end."""
    from scipy.ndimage import uniform_filter1d

    x = np.asarray(x, dtype=float)
    mean = x.mean(axis=0)
    x = x - (mean if np.isfinite(mean).all() else np.nanmean(x, axis=0))  # nanmean only when needed: 10x slower
    m = uniform_filter1d(x, n, axis=0, mode="nearest")
    v = uniform_filter1d(x * x, n, axis=0, mode="nearest") - m * m
    if v.ndim == 2:  # the largest axis: max before the square root (monotone), column by column (fast)
        v = np.maximum.reduce([v[:, j] for j in range(v.shape[1])]) if v.shape[1] else v[:, 0]
    s = np.sqrt(np.clip(v, 0.0, None))
    # Edge windows are padded with repeated samples, which fakes stillness: leave them undecided.
    h = n // 2
    s[:h] = np.nan
    s[len(s) - (n - 1 - h):] = np.nan
    return s


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, end) of the True runs of ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def gyro_bias_from_stillness(walk, window_s: float = 1.0, accel_std_max: float = 0.1,
                             gyro_std_max: float = 0.02, min_still_s: float = 2.0) -> StillnessBias:
    """Gyro bias (rad/s) from the still periods inside the log itself, no calibration log needed.

    A gyro sample counts as still when, over a centred window of ``window_s``, every accelerometer
    axis varies by less than ``accel_std_max`` and every gyro axis by less than ``gyro_std_max``
    (standard deviations), and the still run lasts at least ``min_still_s``. The accelerometer's
    moving spread is computed at its own times and interpolated to the gyro times. The bias is the
    mean gyro reading over all still samples.

    Defaults: the thesis' set 1 log (phone on a table) shows about 0.015 m/s^2 and 0.0024 rad/s;
    the thresholds allow a hand at rest several times that, while walking shows > 1 m/s^2.

    Parameters
    ----------
    walk : Walk
        Needs ``accel`` (m/s^2) and ``gyro`` (rad/s).
    window_s : float
        Window of the moving spread (s).
    accel_std_max : float
        Largest accelerometer spread for stillness (m/s^2).
    gyro_std_max : float
        Largest gyro spread for stillness (rad/s).
    min_still_s : float
        Shortest still run kept (s).

    Returns
    -------
    StillnessBias
    """
    if walk.gyro is None:
        raise ValueError(f"{walk.source}: the log has no gyroscope stream")
    ta, tg = walk.accel.t, walk.gyro.t
    na = max(3, int(round(window_s * walk.accel.rate_hz)))
    ng = max(3, int(round(window_s * walk.gyro.rate_hz)))
    sa = _moving_std(walk.accel.xyz, na)
    sg = _moving_std(walk.gyro.xyz, ng)
    sa_g = np.interp(tg, ta, np.nan_to_num(sa, nan=np.inf), left=np.inf, right=np.inf)
    still = (sa_g < accel_std_max) & (sg < gyro_std_max) & finite_rows(walk.gyro.xyz)
    keep = np.zeros_like(still)
    intervals = []
    for i, j in _runs(still):
        if tg[j - 1] - tg[i] >= min_still_s:
            keep[i:j] = True
            intervals.append((float(tg[i]), float(tg[j - 1])))
    n = int(keep.sum())
    g = walk.gyro.xyz[keep]
    bias = g.mean(axis=0) if n else np.full(3, np.nan)
    std = g.std(axis=0) if n else np.full(3, np.nan)
    # the quietest moment, for the report (NaN when the log is shorter than one window)
    quiet = np.isfinite(sa).any() and np.isfinite(sg).any()
    return StillnessBias(bias, std, intervals, n, window_s, accel_std_max, gyro_std_max, min_still_s,
                         float(np.nanmin(sa)) if quiet else float("nan"), float(np.nanmin(sg)) if quiet else float("nan"),
                         float(ta[np.nanargmin(sa)]) if quiet else float("nan"))


# --------------------------------------------------------------------------------------------
# Yaw by integration
# --------------------------------------------------------------------------------------------

def _check_rate(t, gz):
    t = np.asarray(t, dtype=float)
    gz = np.asarray(gz, dtype=float)
    if t.shape != gz.shape or t.ndim != 1:
        raise ValueError(f"t and gz must be 1-d and the same length, got {t.shape} and {gz.shape}")
    bad = ~np.isfinite(gz) | ~np.isfinite(t)
    if bad.any():
        raise ValueError(f"integrate_yaw: {int(bad.sum())} non-finite time/rate samples "
                         f"(first at index {int(np.flatnonzero(bad)[0])}); fill or cut them first")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("integrate_yaw: times must be strictly increasing")
    return t, gz


def integrate_yaw(t: np.ndarray, gz: np.ndarray, bias_z: float = 0.0, initial_deg: float = 0.0,
                  wrap: bool = True) -> np.ndarray:
    """Yaw (degrees, counter-clockwise positive) by integrating the z rate with the real time steps.

    Trapezoid rule on each real interval: ``yaw_k = yaw_(k-1) + (w_(k-1) + w_k) / 2 * (t_k - t_(k-1))``
    with ``w = gz - bias_z``; ``yaw_0 = initial_deg``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s), strictly increasing (need not be evenly spaced).
    gz : ndarray, shape (n,)
        Angular rate about the device z axis (rad/s), right-handed.
    bias_z : float
        Bias subtracted from ``gz`` (rad/s).
    initial_deg : float
        Yaw at ``t[0]`` (degrees).
    wrap : bool
        Wrap the result to [0, 360) (``walktraj.angles.wrap360``); False keeps it continuous.

    Returns
    -------
    ndarray, shape (n,)
        Yaw (degrees).
    """
    from scipy.integrate import cumulative_trapezoid

    t, gz = _check_rate(t, gz)
    yaw = initial_deg + np.degrees(cumulative_trapezoid(gz - bias_z, t, initial=0.0))
    return wrap360(yaw) if wrap else yaw


def gyro_heading(t: np.ndarray, gz: np.ndarray, bias_z: float = 0.0,
                 initial_heading_deg: float = 0.0) -> np.ndarray:
    """Compass-style heading (degrees clockwise from north, [0, 360)) from the gyro z rate.

    A positive z rate turns a face-up phone counter-clockwise seen from above, which *decreases* a
    compass heading: ``heading = initial - integral(gz - bias_z) dt`` (trapezoid rule, real time
    steps, see :func:`integrate_yaw`). Valid while the phone is held roughly level, face up.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    gz : ndarray, shape (n,)
        Angular rate about device z (rad/s).
    bias_z : float
        Bias (rad/s).
    initial_heading_deg : float
        Heading at ``t[0]`` (degrees clockwise from north), e.g. the phone's first true heading.

    Returns
    -------
    ndarray, shape (n,)
    """
    return wrap360(initial_heading_deg - integrate_yaw(t, gz, bias_z, 0.0, wrap=False))


#: The thesis program's hand-tuned correction added to the gyro z rate (rad/s), derived nowhere
#: (THESIS_METHOD.md); chapter 2 measures what it stands in for.
THESIS_GYRO_MAGIC_RAD_S = 0.0085


@dataclass
class ThesisYaw:
    """The thesis program's yaw and heading.

    Attributes
    ----------
    yaw_deg : ndarray, shape (n,)
        ``cumsum((gz - bias + magic) dt)`` in degrees, wrapped to [0, 360).
    heading_raw_deg : ndarray, shape (n,)
        ``360 - yaw + initial``, as the program hands it to the fusion: not wrapped, so it lies in
        (initial, 360 + initial].
    heading_deg : ndarray, shape (n,)
        The same wrapped to [0, 360).
    dt_s : float
        The constant time step the program assumed (the first interval, s).
    """

    yaw_deg: np.ndarray
    heading_raw_deg: np.ndarray
    heading_deg: np.ndarray
    dt_s: float


def thesis_yaw(t: np.ndarray, gz: np.ndarray, bias_z: float, magic: float = THESIS_GYRO_MAGIC_RAD_S,
               initial_true_heading_deg: float = 0.0) -> ThesisYaw:
    """Yaw and heading exactly as the thesis program computed them.

    ``dt = t[1] - t[0]`` (assumed constant), ``yaw = wrap360(degrees(cumsum((gz - bias_z + magic) dt)))``,
    then ``heading = 360 - yaw + initial_true_heading_deg``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        The program's time column (s): in SensorLog 2015 logs the accelerometer timestamps, which
        share rows with the gyro samples (pass ``walk.accel.t`` for the thesis walk: its first
        interval is 0.0582 s, the gyro's own first interval 0.066 s, 14 % longer). A warning is
        issued when the first interval is more than 5 % off the mean interval.
    gz : ndarray, shape (n,)
        Angular rate about device z (rad/s).
    bias_z : float
        Bias subtracted (rad/s), the program's set 1 estimate.
    magic : float
        The program's hand-tuned correction added to z (rad/s); 0 to leave it out.
    initial_true_heading_deg : float
        The phone's first ``locationTrueHeading`` (degrees).

    Returns
    -------
    ThesisYaw
    """
    t = np.asarray(t, dtype=float)
    gz = np.asarray(gz, dtype=float)
    dt = float(t[1] - t[0])
    mean_dt = float(t[-1] - t[0]) / (len(t) - 1)
    if abs(dt / mean_dt - 1.0) > 0.05:
        # The 2015 gyro timestamps jitter (0.033/0.066 s); the program's clock was the accelerometer's.
        warnings.warn(f"thesis_yaw: the first interval ({dt:.4f} s) is {100 * (dt / mean_dt - 1):+.0f}% off the "
                      f"mean interval ({mean_dt:.4f} s), so the integrated angle scales by that much; the "
                      "program's time column was the accelerometer's (pass walk.accel.t for SensorLog 2015 logs)",
                      stacklevel=2)
    yaw = wrap360(np.degrees(np.cumsum((gz - bias_z + magic) * dt)))
    raw = 360.0 - yaw + initial_true_heading_deg
    return ThesisYaw(yaw, raw, wrap360(raw), dt)


def heading_drift_rate(t: np.ndarray, heading_deg: np.ndarray, t_ref: np.ndarray,
                       ref_heading_deg: np.ndarray) -> float:
    """Drift rate (degrees/s) of a heading against a reference heading: slope of their difference.

    The difference ``heading - reference`` is taken at ``t`` (reference interpolated across the
    0/360 seam), unwrapped, and fitted with a straight line (least squares).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times of ``heading_deg`` (s).
    heading_deg : ndarray, shape (n,)
        Heading to test (degrees).
    t_ref, ref_heading_deg : ndarray
        Reference heading (degrees) at its own times (s), e.g. the phone's true heading.

    Returns
    -------
    float
        Slope (degrees/s); the matching z-rate bias error is ``-radians(slope)`` rad/s for a compass
        heading.
    """
    ref = interp_angle(t, t_ref, ref_heading_deg)
    d = np.degrees(np.unwrap(np.radians(angdiff(heading_deg, ref))))
    ok = np.isfinite(d)
    return float(np.polyfit(t[ok], d[ok], 1)[0])


# --------------------------------------------------------------------------------------------
# Attitude from gyro + accelerometer
# --------------------------------------------------------------------------------------------

@dataclass
class AttitudeEstimate:
    """An attitude time series, in CoreMotion's angle definitions (see :func:`coremotion_tilt`).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times (s).
    roll_deg : ndarray, shape (n,)
        Rotation about the device y axis (degrees, right edge down positive, +-180).
    pitch_deg : ndarray, shape (n,)
        Rotation about the device x axis (degrees, top edge up positive, +-90).
    yaw_deg : ndarray, shape (n,)
        Rotation about the vertical (degrees, counter-clockwise seen from above positive, +-180);
        relative to an arbitrary start when no magnetometer was used.
    source : str
        What produced it.
    """

    t: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray
    source: str = ""

    @property
    def heading_deg(self) -> np.ndarray:
        """Compass-style heading (degrees clockwise, [0, 360)): ``wrap360(-yaw)``."""
        return wrap360(-self.yaw_deg)


def euler_zxy_from_matrix(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (degrees) of device-to-earth rotation matrices ``R = Rz(yaw) Rx(pitch) Ry(roll)``.

    Parameters
    ----------
    R : ndarray, shape (n, 3, 3)
        Rotation matrices, earth frame z up.
    """
    R = np.asarray(R, dtype=float)
    pitch = np.degrees(np.arcsin(np.clip(R[:, 2, 1], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(-R[:, 2, 0], R[:, 2, 2]))
    yaw = np.degrees(np.arctan2(-R[:, 0, 1], R[:, 1, 1]))
    return roll, pitch, yaw


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), shape (n, 4), to rotation matrices (n, 3, 3)."""
    w, x, y, z = np.asarray(q, dtype=float).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


#: Default weight of the accelerometer correction in :func:`ahrs` (imufusion's gain).
AHRS_GAIN = 0.5
#: Default acceleration rejection of :func:`ahrs` (degrees; 0: off).
AHRS_REJECTION_DEG = 0.0


def ahrs(walk, gain: float = AHRS_GAIN, bias_rad_s=None, acceleration_rejection_deg: float = AHRS_REJECTION_DEG,
         rejection_timeout_s: float = 5.0) -> AttitudeEstimate:
    """Attitude from gyro + accelerometer with the Madgwick-Fusion AHRS (``imufusion``), no magnetometer.

    The gyro is interpolated (linearly, per axis) to the accelerometer times, explicitly, since the
    two streams have their own timestamps; each update uses the real interval to the previous
    accelerometer sample. Acceleration rejection is off by default: walking in the hand keeps the
    accelerometer's direction more than 10 degrees off gravity much of the time, and with rejection
    on, the filter coasts on the (biased) gyro: on the thesis walk its tilt then strays further
    from the accelerometer's slow gravity direction. That reference favours no rejection by
    construction; against a phone's own attitude (the Sensor Logger walk) rejection is closer.
    The default is a choice, not a result: chapter 2 measures its cost on each walk.

    The update is a Python loop over samples calling imufusion's C code (a recursive filter numpy
    cannot express), one update per accelerometer sample (17 Hz for the 2015 logs, 100 Hz for the
    modern ones): about 3 µs per sample in all, measured at 24-28 ms for 7.5-11.6 thousand samples
    (chapter 2 prints the time per walk).

    Parameters
    ----------
    walk : Walk
        Needs ``accel`` (m/s^2, specific force) and ``gyro`` (rad/s).
    gain : float
        Fusion's gain (weight of the accelerometer correction).
    bias_rad_s : array_like, shape (3,), optional
        Gyro bias subtracted first (rad/s).
    acceleration_rejection_deg : float
        Threshold (degrees) above which an accelerometer sample is not trusted; 0 turns it off.
    rejection_timeout_s : float
        Longest time (s) the accelerometer may be ignored before the filter re-initialises on it.

    Returns
    -------
    AttitudeEstimate
        On the accelerometer times, CoreMotion's angle definitions, yaw relative to the start.
    """
    import imufusion

    if walk.gyro is None:
        raise ValueError(f"{walk.source}: the log has no gyroscope stream")
    t = walk.accel.t
    gyro = walk.gyro.xyz - (np.zeros(3) if bias_rad_s is None else np.asarray(bias_rad_s, dtype=float))
    g_at_a = np.column_stack([np.interp(t, walk.gyro.t, gyro[:, i]) for i in range(3)])
    g_deg = np.ascontiguousarray(np.degrees(g_at_a))
    a_g = np.ascontiguousarray(walk.accel.xyz / G0)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    fs = float(walk.accel.rate_hz)
    settings = imufusion.AhrsSettings(sample_rate=fs, convention=imufusion.CONVENTION_ENU, gain=gain,
                                      gyroscope_range=2000.0,
                                      acceleration_rejection=acceleration_rejection_deg,
                                      magnetic_rejection=0.0,
                                      rejection_timeout=int(round(rejection_timeout_s * fs)))
    f = imufusion.Ahrs()
    f.set_settings(settings)
    q = np.empty((len(t), 4))
    ok = np.all(np.isfinite(g_deg), axis=1) & np.all(np.isfinite(a_g), axis=1)
    for k in range(len(t)):
        if ok[k]:
            f.set_sample_period(float(dt[k]))
            f.update_no_magnetometer(g_deg[k], a_g[k])
        q[k] = f.get_quaternion()
    roll, pitch, yaw = euler_zxy_from_matrix(_quat_to_matrix(q))
    return AttitudeEstimate(t, roll, pitch, yaw,
                            source=f"imufusion {getattr(imufusion, '__version__', '1.3')} AHRS, gain {gain}, "
                                   "gyro interpolated to accel times, no magnetometer")


def accel_attitude(walk, lowpass_hz: float | None = None) -> AttitudeEstimate:
    """Roll and pitch from the accelerometer alone (CoreMotion definitions), yaw NaN.

    Parameters
    ----------
    walk : Walk
        Needs ``accel`` (m/s^2, specific force).
    lowpass_hz : float, optional
        When given, the specific force is first low-passed at zero phase at this cut-off (Hz,
        :func:`walktraj.filters.zero_phase_lowpass`, samples taken as evenly spaced at the median
        rate): the slow direction of gravity, with the steps' accelerations removed.
    """
    xyz = np.asarray(walk.accel.xyz, dtype=float)
    source = "accelerometer only (gravity direction)"
    if lowpass_hz is not None:
        from walktraj.filters import zero_phase_lowpass

        ok = finite_rows(xyz)
        xyz = xyz.copy()
        xyz[ok] = zero_phase_lowpass(xyz[ok], float(walk.accel.rate_hz), lowpass_hz)
        xyz[~ok] = np.nan
        source = f"accelerometer low-passed at {lowpass_hz:g} Hz (slow gravity direction)"
    roll, pitch = coremotion_tilt(xyz)
    return AttitudeEstimate(walk.accel.t, roll, pitch, np.full(len(roll), np.nan), source=source)


def phone_attitude(walk) -> AttitudeEstimate | None:
    """The phone's own attitude in degrees, when the log has it in CoreMotion's definitions.

    CoreMotion's ``roll``/``pitch``/``yaw`` (SensorLog ``motionRoll/Pitch/Yaw``, Sensor Logger's
    iOS Orientation.csv) already follow the definitions of :class:`AttitudeEstimate`. Returns None
    when there is no attitude stream or its convention is not CoreMotion's (e.g. Android's).
    """
    a = walk.attitude
    if a is None:
        return None
    ios = walk.meta.platform == "ios" or "coremotion" in a.source.lower()
    if not ios:
        return None
    return AttitudeEstimate(a.t, np.degrees(a.roll), np.degrees(a.pitch), np.degrees(a.yaw),
                            source=f"phone's own attitude: {a.source}")


def sensorlogger_attitude_check(path) -> dict:
    """Is a Sensor Logger (iOS) export's own attitude self-consistent, and does it follow its gyro?

    Three "up" directions of the phone, in the device frame, from one export: from
    Orientation.csv's roll and pitch (:func:`up_vector`), from its quaternion (the device-to-world
    rotation applied backwards to the world's up), and from Gravity.csv (minus the gravity vector:
    iOS reads gravity as -z face up). Then the body rotation rate implied by successive
    quaternions, against Gyroscope.csv at the same instants. All CSVs share the ``time`` clock (ns).

    Parameters
    ----------
    path : path-like
        The Sensor Logger zip.

    Returns
    -------
    dict
        ``euler_vs_quaternion_deg``, ``quaternion_vs_gravity_deg``, ``euler_vs_gravity_deg``: the
        largest angle (degrees) between each pair of up directions; ``rate_diff_median_rad_s``: median
        length of (quaternion rate - gyro), rad/s; ``gyro_median_rad_s``: median length of the gyro
        rate, rad/s, for scale; ``rate_corr_min``: the smallest per-axis correlation of the two
        rates; ``n``: the orientation samples used.
    """
    import io
    import zipfile

    import pandas as pd
    from scipy.spatial.transform import Rotation

    def table(z, name):
        n = next(n for n in z.namelist() if n.endswith("/" + name) or n == name)
        return pd.read_csv(io.BytesIO(z.read(n)))

    with zipfile.ZipFile(str(path)) as z:
        o, g, w = table(z, "Orientation.csv"), table(z, "Gravity.csv"), table(z, "Gyroscope.csv")
    # UNIX ns (~1.7e18) are not exact as float64: subtract the first time as integers first.
    t0 = int(o["time"].iloc[0])
    t_o, t_g, t_w = ((d["time"].to_numpy(np.int64) - t0) / 1e9 for d in (o, g, w))
    ok = np.isfinite(o[["qx", "qy", "qz", "qw", "roll", "pitch"]].to_numpy(float)).all(axis=1)
    o, t_o = o[ok], t_o[ok]
    rot = Rotation.from_quat(o[["qx", "qy", "qz", "qw"]].to_numpy(float))  # scipy order: x, y, z, w
    up_q = rot.inv().apply([0.0, 0.0, 1.0])
    up_e = up_vector(np.degrees(o["roll"].to_numpy(float)), np.degrees(o["pitch"].to_numpy(float)))
    gv = g[["x", "y", "z"]].to_numpy(float)
    up_g = -np.column_stack([np.interp(t_o, t_g, gv[:, k]) for k in range(3)])

    def largest_angle(a, b):
        c = dot_rows(a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        return float(np.nanmax(np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))))

    # Rotation between successive samples, in the body frame, over its interval: the body rate.
    dt = np.diff(t_o)
    step = dt > 0  # a repeated timestamp has no interval to divide by
    rate = (rot[:-1].inv() * rot[1:]).as_rotvec()[step] / dt[step, None]
    t_mid = (0.5 * (t_o[:-1] + t_o[1:]))[step]
    wv = w[["x", "y", "z"]].to_numpy(float)
    gyro = np.column_stack([np.interp(t_mid, t_w, wv[:, k]) for k in range(3)])
    return {"n": int(len(t_o)),
            "euler_vs_quaternion_deg": largest_angle(up_e, up_q),
            "quaternion_vs_gravity_deg": largest_angle(up_q, up_g),
            "euler_vs_gravity_deg": largest_angle(up_e, up_g),
            "rate_diff_median_rad_s": float(np.median(np.linalg.norm(rate - gyro, axis=1))),
            "gyro_median_rad_s": float(np.median(np.linalg.norm(gyro, axis=1))),
            "rate_corr_min": float(min(np.corrcoef(rate[:, k], gyro[:, k])[0, 1] for k in range(3)))}


def up_vector(roll_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """Unit "up" direction in the device frame (what a still accelerometer reads, / g) from CoreMotion
    roll and pitch (degrees): ``(-sin r cos p, sin p, cos p cos r)``, shape (n, 3)."""
    r, p = np.radians(roll_deg), np.radians(pitch_deg)
    return np.column_stack([-np.sin(r) * np.cos(p), np.sin(p), np.cos(p) * np.cos(r)])


def compare_tilt(est: AttitudeEstimate, ref: AttitudeEstimate) -> dict:
    """How far apart two tilt estimates are (degrees), at ``est.t`` (the reference interpolated).

    Returns RMS and median absolute differences of roll and pitch (``est - ref``, across the +-180
    seam), and of the angle between the two "up" directions (:func:`up_vector`; also its 95th
    percentile, ``tilt_angle_p95_deg``): the last is free
    of the Euler angles' singularity (roll is undefined at pitch +-90, e.g. a phone upright in a
    pocket), so it is the like-with-like figure.
    """
    out = {}
    inside = (est.t >= ref.t[0]) & (est.t <= ref.t[-1])
    rr = interp_angle(est.t, ref.t, ref.roll_deg)
    rp = interp_angle(est.t, ref.t, ref.pitch_deg)
    u1, u2 = up_vector(est.roll_deg, est.pitch_deg), up_vector(rr, rp)
    ang = np.degrees(np.arccos(np.clip(dot_rows(u1, u2), -1.0, 1.0)))
    ang = ang[inside & np.isfinite(ang)]
    out["tilt_angle_rms_deg"] = float(np.sqrt(np.mean(ang ** 2))) if len(ang) else float("nan")
    out["tilt_angle_median_deg"] = float(np.median(ang)) if len(ang) else float("nan")
    out["tilt_angle_p95_deg"] = float(np.percentile(ang, 95)) if len(ang) else float("nan")
    for name in ("roll", "pitch"):
        r = interp_angle(est.t, ref.t, getattr(ref, f"{name}_deg"))
        d = angdiff(getattr(est, f"{name}_deg"), r)
        d = d[np.isfinite(d) & inside]
        out[f"{name}_rms_deg"] = float(np.sqrt(np.mean(d ** 2))) if len(d) else float("nan")
        out[f"{name}_median_abs_deg"] = float(np.median(np.abs(d))) if len(d) else float("nan")
    return out


# --------------------------------------------------------------------------------------------
# Is a heading drift bias or geometry?
# --------------------------------------------------------------------------------------------

def integration_drifts(walk, bias_xyz, t_ref: np.ndarray, ref_heading_deg: np.ndarray) -> dict[str, float]:
    """Drift rate (degrees/s) against a reference heading of three ways to integrate the gyro.

    * ``"z rate only (thesis)"``: ``-gz`` integrated, as the thesis' program did; right for a
      level phone only;
    * ``"rate about the vertical"``: ``-w . up`` with ``up`` from the low-passed accelerometer;
    * ``"AHRS yaw (full attitude)"``: the heading of the phone's top from :func:`ahrs` (the
      quaternion integrated, accelerometer-corrected tilt, no magnetometer).

    A constant gyro bias left in the rates drifts all three alike. Geometry does not: a tilted phone
    makes the z rate miss part of every turn, and a hand swaying in roll and pitch at step
    frequency with a phase between them (a coning motion) makes the rate about the vertical
    rectify into a drift that no heading of the phone has; the full attitude has neither.

    Parameters
    ----------
    walk : Walk
        ``gyro`` (rad/s) and ``accel`` (m/s^2).
    bias_xyz : array_like, shape (3,)
        Gyro bias (rad/s) removed first.
    t_ref, ref_heading_deg : ndarray
        Reference heading (degrees clockwise, e.g. the phone's own or the simulator's truth) at its
        times (s).

    Returns
    -------
    dict of str to float
        Drift (degrees/s) of each, from :func:`heading_drift_rate`.
    """
    from .fusion import cumulative_heading, vertical_rate

    b = np.asarray(bias_xyz, dtype=float)
    tg = walk.gyro.t
    tv, rate_v = vertical_rate(walk, b)
    out = {"z rate only (thesis)": heading_drift_rate(tg, gyro_heading(tg, np.nan_to_num(walk.gyro.xyz[:, 2]), b[2]),
                                                      t_ref, ref_heading_deg),
           "rate about the vertical": heading_drift_rate(tv, np.degrees(cumulative_heading(tv, rate_v)),
                                                         t_ref, ref_heading_deg)}
    est = ahrs(walk, bias_rad_s=b)
    out["AHRS yaw (full attitude)"] = heading_drift_rate(est.t, est.heading_deg, t_ref, ref_heading_deg)
    return out
