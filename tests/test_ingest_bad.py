"""Bad input: every failure is a LogFormatError naming file, line or column and what was expected,
or a repair counted in walk.repairs. Crafted files are tiny and synthetic (written to tmp_path)."""
import zipfile
from pathlib import Path
from datetime import datetime, timezone

import numpy as np
import pytest

import walktraj
import walktraj.cli
from walktraj.ingest import SUPPORTED, LogFormatError
from walktraj.walk import G0

HEADER = "time_s,ax,ay,az"


def write(tmp_path, name, text, mode="w"):
    p = tmp_path / name
    if mode == "wb":
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def plain_rows(t):
    return "\n".join(f"{float(x)!r},0.1,0.2,9.8" for x in t) + "\n"


def kinds(w):
    return {r.kind: r.count for r in w.repairs}


# --- files that are not logs ---------------------------------------------------------------

@pytest.mark.parametrize("content", ["", "   \n\n  \n"])
def test_empty_file(tmp_path, content):
    p = write(tmp_path, "log.csv", content)
    with pytest.raises(LogFormatError, match="empty") as e:
        walktraj.load(p)
    assert str(p) in str(e.value)


def test_unknown_format_lists_supported(tmp_path):
    p = write(tmp_path, "notes.csv", "name,age\nann,3\n")
    with pytest.raises(LogFormatError) as e:
        walktraj.load(p)
    msg = str(e.value)
    assert "unknown log format" in msg and "'name,age'" in msg
    assert all(f in msg for f in SUPPORTED)


def test_binary_garbage(tmp_path):
    p = write(tmp_path, "log.csv", np.random.default_rng(1).bytes(4000), mode="wb")
    with pytest.raises(LogFormatError, match="binary data"):
        walktraj.load(p)


def test_huge_single_line_is_not_quoted_whole(tmp_path):
    p = write(tmp_path, "log.csv", "x" * 300_000)
    with pytest.raises(LogFormatError, match="longer than") as e:
        walktraj.load(p)
    assert len(str(e.value)) < 1000


def test_huge_cell_is_capped_in_message(tmp_path):
    p = write(tmp_path, "walk.csv", f"{HEADER}\n0,1,2,3\n0.1,{'9' * 100_000}x,2,3\n")
    with pytest.raises(LogFormatError, match="line 3, column 'ax'") as e:
        walktraj.load(p)
    assert len(str(e.value)) < 300


def test_damaged_zip(tmp_path):
    p = write(tmp_path, "log.zip", b"PK\x03\x04" + b"\x00" * 100, mode="wb")
    with pytest.raises(LogFormatError, match="damaged or incomplete zip"):
        walktraj.load(p)


def test_zip_with_no_known_log_names_its_files(tmp_path):
    p = tmp_path / "export.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "hello\n")
        z.writestr("data/table.csv", "a,b\n1,2\n")
    with pytest.raises(LogFormatError, match="zip holds no log") as e:
        walktraj.load(p)
    assert "data/table.csv" in str(e.value) and SUPPORTED[0] in str(e.value)


def test_folder_with_no_known_log(tmp_path):
    write(tmp_path, "a.txt", "nothing\n")
    with pytest.raises(LogFormatError, match="folder holds no log"):
        walktraj.load(tmp_path)


def test_missing_path(tmp_path):
    with pytest.raises(LogFormatError, match="no such file"):
        walktraj.load(tmp_path / "nope.csv")


@pytest.mark.parametrize("bad", [42, None, 3.5, ["a.csv"]])
def test_wrong_type(bad):
    with pytest.raises(TypeError, match="expects a path"):
        walktraj.load(bad)


# --- columns and cells ---------------------------------------------------------------------

def test_missing_required_column_plain(tmp_path):
    p = write(tmp_path, "walk.csv", "time_s,ax,ay\n0,1,2\n")
    with pytest.raises(LogFormatError, match="missing required column 'az'") as e:
        walktraj.load(p)
    assert e.value.column == "az"


def test_missing_required_column_sensorlog(tmp_path):
    p = write(tmp_path, "log.csv", "loggingTime,accelerometerTimestamp_sinceReboot,accelerometerAccelerationX,"
                                   "accelerometerAccelerationY\n2015-05-21 13:11:03.153,1.0,0,0\n")
    with pytest.raises(LogFormatError, match="'accelerometerAccelerationZ'"):
        walktraj.load(p)


def test_incomplete_sensor_group_plain(tmp_path):
    p = write(tmp_path, "walk.csv", "time_s,ax,ay,az,gx,gy\n0,1,2,3,0,0\n")
    with pytest.raises(LogFormatError, match="'gz'"):
        walktraj.load(p)


def test_non_numeric_cell_names_line_column_value(tmp_path):
    p = write(tmp_path, "walk.csv", f"{HEADER}\n0,1,2,9.8\n0.1,1,2,9.8\n0.2,1,abc,9.8\n")
    with pytest.raises(LogFormatError) as e:
        walktraj.load(p)
    assert (e.value.line, e.value.column) == (4, "ay") and "'abc'" in str(e.value)


def test_non_numeric_cell_line_counts_comment_lines(tmp_path):
    p = write(tmp_path, "walk.csv", f"# start_utc=2020-01-01T00:00:00Z\n{HEADER}\n0,1,2,9.8\n0.1,x,2,9.8\n")
    with pytest.raises(LogFormatError) as e:
        walktraj.load(p)
    assert (e.value.line, e.value.column) == (4, "ax")


def test_non_numeric_cell_qt_counts_blank_lines(tmp_path):
    from test_ingest_formats import qt_rows, qt_text

    text = qt_text(qt_rows(4)).replace("9.8 \t 180", "9.8 \t oops", 1)
    p = write(tmp_path, "log.txt", text)
    with pytest.raises(LogFormatError) as e:
        walktraj.load(p)
    assert (e.value.line, e.value.column) == (3, "gyro_x")  # header, blank, first row


def test_partly_empty_sensor_row(tmp_path):
    p = write(tmp_path, "walk.csv", "time_s,ax,ay,az,gx,gy,gz\n0,1,2,3,0,0,0\n0.1,1,2,3,0,,0\n")
    with pytest.raises(LogFormatError) as e:
        walktraj.load(p)
    assert (e.value.line, e.value.column) == (3, "gy")


def test_bad_start_utc(tmp_path):
    p = write(tmp_path, "walk.csv", f"# start_utc=yesterday\n{HEADER}\n0,1,2,9.8\n")
    with pytest.raises(LogFormatError, match="ISO 8601"):
        walktraj.load(p)


def test_sensorlogger_ios_without_gravity(tmp_path):
    from test_ingest_formats import sl_export

    folder = sl_export(tmp_path / "rec", skip=("Gravity.csv",))
    with pytest.raises(LogFormatError, match="without gravity"):
        walktraj.load(folder)


def test_sensorlogger_without_platform(tmp_path):
    from test_ingest_formats import sl_export

    folder = sl_export(tmp_path / "rec", skip=("Metadata.csv",))
    with pytest.raises(LogFormatError, match="platform"):
        walktraj.load(folder)


def test_phyphox_linear_acceleration_refused(tmp_path):
    from test_ingest_formats import phy_csv

    t = 0.01 * np.arange(20)
    p = write(tmp_path, "Accelerometer.csv", phy_csv(t, {"X (m/s^2)": np.zeros(20), "Y (m/s^2)": np.zeros(20),
                                                        "Z (m/s^2)": np.full(20, 0.1)}))
    with pytest.raises(LogFormatError, match="gravity is removed"):
        walktraj.load(p)


def test_phyphox_file_without_acceleration(tmp_path):
    from test_ingest_formats import phy_csv

    p = write(tmp_path, "Gyroscope.csv", phy_csv(0.01 * np.arange(5), {"X (rad/s)": np.zeros(5),
                                                                       "Y (rad/s)": np.zeros(5),
                                                                       "Z (rad/s)": np.zeros(5)}))
    with pytest.raises(LogFormatError, match="no acceleration columns"):
        walktraj.load(p)


def test_oxford_bad_pad_state(tmp_path):
    t = 10**12 + np.arange(5) * 2_500_000
    write(tmp_path, "accelerometer.csv", "".join(f"{x},3,0.1,0.2,9.8\n" for x in t))
    write(tmp_path, "stepcounter.csv", "".join(f"{x},{v},0\n" for x, v in zip(t, [0, 1, 2, 0, 1])))
    with pytest.raises(LogFormatError) as e:
        walktraj.load(tmp_path)
    assert (e.value.line, e.value.column) == (3, "foot1_pad")


# --- repairs -------------------------------------------------------------------------------

def test_truncated_last_line_dropped_and_reported(tmp_path):
    p = write(tmp_path, "walk.csv", f"{HEADER}\n" + plain_rows([0, 0.1, 0.2]) + "0.3,0.1,0.")
    w = walktraj.load(p)
    assert len(w.accel) == 3 and kinds(w) == {"truncated-last-line": 1}
    assert "line 5" in w.repairs[0].detail


def test_truncated_last_line_sensorlog(tmp_path):
    text = sensorlog_2015(6)
    p = write(tmp_path, "log.csv", text + text.rsplit("\n", 2)[-2][:40])
    w = walktraj.load(p)
    assert len(w.accel) == 6 and kinds(w)["truncated-last-line"] == 1


def test_duplicate_timestamps_repaired(tmp_path):
    p = write(tmp_path, "walk.csv", f"{HEADER}\n" + plain_rows([0, 0.1, 0.1, 0.1, 0.2]))
    w = walktraj.load(p)
    assert np.allclose(w.accel.t, [0, 0.1, 0.2]) and kinds(w) == {"duplicate-timestamp": 2}


def test_backwards_timestamps_repaired(tmp_path):
    """A clock step back: the rows going back before the earlier maximum are dropped."""
    p = write(tmp_path, "walk.csv", f"{HEADER}\n" + plain_rows([0, 0.1, 0.2, 0.3, 0.15, 0.18, 0.4, 0.5]))
    w = walktraj.load(p)
    assert np.allclose(w.accel.t, [0, 0.1, 0.2, 0.3, 0.4, 0.5]) and kinds(w) == {"backwards-timestamp": 2}


def test_one_timestamp_far_ahead_drops_only_that_row(tmp_path):
    """One row written an hour ahead: dropping it keeps the rows after it (the running-maximum
    rule alone would drop every one of them until the clock caught up)."""
    t = np.r_[np.arange(50) * 0.1, 3600.0, 5.0 + np.arange(50) * 0.1]
    w = walktraj.load(write(tmp_path, "walk.csv", f"{HEADER}\n" + plain_rows(t)))
    assert len(w.accel) == 100 and w.accel.t.max() < 10 and kinds(w) == {"backwards-timestamp": 1}


def test_gap_reported_in_summary_and_info(tmp_path, capsys):
    t = np.r_[np.arange(100) * 0.01, 5.0 + np.arange(100) * 0.01]
    p = write(tmp_path, "walk.csv", f"{HEADER}\n" + plain_rows(t))
    w = walktraj.load(p)
    assert len(w.accel.gaps()) == 1 and np.allclose(w.accel.gaps()[0], (0.99, 5.0))
    assert w.summary()["streams"]["accel"]["gaps"] == [[0.99, 5.0]]
    assert walktraj.cli.main(["info", str(p)]) == 0
    assert "1.0-5.0 s" in capsys.readouterr().out


def test_qt_stray_stop(tmp_path):
    from test_ingest_formats import qt_rows, qt_text

    text = qt_text(qt_rows(4)).replace("\n\n", "\n\nSTOP\n\n", 2)
    p = write(tmp_path, "log.txt", text)
    with pytest.raises(LogFormatError, match="STOP before the end"):
        walktraj.load(p)


# --- SensorLog 2015 details (-9999, repeated GPS rows) on a crafted file --------------------

COLS_2015 = ["loggingTime", "loggingSample", "locationTimestamp_since1970", "locationLatitude", "locationLongitude",
             "locationAltitude", "locationSpeed", "locationCourse", "locationVerticalAccuracy",
             "locationHorizontalAccuracy", "locationFloor", "locationHeadingTimestamp_since1970",
             "locationHeadingX", "locationHeadingY", "locationHeadingZ", "locationTrueHeading",
             "locationMagneticHeading", "locationHeadingAccuracy", "accelerometerTimestamp_sinceReboot",
             "accelerometerAccelerationX", "accelerometerAccelerationY", "accelerometerAccelerationZ",
             "gyroTimestamp_sinceReboot", "gyroRotationX", "gyroRotationY", "gyroRotationZ"]


def sensorlog_2015(n, boot_unix=1432169000.0):
    """n rows at 20 Hz, phone face up; GPS fix repeated for 3 rows at a time, course -9999 on the first."""
    rows = []
    for i in range(n):
        t_reboot = 100.0 + 0.05 * i
        unix = boot_unix + t_reboot
        local = datetime.fromtimestamp(unix + 36000, tz=timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]  # UTC+10
        fix = i // 3
        course = -9999 if fix == 0 else 90.0
        rows.append([local, i, boot_unix + 99.9 + 0.15 * fix, -33.9 + 1e-5 * fix, 151.2, 10, 1.2, course, 4, 5,
                     -9999, unix - 0.01, 20, -10, 40, 250, 240, 10, t_reboot, 0.0, 0.0, -1.0, t_reboot - 0.01,
                     0.01, 0.02, 0.03])
    return ",".join(COLS_2015) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n"


def test_sensorlog_2015_crafted(tmp_path):
    w = walktraj.load(write(tmp_path, "log.csv", sensorlog_2015(9)))
    assert w.meta.format == "sensorlog-2015" and "UTC+10.00" in w.meta.clock
    assert np.allclose(w.accel.xyz, [0, 0, G0])  # -1 g iOS -> +9.81 ours
    assert len(w.gps) == 3 and np.isnan(w.gps.course_deg[0]) and np.allclose(w.gps.course_deg[1:], 90)
    assert np.allclose(w.gps.t, [-0.1, 0.05, 0.2], atol=1e-6)  # clocks aligned through loggingTime
    assert np.allclose(w.gyro.t, -0.01 + 0.05 * np.arange(9))


def test_folder_with_several_logs_is_ambiguous(tmp_path):
    write(tmp_path, "a.csv", sensorlog_2015(4))
    write(tmp_path, "b.csv", sensorlog_2015(5))
    with pytest.raises(LogFormatError, match="holds 2 logs"):
        walktraj.load(tmp_path)


@pytest.mark.parametrize("name", ["thesis-2015/2015-05-21_13-10-50.csv", "thesis-2015/SensorSendFile_SampleDataQt.txt",
                                  "phyphox-android-loop/Location.csv"])
def test_corrupted_real_logs_load_or_raise_log_format_error(tmp_path, name):
    """Seeded damage (cut, flipped byte, inserted junk line, deleted bytes): never another exception."""
    from test_ingest_real import DATA

    raw = (DATA / name).read_bytes()
    rng = np.random.default_rng(3)
    for trial in range(40):
        b, i = bytearray(raw), int(rng.integers(0, len(raw)))
        if trial % 4 == 0:
            b = b[: int(rng.integers(1, 5000))]
        elif trial % 4 == 1:
            b[i] = int(rng.integers(0, 256))
        elif trial % 4 == 2:
            b[i:i] = b"abc,,\n"
        else:
            b = b[:i] + b[i + int(rng.integers(1, 500)):]
        p = write(tmp_path, Path(name).name, bytes(b), mode="wb")
        try:
            walktraj.load(p)
        except LogFormatError as e:
            assert str(p) in str(e) and len(str(e)) < 1000


def test_qt_empty_cell_row_dropped_and_counted(tmp_path):
    from test_ingest_formats import qt_rows, qt_text

    lines = qt_text(qt_rows(5, zeros=0)).split("\n")
    lines[4] = lines[4].replace("0.2 \t", " \t", 1)  # second data row: accel_y empty
    w = walktraj.load(write(tmp_path, "log.txt", "\n".join(lines)))
    assert len(w.accel) == 4 and kinds(w) == {"missing-value": 1} and len(w.gyro) == 5


def test_folder_holding_one_zip_loads_it(tmp_path):
    z = tmp_path / "export.zip"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("walk.csv", f"{HEADER}\n" + plain_rows([0, 0.1]))
    assert len(walktraj.load(tmp_path).accel) == 2


# --- cells and rows that are damaged ------------------------------------------------------------

def _sensorlog_cells(n, edit):
    """A crafted 2015 SensorLog with ``edit(rows)`` applied to its data rows (lists of strings)."""
    lines = sensorlog_2015(n).rstrip("\n").split("\n")
    rows = [line.split(",") for line in lines[1:]]
    edit(rows)
    return lines[0] + "\n" + "\n".join(",".join(r) for r in rows) + "\n"


@pytest.mark.parametrize("cell", ["", "nan", "inf"])
def test_sensorlog_empty_or_non_finite_accel_cell_drops_the_row_counted(tmp_path, cell):
    col = COLS_2015.index("accelerometerAccelerationX")

    def edit(rows):
        rows[4][col] = cell

    w = walktraj.load(write(tmp_path, "log.csv", _sensorlog_cells(9, edit)))
    assert len(w.accel) == 8 and np.isfinite(w.accel.xyz).all() and kinds(w) == {"missing-value": 1}


def test_sensorlog_non_finite_gyro_cell_drops_that_gyro_sample_only(tmp_path):
    col = COLS_2015.index("gyroRotationZ")

    def edit(rows):
        rows[2][col] = "inf"

    w = walktraj.load(write(tmp_path, "log.csv", _sensorlog_cells(9, edit)))
    assert len(w.accel) == 9 and len(w.gyro) == 8 and np.isfinite(w.gyro.xyz).all()
    assert [(r.stream, r.kind) for r in w.repairs] == [("gyro", "missing-value")]


def test_row_with_fewer_fields_names_its_line_and_count(tmp_path):
    def edit(rows):
        rows[3] = rows[3][:-3]  # file line 5

    with pytest.raises(LogFormatError, match=r"line 5: 23 fields, expected 26 like the header") as e:
        walktraj.load(write(tmp_path, "log.csv", _sensorlog_cells(9, edit)))
    assert "log.csv" in str(e.value)


def test_row_with_another_separator_names_its_line(tmp_path):
    def edit(rows):
        rows[6] = [";".join(rows[6])]  # file line 8: one field

    with pytest.raises(LogFormatError, match=r"line 8: 1 field, expected 26"):
        walktraj.load(write(tmp_path, "log.csv", _sensorlog_cells(9, edit)))


def test_whole_file_with_another_separator_says_which(tmp_path):
    p = write(tmp_path, "log.csv", sensorlog_2015(9).replace(",", ";"))
    with pytest.raises(LogFormatError, match=r"separated by ';', expected ','"):
        walktraj.load(p)


def test_duplicate_column_is_named(tmp_path):
    p = write(tmp_path, "walk.csv", "time_s,ax,ay,ax\n" + plain_rows([0, 0.1, 0.2]))
    with pytest.raises(LogFormatError, match=r"column 'ax' appears twice"):
        walktraj.load(p)


def test_sensorlog_cut_inside_its_last_number_is_dropped(tmp_path):
    """SensorLog ends every line: without a final newline the last line is a cut write, even when
    the cut leaves its field count intact (here inside the last number)."""
    text = sensorlog_2015(6)
    p = write(tmp_path, "log.csv", text[:-3])
    w = walktraj.load(p)
    assert len(w.accel) == 5 and kinds(w) == {"truncated-last-line": 1}


def test_value_beyond_any_phone_sensor_range_is_dropped_and_reported(tmp_path):
    col = COLS_2015.index("accelerometerAccelerationY")

    def edit(rows):
        rows[5][col] = "1e30"

    w = walktraj.load(write(tmp_path, "log.csv", _sensorlog_cells(9, edit)))
    assert len(w.accel) == 8 and np.abs(w.accel.xyz).max() < 20 and kinds(w) == {"out-of-range": 1}


def test_zip_with_several_logs_names_how_to_load_one_and_that_works(tmp_path):
    z = tmp_path / "two.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("a.csv", sensorlog_2015(9))
        zf.writestr("b.csv", sensorlog_2015(7))
    with pytest.raises(LogFormatError, match=r"load one of them, e\.g\. '.*two\.zip!a\.csv'"):
        walktraj.load(z)
    w = walktraj.load(f"{z}!b.csv")
    assert len(w.accel) == 7 and w.source == f"{z}!b.csv"
    with pytest.raises(LogFormatError, match=r"no such file or folder in the zip \(it holds: a\.csv, b\.csv\)"):
        walktraj.load(f"{z}!c.csv")


def test_plain_mag_calibrated_must_be_true_or_false(tmp_path):
    p = write(tmp_path, "walk.csv", "# start_utc=2020-01-01T00:00:00+00:00\n# mag_calibrated=maybe\n"
                                     f"{HEADER}\n" + plain_rows([0, 0.1, 0.2]))
    with pytest.raises(LogFormatError, match=r"line 2: expected mag_calibrated=true or false, found 'maybe'"):
        walktraj.load(p)


def test_plain_unknown_column_is_reported_not_read(tmp_path):
    p = write(tmp_path, "walk.csv", f"{HEADER},temp\n" + "\n".join(f"{t},0.1,0.2,9.8,21.5" for t in (0, 0.1, 0.2)) + "\n")
    w = walktraj.load(p)
    assert len(w.accel) == 3 and kinds(w) == {"unknown-column": 1} and "temp" in w.repairs[0].detail


def test_sensorlog_without_accelerometer_columns_says_so(tmp_path):
    cols = [c for c in COLS_2015 if not c.startswith(("accelerometer", "gyro"))]
    p = write(tmp_path, "gps.csv", ",".join(cols) + "\n" + ",".join(["1"] * len(cols)) + "\n")
    with pytest.raises(LogFormatError, match="a SensorLog CSV without accelerometer columns"):
        walktraj.load(p)


def test_two_sensorlog_recordings_joined_drop_the_same_rows_from_every_stream(tmp_path):
    """A second, earlier recording appended without its header: its GPS fixes and headings are
    dropped and counted like its motion rows, not sorted in among the first one's."""
    a = sensorlog_2015(12)
    b = sensorlog_2015(6, boot_unix=1432169000.0 - 30.0).split("\n", 1)[1]
    w = walktraj.load(write(tmp_path, "joined.csv", a + b))
    got = {(r.stream, r.kind) for r in w.repairs}
    assert {("accel", "backwards-timestamp"), ("gps", "backwards-timestamp"), ("heading", "backwards-timestamp")} <= got
    assert len(w.accel) == 12 and w.gps.t.min() > -1.0 and w.heading.t.min() > -1.0
