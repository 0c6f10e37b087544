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

import os
import zipfile
from pathlib import Path

from ..walk import Walk
from ._common import HEAD_BYTES, Container, LogFormatError, looks_binary, quote
from .oxford import is_oxford_accel, is_oxford_steps, is_oxford_validation, read_oxford_folder, read_oxford_validation
from .phyphox import is_phyphox_header, read_phyphox_file, read_phyphox_folder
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


def _first_line(head: bytes) -> str:
    return head.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff").rstrip("\r")


def load(path) -> Walk:
    """Load a phone log, detecting its format from its content.

    Parameters
    ----------
    path : str or os.PathLike
        A log file, a zip of one or of a per-sensor export, or a folder of per-sensor CSVs.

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
    if not p.exists():
        raise LogFormatError(p, "no such file or folder")
    if p.is_dir():
        return _load_container(Container.from_dir(p), p)
    if zipfile.is_zipfile(p):
        return _load_container(Container.from_zip(p), p)
    with open(p, "rb") as f:
        head = f.read(HEAD_BYTES)
    return _load_file(p, head)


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


def _load_file(p: Path, head: bytes) -> Walk:
    line = _check_head(p, head)
    if is_sensorlog_header(line):
        return read_sensorlog(p)
    if is_qt_header(line):
        return read_qtapp(p)
    if is_plain(head):
        return read_plain(Container.from_files(p.parent, [p.name, "gps.csv"]), p.name)
    if is_sensorlogger_header(line) or is_sensorlogger_metadata(line):
        # one file of a Sensor Logger export: its siblings belong to it (gravity, metadata ...)
        return read_sensorlogger(Container.from_dir(p.parent), "")
    if is_phyphox_header(line):
        return read_phyphox_file(p, p.read_bytes())
    if is_oxford_validation(head):
        return read_oxford_validation(p, p.read_bytes())
    if is_oxford_accel(head) or is_oxford_steps(head):
        return read_oxford_folder(Container.from_files(p.parent, ["accelerometer.csv", "stepcounter.csv"]), "")
    raise LogFormatError(p, f"unknown log format (first line {quote(line)}); {_supported()}", line=1)


def _load_container(c: Container, p: Path) -> Walk:
    """A folder or zip: a per-sensor export, or one log file inside."""
    kind = "zip" if c._sep == "!" else "folder"
    meta = c.find("Metadata.csv")
    if meta and is_sensorlogger_metadata(_first_line(c.head(meta))):
        return read_sensorlogger(c, c.folder_of(meta))
    for name in ("Accelerometer.csv", "TotalAcceleration.csv"):
        m = c.find(name)
        if m and is_sensorlogger_header(_first_line(c.head(m))):
            return read_sensorlogger(c, c.folder_of(m))
    for name in ("Accelerometer.csv", "Gyroscope.csv", "Magnetometer.csv", "Raw Data.csv"):
        m = c.find(name)
        if m and is_phyphox_header(_first_line(c.head(m))):
            return read_phyphox_folder(c, c.folder_of(m))
    acc = c.find("accelerometer.csv")
    if acc and is_oxford_accel(c.head(acc, HEAD_BYTES)):
        return read_oxford_folder(c, c.folder_of(acc))
    plain = c.find("walk.csv")
    if plain and is_plain(c.head(plain, HEAD_BYTES)):
        return read_plain(c, plain)
    # one log file inside (SensorLog zips hold one CSV); several logs are ambiguous
    found = []
    for name in c.names:
        if not name.lower().endswith((".csv", ".txt")):
            continue
        head = c.head(name, HEAD_BYTES)
        if not head.strip() or looks_binary(head):
            continue
        line = _first_line(head)
        if is_sensorlog_header(line) or is_qt_header(line) or is_oxford_validation(head):
            found.append((name, line, head))
    if len(found) > 1:
        raise LogFormatError(p, f"{kind} holds {len(found)} logs ({', '.join(n for n, _, _ in found[:6])}"
                                f"{' ...' if len(found) > 6 else ''}); load one of them")
    if found:
        name, line, head = found[0]
        if is_sensorlog_header(line):
            import io

            return read_sensorlog(p, io.BytesIO(c.read(name)), name=name) if kind == "zip" \
                else read_sensorlog(p / name)
        if is_qt_header(line):
            return read_qtapp(c.label(name), c.read(name))
        return read_oxford_validation(c.label(name), c.read(name))
    listed = ", ".join(c.names[:8]) + (" ..." if len(c.names) > 8 else "")
    raise LogFormatError(p, f"{kind} holds no log of a known format (files: {listed or 'none'}); {_supported()}")

