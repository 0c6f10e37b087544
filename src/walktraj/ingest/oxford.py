"""Oxford step counter dataset (Salvi, Crickmore et al., EMBC 2018; CC BY 4.0), format ``"oxford"``.

Two layouts, both headerless CSV from an Android app, acceleration in m/s^2 incl. gravity with
Android's sign (ours), timestamps in nanoseconds of the phone's monotonic clock (no absolute time:
``meta.start_utc`` is None):

* Validation trace (``validation/<user>_<position>_<epoch ms>.csv``), 7 columns
  ``timestamp_ns, ax, ay, az, steps_algo, steps_groundtruth, steps_hw``, ~100 Hz, the step columns
  cumulative. The first row is all zeros (a placeholder, not a sample): dropped, reported.
  ``walk.reference_steps`` holds the time of every row where ``steps_groundtruth`` (foot pressure
  pads) increases, one entry per step counted (an increase by k gives k entries). ``steps_hw`` (the
  phone's hardware step counter) becomes ``walk.pedometer`` when it ever counts; when it is 0 in
  every row it is not a stream (``meta.extra["steps_hw"]`` says so). The app's own algorithm count
  ``steps_algo`` is kept as ``meta.extra["steps_algo_final"]``. Detected by 7 numeric columns, an
  integer first column in nanoseconds and non-decreasing integer step columns.
* Optimisation trace folder: ``accelerometer.csv`` = ``timestamp_ns, accuracy, x, y, z`` (~405 Hz on
  the Pixel; ``accuracy`` is Android's SENSOR_STATUS, 3 = high) and ``stepcounter.csv`` =
  ``timestamp_ns, foot1_pad, foot2_pad`` (0/1 pad states on the same clock); every 0 -> 1
  transition of either pad is one step in ``walk.reference_steps`` (a pad pressed in the first row is
  not counted: its press began before the log).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..walk import Accelerometer, Metadata, Pedometer, ReferenceSteps, Repair, Walk
from ._common import (Container, LogFormatError, clean_times, decode, drop_nan_rows, numeric, read_csv_text,
                      rel_seconds)

VALIDATION = ["timestamp_ns", "ax", "ay", "az", "steps_algo", "steps_groundtruth", "steps_hw"]
ACCEL = ["timestamp_ns", "accuracy", "x", "y", "z"]
STEPS = ["timestamp_ns", "foot1_pad", "foot2_pad"]


def _rows(head: bytes, n: int = 20) -> pd.DataFrame | None:
    """First complete rows of a headerless numeric CSV, or None when it is not one."""
    text = head.decode("utf-8", errors="replace")
    lines = text.split("\n")[:-1][:n] if "\n" in text else []
    if not lines:
        return None
    parts = pd.Series(lines).str.strip().str.split(",", expand=True)
    num = parts.apply(pd.to_numeric, errors="coerce")
    return None if num.isna().any().any() else num


def _is_ns(col: pd.Series) -> bool:
    """Integer nanosecond timestamps: whole numbers >= 1e9 (order is checked, and repaired, later)."""
    return bool((col >= 1e9).all() and (col == col.round()).all())


def is_oxford_validation(head: bytes) -> bool:
    """True for an Oxford validation trace: 7 numeric columns, ns timestamps, integer step counts."""
    r = _rows(head)
    if r is None or r.shape[1] != 7 or not _is_ns(r[0]):
        return False
    steps = r[[4, 5, 6]]
    first_line = head.split(b"\n", 1)[0].decode(errors="replace").split(",")
    return bool((steps == steps.round()).all().all() and all("." not in f for f in first_line[4:7] + first_line[:1]))


def is_oxford_accel(head: bytes) -> bool:
    """True for an Oxford ``accelerometer.csv``: 5 numeric columns, ns timestamps, accuracy 0..3."""
    r = _rows(head)
    return bool(r is not None and r.shape[1] == 5 and _is_ns(r[0]) and r[1].isin([0, 1, 2, 3]).all())


def is_oxford_steps(head: bytes) -> bool:
    """True for an Oxford ``stepcounter.csv``: 3 numeric columns, ns timestamps, 0/1 pad states."""
    r = _rows(head)
    return bool(r is not None and r.shape[1] == 3 and _is_ns(r[0]) and r[[1, 2]].isin([0, 1]).all().all())


def read_oxford_validation(path, raw: bytes) -> Walk:
    """Read an Oxford validation trace (7 columns) as a :class:`Walk` with reference steps."""
    label = str(path)
    repairs: list[Repair] = []
    df = read_csv_text(label, raw, repairs, what="Oxford validation CSV (7 columns)", header=None)
    if df.shape[1] != 7:
        raise LogFormatError(label, f"expected 7 columns ({', '.join(VALIDATION)}), found {df.shape[1]}", line=1)
    df.columns = VALIDATION
    col = {c: numeric(label, df, c, header_lines=0) for c in VALIDATION}
    tn = df["timestamp_ns"].to_numpy(dtype=np.int64) if pd.api.types.is_integer_dtype(df["timestamp_ns"]) \
        else col["timestamp_ns"]
    acc = np.column_stack([col["ax"], col["ay"], col["az"]])
    placeholder = (acc == 0).all(axis=1)
    if placeholder.any():
        repairs.append(Repair("accel", "zero-placeholder", int(placeholder.sum()),
                              "rows with ax = ay = az = 0 exactly (the app's initial placeholder, not a "
                              "measurement) left out of accel"))
    keep_rows = np.flatnonzero(~placeholder)
    k = keep_rows[clean_times(tn[keep_rows].astype(float), "accel", repairs, label)]
    acc_k = acc[k]
    ok = np.isfinite(acc_k).all(axis=1)
    if (~ok).any():
        repairs.append(Repair("accel", "missing-value", int((~ok).sum()), "rows with an empty axis value dropped"))
    if not ok.any():
        raise LogFormatError(label, "no accelerometer sample (every row is empty or the all-zero placeholder)")
    t0 = tn[k[ok][0]]
    t0 = int(t0) if tn.dtype.kind == "i" else float(t0)
    t_all = rel_seconds(tn, t0)
    accel = Accelerometer(t_all[k[ok]], acc_k[ok], source="ax, ay, az (m/s^2, Android sign)")
    gt = col["steps_groundtruth"]
    ref = _increments(t_all, gt, "steps_groundtruth", repairs)
    kw = {"reference_steps": ReferenceSteps(ref, source="steps_groundtruth (foot pressure pads), one per increase")}
    hw = col["steps_hw"]
    extra = {"steps_algo_final": float(col["steps_algo"][-1]), "steps_groundtruth_final": float(gt[-1])}
    if np.nanmax(hw) > 0:
        ch = np.flatnonzero(np.r_[True, np.diff(hw) != 0])
        kw["pedometer"] = Pedometer(t_all[ch], hw[ch], np.full(len(ch), np.nan))
        extra["steps_hw"] = "walk.pedometer (the phone's hardware step counter, one entry per change)"
    else:
        extra["steps_hw"] = "0 in every row: the phone's hardware step counter did not count; no pedometer stream"
    meta = Metadata(format="oxford", app="Oxford step counter", platform="android",
                    clock="timestamp_ns (phone monotonic clock, ns); t = (timestamp - first sample) / 1e9; "
                          "no absolute time", extra=extra)
    return Walk(source=label, meta=meta, accel=accel, repairs=repairs, **kw)


def _increments(t: np.ndarray, cum: np.ndarray, name: str, repairs) -> np.ndarray:
    """Times of the increases of a cumulative count, repeated by the size of each increase."""
    d = np.diff(np.nan_to_num(cum, nan=-1))
    d = np.where(np.isnan(np.diff(cum)), 0, d)
    if (d < 0).any():
        repairs.append(Repair("reference_steps", "count-decreased", int((d < 0).sum()),
                              f"{name} went down at these rows; the decreases are ignored"))
    n = np.clip(d, 0, None).astype(int)
    return np.repeat(t[1:], n)


def read_oxford_folder(c: Container, folder: str = "") -> Walk:
    """Read an Oxford optimisation trace folder (accelerometer.csv + stepcounter.csv)."""
    repairs: list[Repair] = []
    an = c.find("accelerometer.csv", folder)
    if an is None:
        raise LogFormatError(c.path, "no accelerometer.csv (expected accelerometer.csv + stepcounter.csv)")
    al = c.label(an)
    raw = c.read(an)
    if not raw.strip():
        raise LogFormatError(al, "file is empty (expected timestamp_ns, accuracy, x, y, z rows)")
    first = decode(al, raw[:200]).split("\n", 1)[0]
    if any(ch.isalpha() for ch in first.replace("e", "").replace("E", "")):
        raise LogFormatError(al, "has a header line; expected headerless rows timestamp_ns, accuracy, x, y, z", line=1)
    df = read_csv_text(al, raw, repairs, what="Oxford accelerometer.csv", header=None)
    if df.shape[1] != 5:
        raise LogFormatError(al, f"expected 5 columns ({', '.join(ACCEL)}), found {df.shape[1]}", line=1)
    df.columns = ACCEL
    tn = df["timestamp_ns"].to_numpy(dtype=np.int64) if pd.api.types.is_integer_dtype(df["timestamp_ns"]) \
        else numeric(al, df, "timestamp_ns", header_lines=0)
    acc = np.column_stack([numeric(al, df, a, header_lines=0) for a in "xyz"])
    k = clean_times(tn.astype(float), "accel", repairs, al)
    acc, tk = drop_nan_rows(acc[k], tn[k], "accel", repairs, al)
    t0 = int(tk[0]) if tk.dtype.kind == "i" else float(tk[0])
    accuracy = numeric(al, df, "accuracy", header_lines=0)
    accel = Accelerometer(rel_seconds(tk, t0), acc, source="accelerometer.csv x, y, z (m/s^2, Android sign)")
    kw = {}
    extra = {"accuracy_counts": {int(a): int(n) for a, n in zip(*np.unique(accuracy[np.isfinite(accuracy)],
                                                                          return_counts=True))}}
    sn = c.find("stepcounter.csv", folder)
    if sn is not None:
        sl = c.label(sn)
        sdf = read_csv_text(sl, c.read(sn), repairs, what="Oxford stepcounter.csv", header=None)
        if sdf.shape[1] != 3:
            raise LogFormatError(sl, f"expected 3 columns ({', '.join(STEPS)}), found {sdf.shape[1]}", line=1)
        sdf.columns = STEPS
        st = sdf["timestamp_ns"].to_numpy(dtype=np.int64) if pd.api.types.is_integer_dtype(sdf["timestamp_ns"]) \
            else numeric(sl, sdf, "timestamp_ns", header_lines=0)
        pads = np.column_stack([numeric(sl, sdf, p, header_lines=0) for p in ("foot1_pad", "foot2_pad")])
        bad = ~np.isin(pads, (0, 1))
        if bad.any():
            i = int(np.flatnonzero(bad.any(axis=1))[0])
            colname = "foot1_pad" if bad[i, 0] else "foot2_pad"
            raise LogFormatError(sl, f"expected a pad state 0 or 1, found {pads[i][int(not bad[i, 0])]:g}",
                                 line=i + 1, column=colname)
        ks = clean_times(st.astype(float), "reference_steps", repairs, sl)
        st, pads = st[ks], pads[ks]
        press = np.diff(pads, axis=0) == 1  # (n-1, 2): pad went 0 -> 1 at row i+1
        rows = np.flatnonzero(press.any(axis=1)) + 1
        times = rel_seconds(np.repeat(st[rows], press[rows - 1].sum(axis=1)), t0)
        kw["reference_steps"] = ReferenceSteps(times, source="stepcounter.csv: 0->1 transitions of foot1_pad or foot2_pad")
        extra["pad_presses"] = {"foot1": int(press[:, 0].sum()), "foot2": int(press[:, 1].sum())}
    else:
        extra["stepcounter"] = "no stepcounter.csv beside accelerometer.csv: no reference steps"
    meta = Metadata(format="oxford", app="Oxford step counter", platform="android",
                    clock="timestamp_ns (phone monotonic clock, ns), one clock for both files; "
                          "t = (timestamp - first accelerometer sample) / 1e9; no absolute time", extra=extra)
    src = str(c.path) + (("!" if c._sep == "!" else "/") + folder if folder else "")
    return Walk(source=src, meta=meta, accel=accel, repairs=repairs, **kw)
