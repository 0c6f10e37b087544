"""Angle helpers shared by every stage: wrapping, differences, interpolation (degrees)."""
from __future__ import annotations

import numpy as np


def wrap360(deg):
    """Angles (degrees) wrapped to [0, 360)."""
    return np.mod(deg, 360.0)


def wrap180(deg):
    """Angles (degrees) wrapped to [-180, 180)."""
    return np.mod(np.asarray(deg, dtype=float) + 180.0, 360.0) - 180.0


def angdiff(a_deg, b_deg):
    """Signed smallest difference ``a - b`` (degrees), in [-180, 180)."""
    return wrap180(np.asarray(a_deg, dtype=float) - np.asarray(b_deg, dtype=float))


def interp_angle(t_new, t, deg):
    """Interpolate angles (degrees) at times ``t_new`` (s) across the 0/360 seam; result in [0, 360).

    Parameters
    ----------
    t_new : ndarray, shape (m,)
        Times to interpolate at (s).
    t : ndarray, shape (n,)
        Increasing sample times (s).
    deg : ndarray, shape (n,)
        Angles (degrees); NaN samples are ignored.
    """
    t = np.asarray(t, dtype=float)
    deg = np.asarray(deg, dtype=float)
    ok = np.isfinite(deg)
    un = np.degrees(np.unwrap(np.radians(deg[ok])))
    return wrap360(np.interp(t_new, t[ok], un))


def circular_mean(deg, weights=None):
    """Mean direction (degrees, [0, 360)) of angles ``deg``."""
    r = np.radians(np.asarray(deg, dtype=float))
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
    return float(wrap360(np.degrees(np.arctan2(np.sum(w * np.sin(r)), np.sum(w * np.cos(r))))))
