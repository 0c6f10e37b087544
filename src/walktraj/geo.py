"""Geodesy for walks: metres <-> latitude/longitude, the thesis' way and the exact way.

Three tools, from the thesis' to the exact one:

* :func:`destination_spherical`: the thesis' eq. 6.2.3, the destination point on a sphere of radius
  R = 6370.8 km given a start point, a bearing and a distance (vectorised).
* :func:`destination_geodesic` / :func:`inverse_geodesic`: geographiclib's exact geodesics on the
  WGS84 ellipsoid (per point: use them at GPS or step rate, not on dense tracks).
* :class:`LocalPlane`: a local east/north tangent plane at an origin whose metres per degree come
  from the WGS84 radii of curvature at the origin (vectorised; the error against exact geodesics
  over a few km is measured in ``tests/test_geo.py`` and the chapter).

Plus :func:`simplify_rdp`, a vectorised Ramer-Douglas-Peucker simplification of a track in metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geographiclib.geodesic import Geodesic

#: The thesis' earth radius (m), eq. 6.2.3.
THESIS_EARTH_RADIUS_M = 6370.8e3

_WGS84 = Geodesic.WGS84
_A = _WGS84.a  # semi-major axis (m)
_F = _WGS84.f  # flattening
_E2 = _F * (2.0 - _F)  # first eccentricity squared


def destination_spherical(lat_deg, lon_deg, bearing_deg, distance_m, radius_m: float = THESIS_EARTH_RADIUS_M):
    """Destination point on a sphere (the thesis' eq. 6.2.3), vectorised.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Start point (degrees).
    bearing_deg : array_like
        Initial bearing, degrees clockwise from north.
    distance_m : array_like
        Distance along the great circle (m).
    radius_m : float
        Sphere radius (m); the thesis used 6370.8 km.

    Returns
    -------
    lat2_deg, lon2_deg : ndarray
        Destination (degrees). The longitude uses ``arctan2`` (the thesis' formula writes arctan of
        the quotient, which is the same for the small distances of a walk).
    """
    p1 = np.radians(np.asarray(lat_deg, dtype=float))
    l1 = np.radians(np.asarray(lon_deg, dtype=float))
    th = np.radians(np.asarray(bearing_deg, dtype=float))
    d = np.asarray(distance_m, dtype=float) / radius_m
    p2 = np.arcsin(np.sin(p1) * np.cos(d) + np.cos(p1) * np.sin(d) * np.cos(th))
    l2 = l1 + np.arctan2(np.sin(th) * np.sin(d) * np.cos(p1), np.cos(d) - np.sin(p1) * np.sin(p2))
    return np.degrees(p2), (np.degrees(l2) + 180.0) % 360.0 - 180.0


def destination_geodesic(lat_deg, lon_deg, bearing_deg, distance_m):
    """Exact destination point on the WGS84 ellipsoid (geographiclib ``Direct``), per point.

    Parameters and returns as :func:`destination_spherical` (arrays broadcast together).
    """
    lat, lon, az, s = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                            (lat_deg, lon_deg, bearing_deg, distance_m)))
    out_lat = np.empty(lat.shape)
    out_lon = np.empty(lat.shape)
    for idx in np.ndindex(lat.shape):  # geographiclib is scalar; callers keep this at GPS/step rate
        r = _WGS84.Direct(lat[idx], lon[idx], az[idx], s[idx])
        out_lat[idx], out_lon[idx] = r["lat2"], r["lon2"]
    return out_lat, out_lon


def inverse_geodesic(lat1_deg, lon1_deg, lat2_deg, lon2_deg):
    """Exact distance (m) and initial azimuth (degrees) between points on WGS84, per point pair.

    Returns
    -------
    distance_m, azimuth_deg : ndarray
    """
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lat1_deg, lon1_deg, lat2_deg, lon2_deg)))
    s = np.empty(a.shape)
    az = np.empty(a.shape)
    for idx in np.ndindex(a.shape):
        r = _WGS84.Inverse(a[idx], b[idx], c[idx], d[idx])
        s[idx], az[idx] = r["s12"], r["azi1"]
    return s, az


def radii_of_curvature(lat_deg: float) -> tuple[float, float]:
    """WGS84 meridian (M) and prime-vertical (N) radii of curvature (m) at latitude ``lat_deg``."""
    s2 = np.sin(np.radians(lat_deg)) ** 2
    w = np.sqrt(1.0 - _E2 * s2)
    return float(_A * (1.0 - _E2) / w**3), float(_A / w)


@dataclass(frozen=True)
class LocalPlane:
    """A local east/north plane (m) tangent to WGS84 at ``(lat0, lon0)``.

    Metres per degree are the ellipsoid's radii of curvature at the origin, so the mapping is
    linear, vectorised and exactly invertible; its distortion grows with the square of the distance
    from the origin (a few centimetres at 1 km, see the tests), far below GPS error at walking scale.

    Attributes
    ----------
    lat0, lon0 : float
        Origin (degrees).
    """

    lat0: float
    lon0: float

    @property
    def m_per_deg(self) -> tuple[float, float]:
        """(east metres per degree of longitude, north metres per degree of latitude) at the origin."""
        m, n = radii_of_curvature(self.lat0)
        return float(np.radians(1.0) * n * np.cos(np.radians(self.lat0))), float(np.radians(1.0) * m)

    def to_enu(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """East and north (m) of points ``lat_deg, lon_deg`` (degrees)."""
        ke, kn = self.m_per_deg
        dlon = (np.asarray(lon_deg, dtype=float) - self.lon0 + 180.0) % 360.0 - 180.0
        return dlon * ke, (np.asarray(lat_deg, dtype=float) - self.lat0) * kn

    def to_latlon(self, east_m, north_m) -> tuple[np.ndarray, np.ndarray]:
        """Latitude and longitude (degrees) of points ``east_m, north_m`` (m) on the plane."""
        ke, kn = self.m_per_deg
        lon = (self.lon0 + np.asarray(east_m, dtype=float) / ke + 180.0) % 360.0 - 180.0
        return self.lat0 + np.asarray(north_m, dtype=float) / kn, lon

    @classmethod
    def at_first_valid(cls, lat_deg, lon_deg) -> "LocalPlane":
        """A plane at the first finite (lat, lon) pair; ValueError when there is none."""
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        ok = np.flatnonzero(np.isfinite(lat) & np.isfinite(lon))
        if not len(ok):
            raise ValueError("no finite latitude/longitude to put a local plane on")
        return cls(float(lat[ok[0]]), float(lon[ok[0]]))


def simplify_rdp(x_m, y_m, tolerance_m: float) -> np.ndarray:
    """Indices of the points Ramer-Douglas-Peucker keeps, tolerance in metres (vectorised).

    Every segment of the current simplification is split at its farthest point in the same numpy
    pass, so the work per pass is O(n) and the number of passes is about log2 of the points kept.

    Parameters
    ----------
    x_m, y_m : array_like, shape (n,)
        Coordinates (m) on a plane (e.g. :meth:`LocalPlane.to_enu`); NaN points are dropped.
    tolerance_m : float
        Largest allowed distance (m) between a dropped point and the simplified line.

    Returns
    -------
    ndarray of int
        Increasing indices into the input, first and last finite points included.
    """
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    valid = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if len(valid) <= 2:
        return valid
    px, py = x[valid], y[valid]
    n = len(px)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    idx = np.arange(n)
    while True:
        k = np.flatnonzero(keep)
        seg = np.searchsorted(k, idx, side="right") - 1  # segment each point falls in
        seg = np.minimum(seg, len(k) - 2)
        a, b = k[seg], k[seg + 1]
        dx, dy = px[b] - px[a], py[b] - py[a]
        L = np.hypot(dx, dy)
        rx, ry = px - px[a], py - py[a]
        # distance to the segment (not its infinite line), so the tolerance bounds every dropped point
        u = np.clip((rx * dx + ry * dy) / np.where(L > 0, L * L, 1.0), 0.0, 1.0)
        d = np.hypot(rx - u * dx, ry - u * dy)
        d[keep] = -1.0
        # farthest point per segment: sort by (segment, distance) and take each segment's last
        order = np.lexsort((d, seg))
        last = np.r_[seg[order][1:] != seg[order][:-1], True]
        cand = order[last]
        cand = cand[d[cand] > tolerance_m]
        if not len(cand):
            break
        keep[cand] = True
    return valid[keep]
