"""The walk object: every stream of a phone log at its own rate, in SI units.

Conventions (every reader converts to these, so later stages never ask which app wrote a log):

* Time ``t`` is in seconds from the walk's time origin, the first accelerometer sample.
  Streams keep their own timestamps; nothing is resampled at load time. A GPS fix cached
  before logging started may have a small negative ``t``.
* Device frame: x to the right of the screen, y to the top of the phone, z out of the screen
  (the frame iOS and Android share).
* Acceleration is *specific force* in m/s^2, gravity included, the Android/physics sign
  convention: a phone lying still face up reads about +9.81 on z. iOS reports the opposite
  sign in units of g; readers convert (``-9.80665 * value``). :meth:`Accelerometer.ios_g`
  gives the iOS form back, which the thesis' own formulas were written for.
* Angular rate in rad/s, right-handed about the device axes. Magnetic field in µT.
* Angles of the phone's own heading in degrees clockwise from north.
* Invalid values (SensorLog's -9999, CoreLocation's -1 speed/course/accuracy) are NaN.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from datetime import datetime
from typing import Any

import numpy as np

from ._rows import norm_rows

#: Standard gravity (m/s^2), used to convert g to m/s^2 (CODATA / ISO 80000 value).
G0 = 9.80665


def _rate(t: np.ndarray) -> float:
    """Median sample rate (Hz) of timestamps ``t`` (s); NaN for fewer than two samples."""
    if len(t) < 2:
        return float("nan")
    dt = np.diff(t)
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else float("nan")


#: A stream's interval is a gap (the recording paused) when it is longer than this many median
#: intervals and than GAP_MIN_S seconds.
GAP_FACTOR = 5.0
GAP_MIN_S = 0.5


def gap_mask(t_s, factor: float = GAP_FACTOR, min_gap_s: float = GAP_MIN_S) -> np.ndarray:
    """For each interval ``t[i] -> t[i+1]`` (s), whether it is a gap (see :data:`GAP_FACTOR`).

    Returns
    -------
    ndarray of bool, shape (n - 1,)
    """
    t = np.asarray(t_s, dtype=float)
    if len(t) < 3:
        return np.zeros(max(len(t) - 1, 0), dtype=bool)
    dt = np.diff(t)
    return dt > max(factor * float(np.median(dt)), min_gap_s)


@dataclass
class Stream:
    """A timestamped stream.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (s) from the walk's time origin, strictly increasing.
    """

    t: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @property
    def rate_hz(self) -> float:
        """Median sample rate (Hz)."""
        return _rate(self.t)

    @property
    def duration_s(self) -> float:
        """Time from first to last sample (s)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def gaps(self, factor: float = GAP_FACTOR, min_gap_s: float = GAP_MIN_S) -> list[tuple[float, float]]:
        """Intervals with no samples: longer than ``factor`` median intervals and ``min_gap_s``.

        Returns
        -------
        list of (start_s, end_s)
        """
        idx = np.flatnonzero(gap_mask(self.t, factor, min_gap_s))
        return [(float(self.t[i]), float(self.t[i + 1])) for i in idx]

    def slice(self, start_s: float, end_s: float):
        """A copy of the stream restricted to ``start_s <= t < end_s``."""
        return self.select((self.t >= start_s) & (self.t < end_s))

    def select(self, keep: np.ndarray):
        """A copy of the stream with only the samples ``keep`` selects (boolean mask or indices);
        every per-sample array is selected alike."""
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v[keep] if isinstance(v, np.ndarray) and len(v) == len(self.t) else v
        return type(self)(**kw)


@dataclass
class Vector3(Stream):
    """A 3-axis stream in the device frame.

    Attributes
    ----------
    xyz : ndarray, shape (n, 3)
        Values per axis (x, y, z), units given by the subclass.
    source : str
        Which columns or file the values came from.
    """

    xyz: np.ndarray
    source: str = ""

    @property
    def x(self) -> np.ndarray:
        return self.xyz[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.xyz[:, 1]

    @property
    def z(self) -> np.ndarray:
        return self.xyz[:, 2]

    @property
    def norm(self) -> np.ndarray:
        """Magnitude per sample, same units as ``xyz``."""
        return norm_rows(self.xyz)


@dataclass
class Accelerometer(Vector3):
    """Specific force (m/s^2) including gravity; +9.81 on z when lying still face up."""

    def ios_g(self) -> np.ndarray:
        """The same samples in iOS's convention, units of g, sign flipped, shape (n, 3).

        The thesis' formulas (tilt, step detection) were written for these values.
        """
        return -self.xyz / G0


@dataclass
class Gyroscope(Vector3):
    """Angular rate (rad/s) about the device axes, right-handed."""


@dataclass
class Magnetometer(Vector3):
    """Magnetic field (µT) in the device frame.

    Attributes
    ----------
    calibrated : bool or None
        True when the platform already removed hard-iron offsets, False for raw values,
        None when the log does not say.
    """

    calibrated: bool | None = None


@dataclass
class PhoneHeading(Stream):
    """The phone's own compass heading, one entry per heading update.

    Attributes
    ----------
    true_deg, magnetic_deg : ndarray, shape (n,)
        Heading of the top of the phone, degrees clockwise from true / magnetic north
        (NaN where not logged).
    accuracy_deg : ndarray, shape (n,)
        The platform's stated accuracy (degrees), NaN where not logged.
    """

    true_deg: np.ndarray
    magnetic_deg: np.ndarray
    accuracy_deg: np.ndarray


@dataclass
class GPS(Stream):
    """Position fixes, one per real fix (repeated rows collapsed).

    Attributes
    ----------
    lat, lon : ndarray, shape (n,)
        WGS84 latitude and longitude (degrees).
    alt_m : ndarray
        Altitude (m), NaN where not logged.
    speed_mps : ndarray
        Ground speed (m/s), NaN where invalid.
    course_deg : ndarray
        Course over ground (degrees from true north), NaN where invalid.
    h_acc_m, v_acc_m : ndarray
        Horizontal / vertical accuracy (m) as the platform reports it, NaN where invalid.
    """

    lat: np.ndarray
    lon: np.ndarray
    alt_m: np.ndarray
    speed_mps: np.ndarray
    course_deg: np.ndarray
    h_acc_m: np.ndarray
    v_acc_m: np.ndarray


@dataclass
class Pedometer(Stream):
    """The phone's own step counter, one entry per update.

    Attributes
    ----------
    steps : ndarray, shape (n,)
        Cumulative step count as logged (may not start at zero).
    distance_m : ndarray, shape (n,)
        Cumulative distance (m) as logged, NaN where not logged.
    """

    steps: np.ndarray
    distance_m: np.ndarray

    @property
    def count(self) -> int:
        """Steps counted during the log (last minus first value)."""
        return int(self.steps[-1] - self.steps[0]) if len(self.steps) else 0


@dataclass
class Attitude(Stream):
    """The phone's own attitude estimate (radians).

    Attributes
    ----------
    roll, pitch, yaw : ndarray, shape (n,)
        As the platform defines them (see ``source``).
    source : str
        Which columns or file, and the platform's convention.
    """

    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    source: str = ""


@dataclass
class ReferenceSteps(Stream):
    """Independent step times (ground truth), e.g. from foot pressure pads.

    ``t`` holds one entry per step.

    Attributes
    ----------
    source : str
        What counted them.
    """

    source: str = ""

    @property
    def count(self) -> int:
        return len(self.t)


@dataclass
class Repair:
    """One kind of repair a reader made to a stream, counted.

    Attributes
    ----------
    stream : str
        Which stream ("accel", "gps", ...) or "file".
    kind : str
        Short name: "duplicate-timestamp", "backwards-timestamp", "truncated-last-line", ...
    count : int
        How many rows it touched.
    detail : str
        One sentence: what was done and why.
    """

    stream: str
    kind: str
    count: int
    detail: str

    def __str__(self) -> str:
        return f"{self.stream}: {self.kind} x{self.count}: {self.detail}"


@dataclass
class Metadata:
    """What the log says about itself.

    Attributes
    ----------
    format : str
        Reader that parsed it, e.g. "sensorlog-2015", "sensorlog-v5", "sensorlogger",
        "phyphox", "qt-app", "oxford", "walktraj-csv".
    app, app_version, device, platform : str
        As far as the log tells ("" when unknown); platform is "ios" or "android".
    start_utc : datetime or None
        UTC time of t = 0, when the log has an absolute clock.
    t0_unix : float or None
        The same as UNIX seconds.
    clock : str
        How the streams' clocks were put on one time base.
    extra : dict
        Anything else format specific worth showing.
    """

    format: str
    app: str = ""
    app_version: str = ""
    device: str = ""
    platform: str = ""
    start_utc: datetime | None = None
    t0_unix: float | None = None
    clock: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


STREAMS = ("accel", "gyro", "mag", "heading", "gps", "pedometer", "attitude", "reference_steps")


@dataclass
class Walk:
    """One loaded log.

    Attributes
    ----------
    source : str
        Path of the log that was read.
    meta : Metadata
    accel : Accelerometer
        Always present.
    gyro, mag, heading, gps, pedometer, attitude, reference_steps : stream or None
        Present when the log has them.
    repairs : list of Repair
        Every change a reader made to the data, counted (nothing is dropped silently).
    """

    source: str
    meta: Metadata
    accel: Accelerometer
    gyro: Gyroscope | None = None
    mag: Magnetometer | None = None
    heading: PhoneHeading | None = None
    gps: GPS | None = None
    pedometer: Pedometer | None = None
    attitude: Attitude | None = None
    reference_steps: ReferenceSteps | None = None
    repairs: list[Repair] = field(default_factory=list)

    def streams(self) -> dict[str, Stream]:
        """The streams present, by name."""
        return {n: getattr(self, n) for n in STREAMS if getattr(self, n) is not None}

    @property
    def duration_s(self) -> float:
        """Duration of the accelerometer stream (s)."""
        return self.accel.duration_s

    def summary(self) -> dict[str, Any]:
        """Plain-data summary (JSON-serialisable): streams, rates, counts, gaps, repairs."""
        streams = {}
        for name, s in self.streams().items():
            rate = s.rate_hz  # a median over the stream: once
            mean = (len(s) - 1) / s.duration_s if len(s) > 1 and s.duration_s > 0 else float("nan")
            streams[name] = {
                "count": len(s),
                # median: the usual interval; mean: samples per second (they differ when a clock
                # alternates intervals, e.g. the 2015 gyro's 33/66 ms)
                "rate_hz": round(rate, 3) if np.isfinite(rate) else None,
                "mean_rate_hz": round(mean, 3) if np.isfinite(mean) else None,
                "start_s": round(float(s.t[0]), 3) if len(s) else None,
                "duration_s": round(s.duration_s, 3),
                "gaps": [[round(a, 3), round(b, 3)] for a, b in s.gaps()],
            }
            src = getattr(s, "source", "")
            if src:
                streams[name]["source"] = src
        m = self.meta
        return {
            "source": self.source,
            "format": m.format,
            "app": m.app,
            "app_version": m.app_version,
            "device": m.device,
            "platform": m.platform,
            "start_utc": m.start_utc.isoformat() if m.start_utc else None,
            "clock": m.clock,
            "duration_s": round(self.duration_s, 3),
            "streams": streams,
            "repairs": [vars(r) for r in self.repairs],
            # set when one file of a per-sensor export was given and the whole export was read
            "read_as": m.extra.get("read_as", ""),
        }
