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
    failed = [r for r in report if not r["ok"] and "unknown log format" not in r["error"]]
    assert rc == (1 if failed else 0)
    for r in report:
        assert r["walk_id"] in out
        if r["ok"]:
            assert (Path(r["out_dir"]) / "summary.json").is_file()
            assert Path(r["out_dir"]).parent == (tmp_path / "out").resolve()
    assert "logs processed" in out


# ---------------------------------------------------------------- robustness of the commands

@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A seeded 30 s synthetic SensorLog walk (with GPS) and its calibration logs, as files."""
    from walktraj import simulate

    d = tmp_path_factory.mktemp("sim")
    cfg = simulate.suite(1, duration_s=30)[0]
    log = simulate.write_sensorlog(simulate.simulate_walk(cfg), d / "walk.csv", truth=False)
    cal = simulate.write_calibration_logs(cfg, d)
    return {"log": log, "gyro": cal["gyro_calibration"], "compass": cal["compass_calibration"], "dir": d}


def _head(src: Path, dst: Path, rows: int) -> Path:
    """The header and the first ``rows`` data rows of a CSV."""
    dst.write_text("".join(src.read_text().splitlines(keepends=True)[:rows + 1]))
    return dst


def _accel_only(tmp_path: Path) -> Path:
    """A walktraj-csv log with an accelerometer and nothing else (no gyro, no magnetometer)."""
    t = np.arange(200) / 50.0
    rows = "\n".join(f"{x:.3f},0.1,0.2,9.8" for x in t)
    (tmp_path / "acc").mkdir()
    p = tmp_path / "acc" / "walk.csv"
    p.write_text("time_s,ax,ay,az\n" + rows + "\n")
    return p


def _no_class_name(text: str) -> bool:
    return not any(w in text for w in ("Traceback", "Error:", "IndexError", "ValueError", "Exception"))


def test_track_on_a_too_short_log_says_it_is_too_short(sim, tmp_path, capsys):
    p = _head(sim["log"], tmp_path / "n12.csv", 12)
    assert main(["track", str(p)]) == 2
    err = capsys.readouterr().err
    assert "too short: 12 accelerometer samples" in err and "at least" in err and _no_class_name(err)


def test_process_on_a_too_short_log_fails_with_the_reason_and_leaves_no_folder(sim, tmp_path, capsys):
    p = _head(sim["log"], tmp_path / "n12.csv", 12)
    assert main(["process", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "too short" in err and _no_class_name(err)
    assert not (tmp_path / "o").exists()


def test_heading_on_a_log_with_few_magnetometer_samples_says_too_short(sim, tmp_path, capsys):
    p = _head(sim["log"], tmp_path / "five.csv", 5)
    assert main(["heading", str(p)]) == 2
    err = capsys.readouterr().err
    assert "too short: 5 magnetometer samples" in err and "no magnetometer stream" not in err


def test_a_failed_log_error_line_has_no_exception_class_name():
    from walktraj.pipeline import _error_line

    line = _error_line(ValueError("walk.csv: fewer than 10 finite accelerometer samples"), Path("walk.csv"))
    assert line == "walk.csv: fewer than 10 finite accelerometer samples"


def test_track_map_with_a_trim_longer_than_the_track_is_a_clear_error(sim, tmp_path, capsys):
    assert main(["track", str(sim["log"]), "--trim-start", "1e9", "--map", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "hide the whole track" in err and _no_class_name(err)
    assert not (tmp_path / "x.html").exists()


@pytest.fixture(scope="module")
def overtrimmed(sim, tmp_path_factory):
    """``process`` with a trim longer than the walk (the README's 200 m + 200 m on a short walk)."""
    out = tmp_path_factory.mktemp("trim") / "o"
    rc = main(["process", str(sim["log"]), "--out", str(out), "--no-figures", "--trim-start", "200",
               "--trim-end", "200"])
    return rc, out


def test_process_with_a_trim_longer_than_the_track_succeeds_with_a_note(overtrimmed):
    rc, out = overtrimmed
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["track"]["shown_points"] == 0
    assert "is at least the track's length" in s["track"]["trim_note"]
    assert not (out / "map.html").exists() and any(n.startswith("map: the trim") for n in s["notes"])


def test_geojson_of_a_layer_trimmed_to_nothing_has_no_empty_linestring(overtrimmed):
    _, out = overtrimmed
    doc = json.loads((out / "track.geojson").read_text())
    assert doc["features"] and all(f["geometry"] is None for f in doc["features"])


def test_process_out_on_a_file_is_an_error_about_the_folder_not_the_log(sim, tmp_path, capsys):
    f = tmp_path / "afile"
    f.touch()
    assert main(["process", str(sim["log"]), "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"output folder {f}: a file of that name exists" in err
    assert str(sim["log"]) not in err and _no_class_name(err)


def test_batch_out_on_a_file_is_a_usage_error(sim, tmp_path, capsys):
    f = tmp_path / "afile"
    f.touch()
    assert main(["batch", str(sim["dir"]), "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "a file of that name exists" in err and _no_class_name(err)


def test_a_closed_pipe_ends_the_command_quietly(sim):
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "walktraj", "track", str(sim["log"]), "--json"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before anything is written, as `| head -c 0`
    err = p.stderr.read().decode()
    assert p.wait() == 141 and "Traceback" not in err and "BrokenPipe" not in err


@pytest.fixture(scope="module")
def thesis_track():
    from walktraj import fusion, load

    return fusion.run_track(load(THESIS_LOG), "thesis")


def test_thesis_method_reports_the_thesis_detectors_steps(thesis_track):
    from walktraj import load, steps

    d = thesis_track.details
    assert d["steps"] == steps.detect_steps(load(THESIS_LOG), "thesis").count and d["steps_method"] == "thesis"


def test_thesis_method_reports_the_heading_it_started_from(thesis_track):
    from walktraj import load

    hd = load(THESIS_LOG).heading
    first = hd.true_deg[np.flatnonzero(np.isfinite(hd.true_deg))[0]]
    d = thesis_track.details
    assert d["initial_heading_source"] == "phone's first true heading" and np.isclose(d["initial_heading_deg"], first)


def test_methods_without_an_ekf_do_not_say_the_ekf_estimates_the_bias(thesis_track):
    # The thesis walk has no still period and no calibration log is given: the bias is zero.
    d = thesis_track.details
    assert d["gyro_bias_source"] == "none found: zero"
    assert not any("EKF" in n for n in d["thesis_notes"] + d["notes"])


def test_ekf_method_says_it_estimates_what_remains_of_the_bias(sim, capsys):
    assert main(["track", str(sim["log"]), "--method", "ekf"]) == 0
    assert "(the EKF estimates what remains)" in capsys.readouterr().out


@pytest.fixture(scope="module")
def repaired(sim, tmp_path_factory):
    """The synthetic walk with one data row written twice (one duplicate-timestamp repair)."""
    lines = sim["log"].read_text().splitlines(keepends=True)
    p = tmp_path_factory.mktemp("rep") / "dup.csv"
    p.write_text("".join(lines[:101] + [lines[100]] + lines[101:]))
    return p


@pytest.mark.parametrize("command", [["steps"], ["track"], ["process", "--no-figures"]])
def test_commands_that_use_a_log_print_its_repairs(repaired, tmp_path, command, capsys):
    extra = ["--out", str(tmp_path / "o")] if command[0] == "process" else []
    assert main([command[0], str(repaired), *command[1:], *extra]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "repairs:" in x)
    assert "accel: duplicate-timestamp x1" in line


def test_steps_json_lists_the_repairs(repaired, capsys):
    assert main(["steps", str(repaired), "--json"]) == 0
    assert [r["kind"] for r in json.loads(capsys.readouterr().out)["repairs"]] == ["duplicate-timestamp"] * 2


def test_gyro_calibration_without_a_gyro_is_refused(sim, tmp_path, capsys):
    cal = _accel_only(tmp_path)
    assert main(["process", str(sim["log"]), "--out", str(tmp_path / "o"), "--gyro-calibration", str(cal)]) == 2
    assert "the gyro calibration log has no gyroscope stream" in capsys.readouterr().err


def test_compass_calibration_without_a_magnetometer_is_refused_by_track(sim, tmp_path, capsys):
    cal = _accel_only(tmp_path)
    assert main(["track", str(sim["log"]), "--compass-calibration", str(cal)]) == 2
    assert "the compass calibration log has no magnetometer stream" in capsys.readouterr().err


def test_a_walk_given_as_the_still_gyro_log_is_refused(sim, tmp_path, capsys):
    assert main(["process", str(sim["log"]), "--out", str(tmp_path / "o"), "--gyro-calibration", str(sim["log"])]) == 2
    err = capsys.readouterr().err
    assert "not a log of the phone lying still" in err and "rad/s" in err


def test_a_still_gyro_log_passes_the_stillness_check(sim):
    from walktraj import load
    from walktraj.calibration import GYRO_STILL_MAX_SD_RAD_S, check_calibration

    c = check_calibration(load(sim["gyro"]), "gyro_calibration", sim["gyro"])
    assert c.gyro_sd_rad_s < GYRO_STILL_MAX_SD_RAD_S / 3


def test_summary_records_the_calibration_logs_given(sim, tmp_path):
    out = tmp_path / "o"
    assert main(["process", str(sim["log"]), "--out", str(out), "--no-figures",
                 "--gyro-calibration", str(sim["gyro"]), "--compass-calibration", str(sim["compass"])]) == 0
    c = json.loads((out / "summary.json").read_text())["calibration"]
    assert c["gyro"]["path"] == str(sim["gyro"]) and c["compass"]["path"] == str(sim["compass"])
    assert c["gyro"]["gyro_sd_rad_s"] < 0.05


def test_add_refuses_a_gyro_calibration_without_a_gyro(sim, manifest_dir, tmp_path, capsys):
    cal = _accel_only(tmp_path)
    assert main(["add", str(sim["log"]), "--id", "mine", "--gyro-calibration", str(cal)]) == 2
    assert "no gyroscope stream" in capsys.readouterr().err
    assert not (manifest_dir / "local.toml").exists()


def test_track_json_with_a_trim_does_not_give_the_hidden_start(sim, capsys):
    from walktraj import load

    assert main(["track", str(sim["log"]), "--trim-start", "20", "--trim-end", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    g = load(sim["log"]).gps
    assert np.allclose(d["origin"], d["track"][0][1:], rtol=0, atol=1e-7)  # the first point shown
    e, n = LocalPlane(g.lat[0], g.lon[0]).to_enu(*d["origin"])
    assert np.hypot(e, n) > 5.0  # metres from the first fix, on the hidden 20 m


def test_process_track_figure_is_measured_from_the_first_point_shown(sim, tmp_path, monkeypatch):
    from walktraj.plots import fusion as p_fusion

    seen = {}
    real = p_fusion.paths

    def spy(tracks, title, gps=None):
        seen.update(tracks=tracks, gps=gps)
        return real(tracks, title, gps=gps)

    monkeypatch.setattr(p_fusion, "paths", spy)
    res = process_log(sim["log"], ProcessOptions(out_dir=tmp_path / "o", walk_id="w", trim_start_m=20.0))
    assert res.ok, res.error
    (e, n), = seen["tracks"].values()
    assert (e[0], n[0]) == (0.0, 0.0)
    # The GPS fixes are on the same axes: the first one shown is near the first track point shown.
    assert np.hypot(*(np.asarray(seen["gps"])[:, 0])) < 20.0


def test_process_removes_the_outputs_of_an_earlier_run_it_does_not_rewrite(sim, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["process", str(sim["log"]), "--out", str(out)]) == 0
    (out / "mine.txt").write_text("not ours")
    capsys.readouterr()
    assert main(["process", str(MIRROR / "thesis-2015" / "SensorSendFile_SampleDataQt.txt"), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    for name in ("map.html", "track.geojson", "track.gpx", "figures/04_steps.png"):
        assert not (out / name).exists() and name in said
    assert (out / "mine.txt").read_text() == "not ours"


def test_every_figure_the_pipeline_writes_is_one_it_knows_to_remove(thesis_run):
    from walktraj.pipeline import FIGURE_FILES

    assert {p.name for p in (thesis_run / "figures").glob("*.png")} <= set(FIGURE_FILES)


def test_process_of_a_walk_without_steps_prints_no_nan_and_no_contradiction(tmp_path, capsys):
    log = MIRROR / "thesis-2015" / "SensorSendFile_SampleDataQt.txt"
    assert main(["process", str(log), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out and "steps: 0 (default)\n" in out and "shown 0" not in out
    assert "on a local east/north frame" in out


def test_a_negative_gps_outage_gets_its_own_explanation(sim, capsys):
    with pytest.raises(SystemExit) as e:
        main(["track", str(sim["log"]), "--gps-outage", "-10:5"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "need 0 <= START_S < END_S" in err and "expected at least one" not in err


def test_a_gps_outage_after_the_end_of_the_log_is_refused(sim, capsys):
    assert main(["track", str(sim["log"]), "--gps-outage", "500:600"]) == 2
    assert "starts after the end of" in capsys.readouterr().err


def test_method_default_means_the_ekf_in_track_and_process(sim, capsys):
    assert main(["track", str(sim["log"]), "--method", "default", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "ekf"


def test_version_option_prints_the_version(capsys):
    from walktraj import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"walktraj {__version__}"


def test_add_replace_of_an_id_not_there_is_refused(sim, manifest_dir, capsys):
    assert main(["add", str(sim["log"]), "--id", "mine", "--replace"]) == 2
    assert "no local walk 'mine' to replace" in capsys.readouterr().err


def test_remove_takes_a_local_walk_out_of_the_manifest(sim, manifest_dir):
    assert main(["add", str(sim["log"]), "--id", "mine"]) == 0
    assert main(["remove", "mine"]) == 0
    assert "mine" not in datasets.walk_ids() and sim["log"].is_file()


def test_remove_refuses_a_walk_of_the_book(manifest_dir, capsys):
    assert main(["remove", "thesis-2015"]) == 2
    assert "one of the book's own walks" in capsys.readouterr().err


def test_fetch_goes_on_after_a_walk_whose_local_file_is_gone(sim, manifest_dir, tmp_path, capsys):
    gone = tmp_path / "gone.csv"
    gone.write_bytes(sim["log"].read_bytes())
    assert main(["add", str(gone), "--id", "mine"]) == 0
    gone.unlink()
    capsys.readouterr()
    assert main(["fetch"]) == 1
    cap = capsys.readouterr()
    assert "mine: error:" in cap.err and "does not exist" in cap.err
    assert cap.out.count("log=") == len(datasets.walk_ids()) - 1


def test_batch_lists_a_file_of_no_log_format_and_states_failures_once(sim, tmp_path, capsys):
    import shutil

    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(sim["log"], folder / "walk.csv")
    (folder / "notes.txt").write_text("walked to the shop\n")
    rc = main(["batch", str(folder), "--out", str(tmp_path / "out"), "--no-figures", "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0 and "not a log" in out and "1 of 1 logs processed, 0 failed, 1 file of no known log format" in out
    (folder / "empty.csv").write_text("")
    rc = main(["batch", str(folder), "--out", str(tmp_path / "out2"), "--no-figures", "--no-progress"])
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("FAILED"))
    assert rc == 1 and line.count("empty.csv") == 1 and "file is empty" in line
    assert "supported formats" not in out


def test_process_refuses_to_overwrite_a_file_it_did_not_write(sim, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "map.html").write_text("<html>my own map</html>")
    rc = main(["process", str(sim["log"]), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2 and "not written by walktraj" in err and "map.html" in err
    assert (out / "map.html").read_text() == "<html>my own map</html>"


# ---------------------------------------------------------------- --step-length and --method pdr everywhere

def test_track_step_length_sets_the_dead_reckoned_distance(sim, capsys):
    # pdr adds one step length per step: a fixed 0.6 m gives 0.6 m times the steps
    assert main(["track", str(sim["log"]), "--method", "pdr", "--step-length", "0.6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.isclose(out["distance_m"], 0.6 * out["details"]["steps"], rtol=1e-6)
    assert out["details"]["step_length"] == "fixed 0.60 m"


def test_track_says_which_step_length_it_used(sim, capsys):
    from walktraj import fusion, load, steps

    walk = load(sim["log"])
    label = steps.resolve_step_lengths(walk, fusion.prepare(walk).steps, "auto").label
    assert main(["track", str(sim["log"])]) == 0
    assert f"step length: {label}, mean" in capsys.readouterr().out


def test_track_step_length_with_the_thesis_method_says_it_changes_nothing(capsys):
    assert main(["track", str(THESIS_LOG), "--method", "thesis", "--step-length", "0.6"]) == 0
    assert "--step-length does not change it" in capsys.readouterr().out


def test_process_pdr_method_writes_the_dead_reckoned_track(sim, tmp_path, capsys):
    assert main(["process", str(sim["log"]), "--out", str(tmp_path / "o"), "--no-figures",
                 "--method", "pdr", "--step-length", "weinberg"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["track"]["method"] == "pdr" and s["steps"]["length_model"] == "Weinberg, default K"
    assert "(Weinberg, default K)" in capsys.readouterr().out  # the summary printed names the model
    assert (tmp_path / "o" / "map.html").exists()


# ---------------------------------------------------------------- withheld fixes, a gyro that stops early

def test_track_with_every_fix_withheld_fits_nothing_on_them(capsys):
    # "gps" insists on a step length fitted on the fixes: with all of them withheld there are none
    assert main(["track", str(THESIS_LOG), "--gps-outage", "0:1000", "--step-length", "gps"]) == 2
    assert "no GPS fix (none in the log, or all withheld)" in capsys.readouterr().err
    assert main(["track", str(THESIS_LOG), "--gps-outage", "0:1000", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["details"]
    assert d["step_length"] == "Weinberg, default K (no good GPS)"
    assert "GPS" not in d["initial_heading_source"]


def test_withhold_fixes_takes_the_initial_heading_from_the_kept_fixes_only():
    from walktraj import fusion, load

    src = fusion.prepare(load(THESIS_LOG), thesis=False)
    assert "GPS" in src.h0_source  # the thesis walk has good fixes from its start
    kept = fusion.withhold_fixes(src, [(0.0, 1000.0)])
    assert "GPS" not in kept.h0_source and kept.h0_deg != src.h0_deg
    # fixes at the start kept: the same heading, to within what the refitted step lengths change
    assert np.isclose(fusion.withhold_fixes(src, [(300.0, 360.0)]).h0_deg, src.h0_deg, atol=0.5)


def test_a_gyro_that_stops_early_ends_every_track_there_and_says_so(sim):
    from dataclasses import replace

    from walktraj import fusion, load

    walk = load(sim["log"])
    cut = float(walk.gyro.t[0]) + 12.0
    short = replace(walk, gyro=walk.gyro.select(walk.gyro.t <= cut))
    for method in ("pdr", "ekf"):
        res = fusion.run_track(short, method)
        assert res.track.t[-1] <= cut + 1e-9
        assert any(n.startswith("the gyroscope stops at") for n in res.details["notes"])


def test_thesis_method_takes_any_step_length_and_says_it_does_not_use_it(capsys):
    # the phyphox loop has no good GPS: "gps" would fail for a method that used the step length
    log = MIRROR / "phyphox-android-loop"
    assert main(["track", str(log), "--method", "thesis", "--step-length", "gps", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["details"]
    assert "--step-length does not change it" in d["step_length_note"]
    assert not any(n.startswith("no good GPS to calibrate the step length") for n in d["notes"])


def test_unique_id_of_the_folder_searched_when_it_is_itself_the_log(tmp_path):
    export = tmp_path / "my-phyphox-loop"
    export.mkdir()
    assert unique_ids([export], export) == ["my-phyphox-loop"]


def test_track_geojson_names_the_log_not_its_path(sim, tmp_path):
    out = tmp_path / "t.geojson"
    assert main(["track", str(sim["log"]), "--geojson", str(out)]) == 0
    text = out.read_text()
    assert str(sim["log"].parent) not in text and sim["log"].name in text


def test_process_one_file_of_an_export_names_the_walk_after_the_export(tmp_path, capsys):
    log = MIRROR / "phyphox-android-loop" / "Gyroscope.csv"
    assert main(["process", str(log), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["walk_id"] == "phyphox-android-loop"
    assert "read as: Gyroscope.csv is one file of the phyphox export" in capsys.readouterr().out


def test_find_logs_takes_an_export_without_its_accelerometer_file_as_one_log(tmp_path):
    export = tmp_path / "in" / "walk1"
    export.mkdir(parents=True)
    for name in ("Gyroscope.csv", "Magnetometer.csv", "Location.csv"):
        (export / name).write_text('"Time (s)","X (rad/s)"\n0.1,0.2\n')
    assert find_logs(tmp_path / "in") == [export]


def test_an_outage_from_0_s_withholds_every_fix_up_to_its_end(capsys):
    from walktraj import load

    g = load(THESIS_LOG).gps
    assert g.t[0] < 0  # the thesis walk logs a fix before its first sample
    assert main(["track", str(THESIS_LOG), "--gps-outage", "0:100", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["details"]
    assert d["gps_withheld"] == int((g.t <= 100).sum())


def test_batch_report_says_the_thesis_track_takes_no_step_length(sim, tmp_path):
    import csv

    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(sim["log"], folder / "walk.csv")
    assert main(["batch", str(folder), "--out", str(tmp_path / "out"), "--no-figures", "--no-progress",
                 "--method", "thesis", "--step-length", "0.7", "--jobs", "1"]) == 0
    with open(tmp_path / "out" / "batch.csv", newline="") as f:
        row = next(csv.DictReader(f))
    assert "--step-length changes steps.csv only" in row["notes"]


def test_heading_without_calibration_says_none_once(sim, capsys):
    assert main(["heading", str(sim["log"])]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.strip().startswith("calibration:"))
    assert "none: no calibration" not in line
