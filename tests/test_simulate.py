"""The simulator's truth is self-consistent, deterministic, and its logs load like real ones."""
import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.signal import butter, filtfilt, find_peaks
from scipy.spatial.transform import Rotation

import walktraj
from walktraj import simulate as S
from walktraj.walk import G0

SHORT = (("walk", 20.0), ("turn", 90.0), ("walk", 15.0), ("pause", 4.0), ("turn", 180.0),
         ("walk", 15.0), ("turn", -45.0), ("walk", 10.0))


def short(**kw):
    kw.setdefault("route", SHORT)
    kw.setdefault("gps_outages", ((20.0, 10.0),))
    return S.SimConfig(**kw)


@pytest.fixture(scope="module")
def clean():
    """Noise-free walk, phone tilted and wobbling."""
    return S.simulate_walk(S.SimConfig(noise_free=True))


@pytest.fixture(scope="module")
def level():
    """Noise-free walk, phone level and rigid in the hand (no tilt, roll, wobble)."""
    return S.simulate_walk(S.SimConfig(noise_free=True, pitch_deg=0.0, roll_deg=0.0, wobble_deg=0.0))


def _unwrap_deg(d):
    return np.degrees(np.unwrap(np.radians(d)))


def test_level_gyro_integrates_to_truth_heading(level):
    # Level phone: yaw rate is minus the z rate (z up, heading clockwise).
    yaw = level.truth.phone_heading_deg[0] - np.degrees(
        cumulative_trapezoid(level.gyro_clean[:, 2], level.t_gyro, initial=0.0))
    truth = np.interp(level.t_gyro, level.t_acc, _unwrap_deg(level.truth.phone_heading_deg))
    assert np.abs(yaw - truth).max() < 0.5  # degrees, over ~200 s and ~540 degrees of turns


def _integrate_attitude(R0, omega, t):
    """Attitude from body rates: R_k+1 = R_k exp([w dt]) with the midpoint rate, composed by a
    parallel prefix scan (log2(n) vectorised steps, no per-sample loop)."""
    w_mid = 0.5 * (omega[1:] + omega[:-1]) * np.diff(t)[:, None]
    P = Rotation.from_rotvec(np.vstack([np.zeros(3), w_mid]))
    shift = 1
    while shift < len(P):
        P = Rotation.concatenate([P[:shift], P[:-shift] * P[shift:]])
        shift *= 2
    return Rotation.from_matrix(R0) * P


def test_tilted_gyro_integrates_to_truth_attitude_and_heading():
    # Tilted, wobbling phone: integrating the body rate reproduces the attitude and the heading
    # (100 Hz: the integration error of the midpoint rule over ~190 s stays well below 0.5 deg).
    clean = S.simulate_walk(S.SimConfig(noise_free=True, rate_hz=100.0))
    R = _integrate_attitude(clean.R[0], clean.omega_true, clean.t_acc).as_matrix()
    heading = np.degrees(np.arctan2(R[:, 0, 1], R[:, 1, 1]))
    err = (heading - clean.truth.phone_heading_deg + 180.0) % 360.0 - 180.0
    assert np.abs(err).max() < 0.5
    assert np.abs(R - clean.R).max() < 0.01


def test_track_length_is_sum_of_step_lengths(clean):
    tr = clean.truth
    length = np.sum(np.hypot(np.diff(tr.east_m), np.diff(tr.north_m)))
    assert np.isclose(tr.distance_m, tr.step_lengths_m.sum())
    assert np.isclose(length, tr.distance_m, rtol=1e-4)


def test_track_moves_along_walk_heading(clean):
    tr = clean.truth
    ve, vn = np.gradient(tr.east_m, tr.t), np.gradient(tr.north_m, tr.t)
    moving = np.hypot(ve, vn) > 0.3
    course = np.degrees(np.arctan2(ve, vn))
    err = (course - tr.walk_heading_deg + 180.0) % 360.0 - 180.0
    assert np.percentile(np.abs(err[moving]), 99) < 1.0


def test_step_count_and_times(clean):
    tr = clean.truth
    assert tr.step_count == len(tr.step_times) == len(tr.step_lengths_m)
    cad = 1.0 / np.diff(tr.step_times)
    walking_cad = cad[cad > 0.5]  # gaps across pauses excluded
    assert np.isclose(np.median(walking_cad), clean.config.cadence_hz, rtol=0.1)
    assert walking_cad.std() > 0.02  # cadence varies


def test_noise_free_accel_magnitude_is_g_when_standing(clean):
    still = ~clean.truth.walking
    assert np.allclose(np.linalg.norm(clean.acc_clean[still], axis=1), G0, atol=1e-9)


def test_noise_free_world_vertical_specific_force_averages_g(clean):
    f_world = np.einsum("nij,nj->ni", clean.R, clean.acc_clean)
    wk = clean.truth.walking
    assert np.isclose(f_world[wk, 2].mean(), G0, atol=0.02)
    assert np.isclose(np.linalg.norm(clean.acc_clean, axis=1).mean(), G0, rtol=0.02)


def test_vertical_bounce_one_peak_per_step(clean):
    f_up = np.einsum("nj,nj->n", clean.R[:, 2, :], clean.acc_clean)
    b, a = butter(2, 3.0, fs=clean.config.rate_hz)  # the bounce, without the heel-strike jolts
    peaks, _ = find_peaks(filtfilt(b, a, f_up), height=G0 + 0.5)  # short first steps bounce less
    assert len(peaks) == clean.truth.step_count


def test_undistorted_magnetometer_has_wmm_magnitude(clean):
    sim = S.simulate_walk(S.SimConfig(mag_noise_ut=0.0, accel_noise_ms2=0.0))  # distortion on, no noise
    tr = sim.truth
    und = np.linalg.solve(tr.soft_iron, (sim.mag_raw - tr.hard_iron_ut).T).T
    assert np.allclose(np.linalg.norm(und, axis=1), tr.field_total_ut, rtol=1e-9)
    assert not np.allclose(np.linalg.norm(sim.mag_raw, axis=1), tr.field_total_ut, rtol=0.05)


def test_wmm_field_is_the_models():
    ned, decl, model = S.wmm_field(-33.8889, 151.1933, 30.0, S.SimConfig().start_utc)
    assert model == "WMM-2015v2"
    assert np.isclose(np.degrees(np.arctan2(ned[1], ned[0])), decl)
    assert ned[2] < 0  # southern hemisphere: the field points up
    assert 50 < np.linalg.norm(ned) < 65


def test_level_mag_heading_is_truth_magnetic_heading(level):
    m = level.mag_clean
    h = np.degrees(np.arctan2(-m[:, 0], m[:, 1]))
    t_h = np.interp(level.t_mag, level.t_acc, _unwrap_deg(level.truth.phone_magnetic_heading_deg))
    err = (h - t_h + 180.0) % 360.0 - 180.0
    assert np.abs(err).max() < 0.05  # degrees; magnetometer times are a few ms off accel times


def test_deterministic_from_seed():
    a = S.simulate_walk(short(seed=7))
    b = S.simulate_walk(short(seed=7))
    c = S.simulate_walk(short(seed=8))
    for name in ("acc", "gyro", "mag_raw", "t_acc"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.array_equal(a.gps["lat"], b.gps["lat"])
    assert not np.allclose(a.acc, c.acc[: len(a.acc)] if len(c.acc) >= len(a.acc) else a.acc + 1)


def test_gps_error_is_a_few_metres_and_correlated():
    cfg = S.SimConfig(gps_sigma_m=3.0, gps_tau_s=5.0, gps_outages=(), gps_drop_prob=0.0)
    sim = S.simulate_walk(cfg)
    plane = walktraj.geo.LocalPlane(cfg.lat, cfg.lon)
    e, n = plane.to_enu(sim.gps["lat"], sim.gps["lon"])
    te = np.interp(sim.gps["t"], sim.t_acc, sim.truth.east_m)
    tn = np.interp(sim.gps["t"], sim.t_acc, sim.truth.north_m)
    de, dn = e - te, n - tn
    assert 2.0 < np.std(np.r_[de, dn]) < 4.0
    lag1 = np.corrcoef(de[:-1], de[1:])[0, 1]
    assert 0.6 < lag1 < 0.95  # exp(-1/5) = 0.82
    assert np.allclose(sim.gps["h_acc_m"], 3.0 * np.sqrt(2), rtol=0.5)


def test_gps_outage_and_drops():
    sim = S.simulate_walk(S.SimConfig(gps_outages=((60.0, 30.0),), gps_drop_prob=0.05))
    t = sim.gps["t"]
    assert not np.any((t >= 60.0) & (t < 90.0))
    assert np.diff(t).max() >= 30.0
    n_expected = sim.duration_s + 1 - 30
    assert 0.85 * n_expected < len(t) < 0.99 * n_expected


@pytest.mark.parametrize("style", ["2015", "v5"])
@pytest.mark.parametrize("rate", [17.2, 50.0, 100.0])
def test_written_log_loads_with_truth_rates_and_fixes(tmp_path, style, rate):
    sim = S.simulate_walk(short(rate_hz=rate, seed=int(rate)))
    p = S.write_sensorlog(sim, tmp_path / f"walk_{style}.csv", style=style)
    w = walktraj.load(p)
    assert w.meta.format == f"sensorlog-{style}"
    assert np.isclose(w.accel.rate_hz, rate, rtol=2e-3)
    assert np.isclose(w.duration_s, sim.duration_s, atol=1e-6)
    assert len(w.accel) == len(sim.t_acc)
    assert np.allclose(w.accel.xyz, sim.acc, atol=1e-12)
    assert np.allclose(w.gyro.xyz, sim.gyro, atol=1e-12)
    assert len(w.gps) == len(sim.gps["t"])
    # Clocks are joined through loggingTime (written a few ms after each sample, in ms).
    assert np.allclose(w.gps.t, sim.gps["t"], atol=0.006)
    assert abs(w.meta.t0_unix - sim.t0_unix) < 0.006
    assert not w.repairs
    if style == "v5":
        assert w.pedometer.count == sim.truth.step_count
        assert np.allclose(w.mag.xyz, sim.mag_raw, atol=1e-12)
    else:
        # 2015 logs: the magnetometer is CLHeading's x/y/z, one per heading update seen on a row.
        assert np.isin(w.mag.xyz[:, 0], sim.head_xyz[:, 0]).all()
        assert len(w.mag) >= 0.9 * min(len(sim.t_head), len(sim.t_acc))
    tr = S.truth_of(p)
    assert tr.step_count == sim.truth.step_count
    assert np.array_equal(tr.east_m, sim.truth.east_m)


def test_v5_header_has_82_columns_with_units(tmp_path):
    sim = S.simulate_walk(short())
    p = S.write_sensorlog(sim, tmp_path / "v5.csv", style="v5")
    header = p.read_text(encoding="utf-8").split("\n", 1)[0].split(",")
    assert len(header) == 82
    assert header[0] == "loggingTime(txt)" and "magnetometerX(µT)" in header
    first = p.read_text(encoding="utf-8").split("\n", 2)[1]
    assert first.split(",")[0][-6] in "+-"  # ISO time with UTC offset


def test_2015_logging_time_has_no_zone(tmp_path):
    sim = S.simulate_walk(short())
    p = S.write_sensorlog(sim, tmp_path / "w.csv", style="2015")
    lines = p.read_text().split("\n")
    assert len(lines[0].split(",")) == 26
    assert len(lines[1].split(",")[0]) == len("2015-05-21 13:11:03.153")


def test_gyro_calibration_log_is_still_and_shows_bias(tmp_path):
    cfg = short()
    sim = S.simulate_calibration(cfg, "gyro_calibration")
    bias = sim.truth.gyro_bias_rads.mean(axis=0)
    se = cfg.gyro_noise_rads / np.sqrt(len(sim.t_gyro))
    assert np.allclose(sim.gyro.mean(axis=0), bias, atol=5 * se + 1e-4)
    assert np.allclose(np.linalg.norm(sim.acc_clean, axis=1), G0)
    paths = S.write_calibration_logs(cfg, tmp_path)
    w = walktraj.load(paths["gyro_calibration"])
    assert np.isclose(w.duration_s, 14.0, atol=0.1)


def test_compass_calibration_covers_all_orientations():
    sim = S.simulate_calibration(short(), "compass_calibration")
    u = sim.mag_clean / np.linalg.norm(sim.mag_clean, axis=1, keepdims=True)
    # Every one of the 26 directions (cube faces, edges, corners) has field samples within 35 degrees.
    dirs = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)], float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    closest = np.degrees(np.arccos(np.clip((u @ dirs.T).max(axis=0), -1, 1)))
    assert closest.max() < 35.0


def test_suite_spans_places_and_rates():
    cfgs = S.suite(12)
    assert len(cfgs) == 12
    assert {c.rate_hz for c in cfgs} == {17.2, 50.0, 100.0}
    lats = np.array([c.lat for c in cfgs])
    assert (lats > 0).any() and (lats < 0).any()
    decl = [S.wmm_field(c.lat, c.lon, c.alt_m, c.start_utc)[1] for c in cfgs]
    assert max(decl) - min(decl) > 15.0
    for c in cfgs:
        assert any(k == "turn" and abs(v) == 180.0 for k, v in c.route)
        assert any(k == "pause" for k, v in c.route)
    assert len({c.name for c in cfgs}) == 12


def test_suite_short_walks_are_short():
    cfgs = S.suite(3, duration_s=90.0)
    durs = [S.simulate_walk(c).duration_s for c in cfgs]
    assert all(60.0 < d < 140.0 for d in durs)


def test_write_suite_writes_loadable_logs_with_truth(tmp_path):
    items = S.write_suite(tmp_path, S.suite(3, duration_s=40.0))
    assert [it["style"] for it in items] == ["2015", "v5", "v5"]  # 17.2 Hz as the thesis' 2015 logs
    for it in items:
        w = walktraj.load(it["log"])
        assert np.isclose(w.accel.rate_hz, it["config"].rate_hz, rtol=2e-3)
        assert S.truth_of(it["log"]).step_count == it["truth"].step_count
        assert walktraj.load(it["compass_calibration"]).duration_s > 20.0


def test_clheading_field_is_platform_calibrated_unless_asked_raw():
    cfg = short(mag_noise_ut=0.0)
    cal = S.simulate_walk(cfg)
    tr = cal.truth
    # CLHeading (and motionMagneticField) = true field + the platform's small residual offset.
    assert np.allclose(np.linalg.norm(cal.head_xyz - tr.platform_residual_ut, axis=1), tr.field_total_ut)
    assert np.allclose(cal.mag_cal - tr.platform_residual_ut, cal.mag_clean)
    raw = S.simulate_walk(cfg.with_(clheading_calibrated=False))
    und = np.linalg.solve(tr.soft_iron, (raw.head_xyz - tr.hard_iron_ut).T).T
    assert np.allclose(np.linalg.norm(und, axis=1), tr.field_total_ut)
    assert np.abs(np.linalg.norm(raw.head_xyz, axis=1) - tr.field_total_ut).max() > 5.0


def test_v5_coremotion_columns_are_one_attitude():
    sim = S.simulate_walk(short())
    f = S.sensorlog_frame(sim, "v5")
    q = f[[f"motionQuaternion{a}(R)" for a in "XYZW"]].to_numpy()
    Rq = Rotation.from_quat(q).as_matrix()
    # CoreMotion's frame differs from east/north/up only by a fixed turn about the vertical.
    D = np.einsum("nij,nkj->nik", Rq, sim.R)
    turn = np.arctan2(D[:, 1, 0], D[:, 0, 0])
    assert np.allclose(D[:, 2, 2], 1.0) and np.allclose(np.angle(np.exp(1j * (turn - turn[0]))), 0.0, atol=1e-9)
    grav = f[[f"motionGravity{a}(G)" for a in "XYZ"]].to_numpy()
    assert np.allclose(grav, -Rq[:, 2, :], atol=1e-12)  # iOS gravity: minus world up, in g
    assert np.allclose(f["motionPitch(rad)"], np.radians(sim.truth.pitch_deg))
    yaw = np.unwrap(f["motionYaw(rad)"].to_numpy())
    assert np.allclose(yaw - yaw[0], -np.radians(_unwrap_deg(sim.truth.phone_heading_deg) - sim.truth.phone_heading_deg[0]),
                       atol=1e-6)


def test_gps_accuracy_degrades_after_an_outage_and_says_so():
    sim = S.simulate_walk(S.SimConfig(gps_outages=((60.0, 30.0),), gps_drop_prob=0.0))
    t, h = sim.gps["t"], sim.gps["h_acc_m"]
    just_after = (t >= 90.0) & (t < 93.0)
    settled = t > 150.0
    assert h[just_after].min() > 1.8 * np.median(h[settled])


def test_gps_reacquire_factor_one_leaves_the_accuracy_as_before_the_outage():
    sim = S.simulate_walk(S.SimConfig(gps_outages=((60.0, 30.0),), gps_drop_prob=0.0, gps_reacquire_factor=1.0))
    t, h = sim.gps["t"], sim.gps["h_acc_m"]
    just_after = (t >= 90.0) & (t < 93.0)
    # the reported accuracy's own jitter is under 30 % (1 + 0.1 |N(0, 1)|, three fixes)
    assert h[just_after].max() < 1.3 * np.median(h[t > 150.0])


def test_gps_error_scale_starts_at_the_factor_and_settles():
    t = np.array([50.0, 90.0, 90.0 + S.REACQUIRE_TAU_S, 400.0])
    scale = S.gps_error_scale(t, [(60.0, 90.0)], factor=3.0)
    assert np.allclose(scale, [1.0, 3.0, 1.0 + 2.0 / np.e, 1.0], atol=1e-6)
