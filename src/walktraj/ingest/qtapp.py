"""The thesis' own Qt app log ("SensorSendFile", Qt 5.4 on an iPhone 5s), format ``"qt-app"``.

Layout: a header line ``accel_x <TAB> accel_y ... compass_z <TAB> time``, then one row per
sample with spaces around the tabs and a blank line between rows, and a last line ``STOP`` that
the app writes when logging ends. Columns and units, as Qt's sensor classes report them:

* ``accel_x/y/z``: ``QAccelerometer``, m/s^2 including gravity, in Qt's convention, which is the
  Android one and ours (a phone lying face up reads z = +9.8), also on iOS, where Qt flips and
  scales CoreMotion's g values. Checked on the thesis sample log: median (x, y, z) =
  (+0.4, +5.5, +7.7) m/s^2, z > 0 in every row, median |a| = 9.86 m/s^2, i.e. the phone held
  screen up with its top raised; iOS's raw sign would give z < 0 and y < 0 there. No sign flip.
* ``gyro_x/y/z``: ``QGyroscope``, degrees per second; converted to rad/s.
* ``compass_x/y/z``: ``QMagnetometer``, tesla; converted to µT. All three exactly 0 means the
  magnetometer had not delivered a reading yet: those rows are left out of ``walk.mag``
  (counted in ``walk.repairs``). Whether Qt returned raw or geomagnetic values is not logged
  (``calibrated=None``).
* ``time``: seconds since logging started, one clock for all three sensors. There is no absolute
  time (``meta.start_utc`` is None).

A missing ``STOP`` line means the file was cut off: reported as a repair (and a cut-off last row
is dropped, also reported).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..walk import Accelerometer, Gyroscope, Magnetometer, Metadata, Repair, Walk
from ._common import LogFormatError, clean_times, decode, drop_nan_rows, numeric, quote, require_columns

COLUMNS = ["accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z",
           "compass_x", "compass_y", "compass_z", "time"]


def is_qt_header(line: str) -> bool:
    """True when a first line looks like the Qt app's header."""
    fields = [f.strip() for f in line.split("\t")]
    return "accel_x" in fields and "time" in fields


def read_qtapp(path, raw: bytes | None = None) -> Walk:
    """Read a log of the thesis' Qt app.

    Parameters
    ----------
    path : path-like
        The ``.txt`` log (used in messages and as ``Walk.source``).
    raw : bytes, optional
        The file's content, when already read.
    """
    label = str(path)
    if raw is None:
        with open(path, "rb") as f:
            raw = f.read()
    text = decode(label, raw)
    lines = pd.Series(text.split("\n")).str.strip()
    nonblank = lines[lines != ""]
    if nonblank.empty:
        raise LogFormatError(label, "file is empty (expected the Qt app's header line)")
    header = [c.strip() for c in text.split("\n", 1)[0].split("\t")]
    repairs: list[Repair] = []
    body = nonblank.iloc[1:]
    missing_stop = not (len(body) and body.iloc[-1] == "STOP")
    if not missing_stop:
        body = body.iloc[:-1]
    else:
        repairs.append(Repair("file", "missing-stop", 1,
                              "no STOP line at the end: the log was cut off before the app stopped logging"))
    stray = body[body.str.upper() == "STOP"]
    if len(stray):
        raise LogFormatError(label, "STOP before the end of the log (expected only as the last line)",
                             line=int(stray.index[0]) + 1)
    if body.empty:
        raise LogFormatError(label, "no data rows after the header")
    # Split every row on tabs at once; a row with a different field count is malformed, except a
    # cut-off last row (no STOP), which is dropped and reported.
    cells = body.str.split(r"[ ]*\t[ ]*", regex=True, expand=True)  # spaces only: \s would eat empty cells
    nfield = body.str.count("\t") + 1
    short = nfield != len(header)
    if missing_stop and short.iloc[-1] and short.sum() == 1:
        repairs.append(Repair("file", "truncated-last-line", 1,
                              f"line {int(body.index[-1]) + 1} ends early (a write cut off); dropped"))
        cells, body, short = cells.iloc[:-1], body.iloc[:-1], short.iloc[:-1]
    if body.empty:
        raise LogFormatError(label, "no complete data row after the header")
    if short.any():
        i = int(np.flatnonzero(short.to_numpy())[0])
        raise LogFormatError(label, f"expected {len(header)} tab-separated fields, found "
                             f"{int(nfield.iloc[i])}: {quote(body.iloc[i])}", line=int(body.index[i]) + 1)
    df = cells.iloc[:, :len(header)]
    df.columns = header
    require_columns(label, df, COLUMNS, "the Qt app log")
    # index = 0-based line number, so numeric() names the file line
    col = {c: numeric(label, df, c, first_line=1) for c in COLUMNS}
    t_raw = col["time"]
    keep = clean_times(t_raw, "accel", repairs, label)
    acc, t_acc = drop_nan_rows(np.column_stack([col[f"accel_{a}"] for a in "xyz"])[keep], t_raw[keep],
                               "accel", repairs, label)
    t0 = float(t_acc[0])
    gyr, t_gyr = drop_nan_rows(np.deg2rad(np.column_stack([col[f"gyro_{a}"] for a in "xyz"])[keep]),
                               t_raw[keep], "gyro", repairs)
    mag, t_mag = drop_nan_rows(1e6 * np.column_stack([col[f"compass_{a}"] for a in "xyz"])[keep],
                               t_raw[keep], "mag", repairs)
    has_mag = ~(mag == 0).all(axis=1)
    if (~has_mag).any():
        repairs.append(Repair("mag", "no-reading-yet", int((~has_mag).sum()),
                              "rows with compass_x/y/z all 0 (magnetometer not started yet) left out of mag"))
    walk_kw = {}
    if len(t_gyr):
        walk_kw["gyro"] = Gyroscope(t_gyr - t0, gyr, source="gyro_x/y/z (QGyroscope, deg/s) -> rad/s")
    if has_mag.any():
        walk_kw["mag"] = Magnetometer(t_mag[has_mag] - t0, mag[has_mag], calibrated=None,
                                      source="compass_x/y/z (QMagnetometer, T) -> µT; raw/geo mode not logged")
    meta = Metadata(format="qt-app", app="SensorSendFile (the thesis' Qt app)",
                    clock=f"one 'time' column (s) for all sensors, t = time - {t0:g} s; "
                                          "no absolute clock in the log",
                    extra={"stop_line": not missing_stop})
    accel = Accelerometer(t_acc - t0, acc, source="accel_x/y/z (QAccelerometer, m/s^2, Android sign as ours)")
    return Walk(source=label, meta=meta, accel=accel, repairs=repairs, **walk_kw)
