"""Read phone logs: one :func:`load` for every supported format.

Supported formats, detected from the content (header lines, column layout), never the file name;
``walk.meta.format`` says which reader parsed a log:

* ``sensorlog-2015`` / ``sensorlog-v5``: SensorLog (iOS) CSV, plain or zipped (:mod:`.sensorlog`).
* ``qt-app``: the thesis' own Qt app log, tab-separated text ending in STOP (:mod:`.qtapp`).
* ``sensorlogger``: Sensor Logger (iOS/Android) export, zip or folder of per-sensor CSVs
  (:mod:`.sensorlogger`).
* ``phyphox``: phyphox CSV export, folder or zip of per-sensor CSVs, or one "Raw Data.csv"
  (:mod:`.phyphox`).
* ``oxford``: Oxford step counter dataset, a validation CSV or an accelerometer.csv +
  stepcounter.csv folder, with foot-pad ground-truth steps (:mod:`.oxford`).
* ``walktraj-csv``: this project's plain interchange CSV, ``walk.csv`` [+ ``gps.csv``]
  (:mod:`.plain`, documented in ``data/FORMAT.md``).

Every reader returns a :class:`walktraj.walk.Walk` in the conventions of :mod:`walktraj.walk`.
A log that cannot be read raises :class:`LogFormatError` naming the file, line or column and
what was expected; everything a reader changes is counted in ``walk.repairs``.
"""
from __future__ import annotations

import math
import os
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..walk import G0, Repair, Walk
from ._common import HEAD_BYTES, Container, LogFormatError, looks_binary, quote
from .oxford import is_oxford_accel, is_oxford_steps, is_oxford_validation, read_oxford_folder, read_oxford_validation
from .phyphox import SENSOR_FILES, is_phyphox_header, read_phyphox_file, read_phyphox_folder
from .plain import is_plain, read_plain
from .qtapp import is_qt_header, read_qtapp
from .sensorlog import is_sensorlog_header, read_sensorlog
from .sensorlogger import is_sensorlogger_header, is_sensorlogger_metadata, read_sensorlogger

__all__ = ["load", "LogFormatError", "SUPPORTED"]

#: What :func:`load` reads, as error messages list it.
SUPPORTED = ("SensorLog CSV (2015 or v5, plain or zipped)", "the thesis' Qt app log (tab-separated, ends in STOP)",
             "Sensor Logger export (zip or folder with Metadata.csv)",
             "phyphox CSV export (folder, zip or single file with \"Time (s)\" headers)",
             "Oxford step counter CSV (validation file, or accelerometer.csv + stepcounter.csv folder)",
             "walktraj-csv (walk.csv [+ gps.csv], see data/FORMAT.md)")


def _supported() -> str:
    return "supported formats: " + "; ".join(SUPPORTED)


def _head(path: Path, n: int) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def _first_line(head: bytes) -> str:
    return head.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff").rstrip("\r")


def load(path) -> Walk:
    """Load a phone log, detecting its format from its content.

    Parameters
    ----------
    path : str or os.PathLike
        A log file, a zip of one or of a per-sensor export, or a folder of per-sensor CSVs.
        ``archive.zip!member`` (as messages name members) reads one log or export folder of a
        zip that holds several.

    Returns
    -------
    Walk
        Every stream at its own rate in SI units (see :mod:`walktraj.walk`), with the repairs made.

    Raises
    ------
    LogFormatError
        When the log cannot be read; the message names the file, the line or column, and what
        was expected (for an unknown format, the supported ones).
    TypeError
        When ``path`` is not a path.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load() expects a path (str or os.PathLike), got {type(path).__name__}")
    p = Path(path)
    if not p.exists() and "!" in str(path):
        zpath, member = str(path).split("!", 1)
        if Path(zpath).is_file() and zipfile.is_zipfile(zpath):
            return drop_impossible(_load_member(Path(zpath), member))
    if not p.exists():
        raise LogFormatError(p, "no such file or folder")
    if p.is_dir():
        return drop_impossible(_load_container(Container.from_dir(p), p))
    if zipfile.is_zipfile(p):
        return drop_impossible(_load_container(Container.from_zip(p), p))
    return drop_impossible(_load_file(p, _head(p, HEAD_BYTES)))


#: The largest full-scale range of phone motion sensors: accelerometers up to 16 g, gyroscopes up
#: to 2000 degrees/s, magnetometers up to about 4900 µT (e.g. AKM's AK099xx). A reading above twice
#: that (room for a calibration offset) cannot come from the sensor: a corrupted cell.
FULL_SCALE = {"accel": 16.0 * G0, "gyro": math.radians(2000.0), "mag": 4912.0}


def drop_impossible(walk: Walk) -> Walk:
    """The walk without motion samples beyond twice :data:`FULL_SCALE` and GPS fixes off the earth
    (``|lat| > 90`` or ``|lon| > 180``), each drop reported.

    One absurd value (``1e30`` in a cell) would otherwise pass every later stage and, for
    example, swamp a filter's output; a fix off the earth (a swapped or corrupt column) would put
    the track anywhere and make invalid GPX. A corrupted cell is dropped like an empty one.
    """
    out = {}
    g = walk.gps
    if g is not None and len(g):
        off = (np.abs(g.lat) > 90) | (np.abs(g.lon) > 180)
        if off.any():
            i = int(np.flatnonzero(off)[0])
            walk.repairs.append(Repair(
                "gps", "out-of-range-fix", int(off.sum()),
                f"fixes with latitude outside -90..90 or longitude outside -180..180 dropped; "
                f"the first at t = {g.t[i]:.1f} s: {g.lat[i]:g}, {g.lon[i]:g}"))
            out["gps"] = g.select(~off)
    for name, limit in FULL_SCALE.items():
        s = getattr(walk, name)
        if s is None or not len(s):
            continue
        bad = (np.abs(s.xyz) > 2.0 * limit).any(axis=1)
        if bad.any():
            walk.repairs.append(Repair(name, "out-of-range", int(bad.sum()),
                                       f"samples beyond twice the largest full-scale range of phone sensors "
                                       f"({2.0 * limit:g} in this stream's units) dropped, the first at "
                                       f"{float(s.t[np.flatnonzero(bad)[0]]):.3f} s"))
            out[name] = s.select(~bad)
    return replace(walk, **out) if out else walk


def _check_head(label, head: bytes) -> str:
    """First line of a file, after the checks every format shares."""
    if not head.strip():
        raise LogFormatError(label, f"file is empty; {_supported()}")
    if head.startswith(b"PK\x03\x04"):
        raise LogFormatError(label, "a damaged or incomplete zip (no central directory); download or export it again")
    if looks_binary(head):
        raise LogFormatError(label, f"binary data, not a text log (first bytes {head[:8].hex(' ')}); {_supported()}")
    if b"\n" not in head and len(head) >= HEAD_BYTES:
        raise LogFormatError(label, f"first line is longer than {HEAD_BYTES} bytes (starts "
                                    f"{quote(_first_line(head[:200]), 40)}): not a log; {_supported()}", line=1)
    return _first_line(head)


def _export_kind(p: Path, line: str) -> str | None:
    """"sensorlogger" or "phyphox" when the file ``p`` (first line ``line``) is one file of a
    per-sensor export that :func:`load` reads whole, else None."""
    if is_sensorlogger_header(line) or is_sensorlogger_metadata(line):
        return "sensorlogger"
    if not line and p.suffix.lower() == ".csv":  # an empty file: its export, if its folder is one
        meta = p.parent / "Metadata.csv"
        if meta.is_file() and meta != p and is_sensorlogger_metadata(_first_line(_head(meta, 4096))):
            return "sensorlogger"
    if is_phyphox_header(line) and p.name in SENSOR_FILES[:4]:
        acc = p.parent / "Accelerometer.csv"
        if acc.is_file() and is_phyphox_header(_first_line(_head(acc, 4096))):
            return "phyphox"
    return None


def export_folder(path) -> Path | None:
    """The folder of the per-sensor export that ``path`` is one file of (which :func:`load`
    reads whole), or None (not such a file, or unreadable: :func:`load` says why)."""
    p = Path(path)
    try:
        if not p.is_file():
            return None
        return p.parent if _export_kind(p, _first_line(_head(p, 4096))) else None
    except OSError:
        return None


def _whole_export(walk: Walk, p: Path) -> Walk:
    """Say that one file given of a per-sensor export was read as the whole export it belongs to."""
    walk.meta.extra["read_as"] = (f"{p.name} is one file of the {walk.meta.format} export in {p.parent}: "
                                  "the whole export was read")
    return walk


def _load_file(p: Path, head: bytes) -> Walk:
    # an empty file of a Sensor Logger export (Annotation.csv without annotations) is read as the
    # export below, like its siblings; any other empty file is refused by _check_head
    line = "" if not head.strip() and _export_kind(p, "") else _check_head(p, head)
    if is_sensorlog_header(line):
        return read_sensorlog(p)
    if is_qt_header(line):
        return read_qtapp(p)
    if is_plain(head):
        return read_plain(Container.from_files(p.parent, [p.name, "gps.csv"]), p.name)
    kind = _export_kind(p, line)
    if kind == "sensorlogger":
        # one file of a Sensor Logger export: its siblings belong to it (gravity, metadata ...)
        return _whole_export(read_sensorlogger(Container.from_dir(p.parent), ""), p)
    if kind == "phyphox":
        # a per-sensor file of a phyphox export: the export it belongs to (as for Sensor Logger)
        names = [*SENSOR_FILES, "meta/time.csv", "meta/device.csv"]
        return _whole_export(read_phyphox_folder(Container.from_files(p.parent, names), ""), p)
    if is_phyphox_header(line):
        return read_phyphox_file(p, p.read_bytes())
    if is_oxford_validation(head):
        return read_oxford_validation(p, p.read_bytes())
    if is_oxford_accel(head) or is_oxford_steps(head):
        return read_oxford_folder(Container.from_files(p.parent, ["accelerometer.csv", "stepcounter.csv"]), "")
    if "loggingTime" in line and "location" in line:  # SensorLog with the motion sensors switched off
        raise LogFormatError(p, "a SensorLog CSV without accelerometer columns (accelerometerAccelerationX ...): "
                                "every method needs the accelerometer; record with it switched on", line=1)
    raise LogFormatError(p, f"unknown log format (first line {quote(line)}); {_supported()}", line=1)


def _load_member(z: Path, member: str) -> Walk:
    """One log file, or one export folder, of a zip (``archive.zip!member``)."""
    c = Container.from_zip(z)
    folder = member.strip("/")
    names = [n for n in c.names if n == member] or [n for n in c.names if n.startswith(folder + "/")]
    if not names:
        listed = ", ".join(c.names[:8]) + (" ..." if len(c.names) > 8 else "")
        raise LogFormatError(f"{z}!{member}", f"no such file or folder in the zip (it holds: {listed or 'nothing'})")
    c.names = names
    return _load_container(c, z)


def _read_sensorlog_member(p: Path, name: str) -> Walk:
    """A SensorLog CSV inside a zip, read from the member as it unzips (no copy of it in memory)."""
    with zipfile.ZipFile(p) as z, z.open(name) as f:
        return read_sensorlog(p, f, name=name)


def _load_container(c: Container, p: Path) -> Walk:
    """A folder or zip: one per-sensor export, or one log file inside (or, for a folder, one zip).

    Every log found is a candidate; more than one is ambiguous and refused, naming them.
    """
    kind = "zip" if c._sep == "!" else "folder"
    cands: dict[str, object] = {}  # where -> loader, in order found

    def base(n):
        return n.rsplit("/", 1)[-1].lower()

    def claim(folder, what, loader):
        key = f"{folder or '.'}/ ({what})"
        if not any(k.split("/ (")[0] == (folder or ".") for k in cands):
            cands[key] = loader

    for n in c.names:
        b, folder = base(n), c.folder_of(n)
        if folder.rsplit("/", 1)[-1] == "meta":
            continue  # phyphox's meta/ belongs to the export above it
        if b == "metadata.csv" and is_sensorlogger_metadata(_first_line(c.head(n))):
            claim(folder, "Sensor Logger", lambda f=folder: read_sensorlogger(c, f))
        elif b in ("accelerometer.csv", "totalacceleration.csv"):
            head = c.head(n, HEAD_BYTES)
            line = _first_line(head)
            if is_sensorlogger_header(line):
                claim(folder, "Sensor Logger", lambda f=folder: read_sensorlogger(c, f))
            elif is_phyphox_header(line):
                claim(folder, "phyphox", lambda f=folder: read_phyphox_folder(c, f))
            elif is_oxford_accel(head):
                claim(folder, "Oxford", lambda f=folder: read_oxford_folder(c, f))
        elif b in ("gyroscope.csv", "magnetometer.csv", "raw data.csv") and is_phyphox_header(_first_line(c.head(n))):
            claim(folder, "phyphox", lambda f=folder: read_phyphox_folder(c, f))
        elif b == "walk.csv" and is_plain(c.head(n, HEAD_BYTES)):
            claim(folder, "walktraj-csv", lambda m=n: read_plain(c, m))
    claimed = {k.split("/ (")[0] for k in cands}
    # single log files (SensorLog zips hold one CSV) outside the exports found
    for n in c.names:
        if (c.folder_of(n) or ".") in claimed or not n.lower().endswith((".csv", ".txt")):
            continue
        head = c.head(n, HEAD_BYTES)
        if not head.strip() or looks_binary(head):
            continue
        line = _first_line(head)
        if is_sensorlog_header(line):
            if kind == "zip":
                cands[n] = lambda m=n: _read_sensorlog_member(p, m)
            else:
                cands[n] = lambda m=n: read_sensorlog(p / m)
        elif is_qt_header(line):
            cands[n] = lambda m=n: read_qtapp(c.label(m), c.read(m))
        elif is_oxford_validation(head):
            cands[n] = lambda m=n: read_oxford_validation(c.label(m), c.read(m))
    if len(cands) > 1:
        names = [k.replace("/ (", " (") for k in cands]
        how = f"'{p}!{names[0].split(' (')[0].rstrip('/')}'" if kind == "zip" else f"'{p / names[0].split(' (')[0].rstrip('/')}'"
        raise LogFormatError(p, f"{kind} holds {len(cands)} logs ({', '.join(names[:6])}"
                                f"{' ...' if len(names) > 6 else ''}); load one of them, e.g. {how}")
    if cands:
        return next(iter(cands.values()))()
    zips = [n for n in c.names if n.lower().endswith(".zip")] if kind == "folder" else []
    if len(zips) == 1 and zipfile.is_zipfile(p / zips[0]):
        return load(p / zips[0])  # a folder holding one exported zip
    listed = ", ".join(c.names[:8]) + (" ..." if len(c.names) > 8 else "")
    raise LogFormatError(p, f"{kind} holds no log of a known format (files: {listed or 'none'}); {_supported()}")
