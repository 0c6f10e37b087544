"""Magnetometer (thesis 4.3): ellipsoid calibration, compass heading, declination, disturbances.

The thesis fitted an ellipsoid to a separate calibration log (set 2), removed the hard iron (the
centre) and the soft iron (each ellipsoid axis scaled to the shortest radius), computed a
tilt-compensated heading with the accelerometer's pitch and roll (eq. 4.3.2.2), and then added a
declination of 12.33 degrees and subtracted an "iPhone special offset" of 87 degrees.

This module does that (``method="thesis"``) and, beside it, a method with no hand-tuned constant:

* Axis convention instead of an offset. Every reader gives the field in the device frame x right,
  y top, z out of the screen (iOS and Android alike). With ``u`` the up direction in device
  coordinates, east is ``m x u`` and north is ``u x east``; the heading is that of ``u x x``, the
  horizontal direction at right angles to the phone's x axis (the top of a flat phone, the back of
  an upright one). For a level phone this is ``atan2(-mx, my)`` (:func:`heading_from_field`).
* Tilt from the accelerometer below 0.5 Hz and the gyroscope above it, both zero phase, each
  interpolated from its own timestamps (:func:`tilt_up`).
* Declination from the World Magnetic Model (:mod:`pygeomag`) at the walk's first GPS fix and date,
  with the model that was current on that date (WMM2015 for 2015, WMM2025 for 2025 ...).
* A calibration chosen per walk, with the reason: a 3-D ellipsoid when the data cover enough
  orientations (a separate calibration log, or the walk itself), a 2-D horizontal fit when the phone
  was held at a constant attitude but turned through enough headings, or none.
* Disturbance flags where the field strength or inclination is far from the model's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import date, datetime, timezone
from functools import lru_cache

import numpy as np
from scipy import integrate, ndimage, signal

from ._rows import cross_rows, dot_rows, finite_rows, norm_rows
from .angles import angdiff, interp_angle, wrap360
from .attitude import thesis_tilt
from .filters import thesis_program_filter

#: The thesis program's declination (degrees east), "from a website" (text: NSW, 12 deg 26').
THESIS_DECLINATION_DEG = 12.33
#: The thesis program's "iPhone special offset" (degrees), subtracted from the heading.
THESIS_IPHONE_OFFSET_DEG = 87.0

#: Target of the chapter-3 issue: on the thesis walk, with no fitted constant, the median
#: absolute difference (degrees) between our magnetic heading and the phone's own.
HEADING_TARGET_MEDIAN_DEG = 2.0

#: Coverage needed for a 3-D fit: smallest / largest standard deviation of the samples along
#: their principal axes. A full sphere gives 1, a ring (phone held level and turned) about 0.
MIN_SPREAD_RATIO_3D = 0.3
#: Coverage needed for a 2-D fit: share of 15-degree sectors of the horizontal circle visited.
MIN_SECTORS_2D = 0.75
#: A fitted ellipsoid whose longest / shortest radius exceeds this is not a phone's soft iron
#: (which distorts by a few percent to tens of percent): the fit is refused as ill-determined.
MAX_AXIS_RATIO = 2.0
#: Attitude coverage, from the accelerometer: the 90th percentile of the angle (degrees) between
#: the up direction and its mean. A 3-D fit needs the phone turned over (at least this much: a
#: figure eight reaches about 90), otherwise the hard iron along the mean up axis cannot be told
#: from the vertical field, however spread the field samples look (indoor disturbances spread
#: them too). A 2-D ring fit needs the phone held at one attitude (at most this much).
MIN_ATTITUDE_SPREAD_3D_DEG = 30.0
MAX_ATTITUDE_SPREAD_2D_DEG = 30.0
#: Gravity low-pass cut-off (Hz) for tilt: below the step frequency (~1.5-2.5 Hz).
GRAVITY_CUTOFF_HZ = 0.5
#: Order of one pass of the Butterworth filters that split the tilt at ``GRAVITY_CUTOFF_HZ``
#: (run forward and backward, so the gain is squared: 0.5 at the cut-off).
GRAVITY_FILTER_ORDER = 2
#: Disturbance thresholds: field strength off the reference by more than this fraction, or
#: inclination off by more than this many degrees (after a 1 s median).
DISTURBANCE_FIELD_FRACTION = 0.15
DISTURBANCE_DIP_DEG = 8.0
#: The quadric fits and the coverage statistics use at most this many of the finite samples,
#: chosen evenly in time (:func:`evenly_in_time`). A 9-parameter quadric (5 for the 2-D ellipse)
#: is fixed by a few thousand samples spread over the whole log as well as by all of them (an
#: hour at 100 Hz is 355k, every 18th is kept, one each 0.18 s): the fit's noise falls as
#: 1/sqrt(n), while its cost grows with n. Every real log here has fewer (at most 11.6k), so its
#: fits use all its samples.
FIT_MAX_SAMPLES = 20_000


def evenly_in_time(x: np.ndarray, n_max: int | None = None) -> np.ndarray:
    """At most ``n_max`` rows of ``x``, chosen evenly through it (first and last kept).

    Parameters
    ----------
    x : ndarray, shape (n, ...)
        Samples in time order (any units).
    n_max : int, optional
        Most rows returned (default ``FIT_MAX_SAMPLES``); all of ``x`` when it has no more.
    """
    n_max = FIT_MAX_SAMPLES if n_max is None else int(n_max)
    if len(x) <= n_max:
        return x
    return x[np.linspace(0, len(x) - 1, n_max).round().astype(int)]


def _sector_share(ang: np.ndarray, n_sectors: int = 24) -> float:
    """Share of ``n_sectors`` equal sectors of the circle that hold at least one angle (radians)."""
    k = np.floor((ang + np.pi) / (2 * np.pi) * n_sectors).astype(int) % n_sectors
    return float(np.count_nonzero(np.bincount(k, minlength=n_sectors))) / n_sectors


class CalibrationError(ValueError):
    """The samples cannot determine the requested fit (too few orientations, not an ellipsoid)."""


# ----------------------------------------------------------------------------------------------
# Coverage and the ellipsoid fit
# ----------------------------------------------------------------------------------------------


@dataclass
class Coverage:
    """How well a set of field samples covers the orientations a fit needs.

    Attributes
    ----------
    n : int
        Number of finite samples.
    spreads : ndarray, shape (3,)
        Standard deviations (µT) of the samples along their principal axes, largest first (of at
        most ``FIT_MAX_SAMPLES`` of them evenly in time, as the sectors).
    spread_ratio : float
        ``spreads[-1] / spreads[0]``: about 0.6-1 for a figure-eight waving, near 0 for a ring.
    normal : ndarray, shape (3,)
        Principal axis of least spread (the normal of the ring when the samples are planar).
    sectors_2d : float
        Share (0-1) of 24 sectors of the angle around the centre, in the plane of the two largest
        principal axes, that hold at least one sample (how much of a ring is covered).
    attitude_spread_deg : float or None
        How far the phone's up direction moved (:func:`attitude_spread_deg`), when known.
    """

    n: int
    spreads: np.ndarray
    spread_ratio: float
    normal: np.ndarray
    sectors_2d: float
    attitude_spread_deg: float | None = None

    @property
    def enough_3d(self) -> bool:
        att_ok = self.attitude_spread_deg is None or self.attitude_spread_deg >= MIN_ATTITUDE_SPREAD_3D_DEG
        return self.n >= 10 and self.spread_ratio >= MIN_SPREAD_RATIO_3D and att_ok

    def describe(self) -> str:
        att = ("" if self.attitude_spread_deg is None else
               f", attitude spread {self.attitude_spread_deg:.0f} deg (3-D needs >= {MIN_ATTITUDE_SPREAD_3D_DEG:.0f})")
        return (f"{self.n} samples, principal spreads {self.spreads[0]:.1f}/{self.spreads[1]:.1f}/"
                f"{self.spreads[2]:.1f} µT (ratio {self.spread_ratio:.2f}, 3-D needs >= {MIN_SPREAD_RATIO_3D})"
                f"{att}, {100 * self.sectors_2d:.0f}% of the ring's sectors")


def coverage(xyz: np.ndarray) -> Coverage:
    """Orientation coverage of field samples.

    Parameters
    ----------
    xyz : ndarray, shape (n, 3)
        Magnetic field (µT) in the device frame; rows with NaN are ignored.

    Returns
    -------
    Coverage
    """
    x = np.asarray(xyz, dtype=float)
    x = x[finite_rows(x)]
    n = len(x)
    if n < 4:
        return Coverage(n, np.zeros(3), 0.0, np.array([0.0, 0.0, 1.0]), 0.0)
    # The spreads and sectors of a long log are those of its samples spread evenly in time.
    x = evenly_in_time(x)
    evals, evecs = np.linalg.eigh(np.cov(x.T))
    order = np.argsort(evals)[::-1]
    spreads = np.sqrt(np.clip(evals[order], 0, None))
    evecs = evecs[:, order]
    # Sectors of the angle around the centroid in the plane of the two largest axes: a ring
    # walked in one direction only covers a few of them. The centroid of a partial ring is not
    # its centre, so this only says "how round", which is what the 2-D decision needs.
    p = (x - x.mean(axis=0)) @ evecs[:, :2]
    ratio = float(spreads[2] / spreads[0]) if spreads[0] > 0 else 0.0
    return Coverage(n, spreads, ratio, evecs[:, 2], _sector_share(np.arctan2(p[:, 1], p[:, 0])))


@dataclass
class EllipsoidFit:
    """A fitted ellipsoid ``(x - center)^T M (x - center) = 1`` to field samples.

    Attributes
    ----------
    center : ndarray, shape (3,)
        Centre (µT): the hard-iron offset.
    radii : ndarray, shape (3,)
        Semi-axis lengths (µT), one per column of ``axes``.
    axes : ndarray, shape (3, 3)
        Unit semi-axis directions as columns (device frame).
    coefficients : ndarray, shape (9,)
        The quadric ``A x^2 + B y^2 + C z^2 + 2D xy + 2E xz + 2F yz + 2G x + 2H y + 2I z = 1``
        (the MATLAB ``ellipsoid_fit`` parametrisation the thesis used).
    residual_rms : float
        RMS over the samples of ``|W (x - center)| - 1`` with ``W`` mapping the ellipsoid to the
        unit sphere: the relative misfit (0.01 = 1 % of the radius).
    coverage : Coverage
        Orientation coverage of the samples that were fitted.
    n : int
        Number of finite samples given (the fit uses at most ``FIT_MAX_SAMPLES`` of them).
    """

    center: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    coefficients: np.ndarray
    residual_rms: float
    coverage: Coverage
    n: int

    @property
    def residual(self) -> float:
        """Same as :attr:`residual_rms` (relative RMS misfit)."""
        return self.residual_rms

    def soft_iron_matrix(self, radius: float | None = None) -> np.ndarray:
        """Symmetric matrix mapping the centred ellipsoid to a sphere of ``radius`` (µT).

        ``radius=None`` gives the thesis' choice, the shortest radius.
        """
        r = float(np.min(self.radii)) if radius is None else float(radius)
        return self.axes @ np.diag(r / self.radii) @ self.axes.T

    def correct(self, xyz: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Hard- and soft-iron corrected field (µT), shape (n, 3).

        Parameters
        ----------
        xyz : ndarray, shape (n, 3)
            Raw field (µT).
        radius : float, optional
            Radius (µT) of the corrected sphere; default the shortest radius (the thesis' way).
            The direction of the result, hence the heading, does not depend on it.
        """
        return (np.asarray(xyz, dtype=float) - self.center) @ self.soft_iron_matrix(radius).T

    def surface(self, n: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mesh (x, y, z), each shape (n, n), of the ellipsoid's surface (µT), for plotting."""
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
        s = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
        p = (s * self.radii) @ self.axes.T + self.center
        return p[..., 0], p[..., 1], p[..., 2]


def attitude_spread_deg(up: np.ndarray) -> float:
    """90th percentile of the angle (degrees) between up directions ``up`` (n, 3) and their mean.

    A long log's spread is that of at most :data:`FIT_MAX_SAMPLES` of its samples, evenly in time.
    """
    u = np.asarray(up, dtype=float)
    u = evenly_in_time(u[finite_rows(u)])
    u = u / norm_rows(u, keepdims=True)
    m = u.mean(axis=0)
    if np.linalg.norm(m) < 1e-9:
        return 180.0
    m /= np.linalg.norm(m)
    return float(np.percentile(np.degrees(np.arccos(np.clip(u @ m, -1, 1))), 90))


def fit_ellipsoid(xyz: np.ndarray, check: bool = True, up: np.ndarray | None = None) -> EllipsoidFit:
    """Ellipsoid fit by algebraic least squares on a general quadric (the thesis' "ellipsoid fit").

    Solves ``D v = 1`` in the least-squares sense with rows
    ``D = [x^2, y^2, z^2, 2xy, 2xz, 2yz, 2x, 2y, 2z]``, as the MATLAB toolbox the thesis used
    (Petrov's ``ellipsoid_fit``, default option), then reads the centre, radii and axes off the
    quadric. The rows are at most ``FIT_MAX_SAMPLES`` of the finite samples, evenly in time
    (:func:`evenly_in_time`); the residual is over all of them.

    Parameters
    ----------
    xyz : ndarray, shape (n, 3)
        Field samples (µT); rows with NaN are ignored.
    check : bool
        Refuse (raise :class:`CalibrationError`) when the samples do not cover enough orientations
        to determine an ellipsoid, or the quadric found is not a plausible ellipsoid. With
        ``check=False`` only a quadric that is not an ellipsoid at all raises.
    up : ndarray, shape (n, 3), optional
        The phone's up direction per sample (from the accelerometer). When given, the attitude
        must also have changed by ``MIN_ATTITUDE_SPREAD_3D_DEG`` (see :func:`attitude_spread_deg`).

    Returns
    -------
    EllipsoidFit
    """
    x = np.asarray(xyz, dtype=float)
    x = x[finite_rows(x)]
    cov = coverage(x)
    if up is not None:
        cov.attitude_spread_deg = attitude_spread_deg(up)
    if check and not cov.enough_3d:
        raise CalibrationError(f"too few orientations for a 3-D ellipsoid fit: {cov.describe()}")
    if len(x) < 9:
        raise CalibrationError(f"a quadric has 9 unknowns: {len(x)} samples cannot determine it")
    # Centre and scale the data first: the normal equations of raw µT values are badly
    # conditioned (x^2 ~ 2500 beside 2x ~ 100), and the fit is invariant to this change of units.
    xs = evenly_in_time(x)
    mu = xs.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((xs - mu) ** 2, axis=1))))
    y = (xs - mu) / s
    X, Y, Z = y.T
    D = np.column_stack([X * X, Y * Y, Z * Z, 2 * X * Y, 2 * X * Z, 2 * Y * Z, 2 * X, 2 * Y, 2 * Z])
    v, *_ = np.linalg.lstsq(D, np.ones(len(y)), rcond=None)
    A = np.array([[v[0], v[3], v[4], v[6]],
                  [v[3], v[1], v[5], v[7]],
                  [v[4], v[5], v[2], v[8]],
                  [v[6], v[7], v[8], -1.0]])
    Q = A[:3, :3]
    try:
        c = -np.linalg.solve(Q, v[6:9])
    except np.linalg.LinAlgError:
        raise CalibrationError("the fitted quadric has no centre (degenerate samples)") from None
    T = np.eye(4)
    T[3, :3] = c
    R = T @ A @ T.T
    evals, evecs = np.linalg.eigh(Q / -R[3, 3])
    if not np.all(evals > 0):
        raise CalibrationError(f"the fitted quadric is not an ellipsoid (eigenvalues {np.round(evals, 4)}): "
                               f"{cov.describe()}")
    radii_y = 1.0 / np.sqrt(evals)
    center = mu + s * c
    radii = s * radii_y
    # Back to the original coefficients (for users who compare with the MATLAB toolbox): the
    # quadric (x - center)^T M (x - center) = 1 expanded and normalised so the constant is 1.
    M = evecs @ np.diag(1.0 / radii ** 2) @ evecs.T
    k = 1.0 - center @ M @ center
    lin = -(M @ center)
    coef = np.array([M[0, 0], M[1, 1], M[2, 2], M[0, 1], M[0, 2], M[1, 2], *lin]) / k
    W = evecs @ np.diag(1.0 / radii) @ evecs.T
    res = float(np.sqrt(np.mean((np.linalg.norm((x - center) @ W.T, axis=1) - 1.0) ** 2)))
    fit = EllipsoidFit(center, radii, evecs, coef, res, cov, len(x))
    if check and radii.max() / radii.min() > MAX_AXIS_RATIO:
        raise CalibrationError(f"ill-determined ellipsoid: radii {np.round(radii, 1)} µT differ by more than "
                               f"x{MAX_AXIS_RATIO}, not a phone's soft iron; {cov.describe()}")
    return fit


@dataclass
class HorizontalFit:
    """A 2-D ellipse fitted to the field in the plane perpendicular to ``normal``.

    For a phone held at one attitude and turned through many headings the field traces a ring in
    that plane; its centre gives the hard iron in the plane (the component along ``normal`` cannot
    be told from the vertical field and is left alone).

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal of the plane (device frame): the mean up direction.
    basis : ndarray, shape (3, 2)
        Two unit vectors spanning the plane (device frame).
    center : ndarray, shape (3,)
        Hard-iron estimate (µT), in the plane.
    radii : ndarray, shape (2,)
        Semi-axes (µT) of the ellipse.
    axes : ndarray, shape (2, 2)
        Their directions (columns, plane coordinates).
    residual_rms : float
        RMS relative misfit, as :attr:`EllipsoidFit.residual_rms`.
    coverage : Coverage
    n : int
    """

    normal: np.ndarray
    basis: np.ndarray
    center: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    residual_rms: float
    coverage: Coverage
    n: int

    def correct(self, xyz: np.ndarray) -> np.ndarray:
        """Field (µT) with the in-plane hard iron removed and the ellipse made a circle."""
        d = np.asarray(xyz, dtype=float) - self.center
        p = d @ self.basis
        W = self.axes @ np.diag(self.radii.min() / self.radii) @ self.axes.T
        return d + (p @ W.T - p) @ self.basis.T


def fit_horizontal(xyz: np.ndarray, up: np.ndarray, check: bool = True) -> HorizontalFit:
    """2-D ellipse fit of the field projected on the plane perpendicular to ``up``.

    Parameters
    ----------
    xyz : ndarray, shape (n, 3)
        Field samples (µT), device frame.
    up : ndarray, shape (3,)
        Mean up direction in the device frame (any length).
    check : bool
        Refuse when the ring is not covered well enough (fewer than ``MIN_SECTORS_2D`` of its
        15-degree sectors, judged around the fitted centre).

    Returns
    -------
    HorizontalFit
    """
    x = np.asarray(xyz, dtype=float)
    x = x[finite_rows(x)]
    n = np.asarray(up, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    basis = np.column_stack([a, np.cross(n, a)])
    p = x @ basis
    # The conic is fitted to at most FIT_MAX_SAMPLES samples evenly in time; the sectors and the
    # residual below are over all of them.
    ps = evenly_in_time(p)
    mu = ps.mean(axis=0) if len(ps) else np.zeros(2)
    s = float(np.sqrt(np.mean(np.sum((ps - mu) ** 2, axis=1)))) if len(ps) else 0.0
    if len(x) < 5 or s == 0:
        raise CalibrationError("too few samples for a 2-D fit")
    q = (ps - mu) / s
    X, Y = q.T
    D = np.column_stack([X * X, Y * Y, 2 * X * Y, 2 * X, 2 * Y])
    v, *_ = np.linalg.lstsq(D, np.ones(len(q)), rcond=None)
    Q = np.array([[v[0], v[2]], [v[2], v[1]]])
    c = -np.linalg.solve(Q, v[3:5])
    k = 1.0 + c @ Q @ c
    evals, evecs = np.linalg.eigh(Q / k)
    cov = coverage(x)
    if not np.all(evals > 0):
        raise CalibrationError(f"the fitted conic is not an ellipse: {cov.describe()}")
    radii = s / np.sqrt(evals)
    c_plane = mu + s * c
    sectors = _sector_share(np.arctan2(*(p - c_plane).T[::-1]))
    cov.sectors_2d = sectors
    W = evecs @ np.diag(1.0 / radii) @ evecs.T
    res = float(np.sqrt(np.mean((np.linalg.norm((p - c_plane) @ W.T, axis=1) - 1.0) ** 2)))
    fit = HorizontalFit(n, basis, basis @ c_plane, radii, evecs, res, cov, len(x))
    if check and sectors < MIN_SECTORS_2D:
        raise CalibrationError(f"the headings cover {100 * sectors:.0f}% of the circle's 15-degree sectors "
                               f"(a 2-D fit needs {100 * MIN_SECTORS_2D:.0f}%)")
    if check and radii.max() / radii.min() > MAX_AXIS_RATIO:
        raise CalibrationError(f"ill-determined ellipse: radii {np.round(radii, 1)} µT")
    return fit


# ----------------------------------------------------------------------------------------------
# The World Magnetic Model
# ----------------------------------------------------------------------------------------------

#: WMM coefficient files shipped with pygeomag 1.1.0: (first valid decimal year, file).
#: For 2015-2019 the original WMM2015 (released Dec 2014) is used, the model phones carried at the
#: time; WMM2015v2 (2019) differs from it by about 0.01 degree at Sydney.
WMM_FILES = ((2010.0, "wmm/WMM_2010.COF"), (2015.0, "wmm/WMM_2015.COF"), (2020.0, "wmm/WMM_2020.COF"),
             (2025.0, "wmm/WMM_2025.COF"))


@dataclass
class ModelField:
    """The World Magnetic Model's main field at one place and time.

    Attributes
    ----------
    declination_deg : float
        Degrees east of true north (east positive).
    inclination_deg : float
        Dip below the horizontal (degrees; negative in the southern hemisphere, field points up).
    total_uT, horizontal_uT : float
        Field strength and its horizontal part (µT).
    north_uT, east_uT, down_uT : float
        Components (µT).
    model : str
        Which model ("WMM-2015", ...).
    decimal_year : float
    """

    declination_deg: float
    inclination_deg: float
    total_uT: float
    horizontal_uT: float
    north_uT: float
    east_uT: float
    down_uT: float
    model: str
    decimal_year: float


def decimal_year(when: datetime | date) -> float:
    """Decimal year of a date or datetime (UTC), to the second."""
    if isinstance(when, datetime):
        if when.tzinfo is not None:
            when = when.astimezone(timezone.utc).replace(tzinfo=None)
        start = datetime(when.year, 1, 1)
        end = datetime(when.year + 1, 1, 1)
        return when.year + (when - start).total_seconds() / (end - start).total_seconds()
    return decimal_year(datetime(when.year, when.month, when.day))


def wmm_file(year: float) -> str:
    """The pygeomag coefficient file of the WMM valid at decimal ``year``."""
    for first, name in reversed(WMM_FILES):
        if first <= year < first + 5.0:
            return name
    raise ValueError(f"no World Magnetic Model in pygeomag covers {year:.2f} "
                     f"(models cover {WMM_FILES[0][0]:.0f}-{WMM_FILES[-1][0] + 5:.0f})")


@lru_cache(maxsize=8)
def _geomag(name: str):
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=name)


def model_field(lat_deg: float, lon_deg: float, when: datetime | date, alt_m: float = 0.0) -> ModelField:
    """World Magnetic Model main field at a place and time.

    Parameters
    ----------
    lat_deg, lon_deg : float
        WGS84 geodetic latitude and longitude (degrees).
    when : datetime or date
        When (a naive datetime is taken as UTC); selects the model valid then.
    alt_m : float
        Height above the WGS84 ellipsoid (m).

    Returns
    -------
    ModelField
    """
    year = decimal_year(when)
    name = wmm_file(year)
    r = _geomag(name).calculate(glat=float(lat_deg), glon=float(lon_deg), alt=float(alt_m) / 1000.0, time=year)
    return ModelField(float(r.d), float(r.i), r.f / 1000.0, r.h / 1000.0, r.x / 1000.0, r.y / 1000.0,
                      r.z / 1000.0, _geomag(name).model, year)


def declination(lat_deg: float, lon_deg: float, when: datetime | date, alt_m: float = 0.0) -> float:
    """Magnetic declination (degrees, east positive) from the World Magnetic Model.

    Parameters
    ----------
    lat_deg, lon_deg : float
        WGS84 latitude and longitude (degrees).
    when : datetime or date
        When (naive = UTC); the model valid on that date is used.
    alt_m : float
        Height above the ellipsoid (m).
    """
    return model_field(lat_deg, lon_deg, when, alt_m).declination_deg


def walk_model_field(walk) -> tuple[ModelField | None, str]:
    """The WMM field at a walk's first valid GPS fix and start date, or None with the reason.

    Without a date but with a fix, the reason gives the range the model spans at that place over
    the years pygeomag covers, so a reader knows how much a declination of 0 may be off.
    """
    gps = walk.gps
    ok = (np.isfinite(gps.lat) & np.isfinite(gps.lon)) if gps is not None and len(gps) else np.zeros(0, bool)
    if walk.meta.start_utc is None:
        if ok.any():
            i = int(np.flatnonzero(ok)[0])
            decs = [model_field(gps.lat[i], gps.lon[i], datetime(int(y0) + k, 7, 1)).declination_deg
                    for y0, _ in WMM_FILES for k in (0, 4)]
            return None, (f"the log has no absolute date (start_utc unknown); at its first fix "
                          f"({gps.lat[i]:.4f}, {gps.lon[i]:.4f}) the WMM declination spans "
                          f"{min(decs):+.1f} to {max(decs):+.1f} deg over {WMM_FILES[0][0]:.0f}-"
                          f"{WMM_FILES[-1][0] + 4:.0f}")
        return None, "the log has no absolute date (start_utc unknown)"
    if gps is None or len(gps) == 0:
        return None, "the log has no GPS fix"
    if not ok.any():
        return None, "the log has no valid GPS fix"
    i = int(np.flatnonzero(ok)[0])
    alt = float(gps.alt_m[i]) if np.isfinite(gps.alt_m[i]) else 0.0
    try:
        mf = model_field(gps.lat[i], gps.lon[i], walk.meta.start_utc, alt)
    except ValueError as e:
        return None, str(e)
    return mf, (f"{mf.model} at the first GPS fix ({gps.lat[i]:.5f}, {gps.lon[i]:.5f}) on "
                f"{walk.meta.start_utc:%Y-%m-%d}")


# ----------------------------------------------------------------------------------------------
# Tilt and heading
# ----------------------------------------------------------------------------------------------


def gravity_up(t_acc: np.ndarray, acc: np.ndarray, t_out: np.ndarray,
               cutoff_hz: float = GRAVITY_CUTOFF_HZ) -> np.ndarray:
    """Unit "up" vector in the device frame at times ``t_out`` from the specific force.

    The specific force of a phone held still points up (+9.81 on z face up). Walking adds
    accelerations at the step frequency; a zero-phase low-pass (Butterworth, forward-backward)
    removes them without delaying the tilt. The result is interpolated, per axis, from the
    accelerometer's timestamps to ``t_out`` (the magnetometer's own clock), then normalised.

    Parameters
    ----------
    t_acc : ndarray, shape (n,)
        Accelerometer times (s).
    acc : ndarray, shape (n, 3)
        Specific force (m/s^2), device frame.
    t_out : ndarray, shape (m,)
        Times (s) to return the up vector at.
    cutoff_hz : float
        Low-pass cut-off (Hz).

    Returns
    -------
    ndarray, shape (m, 3)
    """
    t_acc = np.asarray(t_acc, dtype=float)
    a = np.asarray(acc, dtype=float)
    ok = finite_rows(a)
    t_acc, a = t_acc[ok], a[ok]
    fs = 1.0 / float(np.median(np.diff(t_acc)))
    if cutoff_hz < 0.45 * fs and len(a) > 30:
        b, aa = signal.butter(GRAVITY_FILTER_ORDER, cutoff_hz / (fs / 2))
        a = signal.filtfilt(b, aa, a, axis=0, padlen=min(3 * max(len(b), len(aa)) * 10, len(a) - 1))
    t_out = np.asarray(t_out, dtype=float)
    if t_out.shape == t_acc.shape and np.array_equal(t_out, t_acc):
        up = a  # asked at the accelerometer's own times: nothing to interpolate
    else:
        up = np.column_stack([np.interp(t_out, t_acc, a[:, k]) for k in range(3)])
    return up / norm_rows(up, keepdims=True)


def gravity_gain(f_hz, fs_hz: float, cutoff_hz: float = GRAVITY_CUTOFF_HZ):
    """Gain of :func:`gravity_up`'s zero-phase low-pass at ``f_hz``: how much of a motion at that
    frequency (e.g. the steps' accelerations) stays in the tilt.

    Parameters
    ----------
    f_hz : float or array_like
        Frequencies (Hz).
    fs_hz : float
        The accelerometer's sample rate (Hz).
    cutoff_hz : float
        Low-pass cut-off (Hz).

    Returns
    -------
    float or ndarray
        ``|H(f)|^2`` (forward-backward run), between 0 and 1; 0.5 at ``cutoff_hz``.
    """
    b, a = signal.butter(GRAVITY_FILTER_ORDER, cutoff_hz / (fs_hz / 2))
    _, h = signal.freqz(b, a, worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=fs_hz)
    g = np.abs(h) ** 2
    return float(g[0]) if np.ndim(f_hz) == 0 else g


def top_below_horizon_deg(up: np.ndarray) -> np.ndarray:
    """Angle (degrees) of the phone's top (+y) below the horizontal, from up vectors in the device frame.

    0 for a phone lying flat, +90 for a phone held upright with its top pointing down (as in a
    trouser pocket), -90 for one held upright top up.

    Parameters
    ----------
    up : ndarray, shape (n, 3)
        Up direction in the device frame (any length), e.g. from :func:`tilt_up`.

    Returns
    -------
    ndarray, shape (n,)
        Degrees, between -90 and 90.
    """
    u = np.asarray(up, dtype=float)
    return np.degrees(np.arcsin(np.clip(-u[:, 1] / norm_rows(u), -1.0, 1.0)))


def tilt_up(walk, t_out: np.ndarray, cutoff_hz: float = GRAVITY_CUTOFF_HZ) -> tuple[np.ndarray, str]:
    """Unit up vector (device frame) at ``t_out``: accelerometer below ``cutoff_hz``, gyro above.

    A complementary filter written without a loop. The low band is :func:`gravity_up` (the
    specific force low-passed at zero phase). The high band is the small rotation the gyro measured
    in the same band: its integrated rate, high-passed at the same cut-off (which also removes its
    bias), turns the low-band up vector by ``du = -theta x u`` (a vector fixed in the world, seen
    from a rotating device). So the sway of the hand at the step frequency, which the low-pass
    removes from the accelerometer, is put back from the gyro, while the steps' accelerations stay
    out. The small-angle form holds because the band above the cut-off carries only a few degrees.
    Without a gyro, the low band alone.

    Parameters
    ----------
    walk : Walk
        ``accel`` (m/s^2, specific force) and optionally ``gyro`` (rad/s), each on its own clock;
        the gyro is interpolated to the accelerometer's times explicitly.
    t_out : ndarray, shape (m,)
        Times (s) to return the up vector at.
    cutoff_hz : float
        Cross-over frequency (Hz).

    Returns
    -------
    up : ndarray, shape (m, 3)
    how : str
        One line saying which bands came from which sensor.
    """
    ta = np.asarray(walk.accel.t, dtype=float)
    a = np.asarray(walk.accel.xyz, dtype=float)
    ok = finite_rows(a)
    ta, a = ta[ok], a[ok]
    fs = 1.0 / float(np.median(np.diff(ta)))
    low = gravity_up(ta, a, ta, cutoff_hz)
    how = f"accelerometer low-passed at {cutoff_hz:g} Hz (zero phase)"
    g = walk.gyro
    if g is not None and len(g) > 30 and cutoff_hz < 0.45 * fs:
        gok = finite_rows(g.xyz)
        w = np.column_stack([np.interp(ta, g.t[gok], g.xyz[gok, k]) for k in range(3)])
        # Trapezoid rule: a rectangle sum lags half a sample (7 degrees of phase at 1.8 Hz, 50 Hz).
        theta = integrate.cumulative_trapezoid(w, ta, axis=0, initial=0.0)
        b, aa = signal.butter(GRAVITY_FILTER_ORDER, cutoff_hz / (fs / 2), "high")
        theta = signal.filtfilt(b, aa, theta, axis=0, padlen=min(60, len(ta) - 1))
        low = low - cross_rows(theta, low)
        low /= norm_rows(low, keepdims=True)
        how += f", gyro above {cutoff_hz:g} Hz (complementary, zero phase)"
    up = np.column_stack([np.interp(t_out, ta, low[:, k]) for k in range(3)])
    return up / norm_rows(up, keepdims=True), how


def heading_from_field(m: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Magnetic heading (degrees, [0, 360)) of the phone, tilt compensated, from the axis convention.

    The direction whose heading is returned is ``f = up x x_device``: the horizontal direction at
    right angles to the phone's x axis (its short edge). For a phone lying face up that is the top
    of the phone (+y); held upright in front of the face it is the back of the phone (-z, where the
    camera looks); held top down it is +z. iOS's ``CLHeading`` follows it flat (the thesis walk)
    and top down (the SensorLog v5 walk, where +z matches it better than +y or -z); no log here
    holds a phone upright. It never becomes undefined while the x axis stays off the vertical.
    East is ``m x up`` and north ``up x east``; the heading is ``atan2(f . east, f . north)``.
    No angle convention or offset is needed. Without ``up`` the phone is taken as level face up,
    which gives the textbook ``atan2(-mx, my)``.

    Parameters
    ----------
    m : ndarray, shape (n, 3)
        Magnetic field (µT, any scale), device frame (x right, y top, z out of the screen).
    up : ndarray, shape (n, 3) or (3,), optional
        Up direction in the device frame (any length); default (0, 0, 1).
    """
    m = np.asarray(m, dtype=float)
    if up is None:
        return wrap360(np.degrees(np.arctan2(-m[:, 0], m[:, 1])))
    u = np.broadcast_to(np.asarray(up, dtype=float), m.shape)
    u = u / norm_rows(u, keepdims=True)
    east = cross_rows(m, u)
    north = cross_rows(u, east)
    f = cross_rows(u, np.broadcast_to([1.0, 0.0, 0.0], u.shape))
    return wrap360(np.degrees(np.arctan2(dot_rows(f, east), dot_rows(f, north))))


def thesis_tilt_heading(m: np.ndarray, roll_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """The thesis' eq. 4.3.2.2 as written, before its offset and declination (degrees, [0, 360)).

    ``Xh = Xm cos(pitch) + Zm sin(pitch)``,
    ``Yh = Xm sin(roll) sin(pitch) + Ym cos(roll) - Zm sin(roll) cos(pitch)``,
    heading ``= atan2(Yh, Xh)``. The formula (from ST's AN3192) is written for a sensor whose x
    axis points forward; on a phone, whose forward axis is y, it measures the angle of the field
    from the x axis, which is why the thesis needed a ~90 degree "offset".

    Parameters
    ----------
    m : ndarray, shape (n, 3)
        Calibrated field (µT).
    roll_deg, pitch_deg : ndarray, shape (n,)
        From :func:`walktraj.attitude.thesis_tilt` (degrees).
    """
    m = np.asarray(m, dtype=float)
    r, p = np.radians(roll_deg), np.radians(pitch_deg)
    xh = m[:, 0] * np.cos(p) + m[:, 2] * np.sin(p)
    yh = m[:, 0] * np.sin(r) * np.sin(p) + m[:, 1] * np.cos(r) - m[:, 2] * np.sin(r) * np.cos(p)
    return wrap360(np.degrees(np.arctan2(yh, xh)))


def thesis_heading(m_cal: np.ndarray, t_mag: np.ndarray, walk) -> np.ndarray:
    """The thesis' magnetic heading before declination: eq. 4.3.2.2 minus the 87 degree offset.

    Pitch and roll come from the accelerometer filtered the program's way (a = 0.5, six passes)
    through :func:`walktraj.attitude.thesis_tilt`, interpolated to the magnetometer's times (the
    program took them from the same CSV row).
    """
    acc = thesis_program_filter(walk.accel.ios_g(), 0.5, 6)
    roll, pitch = thesis_tilt(acc)
    roll_m = np.interp(t_mag, walk.accel.t, roll)
    pitch_m = np.interp(t_mag, walk.accel.t, pitch)
    return wrap360(thesis_tilt_heading(m_cal, roll_m, pitch_m) - THESIS_IPHONE_OFFSET_DEG)


# ----------------------------------------------------------------------------------------------
# Choosing a calibration, disturbances, the heading of a walk
# ----------------------------------------------------------------------------------------------


@dataclass
class Calibration:
    """The calibration chosen for a walk.

    Attributes
    ----------
    kind : str
        "3-D", "2-D" or "none".
    source : str
        "calibration log", "walk" or "" (none).
    reason : str
        Why this one (and why not the others).
    fit : EllipsoidFit or HorizontalFit or None
    radius_uT : float or None
        Radius of the corrected sphere (µT): the model's field strength when known.
    """

    kind: str
    source: str
    reason: str
    fit: EllipsoidFit | HorizontalFit | None = None
    radius_uT: float | None = None

    def apply(self, xyz: np.ndarray) -> np.ndarray:
        """Corrected field (µT), shape (n, 3)."""
        if self.fit is None:
            return np.asarray(xyz, dtype=float)
        if isinstance(self.fit, EllipsoidFit):
            return self.fit.correct(xyz, self.radius_uT)
        return self.fit.correct(xyz)


def _spread(xyz: np.ndarray) -> float:
    """Spread of the field strength (µT): its interquartile range (robust to disturbances)."""
    f = norm_rows(xyz)
    f = f[np.isfinite(f)]
    q1, q3 = np.percentile(f, [25, 75])
    return float(q3 - q1)


def _sensor_units(cal: "Calibration", xyz: np.ndarray) -> np.ndarray:
    """Corrected field kept at the sensor's own scale (geometric-mean radius), to compare spreads."""
    if isinstance(cal.fit, EllipsoidFit):
        return cal.fit.correct(xyz, float(np.prod(cal.fit.radii) ** (1 / 3)))
    return cal.apply(xyz)


def platform_calibrated(mag) -> str:
    """Why a magnetometer stream is already calibrated by the platform ("" when it is not known to be).

    ``Magnetometer.calibrated`` says so when the log does (Android's calibrated sensor, Sensor
    Logger's Magnetometer.csv). iOS's ``CLHeading`` x/y/z (the only field in the 2015 SensorLog
    logs) is calibrated too: in the SensorLog v5 log, which has all three, it equals CoreMotion's
    calibrated ``motionMagneticField`` to the last digit, and is about 90 µT away from the raw
    ``magnetometer`` columns (chapter 3 measures this).
    """
    if "clheading" in (mag.source or "").lower():
        return ("iOS already calibrated CLHeading's field (it equals CoreMotion's calibrated field in "
                "SensorLog v5 logs)")
    if mag.calibrated:
        return "the platform already calibrated this magnetometer stream"
    return ""


def choose_calibration(walk, calibration_walk=None, model: ModelField | None = None,
                       up: np.ndarray | None = None) -> Calibration:
    """Pick the calibration for a walk: 3-D, 2-D or none, with the reason.

    Tried in order: a 3-D ellipsoid on the calibration log, a 3-D ellipsoid on the walk itself, a
    2-D ellipse on the walk in the plane perpendicular to its mean up direction, none. A fit is
    accepted only if its data cover enough orientations (:func:`coverage`), it is a plausible
    ellipsoid, and applying it does not widen the spread of the walk's field strength (a
    calibration that makes the walk less spherical is wrong for this walk, e.g. taken elsewhere).

    Parameters
    ----------
    walk : Walk
        Needs ``walk.mag`` and ``walk.accel``.
    calibration_walk : Walk, optional
        A separate calibration log (figure-eight waving).
    model : ModelField, optional
        Sets the corrected sphere's radius to the model's field strength.
    up : ndarray, shape (n, 3), optional
        Unit up vectors at the walk's magnetometer times, ``tilt_up(walk, walk.mag.t)[0]``; given
        by :func:`compass_heading`, which needs them anyway, so they are not computed twice.
    """
    xyz = walk.mag.xyz
    radius = model.total_uT if model is not None else None
    cal = Calibration("none", "", "")
    notes = []
    # the field-strength spreads of a long log are those of its samples evenly in time (as the fits)
    xyz_even = evenly_in_time(xyz)
    spread_raw = _spread(xyz_even)
    already = platform_calibrated(walk.mag)

    def accept(cal, label):
        s = _spread(_sensor_units(cal, xyz_even))
        if s > spread_raw:
            notes.append(f"{label}: rejected, it widens the interquartile range of the walk's field "
                         f"strength ({spread_raw:.1f} -> {s:.1f} µT)")
            return False
        cal.reason = (f"{label} ({cal.fit.coverage.describe()}; residual {100 * cal.fit.residual_rms:.1f}%); "
                      f"interquartile range of the walk's field strength {spread_raw:.1f} -> {s:.1f} µT"
                      + ("; " + "; ".join(notes) if notes else ""))
        return True

    if up is None:
        up, _ = tilt_up(walk, walk.mag.t)
    if calibration_walk is not None and calibration_walk.mag is not None:
        try:
            up_c, _ = tilt_up(calibration_walk, calibration_walk.mag.t)
            cal = Calibration("3-D", "calibration log", "", fit_ellipsoid(calibration_walk.mag.xyz, up=up_c), radius)
            if accept(cal, "3-D ellipsoid fitted on the calibration log") and not already:
                return cal
        except CalibrationError as e:
            notes.append(f"calibration log refused: {e}")
    if already:
        return Calibration("none", "", f"no calibration: {already}" + ("; " + "; ".join(notes) if notes else "")
                           + (f"; the calibration log's fit would have passed the checks: {cal.reason}"
                              if cal.reason else ""))
    try:
        cal = Calibration("3-D", "walk", "", fit_ellipsoid(xyz, up=up), radius)
        if accept(cal, "3-D ellipsoid fitted on the walk itself"):
            return cal
    except CalibrationError as e:
        notes.append(f"3-D fit on the walk refused: {e}")
    up_mean = up.mean(axis=0)
    up_mean /= np.linalg.norm(up_mean)
    tilt90 = attitude_spread_deg(up)
    if tilt90 > MAX_ATTITUDE_SPREAD_2D_DEG:
        notes.append(f"2-D fit on the walk refused: the phone's attitude varied (90% of samples within "
                     f"{tilt90:.0f} deg of the mean up direction, a ring needs {MAX_ATTITUDE_SPREAD_2D_DEG:.0f})")
    else:
        try:
            fit = fit_horizontal(xyz, up_mean)
            label = (f"2-D horizontal ellipse fitted on the walk (phone held at one attitude, 90% within "
                     f"{tilt90:.0f} deg)")
            if model is not None:
                # The ring cannot see the hard iron along the mean up axis, but a tilting phone
                # leaks it into the horizontal. The model's vertical field pins it: the field's up
                # component must be -down.
                ok = finite_rows(xyz)
                vert = np.sum((xyz[ok] - fit.center) * up[ok], axis=1) + model.down_uT
                h_up = float(np.median(vert / (up[ok] @ fit.normal)))
                fit.center = fit.center + h_up * fit.normal
                label += f", hard iron along the up axis {h_up:+.1f} µT from the model's vertical field"
            else:
                label += ", hard iron along the up axis unknown (no model field), left at 0"
            cal = Calibration("2-D", "walk", "", fit)
            if accept(cal, label):
                return cal
        except CalibrationError as e:
            notes.append(f"2-D fit on the walk refused: {e}")
    return Calibration("none", "", "no calibration: " + "; ".join(notes))


def disturbance_flags(t: np.ndarray, m: np.ndarray, up: np.ndarray, ref_total_uT: float,
                      ref_dip_deg: float, window_s: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples where the field is disturbed: strength or inclination far from the reference.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s).
    m : ndarray, shape (n, 3)
        Calibrated field (µT).
    up : ndarray, shape (n, 3)
        Unit up direction (device frame).
    ref_total_uT, ref_dip_deg : float
        Expected strength (µT) and inclination (degrees, positive down).
    window_s : float
        Running-median window (s) applied before thresholding, so single noisy samples are not
        spans.

    Returns
    -------
    disturbed : ndarray of bool, shape (n,)
    total_uT : ndarray, shape (n,)
        Field strength (µT).
    dip_deg : ndarray, shape (n,)
        Inclination (degrees, positive down).
    """
    total = norm_rows(m)
    dip = np.degrees(np.arcsin(np.clip(-dot_rows(m, up) / total, -1, 1)))
    k = max(1, int(round(window_s / float(np.median(np.diff(t)))))) | 1
    tot_s = ndimage.median_filter(total, size=k, mode="nearest")
    dip_s = ndimage.median_filter(dip, size=k, mode="nearest")
    bad = (np.abs(tot_s / ref_total_uT - 1.0) > DISTURBANCE_FIELD_FRACTION) | (np.abs(dip_s - ref_dip_deg) > DISTURBANCE_DIP_DEG)
    return bad, total, dip


def spans(t: np.ndarray, flags: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of True in ``flags`` as (start_s, end_s)."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    d = np.diff(f.astype(int))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


@dataclass
class CompassHeading:
    """A compass heading computed from a walk's magnetometer.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times (s) of the magnetometer samples.
    magnetic_deg, true_deg : ndarray, shape (n,)
        Heading of the top of the phone from magnetic / true north (degrees, [0, 360)).
    declination_deg : float
        Declination added to get ``true_deg`` (degrees east).
    declination_source : str
        Where it came from.
    calibration : str
        "3-D", "2-D" or "none".
    reason : str
        Why that calibration.
    disturbed : ndarray of bool, shape (n,)
        Field strength or inclination far from the model (or the walk's median without one).
    method : str
        "default", "thesis" or "raw".
    field_uT, dip_deg : ndarray, shape (n,)
        Corrected field strength (µT) and inclination (degrees, positive down) per sample.
    model : ModelField or None
    cal : Calibration
    """

    t: np.ndarray
    magnetic_deg: np.ndarray
    true_deg: np.ndarray
    declination_deg: float
    declination_source: str
    calibration: str
    reason: str
    disturbed: np.ndarray
    method: str
    field_uT: np.ndarray
    dip_deg: np.ndarray
    model: ModelField | None = None
    cal: Calibration | None = None
    m_corrected: np.ndarray | None = field(default=None, repr=False)

    def disturbed_spans(self) -> list[tuple[float, float]]:
        """Disturbed intervals (start_s, end_s)."""
        return spans(self.t, self.disturbed)

    def compare(self, heading) -> dict:
        """Absolute differences (degrees) from the phone's own magnetic heading.

        Our heading is interpolated (across the 0/360 seam) to the phone's heading update times
        (the two streams need not share timestamps).

        Parameters
        ----------
        heading : PhoneHeading
        """
        ok = np.isfinite(heading.magnetic_deg) & (heading.t >= self.t[0]) & (heading.t <= self.t[-1])
        if not ok.any():
            return {"n": 0, "median_abs_diff_deg": None, "p95_abs_diff_deg": None, "bias_deg": None}
        ours = interp_angle(heading.t[ok], self.t, self.magnetic_deg)
        d = angdiff(ours, heading.magnetic_deg[ok])
        return {"n": int(ok.sum()), "median_abs_diff_deg": float(np.median(np.abs(d))),
                "p95_abs_diff_deg": float(np.percentile(np.abs(d), 95)), "bias_deg": float(np.median(d))}

    def summary(self, heading=None) -> dict:
        """Plain-data summary (JSON-serialisable); with the phone's heading, the differences."""
        out = {
            "method": self.method,
            "calibration": self.calibration,
            "reason": self.reason,
            "declination_deg": self.declination_deg,
            "declination_source": self.declination_source,
            "model_total_uT": self.model.total_uT if self.model else None,
            "model_inclination_deg": self.model.inclination_deg if self.model else None,
            "field_median_uT": float(np.nanmedian(self.field_uT)),
            "dip_median_deg": float(np.nanmedian(self.dip_deg)),
            "disturbed_fraction": float(np.mean(self.disturbed)),
            "disturbed_spans": [[round(a, 2), round(b, 2)] for a, b in self.disturbed_spans()],
            "median_abs_diff_deg": None,
            "p95_abs_diff_deg": None,
        }
        if heading is not None:
            c = self.compare(heading)
            out.update({k: c[k] for k in ("median_abs_diff_deg", "p95_abs_diff_deg", "bias_deg")})
            out["n_compared"] = c["n"]
        return out


def compass_heading(walk, calibration_walk=None, method: str = "default") -> CompassHeading:
    """Compass heading of a walk from its magnetometer and accelerometer.

    Parameters
    ----------
    walk : Walk
        Needs ``walk.mag`` and ``walk.accel``; GPS and ``meta.start_utc`` give the declination.
    calibration_walk : Walk, optional
        A separate compass-calibration log (the thesis' set 2).
    method : {"default", "thesis", "raw"}
        * "default": calibration chosen by :func:`choose_calibration`, tilt compensation by the
          axis convention with the up vector of :func:`tilt_up` (accelerometer below 0.5 Hz, gyro
          above), WMM declination.
        * "thesis": the thesis' program: 3-D fit on the calibration log (the walk itself when
          none is given), soft iron to the shortest radius, eq. 4.3.2.2 with the program's
          filtered pitch/roll, minus 87 degrees, plus 12.33 degrees.
        * "raw": ``atan2(-mx, my)`` on the uncalibrated field (phone taken as level), WMM
          declination.

    Returns
    -------
    CompassHeading
    """
    if method not in ("default", "thesis", "raw"):
        raise ValueError(f"method must be 'default', 'thesis' or 'raw', not {method!r}")
    if walk.mag is None:
        raise ValueError(f"{walk.source}: the log has no magnetometer stream")
    if len(walk.mag) < 10:
        raise ValueError(f"{walk.source}: too short: {len(walk.mag)} magnetometer samples; at least 10 are needed")
    t = walk.mag.t
    xyz = walk.mag.xyz
    model, model_note = walk_model_field(walk)
    up, tilt_note = tilt_up(walk, t)

    if method == "thesis":
        src = calibration_walk if calibration_walk is not None else walk
        label = ("calibration log" if calibration_walk is not None
                 else "walk itself (no calibration log given), no coverage check")
        try:
            fit = fit_ellipsoid(src.mag.xyz, check=False)
            cal = Calibration("3-D", label, f"the thesis' way: 3-D ellipsoid on the {label.split(',')[0]}, no coverage "
                              f"check ({fit.coverage.describe()}), soft iron scaled to the shortest radius", fit, None)
        except CalibrationError as e:
            cal = Calibration("none", "", f"the thesis' 3-D fit failed on the {label}: {e}")
        m = cal.apply(xyz)
        mag_deg = thesis_heading(m, t, walk)
        dec, dec_src = THESIS_DECLINATION_DEG, "the thesis' constant (12.33 degrees, from a website)"
    else:
        if method == "raw":
            cal = Calibration("none", "", "raw formula: no calibration, phone taken as level")
            m = np.asarray(xyz, dtype=float)
            mag_deg = heading_from_field(m)
        else:
            cal = choose_calibration(walk, calibration_walk, model, up)
            m = cal.apply(xyz)
            mag_deg = heading_from_field(m, up)
            cal.reason += f"; tilt: {tilt_note}"
        if model is not None:
            dec, dec_src = model.declination_deg, model_note
        else:
            dec, dec_src = 0.0, f"declination 0, no World Magnetic Model value: {model_note}"

    if model is not None:
        ref_total, ref_dip = (model.total_uT if cal.kind == "3-D" and method == "default" else None), model.inclination_deg
    else:
        ref_total, ref_dip = None, None
    total = norm_rows(m)
    # Without a model (or when the calibration does not fix the scale) the walk's own median is
    # the reference: a disturbance is a departure from the field seen most of the walk.
    dip_all = np.degrees(np.arcsin(np.clip(-dot_rows(m, up) / total, -1, 1)))
    if ref_total is None:
        ref_total = float(np.nanmedian(total))
    if ref_dip is None or cal.kind == "none":
        ref_dip = float(np.nanmedian(dip_all))
    disturbed, total, dip = disturbance_flags(t, m, up, ref_total, ref_dip)
    return CompassHeading(t, mag_deg, wrap360(mag_deg + dec), float(dec), dec_src, cal.kind, cal.reason,
                          disturbed, method, total, dip, model, cal, m)


# ----------------------------------------------------------------------------------------------
# Evaluation against the phone's own heading
# ----------------------------------------------------------------------------------------------

#: Methods compared per walk, in table order, with a readable name.
METHODS = {"raw": "raw formula atan2(-mx, my)", "thesis": "thesis (eq. 4.3.2.2, -87, +12.33)",
           "default": "ours (convention, tilt, WMM)"}


def heading_differences(walk, calibration_walk=None, walk_id: str = "") -> list[dict]:
    """Per method, the heading's differences from the phone's magnetic heading, one dict each.

    Keys: ``walk``, ``method``, ``calibration``, ``fitted_on`` (what the calibration was fitted on:
    "calibration log", "walk", the thesis' "walk itself ..., no coverage check", or ""), ``reason``, ``declination_deg``,
    ``median_abs_diff_deg``, ``p95_abs_diff_deg``, ``bias_deg`` (median signed difference),
    ``n_compared``, ``disturbed_fraction``. The differences are None when the log has no phone
    heading.
    """
    rows = []
    ref = reference_kind(walk)
    for method in METHODS:
        ch = compass_heading(walk, calibration_walk=calibration_walk, method=method)
        s = ch.summary(walk.heading)
        rows.append({"walk": walk_id or walk.source, "method": method, "calibration": s["calibration"],
                     "fitted_on": ch.cal.source if ch.cal is not None else "", "reason": s["reason"], "declination_deg": s["declination_deg"],
                     "median_abs_diff_deg": s["median_abs_diff_deg"], "p95_abs_diff_deg": s["p95_abs_diff_deg"],
                     "bias_deg": s.get("bias_deg"), "n_compared": s.get("n_compared", 0),
                     "disturbed_fraction": s["disturbed_fraction"], "reference": ref})
    return rows


def reference_kind(walk) -> str:
    """What the log's own heading is, so a difference from it can be read correctly."""
    if walk.heading is None:
        return "none in the log"
    fmt = walk.meta.format
    if fmt == "sensorlogger":
        return "Sensor Logger Compass.csv: atan2(-mx, my) of the OS-calibrated field, not tilt-compensated"
    if fmt.startswith("sensorlog"):
        return "iOS CLHeading (tilt-compensated, calibrated, fused by iOS)"
    return f"the log's heading ({fmt})"


def sensorlog_field_columns(path) -> dict[str, np.ndarray]:
    """The three magnetic-field column groups of a SensorLog v5 CSV (or zip), row by row (µT).

    Returns a dict with ``"magnetometer"`` (raw CMMagnetometer), ``"locationHeading"`` (the
    field CLHeading reports with its heading) and ``"motionMagneticField"`` (CoreMotion's
    calibrated field), each shape (n, 3), NaN where invalid: the evidence for which of them iOS
    has already calibrated. Missing groups are left out.
    """
    import io
    import re
    import zipfile

    import pandas as pd

    p = str(path)
    if p.endswith(".zip"):
        with zipfile.ZipFile(p) as z:
            name = next(n for n in z.namelist() if n.endswith(".csv"))
            df = pd.read_csv(io.BytesIO(z.read(name)), low_memory=False)
    else:
        df = pd.read_csv(p, low_memory=False)
    df.columns = [re.sub(r"\(.*\)$", "", c) for c in df.columns]
    out = {}
    for g in ("magnetometer", "locationHeading", "motionMagneticField"):
        cols = [f"{g}{a}" for a in "XYZ"]
        if all(c in df.columns for c in cols):
            v = df[cols].apply(pd.to_numeric, errors="coerce").to_numpy(float, copy=True)
            v[v == -9999.0] = np.nan
            out[g] = v
    return out


def sensorlogger_calibrated_field(path, walk) -> tuple[np.ndarray, np.ndarray]:
    """Sensor Logger's OS-calibrated ``Magnetometer.csv`` on the walk's time base.

    Parameters
    ----------
    path : path-like
        The Sensor Logger zip.
    walk : Walk
        The same log loaded (for its time origin ``meta.t0_unix``).

    Returns
    -------
    t : ndarray, shape (n,)
        Times (s) from the walk's origin.
    xyz : ndarray, shape (n, 3)
        Field (µT), device frame.
    """
    import io
    import zipfile

    import pandas as pd

    with zipfile.ZipFile(str(path)) as z:
        name = next(n for n in z.namelist() if n.endswith("/Magnetometer.csv") or n == "Magnetometer.csv")
        df = pd.read_csv(io.BytesIO(z.read(name)))
    return df["time"].to_numpy(float) / 1e9 - walk.meta.t0_unix, df[["x", "y", "z"]].to_numpy(float)


def sensorlogger_compass_check(path, walk) -> dict:
    """How Sensor Logger's ``Compass.csv`` bearing relates to its OS-calibrated ``Magnetometer.csv``.

    Sensor Logger's "compass" is not an independent heading: it is ``atan2(-mx, my)`` of the
    calibrated field, with no tilt compensation. This measures that on a log, so the book can say
    what its comparison means.

    Returns
    -------
    dict with ``max_abs_diff_deg`` and ``median_abs_diff_deg`` between the Compass bearing and
    ``atan2(-mx, my)`` of Magnetometer.csv interpolated to the bearing times, and ``n``.
    """
    t, m = sensorlogger_calibrated_field(path, walk)
    level = heading_from_field(m)
    h = walk.heading
    ok = np.isfinite(h.magnetic_deg) & (h.t >= t[0]) & (h.t <= t[-1])
    d = np.abs(angdiff(interp_angle(h.t[ok], t, level), h.magnetic_deg[ok]))
    return {"n": int(ok.sum()), "max_abs_diff_deg": float(d.max()), "median_abs_diff_deg": float(np.median(d))}


def calibration_vs_platform(walk, ch: CompassHeading, t_platform: np.ndarray, xyz_platform: np.ndarray) -> dict:
    """Our calibration judged against the platform's own: both fields through the same heading formula.

    The platform's calibrated field (iOS CoreMotion, Android's calibrated sensor) is interpolated to
    the magnetometer's times, turned into a heading with the same up vectors as ours, and compared
    with our heading: what is left is the difference between the two calibrations alone, whatever
    the phone's own heading stream is.

    Parameters
    ----------
    walk : Walk
    ch : CompassHeading
        Our heading of ``walk`` (method "default" or "raw").
    t_platform : ndarray, shape (n,)
        Times (s) of the platform's calibrated field.
    xyz_platform : ndarray, shape (n, 3)
        The platform's calibrated field (µT).

    Returns
    -------
    dict with ``median_abs_diff_deg``, ``p95_abs_diff_deg``, ``n``.
    """
    return _vs_platform_field(walk, t_platform, xyz_platform, ch.t, ch.magnetic_deg, np.ones(len(ch.t), bool))


def _vs_platform_field(walk, t_platform, xyz_platform, t_s, heading_deg, keep) -> dict:
    """|heading - the platform field's tilt-compensated heading| (degrees) at ``t_s[keep]`` inside
    the platform field's time span: median, 95th percentile and count."""
    ok = finite_rows(xyz_platform)
    tp, xp = np.asarray(t_platform, dtype=float)[ok], np.asarray(xyz_platform, dtype=float)[ok]
    sel = keep & (t_s >= tp[0]) & (t_s <= tp[-1])
    t = t_s[sel]
    plat = np.column_stack([np.interp(t, tp, xp[:, k]) for k in range(3)])
    up, _ = tilt_up(walk, t)
    d = np.abs(angdiff(heading_deg[sel], heading_from_field(plat, up)))
    return {"n": int(sel.sum()), "median_abs_diff_deg": float(np.median(d)),
            "p95_abs_diff_deg": float(np.percentile(d, 95))}


def platform_field_vs_log_heading(walk, t_platform: np.ndarray, xyz_platform: np.ndarray) -> dict:
    """The platform's own calibrated field through our tilt-compensated formula, against the log's heading.

    No calibration of ours enters: what is left is how far the log's own heading stream is from a
    tilt-compensated heading of the platform's field. For Sensor Logger, whose Compass.csv is the
    level formula of that same field (:func:`sensorlogger_compass_check`), it is the tilt
    compensation alone.

    Parameters
    ----------
    walk : Walk
        Needs ``heading`` (the log's magnetic heading) and ``accel`` (for :func:`tilt_up`).
    t_platform : ndarray, shape (n,)
        Times (s) of the platform's calibrated field.
    xyz_platform : ndarray, shape (n, 3)
        The platform's calibrated field (µT).

    Returns
    -------
    dict with ``median_abs_diff_deg``, ``p95_abs_diff_deg`` (degrees) and ``n``.
    """
    h = walk.heading
    return _vs_platform_field(walk, t_platform, xyz_platform, h.t, h.magnetic_deg, np.isfinite(h.magnetic_deg))
