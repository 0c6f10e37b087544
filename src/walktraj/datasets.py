"""The walks of the book: the manifest, fetching with checksums, and an offline mirror.

The manifest is ``data/walks.toml`` (committed) plus ``data/local.toml`` (walks a user added with
``walktraj add``; not committed). Each file of a walk has a public URL and a sha256. Files are
fetched with :mod:`pooch` into a cache (``WALKTRAJ_CACHE``, default the OS cache folder), laid out
like the mirror. When ``WALKTRAJ_DATA_MIRROR`` names a folder laid out like ``../shared/data``, files
are read from there instead (their sha256 is still checked) and nothing is downloaded.
"""
from __future__ import annotations

import hashlib
import os
import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

MIRROR_ENV = "WALKTRAJ_DATA_MIRROR"
CACHE_ENV = "WALKTRAJ_CACHE"
MANIFEST_ENV = "WALKTRAJ_MANIFEST_DIR"
ROLES = ("log", "gyro_calibration", "compass_calibration")


class DataError(RuntimeError):
    """A walk's file cannot be had: says which file and how to provide it."""


@dataclass(frozen=True)
class WalkFile:
    """One file of a walk.

    Attributes
    ----------
    role : str
        "log", "gyro_calibration" or "compass_calibration".
    path : str
        Path relative to the mirror / cache root (for local walks: an absolute path).
    url : str
        Public URL ("" for local walks).
    sha256 : str
        Expected checksum ("" for local walks, which are not verified).
    """

    role: str
    path: str
    url: str = ""
    sha256: str = ""


@dataclass(frozen=True)
class WalkEntry:
    """One walk of the manifest (see ``data/walks.toml`` for the fields)."""

    id: str
    title: str
    files: tuple[WalkFile, ...]
    place: str = ""
    recorded: str = ""
    device: str = ""
    app: str = ""
    licence: str = ""
    licence_url: str = ""
    attribution: str = ""
    truth: dict[str, Any] = field(default_factory=dict)
    local: bool = False

    def files_for(self, role: str) -> tuple[WalkFile, ...]:
        return tuple(f for f in self.files if f.role == role)

    def has(self, role: str) -> bool:
        return bool(self.files_for(role))


def data_dir() -> Path:
    """The project's ``data/`` folder (``WALKTRAJ_MANIFEST_DIR``, else found from here or the cwd)."""
    env = os.environ.get(MANIFEST_ENV)
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for base in [Path.cwd(), *Path.cwd().parents, *here.parents]:
        cand = base / "data" / "walks.toml"
        if cand.is_file():
            return cand.parent
    raise DataError("cannot find data/walks.toml: run from the project folder or set "
                    f"{MANIFEST_ENV} to the folder holding walks.toml")


_TOML_WHERE = re.compile(r"^(?P<msg>.*?)\s*\(at line (?P<line>\d+), column (?P<col>\d+)\)$")


def read_toml(path: Path) -> dict:
    """A manifest file as a dict; a damaged one raises :class:`DataError` naming file, line and column.

    ``tomllib`` puts the position at the end of its message ("... (at line 53, column 6)");
    it is moved to the front, where the other errors of the command line put it.
    """
    try:
        # utf-8-sig: an editor's byte-order mark is an encoding marker, not a TOML statement
        return tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as e:
        m = _TOML_WHERE.match(str(e))
        where = f"{path}, line {m['line']}, column {m['col']}" if m else str(path)
        what = m["msg"] if m else str(e)
        raise DataError(f"{where}: not valid TOML: {what}; fix or remove that line") from None
    except UnicodeDecodeError as e:
        raise DataError(f"{path}: not valid TOML: not UTF-8 text (byte {e.start})") from None


def _parse(path: Path, local: bool) -> list[WalkEntry]:
    from .safety import UnsafeInput, validate_id

    doc = read_toml(path)
    walks_ = doc.get("walk", [])
    if not isinstance(walks_, list):
        raise DataError(f"{path}: 'walk' must be a list of [[walk]] tables")
    out = []
    for n, w in enumerate(walks_, start=1):
        # A hand-edited entry with a missing or wrong field: name the entry and the field, rather
        # than fail later with a bare KeyError.
        label = f"{path}, walk {n}" + (f" ({w.get('id')!r})" if isinstance(w, dict) and "id" in w else "")
        if not isinstance(w, dict) or "id" not in w:
            raise DataError(f"{label}: no id")
        try:
            validate_id(w["id"])
        except UnsafeInput as e:
            fix = f"; remove it with: walktraj remove {w['id']}" if local and isinstance(w["id"], str) else ""
            raise DataError(f"{label}: {e}{fix}") from None
        files = []
        for j, x in enumerate(w.get("files", []), start=1):
            if not isinstance(x, dict) or not isinstance(x.get("path"), str) or x.get("role") not in ROLES:
                raise DataError(f"{label}, file {j}: needs a path and a role, one of {', '.join(ROLES)}")
            files.append(WalkFile(role=x["role"], path=x["path"], url=x.get("url", ""), sha256=x.get("sha256", "")))
        kw = {k: w[k] for k in ("place", "recorded", "device", "app", "licence", "licence_url", "attribution") if k in w}
        out.append(WalkEntry(id=w["id"], title=w.get("title", w["id"]), files=tuple(files),
                             truth=dict(w.get("truth", {})), local=local, **kw))
    return out


@lru_cache(maxsize=4)
def _manifest(directory: str, mtimes: tuple) -> tuple[WalkEntry, ...]:
    d = Path(directory)
    entries = _parse(d / "walks.toml", local=False)
    if (d / "local.toml").is_file():
        seen = {e.id for e in entries}
        for e in _parse(d / "local.toml", local=True):
            if e.id in seen:  # (walktraj add refuses such an id; a hand edit may not)
                raise DataError(f"{d / 'local.toml'}: walk id {e.id!r} is used twice in the manifest "
                                f"(walks.toml or local.toml already has it): rename it, or take it out with "
                                f"`walktraj remove {e.id}`")
            seen.add(e.id)
            entries.append(e)
    return tuple(entries)


def walks() -> list[WalkEntry]:
    """All walks: the committed manifest, then the user's local ones."""
    d = data_dir()
    mt = tuple(p.stat().st_mtime for p in (d / "walks.toml", d / "local.toml") if p.is_file())
    return list(_manifest(str(d), mt))


def walk_ids() -> list[str]:
    return [w.id for w in walks()]


def entry(walk_id: str) -> WalkEntry:
    """The manifest entry of ``walk_id``."""
    for w in walks():
        if w.id == walk_id:
            return w
    raise DataError(f"no walk {walk_id!r} in the manifest; known: {', '.join(walk_ids())}")


def cache_dir() -> Path:
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    import pooch

    return Path(pooch.os_cache("walktraj"))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@lru_cache(maxsize=256)
def _verified(path: str, mtime: float, size: int, sha256: str) -> bool:
    return _sha256(Path(path)) == sha256


def fetch_file(wf: WalkFile) -> Path:
    """Local path of one walk file: from the mirror, the cache, or downloaded (sha256 checked)."""
    if not wf.url and not wf.sha256:  # a user's local walk
        p = Path(wf.path)
        if not p.exists():
            raise DataError(f"local walk file {p} does not exist")
        return p
    mirror = os.environ.get(MIRROR_ENV)
    if mirror:
        p = Path(mirror) / wf.path
        if not p.is_file():
            raise DataError(f"{wf.path} is missing from the offline mirror {mirror} ({MIRROR_ENV}); "
                            f"copy it there from {wf.url}")
        st = p.stat()
        if not _verified(str(p.resolve()), st.st_mtime, st.st_size, wf.sha256):
            raise DataError(f"{p} does not match its sha256 {wf.sha256} in data/walks.toml")
        return p
    import pooch

    target = cache_dir() / wf.path
    try:
        return Path(pooch.retrieve(wf.url, known_hash=f"sha256:{wf.sha256}", fname=target.name,
                                   path=target.parent, progressbar=False))
    except Exception as e:  # network down, 404, checksum mismatch
        raise DataError(
            f"cannot fetch {wf.path} from {wf.url} ({type(e).__name__}: {e}). Without network, set "
            f"{MIRROR_ENV} to a folder laid out like shared/data holding {wf.path}, or put the file at {target}"
        ) from None


def fetch(walk_id: str) -> dict[str, Path | None]:
    """Fetch every file of a walk; returns the local path of each role (None when absent).

    A role made of several files (a folder of per-sensor CSVs) maps to their folder.
    """
    e = entry(walk_id)
    out: dict[str, Path | None] = {}
    for role in ROLES:
        paths = [fetch_file(f) for f in e.files_for(role)]
        if not paths:
            out[role] = None
        elif len(paths) == 1:
            out[role] = paths[0]
        else:
            parents = {p.parent for p in paths}
            if len(parents) != 1:
                raise DataError(f"walk {walk_id!r}: the {role} files are not in one folder")
            out[role] = parents.pop()
    return out


def path(walk_id: str, role: str = "log") -> Path | None:
    """Local path of one role of a walk ("log", "gyro_calibration", "compass_calibration")."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}")
    return fetch(walk_id)[role]


def load(walk_id: str, role: str = "log"):
    """Load one role of a walk with :func:`walktraj.load` (None when the walk has no such file)."""
    from .ingest import load as load_log

    p = path(walk_id, role)
    return None if p is None else load_log(p)


def fetch_all() -> dict[str, dict[str, Path | None]]:
    """Fetch every walk of the manifest."""
    return {w.id: fetch(w.id) for w in walks()}


def select(walks_param="all") -> list[str]:
    """Walk ids chosen by a notebook's ``walks`` parameter.

    Parameters
    ----------
    walks_param : str or list of str
        "all" (every walk of the manifest), one id, ids separated by commas, or a list of ids
        (papermill: ``-p walks thesis-2015``).
    """
    if isinstance(walks_param, str):
        if walks_param.strip().lower() == "all":
            return walk_ids()
        ids = [s.strip() for s in walks_param.split(",") if s.strip()]
    else:
        ids = list(walks_param)
    for i in ids:
        entry(i)  # raises DataError naming the unknown id
    return ids
