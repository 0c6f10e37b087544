"""Attitude (thesis 4.1.2, 4.2): tilt on known orientations, bias on synthetic logs, yaw wrap-around."""
import numpy as np
import pytest

from walktraj import attitude as A
from walktraj.walk import G0, Accelerometer, Gyroscope, Metadata, Walk


def rot(yaw, pitch, roll):
    """CoreMotion's composition R = Rz(yaw) Rx(pitch) Ry(roll), degrees, device -> earth."""
    y, p, r = np.radians([yaw, pitch, roll])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    Ry = np.array([[np.cos(r), 0, np.sin(r)], [0, 1, 0], [-np.sin(r), 0, np.cos(r)]])
    return Rz @ Rx @ Ry


def specific_force(yaw, pitch, roll):
    """What a still phone's accelerometer reads (m/s^2, walk convention) at that attitude."""
    return rot(yaw, pitch, roll).T @ np.array([0, 0, G0])


ORIENTS = [(0, 0, 0), (30, 20, 0), (0, 0, -35), (120, 25, 40), (0, -60, 10), (45, 10, 150)]


@pytest.mark.parametrize("ypr", ORIENTS)
def test_coremotion_tilt_recovers_known_orientation(ypr):
    a = specific_force(*ypr)[None, :]
    roll, pitch = A.coremotion_tilt(a)
    assert np.allclose([roll[0], pitch[0]], [ypr[2], ypr[1]], atol=1e-9)


def test_face_up_is_level_for_thesis_formulas():
    acc = np.array([[0.0, 0.0, G0]])
    roll, pitch = A.thesis_tilt(-acc / G0)
    assert np.allclose([roll[0], pitch[0]], [0, 0], atol=1e-12)


@pytest.mark.parametrize("p", [-70.0, -20.0, 15.0, 80.0])
def test_thesis_roll_is_minus_coremotion_pitch(p):
    a = specific_force(0, p, 25)[None, :]
    roll_t, _ = A.thesis_tilt(-a / G0)
    assert roll_t[0] == pytest.approx(-p, abs=1e-9)


def test_thesis_pitch_equals_coremotion_roll_when_not_pitched():
    a = specific_force(0, 0, 33)[None, :]
    _, pitch_t = A.thesis_tilt(-a / G0)
    assert pitch_t[0] == pytest.approx(33, abs=1e-9)


def test_thesis_pitch_differs_from_coremotion_roll_when_pitched():
    a = specific_force(0, 50, 33)[None, :]
    _, pitch_t = A.thesis_tilt(-a / G0)
    assert abs(pitch_t[0] - 33) > 5


def test_set2_is_set1_with_opposite_sign_for_single_axis_tilt_face_up():
    a = np.array([specific_force(0, 20, 0), specific_force(0, 0, 20)])
    r1, p1 = A.thesis_tilt(-a / G0)
    r2, p2 = A.thesis_tilt_set2(-a / G0)
    assert np.allclose(r2, -r1, atol=1e-9) and np.allclose(p2, -p1, atol=1e-9)


def test_set2_departs_from_set1_when_both_axes_tilt():
    a = specific_force(0, 40, 40)[None, :]
    r1, _ = A.thesis_tilt(-a / G0)
    r2, _ = A.thesis_tilt_set2(-a / G0)
    assert abs(abs(r2[0]) - abs(r1[0])) > 5


def test_thesis_gyro_bias_is_mean_of_still_log():
    rng = np.random.default_rng(7)
    bias = np.array([0.016, -0.014, -0.026])
    g = bias + rng.normal(0, 0.003, (2000, 3))
    assert np.allclose(A.thesis_gyro_bias(g), bias, atol=3e-4)


def test_thesis_gyro_bias_window_excludes_far_readings():
    g = np.array([[0.0, 0, 0], [0.1, 0, 0], [50.0, 0, 0]])
    assert A.thesis_gyro_bias(g)[0] == pytest.approx(0.05)


def synthetic_walk(bias, fs=50.0, seed=0):
    """Still 10 s, 'walking' 40 s, still 10 s: gyro = bias + noise (+ motion while walking)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 60, 1 / fs)
    moving = (t >= 10) & (t < 50)
    acc = np.tile([0, 0, G0], (len(t), 1)) + rng.normal(0, 0.02, (len(t), 3))
    acc[moving] += 2.0 * np.sin(2 * np.pi * 1.9 * t[moving])[:, None] * [0.3, 0.5, 1.0]
    gyro = bias + rng.normal(0, 0.003, (len(t), 3))
    gyro[moving] += 0.4 * np.sin(2 * np.pi * 0.95 * t[moving])[:, None] + 0.2  # real rotation
    tg = t + 0.3 / fs  # gyro on its own clock
    return Walk(source="synthetic", meta=Metadata(format="test"),
                accel=Accelerometer(t, acc), gyro=Gyroscope(tg, gyro)), moving


def test_stillness_bias_recovers_known_bias():
    bias = np.array([0.012, -0.02, 0.031])
    w, _ = synthetic_walk(bias)
    sb = A.gyro_bias_from_stillness(w)
    assert np.allclose(sb.bias_rad_s, bias, atol=5e-4)


def test_stillness_finds_the_two_still_intervals():
    w, _ = synthetic_walk(np.zeros(3))
    sb = A.gyro_bias_from_stillness(w)
    assert len(sb.intervals) == 2
    assert sb.intervals[0][1] == pytest.approx(10, abs=1.0) and sb.intervals[1][0] == pytest.approx(50, abs=1.0)


def test_stillness_reports_where_the_log_came_closest_to_still():
    w, _ = synthetic_walk(np.zeros(3))
    sb = A.gyro_bias_from_stillness(w)
    assert sb.min_accel_std_t_s < 10 or sb.min_accel_std_t_s > 50


def test_stillness_reports_none_when_always_moving():
    w, moving = synthetic_walk(np.zeros(3))
    w.accel.xyz[:] += 2.0 * np.sin(2 * np.pi * 1.9 * w.accel.t)[:, None]
    sb = A.gyro_bias_from_stillness(w)
    assert sb.n_samples == 0 and np.all(np.isnan(sb.bias_rad_s)) and not sb.found


def test_integrate_yaw_constant_rate_uneven_steps():
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.choice([0.033, 0.066], 300))
    gz = np.full(300, 0.1)
    yaw = A.integrate_yaw(t, gz, wrap=False)
    assert np.allclose(yaw, np.degrees(0.1 * (t - t[0])), atol=1e-9)


def test_integrate_yaw_subtracts_bias():
    t = np.linspace(0, 100, 1001)
    yaw = A.integrate_yaw(t, np.full_like(t, 0.03), bias_z=0.03, wrap=False)
    assert np.allclose(yaw, 0.0, atol=1e-12)


def test_integrate_yaw_trapezoid_is_exact_for_linear_rate():
    t = np.sort(np.random.default_rng(9).uniform(0, 10, 200))
    gz = 0.02 * t
    yaw = A.integrate_yaw(t, gz, wrap=False)
    assert np.allclose(yaw, np.degrees(0.01 * (t ** 2 - t[0] ** 2)), atol=1e-9)


def test_integrate_yaw_wraps_to_0_360():
    t = np.linspace(0, 10, 101)
    gz = np.full_like(t, np.radians(50.0))  # 500 degrees in 10 s
    yaw = A.integrate_yaw(t, gz, initial_deg=350.0)
    assert yaw.min() >= 0 and yaw.max() < 360
    assert yaw[-1] == pytest.approx((350 + 500) % 360, abs=1e-9)


def test_gyro_heading_decreases_for_positive_rate_and_wraps_below_zero():
    t = np.linspace(0, 2, 21)
    h = A.gyro_heading(t, np.full_like(t, np.radians(10.0)), 0.0, initial_heading_deg=5.0)
    assert h[1] == pytest.approx(4.0, abs=1e-9)
    assert h[-1] == pytest.approx(345.0, abs=1e-9)


def test_integrate_yaw_rejects_nan():
    with pytest.raises(ValueError, match="non-finite"):
        A.integrate_yaw(np.arange(3.0), np.array([0.0, np.nan, 0.0]))


def test_thesis_yaw_uses_first_interval_and_flips():
    t = np.array([0.0, 0.05, 0.09, 0.155])  # later intervals differ: the program ignores them
    gz = np.full(4, np.radians(10.0))
    ty = A.thesis_yaw(t, gz, bias_z=0.0, magic=0.0, initial_true_heading_deg=100.0)
    assert ty.dt_s == 0.05
    assert np.allclose(ty.yaw_deg, 0.5 * np.arange(1, 5))
    assert np.allclose(ty.heading_raw_deg, 360 - 0.5 * np.arange(1, 5) + 100)
    assert np.allclose(ty.heading_deg, 100 - 0.5 * np.arange(1, 5))


def test_thesis_yaw_warns_when_first_interval_is_unrepresentative():
    t = np.concatenate([[0.0], 0.066 + 0.058 * np.arange(100)])
    with pytest.warns(UserWarning, match="first interval"):
        A.thesis_yaw(t, np.zeros_like(t), 0.0)


def test_thesis_yaw_on_thesis_walk_accel_clock_does_not_warn():
    import warnings

    from walktraj import datasets

    w = datasets.load("thesis-2015")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ty = A.thesis_yaw(w.accel.t, w.gyro.z, 0.0)
    assert ty.dt_s == pytest.approx(0.0582, abs=1e-4)


def test_thesis_yaw_magic_adds_to_rate():
    t = np.arange(0, 10, 0.1)
    ty = A.thesis_yaw(t, np.zeros_like(t), bias_z=0.0, magic=0.0085)
    assert ty.yaw_deg[-1] == pytest.approx(np.degrees(0.0085 * 0.1 * len(t)))


def test_heading_drift_rate_recovers_a_known_bias():
    t = np.linspace(0, 400, 4001)
    true = (30 + 10 * np.sin(t / 20)) % 360
    rate = -np.gradient(np.radians(10 * np.sin(t / 20)), t)  # z rate that produces `true`
    h = A.gyro_heading(t, rate + 0.01, 0.0, 30.0)  # 0.01 rad/s unremoved bias
    assert A.heading_drift_rate(t, h, t, true) == pytest.approx(-np.degrees(0.01), rel=1e-3)


def test_euler_zxy_roundtrip():
    R = np.array([rot(*ypr) for ypr in ORIENTS])
    roll, pitch, yaw = A.euler_zxy_from_matrix(R)
    assert np.allclose(np.column_stack([yaw, pitch, roll]), np.array(ORIENTS, float), atol=1e-9)


def test_ahrs_follows_a_known_rotation_about_x():
    fs = 100.0
    t = np.arange(0, 20, 1 / fs)
    p = 30 * np.sin(2 * np.pi * 0.2 * t)  # pitch (degrees) over time
    acc = np.array([specific_force(0, pk, 0) for pk in p])
    gx = np.radians(np.gradient(p, t))
    gyro = np.column_stack([gx, np.zeros_like(t), np.zeros_like(t)])
    w = Walk(source="synthetic", meta=Metadata(format="test"), accel=Accelerometer(t, acc),
             gyro=Gyroscope(t + 0.002, gyro))
    est = A.ahrs(w)
    late = t > 5
    assert np.allclose(est.pitch_deg[late], p[late], atol=1.0)
    assert np.allclose(est.roll_deg[late], 0, atol=1.0)


def test_ahrs_on_thesis_walk_agrees_with_accel_tilt_on_average():
    from walktraj import datasets

    w = datasets.load("thesis-2015")
    c = datasets.load("thesis-2015", "gyro_calibration")
    est = A.ahrs(w, bias_rad_s=A.thesis_gyro_bias(c.gyro.xyz))
    acc = A.accel_attitude(w)
    late = w.accel.t > 5
    # the AHRS smooths the walking accelerations out of the tilt but must not drift from gravity
    assert abs(np.median(est.pitch_deg[late]) - np.median(acc.pitch_deg[late])) < 3.0
    assert A.compare_tilt(est, acc)["tilt_angle_median_deg"] < 10.0


def test_thesis_set1_bias_from_real_calibration_log():
    from walktraj import datasets

    c = datasets.load("thesis-2015", "gyro_calibration")
    b = A.thesis_gyro_bias(c.gyro.xyz)
    assert np.allclose(b, c.gyro.xyz.mean(axis=0), atol=1e-12)


def test_ahrs_on_sensorlogger_walk_nears_phone_tilt_when_trusting_the_gyro():
    from walktraj import datasets

    # The phone's attitude is self-consistent and follows the gyro (tests/test_ingest_real.py);
    # the AHRS's gap to it on this vigorous walk is its accelerometer weight, so a small gain closes it.
    w = datasets.load("sensorlogger-iphone13")
    phone = A.phone_attitude(w)
    default = A.compare_tilt(A.ahrs(w), phone)["tilt_angle_median_deg"]
    low = A.compare_tilt(A.ahrs(w, gain=0.02), phone)["tilt_angle_median_deg"]
    assert low < 6.0
    assert low < default / 2


def test_ahrs_defaults_are_the_package_constants_the_book_quotes():
    import inspect

    params = inspect.signature(A.ahrs).parameters
    assert params["gain"].default == A.AHRS_GAIN
    assert params["acceleration_rejection_deg"].default == A.AHRS_REJECTION_DEG


def _sim_walk(tmp_path, wobble_deg):
    import walktraj
    from walktraj import simulate

    sim = simulate.simulate_walk(simulate.SimConfig(rate_hz=50.0, wobble_deg=wobble_deg))
    w = walktraj.load(simulate.write_sensorlog(sim, tmp_path / f"w{wobble_deg}.csv", style="v5"))
    return w, simulate.truth_of(sim)


def test_integration_drifts_tell_coning_from_bias(tmp_path):
    # seeded synthetic walk: with the hand's sway, integrating the z rate or the rate about the
    # vertical drifts (coning), the full attitude does not (deg/s against the true phone heading)
    w, tr = _sim_walk(tmp_path, 2.5)
    d = A.integration_drifts(w, tr.gyro_bias_rads.mean(axis=0), tr.t, tr.phone_heading_deg)
    assert abs(d["AHRS yaw (full attitude)"]) < 0.02
    assert abs(d["rate about the vertical"]) > 0.1 and abs(d["z rate only (thesis)"]) > 0.1


def test_integration_drifts_a_bias_left_in_drifts_all_alike(tmp_path):
    # rigid hand, 0.01 rad/s of z bias left in: heading = -integral(gz) drifts -0.573 deg/s in all three
    w, tr = _sim_walk(tmp_path, 0.0)
    left = tr.gyro_bias_rads.mean(axis=0) - np.array([0.0, 0.0, 0.01])
    d = A.integration_drifts(w, left, tr.t, tr.phone_heading_deg)
    assert all(abs(v + np.degrees(0.01)) < 0.04 for v in d.values()), d


def _sensorlogger_attitude_zip(path, flip_gyro=False):
    """A Sensor Logger-style zip (Orientation, Gravity, Gyroscope CSVs) of a phone turning at a known
    body rate: the quaternion integrates the rate, gravity is minus the up direction (iOS sign)."""
    import zipfile

    import pandas as pd
    from scipy.spatial.transform import Rotation

    fs, n = 100.0, 2000
    t = np.arange(n) / fs
    w = np.column_stack([np.sin(t), 0.5 * np.cos(2 * t), 0.3 + 0.2 * np.sin(0.7 * t)])  # body rate (rad/s)
    r = [Rotation.from_euler("x", 20, degrees=True)]
    for k in range(n - 1):  # the rate at the midpoint, so each step's rotation is the gyro's
        r.append(r[-1] * Rotation.from_rotvec(0.5 * (w[k] + w[k + 1]) / fs))
    r = Rotation.concatenate(r)
    roll, pitch, yaw = A.euler_zxy_from_matrix(r.as_matrix())
    q = r.as_quat()  # x, y, z, w
    up = r.inv().apply([0.0, 0.0, 1.0])
    ns = (1_745_877_875_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    csv = {"Orientation.csv": pd.DataFrame({"time": ns, "seconds_elapsed": t, "yaw": np.radians(yaw), "qx": q[:, 0],
                                            "qz": q[:, 2], "roll": np.radians(roll), "qw": q[:, 3], "qy": q[:, 1],
                                            "pitch": np.radians(pitch)}),
           "Gravity.csv": pd.DataFrame({"time": ns, "seconds_elapsed": t, "z": -G0 * up[:, 2], "y": -G0 * up[:, 1],
                                        "x": -G0 * up[:, 0]}),
           "Gyroscope.csv": pd.DataFrame({"time": ns, "seconds_elapsed": t, "z": w[:, 2], "y": w[:, 1],
                                          "x": (-1 if flip_gyro else 1) * w[:, 0]})}
    with zipfile.ZipFile(path, "w") as z:
        for name, df in csv.items():
            z.writestr(f"rec/{name}", df.to_csv(index=False))
    return path


def test_sensorlogger_attitude_check_on_a_consistent_export(tmp_path):
    c = A.sensorlogger_attitude_check(_sensorlogger_attitude_zip(tmp_path / "ok.zip"))
    assert c["n"] == 2000
    assert max(c["euler_vs_quaternion_deg"], c["quaternion_vs_gravity_deg"], c["euler_vs_gravity_deg"]) < 1e-4  # arccos floor
    assert c["rate_diff_median_rad_s"] < 1e-4 and c["rate_corr_min"] > 0.99999


def test_sensorlogger_attitude_check_sees_a_gyro_axis_of_the_wrong_sign(tmp_path):
    c = A.sensorlogger_attitude_check(_sensorlogger_attitude_zip(tmp_path / "bad.zip", flip_gyro=True))
    assert c["rate_corr_min"] < -0.99 and c["rate_diff_median_rad_s"] > 0.1


def test_sensorlogger_attitude_check_on_the_iphone13_log():
    # the book's chapter 2 reads these: the phone's attitude is self-consistent and follows its gyro
    from walktraj import datasets

    c = A.sensorlogger_attitude_check(datasets.path("sensorlogger-iphone13"))
    assert max(c["euler_vs_quaternion_deg"], c["quaternion_vs_gravity_deg"], c["euler_vs_gravity_deg"]) < 0.01
    assert c["rate_corr_min"] > 0.99 and c["rate_diff_median_rad_s"] < 0.05 * c["gyro_median_rad_s"]


def test_low_passed_accel_attitude_removes_the_steps_and_keeps_the_tilt():
    fs = 50.0
    t = np.arange(0, 40, 1 / fs)
    still = specific_force(0, 20, -10)
    bounce = 2.0 * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.array([0.3, 0.5, 0.8])  # steps at 2 Hz
    w = Walk("synthetic", Metadata(format="synthetic"), Accelerometer(t, still + bounce))
    raw, slow = A.accel_attitude(w), A.accel_attitude(w, lowpass_hz=0.5)
    k = slice(200, -200)
    assert np.allclose(slow.pitch_deg[k], 20, atol=0.05) and np.allclose(slow.roll_deg[k], -10, atol=0.05)
    assert np.ptp(raw.pitch_deg[k]) > 3
    assert "low-passed" in slow.source
    c = A.compare_tilt(raw, slow)
    assert c["tilt_angle_p95_deg"] >= c["tilt_angle_median_deg"] > 0


def test_stillness_search_on_a_log_shorter_than_its_window_warns_of_nothing():
    import warnings

    from walktraj.attitude import gyro_bias_from_stillness

    t = np.arange(6) * 0.05
    w = Walk(source="short.csv", meta=Metadata(format="test"), accel=Accelerometer(t, np.tile([0.0, 0.0, 9.81], (6, 1))),
             gyro=Gyroscope(t, np.zeros((6, 3))))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb = gyro_bias_from_stillness(w)
    assert sb.n_samples == 0 and np.isnan(sb.bias_rad_s).all()
