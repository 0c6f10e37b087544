"""Row-wise operations on (n, 3) arrays, written per column.

numpy's reductions over a short last axis (``norm(axis=1)``, ``all(axis=1)``, ``sum(a * b, axis=1)``,
``cross``) run a slow inner loop of length 3; on a one-hour 100 Hz log each costs 5-9 ms, and the
pipeline makes dozens. These give the same values (``cross_rows`` and ``finite_rows`` bit for bit,
the sums to rounding) 3-5x faster.
"""
from __future__ import annotations

import numpy as np


def finite_rows(a) -> np.ndarray:
    """True where every value of a row of ``a`` (shape (n, k)) is finite."""
    a = np.asarray(a)
    ok = np.isfinite(a[:, 0])
    for j in range(1, a.shape[1]):
        ok &= np.isfinite(a[:, j])
    return ok


def dot_rows(a, b) -> np.ndarray:
    """Row-wise dot product of two (n, k) arrays (either may broadcast from shape (k,))."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    return np.einsum("ij,ij->i", a, b)


def norm_rows(a, keepdims: bool = False) -> np.ndarray:
    """Euclidean norm of each row of ``a`` (shape (n, k)); shape (n,) or (n, 1)."""
    a = np.asarray(a, dtype=float)
    r = np.sqrt(np.einsum("ij,ij->i", a, a))
    return r[:, None] if keepdims else r


def cross_rows(a, b) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (either may broadcast from shape (3,))."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    out = np.empty(a.shape)
    np.multiply(a[:, 1], b[:, 2], out=out[:, 0])
    out[:, 0] -= a[:, 2] * b[:, 1]
    np.multiply(a[:, 2], b[:, 0], out=out[:, 1])
    out[:, 1] -= a[:, 0] * b[:, 2]
    np.multiply(a[:, 0], b[:, 1], out=out[:, 2])
    out[:, 2] -= a[:, 1] * b[:, 0]
    return out
