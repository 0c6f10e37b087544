"""Read phone logs: one :func:`load` for every supported format.

Supported formats (detected from the content, not the file name):

* SensorLog CSV, 2015 and v5 header styles, plain or zipped (:mod:`.sensorlog`)

Every reader returns a :class:`walktraj.walk.Walk`; see that module for units and conventions.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

from ..walk import Walk
from ._common import LogFormatError
from .sensorlog import is_sensorlog_header, read_sensorlog

__all__ = ["load", "LogFormatError"]


def _first_line(raw: bytes) -> str:
    return raw.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff")


def load(path) -> Walk:
    """Load a phone log, detecting its format.

    Parameters
    ----------
    path : path-like
        A CSV/text file, a zip of one, or a folder of per-sensor CSVs.

    Raises
    ------
    LogFormatError
        When the file cannot be read; the message names the file, line or column, and what
        was expected.
    """
    p = Path(path)
    if not p.exists():
        raise LogFormatError(p, "no such file or folder")
    if p.is_dir():
        raise LogFormatError(p, "folder logs are not supported yet")
    if zipfile.is_zipfile(p):
        return _load_zip(p)
    with open(p, "rb") as f:
        head = f.read(65536)
    if not head.strip():
        raise LogFormatError(p, "file is empty")
    line = _first_line(head)
    if is_sensorlog_header(line):
        return read_sensorlog(p)
    raise LogFormatError(p, f"unknown log format (first line {line[:80]!r}); expected one of: SensorLog CSV")


def _load_zip(p: Path) -> Walk:
    with zipfile.ZipFile(p) as z:
        members = [i for i in z.infolist() if not i.is_dir()]
        csvs = [i for i in members if i.filename.lower().endswith(".csv")]
        for info in csvs:
            with z.open(info) as f:
                line = _first_line(f.read(65536))
            if is_sensorlog_header(line):
                with z.open(info) as f:
                    return read_sensorlog(p, io.BytesIO(f.read()), name=info.filename)
    raise LogFormatError(p, "zip holds no log of a known format")
