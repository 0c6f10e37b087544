"""The project's plain interchange CSV, format ``"walktraj-csv"`` (also described in ``data/FORMAT.md``).

For users of loggers this package does not read: write this, and every chapter can use the log.

``walk.csv`` (required)::

    # start_utc=2015-05-21T03:11:03.143531+00:00
    # mag_calibrated=false
    time_s,ax,ay,az,gx,gy,gz,mx,my,mz
    0.0,0.12,5.51,8.02,0.01,-0.02,0.00,-23.1,81.2,46.9
    0.058,0.10,5.49,8.05,,,,,,

* Optional comment lines first, ``# key=value``: ``start_utc`` (ISO 8601 UTC time of ``time_s = 0``),
  ``mag_calibrated`` (true/false), ``device``, ``platform``, ``app``; other keys go to ``meta.extra``.
* Header: ``time_s,ax,ay,az`` then optionally ``gx,gy,gz`` and/or ``mx,my,mz``, in any order.
* Units and signs are this project's (:mod:`walktraj.walk`): time in s, acceleration specific force
  in m/s^2 with gravity (+9.81 on z face up), angular rate rad/s, magnetic field µT.
* Sensors need not share timestamps: a row may leave a sensor's three cells empty where it has no
  sample at that time. Each stream is the rows where its three cells are filled; a row with only
  some of a sensor's cells filled is an error. Nothing is resampled.
* ``t`` in the walk is ``time_s`` minus the first accelerometer ``time_s`` (``start_utc`` moves with it).

``gps.csv`` (optional, beside ``walk.csv``, same time base)::

    time_s,lat,lon,alt_m,speed_mps,course_deg,h_acc_m
    -0.892,-33.888,151.187,40.1,1.2,87.0,5.0

``lat, lon`` WGS84 degrees (required), ``alt_m`` m, ``speed_mps`` m/s, ``course_deg`` degrees clockwise
from true north, ``h_acc_m`` m; empty cell = unknown (NaN). :func:`load` accepts ``walk.csv`` or its folder.
"""
from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from ..walk import GPS, Accelerometer, Gyroscope, Magnetometer, Metadata, Repair, Walk
from ._common import HEAD_BYTES, Container, LogFormatError, clean_times, numeric, read_csv_text, require_columns

REQUIRED = ["time_s", "ax", "ay", "az"]
GROUPS = {"accel": ["ax", "ay", "az"], "gyro": ["gx", "gy", "gz"], "mag": ["mx", "my", "mz"]}
GPS_REQUIRED = ["time_s", "lat", "lon"]
GPS_OPTIONAL = ["alt_m", "speed_mps", "course_deg", "h_acc_m"]


def _split_comments(text: str) -> tuple[dict[str, str], int]:
    """``# key=value`` lines at the top, and how many lines they take."""
    meta: dict[str, str] = {}
    n = 0
    for line in text.split("\n", 50)[:50]:  # metadata lines only, a handful at most
        s = line.strip()
        if not s.startswith("#"):
            break
        n += 1
        k, _, v = s[1:].partition("=")
        if k.strip():
            meta[k.strip()] = v.strip()
    return meta, n


def is_plain(head: bytes) -> bool:
    """True when a file starts (after ``#`` lines) with a walktraj-csv header (``time_s`` then ax/ay/az ...)."""
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff")
    _, n = _split_comments(text)
    lines = text.split("\n", n + 1)
    if len(lines) <= n:
        return False
    cols = [c.strip() for c in lines[n].rstrip("\r").split(",")]
    # time_s first and any of ax, ay, az: a walktraj-csv (a missing axis is then reported by name)
    return cols[0] == "time_s" and any(c in cols for c in REQUIRED[1:])


def read_plain(c: Container, walk_name: str) -> Walk:
    """Read ``walk.csv`` (and ``gps.csv`` beside it) from a folder or zip.

    Parameters
    ----------
    c : Container
    walk_name : str
        Path of ``walk.csv`` inside ``c``.
    """
    label = c.label(walk_name)
    raw = c.read(walk_name)
    repairs: list[Repair] = []
    info, ncomment = _split_comments(raw[:HEAD_BYTES].decode("utf-8", errors="replace").lstrip("\ufeff"))
    df = read_csv_text(label, raw, repairs, what="walktraj-csv walk.csv", comment=None,
                       header=ncomment)  # header row after the comment lines
    require_columns(label, df, REQUIRED, "walktraj-csv walk.csv")
    for name, cols in GROUPS.items():
        present = [x for x in cols if x in df.columns]
        if present and len(present) < 3:
            missing = [x for x in cols if x not in df.columns][0]
            raise LogFormatError(label, f"has {', '.join(present)} but not {missing!r} (a sensor needs all three)",
                                 column=missing)
    if df.empty:
        raise LogFormatError(label, "no data rows after the header", line=ncomment + 2)
    known_cols = set(REQUIRED) | {c for cols in GROUPS.values() for c in cols}
    extra = [str(c) for c in df.columns if c not in known_cols]
    if extra:
        repairs.append(Repair("file", "unknown-column", len(extra),
                              f"columns walktraj-csv does not define, not read: {', '.join(extra[:6])}"))
    cal = info.get("mag_calibrated", "").lower()
    if cal not in ("", "true", "false"):
        line = 1 + next(i for i, ln in enumerate(raw.decode("utf-8", "replace").split("\n")) if "mag_calibrated" in ln)
        raise LogFormatError(label, f"expected mag_calibrated=true or false, found {info['mag_calibrated'][:40]!r}",
                             line=line)
    hl = ncomment + 1
    t_raw = numeric(label, df, "time_s", header_lines=hl)
    tmiss = ~np.isfinite(t_raw)
    if tmiss.any():
        i = int(np.flatnonzero(tmiss)[0])
        raise LogFormatError(label, "expected a time, found an empty cell", line=i + hl + 1, column="time_s")
    streams = {}
    for name, cols in GROUPS.items():
        if cols[0] not in df.columns:
            continue
        xyz = np.column_stack([numeric(label, df, x, header_lines=hl) for x in cols])
        filled = np.isfinite(xyz)
        partial = filled.any(axis=1) & ~filled.all(axis=1)
        if partial.any():
            i = int(np.flatnonzero(partial)[0])
            empty = cols[int(np.flatnonzero(~filled[i])[0])]
            raise LogFormatError(label, f"{name} cells partly empty (expected all of {', '.join(cols)} or none)",
                                 line=i + hl + 1, column=empty)
        rows = np.flatnonzero(filled.all(axis=1))
        if len(rows) == 0:
            if name == "accel":
                raise LogFormatError(label, "no row has ax, ay, az filled", column="ax")
            continue
        k = rows[clean_times(t_raw[rows], name, repairs, label)]
        streams[name] = (t_raw[k], xyz[k])
    t0 = float(streams["accel"][0][0])
    kw = {}
    if "gyro" in streams:
        kw["gyro"] = Gyroscope(streams["gyro"][0] - t0, streams["gyro"][1], source="walk.csv gx, gy, gz (rad/s)")
    if "mag" in streams:
        kw["mag"] = Magnetometer(streams["mag"][0] - t0, streams["mag"][1], source="walk.csv mx, my, mz (µT)",
                                 calibrated=True if cal == "true" else False if cal == "false" else None)
    folder = c.folder_of(walk_name)
    gn = c.find("gps.csv", folder)
    if gn is not None:
        kw["gps"] = _read_gps(c.label(gn), c.read(gn), t0, repairs)
    start = None
    if info.get("start_utc"):
        try:
            start = datetime.fromisoformat(info["start_utc"].replace("Z", "+00:00"))
        except ValueError:
            raise LogFormatError(label, f"expected an ISO 8601 time after start_utc=, found {info['start_utc'][:40]!r}",
                                 line=1) from None
        if start.tzinfo is None:
            start = start.replace(tzinfo=timezone.utc)
        start = start.astimezone(timezone.utc) + timedelta(seconds=t0)
    known = {"start_utc", "mag_calibrated", "device", "platform", "app"}
    meta = Metadata(format="walktraj-csv", app=info.get("app", ""), device=info.get("device", ""),
                    platform=info.get("platform", ""), start_utc=start,
                    t0_unix=start.timestamp() if start else None,
                    clock=f"time_s of walk.csv{' and gps.csv' if gn else ''}; t = time_s - {t0:g} s",
                    extra={k: v for k, v in info.items() if k not in known})
    accel = Accelerometer(streams["accel"][0] - t0, streams["accel"][1], source="walk.csv ax, ay, az (m/s^2)")
    return Walk(source=label, meta=meta, accel=accel, repairs=repairs, **kw)


def _read_gps(label, raw, t0, repairs) -> GPS:
    df = read_csv_text(label, raw, repairs, what="walktraj-csv gps.csv")
    require_columns(label, df, GPS_REQUIRED, "walktraj-csv gps.csv")
    t = numeric(label, df, "time_s")
    k = clean_times(t, "gps", repairs, label)
    v = {c: (numeric(label, df, c)[k] if c in df.columns else np.full(len(k), np.nan))
         for c in ["lat", "lon", *GPS_OPTIONAL]}
    ok = np.isfinite(v["lat"]) & np.isfinite(v["lon"])
    if (~ok).any():
        repairs.append(Repair("gps", "invalid-fix", int((~ok).sum()), "gps.csv rows without lat/lon dropped"))
    return GPS(t[k][ok] - t0, v["lat"][ok], v["lon"][ok], v["alt_m"][ok], v["speed_mps"][ok],
               v["course_deg"][ok], v["h_acc_m"][ok], np.full(int(ok.sum()), np.nan))


@dataclass
class PlainWritten:
    """What :func:`write_plain` wrote.

    Attributes
    ----------
    walk_csv, gps_csv : Path or None
    skipped : list of str
        Streams of the walk the format has no place for (heading, pedometer, attitude,
        reference_steps, GPS vertical accuracy), so not written.
    """

    walk_csv: Path
    gps_csv: Path | None
    skipped: list[str]


def write_plain(walk: Walk, folder) -> PlainWritten:
    """Write a walk as walktraj-csv: ``folder/walk.csv`` and, with GPS, ``folder/gps.csv``.

    Accelerometer, gyroscope and magnetometer rows are merged on their timestamps (a sensor's cells
    left empty where it has no sample), so :func:`walktraj.load` gives the same samples back.

    Parameters
    ----------
    walk : Walk
    folder : path-like
        Created if needed.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    for name, cols in GROUPS.items():
        s = getattr(walk, name)
        if s is None:
            continue
        frames.append(pd.DataFrame(s.xyz, columns=cols, index=pd.Index(s.t, name="time_s")))
    df = pd.concat(frames, axis=1).sort_index()  # outer join on time: empty cells where a sensor has none
    lines = []
    if walk.meta.start_utc is not None:
        lines.append(f"# start_utc={walk.meta.start_utc.astimezone(timezone.utc).isoformat()}")
    if walk.mag is not None and walk.mag.calibrated is not None:
        lines.append(f"# mag_calibrated={str(walk.mag.calibrated).lower()}")
    for key in ("device", "platform", "app"):
        v = getattr(walk.meta, key)
        if v:
            lines.append(f"# {key}={v}")
    lines.append(f"# source_format={walk.meta.format}")
    wpath = out / "walk.csv"
    with open(wpath, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
        df.to_csv(f, float_format="%.17g", lineterminator="\n")
    gpath = None
    if walk.gps is not None:
        g = walk.gps
        gdf = pd.DataFrame({"time_s": g.t, "lat": g.lat, "lon": g.lon, "alt_m": g.alt_m, "speed_mps": g.speed_mps,
                            "course_deg": g.course_deg, "h_acc_m": g.h_acc_m})
        gpath = out / "gps.csv"
        gdf.to_csv(gpath, index=False, float_format="%.17g", lineterminator="\n")
    skipped = [n for n in ("heading", "pedometer", "attitude", "reference_steps") if getattr(walk, n) is not None]
    if walk.gps is not None and np.isfinite(walk.gps.v_acc_m).any():
        skipped.append("gps.v_acc_m")
    return PlainWritten(wpath, gpath, skipped)
