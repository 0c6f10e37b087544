"""Sensor Logger (iOS/Android app by Kelvin Choi, tszheichoi.com/sensorlogger) export, format ``"sensorlogger"``.

The export is a zip (or its unzipped folder) of one CSV per sensor. Every CSV starts with
``time`` (UNIX nanoseconds, UTC) and ``seconds_elapsed`` (s since the record button); axis columns
are named, and written in z, y, x order, so they are mapped by name. All streams share the ``time``
clock, so ``t = (time - time of the first accelerometer sample) / 1e9``; ``meta.start_utc`` is that
first sample's ``time``. Files and what they become:

* Acceleration (specific force incl. gravity, m/s^2, our sign: +9.81 on z face up):

  - iOS: ``Accelerometer.csv`` is CoreMotion's *user* acceleration (gravity removed) and
    ``Gravity.csv`` the gravity vector, both m/s^2 in iOS's sign (gravity reads -z face up), so
    ``accel = -(user + gravity)``. Checked on the iPhone 13 log: ``user + gravity`` against
    ``AccelerometerUncalibrated.csv`` (units of g, iOS sign) fits slopes of 9.9-10.0 per axis
    (correlation 0.99, |gravity| = 9.8067), i.e. m/s^2 vs g, the same sign.
  - Android: ``TotalAcceleration.csv`` (with gravity) when present; else ``Accelerometer.csv``
    (without gravity, Android's TYPE_LINEAR_ACCELERATION) + ``Gravity.csv``; Android's sign is ours.
  - With "Standardise Units & Frames" on (``standardisation`` true in Metadata.csv) iOS values
    follow the Android sign and units.
  - Fallback when there is no gravity file: ``AccelerometerUncalibrated.csv`` (g on iOS without
    standardisation, else m/s^2; told apart by the median magnitude, ~1 vs ~9.8). When both are
    present, ``meta.extra["uncalibrated_to_total_ratio"]`` records median |user + gravity| /
    |uncalibrated| (9.85 on the iPhone 13 log, i.e. g vs m/s^2).

* ``Gyroscope.csv`` (rad/s, the same on both platforms) -> ``walk.gyro``
  (``GyroscopeUncalibrated.csv`` when it is the only one).
* ``MagnetometerUncalibrated.csv`` (µT, raw) -> ``walk.mag`` with ``calibrated=False`` when present,
  else ``Magnetometer.csv`` (µT, hard iron removed by the OS) with ``calibrated=True``.
* ``Compass.csv`` ``magneticBearing`` (degrees) -> ``walk.heading.magnetic_deg``; true heading NaN.
* ``Orientation.csv`` yaw/roll/pitch (rad) -> ``walk.attitude`` (iOS: yaw counter-clockwise from
  true north; Android: clockwise from magnetic north; see ``attitude.source``).
* ``Location.csv`` -> ``walk.gps`` (``altitude`` WGS84 ellipsoid m, ``bearing`` -> course,
  negative speed/bearing/accuracy = invalid -> NaN, latitude = longitude = 0 dropped, counted).
* ``Pedometer.csv`` ``steps`` (and ``distance`` when logged) -> ``walk.pedometer``; the steps count
  from the recording start, so a 0 entry is added there (reported) and ``pedometer.count`` is the last value.
* ``Metadata.csv`` -> ``meta.device`` (device name), ``meta.platform``, ``meta.app_version``,
  ``meta.extra`` (recording epoch time, time zone, schema version, standardisation, sample rates).
"""
from __future__ import annotations

from datetime import datetime, timezone
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..walk import (G0, GPS, Accelerometer, Attitude, Gyroscope, Magnetometer, Metadata, Pedometer,
                    PhoneHeading, Repair, Walk)
from ._common import (Container, LogFormatError, clean_times, drop_nan_rows, int_times, numeric,
                      read_csv_text, rel_seconds, require_columns)


def is_sensorlogger_header(line: str) -> bool:
    """True for the header of a Sensor Logger per-sensor CSV (``time,seconds_elapsed,...``)."""
    return line.replace('"', "").startswith("time,seconds_elapsed")


def is_sensorlogger_metadata(line: str) -> bool:
    """True for the header of Sensor Logger's Metadata.csv."""
    return "recording epoch time" in line and "platform" in line


class _Table(NamedTuple):
    label: str
    df: pd.DataFrame
    t_ns: np.ndarray
    v: dict


class _Reader:
    def __init__(self, c: Container, folder: str):
        self.c, self.folder, self.repairs = c, folder, []

    def has(self, name):
        n = self.c.find(name, self.folder)
        return n is not None and self.c.read(n).strip() != b""

    def table(self, name, columns):
        """One per-sensor CSV: label, frame, time (ns), {column: float array}; None when absent/empty."""
        n = self.c.find(name, self.folder)
        if n is None:
            return None
        raw = self.c.read(n)
        if not raw.strip():
            return None
        label = self.c.label(n)
        df = read_csv_text(label, raw, self.repairs, what=f"Sensor Logger {name}")
        require_columns(label, df, ["time", *columns], f"Sensor Logger {name}")
        if df.empty:
            return None
        return _Table(label, df, int_times(label, df, "time"), {c: numeric(label, df, c) for c in columns})


def read_sensorlogger(c: Container, folder: str = "") -> Walk:
    """Read a Sensor Logger export (zip or folder) as a :class:`Walk`.

    Parameters
    ----------
    c : Container
        The zip or folder.
    folder : str
        Folder inside ``c`` holding the CSVs ("" for the top level).
    """
    r = _Reader(c, folder)
    md = _metadata(r)
    platform = md.get("platform", "").strip().lower()
    standardised = md.get("standardisation", "").strip().lower() == "true"
    ios_sign = platform == "ios" and not standardised
    sign = -1.0 if ios_sign else 1.0
    extra = {k: v for k, v in md.items() if k not in ("device name", "platform", "appVersion")}

    accel_t_ns, acc, acc_source = _acceleration(r, platform, sign, ios_sign, extra)
    # order checks on seconds after the first row: UNIX ns (~1.7e18) are not exact as float64
    first = int(accel_t_ns[0]) if accel_t_ns.dtype.kind == "i" else float(accel_t_ns[0])
    keep = clean_times(rel_seconds(accel_t_ns, first), "accel", r.repairs, c.path)
    acc, accel_t_ns = acc[keep], accel_t_ns[keep]
    acc, accel_t_ns = drop_nan_rows(acc, accel_t_ns, "accel", r.repairs, c.path)
    t0_ns = accel_t_ns[0]
    t0_ns = int(t0_ns) if accel_t_ns.dtype.kind == "i" else float(t0_ns)
    accel = Accelerometer(rel_seconds(accel_t_ns, t0_ns), acc, source=acc_source)
    kw = {}

    def vec(name, stream, cls, unit_note, **extra_kw):
        tab = r.table(name, ["x", "y", "z"])
        if tab is None:
            return None
        _, _, tn, v = tab
        xyz = np.column_stack([v["x"], v["y"], v["z"]])
        t = rel_seconds(tn, t0_ns)
        k = clean_times(t, stream, r.repairs, c.path)
        xyz, t = drop_nan_rows(xyz[k], t[k], stream, r.repairs)
        return cls(t, xyz, source=f"{name} {unit_note}", **extra_kw)

    kw["gyro"] = vec("Gyroscope.csv", "gyro", Gyroscope, "(rad/s)") or \
        vec("GyroscopeUncalibrated.csv", "gyro", Gyroscope, "(rad/s, uncalibrated)")
    kw["mag"] = vec("MagnetometerUncalibrated.csv", "mag", Magnetometer, "(µT, raw)", calibrated=False) or \
        vec("Magnetometer.csv", "mag", Magnetometer, "(µT, calibrated by the OS)", calibrated=True)

    tab = r.table("Compass.csv", ["magneticBearing"])
    if tab is not None:
        _, _, tn, v = tab
        t = rel_seconds(tn, t0_ns)
        k = clean_times(t, "heading", r.repairs, c.path)
        m = v["magneticBearing"][k]
        kw["heading"] = PhoneHeading(t[k], np.full(len(k), np.nan), np.where(m < 0, np.nan, m),
                                     np.full(len(k), np.nan))

    tab = r.table("Orientation.csv", ["yaw", "roll", "pitch"])
    if tab is not None:
        _, _, tn, v = tab
        t = rel_seconds(tn, t0_ns)
        k = clean_times(t, "attitude", r.repairs, c.path)
        conv = ("iOS: yaw counter-clockwise about z, 0 with x to true north" if ios_sign else
                "Android: yaw clockwise about z, 0 with x to magnetic north" if platform == "android" else
                "standardised to Android's sense, 0 with x to true north")
        kw["attitude"] = Attitude(t[k], v["roll"][k], v["pitch"][k], v["yaw"][k],
                                  source=f"Orientation.csv roll/pitch/yaw (rad; {conv})")

    kw["gps"] = _location(r, t0_ns, c)

    tab = r.table("Pedometer.csv", ["steps"])
    if tab is not None:
        t = rel_seconds(tab.t_ns, t0_ns)
        k = clean_times(t, "pedometer", r.repairs, c.path)
        dist = numeric(tab.label, tab.df, "distance")[k] if "distance" in tab.df else np.full(len(k), np.nan)
        tp, steps = t[k], tab.v["steps"][k]
        if "seconds_elapsed" in tab.df and len(k) and steps[0] > 0:
            # Sensor Logger counts steps from the record button (seconds_elapsed = 0), so the
            # count at that instant is 0; without it, last - first would miss the first update's steps.
            t_rec = float(tp[0] - numeric(tab.label, tab.df, "seconds_elapsed")[k][0])
            if t_rec < tp[0]:
                tp, steps = np.r_[t_rec, tp], np.r_[0.0, steps]
                dist = np.r_[0.0 if np.isfinite(dist[0]) else np.nan, dist]
                r.repairs.append(Repair("pedometer", "origin-added", 1,
                                        "a 0-step entry added at the recording start (seconds_elapsed = 0): "
                                        "Sensor Logger's steps count from there"))
        kw["pedometer"] = Pedometer(tp, steps, dist)

    t0_unix = t0_ns / 1e9
    if "recording epoch time" in md:
        try:
            extra["recording_start_to_first_accel_s"] = t0_unix - float(md["recording epoch time"]) / 1e3
        except ValueError:
            pass
    meta = Metadata(format="sensorlogger", app="Sensor Logger", app_version=md.get("appVersion", ""),
                    device=md.get("device name", ""), platform=platform,
                    start_utc=datetime.fromtimestamp(t0_unix, tz=timezone.utc), t0_unix=t0_unix,
                    clock="every CSV's 'time' (UNIX ns) on one clock; t = (time - first accelerometer time) / 1e9",
                    extra=extra)
    kw = {k: v for k, v in kw.items() if v is not None}
    return Walk(source=str(c.path) + (f"!{folder}" if folder and c._sep == "!" else f"/{folder}" if folder else ""),
                meta=meta, accel=accel, repairs=r.repairs, **kw)


def _metadata(r: _Reader) -> dict:
    n = r.c.find("Metadata.csv", r.folder)
    if n is None:
        return {}
    label = r.c.label(n)
    df = read_csv_text(label, r.c.read(n), r.repairs, what="Sensor Logger Metadata.csv")
    if df.empty:
        raise LogFormatError(label, "no row under the header (expected one row of recording metadata)", line=2)
    return {str(k): ("" if v != v else str(v)) for k, v in df.iloc[0].items()}


def _acceleration(r: _Reader, platform: str, sign: float, ios_sign: bool, extra: dict):
    """Accelerometer time (ns), specific force (n, 3) m/s^2 in our sign, and a source note."""
    where = r.c.path
    if platform not in ("ios", "android") and not r.has("TotalAcceleration.csv"):
        raise LogFormatError(where, "Metadata.csv is missing or names no platform (expected 'ios' or "
                                    "'android'): the platform decides the accelerometer's sign",
                             column="platform")
    total = r.table("TotalAcceleration.csv", ["x", "y", "z"])
    if total is not None:
        _, _, tn, v = total
        return tn, sign * np.column_stack([v["x"], v["y"], v["z"]]), "TotalAcceleration.csv (m/s^2)"
    user = r.table("Accelerometer.csv", ["x", "y", "z"])
    grav = r.table("Gravity.csv", ["x", "y", "z"])
    unc = r.table("AccelerometerUncalibrated.csv", ["x", "y", "z"])
    sgn = "iOS sign, flipped" if ios_sign else "Android sign"
    if user is not None and grav is not None:
        _, _, tu, u = user
        _, _, tg, g = grav
        uu = np.column_stack([u["x"], u["y"], u["z"]])
        gg = np.column_stack([g["x"], g["y"], g["z"]])
        if len(tu) == len(tg) and np.array_equal(tu, tg):
            gi = gg
        else:
            # gravity is the slow part: put it on the accelerometer's times, counting the rows
            o = np.argsort(tg, kind="stable")
            tgf, tuf = tg[o].astype(float), tu.astype(float)
            gi = np.column_stack([np.interp(tuf, tgf, gg[o, i]) for i in range(3)])
            moved = int((~np.isin(tu, tg)).sum())
            if moved:
                r.repairs.append(Repair("accel", "gravity-interpolated", moved,
                                        "Gravity.csv has no row at these Accelerometer.csv times: "
                                        "gravity linearly interpolated there"))
        tot = uu + gi
        if unc is not None:
            extra["uncalibrated_to_total_ratio"] = _ratio(unc, tu, tot)
        return tu, sign * tot, f"Accelerometer.csv + Gravity.csv (user + gravity, m/s^2, {sgn})"
    if unc is not None:
        _, _, tn, v = unc
        xyz = np.column_stack([v["x"], v["y"], v["z"]])
        # g or m/s^2: told apart by the magnitude (about 1 or about 9.8 for a hand-held phone)
        in_g = bool(np.nanmedian(np.linalg.norm(xyz, axis=1)) < 3.0)
        scale = G0 if in_g else 1.0
        return tn, sign * scale * xyz, (f"AccelerometerUncalibrated.csv ({'g' if in_g else 'm/s^2'}, {sgn})")
    if user is not None:
        raise LogFormatError(r.c.label(r.c.find("Accelerometer.csv", r.folder)),
                             "is acceleration without gravity; Gravity.csv (or TotalAcceleration.csv, "
                             "AccelerometerUncalibrated.csv) is needed beside it for specific force")
    raise LogFormatError(where, "no accelerometer file (expected Accelerometer.csv + Gravity.csv, "
                                "TotalAcceleration.csv or AccelerometerUncalibrated.csv)")


def _ratio(unc, t_total, total) -> float:
    """Median |user + gravity| / |uncalibrated| at matching times: ~9.81 when the latter is in g."""
    _, _, tn, v = unc
    xyz = np.column_stack([v["x"], v["y"], v["z"]])
    o = np.argsort(tn, kind="stable")
    ui = np.column_stack([np.interp(t_total.astype(float), tn[o].astype(float), xyz[o, i]) for i in range(3)])
    return float(np.nanmedian(np.linalg.norm(total, axis=1)) / np.nanmedian(np.linalg.norm(ui, axis=1)))


def _location(r: _Reader, t0_ns, c: Container):
    cols = ["latitude", "longitude"]
    tab = r.table("Location.csv", cols)
    if tab is None:
        return None
    label, df = tab.label, tab.df
    t = rel_seconds(tab.t_ns, t0_ns)
    k = clean_times(t, "gps", r.repairs, c.path)

    def col(name, negative_invalid=False):
        if name not in df.columns:
            return np.full(len(k), np.nan)
        v = numeric(label, df, name)[k]
        return np.where(v < 0, np.nan, v) if negative_invalid else v

    lat, lon = col("latitude"), col("longitude")
    ok = np.isfinite(lat) & np.isfinite(lon) & ~((lat == 0) & (lon == 0))
    if (~ok).sum():
        r.repairs.append(Repair("gps", "invalid-fix", int((~ok).sum()),
                                "fixes without latitude/longitude (or at 0, 0) dropped"))
    vals = [lat, lon, col("altitude"), col("speed", True), col("bearing", True),
            col("horizontalAccuracy", True), col("verticalAccuracy", True)]
    return GPS(t[k][ok], *[v[ok] for v in vals])
