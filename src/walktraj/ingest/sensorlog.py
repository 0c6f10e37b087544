"""SensorLog (iOS app by Bernd Thomas) CSV, both header styles.

* 2015 style: plain names, ``accelerometerAccelerationX`` (the thesis' logs).
* v5 style: units in the header, ``accelerometerAccelerationX(G)``, ``loggingTime(txt)`` with a
  UTC offset, plus ``magnetometer*``, ``motion*`` and ``pedometer*`` columns.

SensorLog writes one row per accelerometer sample and repeats the latest GPS fix and heading on
every row; these are collapsed back to one entry per real update by their own timestamps.
-9999 marks an invalid value (-> NaN); CoreLocation's negative speed, course, accuracies and headings
mean "not determined" (-> NaN).

Clocks: the IMU timestamps count seconds since the phone booted (``..._sinceReboot``) and
the GPS and heading timestamps are UNIX seconds (``..._since1970``). The row's
``loggingTime`` is wall-clock time, so the offset between the two clocks is the median over all
rows of ``loggingTime - accelerometerTimestamp_sinceReboot``. The 2015 style writes local time
with no zone: the zone is recovered as the whole quarter-hour that best matches the heading's
UNIX timestamps (which update several times a second).
"""
from __future__ import annotations

import os
import re
from datetime import datetime, timezone

import numpy as np
import pandas as pd

from ..walk import (G0, GPS, Accelerometer, Attitude, Gyroscope, Magnetometer, Metadata,
                    PhoneHeading, Pedometer, Repair, Walk)
from . import _common
from ._common import (LogFormatError, clean_times, collapse_repeats, drop_nan_rows, drop_truncated_last_row,
                      numeric, read_csv_streamed, read_csv_text, require_columns)

INVALID = -9999.0
REQUIRED = ["loggingTime", "accelerometerTimestamp_sinceReboot", "accelerometerAccelerationX",
            "accelerometerAccelerationY", "accelerometerAccelerationZ"]
_UNIT = re.compile(r"\(.*\)$")
#: Every column :func:`read_sensorlog` reads (names without units); a large log is parsed keeping
#: only these (about 40 of v5's 82 columns), which halves the parse's memory.
COLUMNS = frozenset(REQUIRED + [
    "gyroTimestamp_sinceReboot", "gyroRotationX", "gyroRotationY", "gyroRotationZ",
    "magnetometerTimestamp_sinceReboot", "magnetometerX", "magnetometerY", "magnetometerZ",
    "locationHeadingTimestamp_since1970", "locationTrueHeading", "locationMagneticHeading",
    "locationHeadingAccuracy", "locationHeadingX", "locationHeadingY", "locationHeadingZ",
    "locationTimestamp_since1970", "locationLatitude", "locationLongitude", "locationAltitude",
    "locationSpeed", "locationCourse", "locationHorizontalAccuracy", "locationVerticalAccuracy",
    "motionTimestamp_sinceReboot", "motionYaw", "motionRoll", "motionPitch", "motionAttitudeReferenceFrame",
    "pedometerNumberofSteps", "pedometerEndDate", "pedometerDistance", "deviceID"])


def is_sensorlog_header(header: str) -> bool:
    """True when a CSV header line looks like SensorLog's."""
    return "accelerometerAccelerationX" in header and "loggingTime" in header


def read_sensorlog(path, fileobj=None, name: str | None = None) -> Walk:
    """Read a SensorLog CSV (either header style).

    Parameters
    ----------
    path : path-like
        Used in messages and as ``Walk.source``.
    fileobj : file-like, optional
        Read from here instead of ``path`` (a member of a zip).
    """
    label = f"{path}!{name}" if name else str(path)
    repairs: list[Repair] = []
    df = _read_frame(label, path, fileobj, repairs)
    streamed = "all_columns" in df.attrs
    v5 = any(_UNIT.search(c) for c in df.attrs.pop("all_columns", df.columns))
    df.columns = [_UNIT.sub("", c) for c in df.columns]
    require_columns(label, df, REQUIRED, "SensorLog")
    if df.empty:
        raise LogFormatError(label, "no data rows after the header")
    df = drop_truncated_last_row(label, df, REQUIRED, repairs)

    def col(c):
        v = numeric(label, df, c)
        v[v == INVALID] = np.nan
        return v

    def release(*prefixes):
        # a streamed frame holds one block per column: dropping the columns a stream has been
        # built from frees them as the reader goes (a whole-file frame would be copied instead)
        if streamed:
            for c in [c for c in df.columns if c.startswith(prefixes)]:
                del df[c]

    def has(c):
        return c in df.columns and df[c].notna().any()

    # --- one clock for all streams ---------------------------------------------------------
    t_acc_raw = col("accelerometerTimestamp_sinceReboot")
    logging_unix, tz_note = _logging_time_unix(label, df, col)
    release("loggingTime")
    offset = float(np.nanmedian(logging_unix - t_acc_raw))  # UNIX = sinceReboot + offset
    spread = float(np.nanpercentile(logging_unix - t_acc_raw, 75) - np.nanpercentile(logging_unix - t_acc_raw, 25))
    keep = clean_times(t_acc_raw, "accel", repairs, label)
    t0_reboot = float(t_acc_raw[keep[0]])
    t0_unix = t0_reboot + offset

    def from_reboot(t):
        return t - t0_reboot

    def from_unix(t):
        return t - t0_unix

    acc_g = np.column_stack([col(f"accelerometerAcceleration{a}") for a in "XYZ"])
    # an empty, -9999, NaN or infinite cell: the row is dropped and counted
    acc_g, t_acc = drop_nan_rows(acc_g[keep], t_acc_raw[keep], "accel", repairs, label)
    accel = Accelerometer(from_reboot(t_acc), -G0 * acc_g,
                          source="accelerometerAccelerationX/Y/Z (g, iOS sign) -> m/s^2 specific force")
    walk_kw = {}

    del acc_g
    release("accelerometer")

    if has("gyroTimestamp_sinceReboot"):
        t = col("gyroTimestamp_sinceReboot")
        k = clean_times(t, "gyro", repairs)
        w, tk = drop_nan_rows(np.column_stack([col(f"gyroRotation{a}") for a in "XYZ"])[k], t[k], "gyro", repairs)
        walk_kw["gyro"] = Gyroscope(from_reboot(tk), w, source="gyroRotationX/Y/Z")

    release("gyro")
    if has("magnetometerTimestamp_sinceReboot"):
        t = col("magnetometerTimestamp_sinceReboot")
        k = clean_times(t, "mag", repairs)
        m, tk = drop_nan_rows(np.column_stack([col(f"magnetometer{a}") for a in "XYZ"])[k], t[k], "mag", repairs)
        walk_kw["mag"] = Magnetometer(from_reboot(tk), m, calibrated=False,
                                      source="magnetometerX/Y/Z (raw CMMagnetometer)")

    release("magnetometer")
    if has("locationHeadingTimestamp_since1970"):
        t = col("locationHeadingTimestamp_since1970")
        k = collapse_repeats(t, "heading", repairs)
        th = from_unix(t[k])
        def hcol(c):
            # CLHeading: a negative heading or accuracy means "could not be determined"
            v = col(c)[k] if c in df.columns else np.full(len(k), np.nan)
            return np.where(v < 0, np.nan, v)

        walk_kw["heading"] = PhoneHeading(th, hcol("locationTrueHeading"), hcol("locationMagneticHeading"),
                                          hcol("locationHeadingAccuracy"))
        if "mag" not in walk_kw and has("locationHeadingX"):
            # The 2015 logs have no raw magnetometer columns: CLHeading's x/y/z (µT) is the field.
            # iOS has already calibrated it: in v5 logs, which hold both, it equals CoreMotion's
            # calibrated motionMagneticField and is far from the raw magnetometer (chapter 3).
            m = np.column_stack([col(f"locationHeading{a}") for a in "XYZ"])
            walk_kw["mag"] = Magnetometer(th, m[k], calibrated=True,
                                          source="locationHeadingX/Y/Z (CLHeading field, calibrated by iOS; "
                                                 "one per heading update)")

    release("locationHeading", "locationTrueHeading", "locationMagneticHeading")
    if has("locationTimestamp_since1970") and has("locationLatitude"):
        t = col("locationTimestamp_since1970")
        k = collapse_repeats(t, "gps", repairs)
        lat, lon = col("locationLatitude")[k], col("locationLongitude")[k]
        ok = np.isfinite(lat) & np.isfinite(lon)
        if (~ok).any():
            repairs.append(Repair("gps", "invalid-fix", int((~ok).sum()), "fixes with latitude/longitude -9999 dropped"))
        k = k[ok]

        def gcol(c, negative_invalid=False):
            if c not in df.columns:
                return np.full(len(k), np.nan)
            v = col(c)[k]
            if negative_invalid:
                v = np.where(v < 0, np.nan, v)  # CoreLocation: -1 = invalid
            return v

        walk_kw["gps"] = GPS(from_unix(t[k]), lat[ok], lon[ok], gcol("locationAltitude"),
                             gcol("locationSpeed", True), gcol("locationCourse", True),
                             gcol("locationHorizontalAccuracy", True), gcol("locationVerticalAccuracy", True))

    release("location")
    if has("motionTimestamp_sinceReboot") and has("motionYaw"):
        t = col("motionTimestamp_sinceReboot")
        k = clean_times(t, "attitude", repairs)
        walk_kw["attitude"] = Attitude(from_reboot(t[k]), col("motionRoll")[k], col("motionPitch")[k],
                                       col("motionYaw")[k],
                                       source="motionRoll/Pitch/Yaw (CoreMotion, rad; reference frame "
                                              f"{df['motionAttitudeReferenceFrame'].dropna().iloc[0] if 'motionAttitudeReferenceFrame' in df and df['motionAttitudeReferenceFrame'].notna().any() else 'unknown'})")

    release("motion")
    if has("pedometerNumberofSteps") and has("pedometerEndDate"):
        end = _to_datetime(label, df["pedometerEndDate"], True, "pedometerEndDate")
        t_end = (end - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy()
        k = collapse_repeats(t_end, "pedometer", repairs)
        dist = col("pedometerDistance")[k] if "pedometerDistance" in df else np.full(len(k), np.nan)
        walk_kw["pedometer"] = Pedometer(from_unix(t_end[k]), col("pedometerNumberofSteps")[k], dist)

    release("pedometer")
    device = str(df["deviceID"].dropna().iloc[0]) if "deviceID" in df and df["deviceID"].notna().any() else ""
    meta = Metadata(
        format="sensorlog-v5" if v5 else "sensorlog-2015", app="SensorLog",
        app_version="v5 (units in header)" if v5 else "2015 (plain header)",
        device=device, platform="ios",
        start_utc=datetime.fromtimestamp(t0_unix, tz=timezone.utc), t0_unix=t0_unix,
        clock=(f"IMU sinceReboot + {offset:.3f} s = UNIX time; offset = median of loggingTime - "
               f"accelerometerTimestamp_sinceReboot over {len(df)} rows (IQR {spread * 1000:.1f} ms); {tz_note}"),
        extra={"clock_offset_s": offset, "clock_offset_iqr_s": spread},
    )
    return Walk(source=label, meta=meta, accel=accel, repairs=repairs, **walk_kw)


def _read_frame(label, path, fileobj, repairs: list[Repair]) -> pd.DataFrame:
    """The log as a frame; ``attrs["all_columns"]`` names every column when only the used were kept.

    A large file (at least :data:`._common.STREAM_MIN_BYTES`) is parsed in chunks from disk keeping
    only :data:`COLUMNS`; anything that path does not handle (a possibly cut-off last line, a
    parse error, types only a whole-column parse settles) is read whole by :func:`read_csv_text`,
    so bad input gets the same errors and repairs either way.
    """
    if fileobj is not None:
        # a zip member: streamed when it is large and can be read again should that path fail
        size = getattr(fileobj, "_orig_file_size", None)  # zipfile's uncompressed size
        stream = fileobj.seekable() and (size is None or size >= _common.STREAM_MIN_BYTES)
    else:
        stream = os.path.getsize(path) >= _common.STREAM_MIN_BYTES
    if stream:
        try:
            got = read_csv_streamed(fileobj if fileobj is not None else path,
                                    lambda c: _UNIT.sub("", c) in COLUMNS)
        except Exception:  # noqa: BLE001 - the whole-file reader below reports it properly
            got = None
        if got is not None:
            df, names = got
            df.attrs["all_columns"] = names
            return df
        if fileobj is not None:
            fileobj.seek(0)
    if fileobj is not None:
        raw = fileobj.read()
    else:
        with open(path, "rb") as f:
            raw = f.read()
    # a last line cut off mid-write (fewer fields than the header) is dropped and reported here
    # SensorLog ends every line: no final newline means the last write was cut (even inside a number)
    return read_csv_text(label, raw, repairs, what="SensorLog CSV", line_ends=True)


def _logging_time_unix(label, df, col):
    """``loggingTime`` as UNIX seconds, and a note on how its time zone was known."""
    s = df["loggingTime"].astype(str)
    # only the first row's form decides (a log does not change zone notation mid-file)
    has_zone = s.iloc[:1].str.contains(r"[+-]\d\d:\d\d$|Z$", regex=True).iloc[0]
    parsed = _to_datetime(label, s, has_zone, "loggingTime")
    bad = parsed.isna().to_numpy()
    if bad.all():
        raise LogFormatError(label, f"expected a date and time, found {s.iloc[0]!r}", line=2, column="loggingTime")
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise LogFormatError(label, f"expected a date and time, found {s.iloc[i]!r}", line=i + 2, column="loggingTime")
    if has_zone:
        unix = (parsed - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy()
        return unix, "loggingTime carries its UTC offset"
    naive = (parsed - pd.Timestamp(0)).dt.total_seconds().to_numpy()
    for ref in ("locationHeadingTimestamp_since1970", "locationTimestamp_since1970"):
        if ref in df.columns:
            r = col(ref)
            ok = np.isfinite(r)
            if ok.any():
                zone = float(np.round(np.median(naive[ok] - r[ok]) / 900.0) * 900.0)
                return naive - zone, (f"loggingTime is local time without a zone; UTC{zone / 3600:+.2f} h "
                                      f"recovered from {ref}")
    return naive, "loggingTime has no zone and no UNIX timestamps to recover it: taken as UTC"


def _to_datetime(label, s: pd.Series, utc: bool, column: str) -> pd.Series:
    """ISO 8601 strings as datetimes (NaT where unparseable); a year pandas cannot hold is an error."""
    def fail(bad):
        i = int(np.flatnonzero(bad)[0]) if bad.any() else 0
        raise LogFormatError(label, f"expected a date and time, found {str(s.iloc[i])[:40]!r}",
                             line=i + 2, column=column) from None

    try:
        parsed = pd.to_datetime(s, errors="coerce", utc=utc, format="ISO8601")
    except (pd.errors.OutOfBoundsDatetime, OverflowError, ValueError):
        year = pd.to_numeric(s.astype(str).str.strip().str[:4], errors="coerce")
        fail(~year.between(1678, 2261).to_numpy() & s.notna().to_numpy())
    # pandas may pick a coarser unit for far-off years; only 1678-2261 fit the ns arithmetic below
    far = (parsed.notna() & ~parsed.dt.year.between(1678, 2261)).to_numpy()
    if far.any():
        fail(far)
    return parsed
