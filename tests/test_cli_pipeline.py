"""``walktraj process / batch / add`` and the per-walk pipeline under them."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from walktraj import datasets
from walktraj.cli import main
from walktraj.geo import LocalPlane
from walktraj.pipeline import ProcessOptions, find_logs, process_log, result_dict, trim_track, unique_ids
from walktraj.safety import validate_id

ROOT = Path(__file__).resolve().parents[1]
MIRROR = Path(os.environ["WALKTRAJ_DATA_MIRROR"])
THESIS_LOG = MIRROR / "thesis-2015" / "2015-05-21_13-11-03.csv"


# ---------------------------------------------------------------- trim_track

def _line(n_m: int, spacing_m: float = 1.0, heading_deg: float = 30.0):
    """A straight synthetic track: a point every ``spacing_m`` metres on a plane at Sydney."""
    plane = LocalPlane(-33.8889, 151.1894)
    s = np.arange(n_m + 1) * spacing_m
    e, n = s * np.sin(np.radians(heading_deg)), s * np.cos(np.radians(heading_deg))
    lat, lon = plane.to_latlon(e, n)
    return lat, lon, np.arange(len(s), dtype=float), s


def test_trim_hides_the_first_and_last_stretch():
    lat, lon, t, s = _line(100)
    tr = trim_track(lat, lon, t, 10.0, 20.0)
    # Points every 1 m: the first kept is at 10 m, the last at 80 m (1e-6 m: the plane is linear).
    assert np.allclose(s[tr.keep][[0, -1]], [10.0, 80.0], atol=1e-6)
    assert np.allclose([tr.hidden_start_m, tr.hidden_end_m, tr.length_m], [10.0, 20.0, 100.0], atol=1e-6)
    assert np.array_equal(tr.t, t[tr.keep]) and len(tr.lat) == 71


def test_trim_zero_keeps_every_point():
    lat, lon, t, _ = _line(50)
    tr = trim_track(lat, lon, t)
    assert tr.keep.all() and np.array_equal(tr.lat, lat)


def test_trim_drops_nan_points_and_measures_across_them():
    lat, lon, t, s = _line(40)
    lat[5:8] = np.nan
    tr = trim_track(lat, lon, t, 10.0, 0.0)
    assert not tr.keep[5:8].any()
    # The gap is bridged by a straight segment of the same line, so distances are unchanged.
    assert np.isclose(s[tr.keep][0], 10.0, atol=1e-6) and np.isclose(tr.length_m, 40.0, atol=1e-6)


def test_trim_longer_than_the_track_keeps_nothing():
    lat, lon, t, _ = _line(30)
    tr = trim_track(lat, lon, t, 20.0, 20.0)
    assert not tr.keep.any() and len(tr.lat) == 0


@pytest.mark.parametrize("bad", [(-1.0, 0.0), (0.0, np.inf), (np.nan, 0.0)])
def test_trim_refuses_negative_or_non_finite_distances(bad):
    lat, lon, t, _ = _line(10)
    with pytest.raises(ValueError):
        trim_track(lat, lon, t, *bad)


# ---------------------------------------------------------------- finding logs

def test_find_logs_treats_a_per_sensor_folder_as_one_log(tmp_path):
    (tmp_path / "a" / "phyphox").mkdir(parents=True)
    for n in ("Accelerometer.csv", "Gyroscope.csv", "Location.csv", "LICENSE.txt"):
        (tmp_path / "a" / "phyphox" / n).write_text("x\n")
    (tmp_path / "a" / "phyphox" / "deeper").mkdir()
    (tmp_path / "a" / "phyphox" / "deeper" / "other.csv").write_text("x\n")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "walk.zip").write_bytes(b"PK")
    (tmp_path / "b" / "log.csv").write_text("x\n")
    (tmp_path / "README.md").write_text("docs")
    (tmp_path / "SOURCE_LICENSE_MIT.txt").write_text("licence")
    (tmp_path / "notes.pdf").write_bytes(b"%PDF")
    found = find_logs(tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["a/phyphox", "b/log.csv", "b/walk.zip"]


def test_find_logs_does_not_follow_folder_links(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "log.csv").write_text("x\n")
    (tmp_path / "in" / "loop").symlink_to(tmp_path / "in")
    assert [p.name for p in find_logs(tmp_path / "in")] == ["log.csv"]


def test_find_logs_on_the_mirror_finds_every_walk_of_the_manifest():
    found = {p.resolve() for p in find_logs(MIRROR)}
    for w in datasets.walks():
        if w.local:
            continue
        p = datasets.path(w.id).resolve()
        assert p in found, (w.id, p)


def test_unique_ids_are_valid_and_distinct(tmp_path):
    paths = [tmp_path / "x" / "Walk 1.csv", tmp_path / "y" / "Walk 1.csv", tmp_path / "x" / "walk-1.csv"]
    ids = unique_ids(paths, tmp_path)
    assert len(set(ids)) == 3
    for i in ids:
        validate_id(i)


# ---------------------------------------------------------------- add

@pytest.fixture
def manifest_dir(tmp_path, monkeypatch):
    d = tmp_path / "data"
    d.mkdir()
    shutil.copy(ROOT / "data" / "walks.toml", d / "walks.toml")
    monkeypatch.setenv("WALKTRAJ_MANIFEST_DIR", str(d))
    return d


def test_add_makes_the_walk_loadable_by_the_book(manifest_dir, capsys):
    rc = main(["add", str(THESIS_LOG), "--id", "my-walk", "--title", "My walk",
               "--gyro-calibration", str(MIRROR / "thesis-2015" / "2015-05-21_13-10-33.csv")])
    assert rc == 0 and "my-walk" in capsys.readouterr().out
    e = datasets.entry("my-walk")
    assert e.local and e.title == "My walk"
    assert "my-walk" in datasets.select("all")
    w = datasets.load("my-walk")
    assert len(w.accel) == len(datasets.load("thesis-2015").accel)
    assert datasets.path("my-walk", "gyro_calibration") == MIRROR.resolve() / "thesis-2015" / "2015-05-21_13-10-33.csv"
    assert datasets.path("my-walk", "compass_calibration") is None


def test_add_accepts_a_per_sensor_folder(manifest_dir):
    folder = MIRROR / "phyphox-android-loop"
    assert main(["add", str(folder), "--id", "my-loop"]) == 0
    assert datasets.path("my-loop") == folder.resolve()
    assert datasets.load("my-loop").gyro is not None


# ---------------------------------------------------------------- process

GYRO_CAL = MIRROR / "thesis-2015" / "2015-05-21_13-10-33.csv"
COMPASS_CAL = MIRROR / "thesis-2015" / "2015-05-21_13-10-50.csv"


@pytest.fixture(scope="module")
def thesis_run(tmp_path_factory):
    """The thesis walk through ``walktraj process`` once (EKF, 100 m trimmed at each end)."""
    out = tmp_path_factory.mktemp("proc") / "thesis"
    rc = main(["process", str(THESIS_LOG), "--id", "thesis", "--out", str(out), "--method", "ekf",
               "--gyro-calibration", str(GYRO_CAL), "--compass-calibration", str(COMPASS_CAL),
               "--trim-start", "100", "--trim-end", "50"])
    assert rc == 0
    return out


def test_process_writes_every_output(thesis_run):
    for name in ("map.html", "track.geojson", "track.gpx", "steps.csv", "summary.json"):
        assert (thesis_run / name).stat().st_size > 0, name
    figs = sorted(p.name for p in (thesis_run / "figures").glob("*.png"))
    assert figs == ["01_accel_intervals.png", "01_raw_streams.png", "03_compass_vs_phone.png", "04_steps.png",
                    "05_track.png"]


def test_process_steps_are_chapter_4s(thesis_run):
    import pandas as pd

    from walktraj import load, steps

    df = pd.read_csv(thesis_run / "steps.csv")
    ref = steps.detect_steps(load(THESIS_LOG), "default")
    assert len(df) == ref.count
    assert np.allclose(df["t_s"], ref.times_s, atol=1e-3)
    s = json.loads((thesis_run / "summary.json").read_text())
    assert s["steps"]["count"] == ref.count and s["steps"]["method"] == "default"


def test_process_track_is_chapter_5s_and_trimmed_in_the_exports(thesis_run):
    from walktraj import export, fusion, load

    walk = load(THESIS_LOG)
    ref = fusion.run_track(walk, method="ekf", gyro_calibration=load(GYRO_CAL), compass_calibration=load(COMPASS_CAL))
    s = json.loads((thesis_run / "summary.json").read_text())
    assert np.isclose(s["track"]["distance_m"], ref.distance_m, rtol=0.02)
    layers = export.read_geojson(thesis_run / "track.geojson")
    assert set(layers) == {"EKF", "GPS"}
    want = trim_track(ref.lat, ref.lon, ref.track.t, 100.0, 50.0)
    lat, lon, t = layers["EKF"]
    # The exported track starts and ends where the trim says (GeoJSON keeps 7 decimals: 1 cm).
    assert np.allclose([lat[0], lon[0], lat[-1], lon[-1]],
                       [want.lat[0], want.lon[0], want.lat[-1], want.lon[-1]], atol=2e-7)
    assert len(lat) == len(want.lat) < len(ref.lat)
    # No exported GPS fix lies on the hidden first 100 m of the GPS path.
    g = trim_track(walk.gps.lat, walk.gps.lon, walk.gps.t, 100.0, 50.0)
    assert len(layers["GPS"][0]) == int(g.keep.sum()) < len(walk.gps)
    gpx = export.read_gpx(thesis_run / "track.gpx")
    assert len(gpx["EKF"][0]) == len(lat)


def test_process_map_hides_the_trimmed_start(thesis_run):
    from walktraj import load

    walk = load(THESIS_LOG)
    html = (thesis_run / "map.html").read_text()
    first = f"{walk.gps.lat[0]:.7f}".rstrip("0")
    assert first not in html
    assert "first 100 m and last 50 m hidden" in html


def test_process_a_walk_without_gyro_gives_steps_and_says_why_there_is_no_track(tmp_path, capsys):
    log = MIRROR / "oxford-stepcounter" / "validation" / "user1_hand_1506421989895.csv"
    assert main(["process", str(log), "--out", str(tmp_path / "o"), "--no-figures", "--step-length", "0.7"]) == 0
    out = capsys.readouterr().out
    assert "skipped track: the log has no gyroscope" in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["steps"]["count"] > 0 and np.isclose(s["steps"]["mean_length_m"], 0.7)
    assert not (tmp_path / "o" / "map.html").exists()


def test_process_escapes_a_script_title_on_the_map(tmp_path):
    title = "<script>alert('x')</script>"
    res = process_log(MIRROR / "sensorlogger-iphone13" / "SensorLogger-2025-04-28_22-04-35.zip",
                      ProcessOptions(out_dir=tmp_path, walk_id="w", title=title, figures=False, method="ekf"))
    assert res.ok, res.error
    html = (tmp_path / "map.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;alert(" in html


def test_process_bad_step_length_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["process", str(THESIS_LOG), "--step-length", "7"])
    assert e.value.code == 2 and "not a human step" in capsys.readouterr().err


def test_process_result_is_picklable_with_no_shared_state(tmp_path):
    import pickle

    opts = ProcessOptions(out_dir=tmp_path / "a", walk_id="a", figures=False)
    r = process_log(MIRROR / "thesis-2015" / "SensorSendFile_SampleDataQt.txt", opts)
    assert r.ok, r.error
    back = pickle.loads(pickle.dumps((opts, r)))
    assert back[0] == opts
    assert json.dumps(result_dict(back[1])) == json.dumps(result_dict(r))


# ---------------------------------------------------------------- batch

def test_batch_over_the_mirror_finishes_with_a_report(tmp_path, capsys):
    rc = main(["batch", str(MIRROR), "--out", str(tmp_path / "out"), "--jobs", "2", "--no-figures", "--no-progress",
               "--method", "ekf"])
    out = capsys.readouterr().out
    logs = find_logs(MIRROR)
    report = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert len(report) == len(logs)
    failed = [r for r in report if not r["ok"]]
    assert rc == (1 if failed else 0)
    for r in report:
        assert r["walk_id"] in out
        if r["ok"]:
            assert (Path(r["out_dir"]) / "summary.json").is_file()
            assert Path(r["out_dir"]).parent == (tmp_path / "out").resolve()
    assert "logs processed" in out
