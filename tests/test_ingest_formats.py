"""Each reader on small synthetic logs with known answers (units, signs, column mapping, clocks)."""
import zipfile
from datetime import datetime, timezone

import numpy as np
import pandas as pd
import pytest

import walktraj
from walktraj.ingest.plain import write_plain
from walktraj.walk import G0, GPS, Accelerometer, Gyroscope, Magnetometer, Metadata, PhoneHeading, Walk

RNG = np.random.default_rng(7)


# --- Qt app --------------------------------------------------------------------------------

def qt_text(rows, stop=True):
    head = "accel_x \t accel_y \t accel_z \t gyro_x \t gyro_y \t gyro_z \t compass_x \t compass_y \t compass_z \t time \n"
    body = "".join("\n" + " \t ".join(f"{v:g}" for v in r) + " \n" for r in rows)
    return head + body + ("\nSTOP " if stop else "")


def qt_rows(n=6, zeros=2):
    rows = []
    for i in range(n):
        c = (0.0, 0.0, 0.0) if i < zeros else (2e-5, -3e-5, 4e-5)
        rows.append((0.1, 0.2, 9.8, 180.0, -90.0, 0.0, *c, 0.05 * (i + 1)))
    return rows


def test_qt_converts_units(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text(qt_text(qt_rows()))
    w = walktraj.load(p)
    assert w.meta.format == "qt-app"
    assert np.allclose(w.accel.xyz[0], [0.1, 0.2, 9.8])  # m/s^2, no flip
    assert np.allclose(w.gyro.xyz[0], [np.pi, -np.pi / 2, 0])  # deg/s -> rad/s
    assert np.allclose(w.mag.xyz[0], [20, -30, 40])  # T -> µT
    assert np.allclose(w.accel.t, 0.05 * np.arange(6))


def test_qt_zero_compass_rows_left_out_and_counted(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text(qt_text(qt_rows(6, zeros=2)))
    w = walktraj.load(p)
    assert len(w.mag) == 4 and np.isclose(w.mag.t[0], 0.1)
    assert [(r.kind, r.count) for r in w.repairs] == [("no-reading-yet", 2)]


def test_qt_missing_stop_is_a_repair(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text(qt_text(qt_rows(), stop=False))
    w = walktraj.load(p)
    assert "missing-stop" in [r.kind for r in w.repairs] and len(w.accel) == 6


def test_qt_cut_off_last_row_dropped_and_reported(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text(qt_text(qt_rows(), stop=False) + "\n0.1 \t 0.2 \t 9.")
    w = walktraj.load(p)
    kinds = [r.kind for r in w.repairs]
    assert "truncated-last-line" in kinds and "missing-stop" in kinds and len(w.accel) == 6


def test_qt_detected_by_content_not_name(tmp_path):
    p = tmp_path / "export.csv"
    p.write_text(qt_text(qt_rows()))
    assert walktraj.load(p).meta.format == "qt-app"


# --- Sensor Logger -------------------------------------------------------------------------

T0_NS = 1_700_000_000_000_000_000


def sl_csv(t_ns, cols: dict, elapsed0=0.5):
    df = pd.DataFrame({"time": t_ns, "seconds_elapsed": (t_ns - t_ns[0]) / 1e9 + elapsed0, **cols})
    return df.to_csv(index=False)


def sl_export(folder, platform="ios", n=50, extra=None, skip=()):
    """A tiny Sensor Logger export: phone still, face up, user acceleration 0.1 m/s^2 on x."""
    folder.mkdir(parents=True, exist_ok=True)
    t = T0_NS + np.arange(n, dtype=np.int64) * 10_000_000
    s = -1.0 if platform == "ios" else 1.0  # gravity reads -z face up on iOS, +z on Android
    files = {
        "Metadata.csv": "version,device name,recording epoch time,recording time,recording timezone,platform,"
                        f"appVersion,sensors,sampleRateMs,standardisation\n3,TestPhone,{T0_NS // 1_000_000 - 500},"
                        f"2023-11-14_22-13-20,Europe/Paris,{platform},1.0.0,Accelerometer,10,false\n",
        "Accelerometer.csv": sl_csv(t, {"z": np.zeros(n), "y": np.zeros(n), "x": s * 0.1 * np.ones(n)}),
        "Gravity.csv": sl_csv(t, {"z": s * G0 * np.ones(n), "y": np.zeros(n), "x": np.zeros(n)}),
        "Gyroscope.csv": sl_csv(t, {"z": np.full(n, 0.3), "y": np.full(n, 0.2), "x": np.full(n, 0.1)}),
        "Magnetometer.csv": sl_csv(t, {"z": np.full(n, -40.0), "y": np.full(n, 20.0), "x": np.full(n, 5.0)}),
        "MagnetometerUncalibrated.csv": sl_csv(t, {"z": np.full(n, -30.0), "y": np.full(n, 60.0), "x": np.full(n, 70.0)}),
        "Compass.csv": sl_csv(t, {"magneticBearing": np.linspace(0, 90, n)}),
        "Orientation.csv": sl_csv(t, {"yaw": np.full(n, 0.5), "qx": 0, "qz": 0, "roll": np.full(n, 0.1), "qw": 1,
                                      "qy": 0, "pitch": np.full(n, 0.2)}),
        "Location.csv": sl_csv(t[::10], {"altitude": 10.0, "speedAccuracy": -1, "bearingAccuracy": -1,
                                         "latitude": 48.85 + np.arange(5) * 1e-5, "altitudeAboveMeanSeaLevel": 60,
                                         "bearing": [-1, 10, 20, 30, 40], "horizontalAccuracy": 5.0,
                                         "verticalAccuracy": 3.0, "longitude": 2.35, "speed": [-1, 1, 1, 1, 1]}),
        "Pedometer.csv": sl_csv(t[[10, 30]], {"steps": [4, 9]}, elapsed0=0.6),
    }
    files.update(extra or {})
    for name, text in files.items():
        if name not in skip:
            (folder / name).write_text(text)
    return folder


def test_sensorlogger_ios_total_is_minus_user_plus_gravity(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert w.meta.format == "sensorlogger" and w.meta.platform == "ios"
    assert np.allclose(w.accel.xyz, [0.1, 0.0, G0])


def test_sensorlogger_android_not_flipped(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec", platform="android"))
    assert np.allclose(w.accel.xyz, [0.1, 0.0, G0])


def test_sensorlogger_android_total_acceleration_preferred(tmp_path):
    n = 50
    t = T0_NS + np.arange(n, dtype=np.int64) * 10_000_000
    total = sl_csv(t, {"z": np.full(n, 9.0), "y": np.full(n, 1.0), "x": np.full(n, 2.0)})
    w = walktraj.load(sl_export(tmp_path / "rec", platform="android", extra={"TotalAcceleration.csv": total}))
    assert np.allclose(w.accel.xyz, [2.0, 1.0, 9.0]) and "TotalAcceleration" in w.accel.source


def test_sensorlogger_axes_mapped_by_name(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert np.allclose(w.gyro.xyz, [0.1, 0.2, 0.3])  # file order is z, y, x


def test_sensorlogger_prefers_uncalibrated_magnetometer(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert w.mag.calibrated is False and np.allclose(w.mag.xyz, [70, 60, -30])
    w2 = walktraj.load(sl_export(tmp_path / "rec2", skip=("MagnetometerUncalibrated.csv",)))
    assert w2.mag.calibrated is True and np.allclose(w2.mag.xyz, [5, 20, -40])


def test_sensorlogger_clock_and_start(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert w.meta.start_utc == datetime.fromtimestamp(T0_NS / 1e9, tz=timezone.utc)
    assert np.allclose(w.gps.t, [0, 0.1, 0.2, 0.3, 0.4])


def test_sensorlogger_location_invalids(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert np.isnan(w.gps.speed_mps[0]) and np.isnan(w.gps.course_deg[0])
    assert np.allclose(w.gps.course_deg[1:], [10, 20, 30, 40]) and np.allclose(w.gps.h_acc_m, 5.0)


def test_sensorlogger_pedometer_counts_from_recording_start(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert w.pedometer.count == 9 and w.pedometer.steps[0] == 0
    assert np.isclose(w.pedometer.t[0], 0.1 - 0.6)  # first update at t = 0.1 s, 0.6 s after the start
    assert "origin-added" in [r.kind for r in w.repairs]


def test_sensorlogger_heading_and_attitude(tmp_path):
    w = walktraj.load(sl_export(tmp_path / "rec"))
    assert np.isclose(w.heading.magnetic_deg[-1], 90) and np.isnan(w.heading.true_deg).all()
    assert np.allclose([w.attitude.yaw[0], w.attitude.roll[0], w.attitude.pitch[0]], [0.5, 0.1, 0.2])


def test_sensorlogger_zip_equals_folder(tmp_path):
    folder = sl_export(tmp_path / "rec")
    z = tmp_path / "rec.zip"
    with zipfile.ZipFile(z, "w") as f:
        for p in folder.iterdir():
            f.write(p, f"Recording-2023/{p.name}")
    a, b = walktraj.load(folder), walktraj.load(z)
    assert np.array_equal(a.accel.xyz, b.accel.xyz) and np.array_equal(a.gps.t, b.gps.t)


def test_sensorlogger_gravity_on_other_times_interpolated_and_counted(tmp_path):
    n = 50
    t = T0_NS + np.arange(n, dtype=np.int64) * 10_000_000
    grav = sl_csv(t + 5_000_000, {"z": -G0 * np.ones(n), "y": np.zeros(n), "x": np.zeros(n)})
    w = walktraj.load(sl_export(tmp_path / "rec", extra={"Gravity.csv": grav}))
    assert np.allclose(w.accel.z, G0)
    assert {r.kind: r.count for r in w.repairs}["gravity-interpolated"] == n


def test_sensorlogger_single_csv_loads_its_export(tmp_path):
    folder = sl_export(tmp_path / "rec")
    assert len(walktraj.load(folder / "Gyroscope.csv").gyro) == 50


# --- phyphox -------------------------------------------------------------------------------

def phy_csv(t, cols: dict, sep=",", comma=False):
    heads = ['"Time (s)"'] + [f'"{k}"' for k in cols]
    arr = np.column_stack([t, *cols.values()])
    fmt = (lambda v: f"{v:.9E}".replace(".", ",")) if comma else (lambda v: f"{v:.9E}")
    return sep.join(heads) + "\n" + "\n".join(sep.join(fmt(v) for v in r) for r in arr) + "\n"


def phy_export(folder, n=40, sep=",", comma=False, time_csv=True):
    folder.mkdir(parents=True, exist_ok=True)
    t = 0.003 + 0.01 * np.arange(n)
    (folder / "Accelerometer.csv").write_text(phy_csv(t, {"X (m/s^2)": np.full(n, 0.5), "Y (m/s^2)": np.full(n, 1.5),
                                                          "Z (m/s^2)": np.full(n, 9.6)}, sep, comma))
    (folder / "Gyroscope.csv").write_text(phy_csv(t + 0.001, {"X (rad/s)": np.full(n, 0.1), "Y (rad/s)": np.zeros(n),
                                                              "Z (rad/s)": np.full(n, -0.2)}, sep, comma))
    (folder / "Magnetometer.csv").write_text(phy_csv(t, {"X (µT)": np.full(n, 18.0), "Y (µT)": np.full(n, 3.5),
                                                         "Z (µT)": np.full(n, -35.0)}, sep, comma))
    tg = np.array([0.1, 0.2, 0.3])
    (folder / "Location.csv").write_text(phy_csv(tg, {
        "Latitude (°)": [43.5, 43.50001, 43.50002], "Longitude (°)": [1.39, 1.39, 1.39],
        "Height (m)": [157, 157, 158], "Velocity (m/s)": [-1, 0.3, 0.4], "Direction (°)": [-1, -1, 90],
        "Horizontal Accuracy (m)": [30, 20, 10], "Vertical Accuracy (°)": [40, 30, 20]}, sep, comma))
    if time_csv:
        (folder / "meta").mkdir(exist_ok=True)
        (folder / "meta" / "time.csv").write_text(
            '"event","experiment time","system time","system time text"\n'
            '"START",0.000000000E0,1790000000.000,"2026-09-21 07:13:20.000 UTC-07:00"\n'
            '"PAUSE",1.800000000E1,1790000018.000,"2026-09-21 07:13:38.000 UTC-07:00"\n')
        (folder / "meta" / "device.csv").write_text('"property","value"\n"deviceModel","Pixel 6a"\n'
                                                    '"deviceBrand","google"\n"deviceRelease","14"\n')
    return folder


def test_phyphox_folder_values_and_clock(tmp_path):
    w = walktraj.load(phy_export(tmp_path / "p"))
    assert w.meta.format == "phyphox"
    assert np.allclose(w.accel.xyz, [0.5, 1.5, 9.6]) and np.allclose(w.gyro.xyz, [0.1, 0, -0.2])
    assert np.allclose(w.mag.xyz, [18, 3.5, -35]) and np.isclose(w.gyro.t[0], 0.001)
    assert np.allclose(w.gps.t, [0.097, 0.197, 0.297])


def test_phyphox_time_csv_gives_start(tmp_path):
    w = walktraj.load(phy_export(tmp_path / "p"))
    assert np.isclose(w.meta.t0_unix, 1790000000.003)
    assert w.meta.device == "google Pixel 6a" and w.meta.platform == "android"


def test_phyphox_without_time_csv_has_no_start(tmp_path):
    assert walktraj.load(phy_export(tmp_path / "p", time_csv=False)).meta.start_utc is None


def test_phyphox_location_invalids_and_vertical_accuracy_quirk(tmp_path):
    g = walktraj.load(phy_export(tmp_path / "p")).gps
    assert np.isnan(g.speed_mps[0]) and np.isnan(g.course_deg[:2]).all() and g.course_deg[2] == 90
    assert np.allclose(g.v_acc_m, [40, 30, 20])  # "(°)" header, metres


@pytest.mark.parametrize("sep, comma", [("\t", False), (";", True)])
def test_phyphox_other_dialects(tmp_path, sep, comma):
    w = walktraj.load(phy_export(tmp_path / "p", sep=sep, comma=comma))
    assert np.allclose(w.accel.xyz, [0.5, 1.5, 9.6]) and len(w.gps) == 3


def test_phyphox_zip(tmp_path):
    folder = phy_export(tmp_path / "p")
    z = tmp_path / "phyphox export.zip"
    with zipfile.ZipFile(z, "w") as f:
        for p in folder.rglob("*"):
            if p.is_file():
                f.write(p, p.relative_to(folder).as_posix())
    w = walktraj.load(z)
    assert w.meta.format == "phyphox" and w.meta.start_utc is not None and len(w.accel) == 40


def test_phyphox_raw_data_single_file(tmp_path):
    n = 30
    t = 0.01 * np.arange(n)
    p = tmp_path / "Raw Data.csv"
    p.write_text(phy_csv(t, {"Acceleration x (m/s^2)": np.zeros(n), "Acceleration y (m/s^2)": np.full(n, 9.8),
                             "Acceleration z (m/s^2)": np.zeros(n), "Absolute acceleration (m/s^2)": np.full(n, 9.8)}))
    w = walktraj.load(p)
    assert np.allclose(w.accel.xyz, [0, 9.8, 0]) and w.gyro is None


# --- Oxford --------------------------------------------------------------------------------

def test_oxford_validation_steps_hw_and_placeholder(tmp_path):
    n = 100
    t = 5_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000
    gt = np.zeros(n, int)
    gt[[20, 40, 41, 70]] = 1
    gt = np.cumsum(gt)
    hw = np.cumsum(np.isin(np.arange(n), [25, 75]).astype(int))
    acc = np.tile([0.1, 0.2, 9.7], (n, 1))
    rows = np.column_stack([t, acc, np.zeros(n, int), gt, hw]).astype(object)
    rows[0, :] = [t[0], 0.0, 0.0, 0.0, 0, 0, 0]
    p = tmp_path / "user9_hand_1.csv"
    p.write_text("\n".join(",".join(str(int(v)) if i in (0, 4, 5, 6) else f"{float(v)!r}" for i, v in enumerate(r))
                           for r in rows) + "\n")
    w = walktraj.load(p)
    assert w.meta.format == "oxford" and len(w.accel) == n - 1
    assert np.allclose(w.reference_steps.t, (np.array([20, 40, 41, 70]) - 1) * 0.01)
    assert w.pedometer.count == 2


def test_oxford_folder_pad_transitions(tmp_path):
    n = 400
    ta = 1_000_000_000_000 + np.arange(n, dtype=np.int64) * 2_500_000
    pd.DataFrame({0: ta, 1: 3, 2: 0.1, 3: 0.2, 4: 9.8}).to_csv(tmp_path / "accelerometer.csv", header=False, index=False)
    ts = ta[::20]
    f1 = np.array([1, 1, 0, 0, 1, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0])  # presses at rows 4, 7, 12
    f2 = np.array([0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 1])  # presses at 3, 9, 19
    pd.DataFrame({0: ts, 1: f1, 2: f2}).to_csv(tmp_path / "stepcounter.csv", header=False, index=False)
    w = walktraj.load(tmp_path)
    assert w.reference_steps.count == 6
    assert np.allclose(w.reference_steps.t, (ts[[3, 4, 7, 9, 12, 19]] - ta[0]) / 1e9)


# --- walktraj-csv --------------------------------------------------------------------------

def synthetic_walk():
    ta = np.arange(200) * 0.01
    tg = np.arange(150) * 0.0133 + 0.004  # gyro on its own clock ticks
    acc = RNG.normal([0, 0, G0], 0.3, (200, 3))
    return Walk(
        source="synthetic", meta=Metadata(format="test", device="Phone X", platform="android",
                                          start_utc=datetime(2024, 5, 1, 12, 0, 0, 250000, tzinfo=timezone.utc)),
        accel=Accelerometer(ta, acc), gyro=Gyroscope(tg, RNG.normal(0, 0.5, (150, 3))),
        mag=Magnetometer(ta[::2], RNG.normal([20, 0, -40], 1, (100, 3)), calibrated=False),
        gps=GPS(np.array([-0.3, 0.7, 1.7]), np.array([-33.9, -33.90001, -33.90002]), np.array([151.2] * 3),
                np.array([10.0, np.nan, 11.0]), np.array([np.nan, 1.2, 1.3]), np.array([np.nan, 90.0, 91.0]),
                np.array([5.0, 5.0, 4.0]), np.full(3, np.nan)),
        heading=PhoneHeading(ta[:3], np.zeros(3), np.zeros(3), np.zeros(3)),
    )


def test_plain_round_trip_is_exact(tmp_path):
    w = synthetic_walk()
    out = write_plain(w, tmp_path / "plain")
    r = walktraj.load(out.walk_csv)
    assert r.meta.format == "walktraj-csv"
    for name in ("accel", "gyro", "mag"):
        assert np.array_equal(getattr(r, name).t, getattr(w, name).t), name
        assert np.array_equal(getattr(r, name).xyz, getattr(w, name).xyz), name
    assert r.meta.start_utc == w.meta.start_utc and r.mag.calibrated is False
    for f in ("t", "lat", "lon", "alt_m", "speed_mps", "course_deg", "h_acc_m"):
        assert np.array_equal(getattr(r.gps, f), getattr(w.gps, f), equal_nan=True), f
    assert out.skipped == ["heading"] and r.meta.device == "Phone X"


def test_plain_folder_equals_file(tmp_path):
    out = write_plain(synthetic_walk(), tmp_path / "plain")
    a, b = walktraj.load(out.walk_csv), walktraj.load(tmp_path / "plain")
    assert np.array_equal(a.accel.xyz, b.accel.xyz) and len(b.gps) == 3


def test_plain_time_origin_is_first_accel_sample(tmp_path):
    p = tmp_path / "walk.csv"
    p.write_text("# start_utc=2020-01-01T00:00:00Z\ntime_s,ax,ay,az\n10.0,0,0,9.8\n10.5,0,0,9.8\n")
    w = walktraj.load(p)
    assert np.allclose(w.accel.t, [0, 0.5])
    assert w.meta.start_utc == datetime(2020, 1, 1, 0, 0, 10, tzinfo=timezone.utc)


def test_plain_round_trip_of_thesis_walk(tmp_path):
    from test_ingest_real import WALK

    w = walktraj.load(WALK)
    r = walktraj.load(write_plain(w, tmp_path / "thesis").walk_csv)
    assert np.array_equal(r.accel.xyz, w.accel.xyz) and np.array_equal(r.gyro.t, w.gyro.t)
    assert np.array_equal(r.mag.xyz, w.mag.xyz) and np.array_equal(r.gps.lat, w.gps.lat)


def test_sensorlogger_duplicated_rows_repaired(tmp_path):
    folder = sl_export(tmp_path / "rec")
    lines = (folder / "Accelerometer.csv").read_text().splitlines()
    (folder / "Accelerometer.csv").write_text("\n".join(lines[:6] + lines[5:6] + lines[6:]) + "\n")
    w = walktraj.load(folder)
    assert len(w.accel) == 50 and {r.kind: r.count for r in w.repairs}["duplicate-timestamp"] == 1


def test_crlf_line_endings(tmp_path):
    q = tmp_path / "log.txt"
    q.write_bytes(qt_text(qt_rows()).replace("\n", "\r\n").encode())
    p = tmp_path / "walk.csv"
    p.write_bytes(b"# start_utc=2020-01-01T00:00:00Z\r\ntime_s,ax,ay,az\r\n0,0,0,9.8\r\n0.1,0,0,9.8\r\n")
    assert len(walktraj.load(q).accel) == 6 and "missing-stop" not in [r.kind for r in walktraj.load(q).repairs]
    w = walktraj.load(p)
    assert len(w.accel) == 2 and w.meta.start_utc == datetime(2020, 1, 1, tzinfo=timezone.utc)


@pytest.mark.parametrize("platform, value, expected_z", [("ios", -1.0, G0), ("android", 9.7, 9.7)])
def test_sensorlogger_uncalibrated_fallback_units_by_magnitude(tmp_path, platform, value, expected_z):
    n = 50
    t = T0_NS + np.arange(n, dtype=np.int64) * 10_000_000
    unc = sl_csv(t, {"z": np.full(n, value), "y": np.zeros(n), "x": np.zeros(n)})
    folder = sl_export(tmp_path / "rec", platform=platform, extra={"AccelerometerUncalibrated.csv": unc},
                       skip=("Gravity.csv",))
    w = walktraj.load(folder)
    assert np.allclose(w.accel.z, expected_z) and "Uncalibrated" in w.accel.source


def test_phyphox_empty_sensor_file_is_reported_not_skipped_in_silence(tmp_path):
    folder = phy_export(tmp_path / "p")
    (folder / "Location.csv").write_text("")
    w = walktraj.load(folder)
    assert w.gps is None
    assert any(r.kind == "empty-file" and "Location.csv is empty" in r.detail for r in w.repairs)


def test_phyphox_export_without_its_accelerometer_file_says_which_file_is_missing(tmp_path):
    folder = phy_export(tmp_path / "p")
    (folder / "Accelerometer.csv").unlink()
    with pytest.raises(walktraj.ingest.LogFormatError, match="Accelerometer.csv is missing from this phyphox export"):
        walktraj.load(folder)
