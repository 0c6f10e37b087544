"""Shared helpers of the readers: clear errors, numeric checks, timestamp repairs."""
from __future__ import annotations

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

    Duplicate timestamps (the same sample written twice) keep their first row; a timestamp that
    goes backwards (clock step, out-of-order write) is dropped together with every row until the
    clock passes its previous maximum again. NaN timestamps are dropped. Each is counted.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Raw timestamps (s).

    Returns
    -------
    ndarray of int
        Row indices to keep.
    """
    n = len(t)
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
    back = tt < prev_max
    if dup.any():
        repairs.append(Repair(stream, "duplicate-timestamp", int(dup.sum()),
                              "rows repeating an earlier timestamp dropped (first kept)"))
    if back.any():
        repairs.append(Repair(stream, "backwards-timestamp", int(back.sum()),
                              "rows whose timestamp goes back before an earlier row dropped"))
    keep = ~(dup | back)
    assert n >= 0
    return idx[keep]


def collapse_repeats(t: np.ndarray) -> np.ndarray:
    """Row indices of the first row of each distinct timestamp (finite only), in time order.

    For loggers that repeat the last GPS fix or heading on every row: one row per real update.
    """
    ok = np.flatnonzero(np.isfinite(t))
    _, first = np.unique(t[ok], return_index=True)
    return ok[first]  # np.unique sorts by value, so this is in time order
