"""phyphox (RWTH Aachen, phyphox.org) CSV export, format ``"phyphox"``.

Accepted: the export's folder or zip of per-sensor CSVs (``Accelerometer.csv``, ``Gyroscope.csv``,
``Magnetometer.csv``, ``Location.csv``, optional ``meta/time.csv`` and ``meta/device.csv``), or one
CSV on its own (the ``Raw Data.csv`` of an experiment). A per-sensor file given to :func:`walktraj.load`
beside an ``Accelerometer.csv`` loads the export it belongs to. Headers are quoted
names with units, ``"Time (s)","X (m/s^2)",...``; columns are mapped by name and the stream by
unit: ``m/s^2`` -> ``walk.accel``, ``rad/s`` -> ``walk.gyro``, ``µT`` -> ``walk.mag``, for columns
named ``X/Y/Z`` or ``<Quantity> x/y/z`` (e.g. ``"Acceleration x (m/s^2)"``, ``"Gyroscope x (rad/s)"``,
``"Magnetic field x (µT)"``). The three export dialects are read: comma with decimal point,
tab with decimal point, semicolon with decimal comma.

Conventions: phyphox reports acceleration including gravity in m/s^2 with the Android sign on both
platforms (ours: the hallway log reads median z = +9.6 m/s^2, phone flat, face up), so nothing is
flipped; an acceleration whose median magnitude is below 3 m/s^2 is "linear acceleration"
(gravity removed) and is refused with a clear error. Gyroscope rad/s, magnetometer µT
(``calibrated=None``: phyphox does not say which Android sensor it used).

Time: ``Time (s)`` is the experiment clock (s since the experiment started), shared by all files;
``t = Time - first accelerometer Time``. The sensor files hold no absolute time: ``meta.start_utc``
is None unless ``meta/time.csv`` is present, whose ``START`` row maps experiment time to UNIX time
("system time"); a paused and resumed experiment has several START rows, and the first one is used
(noted in ``meta.extra``).

Location: ``Latitude (°)``, ``Longitude (°)``, ``Height (m)``, ``Velocity (m/s)``, ``Direction (°)``,
``Horizontal Accuracy (m)``, ``Vertical Accuracy (m)`` (some phyphox versions write the unit of
the last as ``(°)``, a quirk: it is metres). Velocity or direction of -1 (any negative) is invalid -> NaN.
"""
from __future__ import annotations

import re
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from ..walk import GPS, Accelerometer, Gyroscope, Magnetometer, Metadata, Repair, Walk
from ._common import (Container, LogFormatError, clean_times, decode, drop_nan_rows, numeric, quote,
                      read_csv_text)

_COL = re.compile(r"^\s*(.*?)\s*\(([^()]*)\)\s*$")
_UNITS = {"m/s^2": "accel", "m/s²": "accel", "rad/s": "gyro", "µT": "mag", "μT": "mag", "uT": "mag"}
_LOCATION = {"Latitude": "lat", "Longitude": "lon", "Height": "alt_m", "Velocity": "speed_mps",
             "Direction": "course_deg", "Horizontal Accuracy": "h_acc_m", "Vertical Accuracy": "v_acc_m"}
SENSOR_FILES = ("Accelerometer.csv", "Gyroscope.csv", "Magnetometer.csv", "Location.csv", "Raw Data.csv")


def is_phyphox_header(line: str) -> bool:
    """True for a phyphox CSV header: first column ``"Time (s)"`` (quoted or not)."""
    first = re.split(r"[,;\t]", line, maxsplit=1)[0].strip().strip('"')
    return first == "Time (s)"


def _dialect(header: str) -> tuple[str, str]:
    """(separator, decimal mark) of a phyphox CSV from its header line."""
    if "\t" in header:
        return "\t", "."
    if ";" in header:
        return ";", ","
    return ",", "."


def _read(label, raw: bytes, repairs) -> pd.DataFrame:
    text_head = decode(label, raw[:4096]) if raw else ""
    header = text_head.split("\n", 1)[0]
    if not is_phyphox_header(header):
        raise LogFormatError(label, f"expected a phyphox header starting \"Time (s)\", found {quote(header)}", line=1)
    sep, dec = _dialect(header)
    df = read_csv_text(label, raw, repairs, what="phyphox CSV", sep=sep, decimal=dec)
    if df.empty:
        raise LogFormatError(label, "no data rows after the header")
    return df


def _map(label, df: pd.DataFrame):
    """Time column and ``{stream: [x, y, z column]}``, ``{gps field: column}`` of one phyphox CSV."""
    vec: dict[str, dict[str, str]] = {}
    loc: dict[str, str] = {}
    tcol = None
    for c in df.columns:
        m = _COL.match(str(c))
        if not m:
            continue
        name, unit = m.group(1), m.group(2).replace("Â", "").strip()
        if name == "Time" and unit == "s":
            tcol = c
            continue
        if name in _LOCATION:
            loc[_LOCATION[name]] = c
            continue
        axis = re.fullmatch(r"(?:(.*)\s)?([XYZxyz])", name)
        if axis and unit in _UNITS:
            quantity = (axis.group(1) or "").lower()
            if "linear" in quantity:
                continue  # gravity removed: not specific force
            vec.setdefault(_UNITS[unit], {})[axis.group(2).lower()] = c
    if tcol is None:
        raise LogFormatError(label, "missing required column 'Time (s)'", column="Time (s)")
    for s, axes in vec.items():
        missing = [a for a in "xyz" if a not in axes]
        if missing:
            raise LogFormatError(label, f"has {s} columns but no {missing[0]!r} axis (expected x, y and z)")
    return tcol, {s: [a["x"], a["y"], a["z"]] for s, a in vec.items()}, loc


class _Streams:
    """Streams gathered over the files of one export, still on the raw experiment clock."""

    def __init__(self):
        self.vec: dict[str, tuple[np.ndarray, np.ndarray, str]] = {}
        self.gps: tuple[np.ndarray, dict, str] | None = None
        self.repairs: list[Repair] = []
        self.linear_only: list[str] = []

    def add(self, label, raw: bytes):
        df = _read(label, raw, self.repairs)
        tcol, vec, loc = _map(label, df)
        t = numeric(label, df, tcol)
        name = Path(str(label).replace("!", "/")).name
        for s, cols in vec.items():
            if s in self.vec:
                continue  # first file wins (Accelerometer.csv before Raw Data.csv)
            xyz = np.column_stack([numeric(label, df, c) for c in cols])
            self.vec[s] = (t, xyz, f"{name} {', '.join(map(str, cols))}")
        if not vec and any("linear" in str(c).lower() for c in df.columns):
            self.linear_only.append(label)
        if loc and self.gps is None:
            for need in ("lat", "lon"):
                if need not in loc:
                    raise LogFormatError(label, f"location file without a {'Latitude' if need == 'lat' else 'Longitude'} "
                                                "column", column="Latitude (°)" if need == "lat" else "Longitude (°)")
            self.gps = (t, {k: numeric(label, df, c) for k, c in loc.items()}, name)

    def walk(self, where, source: str, time_meta: dict | None, device: dict) -> Walk:
        if "accel" not in self.vec:
            hint = (" (only linear acceleration, gravity removed, was found)" if self.linear_only else "")
            raise LogFormatError(where, "no acceleration columns (expected 'X (m/s^2)', 'Y (m/s^2)', 'Z (m/s^2)' "
                                        f"in Accelerometer.csv, or 'Acceleration x (m/s^2)' ...){hint}")
        t_raw, acc, src = self.vec["accel"]
        norm = float(np.nanmedian(np.linalg.norm(acc, axis=1)))
        if norm < 3.0:
            raise LogFormatError(where, f"acceleration has median magnitude {norm:.2f} m/s^2: gravity is removed "
                                        "(phyphox 'linear acceleration'); expected acceleration with g (~9.8 m/s^2)")
        rep = self.repairs
        keep = clean_times(t_raw, "accel", rep, where)
        acc, t = drop_nan_rows(acc[keep], t_raw[keep], "accel", rep, where)
        t0 = float(t[0])
        kw = {}
        for s, cls, unit in (("gyro", Gyroscope, "rad/s"), ("mag", Magnetometer, "µT")):
            if s in self.vec:
                ts, xyz, ssrc = self.vec[s]
                k = clean_times(ts, s, rep, where)
                xyz, ts = drop_nan_rows(xyz[k], ts[k], s, rep)
                kw[s] = cls(ts - t0, xyz, source=f"{ssrc} ({unit})")
        if self.gps is not None:
            tg, g, gsrc = self.gps
            k = clean_times(tg, "gps", rep, where)
            n = len(k)

            def f(name, negative_invalid=False):
                v = g[name][k] if name in g else np.full(n, np.nan)
                return np.where(v < 0, np.nan, v) if negative_invalid else v

            lat, lon = f("lat"), f("lon")
            ok = np.isfinite(lat) & np.isfinite(lon)
            if (~ok).any():
                rep.append(Repair("gps", "invalid-fix", int((~ok).sum()), "fixes without latitude/longitude dropped"))
            vals = [lat, lon, f("alt_m"), f("speed_mps", True), f("course_deg", True), f("h_acc_m", True),
                    f("v_acc_m", True)]
            kw["gps"] = GPS(tg[k][ok] - t0, *[v[ok] for v in vals])
        extra: dict = {"device": device} if device else {}
        start = None
        clock = "'Time (s)' is the experiment clock shared by all files; t = Time - first accelerometer Time"
        if time_meta:
            extra["time_csv"] = time_meta
            start_unix = time_meta["system_time"] + (t0 - time_meta["experiment_time"])
            start = datetime.fromtimestamp(start_unix, tz=timezone.utc)
            clock += (f"; UNIX time from meta/time.csv (first START row{', experiment was paused and resumed' if time_meta['starts'] > 1 else ''})")
        else:
            clock += "; no absolute time in the export (no meta/time.csv)"
        model = device.get("deviceModel", "")
        brand = device.get("deviceBrand", "")
        text = " ".join(f"{k} {v}" for k, v in device.items()).lower()
        platform = "android" if "android" in text or "deviceRelease" in device else ("ios" if "ios" in text or "iphone" in text else "")
        meta = Metadata(format="phyphox", app="phyphox", app_version=device.get("version", ""),
                        device=" ".join(x for x in (brand, model) if x), platform=platform, start_utc=start,
                        t0_unix=start.timestamp() if start else None, clock=clock, extra=extra)
        return Walk(source=source, meta=meta, accel=Accelerometer(t - t0, acc, source=f"{src} (m/s^2, incl. g)"),
                    repairs=rep, **kw)


def read_phyphox_file(path, raw: bytes) -> Walk:
    """Read one phyphox CSV (a per-sensor file or "Raw Data.csv") as a :class:`Walk`."""
    s = _Streams()
    s.add(str(path), raw)
    return s.walk(str(path), str(path), None, {})


def read_phyphox_folder(c: Container, folder: str = "") -> Walk:
    """Read a phyphox export (folder or zip of per-sensor CSVs, with optional ``meta/``)."""
    s = _Streams()
    for name in SENSOR_FILES:
        n = c.find(name, folder)
        if n is None:
            continue
        if not c.read(n).strip():  # said, not skipped in silence: that stream is missing
            s.repairs.append(Repair("file", "empty-file", 1, f"{c.label(n)} is empty: no data read from it"))
            continue
        head = decode(c.label(n), c.head(n, 4096)).split("\n", 1)[0]
        if is_phyphox_header(head):
            s.add(c.label(n), c.read(n))
        else:
            s.repairs.append(Repair("file", "not-phyphox", 1, f"{c.label(n)} not read: its first line "
                                    f"{head[:40]!r} is not a phyphox header ('Time (s)', ...)"))
    src = str(c.path) + (("!" if c._sep == "!" else "/") + folder if folder else "")
    if c.find("Accelerometer.csv", folder) is None and c.find("Raw Data.csv", folder) is None:
        have = [n for n in SENSOR_FILES if c.find(n, folder) is not None]
        raise LogFormatError(src, f"Accelerometer.csv is missing from this phyphox export (it holds "
                                    f"{', '.join(have)}): every method needs the accelerometer; export it again "
                                    "with the accelerometer recorded")
    sub = f"{folder}/meta" if folder else "meta"
    tm = c.find("time.csv", sub)
    dv = c.find("device.csv", sub)
    time_meta = _time_csv(c.label(tm), c.read(tm), s.repairs) if tm else None
    device = _device_csv(c.label(dv), c.read(dv), s.repairs) if dv else {}
    return s.walk(c.path, src, time_meta, device)


def _time_csv(label, raw, repairs) -> dict | None:
    df = read_csv_text(label, raw, repairs, what="phyphox meta/time.csv")
    for need in ("event", "experiment time", "system time"):
        if need not in df.columns:
            raise LogFormatError(label, f"missing required column {need!r}", column=need)
    starts = df[df["event"].astype(str).str.strip() == "START"]
    if starts.empty:
        return None
    return {"experiment_time": float(numeric(label, starts, "experiment time")[0]),
            "system_time": float(numeric(label, starts, "system time")[0]),
            "starts": int(len(starts)),
            "text": str(starts["system time text"].iloc[0]) if "system time text" in df else ""}


def _device_csv(label, raw, repairs) -> dict:
    df = read_csv_text(label, raw, repairs, what="phyphox meta/device.csv")
    if df.shape[1] < 2:
        return {}
    return {str(k): str(v) for k, v in zip(df.iloc[:, 0], df.iloc[:, 1])}
