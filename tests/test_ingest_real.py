"""Every reader on the real logs of the offline mirror: what each log must give."""
import os
from pathlib import Path

import numpy as np
import pytest

import walktraj
from walktraj.walk import G0

DATA = Path(os.environ.get("WALKTRAJ_DATA_MIRROR", Path(__file__).resolve().parents[2] / "shared" / "data"))
THESIS = DATA / "thesis-2015"
WALK = THESIS / "2015-05-21_13-11-03.csv"
SET1 = THESIS / "2015-05-21_13-10-33.csv"
SET2 = THESIS / "2015-05-21_13-10-50.csv"
QT = THESIS / "SensorSendFile_SampleDataQt.txt"
V5 = DATA / "sensorlog-v5-iphone" / "SensorLogFiles_my_iOS_device_250311_14-55-58.zip"
SLOGGER = DATA / "sensorlogger-iphone13" / "SensorLogger-2025-04-28_22-04-35.zip"
PHYPHOX = DATA / "phyphox-android-loop"
OX_VAL = DATA / "oxford-stepcounter" / "validation" / "user1_hand_1506421989895.csv"
OX_PIX = DATA / "oxford-stepcounter" / "optimisation" / "Pixel_Jamie_Hard_InHand_1"

#: Every file, folder and zip of the mirror that is (or holds exactly one) log.
ALL_LOGS = [WALK, SET1, SET2, QT, V5, V5.parent, SLOGGER, SLOGGER.parent, PHYPHOX,
            *[PHYPHOX / f"{n}.csv" for n in ("Accelerometer", "Gyroscope", "Magnetometer", "Location")],
            OX_VAL, OX_VAL.parent, OX_PIX, OX_PIX / "accelerometer.csv", OX_PIX / "stepcounter.csv", OX_PIX.parent]


@pytest.fixture(scope="module")
def thesis():
    return walktraj.load(WALK)


# --- SensorLog -----------------------------------------------------------------------------

def test_thesis_walk_is_sensorlog_2015_with_all_imu_streams(thesis):
    assert thesis.meta.format == "sensorlog-2015"
    assert {"accel", "gyro", "mag", "heading", "gps"} <= set(thesis.streams())
    assert 440 < thesis.duration_s < 441.5


def test_thesis_walk_gps_collapsed_to_its_fixes(thesis):
    # SensorLog repeats the last fix on each of 7570 rows; ~1 Hz over 441 s
    assert len(thesis.gps) == 442
    assert np.all(np.diff(thesis.gps.t) > 0)
    assert abs(thesis.gps.rate_hz - 1.0) < 0.05


def test_thesis_walk_heading_collapsed_to_its_updates(thesis):
    assert len(thesis.heading) < len(thesis.accel)
    assert np.all(np.diff(thesis.heading.t) > 0)


def test_thesis_walk_field_is_clheadings_platform_calibrated_one(thesis):
    # The 2015 logs' only field is CLHeading's x/y/z, which iOS calibrates (see chapter 3).
    assert thesis.mag.calibrated is True and "CLHeading" in thesis.mag.source
    assert len(thesis.mag) == len(thesis.heading)


def test_thesis_walk_accel_is_specific_force_face_up_positive(thesis):
    # walking with the phone held flat in front: gravity mostly on +z after the iOS flip
    assert np.median(thesis.accel.z) > 8.0
    assert abs(np.median(thesis.accel.norm) - G0) < 0.3


def test_thesis_walk_clocks_aligned(thesis):
    # loggingTime (local, no zone) and the UNIX heading stamps agree once UTC+10 is recovered:
    # the heading and GPS streams start within a second of the first accelerometer sample
    assert "UTC+10.00" in thesis.meta.clock
    assert thesis.meta.start_utc.isoformat().startswith("2015-05-21T03:11:03")
    assert abs(thesis.heading.t[0]) < 1.0 and abs(thesis.gps.t[0]) < 1.0
    assert thesis.meta.extra["clock_offset_iqr_s"] < 0.1
    assert abs(thesis.gps.t[-1] - thesis.accel.t[-1]) < 1.0


@pytest.mark.parametrize("path, duration", [(SET1, 13.7), (SET2, 9.3)])
def test_calibration_sets_load(path, duration):
    w = walktraj.load(path)
    assert w.meta.format == "sensorlog-2015"
    assert abs(w.duration_s - duration) < 0.1
    assert w.gyro is not None and w.mag is not None


def test_gyro_calibration_set_is_still():
    w = walktraj.load(SET1)
    assert np.abs(w.gyro.xyz).max() < 0.3  # rad/s: phone on a table
    assert np.std(w.accel.norm) < 0.05


def test_v5_zip_pedometer_counts_1171():
    w = walktraj.load(V5)
    assert w.meta.format == "sensorlog-v5"
    assert w.pedometer.count == 1171
    assert w.mag.calibrated is False and w.attitude is not None


def test_sensorlog_invalid_minus_9999_never_reaches_streams():
    w = walktraj.load(V5)  # locationFloor is -9999 in every row; speed/course are -1 (indoors)
    for s in w.streams().values():
        for v in vars(s).values():
            if isinstance(v, np.ndarray) and v.dtype.kind == "f":
                assert not np.any(v == -9999.0)
    assert np.isnan(w.gps.speed_mps).all() and np.isnan(w.gps.course_deg).all()


# --- Qt app --------------------------------------------------------------------------------

def test_qt_app_log_units_and_sign():
    w = walktraj.load(QT)
    assert w.meta.format == "qt-app" and w.meta.start_utc is None
    assert len(w.accel) == 172 and abs(w.accel.rate_hz - 20.0) < 1e-6
    assert np.all(w.accel.z > 0) and abs(np.median(w.accel.norm) - G0) < 0.2  # Android sign, m/s^2
    assert 20 < np.median(w.mag.norm) < 150  # µT, from tesla
    assert np.abs(w.gyro.xyz).max() < 10  # rad/s, from deg/s


def test_qt_app_log_zero_compass_rows_are_counted_not_samples():
    w = walktraj.load(QT)
    rep = {r.kind: r for r in w.repairs}
    assert rep["no-reading-yet"].count == 6
    assert len(w.mag) == len(w.accel) - 6
    assert "missing-stop" not in rep  # the real log ends with STOP


# --- Sensor Logger -------------------------------------------------------------------------

def test_sensorlogger_metadata():
    w = walktraj.load(SLOGGER)
    assert w.meta.format == "sensorlogger"
    assert (w.meta.device, w.meta.platform, w.meta.app_version) == ("iPhone 13", "ios", "1.43.2")
    assert w.meta.extra["recording timezone"] == "America/New_York"
    assert w.meta.start_utc.isoformat().startswith("2025-04-28T22:04:35")


def test_sensorlogger_pedometer_reaches_180():
    assert walktraj.load(SLOGGER).pedometer.count == 180


def test_sensorlogger_total_acceleration_units_checked_against_uncalibrated():
    w = walktraj.load(SLOGGER)
    # |user + gravity| / |uncalibrated| ~ g: the calibrated files are m/s^2, the uncalibrated g
    assert abs(w.meta.extra["uncalibrated_to_total_ratio"] - G0) < 0.5
    assert abs(np.median(w.accel.norm[:50]) - G0) < 1.0  # at rest before the walk


def test_sensorlogger_ios_sign_flipped_to_ours():
    w = walktraj.load(SLOGGER)
    # Gravity.csv reads z = -8.6 m/s^2 in the first row (iOS: gravity towards -z when face up)
    assert w.accel.z[0] > 8.0


def test_sensorlogger_streams_mapped():
    w = walktraj.load(SLOGGER)
    assert w.mag.calibrated is False and "Uncalibrated" in w.mag.source
    assert np.isnan(w.heading.true_deg).all() and np.isfinite(w.heading.magnetic_deg).all()
    assert len(w.gps) == 22 and np.nanmin(w.gps.h_acc_m) >= 10
    assert np.isnan(w.gps.speed_mps).any()  # speed -1 = invalid
    assert len(w.attitude) == 9199


def _slogger_csv(name):
    import io
    import zipfile

    import pandas as pd

    with zipfile.ZipFile(SLOGGER) as z:
        (n,) = [m for m in z.namelist() if m.endswith("/" + name) or m == name]
        return pd.read_csv(io.BytesIO(z.read(n)))


def test_sensorlogger_orientation_angles_quaternion_and_gravity_agree():
    # Convention-free check of the phone's attitude: the "up" direction in the device frame from
    # Orientation.csv's roll/pitch (CoreMotion definitions, as the reader passes them on), from its
    # quaternion (device to earth), and from Gravity.csv (iOS sign: up = -gravity) are one direction.
    from walktraj import attitude as A

    ori, grav = _slogger_csv("Orientation.csv"), _slogger_csv("Gravity.csv")
    assert np.array_equal(ori["time"].to_numpy(), grav["time"].to_numpy())
    up_g = -grav[["x", "y", "z"]].to_numpy()
    up_g /= np.linalg.norm(up_g, axis=1)[:, None]
    ph = A.phone_attitude(walktraj.load(SLOGGER))
    up_e = A.up_vector(ph.roll_deg, ph.pitch_deg)
    q = ori[["qw", "qx", "qy", "qz"]].to_numpy()
    up_q = A._quat_to_matrix(q / np.linalg.norm(q, axis=1)[:, None])[:, 2, :]
    ang = lambda a, b: np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))
    assert np.max(ang(up_e, up_g)) < 0.01
    assert np.max(ang(up_q, up_g)) < 0.01


def test_sensorlogger_orientation_follows_the_gyroscope():
    # the rotation rate implied by successive Orientation.csv quaternions is Gyroscope.csv's
    # (body frame, rad/s): the phone's attitude integrates the gyro the reader passes on
    from scipy.spatial.transform import Rotation

    ori = _slogger_csv("Orientation.csv")
    w = walktraj.load(SLOGGER)
    r = Rotation.from_quat(ori[["qx", "qy", "qz", "qw"]].to_numpy())
    t = (ori["time"].to_numpy() - ori["time"].to_numpy()[0]) / 1e9
    rate = (r[:-1].inv() * r[1:]).as_rotvec() / np.diff(t)[:, None]
    tm = 0.5 * (t[:-1] + t[1:]) + w.attitude.t[0]
    gyro = np.column_stack([np.interp(tm, w.gyro.t, w.gyro.xyz[:, i]) for i in range(3)])
    for i in range(3):
        assert np.corrcoef(rate[:, i], gyro[:, i])[0, 1] > 0.99


# --- phyphox -------------------------------------------------------------------------------

def test_phyphox_folder():
    w = walktraj.load(PHYPHOX)
    assert w.meta.format == "phyphox" and w.meta.start_utc is None
    assert len(w.accel) == 10577 and abs(w.accel.rate_hz - 100.7) < 0.5
    assert np.median(w.accel.z) > 9.0  # Android sign, incl. gravity
    assert len(w.gps) == 35 and w.gyro is not None and w.mag is not None


def test_phyphox_velocity_minus_one_is_nan():
    w = walktraj.load(PHYPHOX)
    assert np.isnan(w.gps.speed_mps[0]) and np.isnan(w.gps.course_deg).all()


def test_phyphox_gps_gaps_in_summary():
    s = walktraj.load(PHYPHOX).summary()
    assert len(s["streams"]["gps"]["gaps"]) > 0


# --- Oxford --------------------------------------------------------------------------------

def test_oxford_validation_reference_steps_326():
    w = walktraj.load(OX_VAL)
    assert w.meta.format == "oxford"
    assert w.reference_steps.count == 326
    assert abs(w.accel.rate_hz - 100) < 1
    assert w.pedometer is None and "0 in every row" in w.meta.extra["steps_hw"]
    assert [r.kind for r in w.repairs] == ["zero-placeholder"]


def test_oxford_pixel_folder_reference_steps_292():
    w = walktraj.load(OX_PIX)
    assert w.reference_steps.count == 292
    assert abs(w.accel.rate_hz - 405.7) < 1
    assert np.all(np.diff(w.reference_steps.t) > 0)


def test_oxford_pixel_accelerometer_file_loads_its_folder():
    a, b = walktraj.load(OX_PIX / "accelerometer.csv"), walktraj.load(OX_PIX)
    assert a.reference_steps.count == b.reference_steps.count and len(a.accel) == len(b.accel)


# --- every log -----------------------------------------------------------------------------

@pytest.mark.parametrize("path", ALL_LOGS, ids=lambda p: str(p.relative_to(DATA)))
def test_every_log_loads_with_consistent_streams(path):
    w = walktraj.load(path)
    assert w.accel.t[0] == 0.0
    for name, s in w.streams().items():
        assert len(s) > 0, name
        if name != "reference_steps":
            assert np.all(np.diff(s.t) > 0), name
    assert np.all(np.isfinite(w.accel.xyz))


@pytest.mark.parametrize("name", ["Gyroscope.csv", "Location.csv"])
def test_phyphox_sensor_file_loads_its_export(name):
    a, b = walktraj.load(PHYPHOX / name), walktraj.load(PHYPHOX)
    assert a.source == b.source and len(a.gyro) == len(b.gyro) and len(a.gps) == len(b.gps)


def test_phyphox_sensor_file_says_the_whole_export_was_read():
    a, b = walktraj.load(PHYPHOX / "Gyroscope.csv"), walktraj.load(PHYPHOX)
    assert "Gyroscope.csv is one file of the phyphox export" in a.summary()["read_as"]
    assert b.summary()["read_as"] == ""


@pytest.mark.parametrize("folder", [DATA, THESIS])
def test_folder_of_several_logs_is_refused(folder):
    with pytest.raises(walktraj.ingest.LogFormatError, match=r"holds \d+ logs"):
        walktraj.load(folder)


def test_stream_select_masks_every_per_sample_array(thesis):
    keep = thesis.gps.h_acc_m <= 5
    sub = thesis.gps.select(keep)
    assert len(sub) == int(keep.sum()) < len(thesis.gps)
    assert np.array_equal(sub.lat, thesis.gps.lat[keep]) and np.array_equal(sub.t, thesis.gps.t[keep])
    assert np.all(sub.h_acc_m <= 5)


def test_empty_file_of_a_sensor_logger_export_reads_the_export(tmp_path):
    import zipfile

    with zipfile.ZipFile(SLOGGER) as z:
        z.extractall(tmp_path)
    empty = [p for p in tmp_path.rglob("*.csv") if p.stat().st_size == 0]
    assert empty, "the export has an empty file (Annotation.csv)"
    w = walktraj.load(empty[0])
    assert w.meta.format == "sensorlogger" and "the whole export was read" in w.summary()["read_as"]
    (tmp_path / "alone.csv").write_text("")
    with pytest.raises(walktraj.ingest.LogFormatError, match="file is empty"):
        walktraj.load(tmp_path / "alone.csv")
