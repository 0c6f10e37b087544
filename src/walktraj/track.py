"""A trajectory in metres on a local east/north plane, the common output of PDR and fusion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Track:
    """A 2-D trajectory.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times (s) from the walk's time origin.
    east_m, north_m : ndarray, shape (n,)
        Position (m) on the local tangent plane at ``origin``.
    label : str
        Which method made it ("gyro dead reckoning", "thesis fusion", "EKF", "GPS", ...).
    origin : tuple of float or None
        (lat, lon) in degrees of the plane's origin, when the track is geo-referenced.
    """

    t: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    label: str = ""
    origin: tuple[float, float] | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def distance_m(self) -> float:
        """Path length (m)."""
        return float(np.sum(np.hypot(np.diff(self.east_m), np.diff(self.north_m))))

    def at(self, t_query) -> tuple[np.ndarray, np.ndarray]:
        """Position (east, north) in metres linearly interpolated at times ``t_query`` (s)."""
        return np.interp(t_query, self.t, self.east_m), np.interp(t_query, self.t, self.north_m)
