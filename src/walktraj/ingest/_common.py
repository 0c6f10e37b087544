"""Shared helpers of the readers: clear errors, numeric checks, timestamp repairs."""
from __future__ import annotations

import io
import re
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..walk import Repair


class LogFormatError(ValueError):
    """A log cannot be read. The message names the file, the line or column, and what was expected."""

    def __init__(self, path, message: str, line: int | None = None, column: str | None = None):
        self.path = str(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {message}")


def require_columns(path, df: pd.DataFrame, required, what: str = "") -> None:
    """Raise :class:`LogFormatError` naming the first missing column."""
    missing = [c for c in required if c not in df.columns]
    if missing and len(df.columns) == 1:
        # the whole header came out as one field: another separator
        seps = [c for c in (";", "\t", "|", ",") if c in str(df.columns[0])]
        if seps:
            raise LogFormatError(path, f"the header is one field: its fields are separated by {seps[0]!r}, "
                                 f"expected ','{' for ' + what if what else ''}", line=1)
    dups = {m.group(1) for c in map(str, df.columns) if (m := re.fullmatch(r"(.+)\.\d+", c)) and m.group(1) in df.columns}
    if dups:
        # pandas renames a repeated column "x" to "x.1"
        raise LogFormatError(path, f"column {sorted(dups)[0]!r} appears twice in the header", column=sorted(dups)[0])
    if missing:
        raise LogFormatError(
            path,
            f"missing required column {missing[0]!r}{' for ' + what if what else ''}"
            f" (expected columns include {', '.join(map(repr, required))})",
            column=missing[0],
        )


def numeric(path, df: pd.DataFrame, column: str, header_lines: int = 1, first_line: int | None = None) -> np.ndarray:
    """Column as float64; a non-numeric cell raises an error naming its line and value.

    Parameters
    ----------
    header_lines : int
        Lines before the first data row in the file (to turn row numbers into line numbers).
    first_line : int, optional
        File line number of ``df``'s first row, overriding ``header_lines``.
    """
    s = df[column]
    if pd.api.types.is_numeric_dtype(s):
        return s.to_numpy(dtype=float, copy=True)
    v = pd.to_numeric(s, errors="coerce")
    bad = v.isna() & s.notna() & (s.astype(str).str.strip() != "")
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        start = first_line if first_line is not None else header_lines + 1
        line = _line_of(df, i, start)
        raise LogFormatError(path, f"expected a number, found {str(s.iloc[i])[:40]!r}", line=line, column=column)
    return v.to_numpy(dtype=float, copy=True)


def _line_of(df: pd.DataFrame, i: int, start: int) -> int:
    """File line of positional row ``i`` (rows keep their original index where readers set it)."""
    idx = df.index[i]
    return int(idx) + start if isinstance(idx, (int, np.integer)) else i + start


def drop_truncated_last_row(path, df: pd.DataFrame, required, repairs: list[Repair], header_lines: int = 1) -> pd.DataFrame:
    """A last row with required cells empty, where the row before is complete, is a cut-off write.

    It is removed and the removal reported as a repair.
    """
    if len(df) < 2:
        return df
    req = [c for c in required if c in df.columns]
    last_missing = df[req].iloc[-1].isna().any()
    prev_complete = not df[req].iloc[-2].isna().any()
    if last_missing and prev_complete:
        line = _line_of(df, len(df) - 1, header_lines + 1)
        repairs.append(Repair("file", "truncated-last-line", 1,
                              f"line {line} of {Path(path).name} ends early (a write cut off); dropped"))
        return df.iloc[:-1]
    return df


def clean_times(t: np.ndarray, stream: str, repairs: list[Repair], path=None) -> np.ndarray:
    """Indices that keep a stream's timestamps strictly increasing, with the repairs reported.

    Duplicate timestamps (the same sample written twice) keep their first row. Rows out of order
    are dropped, as few as two vectorised rules allow: either every row that goes back before an
    earlier row (right after a clock step back), or every row that lies after a later row (right
    for one row written with a wrong, far-ahead time, which the first rule would follow by
    dropping every good row until the clock caught up with it); whichever keeps more rows. NaN
    timestamps are dropped. Each is counted.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Raw timestamps (s).

    Returns
    -------
    ndarray of int
        Row indices to keep.
    """
    finite = np.isfinite(t)
    if not finite.all():
        repairs.append(Repair(stream, "missing-timestamp", int((~finite).sum()),
                              "rows without a timestamp dropped"))
    idx = np.flatnonzero(finite)
    tt = t[idx]
    if len(tt) == 0:
        if path is not None:
            raise LogFormatError(path, f"stream {stream!r} has no valid timestamps")
        return idx
    prev_max = np.maximum.accumulate(np.concatenate([[-np.inf], tt[:-1]]))
    dup = tt == prev_max
    if dup.any():
        repairs.append(Repair(stream, "duplicate-timestamp", int(dup.sum()),
                              "rows repeating an earlier timestamp dropped (first kept)"))
    # rule 1: below the maximum so far; rule 2: above the minimum of the rows after it
    back = tt < prev_max
    next_min = np.minimum.accumulate(np.concatenate([tt[1:], [np.inf]])[::-1])[::-1]
    ahead = (tt > next_min) & ~dup
    if back.any():
        kept = idx[~(dup | ahead)]
        # what is left can still repeat a time (a dropped row stood between equal ones)
        rep = np.r_[False, np.diff(t[kept]) <= 0]
        n_ahead = int(ahead.sum() + rep.sum())
        if n_ahead < back.sum():
            first = float(tt[np.flatnonzero(ahead)[0]]) if ahead.any() else float("nan")
            repairs.append(Repair(stream, "backwards-timestamp", n_ahead,
                                  f"rows written with a time ahead of the rows after them dropped (the first "
                                  f"stamped {first:.3f} s on the log's clock); dropping the rows that go back "
                                  f"instead would have cost {int(back.sum())}"))
            return kept[~rep]
        repairs.append(Repair(stream, "backwards-timestamp", int(back.sum()),
                              "rows whose timestamp goes back before an earlier row dropped"))
    return idx[~(dup | back)]


def collapse_repeats(t: np.ndarray, stream: str = "", repairs: list[Repair] | None = None) -> np.ndarray:
    """Row indices of the first row of each run of one timestamp (finite only), in time order.

    For loggers that repeat the last GPS fix or heading on every row: one row per real update.
    Updates out of time order (two logs joined, say) are dropped by :func:`clean_times`, counted
    in ``repairs`` when given, not sorted in among the others.
    """
    ok = np.flatnonzero(np.isfinite(t))
    tt = t[ok]
    runs = ok[np.r_[True, tt[1:] != tt[:-1]]] if len(ok) else ok
    return runs[clean_times(t[runs], stream, repairs if repairs is not None else [])]


# --- reading text safely -------------------------------------------------------------------

#: Longest excerpt of file content any error message quotes (characters).
QUOTE_MAX = 60
#: Bytes read to detect a format; a first line longer than this is not a known log.
HEAD_BYTES = 65536


def quote(text, limit: int = QUOTE_MAX) -> str:
    """``repr`` of a piece of file content, cut to ``limit`` characters (huge lines stay out of messages)."""
    s = str(text)
    return repr(s[:limit] + "...") if len(s) > limit else repr(s)


def looks_binary(head: bytes) -> bool:
    """True for content that is not text: NUL bytes, or many control bytes, in the first block."""
    if not head:
        return False
    if b"\x00" in head[:8192]:
        return True
    b = np.frombuffer(head[:8192], dtype=np.uint8)
    ctrl = (b < 32) & ~np.isin(b, (9, 10, 12, 13))
    return bool(ctrl.mean() > 0.05)


def decode(path, raw: bytes) -> str:
    """Bytes as text (UTF-8, BOM removed); undecodable bytes raise an error naming the line."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        try:
            return raw.decode("latin-1")  # old exports (phyphox's "°", "µ") may be Latin-1
        except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes every byte
            raise LogFormatError(path, "not UTF-8 text", line=line) from None


def truncated_tail(text: str, sep: str | None, header_index: int = 0) -> bool:
    """True when the last line has no newline and fewer fields than the first (a write cut off).

    Parameters
    ----------
    sep : str or None
        Field separator; None for runs of whitespace.
    """
    if not text or text.endswith("\n"):
        return False
    lines = text.rstrip("\r").rsplit("\n", 1)
    if len(lines) < 2:
        return False
    last = lines[1].strip()
    header = text.split("\n", header_index + 1)[header_index]

    def nfields(s):
        return len(s.split(sep)) if sep is not None else len(s.split())

    return 0 < nfields(last) < nfields(header) or (last != "" and nfields(last) == 0)


class Container:
    """The files of a folder or a zip, addressed by their path inside it ("a/b.csv").

    Readers of per-sensor exports (Sensor Logger, phyphox, Oxford) read from either the same way.
    """

    def __init__(self, path, names, reader, sep: str):
        self.path = Path(path)
        self.names = sorted(names)
        self._reader = reader
        self._sep = sep

    @classmethod
    def from_dir(cls, path) -> "Container":
        """A folder's files and those of its direct subfolders (phyphox's ``meta/``)."""
        root = Path(path)
        names = []
        for p in root.iterdir():
            if p.is_file():
                names.append(p.name)
            elif p.is_dir():
                names += [f"{p.name}/{q.name}" for q in p.iterdir() if q.is_file()]
        return cls(root, names, _file_reader(root), "/")

    @classmethod
    def from_files(cls, root, names) -> "Container":
        """Named files of a folder (those that exist)."""
        root = Path(root)
        return cls(root, [n for n in names if (root / n).is_file()], _file_reader(root), "/")

    @classmethod
    def from_zip(cls, path) -> "Container":
        import zipfile

        try:
            with zipfile.ZipFile(path) as z:
                names = [i.filename for i in z.infolist() if not i.is_dir()
                         and not i.filename.startswith("__MACOSX/")]
        except zipfile.BadZipFile as e:
            raise LogFormatError(path, f"not a readable zip ({e})") from None

        def read(n, size=-1):
            with zipfile.ZipFile(path) as z, z.open(n) as f:
                return f.read(size)

        return cls(path, names, read, "!")

    def label(self, name: str) -> str:
        """How messages name a member: ``folder/name`` or ``archive.zip!name``."""
        return f"{self.path}{self._sep}{name}"

    def read(self, name: str) -> bytes:
        return self._reader(name)

    def head(self, name: str, n: int = 4096) -> bytes:
        """The first ``n`` bytes of a member (without reading or unzipping the rest)."""
        return self._reader(name, n)

    def find(self, basename: str, folder: str | None = None) -> str | None:
        """Member named ``basename`` (case-insensitive), in ``folder`` when given, else the shallowest."""
        b = basename.lower()
        hits = [n for n in self.names if n.rsplit("/", 1)[-1].lower() == b
                and (folder is None or _parent(n) == folder)]
        return min(hits, key=lambda n: (n.count("/"), n)) if hits else None

    def folder_of(self, name: str) -> str:
        return _parent(name)


def _file_reader(root: Path):
    def read(n, size=-1):
        with open(root / n, "rb") as f:
            return f.read(size)

    return read


def _parent(name: str) -> str:
    return name.rsplit("/", 1)[0] if "/" in name else ""


def read_csv_text(label, raw: bytes, repairs: list[Repair], *, what: str = "CSV", sep: str = ",",
                  header="infer", names=None, comment=None, decimal: str = ".",
                  line_ends: bool = False) -> pd.DataFrame:
    """One CSV's bytes as a frame, with a cut-off last line dropped and reported.

    Raises :class:`LogFormatError` for an empty file, binary data, a row with more or fewer
    fields than the header (:func:`field_count_error`; pandas would fill a short row with
    empty cells, silently) or a malformed table. The frame's index is the data row number
    (0 = first row after the header), so ``numeric(..., header_lines=h)`` names file lines.
    Parsed from the bytes (pandas' C reader); only the first and last lines are decoded here.

    Parameters
    ----------
    line_ends : bool
        The writer ends every line with a newline (SensorLog): a file without a final newline was
        cut during a write, even where the cut left the last line's field count intact (inside
        its last number), so that line is dropped and reported.
    """
    import io
    import re

    if not raw or raw.isspace():
        raise LogFormatError(label, f"file is empty (expected a {what})")
    if looks_binary(raw[:HEAD_BYTES]):
        raise LogFormatError(label, f"binary data, not a {what} (first bytes {raw[:8].hex(' ')})")
    hidx = header if isinstance(header, int) else 0
    cut = raw.rfind(b"\n")
    if not raw.endswith(b"\n") and cut >= 0:
        head_text = raw[: min(len(raw), HEAD_BYTES)].decode("utf-8", errors="replace")
        tail_text = raw[cut + 1:].decode("utf-8", errors="replace")
        if line_ends or truncated_tail(head_text.split("\n", hidx + 1)[hidx] + "\n" + tail_text,
                                       sep if sep != r"\s+" else None, 0):
            nline = raw.count(b"\n") + 1
            raw = raw[: cut + 1]
            repairs.append(Repair("file", "truncated-last-line", 1,
                                  f"line {nline} of {Path(str(label).replace('!', '/')).name} ends early "
                                  "(a write cut off); dropped"))
    if names is None and len(sep) == 1:
        bad = field_count_error(raw, sep, hidx, comment)
        if bad is not None:
            line, found, expected = bad
            raise LogFormatError(label, f"{found} field{'s' if found != 1 else ''}, expected {expected} like the "
                                 f"header (fields separated by {sep!r}) in a {what}", line=line)
    kw = dict(sep=sep, header=header, names=names, comment=comment, skipinitialspace=True,
              low_memory=False, decimal=decimal)
    try:
        try:
            return pd.read_csv(io.BytesIO(raw), encoding="utf-8-sig", **kw)
        except UnicodeDecodeError:
            return pd.read_csv(io.BytesIO(raw), encoding="latin-1", **kw)  # old exports' "°", "µ"
    except pd.errors.EmptyDataError:
        raise LogFormatError(label, f"file is empty (expected a {what})") from None
    except pd.errors.ParserError as e:
        msg = str(e)
        m = re.search(r"line (\d+)", msg)
        raise LogFormatError(label, f"not a well-formed {what}: {msg[:160]}",
                             line=int(m.group(1)) if m else None) from None


#: Bytes per block of :func:`field_count_error` (each block ends at a line end).
FIELD_BLOCK_BYTES = 4 << 20


def field_count_error(raw: bytes, sep: str, header_index: int = 0, comment: str | None = None,
                      block_bytes: int | None = None) -> tuple[int, int, int] | None:
    """The first line whose field count differs from the header's, as (line, found, expected).

    Counted with numpy on the bytes, block by block (each block ends at a line end). Blank lines,
    lines before the header and comment lines are not counted (pandas skips them too); a file
    with a double quote is not checked (a quoted field may hold the separator). None when every
    line matches.

    Parameters
    ----------
    raw : bytes
        The file.
    sep : str
        One-character separator.
    header_index : int
        0-based line of the header (with ``header=None``: the first line, a data row).
    comment : str, optional
        Comment character (a line starting with it is not a row).
    """
    if b'"' in raw:
        return None
    code, ccode = ord(sep), (ord(comment) if comment else -1)
    bs = block_bytes or FIELD_BLOCK_BYTES
    expected, line0, pos, n = None, 1, 0, len(raw)
    view = memoryview(raw)
    while pos < n:
        end = raw.find(b"\n", min(pos + bs, n) - 1)
        end = n if end < 0 else end + 1
        b = np.frombuffer(view[pos:end], dtype=np.uint8)
        nl = np.flatnonzero(b == 10)
        stops = np.r_[nl, len(b)] if (len(nl) == 0 or nl[-1] != len(b) - 1) else nl  # last line: no newline
        starts = np.r_[0, stops[:-1] + 1]
        seps = np.flatnonzero(b == code)
        per_line = np.diff(np.searchsorted(seps, np.r_[0, stops]))
        length = stops - starts
        first = b[np.minimum(starts, len(b) - 1)]
        blank = (length == 0) | ((length == 1) & (first == 13)) | ((length == 2) & (first == 32))
        lines = line0 + np.arange(len(starts))
        counted = ~blank & (first != ccode) & (lines > header_index + 1)
        if expected is None and (lines == header_index + 1).any():
            expected = int(per_line[lines == header_index + 1][0]) + 1
        if expected is not None:
            wrong = np.flatnonzero(counted & (per_line + 1 != expected))
            if len(wrong):
                i = int(wrong[0])
                return int(lines[i]), int(per_line[i]) + 1, expected
        line0 += len(starts)
        pos = end
    return None


def int_times(label, df: pd.DataFrame, column: str, header_lines: int = 1) -> np.ndarray:
    """An integer timestamp column (ns) as int64 when it is one, else float via :func:`numeric`.

    Integer nanoseconds keep full precision through ``t - t0``; float64 would round UNIX ns to
    ~0.1 µs, harmless, but integers are exact.
    """
    s = df[column]
    if pd.api.types.is_integer_dtype(s):
        return s.to_numpy(dtype=np.int64)
    return numeric(label, df, column, header_lines=header_lines)


def rel_seconds(t_ns: np.ndarray, t0_ns) -> np.ndarray:
    """Nanosecond timestamps as seconds after ``t0_ns`` (exact integer subtraction when possible)."""
    if t_ns.dtype.kind == "i" and isinstance(t0_ns, (int, np.integer)):
        return (t_ns - np.int64(t0_ns)).astype(float) / 1e9
    return (np.asarray(t_ns, dtype=float) - float(t0_ns)) / 1e9


def drop_nan_rows(xyz: np.ndarray, t: np.ndarray, stream: str, repairs: list[Repair], path=None):
    """Rows of a 3-axis stream with every axis present; rows with an empty cell dropped, counted.

    Parameters
    ----------
    xyz : ndarray, shape (n, 3)
    t : ndarray, shape (n,)
        Times (s).
    path : optional
        When given, a stream left with no row raises :class:`LogFormatError` naming it.
    """
    bad = ~np.isfinite(xyz).all(axis=1)
    if not bad.any():  # the usual case: no copy
        return xyz, t
    repairs.append(Repair(stream, "missing-value", int(bad.sum()),
                          "rows with an empty or invalid axis value dropped"))
    if path is not None and bad.all():
        raise LogFormatError(path, f"stream {stream!r} has no row with all three axes filled")
    return xyz[~bad], t[~bad]


# --- large files: parsed in chunks straight from disk, only the columns a reader uses ---------

#: Files at least this large (bytes) take :func:`read_csv_streamed`; smaller ones are read whole
#: (as fast at that size, and the one path every bad-input test exercises).
STREAM_MIN_BYTES = 8 << 20
#: Rows per chunk of :func:`read_csv_streamed`: a chunk of every column (~20 MB for SensorLog's 82)
#: is the only transient on top of the kept columns.
STREAM_CHUNK_ROWS = 32768


def read_csv_streamed(path, keep, *, sep: str = ",", chunk_rows: int | None = None):
    """A CSV's kept columns, parsed in chunks from the file, as :func:`read_csv_text` would give them.

    From a path, pandas converts only the columns ``keep(name)`` selects (``usecols``), while a
    second thread counts every line's separators (:func:`scan_fields`): ``usecols`` alone would
    silently accept a row with too many fields, which the whole-file reader rejects. A file with
    quotes (a separator may sit inside a field) and an open file (a zip member) have every column
    tokenised and converted instead, keeping the selected ones. No copy of the file is made. Only
    the happy path is handled here: the caller falls back to :func:`read_csv_text` on ``None`` or
    on any exception, so bad input gets exactly that reader's errors and repairs.

    Returns
    -------
    (DataFrame, list of str) or None
        The kept columns (index = data row number) and the names of all columns; None when the
        file does not end in a newline (a possibly cut-off last line, repaired by the whole-file
        reader), has no data row, has a row with more fields than the header, or a kept column's
        type differs between chunks in a way only a whole-column parse settles.
    """
    kw = dict(sep=sep, skipinitialspace=True, low_memory=True, chunksize=chunk_rows or STREAM_CHUNK_ROWS)
    if hasattr(path, "read"):  # an open binary file (a zip member): its end is known once read
        src = _LastByte(path)
        got = _read_chunks(src, keep, None, encoding="utf-8-sig", **kw)
        return got if got is not None and src.last == b"\n" else None
    src = Path(path)
    with open(src, "rb") as f:
        f.seek(-1, 2)
        if f.read(1) != b"\n":
            return None
    # From a path, "utf-8" lets pandas hand the bytes to its C reader undecoded (it skips a BOM
    # itself); "utf-8-sig" would route them through a TextIOWrapper.
    names = [str(c) for c in pd.read_csv(src, nrows=0, sep=sep, skipinitialspace=True, encoding="utf-8").columns]
    if len(sep) != 1 or not names:
        return _read_chunks(src, keep, None, encoding="utf-8", **kw)
    scanned: dict = {}
    # numpy and file reads release the GIL, so the scan runs beside pandas' C reader
    scanner = threading.Thread(target=lambda: scanned.update(r=scan_fields(src, sep, len(names))), daemon=True)
    scanner.start()
    cols = [i for i, n in enumerate(names) if keep(n)]
    try:
        # skipinitialspace costs ~30 % of the parse; it only matters when a field starts with a
        # space or tab, which the scan reports (the file is then parsed again with it)
        got = _read_chunks(src, keep, cols, encoding="utf-8", **{**kw, "skipinitialspace": False})
    finally:
        scanner.join()
    scan = scanned.get("r")
    if scan is None:  # the scan failed (it cannot, short of a read error): let the caller decide
        return None
    if scan.quoted:  # separators cannot be counted: every column is tokenised
        return _read_chunks(src, keep, None, encoding="utf-8", **kw)
    if scan.too_many or scan.too_few:  # the whole-file reader names the line
        return None
    if scan.padded:
        got = _read_chunks(src, keep, cols, encoding="utf-8", **kw)
    if got is None:
        return None
    return got[0], names


def _read_chunks(src, keep, usecols, **kw):
    """The kept columns of a chunked ``read_csv`` joined (see :func:`read_csv_streamed`)."""
    parts: dict[str, list] = {}
    names = None
    # low_memory converts each chunk in sub-chunks (~0.4 s faster on the one-hour log); a column
    # whose sub-chunks disagree in type comes out as objects with a DtypeWarning, made an error
    # here so that the whole-file reader infers it instead.
    with warnings.catch_warnings():
        warnings.simplefilter("error", pd.errors.DtypeWarning)
        with pd.read_csv(src, usecols=usecols, **kw) as reader:
            for ch in reader:
                if names is None:
                    names = [str(c) for c in ch.columns]
                    parts = {c: [] for c in ch.columns if keep(str(c))}
                for c, lst in parts.items():
                    col = ch[c]  # a numpy column as its ndarray (a view), an extension one as its array
                    lst.append(col.to_numpy() if isinstance(col.dtype, np.dtype) else col.array)
                del ch
    if names is None:
        return None
    data = {}
    for c in list(parts):
        arr = _concat_chunks(parts.pop(c))
        if arr is None:
            return None
        data[c] = arr
    return pd.DataFrame(data, copy=False), names


#: Bytes per block of :func:`scan_fields` (its transients are a few times this).
COUNT_BLOCK_BYTES = 4 << 20


@dataclass(frozen=True)
class FieldScan:
    """What :func:`scan_fields` found in a file.

    Attributes
    ----------
    quoted : bool
        A double quote occurs (a quoted field may hold the separator: counts are not meaningful).
    too_many : bool
        Some line has more fields than the header.
    too_few : bool
        Some line that is not blank has fewer fields than the header.
    padded : bool
        Some field starts with a space or tab (``skipinitialspace`` changes the parse).
    """

    quoted: bool
    too_many: bool
    padded: bool
    too_few: bool = False


def scan_fields(path, sep: str, nfields: int, block_bytes: int | None = None) -> FieldScan:
    """Count a file's separators per line (vectorised, block by block) and look for padded fields.

    Parameters
    ----------
    path : path-like
    sep : str
        One-character field separator.
    nfields : int
        Fields in the header.
    block_bytes : int, optional
        Bytes read at a time (default :data:`COUNT_BLOCK_BYTES`).
    """
    bs = block_bytes or COUNT_BLOCK_BYTES
    buf = bytearray(bs)
    view = memoryview(buf)
    code = ord(sep)
    carry = 0  # separators of the line that runs on into the next block
    carry_len = 0  # and its bytes so far
    prev = 10  # the byte before the block (the file starts a line)
    too_many = padded = too_few = False
    with open(path, "rb", buffering=0) as f:
        while True:
            n = f.readinto(buf)
            if not n:
                break
            if buf.find(b'"', 0, n) >= 0:
                return FieldScan(True, False, False)
            b = np.frombuffer(view[:n], dtype=np.uint8)
            seps = np.flatnonzero(b == code)
            ends = np.flatnonzero(b == 10)
            if not padded:  # a field starts right after a separator or a line end (or the block's start)
                starts = np.concatenate((seps, ends)) + 1
                first = b[starts[starts < n]]
                padded = bool(((first == 32) | (first == 9)).any()) or (prev in (code, 10) and b[0] in (32, 9))
            prev = int(b[-1])
            if len(ends) == 0:
                carry += len(seps)
                carry_len += n
                continue
            # separators before each line end, minus those before the previous one: per line
            upto = np.searchsorted(seps, ends)
            per_line = np.diff(upto, prepend=0)
            per_line[0] += carry
            too_many = too_many or bool(per_line.max() > nfields - 1)
            if not too_few:  # a short line that is not blank ("" or a lone "\r")
                length = np.diff(ends, prepend=-1)
                length[0] += carry_len
                too_few = bool(((per_line < nfields - 1) & (length > 2)).any())
            carry = len(seps) - int(upto[-1])
            carry_len = n - 1 - int(ends[-1])
    return FieldScan(False, too_many or carry > nfields - 1, padded, too_few)


class _LastByte(io.RawIOBase):
    """A binary file read through, remembering its last byte (is the final line complete?)."""

    def __init__(self, f):
        self._f = f
        self.last = b""

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        data = self._f.read(len(b))
        n = len(data)
        b[:n] = data
        if n:
            self.last = data[-1:]
        return n


def _concat_chunks(arrs):
    """One column from its chunks, with the dtype a whole-column parse infers; None if unsure."""
    dtypes = {a.dtype for a in arrs}
    if len(dtypes) == 1:
        return type(arrs[0])._concat_same_type(arrs) if not isinstance(arrs[0], np.ndarray) else np.concatenate(arrs)
    kinds = {d.kind if isinstance(d, np.dtype) else "x" for d in dtypes}
    if kinds <= {"i", "f"} and dtypes <= {np.dtype(np.int64), np.dtype(np.float64)}:
        # ints and floats: the whole column is float64; ints below 2**53 convert exactly
        ints = [np.asarray(a) for a in arrs if a.dtype.kind == "i"]
        if all(len(a) == 0 or np.abs(a).max() < 2**53 for a in ints):
            return np.concatenate([np.asarray(a, dtype=np.float64) for a in arrs])
        return None
    # text with some chunks all empty (float NaN): the whole column is text with missing values
    text = {d for d in dtypes if not (isinstance(d, np.dtype) and d.kind == "f")}
    empty_floats = all(np.isnan(np.asarray(a)).all() for a in arrs if isinstance(a.dtype, np.dtype) and a.dtype.kind == "f")
    if len(text) == 1 and empty_floats:
        (d,) = text
        if d == np.dtype(object) or (not isinstance(d, np.dtype) and d.kind == "O"):
            obj = np.concatenate([np.asarray(a, dtype=object) for a in arrs])
            return obj if d == np.dtype(object) else pd.array(obj, dtype=d)
    return None
