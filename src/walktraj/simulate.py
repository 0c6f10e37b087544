"""Synthetic walks with exact ground truth, written as real SensorLog files.

A walk is built from a route (straight stretches, turns, standing pauses), walked step by step
with a cadence and a step length that vary, by a phone held level-ish in the hand with its top
pointing forward. Everything a real phone would measure is computed from that motion and then
spoiled the way a real phone spoils it:

* accelerometer: specific force in the device frame + constant bias + white noise;
* gyroscope: body angular rate + bias + bias random walk (drift) + white noise;
* magnetometer: the World Magnetic Model field at the walk's place and date (pygeomag), turned into
  the device frame, distorted by soft iron (a symmetric matrix) and hard iron (an offset), + noise;
* GPS: about 1 Hz, error a first-order Gauss-Markov process of a few metres per axis with a
  matching reported horizontal accuracy, randomly dropped fixes and configured outages;
* the phone's own compass heading (true and magnetic) with noise, and (v5) the pedometer fed
  with the true step count, CoreMotion attitude and the other v5 columns.

The motion is analytic where it can be (per-step speed profile, vertical bounce and lateral
sway at step frequency, hand wobble at stride frequency, constant yaw rate during a turn) and
evaluated at any timestamps, so each sensor is sampled at its own timestamps. The only numerical
integration is the horizontal position, a cumulative sum of exact along-path increments on a
fine grid. Everything is vectorised and deterministic from ``SimConfig.seed``.

Frames: world east/north/up (ENU); device x right, y top, z out of the screen (see
:mod:`walktraj.walk`). Attitude ``R`` maps device to world, ``R = Rz(-yaw) Rx(pitch) Ry(roll)``
(CoreMotion's Z-X-Y order), yaw = heading of the phone's top, clockwise from true north.

Main entry points: :class:`SimConfig`, :func:`simulate_walk`, :func:`write_sensorlog`,
:func:`write_calibration_logs`, :func:`suite`, :func:`truth_of`.
"""
from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, replace
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from .geo import LocalPlane
from .walk import (G0, GPS, Accelerometer, Attitude, Gyroscope, Magnetometer, Metadata, Pedometer,
                   PhoneHeading, Walk)

#: Route used when a config gives none: straight stretches, turns of several sizes both ways,
#: a U-turn and standing pauses. ("walk", metres), ("turn", degrees clockwise), ("pause", seconds).
DEFAULT_ROUTE = (
    ("walk", 40.0), ("turn", 90.0), ("walk", 30.0), ("turn", -45.0), ("walk", 25.0),
    ("pause", 6.0), ("walk", 20.0), ("turn", 180.0), ("walk", 30.0), ("turn", -120.0),
    ("walk", 25.0), ("turn", 30.0), ("walk", 20.0), ("pause", 4.0), ("turn", -90.0), ("walk", 30.0),
)


#: After an outage the receiver re-acquires: its error (and the accuracy it reports) starts this
#: many times larger than usual ...
REACQUIRE_FACTOR = 2.5
#: ... and settles back with this time constant (s).
REACQUIRE_TAU_S = 10.0


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines a synthetic walk. All angles in degrees, lengths in metres.

    Attributes
    ----------
    name : str
        Short id, used in file names.
    lat, lon, alt_m : float
        Start point (WGS84 degrees, metres above the ellipsoid).
    start_utc : datetime
        UTC time of the first accelerometer sample (also selects the WMM model).
    utc_offset_h : float or None
        Local time zone of ``loggingTime``; None = ``round(lon / 15)`` hours.
    rate_hz : float
        IMU sample rate (SensorLog rates 17.2, 50, 100 Hz).
    seed : int
        Every random draw derives from it.
    route : tuple of (kind, value)
        ("walk", metres), ("turn", degrees, + = clockwise), ("pause", seconds), in order.
    start_heading_deg : float
        Direction of travel at the start, clockwise from true north.
    lead_in_s, lead_out_s : float
        Standing still before the first and after the last step.
    cadence_hz, step_length_m : float
        Mean step frequency and step length.
    cadence_var, step_length_var : float
        Relative amplitude of their slow variation (a sinusoid over ~40 steps) plus per-step jitter
        of a third of that.
    speed_swing : float
        Forward speed within a step swings by this fraction of its mean (0 <= . < 1).
    bounce_ms2, sway_ms2 : float
        Vertical acceleration amplitude at step frequency for a step of mean length (it scales
        with (length / mean)^4, Weinberg's relation), lateral at stride frequency (m/s^2).
    heel_strike_ms2, heel_strike_s : float
        The jolt of each heel strike: a vertical pulse ``H (1 - tau / tau0) exp(-tau / tau0)``
        (zero mean, so it moves the phone by a fraction of a millimetre) with broadband content up
        to ~1 / (2 pi tau0) Hz, the part of real walking that a filter defined in samples lets
        through at high rates.
    pitch_deg, roll_deg, hand_yaw_deg : float
        Mean hand-held attitude: top tilted up by pitch, rolled by roll, top pointing hand_yaw off
        the direction of travel.
    wobble_deg : float
        Hand wobble amplitude (pitch/roll/yaw) at stride and step frequency; 0 = rigid hand.
    accel_noise_ms2, accel_bias_ms2 : float
        White-noise standard deviation per axis, and standard deviation of the constant bias.
    hand_jitter_ms2 : float
        RMS per axis of the hand's vibration while walking (noise low-passed at 15 Hz, or just
        below Nyquist): real motion too small to move the phone by more than a millimetre, so it
        is added to the accelerometer reading, not to the kinematics (0 in ``acc_clean``).
    gyro_noise_rads, gyro_bias_rads, gyro_drift_rads_sqrt_s : float
        White noise, initial bias, bias random-walk intensity (rad/s/sqrt(s)).
    hard_iron_ut, soft_iron : float
        Size of the hard-iron offset (µT, norm) and of the soft-iron matrix's deviation from I.
    mag_noise_ut : float
        Magnetometer white noise (µT).
    clheading_calibrated : bool
        True (as real iOS logs show): CLHeading's x/y/z (``locationHeadingX/Y/Z``) and CoreMotion's
        ``motionMagneticField`` are the platform-calibrated field (true field + a residual offset
        of ~1.5 µT + noise); in the real v5 log the two agree to the last digit, and the 2015
        thesis log's magnitude matches the WMM. False: write the raw distorted field there too.
        The v5 ``magnetometerX/Y/Z`` columns are always raw (hard and soft iron).
    heading_noise_deg, heading_rate_hz : float
        Noise of the phone's own compass heading and its update rate.
    gps_sigma_m, gps_tau_s : float
        Per-axis standard deviation and correlation time of the Gauss-Markov GPS error.
    gps_drop_prob : float
        Probability that a 1 Hz fix is missing.
    gps_outages : tuple of (start_s, duration_s)
        Intervals with no fixes at all. After each, the error and the reported accuracy start
        ``gps_reacquire_factor`` times larger and settle with a 10 s time constant
        (re-acquisition, :data:`REACQUIRE_TAU_S`).
    gps_reacquire_factor : float
        See ``gps_outages``; 1: no re-acquisition transient.
    noise_free : bool
        Switch every sensor error off (truth-consistency checks).
    """

    name: str = "sim"
    lat: float = -33.8889
    lon: float = 151.1933
    alt_m: float = 30.0
    start_utc: datetime = datetime(2015, 5, 21, 3, 11, 3, tzinfo=timezone.utc)
    utc_offset_h: float | None = None
    rate_hz: float = 50.0
    seed: int = 0
    route: tuple = DEFAULT_ROUTE
    start_heading_deg: float = 30.0
    lead_in_s: float = 5.0
    lead_out_s: float = 3.0
    cadence_hz: float = 1.85
    step_length_m: float = 0.72
    cadence_var: float = 0.08
    step_length_var: float = 0.10
    speed_swing: float = 0.10
    bounce_ms2: float = 3.0
    heel_strike_ms2: float = 4.0
    heel_strike_s: float = 0.02
    sway_ms2: float = 0.6
    pitch_deg: float = 10.0
    roll_deg: float = 2.0
    hand_yaw_deg: float = 3.0
    wobble_deg: float = 2.5
    accel_noise_ms2: float = 0.02
    hand_jitter_ms2: float = 0.4
    accel_bias_ms2: float = 0.05
    gyro_noise_rads: float = 0.005
    gyro_bias_rads: float = 0.01
    gyro_drift_rads_sqrt_s: float = 1e-4
    hard_iron_ut: float = 40.0
    soft_iron: float = 0.05
    mag_noise_ut: float = 0.4
    clheading_calibrated: bool = True
    heading_noise_deg: float = 2.0
    heading_rate_hz: float = 25.0
    gps_sigma_m: float = 3.0
    gps_tau_s: float = 30.0
    gps_drop_prob: float = 0.03
    gps_outages: tuple = ((100.0, 30.0),)
    gps_reacquire_factor: float = REACQUIRE_FACTOR
    noise_free: bool = False

    @property
    def utc_offset(self) -> float:
        """Local time zone (hours) of the log's wall clock."""
        return float(self.utc_offset_h if self.utc_offset_h is not None else round(self.lon / 15.0))

    def with_(self, **kw) -> "SimConfig":
        """A copy with some fields changed."""
        return replace(self, **kw)


@dataclass
class Truth:
    """Exact ground truth of a synthetic walk.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Accelerometer sample times (s), where the track and headings are given.
    step_times : ndarray, shape (k,)
        Heel-strike time of each step (s); the vertical acceleration of a step peaks about a
        quarter step after it.
    step_lengths_m : ndarray, shape (k,)
    step_count : int
    distance_m : float
        Sum of the step lengths = length of the track.
    east_m, north_m : ndarray, shape (n,)
        Track on the local plane at the start point (m).
    lat, lon : ndarray, shape (n,)
        The same track in WGS84 degrees.
    walk_heading_deg : ndarray, shape (n,)
        Direction of travel, clockwise from true north (wrapped to [0, 360)).
    phone_heading_deg, phone_magnetic_heading_deg : ndarray, shape (n,)
        Heading of the phone's top projected on the horizontal, from true and magnetic north.
    pitch_deg, roll_deg : ndarray, shape (n,)
        Attitude (CoreMotion Z-X-Y convention).
    walking : ndarray of bool, shape (n,)
        True while stepping, False while standing.
    declination_deg, field_ned_ut, field_total_ut : float, ndarray (3,), float
        WMM declination and field (north, east, down) at the start point and date.
    hard_iron_ut : ndarray (3,)
    soft_iron : ndarray (3, 3)
        Distortion: raw = soft_iron @ field_device + hard_iron.
    platform_residual_ut : ndarray (3,)
        Offset left in the platform-calibrated field (CLHeading, motionMagneticField), µT.
    gyro_bias_rads : ndarray, shape (n, 3)
        Gyro bias at each gyro sample.
    accel_bias_ms2 : ndarray (3,)
    start_utc : datetime
    gps_outages : list of (start_s, end_s)
    """

    t: np.ndarray
    step_times: np.ndarray
    step_lengths_m: np.ndarray
    step_count: int
    distance_m: float
    east_m: np.ndarray
    north_m: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    walk_heading_deg: np.ndarray
    phone_heading_deg: np.ndarray
    phone_magnetic_heading_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    walking: np.ndarray
    declination_deg: float
    field_ned_ut: np.ndarray
    field_total_ut: float
    hard_iron_ut: np.ndarray
    soft_iron: np.ndarray
    platform_residual_ut: np.ndarray
    gyro_bias_rads: np.ndarray
    accel_bias_ms2: np.ndarray
    start_utc: datetime
    gps_outages: list

    def track(self):
        """The truth track as a :class:`walktraj.track.Track`."""
        from .track import Track

        return Track(self.t, self.east_m, self.north_m, label="truth",
                     origin=(float(self.lat[0]), float(self.lon[0])))


@dataclass
class SimWalk:
    """A synthetic log: sensor arrays in the :mod:`walktraj.walk` conventions plus its truth.

    Attributes
    ----------
    config : SimConfig
    kind : str
        "walk", "gyro_calibration" or "compass_calibration".
    t_acc, acc : ndarray (n,), (n, 3)
        Accelerometer times (s from the first sample) and specific force (m/s^2, device frame).
    t_gyro, gyro : ndarray (n,), (n, 3)
        Gyro times (s) and angular rate (rad/s).
    t_mag, mag_raw, mag_cal : ndarray (n,), (n, 3), (n, 3)
        Magnetometer times (s), raw field with hard/soft iron (µT), and the platform-calibrated
        field (true field + residual offset + the same noise).
    t_head, head_xyz, head_true_deg, head_mag_deg, head_acc_deg : ndarray
        The phone's heading updates: time, CLHeading's field at the update (µT; calibrated or raw,
        see ``SimConfig.clheading_calibrated``), true and magnetic heading (degrees), stated
        accuracy (degrees).
    acc_clean, gyro_clean, mag_clean : ndarray (n, 3)
        The same without any sensor error (mag_clean: undistorted, noise-free field).
    R, omega_true : ndarray (n, 3, 3), (n, 3)
        Attitude (device to ENU) and true body rate at accelerometer times.
    attitude_rpy : ndarray (n, 3)
        CoreMotion roll, pitch, yaw (rad; yaw from an arbitrary reference, wrapped) at accel times.
    user_acc_world : ndarray (n, 3)
        Acceleration of the phone (m/s^2, ENU), without gravity, at accel times.
    gps : dict of ndarray
        Fixes: t, lat, lon, alt_m, speed_mps, course_deg, h_acc_m, v_acc_m.
    pedometer : dict of ndarray
        Updates: t (end date, s), steps, distance_m, cadence_sps, pace_spm.
    boot_unix : float
        UNIX time of the phone's boot (the ``_sinceReboot`` clock's zero).
    t0_unix : float
        UNIX time of t = 0.
    truth : Truth
    """

    config: SimConfig
    kind: str
    t_acc: np.ndarray
    acc: np.ndarray
    t_gyro: np.ndarray
    gyro: np.ndarray
    t_mag: np.ndarray
    mag_raw: np.ndarray
    mag_cal: np.ndarray
    t_head: np.ndarray
    head_xyz: np.ndarray
    head_true_deg: np.ndarray
    head_mag_deg: np.ndarray
    head_acc_deg: np.ndarray
    acc_clean: np.ndarray
    gyro_clean: np.ndarray
    mag_clean: np.ndarray
    R: np.ndarray
    omega_true: np.ndarray
    attitude_rpy: np.ndarray
    user_acc_world: np.ndarray
    gps: dict
    pedometer: dict
    boot_unix: float
    t0_unix: float
    truth: Truth

    @property
    def duration_s(self) -> float:
        return float(self.t_acc[-1] - self.t_acc[0])

    def walk(self) -> Walk:
        """The same data as a :class:`walktraj.walk.Walk`, without the round trip through CSV.

        Like :func:`walktraj.load` of the v5-style file (raw magnetometer at the IMU rate, one clock;
        the loaded file's clock is joined through ``loggingTime`` and so differs by a few ms). A
        2015-style file has no raw magnetometer: loading it gives CLHeading's field at the heading
        updates instead.
        """
        g = self.gps
        meta = Metadata(format="simulated", app="walktraj.simulate", device="simulated phone",
                        platform="ios", start_utc=datetime.fromtimestamp(self.t0_unix, tz=timezone.utc),
                        t0_unix=self.t0_unix, clock="simulated: one clock",
                        extra={"config": self.config.name, "kind": self.kind})
        kw = {}
        if len(g["t"]):
            kw["gps"] = GPS(g["t"].copy(), g["lat"].copy(), g["lon"].copy(), g["alt_m"].copy(),
                            np.where(g["speed_mps"] < 0, np.nan, g["speed_mps"]),
                            np.where(g["course_deg"] < 0, np.nan, g["course_deg"]),
                            g["h_acc_m"].copy(), g["v_acc_m"].copy())
        p = self.pedometer
        if len(p["t"]):
            kw["pedometer"] = Pedometer(p["t"].copy(), p["steps"].astype(float), p["distance_m"].copy())
        rpy = self.attitude_rpy
        return Walk(
            source=f"<simulated {self.config.name} {self.kind}>", meta=meta,
            accel=Accelerometer(self.t_acc.copy(), self.acc.copy(), source="simulated specific force"),
            gyro=Gyroscope(self.t_gyro.copy(), self.gyro.copy(), source="simulated gyro"),
            mag=Magnetometer(self.t_mag.copy(), self.mag_raw.copy(), source="simulated raw magnetometer",
                             calibrated=False),
            heading=PhoneHeading(self.t_head.copy(), self.head_true_deg.copy(), self.head_mag_deg.copy(),
                                 self.head_acc_deg.copy()),
            attitude=Attitude(self.t_acc.copy(), rpy[:, 0].copy(), rpy[:, 1].copy(), rpy[:, 2].copy(),
                              source="simulated CoreMotion attitude (XArbitraryCorrectedZVertical)"),
            **kw)


# ------------------------------------------------------------------------------- geometry

def _rot(a, b, c):
    """``Rz(a) Rx(b) Ry(c)`` for arrays of angles (rad), shape (n, 3, 3), device to world."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    R = np.empty(np.shape(a) + (3, 3))
    R[..., 0, 0] = ca * cc - sa * sb * sc
    R[..., 0, 1] = -sa * cb
    R[..., 0, 2] = ca * sc + sa * sb * cc
    R[..., 1, 0] = sa * cc + ca * sb * sc
    R[..., 1, 1] = ca * cb
    R[..., 1, 2] = sa * sc - ca * sb * cc
    R[..., 2, 0] = -cb * sc
    R[..., 2, 1] = sb
    R[..., 2, 2] = cb * cc
    return R


def _body_rate(a, b, c, da, db, dc):
    """Body angular rate (rad/s) of ``Rz(a) Rx(b) Ry(c)`` from the angle rates, shape (n, 3)."""
    return np.column_stack([db * np.cos(c) - da * np.sin(c) * np.cos(b),
                            dc + da * np.sin(b),
                            db * np.sin(c) + da * np.cos(c) * np.cos(b)])


def _to_device(R, v_world):
    """``R^T v`` per sample: world vectors (n, 3) or (3,) into the device frame."""
    return np.einsum("nji,nj->ni", R, np.broadcast_to(v_world, (R.shape[0], 3)))


def _quaternion(R):
    """Unit quaternions (x, y, z, w) of rotation matrices (n, 3, 3), w >= 0 (vectorised)."""
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    # Four candidate forms; pick per row the one with the largest (best-conditioned) divisor.
    cand = np.stack([1 + tr, 1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2],
                     1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2], 1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2]], 1)
    k = np.argmax(cand, axis=1)
    s = 2.0 * np.sqrt(np.maximum(cand[np.arange(len(k)), k], 1e-300))
    q = np.empty((len(k), 4))
    w = k == 0
    q[w] = np.column_stack([(R[w, 2, 1] - R[w, 1, 2]) / s[w], (R[w, 0, 2] - R[w, 2, 0]) / s[w],
                            (R[w, 1, 0] - R[w, 0, 1]) / s[w], s[w] / 4])
    w = k == 1
    q[w] = np.column_stack([s[w] / 4, (R[w, 0, 1] + R[w, 1, 0]) / s[w], (R[w, 0, 2] + R[w, 2, 0]) / s[w],
                            (R[w, 2, 1] - R[w, 1, 2]) / s[w]])
    w = k == 2
    q[w] = np.column_stack([(R[w, 0, 1] + R[w, 1, 0]) / s[w], s[w] / 4, (R[w, 1, 2] + R[w, 2, 1]) / s[w],
                            (R[w, 0, 2] - R[w, 2, 0]) / s[w]])
    w = k == 3
    q[w] = np.column_stack([(R[w, 0, 2] + R[w, 2, 0]) / s[w], (R[w, 1, 2] + R[w, 2, 1]) / s[w], s[w] / 4,
                            (R[w, 1, 0] - R[w, 0, 1]) / s[w]])
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return q


def wmm_field(lat: float, lon: float, alt_m: float, when: datetime):
    """World Magnetic Model field at a place and date.

    Uses pygeomag's coefficient file for the date's five-year epoch (WMM2010, 2015v2, 2020, 2025).

    Returns
    -------
    ned_ut : ndarray (3,)
        Field north, east, down (µT).
    declination_deg : float
        Clockwise from true north.
    model : str
    """
    from pygeomag import GeoMag, decimal_year_from_date

    gm = GeoMag(base_year=when.year)
    r = gm.calculate(glat=lat, glon=lon, alt=alt_m / 1000.0, time=decimal_year_from_date(when))
    return np.array([r.x, r.y, r.z]) / 1000.0, float(r.d), gm.model  # pygeomag gives nT


# ------------------------------------------------------------------------------- the walk

@dataclass
class _Plan:
    """The walk at step level: pieces of time, each one step or one standing interval."""

    start: np.ndarray  # (m,) start time of each piece (s)
    dur: np.ndarray  # (m,) duration (s)
    length: np.ndarray  # (m,) metres walked (0 when standing)
    turn_psi0: np.ndarray  # (m,) direction of travel at the start of the piece's turn (rad, clockwise)
    turn_angle: np.ndarray  # (m,) total angle of the turn the piece belongs to (0: straight)
    turn_start: np.ndarray  # (m,) start time of that turn (s)
    turn_dur: np.ndarray  # (m,) duration of that turn (s)
    walking: np.ndarray  # (m,) bool
    s0: np.ndarray  # (m,) path length at the piece's start (m)
    phase0: np.ndarray  # (m,) steps completed before the piece
    end: float  # end of the last piece (s)


def _plan(cfg: SimConfig, rng: np.random.Generator) -> _Plan:
    """Expand the route into steps and pauses (a loop over route entries, not samples)."""
    kinds, values, group = [], [], []  # per piece: ("step", dpsi) or ("pause", seconds); turn number
    for g, (kind, value) in enumerate(cfg.route, start=1):
        if kind == "walk":
            n = max(1, int(round(value / cfg.step_length_m)))
            kinds += ["step"] * n
            values += [0.0] * n
            group += [0] * n
        elif kind == "turn":
            # Turned while walking, at most 45 degrees per step (a U-turn takes four steps).
            n = max(2, int(np.ceil(abs(value) / 45.0)))
            kinds += ["step"] * n
            values += [np.radians(value) / n] * n
            group += [g] * n
        elif kind == "pause":
            kinds.append("pause")
            values.append(float(value))
            group.append(0)
        else:
            raise ValueError(f"route entry {kind!r}: expected 'walk', 'turn' or 'pause'")
    kinds = ["pause"] + kinds + ["pause"]
    values = [cfg.lead_in_s] + values + [cfg.lead_out_s]
    group = np.array([0] + group + [0])
    kinds = np.array(kinds)
    values = np.array(values, dtype=float)
    walking = kinds == "step"
    n_steps = int(walking.sum())
    # Slowly varying cadence and step length (one sinusoid over ~40 and ~55 steps) + jitter.
    i = np.arange(n_steps)
    ph = rng.uniform(0, 2 * np.pi, 2)
    jit = rng.standard_normal((2, n_steps)) / 3.0
    cad = cfg.cadence_hz * (1 + cfg.cadence_var * (np.sin(2 * np.pi * i / 40 + ph[0]) + jit[0]))
    step = cfg.step_length_m * (1 + cfg.step_length_var * (np.sin(2 * np.pi * i / 55 + ph[1]) + jit[1]))
    # The first and last steps of a bout are shorter (starting from and coming to a stand).
    prev_walk = np.concatenate([[False], walking[:-1]])
    next_walk = np.concatenate([walking[1:], [False]])
    first = (walking & ~prev_walk)[walking]
    last = (walking & ~next_walk)[walking]
    step = step * np.where(first, 0.6, 1.0) * np.where(last, 0.7, 1.0)
    turning = values[walking] != 0
    step = step * np.where(turning, 0.85, 1.0)  # shorter steps in a turn
    dur = np.where(walking, 0.0, values)
    dur[walking] = 1.0 / cad
    length = np.zeros(len(kinds))
    length[walking] = step
    dpsi = np.where(walking, values, 0.0)
    psi0 = np.radians(cfg.start_heading_deg) + np.concatenate([[0.0], np.cumsum(dpsi)[:-1]])
    start = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
    s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    phase0 = np.concatenate([[0.0], np.cumsum(walking)[:-1]]).astype(float)
    # A turn is one smooth heading profile over its steps (yaw rate rises from and returns to 0);
    # each piece carries its turn's start heading, angle, start time and duration.
    m = len(kinds)
    t_psi0, t_ang, t_start, t_dur = psi0.copy(), np.zeros(m), start.copy(), np.ones(m)
    for gid in np.unique(group[group > 0]):  # one iteration per turn, not per sample
        k = np.flatnonzero(group == gid)
        t_psi0[k], t_ang[k] = psi0[k[0]], dpsi[k].sum()
        t_start[k], t_dur[k] = start[k[0]], dur[k].sum()
    return _Plan(start, dur, length, t_psi0, t_ang, t_start, t_dur, walking, s0, phase0,
                 float(start[-1] + dur[-1]))


class _WalkMotion:
    """The walk's motion, evaluated at any times (vectorised)."""

    def __init__(self, cfg: SimConfig, plan: _Plan, rng: np.random.Generator):
        self.cfg, self.p = cfg, plan
        # Hand: wobble phases and slow drifts (periods 23-61 s) of the held attitude.
        self.wob_ph = rng.uniform(0, 2 * np.pi, 6)
        self.slow_ph = rng.uniform(0, 2 * np.pi, 3)
        # Position on a fine grid (>= 200 Hz): exact along-path increments times the direction
        # at the midpoint, so the track's length is the sum of step lengths.
        n = int(np.ceil(plan.end * 200.0)) + 2
        tf = np.linspace(0.0, plan.end, n)
        s, psi = self._path(tf)
        psi_mid = self._path(0.5 * (tf[1:] + tf[:-1]))[1]
        ds = np.diff(s)
        self.tf = tf
        self.ef = np.concatenate([[0.0], np.cumsum(ds * np.sin(psi_mid))])
        self.nf = np.concatenate([[0.0], np.cumsum(ds * np.cos(psi_mid))])

    def _piece(self, t):
        p = self.p
        j = np.clip(np.searchsorted(p.start, t, side="right") - 1, 0, len(p.start) - 1)
        phi = np.clip((t - p.start[j]) / p.dur[j], 0.0, 1.0)
        return j, phi

    def _path(self, t):
        """Path length s (m) and direction of travel psi (rad)."""
        p, c = self.p, self.cfg.speed_swing
        j, phi = self._piece(t)
        s = p.s0[j] + p.length[j] * (phi - c / (2 * np.pi) * np.sin(2 * np.pi * phi))
        return s, self._heading(t, j)[0]

    def _heading(self, t, j):
        """Direction of travel (rad) and its rate (rad/s): a raised-cosine rate profile per turn."""
        p = self.p
        u = np.clip((t - p.turn_start[j]) / p.turn_dur[j], 0.0, 1.0)
        psi = p.turn_psi0[j] + p.turn_angle[j] * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
        dpsi = p.turn_angle[j] * (1 - np.cos(2 * np.pi * u)) / p.turn_dur[j]
        return psi, dpsi

    def __call__(self, t):
        cfg, p = self.cfg, self.p
        t = np.asarray(t, dtype=float)
        j, phi = self._piece(t)
        T, L, wk = p.dur[j], p.length[j], p.walking[j]
        c = cfg.speed_swing
        psi, dpsi = self._heading(t, j)
        v = L / T * (1 - c * np.cos(2 * np.pi * phi))
        dv = L / T * c * 2 * np.pi / T * np.sin(2 * np.pi * phi)
        # Step phase (steps walked, continuous) and its rate.
        Phi = p.phase0[j] + np.where(wk, phi, 0.0)
        dPhi = np.where(wk, 1.0 / T, 0.0)
        # Acceleration in ENU: along-path, centripetal, lateral sway (stride), vertical bounce (step).
        fwd = np.column_stack([np.sin(psi), np.cos(psi)])
        left = np.column_stack([-np.cos(psi), np.sin(psi)])
        sway = cfg.sway_ms2 * np.sin(np.pi * Phi) * wk
        # Longer steps bounce harder: amplitude ~ (L / L_mean)^4, Weinberg's relation
        # L = K (a_max - a_min)^(1/4) turned around (clipped so short first steps still register).
        amp = cfg.bounce_ms2 * np.clip((L / cfg.step_length_m) ** 4, 0.35, 3.0)
        bounce = amp * (np.sin(2 * np.pi * Phi) + 0.3 * np.sin(4 * np.pi * Phi)) * wk
        tau = phi * T / cfg.heel_strike_s  # time since this step's heel strike, in pulse widths
        bounce = bounce + cfg.heel_strike_ms2 * (1 - tau) * np.exp(-tau) * wk
        a_h = dv[:, None] * fwd - (v * dpsi)[:, None] * left + sway[:, None] * left
        acc = np.column_stack([a_h, bounce])
        # Attitude: hand pose + slow drift + wobble at stride (pi*Phi) and step (2*pi*Phi) frequency.
        W, ph, sp = np.radians(cfg.wobble_deg), self.wob_ph, self.slow_ph
        om = 2 * np.pi / np.array([37.0, 23.0, 61.0])
        slow = np.radians(3.0) * np.sin(om[:, None] * t[None, :] + sp[:, None])
        dslow = np.radians(3.0) * om[:, None] * np.cos(om[:, None] * t[None, :] + sp[:, None])
        if cfg.wobble_deg == 0:
            slow = dslow = np.zeros((3, len(t)))

        def wob(k, w1, w2):
            x = W * (w1 * np.sin(np.pi * Phi + ph[k]) + w2 * np.sin(2 * np.pi * Phi + ph[k + 3]))
            dx = W * (w1 * np.pi * np.cos(np.pi * Phi + ph[k]) + w2 * 2 * np.pi * np.cos(2 * np.pi * Phi + ph[k + 3]))
            return x, dx * dPhi

        wy, dwy = wob(0, 1.0, 0.3)
        wp, dwp = wob(1, 0.4, 1.0)
        wr, dwr = wob(2, 1.0, 0.4)
        yaw = psi + np.radians(cfg.hand_yaw_deg) + wy + slow[0]
        dyaw = dpsi + dwy + dslow[0]
        pitch = np.radians(cfg.pitch_deg) + wp + slow[1]
        dpitch = dwp + dslow[1]
        roll = np.radians(cfg.roll_deg) + wr + slow[2]
        droll = dwr + dslow[2]
        east = np.interp(t, self.tf, self.ef)
        north = np.interp(t, self.tf, self.nf)
        return dict(east=east, north=north, psi=psi, v=v, acc=acc, walking=wk.astype(bool),
                    yaw=yaw, pitch=pitch, roll=roll, dyaw=dyaw, dpitch=dpitch, droll=droll)


class _StillMotion:
    """Phone lying still on a table, face up (gyro calibration)."""

    def __init__(self, cfg, rng):
        self.yaw = np.radians(cfg.start_heading_deg + rng.uniform(-20, 20))
        self.tilt = np.radians(rng.uniform(-0.5, 0.5, 2))

    def __call__(self, t):
        n = len(t)
        z = np.zeros(n)
        return dict(east=z, north=z.copy(), psi=np.full(n, self.yaw), v=z.copy(), acc=np.zeros((n, 3)),
                    walking=np.zeros(n, bool), yaw=np.full(n, self.yaw), pitch=np.full(n, self.tilt[0]),
                    roll=np.full(n, self.tilt[1]), dyaw=z.copy(), dpitch=z.copy(), droll=z.copy())


class _Figure8Motion:
    """Figure-eight waving that sweeps the phone through all 3-D orientations (compass calibration).

    Yaw, pitch and roll are sinusoids with incommensurate periods, so over ~30 s the device axes
    point in every direction; the hand moves on a 25 x 15 cm figure eight.
    """

    def __init__(self, cfg, rng):
        self.ph = rng.uniform(0, 2 * np.pi, 4)
        self.yaw0 = np.radians(cfg.start_heading_deg)

    def __call__(self, t):
        ph = self.ph
        A = np.radians([170.0, 80.0, 175.0])
        w = 2 * np.pi / np.array([11.3, 5.9, 4.1])
        ang = A[:, None] * np.sin(w[:, None] * t[None, :] + ph[:3, None])
        dang = (A * w)[:, None] * np.cos(w[:, None] * t[None, :] + ph[:3, None])
        wh = 2 * np.pi / 1.7
        e, n = 0.25 * np.sin(wh * t + ph[3]), 0.15 * np.sin(2 * wh * t + 2 * ph[3])
        acc = np.column_stack([-0.25 * wh**2 * np.sin(wh * t + ph[3]),
                               -0.15 * 4 * wh**2 * np.sin(2 * wh * t + 2 * ph[3]), np.zeros(len(t))])
        yaw = self.yaw0 + ang[0]
        return dict(east=e, north=n, psi=yaw, v=np.zeros(len(t)), acc=acc, walking=np.zeros(len(t), bool),
                    yaw=yaw, pitch=ang[1], roll=ang[2], dyaw=dang[0], dpitch=dang[1], droll=dang[2])


@dataclass
class _Phone:
    """One phone's sensor errors (shared by a walk and its calibration logs)."""

    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    hard_iron: np.ndarray
    soft_iron: np.ndarray
    boot_age_s: float
    yaw_ref: float  # CoreMotion's arbitrary yaw reference (rad)
    residual_ut: np.ndarray  # what the platform's own calibration leaves of the hard iron (µT)


def _phone(cfg: SimConfig) -> _Phone:
    rng = np.random.default_rng([cfg.seed, 1])
    ab = rng.standard_normal(3) * cfg.accel_bias_ms2
    gb = rng.standard_normal(3) * cfg.gyro_bias_rads
    hi = rng.standard_normal(3)
    hi = hi / np.linalg.norm(hi) * cfg.hard_iron_ut
    a = rng.standard_normal((3, 3)) * cfg.soft_iron
    si = np.eye(3) + 0.5 * (a + a.T)  # symmetric, near identity
    boot = float(rng.uniform(2000.0, 200000.0))
    yaw_ref = float(rng.uniform(-np.pi, np.pi))
    res = rng.standard_normal(3)
    res = res / np.linalg.norm(res) * 1.5
    if cfg.noise_free:
        ab, gb, hi, si, res = np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3)
    return _Phone(ab, gb, hi, si, boot, yaw_ref, res)


def _wrap360(deg):
    return np.mod(deg, 360.0)


def _sample(cfg: SimConfig, motion, duration: float, kind: str, t0_utc: datetime, stream: int) -> SimWalk:
    """Sample a motion with every sensor and its errors."""
    rng = np.random.default_rng([cfg.seed, stream])
    phone = _phone(cfg)
    nf = cfg.noise_free
    dt = 1.0 / cfg.rate_hz
    n = int(np.floor(duration * cfg.rate_hz)) + 1
    # IMU clocks: regular with a little jitter (well below one sample), gyro and magnetometer read
    # slightly before the accelerometer as in SensorLog's rows.
    jit = rng.uniform(-0.02, 0.02, n) * dt
    jit[0] = 0.0
    t_acc = np.arange(n) * dt + jit
    t_gyro = t_acc - dt * rng.uniform(0.1, 0.3, n)
    t_mag = t_acc - dt * rng.uniform(0.3, 0.5, n)
    t_gyro[0] = t_acc[0] - 0.2 * dt
    t_mag[0] = t_acc[0] - 0.4 * dt

    B_ned, decl, _model = wmm_field(cfg.lat, cfg.lon, cfg.alt_m, t0_utc)
    B_enu = np.array([B_ned[1], B_ned[0], -B_ned[2]])

    def at(t):
        m = motion(t)
        a = -m["yaw"]  # Rz(a) turns counter-clockwise; yaw is clockwise from north
        R = _rot(a, m["pitch"], m["roll"])
        w = _body_rate(a, m["pitch"], m["roll"], -m["dyaw"], m["dpitch"], m["droll"])
        return m, R, w

    m, R, w_acc_t = at(t_acc)
    f_world = m["acc"] + np.array([0.0, 0.0, G0])
    acc_clean = _to_device(R, f_world)
    _, Rg, gyro_clean = at(t_gyro)
    _, Rm, _ = at(t_mag)
    mag_clean = _to_device(Rm, B_enu)

    # Gyro bias: initial value plus a random walk (drift).
    drift = np.cumsum(rng.standard_normal((n, 3)) * cfg.gyro_drift_rads_sqrt_s * np.sqrt(dt), axis=0)
    gbias = phone.gyro_bias + (0.0 if nf else drift)
    noise = (lambda s, shape: np.zeros(shape)) if nf else (lambda s, shape: rng.standard_normal(shape) * s)
    acc = acc_clean + phone.accel_bias + noise(cfg.accel_noise_ms2, (n, 3))
    if not nf and cfg.hand_jitter_ms2 > 0:
        from scipy.signal import butter, sosfilt

        sos = butter(2, min(15.0, 0.45 * cfg.rate_hz), fs=cfg.rate_hz, output="sos")
        jit_a = sosfilt(sos, rng.standard_normal((n + 200, 3)), axis=0)[200:]  # skip the start-up
        acc += cfg.hand_jitter_ms2 * jit_a / jit_a.std(axis=0) * m["walking"][:, None]
    gyro = gyro_clean + gbias + noise(cfg.gyro_noise_rads, (n, 3))
    mag_n = noise(cfg.mag_noise_ut, (n, 3))
    mag_raw = mag_clean @ phone.soft_iron.T + phone.hard_iron + mag_n
    mag_cal = mag_clean + phone.residual_ut + mag_n  # the platform's calibrated field

    # Phone's compass: heading of the top projected on the horizontal.
    def top_heading(Rx):
        return _wrap360(np.degrees(np.arctan2(Rx[:, 0, 1], Rx[:, 1, 1])))

    nh = int(np.floor(duration * cfg.heading_rate_hz)) + 1
    t_head = np.arange(nh) / cfg.heading_rate_hz + rng.uniform(-0.003, 0.003, nh) - 0.01
    _, Rh, _ = at(t_head)
    hd_true = top_heading(Rh)
    hn = noise(cfg.heading_noise_deg, nh)
    head_true = _wrap360(hd_true + hn)
    head_mag = _wrap360(hd_true - decl + hn)
    field_h = _to_device(Rh, B_enu)
    if cfg.clheading_calibrated:
        head_xyz = field_h + phone.residual_ut + noise(cfg.mag_noise_ut, (nh, 3))
    else:
        head_xyz = field_h @ phone.soft_iron.T + phone.hard_iron + noise(cfg.mag_noise_ut, (nh, 3))
    head_acc = np.full(nh, 10.0) if nf else 10.0 + np.abs(rng.normal(0, 3.0, nh))

    # GPS: ~1 Hz, the first fix cached just before logging started.
    plane = LocalPlane(cfg.lat, cfg.lon)
    ng = int(np.floor(duration)) + 2
    t_gps = np.arange(ng) - 0.9 + rng.uniform(-0.02, 0.02, ng)
    t_gps = t_gps[t_gps <= t_acc[-1]]
    keep = np.ones(len(t_gps), bool) if nf else rng.uniform(size=len(t_gps)) >= cfg.gps_drop_prob
    keep[0] = True
    outages = []
    if kind == "walk":
        for s, d in cfg.gps_outages:
            keep &= ~((t_gps >= s) & (t_gps < s + d))
            outages.append((float(s), float(s + d)))
    # Gauss-Markov error at 1 Hz: x_k = a x_{k-1} + sqrt(1 - a^2) sigma w_k (stationary start).
    a = np.exp(-1.0 / cfg.gps_tau_s)
    wgn = rng.standard_normal((3, len(t_gps)))
    wgn[:, 0] /= np.sqrt(1 - a**2)  # first state drawn from the stationary distribution
    scale = gps_error_scale(t_gps, outages, cfg.gps_reacquire_factor)
    gm = lfilter([np.sqrt(1 - a**2)], [1.0, -a], wgn, axis=1) * cfg.gps_sigma_m * scale
    if nf:
        gm[:] = 0.0
    mg = motion(t_gps)
    lat_g, lon_g = plane.to_latlon(mg["east"] + gm[0], mg["north"] + gm[1])
    alt_g = cfg.alt_m + 1.5 * gm[2]
    spd = np.maximum(mg["v"] + noise(0.1, len(t_gps)), 0.0)
    course = np.where(spd > 0.3, _wrap360(np.degrees(mg["psi"]) + noise(5.0, len(t_gps))), -1.0)
    h_acc = cfg.gps_sigma_m * scale * np.sqrt(2.0) * (1.0 + (0 if nf else 0.1) * np.abs(rng.standard_normal(len(t_gps))))
    v_acc = 1.5 * h_acc
    gps = dict(t=t_gps[keep], lat=lat_g[keep], lon=lon_g[keep], alt_m=alt_g[keep], speed_mps=spd[keep],
               course_deg=course[keep], h_acc_m=h_acc[keep], v_acc_m=v_acc[keep])

    # Truth at accelerometer times.
    if kind == "walk":
        p = motion.p
        step_times = p.start[p.walking]
        step_len = p.length[p.walking]
    else:
        step_times, step_len = np.zeros(0), np.zeros(0)
    lat_t, lon_t = plane.to_latlon(m["east"], m["north"])
    ph_true = top_heading(R)
    truth = Truth(
        t=t_acc, step_times=step_times, step_lengths_m=step_len, step_count=len(step_times),
        distance_m=float(step_len.sum()), east_m=m["east"], north_m=m["north"], lat=lat_t, lon=lon_t,
        walk_heading_deg=_wrap360(np.degrees(m["psi"])), phone_heading_deg=ph_true,
        phone_magnetic_heading_deg=_wrap360(ph_true - decl),
        pitch_deg=np.degrees(m["pitch"]), roll_deg=np.degrees(m["roll"]), walking=m["walking"],
        declination_deg=decl, field_ned_ut=B_ned, field_total_ut=float(np.linalg.norm(B_ned)),
        hard_iron_ut=phone.hard_iron, soft_iron=phone.soft_iron, platform_residual_ut=phone.residual_ut,
        gyro_bias_rads=gbias * np.ones((n, 1)),
        accel_bias_ms2=phone.accel_bias, start_utc=t0_utc, gps_outages=outages)

    # Pedometer (CMPedometer): an update every ~2.5 s counting the true steps so far.
    tp = np.arange(-0.5, t_acc[-1], 2.5)
    if tp[-1] < t_acc[-1] - 0.2:
        tp = np.append(tp, t_acc[-1] - 0.1)
    steps_p = np.searchsorted(step_times, tp, side="right")
    cum_len = np.concatenate([[0.0], np.cumsum(step_len)])
    dist_p = cum_len[steps_p] * (1.0 if nf else 1.03)  # the pedometer's own stride model is a bit off
    win = np.searchsorted(step_times, tp - 5.0, side="right")
    cad_p = (steps_p - win) / 5.0
    pace = np.where(cad_p > 0, 5.0 / np.maximum(cum_len[steps_p] - cum_len[win], 1e-9), 0.0)
    pedometer = dict(t=tp, steps=steps_p, distance_m=dist_p, cadence_sps=cad_p, pace_spm=pace)

    # CoreMotion attitude in its X-arbitrary, Z-vertical frame (yaw from an arbitrary reference).
    a_cm = -m["yaw"] + phone.yaw_ref
    rpy = np.column_stack([m["roll"], m["pitch"], np.angle(np.exp(1j * a_cm))])
    t0_unix = t0_utc.timestamp()
    return SimWalk(
        config=cfg, kind=kind, t_acc=t_acc, acc=acc, t_gyro=t_gyro, gyro=gyro, t_mag=t_mag,
        mag_raw=mag_raw, mag_cal=mag_cal, t_head=t_head, head_xyz=head_xyz, head_true_deg=head_true,
        head_mag_deg=head_mag, head_acc_deg=head_acc, acc_clean=acc_clean, gyro_clean=gyro_clean,
        mag_clean=mag_clean, R=R, omega_true=w_acc_t, attitude_rpy=rpy, user_acc_world=m["acc"],
        gps=gps, pedometer=pedometer, boot_unix=t0_unix - phone.boot_age_s, t0_unix=t0_unix, truth=truth)


def gps_error_scale(t_s, outages, factor: float = REACQUIRE_FACTOR) -> np.ndarray:
    """Factor on the GPS error's sigma at fix times ``t_s`` (s): 1, more just after each outage.

    The simulated error is ``sigma * scale * z`` with ``z`` a unit first-order Gauss-Markov process
    (correlation time ``gps_tau_s``); the reported accuracy follows ``sigma * scale`` too.

    Parameters
    ----------
    t_s : ndarray
        Fix times (s).
    outages : sequence of (start_s, end_s)
    factor : float
        The factor just after an outage (:attr:`SimConfig.gps_reacquire_factor`).
    """
    t = np.asarray(t_s, dtype=float)
    scale = np.ones(len(t))
    for _, b in outages:
        after = t >= b
        scale[after] += (factor - 1.0) * np.exp(-(t[after] - b) / REACQUIRE_TAU_S)
    return scale


def simulate_walk(config: SimConfig) -> SimWalk:
    """Simulate a walk with every sensor and its exact truth (deterministic from ``config.seed``).

    Parameters
    ----------
    config : SimConfig

    Returns
    -------
    SimWalk
    """
    plan = _plan(config, np.random.default_rng([config.seed, 0]))
    motion = _WalkMotion(config, plan, np.random.default_rng([config.seed, 3]))
    return _sample(config, motion, plan.end, "walk", config.start_utc, stream=2)


def simulate_calibration(config: SimConfig, kind: str, duration_s: float | None = None) -> SimWalk:
    """A calibration log by the same phone, recorded shortly before the walk.

    Parameters
    ----------
    kind : {"gyro_calibration", "compass_calibration"}
        Phone still on a table (default 14 s, ending 50 s before the walk), or waved in a
        figure eight through all orientations (default 30 s, ending 15 s before the walk).
    duration_s : float, optional
    """
    if kind == "gyro_calibration":
        d = duration_s or 14.0
        t0 = config.start_utc - timedelta(seconds=50.0 + d)
        motion = _StillMotion(config, np.random.default_rng([config.seed, 4]))
        return _sample(config, motion, d, kind, t0, stream=5)
    if kind == "compass_calibration":
        d = duration_s or 30.0
        t0 = config.start_utc - timedelta(seconds=15.0 + d)
        motion = _Figure8Motion(config, np.random.default_rng([config.seed, 6]))
        return _sample(config, motion, d, kind, t0, stream=7)
    raise ValueError(f"calibration kind {kind!r}: expected 'gyro_calibration' or 'compass_calibration'")


# ------------------------------------------------------------------------------- writing

COLUMNS_2015 = [
    "loggingTime", "loggingSample", "locationTimestamp_since1970", "locationLatitude", "locationLongitude",
    "locationAltitude", "locationSpeed", "locationCourse", "locationVerticalAccuracy",
    "locationHorizontalAccuracy", "locationFloor", "locationHeadingTimestamp_since1970", "locationHeadingX",
    "locationHeadingY", "locationHeadingZ", "locationTrueHeading", "locationMagneticHeading",
    "locationHeadingAccuracy", "accelerometerTimestamp_sinceReboot", "accelerometerAccelerationX",
    "accelerometerAccelerationY", "accelerometerAccelerationZ", "gyroTimestamp_sinceReboot", "gyroRotationX",
    "gyroRotationY", "gyroRotationZ"]

#: SensorLog v5's 82 columns with their units, in the app's order.
COLUMNS_V5 = [
    "loggingTime(txt)", "loggingSample(N)", "locationTimestamp_since1970(s)", "locationLatitude(WGS84)",
    "locationLongitude(WGS84)", "locationAltitude(m)", "locationSpeed(m/s)", "locationSpeedAccuracy(m/s)",
    "locationCourse(°)", "locationCourseAccuracy(°)", "locationVerticalAccuracy(m)",
    "locationHorizontalAccuracy(m)", "locationFloor(Z)", "locationHeadingTimestamp_since1970(s)",
    "locationHeadingX(µT)", "locationHeadingY(µT)", "locationHeadingZ(µT)", "locationTrueHeading(°)",
    "locationMagneticHeading(°)", "locationHeadingAccuracy(°)", "accelerometerTimestamp_sinceReboot(s)",
    "accelerometerAccelerationX(G)", "accelerometerAccelerationY(G)", "accelerometerAccelerationZ(G)",
    "gyroTimestamp_sinceReboot(s)", "gyroRotationX(rad/s)", "gyroRotationY(rad/s)", "gyroRotationZ(rad/s)",
    "magnetometerTimestamp_sinceReboot(s)", "magnetometerX(µT)", "magnetometerY(µT)", "magnetometerZ(µT)",
    "motionTimestamp_sinceReboot(s)", "motionYaw(rad)", "motionRoll(rad)", "motionPitch(rad)",
    "motionRotationRateX(rad/s)", "motionRotationRateY(rad/s)", "motionRotationRateZ(rad/s)",
    "motionUserAccelerationX(G)", "motionUserAccelerationY(G)", "motionUserAccelerationZ(G)",
    "motionAttitudeReferenceFrame(txt)", "motionQuaternionX(R)", "motionQuaternionY(R)",
    "motionQuaternionZ(R)", "motionQuaternionW(R)", "motionGravityX(G)", "motionGravityY(G)",
    "motionGravityZ(G)", "motionMagneticFieldX(µT)", "motionMagneticFieldY(µT)", "motionMagneticFieldZ(µT)",
    "motionHeading(°)", "motionMagneticFieldCalibrationAccuracy(Z)", "activityTimestamp_sinceReboot(s)",
    "activity(txt)", "activityActivityConfidence(Z)", "activityActivityStartDate(txt)",
    "pedometerStartDate(txt)", "pedometerNumberofSteps(N)", "pedometerAverageActivePace(s/m)",
    "pedometerCurrentPace(s/m)", "pedometerCurrentCadence(steps/s)", "pedometerDistance(m)",
    "pedometerFloorAscended(N)", "pedometerFloorDescended(N)", "pedometerEndDate(txt)",
    "altimeterTimestamp_sinceReboot(s)", "altimeterReset(bool)", "altimeterRelativeAltitude(m)",
    "altimeterPressure(kPa)", "IP_Timestamp_since1970(s)", "IP_en0(txt)", "IP_pdp_ip0(txt)", "deviceID(txt)",
    "deviceOrientationTimeStamp_since1970(s)", "deviceOrientation(Z)", "batteryTimeStamp_since1970(s)",
    "batteryState(R)", "batteryLevel(Z)", "label(N)"]

INVALID = -9999
_UNITS_RE = re.compile(r"\(.*\)$")


def _latest(t_rows, t_upd):
    """Index of the latest update at or before each row (-1 when none yet)."""
    return np.searchsorted(t_upd, t_rows, side="right") - 1


def _take(values, idx, fill=INVALID):
    v = np.asarray(values)
    out = v[np.clip(idx, 0, max(len(v) - 1, 0))] if len(v) else np.full(len(idx), fill, dtype=float)
    return np.where(idx >= 0, out, fill)


def _local_strings(unix, offset_h: float, iso: bool):
    """Wall-clock strings of UNIX times in a fixed zone, millisecond precision (vectorised)."""
    ms = np.round(np.asarray(unix) * 1000.0).astype("int64")
    local = pd.to_datetime(ms + int(round(offset_h * 3600_000)), unit="ms")
    if not iso:
        return local.strftime("%Y-%m-%d %H:%M:%S.%f").str[:-3]
    sign = "+" if offset_h >= 0 else "-"
    hh, mm = divmod(int(round(abs(offset_h) * 60)), 60)
    return local.strftime("%Y-%m-%dT%H:%M:%S.%f").str[:-3] + f"{sign}{hh:02d}:{mm:02d}"


def sensorlog_frame(sim: SimWalk, style: str = "2015") -> pd.DataFrame:
    """The rows SensorLog would write for ``sim``: one per accelerometer sample, the latest GPS fix,
    heading and pedometer update repeated on every row with their own timestamps, -9999 for invalid.

    Parameters
    ----------
    style : {"2015", "v5"}
        2015: 26 plain columns, local ``loggingTime`` without zone. v5: 82 columns with units in
        the header, ISO ``loggingTime`` with UTC offset, raw magnetometer, CoreMotion and pedometer.
    """
    if style not in ("2015", "v5"):
        raise ValueError(f"style {style!r}: expected '2015' or 'v5'")
    cfg = sim.config
    n = len(sim.t_acc)
    rng = np.random.default_rng([cfg.seed, 9, len(sim.kind)])
    boot = sim.boot_unix
    t0 = sim.t0_unix
    row_unix = t0 + sim.t_acc + rng.uniform(0.0005, 0.004, n)  # written a few ms after the sample
    g = sim.gps
    ig = _latest(sim.t_acc, g["t"])
    ih = _latest(sim.t_acc, sim.t_head)
    c = {}
    c["loggingTime"] = _local_strings(row_unix, cfg.utc_offset, iso=(style == "v5"))
    c["loggingSample"] = np.arange(1, n + 1)
    c["locationTimestamp_since1970"] = _take(g["t"] + t0, ig)
    c["locationLatitude"] = _take(g["lat"], ig)
    c["locationLongitude"] = _take(g["lon"], ig)
    c["locationAltitude"] = _take(g["alt_m"], ig)
    c["locationSpeed"] = _take(g["speed_mps"], ig)
    if style == "v5":
        c["locationSpeedAccuracy"] = np.where(ig >= 0, 0.5, INVALID)
    c["locationCourse"] = _take(g["course_deg"], ig)
    if style == "v5":
        c["locationCourseAccuracy"] = np.where(_take(g["course_deg"], ig) >= 0, 15.0, -1.0)
    hacc = g["h_acc_m"] if style == "v5" else np.round(g["h_acc_m"])
    vacc = g["v_acc_m"] if style == "v5" else np.round(g["v_acc_m"])
    c["locationVerticalAccuracy"] = _take(vacc, ig)
    c["locationHorizontalAccuracy"] = _take(hacc, ig)
    c["locationFloor"] = np.full(n, INVALID)
    c["locationHeadingTimestamp_since1970"] = _take(sim.t_head + t0, ih)
    for k, a in enumerate("XYZ"):
        c[f"locationHeading{a}"] = _take(sim.head_xyz[:, k], ih)
    c["locationTrueHeading"] = _take(sim.head_true_deg, ih)
    c["locationMagneticHeading"] = _take(sim.head_mag_deg, ih)
    c["locationHeadingAccuracy"] = _take(sim.head_acc_deg, ih)
    c["accelerometerTimestamp_sinceReboot"] = sim.t_acc + (t0 - boot)
    ios = -sim.acc / G0  # SensorLog writes g with iOS's sign
    for k, a in enumerate("XYZ"):
        c[f"accelerometerAcceleration{a}"] = ios[:, k]
    c["gyroTimestamp_sinceReboot"] = sim.t_gyro + (t0 - boot)
    for k, a in enumerate("XYZ"):
        c[f"gyroRotation{a}"] = sim.gyro[:, k]
    if style == "2015":
        return pd.DataFrame({k: c[k] for k in COLUMNS_2015})

    c["magnetometerTimestamp_sinceReboot"] = sim.t_mag + (t0 - boot)
    for k, a in enumerate("XYZ"):
        c[f"magnetometer{a}"] = sim.mag_raw[:, k]
    c["motionTimestamp_sinceReboot"] = sim.t_acc + (t0 - boot) - 0.002
    rpy = sim.attitude_rpy
    c["motionYaw"], c["motionRoll"], c["motionPitch"] = rpy[:, 2], rpy[:, 0], rpy[:, 1]
    gb = sim.truth.gyro_bias_rads
    rr = sim.gyro - gb  # CoreMotion's bias-corrected rate
    for k, a in enumerate("XYZ"):
        c[f"motionRotationRate{a}"] = rr[:, k]
    ua = -_to_device(sim.R, sim.user_acc_world) / G0
    for k, a in enumerate("XYZ"):
        c[f"motionUserAcceleration{a}"] = ua[:, k]
    c["motionAttitudeReferenceFrame"] = np.full(n, "XArbitraryCorrectedZVertical")
    a_cm = rpy[:, 2]
    q = _quaternion(_rot(a_cm, rpy[:, 1], rpy[:, 0]))
    for k, a in enumerate("XYZW"):
        c[f"motionQuaternion{a}"] = q[:, k]
    grav = -sim.R[:, 2, :]  # iOS gravity: -(world up in the device frame), in g
    for k, a in enumerate("XYZ"):
        c[f"motionGravity{a}"] = grav[:, k]
    for k, a in enumerate("XYZ"):
        c[f"motionMagneticField{a}"] = sim.mag_cal[:, k]
    c["motionHeading"] = np.full(n, -1)
    c["motionMagneticFieldCalibrationAccuracy"] = np.full(n, 2)
    # Activity: "walking"/"stationary" since the last change of state.
    wk = sim.truth.walking
    change = np.flatnonzero(np.concatenate([[True], wk[1:] != wk[:-1]]))
    ia = change[np.searchsorted(change, np.arange(n), side="right") - 1]
    c["activityTimestamp_sinceReboot"] = sim.t_acc[ia] + (t0 - boot)
    c["activity"] = np.where(wk[ia], "walking", "stationary")
    c["activityActivityConfidence"] = np.full(n, 2)
    c["activityActivityStartDate"] = _local_strings(t0 + sim.t_acc[ia], cfg.utc_offset, iso=True)
    p = sim.pedometer
    ip = _latest(sim.t_acc, p["t"])
    ped_start = t0 - 600.0
    c["pedometerStartDate"] = np.full(n, _local_strings(np.array([ped_start]), cfg.utc_offset, iso=True)[0])
    c["pedometerNumberofSteps"] = _take(p["steps"], ip)
    dist = _take(p["distance_m"], ip)
    dur_p = _take(p["t"], ip) + t0 - ped_start
    c["pedometerAverageActivePace"] = np.where(dist > 0, dur_p / np.maximum(dist, 1e-9), 0.0)
    c["pedometerCurrentPace"] = _take(p["pace_spm"], ip)
    c["pedometerCurrentCadence"] = _take(p["cadence_sps"], ip)
    c["pedometerDistance"] = dist
    c["pedometerFloorAscended"] = np.zeros(n, int)
    c["pedometerFloorDescended"] = np.zeros(n, int)
    end_str = _local_strings(p["t"] + t0, cfg.utc_offset, iso=True)
    c["pedometerEndDate"] = np.asarray(end_str)[np.clip(ip, 0, None)]
    # Altimeter: ~1 Hz relative altitude (flat walk, small noise) and pressure.
    ia = np.floor(sim.t_acc).astype(int)
    c["altimeterTimestamp_sinceReboot"] = ia + (t0 - boot) + 0.37
    rel = 0.05 * np.sin(ia * 0.37)
    c["altimeterReset"] = np.zeros(n, int)
    c["altimeterRelativeAltitude"] = np.round(rel, 5)
    c["altimeterPressure"] = np.round(101.325 * (1 - 2.25577e-5 * (cfg.alt_m + rel)) ** 5.25588, 4)
    c["IP_Timestamp_since1970"] = np.full(n, t0 - 1.0)
    c["IP_en0"] = np.full(n, "192.168.1.23")
    c["IP_pdp_ip0"] = np.full(n, "192.0.0.2")
    c["deviceID"] = np.full(n, "walktraj_sim")
    c["deviceOrientationTimeStamp_since1970"] = np.zeros(n, int)
    c["deviceOrientation"] = np.ones(n, int)
    c["batteryTimeStamp_since1970"] = np.full(n, t0 - 1.5)
    c["batteryState"] = np.ones(n, int)
    c["batteryLevel"] = np.full(n, 0.8)
    c["label"] = np.zeros(n, int)
    plain = [_UNITS_RE.sub("", k) for k in COLUMNS_V5]
    return pd.DataFrame({full: c[k] for full, k in zip(COLUMNS_V5, plain)})


def write_sensorlog(sim: SimWalk, path, style: str = "2015", truth: bool = True) -> Path:
    """Write ``sim`` as a SensorLog CSV that :func:`walktraj.load` reads like a real one.

    Parameters
    ----------
    sim : SimWalk
    path : path-like
        CSV file to write (a ``.zip`` suffix writes the CSV zipped, as SensorLog v5 exports).
    style : {"2015", "v5"}
    truth : bool
        Also write the truth beside it (``<path>.truth.npz``), for :func:`truth_of`.

    Returns
    -------
    Path
    """
    path = Path(path)
    df = sensorlog_frame(sim, style)
    if path.suffix.lower() == ".zip":
        df.to_csv(path, index=False,
                  compression={"method": "zip", "archive_name": path.with_suffix(".csv").name})
    else:
        df.to_csv(path, index=False)
    if truth:
        save_truth(sim.truth, Path(str(path) + ".truth.npz"), sim.config)
    return path


def write_calibration_logs(config: SimConfig, folder, style: str = "2015") -> dict[str, Path]:
    """Write the gyro-calibration (phone still on a table) and compass-calibration (figure-eight)
    logs of the walk's phone into ``folder``.

    Returns
    -------
    dict
        {"gyro_calibration": path, "compass_calibration": path}
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for kind in ("gyro_calibration", "compass_calibration"):
        sim = simulate_calibration(config, kind)
        out[kind] = write_sensorlog(sim, folder / f"{config.name}_{kind}.csv", style=style)
    return out


# ------------------------------------------------------------------------------- truth I/O

_TRUTH_ARRAYS = ("t", "step_times", "step_lengths_m", "east_m", "north_m", "lat", "lon", "walk_heading_deg",
                 "phone_heading_deg", "phone_magnetic_heading_deg", "pitch_deg", "roll_deg", "walking",
                 "field_ned_ut", "hard_iron_ut", "soft_iron", "platform_residual_ut", "gyro_bias_rads", "accel_bias_ms2")


def save_truth(truth: Truth, path, config: SimConfig | None = None) -> Path:
    """Save a :class:`Truth` as ``.npz`` (arrays) with its scalars and config as JSON inside."""
    meta = {"step_count": truth.step_count, "distance_m": truth.distance_m,
            "declination_deg": truth.declination_deg, "field_total_ut": truth.field_total_ut,
            "start_utc": truth.start_utc.isoformat(), "gps_outages": truth.gps_outages}
    if config is not None:
        cd = asdict(config)
        cd["start_utc"] = config.start_utc.isoformat()
        meta["config"] = cd
    np.savez_compressed(path, meta=np.array(json.dumps(meta)),
                        **{k: getattr(truth, k) for k in _TRUTH_ARRAYS})
    return Path(path)


def load_truth(path) -> Truth:
    """Read a truth file written by :func:`save_truth`."""
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        arrays = {k: z[k] for k in _TRUTH_ARRAYS}
    return Truth(step_count=int(meta["step_count"]), distance_m=float(meta["distance_m"]),
                 declination_deg=float(meta["declination_deg"]), field_total_ut=float(meta["field_total_ut"]),
                 start_utc=datetime.fromisoformat(meta["start_utc"]),
                 gps_outages=[tuple(x) for x in meta["gps_outages"]], **arrays)


def truth_of(x) -> Truth:
    """The ground truth of a synthetic walk.

    Parameters
    ----------
    x : SimWalk, SimConfig, or path-like
        A simulated walk, a config (simulated now), or a log written by :func:`write_sensorlog`
        (its ``.truth.npz`` sidecar is read).
    """
    if isinstance(x, SimWalk):
        return x.truth
    if isinstance(x, SimConfig):
        return simulate_walk(x).truth
    p = Path(x)
    side = p if p.name.endswith(".truth.npz") else Path(str(p) + ".truth.npz")
    if not side.exists():
        raise FileNotFoundError(f"{p}: no truth file {side.name} beside it (write it with write_sensorlog(truth=True))")
    return load_truth(side)


# ------------------------------------------------------------------------------- the suite

#: Places of the suite: both hemispheres, declinations from about -15 to +20 degrees.
PLACES = (
    ("sydney", -33.8889, 151.1933, 30.0, datetime(2015, 5, 21, 3, 11, 3, tzinfo=timezone.utc), 10.0),
    ("baltimore", 39.2975, -76.5899, 46.0, datetime(2025, 3, 11, 18, 44, 11, tzinfo=timezone.utc), -4.0),
    ("london", 51.5246, -0.1340, 25.0, datetime(2021, 6, 14, 9, 30, 0, tzinfo=timezone.utc), 1.0),
    ("capetown", -33.9575, 18.4612, 20.0, datetime(2019, 10, 2, 7, 5, 0, tzinfo=timezone.utc), 2.0),
    ("reykjavik", 64.1390, -21.9500, 15.0, datetime(2023, 8, 1, 13, 0, 0, tzinfo=timezone.utc), 0.0),
    ("wellington", -41.2900, 174.7680, 10.0, datetime(2024, 1, 20, 22, 15, 0, tzinfo=timezone.utc), 13.0),
    ("seattle", 47.6553, -122.3035, 60.0, datetime(2016, 9, 5, 17, 40, 0, tzinfo=timezone.utc), -7.0),
    ("singapore", 1.2966, 103.7764, 20.0, datetime(2022, 3, 3, 2, 0, 0, tzinfo=timezone.utc), 8.0),
)


def suite(n: int = 12, duration_s: float | None = None, seed: int = 2015,
          outage_s: float | None = None) -> list[SimConfig]:
    """A reproducible set of walks: different places (both hemispheres, different declinations),
    rates (17.2, 50, 100 Hz), people (cadence, step length), hands and GPS quality.

    Parameters
    ----------
    n : int
        Number of walks.
    duration_s : float, optional
        Approximate walking time of each (the default route is ~4.5 min); shorter walks use a
        shortened route.
    seed : int
    outage_s : float, optional
        Length of each walk's one GPS outage; default ``min(60, half the walk)``. It starts a
        quarter into the walk (at most 40 s in) and is capped at 70 % of the walk.
    """
    rng = np.random.default_rng(seed)
    rates = (17.2, 50.0, 100.0)
    out = []
    for i in range(n):
        name, lat, lon, alt, when, tz = PLACES[i % len(PLACES)]
        cad = float(rng.uniform(1.6, 2.05))
        step = float(rng.uniform(0.6, 0.85))
        route = _route(rng, cad * step, duration_s)
        walk_s = sum(v / (cad * step) for k, v in route if k == "walk") + sum(v for k, v in route if k == "pause")
        out_start = float(min(40.0, 0.25 * walk_s))
        out_len = float(min(60.0, 0.5 * walk_s) if outage_s is None else min(outage_s, 0.7 * walk_s))
        out_start = float(min(out_start, 0.95 * walk_s - out_len))
        out.append(SimConfig(
            name=f"sim{i:02d}-{name}-{rates[i % 3]:g}hz", lat=lat, lon=lon, alt_m=alt,
            start_utc=when + timedelta(days=int(i // len(PLACES)) * 3), utc_offset_h=tz,
            rate_hz=rates[i % 3], seed=seed * 100 + i, route=route,
            start_heading_deg=float(rng.uniform(0, 360)), cadence_hz=cad, step_length_m=step,
            pitch_deg=float(rng.uniform(5, 35)), roll_deg=float(rng.uniform(-5, 5)),
            hand_yaw_deg=float(rng.uniform(-5, 5)), wobble_deg=float(rng.uniform(1, 4)),
            hard_iron_ut=float(rng.uniform(10, 80)), gps_sigma_m=float(rng.uniform(2, 5)),
            gps_tau_s=float(rng.uniform(15, 60)), gps_outages=((out_start, out_len),)))
    return out


def write_suite(folder, configs=None, style: str = "auto", calibration: bool = True) -> list[dict]:
    """Write a suite of synthetic walks (logs, calibration logs and truth files) into ``folder``.

    Parameters
    ----------
    folder : path-like
    configs : list of SimConfig, optional
        Default :func:`suite` ``(12)``.
    style : {"auto", "2015", "v5"}
        "auto": the 17.2 Hz walks as 2015-style logs (the thesis' iPhone 5s), the others as v5.
    calibration : bool
        Also write each walk's gyro- and compass-calibration logs.

    Returns
    -------
    list of dict
        One per walk: ``config``, ``style``, ``log``, ``gyro_calibration``, ``compass_calibration``
        (paths, None when not written) and ``truth`` (:class:`Truth`).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for cfg in configs if configs is not None else suite(12):
        st = style if style != "auto" else ("2015" if cfg.rate_hz < 20 else "v5")
        sim = simulate_walk(cfg)
        log = write_sensorlog(sim, folder / f"{cfg.name}.csv", style=st)
        cal = write_calibration_logs(cfg, folder, style=st) if calibration else {}
        out.append({"config": cfg, "style": st, "log": log, "gyro_calibration": cal.get("gyro_calibration"),
                    "compass_calibration": cal.get("compass_calibration"), "truth": sim.truth})
    return out


def _route(rng, speed, duration_s):
    """A random route with straight stretches, turns both ways of several sizes, one U-turn and
    standing pauses, about ``duration_s`` long (None: ~270 s)."""
    total = duration_s or 270.0
    turns = [90.0, -45.0, 180.0, -120.0, 30.0, -90.0, 60.0, -150.0]
    rng.shuffle(turns)
    route, t = [], 0.0
    k = 0
    while t < total - 8.0:
        d = float(rng.uniform(10.0, 35.0))
        d = min(d, max(4.0, (total - t) * speed))
        route.append(("walk", round(d, 1)))
        t += d / speed
        if t >= total - 8.0:
            break
        if k % 4 == 2:
            route.append(("pause", 4.0))
            t += 4.0
        route.append(("turn", turns[k % len(turns)]))
        t += 2.0
        k += 1
    if not any(v == 180.0 for kind, v in route if kind == "turn"):
        route.insert(1, ("turn", 180.0))
    return tuple(route)
