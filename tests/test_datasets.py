"""The walk manifest and fetching: checksums, the offline mirror, clear errors, walk selection."""
import hashlib
import os
import re
import textwrap
from pathlib import Path

import pytest

from walktraj import datasets
from walktraj.datasets import DataError

REQUIRED = ("id", "title", "place", "recorded", "device", "app", "licence", "attribution")
HEX64 = re.compile(r"^[0-9a-f]{64}$")


# --- the committed manifest -------------------------------------------------------------------

def test_manifest_parses_with_walks():
    assert len(datasets.walks()) >= 1


def test_walk_ids_are_unique():
    ids = datasets.walk_ids()
    assert len(ids) == len(set(ids))


@pytest.mark.parametrize("walk_id", datasets.walk_ids())
def test_entry_has_required_fields(walk_id):
    e = datasets.entry(walk_id)
    missing = [k for k in REQUIRED if not str(getattr(e, k)).strip()]
    assert not missing, f"{walk_id}: empty fields {missing} in data/walks.toml"
    assert isinstance(e.truth, dict)
    assert e.has("log"), f"{walk_id}: no file with role 'log'"


@pytest.mark.parametrize("walk_id", datasets.walk_ids())
def test_entry_files_have_role_url_and_sha256(walk_id):
    for f in datasets.entry(walk_id).files:
        assert f.role in datasets.ROLES, f"{walk_id}: {f.path} has unknown role {f.role!r}"
        assert f.url.startswith("https://"), f"{walk_id}: {f.path} has no https URL"
        assert HEX64.fullmatch(f.sha256), f"{walk_id}: {f.path} sha256 {f.sha256!r} is not 64 hex digits"
        assert not Path(f.path).is_absolute() and ".." not in Path(f.path).parts


@pytest.mark.parametrize("walk_id", datasets.walk_ids())
def test_real_walk_matches_its_checksums_in_the_mirror(walk_id):
    # conftest points WALKTRAJ_DATA_MIRROR at ../shared/data: every file must be there, unchanged.
    paths = datasets.fetch(walk_id)
    assert paths["log"] is not None and paths["log"].exists()


def test_multi_file_role_maps_to_its_folder():
    e = next(w for w in datasets.walks() if len(w.files_for("log")) > 1)
    p = datasets.path(e.id, "log")
    assert p.is_dir() and all((p / Path(f.path).name).is_file() for f in e.files_for("log"))


def test_path_rejects_unknown_role():
    with pytest.raises(ValueError, match="role"):
        datasets.path(datasets.walk_ids()[0], "compass")


def test_absent_role_gives_none():
    e = next(w for w in datasets.walks() if not w.has("gyro_calibration"))
    assert datasets.path(e.id, "gyro_calibration") is None


# --- fetching from a temporary manifest -------------------------------------------------------

CONTENT = b"t,x\n0,1\n1,2\n"


def _manifest(tmp_path: Path, url: str, sha256: str, name: str = "log.csv") -> Path:
    d = tmp_path / "data"
    d.mkdir()
    (d / "walks.toml").write_text(textwrap.dedent(f"""
        [[walk]]
        id = "demo"
        title = "a demo walk"

        [[walk.files]]
        role = "log"
        path = "demo/{name}"
        url = "{url}"
        sha256 = "{sha256}"
        """))
    return d


@pytest.fixture
def demo(tmp_path, monkeypatch):
    """A one-walk manifest; returns (tmp_path, mirror folder). No mirror set yet."""
    sha = hashlib.sha256(CONTENT).hexdigest()
    d = _manifest(tmp_path, "http://127.0.0.1:9/demo/log.csv", sha)
    monkeypatch.setenv(datasets.MANIFEST_ENV, str(d))
    monkeypatch.setenv(datasets.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(datasets.MIRROR_ENV, raising=False)
    mirror = tmp_path / "mirror"
    (mirror / "demo").mkdir(parents=True)
    return tmp_path, mirror


def test_mirror_copy_with_right_checksum_is_used(demo, monkeypatch):
    _, mirror = demo
    (mirror / "demo" / "log.csv").write_bytes(CONTENT)
    monkeypatch.setenv(datasets.MIRROR_ENV, str(mirror))
    assert datasets.path("demo") == mirror / "demo" / "log.csv"


def test_tampered_mirror_copy_fails_naming_the_file(demo, monkeypatch):
    _, mirror = demo
    (mirror / "demo" / "log.csv").write_bytes(CONTENT.replace(b"2", b"3"))
    monkeypatch.setenv(datasets.MIRROR_ENV, str(mirror))
    with pytest.raises(DataError, match=r"log\.csv does not match its sha256"):
        datasets.path("demo")


def test_missing_mirror_file_names_it_and_how_to_provide_it(demo, monkeypatch):
    _, mirror = demo
    monkeypatch.setenv(datasets.MIRROR_ENV, str(mirror))
    with pytest.raises(DataError) as e:
        datasets.path("demo")
    msg = str(e.value)
    assert "demo/log.csv" in msg and "missing" in msg
    assert "copy it there from http://127.0.0.1:9/demo/log.csv" in msg


def test_no_network_and_no_mirror_is_a_clear_data_error(demo):
    # Port 9 (discard) on the loopback refuses the connection at once: no network involved.
    with pytest.raises(DataError) as e:
        datasets.path("demo")
    msg = str(e.value)
    assert "cannot fetch demo/log.csv" in msg
    assert datasets.MIRROR_ENV in msg


def test_cached_copy_with_right_checksum_needs_no_network(demo):
    tmp_path, _ = demo
    cached = tmp_path / "cache" / "demo" / "log.csv"
    cached.parent.mkdir(parents=True)
    cached.write_bytes(CONTENT)
    assert datasets.path("demo") == cached


def test_local_walk_without_its_file_is_a_data_error(demo):
    tmp_path, _ = demo
    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text(textwrap.dedent(f"""
        [[walk]]
        id = "mine"
        title = "my walk"
        [[walk.files]]
        role = "log"
        path = "{tmp_path / 'nowhere.csv'}"
        """))
    assert datasets.entry("mine").local
    with pytest.raises(DataError, match="nowhere.csv does not exist"):
        datasets.path("mine")


# --- select(): the notebooks' `walks` parameter -----------------------------------------------

def test_select_all_gives_every_walk_in_manifest_order():
    assert datasets.select("all") == datasets.walk_ids()


def test_select_all_ignores_case_and_spaces():
    assert datasets.select(" ALL ") == datasets.walk_ids()


def test_select_one_id():
    wid = datasets.walk_ids()[-1]
    assert datasets.select(wid) == [wid]


def test_select_comma_separated_ids_keeps_their_order():
    a, b = datasets.walk_ids()[:2]
    assert datasets.select(f"{b}, {a}") == [b, a]


def test_select_list_of_ids():
    a, b = datasets.walk_ids()[:2]
    assert datasets.select([a, b]) == [a, b]


def test_select_unknown_id_names_it():
    with pytest.raises(DataError, match="no walk 'no-such-walk'"):
        datasets.select("no-such-walk")


# --- a damaged local manifest -----------------------------------------------------------------

def test_damaged_local_manifest_names_its_line_and_column(demo):
    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text('[[walk]]\nid = "mine"\nthis is = = broken\n')
    with pytest.raises(DataError, match=r"local\.toml, line 3, column 6: not valid TOML: Expected '='"):
        datasets.walks()


def test_local_walk_without_a_role_names_the_entry(demo):
    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text('[[walk]]\nid = "mine"\n[[walk.files]]\npath = "/x.csv"\n')
    with pytest.raises(DataError, match=r"walk 1 \('mine'\), file 1: needs a path and a role"):
        datasets.walks()


def test_local_walk_with_an_invalid_id_says_how_to_remove_it(demo):
    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text('[[walk]]\nid = "a--b"\n')
    with pytest.raises(DataError, match="walktraj remove a--b"):
        datasets.walks()


def test_cli_commands_on_a_damaged_local_manifest_give_one_line(demo, capsys):
    from walktraj.cli import main

    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text("this is = = broken\n")
    assert main(["fetch"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "local.toml, line 1, column 6" in err and "Traceback" not in err


def test_fetch_of_named_walks_on_a_damaged_local_manifest_blames_the_file_not_the_walk(demo, capsys):
    from walktraj.cli import main

    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text("this is = = broken\n")
    wid = next(w.id for w in datasets._parse(d / "walks.toml", local=False))
    assert main(["fetch", wid]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "local.toml, line 1, column 6" in err and f"{wid}:" not in err


def test_remove_takes_out_a_local_walk_whose_id_is_no_longer_valid(demo):
    from walktraj.manifest_edit import remove_local_walk

    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text('[[walk]]\nid = "a--b"\n\n[[walk]]\nid = "ok"\n')
    remove_local_walk("a--b")
    assert [w.id for w in datasets.walks() if w.local] == ["ok"]


def test_add_to_a_damaged_local_manifest_names_its_line(demo, tmp_path):
    from walktraj.manifest_edit import add_local_walk

    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_text('[[walk]]\nid = "x"\n\nbroken line\n')
    log = tmp_path / "log.csv"
    log.write_bytes(CONTENT)
    with pytest.raises(DataError, match=r"local\.toml, line 4, column"):
        add_local_walk("mine", log, check=False)


def test_local_walk_repeating_a_book_walks_id_is_refused_and_can_be_removed(demo):
    from walktraj.manifest_edit import remove_local_walk

    d = Path(os.environ[datasets.MANIFEST_ENV])
    book_id = datasets._parse(d / "walks.toml", local=False)[0].id
    (d / "local.toml").write_text(f'[[walk]]\nid = "{book_id}"\n')
    with pytest.raises(DataError, match=f"walk id '{book_id}' is used twice.*walktraj remove {book_id}"):
        datasets.walks()
    remove_local_walk(book_id)  # takes the local copy out, leaves the book's walk
    assert [w.id for w in datasets.walks()].count(book_id) == 1


def test_local_manifest_with_a_byte_order_mark_reads(demo):
    d = Path(os.environ[datasets.MANIFEST_ENV])
    (d / "local.toml").write_bytes(b"\xef\xbb\xbf" + b'[[walk]]\nid = "mine"\n[[walk.files]]\npath = "/x.csv"\nrole = "log"\n')
    assert "mine" in [w.id for w in datasets.walks()]
