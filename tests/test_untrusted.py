"""Untrusted input: hostile ids, titles and files must neither escape their folder nor run script,
and a corrupt file gets a clear error without stopping a batch."""
import json
import os
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from walktraj import pipeline
from walktraj.cli import main
from walktraj.manifest_edit import add_local_walk
from walktraj.pipeline import ProcessOptions, process_log
from walktraj.safety import UnsafeInput, child_dir, escape, slugify, validate_id

ROOT = Path(__file__).resolve().parents[1]
MIRROR = Path(os.environ["WALKTRAJ_DATA_MIRROR"])
THESIS_LOG = MIRROR / "thesis-2015" / "2015-05-21_13-11-03.csv"
HOSTILE_TITLE = '<script>alert("x")</script> `${alert(1)}` <img src=x onerror=alert(2)>'


@pytest.mark.parametrize("good", ["a", "thesis-2015", "my-walk-2026-05-01", "0" * 64])
def test_valid_ids_are_accepted(good):
    assert validate_id(good) == good


@pytest.mark.parametrize("bad", ["", "../etc", "a/b", "a\\b", "My-Walk", "-lead", ".hidden", "a" * 65,
                                 "walk\n", "walk id", "walk.toml", "/abs", "é", "a--b", "abc-"])
def test_invalid_ids_are_refused(bad):
    with pytest.raises(UnsafeInput):
        validate_id(bad)


@pytest.mark.parametrize("name", ["../../etc/passwd", "Weird Name (1).CSV", "....", "<script>", "a" * 300])
def test_slugify_always_gives_a_valid_id(name):
    validate_id(slugify(name))


def test_child_dir_refuses_a_symlink_out_of_the_output_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "elsewhere").mkdir()
    (out / "evil").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(UnsafeInput):
        child_dir(out, "evil")
    assert child_dir(out, "fine") == (out / "fine").resolve()


def test_escape_neutralises_markup():
    s = escape(HOSTILE_TITLE)
    assert "<script" not in s and "<img" not in s and '"' not in s


def test_process_refuses_a_path_traversal_id(tmp_path):
    res = process_log(THESIS_LOG, ProcessOptions(out_dir=tmp_path / "o", walk_id="../../evil"))
    assert not res.ok and "invalid walk id" in res.error
    assert not (tmp_path / "o").exists()


def test_cli_process_with_traversal_id_exits_2_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(["process", str(THESIS_LOG), "--id", "../x", "--no-figures"])
    assert rc == 2
    assert "invalid walk id" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- hostile files

def _hostile_files(d: Path) -> dict[str, Path]:
    """A folder of corrupt and hostile logs, each named for what is wrong with it."""
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    header = THESIS_LOG.read_text().splitlines()[0]
    files = {}
    p = d / "binary.csv"
    p.write_bytes(rng.integers(0, 256, 20000, dtype=np.uint8).tobytes())
    files["binary"] = p
    p = d / "huge-line.csv"
    p.write_bytes(header.encode() + b"\n" + b"9" * (8 << 20))  # one 8 MiB line, no newline
    files["huge-line"] = p
    p = d / "wrong-types.csv"
    row = ",".join(["banana"] * len(header.split(",")))
    p.write_text(header + "\n" + "\n".join([row] * 20) + "\n")
    files["wrong-types"] = p
    p = d / "empty.csv"
    p.write_bytes(b"")
    files["empty"] = p
    p = d / "zip-slip.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("../../escaped.csv", THESIS_LOG.read_bytes()[:200000])
        z.writestr("/tmp/walktraj-absolute-escape.csv", b"x,y\n1,2\n")
    files["zip-slip"] = p
    p = d / "not-a-zip.zip"
    p.write_bytes(b"PK\x03\x04" + b"\0" * 100)
    files["not-a-zip"] = p
    return files


@pytest.mark.parametrize("kind", ["binary", "huge-line", "wrong-types", "empty", "not-a-zip"])
def test_a_corrupt_file_gets_a_one_line_error_naming_it(tmp_path, kind):
    f = _hostile_files(tmp_path / "in")[kind]
    res = process_log(f, ProcessOptions(out_dir=tmp_path / "out", walk_id="w", figures=False))
    assert not res.ok
    assert f.name in res.error and "\n" not in res.error
    assert len(res.error) < 700


def test_zip_slip_members_are_never_extracted(tmp_path):
    f = _hostile_files(tmp_path / "deep" / "in")["zip-slip"]
    process_log(f, ProcessOptions(out_dir=tmp_path / "deep" / "out", walk_id="w", figures=False))
    # Neither member path exists afterwards (reading in memory writes nothing).
    assert not (tmp_path / "escaped.csv").exists()
    assert not (f.parent.parent.parent / "escaped.csv").exists()
    assert not Path("/tmp/walktraj-absolute-escape.csv").exists()


def test_a_batch_over_hostile_files_reports_each_and_finishes(tmp_path, capsys):
    files = _hostile_files(tmp_path / "in")
    rc = main(["batch", str(tmp_path / "in"), "--out", str(tmp_path / "out"), "--jobs", "2",
               "--no-progress", "--no-figures"])
    out = capsys.readouterr().out
    assert rc == 1  # some failed: reported, not fatal
    report = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert len(report) == len(files)
    by_source = {Path(r["source"]).name: r for r in report}
    for name in ("binary.csv", "huge-line.csv", "wrong-types.csv", "empty.csv", "not-a-zip.zip"):
        assert not by_source[name]["ok"] and name in by_source[name]["error"]
        assert f"FAILED {tmp_path / 'in' / name}" in out
    # Every output folder is inside --out.
    for r in report:
        if r["out_dir"]:
            assert Path(r["out_dir"]).resolve().parent == (tmp_path / "out").resolve()


# ---------------------------------------------------------------- the local manifest

@pytest.fixture
def manifest_dir(tmp_path, monkeypatch):
    d = tmp_path / "data"
    d.mkdir()
    (d / "walks.toml").write_text((ROOT / "data" / "walks.toml").read_text())
    monkeypatch.setenv("WALKTRAJ_MANIFEST_DIR", str(d))
    return d


def test_add_stores_a_hostile_title_as_data_not_as_toml(manifest_dir):
    title = 'x"\n[[walk]]\nid = "injected"\n' + HOSTILE_TITLE
    add_local_walk("mine", THESIS_LOG, title=title, check=False)
    doc = tomllib.loads((manifest_dir / "local.toml").read_text())
    assert [w["id"] for w in doc["walk"]] == ["mine"]
    assert doc["walk"][0]["title"] == title.replace("\n", " ").strip()


def test_add_refuses_an_id_of_the_books_own_walks(manifest_dir):
    with pytest.raises(UnsafeInput):
        add_local_walk("thesis-2015", THESIS_LOG, check=False)


def test_add_refuses_a_duplicate_unless_replace(manifest_dir):
    add_local_walk("mine", THESIS_LOG, check=False)
    with pytest.raises(UnsafeInput):
        add_local_walk("mine", THESIS_LOG, check=False)
    add_local_walk("mine", THESIS_LOG, title="new", check=False, replace=True)
    doc = tomllib.loads((manifest_dir / "local.toml").read_text())
    assert [(w["id"], w["title"]) for w in doc["walk"]] == [("mine", "new")]


def test_cli_add_refuses_a_corrupt_log_and_leaves_no_manifest(manifest_dir, tmp_path, capsys):
    f = _hostile_files(tmp_path / "in")["binary"]
    assert main(["add", str(f), "--id", "bad"]) == 2
    assert f.name in capsys.readouterr().err
    assert not (manifest_dir / "local.toml").exists()


def test_cli_add_refuses_a_traversal_id(manifest_dir, capsys):
    assert main(["add", str(THESIS_LOG), "--id", "../../x"]) == 2
    assert "invalid walk id" in capsys.readouterr().err


def test_gallery_shows_a_hostile_title_escaped():
    from walktraj import gallery
    from walktraj.plots.overview import text_thumbnail_png

    n = 30
    lat = -33.8889 + np.arange(n) * 1e-5
    lon = 151.1894 + np.arange(n) * 1e-5
    v = gallery.WalkView("mine", HOSTILE_TITLE, text_thumbnail_png("x"), {"EKF": (lat, lon)})
    import html as htmllib
    import re

    page = gallery.gallery_html([v]) + gallery.walk_map_html(v)
    # The map is a document inside an iframe's srcdoc attribute: check it as the browser reads it.
    docs = [htmllib.unescape(d) for d in re.findall(r'srcdoc="([^"]*)"', page)]
    assert len(docs) == 1
    for text in (page, docs[0]):
        for raw in ("<script>alert", "<img src=x", "${alert"):
            assert raw not in text
    assert escape("<script>") in page and escape("<script>") in docs[0]


def test_a_worker_that_dies_fails_only_its_own_log(tmp_path, monkeypatch):
    """A log that kills its worker process (as running out of memory would) breaks the process
    pool; the batch reports that log and still finishes every other one."""
    import multiprocessing

    from walktraj.pipeline import batch_options, process_many

    assert multiprocessing.get_start_method() == "fork"  # the patch below reaches the workers
    real_run = pipeline._run

    def run_or_die(path, *a, **kw):
        if "die" in Path(path).name:
            os._exit(137)
        return real_run(path, *a, **kw)

    monkeypatch.setattr(pipeline, "_run", run_or_die)
    qt = MIRROR / "thesis-2015" / "SensorSendFile_SampleDataQt.txt"
    (tmp_path / "in").mkdir()
    paths = []
    for name in ("a.txt", "die.txt", "b.txt", "c.txt"):
        (tmp_path / "in" / name).write_bytes(qt.read_bytes())
        paths.append(tmp_path / "in" / name)
    opts = batch_options(paths, tmp_path / "in", tmp_path / "out", ProcessOptions(out_dir=tmp_path, figures=False))
    results = process_many(paths, opts, jobs=2, progress=False)
    assert [r.ok for r in results] == [True, False, True, True]
    assert "die.txt" in results[1].error and "worker process died" in results[1].error


# ---------------------------------------------------------------- GPS off the earth

def _plain_with_gps(folder: Path, bad_lat: float) -> Path:
    """A 20 s walktraj-csv log whose gps.csv has one fix at latitude ``bad_lat`` (line 5)."""
    folder.mkdir(parents=True)
    t = np.arange(0, 20, 0.02)
    (folder / "walk.csv").write_text("time_s,ax,ay,az\n" + "".join(f"{x:.2f},0.1,0.2,9.8\n" for x in t))
    lat = np.full(20, -33.8889)
    lat[3] = bad_lat
    (folder / "gps.csv").write_text("time_s,lat,lon\n" + "".join(
        f"{i:.1f},{a},{151.1894 + 1e-5 * i}\n" for i, a in enumerate(lat)))
    return folder / "walk.csv"


def test_a_gps_fix_off_the_earth_is_dropped_and_reported():
    import tempfile

    from walktraj import load

    with tempfile.TemporaryDirectory() as d:
        w = load(_plain_with_gps(Path(d) / "w", -133.9))
    assert len(w.gps) == 19 and np.all(np.abs(w.gps.lat) <= 90)
    r, = [r for r in w.repairs if r.kind == "out-of-range-fix"]
    assert r.stream == "gps" and r.count == 1 and "-133.9" in r.detail


def test_a_valid_gps_fix_is_not_touched(tmp_path):
    from walktraj import load

    w = load(_plain_with_gps(tmp_path / "w", -33.9))
    assert len(w.gps) == 20 and not w.repairs


@pytest.mark.parametrize("lat, lon", [(-133.9, 151.0), (33.0, 181.0)])
def test_exports_refuse_a_point_off_the_earth(tmp_path, lat, lon):
    from walktraj import export

    layer = {"x": (np.array([-33.0, lat]), np.array([151.0, lon]))}
    with pytest.raises(ValueError, match="off the earth"):
        export.write_gpx(tmp_path / "t.gpx", layer)


# ---------------------------------------------------------------- the command line never shows a traceback

def test_an_unexpected_error_is_one_line_with_exit_status_1(monkeypatch, capsys):
    from walktraj.cli import info

    def boom(args):
        raise IndexError("index 0 is out of bounds")

    monkeypatch.setattr(info, "run", boom)
    assert main(["info", str(THESIS_LOG)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" in err and "WALKTRAJ_DEBUG=1" in err


def test_a_file_system_error_is_one_line_without_the_exception_name(tmp_path, capsys):
    # The GeoJSON cannot be written into a folder that does not exist: the system's words.
    target = tmp_path / "none" / "t.geojson"
    assert main(["track", str(THESIS_LOG), "--geojson", str(target)]) == 2
    err = capsys.readouterr().err
    assert err == f"walktraj track: error: {target}: no such file or directory\n"
