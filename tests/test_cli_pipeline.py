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
from walktraj.pipeline import ProcessOptions, find_logs, process_log, trim_track, unique_ids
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
