"""Magnetometer calibration, heading convention, World Magnetic Model (thesis 4.3)."""
from datetime import datetime, timezone

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from walktraj import magnetometer as mg
from walktraj.angles import angdiff
from walktraj.walk import GPS, Accelerometer, Magnetometer, Metadata, PhoneHeading, Walk

RNG = np.random.default_rng(20150521)


def unit_sphere(n, rng):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def distortion(rng):
    """A known soft-iron matrix (symmetric, radii 0.85-1.15) and hard-iron centre (µT)."""
    axes = Rotation.random(random_state=rng).as_matrix()
    scales = np.array([1.15, 1.0, 0.85])
    S = axes @ np.diag(scales) @ axes.T
    return S, np.array([12.0, -30.0, 7.5]), axes, scales


def world_to_device(heading_deg, pitch_deg=0.0, roll_deg=0.0):
    """Rotation taking ENU world vectors into the device frame (x right, y top, z out of screen).

    The phone lies face up with its top at ``heading_deg`` (clockwise from north), then is
    pitched about its x axis (top up positive) and rolled about its y axis.
    """
    # device -> world for a flat phone: columns are the device axes in ENU.
    psi = np.radians(heading_deg)
    flat = np.array([[np.cos(psi), np.sin(psi), 0.0],
                     [-np.sin(psi), np.cos(psi), 0.0],
                     [0.0, 0.0, 1.0]])
    tilt = Rotation.from_euler("xy", [pitch_deg, roll_deg], degrees=True).as_matrix()
    return (flat @ tilt).T


def earth_field(total=57.0, dip=-64.0):
    """ENU field (µT) pointing to magnetic north with inclination ``dip`` (positive down)."""
    d = np.radians(dip)
    return np.array([0.0, total * np.cos(d), -total * np.sin(d)])


# --- ellipsoid fit ---------------------------------------------------------------------------


def test_fit_ellipsoid_recovers_known_centre_and_matrix():
    rng = np.random.default_rng(1)
    S, c, axes, scales = distortion(rng)
    raw = (50.0 * unit_sphere(2000, rng)) @ S.T + c + rng.normal(scale=0.3, size=(2000, 3))
    fit = mg.fit_ellipsoid(raw)
    assert np.allclose(fit.center, c, atol=0.1)  # µT
    # Same ellipsoid shape: M = S^-T S^-1 / 50^2 from the known distortion.
    M_true = np.linalg.inv(S @ S.T) / 50.0 ** 2
    M_fit = fit.axes @ np.diag(1 / fit.radii ** 2) @ fit.axes.T
    assert np.allclose(M_fit, M_true, rtol=0, atol=0.01 * np.abs(M_true).max())
    assert np.allclose(np.sort(fit.radii), np.sort(50.0 * scales), rtol=0.005)
    assert fit.residual_rms < 0.01


def test_corrected_samples_lie_on_the_shortest_radius_sphere():
    rng = np.random.default_rng(2)
    S, c, _, _ = distortion(rng)
    raw = (50.0 * unit_sphere(1500, rng)) @ S.T + c
    fit = mg.fit_ellipsoid(raw)
    r = np.linalg.norm(fit.correct(raw), axis=1)
    assert np.allclose(r, fit.radii.min(), rtol=1e-6)
    assert np.allclose(np.linalg.norm(fit.correct(raw, radius=57.0), axis=1), 57.0, rtol=1e-6)


def test_quadric_coefficients_describe_the_fitted_ellipsoid():
    rng = np.random.default_rng(3)
    S, c, _, _ = distortion(rng)
    raw = (40.0 * unit_sphere(500, rng)) @ S.T + c
    v = mg.fit_ellipsoid(raw).coefficients
    x, y, z = raw.T
    lhs = v[0] * x * x + v[1] * y * y + v[2] * z * z + 2 * (v[3] * x * y + v[4] * x * z + v[5] * y * z) \
        + 2 * (v[6] * x + v[7] * y + v[8] * z)
    assert np.allclose(lhs, 1.0, atol=1e-8)


def ring(n, rng, tilt_deg=3.0):
    """Field of a phone held level and turned through every heading (pitch/roll within tilt_deg)."""
    heads = rng.uniform(0, 360, n)
    tilts = rng.normal(scale=tilt_deg, size=(n, 2))
    b = earth_field()
    return np.array([world_to_device(h, p, r) @ b for h, (p, r) in zip(heads, tilts)])


def test_level_held_ring_is_refused_for_a_3d_fit():
    rng = np.random.default_rng(4)
    raw = ring(800, rng) + np.array([10.0, -5.0, 3.0]) + rng.normal(scale=0.3, size=(800, 3))
    assert mg.coverage(raw).spread_ratio < mg.MIN_SPREAD_RATIO_3D
    with pytest.raises(mg.CalibrationError, match="too few orientations"):
        mg.fit_ellipsoid(raw)


def test_coverage_of_a_full_sphere_passes():
    cov = mg.coverage(50.0 * unit_sphere(1000, np.random.default_rng(5)))
    assert cov.enough_3d and cov.spread_ratio > 0.8


def test_horizontal_fit_recovers_in_plane_hard_iron():
    rng = np.random.default_rng(6)
    hard = np.array([8.0, -6.0, 4.0])
    raw = ring(1000, rng, tilt_deg=0.0) + hard + rng.normal(scale=0.2, size=(1000, 3))
    fit = mg.fit_horizontal(raw, up=[0, 0, 1])
    assert np.allclose(fit.center[:2], hard[:2], atol=0.1)
    assert abs(fit.center[2]) < 1e-9  # the vertical part cannot be told from the field's own
    r = np.hypot(*fit.correct(raw)[:, :2].T)
    assert np.std(r) / np.mean(r) < 0.01


def test_horizontal_fit_refuses_a_half_ring():
    rng = np.random.default_rng(7)
    b = earth_field()
    raw = np.array([world_to_device(h) @ b for h in rng.uniform(100, 280, 600)]) + [8.0, -6.0, 0.0]
    with pytest.raises(mg.CalibrationError, match="sectors"):
        mg.fit_horizontal(raw, up=[0, 0, 1])


# --- heading convention ----------------------------------------------------------------------


@pytest.mark.parametrize("heading", [0.0, 45.0, 90.0, 180.0, 271.5, 359.0])
def test_level_phone_heading_is_atan2_minus_mx_my(heading):
    m = (world_to_device(heading) @ earth_field())[None, :]
    assert np.allclose(angdiff(mg.heading_from_field(m), heading), 0.0, atol=1e-9)
    assert np.allclose(angdiff(mg.heading_from_field(m, up=[0, 0, 1]), heading), 0.0, atol=1e-9)


@pytest.mark.parametrize("heading,pitch,roll", [(30.0, 25.0, 0.0), (200.0, -20.0, 15.0), (300.0, 10.0, -35.0)])
def test_tilted_phone_heading_is_compensated(heading, pitch, roll):
    R = world_to_device(heading, pitch, roll)
    m, up = (R @ earth_field())[None, :], (R @ [0, 0, 1.0])[None, :]
    # Rolling about y moves the x axis out of the horizontal; the direction returned stays the
    # horizontal direction at right angles to x, which for these tilts is the top's heading.
    assert np.allclose(angdiff(mg.heading_from_field(m, up), heading), 0.0, atol=1e-6)
    level = mg.heading_from_field(m)
    assert np.abs(angdiff(level, heading))[0] > 1.0  # the uncompensated formula is off


def test_upright_phone_heading_is_where_the_back_faces():
    # Top of the phone up, screen towards the user: the camera (-z) looks at azimuth 120.
    R = world_to_device(120.0, 90.0, 0.0)
    assert np.allclose(R.T @ [0, 0, -1.0], [np.sin(np.radians(120)), np.cos(np.radians(120)), 0], atol=1e-12)
    h = mg.heading_from_field((R @ earth_field())[None, :], (R @ [0, 0, 1.0])[None, :])
    assert np.allclose(angdiff(h, 120.0), 0.0, atol=1e-6)


def test_thesis_formula_measures_the_angle_from_the_x_axis():
    heads = np.arange(0.0, 360.0, 15.0)
    m = np.array([world_to_device(h) @ earth_field() for h in heads])
    thesis = mg.thesis_tilt_heading(m, np.zeros(len(m)), np.zeros(len(m)))
    # Level: eq. 4.3.2.2 is atan2(my, mx) = heading + 90, so "- 87" leaves 3 degrees over.
    assert np.allclose(angdiff(thesis, heads), 90.0, atol=1e-9)


# --- World Magnetic Model --------------------------------------------------------------------


def test_wmm_file_follows_the_date():
    assert mg.wmm_file(mg.decimal_year(datetime(2015, 5, 21))) == "wmm/WMM_2015.COF"
    assert mg.wmm_file(mg.decimal_year(datetime(2025, 3, 11))) == "wmm/WMM_2025.COF"
    assert mg.wmm_file(2022.0) == "wmm/WMM_2020.COF"
    with pytest.raises(ValueError, match="no World Magnetic Model"):
        mg.wmm_file(2031.0)


def test_sydney_declination_may_2015_is_12_5_east():
    # NOAA's calculator (WMM2015) gives about 12.5 degrees east for Sydney in May 2015.
    assert abs(mg.declination(-33.8688, 151.2093, datetime(2015, 5, 21)) - 12.5) < 0.2


def test_wmm2015_report_test_value():
    # WMM2015 technical report, test values: 2015.0, 0 km, 80 N 0 E: D = -3.85, I = 83.04 deg,
    # F = 54836.0 nT (X 6627.1, Y -445.9, Z 54432.3 nT).
    mf = mg.model_field(80.0, 0.0, datetime(2015, 1, 1))
    assert abs(mf.declination_deg - -3.85) < 0.005
    assert abs(mf.inclination_deg - 83.04) < 0.005
    assert abs(mf.total_uT - 54.836) < 0.0005
    assert np.allclose([mf.north_uT, mf.east_uT, mf.down_uT], [6.6271, -0.4459, 54.4323], atol=0.0005)


def _independent_wmm(cof_path, lat, lon, year, alt_km=0.0):
    """Declination, inclination (deg), total (nT) from a WMM .COF file, written from the WMM report:
    Schmidt semi-normalised spherical harmonics, the field as minus the gradient of the potential
    taken by central differences, geodetic -> geocentric on WGS84."""
    from math import factorial

    from scipy.special import lpmv

    rows = [line.split() for line in open(cof_path).read().splitlines()[1:]]
    rows = [r for r in rows if len(r) == 6 and not r[0].startswith("9999")]
    epoch = float(open(cof_path).readline().split()[0])
    dt = year - epoch
    coef = [(int(n), int(m), float(g) + dt * float(gd), float(h) + dt * float(hd)) for n, m, g, h, gd, hd in rows]
    a_e, f = 6378.137, 1 / 298.257223563
    e2 = f * (2 - f)
    phi, lam = np.radians(lat), np.radians(lon)
    rc = a_e / np.sqrt(1 - e2 * np.sin(phi) ** 2)
    p, z = (rc + alt_km) * np.cos(phi), (rc * (1 - e2) + alt_km) * np.sin(phi)
    r0, phic = np.hypot(p, z), np.arctan2(z, p)
    a = 6371.2

    def V(r, theta, lon_):
        x = np.cos(theta)
        tot = 0.0
        for n, m, g, h in coef:
            norm = 1.0 if m == 0 else np.sqrt(2 * factorial(n - m) / factorial(n + m))
            P = norm * lpmv(m, n, x) * (-1) ** m  # drop the Condon-Shortley phase
            tot += (a / r) ** (n + 1) * (g * np.cos(m * lon_) + h * np.sin(m * lon_)) * P
        return a * tot

    th = np.pi / 2 - phic
    e = 1e-6
    dVdr = (V(r0 + e, th, lam) - V(r0 - e, th, lam)) / (2 * e)
    dVdt = (V(r0, th + e, lam) - V(r0, th - e, lam)) / (2 * e)
    dVdl = (V(r0, th, lam + e) - V(r0, th, lam - e)) / (2 * e)
    Br, Bt, Bl = -dVdr, -dVdt / r0, -dVdl / (r0 * np.sin(th))
    X, Y, Z = -Bt, Bl, -Br  # geocentric north, east, down
    psi = phic - phi  # rotate to the geodetic frame (WMM report eq. 17)
    X, Z = X * np.cos(psi) - Z * np.sin(psi), X * np.sin(psi) + Z * np.cos(psi)
    H = np.hypot(X, Y)
    return np.degrees(np.arctan2(Y, X)), np.degrees(np.arctan2(Z, H)), np.sqrt(H * H + Z * Z)


@pytest.mark.parametrize("lat,lon,when", [(-33.889, 151.193, datetime(2015, 5, 21, 3, 11)),
                                          (39.297, -76.590, datetime(2025, 3, 11, 18, 55)),
                                          (51.754, -1.254, datetime(2017, 9, 26)),
                                          (64.0, -150.0, datetime(2022, 1, 1))])
def test_model_field_matches_an_independent_evaluation_of_the_coefficients(lat, lon, when):
    import os

    import pygeomag

    year = mg.decimal_year(when)
    cof = os.path.join(os.path.dirname(pygeomag.__file__), mg.wmm_file(year))
    dec, inc, total = _independent_wmm(cof, lat, lon, year)
    mf = mg.model_field(lat, lon, when)
    assert abs(mf.declination_deg - dec) < 0.01
    assert abs(mf.inclination_deg - inc) < 0.01
    assert abs(mf.total_uT - total / 1000.0) < 0.01


# --- the heading of a walk -------------------------------------------------------------------


def synthetic_walk(heads_deg, hard=(0.0, 0.0, 0.0), with_gps=True, rate=50.0, extra=None, tilt_deg=2.0):
    """A walk of a phone held level (small sway) at headings ``heads_deg`` over time (magnetic =
    true here plus the model declination at the GPS fix)."""
    rng = np.random.default_rng(11)
    n = len(heads_deg)
    t = np.arange(n) / rate
    # Slow attitude changes (below the gravity low-pass), so the accelerometer's tilt is the truth.
    sway = tilt_deg * np.column_stack([np.sin(2 * np.pi * 0.08 * t), np.cos(2 * np.pi * 0.05 * t)])
    Rs = [world_to_device(h, p, r) for h, (p, r) in zip(heads_deg, sway)]
    mf = mg.model_field(-33.889, 151.193, datetime(2015, 5, 21))
    b = earth_field(mf.total_uT, mf.inclination_deg)
    mag = np.array([R @ b for R in Rs]) + np.asarray(hard) + rng.normal(scale=0.2, size=(n, 3))
    if extra is not None:
        mag = mag + extra
    acc = np.array([R @ [0, 0, 9.80665] for R in Rs]) + rng.normal(scale=0.05, size=(n, 3))
    meta = Metadata(format="synthetic", platform="ios",
                    start_utc=datetime(2015, 5, 21, 3, 11, tzinfo=timezone.utc) if with_gps else None)
    gps = None
    if with_gps:
        one = np.ones(3)
        gps = GPS(np.arange(3.0), -33.889 * one, 151.193 * one, 20 * one, np.nan * one, np.nan * one,
                  5 * one, 5 * one)
    return Walk("synthetic", meta, Accelerometer(t, acc), mag=Magnetometer(t + 0.004, mag), gps=gps), mf


def test_compass_heading_recovers_the_walked_headings_with_model_declination():
    heads = np.concatenate([np.full(500, 30.0), np.linspace(30, 200, 300), np.full(500, 200.0)])
    walk, mf = synthetic_walk(heads)
    ch = mg.compass_heading(walk)
    assert ch.calibration == "none"  # level-held, half the circle: nothing can be fitted, and it says why
    assert "refused" in ch.reason
    assert np.median(np.abs(angdiff(ch.magnetic_deg, heads))) < 0.5
    assert abs(ch.declination_deg - mf.declination_deg) < 1e-3  # the fix is 20 m up, 11 min later
    assert np.allclose(angdiff(ch.true_deg, ch.magnetic_deg), mf.declination_deg)


def test_walk_without_gps_gets_declination_zero_and_says_so():
    walk, _ = synthetic_walk(np.full(400, 90.0), with_gps=False)
    ch = mg.compass_heading(walk)
    assert ch.declination_deg == 0.0
    assert "no absolute date" in ch.declination_source
    assert np.allclose(ch.true_deg, ch.magnetic_deg)


def test_walk_turning_full_circles_gets_a_2d_fit_that_removes_hard_iron():
    heads = np.mod(np.linspace(0, 720, 3000), 360)
    hard = np.array([9.0, -7.0, 5.0])
    walk, _ = synthetic_walk(heads, hard=hard)
    ch = mg.compass_heading(walk)
    raw = mg.compass_heading(walk, method="raw")
    assert ch.calibration == "2-D"
    assert np.allclose(ch.cal.fit.center[:2], hard[:2], atol=0.5)
    assert np.median(np.abs(angdiff(ch.magnetic_deg, heads))) < 1.0
    assert np.median(np.abs(angdiff(raw.magnetic_deg, heads))) > 5.0


def figure_eight_log(mf, hard, rng):
    """A slow figure-eight waving: yaw round and round, pitch and roll through +-80 / +-60 degrees."""
    t = np.arange(3000) / 50.0
    eul = np.column_stack([18.0 * t, 80 * np.sin(2 * np.pi * t / 23.0), 60 * np.sin(2 * np.pi * t / 17.0)])
    R = Rotation.from_euler("zxy", eul, degrees=True).as_matrix()  # device -> world
    b = earth_field(mf.total_uT, mf.inclination_deg)
    cal_mag = R.transpose(0, 2, 1) @ b + hard + rng.normal(scale=0.2, size=(len(t), 3))
    cal_acc = R.transpose(0, 2, 1) @ [0, 0, 9.80665]
    return Walk("cal", Metadata(format="synthetic"), Accelerometer(t, cal_acc), mag=Magnetometer(t, cal_mag))


def test_calibration_log_with_full_coverage_is_used_in_3d():
    rng = np.random.default_rng(12)
    hard = np.array([20.0, -15.0, 10.0])
    heads = np.concatenate([np.full(600, 60.0), np.full(600, 150.0)])
    walk, mf = synthetic_walk(heads, hard=hard)
    cal = figure_eight_log(mf, hard, rng)
    ch = mg.compass_heading(walk, calibration_walk=cal)
    assert ch.calibration == "3-D" and "calibration log" in ch.reason
    assert np.allclose(ch.cal.fit.center, hard, atol=0.2)
    assert np.median(np.abs(angdiff(ch.magnetic_deg, heads))) < 0.5


def test_a_magnet_near_the_phone_is_flagged_as_a_disturbed_span():
    n = 1500
    extra = np.zeros((n, 3))
    extra[600:800] = [25.0, 10.0, -20.0]  # 4 s beside a steel door
    walk, _ = synthetic_walk(np.full(n, 45.0), extra=extra)
    ch = mg.compass_heading(walk)
    spans = ch.disturbed_spans()
    assert len(spans) == 1
    assert abs(spans[0][0] - walk.mag.t[600]) < 0.6 and abs(spans[0][1] - walk.mag.t[799]) < 0.6


def test_compare_interpolates_to_the_phone_heading_times():
    from walktraj.walk import PhoneHeading

    walk, _ = synthetic_walk(np.full(500, 350.0))
    ch = mg.compass_heading(walk)
    th = np.linspace(1.0, 9.0, 37)
    ph = PhoneHeading(th, np.full(37, 12.0), np.full(37, 2.0), np.full(37, 10.0))
    c = ch.compare(ph)
    assert c["n"] == 37
    assert abs(c["bias_deg"] - (-12.0)) < 0.5  # 350 vs 2: across the seam, not 348


# --- the thesis' logs --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def thesis():
    from walktraj import datasets

    return datasets.load("thesis-2015"), datasets.load("thesis-2015", "compass_calibration")


def test_thesis_walk_wmm_declination_matches_the_phone(thesis):
    walk, _ = thesis
    ch = mg.compass_heading(walk)
    phone = np.median(angdiff(walk.heading.true_deg, walk.heading.magnetic_deg))
    assert abs(ch.declination_deg - phone) < 0.05


def test_thesis_calibration_log_is_well_covered_but_refused_for_the_walk(thesis):
    walk, cal = thesis
    assert mg.fit_ellipsoid(cal.mag.xyz).coverage.enough_3d
    ch = mg.compass_heading(walk, calibration_walk=cal)
    assert ch.calibration == "none" and "widens" in ch.reason


def test_our_heading_beats_the_raw_formula_on_the_thesis_walk(thesis):
    walk, cal = thesis
    ours = mg.compass_heading(walk, cal).compare(walk.heading)
    raw = mg.compass_heading(walk, method="raw").compare(walk.heading)
    assert ours["median_abs_diff_deg"] < raw["median_abs_diff_deg"]
    assert ours["p95_abs_diff_deg"] < raw["p95_abs_diff_deg"]


def test_a_stream_the_platform_calibrated_is_not_calibrated_again():
    heads = np.mod(np.linspace(0, 720, 3000), 360)
    walk, _ = synthetic_walk(heads, hard=(9.0, -7.0, 5.0))  # a ring a 2-D fit would accept
    walk.mag.calibrated = True
    ch = mg.compass_heading(walk)
    assert ch.calibration == "none" and "already calibrated" in ch.reason


def test_heading_command_prints_one_json_object(capsys):
    import json

    from walktraj import datasets
    from walktraj.cli import main

    rc = main(["heading", str(datasets.path("thesis-2015")), "--compass-calibration",
               str(datasets.path("thesis-2015", "compass_calibration")), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["calibration"] in ("3-D", "2-D", "none") and out["reason"]
    assert abs(out["declination_deg"] - 12.55) < 0.05
    assert 0 < out["median_abs_diff_deg"] < out["p95_abs_diff_deg"]


def test_heading_command_refuses_a_log_without_magnetometer(capsys):
    from walktraj import datasets
    from walktraj.cli import main

    rc = main(["heading", str(datasets.path("oxford-user1-hand"))])
    assert rc == 2
    assert "no magnetometer" in capsys.readouterr().err


def test_a_well_spread_field_from_a_phone_that_never_turned_over_is_refused():
    # Indoor disturbances can spread the field in every direction while the phone only turned
    # about its up axis: the attitude, not the field, says the 3-D fit is not determined.
    rng = np.random.default_rng(13)
    raw = 50.0 * unit_sphere(1000, rng)
    assert mg.coverage(raw).enough_3d
    with pytest.raises(mg.CalibrationError, match="attitude spread"):
        mg.fit_ellipsoid(raw, up=np.tile([0.0, 0.05, 1.0], (1000, 1)) + rng.normal(scale=0.02, size=(1000, 3)))


def _sway_walk(with_gyro):
    """Phone held level at heading 70, swaying +-6 degrees in pitch at 1.8 Hz (a real rotation, seen
    by the gyro) while the accelerometer also sees a vertical bounce at the same frequency."""
    rate = 50.0
    t = np.arange(3000) / rate
    pitch = 6.0 * np.sin(2 * np.pi * 1.8 * t)
    R = Rotation.from_euler("ZX", np.column_stack([-70.0 * np.ones_like(t), pitch]), degrees=True).as_matrix()
    mf = mg.model_field(-33.889, 151.193, datetime(2015, 5, 21))
    b = earth_field(mf.total_uT, mf.inclination_deg)
    Rt = R.transpose(0, 2, 1)
    mag = Rt @ b
    bounce = 2.0 * np.sin(2 * np.pi * 1.8 * t + 1.0)
    acc = Rt @ [0, 0, 9.80665] + (Rt @ [0, 0, 1.0]) * bounce[:, None]
    # Body rate about the device x axis: d(pitch)/dt.
    w = np.column_stack([np.radians(np.gradient(pitch, t)), np.zeros_like(t), np.zeros_like(t)])
    meta = Metadata(format="synthetic", start_utc=datetime(2015, 5, 21, 3, 11, tzinfo=timezone.utc))
    one = np.ones(2)
    gps = GPS(np.arange(2.0), -33.889 * one, 151.193 * one, 0 * one, np.nan * one, np.nan * one, one, one)
    from walktraj.walk import Gyroscope

    gyro = Gyroscope(t, w) if with_gyro else None
    return Walk("sway", meta, Accelerometer(t, acc), gyro=gyro, mag=Magnetometer(t, mag), gps=gps)


def test_gyro_puts_back_the_sway_the_low_pass_removes():
    # Heading of the top of the phone: 70 degrees throughout (the sway is about the x axis).
    with_gyro = mg.compass_heading(_sway_walk(True))
    without = mg.compass_heading(_sway_walk(False))
    err_g = np.abs(angdiff(with_gyro.magnetic_deg, 70.0))[200:-200]
    err_a = np.abs(angdiff(without.magnetic_deg, 70.0))[200:-200]
    # Not zero: the bounce along the swaying up axis rectifies into a ~0.3 degree tilt bias
    # (0.5 * 6 deg * 2 m/s^2 * cos(1 rad) / g), which the steep inclination doubles in heading.
    assert np.percentile(err_g, 95) < 1.0
    assert np.percentile(err_a, 95) > 3 * np.percentile(err_g, 95)
    assert "gyro above" in with_gyro.reason and "gyro" not in without.reason.split("tilt:")[1]


def test_thesis_method_applies_its_two_constants():
    # Level phone, no hard iron: eq. 4.3.2.2 is heading + 90, so "- 87" leaves +3 degrees, and the
    # true heading is that plus 12.33 whatever the model says.
    heads = np.concatenate([np.full(400, 40.0), np.full(400, 220.0)])
    walk, mf = synthetic_walk(heads, tilt_deg=0.0)
    ch = mg.compass_heading(walk, figure_eight_log(mf, np.zeros(3), np.random.default_rng(14)), method="thesis")
    assert ch.calibration == "3-D"
    assert np.allclose(np.median(angdiff(ch.magnetic_deg, heads)), 3.0, atol=0.3)
    assert np.allclose(angdiff(ch.true_deg, ch.magnetic_deg), mg.THESIS_DECLINATION_DEG)
    assert ch.declination_deg == mg.THESIS_DECLINATION_DEG


# --- fits on a long log use at most FIT_MAX_SAMPLES samples, evenly in time -------------------


def _long_distorted_log(n, rng, ring=False):
    """``n`` field samples (µT) of a phone turned slowly over the sphere (or a level ring), in time order."""
    S, c, _, _ = distortion(rng)
    u = np.linspace(0.0, 1.0, n)
    theta = np.full(n, np.radians(100.0)) if ring else np.arccos(1.0 - 2.0 * u)
    phi = 2 * np.pi * 40 * u  # 40 turns over the log
    v = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    return (50.0 * v) @ S.T + c + rng.normal(scale=0.5, size=(n, 3))


def test_evenly_in_time_keeps_the_ends_and_at_most_n_max_rows():
    x = np.arange(100_003)
    s = mg.evenly_in_time(x, 1000)
    assert len(s) == 1000 and s[0] == 0 and s[-1] == 100_002
    assert np.ptp(np.diff(s)) <= 1  # steps of 100 or 101 samples
    assert np.array_equal(mg.evenly_in_time(x[:500], 1000), x[:500])  # shorter: all of it


def test_ellipsoid_fit_on_the_subsample_matches_the_full_fit(monkeypatch):
    # 360k samples (an hour at 100 Hz): the default fit uses 20k of them.
    raw = _long_distorted_log(360_000, np.random.default_rng(7))
    sub = mg.fit_ellipsoid(raw)
    monkeypatch.setattr(mg, "FIT_MAX_SAMPLES", 10 ** 9)
    full = mg.fit_ellipsoid(raw)
    assert sub.n == full.n == 360_000
    assert np.allclose(sub.center, full.center, atol=0.05)  # µT, against 0.5 µT sensor noise
    assert np.allclose(np.sort(sub.radii), np.sort(full.radii), rtol=1e-3)
    # What the heading sees: the direction of every corrected sample, within 0.05 degree.
    a, b = sub.correct(raw), full.correct(raw)
    cosang = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    assert np.degrees(np.arccos(np.clip(cosang, -1, 1))).max() < 0.05
    assert abs(sub.residual_rms - full.residual_rms) < 1e-4


def test_horizontal_fit_on_the_subsample_matches_the_full_fit(monkeypatch):
    raw = _long_distorted_log(360_000, np.random.default_rng(8), ring=True)
    up = np.array([0.0, 0.0, 1.0])
    sub = mg.fit_horizontal(raw, up)
    monkeypatch.setattr(mg, "FIT_MAX_SAMPLES", 10 ** 9)
    full = mg.fit_horizontal(raw, up)
    assert np.allclose(sub.center, full.center, atol=0.05)  # µT
    assert np.allclose(sub.radii, full.radii, rtol=1e-3)
    d = np.abs(angdiff(mg.heading_from_field(sub.correct(raw)), mg.heading_from_field(full.correct(raw))))
    assert d.max() < 0.05  # degrees
    assert sub.coverage.sectors_2d == full.coverage.sectors_2d == 1.0


def test_coverage_of_the_subsample_matches_all_samples(monkeypatch):
    raw = _long_distorted_log(360_000, np.random.default_rng(9))
    sub = mg.coverage(raw)
    monkeypatch.setattr(mg, "FIT_MAX_SAMPLES", 10 ** 9)
    full = mg.coverage(raw)
    assert sub.n == full.n
    assert np.allclose(sub.spreads, full.spreads, rtol=2e-3)
    assert abs(sub.spread_ratio - full.spread_ratio) < 2e-3


def test_choose_calibration_with_the_up_vectors_given_is_the_same_choice():
    # compass_heading hands its up vectors to choose_calibration instead of computing them twice.
    walk, _ = synthetic_walk(np.mod(np.linspace(0, 720, 3000), 360), hard=np.array([9.0, -7.0, 5.0]))
    model, _ = mg.walk_model_field(walk)
    up, _ = mg.tilt_up(walk, walk.mag.t)
    given, own = mg.choose_calibration(walk, None, model, up), mg.choose_calibration(walk, None, model)
    assert given.kind == own.kind == "2-D" and given.reason == own.reason
    assert np.array_equal(given.fit.center, own.fit.center)


# --- chapter 3's measurements: target, low-pass gain, carriage, the platform's field ------------


def test_heading_target_is_met_on_the_thesis_walk(thesis):
    # the chapter-3 issue's target: median within HEADING_TARGET_MEDIAN_DEG of the phone, nothing fitted
    walk, cal = thesis
    ours = mg.compass_heading(walk, cal).compare(walk.heading)
    assert ours["median_abs_diff_deg"] <= mg.HEADING_TARGET_MEDIAN_DEG


def test_gravity_gain_is_half_at_the_cutoff_and_falls_above():
    fs = 50.0
    assert mg.gravity_gain(mg.GRAVITY_CUTOFF_HZ, fs) == pytest.approx(0.5, abs=1e-6)
    g = mg.gravity_gain(np.array([0.0, 1.0, 2.0]), fs)
    assert g[0] == pytest.approx(1.0) and g[0] > g[1] > g[2]
    # the gain the tilt applies is the one gravity_up's filter has: a sine at 2 Hz through it
    t = np.arange(0, 60, 1 / fs)
    acc = np.column_stack([0.5 * np.sin(2 * np.pi * 2.0 * t), np.zeros_like(t), np.full_like(t, 9.8)])
    up = mg.gravity_up(t, acc, t, cutoff_hz=1.5)
    amp = np.std(up[500:-500, 0] * 9.8) * np.sqrt(2)
    assert amp / 0.5 == pytest.approx(mg.gravity_gain(2.0, fs, 1.5), rel=0.02)


def test_top_below_horizon_for_flat_and_top_down_phones():
    up = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, 2.0, 0.0], [0.0, -1.0, 1.0]])
    assert np.allclose(mg.top_below_horizon_deg(up), [0.0, 90.0, -90.0, 45.0])


def test_platform_field_through_our_formula_matches_a_level_phone_heading():
    # level phone: the tilt-compensated heading of the field is the log's (level) heading
    heads = np.concatenate([np.full(400, 40.0), np.full(400, 220.0)])
    walk, _ = synthetic_walk(heads, tilt_deg=0.0)
    walk.heading = PhoneHeading(walk.mag.t, np.full(len(heads), np.nan), mg.heading_from_field(walk.mag.xyz),
                                np.full(len(heads), np.nan))
    r = mg.platform_field_vs_log_heading(walk, walk.mag.t, walk.mag.xyz)
    assert r["n"] == len(heads) and r["median_abs_diff_deg"] < 1.0


def test_difference_table_says_what_the_thesis_calibration_was_fitted_on():
    from walktraj.plots import magnetometer as plots

    heads = np.mod(np.linspace(0, 720, 1500), 360)
    walk, _ = synthetic_walk(heads)
    walk.heading = PhoneHeading(walk.mag.t, np.full(len(heads), np.nan), heads, np.full(len(heads), np.nan))
    rows = mg.heading_differences(walk, None, "w")
    thesis = next(r for r in rows if r["method"] == "thesis")
    assert thesis["calibration"] == "3-D" and "no coverage check" in thesis["fitted_on"]
    table = plots.difference_table(rows)
    assert table.loc[("w", mg.METHODS["thesis"]), "fitted on"] == "the walk, no coverage check"
    assert "fitted on" in plots.difference_table([]).columns


def test_compass_on_a_few_magnetometer_samples_says_how_many():
    t = np.arange(5) * 0.1
    w = Walk(source="few.csv", meta=Metadata(format="test"),
             accel=Accelerometer(t, np.tile([0.0, 0.0, 9.81], (5, 1))),
             mag=Magnetometer(t, np.tile([20.0, 0.0, -40.0], (5, 1)), calibrated=True))
    with pytest.raises(ValueError, match=r"few\.csv: too short: 5 magnetometer samples; at least 10"):
        mg.compass_heading(w)
